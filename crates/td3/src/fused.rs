//! Adam's step and the Polyak average as one pass over each parameter on burn's CPU backend.
//!
//! burn's Adam makes about a dozen elementwise passes a parameter (moments, bias corrections,
//! square root, quotient, step), each reading and writing the whole tensor, and the Polyak
//! average three: together 1.4–1.9 ms of a 15–20 ms gradient step (one thread, AMD EPYC Zen 4),
//! memory traffic rather than arithmetic. Here they take 0.5–0.8 ms: each chunk of a parameter is
//! read and written while it is in cache, with the same f32 operations in the same order, so the
//! results are burn's bit for bit (the tests hold them together). Written by hand: burn offers no
//! fused optimiser on its CPU backend. Tensors on other backends (CUDA, wgpu) or in other
//! precisions are not taken ([`applies`]) and keep burn's own path.

use burn::backend::Flex;
use burn::tensor::Tensor;
use burn_flex::FlexTensor;
use rayon::prelude::*;

/// Elements a task of the parallel loops takes: large enough that a tensor of a few hundred
/// thousand parameters splits into a handful of tasks.
const CHUNK: usize = 1 << 15;

/// Adam's constants for one step, as burn's `AdaptiveMomentum` derives them (in f32).
#[derive(Clone, Copy, Debug)]
pub struct AdamStep {
    beta_1: f32,
    beta_2: f32,
    /// `√(1 − β₂ᵗ) / (1 − β₁ᵗ)`.
    bias_factor: f32,
    /// `ε · √(1 − β₂ᵗ)`.
    epsilon: f32,
    lr: f32,
}

impl AdamStep {
    /// The constants of step `time` (counting from 1).
    pub fn new(beta_1: f32, beta_2: f32, epsilon: f32, time: usize, lr: f64) -> Self {
        let t = time as i32;
        let bias_correction_2 = (1.0 - beta_2.powi(t)).sqrt();
        Self {
            beta_1,
            beta_2,
            bias_factor: bias_correction_2 / (1.0 - beta_1.powi(t)),
            epsilon: epsilon * bias_correction_2,
            lr: lr as f32,
        }
    }
}

/// Whether the fused kernels take `t`: an f32 tensor of burn's CPU backend.
pub fn applies(t: &Tensor<3>) -> bool {
    t.device() == burn::tensor::Device::flex() && t.dtype() == burn::tensor::DType::F32
}

/// One Adam step on `param` with `grad` and the moments (`None`: the first step, from zero):
/// the new parameter and moments, updated in place where they hold their buffers alone. Every
/// tensor must be one [`applies`] to, of one shape.
pub fn adam(
    param: Tensor<3>,
    grad: &Tensor<3>,
    moments: Option<(Tensor<3>, Tensor<3>)>,
    step: AdamStep,
) -> (Tensor<3>, Tensor<3>, Tensor<3>) {
    let first = moments.is_none();
    let (m, v) = moments.unwrap_or_else(|| {
        let zeros = Tensor::<3>::zeros(param.dims(), &param.device());
        (zeros.clone(), zeros)
    });
    let (mut p, mut m, mut v) = (flex(param), flex(m), flex(v));
    let g = readable(flex(grad.clone()));
    let (ps, ms, vs, gs) = (values_mut(&mut p), values_mut(&mut m), values_mut(&mut v), values(&g));
    assert!(ms.len() == ps.len() && vs.len() == ps.len() && gs.len() == ps.len(), "Adam: shapes differ");
    let chunks = ps.par_chunks_mut(CHUNK).zip(ms.par_chunks_mut(CHUNK)).zip(vs.par_chunks_mut(CHUNK));
    chunks.zip(gs.par_chunks(CHUNK)).for_each(|(((p, m), v), g)| {
        pulp::Arch::new().dispatch(AdamChunk { p, m, v, g, step, first });
    });
    (tensor(p), tensor(m), tensor(v))
}

/// Polyak averaging `target ← target·(1 − τ) + source·τ`, in place where the target holds its
/// buffer alone. Both must be tensors [`applies`] to, of one shape.
pub fn polyak(target: Tensor<3>, source: &Tensor<3>, tau: f64) -> Tensor<3> {
    let mut t = flex(target);
    let s = readable(flex(source.clone()));
    let (ts, ss) = (values_mut(&mut t), values(&s));
    assert_eq!(ts.len(), ss.len(), "Polyak: shapes differ");
    let (keep, take) = ((1.0 - tau) as f32, tau as f32);
    ts.par_chunks_mut(CHUNK).zip(ss.par_chunks(CHUNK)).for_each(|(t, s)| {
        pulp::Arch::new().dispatch(PolyakChunk { t, s, keep, take });
    });
    tensor(t)
}

/// Adam over one chunk, as a `pulp` operation: compiled for the vector unit found at run time.
struct AdamChunk<'a> {
    p: &'a mut [f32],
    m: &'a mut [f32],
    v: &'a mut [f32],
    g: &'a [f32],
    step: AdamStep,
    first: bool,
}

impl pulp::WithSimd for AdamChunk<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let (s, n) = (self.step, self.p.len());
        let (p, m, v, g) = (self.p, &mut self.m[..n], &mut self.v[..n], &self.g[..n]);
        let (f1, f2) = (1.0 - s.beta_1, 1.0 - s.beta_2);
        if self.first {
            // burn's first step, from zero: m = g·(1 − β₁), v = g²·(1 − β₂).
            m.iter_mut().zip(v.iter_mut()).zip(g).for_each(|((m, v), g)| (*m, *v) = (g * f1, (g * g) * f2));
        } else {
            // burn: m ← m·β₁ + g·(1 − β₁), v ← v·β₂ + g²·(1 − β₂).
            for i in 0..n {
                (m[i], v[i]) = (m[i] * s.beta_1 + g[i] * f1, v[i] * s.beta_2 + (g[i] * g[i]) * f2);
            }
        }
        for i in 0..n {
            p[i] -= (m[i] * s.bias_factor) / (v[i].sqrt() + s.epsilon) * s.lr;
        }
    }
}

/// The Polyak average over one chunk, as a `pulp` operation.
struct PolyakChunk<'a> {
    t: &'a mut [f32],
    s: &'a [f32],
    keep: f32,
    take: f32,
}

impl pulp::WithSimd for PolyakChunk<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let s = &self.s[..self.t.len()];
        for (t, s) in self.t.iter_mut().zip(s) {
            *t = *t * self.keep + *s * self.take;
        }
    }
}

fn flex(t: Tensor<3>) -> FlexTensor {
    t.try_into_primitive::<Flex>().expect("a tensor of burn's CPU backend (checked by `applies`)")
}

fn tensor(t: FlexTensor) -> Tensor<3> {
    Tensor::from_primitive::<Flex>(t)
}

/// `t`, contiguous (copied only where it is not).
fn readable(t: FlexTensor) -> FlexTensor {
    if t.as_slice::<f32>().is_some() { t } else { t.to_contiguous() }
}

fn values(t: &FlexTensor) -> &[f32] {
    t.as_slice::<f32>().expect("contiguous (`readable`)")
}

/// The tensor's elements, writable: its own buffer where it holds it alone, contiguous from the
/// start (a parameter does); a copy otherwise.
fn values_mut(t: &mut FlexTensor) -> &mut [f32] {
    if t.layout().contiguous_offsets().is_none_or(|(start, _)| start != 0) {
        *t = t.to_contiguous();
    }
    let n = t.layout().shape().num_elements();
    &mut t.storage_mut::<f32>()[..n]
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::optim::{AdamConfig, Optimizer};
    use burn::tensor::{Device, TensorData};

    use crate::nets::tensor_to_vec;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Values across many magnitudes, zeros and both signs, so rounding differences would show.
    fn random(shape: [usize; 3], rng: &mut ChaCha8Rng) -> Tensor<3> {
        let n = shape.iter().product();
        let values: Vec<f32> =
            (0..n)
                .map(|i| {
                    if i % 17 == 0 { 0.0 } else { rng.random_range(-1.0f32..1.0) * 10f32.powi(rng.random_range(-6..3)) }
                })
                .collect();
        Tensor::from_data(TensorData::new(values, shape), &Device::flex())
    }

    fn bits(t: &Tensor<3>) -> Vec<u32> {
        tensor_to_vec(t).1.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn adam_steps_are_burns_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // More elements than a chunk, and not a multiple of one.
        let shape = [2, 301, 113];
        let (betas, eps) = ((0.9, 0.999), 1e-8);
        let burn = AdamConfig::new().with_beta_1(betas.0).with_beta_2(betas.1).with_epsilon(eps).build();
        let (mut ours, mut theirs) = (random(shape, &mut rng), None);
        let mut reference = ours.clone();
        let mut moments = None;
        for time in 1..=4 {
            let grad = random(shape, &mut rng);
            let lr = 1e-4 * time as f64;
            let (p, state) = burn.step(lr, reference, grad.clone(), theirs);
            (reference, theirs) = (p, state);
            let (p, m, v) = adam(ours, &grad, moments, AdamStep::new(betas.0, betas.1, eps, time, lr));
            assert_eq!(bits(&p), bits(&reference), "parameters after step {time}");
            let state = &theirs.as_ref().unwrap().momentum;
            assert_eq!(state.time, time);
            assert_eq!(bits(&m), bits(&state.moment_1), "first moments after step {time}");
            assert_eq!(bits(&v), bits(&state.moment_2), "second moments after step {time}");
            (ours, moments) = (p, Some((m, v)));
        }
    }

    #[test]
    fn a_shared_parameter_is_copied_not_written() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let param = random([1, 40, 30], &mut rng);
        let (held, before) = (param.clone(), bits(&param));
        let grad = random([1, 40, 30], &mut rng);
        let (updated, _, _) = adam(param, &grad, None, AdamStep::new(0.9, 0.999, 1e-8, 1, 1e-3));
        assert_eq!(bits(&held), before, "the other holder's values");
        assert_ne!(bits(&updated), before);
    }

    #[test]
    fn polyak_is_burns_arithmetic() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (target, source) = (random([2, 257, 129], &mut rng), random([2, 257, 129], &mut rng));
        let tau = 0.005;
        let expected = target.clone().mul_scalar(1.0 - tau) + source.clone().mul_scalar(tau);
        let held = target.clone();
        assert_eq!(bits(&polyak(target, &source, tau)), bits(&expected));
        assert_ne!(bits(&held), bits(&expected), "the held copy keeps its values");
    }

    #[test]
    fn strided_gradients_are_read_in_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let param = random([1, 30, 40], &mut rng);
        let grad = random([1, 40, 30], &mut rng).swap_dims(1, 2);
        let step = AdamStep::new(0.9, 0.999, 1e-8, 1, 1e-3);
        let (strided, _, _) = adam(param.clone(), &grad, None, step);
        let contiguous = Tensor::from_data(grad.to_data(), &Device::flex());
        let (expected, _, _) = adam(param, &contiguous, None, step);
        assert_eq!(bits(&strided), bits(&expected));
    }
}

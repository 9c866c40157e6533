//! Multilayer perceptrons as stable-baselines3 builds them (Linear layers with ReLU between,
//! PyTorch's default initialisation), held as an *ensemble*: `k` networks of one shape stored as
//! rank-3 tensors `[k, in, out]`: the twin critics' targets run as one batched matrix product per
//! layer, and the update takes each member's slices as its own graph.
//!
//! An ensemble may read a set first ([`SetEncoder`], Deep Sets, Zaheer et al. 2017): one MLP `φ`
//! applied to every slot of the set, its outputs summed over the slots present, the sum taking
//! the set's place in front of the rest of the input. A sum is the same for the slots in any
//! order and takes any number of them.

use burn::tensor::{Device, IndexingUpdateOp, Int, Tensor, TensorData, activation::relu};
use rand::Rng;

use crate::{MatmulPrecision, bf16, fused};

/// The set at the front of an ensemble's input: `slots` presence flags (1 or 0), then `slots`
/// elements of `element` values each, read by one MLP of widths `widths` (ReLU after every layer)
/// whose outputs are summed over the present slots.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SetEncoder {
    /// Slots in the input.
    pub slots: usize,
    /// Values of one element.
    pub element: usize,
    /// Widths of the encoder's layers; the last is the pooled width.
    pub widths: Vec<usize>,
}

impl SetEncoder {
    /// Values of the input the encoder reads.
    pub fn input_dim(&self) -> usize {
        self.slots * (1 + self.element)
    }

    /// Width of what it gives the layers after it.
    pub fn output_dim(&self) -> usize {
        self.widths.last().copied().unwrap_or(0)
    }

    /// The encoder's layer sizes, its input first.
    fn sizes(&self) -> Vec<usize> {
        std::iter::once(self.element).chain(self.widths.iter().copied()).collect()
    }
}

/// `k` networks of one shape. Parameters are `[w₀, b₀, w₁, b₁, …]` with `w: [k, in, out]` and
/// `b: [k, 1, out]`, on a device without autodiff (the update makes its own graph leaves).
#[derive(Clone, Debug)]
pub struct Ensemble {
    /// Layer widths, input first and output last.
    pub sizes: Vec<usize>,
    /// Number of member networks.
    pub members: usize,
    /// Whether the output goes through `tanh` (the actor's bounded action).
    pub tanh_output: bool,
    /// The parameters, two tensors a layer.
    pub params: Vec<Tensor<3>>,
    /// Precision of the layers' matrix products.
    pub precision: MatmulPrecision,
    /// The set encoder in front, when the input starts with a set; its parameters come first.
    pub set: Option<SetEncoder>,
}

impl Ensemble {
    /// Networks initialised as `torch.nn.Linear`: weights and biases `U(±1/√fan_in)`, with f32
    /// products ([`Self::with_precision`] changes that).
    pub fn new(members: usize, sizes: &[usize], tanh_output: bool, rng: &mut impl Rng, device: &Device) -> Self {
        let params = Self::layers(members, sizes, rng, device);
        Self { sizes: sizes.to_vec(), members, tanh_output, params, precision: MatmulPrecision::F32, set: None }
    }

    /// Networks reading `set` first ([`SetEncoder`]): `sizes` are the layers after it, whose input
    /// is the encoder's output and then the input past the set. The encoder is initialised first,
    /// as `torch.nn.Linear` too.
    pub fn with_set(
        members: usize,
        set: SetEncoder,
        sizes: &[usize],
        tanh_output: bool,
        rng: &mut impl Rng,
        device: &Device,
    ) -> Self {
        let mut params = Self::layers(members, &set.sizes(), rng, device);
        params.extend(Self::layers(members, sizes, rng, device));
        Self { sizes: sizes.to_vec(), members, tanh_output, params, precision: MatmulPrecision::F32, set: Some(set) }
    }

    /// Values of one input row.
    pub fn input_dim(&self) -> usize {
        match &self.set {
            None => self.sizes[0],
            Some(set) => set.input_dim() + self.sizes[0] - set.output_dim(),
        }
    }

    fn layers(members: usize, sizes: &[usize], rng: &mut impl Rng, device: &Device) -> Vec<Tensor<3>> {
        let mut params = Vec::with_capacity(2 * (sizes.len() - 1));
        for pair in sizes.windows(2) {
            let (fan_in, fan_out) = (pair[0], pair[1]);
            let bound = 1.0 / (fan_in as f32).sqrt();
            let mut draw = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-bound..bound)).collect() };
            let w = draw(members * fan_in * fan_out);
            let b = draw(members * fan_out);
            params.push(Tensor::from_data(TensorData::new(w, [members, fan_in, fan_out]), device));
            params.push(Tensor::from_data(TensorData::new(b, [members, 1, fan_out]), device));
        }
        params
    }

    /// These networks with products in `precision`.
    pub fn with_precision(self, precision: MatmulPrecision) -> Self {
        Self { precision, ..self }
    }

    /// The forward pass of every member: `x` is `[k or 1, batch, in]` (1 broadcasts to all
    /// members), the result `[k, batch, out]`. `params` may be this ensemble's own tensors, graph
    /// leaves made from them, or one member's slices ([`Self::member`]).
    pub fn forward(&self, params: &[Tensor<3>], x: Tensor<3>) -> Tensor<3> {
        let (h, params) = match &self.set {
            None => (x, params),
            Some(set) => {
                let (encoder, rest) = params.split_at(2 * set.widths.len());
                (self.encode(set, encoder, x), rest)
            }
        };
        let h = self.layers_forward(params, h, false);
        if self.tanh_output { h.tanh() } else { h }
    }

    /// Linear layers, ReLU between them (and after the last with `relu_last`).
    fn layers_forward(&self, params: &[Tensor<3>], x: Tensor<3>, relu_last: bool) -> Tensor<3> {
        let layers = params.len() / 2;
        let mut h = x;
        for (l, wb) in params.chunks(2).enumerate() {
            let product = match self.precision {
                MatmulPrecision::F32 => h.matmul(wb[0].clone()),
                MatmulPrecision::Bf16 => bf16::matmul(h, wb[0].clone()),
            };
            h = product + wb[1].clone();
            if relu_last || l + 1 < layers {
                h = relu(h);
            }
        }
        h
    }

    /// The set's sum `Σₖ flagₖ · φ(elementₖ)` in front of the input past the set. Only the present
    /// slots go through `φ` (gathered by their flags, their outputs added into their rows): a
    /// structure's few placed parts cost what they are, not what the 32 slots would.
    fn encode(&self, set: &SetEncoder, encoder: &[Tensor<3>], x: Tensor<3>) -> Tensor<3> {
        let [m, batch, dim] = x.dims();
        let (slots, element) = (set.slots, set.element);
        let device = x.device();
        let rest = x.clone().narrow(2, set.input_dim(), dim - set.input_dim());
        let members = encoder[0].dims()[0].max(m);
        let width = set.output_dim();
        // Inputs shared by every member (`m` = 1) are gathered once; per-member inputs are summed
        // densely, each slot weighed by its flag.
        let pooled = if m == 1 {
            let flags = tensor_to_vec(&x.clone().narrow(2, 0, slots)).1;
            let present: Vec<usize> = (0..batch * slots).filter(|&i| flags[i] != 0.0).collect();
            let scale: Vec<f32> = present.iter().map(|&i| flags[i]).collect();
            let rows: Vec<i64> = present.iter().map(|&i| (i / slots) as i64).collect();
            let pooled = Tensor::<3>::zeros([members, batch, width], &device);
            if present.is_empty() {
                pooled
            } else {
                let n = present.len();
                let index = |v: Vec<i64>| Tensor::<1, Int>::from_data(TensorData::new(v, [n]), &device);
                let elements = x.narrow(2, slots, slots * element).reshape([1, batch * slots, element]);
                let gathered = elements.select(1, index(present.iter().map(|&i| i as i64).collect()));
                let weights = Tensor::<3>::from_data(TensorData::new(scale, [1, n, 1]), &device);
                let encoded = self.layers_forward(encoder, gathered, true).mul(weights);
                pooled.select_assign(1, index(rows), encoded, IndexingUpdateOp::Add)
            }
        } else {
            let flags = x.clone().narrow(2, 0, slots).reshape([m, batch * slots, 1]);
            let elements = x.narrow(2, slots, slots * element).reshape([m, batch * slots, element]);
            let encoded = self.layers_forward(encoder, elements, true).mul(flags);
            encoded.reshape([members, batch, slots, width]).sum_dim(2).reshape([members, batch, width])
        };
        let rest = if m == members { rest } else { rest.expand([members, batch, dim - set.input_dim()]) };
        Tensor::cat(vec![pooled, rest], 2)
    }

    /// This ensemble's forward pass with its own parameters.
    pub fn apply(&self, x: Tensor<3>) -> Tensor<3> {
        self.forward(&self.params, x)
    }

    /// One member's parameters (`[1, in, out]` slices) from `params`.
    pub fn member(params: &[Tensor<3>], i: usize) -> Vec<Tensor<3>> {
        params.iter().map(|p| p.clone().narrow(0, i, 1)).collect()
    }

    /// Polyak averaging as SB3's `polyak_update`: `target ← (1 − τ)·target + τ·source`, in one
    /// pass on the CPU (`fused::polyak`, the same arithmetic as burn's).
    pub fn polyak_towards(&mut self, source: &Self, tau: f64) {
        // Taking the tensors out lets them be updated in place.
        let targets = std::mem::take(&mut self.params);
        self.params = targets
            .into_iter()
            .zip(&source.params)
            .map(|(t, s)| {
                if fused::applies(&t) && fused::applies(s) {
                    fused::polyak(t, s, tau)
                } else {
                    t.mul_scalar(1.0 - tau) + s.clone().mul_scalar(tau)
                }
            })
            .collect();
    }

    /// Number of trainable values.
    pub fn parameter_count(&self) -> usize {
        self.params.iter().map(|p| p.shape().num_elements()).sum()
    }

    /// Every parameter copied out as `(shape, values)`, in order.
    pub fn to_vecs(&self) -> Vec<([usize; 3], Vec<f32>)> {
        self.params.iter().map(tensor_to_vec).collect()
    }
}

/// A tensor's shape and values, read back to the host.
pub fn tensor_to_vec(t: &Tensor<3>) -> ([usize; 3], Vec<f32>) {
    let data = t.to_data();
    let dims = t.dims();
    (dims, data.try_into_vec::<f32>().expect("parameters are f32"))
}

/// A `[d0, d1, d2]` tensor from host values.
pub fn tensor_from(values: Vec<f32>, shape: [usize; 3], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn members_compute_what_separate_networks_compute() {
        let device = Device::flex();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let twin = Ensemble::new(2, &[5, 7, 3], false, &mut rng, &device);
        let x = tensor_from((0..20).map(|i| (i as f32 * 0.37).sin()).collect(), [1, 4, 5], &device);
        let both = tensor_to_vec(&twin.apply(x.clone())).1;
        for i in 0..2 {
            let alone = twin.forward(&Ensemble::member(&twin.params, i), x.clone());
            let alone = tensor_to_vec(&alone).1;
            assert_eq!(&both[i * 12..(i + 1) * 12], &alone[..]);
        }
        // By hand for one output of member 1: relu(x·W₀ + b₀)·W₁ + b₁.
        let p = twin.to_vecs();
        let xv = tensor_to_vec(&x).1;
        let (w0, b0, w1, b1) = (&p[0].1[35..], &p[1].1[7..], &p[2].1[21..], &p[3].1[3..]);
        let hidden: Vec<f32> =
            (0..7).map(|j| ((0..5).map(|i| xv[i] * w0[i * 7 + j]).sum::<f32>() + b0[j]).max(0.0)).collect();
        let out0 = (0..7).map(|j| hidden[j] * w1[j * 3]).sum::<f32>() + b1[0];
        assert!((both[12] - out0).abs() < 1e-5, "{} vs {out0}", both[12]);
    }

    #[test]
    fn initialisation_follows_pytorch_bounds_and_the_seed() {
        let device = Device::flex();
        let a = Ensemble::new(1, &[16, 8, 2], true, &mut ChaCha8Rng::seed_from_u64(1), &device);
        let b = Ensemble::new(1, &[16, 8, 2], true, &mut ChaCha8Rng::seed_from_u64(1), &device);
        let c = Ensemble::new(1, &[16, 8, 2], true, &mut ChaCha8Rng::seed_from_u64(2), &device);
        assert_eq!(a.to_vecs(), b.to_vecs());
        assert_ne!(a.to_vecs(), c.to_vecs());
        let p = a.to_vecs();
        assert!(p[0].1.iter().chain(&p[1].1).all(|v| v.abs() <= 0.25));
        assert!(p[0].1.iter().any(|v| v.abs() > 0.2), "weights fill their bound");
        assert!(p[2].1.iter().all(|v| v.abs() <= 1.0 / 8f32.sqrt()));
        assert_eq!(a.parameter_count(), 16 * 8 + 8 + 8 * 2 + 2);
    }

    /// A row of a set encoder's input: `present` of `slots` slots filled from `values`, in `order`.
    fn set_row(slots: usize, element: usize, present: usize, order: &[usize], rest: &[f32]) -> Vec<f32> {
        let value = |k: usize, i: usize| ((k * 7 + i * 3) as f32 * 0.37).sin();
        let mut flags = vec![0.0; slots];
        let mut elements = vec![0.0; slots * element];
        for (slot, &k) in order.iter().enumerate().take(present) {
            flags[slot] = 1.0;
            for i in 0..element {
                elements[slot * element + i] = value(k, i);
            }
        }
        [flags, elements, rest.to_vec()].concat()
    }

    #[test]
    fn a_set_encoder_reads_any_number_of_slots_in_any_order_and_ignores_absent_ones() {
        let device = Device::flex();
        let set = SetEncoder { slots: 32, element: 5, widths: vec![8, 6] };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let critics = Ensemble::with_set(2, set.clone(), &[6 + 3, 7, 1], false, &mut rng, &device);
        assert_eq!(critics.input_dim(), 32 * 6 + 3);
        assert_eq!(critics.params.len(), 4 + 4, "the encoder's two layers, then the critics'");
        let rest = [0.3, -0.2, 0.9];
        let run = |row: Vec<f32>| tensor_to_vec(&critics.apply(tensor_from(row, [1, 1, 32 * 6 + 3], &device))).1;
        let order: Vec<usize> = (0..32).collect();
        let mut reversed = order.clone();
        reversed.reverse();
        for present in [0, 1, 2, 7, 30, 32] {
            let a = run(set_row(32, 5, present, &order, &rest));
            // The same parts in other slots: the reversed order puts them at the back.
            let mut shuffled: Vec<usize> = order[..present].iter().rev().copied().collect();
            shuffled.extend(&reversed[..32 - present]);
            let b = run(set_row(32, 5, present, &shuffled, &rest));
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-5 * x.abs().max(1.0), "{present} parts: {a:?} vs {b:?}");
            }
            assert!(a.iter().all(|v| v.is_finite()));
        }
        // What an absent slot holds does not count; a present one does.
        let base = set_row(32, 5, 3, &order, &rest);
        let mut junk = base.clone();
        junk[32 + 10 * 5] = 9.0; // slot 10's first value, its flag 0
        assert_eq!(run(base.clone()), run(junk));
        let mut moved = base.clone();
        moved[32 + 1] += 0.5; // slot 0's second value, present
        assert_ne!(run(base), run(moved));
    }

    #[test]
    fn gathering_the_present_slots_computes_the_dense_sum_and_its_gradients() {
        let device = Device::flex();
        let set = SetEncoder { slots: 6, element: 4, widths: vec![5, 3] };
        let critics = Ensemble::with_set(2, set, &[3 + 2, 4, 1], false, &mut ChaCha8Rng::seed_from_u64(8), &device);
        let order: Vec<usize> = (0..6).collect();
        let rows: Vec<f32> = [0, 2, 6].iter().flat_map(|&p| set_row(6, 4, p, &order, &[0.4, -0.1])).collect();
        let width = 6 * 5 + 2;
        let shared = tensor_from(rows.clone(), [1, 3, width], &device);
        let per_member = tensor_from([rows.clone(), rows].concat(), [2, 3, width], &device);
        // Values and gradients of Σ Q over both members, gathered (shared input) and dense.
        let run = |x: Tensor<3>| {
            let leaves: Vec<Tensor<3>> = critics.params.iter().map(|p| p.clone().autodiff().require_grad()).collect();
            let q = critics.forward(&leaves, x.autodiff());
            let value = tensor_to_vec(&q.clone().inner()).1;
            let grads = q.sum().backward();
            let g: Vec<Vec<f32>> = leaves.iter().map(|l| tensor_to_vec(&l.grad(&grads).unwrap()).1).collect();
            (value, g)
        };
        let (gathered, dense) = (run(shared), run(per_member));
        for (a, b) in gathered.0.iter().zip(&dense.0).chain(gathered.1.iter().flatten().zip(dense.1.iter().flatten())) {
            assert!((a - b).abs() <= 1e-5 * a.abs().max(1.0), "{a} vs {b}");
        }
        assert!(gathered.1[0].iter().any(|g| *g != 0.0), "the encoder's first layer learns");
    }

    #[test]
    fn polyak_moves_targets_by_tau() {
        let device = Device::flex();
        let mut target = Ensemble::new(1, &[2, 2], false, &mut ChaCha8Rng::seed_from_u64(1), &device);
        let source = Ensemble::new(1, &[2, 2], false, &mut ChaCha8Rng::seed_from_u64(2), &device);
        let (t0, s) = (target.to_vecs(), source.to_vecs());
        target.polyak_towards(&source, 0.25);
        for ((t1, t0), s) in target.to_vecs().iter().zip(&t0).zip(&s) {
            for ((a, b), c) in t1.1.iter().zip(&t0.1).zip(&s.1) {
                assert!((a - (0.75 * b + 0.25 * c)).abs() < 1e-6);
            }
        }
    }
}

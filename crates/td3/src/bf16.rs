//! Matrix products in bf16 on the CPU's bf16 dot-product instructions (AVX512-BF16), with f32
//! sums, for the networks' batch products; differentiable through burn's autodiff.
//!
//! Each operand is rounded to bf16 (round to nearest even) as it is packed, and `vdpbf16ps`
//! multiplies pairs along the inner dimension and adds them into f32 sums (PyTorch's bf16 autocast
//! also rounds the result to bf16; here it stays f32). On Zen 4 these products run 1.5–1.7× as
//! fast as gemm's f32 kernels, packing included (`mason bench td3` times both, and the gradient
//! steps). Written here: neither gemm nor burn's CPU backend multiplies in bf16 (burn-flex widens
//! bf16 to f32 and calls gemm's f32 kernel), and no other Rust crate offers a CPU bf16 product.
//!
//! Only products of at least [`MIN_DIM`] along each dimension take this path; the rest (acting on a
//! few environments, the one-output critic layer) stay f32, where packing would cost more than it
//! saves.

use burn::backend::autodiff::NodeId;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind, binary};
use burn::backend::ops::FloatTensorOps;
use burn::backend::{Autodiff, Flex};
use burn::tensor::{DType, Device, Tensor, TensorData};
use burn_flex::FlexTensor;

/// Products smaller than this along any dimension stay in f32.
pub const MIN_DIM: usize = 16;

/// Whether this CPU has the instructions (checked at run time; the binary runs on any x86-64).
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512bf16")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512vl")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `lhs · rhs` for `[b or 1, m, k] · [b or 1, k, n]` (a size-1 first dimension broadcasts), in bf16
/// where the product is large enough and both are f32 tensors of burn's CPU backend on a CPU with
/// [`available`] instructions, burn's f32 product otherwise. Autodiff tensors get a graph node whose
/// backward products are bf16 too.
pub fn matmul(lhs: Tensor<3>, rhs: Tensor<3>) -> Tensor<3> {
    let ([_, m, k], [_, _, n]) = (lhs.dims(), rhs.dims());
    let flex_f32 = |t: &Tensor<3>| t.device().inner() == Device::flex() && t.dtype() == DType::F32;
    if !large_enough(m, k, n) || !flex_f32(&lhs) || !flex_f32(&rhs) || !available() {
        return lhs.matmul(rhs);
    }
    if lhs.is_autodiff() || rhs.is_autodiff() {
        let into = |t: Tensor<3>| t.autodiff().try_into_primitive::<Autodiff<Flex>>().expect("an autodiff flex tensor");
        Tensor::from_primitive::<Autodiff<Flex>>(tracked_matmul(into(lhs), into(rhs)))
    } else {
        let into = |t: Tensor<3>| t.try_into_primitive::<Flex>().expect("a flex tensor");
        Tensor::from_primitive::<Flex>(flex_matmul(into(lhs), into(rhs)))
    }
}

type AutodiffFlexTensor = burn::backend::tensor::FloatTensor<Autodiff<Flex>>;

/// The product as a node of burn's autodiff graph, following burn's own `float_matmul`.
fn tracked_matmul(lhs: AutodiffFlexTensor, rhs: AutodiffFlexTensor) -> AutodiffFlexTensor {
    let (lhs_tracked, rhs_tracked) = (lhs.is_tracked(), rhs.is_tracked());
    let batches = (batch_of(lhs.primitive()), batch_of(rhs.primitive()));
    match Bf16Matmul.prepare::<NoCheckpointing>([lhs.node(), rhs.node()]).compute_bound().stateful() {
        OpsKind::Tracked(mut prep) => {
            // Each side's gradient needs the other side's value.
            let lhs_state = rhs_tracked.then(|| prep.checkpoint(&lhs));
            let rhs_state = lhs_tracked.then(|| prep.checkpoint(&rhs));
            let out = flex_matmul(lhs.primitive().clone(), rhs.primitive().clone());
            prep.finish((lhs_state, rhs_state, batches), out)
        }
        OpsKind::UnTracked(prep) => prep.finish(flex_matmul(lhs.into_primitive(), rhs.into_primitive())),
    }
}

#[derive(Debug)]
struct Bf16Matmul;

impl Backward<Flex, 2> for Bf16Matmul {
    /// The operands' nodes where the other side needs them, and their first dimensions.
    type State = (Option<NodeId>, Option<NodeId>, (usize, usize));

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, checkpointer: &mut Checkpointer) {
        let (lhs, rhs, (lhs_batch, rhs_batch)) = ops.state;
        let lhs = lhs.map(|id| checkpointer.retrieve_node_output::<FlexTensor>(id));
        let rhs = rhs.map(|id| checkpointer.retrieve_node_output::<FlexTensor>(id));
        // A broadcast operand's gradient sums over the batch it was broadcast to.
        let fold =
            |g: FlexTensor, batch: usize| if batch == 1 && batch_of(&g) > 1 { Flex::float_sum_dim(g, 0) } else { g };
        binary::<Flex, _, _>(
            ops.parents,
            ops.node,
            grads,
            |grad| fold(product(grad, Flex::float_transpose(rhs.expect("rhs kept for lhs's gradient"))), lhs_batch),
            |grad| fold(product(Flex::float_transpose(lhs.expect("lhs kept for rhs's gradient")), grad), rhs_batch),
        );
    }
}

/// A backward product: bf16 where it is large enough, like the forward one.
fn product(lhs: FlexTensor, rhs: FlexTensor) -> FlexTensor {
    let (l, r) = (lhs.layout().shape(), rhs.layout().shape());
    if large_enough(l[1], l[2], r[2]) { flex_matmul(lhs, rhs) } else { Flex::float_matmul(lhs, rhs) }
}

/// Whether an `m × k` by `k × n` product takes the bf16 path: at least [`MIN_DIM`] each way.
fn large_enough(m: usize, k: usize, n: usize) -> bool {
    m.min(k).min(n) >= MIN_DIM
}

fn batch_of(t: &FlexTensor) -> usize {
    t.layout().shape()[0]
}

/// A matrix of a flex tensor: element `(i, j)` at `data[i·rs + j·cs]`.
#[derive(Clone, Copy)]
struct View<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    rs: usize,
    cs: usize,
}

/// `[b or 1, m, k] · [b or 1, k, n]` in bf16 with f32 sums, into a new contiguous tensor. The
/// operands are read in place, transposed views included.
fn flex_matmul(lhs: FlexTensor, rhs: FlexTensor) -> FlexTensor {
    let (lhs, rhs) = (non_negative(lhs), non_negative(rhs));
    let ([lb, m, k], [rb, k2, n]) = (dims(&lhs), dims(&rhs));
    assert_eq!(k, k2, "bf16 matmul: inner dimensions {k} and {k2} differ");
    assert!(lb == rb || lb == 1 || rb == 1, "bf16 matmul: batches {lb} and {rb} do not broadcast");
    let (ls, rs) = (strides(&lhs), strides(&rhs));
    let (ld, rd) =
        (&lhs.storage::<f32>()[lhs.layout().start_offset()..], &rhs.storage::<f32>()[rhs.layout().start_offset()..]);
    let batch = lb.max(rb);
    let mut out = vec![0.0f32; batch * m * n];
    let (mut pa, mut pb) = (Vec::new(), Vec::new());
    for (i, c) in out.chunks_mut(m * n).enumerate() {
        // A broadcast operand is packed once for the whole batch.
        if i == 0 || lb > 1 {
            let a = View { data: &ld[if lb == 1 { 0 } else { i * ls[0] }..], rows: m, cols: k, rs: ls[1], cs: ls[2] };
            kernel::pack_a(a, &mut pa);
        }
        if i == 0 || rb > 1 {
            let b = View { data: &rd[if rb == 1 { 0 } else { i * rs[0] }..], rows: k, cols: n, rs: rs[1], cs: rs[2] };
            kernel::pack_b(b, &mut pb);
        }
        kernel::multiply(&pa, &pb, m, n, k, c);
    }
    FlexTensor::from_data(TensorData::new(out, [batch, m, n]))
}

/// `t`, copied to contiguous where a stride is negative (a flipped view).
fn non_negative(t: FlexTensor) -> FlexTensor {
    if t.layout().strides().iter().any(|s| *s < 0) { t.to_contiguous() } else { t }
}

fn dims(t: &FlexTensor) -> [usize; 3] {
    let s = t.layout().shape();
    [s[0], s[1], s[2]]
}

fn strides(t: &FlexTensor) -> [usize; 3] {
    let s = t.layout().strides();
    [s[0] as usize, s[1] as usize, s[2] as usize]
}

/// The packing and the register-blocked product.
///
/// The workspace's only `unsafe` code: std offers the bf16 dot product, vector loads and masked
/// stores only as intrinsics behind `#[target_feature]`, which safe code cannot call, and neither
/// pulp nor any other crate wraps `vdpbf16ps`. Every unsafe call is reached only after
/// [`super::available`] found the features, and its memory accesses are bounds-checked first.
#[allow(unsafe_code)]
mod kernel {
    use super::View;
    use rayon::prelude::*;

    /// Rows of a packed panel of the left operand.
    pub const MR: usize = 8;
    /// Columns of a packed panel of the right operand: two vectors of 16 sums.
    pub const NR: usize = 32;
    /// Multiply-adds below which a product runs on one thread.
    const PARALLEL_FROM: usize = 1 << 20;

    /// bf16 of `x`, rounded to nearest even, in the high half of a u32 (a NaN stays a NaN).
    #[inline(always)]
    fn rne_high(x: f32) -> u32 {
        let b = x.to_bits();
        let rounded = b.wrapping_add(0x7FFF + ((b >> 16) & 1));
        let nan = (b & 0x7FFF_FFFF) > 0x7F80_0000;
        (if nan { b | 0x0040_0000 } else { rounded }) & 0xFFFF_0000
    }

    /// Two bf16 in one u32, `lo` (the first along the inner dimension) in the low half: the
    /// operand layout of `vdpbf16ps`.
    #[inline(always)]
    pub fn pair(lo: f32, hi: f32) -> u32 {
        rne_high(hi) | (rne_high(lo) >> 16)
    }

    /// Pairs along a line of `len` values `step` apart: `out[i] = pair(x[2i], x[2i + 1])`, the
    /// last one padded with zero. Compiled for AVX-512, as [`pairs_across`]: 16 pairs at a time.
    #[cfg_attr(target_arch = "x86_64", target_feature(enable = "avx2,fma,avx512f,avx512bw,avx512vl"))]
    fn pairs_along(data: &[f32], start: usize, step: usize, len: usize, out: &mut [u32]) {
        let whole = len / 2;
        if step == 1 {
            for (o, p) in out.iter_mut().zip(data[start..start + 2 * whole].chunks_exact(2)) {
                *o = pair(p[0], p[1]);
            }
        } else {
            for (i, o) in out[..whole].iter_mut().enumerate() {
                *o = pair(data[start + 2 * i * step], data[start + (2 * i + 1) * step]);
            }
        }
        if len % 2 == 1 {
            out[whole] = pair(data[start + (len - 1) * step], 0.0);
        }
    }

    /// Pairs across two lines (the second absent: zero): `out[i] = pair(x0[i], x1[i])`.
    #[cfg_attr(target_arch = "x86_64", target_feature(enable = "avx2,fma,avx512f,avx512bw,avx512vl"))]
    fn pairs_across(data: &[f32], start0: usize, start1: Option<usize>, step: usize, len: usize, out: &mut [u32]) {
        match start1 {
            Some(s1) if step == 1 => {
                let (l0, l1) = (&data[start0..start0 + len], &data[s1..s1 + len]);
                for ((o, a), b) in out.iter_mut().zip(l0).zip(l1) {
                    *o = pair(*a, *b);
                }
            }
            Some(s1) => {
                for (i, o) in out[..len].iter_mut().enumerate() {
                    *o = pair(data[start0 + i * step], data[s1 + i * step]);
                }
            }
            None => {
                for (i, o) in out[..len].iter_mut().enumerate() {
                    *o = pair(data[start0 + i * step], 0.0);
                }
            }
        }
    }

    /// Packs a matrix into panels of `width` lines across (rows of the left operand, columns of
    /// the right): panel `p` holds, for each pair `kp` along the inner dimension, one u32 per line,
    /// zero past the matrix. `line_step`: from one line to the next; `inner_step`: along the inner
    /// dimension; `lines`, `inner`: their counts.
    fn pack(
        data: &[f32],
        lines: usize,
        inner: usize,
        line_step: usize,
        inner_step: usize,
        width: usize,
        out: &mut Vec<u32>,
    ) {
        let kp = inner.div_ceil(2);
        out.clear();
        out.resize(lines.div_ceil(width) * kp * width, 0);
        // `line`: one line's pairs, a buffer per thread.
        let pack_panel = |line: &mut Vec<u32>, (p, panel): (usize, &mut [u32])| {
            let first = p * width;
            let count = (lines - first).min(width);
            line.resize(kp.max(width), 0);
            let line = &mut line[..];
            if line_step < inner_step {
                // Lines run along memory: each couple along the inner dimension gives one
                // vector of pairs across the panel.
                for k in 0..kp {
                    let second = (2 * k + 1 < inner).then(|| (2 * k + 1) * inner_step + first * line_step);
                    // SAFETY: `available()` found the features.
                    unsafe {
                        pairs_across(data, 2 * k * inner_step + first * line_step, second, line_step, count, line)
                    };
                    panel[k * width..k * width + count].copy_from_slice(&line[..count]);
                }
            } else {
                for l in 0..count {
                    // SAFETY: as above.
                    unsafe { pairs_along(data, (first + l) * line_step, inner_step, inner, line) };
                    for (k, v) in line[..kp].iter().enumerate() {
                        panel[k * width + l] = *v;
                    }
                }
            }
        };
        if lines * inner >= PARALLEL_FROM / 64 {
            out.par_chunks_mut(kp * width).enumerate().for_each_init(Vec::new, pack_panel);
        } else {
            let mut line = Vec::new();
            out.chunks_mut(kp * width).enumerate().for_each(|panel| pack_panel(&mut line, panel));
        }
    }

    /// Packs the left operand (`m × k`) into panels of [`MR`] rows.
    pub fn pack_a(a: View, out: &mut Vec<u32>) {
        pack(a.data, a.rows, a.cols, a.rs, a.cs, MR, out);
    }

    /// Packs the right operand (`k × n`) into panels of [`NR`] columns.
    pub fn pack_b(b: View, out: &mut Vec<u32>) {
        pack(b.data, b.cols, b.rows, b.cs, b.rs, NR, out);
    }

    /// `c` (`m × n`, row-major) = packed A · packed B, rows of panels in parallel.
    pub fn multiply(pa: &[u32], pb: &[u32], m: usize, n: usize, k: usize, c: &mut [f32]) {
        let kp = k.div_ceil(2);
        let rows = |(p, c): (usize, &mut [f32])| {
            let a = &pa[p * kp * MR..(p + 1) * kp * MR];
            let count = c.len() / n;
            for q in 0..n.div_ceil(NR) {
                let b = &pb[q * kp * NR..(q + 1) * kp * NR];
                let cols = (n - q * NR).min(NR);
                // SAFETY: `available()` holds wherever a product reaches the kernel; the panels hold
                // `kp` pairs each, and the tile lies inside `c`.
                unsafe { tile(a, b, kp, &mut c[q * NR..], n, count, cols) };
            }
        };
        if m * n * k >= PARALLEL_FROM {
            c.par_chunks_mut(MR * n).enumerate().for_each(rows);
        } else {
            c.chunks_mut(MR * n).enumerate().for_each(rows);
        }
    }

    /// One `MR × NR` tile of sums over the whole inner dimension, stored to its `rows × cols` part.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512bf16")]
    unsafe fn tile(a: &[u32], b: &[u32], kp: usize, c: &mut [f32], ldc: usize, rows: usize, cols: usize) {
        use std::arch::x86_64::*;
        assert!(a.len() >= kp * MR && b.len() >= kp * NR && c.len() >= (rows - 1) * ldc + cols);
        // SAFETY: the loads stay inside the panels and the masked stores inside the tile (checked above).
        unsafe {
            let (ap, bp) = (a.as_ptr(), b.as_ptr());
            let mut acc = [[_mm512_setzero_ps(); 2]; MR];
            for k in 0..kp {
                let b0: __m512bh = std::mem::transmute(_mm512_loadu_si512(bp.add(k * NR).cast()));
                let b1: __m512bh = std::mem::transmute(_mm512_loadu_si512(bp.add(k * NR + 16).cast()));
                for (r, acc) in acc.iter_mut().enumerate() {
                    let a: __m512bh = std::mem::transmute(_mm512_set1_epi32(*ap.add(k * MR + r) as i32));
                    acc[0] = _mm512_dpbf16_ps(acc[0], a, b0);
                    acc[1] = _mm512_dpbf16_ps(acc[1], a, b1);
                }
            }
            let mask = |from: usize| -> __mmask16 { ((1u32 << cols.saturating_sub(from).min(16)) - 1) as u16 };
            let (m0, m1) = (mask(0), mask(16));
            for (r, acc) in acc.iter().enumerate().take(rows) {
                let row = c.as_mut_ptr().add(r * ldc);
                _mm512_mask_storeu_ps(row, m0, acc[0]);
                _mm512_mask_storeu_ps(row.add(16), m1, acc[1]);
            }
        }
    }

    #[cfg(not(target_arch = "x86_64"))]
    unsafe fn tile(_: &[u32], _: &[u32], _: usize, _: &mut [f32], _: usize, _: usize, _: usize) {
        unreachable!("bf16 products need x86-64 (`available()` is false elsewhere)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::{tensor_from, tensor_to_vec};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(shape: [usize; 3], rng: &mut ChaCha8Rng) -> Tensor<3> {
        let values = (0..shape.iter().product()).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        tensor_from(values, shape, &Device::flex())
    }

    /// The bf16 value `x` rounds to.
    fn to_bf16(x: f32) -> f64 {
        f64::from(f32::from_bits(kernel::pair(x, 0.0) << 16))
    }

    /// `Σ bf16(a)·bf16(b)` in f64 and `Σ |bf16(a)·bf16(b)|` for each output.
    fn reference(a: &Tensor<3>, b: &Tensor<3>) -> (Vec<f64>, Vec<f64>) {
        let ([ab, m, k], [bb, _, n]) = (a.dims(), b.dims());
        let (av, bv) = (tensor_to_vec(a).1, tensor_to_vec(b).1);
        let (mut sum, mut abs) = (vec![], vec![]);
        for i in 0..ab.max(bb) {
            let (ai, bi) = (if ab == 1 { 0 } else { i }, if bb == 1 { 0 } else { i });
            for r in 0..m {
                for c in 0..n {
                    let terms = (0..k).map(|j| to_bf16(av[(ai * m + r) * k + j]) * to_bf16(bv[(bi * k + j) * n + c]));
                    let (s, t) = terms.fold((0.0, 0.0), |(s, t), x| (s + x, t + x.abs()));
                    sum.push(s);
                    abs.push(t);
                }
            }
        }
        (sum, abs)
    }

    #[test]
    fn rounding_is_to_nearest_even_and_keeps_nan_and_infinity() {
        // 1 + 2⁻⁸ lies halfway between 1 and 1 + 2⁻⁷: the even one, 1, wins; 1 + 3·2⁻⁸ goes up.
        assert_eq!(kernel::pair(1.0 + 2f32.powi(-8), 0.0), 0x3F80);
        assert_eq!(kernel::pair(1.0 + 3.0 * 2f32.powi(-8), 0.0), 0x3F82);
        assert_eq!(kernel::pair(1.0 + 2f32.powi(-8) + 2f32.powi(-20), 0.0), 0x3F81, "past halfway goes up");
        // The first of a pair in the low half, the second in the high half.
        assert_eq!(kernel::pair(1.0, -2.0), 0xC000_3F80);
        assert!(f32::from_bits(kernel::pair(f32::NAN, 0.0) << 16).is_nan());
        assert_eq!(f32::from_bits(kernel::pair(f32::NEG_INFINITY, 0.0) << 16), f32::NEG_INFINITY);
    }

    #[test]
    fn products_are_sums_of_bf16_products() {
        if !available() {
            eprintln!("no AVX512-BF16 on this CPU: the bf16 kernel is not exercised");
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        // Partial panels both ways, odd inner sizes, and broadcasting either side.
        for (lb, rb, m, k, n) in [(1, 1, 37, 45, 70), (1, 2, 64, 33, 17), (2, 1, 260, 401, 300), (2, 2, 16, 16, 16)] {
            let (a, b) = (random([lb, m, k], &mut rng), random([rb, k, n], &mut rng));
            let got = tensor_to_vec(&matmul(a.clone(), b.clone())).1;
            let (want, scale) = reference(&a, &b);
            assert_eq!(got.len(), want.len());
            for ((g, w), s) in got.iter().zip(&want).zip(&scale) {
                // f32 summation of k terms: within k·2⁻²⁴ of their absolute sum.
                let bound = k as f64 * 6e-8 * s;
                assert!((f64::from(*g) - w).abs() <= bound, "{m}×{k}×{n}: {g} against {w} (bound {bound})");
            }
            // Rounding shows: the f32 product differs by far more than that.
            let exact = tensor_to_vec(&a.matmul(b)).1;
            let gap = got.iter().zip(&exact).map(|(g, e)| (g - e).abs()).fold(0.0f32, f32::max);
            assert!(gap > 1e-3, "{m}×{k}×{n}: the operands were not rounded (gap {gap})");
        }
    }

    #[test]
    fn transposed_views_are_read_in_place_with_the_same_result() {
        if !available() {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let (at, bt) = (random([2, 50, 40], &mut rng), random([1, 30, 50], &mut rng));
        let (a, b) = (at.swap_dims(1, 2), bt.swap_dims(1, 2));
        let contiguous = |t: &Tensor<3>| tensor_from(tensor_to_vec(t).1, t.dims(), &Device::flex());
        let bits = |t: Tensor<3>| tensor_to_vec(&t).1.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(matmul(a.clone(), b.clone())), bits(matmul(contiguous(&a), contiguous(&b))));
    }

    #[test]
    fn gradients_follow_the_f32_graph() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        // The left side broadcasts over two members: its gradient sums over them.
        let (a, b, w) = (random([1, 40, 50], &mut rng), random([2, 50, 30], &mut rng), random([2, 40, 30], &mut rng));
        let grads = |bf16: bool| {
            let (a, b) = (a.clone().autodiff().require_grad(), b.clone().autodiff().require_grad());
            let y = if bf16 { matmul(a.clone(), b.clone()) } else { a.clone().matmul(b.clone()) };
            let g = (y * w.clone().autodiff()).sum().backward();
            (tensor_to_vec(&a.grad(&g).unwrap()), tensor_to_vec(&b.grad(&g).unwrap()))
        };
        let (ours, theirs) = (grads(true), grads(false));
        for (o, t) in [(&ours.0, &theirs.0), (&ours.1, &theirs.1)] {
            assert_eq!(o.0, t.0, "gradient shapes");
            let peak = t.1.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            let gap = o.1.iter().zip(&t.1).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            assert!(gap <= 0.02 * peak, "gradient off by {gap} of {peak}");
            if available() {
                assert!(gap > 0.0, "the backward products ran in bf16");
            }
        }
    }

    #[test]
    fn small_products_and_cpus_without_bf16_stay_f32() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let shapes = [([1, 256, 300], [2, 300, 1]), ([1, 8, 80], [1, 80, 400])];
        let big = ([2, 64, 64], [2, 64, 64]);
        for (sa, sb) in shapes.into_iter().chain((!available()).then_some(big)) {
            let (a, b) = (random(sa, &mut rng), random(sb, &mut rng));
            assert_eq!(tensor_to_vec(&matmul(a.clone(), b.clone())), tensor_to_vec(&a.matmul(b)), "{sa:?}·{sb:?}");
        }
    }
}

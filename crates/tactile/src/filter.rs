//! Gaussian smoothing of a map, three ways: exact separable convolution over a truncated window,
//! the Young–van Vliet recursive filter, and exact at half resolution. Outside the map is zero
//! (the pressed depth is zero away from contact).
//!
//! Written here rather than taken from a crate: the image crates' blurs clamp at borders, work
//! on u8/u16 images or allocate per call, and none offers the recursive form.

use crate::Rect;

/// A normalised 1-D Gaussian over a window of `size` taps (as a Dirac smoothed within the
/// window: `size` odd is centred, even puts the extra tap after the centre).
pub fn gaussian_kernel(size: usize, sigma: f32) -> Vec<f32> {
    let size = size.max(1);
    let centre = (size / 2) as f32;
    let mut k: Vec<f32> = (0..size).map(|i| (-0.5 * ((i as f32 - centre) / sigma).powi(2)).exp()).collect();
    let sum: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= sum);
    k
}

/// The largest value, at least 0, kept in independent lanes so the loop vectorises (a fold of
/// `f32::max` runs one value at a time).
#[inline(always)]
pub fn peak(values: &[f32]) -> f32 {
    largest(values, |v| v)
}

/// The largest magnitude, as [`peak`] finds it.
#[inline(always)]
pub fn peak_magnitude(values: &[f32]) -> f32 {
    largest(values, f32::abs)
}

/// The largest of `f(v)` over `values`, at least 0, in [`BLOCK`] lanes.
#[inline(always)]
fn largest(values: &[f32], f: impl Fn(f32) -> f32) -> f32 {
    let mut lanes = [0.0f32; BLOCK];
    let mut chunks = values.chunks_exact(BLOCK);
    for chunk in &mut chunks {
        for (l, v) in lanes.iter_mut().zip(chunk) {
            let v = f(*v);
            *l = if v > *l { v } else { *l };
        }
    }
    chunks.remainder().iter().map(|v| f(*v)).chain(lanes).fold(0.0, |m, v| if v > m { v } else { m })
}

/// Output values computed at once: each block's sums stay in vector registers across the taps.
const BLOCK: usize = 32;

/// The first output of each block over `n` outputs: whole blocks, the last one moved back to end
/// at `n` (recomputing a few outputs, the same way) rather than a slow remainder loop.
#[inline(always)]
fn block_starts(n: usize) -> impl Iterator<Item = usize> {
    let last = n.saturating_sub(BLOCK);
    (0..n.div_ceil(BLOCK)).map(move |b| (b * BLOCK).min(last))
}

/// `acc[j] = Σ_k kernel[k] · input(k)[j]` over one block. Even and odd taps go to two sets of
/// sums, added at the end: each multiply-add waits for the one before it on the same sum (4
/// cycles on current x86), and one set of a block's sums is too few vector registers to keep
/// both of the CPU's multiply-add units busy.
#[inline(always)]
fn block_sum<'a>(mut kernel: impl Iterator<Item = (&'a f32, &'a [f32])>) -> [f32; BLOCK] {
    let (mut even, mut odd) = ([0.0f32; BLOCK], [0.0f32; BLOCK]);
    while let Some((w, input)) = kernel.next() {
        let input = &input[..BLOCK];
        for j in 0..BLOCK {
            even[j] = w.mul_add(input[j], even[j]);
        }
        let Some((w, input)) = kernel.next() else { break };
        let input = &input[..BLOCK];
        for j in 0..BLOCK {
            odd[j] = w.mul_add(input[j], odd[j]);
        }
    }
    for j in 0..BLOCK {
        even[j] += odd[j];
    }
    even
}

/// Convolves each row, `(input, output)`, with `kernel` centred at `size / 2`, zero outside the
/// input, which starts `offset` columns into the output row. An output row is `width` long,
/// or a block where that is less (past `width` it holds partial sums of the row's tail).
#[inline(always)]
fn convolve_rows<'a>(
    rows: impl Iterator<Item = (&'a [f32], &'a mut [f32])>,
    offset: usize,
    width: usize,
    kernel: &[f32],
) {
    let c = kernel.len() / 2;
    // The row with zeros either side, so every output reads `kernel.len()` inputs in a row:
    // out[x] = Σ w_k · in[x + k − c] = Σ w_k · padded[x + k]. Every row fills the same span.
    let n = width.max(BLOCK);
    let mut padded = vec![0.0f32; n + kernel.len()];
    for (row_in, out) in rows {
        padded[c + offset..][..row_in.len()].copy_from_slice(row_in);
        for x in block_starts(n) {
            // Windows of exactly a block: no bounds checks among the taps.
            let taps = kernel.iter().zip(padded[x..x + BLOCK + kernel.len() - 1].windows(BLOCK));
            out[x..x + BLOCK].copy_from_slice(&block_sum(taps));
        }
    }
}

/// Convolves columns into `output`'s rectangle of `map` (`width` wide): output row `y` is
/// `Σ_k kernel[k] · src[y + k − c]` over the rows of `src` (`stride` wide, at least a block,
/// its first row being map row `first_row`); rows outside it are zero and not read.
///
/// Rows go in pairs: each input row is loaded once for both outputs, which keeps the
/// multiply-adds, not the loads, the limit. Each output's sum runs over its taps in order (the
/// pair's extra tap has weight zero and adds exactly nothing), so a row does not depend on
/// its partner, nor on how many zero rows around it are skipped.
#[inline(always)]
fn convolve_columns(
    src: &[f32],
    stride: usize,
    first_row: usize,
    map: &mut [f32],
    width: usize,
    output: Rect,
    kernel: &[f32],
) {
    let (k, c) = (kernel.len(), kernel.len() / 2);
    let mut weights = vec![0.0f32; k + 2];
    weights[1..=k].copy_from_slice(kernel);
    let src_end = first_row + src.len() / stride;
    let (x0, ow) = (output.x0, output.width());
    let rows = &mut map[output.y0 * width..output.y1 * width];
    for (pair, rows) in rows.chunks_mut(2 * width).enumerate() {
        let y = output.y0 + 2 * pair;
        let (upper, lower) = rows.split_at_mut(width);
        // Input rows r feeding row y (y − c ≤ r < y − c + k) or row y + 1 (one further down).
        let r0 = y.saturating_sub(c).max(first_row);
        let r1 = (y + 1 + k - c).min(src_end).max(r0);
        for x in block_starts(ow.max(BLOCK)) {
            let (mut first, mut second) = ([0.0f32; BLOCK], [0.0f32; BLOCK]);
            for r in r0..r1 {
                // Row y's tap r + c − y, row y + 1's the one before (weights has a zero each end).
                let (w0, w1) = (weights[r + c + 1 - y], weights[r + c - y]);
                let input = &src[(r - first_row) * stride + x..][..BLOCK];
                for j in 0..BLOCK {
                    first[j] = w0.mul_add(input[j], first[j]);
                    second[j] = w1.mul_add(input[j], second[j]);
                }
            }
            for (row, sums) in [(&mut *upper, &first), (&mut *lower, &second)] {
                if let Some(row) = row.get_mut(x0..x0 + ow) {
                    if ow >= BLOCK {
                        // A copy of a known size: stores from the registers, not a call to
                        // memmove that would keep the sums on the stack.
                        row[x..x + BLOCK].copy_from_slice(sums);
                    } else {
                        row[..ow].copy_from_slice(&sums[..ow]);
                    }
                }
            }
        }
    }
}

/// Exact separable Gaussian of `map` (`width` wide) in place; `scratch` is resized as needed.
/// Inlined, so a caller compiled for a wider vector unit compiles it for that unit too.
#[inline(always)]
pub fn gaussian_exact(map: &mut [f32], width: usize, kernel: &[f32], scratch: &mut Vec<f32>) {
    let full = Rect::full(width, map.len() / width);
    gaussian_exact_within(map, None, width, full, full, kernel, scratch);
}

/// The exact Gaussian of `source` (or of `map` itself where that is `None`; `width` wide), zero
/// outside `input`, computed over `output` (which covers `input`; the caller grows it by the
/// kernel's reach) into `map`'s `output` rectangle. Only `input` is read and only `output`
/// written: zero rows cost nothing, and `map` may hold anything elsewhere.
#[inline(always)]
pub fn gaussian_exact_within(
    map: &mut [f32],
    source: Option<&[f32]>,
    width: usize,
    input: Rect,
    output: Rect,
    kernel: &[f32],
    scratch: &mut Vec<f32>,
) {
    let stride = output.width().max(BLOCK);
    scratch.resize(input.height() * stride, 0.0);
    let src = source.unwrap_or(&*map);
    let rows_in = input.rows(width).map(|row| &src[row]);
    convolve_rows(rows_in.zip(scratch.chunks_exact_mut(stride)), input.x0 - output.x0, output.width(), kernel);
    convolve_columns(scratch, stride, input.y0, map, width, output, kernel);
}

/// `map` (`width` wide) transposed.
fn transpose(map: &[f32], width: usize) -> Vec<f32> {
    let height = map.len() / width;
    let mut t = vec![0.0; map.len()];
    for (y, row) in map.chunks_exact(width).enumerate() {
        for (x, v) in row.iter().enumerate() {
            t[x * height + y] = *v;
        }
    }
    t
}

/// Young–van Vliet coefficients for `sigma` (pixels): `(B, b1/b0, b2/b0, b3/b0)`.
fn recursive_coefficients(sigma: f32) -> (f32, f32, f32, f32) {
    let s = sigma.max(0.5);
    let q = if s >= 2.5 { 0.98711 * s - 0.96330 } else { 3.97156 - 4.14554 * (1.0 - 0.26891 * s).sqrt() };
    let (q2, q3) = (q * q, q * q * q);
    let b0 = 1.57825 + 2.44413 * q + 1.4281 * q2 + 0.422205 * q3;
    let b1 = 2.44413 * q + 2.85619 * q2 + 1.26661 * q3;
    let b2 = -(1.4281 * q2 + 1.26661 * q3);
    let b3 = 0.422205 * q3;
    let big_b = 1.0 - (b1 + b2 + b3) / b0;
    (big_b, b1 / b0, b2 / b0, b3 / b0)
}

/// The recursive filter down the columns, forward then backward (zero history outside the map):
/// each row from the three before it, whole rows at a time, so the loops vectorise.
#[inline(always)]
fn recursive_columns(map: &mut [f32], width: usize, (b, a1, a2, a3): (f32, f32, f32, f32)) {
    let height = map.len() / width;
    let zeros = vec![0.0f32; width];
    #[inline(always)]
    fn step(row: &mut [f32], [p1, p2, p3]: [&[f32]; 3], (b, a1, a2, a3): (f32, f32, f32, f32)) {
        let n = row.len();
        let (p1, p2, p3) = (&p1[..n], &p2[..n], &p3[..n]);
        for x in 0..n {
            row[x] = b * row[x] + a1 * p1[x] + a2 * p2[x] + a3 * p3[x];
        }
    }
    for y in 0..height {
        let (done, rest) = map.split_at_mut(y * width);
        let row_of = |d: usize| if y >= d { &done[(y - d) * width..][..width] } else { &zeros[..] };
        step(&mut rest[..width], [row_of(1), row_of(2), row_of(3)], (b, a1, a2, a3));
    }
    for y in (0..height).rev() {
        let (rest, done) = map.split_at_mut((y + 1) * width);
        let row_of = |d: usize| if y + d < height { &done[(d - 1) * width..][..width] } else { &zeros[..] };
        step(&mut rest[y * width..], [row_of(1), row_of(2), row_of(3)], (b, a1, a2, a3));
    }
}

/// Recursive Gaussian of `map` in place: down the columns, then along the rows as the columns of
/// the transposed map (a row at a time along memory, vectorised across the other axis).
#[inline(always)]
pub fn gaussian_recursive(map: &mut [f32], width: usize, sigma: f32) {
    let c = recursive_coefficients(sigma);
    let height = map.len() / width;
    recursive_columns(map, width, c);
    let mut t = transpose(map, width);
    recursive_columns(&mut t, height, c);
    map.copy_from_slice(&transpose(&t, height));
}

/// The 2 × 2 means of `map` (`width` wide; the width and height even) into `small`.
pub fn downsample2(map: &[f32], width: usize, small: &mut Vec<f32>) {
    let (hw, hh) = (width / 2, map.len() / width / 2);
    small.resize(hw * hh, 0.0);
    for (y, out) in small.chunks_exact_mut(hw).enumerate() {
        let (a, b) = (&map[2 * y * width..][..width], &map[(2 * y + 1) * width..][..width]);
        for (x, o) in out.iter_mut().enumerate() {
            *o = 0.25 * (a[2 * x] + a[2 * x + 1] + b[2 * x] + b[2 * x + 1]);
        }
    }
}

/// Bilinear interpolation of `small` (`hw` wide) to twice its size, into `map`; zero outside.
/// Half-resolution sample i sits at full-resolution 2i + 0.5, so full-resolution 2i takes ¼ of
/// sample i − 1 and ¾ of sample i, and 2i + 1 ¾ of i and ¼ of i + 1. Rows first, into `scratch`.
pub fn upsample2(small: &[f32], hw: usize, map: &mut Vec<f32>, scratch: &mut Vec<f32>) {
    let hh = small.len() / hw;
    let (width, height) = (2 * hw, 2 * hh);
    scratch.resize(hw * height, 0.0);
    for (y, out) in scratch.chunks_exact_mut(hw).enumerate() {
        let i = y / 2;
        let near = &small[i * hw..][..hw];
        let far = if y % 2 == 0 { i.checked_sub(1) } else { Some(i + 1).filter(|j| *j < hh) };
        match far {
            Some(j) => {
                for ((o, n), f) in out.iter_mut().zip(near).zip(&small[j * hw..][..hw]) {
                    *o = 0.75 * n + 0.25 * f;
                }
            }
            None => out.iter_mut().zip(near).for_each(|(o, n)| *o = 0.75 * n),
        }
    }
    map.resize(width * height, 0.0);
    for (y, out) in map.chunks_exact_mut(width).enumerate() {
        let src = &scratch[y * hw..][..hw];
        for i in 0..hw {
            let left = if i > 0 { src[i - 1] } else { 0.0 };
            let right = if i + 1 < hw { src[i + 1] } else { 0.0 };
            out[2 * i] = 0.25 * left + 0.75 * src[i];
            out[2 * i + 1] = 0.75 * src[i] + 0.25 * right;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn impulse(width: usize, height: usize) -> Vec<f32> {
        let mut m = vec![0.0; width * height];
        m[(height / 2) * width + width / 2] = 1.0;
        m
    }

    #[test]
    fn the_exact_filter_of_an_impulse_is_the_outer_product_of_its_kernel() {
        let (w, h) = (31, 29);
        let kernel = gaussian_kernel(21, 7.0);
        assert!((kernel.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        let mut m = impulse(w, h);
        gaussian_exact(&mut m, w, &kernel, &mut vec![]);
        for (dy, ky) in kernel.iter().enumerate() {
            for (dx, kx) in kernel.iter().enumerate() {
                let (x, y) = (w / 2 + dx - 10, h / 2 + dy - 10);
                assert!((m[y * w + x] - kx * ky).abs() < 1e-7);
            }
        }
        assert!((m.iter().sum::<f32>() - 1.0).abs() < 1e-5, "mass is kept away from the borders");
    }

    #[test]
    fn recursive_and_half_resolution_follow_the_exact_gaussian() {
        let (w, h) = (128, 96);
        let mut disc = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let r2 = (x as f32 - 64.0).powi(2) + (y as f32 - 48.0).powi(2);
                disc[y * w + x] = if r2 < 15.0f32.powi(2) { 1.0 } else { 0.0 };
            }
        }
        let mut exact = disc.clone();
        gaussian_exact(&mut exact, w, &gaussian_kernel(52, 9.0), &mut vec![]);
        let mut recursive = disc.clone();
        gaussian_recursive(&mut recursive, w, 9.0);
        let (mut small, mut half) = (vec![], vec![]);
        downsample2(&disc, w, &mut small);
        gaussian_exact(&mut small, w / 2, &gaussian_kernel(26, 4.5), &mut vec![]);
        upsample2(&small, w / 2, &mut half, &mut vec![]);
        let worst = |a: &[f32]| a.iter().zip(&exact).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        // The published window (52 taps, ±2.9σ) truncates the Gaussian; the IIR form does not.
        assert!(worst(&recursive) < 0.05, "recursive off by {}", worst(&recursive));
        assert!(worst(&half) < 0.03, "half resolution off by {}", worst(&half));
    }
}

//! Gaussian smoothing of a map, three ways: exact separable convolution over a truncated window,
//! the Young–van Vliet recursive filter, and exact at half resolution. Outside the map is zero
//! (the pressed depth is zero away from contact).
//!
//! Written here rather than taken from a crate: the image crates' blurs clamp at borders, work
//! on u8/u16 images or allocate per call, and none offers the recursive form.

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

/// Convolves each row of `src` (`width` wide) with `kernel` centred at `size / 2`, zero outside,
/// into `dst`.
fn convolve_rows(src: &[f32], dst: &mut [f32], width: usize, kernel: &[f32]) {
    let c = kernel.len() / 2;
    for (row_in, row_out) in src.chunks_exact(width).zip(dst.chunks_exact_mut(width)) {
        row_out.fill(0.0);
        for (k, w) in kernel.iter().enumerate() {
            // out[x] += w · in[x + k − c]
            let shift = k as isize - c as isize;
            let (out_lo, in_lo, n) = if shift >= 0 {
                (0, shift as usize, width.saturating_sub(shift as usize))
            } else {
                ((-shift) as usize, 0, width.saturating_sub((-shift) as usize))
            };
            for (o, i) in row_out[out_lo..out_lo + n].iter_mut().zip(&row_in[in_lo..in_lo + n]) {
                *o += w * i;
            }
        }
    }
}

/// Convolves columns: each output row is a weighted sum of whole input rows (vectorises well).
fn convolve_columns(src: &[f32], dst: &mut [f32], width: usize, kernel: &[f32]) {
    let height = src.len() / width;
    let c = kernel.len() / 2;
    for (y, row_out) in dst.chunks_exact_mut(width).enumerate() {
        row_out.fill(0.0);
        for (k, w) in kernel.iter().enumerate() {
            let sy = y as isize + k as isize - c as isize;
            if sy < 0 || sy >= height as isize {
                continue;
            }
            let row_in = &src[sy as usize * width..(sy as usize + 1) * width];
            for (o, i) in row_out.iter_mut().zip(row_in) {
                *o += w * i;
            }
        }
    }
}

/// Exact separable Gaussian of `map` (`width` wide) in place; `scratch` is resized as needed.
pub fn gaussian_exact(map: &mut [f32], width: usize, kernel: &[f32], scratch: &mut Vec<f32>) {
    scratch.resize(map.len(), 0.0);
    convolve_rows(map, scratch, width, kernel);
    convolve_columns(scratch, map, width, kernel);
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

/// One recursive pass forward then backward over a line (zero history outside it).
fn recursive_line(line: &mut [f32], c: (f32, f32, f32, f32)) {
    let (b, a1, a2, a3) = c;
    let (mut w1, mut w2, mut w3) = (0.0f32, 0.0f32, 0.0f32);
    for v in line.iter_mut() {
        let w = b * *v + a1 * w1 + a2 * w2 + a3 * w3;
        (w3, w2, w1) = (w2, w1, w);
        *v = w;
    }
    let (mut y1, mut y2, mut y3) = (0.0f32, 0.0f32, 0.0f32);
    for v in line.iter_mut().rev() {
        let y = b * *v + a1 * y1 + a2 * y2 + a3 * y3;
        (y3, y2, y1) = (y2, y1, y);
        *v = y;
    }
}

/// Recursive Gaussian of `map` in place: rows, then columns (processed a row at a time so the
/// inner loops run along memory).
pub fn gaussian_recursive(map: &mut [f32], width: usize, sigma: f32) {
    let c = recursive_coefficients(sigma);
    for row in map.chunks_exact_mut(width) {
        recursive_line(row, c);
    }
    let height = map.len() / width;
    let (b, a1, a2, a3) = c;
    // Columns forward: each row from the three above it.
    for y in 0..height {
        for x in 0..width {
            let at = |dy: usize| if y >= dy { map[(y - dy) * width + x] } else { 0.0 };
            let w = b * map[y * width + x] + a1 * at(1) + a2 * at(2) + a3 * at(3);
            map[y * width + x] = w;
        }
    }
    for y in (0..height).rev() {
        for x in 0..width {
            let at = |dy: usize| if y + dy < height { map[(y + dy) * width + x] } else { 0.0 };
            let v = b * map[y * width + x] + a1 * at(1) + a2 * at(2) + a3 * at(3);
            map[y * width + x] = v;
        }
    }
}

/// Exact Gaussian at half resolution: 2 × 2 means, the kernel at half its window and sigma,
/// bilinear back up. `width` and the height must be even.
pub fn gaussian_half(map: &mut [f32], width: usize, kernel_px: usize, sigma: f32, scratch: &mut Vec<f32>) {
    let height = map.len() / width;
    let (hw, hh) = (width / 2, height / 2);
    let mut small = vec![0.0f32; hw * hh];
    for y in 0..hh {
        for x in 0..hw {
            let i = 2 * y * width + 2 * x;
            small[y * hw + x] = 0.25 * (map[i] + map[i + 1] + map[i + width] + map[i + width + 1]);
        }
    }
    let kernel = gaussian_kernel(kernel_px.div_ceil(2), sigma * 0.5);
    gaussian_exact(&mut small, hw, &kernel, scratch);
    // Half-resolution sample (x, y) sits at full-resolution (2x + 0.5, 2y + 0.5).
    let sample = |x: isize, y: isize| {
        if x < 0 || y < 0 || x >= hw as isize || y >= hh as isize { 0.0 } else { small[y as usize * hw + x as usize] }
    };
    for y in 0..height {
        let fy = (y as f32 - 0.5) * 0.5;
        let y0 = fy.floor();
        let ty = fy - y0;
        for x in 0..width {
            let fx = (x as f32 - 0.5) * 0.5;
            let x0 = fx.floor();
            let tx = fx - x0;
            let (x0, y0) = (x0 as isize, y0 as isize);
            let top = sample(x0, y0) * (1.0 - tx) + sample(x0 + 1, y0) * tx;
            let bottom = sample(x0, y0 + 1) * (1.0 - tx) + sample(x0 + 1, y0 + 1) * tx;
            map[y * width + x] = top * (1.0 - ty) + bottom * ty;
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
        let mut half = disc.clone();
        gaussian_half(&mut half, w, 52, 9.0, &mut vec![]);
        let worst = |a: &[f32]| a.iter().zip(&exact).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        // The published window (52 taps, ±2.9σ) truncates the Gaussian; the IIR form does not.
        assert!(worst(&recursive) < 0.05, "recursive off by {}", worst(&recursive));
        assert!(worst(&half) < 0.03, "half resolution off by {}", worst(&half));
    }
}

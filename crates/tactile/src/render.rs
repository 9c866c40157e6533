//! From a depth map seen by the sensor's camera to the gel's surface and the RGB image.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use crate::filter::{gaussian_exact, gaussian_half, gaussian_kernel, gaussian_recursive};
use crate::{DigitConfig, Smoothing, TactileError};

/// One measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// How far the gel is pressed in at each pixel, m (0 where nothing touches; row-major).
    pub pressed_m: Vec<f32>,
    /// RGB, row-major, 3 bytes a pixel.
    pub rgb: Vec<u8>,
}

impl Frame {
    /// Pixels pressed in at all.
    pub fn contact_pixels(&self) -> usize {
        self.pressed_m.iter().filter(|p| **p > 0.0).count()
    }

    /// The image, for saving.
    pub fn to_image(&self) -> image::RgbImage {
        image::RgbImage::from_raw(self.width as u32, self.height as u32, self.rgb.clone()).expect("sizes agree")
    }
}

/// Rows of the precomputed noise field beyond the image, so frames can start at random offsets.
const NOISE_MARGIN: usize = 64;

/// Renders DIGIT frames. Holds the background, the noise field and scratch buffers, so a frame
/// allocates nothing but its output.
pub struct Renderer {
    config: DigitConfig,
    /// `ka · background`, RGB floats.
    ambient: Vec<[f32; 3]>,
    /// N(0, 1) samples, `(width + margin) × (height + margin)`; a frame reads a window of it at
    /// a seeded offset (drawing 300,000 normals per frame would cost more than the rest).
    noise: Vec<f32>,
    lights: Vec<([f32; 3], [f32; 3], f32, f32)>,
    narrow: Vec<f32>,
    wide: Vec<f32>,
    scratch: Vec<f32>,
    /// Per-frame buffers, kept: fresh multi-megabyte allocations cost page faults every frame.
    buffers: Buffers,
}

#[derive(Default)]
struct Buffers {
    surface: Vec<f32>,
    height: Vec<f32>,
    shaded: Vec<f32>,
    blurred_rows: Vec<f32>,
}

impl Renderer {
    /// A renderer with the procedural background.
    pub fn new(config: DigitConfig) -> Result<Self, TactileError> {
        config.validate("DIGIT settings")?;
        let background = crate::background::procedural(config.width, config.height);
        Self::with_background(config, &background)
    }

    /// A renderer over a background image (RGB, the sensor's size), e.g. a real DIGIT's.
    pub fn with_background(config: DigitConfig, background: &image::RgbImage) -> Result<Self, TactileError> {
        config.validate("DIGIT settings")?;
        if background.width() as usize != config.width || background.height() as usize != config.height {
            return Err(TactileError::Config(format!(
                "background is {}×{}: expected the sensor's {}×{}",
                background.width(),
                background.height(),
                config.width,
                config.height
            )));
        }
        let ambient = background.pixels().map(|p| p.0.map(|c| f32::from(c) * config.ka)).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(0x07ac_711e);
        let noise = (0..(config.width + NOISE_MARGIN) * (config.height + NOISE_MARGIN))
            .map(|_| StandardNormal.sample(&mut rng))
            .collect();
        let lights = config
            .lights
            .iter()
            .map(|l| {
                let n = l.direction.iter().map(|v| v * v).sum::<f32>().sqrt();
                (l.direction.map(|v| v / n), l.color, l.kd, l.ks)
            })
            .collect();
        let s = config.scale();
        let window = |px: usize| ((px as f32 * s).round() as usize).max(1);
        let narrow = gaussian_kernel(window(config.narrow_kernel_px), config.narrow_sigma_px * s);
        let wide = gaussian_kernel(window(config.wide_kernel_px), config.wide_sigma_px * s);
        Ok(Self { config, ambient, noise, lights, narrow, wide, scratch: Vec::new(), buffers: Buffers::default() })
    }

    /// The settings.
    pub fn config(&self) -> &DigitConfig {
        &self.config
    }

    /// A frame from `depth_m`: for each pixel the distance from the sensor's camera to the
    /// nearest geometry along its axis, m (row-major, `width × height`; infinity where there is
    /// nothing). `seed` chooses the noise.
    pub fn render(&mut self, depth_m: &[f32], seed: u64) -> Result<Frame, TactileError> {
        let mut frame = Frame { width: 0, height: 0, pressed_m: Vec::new(), rgb: Vec::new() };
        self.render_into(depth_m, seed, &mut frame)?;
        Ok(frame)
    }

    /// As [`Renderer::render`], into `frame`'s buffers (a frame rendered into again allocates
    /// nothing).
    pub fn render_into(&mut self, depth_m: &[f32], seed: u64, frame: &mut Frame) -> Result<(), TactileError> {
        let (w, h) = (self.config.width, self.config.height);
        if depth_m.len() != w * h {
            return Err(TactileError::Input(format!("depth map has {} values: expected {w}×{h}", depth_m.len())));
        }
        if let Some(i) = depth_m.iter().position(|d| d.is_nan()) {
            return Err(TactileError::Input(format!("depth map is NaN at pixel ({}, {})", i % w, i / w)));
        }
        let max_depth = self.config.max_depth_m();
        (frame.width, frame.height) = (w, h);
        frame.pressed_m.resize(w * h, 0.0);
        frame.pressed_m.iter_mut().zip(depth_m).for_each(|(p, d)| *p = (max_depth - d).max(0.0));
        let mut surface = std::mem::take(&mut self.buffers.surface);
        self.elastomer(&frame.pressed_m, &mut surface);
        frame.rgb.resize(w * h * 3, 0);
        self.shade(&frame.pressed_m, &surface, seed, &mut frame.rgb);
        self.buffers.surface = surface;
        Ok(())
    }

    /// The gel surface's displacement towards the camera, m: `2·narrow − wide`, each the
    /// iterated, renormalised, floored Gaussian of the pressed depth. Computed over the contact's
    /// bounding box grown by the filters' reach; zero elsewhere and without contact.
    fn elastomer(&mut self, pressed: &[f32], out: &mut Vec<f32>) {
        let (w, h) = (self.config.width, self.config.height);
        out.clear();
        out.resize(w * h, 0.0);
        let Some((x0, y0, x1, y1)) = bounding_box(pressed, w) else { return };
        // How far the filters carry the contact: the truncated windows exactly their half width
        // per round; the recursive Gaussian's tails, 4 σ (below 1e-4 of the peak).
        let s = self.config.scale();
        let per_round = match self.config.smoothing {
            Smoothing::Exact | Smoothing::HalfResolution => self.config.wide_kernel_px as f32 * 0.5 + 1.0,
            Smoothing::Recursive => 4.0 * self.config.wide_sigma_px,
        };
        let reach = (self.config.iterations as f32 * per_round * s).ceil() as usize + 2;
        let (rx0, ry0) = (x0.saturating_sub(reach), y0.saturating_sub(reach));
        let (mut rx1, mut ry1) = ((x1 + reach + 1).min(w), (y1 + reach + 1).min(h));
        // Half resolution wants an even region.
        if (rx1 - rx0) % 2 == 1 {
            rx1 = if rx1 < w { rx1 + 1 } else { rx1 - 1 };
        }
        if (ry1 - ry0) % 2 == 1 {
            ry1 = if ry1 < h { ry1 + 1 } else { ry1 - 1 };
        }
        let rw = rx1 - rx0;
        let region: Vec<f32> = (ry0..ry1).flat_map(|y| pressed[y * w + rx0..y * w + rx1].iter().copied()).collect();
        let peak = region.iter().copied().fold(0.0, f32::max);
        let narrow = self.iterate(&region, rw, peak, Which::Narrow);
        let wide = self.iterate(&region, rw, peak, Which::Wide);
        for (ry, y) in (ry0..ry1).enumerate() {
            for (rx, x) in (rx0..rx1).enumerate() {
                let i = ry * rw + rx;
                out[y * w + x] = 2.0 * narrow[i] - wide[i];
            }
        }
    }

    fn iterate(&mut self, pressed: &[f32], width: usize, peak: f32, which: Which) -> Vec<f32> {
        let (kernel_px, sigma) = match which {
            Which::Narrow => (self.config.narrow_kernel_px, self.config.narrow_sigma_px),
            Which::Wide => (self.config.wide_kernel_px, self.config.wide_sigma_px),
        };
        let s = self.config.scale();
        let mut d = pressed.to_vec();
        for _ in 0..self.config.iterations {
            match self.config.smoothing {
                Smoothing::Exact => {
                    let kernel = match which {
                        Which::Narrow => &self.narrow,
                        Which::Wide => &self.wide,
                    };
                    gaussian_exact(&mut d, width, kernel, &mut self.scratch)
                }
                Smoothing::Recursive => gaussian_recursive(&mut d, width, sigma * s),
                Smoothing::HalfResolution => gaussian_half(
                    &mut d,
                    width,
                    ((kernel_px as f32 * s).round() as usize).max(1),
                    sigma * s,
                    &mut self.scratch,
                ),
            }
            let smoothed_peak = d.iter().copied().fold(0.0, f32::max);
            let r = if smoothed_peak > 0.0 { peak / smoothed_peak } else { 1.0 };
            d.iter_mut().zip(pressed).for_each(|(v, p)| *v = (r * *v).max(*p));
        }
        d
    }

    /// Shading: ambient background, the internal shadow where pressed, three Phong LEDs on the
    /// textured surface's normals, then a 3 × 3 Gaussian blur. Written as plain loops over rows
    /// so the compiler vectorises them.
    fn shade(&mut self, pressed: &[f32], surface: &[f32], seed: u64, rgb: &mut [u8]) {
        let (w, h) = (self.config.width, self.config.height);
        let noise_w = w + NOISE_MARGIN;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (ox, oy) =
            (rand::Rng::random_range(&mut rng, 0..NOISE_MARGIN), rand::Rng::random_range(&mut rng, 0..NOISE_MARGIN));
        let sigma = self.config.texture_sigma_m;
        let inv_px = 1.0 / self.config.pixel_m();
        let inv_thickness = 1.0 / self.config.elastomer_thickness_m;
        let shininess = self.config.shininess;
        // An integer exponent (the published 5) as multiplications; powf otherwise.
        let integer_exponent = (shininess.fract() == 0.0 && shininess <= 32.0).then_some(shininess as u32);
        // Surface height in pixel units (towards the camera positive), noise included.
        let mut buffers = std::mem::take(&mut self.buffers);
        let height = &mut buffers.height;
        height.resize(w * h, 0.0);
        height.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
            let noise = &self.noise[(y + oy) * noise_w + ox..][..w];
            let s = &surface[y * w..][..w];
            for ((o, s), n) in out.iter_mut().zip(s).zip(noise) {
                *o = (s + sigma * n) * inv_px;
            }
        });
        let shaded = &mut buffers.shaded;
        shaded.resize(w * h * 3, 0.0);
        let height = &*height;
        let arch = pulp::Arch::new();
        shaded.par_chunks_mut(w * 3).enumerate().for_each(|(y, row)| {
            let rows = Rows {
                up: &height[y.saturating_sub(1) * w..][..w],
                mid: &height[y * w..][..w],
                down: &height[(y + 1).min(h - 1) * w..][..w],
                ambient: &self.ambient[y * w..][..w],
                pressed: &pressed[y * w..][..w],
            };
            // Compiled for the best vector unit found at run time (AVX2 + FMA where present).
            arch.dispatch(ShadeRow {
                rows: &rows,
                lights: &self.lights,
                inv_thickness,
                shininess,
                integer_exponent,
                out: row,
            });
        });
        blur3(shaded, w, h, &mut buffers.blurred_rows, rgb);
        self.buffers = buffers;
    }
}

/// One image row's inputs.
struct Rows<'a> {
    up: &'a [f32],
    mid: &'a [f32],
    down: &'a [f32],
    ambient: &'a [[f32; 3]],
    pressed: &'a [f32],
}

/// [`shade_row`] as a `pulp` operation: its body is inlined into a function compiled for the
/// vector unit `pulp` detects (a closure would be compiled once, for the baseline).
struct ShadeRow<'a> {
    rows: &'a Rows<'a>,
    lights: &'a [([f32; 3], [f32; 3], f32, f32)],
    inv_thickness: f32,
    shininess: f32,
    integer_exponent: Option<u32>,
    out: &'a mut [f32],
}

impl pulp::WithSimd for ShadeRow<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        shade_row(self.rows, self.lights, self.inv_thickness, self.shininess, self.integer_exponent, self.out)
    }
}

/// Shades one row into interleaved RGB floats: normals, the internal shadow, then each light
/// over the whole row (branch-free loops the compiler vectorises).
#[inline(always)]
fn shade_row(
    rows: &Rows,
    lights: &[([f32; 3], [f32; 3], f32, f32)],
    inv_thickness: f32,
    shininess: f32,
    integer_exponent: Option<u32>,
    out: &mut [f32],
) {
    let w = rows.mid.len();
    let (mut nx, mut ny, mut nz) = (vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]);
    let (mut r, mut g, mut b) = (vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]);
    // The gel moves towards the camera where pressed: the normal of its depth z = −height is
    // (∂h/∂x, ∂h/∂y, 1), normalised. Central differences; one-sided by clamping at the edges.
    let mid = rows.mid;
    let slope_x = |x: usize| 0.5 * (mid[(x + 1).min(w - 1)] - mid[x.saturating_sub(1)]);
    let mut dxs = vec![0.0f32; w];
    dxs[0] = slope_x(0);
    dxs[w - 1] = slope_x(w - 1);
    for (d, pair) in dxs[1..w - 1].iter_mut().zip(mid.windows(3)) {
        *d = 0.5 * (pair[2] - pair[0]);
    }
    for x in 0..w {
        let dx = dxs[x];
        let dy = 0.5 * (rows.down[x] - rows.up[x]);
        let inv = 1.0 / (dx * dx + dy * dy + 1.0).sqrt();
        (nx[x], ny[x], nz[x]) = (dx * inv, dy * inv, inv);
        let shadow = 1.0 - (rows.pressed[x] * inv_thickness).clamp(0.0, 1.0);
        (r[x], g[x], b[x]) = (rows.ambient[x][0] * shadow, rows.ambient[x][1] * shadow, rows.ambient[x][2] * shadow);
    }
    for (l, color, kd, ks) in lights {
        let planes = Planes { nx: &nx, ny: &ny, nz: &nz };
        match integer_exponent {
            // The published exponent, multiplied out so the loop stays vectorised.
            Some(5) => light_pass(&planes, l, color, *kd, *ks, |v| v * v * v * v * v, &mut r, &mut g, &mut b),
            _ => light_pass(&planes, l, color, *kd, *ks, |v| v.powf(shininess), &mut r, &mut g, &mut b),
        }
    }
    for x in 0..w {
        out[3 * x] = r[x];
        out[3 * x + 1] = g[x];
        out[3 * x + 2] = b[x];
    }
}

#[derive(Clone, Copy)]
enum Which {
    Narrow,
    Wide,
}

/// A row's normals.
struct Planes<'a> {
    nx: &'a [f32],
    ny: &'a [f32],
    nz: &'a [f32],
}

/// One LED over a row: `c ← (1 − α) c + α · colour`, α = kd·max(n·l, 0) + ks·(R·V)^e.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn light_pass(
    n: &Planes,
    l: &[f32; 3],
    color: &[f32; 3],
    kd: f32,
    ks: f32,
    specular: impl Fn(f32) -> f32,
    r: &mut [f32],
    g: &mut [f32],
    b: &mut [f32],
) {
    let w = r.len();
    let (nx, ny, nz, g, b) = (&n.nx[..w], &n.ny[..w], &n.nz[..w], &mut g[..w], &mut b[..w]);
    for x in 0..w {
        let dot = nx[x] * l[0] + ny[x] * l[1] + nz[x] * l[2];
        // R·V with V the camera axis: (2 (n·l) n − l)_z.
        let rv = (2.0 * dot * nz[x] - l[2]).max(0.0);
        let alpha = dot.max(0.0) * kd + specular(rv) * ks;
        let keep = 1.0 - alpha;
        r[x] = (keep * r[x] + alpha * color[0]).clamp(0.0, 255.0);
        g[x] = (keep * g[x] + alpha * color[1]).clamp(0.0, 255.0);
        b[x] = (keep * b[x] + alpha * color[2]).clamp(0.0, 255.0);
    }
}

/// The smallest box `(x0, y0, x1, y1)` (inclusive) around the positive values, if any.
fn bounding_box(map: &[f32], width: usize) -> Option<(usize, usize, usize, usize)> {
    let mut b: Option<(usize, usize, usize, usize)> = None;
    for (y, row) in map.chunks_exact(width).enumerate() {
        let (Some(first), Some(last)) = (row.iter().position(|v| *v > 0.0), row.iter().rposition(|v| *v > 0.0)) else {
            continue;
        };
        b = Some(match b {
            None => (first, y, last, y),
            Some((x0, y0, x1, _)) => (x0.min(first), y0, x1.max(last), y),
        });
    }
    b
}

/// The final 3 × 3 Gaussian (σ 1 px) with edges clamped, to u8.
fn blur3(rgb: &[f32], w: usize, h: usize, rows: &mut Vec<f32>, out: &mut [u8]) {
    let e = (-0.5f32).exp();
    let k = [e / (1.0 + 2.0 * e), 1.0 / (1.0 + 2.0 * e), e / (1.0 + 2.0 * e)];
    rows.resize(rgb.len(), 0.0);
    let stride = w * 3;
    rows.par_chunks_mut(stride).zip(rgb.par_chunks(stride)).for_each(|(dst, src)| {
        // Interior: neighbours 3 floats (one pixel) away; edges repeat the edge pixel.
        for ((d, c), (l, r)) in dst[3..stride - 3].iter_mut().zip(&src[3..stride - 3]).zip(src.iter().zip(&src[6..])) {
            *d = k[0] * l + k[1] * c + k[2] * r;
        }
        for c in 0..3 {
            dst[c] = k[0] * src[c] + k[1] * src[c] + k[2] * src[3 + c];
            let last = stride - 3 + c;
            dst[last] = k[0] * src[last - 3] + k[1] * src[last] + k[2] * src[last];
        }
    });
    let rows = &*rows;
    out.par_chunks_mut(stride).enumerate().for_each(|(y, dst)| {
        let (u, d) = (y.saturating_sub(1), (y + 1).min(h - 1));
        let (a, b, c) = (&rows[u * stride..][..stride], &rows[y * stride..][..stride], &rows[d * stride..][..stride]);
        for (o, ((a, b), c)) in dst.iter_mut().zip(a.iter().zip(b).zip(c)) {
            // Non-negative: adding one half and truncating rounds (`round` is a libm call).
            *o = ((k[0] * a + k[1] * b + k[2] * c).clamp(0.0, 255.0) + 0.5) as u8;
        }
    });
}

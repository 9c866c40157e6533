//! From a depth map seen by the sensor's camera to the gel's surface and the RGB image.
//!
//! Most of a frame is the gel at rest, which looks the same every frame: the renderer shades and
//! blurs it once, when it is built. A frame copies that image with the camera's noise, runs the
//! elastomer over the contact's box grown by the filters' reach, and shades and blurs again only
//! where the gel moved (by more than a millionth of the press), plus the normals' and the blur's
//! pixel. The region's pixels are computed by the same functions as the rest image's, so the two
//! meet without a seam: a test checks the bytes against the whole image computed at once (equal
//! for the exact and half-resolution smoothing, within a level for the recursive one).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use crate::filter::{
    downsample2, gaussian_exact_within, gaussian_kernel, gaussian_recursive, peak, peak_magnitude, upsample2,
};
use crate::{DigitConfig, Smoothing, TactileError};

/// One measurement.
#[derive(Clone, Debug, Default, PartialEq)]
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

/// A rectangle of pixels, `[x0, x1) × [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

impl Rect {
    /// The whole `width × height` image.
    pub fn full(width: usize, height: usize) -> Self {
        Self { x0: 0, y0: 0, x1: width, y1: height }
    }

    /// Grown by `by` pixels each way, kept inside the `width × height` image.
    pub fn grow(self, by: usize, width: usize, height: usize) -> Self {
        Self {
            x0: self.x0.saturating_sub(by),
            y0: self.y0.saturating_sub(by),
            x1: (self.x1 + by).min(width),
            y1: (self.y1 + by).min(height),
        }
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.x1 - self.x0
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.y1 - self.y0
    }

    /// The index ranges of its rows in a `width`-wide image, top to bottom.
    pub fn rows(self, width: usize) -> impl Iterator<Item = std::ops::Range<usize>> {
        (self.y0..self.y1).map(move |y| y * width + self.x0..y * width + self.x1)
    }
}

/// Rows and columns of the camera-noise table beyond the image, so frames can start at seeded
/// offsets into it.
pub const NOISE_MARGIN: usize = 64;

/// One LED, its direction normalised.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Led {
    /// Unit direction towards the light.
    pub direction: [f32; 3],
    /// RGB, 0–255.
    pub color: [f32; 3],
    /// Diffuse factor.
    pub kd: f32,
    /// Specular factor.
    pub ks: f32,
}

/// What a renderer derives from its settings once: shared by the CPU and GPU paths, so both
/// render the same gel.
#[derive(Clone, Debug)]
pub struct Tables {
    /// `ka · background`, RGB floats, row-major.
    pub ambient: Vec<[f32; 3]>,
    /// The gel's surface texture as a height towards the camera, pixel units (the gel's own: the
    /// same every frame, as a real gel's).
    pub texture_px: Vec<f32>,
    /// The camera's noise, grey levels, `3 · (width + NOISE_MARGIN)` bytes a row and
    /// `height + NOISE_MARGIN` rows; a frame reads a window at a seeded pixel offset (drawing a
    /// million normals per frame would cost more than the rest of the frame).
    pub camera_noise: Vec<i8>,
    /// The LEDs.
    pub leds: Vec<Led>,
    /// The Gaussians' taps at this resolution: narrow and wide, full and half resolution.
    pub narrow: Vec<f32>,
    /// See `narrow`.
    pub wide: Vec<f32>,
    /// See `narrow`.
    pub narrow_half: Vec<f32>,
    /// See `narrow`.
    pub wide_half: Vec<f32>,
    /// How far the elastomer carries a contact, pixels.
    pub reach_px: usize,
}

impl Tables {
    fn new(config: &DigitConfig, background: &image::RgbImage) -> Self {
        let (w, h) = (config.width, config.height);
        let ambient = background.pixels().map(|p| p.0.map(|c| f32::from(c) * config.ka)).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(0x07ac_711e);
        let to_px = config.texture_sigma_m / config.pixel_m();
        let texture_px = (0..w * h)
            .map(|_| {
                let n: f32 = StandardNormal.sample(&mut rng);
                to_px * n
            })
            .collect();
        let sigma = config.camera_noise_levels;
        let camera_noise = (0..3 * (w + NOISE_MARGIN) * (h + NOISE_MARGIN))
            .map(|_| {
                let n: f32 = StandardNormal.sample(&mut rng);
                (sigma * n).round().clamp(-127.0, 127.0) as i8
            })
            .collect();
        let leds = config
            .lights
            .iter()
            .map(|l| {
                let n = l.direction.iter().map(|v| v * v).sum::<f32>().sqrt();
                Led { direction: l.direction.map(|v| v / n), color: l.color, kd: l.kd, ks: l.ks }
            })
            .collect();
        let s = config.scale();
        let window = |px: usize| ((px as f32 * s).round() as usize).max(1);
        let (nw, ww) = (window(config.narrow_kernel_px), window(config.wide_kernel_px));
        let (ns, ws) = (config.narrow_sigma_px * s, config.wide_sigma_px * s);
        // How far the filters carry the contact: the truncated windows exactly their half width
        // per round (at half resolution two pixels more, for the 2 × 2 means and the
        // interpolation); the recursive Gaussian's tails, 4 σ (below 1e-4 of the peak).
        let per_round = match config.smoothing {
            Smoothing::Exact => config.wide_kernel_px as f32 * 0.5 + 1.0,
            Smoothing::HalfResolution => config.wide_kernel_px as f32 * 0.5 + 3.0,
            Smoothing::Recursive => 4.0 * config.wide_sigma_px,
        };
        Self {
            ambient,
            texture_px,
            camera_noise,
            leds,
            narrow: gaussian_kernel(nw, ns),
            wide: gaussian_kernel(ww, ws),
            narrow_half: gaussian_kernel(nw.div_ceil(2), ns * 0.5),
            wide_half: gaussian_kernel(ww.div_ceil(2), ws * 0.5),
            reach_px: (config.iterations as f32 * per_round * s).ceil() as usize + 2,
        }
    }
}

/// The camera noise window a frame's seed picks: a pixel offset into [`Tables::camera_noise`].
pub fn camera_noise_offset(seed: u64) -> (usize, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (rand::Rng::random_range(&mut rng, 0..NOISE_MARGIN), rand::Rng::random_range(&mut rng, 0..NOISE_MARGIN))
}

/// Renders DIGIT frames. Holds the precomputed gel at rest and scratch buffers, so a frame
/// allocates nothing but its output.
pub struct Renderer {
    config: DigitConfig,
    tables: Tables,
    /// The gel at rest, shaded (RGB floats, before the blur).
    rest_shaded: Vec<f32>,
    /// The gel at rest, blurred, to u8 (before the camera's noise).
    rest_rgb: Vec<u8>,
    work: Work,
}

/// Per-frame buffers, kept: fresh allocations cost page faults every frame.
#[derive(Default)]
struct Work {
    /// The shaded floats the blur reads: the contact's, in a ring of the rest image's.
    shaded: Vec<f32>,
    /// The elastomer's region: pressed depth, the two Gaussians, the surface, scratch.
    pressed: Vec<f32>,
    narrow: Vec<f32>,
    wide: Vec<f32>,
    surface: Vec<f32>,
    scratch: Vec<f32>,
    wide_scratch: Vec<f32>,
    small: Vec<f32>,
    /// Heights of the shaded rectangle with a one-pixel border.
    height: Vec<f32>,
    /// The blur's horizontal pass.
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
        let tables = Tables::new(&config, background);
        let (w, h) = (config.width, config.height);
        let full = Rect::full(w, h);
        let mut work = Work::default();
        let mut rest_shaded = vec![0.0; w * h * 3];
        let at_rest = Surface { pressed: None, region: None };
        shade_rect(&config, &tables, &at_rest, full, &mut work.height, &mut rest_shaded, full);
        let mut rest_rgb = vec![0; w * h * 3];
        blur3(&rest_shaded, full, w, h, full, &mut work.blurred_rows, None, &mut rest_rgb);
        Ok(Self { config, tables, rest_shaded, rest_rgb, work })
    }

    /// The settings.
    pub fn config(&self) -> &DigitConfig {
        &self.config
    }

    /// What the renderer precomputed (for the GPU path).
    pub fn tables(&self) -> &Tables {
        &self.tables
    }

    /// A frame from `depth_m`: for each pixel the distance from the sensor's camera to the
    /// nearest geometry along its axis, m (row-major, `width × height`; infinity where there is
    /// nothing). `seed` chooses the camera's noise.
    pub fn render(&mut self, depth_m: &[f32], seed: u64) -> Result<Frame, TactileError> {
        let mut frame = Frame::default();
        self.render_into(depth_m, seed, &mut frame)?;
        Ok(frame)
    }

    /// As [`Renderer::render`], into `frame`'s buffers (a frame rendered into again allocates
    /// nothing).
    pub fn render_into(&mut self, depth_m: &[f32], seed: u64, frame: &mut Frame) -> Result<(), TactileError> {
        let (w, h) = (self.config.width, self.config.height);
        let contact = pressed_depth(&self.config, depth_m, &mut frame.pressed_m)?;
        (frame.width, frame.height) = (w, h);
        frame.rgb.resize(w * h * 3, 0);
        let noise = CameraNoise { table: &self.tables.camera_noise, width: w, offset: camera_noise_offset(seed) };
        noise.add(&self.rest_rgb, &mut frame.rgb);
        if let Some(contact) = contact {
            let region = self.elastomer_region(contact);
            let work = &mut self.work;
            elastomer(&self.config, &self.tables, &frame.pressed_m, region, contact, work);
            let surface = Surface { pressed: Some(&frame.pressed_m), region: Some((region, &work.surface)) };
            // Where the gel moves visibly: the filters' reach is their windows' whole width, but
            // their tails fall below a millionth of the press long before it. Normals read one
            // pixel around, the blur one more: the blurred pixels are the shaded ones grown by
            // one, and read the rest image's shading one pixel further out.
            let moved = visible_motion(&work.surface, region, contact);
            let shaded = moved.grow(1, w, h);
            let (blurred, read) = (shaded.grow(1, w, h), shaded.grow(2, w, h));
            work.shaded.resize(read.width() * read.height() * 3, 0.0);
            copy_ring(&self.rest_shaded, w, read, shaded, &mut work.shaded);
            shade_rect(&self.config, &self.tables, &surface, shaded, &mut work.height, &mut work.shaded, read);
            blur3(&work.shaded, read, w, h, blurred, &mut work.blurred_rows, Some(&noise), &mut frame.rgb);
        }
        Ok(())
    }

    /// The contact's bounding box grown by the filters' reach. At half resolution on even
    /// pixels (the image's size is even), so its 2 × 2 means are the whole image's.
    fn elastomer_region(&self, contact: Rect) -> Rect {
        let (w, h) = (self.config.width, self.config.height);
        let r = contact.grow(self.tables.reach_px, w, h);
        if self.config.smoothing != Smoothing::HalfResolution {
            return r;
        }
        let even_up = |v: usize| v + v % 2;
        Rect { x0: r.x0 - r.x0 % 2, y0: r.y0 - r.y0 % 2, x1: even_up(r.x1), y1: even_up(r.y1) }
    }
}

/// The part of `region` where the gel's displacement `surface` exceeds a millionth of its
/// largest, with the `contact` rectangle (its shadow) included.
fn visible_motion(surface: &[f32], region: Rect, contact: Rect) -> Rect {
    vectorised(
        #[inline(always)]
        || visible_motion_within(surface, region, contact),
    )
}

/// [`visible_motion`], inlined into code for the vector unit found at run time.
#[inline(always)]
fn visible_motion_within(surface: &[f32], region: Rect, contact: Rect) -> Rect {
    let rw = region.width();
    let threshold = 1e-6 * peak_magnitude(surface);
    let mut moved = contact;
    for (row, values) in surface.chunks_exact(rw).enumerate() {
        if let Some((first, last)) = span_where(values, |v| v.abs() > threshold) {
            let y = region.y0 + row;
            moved = Rect {
                x0: moved.x0.min(region.x0 + first),
                y0: moved.y0.min(y),
                x1: moved.x1.max(region.x0 + last + 1),
                y1: moved.y1.max(y + 1),
            };
        }
    }
    moved
}

/// `f` compiled for the vector unit found at run time (AVX-512 or AVX2 + FMA where present): an
/// `#[inline(always)]` closure's body is inlined into the function `pulp` compiles for that unit.
/// (A closure handed to `pulp::Arch::dispatch` as it is was called through an `FnOnce::call_once`
/// shim that was not inlined, and ran as baseline SSE2 code.)
#[inline(always)]
fn vectorised<R>(f: impl FnMut() -> R) -> R {
    struct Op<F>(F);
    impl<R, F: FnMut() -> R> pulp::WithSimd for Op<F> {
        type Output = R;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(mut self, _simd: S) -> R {
            (self.0)()
        }
    }
    pulp::Arch::new().dispatch(Op(f))
}

/// The first and last index where `f` holds, if any. A block at a time, without branches
/// inside a block (vectorised), from either end: the pixels between are not read.
#[inline(always)]
fn span_where(values: &[f32], f: impl Fn(f32) -> bool + Copy) -> Option<(usize, usize)> {
    const BLOCK: usize = 16;
    let hit = |block: &[f32]| block.iter().fold(false, |any, v| any | f(*v));
    let first_block = values.chunks(BLOCK).position(hit)?;
    let first = first_block * BLOCK + values[first_block * BLOCK..].iter().position(|v| f(*v)).expect("a hit");
    // Blocks from the end, aligned to it.
    let last_block = values.rchunks(BLOCK).position(hit).expect("a hit");
    let end = values.len() - last_block * BLOCK;
    let last = values[..end].iter().rposition(|v| f(*v)).expect("a hit");
    Some((first, last))
}

/// The pressed depth `max(min_depth + thickness − depth, 0)`, after checking the map; and the
/// smallest rectangle around the pressed pixels, if any. A row at a time.
pub fn pressed_depth(
    config: &DigitConfig,
    depth_m: &[f32],
    pressed: &mut Vec<f32>,
) -> Result<Option<Rect>, TactileError> {
    let (w, h) = (config.width, config.height);
    if depth_m.len() != w * h {
        return Err(TactileError::Input(format!("depth map has {} values: expected {w}×{h}", depth_m.len())));
    }
    let max_depth = config.max_depth_m();
    pressed.resize(w * h, 0.0);
    // Compiled for the vector unit found at run time: the whole map is read every frame.
    vectorised(
        #[inline(always)]
        || pressed_rows(w, max_depth, depth_m, pressed),
    )
}

/// [`pressed_depth`]'s pass over the rows, once the map's size is checked.
#[inline(always)]
fn pressed_rows(w: usize, max_depth: f32, depth_m: &[f32], pressed: &mut [f32]) -> Result<Option<Rect>, TactileError> {
    let mut contact: Option<Rect> = None;
    for (y, (row, depth)) in pressed.chunks_exact_mut(w).zip(depth_m.chunks_exact(w)).enumerate() {
        // Three passes over the row, each vectorised and without branches, while it is in the
        // L1 cache: the pressed depth (`max` drops a NaN), whether the depth has a NaN, and the
        // peak. (One pass keeping the peak and the NaN flags in arrays left them on the stack,
        // a store and a load a block.) The ends of the contact are looked for only in a row
        // that has one.
        row.iter_mut().zip(depth).for_each(|(p, d)| *p = (max_depth - d).max(0.0));
        if depth.iter().fold(false, |nan, d| nan | d.is_nan()) {
            let x = depth.iter().position(|d| d.is_nan()).expect("seen");
            return Err(TactileError::Input(format!("depth map is NaN at pixel ({x}, {y})")));
        }
        if peak(row) > 0.0 {
            let (first, last) = span_where(row, |v| v > 0.0).expect("a positive peak");
            contact = Some(match contact {
                None => Rect { x0: first, y0: y, x1: last + 1, y1: y + 1 },
                Some(r) => Rect { x0: r.x0.min(first), x1: r.x1.max(last + 1), y1: y + 1, ..r },
            });
        }
    }
    Ok(contact)
}

/// The gel's surface over a rectangle: the pressed depth (for the internal shadow) and the
/// elastomer's displacement over its region; neither at rest.
struct Surface<'a> {
    pressed: Option<&'a [f32]>,
    region: Option<(Rect, &'a [f32])>,
}

/// The gel surface's displacement towards the camera over `region`, m, into `work.surface`:
/// `2·narrow − wide`, each the iterated, renormalised, floored Gaussian of the pressed depth. At
/// half resolution the rounds run on the 2 × 2 means of the pressed depth, with the kernels
/// halved, and the surface is interpolated back up once.
fn elastomer(config: &DigitConfig, tables: &Tables, pressed: &[f32], region: Rect, contact: Rect, work: &mut Work) {
    let w = config.width;
    // The contact in the region's pixels: the pressed depth is zero outside it.
    let mut support = Rect {
        x0: contact.x0 - region.x0,
        y0: contact.y0 - region.y0,
        x1: contact.x1 - region.x0,
        y1: contact.y1 - region.y0,
    };
    work.pressed.clear();
    for row in region.rows(w) {
        work.pressed.extend_from_slice(&pressed[row]);
    }
    let peak = peak(&work.pressed);
    let half = config.smoothing == Smoothing::HalfResolution;
    let mut width = region.width();
    if half {
        downsample2(&work.pressed, width, &mut work.small);
        std::mem::swap(&mut work.pressed, &mut work.small);
        width /= 2;
        support =
            Rect { x0: support.x0 / 2, y0: support.y0 / 2, x1: support.x1.div_ceil(2), y1: support.y1.div_ceil(2) };
    }
    let s = config.scale();
    let pressed = &work.pressed;
    let rounds = |which: Which, out: &mut Vec<f32>, scratch: &mut Vec<f32>| {
        let smoother = match (config.smoothing, which) {
            (Smoothing::Exact, Which::Narrow) => Smoother::Exact(&tables.narrow),
            (Smoothing::Exact, Which::Wide) => Smoother::Exact(&tables.wide),
            (Smoothing::HalfResolution, Which::Narrow) => Smoother::Exact(&tables.narrow_half),
            (Smoothing::HalfResolution, Which::Wide) => Smoother::Exact(&tables.wide_half),
            (Smoothing::Recursive, Which::Narrow) => Smoother::Recursive(config.narrow_sigma_px * s),
            (Smoothing::Recursive, Which::Wide) => Smoother::Recursive(config.wide_sigma_px * s),
        };
        let iterations = config.iterations;
        pulp::Arch::new().dispatch(Rounds { pressed, width, support, peak, iterations, smoother, out, scratch })
    };
    // The two Gaussians are independent: on two threads they run side by side.
    let supports: [Rect; 2] = rayon::join(
        || rounds(Which::Narrow, &mut work.narrow, &mut work.scratch),
        || rounds(Which::Wide, &mut work.wide, &mut work.wide_scratch),
    )
    .into();
    // 2·narrow − wide, each read only where it can be non-zero.
    let surface = if half { &mut work.small } else { &mut work.surface };
    surface.clear();
    surface.resize(work.pressed.len(), 0.0);
    for (map, rect, factor) in [(&work.wide, supports[1], -1.0), (&work.narrow, supports[0], 2.0)] {
        for row in rect.rows(width) {
            surface[row.clone()].iter_mut().zip(&map[row]).for_each(|(s, v)| *s += factor * v);
        }
    }
    if half {
        upsample2(&work.small, width, &mut work.surface, &mut work.scratch);
    }
}

#[derive(Clone, Copy)]
enum Which {
    Narrow,
    Wide,
}

/// One Gaussian, as the settings choose it.
#[derive(Clone, Copy)]
enum Smoother<'a> {
    Exact(&'a [f32]),
    Recursive(f32),
}

/// The rounds of one Gaussian: smooth, renormalise to the pressed depth's peak, floor at the
/// pressed depth. A `pulp` operation: compiled for the vector unit found at run time (AVX2 + FMA
/// where present), with the filters inlined into it.
struct Rounds<'a> {
    pressed: &'a [f32],
    width: usize,
    /// Where the pressed depth is not zero.
    support: Rect,
    peak: f32,
    iterations: usize,
    smoother: Smoother<'a>,
    out: &'a mut Vec<f32>,
    scratch: &'a mut Vec<f32>,
}

impl pulp::WithSimd for Rounds<'_> {
    /// Where the result can be non-zero; elsewhere `out` holds whatever it held.
    type Output = Rect;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Rect {
        let (d, w) = (self.out, self.width);
        let h = self.pressed.len() / w;
        // Zero outside `support`, which each round of a truncated window spreads by its half
        // width: only that rectangle is smoothed (the same sums: the zeros around add nothing),
        // the first round straight from the pressed depth.
        let mut support = self.support;
        match self.smoother {
            Smoother::Exact(kernel) => {
                d.resize(self.pressed.len(), 0.0);
                for round in 0..self.iterations {
                    let grown = support.grow(kernel.len() / 2 + 1, w, h);
                    let source = (round == 0).then_some(self.pressed);
                    gaussian_exact_within(d, source, w, support, grown, kernel, self.scratch);
                    support = grown;
                    renormalise(d, self.pressed, self.peak, support, w);
                }
            }
            Smoother::Recursive(sigma) => {
                d.clear();
                d.extend_from_slice(self.pressed);
                support = Rect::full(w, h);
                for _ in 0..self.iterations {
                    gaussian_recursive(d, w, sigma);
                    renormalise(d, self.pressed, self.peak, support, w);
                }
            }
        }
        support
    }
}

/// A round's end: `d` renormalised to the pressed depth's `peak` and floored at the pressed
/// depth, over `support`, where it can be non-zero (only that is read).
#[inline(always)]
fn renormalise(d: &mut [f32], pressed: &[f32], peak_m: f32, support: Rect, w: usize) {
    let smoothed_peak = support.rows(w).fold(0.0f32, |m, row| m.max(peak(&d[row])));
    let r = if smoothed_peak > 0.0 { peak_m / smoothed_peak } else { 1.0 };
    for row in support.rows(w) {
        d[row.clone()].iter_mut().zip(&pressed[row]).for_each(|(v, p)| *v = (r * *v).max(*p));
    }
}

/// Shades `rect` into `shaded` (interleaved RGB floats over `shaded_rect`, which covers `rect`):
/// ambient background, the internal shadow where pressed, three Phong LEDs on the textured
/// surface's normals.
fn shade_rect(
    config: &DigitConfig,
    tables: &Tables,
    surface: &Surface,
    rect: Rect,
    height: &mut Vec<f32>,
    shaded: &mut [f32],
    shaded_rect: Rect,
) {
    let (w, h) = (config.width, config.height);
    // Heights in pixel units with a one-pixel border: real neighbours inside the image, the
    // edge repeated outside it (one-sided differences there).
    let (hw, hh) = (rect.width() + 2, rect.height() + 2);
    height.resize(hw * hh, 0.0);
    let inv_px = 1.0 / config.pixel_m();
    height.par_chunks_mut(hw).enumerate().for_each(|(row, out)| {
        let y = (rect.y0 + row).saturating_sub(1).min(h - 1);
        let texture = &tables.texture_px[y * w..][..w];
        // out[i] is column rect.x0 + i − 1, clamped into the image.
        out[1..hw - 1].copy_from_slice(&texture[rect.x0..rect.x1]);
        (out[0], out[hw - 1]) = (texture[rect.x0.saturating_sub(1)], texture[rect.x1.min(w - 1)]);
        if let Some((region, displacement)) = surface.region
            && (region.y0..region.y1).contains(&y)
        {
            let d = &displacement[(y - region.y0) * region.width()..][..region.width()];
            let (a, b) = (region.x0.max(rect.x0), region.x1.min(rect.x1));
            if a < b {
                let inner = out[a - rect.x0 + 1..b - rect.x0 + 1].iter_mut();
                inner.zip(&d[a - region.x0..b - region.x0]).for_each(|(o, d)| *o += d * inv_px);
            }
            // The border columns, where they repeat a column the region covers.
            for (i, x) in [(0, rect.x0.saturating_sub(1)), (hw - 1, rect.x1.min(w - 1))] {
                if (region.x0..region.x1).contains(&x) {
                    out[i] += d[x - region.x0] * inv_px;
                }
            }
        }
    });
    let height = &*height;
    let inv_thickness = 1.0 / config.elastomer_thickness_m;
    let arch = pulp::Arch::new();
    let stride = shaded_rect.width() * 3;
    let rows = (rect.y0 - shaded_rect.y0) * stride..(rect.y1 - shaded_rect.y0) * stride;
    let columns = (rect.x0 - shaded_rect.x0) * 3..(rect.x1 - shaded_rect.x0) * 3;
    shaded[rows].par_chunks_mut(stride).enumerate().for_each(|(row, out)| {
        let y = rect.y0 + row;
        let xs = rect.x0..rect.x1;
        let pressed = surface.pressed.map(|p| &p[y * w..][xs.clone()]);
        arch.dispatch(ShadeRow {
            up: &height[row * hw..][..hw],
            mid: &height[(row + 1) * hw..][..hw],
            down: &height[(row + 2) * hw..][..hw],
            ambient: &tables.ambient[y * w..][xs.clone()],
            pressed,
            leds: &tables.leds,
            inv_thickness,
            shininess: config.shininess,
            out: &mut out[columns.clone()],
        });
    });
}

/// Pixels shaded at once: fixed-size arrays on the stack that the compiler vectorises.
const CHUNK: usize = 64;

/// One row of the shaded rectangle as a `pulp` operation: its body is inlined into a function
/// compiled for the vector unit `pulp` detects.
struct ShadeRow<'a> {
    /// Heights of the rows above, at and below, each with one pixel either side.
    up: &'a [f32],
    mid: &'a [f32],
    down: &'a [f32],
    ambient: &'a [[f32; 3]],
    pressed: Option<&'a [f32]>,
    leds: &'a [Led],
    inv_thickness: f32,
    shininess: f32,
    out: &'a mut [f32],
}

impl pulp::WithSimd for ShadeRow<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let n = self.ambient.len();
        let mut start = 0;
        while start < n {
            let len = CHUNK.min(n - start);
            let (mut nx, mut ny, mut nz) = ([0.0f32; CHUNK], [0.0f32; CHUNK], [0.0f32; CHUNK]);
            let (mut r, mut g, mut b) = ([0.0f32; CHUNK], [0.0f32; CHUNK], [0.0f32; CHUNK]);
            // The gel moves towards the camera where pressed: the normal of its depth
            // z = −height is (∂h/∂x, ∂h/∂y, 1), normalised. Central differences.
            let (left, right) = (&self.mid[start..][..len], &self.mid[start + 2..][..len]);
            let (up, down) = (&self.up[start + 1..][..len], &self.down[start + 1..][..len]);
            let ambient = &self.ambient[start..][..len];
            for i in 0..len {
                let dx = 0.5 * (right[i] - left[i]);
                let dy = 0.5 * (down[i] - up[i]);
                let inv = 1.0 / (dx * dx + dy * dy + 1.0).sqrt();
                (nx[i], ny[i], nz[i]) = (dx * inv, dy * inv, inv);
                (r[i], g[i], b[i]) = (ambient[i][0], ambient[i][1], ambient[i][2]);
            }
            if let Some(pressed) = self.pressed {
                let pressed = &pressed[start..][..len];
                for i in 0..len {
                    let shadow = 1.0 - (pressed[i] * self.inv_thickness).clamp(0.0, 1.0);
                    (r[i], g[i], b[i]) = (r[i] * shadow, g[i] * shadow, b[i] * shadow);
                }
            }
            let normals = [&nx[..len], &ny[..len], &nz[..len]];
            let colours = [&mut r[..len], &mut g[..len], &mut b[..len]];
            if self.shininess == 5.0 {
                // The published exponent, multiplied out so the loop stays vectorised.
                light(self.leds, normals, colours, |v| v * v * v * v * v);
            } else {
                light(self.leds, normals, colours, |v| v.powf(self.shininess));
            }
            for (i, px) in self.out[start * 3..(start + len) * 3].chunks_exact_mut(3).enumerate() {
                px.copy_from_slice(&[r[i], g[i], b[i]]);
            }
            start += len;
        }
    }
}

/// The LEDs over a chunk of pixels: for each, `c ← (1 − α) c + α · colour` with
/// `α = kd·max(n·l, 0) + ks·(R·V)^e` and `R·V = (2 (n·l) n − l)_z` for V the camera axis.
#[inline(always)]
fn light(leds: &[Led], [nx, ny, nz]: [&[f32]; 3], [r, g, b]: [&mut [f32]; 3], specular: impl Fn(f32) -> f32) {
    let n = nx.len();
    let (ny, nz, r, g, b) = (&ny[..n], &nz[..n], &mut r[..n], &mut g[..n], &mut b[..n]);
    for led in leds {
        let l = led.direction;
        for i in 0..n {
            let dot = nx[i] * l[0] + ny[i] * l[1] + nz[i] * l[2];
            let rv = (2.0 * dot * nz[i] - l[2]).max(0.0);
            let alpha = dot.max(0.0) * led.kd + specular(rv) * led.ks;
            let keep = 1.0 - alpha;
            r[i] = (keep * r[i] + alpha * led.color[0]).clamp(0.0, 255.0);
            g[i] = (keep * g[i] + alpha * led.color[1]).clamp(0.0, 255.0);
            b[i] = (keep * b[i] + alpha * led.color[2]).clamp(0.0, 255.0);
        }
    }
}

/// 2²³: a float in [0, 2²³) plus this holds its nearest integer in its low mantissa bits.
const ROUNDING: f32 = 8_388_608.0;

/// The 3 × 3 Gaussian blur's weights (σ 1 px).
pub fn blur_weights() -> [f32; 3] {
    let e = (-0.5f32).exp();
    [e / (1.0 + 2.0 * e), 1.0 / (1.0 + 2.0 * e), e / (1.0 + 2.0 * e)]
}

/// The final 3 × 3 Gaussian blur (edges clamped) over `rect`, to u8 in the full-image `out`
/// with the camera's noise added, if given. `src` holds RGB floats over `src_rect`, which covers
/// `rect` grown by one pixel within the image.
#[allow(clippy::too_many_arguments)]
fn blur3(
    src: &[f32],
    src_rect: Rect,
    w: usize,
    h: usize,
    rect: Rect,
    rows: &mut Vec<f32>,
    noise: Option<&CameraNoise>,
    out: &mut [u8],
) {
    let k = blur_weights();
    // Horizontal pass over the rectangle's columns, on its rows and one either side.
    let (ry0, ry1) = (rect.y0.saturating_sub(1), (rect.y1 + 1).min(h));
    let stride = rect.width() * 3;
    let src_stride = src_rect.width() * 3;
    rows.resize((ry1 - ry0) * stride, 0.0);
    let (x0, x1, sx0) = (rect.x0, rect.x1, src_rect.x0);
    // Each row's passes compiled for the vector unit found at run time.
    rows.par_chunks_mut(stride).enumerate().for_each(|(row, dst)| {
        vectorised(
            #[inline(always)]
            || {
                let src = &src[(ry0 + row - src_rect.y0) * src_stride..][..src_stride];
                // Columns with both neighbours inside the image, as flat slices: the neighbours'
                // values are 3 floats (one pixel) away.
                let (inner0, inner1) = (x0.max(1), x1.min(w - 1));
                if inner0 < inner1 {
                    let (lo, hi) = (3 * (inner0 - sx0), 3 * (inner1 - sx0));
                    let out = &mut dst[3 * (inner0 - x0)..3 * (inner1 - x0)];
                    let (l, c, r) = (&src[lo - 3..hi - 3], &src[lo..hi], &src[lo + 3..hi + 3]);
                    for (o, ((l, c), r)) in out.iter_mut().zip(l.iter().zip(c).zip(r)) {
                        *o = k[0] * l + k[1] * c + k[2] * r;
                    }
                }
                // The image's edge columns repeat themselves.
                for x in [0, w - 1] {
                    if (x0..x1).contains(&x) {
                        let (l, r) = (x.saturating_sub(1) - sx0, (x + 1).min(w - 1) - sx0);
                        let xs = x - sx0;
                        for c in 0..3 {
                            dst[3 * (x - x0) + c] =
                                k[0] * src[3 * l + c] + k[1] * src[3 * xs + c] + k[2] * src[3 * r + c];
                        }
                    }
                }
            },
        )
    });
    let rows = &*rows;
    out[rect.y0 * w * 3..rect.y1 * w * 3].par_chunks_mut(w * 3).enumerate().for_each(|(row, dst)| {
        vectorised(
            #[inline(always)]
            || {
                let y = rect.y0 + row;
                let (u, d) = (y.saturating_sub(1) - ry0, (y + 1).min(h - 1) - ry0);
                let (a, b, c) = (
                    &rows[u * stride..][..stride],
                    &rows[(y - ry0) * stride..][..stride],
                    &rows[d * stride..][..stride],
                );
                let dst = &mut dst[x0 * 3..x1 * 3];
                for (o, ((a, b), c)) in dst.iter_mut().zip(a.iter().zip(b).zip(c)) {
                    // Rounded to nearest, ties to even: adding 2²³ leaves the integer in the
                    // float's low mantissa bits (a float-to-u8 cast is not vectorised; `round` is a
                    // libm call).
                    *o = ((k[0] * a + k[1] * b + k[2] * c).clamp(0.0, 255.0) + ROUNDING).to_bits() as u8;
                }
                if let Some(noise) = noise {
                    let n = &noise.row(y)[x0 * 3..x1 * 3];
                    dst.iter_mut().zip(n).for_each(|(p, n)| *p = add_noise(*p, *n));
                }
            },
        )
    });
}

/// `level + noise`, saturating: through i16, which vectorises (`u8::saturating_add_signed`
/// branches on the sign and does not).
#[inline(always)]
fn add_noise(level: u8, noise: i8) -> u8 {
    (i16::from(level) + i16::from(noise)).clamp(0, 255) as u8
}

/// The window of the camera's noise table one frame reads.
struct CameraNoise<'a> {
    table: &'a [i8],
    width: usize,
    offset: (usize, usize),
}

impl CameraNoise<'_> {
    /// Row `y`'s noise, one value a byte of the image row.
    fn row(&self, y: usize) -> &[i8] {
        let (ox, oy) = self.offset;
        &self.table[(y + oy) * 3 * (self.width + NOISE_MARGIN) + 3 * ox..][..3 * self.width]
    }

    /// `out = image + noise`, saturating.
    fn add(&self, image: &[u8], out: &mut [u8]) {
        out.par_chunks_mut(self.width * 3).zip(image.par_chunks(self.width * 3)).enumerate().for_each(
            |(y, (out, image))| {
                vectorised(
                    #[inline(always)]
                    || out.iter_mut().zip(image).zip(self.row(y)).for_each(|((o, p), n)| *o = add_noise(*p, *n)),
                )
            },
        );
    }
}

/// Copies the pixels of `outer` outside `inner` from the full-image `image` (`w` wide) into
/// `out`, which covers `outer`.
fn copy_ring(image: &[f32], w: usize, outer: Rect, inner: Rect, out: &mut [f32]) {
    let stride = outer.width() * 3;
    for y in outer.y0..outer.y1 {
        let src = &image[(y * w + outer.x0) * 3..][..stride];
        let dst = &mut out[(y - outer.y0) * stride..][..stride];
        if (inner.y0..inner.y1).contains(&y) {
            let (left, right) = (3 * (inner.x0 - outer.x0), 3 * (inner.x1 - outer.x0));
            dst[..left].copy_from_slice(&src[..left]);
            dst[right..].copy_from_slice(&src[right..]);
        } else {
            dst.copy_from_slice(src);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Contact, contacts};

    /// The same frame computed over the whole image at once, as the GPU path does.
    fn whole_image(renderer: &mut Renderer, depth: &[f32], seed: u64) -> Vec<u8> {
        let config = renderer.config.clone();
        let (w, h) = (config.width, config.height);
        let full = Rect::full(w, h);
        let mut work = Work::default();
        let mut pressed = vec![];
        pressed_depth(&config, depth, &mut pressed).unwrap();
        // Every pixel a possible contact: each round convolves the whole image.
        elastomer(&config, &renderer.tables, &pressed, full, full, &mut work);
        let surface = Surface { pressed: Some(&pressed), region: Some((full, &work.surface)) };
        let mut shaded = vec![0.0; w * h * 3];
        let mut height = vec![];
        shade_rect(&config, &renderer.tables, &surface, full, &mut height, &mut shaded, full);
        let mut rgb = vec![0; w * h * 3];
        let noise = CameraNoise { table: &renderer.tables.camera_noise, width: w, offset: camera_noise_offset(seed) };
        blur3(&shaded, full, w, h, full, &mut vec![], Some(&noise), &mut rgb);
        rgb
    }

    #[test]
    fn span_where_finds_the_first_and_last_hit_as_a_scan_does() {
        // Lengths around the 16-value blocks, hits at every pair of positions (and none).
        for n in [0, 1, 15, 16, 17, 31, 33, 64, 70] {
            for (a, b) in (0..n).flat_map(|a| (a..n).map(move |b| (a, b))) {
                let mut values = vec![0.0f32; n];
                (values[a], values[b]) = (1.0, 2.0);
                assert_eq!(span_where(&values, |v| v > 0.0), Some((a, b)), "n {n}, hits at {a} and {b}");
            }
            assert_eq!(span_where(&vec![0.0; n], |v| v > 0.0), None);
        }
    }

    #[test]
    fn the_contact_region_meets_the_rest_image_without_a_seam() {
        for smoothing in [Smoothing::Exact, Smoothing::HalfResolution, Smoothing::Recursive] {
            let config = DigitConfig { smoothing, ..DigitConfig::with_size(160, 120) };
            let mut r = Renderer::new(config.clone()).unwrap();
            // Off-centre, so the region is clipped by the image on one side only; and a second
            // contact elsewhere, so the first frame's region must be restored.
            for (centre, seed) in [([0.0025, 0.0015], 4), ([-0.003, 0.0], 5)] {
                let depth = contacts::depth_map(&config, Contact::Sphere { radius_m: 0.003 }, centre, 0.001);
                let frame = r.render(&depth, seed).unwrap();
                let expected = whole_image(&mut r, &depth, seed);
                if smoothing == Smoothing::Recursive {
                    // The recursive Gaussian's tails run on beyond the region, below 1e-4 of the
                    // peak: a level at most, rarely.
                    let differing = frame.rgb.iter().zip(&expected).filter(|(a, b)| a != b).count();
                    assert!(differing * 1000 <= expected.len(), "{smoothing:?}: {differing} bytes differ");
                    assert!(frame.rgb.iter().zip(&expected).all(|(a, b)| a.abs_diff(*b) <= 1));
                } else {
                    assert!(frame.rgb == expected, "{smoothing:?}: the region differs from the whole image");
                }
            }
        }
    }
}

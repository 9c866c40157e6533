//! Depth maps of canonical contacts, as the sensor's camera would see them (orthographic over
//! the small gel): a sphere, a cube's edge, a flat face. For tests, benchmarks and `mason tactile`.

use crate::DigitConfig;

/// What presses on the gel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Contact {
    /// A sphere of this radius, m.
    Sphere {
        /// Radius, m.
        radius_m: f32,
    },
    /// A cube's edge running along the image's y axis, the faces at ±45°.
    Edge,
    /// A flat face covering the gel (a block pressed squarely).
    Face,
}

/// The depth map of `contact` centred at `(x, y)` m from the gel centre, pressed `press_m` into
/// the gel (0: just touching). Infinity where the camera sees nothing.
pub fn depth_map(config: &DigitConfig, contact: Contact, centre_m: [f32; 2], press_m: f32) -> Vec<f32> {
    let (w, h) = (config.width, config.height);
    let px = config.pixel_m();
    let nearest = config.max_depth_m() - press_m;
    let mut depth = vec![f32::INFINITY; w * h];
    for y in 0..h {
        for x in 0..w {
            let gx = (x as f32 + 0.5 - w as f32 * 0.5) * px - centre_m[0];
            let gy = (y as f32 + 0.5 - h as f32 * 0.5) * px - centre_m[1];
            depth[y * w + x] = match contact {
                Contact::Sphere { radius_m } => {
                    let rho2 = gx * gx + gy * gy;
                    if rho2 < radius_m * radius_m {
                        nearest + radius_m - (radius_m * radius_m - rho2).sqrt()
                    } else {
                        f32::INFINITY
                    }
                }
                Contact::Edge => nearest + gx.abs(),
                Contact::Face => nearest,
            };
        }
    }
    depth
}

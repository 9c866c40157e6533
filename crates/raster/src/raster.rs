use glam::Vec3;

use crate::Camera;

/// Depth along the optical axis per pixel, metres; `f32::INFINITY` where nothing was drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row-major depths, metres.
    pub depth_m: Vec<f32>,
}

impl DepthImage {
    /// An image with nothing drawn.
    pub fn empty(width: u32, height: u32) -> Self {
        Self { width, height, depth_m: vec![f32::INFINITY; (width * height) as usize] }
    }

    /// The depth at pixel `(x, y)`.
    pub fn at(&self, x: u32, y: u32) -> f32 {
        self.depth_m[(y * self.width + x) as usize]
    }

    /// Number of pixels where something was drawn.
    pub fn covered(&self) -> usize {
        self.depth_m.iter().filter(|d| d.is_finite()).count()
    }
}

/// Clips a camera-frame triangle against the near plane `z = near` (Sutherland–Hodgman),
/// giving a convex polygon of 0, 3 or 4 vertices.
fn clip_near(tri: [Vec3; 3], near: f32) -> ([Vec3; 4], usize) {
    let mut out = [Vec3::ZERO; 4];
    let mut n = 0;
    for i in 0..3 {
        let (a, b) = (tri[i], tri[(i + 1) % 3]);
        let (a_in, b_in) = (a.z >= near, b.z >= near);
        if a_in {
            out[n] = a;
            n += 1;
        }
        if a_in != b_in {
            let t = (near - a.z) / (b.z - a.z);
            out[n] = a + (b - a) * t;
            n += 1;
        }
    }
    (out, n)
}

/// Rasterises a camera-frame triangle: calls `fragment(pixel_index, depth_m)` for every pixel
/// whose centre it covers in front of the near plane and within the far plane. Depth is
/// interpolated perspective-correctly (1/z is linear in screen space).
pub(crate) fn rasterize_triangle(camera: &Camera, tri: [Vec3; 3], mut fragment: impl FnMut(usize, f32)) {
    let (poly, n) = clip_near(tri, camera.near_m);
    for k in 1..n.saturating_sub(1) {
        let corners = [poly[0], poly[k], poly[k + 1]];
        let screen = corners.map(|p| {
            let (u, v) = camera.project(p);
            (u, v, 1.0 / p.z)
        });
        let [(x0, y0, w0), (x1, y1, w1), (x2, y2, w2)] = screen;
        let area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
        if area.abs() < 1e-12 || !area.is_finite() {
            continue;
        }
        let (w, h) = (camera.width as f32, camera.height as f32);
        let min_x = x0.min(x1).min(x2).floor().max(0.0) as u32;
        let max_x = x0.max(x1).max(x2).ceil().min(w) as u32;
        let min_y = y0.min(y1).min(y2).floor().max(0.0) as u32;
        let max_y = y0.max(y1).max(y2).ceil().min(h) as u32;
        let inv_area = 1.0 / area;
        for py in min_y..max_y {
            let cy = py as f32 + 0.5;
            for px in min_x..max_x {
                let cx = px as f32 + 0.5;
                // Barycentric weights from edge functions; the sign of `area` fixes the winding.
                let b0 = ((x1 - cx) * (y2 - cy) - (x2 - cx) * (y1 - cy)) * inv_area;
                let b1 = ((x2 - cx) * (y0 - cy) - (x0 - cx) * (y2 - cy)) * inv_area;
                let b2 = 1.0 - b0 - b1;
                if b0 < 0.0 || b1 < 0.0 || b2 < 0.0 {
                    continue;
                }
                let depth = 1.0 / (b0 * w0 + b1 * w1 + b2 * w2);
                if depth <= camera.far_m {
                    fragment((py * camera.width + px) as usize, depth);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glamx::Pose3;

    fn camera() -> Camera {
        Camera { world_from_camera: Pose3::IDENTITY, yfov_deg: 90.0, width: 100, height: 100, near_m: 0.1, far_m: 10.0 }
    }

    #[test]
    fn triangle_straddling_the_near_plane_is_clipped_not_dropped() {
        let mut hits = 0;
        let tri = [Vec3::new(-1.0, -1.0, -1.0), Vec3::new(1.0, -1.0, 2.0), Vec3::new(0.0, 1.0, 2.0)];
        rasterize_triangle(&camera(), tri, |_, z| {
            assert!(z >= 0.1 - 1e-4);
            hits += 1;
        });
        assert!(hits > 100, "{hits} pixels");
    }

    #[test]
    fn depth_is_perspective_correct_on_a_slanted_plane() {
        // The plane z = 1 + y (camera frame): at the pixel looking along the axis, depth is 1.
        let tri = [Vec3::new(-5.0, -0.9, 0.1), Vec3::new(5.0, -0.9, 0.1), Vec3::new(0.0, 4.0, 5.0)];
        let mut image = DepthImage::empty(100, 100);
        rasterize_triangle(&camera(), tri, |i, z| image.depth_m[i] = z);
        let cam = camera();
        let (u, v) = (50.5, 50.5);
        let d = image.at(50, 50);
        let p = cam.unproject(u, v, d);
        assert!((p.z - (1.0 + p.y)).abs() < 1e-3, "point {p} is not on the plane");
    }
}

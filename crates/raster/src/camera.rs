use glam::{Mat3, Vec3};
use glamx::Pose3;

/// A pinhole camera. Its frame follows the vision convention: x right, y down, z forward
/// (along the optical axis); `world_from_camera` places it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Pose of the camera frame in the world.
    pub world_from_camera: Pose3,
    /// Vertical field of view, degrees.
    pub yfov_deg: f32,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Geometry nearer than this along the optical axis is clipped, metres.
    pub near_m: f32,
    /// Geometry farther than this is not drawn, metres.
    pub far_m: f32,
}

impl Camera {
    /// A camera at `eye` looking at `target`, with `up` pointing up in the image. Looking along
    /// `up` itself (straight down at a plan), the image's up is the world's y, or x when `up` is y:
    /// the cross product alone is zero there, and the picture came out blank.
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3, yfov_deg: f32, width: u32, height: u32) -> Self {
        let z = (target - eye).normalize();
        let x = z.cross(up).try_normalize().unwrap_or_else(|| {
            let fallback = if up.cross(Vec3::Y).length_squared() > 1e-6 { Vec3::Y } else { Vec3::X };
            z.cross(fallback).normalize()
        });
        let y = z.cross(x);
        let rotation = glam::Quat::from_mat3(&Mat3::from_cols(x, y, z));
        Self {
            world_from_camera: Pose3::from_parts(eye, rotation),
            yfov_deg,
            width,
            height,
            near_m: 0.01,
            far_m: 100.0,
        }
    }

    /// Focal length in pixels (square pixels).
    pub fn focal_px(&self) -> f32 {
        0.5 * self.height as f32 / (0.5 * self.yfov_deg.to_radians()).tan()
    }

    /// Pixel coordinates (continuous, pixel centres at +0.5) of a camera-frame point with z > 0.
    pub fn project(&self, p_camera: Vec3) -> (f32, f32) {
        let f = self.focal_px();
        (f * p_camera.x / p_camera.z + 0.5 * self.width as f32, f * p_camera.y / p_camera.z + 0.5 * self.height as f32)
    }

    /// The camera-frame point on the ray through pixel position `(u, v)` at depth `z`.
    pub fn unproject(&self, u: f32, v: f32, z: f32) -> Vec3 {
        let f = self.focal_px();
        Vec3::new((u - 0.5 * self.width as f32) / f * z, (v - 0.5 * self.height as f32) / f * z, z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_camera_looking_straight_down_keeps_a_frame_with_world_y_up_in_the_image() {
        let camera = Camera::look_at(Vec3::new(0.5, 0.15, 3.0), Vec3::new(0.5, 0.15, 0.0), Vec3::Z, 45.0, 64, 48);
        let r = camera.world_from_camera.rotation;
        assert!(r.is_finite() && r.is_normalized(), "{r:?}");
        assert!((r * Vec3::Z).abs_diff_eq(-Vec3::Z, 1e-6), "looks down");
        // Image y points down, so world +y is up in the picture.
        assert!((r * Vec3::Y).abs_diff_eq(-Vec3::Y, 1e-6), "{:?}", r * Vec3::Y);
        let beside = Camera::look_at(Vec3::new(2.0, 0.0, 1.0), Vec3::ZERO, Vec3::Z, 45.0, 64, 48);
        assert!((beside.world_from_camera.rotation * Vec3::Y).z < 0.0, "world up is image up");
    }
}

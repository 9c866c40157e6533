//! A RealSense L515-like depth camera: scene depth from a pose, as the device reports it (metres
//! along the optical axis, 0 where nothing is in range), and as a 16-bit PNG in millimetres.

use image::{ImageBuffer, Luma};
use mason_raster::{Camera, Instance, Mesh, Scene};
use rapier3d::math::Pose;
use serde::{Deserialize, Serialize};

use crate::{BodyKind, SimError, World};

/// The camera's intrinsics and range; defaults after the L515's depth stream.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthCameraConfig {
    /// Width, pixels. Default 1024.
    pub width: u32,
    /// Height, pixels. Default 768.
    pub height: u32,
    /// Vertical field of view, degrees. Default 55 (the horizontal one is then about 70).
    pub yfov_deg: f32,
    /// Nearest depth reported, m. Default 0.25.
    pub min_range_m: f32,
    /// Farthest depth reported, m. Default 9.
    pub max_range_m: f32,
}

impl Default for DepthCameraConfig {
    fn default() -> Self {
        Self { width: 1024, height: 768, yfov_deg: 55.0, min_range_m: 0.25, max_range_m: 9.0 }
    }
}

/// One depth frame.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthFrame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Depth along the optical axis per pixel, row-major, m; 0 where nothing is within range.
    pub depth_m: Vec<f32>,
}

impl DepthFrame {
    /// As a 16-bit grey image in millimetres (0: no reading), as RealSense tools save depth.
    pub fn to_png_mm(&self) -> ImageBuffer<Luma<u16>, Vec<u16>> {
        let mm = self.depth_m.iter().map(|d| (d * 1e3).round().clamp(0.0, f32::from(u16::MAX)) as u16).collect();
        ImageBuffer::from_raw(self.width, self.height, mm).expect("sizes agree")
    }
}

/// The camera pose at `eye` looking at `target`, `up` pointing up in the image.
pub fn looking_at(eye: rapier3d::math::Vector, target: rapier3d::math::Vector, up: rapier3d::math::Vector) -> Pose {
    Camera::look_at(eye, target, up, 45.0, 1, 1).world_from_camera
}

/// Where a cell's depth camera stands and what it is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CellCamera {
    /// The camera's position, world frame, m. Default `[0.75, 0, 1.9]`: 1.9 m above the work area
    /// in front of the arm, looking straight down.
    pub eye_m: [f32; 3],
    /// The point it looks at. Default `[0.75, 0, 0]`.
    pub look_at_m: [f32; 3],
    /// The world direction that is up in its image. Default `[1, 0, 0]` (away from the base).
    pub up: [f32; 3],
    /// Its intrinsics and range (the L515's by default).
    pub intrinsics: DepthCameraConfig,
}

impl Default for CellCamera {
    fn default() -> Self {
        Self {
            eye_m: [0.75, 0.0, 1.9],
            look_at_m: [0.75, 0.0, 0.0],
            up: [1.0, 0.0, 0.0],
            intrinsics: DepthCameraConfig::default(),
        }
    }
}

impl CellCamera {
    /// The camera's pose (vision convention: z along the optical axis).
    pub fn pose(&self) -> Pose {
        looking_at(self.eye_m.into(), self.look_at_m.into(), self.up.into())
    }

    /// The camera itself, with its pose.
    pub fn build(&self) -> Result<(DepthCamera, Pose), SimError> {
        Ok((DepthCamera::new(self.intrinsics.clone())?, self.pose()))
    }
}

/// A depth camera of the world's colliders.
pub struct DepthCamera {
    config: DepthCameraConfig,
}

impl DepthCamera {
    /// A camera with these settings.
    pub fn new(config: DepthCameraConfig) -> Result<Self, SimError> {
        crate::draw::check_intrinsics(
            config.width,
            config.height,
            config.yfov_deg,
            ["depth_camera size", "depth_camera.yfov_deg"],
        )?;
        let bad = |field, problem: String| Err(SimError::InvalidConfig { field, problem });
        if !(config.min_range_m > 0.0 && config.min_range_m < config.max_range_m && config.max_range_m < 65.0) {
            return bad(
                "depth_camera range",
                format!(
                    "{}–{} m: expected 0 < min < max < 65 m (16-bit millimetres)",
                    config.min_range_m, config.max_range_m
                ),
            );
        }
        Ok(Self { config })
    }

    /// The pinhole camera at `world_from_camera` (vision convention: x right, y down, z along the
    /// optical axis), for projecting and unprojecting its pixels.
    pub fn camera(&self, world_from_camera: Pose) -> Camera {
        let c = &self.config;
        Camera {
            world_from_camera,
            yfov_deg: c.yfov_deg,
            width: c.width,
            height: c.height,
            near_m: c.min_range_m,
            far_m: c.max_range_m,
        }
    }

    /// The depth the camera at `world_from_camera` sees, exactly (see [`DepthCamera::camera`]).
    pub fn capture(&self, world: &World, world_from_camera: Pose) -> DepthFrame {
        self.capture_of(world, world_from_camera, |_| true)
    }

    /// The depth it sees of the bodies `shown` keeps: say the scene before the arm came in.
    pub fn capture_of(&self, world: &World, world_from_camera: Pose, shown: impl Fn(BodyKind) -> bool) -> DepthFrame {
        let c = &self.config;
        let camera = self.camera(world_from_camera);
        let meshes: Vec<(Mesh, Pose)> = world
            .shapes()
            .into_iter()
            .filter(|(kind, _, _)| shown(*kind))
            .filter_map(|(_, shape, pose)| Some((Mesh::from_shape(shape)?, pose)))
            .collect();
        let mut scene = Scene::default();
        for (mesh, pose) in &meshes {
            scene.push(Instance::opaque(mesh, *pose, [0, 0, 0]));
        }
        let image = scene.depth(&camera);
        let in_range = |d: f32| if (c.min_range_m..=c.max_range_m).contains(&d) { d } else { 0.0 };
        DepthFrame { width: c.width, height: c.height, depth_m: image.depth_m.into_iter().map(in_range).collect() }
    }
}

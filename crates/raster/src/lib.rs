//! A small software rasteriser shared by the scene renderer and the sensors: triangle meshes
//! seen by a pinhole camera, as a depth map (metres along the optical axis) or as a flat-shaded
//! RGB image with translucent overlays.
//!
//! Written by hand because the crates that rasterise (wgpu, tiny-skia, euc) either need a GPU
//! context or draw 2-D paths; this needs a z-buffer of a few thousand triangles on one core.
//!
//! ```
//! use mason_raster::{Camera, Instance, Mesh, Scene};
//! use glam::Vec3;
//! use glamx::Pose3;
//! let cube = Mesh::from_shape(&parry3d::shape::Cuboid::new(Vec3::splat(0.5))).unwrap();
//! let camera = Camera::look_at(Vec3::new(3.0, 0.0, 0.0), Vec3::ZERO, Vec3::Z, 60.0, 64, 48);
//! let mut scene = Scene::default();
//! scene.push(Instance::opaque(&cube, Pose3::IDENTITY, [200, 80, 40]));
//! let depth = scene.depth(&camera);
//! assert!((depth.at(32, 24) - 2.5).abs() < 1e-3);
//! ```

mod camera;
mod mesh;
mod raster;
mod scene;

pub use camera::Camera;
pub use mesh::Mesh;
pub use raster::DepthImage;
pub use scene::{Instance, Scene};

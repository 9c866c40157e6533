//! Pictures of a world, drawn with Mason's software rasteriser: the robot, the parts, the ground
//! and translucent ghosts where parts should go.

use image::RgbImage;
use mason_raster::{Camera, Instance, Mesh, Scene};
use rapier3d::math::{Pose, Vector};
use rapier3d::parry::shape::Cuboid;

use crate::{BodyKind, SimError, World};

/// Where the camera is and the picture's size.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Vertical field of view, degrees.
    pub yfov_deg: f32,
    /// Camera position, m.
    pub eye: Vector,
    /// The point the camera looks at, m.
    pub look_at: Vector,
}

impl View {
    /// A view of points: looking at their centre from the front-right, above.
    pub fn framing(points: &[Vector], width: u32, height: u32) -> Self {
        let (lo, hi) =
            points.iter().fold((Vector::splat(f32::INFINITY), Vector::splat(f32::NEG_INFINITY)), |(lo, hi), p| {
                (lo.min(*p), hi.max(*p))
            });
        let (centre, radius) = if points.is_empty() {
            (Vector::ZERO, 1.0)
        } else {
            ((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(0.2))
        };
        let yfov_deg = 40.0f32;
        let distance = radius / (0.5 * yfov_deg.to_radians()).sin() * 1.1;
        let direction = Vector::new(0.6, -1.0, 0.55).normalize();
        Self { width, height, yfov_deg, eye: centre + direction * distance, look_at: centre }
    }

    fn check(&self) -> Result<(), SimError> {
        check_intrinsics(self.width, self.height, self.yfov_deg, ["view size", "yfov_deg"])?;
        if !(self.look_at - self.eye).length().is_finite() || (self.look_at - self.eye).length() < 1e-6 {
            return Err(SimError::InvalidConfig {
                field: "eye",
                problem: "the eye and the point looked at coincide or are not finite".into(),
            });
        }
        Ok(())
    }
}

/// An image size and vertical field of view a pinhole camera can take; `fields` name the two
/// settings in the error.
pub(crate) fn check_intrinsics(
    width: u32,
    height: u32,
    yfov_deg: f32,
    fields: [&'static str; 2],
) -> Result<(), SimError> {
    let bad = |field, problem: String| Err(SimError::InvalidConfig { field, problem });
    if width == 0 || height == 0 || width > 8192 || height > 8192 {
        return bad(fields[0], format!("{width}×{height}: expected 1 to 8192 pixels each way"));
    }
    if !(yfov_deg > 1.0 && yfov_deg < 170.0) {
        return bad(fields[1], format!("{yfov_deg}: expected a field of view between 1 and 170 degrees"));
    }
    Ok(())
}

const GROUND: [u8; 3] = [214, 210, 200];
const ARM: [u8; 3] = [150, 160, 172];
const GRIPPER: [u8; 3] = [60, 64, 72];
const PART: [u8; 3] = [196, 112, 72];
const GHOST: [u8; 3] = [60, 200, 90];
const STATION: [u8; 3] = [112, 128, 150];

/// A mesh to draw and how.
pub struct Drawn {
    /// The triangles.
    pub mesh: Mesh,
    /// Where they are.
    pub pose: Pose,
    /// Their colour.
    pub color: [u8; 3],
    /// Opacity, 0 to 1.
    pub alpha: f32,
    /// Checkerboard square size, m, if any.
    pub checker_m: Option<f32>,
}

impl Drawn {
    /// An opaque box.
    pub fn cuboid(size_m: [f32; 3], pose: Pose, color: [u8; 3]) -> Self {
        let mesh = Mesh::from_shape(&Cuboid::new(Vector::from(size_m) * 0.5)).expect("cuboids triangulate");
        Self { mesh, pose, color, alpha: 1.0, checker_m: None }
    }

    /// The ground slab under everything, with a 0.25 m checkerboard.
    pub fn ground() -> Self {
        Self {
            checker_m: Some(0.25),
            ..Self::cuboid([100.0, 100.0, 1.0], Pose::from_translation(-Vector::Z * 0.5), GROUND)
        }
    }

    /// A translucent green box marking where something should go.
    pub fn ghost(size_m: [f32; 3], pose: Pose) -> Self {
        Self { alpha: 0.3, ..Self::cuboid(size_m, pose, GHOST) }
    }
}

/// Draws meshes from a view.
pub fn draw_meshes(meshes: &[Drawn], view: &View) -> Result<RgbImage, SimError> {
    view.check()?;
    let camera = Camera::look_at(view.eye, view.look_at, Vector::Z, view.yfov_deg, view.width, view.height);
    let mut scene = Scene::default();
    for d in meshes {
        scene.push(Instance {
            mesh: &d.mesh,
            world_from_mesh: d.pose,
            color: d.color,
            alpha: d.alpha,
            checker_m: d.checker_m,
        });
    }
    Ok(scene.render(&camera))
}

/// Draws the world's colliders and the given ghosts.
pub fn draw_world(world: &World, ghosts: Vec<Drawn>, view: &View) -> Result<RgbImage, SimError> {
    let mut meshes: Vec<Drawn> = Vec::new();
    let robot_links = world
        .shapes()
        .iter()
        .filter_map(|(k, _, _)| match k {
            BodyKind::Robot(i) => Some(*i),
            _ => None,
        })
        .max();
    for (kind, shape, pose) in world.shapes() {
        let Some(mesh) = Mesh::from_shape(shape) else { continue };
        let (color, checker) = match kind {
            BodyKind::Ground => (GROUND, Some(0.25)),
            // The last few links of the bundled robot are the gripper's.
            BodyKind::Robot(i) if robot_links.is_some_and(|n| i + 5 > n) => (GRIPPER, None),
            BodyKind::Robot(_) => (ARM, None),
            BodyKind::Part(_) => (PART, None),
            BodyKind::Obstacle(_) => (STATION, None),
        };
        meshes.push(Drawn { mesh, pose, color, alpha: 1.0, checker_m: checker });
    }
    meshes.extend(ghosts);
    draw_meshes(&meshes, view)
}

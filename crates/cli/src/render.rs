//! Drawing a world with the shared software rasteriser.

use anyhow::{Result, bail};
use image::RgbImage;
use mason_model::{PartLibrary, Plan};
use mason_raster::{Camera, Instance, Mesh, Scene};
use mason_sim::{BodyKind, World};
use rapier3d::math::{Pose, Vector};
use rapier3d::parry::shape::Cuboid;

/// Camera placement and image size.
#[derive(clap::Args, Clone, Debug)]
pub struct CameraArgs {
    /// Image width, pixels.
    #[arg(long, default_value_t = 960)]
    pub width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 720)]
    pub height: u32,
    /// Vertical field of view, degrees.
    #[arg(long, default_value_t = 45.0)]
    pub yfov_deg: f32,
    /// Camera position `x,y,z` in metres.
    #[arg(long, value_parser = parse_vec3, default_value = "2.2,-1.7,1.6", allow_hyphen_values = true)]
    pub eye: Vector,
    /// Point the camera looks at, `x,y,z` in metres.
    #[arg(long, value_parser = parse_vec3, default_value = "0.5,0.15,0.55", allow_hyphen_values = true)]
    pub look_at: Vector,
}

fn parse_vec3(text: &str) -> Result<Vector, String> {
    let v: Vec<f32> = text
        .split(',')
        .map(|s| s.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("`{text}`: {e}"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vector::new(x, y, z)),
        _ => Err(format!("`{text}`: expected three numbers x,y,z")),
    }
}

const GROUND: [u8; 3] = [214, 210, 200];
const ARM: [u8; 3] = [150, 160, 172];
const GRIPPER: [u8; 3] = [60, 64, 72];
const PART: [u8; 3] = [196, 112, 72];
const GHOST: [u8; 3] = [60, 200, 90];
const STATION: [u8; 3] = [112, 128, 150];

/// A mesh to draw and how; the scene borrows the meshes.
pub struct Drawn {
    pub mesh: Mesh,
    pub pose: Pose,
    pub color: [u8; 3],
    pub alpha: f32,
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
}

/// Draws meshes from a camera.
pub fn draw_meshes(meshes: &[Drawn], args: &CameraArgs) -> Result<RgbImage> {
    if args.width == 0 || args.height == 0 || args.width > 8192 || args.height > 8192 {
        bail!("image size {}×{}: expected 1 to 8192 pixels each way", args.width, args.height);
    }
    if !(args.yfov_deg > 1.0 && args.yfov_deg < 170.0) {
        bail!("--yfov-deg {}: expected a field of view between 1 and 170 degrees", args.yfov_deg);
    }
    if (args.look_at - args.eye).length() < 1e-6 {
        bail!("--eye and --look-at coincide");
    }
    let camera = Camera::look_at(args.eye, args.look_at, Vector::Z, args.yfov_deg, args.width, args.height);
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

/// A camera framing points: looking at their centre from the front-right, above.
pub fn framing(points: &[Vector], width: u32, height: u32) -> CameraArgs {
    let (lo, hi) = points
        .iter()
        .fold((Vector::splat(f32::INFINITY), Vector::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let (centre, radius) =
        if points.is_empty() { (Vector::ZERO, 1.0) } else { ((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(0.2)) };
    let yfov_deg = 40.0f32;
    let distance = radius / (0.5 * yfov_deg.to_radians()).sin() * 1.1;
    let direction = Vector::new(0.6, -1.0, 0.55).normalize();
    CameraArgs { width, height, yfov_deg, eye: centre + direction * distance, look_at: centre }
}

/// Renders the world's colliders, and each plan step's target as a translucent ghost.
pub fn draw(world: &World, plan: &Plan, library: &PartLibrary, args: &CameraArgs) -> Result<RgbImage> {
    let ghosts = plan
        .steps()
        .filter_map(|step| {
            let part = library.get(step.part)?;
            Some(ghost(part.size_m, Pose::from_parts(step.position_m, step.orientation)))
        })
        .collect();
    draw_world(world, ghosts, args)
}

/// A translucent green box marking where something should go.
pub fn ghost(size_m: [f32; 3], pose: Pose) -> Drawn {
    Drawn { alpha: 0.3, ..Drawn::cuboid(size_m, pose, GHOST) }
}

/// Renders the world's colliders and the given ghosts.
pub fn draw_world(world: &World, ghosts: Vec<Drawn>, args: &CameraArgs) -> Result<RgbImage> {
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
    draw_meshes(&meshes, args)
}

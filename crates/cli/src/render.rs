//! The `mason render` camera options; the drawing itself is `mason_sim::draw`.

use anyhow::Result;
use image::RgbImage;
use mason_model::{PartLibrary, Plan};
use mason_sim::World;
use mason_sim::draw::{Drawn, View, draw_world};
use rapier3d::math::{Pose, Vector};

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

impl CameraArgs {
    /// The view these arguments describe.
    pub fn view(&self) -> View {
        View { width: self.width, height: self.height, yfov_deg: self.yfov_deg, eye: self.eye, look_at: self.look_at }
    }
}

/// Renders the world's colliders, and each plan step's target as a translucent ghost.
pub fn draw(world: &World, plan: &Plan, library: &PartLibrary, args: &CameraArgs) -> Result<RgbImage> {
    let ghosts = plan
        .steps()
        .filter_map(|step| {
            let part = library.get(step.part)?;
            Some(Drawn::ghost(part.size_m, Pose::from_parts(step.position_m, step.orientation)))
        })
        .collect();
    Ok(draw_world(world, ghosts, &args.view())?)
}

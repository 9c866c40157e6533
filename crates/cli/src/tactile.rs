//! `mason tactile`: simulated DIGIT frames of canonical contacts as a contact sheet, and both
//! fingertips' frames (with a depth camera's view) of the arm grasping a plan's part.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use image::RgbImage;
use mason_model::{PartLibrary, Plan};
use mason_sim::depth_camera::{DepthCamera, DepthCameraConfig, looking_at};
use mason_sim::draw::{View, draw_world};
use mason_sim::scenarios;
use mason_sim::tactile::{FingertipSensors, TactileConfig};
use mason_tactile::{Contact, DigitConfig, Renderer, contacts};
use rapier3d::math::{Pose, Vector};

/// Arguments of `mason tactile`.
#[derive(clap::Args)]
pub struct TactileArgs {
    /// Output folder: contact_sheet.png (rows sphere, cube edge, block face; columns pressed
    /// deeper and deeper), fingertip_left.png, fingertip_right.png, scene.png, depth.png (16-bit,
    /// mm), fingertips.json.
    #[arg(short, long, default_value = "tactile")]
    pub output: PathBuf,
    /// The scene: the arm grasps one part of this plan where the plan puts it. Default: the
    /// embedded two-course wall.
    #[arg(long)]
    pub plan: Option<PathBuf>,
    /// The plan step whose part the arm grasps from the top.
    #[arg(long, default_value_t = 0)]
    pub grasp: usize,
    /// Sensor settings (TOML, fields of `assets/sensors/digit.toml`). Default: the bundled DIGIT.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Presses into the gel, mm, one column each.
    #[arg(long, value_delimiter = ',', default_values_t = [0.25f32, 0.5, 1.0, 2.0])]
    pub press_mm: Vec<f32>,
    /// Seed of the gel's texture noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs `mason tactile`.
pub fn run(args: &TactileArgs) -> Result<()> {
    let config = match &args.config {
        Some(path) => {
            let text = crate::read_text(path)?;
            DigitConfig::from_toml(&text, &path.display().to_string())?
        }
        None => DigitConfig::default(),
    };
    if args.press_mm.is_empty() || args.press_mm.iter().any(|p| !p.is_finite() || *p < 0.0 || *p > 10.0) {
        return Err(
            crate::BadArgument(format!("--press-mm {:?}: expected depths from 0 to 10 mm", args.press_mm)).into()
        );
    }
    std::fs::create_dir_all(&args.output).with_context(|| format!("creating {}", args.output.display()))?;
    contact_sheet(args, &config)?;
    fingertips(args, config)
}

fn contact_sheet(args: &TactileArgs, config: &DigitConfig) -> Result<()> {
    let (w, h) = (config.width as u32, config.height as u32);
    let mut renderer = Renderer::new(config.clone())?;
    let rows = [Contact::Sphere { radius_m: 0.004 }, Contact::Edge, Contact::Face];
    let mut sheet = RgbImage::new(w * args.press_mm.len() as u32, h * rows.len() as u32);
    for (r, contact) in rows.iter().enumerate() {
        for (c, press) in args.press_mm.iter().enumerate() {
            let depth = contacts::depth_map(config, *contact, [0.0, 0.0], press * 1e-3);
            let frame = renderer.render(&depth, args.seed)?;
            image::imageops::replace(&mut sheet, &frame.to_image(), i64::from(w) * c as i64, i64::from(h) * r as i64);
        }
    }
    let path = args.output.join("contact_sheet.png");
    sheet.save(&path).with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "wrote {} ({}×{}: sphere, edge, face × {:?} mm)",
        path.display(),
        sheet.width(),
        sheet.height(),
        args.press_mm
    );
    Ok(())
}

/// The arm grasps the plan's part `args.grasp` from the top and squeezes for half a second; then
/// both fingertips are read and a depth camera looks at the grasp.
fn fingertips(args: &TactileArgs, digit: DigitConfig) -> Result<()> {
    let plan = match &args.plan {
        Some(path) => Plan::from_path(path)?,
        None => mason_construct::default_plan(),
    };
    let library = PartLibrary::default();
    plan.check(&library, &Default::default(), "the plan")?;
    let step = plan
        .steps()
        .nth(args.grasp)
        .with_context(|| format!("--grasp {}: the plan has {} steps", args.grasp, plan.len()))?;
    let part_type = library.get(step.part).with_context(|| format!("unknown part type `{}`", step.part))?;
    let part_pose = Pose::from_parts(step.position_m, step.orientation);
    let grasp = mason_construct::top_grasps(part_type, &part_pose, &mason_construct::GraspConfig::default())
        .map_err(|reason| anyhow::anyhow!("step {}: {reason}", args.grasp))?[0];
    let tcp = part_pose * grasp;
    let world = scenarios::squeezed_grasp(step.part, part_type, part_pose, tcp).context("grasping the part")?;
    let mut sensors = FingertipSensors::new(TactileConfig { digit, ..TactileConfig::default() })?;
    let reading = sensors.sense(&world, args.seed)?;
    for (name, frame) in ["fingertip_left", "fingertip_right"].iter().zip(&reading.frames) {
        save(&frame.to_image(), &args.output.join(format!("{name}.png")))?;
    }
    let centre = tcp.translation;
    save(
        &draw_world(
            &world,
            vec![],
            &View::framing(&[centre - Vector::splat(0.25), centre + Vector::splat(0.25)], 640, 480),
        )?,
        &args.output.join("scene.png"),
    )?;
    let eye = centre + Vector::new(0.9, -0.9, 0.6);
    let depth = DepthCamera::new(DepthCameraConfig::default())?.capture(&world, looking_at(eye, centre, Vector::Z));
    let depth_path = args.output.join("depth.png");
    depth.to_png_mm().save(&depth_path).with_context(|| format!("writing {}", depth_path.display()))?;
    let summary = serde_json::json!({
        "step": args.grasp,
        "forces_n": reading.forces_n,
        "press_mm": reading.press_m.map(|p| p * 1e3),
        "contact_pixels": reading.frames.each_ref().map(|f| f.contact_pixels()),
        "pixels": reading.frames[0].width * reading.frames[0].height,
        "depth_readings": depth.depth_m.iter().filter(|d| **d > 0.0).count(),
    });
    std::fs::write(args.output.join("fingertips.json"), serde_json::to_string_pretty(&summary)?)?;
    outln!("{summary}")?;
    eprintln!(
        "wrote {}: fingertip_left.png, fingertip_right.png, scene.png, depth.png, fingertips.json",
        args.output.display()
    );
    Ok(())
}

fn save(image: &RgbImage, path: &Path) -> Result<()> {
    image.save(path).with_context(|| format!("writing {}", path.display()))
}

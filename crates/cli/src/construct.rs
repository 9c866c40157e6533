//! `mason build`: a plan built in simulation, with its constructability report and pictures.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use image::codecs::gif::{GifEncoder, Repeat};
use image::{Delay, DynamicImage, Frame, RgbImage};
use indicatif::{ProgressBar, ProgressStyle};
use mason_construct::{BuildConfig, BuildEvent, Builder, Placer, PolicyPlacer, ScriptedPlacer, default_plan};
use mason_model::Plan;
use rapier3d::math::{Pose, Vector};

use mason_sim::draw::{Drawn, View, draw_world};

/// Arguments of `mason build`.
#[derive(clap::Args)]
pub struct BuildArgs {
    /// Construction plan (.json, COMPAS .json or .toml). Default: the embedded two-course wall.
    pub plan: Option<PathBuf>,
    /// Part library (TOML, `[parts.<id>]` tables). Default: the 0.30 × 0.20 × 0.10 m box.
    #[arg(long)]
    pub parts: Option<PathBuf>,
    /// Build settings (TOML, fields of `BuildConfig`: station, grasp, heights, tolerances, planner).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Place parts with a policy trained by `mason train` on a placement task (a run folder or a
    /// policy file) instead of the scripted placer.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Folder for report.json, report.md, build.gif, build.png and frames/.
    #[arg(short, long, default_value = "build")]
    pub output: PathBuf,
    /// Picture width, pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Picture height, pixels.
    #[arg(long, default_value_t = 480)]
    pub height: u32,
}

fn read_config(path: Option<&Path>) -> Result<BuildConfig> {
    let Some(path) = path else { return Ok(BuildConfig::default()) };
    let text = crate::read_text(path)?;
    let config: BuildConfig =
        toml::from_str(&text).with_context(|| format!("{}: malformed build settings", path.display()))?;
    config.validate(&path.display().to_string())?;
    Ok(config)
}

fn policy_placer(path: &Path) -> Result<PolicyPlacer> {
    let (observation_dim, policy) =
        mason_td3::policy_fn(path).with_context(|| format!("loading the policy {}", path.display()))?;
    Ok(PolicyPlacer::new(path.display().to_string(), observation_dim, policy)?)
}

/// Exit status of a build that ran but left steps unbuilt.
pub const STEPS_FAILED_EXIT: u8 = 3;

/// A build that ran to its end with some steps failed; the report says which.
#[derive(Debug, thiserror::Error)]
#[error("{failed} of {total} steps failed (see the report)")]
pub struct StepsFailed {
    failed: usize,
    total: usize,
}

/// Runs `mason build`.
pub fn run(args: &BuildArgs) -> Result<()> {
    let (plan, origin) = match &args.plan {
        Some(path) => (Plan::from_path(path)?, path.display().to_string()),
        None => (default_plan(), "<default plan>".to_owned()),
    };
    let library = crate::load_library(args.parts.as_deref())?;
    // The checks of `mason plan check`, before the arm moves.
    plan.check(&library, &mason_model::PlanLimits::default(), &origin)?;
    let config = read_config(args.config.as_deref())?;
    let mut placer: Box<dyn Placer> = match &args.policy {
        Some(path) => Box::new(policy_placer(path)?),
        None => Box::new(ScriptedPlacer),
    };
    if args.width == 0 || args.height == 0 || args.width > 4096 || args.height > 4096 {
        let message = format!("picture size {}×{}: expected 1 to 4096 pixels each way", args.width, args.height);
        return Err(crate::BadArgument(message).into());
    }
    let frames_dir = args.output.join("frames");
    std::fs::create_dir_all(&frames_dir).with_context(|| format!("creating {}", frames_dir.display()))?;
    let station = config.station.top_centre_m;
    let mut builder = Builder::with_library(config, library.clone())?;
    // One camera for the whole build: framing the base, the station and every target.
    let mut points: Vec<Vector> = plan.steps().flat_map(|s| [s.position_m - 0.2, s.position_m + 0.2]).collect();
    points.extend([Vector::new(-0.2, -0.2, 0.0), Vector::new(0.0, 0.0, 1.1), Vector::from(station) + 0.2]);
    let camera = View::framing(&points, args.width, args.height);
    let ghosts = || {
        plan.steps()
            .filter_map(|s| {
                Some(Drawn::ghost(library.get(s.part)?.size_m, Pose::from_parts(s.position_m, s.orientation)))
            })
            .collect::<Vec<_>>()
    };
    let bar = ProgressBar::new(plan.len() as u64).with_style(
        ProgressStyle::with_template("{msg:>12} [{bar:30}] {pos}/{len} steps, {elapsed} (ETA {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message("building");
    // Frames stay in memory until the report is written: a full disk then costs the pictures,
    // never the results (issue 40: the frames went first and the report was never written).
    let mut frames: Vec<(String, RgbImage)> = Vec::new();
    let mut draw_error = None;
    let report = builder.build(&plan, placer.as_mut(), &mut |world, event| {
        let (step, name) = match event {
            BuildEvent::PartAtStation(i) => (i, "1_at_station"),
            BuildEvent::Grasped(i) => (i, "2_grasped"),
            BuildEvent::AtApproach(i) => (i, "3_above_target"),
            BuildEvent::StepDone(i) => {
                bar.inc(1);
                (i, "4_done")
            }
        };
        match draw_world(world, ghosts(), &camera) {
            Ok(image) => frames.push((format!("step_{step:02}_{name}.png"), image)),
            Err(e) => {
                draw_error.get_or_insert(anyhow::Error::from(e));
            }
        }
    })?;
    bar.finish_and_clear();
    let json = serde_json::to_string_pretty(&report)?;
    std::fs::write(args.output.join("report.json"), &json).context("writing report.json")?;
    let mut markdown = report.to_markdown();
    markdown.push_str("\n## Pictures\n\n![the build at its end](build.png)\n\nEvery stage: `build.gif`; per step:\n\n");
    for s in &report.steps {
        markdown
            .push_str(&format!("- step {}: ![step {} done](frames/step_{:02}_4_done.png)\n", s.step, s.step, s.step));
    }
    std::fs::write(args.output.join("report.md"), markdown).context("writing report.md")?;
    for s in &report.steps {
        let error = s.position_error_mm.map_or("–".into(), |e| format!("{e:.2} mm"));
        let reason = s.failure.as_ref().map_or(String::new(), |f| format!(": {f}"));
        eprintln!("step {}: {} ({error}){reason}", s.step, if s.success { "placed" } else { "FAILED" });
    }
    eprintln!(
        "{}: {} of {} steps built; report in {}",
        report.plan,
        report.steps_succeeded,
        report.steps_total,
        args.output.join("report.md").display()
    );
    outln!("{json}")?;
    if let Some(e) = draw_error {
        return Err(e.context("drawing the build's frames"));
    }
    write_pictures(&frames, &frames_dir, &args.output)?;
    if report.steps_succeeded < report.steps_total {
        return Err(
            StepsFailed { failed: report.steps_total - report.steps_succeeded, total: report.steps_total }.into()
        );
    }
    Ok(())
}

/// Every frame as a PNG, the last as `build.png`, all of them as `build.gif`; a picture that cannot
/// be written whole is removed, not left empty.
fn write_pictures(frames: &[(String, RgbImage)], frames_dir: &Path, output: &Path) -> Result<()> {
    let save = |image: &RgbImage, path: &Path| {
        image.save(path).map_err(|e| {
            let _ = std::fs::remove_file(path);
            anyhow::anyhow!("writing {}: {e}", path.display())
        })
    };
    for (name, image) in frames {
        save(image, &frames_dir.join(name))?;
    }
    if let Some((_, last)) = frames.last() {
        save(last, &output.join("build.png"))?;
    }
    let images: Vec<&RgbImage> = frames.iter().map(|(_, image)| image).collect();
    let gif = output.join("build.gif");
    write_gif(&images, &gif).inspect_err(|_| {
        let _ = std::fs::remove_file(&gif);
    })
}

/// The key frames as an animated GIF, 0.8 s each.
fn write_gif(frames: &[&RgbImage], path: &Path) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = GifEncoder::new_with_speed(std::io::BufWriter::new(file), 20);
    encoder.set_repeat(Repeat::Infinite)?;
    for image in frames {
        let rgba = DynamicImage::ImageRgb8((*image).clone()).into_rgba8();
        encoder.encode_frame(Frame::from_parts(rgba, 0, 0, Delay::from_numer_denom_ms(800, 1)))?;
    }
    Ok(())
}

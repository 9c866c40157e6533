//! `mason stability`: will this structure stand, and can it be built in order?

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use image::RgbImage;
use mason_model::compas::{self, CompasBox, Frame};
use mason_model::{PartLibrary, Plan};
use mason_stability::{Block, StabilityConfig, StabilityReport, blocks_from_json, blocks_from_plan};

use mason_sim::draw::{Drawn, View, draw_meshes};

/// Options of `mason stability`.
#[derive(clap::Args)]
pub struct StabilityArgs {
    /// Structure: a plan (.json or .toml), COMPAS JSON boxes, or a JSON list of blocks
    /// `[{"size_m": [...], "position_m": [...], "orientation": {...}}]`.
    structure: PathBuf,
    /// Seconds to simulate.
    #[arg(long, default_value_t = StabilityConfig::default().seconds)]
    seconds: f32,
    /// Largest displacement of a part that still counts as standing, mm.
    #[arg(long, default_value_t = StabilityConfig::default().max_displacement_mm)]
    max_displacement_mm: f32,
    /// Largest rotation of a part that still counts as standing, degrees.
    #[arg(long, default_value_t = StabilityConfig::default().max_rotation_deg)]
    max_rotation_deg: f32,
    /// Build the structure step by step in plan order and report the first step that fails
    /// (it writes no settled structure or picture: `--compas-out` and `--png` are refused with it).
    #[arg(long, conflicts_with_all = ["compas_out", "png"])]
    sequence: bool,
    /// Part library (TOML) for plans.
    #[arg(long)]
    parts: Option<PathBuf>,
    /// Keep resting parts awake (slower; for marginal structures, so nothing is frozen early).
    #[arg(long)]
    no_sleep: bool,
    /// Write the settled structure as COMPAS 2 JSON (loads back into Rhino through COMPAS).
    #[arg(long)]
    compas_out: Option<PathBuf>,
    /// Write a before/after PNG, the parts coloured by displacement (green 0 → red at the threshold).
    #[arg(long)]
    png: Option<PathBuf>,
}

/// The structure's blocks and, for COMPAS JSON, each box's identity (guid, name: what
/// `--compas-out` carries over), from one read of the file.
fn load(path: &Path, library: &PartLibrary) -> Result<(Vec<Block>, Vec<compas::Identity>)> {
    let origin = path.display().to_string();
    let text = crate::read_text(path)?;
    Ok(match path.extension().and_then(|e| e.to_str()) {
        Some("toml") => (blocks_from_plan(&Plan::from_toml_str(&text, &origin)?, library)?, Vec::new()),
        _ => {
            let blocks = blocks_from_json(&text, &origin, library)?;
            let identities = serde_json::from_str(&text).map(|v| compas::identities(&v)).unwrap_or_default();
            (blocks, identities)
        }
    })
}

/// Green through yellow to red as `fraction` goes from 0 to 1.
fn heat(fraction: f32) -> [u8; 3] {
    let f = fraction.clamp(0.0, 1.0);
    let (r, g) = if f < 0.5 { (2.0 * f, 1.0) } else { (1.0, 2.0 * (1.0 - f)) };
    [(40.0 + 200.0 * r) as u8, (60.0 + 160.0 * g) as u8, 50]
}

fn before_after(blocks: &[Block], report: &StabilityReport) -> Result<RgbImage> {
    let corners: Vec<_> = blocks
        .iter()
        .flat_map(|b| b.part.local_vertices().map(|v| b.pose.transform_point(v)))
        .chain(report.parts.iter().map(|p| p.final_pose().translation))
        .collect();
    let camera = View::framing(&corners, 640, 480);
    let mut before = vec![Drawn::ground()];
    before.extend(blocks.iter().map(|b| Drawn::cuboid(b.part.size_m, b.pose, [170, 150, 130])));
    let mut after = vec![Drawn::ground()];
    after.extend(
        report
            .parts
            .iter()
            .map(|p| Drawn::cuboid(p.size_m, p.final_pose(), heat(p.displacement_mm / report.thresholds[0]))),
    );
    let (left, right) = (draw_meshes(&before, &camera)?, draw_meshes(&after, &camera)?);
    let mut image = RgbImage::new(left.width() * 2, left.height());
    image::imageops::replace(&mut image, &left, 0, 0);
    image::imageops::replace(&mut image, &right, i64::from(left.width()), 0);
    Ok(image)
}

pub fn run(args: &StabilityArgs) -> Result<()> {
    if let Some(out) = &args.compas_out {
        crate::check_output("--compas-out", out)?;
    }
    if let Some(png) = &args.png {
        crate::check_output("--png", png)?;
    }
    let library = crate::load_library(args.parts.as_deref())?;
    let (blocks, identities) = load(&args.structure, &library)?;
    let config = StabilityConfig {
        seconds: args.seconds,
        max_displacement_mm: args.max_displacement_mm,
        max_rotation_deg: args.max_rotation_deg,
        sim: mason_sim::SimConfig { sleeping: !args.no_sleep, ..mason_sim::SimConfig::structures() },
        ..StabilityConfig::default()
    };
    if args.sequence {
        // Every prefix is simulated: a bar with its rate and ETA (issue 40: 200 parts took 50 s
        // without a word).
        let bar = indicatif::ProgressBar::new(blocks.len() as u64).with_style(
            indicatif::ProgressStyle::with_template(
                "{msg} [{bar:30}] {pos}/{len} partial structures, {per_sec}, ETA {eta}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar.set_message("settling");
        let cancel = mason_stability::Cancel::new();
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let report = mason_stability::sequence_with_progress(&blocks, &config, &cancel, threads, &mut |k| {
            bar.set_position(k as u64)
        });
        bar.finish_and_clear();
        let report = report?;
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
        return Ok(());
    }
    let report = mason_stability::settle(&blocks, &config)?;
    if let Some(out) = &args.compas_out {
        let boxes: Vec<CompasBox> = report
            .parts
            .iter()
            .map(|p| {
                let pose = p.final_pose();
                CompasBox { frame: Frame::from_pose(pose.translation, pose.rotation), size_m: p.size_m }
            })
            .collect();
        // Each settled box keeps the input box's guid and name, so it maps back to the Rhino object.
        std::fs::write(out, serde_json::to_string_pretty(&compas::boxes_to_value(&boxes, &identities))?)
            .with_context(|| format!("writing {}", out.display()))?;
    }
    if let Some(png) = &args.png {
        before_after(&blocks, &report)?.save(png).with_context(|| format!("writing {}", png.display()))?;
    }
    outln!("{}", serde_json::to_string_pretty(&report)?)?;
    Ok(())
}

//! `mason tactile`: simulated DIGIT frames of canonical contacts as a contact sheet.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use image::RgbImage;
use mason_tactile::{Contact, DigitConfig, Renderer, contacts};

/// Arguments of `mason tactile`.
#[derive(clap::Args)]
pub struct TactileArgs {
    /// Output PNG: rows sphere, cube edge, block face; columns pressed deeper and deeper.
    #[arg(short, long, default_value = "contact_sheet.png")]
    pub output: PathBuf,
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
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            DigitConfig::from_toml(&text, &path.display().to_string())?
        }
        None => DigitConfig::default(),
    };
    if args.press_mm.is_empty() || args.press_mm.iter().any(|p| !p.is_finite() || *p < 0.0 || *p > 10.0) {
        bail!("--press-mm {:?}: expected depths from 0 to 10 mm", args.press_mm);
    }
    let (w, h) = (config.width as u32, config.height as u32);
    let mut renderer = Renderer::new(config.clone())?;
    let rows = [Contact::Sphere { radius_m: 0.004 }, Contact::Edge, Contact::Face];
    let mut sheet = RgbImage::new(w * args.press_mm.len() as u32, h * rows.len() as u32);
    for (r, contact) in rows.iter().enumerate() {
        for (c, press) in args.press_mm.iter().enumerate() {
            let depth = contacts::depth_map(&config, *contact, [0.0, 0.0], press * 1e-3);
            let frame = renderer.render(&depth, args.seed)?;
            image::imageops::replace(&mut sheet, &frame.to_image(), i64::from(w) * c as i64, i64::from(h) * r as i64);
        }
    }
    sheet.save(&args.output).with_context(|| format!("writing {}", args.output.display()))?;
    eprintln!(
        "wrote {} ({}×{}: sphere, edge, face × {:?} mm)",
        args.output.display(),
        sheet.width(),
        sheet.height(),
        args.press_mm
    );
    Ok(())
}

//! The GPU half of `mason bench tactile`: milliseconds per frame on the adapter wgpu finds, the
//! upload of the pressed depth and the read-back of the image included.

use crate::tactile::{SCENES, depth_of, ms_per_frame};
use mason_tactile::DigitConfig;
use serde_json::{Map, Value};

use mason_tactile_gpu::{GpuError, GpuRenderer};

/// The adapter's name and type, and the milliseconds per frame of each of
/// [`crate::tactile::SCENES`]. A software adapter (lavapipe) takes seconds a frame, so it
/// gets a token timing (one run of two frames).
pub fn frames(config: &DigitConfig, runs: usize, frames: usize) -> Result<(String, Value), GpuError> {
    let mut renderer = GpuRenderer::new(config.clone())?;
    let adapter = renderer.adapter();
    let adapter = format!("{} ({:?})", adapter.name, adapter.device_type);
    let (runs, frames) = if renderer.is_software() { (1, 2) } else { (runs, frames) };
    let mut by_scene = Map::new();
    for (name, scene) in SCENES {
        let depth = depth_of(config, scene);
        let mut frame = renderer.render(&depth, 0)?;
        let ms = ms_per_frame(runs, frames, &mut |i| renderer.render_into(&depth, i, &mut frame))?;
        by_scene.insert(name.into(), serde_json::to_value(ms).expect("plain data"));
    }
    Ok((adapter, by_scene.into()))
}

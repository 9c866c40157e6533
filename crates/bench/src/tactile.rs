//! The DIGIT renderer's benchmark (`mason bench tactile`): milliseconds per frame on one thread
//! for each smoothing and three contacts, and per control step with one and both fingertips on
//! one and two threads.

use crate::{Median, median};
use serde_json::{Map, Value};

use mason_tactile::{Contact, DigitConfig, Renderer, Smoothing, TactileError, contacts};

/// The benchmark's contacts: a 4 mm sphere pressed 1.5 mm, the block's face pressed 1 mm
/// (covering the gel), and nothing touching.
pub const SCENES: [(&str, Option<(Contact, f32)>); 3] = [
    ("sphere", Some((Contact::Sphere { radius_m: 0.004 }, 0.0015))),
    ("face", Some((Contact::Face, 0.001))),
    ("no_contact", None),
];

/// The gel's depth map of a scene (infinitely far where nothing touches).
pub fn depth_of(config: &DigitConfig, scene: Option<(Contact, f32)>) -> Vec<f32> {
    match scene {
        Some((contact, press)) => contacts::depth_map(config, contact, [0.0, 0.0], press),
        None => vec![f32::INFINITY; config.width * config.height],
    }
}

/// The median over `runs` of the mean milliseconds of `frames` calls of `frame` (after one to
/// warm up); `frame` gets the frame's index (the noise seed).
pub fn ms_per_frame<E>(runs: usize, frames: usize, frame: &mut dyn FnMut(u64) -> Result<(), E>) -> Result<Median, E> {
    frame(0)?;
    let mut ms = vec![];
    for _ in 0..runs.max(1) {
        let started = std::time::Instant::now();
        for i in 0..frames.max(1) {
            frame(i as u64)?;
        }
        ms.push(started.elapsed().as_secs_f64() * 1e3 / frames.max(1) as f64);
    }
    Ok(median(ms))
}

/// Milliseconds per frame at `width` × `height` on one thread, by smoothing and scene.
pub fn frames_one_thread(width: usize, height: usize, runs: usize, frames: usize) -> Result<Value, TactileError> {
    let one_thread = thread_pool(1);
    let mut by_smoothing = Map::new();
    for smoothing in [Smoothing::Exact, Smoothing::HalfResolution, Smoothing::Recursive] {
        let config = DigitConfig { smoothing, ..DigitConfig::with_size(width, height) };
        let mut renderer = Renderer::new(config.clone())?;
        let mut by_scene = Map::new();
        for (name, scene) in SCENES {
            let depth = depth_of(&config, scene);
            let mut frame = renderer.render(&depth, 0)?;
            let ms = one_thread
                .install(|| ms_per_frame(runs, frames, &mut |i| renderer.render_into(&depth, i, &mut frame)))?;
            by_scene.insert(name.into(), serde_json::to_value(ms).expect("plain data"));
        }
        let name = serde_json::to_value(smoothing).expect("plain data");
        by_smoothing.insert(name.as_str().unwrap_or("?").into(), by_scene.into());
    }
    Ok(by_smoothing.into())
}

/// Milliseconds per control step (one frame per sensor, the sphere, exact smoothing) with one and
/// both sensors, on one and two threads, keyed `WxH_threads_T_sensors_S`.
pub fn frames_per_step(
    width: usize,
    height: usize,
    runs: usize,
    frames: usize,
) -> Result<Map<String, Value>, TactileError> {
    let config = DigitConfig::with_size(width, height);
    let depth = depth_of(&config, SCENES[0].1);
    let mut steps = Map::new();
    for threads in [1, 2] {
        let pool = thread_pool(threads);
        for sensors in [1, 2] {
            let mut renderers: Vec<Renderer> =
                (0..sensors).map(|_| Renderer::new(config.clone())).collect::<Result<_, _>>()?;
            let mut images: Vec<_> = renderers.iter_mut().map(|r| r.render(&depth, 0)).collect::<Result<_, _>>()?;
            let ms = pool.install(|| {
                ms_per_frame(runs, frames, &mut |i| {
                    for (r, f) in renderers.iter_mut().zip(images.iter_mut()) {
                        r.render_into(&depth, i, f)?;
                    }
                    Ok(())
                })
            })?;
            steps.insert(
                format!("{width}x{height}_threads_{threads}_sensors_{sensors}"),
                serde_json::to_value(ms).expect("plain data"),
            );
        }
    }
    Ok(steps)
}

fn thread_pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a pool of one or two threads starts")
}

//! `mason env rollout`: look at an episode, as a contact sheet of frames.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use image::RgbImage;
use mason_env::SimTask;
use rand::SeedableRng;
use rapier3d::math::{Pose, Vector};

use mason_sim::draw::{Drawn, View, draw_world};

/// Options of `mason env rollout`.
#[derive(clap::Args)]
pub struct RolloutArgs {
    /// Task name (see `mason env list`).
    task: String,
    /// `scripted` (the privileged reference controller), `random`, `still`, or a policy trained by
    /// `mason train` (a run folder, a shipped policy's folder or a policy file).
    #[arg(long, default_value = "scripted")]
    policy: String,
    /// With a trained policy: hand over to the scripted placer from this step on (does it recover
    /// from where the policy left the part?).
    #[arg(long)]
    expert_from: Option<usize>,
    /// Also write every step's observation, action, the scripted placer's action and the reward
    /// as CSV here.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Episode seed; default the first evaluation structure.
    #[arg(long, default_value_t = mason_env::EVAL_STRUCTURES.start)]
    seed: u64,
    /// Frames on the sheet, evenly spaced over the episode's steps (the last is the final state).
    #[arg(long, default_value_t = 8)]
    frames: usize,
    /// Output PNG.
    #[arg(short, long, default_value = "rollout.png")]
    output: PathBuf,
}

const THUMB: (u32, u32) = (400, 300);
const COLUMNS: u32 = 4;

/// Runs the episode, calling `frame(task, step, target)` after reset (step 0) and after every step;
/// returns the number of steps and a summary line.
fn episode(
    args: &RolloutArgs,
    learned: Option<&mason_td3::Td3>,
    mut frame: impl FnMut(&SimTask, usize, Pose, &[f32], &[f32], &[f32], f64) -> Result<()>,
) -> Result<(usize, String)> {
    let mut task = SimTask::new(&args.task)?;
    let mut obs = task.env().reset(args.seed)?;
    let target = task.target().expect("an episode is running after reset");
    frame(&task, 0, target, &obs, &[], &[], 0.0)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    for t in 1..=task.env().max_episode_steps() {
        let action = match (args.policy.as_str(), learned) {
            (_, Some(agent)) if args.expert_from.is_none_or(|k| t < k) => agent.act(&obs, 1),
            (_, Some(_)) => task.scripted_action().expect("an episode is running"),
            ("scripted", _) => task.scripted_action().expect("an episode is running"),
            ("random", _) => task.env().action_space().sample(&mut rng),
            _ => vec![0.0; task.env().action_space().dim()],
        };
        let expert = task.scripted_action().unwrap_or_default();
        let step = task.env().step(&action)?;
        frame(&task, t, target, &obs, &action, &expert, f64::from(step.reward))?;
        obs = step.observation;
        if step.terminated || step.truncated {
            let error = step.info.get(mason_env::info::FINAL_ERROR_M).copied().unwrap_or(f64::NAN);
            return Ok((t, format!("{t} steps, final error {error:.4} m")));
        }
    }
    bail!("the episode did not end by its step limit")
}

pub fn run(args: &RolloutArgs) -> Result<()> {
    crate::check_output("-o", &args.output)?;
    if let Some(trace) = &args.trace {
        crate::check_output("--trace", trace)?;
    }
    let learned = match args.policy.as_str() {
        "scripted" | "random" | "still" => None,
        path if Path::new(path).exists() => {
            let agent = mason_td3::load_policy(Path::new(path), &burn::tensor::Device::flex())?;
            let mut task = SimTask::new(&args.task)?;
            let (obs_dim, act_dim) = (task.env().observation_space().dim(), task.env().action_space().dim());
            agent.check_fits(&args.task, obs_dim, act_dim).with_context(|| format!("--policy {path}"))?;
            Some(agent)
        }
        other => {
            let message = format!("--policy {other}: expected scripted, random, still or the path of a trained policy");
            return Err(crate::BadArgument(message).into());
        }
    };
    let mut trace = String::new();
    // Episodes are deterministic: run once for the length (and the trace), again to draw evenly
    // spaced frames.
    let (length, summary) = episode(args, learned.as_ref(), |_, t, _, obs, action, expert, reward| {
        // A row per step: the observation it acted on, its action, the scripted placer's action
        // there (what DAgger labels the state with) and the reward.
        if args.trace.is_some() && t > 0 {
            if t == 1 {
                let columns = [names("obs", obs.len()), names("action", action.len()), names("expert", expert.len())];
                trace += &format!("step,reward,{}\n", columns.join(","));
            }
            let row: Vec<String> = obs.iter().chain(action).chain(expert).map(f32::to_string).collect();
            trace += &format!("{t},{reward},{}\n", row.join(","));
        }
        Ok(())
    })?;
    if let Some(path) = &args.trace {
        std::fs::write(path, trace).with_context(|| format!("writing {}", path.display()))?;
    }
    let n = args.frames.clamp(2, 64).min(length + 1);
    let wanted: Vec<usize> = (0..n).map(|i| i * length / (n - 1)).collect();
    // Path finding's target is a point: mark it with a 4 cm cube.
    let marker = if args.task == "path-finding" { [0.04; 3] } else { mason_model::PartType::default().size_m };
    let mut camera = None;
    let mut frames = Vec::new();
    episode(args, learned.as_ref(), |task, t, target, _, _, _, _| {
        let camera = camera.get_or_insert_with(|| {
            let tcp = task.world().tcp_state().map(|s| s.pose.translation).unwrap_or_default();
            View::framing(&[target.translation, tcp, Vector::ZERO, tcp + Vector::Z * 0.3], THUMB.0, THUMB.1)
        });
        if wanted.contains(&t) {
            frames.push(draw_world(task.world(), vec![Drawn::ghost(marker, target)], camera)?);
        }
        Ok(())
    })?;
    let rows = (frames.len() as u32).div_ceil(COLUMNS);
    let mut sheet = RgbImage::new(THUMB.0 * COLUMNS.min(frames.len() as u32), THUMB.1 * rows);
    for (i, frame) in frames.iter().enumerate() {
        let (c, r) = (i as u32 % COLUMNS, i as u32 / COLUMNS);
        image::imageops::replace(&mut sheet, frame, i64::from(c * THUMB.0), i64::from(r * THUMB.1));
    }
    sheet.save(&args.output)?;
    eprintln!("{} ({} policy, seed {}): {summary}; wrote {}", args.task, args.policy, args.seed, args.output.display());
    Ok(())
}

/// `prefix_0,prefix_1,…`: CSV column names.
fn names(prefix: &str, n: usize) -> String {
    (0..n).map(|i| format!("{prefix}_{i}")).collect::<Vec<_>>().join(",")
}

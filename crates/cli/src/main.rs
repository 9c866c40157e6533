//! `mason`: simulate, render, convert and benchmark construction plans. This file holds the
//! command line and the small commands (`sim`, `render`, `plan`, `env`, `serve`); each module
//! parses one family of commands and prints what the crates compute:
//!
//! - `construct`: `mason build` (mason-construct); `stability`: `mason stability`;
//! - `train`: `mason train`, `eval`, `curves` (mason-td3); `rollout`: `mason env rollout`;
//! - `render`, `tactile`: pictures of the scene and the fingertips;
//! - `bench`: `mason bench …`, each suite's options, the suite itself taken from `mason-bench`.

/// `println!` that returns the write's error instead of panicking (a closed pipe, a full disk).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($arg)*)
    }};
}

mod bench;
mod construct;
mod render;
mod rollout;
mod stability;
mod tactile;
mod train;

/// Freed memory stays with the process for the next tensor. With glibc's allocator each of
/// burn's large tensors was a fresh mapping, faulted in page by page (7 % of a gradient step).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use mason_model::{PartLibrary, Plan, PlanLimits, RobotDescription, RobotRoles, compas};
use mason_sim::{SimConfig, World, rotation_between, scenarios};
use rapier3d::math::Pose;
use serde::Serialize;

/// The sample plan used when no plan file is given.
const SAMPLE_PLAN: &str = include_str!("../../../assets/plans/sample_wall.json");

#[derive(Parser)]
#[command(
    name = "mason",
    version,
    about = "Robotic construction in simulation: plans, physics, rendering.",
    after_help = "Exit status: 0 done; 1 an error (named on stderr); 2 bad command-line arguments; \
                  3 `mason build` ran but some steps failed (its report is written), or `mason plan order` \
                  found no order (its report is printed)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Where the scene comes from: a plan file (or the bundled sample) and optional settings files.
#[derive(clap::Args)]
struct SceneArgs {
    /// Construction plan: .json (Mason or COMPAS) or .toml. Default: the bundled sample wall.
    plan: Option<PathBuf>,
    /// Part library (TOML, `[parts.<id>]` tables). Default: the 0.30 × 0.20 × 0.10 m box.
    #[arg(long)]
    parts: Option<PathBuf>,
    /// Simulation settings (TOML, fields of `SimConfig`). Default: built in.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Include the robot, standing upright at the origin.
    #[arg(long)]
    robot: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Build a plan with the arm (default: the embedded two-course wall): grasp each part at the
    /// pickup station, carry it, place it, and write a constructability report with pictures.
    Build(construct::BuildArgs),
    /// Simulated DIGIT frames of a sphere, a cube edge and a block face pressed deeper and
    /// deeper as a contact sheet PNG, and both fingertips' frames of the arm grasping a part.
    Tactile(tactile::TactileArgs),
    /// Place a plan's parts at their targets, simulate, and print the final poses as JSON.
    Sim {
        #[command(flatten)]
        scene: SceneArgs,
        /// Seconds to simulate.
        #[arg(long, default_value_t = 5.0)]
        seconds: f32,
    },
    /// Draw the robot, the parts and their ghosted targets to a PNG.
    Render {
        #[command(flatten)]
        scene: SceneArgs,
        /// Output PNG.
        #[arg(short, long, default_value = "scene.png")]
        output: PathBuf,
        /// Seconds to simulate before drawing (parts that moved show beside their ghosts).
        #[arg(long, default_value_t = 0.0)]
        seconds: f32,
        #[command(flatten)]
        camera: render::CameraArgs,
    },
    /// Simulate a structure (no robot): per-part outcome, whether it stands, where a failure
    /// starts; `--sequence` checks it can be built in plan order.
    Stability(stability::StabilityArgs),
    /// Serve the stability and build components to Grasshopper's Hops over HTTP.
    Serve {
        /// Port to listen on.
        #[arg(long, default_value_t = 8000)]
        port: u16,
        /// Address to listen on; 0.0.0.0 to serve other machines.
        #[arg(long, default_value = "127.0.0.1")]
        host: std::net::IpAddr,
        /// Longest simulated time a request may ask for, seconds.
        #[arg(long, default_value_t = 60.0)]
        max_seconds: f32,
        /// Folder of the policies the `build` component may use by name (one folder each, holding
        /// policy.safetensors).
        #[arg(long, default_value = "assets/policies")]
        policies: std::path::PathBuf,
    },
    /// Learning tasks: list them, or run the conformance suite on one.
    Env {
        #[command(subcommand)]
        action: EnvAction,
    },
    /// Check a plan, or convert it between Mason JSON, TOML and COMPAS JSON.
    Plan {
        #[command(subcommand)]
        action: PlanAction,
    },
    /// Train a policy with TD3 (stable-baselines3 semantics, the seed's settings by default), or
    /// resume a run from its latest checkpoint.
    Train(train::TrainArgs),
    /// Evaluate a trained policy on a task's 100 unseen structures: JSON and a PNG.
    Eval(train::EvalArgs),
    /// Redraw a run's learning curves (final error and cost against steps) from its logs, or
    /// compare several runs' evaluation errors against minutes and steps (`--compare`).
    Curves {
        /// Run directory.
        #[arg(required_unless_present = "compare")]
        run: Option<PathBuf>,
        /// Output PNG. Default: curves.png in the run directory (compare.png with --compare).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Runs to compare, as LABEL=RUN_DIR (several after one flag, or the flag repeated): one
        /// figure of their evaluation errors in mm.
        #[arg(long, conflicts_with = "run", num_args = 1..)]
        compare: Vec<String>,
        /// With --compare: a dashed target level, mm.
        #[arg(long, requires = "compare")]
        target_mm: Option<f64>,
        /// With --compare: a dotted vertical line at a step, as STEP=LABEL (repeat), e.g.
        /// 5000000="learning rate ÷ √10".
        #[arg(long = "mark", requires = "compare")]
        marks: Vec<String>,
        /// With --compare: the figure's title.
        #[arg(long, requires = "compare", default_value = "evaluation error")]
        title: String,
    },
    /// Benchmarks that print JSON.
    Bench {
        #[command(subcommand)]
        suite: BenchSuite,
    },
}

#[derive(Subcommand)]
enum PlanAction {
    /// Validate a plan (part types, numbers, reach, ground, overlaps) and print a summary.
    Check {
        /// Plan file.
        plan: PathBuf,
        /// Part library (TOML).
        #[arg(long)]
        parts: Option<PathBuf>,
    },
    /// Write a plan as Mason JSON (`.json`), TOML (`.toml`) or COMPAS 2 boxes (`--compas`).
    Convert {
        /// Input plan file.
        input: PathBuf,
        /// Output file.
        #[arg(short, long)]
        output: PathBuf,
        /// Write COMPAS 2 JSON (a list of `compas.geometry/Box`).
        #[arg(long)]
        compas: bool,
        /// Part library (TOML).
        #[arg(long)]
        parts: Option<PathBuf>,
    },
    /// Find a build order for a plan's parts given in any order: one in which every partial
    /// structure stands (`mason stability`'s check) and the robot places every part (a build with
    /// the scripted placer). Prints the search's report as JSON; writes the plan in that order.
    Order {
        /// Plan file (.json, COMPAS .json or .toml); its order is only the tie-break.
        plan: PathBuf,
        /// Where to write the plan in the order found (.json or .toml).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Check the partial structures only, not the robot.
        #[arg(long)]
        physics_only: bool,
        /// Part library (TOML).
        #[arg(long)]
        parts: Option<PathBuf>,
    },
    /// Write generated structures (as `place-structure` trains on: walls, corners, pyramids,
    /// stairs, towers, piers; on edge or upright) as TOML plans, `<seed>.toml` each.
    Generate {
        /// Folder to write them to (made if missing).
        #[arg(short, long)]
        output: PathBuf,
        /// First seed: 0 … 9,999 are `place-structure`'s training plans, 4294967296 on its
        /// evaluation plans.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// How many.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=10_000))]
        count: u64,
    },
}

#[derive(Subcommand)]
enum EnvAction {
    /// The registered tasks.
    List,
    /// Evaluate a task's scripted reference policy on the evaluation structures; prints JSON.
    Baseline {
        /// Task name (see `mason env list`).
        task: String,
        /// Evaluation structures to run (of the 100).
        #[arg(long, default_value_t = 100, value_parser = train::episodes_parser())]
        episodes: u64,
        /// Task settings (TOML), e.g. assets/tasks/place_gnd.toml.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Run one episode and draw it as a contact sheet of frames (PNG).
    Rollout(rollout::RolloutArgs),
    /// Run check_env on a task: spaces, errors, determinism, seeds, no aliasing.
    Check {
        /// Task name (see `mason env list`).
        task: String,
        /// Task settings (TOML), e.g. assets/tasks/path_finding.toml.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Episodes to run.
        #[arg(long, default_value_t = 2, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1000))]
        episodes: usize,
    },
}

#[derive(Subcommand)]
enum BenchSuite {
    /// Physics scenes `reach`, `hold` and `wall` (10, 100, 1000 blocks): medians of several runs, one core.
    Physics(bench::PhysicsArgs),
    /// Stability checks of 10, 100, 1000 blocks and the Hops server's requests/s.
    Stability(bench::StabilityArgs),
    /// Control steps per second of a task under random actions, one core.
    Env(bench::EnvArgs),
    /// TD3 gradient steps per second with the seed's configuration, 1 and 2 threads.
    Td3(bench::Td3Args),
    /// IK solves/s, collision checks/s, planning time per build step, the default build's time.
    Motion(bench::MotionArgs),
    /// The Hops build and order components' request times, and the order search alone, on the
    /// bundled plans and generated structures of about 10, 20 and 50 parts.
    Construction(bench::ConstructionArgs),
    /// The fast recipe against plain TD3 on the point-mass goal task at a fixed number of steps.
    Recipe(bench::RecipeArgs),
    /// Milliseconds per DIGIT frame: 640 × 480 and 320 × 240, 1 and 2 threads, 1 and 2 sensors.
    Tactile(bench::TactileArgs),
    /// Environment steps/s of short training runs (paper settings, training included) on path
    /// finding and place-gnd, beside SB3's TD3 on the same environments with `--peer-python`.
    Train(bench::TrainBenchArgs),
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse().command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // `mason … | head`: the reader went away, which ends the output as it does for Unix tools.
        Err(e) if e.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) => {
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            // The message and its causes, one line; a backtrace (with RUST_BACKTRACE set) is for
            // developers, not for a user told that a step failed.
            eprintln!("Error: {}", clip_lines(&mason_gym::with_causes(e.as_ref())));
            let ran = e.is::<construct::StepsFailed>() || e.is::<NoOrder>();
            let code = if ran {
                construct::STEPS_FAILED_EXIT
            } else if e.is::<BadArgument>() {
                2
            } else {
                1
            };
            std::process::ExitCode::from(code)
        }
    }
}

/// A command-line value that clap parsed but that is out of its range (the ranges that need
/// context or a limit from `mason_model::limits`): exit status 2, as clap's own usage errors.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub(crate) struct BadArgument(pub(crate) String);

/// `mason plan order` ran and found no order; its report says which parts cannot be placed.
#[derive(Debug, thiserror::Error)]
#[error("no build order: {0} parts cannot be placed (see the report)")]
struct NoOrder(usize);

/// How a plan is written to `output`, by its extension; `hint` ends the refusal of another.
fn plan_writer(output: &Path, hint: &str) -> Result<fn(&Plan) -> String> {
    match output.extension().and_then(|e| e.to_str()) {
        Some("json") => Ok(Plan::to_json),
        Some("toml") => Ok(Plan::to_toml),
        _ => Err(BadArgument(format!("{}: output must end in .json or .toml{hint}", output.display())).into()),
    }
}

/// `mason plan order`.
fn plan_order(path: &Path, output: Option<&Path>, physics_only: bool, parts: Option<&Path>) -> Result<()> {
    // The output's format is checked before the search, which may take a minute.
    let writer = output.map(|o| plan_writer(o, "")).transpose()?;
    let library = load_library(parts)?;
    let plan = Plan::from_path(path)?;
    let origin = path.display().to_string();
    plan.check(&library, &PlanLimits::default(), &origin)?;
    let blocks = mason_stability::blocks_from_plan(&plan, &library)?;
    let config = mason_order::OrderConfig { robot: !physics_only, ..Default::default() };
    let report = mason_order::find_order(&blocks, &config, &mason_stability::Cancel::new())?;
    if let (Some(output), Some(write)) = (output, writer) {
        let ordered = Plan { steps: report.order.iter().map(|&i| plan.steps[i].clone()).collect(), ..plan.clone() };
        std::fs::write(output, write(&ordered)).with_context(|| format!("writing {}", output.display()))?;
    }
    outln!("{}", serde_json::to_string_pretty(&report)?)?;
    if !report.found {
        return Err(NoOrder(report.unplaceable.len()).into());
    }
    Ok(())
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Build(args) => construct::run(&args),
        Command::Tactile(args) => tactile::run(&args),
        Command::Sim { scene, seconds } => sim(&scene, seconds),
        Command::Render { scene, output, seconds, camera } => {
            let (mut world, plan, library) = build_world(&scene)?;
            run_with_progress(&mut world, seconds).context("simulating before drawing")?;
            let image = render::draw(&world, &plan, &library, &camera)?;
            image.save(&output).with_context(|| format!("writing {}", output.display()))?;
            eprintln!("wrote {} ({}×{})", output.display(), image.width(), image.height());
            Ok(())
        }
        Command::Plan { action: PlanAction::Check { plan, parts } } => {
            let library = load_library(parts.as_deref())?;
            let p = Plan::from_path(&plan)?;
            p.check(&library, &PlanLimits::default(), &plan.display().to_string())?;
            outln!("{}: {} steps, valid", plan.display(), p.len())?;
            Ok(())
        }
        Command::Plan { action: PlanAction::Convert { input, output, compas: as_compas, parts } } => {
            let library = load_library(parts.as_deref())?;
            let plan = Plan::from_path(&input)?;
            plan.check(&library, &PlanLimits::default(), &input.display().to_string())?;
            let text = if as_compas {
                // COMPAS in, COMPAS out: each box keeps its guid and name.
                let keys = match input.extension().and_then(|e| e.to_str()) {
                    Some("json") => {
                        serde_json::from_str(&read_text(&input)?).map(|v| compas::identities(&v)).unwrap_or_default()
                    }
                    _ => Vec::new(),
                };
                serde_json::to_string_pretty(&compas::plan_to_value(&plan, &library, &keys)?)?
            } else {
                plan_writer(&output, " (or pass --compas)")?(&plan)
            };
            std::fs::write(&output, text).with_context(|| format!("writing {}", output.display()))?;
            Ok(())
        }
        Command::Plan { action: PlanAction::Order { plan, output, physics_only, parts } } => {
            plan_order(&plan, output.as_deref(), physics_only, parts.as_deref())
        }
        Command::Plan { action: PlanAction::Generate { output, seed, count } } => {
            if output.is_file() {
                bail!("{}: expected a folder for the plans, found a file", output.display());
            }
            std::fs::create_dir_all(&output).with_context(|| format!("creating {}", output.display()))?;
            let config = mason_structures::GeneratorConfig::default();
            for s in seed..seed.saturating_add(count) {
                let structure = mason_structures::generate(s, &config);
                let plan = Plan { name: structure.describe(s), ..structure.plan };
                let path = output.join(format!("{s}.toml"));
                std::fs::write(&path, plan.to_toml()).with_context(|| format!("writing {}", path.display()))?;
                outln!("{}: {}", path.display(), plan.name)?;
            }
            Ok(())
        }
        Command::Bench { suite: BenchSuite::Physics(args) } => bench::physics(&args),
        Command::Bench { suite: BenchSuite::Stability(args) } => bench::stability(&args),
        Command::Bench { suite: BenchSuite::Env(args) } => bench::env(&args),
        Command::Bench { suite: BenchSuite::Td3(args) } => bench::td3(&args),
        Command::Bench { suite: BenchSuite::Train(args) } => bench::train(&args),
        Command::Bench { suite: BenchSuite::Motion(args) } => bench::motion(&args),
        Command::Bench { suite: BenchSuite::Recipe(args) } => bench::recipe(&args),
        Command::Bench { suite: BenchSuite::Construction(args) } => bench::construction(&args),
        Command::Bench { suite: BenchSuite::Tactile(args) } => bench::tactile(&args),
        Command::Train(args) => train::train(&args),
        Command::Eval(args) => train::eval(&args),
        Command::Curves { run: Some(run), output, .. } => train::curves(&run, output),
        Command::Curves { run: None, output, compare, target_mm, marks, title } => {
            train::compare(&compare, target_mm, &marks, &title, output)
        }
        Command::Env { action: EnvAction::Baseline { task, episodes, config } } => {
            let start = mason_env::EVAL_STRUCTURES.start;
            let settings = config.as_deref().map(read_text).transpose()?;
            let report = mason_env::scripted_baseline(&task, settings.as_deref(), start..start + episodes)?;
            outln!("{}", serde_json::to_string_pretty(&report)?)?;
            Ok(())
        }
        Command::Env { action: EnvAction::Rollout(args) } => rollout::run(&args),
        Command::Env { action: EnvAction::List } => {
            for t in mason_env::TASKS {
                outln!("{:<14} {}{}", t.name, t.description, if t.physics { "" } else { " [no physics]" })?;
            }
            Ok(())
        }
        Command::Env { action: EnvAction::Check { task, config, episodes } } => {
            let text = config.as_deref().map(read_text).transpose()?;
            let report = mason_gym::check_env(&|| mason_env::make(&task, text.as_deref()), episodes)?;
            outln!(
                "{task}: conforms ({} episodes, {} steps, mean return {:.4} under random actions)",
                report.episodes,
                report.steps,
                report.mean_return
            )?;
            Ok(())
        }
        Command::Stability(args) => stability::run(&args),
        Command::Serve { port, host, max_seconds, policies } => {
            let config = mason_server::ServerConfig { max_seconds, policies, ..mason_server::ServerConfig::default() };
            config.check().map_err(|e| BadArgument(format!("--max-seconds: {e}")))?;
            tokio::runtime::Runtime::new()?.block_on(async {
                let listener = tokio::net::TcpListener::bind((host, port))
                    .await
                    .with_context(|| format!("binding {host}:{port}"))?;
                eprintln!("serving Hops components at http://{}/ (settle, sequence, build)", listener.local_addr()?);
                mason_server::serve(listener, config).await.context("serving")
            })
        }
    }
}

/// A settings file's text, its path named if it cannot be read.
/// Refuses an output file whose folder does not exist, before the work whose result it would
/// hold: a simulation or an evaluation that ran for nothing is a result lost.
pub(crate) fn check_output(flag: &str, path: &Path) -> Result<()> {
    let folder = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !folder.is_dir() {
        anyhow::bail!("{flag} {}: the folder {} does not exist", path.display(), folder.display());
    }
    if path.is_dir() {
        anyhow::bail!("{flag} {}: a folder is there; give a file name", path.display());
    }
    Ok(())
}

/// An error message with each line cut to a readable length: a parser quotes the line it failed
/// on, and a one-line 100 MB file made that 200 MB of stderr.
fn clip_lines(message: &str) -> String {
    const LINE_CHARS: usize = 300;
    let clipped: Vec<String> = message
        .lines()
        .map(|line| match line.char_indices().nth(LINE_CHARS) {
            Some((cut, _)) => format!("{}… ({} more bytes)", &line[..cut], line.len() - cut),
            None => line.to_owned(),
        })
        .collect();
    clipped.join("\n")
}

/// A file the user gave, read with the input cap (`mason_model::limits::read_input_file`).
fn read_text(path: &Path) -> Result<String> {
    mason_model::limits::read_input_file(path).with_context(|| format!("reading {}", path.display()))
}

fn load_library(path: Option<&Path>) -> Result<PartLibrary> {
    let Some(path) = path else { return Ok(PartLibrary::default()) };
    let text = read_text(path)?;
    Ok(PartLibrary::from_toml_str(&text, &path.display().to_string())?)
}

fn load_config(path: Option<&Path>, robot: bool) -> Result<SimConfig> {
    let Some(path) = path else {
        return Ok(if robot { SimConfig::default() } else { SimConfig::structures() });
    };
    let text = read_text(path)?;
    toml::from_str(&text).with_context(|| format!("{}: malformed simulation settings", path.display()))
}

/// The world of a plan: parts at their targets, and the robot if asked for.
fn build_world(args: &SceneArgs) -> Result<(World, Plan, PartLibrary)> {
    let library = load_library(args.parts.as_deref())?;
    let (plan, origin) = match &args.plan {
        Some(path) => (Plan::from_path(path)?, path.display().to_string()),
        None => (Plan::from_json_str(SAMPLE_PLAN, "<sample plan>")?, "<sample plan>".to_owned()),
    };
    plan.check(&library, &PlanLimits::default(), &origin)?;
    let config = load_config(args.config.as_deref(), args.robot)?;
    let mut world = if args.robot {
        let mut w = World::with_robot(config, &RobotDescription::bundled(), &RobotRoles::default(), Pose::IDENTITY)?;
        w.set_robot_configuration(&scenarios::UPRIGHT_RAD, 0.0)?;
        w
    } else {
        World::new(config)?
    };
    world.add_plan(&plan, &library)?;
    Ok((world, plan, library))
}

/// Simulates `seconds` with a progress bar on stderr (drawn only when stderr is a terminal).
fn run_with_progress(world: &mut World, seconds: f32) -> Result<()> {
    let max = mason_model::limits::MAX_SIMULATED_S;
    if !(seconds.is_finite() && (0.0..=max).contains(&seconds)) {
        return Err(BadArgument(format!("--seconds {seconds}: expected 0 to {max} seconds")).into());
    }
    let steps = (seconds / world.config().physics_dt_s).round() as u64;
    let bar = indicatif::ProgressBar::new(steps).with_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} physics steps, {per_sec}, ETA {eta}")
            .expect("valid template"),
    );
    for i in 0..steps {
        world.step_physics()?;
        if i % 64 == 0 {
            bar.set_position(i);
        }
    }
    bar.finish_and_clear();
    Ok(())
}

#[derive(Serialize)]
struct PartReport {
    index: usize,
    part: String,
    target_position_m: [f32; 3],
    final_position_m: [f32; 3],
    final_quaternion_xyzw: [f32; 4],
    displacement_mm: f32,
    rotation_deg: f32,
    final_speed_m_s: f32,
}

#[derive(Serialize)]
struct SimReport {
    plan: String,
    parts: usize,
    seconds: f32,
    physics_steps: u64,
    wall_s: f64,
    max_displacement_mm: f32,
    max_rotation_deg: f32,
    poses: Vec<PartReport>,
}

fn sim(args: &SceneArgs, seconds: f32) -> Result<()> {
    let (mut world, plan, _) = build_world(args)?;
    let started = Instant::now();
    run_with_progress(&mut world, seconds).context("simulating the plan")?;
    let wall_s = started.elapsed().as_secs_f64();
    let poses: Vec<PartReport> = plan
        .steps()
        .zip(world.part_states())
        .enumerate()
        .map(|(index, (step, state))| PartReport {
            index,
            part: step.part.to_owned(),
            target_position_m: step.position_m.to_array(),
            final_position_m: state.pose.translation.to_array(),
            final_quaternion_xyzw: state.pose.rotation.to_array(),
            displacement_mm: state.pose.translation.distance(step.position_m) * 1e3,
            rotation_deg: rotation_between(state.pose.rotation, step.orientation).to_degrees(),
            final_speed_m_s: state.linear_m_s.length(),
        })
        .collect();
    let report = SimReport {
        plan: if plan.name.is_empty() {
            args.plan.as_ref().map_or("<sample plan>".into(), |p| p.display().to_string())
        } else {
            plan.name.clone()
        },
        parts: poses.len(),
        seconds,
        physics_steps: world.physics_steps(),
        wall_s,
        max_displacement_mm: poses.iter().map(|p| p.displacement_mm).fold(0.0, f32::max),
        max_rotation_deg: poses.iter().map(|p| p.rotation_deg).fold(0.0, f32::max),
        poses,
    };
    outln!("{}", serde_json::to_string_pretty(&report)?)?;
    Ok(())
}

//! `mason bench …`: each suite's figures as JSON (medians of several runs), the CPU beside them.

use anyhow::Result;
use mason_bench::{Median, cpu_name, median, run_peer};
use mason_sim::scenarios;

/// Prints a benchmark's figures as JSON with the CPU they ran on beside them.
fn print_report(figures: impl serde::Serialize) -> Result<()> {
    let mut report = serde_json::to_value(figures)?;
    if let Some(fields) = report.as_object_mut() {
        fields.insert("cpu".into(), cpu_name().into());
    }
    outln!("{}", serde_json::to_string_pretty(&report)?)?;
    Ok(())
}

/// Options of the physics benchmark.
#[derive(clap::Args)]
pub struct PhysicsArgs {
    /// Runs per scene; the median is reported.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Wall sizes to settle (blocks); 1000 is 10 walls of 10 courses of 10.
    #[arg(long, value_delimiter = ',', default_values_t = [10usize, 100, 1000])]
    pub walls: Vec<usize>,
    /// Simulated seconds of the `reach` and `wall` scenes.
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f32,
    /// Keep resting blocks awake in the `wall` scenes (as peers without sleeping do).
    #[arg(long)]
    pub no_sleep: bool,
    /// Settings of the `reach` and `hold` scenes (TOML, fields of `SimConfig`, e.g. a longer
    /// `physics_dt_s`). Default: built in (240 Hz).
    #[arg(long)]
    pub config: Option<std::path::PathBuf>,
}

pub fn physics(args: &PhysicsArgs) -> Result<()> {
    let bench = mason_bench::sim::PhysicsBench {
        runs: args.runs,
        walls: args.walls.clone(),
        seconds: args.seconds,
        sleeping: !args.no_sleep,
        robot: crate::load_config(args.config.as_deref(), true)?,
    };
    print_report(mason_bench::sim::physics(&bench)?)
}

/// Options of the stability benchmark.
#[derive(clap::Args)]
pub struct StabilityArgs {
    /// Runs per structure; the median is reported.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Structure sizes to settle for 5 s (blocks).
    #[arg(long, value_delimiter = ',', default_values_t = [10usize, 100, 1000])]
    pub blocks: Vec<usize>,
    /// Requests to send to the server for the requests/s figure (a 10-part structure, 5 s each).
    #[arg(long, default_value_t = 100)]
    pub requests: usize,
    /// Requests in flight at once.
    #[arg(long, default_value_t = 4)]
    pub concurrency: usize,
}

pub fn stability(args: &StabilityArgs) -> Result<()> {
    let settle = mason_bench::stability::settle_walls(&args.blocks, args.runs)?;
    // The 10-block running-bond wall, in millimetres.
    let centres: Vec<[f64; 3]> =
        scenarios::running_bond(1, 2, 5).steps().map(|s| (s.position_m * 1000.0).as_dvec3().to_array()).collect();
    let server = mason_bench::server::solve_rate(&centres, args.requests, args.concurrency)?;
    let out = serde_json::json!({
        "settle": settle,
        "server": server,
    });
    print_report(out)
}

/// Options of the environment benchmark.
#[derive(clap::Args)]
pub struct EnvArgs {
    /// Task name (see `mason env list`).
    #[arg(long, default_value = "path-finding")]
    pub task: String,
    /// Task settings (TOML), e.g. assets/tasks/place_gnd_tactile.toml.
    #[arg(long)]
    pub task_config: Option<std::path::PathBuf>,
    /// Environments stepped together (a vector env).
    #[arg(long, default_value_t = 1)]
    pub envs: usize,
    /// Worker threads for the vector env; also reports 1 thread for comparison.
    #[arg(long, default_value_t = 1, value_parser = crate::train::threads_parser())]
    pub threads: usize,
    /// Control steps to time per run, summed over the environments.
    #[arg(long, default_value_t = 2000)]
    pub steps: usize,
    /// Runs; the median is reported.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
}

fn env_rate(args: &EnvArgs, settings: Option<&str>, threads: usize) -> Result<Median> {
    Ok(mason_bench::env::control_steps_per_s(&args.task, settings, args.envs, threads, args.steps, args.runs)?)
}

pub fn env(args: &EnvArgs) -> Result<()> {
    let settings = args.task_config.as_deref().map(crate::read_text).transpose()?;
    let single = env_rate(args, settings.as_deref(), 1)?;
    let threaded = if args.threads > 1 { Some(env_rate(args, settings.as_deref(), args.threads)?) } else { None };
    let speedup = threaded.as_ref().map(|t| t.median / single.median);
    let mut rates = serde_json::json!({"threads_1": single});
    if let Some(threaded) = threaded {
        rates[format!("threads_{}", args.threads)] = serde_json::to_value(threaded)?;
    }
    let out = serde_json::json!({
        "task": args.task, "task_config": args.task_config, "envs": args.envs,
        "control_steps_per_s": rates, "speedup": speedup,
    });
    print_report(out)
}

/// Options of the TD3 benchmark.
#[derive(clap::Args)]
pub struct Td3Args {
    /// Runs per thread count; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Gradient steps per run.
    #[arg(long, default_value_t = 50)]
    pub steps: usize,
    /// Thread counts to measure.
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2], value_parser = crate::train::threads_parser())]
    pub threads: Vec<usize>,
    /// Python with torch and stable-baselines3: also run benches/peers/sb3_td3_update.py, one
    /// run a round between Mason's, and report the ratios (of the medians, and each round's).
    #[arg(long)]
    pub peer_python: Option<std::path::PathBuf>,
    /// Also time the gradient steps with bf16 products (`matmul_precision = "bf16"`), in the same
    /// rounds; needs a CPU with AVX512-BF16.
    #[arg(long)]
    pub bf16: bool,
    #[command(flatten)]
    pub device: crate::train::DeviceArgs,
}

pub fn td3(args: &Td3Args) -> Result<()> {
    use mason_bench::td3 as bench;
    use rand::SeedableRng;
    let device = args.device.device()?;
    let config = mason_td3::Td3Config::default();
    let bf16_config = mason_td3::Td3Config { matmul_precision: mason_td3::MatmulPrecision::Bf16, ..config.clone() };
    if args.bf16 {
        bf16_config.validate().map_err(|e| anyhow::anyhow!("--bf16: {e}"))?;
    }
    let (obs, act) = bench::UPDATE_SIZES;
    let batch = mason_td3::Batch::random(config.batch_size, obs, act, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0));
    // With a peer, the two alternate run by run (one run of each thread count, then the peer's
    // round): a shared machine's speed drifts over minutes, and runs taken one block after the
    // other would put the drift into the ratio. Each round's ratio is reported too.
    let peer_round = |runs: &str, matmul: bool| -> Result<Option<serde_json::Value>> {
        let threads = args.threads.iter().map(usize::to_string).collect::<Vec<_>>().join(",");
        let script = ["benches/peers/sb3_td3_update.py", "--runs", runs, "--threads", &threads];
        let extra: &[&str] = if matmul { &[] } else { &["--no-matmul"] };
        let argv: Vec<&str> = script.iter().chain(extra).copied().collect();
        Ok(args.peer_python.as_deref().map(|python| run_peer(python, &argv)).transpose()?)
    };
    let rounds = if args.peer_python.is_some() { args.runs.max(1) } else { 1 };
    let runs_per_round = if args.peer_python.is_some() { 1 } else { args.runs };
    let mut ours: Vec<Vec<f64>> = vec![Vec::new(); args.threads.len()];
    let mut ours_bf16: Vec<Vec<f64>> = vec![Vec::new(); args.threads.len()];
    let mut theirs: Vec<Vec<f64>> = vec![Vec::new(); args.threads.len()];
    let mut peer_info = None;
    for _ in 0..rounds {
        for (i, &threads) in args.threads.iter().enumerate() {
            let m = bench::gradient_steps_per_s(&config, &batch, threads, runs_per_round, args.steps, &device)?;
            ours[i].extend(m.runs);
            if args.bf16 {
                let m =
                    bench::gradient_steps_per_s(&bf16_config, &batch, threads, runs_per_round, args.steps, &device)?;
                ours_bf16[i].extend(m.runs);
            }
        }
        if let Some(round) = peer_round("1", false)? {
            for (i, threads) in args.threads.iter().enumerate() {
                let rate = round[format!("threads_{threads}")]["gradient_steps_per_s_median"].as_f64();
                theirs[i]
                    .push(rate.ok_or_else(|| anyhow::anyhow!("the SB3 peer reported no rate for {threads} threads"))?);
            }
            peer_info = Some(round);
        }
    }
    let key = |threads: usize| format!("threads_{threads}");
    let mut rates = serde_json::Map::new();
    let mut medians = Vec::new();
    for (&threads, runs) in args.threads.iter().zip(&ours) {
        let m = median(runs.clone());
        medians.push((threads, m.median));
        rates.insert(key(threads), serde_json::to_value(m)?);
    }
    let rates_bf16: Option<serde_json::Map<String, serde_json::Value>> = args.bf16.then(|| {
        args.threads
            .iter()
            .zip(&ours_bf16)
            .map(|(&t, runs)| (key(t), serde_json::json!(median(runs.clone()))))
            .collect()
    });
    let gemm_gflops = bench::matmul_gflops_1_thread(burn::tensor::FloatDType::F32, &device)?;
    let bf16_gflops = bench::matmul_gflops_1_thread(burn::tensor::FloatDType::BF16, &device)?;
    let bf16_kernel_gflops = mason_td3::bf16::available().then(bench::bf16_kernel_gflops_1_thread).transpose()?;
    let subnormals = bench::subnormal_moments_penalty(&batch, args.runs, args.steps, &device)?;
    let flops = bench::update_flops(obs, act, &config);
    let one_thread = medians.iter().find(|(t, _)| *t == 1).map(|m| m.1);
    // Per thread count: the ratio of the medians, and the median of the rounds' ratios.
    type Speedups = (serde_json::Map<String, serde_json::Value>, serde_json::Map<String, serde_json::Value>);
    let speedups = |ours: &[Vec<f64>], theirs: &[Vec<f64>]| -> Result<Speedups> {
        let (mut ratios, mut paired) = (serde_json::Map::new(), serde_json::Map::new());
        for ((&threads, ours), theirs) in args.threads.iter().zip(ours).zip(theirs) {
            let (ratio, by_round) = against_peer(ours, theirs);
            ratios.insert(key(threads), serde_json::json!(ratio));
            paired.insert(key(threads), serde_json::to_value(by_round)?);
        }
        Ok((ratios, paired))
    };
    let (peer, f32_speedups, bf16_speedups) = match peer_info {
        None => (None, None, None),
        Some(mut info) => {
            // The products' figures once, after the rounds.
            let products = peer_round("0", true)?.map(|p| p["matmul_256x400x300_gflops_1_thread"].clone());
            info["matmul_256x400x300_gflops_1_thread"] = products.unwrap_or_default();
            for (&threads, theirs) in args.threads.iter().zip(&theirs) {
                let sb3 = median(theirs.clone());
                info[key(threads)] = serde_json::json!({"gradient_steps_per_s_median": sb3.median, "runs": sb3.runs});
            }
            let bf16 = if args.bf16 { Some(speedups(&ours_bf16, &theirs)?) } else { None };
            (Some(info), Some(speedups(&ours, &theirs)?), bf16)
        }
    };
    let (ratios, paired) = f32_speedups.unzip();
    let (ratios_bf16, paired_bf16) = bf16_speedups.unzip();
    let out = serde_json::json!({
        "configuration": {"batch": config.batch_size, "obs": obs, "act": act, "hidden": config.hidden,
                          "critics": config.n_critics, "policy_delay": config.policy_delay, "device": args.device.device},
        "gradient_steps_per_s": rates,
        "gradient_steps_per_s_bf16": rates_bf16,
        "matmul_gflop_per_gradient_step": flops / 1e9,
        "matmul_256x400x300_gflops_1_thread": gemm_gflops,
        "matmul_256x400x300_bf16_gflops_1_thread": bf16_gflops,
        "matmul_256x400x300_bf16_kernel_gflops_1_thread": bf16_kernel_gflops,
        "update_gflops_1_thread": one_thread.map(|r| r * flops / 1e9),
        "ceiling_steps_per_s_1_thread": gemm_gflops * 1e9 / flops,
        "peer_sb3": peer,
        "speedup_over_sb3": ratios,
        "speedup_over_sb3_by_round": paired,
        "speedup_over_sb3_bf16": ratios_bf16,
        "speedup_over_sb3_bf16_by_round": paired_bf16,
        "subnormal_moments_1_thread": subnormals,
    });
    print_report(out)
}

/// Our runs against a peer's, taken round by round (one of each a round): the ratio of the
/// medians, and the median of each round's ratio.
fn against_peer(ours: &[f64], theirs: &[f64]) -> (f64, Median) {
    let ratio = median(ours.to_vec()).median / median(theirs.to_vec()).median;
    (ratio, median(ours.iter().zip(theirs).map(|(a, b)| a / b).collect()))
}

/// Options of the motion and construction benchmark.
#[derive(clap::Args)]
pub struct MotionArgs {
    /// Runs; medians are reported.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// TCP poses solved per run.
    #[arg(long, default_value_t = 200_000)]
    pub poses: usize,
}

/// Analytic IK solves per second, collision checks per second, the default build's planning
/// time per step and its wall time (no pictures), one core.
pub fn motion(args: &MotionArgs) -> Result<()> {
    print_report(mason_bench::construct::motion(args.runs, args.poses)?)
}

/// Options of the construction benchmark.
#[derive(clap::Args)]
pub struct ConstructionArgs {
    /// Runs of each request; medians are reported.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
}

/// The Hops `build` and `order` components' request times over HTTP, and the order search alone
/// with the physics only, on the bundled plans and generated structures of about 10, 20 and 50
/// parts.
pub fn construction(args: &ConstructionArgs) -> Result<()> {
    let cases = mason_bench::order::cases();
    let search = mason_bench::order::order_times(&cases, args.runs, true)?;
    let requests = mason_bench::server::construction_times(&cases, args.runs)?;
    print_report(serde_json::json!({
        "order_search_physics_only": search,
        "requests": requests,
    }))
}

/// Options of the tactile benchmark.
#[derive(clap::Args)]
pub struct TactileArgs {
    /// Frames per run; the median of the runs' per-frame times is reported.
    #[arg(long, default_value_t = 20)]
    pub frames: usize,
    /// Runs.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Image sizes, `WIDTHxHEIGHT`, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "640x480,320x240", value_parser = parse_size)]
    pub sizes: Vec<(usize, usize)>,
}

fn parse_size(text: &str) -> Result<(usize, usize), String> {
    let bad = || format!("{text:?}: expected WIDTHxHEIGHT, e.g. 640x480");
    let (w, h) = text.split_once('x').ok_or_else(bad)?;
    Ok((w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?))
}

/// Per-frame milliseconds of the DIGIT renderer at each size (640 × 480 and 320 × 240): on one thread for
/// each smoothing and three contacts (a 4 mm sphere pressed 1.5 mm, the block's face covering the
/// gel, nothing); on one and two threads with one and both sensors (two frames a step, the
/// sphere, exact smoothing); on the GPU wgpu finds, if any. Then a place-gnd control step without
/// and with the fingertip sensors on.
pub fn tactile(args: &TactileArgs) -> Result<()> {
    use mason_bench::tactile as bench;
    anyhow::ensure!(args.runs > 0 && args.frames > 0, "--runs and --frames must be positive");
    let (runs, count) = (args.runs, args.frames);
    let (mut cpu, mut steps, mut gpu) = (serde_json::Map::new(), serde_json::Map::new(), serde_json::Map::new());
    for &(w, h) in &args.sizes {
        cpu.insert(format!("{w}x{h}"), bench::frames_one_thread(w, h, runs, count)?);
        steps.extend(bench::frames_per_step(w, h, runs, count)?);
        #[cfg(not(feature = "tactile-gpu"))]
        gpu.insert("error".into(), "built without the tactile-gpu feature".into());
        #[cfg(feature = "tactile-gpu")]
        match mason_bench::tactile_gpu::frames(&mason_tactile::DigitConfig::with_size(w, h), runs, count) {
            Ok((adapter, frames)) => {
                gpu.insert("adapter".into(), adapter.into());
                gpu.insert(format!("{w}x{h}"), frames);
            }
            Err(e) => {
                gpu.insert("error".into(), e.to_string().into());
            }
        }
    }
    let mut out = serde_json::Map::new();
    out.insert("cpu_one_thread_ms_per_frame".into(), cpu.into());
    out.insert("cpu_exact_sphere_ms_per_step".into(), steps.into());
    out.insert("gpu_ms_per_frame".into(), gpu.into());
    // In the simulator: a place-gnd control step holding the part, without and with both
    // fingertip DIGITs (320 × 240) on, as `assets/tasks/place_gnd_tactile.toml` sets them.
    let tactile_toml = include_str!("../../../assets/tasks/place_gnd_tactile.toml");
    for (name, config) in [("place_gnd_step_ms", None), ("place_gnd_tactile_step_ms", Some(tactile_toml))] {
        let ms = mason_bench::env::holding_step_ms("place-gnd", config, args.frames, args.runs)?;
        out.insert(name.into(), serde_json::to_value(ms)?);
    }
    print_report(out)
}

/// Options of `mason bench recipe`.
#[derive(clap::Args)]
pub struct RecipeArgs {
    /// Environment steps each recipe trains for.
    #[arg(long, default_value_t = 6000)]
    pub steps: u64,
    /// Training seeds; the median over them is reported.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Where the runs go (their logs and curves). Default: a fresh folder in the temp directory.
    #[arg(long)]
    pub dir: Option<std::path::PathBuf>,
}

pub fn recipe(args: &RecipeArgs) -> Result<()> {
    let dir = args
        .dir
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("mason-bench-recipe-{}", std::process::id())));
    let device = burn::tensor::Device::flex();
    let comparison = mason_bench::recipe::compare_over_seeds(args.steps, args.seeds, &dir, &device)?;
    let report = serde_json::json!({
        "task": "point-mass",
        "steps": args.steps,
        "eval_cost_td3": comparison.eval_cost_td3,
        "eval_cost_fast": comparison.eval_cost_fast,
        "fast_beats_td3": comparison.fast_beats_td3,
        "runs": comparison.runs,
        "dir": dir,
    });
    print_report(report)
}

/// Options of the training throughput benchmark.
#[derive(clap::Args)]
pub struct TrainBenchArgs {
    /// Tasks to train on.
    #[arg(long, value_delimiter = ',', default_values_t = ["path-finding".to_owned(), "place-gnd".to_owned()])]
    pub tasks: Vec<String>,
    /// Environment steps per run: the paper's settings collect 4,096 before the first update, then
    /// rollouts of 1,024 steps with 100 gradient steps each.
    #[arg(long, default_value_t = 20_480)]
    pub steps: u64,
    /// Runs per task; the median is reported.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Training threads (the update's matrix products); the environment steps on one.
    #[arg(long, default_value_t = 1, value_parser = crate::train::threads_parser())]
    pub threads: usize,
    /// Python with the `mason` wheel, torch and stable-baselines3: also train SB3's TD3 with the same
    /// settings on the same environments (benches/peers/sb3_td3_train.py), one run a round between
    /// Mason's, and report the ratios (of the medians, and each round's).
    #[arg(long)]
    pub peer_python: Option<std::path::PathBuf>,
    /// Torch threads of the peer (default: `--threads`). `--threads 2 --overlap-rollouts
    /// --peer-threads 2` compares the two on two cores each.
    #[arg(long, value_parser = crate::train::threads_parser())]
    pub peer_threads: Option<usize>,
    /// Also time `overlap_rollouts` (each rollout collected on a thread of its own beside the
    /// previous one's gradient steps, which leave it one of `--threads` while it runs).
    #[arg(long)]
    pub overlap_rollouts: bool,
    /// Mason's networks multiply in bf16 (`matmul_precision = "bf16"`; needs AVX512-BF16). The
    /// peer stays f32, as SB3 runs.
    #[arg(long)]
    pub bf16: bool,
}

/// Environment steps per second of short training runs with the paper's settings, training
/// included (rollouts and updates; no evaluations or checkpoints), beside SB3's on the same tasks.
pub fn train(args: &TrainBenchArgs) -> Result<()> {
    anyhow::ensure!(args.runs > 0 && args.steps > 0, "--runs and --steps must be positive");
    let device = burn::tensor::Device::flex();
    let config = mason_td3::Td3Config {
        total_steps: args.steps,
        eval_every: 0,
        checkpoint_every: args.steps + 1,
        save_replay_buffer: false,
        train_threads: args.threads,
        matmul_precision: if args.bf16 { mason_td3::MatmulPrecision::Bf16 } else { mason_td3::MatmulPrecision::F32 },
        ..mason_td3::Td3Config::paper()
    };
    if args.bf16 {
        config.validate().map_err(|e| anyhow::anyhow!("--bf16: {e}"))?;
    }
    let scratch = std::env::temp_dir().join(format!("mason-bench-train-{}", std::process::id()));
    let peer_threads = args.peer_threads.unwrap_or(args.threads);
    let mut tasks = serde_json::Map::new();
    for task in &args.tasks {
        let spec = crate::train::task_spec(task, None, 1, false)?;
        let overlapped_config = mason_td3::Td3Config { overlap_rollouts: true, ..config.clone() };
        let (steps, threads) = (args.steps.to_string(), peer_threads.to_string());
        let peer_args = ["benches/peers/sb3_td3_train.py", "--task", task, "--steps", &steps, "--runs", "1"];
        let peer_args = [&peer_args[..], &["--threads", &threads]].concat();
        // Round by round, as `bench td3`: each round one run of each trainer, so a shared
        // machine's drift falls on all of them alike.
        let (mut alternating, mut overlapped, mut sb3, mut peer) = (vec![], vec![], vec![], None);
        for round in 0..args.runs {
            alternating.push(mason_bench::td3::training_steps_per_s(&spec, &config, round, &scratch, &device)?);
            if args.overlap_rollouts {
                overlapped.push(mason_bench::td3::training_steps_per_s(
                    &spec,
                    &overlapped_config,
                    round,
                    &scratch,
                    &device,
                )?);
            }
            if let Some(python) = args.peer_python.as_deref() {
                let report = run_peer(python, &peer_args)?;
                let rate = report["steps_per_s"]["median"].as_f64();
                sb3.push(rate.ok_or_else(|| anyhow::anyhow!("the SB3 training peer reported no rate: {report}"))?);
                peer = Some(report);
            }
        }
        std::fs::remove_dir_all(&scratch).ok();
        if let Some(report) = &mut peer {
            report["steps_per_s"] = serde_json::to_value(median(sb3.clone()))?;
        }
        // Each trainer against SB3: the ratio of the medians and each round's.
        let against_sb3 = |runs: &[(f64, mason_td3::TimeSpent)]| {
            let rates: Vec<f64> = runs.iter().map(|r| r.0).collect();
            (!sb3.is_empty()).then(|| against_peer(&rates, &sb3)).unzip()
        };
        let (mason, spent) = mason_bench::td3::median_run(&alternating);
        let overlapped_report = (!overlapped.is_empty()).then(|| {
            let (m, spent) = mason_bench::td3::median_run(&overlapped);
            let (ratio, by_round) = against_sb3(&overlapped);
            serde_json::json!({"mason_steps_per_s": m, "mason_time_s": spent,
                               "speedup_over_sb3": ratio, "speedup_over_sb3_by_round": by_round,
                               "speedup_over_alternating": m.median / mason.median})
        });
        let (ratio, by_round) = against_sb3(&alternating);
        tasks.insert(
            task.clone(),
            serde_json::json!({"mason_steps_per_s": mason, "mason_time_s": spent, "peer_sb3": peer,
                               "speedup_over_sb3": ratio, "speedup_over_sb3_by_round": by_round,
                               "overlapped": overlapped_report}),
        );
    }
    let report = serde_json::json!({
        "configuration": {"preset": "paper", "steps": args.steps, "train_threads": args.threads,
                          "matmul_precision": config.matmul_precision,
                          "peer_threads": args.peer_python.as_ref().map(|_| peer_threads),
                          "learning_starts": config.learning_starts, "train_freq": config.train_freq,
                          "gradient_steps": config.gradient_steps},
        "tasks": tasks,
    });
    print_report(report)
}

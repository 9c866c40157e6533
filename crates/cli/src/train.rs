//! `mason train`, `mason eval` and `mason bench td3`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burn::tensor::Device;
use mason_td3::{RunDir, TaskSpec, Td3Config, Trainer};
use serde::Serialize;

/// Options of `mason train`.
#[derive(clap::Args)]
pub struct TrainArgs {
    /// Task to train on (see `mason env list`).
    #[arg(long, required_unless_present = "resume")]
    pub task: Option<String>,
    /// Training settings (TOML, fields of `Td3Config`; unset fields keep the paper's values).
    #[arg(long, conflicts_with = "preset")]
    pub config: Option<PathBuf>,
    /// Named settings instead of a file: paper (the source paper's, assets/td3/paper.toml), ddpg, pendulum, fast (assets/td3/fast.toml) or structure (fast with a set encoder, for place-structure: assets/td3/structure.toml).
    #[arg(long)]
    pub preset: Option<String>,
    /// Task settings (TOML), e.g. assets/tasks/path_finding.toml; the run keeps a copy
    /// (`task.toml`) and resumes on it.
    #[arg(long)]
    pub task_config: Option<PathBuf>,
    /// Run directory. Default: runs/TASK-seedSEED.
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Override the settings' total environment steps; with --resume, extend the run to this many.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Override the settings' seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Record when the evaluation's mean final error first reaches this (mm): the summary gives
    /// the steps and wall-clock minutes it took.
    #[arg(long)]
    pub target_error_mm: Option<f64>,
    /// Collect each rollout while the previous one's gradient steps run beside it (sets
    /// `overlap_rollouts`; the rollouts then act one round of updates behind). The gradient steps
    /// leave the rollout one of the training threads while it runs.
    #[arg(long, conflicts_with = "resume")]
    pub overlap_rollouts: bool,
    /// Threads for the gradient steps (sets `train_threads`; also when resuming). Only the speed
    /// changes: the run's results are the same bit for bit on any number of threads.
    #[arg(long, value_parser = threads_parser())]
    pub train_threads: Option<usize>,
    /// Multiply in bf16 (sets `matmul_precision = "bf16"`: bf16 operands, f32 sums; needs a CPU
    /// with AVX512-BF16).
    #[arg(long, conflicts_with = "resume")]
    pub bf16: bool,
    /// Continue the run in this directory from its latest checkpoint.
    #[arg(long, conflicts_with_all = ["config", "preset", "dir", "seed"])]
    pub resume: Option<PathBuf>,
    /// Stop (without a final checkpoint) once this many steps are done, as if killed.
    #[arg(long, hide = true)]
    pub stop_at: Option<u64>,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// Where the networks run.
#[derive(clap::Args)]
pub struct DeviceArgs {
    /// Backend for the networks: cpu (burn's flex), or cuda / wgpu in builds with those features.
    #[arg(long, default_value = "cpu")]
    pub device: String,
}

impl DeviceArgs {
    pub fn device(&self) -> Result<Device> {
        match self.device.as_str() {
            "cpu" | "flex" => Ok(Device::flex()),
            #[cfg(feature = "cuda")]
            "cuda" => Ok(Device::cuda(0usize)),
            #[cfg(feature = "wgpu")]
            "wgpu" => Ok(Device::wgpu(Default::default())),
            other => Err(crate::BadArgument(format!(
                "--device {other}: this build has `cpu` (rebuild with --features cuda or wgpu for GPUs)"
            ))
            .into()),
        }
    }
}

/// Options of `mason eval`.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// Run directory (its latest checkpoint) or a `policy_<steps>.safetensors` file.
    pub run: PathBuf,
    /// Task to evaluate on.
    #[arg(long)]
    pub task: String,
    /// Task settings (TOML). Default: those the run directory recorded (`task.toml`), else the
    /// task's own.
    #[arg(long)]
    pub task_config: Option<PathBuf>,
    /// Evaluation structures (of the task's 100 unseen ones).
    #[arg(long, default_value_t = 100, value_parser = episodes_parser())]
    pub episodes: u64,
    /// Run on the first training structures instead of the unseen ones: for choosing between runs
    /// or settings without looking at the structures results are reported on.
    #[arg(long)]
    pub training_structures: bool,
    /// Output JSON; a PNG of the per-structure errors goes beside it.
    #[arg(short, long, default_value = "eval.json")]
    pub output: PathBuf,
    /// Worker threads.
    #[arg(long, default_value_t = 2, value_parser = threads_parser())]
    pub threads: usize,
}

/// The number of unseen evaluation structures.
fn evaluation_structures() -> u64 {
    mason_env::EVAL_STRUCTURES.end - mason_env::EVAL_STRUCTURES.start
}

/// `--episodes` of an evaluation: 1 to the number of unseen structures.
pub fn episodes_parser() -> clap::builder::RangedU64ValueParser<u64> {
    clap::builder::RangedU64ValueParser::new().range(1..=evaluation_structures())
}

/// `--threads`: 1 to [`mason_model::limits::MAX_THREADS`].
pub fn threads_parser() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::new().range(1..=mason_model::limits::MAX_THREADS as u64)
}

pub(crate) fn task_spec(
    task: &str,
    task_config: Option<&Path>,
    episodes: u64,
    training: bool,
) -> Result<TaskSpec<'static>> {
    if !(1..=evaluation_structures()).contains(&episodes) {
        let message = format!("{episodes} evaluation episodes: expected 1 to {}", evaluation_structures());
        return Err(crate::BadArgument(message).into());
    }
    let text = task_config.map(crate::read_text).transpose()?;
    mason_env::make(task, text.as_deref())?;
    let name = task.to_owned();
    let start = if training { mason_env::TRAIN_STRUCTURES.start } else { mason_env::EVAL_STRUCTURES.start };
    Ok(TaskSpec {
        name: task.to_owned(),
        make: Box::new(move || mason_env::make(&name, text.as_deref())),
        eval_seeds: (start..start + episodes).collect(),
        success_threshold_m: 0.01,
    })
}

/// The task settings a resumed run continues on: those it recorded. A `--task-config` that differs
/// from them is refused; one given to a run that recorded none (begun on the task's defaults, or
/// before runs recorded them) is used, and said so.
fn recorded_task_settings(dir: &Path, given: Option<&Path>) -> Result<Option<PathBuf>> {
    match (RunDir::new(dir).task_settings(), given) {
        (Some(recorded), None) => Ok(Some(recorded)),
        (Some(recorded), Some(path)) => {
            let read = |p: &Path| crate::read_text(p);
            if read(&recorded)? != read(path)? {
                bail!(
                    "--task-config {}: the run was trained on the task settings in {}, which differ; resume without --task-config",
                    path.display(),
                    recorded.display()
                );
            }
            Ok(Some(recorded))
        }
        (None, Some(path)) => {
            eprintln!("note: {} records no task settings; resuming on --task-config {}", dir.display(), path.display());
            Ok(Some(path.to_owned()))
        }
        (None, None) => Ok(None),
    }
}

pub fn train(args: &TrainArgs) -> Result<()> {
    let device = args.device.device()?;
    let (task, eval_episodes, fresh) = match &args.resume {
        Some(dir) => {
            let run = RunDir::new(dir);
            let config = run.config()?;
            let task = match &args.task {
                Some(t) => t.clone(),
                None => run.task().map_err(|e| anyhow::anyhow!("{e}: pass --task"))?,
            };
            (task, config.eval_episodes, None)
        }
        None => {
            let task = args.task.clone().expect("clap requires --task without --resume");
            let mut config = match (&args.config, &args.preset) {
                (Some(path), _) => Td3Config::from_toml(&crate::read_text(path)?, &path.display().to_string())?,
                (None, Some(name)) => Td3Config::preset(name)?,
                (None, None) => Td3Config::paper(),
            };
            config.total_steps = args.steps.unwrap_or(config.total_steps);
            config.seed = args.seed.unwrap_or(config.seed);
            config.overlap_rollouts |= args.overlap_rollouts;
            config.train_threads = args.train_threads.unwrap_or(config.train_threads);
            if args.bf16 {
                config.matmul_precision = mason_td3::MatmulPrecision::Bf16;
                config.validate().map_err(|e| crate::BadArgument(format!("--bf16: {e}")))?;
            }
            if let Some(mm) = args.target_error_mm {
                config.target_error_m = Some(mm / 1e3);
                config.validate().map_err(|e| crate::BadArgument(format!("--target-error-mm {mm}: {e}")))?;
            }
            let dir = args.dir.clone().unwrap_or_else(|| PathBuf::from(format!("runs/{task}-seed{}", config.seed)));
            (task, config.eval_episodes, Some((config, dir)))
        }
    };
    let task_config = match &args.resume {
        Some(dir) => recorded_task_settings(dir, args.task_config.as_deref())?,
        None => args.task_config.clone(),
    };
    let spec = task_spec(&task, task_config.as_deref(), eval_episodes as u64, false)?;
    let mut trainer = match (fresh, &args.resume) {
        (Some((config, dir)), _) => {
            eprintln!("training on {task} in {}", dir.display());
            let trainer = Trainer::create(&spec, config, &dir, &device)?;
            if let Some(path) = &args.task_config {
                // The run keeps its task settings, so a resume continues on them.
                RunDir::new(&dir).record_task_settings(path)?;
            }
            trainer
        }
        (None, Some(dir)) => {
            let mut trainer = Trainer::resume(&spec, dir, &device)?;
            if let Some(threads) = args.train_threads {
                trainer.set_train_threads(threads)?;
            }
            match args.steps {
                Some(steps) => {
                    trainer.extend_to(steps).map_err(|e| anyhow::anyhow!("--steps {steps}: {e}"))?;
                    eprintln!("resuming {} at step {}, extended to {steps} steps", dir.display(), trainer.steps());
                }
                None if trainer.steps() >= trainer.config().total_steps => bail!(
                    "{} is complete ({} of {} steps): pass --steps N with N > {1} to extend it",
                    dir.display(),
                    trainer.steps(),
                    trainer.config().total_steps
                ),
                None => eprintln!("resuming {} at step {}", dir.display(), trainer.steps()),
            }
            trainer
        }
        (None, None) => unreachable!("either a new run or a resumed one"),
    };
    if let Some(stop) = args.stop_at {
        trainer.run_until(stop, true)?;
        eprintln!("stopped at step {} without a final checkpoint", trainer.steps());
        return Ok(());
    }
    let summary = trainer.run(std::io::IsTerminal::is_terminal(&std::io::stderr()))?;
    if let Some(target) = trainer.config().target_error_m {
        match &summary.target_reached {
            Some(t) => eprintln!(
                "target {:.1} mm first reached at {} steps, after {:.1} minutes of training ({:.2} mm)",
                target * 1e3,
                t.step,
                t.minutes,
                t.final_error_m * 1e3
            ),
            None => eprintln!("target {:.1} mm not reached in {} steps", target * 1e3, summary.steps),
        }
    }
    outln!("{}", serde_json::to_string_pretty(&summary)?)?;
    Ok(())
}

pub fn eval(args: &EvalArgs) -> Result<()> {
    crate::check_output("-o", &args.output)?;
    let device = Device::flex();
    let agent = mason_td3::load_policy(&args.run, &device)?;
    // A run directory evaluates on the task settings it recorded, unless told others.
    let task_config = args.task_config.clone().or_else(|| RunDir::new(&args.run).task_settings());
    let spec = task_spec(&args.task, task_config.as_deref(), args.episodes, args.training_structures)?;
    let steps = mason_td3::trained_steps(&args.run).unwrap_or(0);
    let report = mason_td3::evaluate(&agent, &spec, steps, args.threads)?;
    let finals = || report.per_episode.iter().map(|e| &e.final_info);
    let (by_situation, sensing) = (mason_env::situation_report(finals()), mason_env::sensing_report(finals()));
    #[derive(Serialize)]
    struct Written<'a> {
        #[serde(flatten)]
        report: &'a mason_td3::EvalReport,
        #[serde(skip_serializing_if = "Option::is_none")]
        by_situation: &'a Option<mason_env::SituationReport>,
        #[serde(skip_serializing_if = "Option::is_none")]
        sensing: &'a Option<mason_env::SensingReport>,
    }
    std::fs::write(
        &args.output,
        serde_json::to_string_pretty(&Written { report: &report, by_situation: &by_situation, sensing: &sensing })?,
    )
    .with_context(|| format!("writing {}", args.output.display()))?;
    let png = args.output.with_extension("png");
    mason_td3::plot::episode_results(&report, &format!("{} on {}", args.run.display(), args.task), &png)?;
    #[derive(Serialize)]
    struct Summary<'a> {
        task: &'a str,
        structures: &'a str,
        episodes: usize,
        mean_reward: f64,
        mean_cost: f64,
        final_error_m: Option<f64>,
        median_final_error_m: Option<f64>,
        success_rate: Option<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        by_situation: Option<mason_env::SituationReport>,
        json: &'a Path,
        png: &'a Path,
    }
    let summary = Summary {
        task: &args.task,
        structures: if args.training_structures { "training" } else { "unseen" },
        episodes: report.episodes,
        mean_reward: report.mean_reward,
        mean_cost: report.mean_cost,
        final_error_m: report.final_error_m,
        median_final_error_m: report.median_final_error_m,
        success_rate: report.success_rate,
        by_situation,
        json: &args.output,
        png: &png,
    };
    outln!("{}", serde_json::to_string_pretty(&summary)?)?;
    Ok(())
}

pub fn curves(run: &Path, output: Option<PathBuf>) -> Result<()> {
    let records = mason_td3::log::read_records(run)?;
    let output = output.unwrap_or_else(|| run.join("curves.png"));
    let task = RunDir::new(run).task().unwrap_or_else(|_| "a task".into());
    let steps = records.iter().map(|r| r.step()).max().unwrap_or(0);
    mason_td3::plot::learning_curves(&records, &format!("TD3 on {task} ({steps} steps)"), &output)?;
    eprintln!("wrote {}", output.display());
    Ok(())
}

/// `mason curves --compare LABEL=RUN …`: the runs' evaluation errors on one figure.
pub fn compare(
    runs: &[String],
    target_mm: Option<f64>,
    marks: &[String],
    title: &str,
    output: Option<PathBuf>,
) -> Result<()> {
    let marks = marks
        .iter()
        .map(|spec| {
            let (step, label) = spec.split_once('=').with_context(|| format!("--mark {spec}: expected STEP=LABEL"))?;
            let step = step.parse().with_context(|| format!("--mark {spec}: `{step}` is not a step count"))?;
            Ok((step, label.to_owned()))
        })
        .collect::<Result<Vec<(u64, String)>>>()?;
    let runs = runs
        .iter()
        .map(|spec| {
            let (label, dir) =
                spec.split_once('=').with_context(|| format!("--compare {spec}: expected LABEL=RUN_DIR"))?;
            let records = mason_td3::log::read_records(Path::new(dir))?;
            Ok((label.to_owned(), records))
        })
        .collect::<Result<Vec<_>>>()?;
    let output = output.unwrap_or_else(|| PathBuf::from("compare.png"));
    mason_td3::plot::compare_errors(&runs, target_mm, &marks, title, &output)?;
    eprintln!("wrote {}", output.display());
    Ok(())
}

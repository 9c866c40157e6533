//! TD3 as stable-baselines3 runs it, on burn's CPU backend (GPU backends behind features), and
//! the training runs around it.
//!
//! The algorithm, in a few files as cleanrl writes it:
//! - [`Td3Config`]: the paper's settings (design §6) and presets (`paper`, `ddpg`, `pendulum`, `fast`).
//! - [`Ensemble`]: MLPs with PyTorch's initialisation; twin critics as one batched network;
//!   [`SetEncoder`]: Deep Sets in front, for a set of any number of parts in any order.
//! - [`bf16`](mod@bf16): the networks' products in bf16 with f32 sums, on AVX512-BF16 (opt in).
//! - [`Td3`]: the update (target smoothing, min of twin critics, delayed actor, Polyak targets).
//! - [`ReplayBuffer`]: preallocated f32 transitions (optionally with the expert's action as a
//!   behaviour-cloning label), uniform sampling with replacement.
//! - [`NetworkInputs`]: the observation and, optionally, offsets within it on a log scale and the
//!   set a set encoder reads ([`SetInputs`]).
//! - [`ObservationNormalizer`]: running mean and standard deviation of the observations.
//!
//! The runs around it ([`run`]):
//! - [`Trainer`]: rollouts, training, evaluation on unseen structures, logs, checkpoints, resume.
//! - [`evaluate`], [`load_policy`]: a saved policy on a task's evaluation structures.
//! - [`checkpoint`]: safetensors files of networks, optimiser state and replay buffer.
//! - [`tensorboard`], [`log`], [`plot`]: event files, JSONL/CSV metrics, PNG learning curves.

mod agent;
pub mod bf16;
mod buffer;
mod config;
mod fused;
mod inputs;
mod nets;
mod normalizer;
pub mod run;

use std::path::PathBuf;

pub use agent::{Adam, Batch, BehaviourCloning, FLUSH_SUBNORMALS_EVERY, StepLosses, Td3};
pub use buffer::ReplayBuffer;
pub use config::{BcDistance, BcLabels, MatmulPrecision, Td3Config, TrainStructures, Unbounded, Warmup};
pub use inputs::{NetworkInputs, RELATIVE_SCALE_M, SetInputs, cutoff_weight};
pub use nets::{Ensemble, SetEncoder, tensor_from, tensor_to_vec};
pub use normalizer::ObservationNormalizer;
pub use run::dir::{
    ActFn, CHECKPOINT_FILE, CONFIG_FILE, POLICY_FILE, RunDir, TASK_SETTINGS_FILE, load_policy, policy_fn, read_config,
    save_policy, trained_steps,
};
pub use run::eval::{EpisodeResult, EvalReport, MakeEnv, TaskSpec, evaluate, summarise};
pub use run::lock::LOCK_FILE;
pub use run::trainer::{RunSummary, TargetReached, TimeSpent, Trainer, thread_pool};
pub use run::{checkpoint, log, plot, tensorboard};

/// What can go wrong in training.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Td3Error {
    /// Settings that cannot run.
    #[error("bad training settings: {0}")]
    Config(String),
    /// A file or folder of the run that cannot be written or read.
    #[error("{}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The reason.
        source: std::io::Error,
    },
    /// A folder that is not a run directory (its settings cannot be read).
    #[error("{} (is {} a run directory made by `mason train`?)", path.display(), dir.display())]
    NotARun {
        /// The settings file looked for.
        path: PathBuf,
        /// The folder.
        dir: PathBuf,
        /// The reason.
        source: std::io::Error,
    },
    /// A new run in a folder that holds one already.
    #[error("{} already holds a run: resume it with `mason train --resume {0}` or pick another directory", dir.display())]
    RunExists {
        /// The folder.
        dir: PathBuf,
    },
    /// A run that stopped (crashed, diverged or was killed) before its first checkpoint: there is
    /// nothing to resume, and a new run would overwrite its logs.
    #[error(
        "{} holds a run that stopped before its first checkpoint: there is nothing to resume; remove the directory to start it again, or pick another",
        dir.display()
    )]
    RunWithoutCheckpoint {
        /// The folder.
        dir: PathBuf,
    },
    /// A run directory another process is training in.
    #[error("{} is in use: {process} is training in it (its {})", dir.display(), crate::LOCK_FILE)]
    RunInUse {
        /// The folder.
        dir: PathBuf,
        /// The holder, by process id where known.
        process: String,
    },
    /// A resume with another task than the run's.
    #[error("{} is a run of task `{trained}`, not `{given}`", dir.display())]
    OtherTask {
        /// The run directory.
        dir: PathBuf,
        /// The run's task.
        trained: String,
        /// The task given.
        given: String,
    },
    /// The run's metrics cannot be read.
    #[error(transparent)]
    Log(#[from] log::LogError),
    /// A figure cannot be drawn.
    #[error(transparent)]
    Plot(#[from] plot::PlotError),
    /// The training threads cannot start.
    #[error("cannot start {threads} training threads")]
    Threads {
        /// How many were asked for.
        threads: usize,
        /// The reason.
        source: rayon::ThreadPoolBuildError,
    },
    /// A checkpoint that cannot be written or read.
    #[error("checkpoint {}: {what}", path.display())]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A policy that does not fit the task it is given.
    #[error("policy does not fit: {0}")]
    Mismatch(String),
    /// The environment failed.
    #[error("task `{task}` at step {step}")]
    Env {
        /// The task.
        task: String,
        /// Environment steps done when it failed.
        step: u64,
        /// The environment's error.
        source: mason_gym::EnvError,
    },
    /// Training produced non-finite numbers.
    #[error("training diverged at step {step}: {what}")]
    Diverged {
        /// Environment steps done.
        step: u64,
        /// What was non-finite.
        what: String,
    },
}

impl Td3Error {
    fn env(task: &str, step: u64, source: mason_gym::EnvError) -> Self {
        Self::Env { task: task.to_owned(), step, source }
    }
}

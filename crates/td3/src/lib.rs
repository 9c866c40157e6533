//! TD3 as stable-baselines3 runs it, on burn's CPU backend (GPU backends behind features), and
//! the training runs around it.
//!
//! - [`Td3Config`]: the seed's settings (design §6) and presets (`seed`, `ddpg`, `pendulum`, `fast`).
//! - [`Ensemble`]: MLPs with PyTorch's initialisation; twin critics as one batched network.
//! - [`Td3`]: the update (target smoothing, min of twin critics, delayed actor, Polyak targets).
//! - [`ReplayBuffer`]: preallocated f32 transitions (optionally with the expert's action as a
//!   behaviour-cloning label), uniform sampling with replacement.
//! - [`NetworkInputs`]: the observation and, optionally, offsets within it on a log scale.
//! - [`ObservationNormalizer`]: running mean and standard deviation of the observations.
//! - [`Trainer`]: rollouts, training, evaluation on unseen structures, logs, checkpoints, resume.
//! - [`evaluate`], [`load_policy`]: a saved policy on a task's evaluation structures.
//! - [`tensorboard`], [`log`], [`plot`]: event files, JSONL/CSV metrics, PNG learning curves.
//! - [`recipe`]: the fast recipe against plain TD3 on a toy goal task (`mason bench recipe`).

mod agent;
mod buffer;
pub mod checkpoint;
mod config;
mod eval;
mod inputs;
pub mod log;
mod nets;
mod normalizer;
pub mod plot;
pub mod recipe;
pub mod tensorboard;
mod trainer;

use std::path::PathBuf;

pub use agent::{Adam, Batch, BehaviourCloning, FLUSH_SUBNORMALS_EVERY, StepLosses, Td3};
pub use buffer::ReplayBuffer;
pub use config::{BcDistance, BcLabels, Td3Config, Warmup};
pub use eval::{EpisodeResult, EvalReport, MakeEnv, TaskSpec, evaluate, summarise};
pub use inputs::{NetworkInputs, RELATIVE_SCALE_M};
pub use nets::{Ensemble, tensor_from, tensor_to_vec};
pub use normalizer::ObservationNormalizer;
pub use trainer::{
    CHECKPOINT_FILE, CONFIG_FILE, POLICY_FILE, RunSummary, TargetReached, TimeSpent, Trainer, load_policy, read_config,
    save_policy,
};

/// What can go wrong in training.
#[derive(Debug, thiserror::Error)]
pub enum Td3Error {
    /// Settings that cannot run.
    #[error("bad training settings: {0}")]
    Config(String),
    /// The run directory or its files.
    #[error("{0}")]
    Run(String),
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
    #[error("task `{task}` at step {step}: {source}")]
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

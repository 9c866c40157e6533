/// What can go wrong calling an environment (or checking one).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// `step` was called before `reset`, or after the episode ended.
    #[error("step called without a running episode: call reset first")]
    NotReset,
    /// The action has the wrong length or a non-finite value.
    #[error("invalid action: {0}")]
    InvalidAction(String),
    /// Goals or info given to a goal reward do not fit the task.
    #[error("invalid goal: {0}")]
    InvalidGoal(String),
    /// No task by that name, or its settings are invalid.
    #[error("{0}")]
    InvalidTask(String),
    /// The task's simulation failed (e.g. diverged).
    #[error("environment failed: {0}")]
    Backend(String),
    /// The environment breaks the interface's contract (reported by [`crate::check_env`]).
    #[error("check_env: {0}")]
    Nonconforming(String),
}

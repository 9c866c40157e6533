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
    /// The task's simulation failed (e.g. diverged). The task's error is the source, with the
    /// simulator's own beneath it (say `SimError::Diverged { step, body }`), to read or downcast.
    #[error("the simulation failed")]
    Backend(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// The environment breaks the interface's contract (reported by [`crate::check_env`]).
    #[error("check_env: {0}")]
    Nonconforming(String),
}

/// An error and its causes on one line, `outer: inner: …`, for the places that show a user one
/// string (Python exceptions, logs) where a variant keeps its cause as a source, not in its message.
pub fn with_causes(error: &dyn std::error::Error) -> String {
    let mut message = error.to_string();
    let mut cause = error.source();
    while let Some(e) = cause {
        // An error that already quotes its cause (`cannot access x: Is a directory`) says it once.
        let text = e.to_string();
        if !message.ends_with(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        cause = e.source();
    }
    message
}

//! The tasks' own errors, kept typed underneath [`EnvError`]: a task's simulation fails with a
//! [`TaskError`], which the [`mason_gym::Env`] interface carries as [`EnvError::Backend`]'s source.

use mason_gym::EnvError;
use mason_sim::SimError;

/// What can go wrong inside a task.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TaskError {
    /// The simulator failed: it diverged (naming the step and the body), lost a body, or found no
    /// inverse kinematics solution.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The episode of this seed could not start: the start grasp did not hold the part.
    #[error("episode of seed {seed}: the start grasp did not hold the part")]
    StartGraspSlipped {
        /// The episode's seed.
        seed: u64,
    },
    /// No step of the structures drawn for this seed could be handed over: no collision-free
    /// configuration reaches its approach pose, or the small placement errors toppled what stood.
    #[error("episode of seed {seed}: no structure step in {draws} draws could be handed over")]
    NoStart {
        /// The episode's seed.
        seed: u64,
        /// Steps drawn.
        draws: usize,
    },
    /// What the interface names itself: a bad action or setting, no running episode.
    #[error(transparent)]
    Env(#[from] EnvError),
}

impl From<TaskError> for EnvError {
    fn from(error: TaskError) -> Self {
        match error {
            TaskError::Env(e) => e,
            other => EnvError::Backend(Box::new(other)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_divergence_reaches_the_interface_with_its_step_and_body() {
        let diverged = SimError::Diverged { step: 41, body: "part 3".into(), what: "speed NaN".into() };
        let error = EnvError::from(TaskError::from(diverged));
        let EnvError::Backend(source) = &error else { panic!("expected Backend, got {error:?}") };
        let task = source.downcast_ref::<TaskError>().expect("the task's error is the source");
        assert!(matches!(task, TaskError::Sim(SimError::Diverged { step: 41, body, .. }) if body == "part 3"));
        let message = mason_gym::with_causes(&error);
        assert!(message.starts_with("the simulation failed: ") && message.contains("part 3"), "{message}");
    }

    #[test]
    fn the_interfaces_own_errors_pass_through_unwrapped() {
        let error = EnvError::from(TaskError::from(EnvError::NotReset));
        assert!(matches!(error, EnvError::NotReset));
    }
}

/// What can go wrong checking a structure.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StabilityError {
    /// The structure could not be read.
    #[error(transparent)]
    Model(#[from] mason_model::ModelError),
    /// The simulation failed (for example it diverged).
    #[error(transparent)]
    Sim(#[from] mason_sim::SimError),
    /// The check was stopped before it finished.
    #[error("stopped ({reason}) after {simulated_s:.2} simulated seconds")]
    Stopped {
        /// `cancelled` or `deadline passed`.
        reason: &'static str,
        /// Seconds simulated by then.
        simulated_s: f32,
    },
    /// A block or setting is out of range.
    #[error("{what}: {problem}")]
    Invalid {
        /// The block or setting, e.g. `block 3: size_m`.
        what: String,
        /// What is wrong and what was expected.
        problem: String,
    },
}

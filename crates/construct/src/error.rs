//! What can stop a build before or outside its steps. A step that cannot be built is not an
//! error: it is reported with its [`crate::Failure`], and the build goes on.

/// What can go wrong setting up a builder, checking a plan or running a placer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConstructError {
    /// Build settings that cannot run: the origin (file or default), the field and what was
    /// expected.
    #[error("{0}")]
    Config(String),
    /// The robot's URDF does not give the planner an arm.
    #[error(transparent)]
    Robot(#[from] mason_motion::MotionError),
    /// The plan names unknown parts, or targets that overlap (the error names the step).
    #[error(transparent)]
    Plan(#[from] mason_model::ModelError),
    /// The simulator failed.
    #[error(transparent)]
    Sim(#[from] mason_sim::SimError),
    /// The home configuration touches the ground or the station.
    #[error("home_rad {home_rad:?} collides: {contact}")]
    HomeCollides {
        /// The configuration, rad.
        home_rad: Vec<f32>,
        /// What it touches.
        contact: String,
    },
    /// The build was stopped from outside ([`crate::Builder::set_stop`]) before its end.
    #[error("build stopped ({reason}) after {steps_done} steps")]
    Stopped {
        /// Why, as the stop function said (e.g. `deadline passed`, `cancelled`).
        reason: &'static str,
        /// Steps finished before the stop.
        steps_done: usize,
    },
    /// A placer could not act: no inverse kinematics near the target, or a policy that does not
    /// fit the placement observation or gave a bad action.
    #[error("{0}")]
    Placer(String),
}

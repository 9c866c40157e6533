//! Construction end to end (design §5): for each step of a plan, a part appears at the pickup
//! station, the arm grasps it from the top, carries it along a collision-free path to just above
//! its target, a placer (scripted, or a policy learned with the TD3 trainer) sets it down and
//! lets go, and the arm retreats. Every step is measured into a constructability report;
//! a step that cannot be built is reported with its reason, and the build goes on.
//!
//! - [`Builder`]: the robot, the station and the world; [`Builder::build`] runs a plan step by step.
//! - [`BuildConfig`], [`GraspConfig`], [`StationConfig`], [`DEFAULT_PLAN`]: settings and the
//!   embedded two-course wall.
//! - [`top_grasps`]: the two top grasps of a part (mason-motion's).
//! - [`Placer`]: what sets the part down: [`ScriptedPlacer`] or a learned [`PolicyPlacer`].
//! - [`BuildReport`], [`StepReport`], [`Failure`], [`FinalPose`]: the constructability report.
//! - [`ConstructError`]: what stops a build before its steps.

mod builder;
mod config;
mod error;
mod placer;
mod report;

pub use builder::{BuildEvent, Builder, StopFn};
pub use config::{BuildConfig, DEFAULT_PLAN, StationConfig};
pub use error::ConstructError;
pub use mason_motion::{GraspConfig, top_grasps};
pub use mason_sim::depth_camera::CellCamera;
pub use placer::{Placer, PlacerAction, PlacerScene, PolicyFn, PolicyPlacer, ScriptedPlacer};
pub use report::{BuildReport, CameraEstimate, Failure, FinalPose, StepReport};

/// The embedded default plan, parsed.
pub fn default_plan() -> mason_model::Plan {
    mason_model::Plan::from_toml_str(DEFAULT_PLAN, "<default plan>").expect("the default plan parses")
}

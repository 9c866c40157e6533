//! Mason's learning tasks (design §3) behind the [`mason_gym::Env`] interface: path finding and single-part
//! placement, with the cost functions and observation encodings as pure functions.
//!
//! - [`make`], [`TASKS`], [`SimTask`]: the task registry by name (`path-finding`, `place-gnd`,
//!   `place-air`, `place-wall`), [`scripted_baseline`] of each.
//! - [`PathFinding`], [`Placement`]: the tasks, with their settings ([`PathFindingConfig`],
//!   [`PlacementConfig`], [`StructureSettings`] for `place-structure`) and structure sets
//!   ([`TRAIN_STRUCTURES`], [`EVAL_STRUCTURES`]).
//! - [`cost`]: δlog, φ_pose over bounding-box vertices, φ_vel, φ_acc, the path cost.
//! - [`observation`]: the robot's and the placement's observation, sin/cos and 6-D rotations.
//! - [`info`]: the names of the info values the tasks report; [`situation_report`]: placement
//!   figures by situation in a structure.
//! - [`scripted`]: what the scripted controllers share.
//! - [`TaskError`]: a task's own errors, the source of [`mason_gym::EnvError::Backend`].
//!
//! ```
//! use mason_env::cost::delta_log;
//! assert_eq!(delta_log(0.0), 0.0);
//! ```

pub mod cost;
mod error;
/// The info keys, defined with the interface ([`mason_gym::info`]) so the learners read them too.
pub use mason_gym::info;
pub mod observation;
mod path_finding;
mod placement;
mod registry;
mod render;
mod report;
pub mod scripted;
mod sensing;
mod structure;

pub use error::TaskError;
pub use path_finding::{PATH_FINDING_OBSERVATION_DIM, PathFinding, PathFindingConfig};
pub use placement::{
    EVAL_STRUCTURES, Placement, PlacementConfig, PlacementVariant, STRUCTURE_SLOTS, TRAIN_STRUCTURES,
    TactileObservation,
};
pub use registry::{BaselineReport, SimTask, TASKS, TaskInfo, make, scripted_baseline};
pub use report::{
    PlacementFigures, SUCCESS_ANGLE_DEG, SUCCESS_DISTANCE_M, SensingReport, SituationReport, sensing_report,
    situation_report,
};
pub use sensing::{SEEN_SHARE, ScriptedReads, Sensing, clear_for_a_look};
pub use structure::{MAX_PLACED_PARTS, StructureSettings, neighbours};

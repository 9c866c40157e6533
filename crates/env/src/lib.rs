//! Mason's learning tasks (design §3) behind the [`mason_gym::Env`] interface: path finding and single-part
//! placement, with the cost functions and observation encodings as pure functions.
//!
//! ```
//! use mason_env::cost::delta_log;
//! assert_eq!(delta_log(0.0), 0.0);
//! ```

pub mod cost;
mod error;
pub mod info;
pub mod observation;
mod path_finding;
mod placement;
mod registry;
mod render;
pub mod scripted;

pub use error::TaskError;
pub use path_finding::{PATH_FINDING_OBSERVATION_DIM, PathFinding, PathFindingConfig};
pub use placement::{
    EVAL_STRUCTURES, Placement, PlacementConfig, PlacementVariant, TRAIN_STRUCTURES, TactileObservation,
};
pub use registry::{BaselineReport, SimTask, TASKS, TaskInfo, make, scripted_baseline};

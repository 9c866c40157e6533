//! Mason's data model: robots described by URDF, the part library, construction plans, and
//! COMPAS JSON exchange with Rhino/Grasshopper.
//!
//! Everything here is plain data with validation; nothing simulates.
//!
//! ```
//! use mason_model::{PartLibrary, Plan, PlanLimits};
//! let plan = Plan::from_toml_str(r#"
//!     [[steps]]
//!     part = "box"
//!     position_m = [0.8, 0.0, 0.05]
//! "#, "<doc>").unwrap();
//! plan.check(&PartLibrary::default(), &PlanLimits::default(), "<doc>").unwrap();
//! ```

pub mod compas;
mod error;
pub mod limits;
mod part;
mod plan;
mod robot;

pub use error::ModelError;
pub use part::{DEFAULT_PART, PartLibrary, PartType};
pub use plan::{Plan, PlanLimits, PlanStep, Quaternion, Step, UNIT_QUATERNION_TOLERANCE};
pub use robot::{DEFAULT_URDF, JointLimits, RobotDescription, RobotRoles, urdf_pose};

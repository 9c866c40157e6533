//! Mason's data model: robots described by URDF, the part library, construction plans, and
//! COMPAS JSON exchange with Rhino/Grasshopper.
//!
//! Everything here is plain data with validation; nothing simulates.
//!
//! - [`PartLibrary`], [`PartType`]: the building parts.
//! - [`Plan`], [`PlanStep`], [`PlanLimits`]: construction plans (JSON, TOML) and their checks;
//!   [`without_bom`]: input text as its parsers take it.
//! - [`compas`]: COMPAS JSON in and out.
//! - [`RobotDescription`], [`RobotRoles`]: a URDF and which joints and frames play which role.
//! - [`limits`]: the bounds every entry point enforces; [`ModelError`]: what can be wrong.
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
mod exact;
pub mod limits;
mod part;
mod plan;
mod robot;

pub use error::ModelError;
pub use part::{DEFAULT_PART, PartLibrary, PartType};
pub use plan::{Plan, PlanLimits, PlanStep, Quaternion, Step, UNIT_QUATERNION_TOLERANCE, without_bom};
pub use robot::{DEFAULT_URDF, JointLimits, RobotDescription, RobotRoles, urdf_pose};

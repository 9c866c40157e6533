//! Mason's physics world on rapier3d: a URDF arm as a multibody with velocity servos, a gripper
//! whose one motor drives its coupled finger joints, free building parts, and a ground plane.
//!
//! - [`World`]: the arm, parts, obstacles; control steps, read-outs, IK, snapshots, digests.
//! - [`SimConfig`]: physics settings (design §2); [`SimError`]: divergence naming the step and body.
//! - [`scenarios`]: reference scenes (reach, hold, walls, the fingertip grasp); `mason-bench` times them.
//! - [`tactile`]: the fingertip DIGITs in the world; [`depth_camera`], [`draw`]: pictures of it.
//! - [`uncertainty`]: grasp offsets, masses, frictions, servo delay, gain and noise, depth noise,
//!   drawn per episode; zero by default.
//!
//! ```
//! use mason_model::{PartLibrary, Plan, RobotDescription, RobotRoles};
//! use mason_sim::{SimConfig, World};
//! use rapier3d::math::Pose;
//!
//! let mut world = World::with_robot(SimConfig::default(), &RobotDescription::bundled(),
//!     &RobotRoles::default(), Pose::IDENTITY).unwrap();
//! let plan = Plan::from_json_str(r#"{"steps": [{"part": "box", "position_m": [0.8, 0.0, 0.05]}]}"#, "doc").unwrap();
//! world.add_plan(&plan, &PartLibrary::default()).unwrap();
//! world.step_control(&[0.0; 6], 0.0).unwrap(); // 12 physics steps at 240 Hz
//! assert!(world.part_state(0).unwrap().pose.translation.z > 0.04);
//! ```

mod config;
pub mod depth_camera;
pub mod draw;
mod error;
mod pose_serde;
mod robot;
pub mod scenarios;
mod snapshot;
pub mod tactile;
pub mod uncertainty;
mod world;

pub use config::{DivergenceConfig, GripperConfig, ServoConfig, SimConfig};
pub use error::SimError;
pub use snapshot::Snapshot;
pub use world::{BodyKind, BodyState, GRASP_CONTACT_THRESHOLD_N, JointState, Part, PartId, World, rotation_between};

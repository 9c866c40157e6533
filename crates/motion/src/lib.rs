//! Motion for the arm: where it is (forward kinematics), how to get the tool somewhere (analytic
//! UR and numerical inverse kinematics), what it would hit (collision checking on parry3d), and
//! how to get there without hitting it (RRT-Connect, shortcutting, time parameterisation).
//!
//! Everything is in the robot's base frame and pure: no physics world is needed.
//!
//! - [`Chain`]: the arm from its URDF; [`Kinematics`]: forward and inverse kinematics
//!   ([`UrSolver`]: the analytic UR solution, all eight).
//! - [`CollisionChecker`], [`Scene`], [`Obstacle`], [`HeldPart`]: what the arm would hit.
//! - [`top_grasps`], [`GraspConfig`]: where the TCP goes on a part; [`clear_height`]: how high a
//!   carried part hovers above its target to clear the parts beside it.
//! - [`Planner`]: RRT-Connect with shortcutting; [`Trajectory`]: trapezoidal timing.
//! - [`MotionError`], [`PlanError`]: what can go wrong.

mod chain;
mod collision;
mod grasp;
mod kinematics;
mod planner;
mod trajectory;
mod ur;

pub use chain::{ArmJoint, Chain, LinkShape, Primitive};
pub use collision::{CollisionChecker, Contact, HeldPart, Obstacle, Scene};
pub use grasp::{GraspConfig, Ungraspable, clear_height, top_grasps};
pub use kinematics::{Kinematics, joint_distance};
pub use planner::{PlanError, PlannedPath, Planner, PlannerConfig};
pub use trajectory::Trajectory;
pub use ur::{UrParameters, UrSolver, wrap};

/// Errors building the motion model of a robot.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MotionError {
    /// The URDF does not describe an arm the planner can use.
    #[error("robot `{robot}`: {problem}")]
    InvalidRobot {
        /// Robot name.
        robot: String,
        /// What is wrong.
        problem: String,
    },
}

/// What can go wrong building or stepping a simulation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A body's state became NaN or left the plausible bounds.
    #[error("simulation diverged at physics step {step}: {body}: {what}")]
    Diverged {
        /// Physics step count since the world was built.
        step: u64,
        /// The body, e.g. `part 3` or `link upper_arm_link`.
        body: String,
        /// What was out of bounds, with its value.
        what: String,
    },
    /// The robot description cannot be simulated as configured.
    #[error(transparent)]
    Model(#[from] mason_model::ModelError),
    /// The URDF could not be turned into rapier bodies.
    #[error("cannot build the robot from its URDF: {0}")]
    Urdf(String),
    /// A setting is out of range.
    #[error("invalid simulation setting {field}: {problem}")]
    InvalidConfig {
        /// The setting.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A command had the wrong size or a non-finite value.
    #[error("invalid command {field}: {problem}")]
    InvalidCommand {
        /// The command field.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// The world has no robot, and the call needs one.
    #[error("the world has no robot")]
    NoRobot,
    /// Inverse kinematics found no configuration reaching the target within tolerance.
    #[error(
        "inverse kinematics did not converge: {position_error_m:.4} m and {rotation_error_rad:.4} rad from the target"
    )]
    IkNotConverged {
        /// Remaining position error of the best configuration found.
        position_error_m: f32,
        /// Remaining rotation error.
        rotation_error_rad: f32,
    },
    /// Inverse kinematics reached the target only outside a joint's limits.
    #[error("inverse kinematics: joint {joint} would be at {angle_rad:.3} rad, outside its limits")]
    IkOutOfLimits {
        /// The joint.
        joint: String,
        /// The angle it would need.
        angle_rad: f32,
    },
    /// No part with this index.
    #[error("no part {0}")]
    NoPart(usize),
}

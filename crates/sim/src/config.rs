use serde::{Deserialize, Serialize};

/// Physics and control settings. Defaults suit the arm holding a part by friction (design §2 rates,
/// solver tuned by measurement, docs/physics.md); [`SimConfig::structures`] suits tall stacks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Physics time step in seconds. Default 1/240 (the original's PyBullet rate).
    pub physics_dt_s: f32,
    /// Control period in seconds; one control step runs `control_dt_s / physics_dt_s` physics
    /// steps (must divide evenly). Default 1/20 (12 physics steps).
    pub control_dt_s: f32,
    /// Solver substeps per physics step. Default 1 (the arm tracks best); walls need ≥ 4.
    pub solver_substeps: usize,
    /// Internal PGS iterations per substep. Default 16.
    pub solver_iterations: usize,
    /// Natural frequency of contact constraints in Hz; rapier's default of 30 lets fingers sink
    /// about 5 mm into a part. Contacts with fixed bodies use twice this. Default 240.
    pub contact_natural_frequency_hz: f32,
    /// Damping ratio of contact constraints. Default 10 (rapier's).
    pub contact_damping_ratio: f32,
    /// Gravity in m/s², world frame. Default `[0, 0, -9.81]`.
    pub gravity_m_s2: [f32; 3],
    /// Friction coefficient of the ground. Default 0.8.
    pub ground_friction: f32,
    /// Friction coefficient of the finger pads (combined with a part's by taking the larger).
    /// Default 1.0.
    pub pad_friction: f32,
    /// Let resting bodies sleep (much faster for large structures). Default true.
    pub sleeping: bool,
    /// Arm joint servos.
    pub servo: ServoConfig,
    /// Gripper motor.
    pub gripper: GripperConfig,
    /// When the simulation counts as diverged.
    pub divergence: DivergenceConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            physics_dt_s: 1.0 / 240.0,
            control_dt_s: 1.0 / 20.0,
            solver_substeps: 1,
            solver_iterations: 16,
            contact_natural_frequency_hz: 240.0,
            contact_damping_ratio: 10.0,
            gravity_m_s2: [0.0, 0.0, -9.81],
            ground_friction: 0.8,
            pad_friction: 1.0,
            sleeping: true,
            servo: ServoConfig::default(),
            gripper: GripperConfig::default(),
            divergence: DivergenceConfig::default(),
        }
    }
}

impl SimConfig {
    /// Settings for structures of many parts without a robot: 4 solver substeps of 8 iterations
    /// (one substep lets the end bricks of a long wall creep by millimetres).
    pub fn structures() -> Self {
        Self { solver_substeps: 4, solver_iterations: 8, ..Self::default() }
    }

    /// Physics steps per control step.
    pub fn substeps_per_control(&self) -> usize {
        (self.control_dt_s / self.physics_dt_s).round().max(1.0) as usize
    }
}

/// Joint servos of the arm: velocity commands integrated into a position reference each physics
/// step and tracked by a PD motor (pure velocity motors sag under gravity).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoConfig {
    /// Position gain of the acceleration-based joint motor, 1/s². Default 1e7 (holds a pose
    /// under gravity to about 5 µrad over 5 s).
    pub stiffness: f32,
    /// Velocity gain, 1/s. Default 1e6.
    pub damping: f32,
    /// The reference may lead the joint by at most this many radians (anti wind-up). Default 0.2.
    pub max_lead_rad: f32,
}

impl Default for ServoConfig {
    fn default() -> Self {
        Self { stiffness: 1e7, damping: 1e6, max_lead_rad: 0.2 }
    }
}

/// The gripper's single motor, in position mode: `a_gripper ∈ [0, 1]` maps to the driver joint's
/// lower (open) to upper (closed) limit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripperConfig {
    /// Position gain of the force-based driver motor, N·m/rad. Default 200: closing on a part
    /// leaves a large position error, so the squeeze saturates at the driver joint's URDF effort
    /// limit (20.4 N·m in the bundled gripper: about 170 N per pad).
    pub stiffness: f32,
    /// Velocity gain, N·m·s/rad. Default 2.
    pub damping: f32,
}

impl Default for GripperConfig {
    fn default() -> Self {
        Self { stiffness: 200.0, damping: 2.0 }
    }
}

/// Bounds past which a body counts as diverged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DivergenceConfig {
    /// Largest plausible linear speed, m/s. Default 50.
    pub max_linear_speed_m_s: f32,
    /// Largest plausible angular speed, rad/s. Default 500.
    pub max_angular_speed_rad_s: f32,
    /// Largest plausible distance from the world origin, m. Default 1000.
    pub max_distance_m: f32,
}

impl Default for DivergenceConfig {
    fn default() -> Self {
        Self { max_linear_speed_m_s: 50.0, max_angular_speed_rad_s: 500.0, max_distance_m: 1000.0 }
    }
}

//! Reference scenes shared by tests, benchmarks and `mason bench physics`: the arm alone,
//! the arm holding a block while carrying it, and walls of many blocks.

use std::f32::consts::FRAC_PI_2;
use std::time::Instant;

use mason_model::{DEFAULT_PART, PartLibrary, PartType, Plan, PlanStep, Quaternion, RobotDescription, RobotRoles};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Mat3, Pose, Rotation, Vector};
use serde::Serialize;

use crate::{SimConfig, SimError, World, rotation_between};

/// A joint configuration of the bundled UR10 with the tool pointing straight down in front of the
/// base: the builder's home, and where inverse kinematics usually starts.
pub const TOOL_DOWN_RAD: [f32; 6] = [0.0, -2.0, 1.9, -1.47, -FRAC_PI_2, 0.0];

/// The arm upright: upper arm and forearm vertical.
pub const UPRIGHT_RAD: [f32; 6] = [0.0, -FRAC_PI_2, 0.0, -FRAC_PI_2, 0.0, 0.0];

/// TCP orientation with the tool axis (z) pointing down and the fingers closing along world y.
pub fn tool_down() -> Rotation {
    Rotation::from_mat3(&Mat3::from_cols(-Vector::Y, -Vector::X, -Vector::Z))
}

/// Pose of a part held by the default top grasp, in the TCP frame: its 0.10 m side across the
/// fingers (TCP x), its 0.20 m side along the tool axis, its centre 30 mm past the TCP so the
/// part's top stays 10 mm clear of the gripper body.
pub fn tcp_from_top_grasp() -> Pose {
    Pose::from_parts(
        Vector::new(0.0, 0.0, 0.03),
        Rotation::from_mat3(&Mat3::from_cols(Vector::Y, Vector::Z, Vector::X)),
    )
}

/// Result of the `reach` scene.
#[derive(Clone, Debug, Serialize)]
pub struct ReachReport {
    /// Physics steps simulated.
    pub physics_steps: u64,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// Physics steps per wall-clock second.
    pub steps_per_s: f64,
}

/// The arm alone under random joint-velocity commands (half the limits, new every control step).
pub fn reach(config: SimConfig, seconds: f32, seed: u64) -> Result<ReachReport, SimError> {
    let mut world = World::with_robot(config, &RobotDescription::bundled(), &RobotRoles::default(), Pose::IDENTITY)?;
    world.set_robot_configuration(&UPRIGHT_RAD, 0.0)?;
    let limits = world.arm_velocity_limits();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let controls = (seconds / world.config().control_dt_s).round() as usize;
    let start = Instant::now();
    for _ in 0..controls {
        let v: Vec<f32> = limits.iter().map(|l| rng.random_range(-0.5..=0.5) * l).collect();
        world.step_control(&v, 0.0)?;
    }
    let wall_s = start.elapsed().as_secs_f64();
    let physics_steps = world.physics_steps();
    Ok(ReachReport { physics_steps, wall_s, steps_per_s: physics_steps as f64 / wall_s })
}

/// Result of the `hold` scene.
#[derive(Clone, Debug, Serialize)]
pub struct HoldReport {
    /// Physics steps simulated (5 s at the configured rate).
    pub physics_steps: u64,
    /// Wall-clock seconds, including the inverse kinematics of the Cartesian path.
    pub wall_s: f64,
    /// Physics steps per second of time spent stepping physics (the controller's inverse
    /// kinematics excluded).
    pub steps_per_s: f64,
    /// How the grasp held (the same every run).
    #[serde(flatten)]
    pub outcome: HoldOutcome,
}

/// How the grasp held in the `hold` scene.
#[derive(Clone, Debug, Serialize)]
pub struct HoldOutcome {
    /// Block position drift relative to the TCP from the end of closing to the end, mm.
    pub drift_mm: f32,
    /// Block rotation drift relative to the TCP, degrees.
    pub drift_deg: f32,
    /// Largest position drift at any control step, mm.
    pub max_drift_mm: f32,
    /// Normal force of each pad on the block at the end, N.
    pub grip_force_n: [f32; 2],
    /// Whether the block was still grasped at the end.
    pub grasped: bool,
    /// TCP travel: rise and horizontal carry, m.
    pub lift_m: f32,
    /// Horizontal carry distance, m.
    pub carry_m: f32,
}

/// Minimum-jerk progress in [0, 1] for `t` in [0, 1].
fn min_jerk(t: f32) -> f32 {
    let t = t.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// The gripper closes on a 3 kg block standing on edge (pad–block friction 1.0), lifts it 0.30 m and
/// carries it 0.50 m sideways: 0.6 s closing, 2.0 s lifting, 2.4 s carrying, 5 s in all.
pub fn hold(config: SimConfig) -> Result<HoldReport, SimError> {
    let mut world = World::with_robot(config, &RobotDescription::bundled(), &RobotRoles::default(), Pose::IDENTITY)?;
    let part = PartType { friction: 1.0, ..PartType::default() };
    let start_tcp = Pose::from_parts(Vector::new(0.65, 0.0, 0.13), tool_down());
    let q0 = world.inverse_kinematics(&start_tcp, &TOOL_DOWN_RAD)?;
    world.set_robot_configuration(&q0, 0.0)?;
    let block = world.add_part(DEFAULT_PART, &part, start_tcp * tcp_from_top_grasp());
    let dt = world.config().control_dt_s;
    let n_arm = world.arm_joint_count();
    let started = Instant::now();
    let physics_started = Instant::now();
    for _ in 0..(0.6 / dt).round() as usize {
        world.step_control(&vec![0.0; n_arm], 1.0)?;
    }
    let closing_s = physics_started.elapsed().as_secs_f64();
    let relative =
        |w: &World| -> Result<Pose, SimError> { Ok(w.tcp_state()?.pose.inverse() * w.part_state(block)?.pose) };
    let held = relative(&world)?;
    let (lift_m, carry_m) = (0.30, 0.50);
    let lifted = start_tcp.translation + Vector::Z * lift_m;
    let carried = lifted + Vector::Y * carry_m;
    let segments = [(start_tcp.translation, lifted, 2.0f32), (lifted, carried, 2.4)];
    let mut max_drift_mm = 0.0f32;
    let mut physics_s = 0.0;
    for (from, to, duration) in segments {
        let steps = (duration / dt).round() as usize;
        for k in 1..=steps {
            let goal = Pose::from_parts(from.lerp(to, min_jerk(k as f32 / steps as f32)), start_tcp.rotation);
            let q = world.joint_state()?.arm_rad;
            let q_next = world.inverse_kinematics(&goal, &q)?;
            let v: Vec<f32> = q_next.iter().zip(&q).map(|(a, b)| (a - b) / dt).collect();
            let physics_started = Instant::now();
            world.step_control(&v, 1.0)?;
            physics_s += physics_started.elapsed().as_secs_f64();
            let drift = relative(&world)?.translation.distance(held.translation) * 1e3;
            max_drift_mm = max_drift_mm.max(drift);
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let now = relative(&world)?;
    let physics_steps = world.physics_steps();
    Ok(HoldReport {
        physics_steps,
        wall_s,
        steps_per_s: physics_steps as f64 / (physics_s + closing_s),
        outcome: HoldOutcome {
            drift_mm: now.translation.distance(held.translation) * 1e3,
            drift_deg: rotation_between(now.rotation, held.rotation).to_degrees(),
            max_drift_mm,
            grip_force_n: world.finger_contact_forces(block)?,
            grasped: world.is_grasped(block)?,
            lift_m,
            carry_m,
        },
    })
}

/// A running-bond wall layout: `courses` rows of `per_course` default blocks lying flat (0.30 m along
/// the wall, 0.10 m high), every other course shifted by a quarter block; `walls` such walls 1 m apart.
pub fn running_bond(walls: usize, courses: usize, per_course: usize) -> Plan {
    let part = PartType::default();
    let [length, _, height] = part.size_m.map(f64::from);
    let mut steps = Vec::with_capacity(walls * courses * per_course);
    for w in 0..walls {
        for c in 0..courses {
            let shift = if c % 2 == 1 { length / 4.0 } else { 0.0 };
            for b in 0..per_course {
                steps.push(PlanStep {
                    part: DEFAULT_PART.to_owned(),
                    position_m: [0.5 + shift + b as f64 * length, w as f64, height / 2.0 + c as f64 * height],
                    orientation: Quaternion::default(),
                });
            }
        }
    }
    Plan { name: format!("running bond {walls}×{courses}×{per_course}"), steps }
}

/// Result of settling a structure.
#[derive(Clone, Debug, Serialize)]
pub struct SettleReport {
    /// Number of parts.
    pub parts: usize,
    /// Simulated seconds.
    pub seconds: f32,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// Simulated time over wall-clock time.
    pub real_time_factor: f64,
    /// Largest displacement of any part from its start, mm.
    pub max_displacement_mm: f32,
}

/// Settles a plan's parts (no robot) for `seconds` and reports how far they moved.
pub fn settle(plan: &Plan, config: SimConfig, seconds: f32) -> Result<SettleReport, SimError> {
    let mut world = World::new(config)?;
    world.add_plan(plan, &PartLibrary::default())?;
    let before = world.part_states();
    let started = Instant::now();
    world.run_for(seconds)?;
    let wall_s = started.elapsed().as_secs_f64();
    let max_displacement_mm = before
        .iter()
        .zip(world.part_states())
        .map(|(a, b)| a.pose.translation.distance(b.pose.translation) * 1e3)
        .fold(0.0, f32::max);
    Ok(SettleReport {
        parts: plan.len(),
        seconds,
        wall_s,
        real_time_factor: f64::from(seconds) / wall_s,
        max_displacement_mm,
    })
}

/// Seconds the fingers squeeze in [`squeezed_grasp`] before the fingertips are read.
pub const SQUEEZE_S: f32 = 0.5;

/// The fingertip scene (`mason tactile`): the bundled arm with its TCP at `tcp`, the gripper
/// closed on a part of `part_type` (type name `type_id`) standing alone at `part_pose`, after
/// [`SQUEEZE_S`] of squeezing. Alone, because the open fingers would cut into its neighbours in
/// a structure.
pub fn squeezed_grasp(type_id: &str, part_type: &PartType, part_pose: Pose, tcp: Pose) -> Result<World, SimError> {
    let mut world =
        World::with_robot(SimConfig::default(), &RobotDescription::bundled(), &RobotRoles::default(), Pose::IDENTITY)?;
    world.add_part(type_id, part_type, part_pose);
    let q = world.inverse_kinematics(&tcp, &TOOL_DOWN_RAD)?;
    world.set_robot_configuration(&q, 0.0)?;
    let steps = (SQUEEZE_S / world.config().control_dt_s).round() as usize;
    for _ in 0..steps {
        world.step_control(&vec![0.0; q.len()], 1.0)?;
    }
    Ok(world)
}

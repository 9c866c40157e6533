//! The scripted controllers' pieces: the placement controller ([`place_among`]: the placement
//! tasks' expert and `mason build`'s scripted placer), where the TCP must go to carry a held part
//! to a pose, and joint velocities towards a TCP goal.

use mason_model::PartType;
use mason_sim::World;
use rapier3d::math::{Pose, Vector};

/// Where a scripted policy sends the TCP.
#[derive(Clone, Copy)]
pub(crate) enum Goal {
    /// A full pose.
    Pose(Pose),
    /// A point, at any orientation.
    Point(Vector),
}

/// The TCP pose that puts a held part at `part_goal`, keeping the grasp as it is now (`tcp` and
/// `part`, both in the world): steering the part, not the TCP, corrects the grasp's offset. The
/// placement task's scripted policy and the builder's scripted placer both steer this way.
pub fn tcp_goal_for_part(tcp: Pose, part: Pose, part_goal: Pose) -> Pose {
    let tcp_from_part = tcp.inverse() * part;
    part_goal * tcp_from_part.inverse()
}

/// Actions in `[-1, 1]` that move the arm the fraction `stride` of the way to the
/// inverse-kinematics solution for `goal` each control step. If the goal is out of reach of the
/// solver from here, tries the points halfway and a quarter of the way to it; if none works, holds
/// still.
pub(crate) fn towards(world: &World, goal: Goal, velocity_limits: &[f32], stride: f32) -> Vec<f32> {
    let (Ok(joints), Ok(tcp)) = (world.joint_state(), world.tcp_state()) else {
        return vec![0.0; velocity_limits.len()];
    };
    let q = joints.arm_rad;
    let dt = world.config().control_dt_s;
    [1.0, 0.5, 0.25]
        .iter()
        .find_map(|fraction| match goal {
            Goal::Pose(pose) => world.inverse_kinematics(&tcp.pose.lerp(&pose, *fraction), &q).ok(),
            Goal::Point(p) => world.inverse_kinematics_position(tcp.pose.translation.lerp(p, *fraction), &q).ok(),
        })
        .map_or_else(
            || vec![0.0; velocity_limits.len()],
            |q_goal| {
                q_goal
                    .iter()
                    .zip(&q)
                    .zip(velocity_limits)
                    .map(|((g, q), limit)| ((g - q) * stride / dt / limit).clamp(-1.0, 1.0))
                    .collect()
            },
        )
}

/// A part whose top stands this far above the target's bottom stands beside it, not under it.
const BESIDE_M: f32 = 0.01;
/// How far from a part beside the target (on one side only) the placer comes down.
const AWAY_M: f32 = 0.015;
/// It closes that gap over this height above the target, down to [`AWAY_UNTIL_M`].
const AWAY_FADE_M: f32 = 0.025;
/// Height above the target at which the part has closed the gap.
const AWAY_UNTIL_M: f32 = 0.005;
/// Error towards the parts beside the target within which the funnel goes all the way down.
const SLOT_HALF_WIDTH_M: f32 = 0.002;
/// Error from which the funnel stays above their tops (short of the 4 mm joints), and widens at
/// 45° beyond.
const SLOT_MOUTH_HALF_WIDTH_M: f32 = 0.0035;
/// Below this height of its bottom above the ground (and clear of neighbours) the scripted placer
/// aims at most [`NEAR_FLOOR_STRIDE_M`] ahead each step, 10 cm more per cm above it.
const NEAR_FLOOR_M: f32 = 0.10;
/// How far ahead: the part then moves about a quarter of it a step.
const NEAR_FLOOR_STRIDE_M: f32 = 0.12;
/// The scripted placer lets go within this distance of the target.
const RELEASE_M: f32 = 0.003;

/// Fraction of the joint-space gap to the goal that the scripted placer closes each control step on
/// the way: a quarter, smooth enough to pass 4 mm from neighbours.
const STRIDE: f32 = 0.25;
/// The fraction within [`FINE_RADIUS_M`] of the goal. Its higher gain at the target is what a policy
/// imitating it inherits: an action off by `b` settles `b / gain` from the target, so three quarters
/// instead of a quarter settle a third as far (1.0 overshoots: the servos lag a step).
const FINE_STRIDE: f32 = 0.75;
/// Distance from the goal below which [`FINE_STRIDE`] applies.
const FINE_RADIUS_M: f32 = 0.01;

/// The placement task's scripted controller (its expert; design §3), and the builder's scripted
/// placer: the action (joint velocities as fractions of `velocity_limits`, then the gripper: −1
/// lets go) that carries the held part, at `part` (the simulator's pose, or what the cell's
/// sensors estimate), onto `target` among the parts at `placed`, on ground at `ground_z`. Down an
/// open cone where nothing stands beside the target, else down a funnel whose height depends only
/// on the error towards the parts beside it; in short strides among parts and near the floor; it
/// lets go within 3 mm. `None` where the world has no robot.
pub fn place_among(
    world: &World,
    part: Pose,
    part_type: &PartType,
    target: Pose,
    placed: &[Pose],
    ground_z: f32,
    velocity_limits: &[f32],
) -> Option<Vec<f32>> {
    let top_of = |pose: &Pose| pose.translation.z + part_type.vertical_extent(pose.rotation).1;
    let bottom = target.translation.z + part_type.vertical_extent(target.rotation).0;
    // Parts around the target: their tops above the target's bottom, and which stand beside it.
    let mut clearance = 0.0f32;
    let mut beside = Vec::new();
    for pose in placed {
        let above_bottom = top_of(pose) - bottom;
        clearance = clearance.max(above_bottom);
        if above_bottom > BESIDE_M {
            let out = pose.translation - target.translation;
            beside.push(Vector::new(out.x, out.y, 0.0).normalize_or_zero());
        }
    }
    let offset = part.translation - target.translation;
    let offset_h = Vector::new(offset.x, offset.y, 0.0);
    let horizontal = offset_h.length();
    let (goal, release) = if beside.is_empty() {
        cone_goal(part.translation, target.translation, horizontal, clearance)
    } else {
        let towards = beside.iter().map(|n| offset_h.dot(*n)).fold(0.0, f32::max);
        // Beside a part on one side only, come down clear of it (the far side is open) and
        // close the gap in the last centimetres: the descent then needs no millimetres.
        let away = -beside.iter().copied().sum::<Vector>() * AWAY_M;
        let fade = ((offset.z - AWAY_UNTIL_M) / AWAY_FADE_M).clamp(0.0, 1.0);
        let (goal, release) = funnel_goal(part.translation, target.translation, towards, clearance);
        (goal + away * fade, release)
    };
    // Among neighbours the goal is at most 4 cm ahead: a quarter of a longer stride in joint
    // space strays sideways by more than the 4 mm joints and knocks them. Near the floor at
    // most 12 cm: from a standstill there (the gnd start) a full stride's jolt swung the part in
    // the fingers until a corner caught the ground. That limit grows 10 cm per cm above the
    // floor's band, so the action stays continuous.
    let above_floor = part.translation.z + part_type.vertical_extent(part.rotation).0 - ground_z;
    let stride =
        if clearance > 0.0 { 0.04 } else { NEAR_FLOOR_STRIDE_M + 10.0 * (above_floor - NEAR_FLOOR_M).max(0.0) };
    let goal = part.translation + (goal - part.translation).clamp_length_max(stride);
    // Steer the part, not the TCP: use where the part actually sits in the grasp.
    let tcp_goal = tcp_goal_for_part(world.tcp_state().ok()?.pose, part, Pose::from_parts(goal, target.rotation));
    let mut action = towards(
        world,
        Goal::Pose(tcp_goal),
        velocity_limits,
        if (goal - part.translation).length() < FINE_RADIUS_M { FINE_STRIDE } else { STRIDE },
    );
    action.push(if release { -1.0 } else { 1.0 });
    Some(action)
}

/// The open cone's goal (and whether to let go): the hover height 5 cm above the target, or
/// above parts under it, reached 5 cm out (steeper onto parts under it: 5 mm out).
fn cone_goal(part: Vector, target: Vector, horizontal: f32, clearance: f32) -> (Vector, bool) {
    let hover = 0.05 + clearance;
    let slope = if clearance > 0.0 { hover / 0.005 } else { 1.0 };
    let above = target + Vector::Z * (slope * horizontal).min(hover);
    if horizontal > 0.005 && part.z < above.z - 0.01 {
        // Below the cone beside the target: rise onto it first.
        (Vector::new(part.x, part.y, above.z), false)
    } else if horizontal > 0.005 {
        (Vector::new(target.x, target.y, above.z), false)
    } else {
        (target, part.distance(target) <= RELEASE_M)
    }
}

/// The funnel's goal among parts beside the target, for an error `off` towards them: the
/// target's vertical at the lowest height the funnel allows there.
fn funnel_goal(part: Vector, target: Vector, off: f32, clearance: f32) -> (Vector, bool) {
    let in_slot = ((off - SLOT_HALF_WIDTH_M) / (SLOT_MOUTH_HALF_WIDTH_M - SLOT_HALF_WIDTH_M)).clamp(0.0, 1.0);
    let floor = (clearance * in_slot + (off - SLOT_MOUTH_HALF_WIDTH_M).max(0.0)).min(clearance + 0.05);
    if off > SLOT_MOUTH_HALF_WIDTH_M && part.z < target.z + floor - 0.01 {
        // Below the funnel and outside its slot: rise onto it first.
        (Vector::new(part.x, part.y, target.z + floor), false)
    } else {
        // Inside the slot and below the funnel's floor, hold the height while the error closes:
        // rising would not unknock anything.
        // (Within the slot's half width the floor is the target itself, so this is the target.)
        let height = (target.z + floor).min(part.z.max(target.z));
        (Vector::new(target.x, target.y, height), part.distance(target) <= RELEASE_M)
    }
}

//! Shared pieces of the scripted controllers: where the TCP must go to carry a held part to a
//! pose, and joint velocities towards a TCP goal.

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

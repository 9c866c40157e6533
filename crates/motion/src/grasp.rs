//! Grasp recipes: where the TCP goes on a part, and how high above its target a carried part
//! must hover to clear the parts around it.

use glam::{Mat3, Quat, Vec3};
use glamx::Pose3 as Pose;
use mason_model::PartType;
use serde::{Deserialize, Serialize};

/// The default grasp recipe: from the top, centred, closing across the part's narrow side.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspConfig {
    /// How far below the part's top the TCP goes: the fingers' reach, leaving the gripper body
    /// clear of the part. Default 0.07 (10 mm clear with the bundled gripper).
    pub depth_m: f32,
    /// How far the fingertips reach below the TCP, with margins: the TCP stays at least this
    /// far above the part's bottom, so short parts are held nearer their top. Default 0.035
    /// (the bundled fingers end 20 mm below the TCP; 10 mm planning clearance; 5 mm spare).
    pub fingertip_below_tcp_m: f32,
    /// Widest part side the open fingers fit around. Default 0.104 (RH-P12-RN-like: 106 mm
    /// stroke less 1 mm each side).
    pub max_width_m: f32,
    /// A part's axis counts as vertical within this angle, degrees. Default 10.
    pub vertical_tolerance_deg: f32,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self { depth_m: 0.07, fingertip_below_tcp_m: 0.035, max_width_m: 0.104, vertical_tolerance_deg: 10.0 }
    }
}

/// Why a part has no top grasp.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Ungraspable {
    /// No face of the part is horizontal.
    #[error(
        "no face of the part is horizontal within {tolerance_deg}° (the nearest is tilted {tilt_deg:.1}°): a top grasp needs one"
    )]
    NoHorizontalFace {
        /// [`GraspConfig::vertical_tolerance_deg`].
        tolerance_deg: f32,
        /// The nearest face's tilt, degrees.
        tilt_deg: f32,
    },
    /// The narrow horizontal side is wider than the open fingers.
    #[error(
        "its narrowest horizontal side is {width_mm:.0} mm, wider than the open gripper ({max_mm:.0} mm); \
         the part is {height_mm:.0} mm tall as planned: stand it on edge to grasp it across a narrower side"
    )]
    TooWide {
        /// The narrow side, mm.
        width_mm: f32,
        /// [`GraspConfig::max_width_m`], mm.
        max_mm: f32,
        /// The part's height as planned, mm.
        height_mm: f32,
    },
    /// Too short for the fingers to stay above its bottom.
    #[error(
        "it is {height_mm:.0} mm tall as planned: too short for the fingers, which reach {reach_mm:.0} mm below the TCP"
    )]
    TooShort {
        /// The part's height as planned, mm.
        height_mm: f32,
        /// [`GraspConfig::fingertip_below_tcp_m`], mm.
        reach_mm: f32,
    },
}

/// The two top grasps of a part at `pose` (the second turned half a turn about the tool axis),
/// as `part_from_tcp`: the TCP above the part's centre, `depth_m` below its top (less for parts
/// too short for that to keep the fingertips above their bottom), the tool axis
/// pointing down, the fingers closing across the narrower horizontal side. Fails with the reason
/// when no axis of the part is vertical or the narrow side is wider than the open fingers.
pub fn top_grasps(part: &PartType, pose: &Pose, config: &GraspConfig) -> Result<[Pose; 2], Ungraspable> {
    let axes = Mat3::from_quat(pose.rotation);
    let axes = [axes.x_axis, axes.y_axis, axes.z_axis];
    let half = part.half_extents_m().to_array();
    let vertical = (0..3).max_by(|&a, &b| axes[a].z.abs().total_cmp(&axes[b].z.abs())).expect("three axes");
    let tilt_deg = axes[vertical].z.abs().clamp(0.0, 1.0).acos().to_degrees();
    if tilt_deg > config.vertical_tolerance_deg {
        return Err(Ungraspable::NoHorizontalFace { tolerance_deg: config.vertical_tolerance_deg, tilt_deg });
    }
    let others: Vec<usize> = (0..3).filter(|&a| a != vertical).collect();
    let narrow = if half[others[0]] <= half[others[1]] { others[0] } else { others[1] };
    let width = 2.0 * half[narrow];
    if width > config.max_width_m {
        return Err(Ungraspable::TooWide {
            width_mm: width * 1e3,
            max_mm: config.max_width_m * 1e3,
            height_mm: (2.0 * half[vertical] * 1e3).round(),
        });
    }
    let height = 2.0 * half[vertical];
    // The fingertips must stay above the part's bottom (and whatever it stands on).
    let depth = config.depth_m.min(height - config.fingertip_below_tcp_m);
    if depth <= 0.0 {
        return Err(Ungraspable::TooShort { height_mm: height * 1e3, reach_mm: config.fingertip_below_tcp_m * 1e3 });
    }
    // In the part frame: up is the vertical axis's sign that points up in the world.
    let up_local = local_axis(vertical, axes[vertical].z.signum());
    let close_local = local_axis(narrow, 1.0);
    let tcp_local = up_local * (half[vertical] - depth);
    // TCP frame: z along the tool (down), x across the fingers' closing direction.
    let z = -up_local;
    let x = close_local;
    let y = z.cross(x);
    let rotation = Quat::from_mat3(&Mat3::from_cols(x, y, z));
    let first = Pose::from_parts(tcp_local, rotation);
    let second = Pose::from_parts(tcp_local, rotation * Quat::from_rotation_z(std::f32::consts::PI));
    Ok([first, second])
}

/// How far a part must rise above its target to clear the parts beside it: the highest top of any
/// of `others` (poses and half extents) whose footprint's bounding box comes within `margin` of
/// the target's, over the target's bottom (0 when nothing is beside it).
pub fn clear_height(
    target: Pose,
    half_extents: Vec3,
    others: impl IntoIterator<Item = (Pose, Vec3)>,
    margin: f32,
) -> f32 {
    let bounds = |pose: Pose, half: Vec3| {
        let extent = Mat3::from_quat(pose.rotation).abs() * half;
        (pose.translation - extent, pose.translation + extent)
    };
    let (lo, hi) = bounds(target, half_extents);
    others
        .into_iter()
        .map(|(pose, half)| bounds(pose, half))
        .filter(|(plo, phi)| {
            plo.x < hi.x + margin && phi.x > lo.x - margin && plo.y < hi.y + margin && phi.y > lo.y - margin
        })
        .map(|(_, phi)| phi.z - lo.z)
        .fold(0.0, f32::max)
}

fn local_axis(index: usize, sign: f32) -> Vec3 {
    let mut v = Vec3::ZERO;
    v[index] = sign;
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge_pose() -> Pose {
        Pose::from_parts(Vec3::new(0.75, 0.0, 0.1), Quat::from_xyzw(0.5, 0.5, 0.5, 0.5))
    }

    #[test]
    fn an_edge_standing_block_is_grasped_from_above_across_its_thickness() {
        let part = PartType::default();
        let [a, b] = top_grasps(&part, &edge_pose(), &GraspConfig::default()).unwrap();
        for g in [a, b] {
            let world_tcp = edge_pose() * g;
            // Tool axis down, TCP 0.07 below the top (top at 0.2).
            assert!((world_tcp.rotation * Vec3::Z).distance(-Vec3::Z) < 1e-5);
            assert!(
                (world_tcp.translation - Vec3::new(0.75, 0.0, 0.13)).length() < 1e-5,
                "{:?}",
                world_tcp.translation
            );
            // Fingers close across the 0.10 m side, which lies along world x.
            assert!((world_tcp.rotation * Vec3::X).x.abs() > 0.999);
        }
        assert!(((edge_pose() * a).rotation * Vec3::X).dot((edge_pose() * b).rotation * Vec3::X) < -0.999);
    }

    #[test]
    fn short_parts_are_held_nearer_their_top_and_too_short_ones_refused() {
        let slab = PartType { size_m: [0.3, 0.08, 0.06], ..PartType::default() };
        let flat = Pose::from_translation(Vec3::new(0.7, 0.0, 0.03));
        let [g, _] = top_grasps(&slab, &flat, &GraspConfig::default()).unwrap();
        // 60 mm tall: the TCP 35 mm above the bottom, 25 mm below the top.
        assert!(((flat * g).translation.z - 0.035).abs() < 1e-5, "{:?}", (flat * g).translation);
        let wafer = PartType { size_m: [0.3, 0.08, 0.03], ..PartType::default() };
        let err = top_grasps(&wafer, &flat, &GraspConfig::default()).unwrap_err();
        assert!(matches!(err, Ungraspable::TooShort { .. }) && err.to_string().contains("too short"), "{err}");
    }

    #[test]
    fn a_flat_block_is_too_wide_and_a_tilted_one_has_no_top() {
        let part = PartType::default();
        let flat = Pose::from_translation(Vec3::new(0.7, 0.0, 0.05));
        let err = top_grasps(&part, &flat, &GraspConfig::default()).unwrap_err();
        assert!(matches!(err, Ungraspable::TooWide { .. }) && err.to_string().contains("200 mm"), "{err}");
        let tilted = Pose::from_parts(Vec3::new(0.7, 0.0, 0.2), Quat::from_rotation_x(0.5));
        let err = top_grasps(&part, &tilted, &GraspConfig::default()).unwrap_err();
        assert!(matches!(err, Ungraspable::NoHorizontalFace { .. }) && err.to_string().contains("tilted"), "{err}");
    }
}

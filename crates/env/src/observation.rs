//! Observation encodings of design §3: angles as `(sin, cos)` pairs, orientations as the 6-D
//! continuous representation (the first two columns of the rotation matrix, Zhou et al.), never
//! Euler angles or raw quaternions.

use glam::{Mat3, Quat, Vec3};
use mason_sim::{SimError, World};

/// Values in [`robot`]'s part of every task's observation.
pub const ROBOT_OBSERVATION_DIM: usize = 36;

/// Where the TCP position lies in [`robot`]'s part of the observation.
pub const TCP_POSITION: std::ops::Range<usize> = 21..24;

/// The robot's part of every task's observation: `(sin, cos)` of the arm joints and the gripper
/// driver (14), their velocities (7), TCP position and 6-D rotation (9), TCP linear and angular
/// velocity (6).
pub fn robot(world: &World) -> Result<Vec<f32>, SimError> {
    let joints = world.joint_state()?;
    let tcp = world.tcp_state()?;
    let mut angles = joints.arm_rad.clone();
    angles.push(joints.gripper_rad);
    let mut obs = sin_cos(&angles);
    obs.extend(&joints.arm_rad_s);
    obs.push(joints.gripper_rad_s);
    obs.extend(pose_9d(tcp.pose.translation, tcp.pose.rotation));
    obs.extend(tcp.linear_m_s.to_array());
    obs.extend(tcp.angular_rad_s.to_array());
    Ok(obs)
}

/// The deepest value of each cell of a `[columns, rows]` grid over a row-major map `width` wide,
/// in mm (a tactile sensor's pressed depth, m, as a few numbers a policy can take). Cells split
/// the map as evenly as integers allow; row by row.
pub fn pool_max_mm(map_m: &[f32], width: usize, grid: [usize; 2]) -> Vec<f32> {
    let height = map_m.len() / width.max(1);
    let mut cells = vec![0.0f32; grid[0] * grid[1]];
    for y in 0..height {
        let row = y * grid[1] / height;
        for x in 0..width {
            let cell = &mut cells[row * grid[0] + x * grid[0] / width];
            *cell = cell.max(map_m[y * width + x] * 1e3);
        }
    }
    cells
}

/// Three values as a vector; `None` for any other length.
pub fn vec3(values: &[f32]) -> Option<Vec3> {
    <[f32; 3]>::try_from(values).ok().map(Vec3::from)
}

/// A 9-D pose (position, 6-D rotation) as position and rotation; `None` for any other length.
pub fn pose_from_9d(values: &[f32]) -> Option<(Vec3, Quat)> {
    let v = <[f32; 9]>::try_from(values).ok()?;
    Some((Vec3::new(v[0], v[1], v[2]), rotation_from_6d([v[3], v[4], v[5], v[6], v[7], v[8]])))
}

/// A figure a goal reward needs from a step's info, or an error naming it.
pub(crate) fn info_value(info: &mason_gym::Info, key: &str) -> Result<f64, mason_gym::EnvError> {
    info.get(key)
        .copied()
        .ok_or_else(|| mason_gym::EnvError::InvalidGoal(format!("info lacks `{key}`: pass the info the step returned")))
}

/// `[sin φ, cos φ]` for each angle, in order.
pub fn sin_cos(angles: &[f32]) -> Vec<f32> {
    angles.iter().flat_map(|a| [a.sin(), a.cos()]).collect()
}

/// The first two columns of the rotation matrix: `[r00, r10, r20, r01, r11, r21]`.
pub fn rotation_6d(q: Quat) -> [f32; 6] {
    let m = Mat3::from_quat(q);
    let (x, y) = (m.x_axis, m.y_axis);
    [x.x, x.y, x.z, y.x, y.y, y.z]
}

/// The rotation a 6-D encoding stands for (Gram–Schmidt on its two columns).
pub fn rotation_from_6d(r: [f32; 6]) -> Quat {
    let x = Vec3::new(r[0], r[1], r[2]).normalize();
    let y = Vec3::new(r[3], r[4], r[5]);
    let y = (y - x * x.dot(y)).normalize();
    Quat::from_mat3(&Mat3::from_cols(x, y, x.cross(y)))
}

/// A pose as position followed by its 6-D rotation: 9 numbers.
pub fn pose_9d(position: Vec3, rotation: Quat) -> [f32; 9] {
    let r = rotation_6d(rotation);
    [position.x, position.y, position.z, r[0], r[1], r[2], r[3], r[4], r[5]]
}

/// The `k` parts nearest `target` (by centre), nearest first, as slots of a presence flag and
/// the part's 9-D pose ([`box_pose_9d`]); slots beyond the parts given are zeros (10 numbers each).
pub fn nearest_parts(target: Vec3, parts: &[glamx::Pose3], k: usize) -> Vec<f32> {
    nearest_parts_near(target, None, parts, k)
}

/// [`nearest_parts`], each part's rotation the representative nearest `reference` when given
/// ([`box_rotation_near`]).
fn nearest_parts_near(target: Vec3, reference: Option<Quat>, parts: &[glamx::Pose3], k: usize) -> Vec<f32> {
    let mut order: Vec<&glamx::Pose3> = parts.iter().collect();
    order.sort_by(|a, b| a.translation.distance(target).total_cmp(&b.translation.distance(target)));
    let mut slots = Vec::with_capacity(10 * k);
    for pose in order.iter().take(k) {
        slots.push(1.0);
        slots.extend(match reference {
            Some(r) => pose_9d(pose.translation, box_rotation_near(pose.rotation, r)),
            None => box_pose_9d(pose),
        });
    }
    slots.resize(10 * k, 0.0);
    slots
}

/// Where everything sits in a placement observation ([`placement`]): the robot, the held part's
/// 9-D pose, `slots` part slots (a presence flag and a 9-D pose each), `tactile` fingertip values,
/// and the target's 9-D pose last. The one statement of the layout: the tasks, the builder's
/// policy placer and the relative inputs all read it from here.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlacementLayout {
    /// Part slots.
    pub slots: usize,
    /// Fingertip values (0 without the tactile observation).
    pub tactile: usize,
}

impl PlacementLayout {
    /// A pose's numbers: position and 6-D rotation.
    pub const POSE: usize = 9;
    /// A slot's numbers: the presence flag and a pose.
    pub const SLOT: usize = 1 + Self::POSE;

    /// The whole observation's length.
    pub fn dim(&self) -> usize {
        ROBOT_OBSERVATION_DIM + Self::POSE + Self::SLOT * self.slots + self.tactile + Self::POSE
    }

    /// The held part's pose.
    pub fn held(&self) -> std::ops::Range<usize> {
        ROBOT_OBSERVATION_DIM..ROBOT_OBSERVATION_DIM + Self::POSE
    }

    /// Slot `k`: its flag, then its pose.
    pub fn slot(&self, k: usize) -> std::ops::Range<usize> {
        let start = self.held().end + Self::SLOT * k;
        start..start + Self::SLOT
    }

    /// The fingertip values.
    pub fn tactile(&self) -> std::ops::Range<usize> {
        let start = self.slot(self.slots).start;
        start..start + self.tactile
    }

    /// The target's pose.
    pub fn target(&self) -> std::ops::Range<usize> {
        let end = self.dim();
        end - Self::POSE..end
    }

    /// The layout of a `dim`-long observation without fingertip values, if it is one.
    pub fn without_tactile(dim: usize) -> Option<Self> {
        let fixed = Self { slots: 0, tactile: 0 }.dim();
        (dim >= fixed && (dim - fixed).is_multiple_of(Self::SLOT))
            .then(|| Self { slots: (dim - fixed) / Self::SLOT, tactile: 0 })
    }
}

/// The placement tasks' observation (design §3), the one a placement policy takes wherever it acts
/// (the task, a build): [`robot`], the held part's pose, the `nearest` of `others` nearest the
/// target ([`nearest_parts`]), `tactile` (the pooled fingertip measurement, when the policy
/// takes one), the target's pose. Part poses are boxes': the target's rotation the representative
/// [`box_rotation`], every other part's the representative nearest the target's
/// ([`box_rotation_near`]), so that where the target's representative has a cut (a course at 45°)
/// the parts do not jump across it while the target stays.
pub fn placement(
    world: &World,
    held: glamx::Pose3,
    target: glamx::Pose3,
    others: &[glamx::Pose3],
    nearest: usize,
    tactile: &[f32],
) -> Result<Vec<f32>, SimError> {
    let reference = box_rotation(target.rotation);
    let mut obs = robot(world)?;
    obs.extend(held_9d(held, target));
    obs.extend(nearest_parts_near(target.translation, Some(reference), others, nearest));
    obs.extend(tactile);
    obs.extend(pose_9d(target.translation, reference));
    Ok(obs)
}

/// The held part's pose as the placement observation holds it: its rotation the representative
/// nearest the target's.
pub fn held_9d(held: glamx::Pose3, target: glamx::Pose3) -> [f32; 9] {
    pose_9d(held.translation, box_rotation_near(held.rotation, box_rotation(target.rotation)))
}

/// A box's pose as 9 numbers ([`pose_9d`]), its rotation the representative [`box_rotation`].
pub fn box_pose_9d(pose: &glamx::Pose3) -> [f32; 9] {
    pose_9d(pose.translation, box_rotation(pose.rotation))
}

/// The half turns about a box's own axes: with the identity, the rotations that leave it looking
/// the same.
const HALF_TURNS: [Quat; 3] =
    [Quat::from_xyzw(1.0, 0.0, 0.0, 0.0), Quat::from_xyzw(0.0, 1.0, 0.0, 0.0), Quat::from_xyzw(0.0, 0.0, 1.0, 0.0)];

/// Of the four rotations of a box that show the same pose, the first that scores highest.
fn best_equivalent(rotation: Quat, score: impl Fn(Quat) -> f32) -> Quat {
    let mut best = (score(rotation), rotation);
    for turned in HALF_TURNS.map(|h| rotation * h) {
        let s = score(turned);
        if s > best.0 {
            best = (s, turned);
        }
    }
    best.1
}

/// A box looks the same turned half a turn about any of its own axes, so each of its poses has
/// four rotations. This is the one that stands its local y axis most nearly down, then turns its
/// local x axis most nearly towards (−1, 1, 0): one representative for one pose, the same for a
/// part held either way round and for a course along x (as the top grasp's, which it returns
/// unchanged) or along y. For a part standing upright (its x axis vertical, where those two say
/// nothing) it then stands x up and turns y towards (−1, 1, 0); the weights of these last terms
/// are too small to change the choice for a part on edge.
pub fn box_rotation(rotation: Quat) -> Quat {
    let towards = Vec3::new(-1.0, 1.0, 0.0).normalize();
    let score = |q: Quat| {
        let (x, y) = (q * Vec3::X, q * Vec3::Y);
        -4.0 * y.z + x.dot(towards) + 0.25 * x.z + 0.1 * y.dot(towards)
    };
    best_equivalent(rotation, score)
}

/// Of a box's four equivalent rotations, the one nearest `reference` (the smallest angle between
/// them).
pub fn box_rotation_near(rotation: Quat, reference: Quat) -> Quat {
    best_equivalent(rotation, |q: Quat| q.dot(reference).abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layout as design §3 states it for place-gnd (74 numbers with two slots), with the
    /// tactile grid, and read back from a policy's input size.
    #[test]
    fn the_placement_layout_is_design_s_and_reads_back_from_its_size() {
        let gnd = PlacementLayout { slots: 2, tactile: 0 };
        assert_eq!((gnd.dim(), gnd.held(), gnd.slot(1), gnd.target()), (74, 36..45, 55..65, 65..74));
        let touch = PlacementLayout { slots: 2, tactile: 96 };
        assert_eq!((touch.tactile(), touch.target()), (65..161, 161..170));
        assert_eq!(PlacementLayout::without_tactile(74), Some(gnd));
        assert_eq!(PlacementLayout::without_tactile(374).map(|l| l.slots), Some(32), "place-structure's");
        assert_eq!(PlacementLayout::without_tactile(81), None);
        assert_eq!(PlacementLayout::without_tactile(40), None);
    }

    #[test]
    fn pooling_keeps_each_cells_deepest_press_in_mm() {
        // 4 × 2 map into a 2 × 1 grid: left half, right half.
        let map = [0.001, 0.0, 0.0, 0.0, 0.0, 0.0005, 0.0, 0.002];
        assert_eq!(pool_max_mm(&map, 4, [2, 1]), vec![1.0, 2.0]);
        assert_eq!(pool_max_mm(&map, 4, [4, 2]), vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 2.0]);
    }
    use proptest::prelude::*;

    #[test]
    fn a_box_turned_half_a_turn_shows_one_rotation_and_the_top_grasps_is_its_own() {
        use mason_sim::scenarios::{tcp_from_top_grasp, tool_down};
        let held = tool_down() * tcp_from_top_grasp().rotation;
        assert_eq!(box_rotation(held), held, "the top grasp's orientation is the representative");
        let along_y = Quat::from_rotation_z(-std::f32::consts::FRAC_PI_2) * held;
        assert!(box_rotation(along_y).angle_between(along_y) < 1e-3);
        for (yaw, representative) in [(0.0, held), (90.0, along_y), (180.0, held), (270.0, along_y)] {
            let q = Quat::from_rotation_z(f32::to_radians(yaw)) * held;
            assert!(box_rotation(q).angle_between(representative) < 1e-3, "yaw {yaw}");
            // Every equivalent rotation of the box has the same representative.
            for h in [
                Quat::from_rotation_x(std::f32::consts::PI),
                Quat::from_rotation_y(std::f32::consts::PI),
                Quat::from_rotation_z(std::f32::consts::PI),
            ] {
                assert!(box_rotation(q * h).angle_between(representative) < 1e-3, "yaw {yaw}, turned {h:?}");
            }
        }
        // The default wall's blocks (a third of a turn about the diagonal) run along y.
        let wall = Quat::from_xyzw(0.5, 0.5, 0.5, 0.5);
        assert!(box_rotation(wall).angle_between(along_y) < 1e-3);
    }

    #[test]
    fn an_upright_part_has_one_representative_however_it_tilts_and_parts_follow_the_target() {
        // Upright: x vertical. Tiny tilts either way chose among four rotations by rounding.
        let upright = Quat::from_xyzw(-0.5, -0.5, -0.5, 0.5);
        let representative = box_rotation(upright);
        assert!((representative * Vec3::X).z > 0.99, "x up");
        for tilt in [Quat::from_rotation_x(1e-4), Quat::from_rotation_y(-1e-4), Quat::from_rotation_z(0.3)] {
            for h in [
                Quat::IDENTITY,
                Quat::from_rotation_x(std::f32::consts::PI),
                Quat::from_rotation_z(std::f32::consts::PI),
            ] {
                let q = tilt * upright * h;
                let r = box_rotation(q);
                let expected = box_rotation(tilt * upright);
                assert!(r.angle_between(expected) < 1e-3, "{tilt:?} {h:?}: {r:?} vs {expected:?}");
            }
        }
        // At a course of 45° the representative has its cut; a part near the target's rotation
        // takes the target's side of it.
        let edge = Quat::from_rotation_x(std::f32::consts::FRAC_PI_2);
        let target = box_rotation(Quat::from_rotation_z(std::f32::consts::FRAC_PI_4 + 1e-3) * edge);
        for off in [-2e-3f32, 2e-3] {
            let part = Quat::from_rotation_z(std::f32::consts::FRAC_PI_4 + off) * edge;
            assert!(box_rotation_near(part, target).angle_between(target) < 0.01, "{off}");
            let turned = part * Quat::from_rotation_y(std::f32::consts::PI);
            assert!(box_rotation_near(turned, target).angle_between(target) < 0.01, "{off}, turned");
        }
    }

    #[test]
    fn identity_is_the_first_two_unit_axes() {
        assert_eq!(rotation_6d(Quat::IDENTITY), [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(sin_cos(&[0.0]), [0.0, 1.0]);
    }

    #[test]
    fn nearest_parts_fill_slots_nearest_first_and_pad_with_zeros() {
        let near = glamx::Pose3::from_translation(Vec3::new(1.0, 0.0, 0.0));
        let far = glamx::Pose3::from_translation(Vec3::new(5.0, 0.0, 0.0));
        let slots = nearest_parts(Vec3::ZERO, &[far, near], 3);
        assert_eq!(slots.len(), 30);
        assert_eq!(&slots[..4], &[1.0, 1.0, 0.0, 0.0]);
        assert_eq!(&slots[10..12], &[1.0, 5.0]);
        assert!(slots[20..].iter().all(|v| *v == 0.0));
        assert_eq!(nearest_parts(Vec3::ZERO, &[far, near], 1)[1], 1.0);
    }

    proptest! {
        #[test]
        fn the_6d_encoding_is_invertible_and_continuous_across_quaternion_signs(
            x in -1.0f32..1.0, y in -1.0f32..1.0, z in -1.0f32..1.0, w in -1.0f32..1.0
        ) {
            let q = Quat::from_xyzw(x, y, z, w);
            prop_assume!(q.length() > 0.1);
            let q = q.normalize();
            prop_assert!(rotation_from_6d(rotation_6d(q)).angle_between(q) < 2e-3);
            // q and −q are one rotation: one encoding (raw quaternions would jump).
            let (a, b) = (rotation_6d(q), rotation_6d(-q));
            prop_assert!(a.iter().zip(b).all(|(u, v)| (u - v).abs() < 1e-6));
        }
    }
}

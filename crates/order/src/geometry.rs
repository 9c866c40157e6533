//! Which parts lie under which, and which stand beside which: parry's intersection tests on boxes
//! and on the column each box shadows below it.

use mason_stability::Block;
use rapier3d::math::{Pose, Vector};
use rapier3d::parry::query::intersection_test;
use rapier3d::parry::shape::{ConvexPolyhedron, Cuboid};

/// Parts closer than this are not in each other's way: a joint of a few millimetres between
/// neighbours, or a part resting on another, is not "under" it. Metres, taken off each side.
const MARGIN_M: f32 = 0.002;

/// Far enough below the ground that every shadow reaches it.
const BELOW_GROUND_M: f32 = -1.0;

fn corners(block: &Block, shrink_m: f32) -> [Vector; 8] {
    let h = (block.part.half_extents_m() - Vector::splat(shrink_m)).max(Vector::splat(shrink_m.min(1e-4)));
    std::array::from_fn(|i| {
        let s = |bit: usize| if i & (1 << bit) == 0 { -1.0 } else { 1.0 };
        block.pose * Vector::new(s(0) * h.x, s(1) * h.y, s(2) * h.z)
    })
}

/// The column straight below a block: its corners (less the margin) and their feet below the
/// ground, as one convex solid in world coordinates.
fn shadow(block: &Block) -> Option<ConvexPolyhedron> {
    let top = corners(block, MARGIN_M);
    let points: Vec<Vector> =
        top.iter().copied().chain(top.iter().map(|c| Vector::new(c.x, c.y, BELOW_GROUND_M))).collect();
    ConvexPolyhedron::from_convex_hull(&points)
}

/// For each block, the blocks under it: lower than it, and inside the column its footprint
/// shadows straight down (so a part beside it, a joint away, is not). A part resting on the ground
/// has none.
pub fn below(blocks: &[Block]) -> Vec<Vec<usize>> {
    let boxes: Vec<Cuboid> = blocks.iter().map(|b| Cuboid::new(b.part.half_extents_m())).collect();
    blocks
        .iter()
        .enumerate()
        .map(|(i, block)| {
            let Some(column) = shadow(block) else { return Vec::new() };
            (0..blocks.len())
                .filter(|&j| {
                    j != i
                        && blocks[j].pose.translation.z < block.pose.translation.z
                        && intersection_test(&Pose::IDENTITY, &column, &blocks[j].pose, &boxes[j])
                            .is_ok_and(|hit| hit.intersecting)
                })
                .collect()
        })
        .collect()
}

/// For each block, the blocks within `gap_m` of it (boxes enlarged by half the gap each): those a
/// gripper placing it may touch.
pub fn neighbours(blocks: &[Block], gap_m: f32) -> Vec<Vec<usize>> {
    let grown: Vec<Cuboid> =
        blocks.iter().map(|b| Cuboid::new(b.part.half_extents_m() + Vector::splat(gap_m * 0.5))).collect();
    (0..blocks.len())
        .map(|i| {
            (0..blocks.len())
                .filter(|&j| {
                    j != i
                        && intersection_test(&blocks[i].pose, &grown[i], &blocks[j].pose, &grown[j])
                            .is_ok_and(|hit| hit.intersecting)
                })
                .collect()
        })
        .collect()
}

/// Height of a block's lowest corner, m.
pub(crate) fn bottom_m(block: &Block) -> f32 {
    corners(block, 0.0).iter().map(|c| c.z).fold(f32::INFINITY, f32::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(x: f32, y: f32, z: f32) -> Block {
        Block::new([0.3, 0.2, 0.1], Pose::from_translation(Vector::new(x, y, z)))
    }

    #[test]
    fn a_part_on_two_others_has_both_below_and_neighbours_a_joint_apart_are_not_below() {
        // Two side by side 4 mm apart, one across both on top, and one far away on the ground.
        let blocks = [flat(0.0, 0.0, 0.05), flat(0.304, 0.0, 0.05), flat(0.152, 0.0, 0.15), flat(2.0, 0.0, 0.05)];
        let under = below(&blocks);
        assert_eq!(under, [vec![], vec![], vec![0, 1], vec![]]);
        let near = neighbours(&blocks, 0.01);
        assert_eq!(near[0], [1, 2]);
        assert!(near[3].is_empty());
        assert!((bottom_m(&blocks[2]) - 0.1).abs() < 1e-6);
    }

    #[test]
    fn a_turned_part_shadows_what_lies_under_its_turned_footprint() {
        let turned = Block::new(
            [0.3, 0.2, 0.1],
            Pose::from_parts(Vector::new(0.0, 0.0, 0.15), rapier3d::math::Rotation::from_rotation_z(1.0)),
        );
        // Under the footprint's end along its turned long axis, and beside it.
        let (s, c) = 1.0f32.sin_cos();
        let under_end = Block::new([0.05, 0.05, 0.1], Pose::from_translation(Vector::new(0.13 * c, 0.13 * s, 0.05)));
        let beside = Block::new([0.05, 0.05, 0.1], Pose::from_translation(Vector::new(0.13, -0.13, 0.05)));
        assert_eq!(below(&[turned, under_end, beside])[0], [1]);
    }
}

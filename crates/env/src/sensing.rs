//! Placement from what the cell senses: the held part and the placed parts as the depth camera
//! estimates them (`mason-perception`), never the simulator's poses.
//!
//! The camera looks through `uncertainty.depth`'s noise: at the start, at the scene without the
//! arm and the held part (as it stood after the last part was placed and the arm had left), for
//! the placed parts; and at the handover, for where the part sits in the fingers. That grasp then
//! stands for the part's pose until the camera looks again (`look_every_steps`): the part slips in
//! the fingers by millimetres as the arm moves it, and more where it touches its neighbours. It
//! looks again only while the held part's top is 35 mm above the tops of the placed parts around
//! it, since nearer their tops would pass for its own. A placed part whose top face the camera
//! sees less than [`SEEN_SHARE`] of keeps its plan target, which is what a cell knows of a part it
//! cannot see.

use mason_model::PartType;
use mason_perception::{TopFaceConfig, estimate_in_hand, estimate_top_face};
use mason_sim::depth_camera::{CellCamera, DepthCamera};
use mason_sim::uncertainty::DepthNoise;
use mason_sim::{BodyKind, PartId, World, rotation_between};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier3d::math::Pose;
use serde::{Deserialize, Serialize};

use crate::TaskError;

/// Settings of placement from sensed state.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensing {
    /// The cell's depth camera (its noise is `uncertainty.depth`'s).
    pub camera: CellCamera,
    /// What the scripted placer reads. Default `truth`.
    pub scripted: ScriptedReads,
    /// The camera looks at the part in the fingers again every this many control steps (while it
    /// is clear of the placed parts). Default 0: at the handover only.
    pub look_every_steps: usize,
}

/// What the scripted placer reads where the policy reads the sensed state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScriptedReads {
    /// The simulator's poses: the upper bound, and the teacher whose labels a policy learns from
    /// (the truth teaches, it never reaches the policy's observation).
    #[default]
    Truth,
    /// The same estimates as the policy: what a hand-written controller achieves on a real cell.
    Sensed,
}

/// The least share of a placed part's top face the camera must see for its estimate to be used:
/// below it, what hides the rest (a part on top, a neighbour's shadow) biases the centre.
pub const SEEN_SHARE: f32 = 0.9;

/// What the camera has told in an episode.
#[derive(Clone, Debug)]
pub(crate) struct Sensed {
    /// The held part in the TCP's frame, as last estimated (the nominal grasp until the camera
    /// first sees it).
    pub(crate) tcp_from_part: Pose,
    /// Each placed part as estimated, or its plan target where it is not seen well enough.
    pub(crate) placed: Vec<Pose>,
    /// The in-hand estimates' largest errors against the truth, each when it was made: mm and
    /// degrees.
    pub(crate) in_hand_error: (f32, f32),
    /// The largest error of the placed parts' poses given to the policy, mm (0 without parts).
    pub(crate) placed_error_mm: f32,
    /// Times the camera looked at the part in the fingers.
    pub(crate) looks: usize,
}

/// Whether the held part, `part` at `held` (as estimated), stands clear of the `placed` parts for
/// the camera to estimate it: its top 35 mm above the tops of those within 3 cm of its footprint,
/// outside the held estimator's gates (12 mm, and 2 cm more in its first round).
pub fn clear_for_a_look(part: &PartType, held: Pose, placed: impl IntoIterator<Item = Pose>) -> bool {
    let half = part.half_extents_m();
    let (bottom, top) = part.vertical_extent(held.rotation);
    // `clear_height`: the highest of their tops over the held part's bottom.
    mason_motion::clear_height(held, half, placed.into_iter().map(|p| (p, half)), 0.03) <= top - bottom - 0.035
}

/// The camera, built once per task.
pub(crate) struct Eye {
    camera: DepthCamera,
    pose: Pose,
    noise: DepthNoise,
}

impl Eye {
    pub(crate) fn new(sensing: &Sensing, noise: &DepthNoise) -> Result<Self, TaskError> {
        let (camera, pose) = sensing.camera.build()?;
        Ok(Self { camera, pose, noise: noise.clone() })
    }

    /// What the camera tells of episode `seed`: `placed` are the placed parts with their plan
    /// targets, `nominal` the grasp the held part `block` should sit at (TCP from part).
    pub(crate) fn look(
        &self,
        world: &World,
        seed: u64,
        block: PartId,
        part: &PartType,
        placed: &[(PartId, Pose)],
        nominal: Pose,
    ) -> Result<Sensed, TaskError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6361_6d65_7261);
        let before = self.points(world, &mut rng, |kind| matches!(kind, BodyKind::Part(id) if id != block));
        let mut placed_error_mm = 0.0f32;
        let mut poses = Vec::with_capacity(placed.len());
        for (id, target) in placed {
            let seen = estimate_top_face(&before, part, *target, &TopFaceConfig::default())
                .ok()
                .filter(|e| e.seen_share >= SEEN_SHARE);
            let pose = seen.map_or(*target, |e| e.pose);
            let truth = world.part_state(*id)?.pose;
            placed_error_mm = placed_error_mm.max(pose.translation.distance(truth.translation) * 1e3);
            poses.push(pose);
        }
        let mut sensed =
            Sensed { tcp_from_part: nominal, placed: poses, in_hand_error: (0.0, 0.0), placed_error_mm, looks: 0 };
        self.look_in_hand(world, seed, block, part, &mut sensed)?;
        Ok(sensed)
    }

    /// Estimates where the part sits in the fingers, around the last estimate; where the camera
    /// cannot see it, the last estimate stands.
    pub(crate) fn look_in_hand(
        &self,
        world: &World,
        seed: u64,
        block: PartId,
        part: &PartType,
        sensed: &mut Sensed,
    ) -> Result<(), TaskError> {
        let salt = 0x6861_6e64 ^ (sensed.looks as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ salt);
        sensed.looks += 1;
        let tcp = world.tcp_state()?.pose;
        let seen = self.points(world, &mut rng, |_| true);
        let Ok((_, tcp_from_part)) = estimate_in_hand(&seen, part, tcp, sensed.tcp_from_part) else {
            return Ok(());
        };
        sensed.tcp_from_part = tcp_from_part;
        let truth = tcp.inverse() * world.part_state(block)?.pose;
        let (mm, deg) = (
            sensed.tcp_from_part.translation.distance(truth.translation) * 1e3,
            rotation_between(sensed.tcp_from_part.rotation, truth.rotation).to_degrees(),
        );
        sensed.in_hand_error = (sensed.in_hand_error.0.max(mm), sensed.in_hand_error.1.max(deg));
        Ok(())
    }

    /// The noisy cloud of what `shown` keeps ([`mason_perception::look`]).
    fn points(
        &self,
        world: &World,
        rng: &mut ChaCha8Rng,
        shown: impl Fn(BodyKind) -> bool,
    ) -> Vec<mason_perception::CloudPoint> {
        mason_perception::look(&self.camera, self.pose, world, &self.noise, rng, shown)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::math::Vector;

    /// The camera looks while the held part's top is 35 mm over its neighbours' tops, and whatever
    /// the height of a part far to the side.
    #[test]
    fn a_look_waits_for_the_held_top_to_stand_clear_of_the_neighbours_tops() {
        let part = PartType::default();
        let on_edge = glam::Quat::from_rotation_x(std::f32::consts::FRAC_PI_2);
        let neighbour = Pose::from_parts(Vector::new(0.8, 0.0, 0.1), on_edge);
        // Beside it along the course, 4 mm off, `rise` above its own target (beside the neighbour).
        let held = |rise: f32, out: f32| Pose::from_parts(Vector::new(0.8 + 0.304 + out, 0.0, 0.1 + rise), on_edge);
        assert!(clear_for_a_look(&part, held(0.040, 0.0), [neighbour]));
        assert!(!clear_for_a_look(&part, held(0.030, 0.0), [neighbour]));
        assert!(!clear_for_a_look(&part, held(0.0, 0.0), [neighbour]));
        assert!(clear_for_a_look(&part, held(0.0, 0.05), [neighbour]), "5 cm past the footprint's margin");
        assert!(clear_for_a_look(&part, held(0.0, 0.0), []));
    }
}

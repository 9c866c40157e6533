//! Placement from what the cell senses: the held part and the placed parts as the depth camera
//! estimates them (`mason-perception`), never the simulator's poses.
//!
//! Each episode the camera looks twice, through `uncertainty.depth`'s noise: at the scene without
//! the arm and the held part (as it stood after the last part was placed and the arm had left),
//! for the placed parts; and at the handover, for where the part sits in the fingers, which holds
//! for the rest of the episode (the part is rigid in the grip until it is let go). A placed part
//! whose top face the camera sees less than [`SEEN_SHARE`] of keeps its plan target, which is what
//! a cell knows of a part it cannot see.

use mason_model::PartType;
use mason_perception::{TopFaceConfig, cloud, estimate_top_face};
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

/// What the camera told at an episode's start.
#[derive(Clone, Debug)]
pub(crate) struct Sensed {
    /// The held part in the TCP's frame, as estimated at the handover (the nominal grasp where the
    /// camera could not see it).
    pub(crate) tcp_from_part: Pose,
    /// Each placed part as estimated, or its plan target where it is not seen well enough.
    pub(crate) placed: Vec<Pose>,
    /// The in-hand estimate's error against the truth, mm and degrees.
    pub(crate) in_hand_error: (f32, f32),
    /// The largest error of the placed parts' poses given to the policy, mm (0 without parts).
    pub(crate) placed_error_mm: f32,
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
        let before = self.points(world, &mut rng, |kind| {
            matches!(kind, BodyKind::Part(id) if id != block) || kind == BodyKind::Ground
        });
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
        let tcp = world.tcp_state()?.pose;
        let at_handover = self.points(world, &mut rng, |_| true);
        let tcp_from_part = estimate_top_face(&at_handover, part, tcp * nominal, &TopFaceConfig::held())
            .map_or(nominal, |e| tcp.inverse() * e.pose);
        let truth = tcp.inverse() * world.part_state(block)?.pose;
        let in_hand_error = (
            tcp_from_part.translation.distance(truth.translation) * 1e3,
            rotation_between(tcp_from_part.rotation, truth.rotation).to_degrees(),
        );
        Ok(Sensed { tcp_from_part, placed: poses, in_hand_error, placed_error_mm })
    }

    /// The noisy cloud of what `shown` keeps, less the ground (a part's face is never within 2 cm
    /// of it): the estimators then search a tenth of the points.
    fn points(
        &self,
        world: &World,
        rng: &mut ChaCha8Rng,
        shown: impl Fn(BodyKind) -> bool,
    ) -> Vec<mason_perception::CloudPoint> {
        let mut frame = self.camera.capture_of(world, self.pose, shown);
        self.noise.apply(&mut frame.depth_m, rng);
        let mut points = cloud(&frame, &self.camera.camera(self.pose));
        points.retain(|p| p.world_m.z > 0.02);
        points
    }
}

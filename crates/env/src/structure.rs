//! `place-structure` (design §3): the next part of a generated structure, handed over as
//! `mason build` hands it to its placer, among the parts a build leaves before it.
//!
//! An episode draws a plan from `mason-structures` and one of its steps; the steps before it stand
//! where a build leaves them (their targets off by up to a millimetre and a few tenths of a
//! degree, then settled by the physics with the robot in place), and the arm holds the part at
//! the builder's top grasp, its approach pose 5 cm above the target (above whatever stands
//! beside it), the configuration solved in closed form and checked collision-free.

use mason_model::PartType;
use mason_motion::{GraspConfig, HeldPart, Obstacle, Scene, clear_height, joint_distance, top_grasps};
use mason_sim::PartId;
use mason_sim::scenarios::TOOL_DOWN_RAD;
use mason_sim::uncertainty::{Draw, GraspOffset};
use mason_structures::{GeneratorConfig, Situation, generate, situation};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Pose, Vector};
use serde::{Deserialize, Serialize};

use crate::{EVAL_STRUCTURES, Placement, TaskError};

/// The settings of `place-structure` beyond the placement task's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StructureSettings {
    /// The structures drawn (`mason-structures`' settings).
    pub structures: GeneratorConfig,
    /// Height of the handover above the target, over the tops of the parts beside it, m. Default
    /// 0.05, `mason build`'s `approach_height_m`.
    pub approach_height_m: f32,
    /// The grasp the part is held at: `mason build`'s.
    pub grasp: GraspConfig,
    /// The parts placed before the target start off their targets by up to this, each way
    /// horizontally, mm. Default 1.0.
    pub placement_error_mm: f32,
    /// … and turned by up to this about the vertical, degrees. Default 0.3.
    pub placement_error_deg: f32,
    /// Control steps the structure settles, the part held, before the episode. Default 6 (0.3 s).
    pub settle_steps: usize,
    /// Training episodes only (seeds below [`EVAL_STRUCTURES`]' first): the handover moved off the
    /// builder's by up to this each way horizontally, and up to this higher, mm, so that a policy
    /// also learns from states around the one a build hands it. Default 0 (none drawn).
    pub handover_jitter_mm: f32,
    /// … and the held part turned about the vertical through the TCP by up to this, degrees.
    /// Default 0.
    pub handover_jitter_deg: f32,
    /// Training episodes only: the share of structures standing upright, in place of
    /// `structures.upright_share` (the evaluation plans keep that one), to train more on the stance
    /// that fails most. Default: none, the same share.
    pub training_upright_share: Option<f32>,
    /// Training episodes only: the farthest the structures stand from the base, m, in place of
    /// `structures.max_radius_m`, so that the evaluation's farthest structures are not the edge of
    /// what a policy learnt from. Default: none, the same radius.
    pub training_max_radius_m: Option<f32>,
}

impl Default for StructureSettings {
    fn default() -> Self {
        Self {
            structures: GeneratorConfig::default(),
            approach_height_m: 0.05,
            grasp: GraspConfig::default(),
            placement_error_mm: 1.0,
            placement_error_deg: 0.3,
            settle_steps: 6,
            handover_jitter_mm: 0.0,
            handover_jitter_deg: 0.0,
            training_upright_share: None,
            training_max_radius_m: None,
        }
    }
}

impl StructureSettings {
    /// Refuses settings an episode cannot be drawn from, naming the field.
    pub fn check(&self) -> Result<(), String> {
        self.structures.check()?;
        let ok = |v: f32, hi: f32| v.is_finite() && (0.0..=hi).contains(&v);
        for (field, fine, expected) in [
            ("approach_height_m", ok(self.approach_height_m, 0.3), "0 to 0.3 m"),
            ("placement_error_mm", ok(self.placement_error_mm, 3.0), "0 to 3 mm (the joints are 4 mm)"),
            ("placement_error_deg", ok(self.placement_error_deg, 2.0), "0 to 2 degrees"),
            ("settle_steps", self.settle_steps <= 100, "at most 100 control steps"),
            ("handover_jitter_mm", ok(self.handover_jitter_mm, 100.0), "0 to 100 mm"),
            ("handover_jitter_deg", ok(self.handover_jitter_deg, 30.0), "0 to 30 degrees"),
            ("training_upright_share", self.training_upright_share.is_none_or(|v| ok(v, 1.0)), "a share, 0 to 1"),
            (
                "training_max_radius_m",
                self.training_max_radius_m
                    .is_none_or(|r| r >= self.structures.max_radius_m && self.training().check().is_ok()),
                "at least structures.max_radius_m, and a radius the structures may have",
            ),
        ] {
            if !fine {
                return Err(format!("task setting `structure.{field}`: expected {expected}"));
            }
        }
        Ok(())
    }
}

impl StructureSettings {
    /// The generator of the training structures: the evaluation's, with the training-only shares
    /// and radius.
    fn training(&self) -> GeneratorConfig {
        let mut generator = self.structures.clone();
        generator.upright_share = self.training_upright_share.unwrap_or(generator.upright_share);
        generator.max_radius_m = self.training_max_radius_m.unwrap_or(generator.max_radius_m);
        generator
    }
}

/// Most parts a structure may place before the target: the longest generated plan less one.
pub const MAX_PLACED_PARTS: usize = 24;

/// An episode's start in a structure.
pub(crate) struct StructureStart {
    pub target: Pose,
    /// The parts before the target and where they stand once settled.
    pub placed: Vec<(PartId, Pose)>,
    /// … and their plan targets.
    pub plan: Vec<(PartId, Pose)>,
    /// The grasp the part should sit at (TCP from part), before `uncertainty`'s offset.
    pub tcp_from_nominal: Pose,
    pub situation: Situation,
}

/// Draws before giving up on an episode seed: a step whose handover no configuration reaches is
/// drawn again, first in its structure, then in another.
const DRAWS: usize = 64;

impl Placement {
    /// Sets up the world for episode `seed` of `place-structure`: the structure, the settled parts
    /// before the target, the arm holding the part at the handover.
    pub(crate) fn start_in_structure(&mut self, seed: u64, uncertain: &Draw) -> Result<StructureStart, TaskError> {
        let settings = self.config.structure.clone();
        let generator = if is_training(seed) { settings.training() } else { settings.structures.clone() };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut structure_seed = seed;
        for draw in 0..DRAWS {
            if draw > 0 && draw % 4 == 0 {
                structure_seed = rng.random();
            }
            let plan = generate(structure_seed, &generator).plan;
            let poses: Vec<Pose> = plan.steps().map(|s| Pose::from_parts(s.position_m, s.orientation)).collect();
            let k = rng.random_range(0..poses.len().min(MAX_PLACED_PARTS + 1));
            let target = poses[k];
            let placed = self.off_targets(&poses[..k], &settings, &mut rng);
            let jitter = Jitter::draw(&settings, seed, &mut rng);
            let Some(Handover { q, part_from_tcp, nominal_part_from_tcp, tcp }) =
                self.handover(target, &placed, &settings, jitter, uncertain.grasp, &mut rng)
            else {
                continue;
            };
            self.world.restore(&self.start);
            let ids: Vec<PartId> = self.placed[..k].to_vec();
            for (id, pose) in ids.iter().zip(&placed) {
                self.world.set_part_pose(*id, *pose)?;
            }
            let touching = (0.003f32 / 0.06).asin() / 1.1;
            self.world.set_robot_configuration(&q, touching)?;
            self.world.set_part_pose(self.block, tcp * part_from_tcp.inverse())?;
            uncertain.apply_to(&mut self.world, self.block)?;
            for _ in 0..2 + settings.settle_steps {
                self.world.step_control(&[0.0; 6], 1.0)?;
            }
            let settled: Vec<Pose> =
                ids.iter().map(|id| self.world.part_state(*id).map(|s| s.pose)).collect::<Result<_, _>>()?;
            // A structure that the small errors toppled, or a grasp that slipped, is drawn again.
            let stood = settled.iter().zip(&placed).all(|(s, p)| s.translation.distance(p.translation) < 0.003);
            if !stood || !self.world.is_grasped(self.block)? {
                continue;
            }
            let as_pair = |p: &Pose| (p.translation, p.rotation);
            let situation =
                situation(&self.part, as_pair(&target), &poses[..k].iter().map(as_pair).collect::<Vec<_>>());
            return Ok(StructureStart {
                target,
                placed: ids.iter().copied().zip(settled).collect(),
                plan: ids.into_iter().zip(poses[..k].iter().copied()).collect(),
                tcp_from_nominal: nominal_part_from_tcp.inverse(),
                situation,
            });
        }
        Err(TaskError::NoStart { seed, draws: DRAWS })
    }

    /// The parts' targets, each off by the settings' errors, lifted a fraction of a millimetre per
    /// course so they settle onto each other rather than start inside.
    fn off_targets(&self, targets: &[Pose], settings: &StructureSettings, rng: &mut ChaCha8Rng) -> Vec<Pose> {
        let (e, a) = (settings.placement_error_mm * 1e-3, settings.placement_error_deg.to_radians());
        targets
            .iter()
            .map(|t| {
                let mut draw = |h: f32| if h > 0.0 { rng.random_range(-h..=h) } else { 0.0 };
                let (dx, dy, yaw) = (draw(e), draw(e), draw(a));
                let at = t.translation + Vector::new(dx, dy, 0.0005 + 0.003 * t.translation.z);
                Pose::from_parts(at, glam::Quat::from_rotation_z(yaw) * t.rotation)
            })
            .collect()
    }

    /// The arm's configuration at the handover, the grasp and the TCP's pose there (above the target by the approach height over what stands beside it): one of the two top
    /// grasps, drawn (`mason build` takes whichever its path from the pickup station favours, so a
    /// policy must know both), at the collision-free configuration nearest the tool-down home
    /// from which the target itself is reachable too; the other grasp where the drawn one has none.
    fn handover(
        &self,
        target: Pose,
        placed: &[Pose],
        settings: &StructureSettings,
        jitter: Jitter,
        offset: GraspOffset,
        rng: &mut ChaCha8Rng,
    ) -> Option<Handover> {
        let half = self.part.half_extents_m();
        let obstacles: Vec<Obstacle> = placed
            .iter()
            .enumerate()
            .map(|(k, p)| Obstacle { name: format!("placed part {k}"), half_extents: half, pose: *p })
            .collect();
        let ground = Some(self.config.cube_bottom_centre_m[2]);
        let above = clear_height(target, half, placed.iter().map(|p| (*p, half)), 0.02) + settings.approach_height_m;
        // At the target the part touches its neighbours: there the arm alone must be clear.
        let at_target = Scene { obstacles: obstacles.clone(), held: None, ground_z: ground };
        let kinematics = &self.kinematics;
        let mut solutions = Vec::new();
        let mut grasps = top_grasps(&self.part, &target, &settings.grasp).ok()?;
        if rng.random::<bool>() {
            grasps.reverse();
        }
        for nominal in grasps {
            // The part held off the nominal grasp (`uncertainty`), where the fingers closed on it.
            let part_from_tcp = if offset.is_zero() { nominal } else { offset.apply(nominal.inverse()).inverse() };
            let mut best: Option<(f32, [f32; 6])> = None;
            let held = HeldPart { half_extents: half, tcp_from_part: part_from_tcp.inverse() };
            let scene = Scene { obstacles: obstacles.clone(), held: Some(held), ground_z: ground };
            let place_tcp = target * part_from_tcp;
            let tcp = Pose::from_translation(Vector::Z * above) * place_tcp;
            let tcp = Pose::from_parts(
                tcp.translation + jitter.offset,
                glam::Quat::from_rotation_z(jitter.yaw) * tcp.rotation,
            );
            kinematics.solve_all_near(&tcp, &TOOL_DOWN_RAD, &mut solutions);
            for q in &solutions {
                let cost = joint_distance(q, &TOOL_DOWN_RAD);
                if best.as_ref().is_some_and(|b| b.0 <= cost) || self.collisions.check(q, &scene, &[]).is_some() {
                    continue;
                }
                let reaches = kinematics.nearest(&place_tcp, q).is_some_and(|p| {
                    joint_distance(&p, q) < 1.0 && self.collisions.check(&p, &at_target, &[]).is_none()
                });
                if reaches {
                    best = Some((cost, *q));
                }
            }
            if let Some((_, q)) = best {
                return Some(Handover { q, part_from_tcp, nominal_part_from_tcp: nominal, tcp });
            }
        }
        None
    }
}

/// A handover: the arm's configuration, the grasp (part from TCP) as the fingers closed on the
/// part and as it should have been, and the TCP's pose.
struct Handover {
    q: [f32; 6],
    part_from_tcp: Pose,
    nominal_part_from_tcp: Pose,
    tcp: Pose,
}

/// Whether episode `seed` is a training one: below the evaluation plans' first seed, 2³². The
/// training-only settings (the jitter, the upright share) apply to those alone.
fn is_training(seed: u64) -> bool {
    seed < EVAL_STRUCTURES.start
}

/// A training episode's handover off the builder's ([`StructureSettings::handover_jitter_mm`]).
#[derive(Clone, Copy, Default)]
struct Jitter {
    offset: Vector,
    yaw: f32,
}

impl Jitter {
    /// None for an evaluation seed (2³² and up) or zero settings, drawing nothing then: the episodes of the
    /// default settings stay what they were.
    fn draw(settings: &StructureSettings, seed: u64, rng: &mut ChaCha8Rng) -> Self {
        let (m, a) = (settings.handover_jitter_mm * 1e-3, settings.handover_jitter_deg.to_radians());
        if !is_training(seed) || (m == 0.0 && a == 0.0) {
            return Self::default();
        }
        let offset = Vector::new(rng.random_range(-m..=m), rng.random_range(-m..=m), rng.random_range(0.0..=m));
        Self { offset, yaw: rng.random_range(-a..=a) }
    }
}

/// The parts of `placed` a scripted placer steers around: those whose footprint comes within
/// 3 cm of the target's (farther ones neither carry it nor stand in its way).
pub fn neighbours(part: &PartType, target: Pose, placed: &[(PartId, Pose)]) -> Vec<PartId> {
    let half = part.half_extents_m();
    placed
        .iter()
        .filter(|(_, p)| clear_height(target, half, [(*p, half)], 0.03) > 0.0 || touches_below(part, target, *p))
        .map(|(id, _)| *id)
        .collect()
}

/// Whether `other` is under `target` (its top at the target's bottom, their footprints
/// overlapping): [`clear_height`] counts only what rises above the bottom.
fn touches_below(part: &PartType, target: Pose, other: Pose) -> bool {
    let half = part.half_extents_m();
    let lifted = Pose::from_parts(other.translation + Vector::Z * 0.01, other.rotation);
    clear_height(target, half, [(lifted, half)], 0.0) > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{PlacementConfig, STRUCTURE_SLOTS, info};
    use mason_gym::Env;

    /// The handover as `mason build` makes it, among settled parts, and a scripted placer that
    /// builds from it: what a policy trained here is judged against.
    #[test]
    fn episodes_start_at_the_handover_among_settled_parts_and_the_scripted_placer_builds_from_it() {
        let mut env = Placement::new(PlacementConfig::structure()).unwrap();
        let set = env.observation_set().unwrap();
        assert_eq!((set.count, set.len), (STRUCTURE_SLOTS, 10));
        let (mut errors, mut worst_disturbance, mut among) = (Vec::new(), 0.0f64, 0);
        for seed in 0..12 {
            let obs = env.reset(seed).unwrap();
            let episode = env.episode.as_ref().unwrap();
            let (target, placed) = (episode.target, episode.placed.clone());
            let held = env.world.part_state(env.block).unwrap().pose;
            let half = env.part.half_extents_m();
            let others = placed.iter().map(|(_, p)| (*p, half));
            let above = held.translation.z - target.translation.z;
            let expected = clear_height(target, half, others, 0.02) + 0.05;
            assert!((above - expected).abs() < 0.004, "seed {seed}: {above} m above the target, not {expected}");
            let off =
                Vector::new(held.translation.x - target.translation.x, held.translation.y - target.translation.y, 0.0);
            assert!(off.length() < 0.004, "seed {seed}: handed over {} m off the vertical", off.length());
            // Every placed part in a slot, each within the small errors of where it was planned.
            let flags: Vec<f32> = obs[set.start..set.end()].iter().step_by(10).copied().collect();
            assert_eq!(flags.iter().filter(|f| **f == 1.0).count(), placed.len(), "seed {seed}");
            among += usize::from(!placed.is_empty());
            let info = loop {
                let step = env.step(&env.scripted_action().unwrap()).unwrap();
                if step.terminated || step.truncated {
                    break step.info;
                }
            };
            errors.push(info[info::FINAL_ERROR_M]);
            worst_disturbance = worst_disturbance.max(info.get(info::DISTURBANCE_M).copied().unwrap_or(0.0));
            assert!(info[info::COURSE] >= 1.0 && info[info::PARTS] == (placed.len() + 1) as f64);
        }
        assert!(among >= 6, "most episodes place among parts: {among} of 12");
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        assert!(mean < 0.002, "the scripted placer's mean error {mean} m");
        assert!(worst_disturbance < 0.001, "it moved a placed part {worst_disturbance} m");
    }

    /// Jittered handovers: training episodes start around the builder's handover, within the
    /// settings, and the scripted placer still places from there; evaluation episodes start at it.
    #[test]
    fn handover_jitter_moves_training_starts_only_and_within_its_bounds() {
        let mut config = PlacementConfig::structure();
        config.structure.handover_jitter_mm = 30.0;
        config.structure.handover_jitter_deg = 5.0;
        let mut jittered = Placement::new(config).unwrap();
        let mut plain = Placement::new(PlacementConfig::structure()).unwrap();
        let held = |env: &Placement| env.world.part_state(env.block).unwrap().pose;
        let eval = EVAL_STRUCTURES.start + 3;
        assert_eq!(jittered.reset(eval).unwrap(), plain.reset(eval).unwrap(), "an evaluation start moved");
        let (mut largest, mut errors) = (0.0f32, Vec::new());
        for seed in 0..6 {
            jittered.reset(seed).unwrap();
            let episode = jittered.episode.as_ref().unwrap();
            let (target, part) = (episode.target, held(&jittered));
            let half = jittered.part.half_extents_m();
            let others = episode.placed.iter().map(|(_, p)| (*p, half));
            let above = clear_height(target, half, others, 0.02) + 0.05;
            let d = part.translation - target.translation - Vector::Z * above;
            // The part turns about the TCP, up to 0.15 m off its centre: 13 mm at 5°.
            assert!(d.x.abs().max(d.y.abs()) < 0.030 + 0.014 && (-0.004..0.034).contains(&d.z), "seed {seed}: {d}");
            largest = largest.max(d.x.abs().max(d.y.abs()));
            let info = loop {
                let step = jittered.step(&jittered.scripted_action().unwrap()).unwrap();
                if step.terminated || step.truncated {
                    break step.info;
                }
            };
            errors.push(info[info::FINAL_ERROR_M]);
        }
        assert!(largest > 0.005, "no start moved more than {largest} m");
        assert!(errors.iter().all(|e| *e < 0.005), "the scripted placer from jittered starts: {errors:?}");
    }

    /// A training upright share changes the training structures only.
    #[test]
    fn a_training_upright_share_leaves_the_evaluation_plans_alone() {
        let mut config = PlacementConfig::structure();
        config.structure.training_upright_share = Some(1.0);
        let (mut more, mut plain) =
            (Placement::new(config).unwrap(), Placement::new(PlacementConfig::structure()).unwrap());
        let eval = EVAL_STRUCTURES.start + 5;
        assert_eq!(more.reset(eval).unwrap(), plain.reset(eval).unwrap());
        for seed in 0..4 {
            more.reset(seed).unwrap();
            assert!(more.episode.as_ref().unwrap().situation.unwrap().upright, "seed {seed}");
        }
    }

    /// A training radius reaches farther in training only.
    #[test]
    fn a_training_radius_leaves_the_evaluation_plans_alone_and_reaches_farther() {
        let mut config = PlacementConfig::structure();
        config.structure.training_max_radius_m = Some(1.1);
        let (mut far, mut plain) =
            (Placement::new(config.clone()).unwrap(), Placement::new(PlacementConfig::structure()).unwrap());
        let eval = EVAL_STRUCTURES.start + 5;
        assert_eq!(far.reset(eval).unwrap(), plain.reset(eval).unwrap());
        let radius = |e: &Placement| {
            let t = e.episode.as_ref().unwrap().target.translation;
            (t.x * t.x + t.y * t.y).sqrt()
        };
        let (mut farthest, mut farthest_plain) = (0.0f32, 0.0f32);
        for seed in 0..40 {
            far.reset(seed).unwrap();
            plain.reset(seed).unwrap();
            (farthest, farthest_plain) = (farthest.max(radius(&far)), farthest_plain.max(radius(&plain)));
        }
        assert!(farthest > farthest_plain, "{farthest} m against {farthest_plain} m");
        config.structure.training_max_radius_m = Some(0.9);
        assert!(Placement::new(config).err().unwrap().to_string().contains("training_max_radius_m"));
    }

    #[test]
    fn the_same_seed_draws_the_same_episode() {
        let mut a = Placement::new(PlacementConfig::structure()).unwrap();
        let mut b = Placement::new(PlacementConfig::structure()).unwrap();
        for seed in [3, 1 << 32] {
            assert_eq!(a.reset(seed).unwrap(), b.reset(seed).unwrap());
        }
        assert_ne!(a.reset(5).unwrap(), a.reset(6).unwrap());
    }

    #[test]
    fn structure_settings_out_of_range_are_named() {
        let mut config = PlacementConfig::structure();
        config.structure.placement_error_mm = 5.0;
        let err = Placement::new(config).err().unwrap().to_string();
        assert!(err.contains("structure.placement_error_mm"), "{err}");
        let mut config = PlacementConfig::structure();
        config.structure.structures.max_radius_m = f32::NAN;
        assert!(Placement::new(config).err().unwrap().to_string().contains("max_radius_m"));
    }
}

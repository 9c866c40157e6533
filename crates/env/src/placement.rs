//! Single-part placement (design §3): the robot starts holding a part about 0.5 m from its target
//! and must put it there and let go.

use mason_gym::{BoxSpace, Env, EnvError, GoalLayout, Info, RelativePosition, Step};
use mason_model::{DEFAULT_PART, PartType, RobotDescription, RobotRoles};
use mason_motion::{Chain, CollisionChecker, HeldPart, Kinematics, Obstacle, Scene};
use mason_sim::draw::Drawn;
use mason_sim::scenarios::{TOOL_DOWN_RAD, tcp_from_top_grasp, tool_down};
use mason_sim::tactile::{FingertipSensors, TactileConfig, TactileReading};
use mason_sim::uncertainty::{Servo, Uncertainty};
use mason_sim::{PartId, SimConfig, Snapshot, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Pose, Vector};
use serde::{Deserialize, Serialize};

use crate::TaskError;
use crate::cost::{
    CostConfig, delta_log, final_cost, intermediate_cost, phi_acc, phi_pose_of_sum, phi_vel, pose_error_sq,
};
use crate::info as key;
use crate::observation::{PlacementLayout, info_value, pose_from_9d};
use crate::sensing::{Eye, ScriptedReads, Sensed, Sensing};
use crate::structure::{MAX_PLACED_PARTS, StructureSettings};

/// Where the held part starts. The target lies on the ground in every variant (on parts below it,
/// among placed parts), uniform on the bottom face of the target cube, as the source paper's
/// section V-B has it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlacementVariant {
    /// The paper's gnd (`place-gnd`): "the part starts laying on the floor", its bottom
    /// `start_height_m` (3 mm) above the ground, 0.5 m from its target.
    Gnd,
    /// The paper's air (`place-air`): "the part is around 30cm above the ground when the episode
    /// starts", its bottom `start_height_m` (0.30 m) up, 0.5 m from its target.
    Air,
    /// Mason's (`place-wall`): 0.5 m away, higher than the target, in any direction 20–69° above
    /// the horizontal, at least 0.15 m above the ground: clear of the parts placed around it.
    Above,
    /// Mason's (`place-structure`): the next part of a generated structure, handed over as `mason
    /// build` hands it over, among the settled parts before it ([`crate::StructureSettings`]).
    Structure,
}

/// The most part slots an observation may hold (`nearest_parts`; `place-structure` has 32), and
/// the most parts a task may place around its target (`placed_parts`).
const MAX_NEAREST_PARTS: usize = 64;
/// The most cells each way of the tactile grid (`tactile.grid`); the default is 8 × 6.
const MAX_TACTILE_CELLS: usize = 64;

/// Settings of the placement tasks; defaults as design §3.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacementConfig {
    /// Where the held part starts: `gnd`, `air` (the paper's) or `above` (the wall task's).
    pub variant: PlacementVariant,
    /// Longest episode in control steps (20 Hz). Default 100 (5 s).
    #[serde(default = "default_steps")]
    pub steps: usize,
    /// Centre of the bottom face of the 0.60 m target cube, world frame, m. The seed does not say
    /// where the cube sits; default `[0.8, 0, 0]`: 0.8 m in front of the base, well inside reach.
    #[serde(default = "default_cube_centre")]
    pub cube_bottom_centre_m: [f32; 3],
    /// Edge of the target cube, m: targets are uniform on its bottom face. Default 0.60.
    #[serde(default = "default_cube_edge")]
    pub cube_edge_m: f32,
    /// The held part's centre starts this far from its target's, m. Default 0.50.
    #[serde(default = "default_start_distance")]
    pub start_distance_m: f32,
    /// Height of the held part's bottom above the ground at the start, m (`gnd` and `air`).
    /// Default: 0.003 for `gnd` (held just clear of the floor, so the start drags nothing), 0.30
    /// for `air`.
    #[serde(default)]
    pub start_height_m: Option<f32>,
    /// Parts near the target shown in the observation (zero-padded, with a presence flag). Default 2.
    #[serde(default = "default_nearest")]
    pub nearest_parts: usize,
    /// Parts already placed around the target, as in a running-bond wall: each structure draws
    /// one layout with at most this many (none; beside it on the left, right or both; one part
    /// under it a quarter block off, or two under it on either side of the joint, the target
    /// then one course up). Their poses enter the observation's nearest-part slots and the
    /// final cost (disturbing them costs, design §3). Default 0 (single-part task).
    #[serde(default)]
    pub placed_parts: usize,
    /// Directions the target's course may run, degrees about the vertical from the top grasp's
    /// (along x, radially out in front of the arm), one drawn per structure. Default `[0]`; the
    /// wall task's `[0, 90, 180, 270]`: along x or y, held either way round (the gripper turned
    /// half a turn), as a plan's walls are.
    #[serde(default = "default_course_yaws")]
    pub course_yaws_deg: Vec<f32>,
    /// Fingertip DIGITs (design §4): when set, every step renders both sensors and the observation
    /// gains each one's pressed depth, pooled. Default: off, for training speed.
    #[serde(default)]
    pub tactile: Option<TactileObservation>,
    /// The structures and the handover of `place-structure`.
    #[serde(default)]
    pub structure: StructureSettings,
    /// What a real cell never knows exactly (the grasp in the fingers, masses, frictions, servo
    /// delay, gain and noise), drawn per episode from its seed. Default: none, every setting zero.
    #[serde(default)]
    pub uncertainty: Uncertainty,
    /// Placement from what the cell senses: when set, the observation's held part and placed
    /// parts are the depth camera's estimates (`crate::Sensing`), never the simulator's poses.
    /// Default: none, the true poses.
    #[serde(default)]
    pub sensing: Option<Sensing>,
    /// Cost weights and normalisers.
    #[serde(default)]
    pub cost: CostConfig,
    /// Physics settings.
    #[serde(default)]
    pub sim: SimConfig,
}

/// The tactile part of a placement observation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TactileObservation {
    /// The sensors' settings.
    pub sensor: TactileConfig,
    /// Each sensor's pressed depth enters the observation as the deepest press (mm) in each cell
    /// of a `[columns, rows]` grid over the gel, left sensor first. Default `[8, 6]`: 96 values.
    pub grid: [usize; 2],
}

impl Default for TactileObservation {
    fn default() -> Self {
        Self { sensor: TactileConfig::default(), grid: [8, 6] }
    }
}

fn default_steps() -> usize {
    100
}
fn default_cube_centre() -> [f32; 3] {
    [0.8, 0.0, 0.0]
}
fn default_cube_edge() -> f32 {
    0.6
}
fn default_start_distance() -> f32 {
    0.5
}
fn default_nearest() -> usize {
    2
}
fn default_course_yaws() -> Vec<f32> {
    vec![0.0]
}

impl PlacementConfig {
    /// The defaults of a variant.
    pub fn new(variant: PlacementVariant) -> Self {
        Self {
            variant,
            steps: default_steps(),
            cube_bottom_centre_m: default_cube_centre(),
            cube_edge_m: default_cube_edge(),
            start_distance_m: default_start_distance(),
            start_height_m: None,
            nearest_parts: default_nearest(),
            placed_parts: 0,
            course_yaws_deg: default_course_yaws(),
            tactile: None,
            structure: StructureSettings::default(),
            uncertainty: Uncertainty::default(),
            sensing: None,
            cost: CostConfig::default(),
            sim: SimConfig::default(),
        }
    }

    /// The structure task's settings (`place-structure`): every placed part in the observation's
    /// slots, up to 32.
    pub fn structure() -> Self {
        Self { nearest_parts: STRUCTURE_SLOTS, ..Self::new(PlacementVariant::Structure) }
    }

    /// The wall task's settings (`place-wall`): up to three parts placed around the target,
    /// courses along x or y, the part starting above them.
    pub fn wall() -> Self {
        Self { placed_parts: 3, course_yaws_deg: vec![0.0, 90.0, 180.0, 270.0], ..Self::new(PlacementVariant::Above) }
    }

    /// Refuses settings a task cannot run (instead of panicking when it draws from them), naming
    /// the field and the range expected.
    pub fn check(&self) -> Result<(), EnvError> {
        use mason_model::limits::{MAX_COORDINATE_M, out_of_range};
        let metres = [
            ("cube_edge_m", self.cube_edge_m, 0.0..=REACH_M),
            ("start_distance_m", self.start_distance_m, 0.0..=REACH_M),
            ("start_height_m", self.start_height(), 0.0..=REACH_M),
        ];
        let centre = self
            .cube_bottom_centre_m
            .iter()
            .map(|c| ("cube_bottom_centre_m", *c, -MAX_COORDINATE_M..=MAX_COORDINATE_M));
        for (field, value, range) in metres.into_iter().chain(centre) {
            if let Some(problem) = out_of_range(value, &range, "m") {
                return Err(EnvError::InvalidTask(format!("task setting `{field}` = {problem}")));
            }
        }
        if self.variant == PlacementVariant::Structure {
            self.structure.check().map_err(EnvError::InvalidTask)?;
        }
        if let Err(mason_sim::SimError::InvalidConfig { field, problem }) = self.uncertainty.check() {
            return Err(EnvError::InvalidTask(format!("task setting `uncertainty.{field}` = {problem}")));
        }
        // Found by the hostile settings test: a slot count near 2^64 overflowed the observation's
        // length.
        for (field, value) in [("nearest_parts", self.nearest_parts), ("placed_parts", self.placed_parts)] {
            if value > MAX_NEAREST_PARTS {
                return Err(EnvError::InvalidTask(format!(
                    "task setting `{field}` = {value}: expected at most {MAX_NEAREST_PARTS}"
                )));
            }
        }
        if let Some(grid) = self.tactile.as_ref().map(|t| t.grid).filter(|g| g.iter().any(|n| *n > MAX_TACTILE_CELLS)) {
            return Err(EnvError::InvalidTask(format!(
                "task setting `tactile.grid` = {grid:?}: expected at most {MAX_TACTILE_CELLS} cells each way"
            )));
        }
        crate::cost::check_episode(self.steps, &self.cost)
    }

    /// The held part's bottom above the ground at the start of a `gnd` or `air` episode, m.
    pub fn start_height(&self) -> f32 {
        self.start_height_m.unwrap_or(match self.variant {
            PlacementVariant::Air => 0.30,
            PlacementVariant::Gnd | PlacementVariant::Above | PlacementVariant::Structure => 0.003,
        })
    }
}

/// Observation: `(sin, cos)` of the arm and gripper joints (14), their velocities (7), TCP pose
/// (9: position and 6-D rotation) and velocity (6), the held part's pose (9), the `k` parts nearest
/// the target (pose and a presence flag each, zero-padded), the target pose (9).
/// Action: 6 joint velocities and the gripper in `[-1, 1]` (−1 open, 1 closed).
/// Reward: `−φ_i / T` per step and `−φ_f` at the last; the episode terminates when the gripper
/// lets go of the part, or is truncated at `steps`.
pub struct Placement {
    pub(crate) config: PlacementConfig,
    pub(crate) part: PartType,
    pub(crate) world: World,
    pub(crate) block: PartId,
    /// Parts that may stand around the target, parked out of the way when unused.
    pub(crate) placed: Vec<PartId>,
    pub(crate) start: Snapshot,
    velocity_limits: Vec<f32>,
    observation_space: BoxSpace,
    action_space: BoxSpace,
    pub(crate) episode: Option<PlacementEpisode>,
    sensors: Option<Box<FingertipSensors>>,
    /// The cell's depth camera, when the observation is sensed.
    eye: Option<Eye>,
    /// The latest tactile measurement, when the sensors are on.
    tactile: Option<TactileReading>,
    /// Checks that a start's arm is clear of the ground, the placed parts and itself.
    pub(crate) collisions: CollisionChecker,
    /// The arm's closed-form inverse kinematics, for `place-structure`'s handovers.
    pub(crate) kinematics: Kinematics,
}

pub(crate) struct PlacementEpisode {
    pub(crate) target: Pose,
    /// The placed parts in use and where they stood at the start.
    pub(crate) placed: Vec<(PartId, Pose)>,
    pub(crate) steps: usize,
    pub(crate) tcp_velocity: (Vector, Vector),
    pub(crate) seed: u64,
    /// Where the part goes in its structure (`place-structure`).
    pub(crate) situation: Option<mason_structures::Situation>,
    /// The episode's servos, where they lag, scale or wander ([`PlacementConfig::uncertainty`]).
    pub(crate) servo: Option<Servo>,
    /// What the camera told at the start ([`PlacementConfig::sensing`]).
    pub(crate) sensed: Option<Sensed>,
}

impl Placement {
    /// The task with the bundled robot and the default part.
    pub fn new(config: PlacementConfig) -> Result<Self, TaskError> {
        config.check()?;
        let mut world = World::with_robot(
            config.sim.clone(),
            &RobotDescription::bundled(),
            &RobotRoles::default(),
            Pose::IDENTITY,
        )?;
        let part = PartType::default();
        let block = world.add_part(DEFAULT_PART, &part, Pose::from_translation(Vector::new(2.0, 2.0, 0.1)));
        let most = LAYOUTS.iter().map(|l| l.len()).max().unwrap_or(0);
        if config.placed_parts > most && config.variant != PlacementVariant::Structure {
            return Err(EnvError::InvalidTask(format!(
                "placed_parts = {}: the layouts hold at most {most} parts around a target",
                config.placed_parts
            ))
            .into());
        }
        if config.course_yaws_deg.is_empty() || config.course_yaws_deg.iter().any(|y| !y.is_finite()) {
            return Err(EnvError::InvalidTask(format!(
                "course_yaws_deg = {:?}: expected at least one finite angle",
                config.course_yaws_deg
            ))
            .into());
        }
        let pool = if config.variant == PlacementVariant::Structure { MAX_PLACED_PARTS } else { config.placed_parts };
        let placed = (0..pool)
            .map(|i| {
                world.add_part(DEFAULT_PART, &part, Pose::from_translation(Vector::new(-3.0 - i as f32, 3.0, 0.05)))
            })
            .collect();
        let start = world.snapshot();
        let velocity_limits = world.arm_velocity_limits();
        let sensors = match &config.tactile {
            Some(t) if t.grid.contains(&0) => {
                return Err(EnvError::InvalidTask(format!(
                    "tactile.grid {:?}: expected at least one cell each way",
                    t.grid
                ))
                .into());
            }
            Some(t) => Some(Box::new(FingertipSensors::new(t.sensor.clone())?)),
            None => None,
        };
        let eye = config.sensing.as_ref().map(|s| Eye::new(s, &config.uncertainty.depth)).transpose()?;
        let tactile_dim = config.tactile.as_ref().map_or(0, |t| 2 * t.grid[0] * t.grid[1]);
        let dim = PlacementLayout { slots: config.nearest_parts, tactile: tactile_dim }.dim();
        let mut observation_space = BoxSpace::uniform(dim, f32::NEG_INFINITY, f32::INFINITY);
        observation_space.low[..14].fill(-1.0);
        observation_space.high[..14].fill(1.0);
        let action_space = BoxSpace::uniform(velocity_limits.len() + 1, -1.0, 1.0);
        Ok(Self {
            config,
            part,
            world,
            block,
            placed,
            start,
            velocity_limits,
            observation_space,
            action_space,
            episode: None,
            sensors,
            eye,
            tactile: None,
            collisions: CollisionChecker::new(&Chain::bundled(), START_CLEARANCE_M),
            kinematics: Kinematics::bundled(),
        })
    }

    /// Measures the fingertips, when the sensors are on; the gel noise is seeded by the episode and
    /// the step.
    fn sense(&mut self, seed: u64, step: usize) -> Result<(), TaskError> {
        if let Some(sensors) = &mut self.sensors {
            let noise_seed = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(step as u64);
            self.tactile = Some(sensors.sense(&self.world, noise_seed)?);
        }
        Ok(())
    }

    /// The latest fingertip measurement, when the task's `tactile` setting is on.
    pub fn tactile(&self) -> Option<&TactileReading> {
        self.tactile.as_ref()
    }

    /// The part's target pose: on edge (the top grasp's orientation), centred at `xy`.
    fn target_at(&self, x: f32, y: f32) -> Pose {
        let held = Pose::from_parts(Vector::ZERO, tool_down()) * tcp_from_top_grasp();
        let half_height = self.part.vertical_extent(held.rotation).1;
        let base = Vector::from(self.config.cube_bottom_centre_m);
        Pose::from_parts(Vector::new(base.x + x, base.y + y, base.z + half_height), held.rotation)
    }

    /// The target of structure `seed`: uniform on the bottom face of the target cube. The seed's
    /// stream then goes on to choose the start.
    fn sample_target(&self, rng: &mut ChaCha8Rng) -> Pose {
        let h = 0.5 * self.config.cube_edge_m;
        self.target_at(rng.random_range(-h..=h), rng.random_range(-h..=h))
    }

    /// The target and the parts placed before it, drawn after the target position: the course's
    /// direction (with one yaw in the settings nothing is drawn, so single-part structures are as
    /// they were), then one of the running-bond layouts that fit there.
    fn sample_structure(&self, rng: &mut ChaCha8Rng) -> (Pose, Vec<Pose>) {
        let mut target = self.sample_target(rng);
        if let [_, _, ..] = self.config.course_yaws_deg.as_slice() {
            let yaw = self.config.course_yaws_deg[rng.random_range(0..self.config.course_yaws_deg.len())];
            target.rotation = glam::Quat::from_rotation_z(yaw.to_radians()) * target.rotation;
        }
        if self.config.placed_parts == 0 {
            return (target, vec![]);
        }
        let joint = 0.004;
        let along = target.rotation * (Vector::X * (self.part.size_m[0] + joint));
        let course = 2.0 * (target.translation.z - self.config.cube_bottom_centre_m[2]);
        // Parts stay 0.45 m from the base axis, clear of the arm's shoulder; and a target among
        // parts must be reachable from above them (the UR10 cannot hover over the far edge of
        // the cube), so targets farther than 0.9 m out stand alone.
        let horizontal = |at: Vector| Vector::new(at.x, at.y, 0.0).length();
        let reachable_from_above = horizontal(target.translation) <= 0.9;
        let fitting: Vec<&[(f32, f32)]> = LAYOUTS
            .iter()
            .copied()
            .filter(|parts| {
                parts.is_empty()
                    || (parts.len() <= self.config.placed_parts
                        && reachable_from_above
                        && parts.iter().all(|(a, _)| horizontal(target.translation + along * *a) >= 0.45))
            })
            .collect();
        let parts = fitting[rng.random_range(0..fitting.len())];
        // With a part in the course below, the target moves one course up and the parts of its
        // own course with it.
        let lift = if parts.iter().any(|(_, c)| *c < 0.0) { course } else { 0.0 };
        let at = |a: f32, c: f32| target.translation + along * a + Vector::Z * (lift + c * course);
        let placed = parts.iter().map(|(a, c)| Pose::from_parts(at(*a, *c), target.rotation)).collect();
        (Pose::from_parts(at(0.0, 0.0), target.rotation), placed)
    }

    /// The target pose of the structure an episode seeded `seed` builds.
    pub fn target_for_seed(&self, seed: u64) -> Pose {
        self.sample_structure(&mut ChaCha8Rng::seed_from_u64(seed)).0
    }

    /// The parts placed before the target in the structure seeded `seed`.
    pub fn placed_for_seed(&self, seed: u64) -> Vec<Pose> {
        self.sample_structure(&mut ChaCha8Rng::seed_from_u64(seed)).1
    }

    fn observe(&self, target: Pose, placed: &[(PartId, Pose)], sensed: Option<&Sensed>) -> Result<Vec<f32>, TaskError> {
        let (held, others) = self.poses(placed, sensed)?;
        let mut tactile = Vec::new();
        if let (Some(config), Some(reading)) = (&self.config.tactile, &self.tactile) {
            for frame in &reading.frames {
                tactile.extend(crate::observation::pool_max_mm(&frame.pressed_m, frame.width, config.grid));
            }
        }
        Ok(crate::observation::placement(&self.world, held, target, &others, self.config.nearest_parts, &tactile)?)
    }

    /// The held part's pose and the placed parts' now: the simulator's, or what the camera told.
    fn poses(&self, placed: &[(PartId, Pose)], sensed: Option<&Sensed>) -> Result<(Pose, Vec<Pose>), TaskError> {
        if let Some(sensed) = sensed {
            return Ok((self.world.tcp_state()?.pose * sensed.tcp_from_part, sensed.placed.clone()));
        }
        let others =
            placed.iter().map(|(id, _)| self.world.part_state(*id).map(|s| s.pose)).collect::<Result<_, _>>()?;
        Ok((self.world.part_state(self.block)?.pose, others))
    }
}

impl Placement {
    /// A scripted reference policy with privileged state: carry the part down a cone onto its
    /// target, then open the gripper.
    /// `None` outside an episode.
    ///
    /// In the open (and onto parts below) the cone rises 1 m per metre out to a hover height 5 cm
    /// above the target. Among parts beside the target it is a funnel whose height depends only on
    /// the error towards them (what knocks them; across the course the part slides past their
    /// ends): within 2 mm the part goes all the way down, from 3.5 mm (short of the 4 mm joints) it
    /// stays above their tops, and farther out the funnel widens at 45° to 5 cm above them; beside a
    /// part on one side only it comes down 1.5 cm clear of it and closes the gap over the last
    /// 3 cm (design §3; docs/td3/placement.md, section 2c). The goal is always the target's
    /// vertical (so offset) at the funnel's height for the current error, so the
    /// action is a continuous function of the state, which is what lets a policy imitate it
    /// (`mason train --preset fast`) to millimetres.
    pub fn scripted_action(&self) -> Option<Vec<f32>> {
        let episode = self.episode.as_ref()?;
        let reads = self.config.sensing.as_ref().map(|s| s.scripted);
        let sensed = episode.sensed.as_ref().filter(|_| reads == Some(ScriptedReads::Sensed));
        let (held, now) = self.poses(&episode.placed, sensed).ok()?;
        // Each placed part with its pose now (as read), steered around where it is a neighbour.
        let placed: Vec<(usize, Pose)> = now.into_iter().enumerate().collect();
        let near: Vec<Pose> = match self.config.variant {
            PlacementVariant::Structure => {
                // Which are neighbours is judged where they stood at the start (as read).
                let start: Vec<(usize, Pose)> = match sensed {
                    Some(_) => placed.clone(),
                    None => episode.placed.iter().enumerate().map(|(k, (_, pose))| (k, *pose)).collect(),
                };
                crate::structure::neighbours(&self.part, episode.target, &start)
                    .into_iter()
                    .map(|k| placed[k].1)
                    .collect()
            }
            _ => placed.iter().map(|(_, pose)| *pose).collect(),
        };
        crate::scripted::place_among(
            &self.world,
            held,
            &self.part,
            episode.target,
            &near,
            self.config.cube_bottom_centre_m[2],
            &self.velocity_limits,
        )
    }
}

/// The parts placed before the target, as `(along, course)`: blocks along the course (a block and a
/// joint each) and courses up from the target's (−1: the course below). A running-bond wall's
/// situations: alone; beside it on one side or both; on one part a quarter block off, or on two
/// either side of their joint or off it by a quarter (the default wall's upper course); on one a
/// quarter off with a part beside in its own course, standing on the next below.
const LAYOUTS: [&[(f32, f32)]; 11] = [
    &[],
    &[(-1.0, 0.0)],
    &[(1.0, 0.0)],
    &[(-1.0, 0.0), (1.0, 0.0)],
    &[(0.25, -1.0)],
    &[(-0.25, -1.0)],
    &[(-0.5, -1.0), (0.5, -1.0)],
    &[(-0.25, -1.0), (0.75, -1.0)],
    &[(0.25, -1.0), (-0.75, -1.0)],
    &[(-0.25, -1.0), (-1.0, 0.0), (-1.25, -1.0)],
    &[(0.25, -1.0), (1.0, 0.0), (1.25, -1.0)],
];

/// The UR10's reach, m: no setting of the target cube or the start is meaningful beyond it.
const REACH_M: f32 = mason_model::RobotDescription::BUNDLED_REACH_M;
/// The clearance a start's arm and held part keep from the ground, the placed parts and the arm
/// (less than the `gnd` start's 3 mm above the floor).
const START_CLEARANCE_M: f32 = 0.002;
/// Bearing of the TCP from the base's heading in the tool-down pose: the wrist stands 0.164 m (the
/// UR10's d4) to the side at about 0.43 m out, so the base turns this much short of the TCP's own
/// bearing. Only seeds the inverse kinematics.
const TOOL_DOWN_TCP_BEARING_RAD: f32 = 0.364_365_73;

impl Placement {
    /// Where everything sits in this task's observation.
    pub fn layout(&self) -> PlacementLayout {
        let tactile = self.config.tactile.as_ref().map_or(0, |t| 2 * t.grid[0] * t.grid[1]);
        PlacementLayout { slots: self.config.nearest_parts, tactile }
    }

    /// The simulated world, for drawing and inspection.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The current episode's target pose of the part, if an episode is running.
    pub fn target(&self) -> Option<Pose> {
        self.episode.as_ref().map(|e| e.target)
    }
}

impl Placement {
    /// Where the held part starts and the arm's configuration holding it there: the first draw
    /// within reach (1.0 m from the shoulder, 0.35 m from the base's axis), 2 cm clear of the
    /// placed parts, that the inverse kinematics solves and the collision checker passes (the arm
    /// against the ground, the placed parts and itself).
    fn draw_start(
        &self,
        rng: &mut ChaCha8Rng,
        target: Pose,
        placed: &[Pose],
        tcp_from_part: Pose,
    ) -> Result<(Pose, Vec<f32>), TaskError> {
        let half = self.part.half_extents_m();
        let clear_of_placed = |p: &Vector| {
            placed.iter().all(|o| {
                let d = (glam::Mat3::from_quat(target.rotation).transpose() * (*p - o.translation)).abs();
                d.x > 2.0 * half.x + 0.02 || d.y > 2.0 * half.y + 0.02 || d.z > 2.0 * half.z + 0.02
            })
        };
        let distance = self.config.start_distance_m;
        // gnd and air: the part's bottom at the start height, `distance` from the target.
        let ground = self.config.cube_bottom_centre_m[2];
        let start_z = ground + self.config.start_height() + self.part.vertical_extent(target.rotation).1;
        let rise = start_z - target.translation.z;
        let radius = (distance * distance - rise * rise).sqrt();
        if self.config.variant != PlacementVariant::Above && !radius.is_finite() {
            return Err(EnvError::InvalidTask(format!(
                "start_distance_m = {distance}: shorter than the start's {rise:.3} m rise above the target"
            ))
            .into());
        }
        let scene = Scene {
            obstacles: placed
                .iter()
                .enumerate()
                .map(|(k, p)| Obstacle { name: format!("placed part {k}"), half_extents: half, pose: *p })
                .collect(),
            held: Some(HeldPart { half_extents: half, tcp_from_part }),
            ground_z: Some(ground),
        };
        let shoulder = RobotDescription::bundled_shoulder_m();
        for _ in 0..1000 {
            let heading = rng.random_range(0.0..std::f32::consts::TAU);
            let p = match self.config.variant {
                // (`place-structure` starts at its handover instead: `start_in_structure`.)
                PlacementVariant::Above | PlacementVariant::Structure => {
                    let elevation = rng.random_range(0.35f32..1.2);
                    let offset =
                        Vector::new(heading.cos() * elevation.cos(), heading.sin() * elevation.cos(), elevation.sin());
                    target.translation + offset * distance
                }
                PlacementVariant::Gnd | PlacementVariant::Air => {
                    let t = target.translation;
                    Vector::new(t.x + radius * heading.cos(), t.y + radius * heading.sin(), start_z)
                }
            };
            let within = p.distance(shoulder) <= 1.0
                && Vector::new(p.x, p.y, 0.0).length() >= 0.35
                && (self.config.variant != PlacementVariant::Above || p.z >= 0.15)
                && clear_of_placed(&p);
            if !within {
                continue;
            }
            let start_part = Pose::from_parts(p, target.rotation);
            let tcp = start_part * tcp_from_part.inverse();
            // Seed the inverse kinematics with the base turned towards the start and the wrist by
            // the course's yaw (the top grasp's course runs along −x).
            let mut ik_start = TOOL_DOWN_RAD;
            ik_start[0] = tcp.translation.y.atan2(tcp.translation.x) - TOOL_DOWN_TCP_BEARING_RAD;
            let course = target.rotation * Vector::X;
            ik_start[5] = ik_start[0] - (course.y.atan2(course.x) - std::f32::consts::PI);
            let Ok(q) = self.world.inverse_kinematics(&tcp, &ik_start) else { continue };
            if self.collisions.check(&q, &scene, &[]).is_none() {
                return Ok((start_part, q));
            }
        }
        Err(EnvError::InvalidTask("no reachable, collision-free start: move the target cube closer".into()).into())
    }

    /// [`Env::reset`] with the task's own errors.
    fn start_episode(&mut self, seed: u64) -> Result<Vec<f32>, TaskError> {
        let draw = self.config.uncertainty.draw(seed, self.velocity_limits.len());
        if self.config.variant == PlacementVariant::Structure {
            let start = self.start_in_structure(seed, &draw)?;
            self.sense(seed, 0)?;
            let sensed = self.look(seed, &start.plan, start.tcp_from_nominal)?;
            let obs = self.observe(start.target, &start.placed, sensed.as_ref())?;
            self.episode = Some(PlacementEpisode {
                target: start.target,
                placed: start.placed,
                steps: 0,
                tcp_velocity: (Vector::ZERO, Vector::ZERO),
                seed,
                situation: Some(start.situation),
                servo: draw.servo,
                sensed,
            });
            return Ok(obs);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (target, placed_poses) = self.sample_structure(&mut rng);
        self.world.restore(&self.start);
        let (start_part, q) =
            self.draw_start(&mut rng, target, &placed_poses, draw.grasp.apply(tcp_from_top_grasp()))?;
        // Fingers closed onto the part's 0.10 m faces, then squeezing for 0.1 s before the episode.
        let touching = (0.003f32 / 0.06).asin() / 1.1;
        self.world.set_robot_configuration(&q, touching)?;
        self.world.set_part_pose(self.block, start_part)?;
        let placed: Vec<(PartId, Pose)> = self.placed.iter().copied().zip(placed_poses).collect();
        for (id, pose) in &placed {
            self.world.set_part_pose(*id, *pose)?;
        }
        draw.apply_to(&mut self.world, self.block)?;
        for _ in 0..2 {
            self.world.step_control(&[0.0; 6], 1.0)?;
        }
        if !self.world.is_grasped(self.block)? {
            return Err(TaskError::StartGraspSlipped { seed });
        }
        self.sense(seed, 0)?;
        let sensed = self.look(seed, &placed, tcp_from_top_grasp())?;
        let obs = self.observe(target, &placed, sensed.as_ref())?;
        self.episode = Some(PlacementEpisode {
            target,
            placed,
            steps: 0,
            tcp_velocity: (Vector::ZERO, Vector::ZERO),
            seed,
            situation: None,
            servo: draw.servo,
            sensed,
        });
        Ok(obs)
    }

    /// What the camera tells at the start of episode `seed`, when the observation is sensed:
    /// `plan` holds the placed parts with their plan targets, `nominal` the grasp the part should
    /// sit at.
    fn look(&self, seed: u64, plan: &[(PartId, Pose)], nominal: Pose) -> Result<Option<Sensed>, TaskError> {
        let Some(eye) = &self.eye else { return Ok(None) };
        Ok(Some(eye.look(&self.world, seed, self.block, &self.part, plan, nominal)?))
    }

    /// [`Env::step`] with the task's own errors.
    fn advance(&mut self, action: &[f32]) -> Result<Step, TaskError> {
        self.action_space.check_action(action)?;
        let episode = self.episode.as_ref().ok_or(EnvError::NotReset)?;
        let (target, previous) = (episode.target, episode.tcp_velocity);
        let n = self.velocity_limits.len();
        let velocities: Vec<f32> =
            action[..n].iter().zip(&self.velocity_limits).map(|(a, limit)| a.clamp(-1.0, 1.0) * limit).collect();
        let closure = 0.5 * (action[n].clamp(-1.0, 1.0) + 1.0);
        let episode = self.episode.as_mut().expect("checked above");
        let velocities = match &mut episode.servo {
            Some(servo) => servo.command(&velocities, &self.velocity_limits),
            None => velocities,
        };
        self.world.step_control(&velocities, closure)?;
        let tcp = self.world.tcp_state()?;
        let now = (tcp.linear_m_s, tcp.angular_rad_s);
        let cost = &self.config.cost;
        let episode = self.episode.as_mut().expect("checked above");
        episode.steps += 1;
        episode.tcp_velocity = now;
        let terminated = !self.world.is_grasped(self.block)?;
        let truncated = !terminated && episode.steps >= self.config.steps;
        let part = self.world.part_state(self.block)?;
        let mut info = Info::new();
        let error_m = part.pose.translation.distance(target.translation);
        info.insert(key::DISTANCE_M, f64::from(error_m));
        info.insert(key::PHI_ACC, f64::from(phi_acc(previous, now, cost)));
        let placed = episode.placed.clone();
        let sensed = episode.sensed.take();
        let (seed, steps, situation) = (episode.seed, episode.steps, episode.situation);
        if terminated || truncated {
            // Every part of the structure: the one placed and those before it (design §3); the
            // placed ones enter the goal reward through the info.
            let mut velocities = vec![(part.linear_m_s, part.angular_rad_s)];
            let (mut placed_delta_log, mut disturbance_m) = (0.0f32, 0.0f32);
            for (id, start) in &placed {
                let s = self.world.part_state(*id)?;
                placed_delta_log += delta_log(pose_error_sq(
                    &self.part,
                    (s.pose.translation, s.pose.rotation),
                    (start.translation, start.rotation),
                ));
                velocities.push((s.linear_m_s, s.angular_rad_s));
                disturbance_m = disturbance_m.max(s.pose.translation.distance(start.translation));
            }
            info.insert(key::PHI_VEL, f64::from(phi_vel(&velocities, cost)));
            info.insert(key::PLACED_DELTA_LOG_SUM, f64::from(placed_delta_log));
            info.insert(key::PARTS, (1 + placed.len()) as f64);
            info.insert(key::FINAL_ERROR_M, f64::from(error_m));
            let angle = mason_sim::rotation_between(part.pose.rotation, target.rotation);
            info.insert(key::ROTATION_ERROR_DEG, f64::from(angle.to_degrees()));
            if !placed.is_empty() {
                info.insert(key::DISTURBANCE_M, f64::from(disturbance_m));
            }
            if let Some(s) = situation {
                info.insert(key::BESIDE, s.beside as f64);
                info.insert(key::ON, s.on as f64);
                info.insert(key::COURSE, s.course as f64);
                info.insert(key::UPRIGHT, f64::from(u8::from(s.upright)));
                info.insert(key::HEADING_DEG, f64::from(s.heading_deg));
            }
            if let Some(sensed) = &sensed {
                info.insert(key::IN_HAND_ERROR_MM, f64::from(sensed.in_hand_error.0));
                info.insert(key::IN_HAND_ERROR_DEG, f64::from(sensed.in_hand_error.1));
                if !placed.is_empty() {
                    info.insert(key::PLACED_ESTIMATE_ERROR_MM, f64::from(sensed.placed_error_mm));
                }
            }
            self.episode = None;
        }
        self.sense(seed, steps)?;
        let mut sensed = sensed;
        if let (Some(eye), Some(s)) = (&self.eye, sensed.as_mut()) {
            let every = self.config.sensing.as_ref().map_or(0, |c| c.look_every_steps);
            let held = self.world.tcp_state()?.pose * s.tcp_from_part;
            if self.episode.is_some() && every > 0 && steps % every == 0 && s.clear_for_a_look(&self.part, held) {
                eye.look_in_hand(&self.world, seed, self.block, &self.part, s)?;
            }
        }
        let observation = self.observe(target, &placed, sensed.as_ref())?;
        if let Some(episode) = self.episode.as_mut() {
            episode.sensed = sensed;
        }
        let layout = self.goal_layout().expect("placement is goal-conditioned");
        // The reward is the truth's, sensed or not: it teaches, it is not observed.
        let truth = crate::observation::held_9d(part.pose, target);
        let achieved = if self.config.sensing.is_some() { &truth[..] } else { &observation[layout.achieved] };
        let desired = &observation[layout.desired];
        if let Some(phi_f) = self.final_cost(achieved, desired, &info)? {
            info.insert(key::FINAL_COST, f64::from(phi_f));
        }
        let reward = self.goal_reward(achieved, desired, &info)?;
        Ok(Step { observation, reward, terminated, truncated, info })
    }
}

impl Env for Placement {
    /// The scripted reference policy's action ([`Self::scripted_action`]).
    fn expert_action(&self) -> Option<Vec<f32>> {
        self.scripted_action()
    }

    fn observation_space(&self) -> &BoxSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn max_episode_steps(&self) -> usize {
        self.config.steps
    }

    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        Ok(self.start_episode(seed)?)
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        Ok(self.advance(action)?)
    }

    /// The arm, the parts and the target (a ghost of the part), from a camera framing the base and
    /// the target cube.
    fn render(&self, width: u32, height: u32) -> Result<Option<mason_gym::Frame>, EnvError> {
        let half = 0.5 * self.config.cube_edge_m;
        let c = Vector::from(self.config.cube_bottom_centre_m);
        let points =
            [Vector::ZERO, Vector::Z * 0.8, c - Vector::new(half, half, 0.0), c + Vector::new(half, half, 2.0 * half)];
        let ghosts = self.episode.iter().map(|e| Drawn::ghost(self.part.size_m, e.target)).collect();
        crate::render::frame(&self.world, ghosts, &points, width, height)
    }

    /// The fingertip DIGITs' latest RGB frames, when the `tactile` setting is on.
    fn sensor_images(&self) -> Vec<(&'static str, mason_gym::Frame)> {
        let Some(reading) = &self.tactile else { return Vec::new() };
        ["tactile_left", "tactile_right"]
            .into_iter()
            .zip(&reading.frames)
            .map(|(name, f)| {
                (name, mason_gym::Frame { width: f.width as u32, height: f.height as u32, rgb: f.rgb.clone() })
            })
            .collect()
    }

    /// The TCP, the held part and each nearest part's slot, each from the target.
    fn relative_positions(&self) -> Vec<RelativePosition> {
        let layout = self.layout();
        let target = layout.target().start;
        let parts = (0..self.config.nearest_parts).map(|k| layout.slot(k).start + 1);
        [crate::observation::TCP_POSITION.start, layout.held().start]
            .into_iter()
            .chain(parts)
            .map(|point| RelativePosition { point, origin: target, len: 3 })
            .collect()
    }

    /// The nearest-part slots: a flag and a 9-D pose each.
    fn observation_set(&self) -> Option<mason_gym::ObservationSet> {
        (self.config.nearest_parts > 0).then_some(mason_gym::ObservationSet {
            start: self.layout().slot(0).start,
            count: self.config.nearest_parts,
            len: PlacementLayout::SLOT,
        })
    }

    /// The held part's pose (36..45) is the achieved goal, the target pose (the last 9) the desired.
    fn goal_layout(&self) -> Option<GoalLayout> {
        let layout = self.layout();
        Some(GoalLayout {
            achieved: layout.held(),
            desired: layout.target(),
            info_keys: &[key::PHI_ACC, key::PHI_VEL, key::PLACED_DELTA_LOG_SUM, key::PARTS],
        })
    }

    /// `−φ_i / T` with `φ_acc` from `info["phi_acc"]`, and at the episode's end (when the info has
    /// `phi_vel`) `−φ_f` with the part's pose error measured against `desired`.
    fn goal_reward(&self, achieved: &[f32], desired: &[f32], info: &Info) -> Result<f32, EnvError> {
        let phi_acc = info_value(info, key::PHI_ACC)? as f32;
        let intermediate = intermediate_cost(phi_acc, &self.config.cost) / self.config.steps as f32;
        Ok(-intermediate - self.final_cost(achieved, desired, info)?.unwrap_or(0.0))
    }
}

impl Placement {
    /// `φ_f` for the goals, if the info is of an episode's last step.
    fn final_cost(&self, achieved: &[f32], desired: &[f32], info: &Info) -> Result<Option<f32>, EnvError> {
        let (Some(part), Some(target)) = (pose_from_9d(achieved), pose_from_9d(desired)) else {
            return Err(EnvError::InvalidGoal(format!(
                "goals of {} and {} values: expected 9-D poses (position, 6-D rotation)",
                achieved.len(),
                desired.len()
            )));
        };
        let Some(phi_vel) = info.get(key::PHI_VEL) else { return Ok(None) };
        let cost = &self.config.cost;
        let placed_delta_log = info_value(info, key::PLACED_DELTA_LOG_SUM)? as f32;
        let parts = info_value(info, key::PARTS)? as usize;
        let sum = delta_log(pose_error_sq(&self.part, part, target)) + placed_delta_log;
        Ok(Some(final_cost(phi_pose_of_sum(sum, parts, cost), *phi_vel as f32, cost)))
    }
}

/// Observation slots of `place-structure`: every part placed before the target, up to this many.
pub const STRUCTURE_SLOTS: usize = 32;

/// Seeds of the 10,000 training structures (design §3).
pub const TRAIN_STRUCTURES: std::ops::Range<u64> = 0..10_000;

/// Seeds of the 100 evaluation structures, disjoint from the training ones.
pub const EVAL_STRUCTURES: std::ops::Range<u64> = (1 << 32)..(1 << 32) + 100;

#[cfg(test)]
mod tests {
    use super::*;

    /// The example ranges (assets/tasks/place_gnd_uncertain.toml).
    fn uncertain(variant: PlacementVariant) -> PlacementConfig {
        let text = include_str!("../../../assets/tasks/place_gnd_uncertain.toml");
        let mut config: PlacementConfig = toml::from_str(text).unwrap();
        config.variant = variant;
        config
    }

    /// Under uncertainty the part sits off the nominal grasp by what was drawn for the seed, and
    /// the scripted placer, reading the true state, still places it; its error grows with the
    /// servos' delay and noise.
    #[test]
    fn uncertain_episodes_hold_the_part_off_the_nominal_grasp_and_still_place() {
        for variant in [PlacementVariant::Gnd, PlacementVariant::Structure] {
            let mut config = uncertain(variant);
            if variant == PlacementVariant::Structure {
                config.nearest_parts = crate::STRUCTURE_SLOTS;
            }
            let drawn = config.uncertainty.clone();
            let mut env = Placement::new(config).unwrap();
            let mut plain = Placement::new(match variant {
                PlacementVariant::Structure => PlacementConfig::structure(),
                v => PlacementConfig::new(v),
            })
            .unwrap();
            let (mut errors, mut largest_offset) = (Vec::new(), 0.0f32);
            for seed in 0..6 {
                env.reset(seed).unwrap();
                plain.reset(seed).unwrap();
                let grip = |e: &Placement| {
                    let tcp = e.world.tcp_state().unwrap().pose;
                    tcp.inverse() * e.world.part_state(e.block).unwrap().pose
                };
                let (held, nominal) = (grip(&env), grip(&plain));
                let d = held.translation - nominal.translation;
                let draw = drawn.draw(seed, 6);
                // Where the draw put it, to the few tenths of a millimetre the squeeze moves it.
                let expected = draw.grasp.apply(nominal).translation - nominal.translation;
                assert!((d - expected).length() < 0.002, "{variant:?} seed {seed}: {d} against {expected}");
                largest_offset = largest_offset.max(d.length());
                let info = loop {
                    let step = env.step(&env.scripted_action().unwrap()).unwrap();
                    if step.terminated || step.truncated {
                        break step.info;
                    }
                };
                errors.push(info[key::FINAL_ERROR_M]);
            }
            assert!(largest_offset > 0.008, "{variant:?}: the grasp moved at most {largest_offset} m");
            let mean = errors.iter().sum::<f64>() / errors.len() as f64;
            assert!(mean < 0.01, "{variant:?}: the scripted placer's mean error {mean} m: {errors:?}");
        }
    }

    /// With sensed state the observation holds the camera's estimates: the held part within a few
    /// millimetres of the truth where the nominal grasp is centimetres off (looked at again every
    /// 5 steps while clear of the placed parts), and the placed parts as seen. The scripted placer
    /// places from the same estimates, and the episode's end reports the estimators' errors.
    #[test]
    fn sensed_observations_hold_the_cameras_estimates_and_the_scripted_placer_places_from_them() {
        let mut config = uncertain(PlacementVariant::Above);
        (config.placed_parts, config.course_yaws_deg) = (3, vec![0.0, 90.0, 180.0, 270.0]);
        config.sensing = Some(Sensing { scripted: ScriptedReads::Sensed, look_every_steps: 5, ..Sensing::default() });
        let mut env = Placement::new(config).unwrap();
        let layout = env.layout();
        let (mut off_nominal, mut errors, mut worst_in_hand, mut looks) = (0.0f32, Vec::new(), 0.0f64, 0);
        for seed in 0..6 {
            let obs = env.reset(seed).unwrap();
            let tcp = env.world.tcp_state().unwrap().pose;
            let truth = env.world.part_state(env.block).unwrap().pose;
            let (seen, _) = pose_from_9d(&obs[layout.held()]).unwrap();
            let nominal = (tcp * tcp_from_top_grasp()).translation;
            assert!(seen.distance(truth.translation) < 0.004, "seed {seed}: {seen} for {}", truth.translation);
            off_nominal = off_nominal.max(nominal.distance(truth.translation));
            let episode = env.episode.as_ref().unwrap();
            assert_eq!(episode.sensed.as_ref().unwrap().placed.len(), episode.placed.len());
            let info = loop {
                looks = looks.max(env.episode.as_ref().unwrap().sensed.as_ref().unwrap().looks);
                let step = env.step(&env.scripted_action().unwrap()).unwrap();
                if step.terminated || step.truncated {
                    break step.info;
                }
            };
            worst_in_hand = worst_in_hand.max(info[key::IN_HAND_ERROR_MM]);
            assert!(info[key::IN_HAND_ERROR_DEG] < 1.0, "seed {seed}: {info:?}");
            if let Some(placed) = info.get(key::PLACED_ESTIMATE_ERROR_MM) {
                assert!(*placed < 3.0, "seed {seed}: the placed parts given {placed} mm off");
            }
            errors.push(info[key::FINAL_ERROR_M]);
        }
        assert!(off_nominal > 0.008, "the grasps were off by at most {off_nominal} m");
        assert!(looks >= 3, "the camera looked again while the part was clear: {looks} looks at most");
        assert!(worst_in_hand < 4.0, "in hand: {worst_in_hand} mm");
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        assert!(mean < 0.01, "the scripted placer on sensed state: mean {mean} m: {errors:?}");
    }

    #[test]
    fn uncertainty_settings_out_of_range_are_named() {
        let mut config = uncertain(PlacementVariant::Gnd);
        config.uncertainty.part_friction = Some([2.0, 1.0]);
        let err = Placement::new(config).err().unwrap().to_string();
        assert!(err.contains("uncertainty.part_friction"), "{err}");
    }

    #[test]
    fn fingertip_sensors_feel_the_held_part_until_it_is_let_go() {
        let mut config = PlacementConfig::new(PlacementVariant::Gnd);
        let mut tactile = TactileObservation::default();
        tactile.sensor.digit = mason_tactile::DigitConfig::with_size(80, 60);
        config.tactile = Some(tactile);
        let make = || Ok(Box::new(Placement::new(config.clone()).unwrap()) as Box<dyn Env>);
        mason_gym::check_env(&make, 1).unwrap();
        let mut env = Placement::new(config.clone()).unwrap();
        let plain = Placement::new(PlacementConfig::new(PlacementVariant::Gnd)).unwrap();
        assert_eq!(env.observation_space().dim(), plain.observation_space().dim() + 96);
        let touch = |obs: &[f32]| obs[65..65 + 96].iter().copied().fold(0.0f32, f32::max);
        let held = env.reset(0).unwrap();
        assert!(touch(&held) > 0.1, "holding the part presses the gels: {} mm", touch(&held));
        assert_eq!(env.sensor_images().len(), 2);
        let mut open = vec![0.0; 7];
        open[6] = -1.0;
        let mut last = held;
        for _ in 0..10 {
            let step = env.step(&open).unwrap();
            last = step.observation;
            if step.terminated {
                break;
            }
        }
        assert_eq!(touch(&last), 0.0, "the opened gripper still feels the part");
        let bad =
            PlacementConfig { tactile: Some(TactileObservation { grid: [0, 6], ..Default::default() }), ..config };
        assert!(Placement::new(bad).err().unwrap().to_string().contains("tactile.grid"));
    }

    #[test]
    fn structure_sets_are_reproducible_and_disjoint() {
        let e = env(PlacementVariant::Gnd);
        let key = |p: Pose| (p.translation.x.to_bits(), p.translation.y.to_bits());
        let train: std::collections::HashSet<_> = TRAIN_STRUCTURES.map(|s| key(e.target_for_seed(s))).collect();
        assert_eq!(train.len(), 10_000, "training structures are distinct");
        for s in EVAL_STRUCTURES {
            assert!(!train.contains(&key(e.target_for_seed(s))), "evaluation structure {s} is also a training one");
            assert_eq!(key(e.target_for_seed(s)), key(e.target_for_seed(s)));
        }
        assert_eq!(EVAL_STRUCTURES.count(), 100);
    }

    fn env(variant: PlacementVariant) -> Placement {
        Placement::new(PlacementConfig::new(variant)).unwrap()
    }

    #[test]
    fn every_variant_passes_check_env() {
        for variant in [PlacementVariant::Gnd, PlacementVariant::Air, PlacementVariant::Above] {
            let make = || Ok(Box::new(env(variant)) as Box<dyn Env>);
            mason_gym::check_env(&make, 1).unwrap_or_else(|e| panic!("{variant:?}: {e}"));
        }
    }

    /// The paper's starts (section V-B): the part held on the floor (gnd) or 0.30 m above it (air),
    /// 0.5 m from a target on the floor, within the cube's bottom face; Mason's above the target.
    #[test]
    fn the_episode_starts_holding_the_part_half_a_metre_from_its_target() {
        for (variant, bottom_m) in
            [(PlacementVariant::Gnd, Some(0.003)), (PlacementVariant::Air, Some(0.30)), (PlacementVariant::Above, None)]
        {
            let mut e = env(variant);
            for seed in (0..8).chain(EVAL_STRUCTURES.start..EVAL_STRUCTURES.start + 4) {
                let obs = e.reset(seed).unwrap();
                let part = Vector::new(obs[36], obs[37], obs[38]);
                let target_at = 36 + 9 + 10 * 2;
                let target = Vector::new(obs[target_at], obs[target_at + 1], obs[target_at + 2]);
                let d = part.distance(target);
                assert!((d - 0.5).abs() < 0.01, "{variant:?} seed {seed}: {d} m");
                assert!((target.z - 0.10).abs() < 1e-5, "on the ground, standing on edge: {}", target.z);
                assert!((target.x - 0.8).abs() <= 0.3 + 1e-5 && target.y.abs() <= 0.3 + 1e-5);
                let bottom = part.z - 0.10;
                match bottom_m {
                    // The grasp settles by a millimetre or so in the first steps.
                    Some(h) => assert!((bottom - h).abs() < 0.002, "{variant:?} seed {seed}: bottom {bottom} m up"),
                    None => assert!(part.z >= 0.15 && part.z > target.z + 0.15, "{variant:?} seed {seed}: {part:?}"),
                }
            }
        }
    }

    /// Every start's arm configuration is clear of the ground and of itself, by a checker other than
    /// the one that drew it: rapier's contacts, after the start's settling steps.
    #[test]
    fn every_start_is_reachable_and_the_arm_touches_nothing_but_the_part() {
        for variant in [PlacementVariant::Gnd, PlacementVariant::Air] {
            let mut e = env(variant);
            for seed in 0..40 {
                e.reset(seed).unwrap_or_else(|err| panic!("{variant:?} seed {seed}: {err}"));
                let touching = e.world().robot_contacts_except(e.block).unwrap();
                assert!(touching.is_empty(), "{variant:?} seed {seed}: the arm touches {touching:?}");
            }
        }
    }

    #[test]
    fn settings_a_task_cannot_draw_from_are_refused_by_name() {
        for (config, field) in [
            (PlacementConfig { cube_edge_m: -1.0, ..PlacementConfig::new(PlacementVariant::Gnd) }, "cube_edge_m"),
            (PlacementConfig { cube_edge_m: f32::NAN, ..PlacementConfig::new(PlacementVariant::Gnd) }, "cube_edge_m"),
            (
                PlacementConfig { start_height_m: Some(-0.1), ..PlacementConfig::new(PlacementVariant::Air) },
                "start_height_m",
            ),
            (PlacementConfig { start_distance_m: f32::INFINITY, ..PlacementConfig::wall() }, "start_distance_m"),
            (
                PlacementConfig { cube_bottom_centre_m: [0.8, f32::NAN, 0.0], ..PlacementConfig::wall() },
                "cube_bottom_centre_m",
            ),
            (PlacementConfig { steps: 0, ..PlacementConfig::new(PlacementVariant::Gnd) }, "steps"),
            // Found by the hostile settings test: the observation's length overflowed.
            (PlacementConfig { nearest_parts: usize::MAX, ..PlacementConfig::wall() }, "nearest_parts"),
            (PlacementConfig { placed_parts: 1 << 40, ..PlacementConfig::wall() }, "placed_parts"),
            (
                PlacementConfig {
                    cost: CostConfig { alpha_pose: f32::NAN, ..CostConfig::default() },
                    ..PlacementConfig::new(PlacementVariant::Gnd)
                },
                "cost.alpha_pose",
            ),
            (
                PlacementConfig {
                    cost: CostConfig { phi_max_pose: 0.0, ..CostConfig::default() },
                    ..PlacementConfig::new(PlacementVariant::Air)
                },
                "cost.phi_max_pose",
            ),
        ] {
            let err = Placement::new(config).err().expect("refused").to_string();
            assert!(err.contains(field), "{err}");
        }
    }

    #[test]
    fn a_start_distance_shorter_than_the_rise_is_refused() {
        let config = PlacementConfig { start_distance_m: 0.2, ..PlacementConfig::new(PlacementVariant::Air) };
        let err = Placement::new(config).unwrap().reset(0).unwrap_err().to_string();
        assert!(err.contains("start_distance_m"), "{err}");
    }

    #[test]
    fn the_scripted_controller_places_the_part_within_a_millimetre() {
        for variant in [PlacementVariant::Gnd, PlacementVariant::Air, PlacementVariant::Above] {
            let mut e = env(variant);
            e.reset(EVAL_STRUCTURES.start).unwrap();
            let mut final_error = None;
            for _ in 0..100 {
                let step = e.step(&e.scripted_action().unwrap()).unwrap();
                if let Some(err) = step.info.get(crate::info::FINAL_ERROR_M) {
                    final_error = Some(*err);
                    break;
                }
            }
            let err = final_error.unwrap();
            assert!(err < 0.001, "{variant:?}: final error {err} m");
        }
    }

    /// From the floor (gnd) the scripted placer carries the part without swinging it in the
    /// fingers: a jolt at the start once tilted it until a corner caught the ground.
    #[test]
    fn the_scripted_placer_carries_a_part_from_the_floor_without_tilting_it() {
        let mut e = env(PlacementVariant::Gnd);
        for seed in EVAL_STRUCTURES.start..EVAL_STRUCTURES.start + 6 {
            e.reset(seed).unwrap();
            let target = e.target().unwrap();
            let mut tilt = 0.0f32;
            loop {
                let step = e.step(&e.scripted_action().unwrap()).unwrap();
                let part = e.world().part_state(e.block).unwrap().pose;
                tilt = tilt.max((part.rotation * Vector::Z).angle_between(target.rotation * Vector::Z).to_degrees());
                if let Some(err) = step.info.get(crate::info::FINAL_ERROR_M) {
                    assert!(*err < 0.001, "seed {seed}: final error {err} m");
                    break;
                }
            }
            assert!(tilt < 2.0, "seed {seed}: the part tilted {tilt}° in the fingers");
        }
    }

    #[test]
    fn the_ik_seeds_bearing_is_the_wrists_offset_over_its_reach() {
        assert_eq!(TOOL_DOWN_TCP_BEARING_RAD, 0.164f32.atan2(0.430));
    }

    fn wall_env() -> Placement {
        Placement::new(PlacementConfig::wall()).unwrap()
    }

    #[test]
    fn wall_structures_stand_parts_beside_or_under_the_target_and_show_them() {
        let mut e = wall_env();
        let single = env(PlacementVariant::Gnd);
        let mut layouts = std::collections::HashSet::new();
        let mut courses = std::collections::HashSet::new();
        for seed in 0..60 {
            let placed = e.placed_for_seed(seed);
            let target = e.target_for_seed(seed);
            let raised = target.translation.z > 0.15;
            let under = placed.iter().filter(|p| p.translation.z < target.translation.z - 0.1).count();
            layouts.insert((placed.len(), under));
            // The course runs along x or y; every placed part stands turned as the target.
            let course = target.rotation * Vector::X;
            courses.insert((course.x.round() as i32, course.y.round() as i32));
            assert!(course.z.abs() < 1e-5 && (course.x.abs() < 1e-5 || course.y.abs() < 1e-5), "{course:?}");
            // The target's place on the cube is the single-part task's; only its course changes.
            let flat = single.target_for_seed(seed).translation;
            assert_eq!((target.translation.x, target.translation.y), (flat.x, flat.y));
            assert_eq!(raised, under > 0, "seed {seed}: the target is one course up exactly when parts are under it");
            let obs = e.reset(seed).unwrap();
            // Presence flags of the two nearest-part slots, then the poses where they stand.
            assert_eq!(
                (obs[45], obs[55]),
                (f32::from(!placed.is_empty()), f32::from(placed.len() >= 2)),
                "seed {seed}"
            );
            for (k, pose) in placed.iter().enumerate() {
                assert!(pose.rotation.angle_between(target.rotation) < 1e-3);
                let stands = e.world().part_state(e.placed[k]).unwrap().pose;
                assert!(
                    stands.translation.distance(pose.translation) < 1e-3,
                    "seed {seed}: part {k} moved at reset from {pose:?} to {stands:?}; target {target:?}; tcp {:?}",
                    e.world().tcp_state().unwrap().pose
                );
                let course_below = (target.translation.z - pose.translation.z - 0.2).abs() < 1e-4;
                let beside = (target.translation.z - pose.translation.z).abs() < 1e-4;
                assert!(course_below || beside, "seed {seed}: part {k} neither beside nor one course under");
            }
            // The two nearest parts are shown where they stand, nearest first.
            let mut distances: Vec<f32> = placed.iter().map(|p| p.translation.distance(target.translation)).collect();
            distances.sort_by(f32::total_cmp);
            for (slot, distance) in distances.iter().take(2).enumerate() {
                let at = 46 + 10 * slot;
                let shown = Vector::new(obs[at], obs[at + 1], obs[at + 2]);
                assert!(
                    placed.iter().any(|p| p.translation.distance(shown) < 1e-3)
                        && (shown.distance(target.translation) - distance).abs() < 1e-3,
                    "seed {seed}: slot {slot} shows {shown:?}"
                );
            }
        }
        assert!(layouts.len() >= 6, "layouts seen: {layouts:?}");
        assert_eq!(courses.len(), 4, "courses seen: {courses:?}");
    }

    #[test]
    fn relative_positions_are_the_tcp_the_part_and_the_nearest_parts_from_the_target() {
        let mut e = wall_env();
        let seed = (0..100).find(|s| e.placed_for_seed(*s).len() >= 2).expect("a structure with two parts");
        let obs = e.reset(seed).unwrap();
        let target = e.target_for_seed(seed).translation;
        let placed = e.placed_for_seed(seed);
        let relative = e.relative_positions();
        assert_eq!(relative.len(), 4);
        let offsets: Vec<Vector> = relative
            .iter()
            .map(|r| Vector::from_slice(&obs[r.point..r.point + 3]) - Vector::from_slice(&obs[r.origin..r.origin + 3]))
            .collect();
        let tcp = e.world().tcp_state().unwrap().pose.translation;
        let part = e.world().part_state(e.block).unwrap().pose.translation;
        assert!(offsets[0].distance(tcp - target) < 1e-4 && offsets[1].distance(part - target) < 1e-4, "{offsets:?}");
        // The slots show two of the placed parts (nearest first; these two are equally near).
        for offset in &offsets[2..] {
            assert!(placed.iter().any(|p| offset.distance(p.translation - target) < 1e-3), "{offset:?}");
        }
        assert!(offsets[2].distance(offsets[3]) > 0.1 && offsets[2].length() <= offsets[3].length() + 1e-4);
    }

    #[test]
    fn the_scripted_controller_places_into_a_wall_without_disturbing_it() {
        let mut e = wall_env();
        let mut worst = 0.0f64;
        for seed in EVAL_STRUCTURES.start..EVAL_STRUCTURES.start + 6 {
            e.reset(seed).unwrap();
            for _ in 0..100 {
                let step = e.step(&e.scripted_action().unwrap()).unwrap();
                if let Some(err) = step.info.get(crate::info::FINAL_ERROR_M) {
                    assert!(
                        *err < 0.01,
                        "seed {seed}: final error {err} m; target {:?}, placed {:?}, part at {:?}",
                        e.target_for_seed(seed).translation,
                        e.placed_for_seed(seed).iter().map(|p| p.translation).collect::<Vec<_>>(),
                        e.world().part_state(e.block).unwrap().pose.translation
                    );
                    worst = worst.max(step.info.get(crate::info::DISTURBANCE_M).copied().unwrap_or(0.0));
                    break;
                }
            }
        }
        assert!(worst < 0.005, "placed parts moved {worst} m");
    }

    #[test]
    fn the_wall_variant_passes_check_env_and_the_paper_starts_take_placed_parts_too() {
        mason_gym::check_env(&|| Ok(Box::new(wall_env()) as Box<dyn Env>), 1).unwrap();
        for variant in [PlacementVariant::Gnd, PlacementVariant::Air] {
            let config = PlacementConfig { placed_parts: 3, ..PlacementConfig::new(variant) };
            mason_gym::check_env(&|| Ok(Box::new(Placement::new(config.clone()).unwrap()) as Box<dyn Env>), 1)
                .unwrap_or_else(|e| panic!("{variant:?}: {e}"));
        }
    }

    #[test]
    fn opening_the_gripper_terminates_with_the_final_cost() {
        let mut e = env(PlacementVariant::Air);
        e.reset(1).unwrap();
        let held = e.step(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]).unwrap();
        assert!(!held.terminated && !held.truncated);
        let mut open = [0.0f32; 7];
        open[6] = -1.0;
        let mut last = None;
        for _ in 0..10 {
            let step = e.step(&open).unwrap();
            let done = step.terminated;
            last = Some(step);
            if done {
                break;
            }
        }
        let last = last.unwrap();
        assert!(last.terminated, "releasing ends the episode");
        let phi_f = last.info["final_cost"];
        assert!(phi_f > 0.0 && phi_f <= 0.95 + 1e-6, "φ_f {phi_f}");
        assert!(f64::from(-last.reward) >= phi_f, "the last reward includes −φ_f");
        assert!(matches!(e.step(&open), Err(EnvError::NotReset)));
    }
}

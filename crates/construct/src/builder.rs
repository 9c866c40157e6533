//! Running a plan in the simulator: per step, grasp at the station, carry, place, release, retreat.

use std::time::Instant;

use glam::Vec3;
use glamx::Pose3 as Pose;
use mason_model::{PartLibrary, Plan, PlanLimits, RobotDescription, RobotRoles};
use mason_motion::{
    Chain, CollisionChecker, Contact, HeldPart, Kinematics, Obstacle, Planner, Scene, Trajectory, joint_distance,
};
use mason_sim::{PartId, SimConfig, World, rotation_between};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{
    BuildConfig, BuildReport, CameraEstimate, ConstructError, Failure, FinalPose, Placer, PlacerScene, StepReport,
};
use mason_env::clear_for_a_look;
use mason_motion::top_grasps;
use mason_perception::{CloudPoint, PartEstimate, PerceptionError, TopFaceConfig};
use mason_sim::depth_camera::DepthCamera;
use mason_sim::uncertainty::Servo;

/// Seconds a new part rests on the station before the arm comes for it.
const STATION_SETTLE_S: f32 = 0.3;
/// While carrying, the grasp is checked every this many control steps (a quarter second at 20 Hz
/// would miss little; every step costs a contact query).
const GRASP_CHECK_EVERY: usize = 5;
/// A joint this far from the end of its planned motion, rad, means something the planner does not
/// model stopped the arm.
const BLOCKED_RAD: f32 = 0.05;
/// How far the bundled fingers reach below their gel centres (the fingertip frames), at most, m.
const FINGERTIP_BELOW_GEL_M: f32 = 0.02;

/// Where a build is, for pictures and progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuildEvent {
    /// A part has appeared at the station.
    PartAtStation(usize),
    /// The part is held and lifted.
    Grasped(usize),
    /// The part is above its target; the placer takes over.
    AtApproach(usize),
    /// The step is over (successfully or not).
    StepDone(usize),
}

/// The configurations of one step, chosen before anything moves.
struct StepMotion {
    tcp_from_part: Pose,
    pregrasp: Vec<f32>,
    pick: Vec<f32>,
    lift: Vec<f32>,
    approach: Vec<f32>,
}

/// The planning a step took: wall-clock milliseconds and the planner's iterations, summed over
/// its motions.
#[derive(Clone, Copy, Debug, Default)]
struct Planning {
    ms: f64,
    iterations: usize,
}

/// What a step builds: the plan's step `index`, its part type and its target.
struct StepGoal<'p> {
    index: usize,
    type_id: &'p str,
    part_type: &'p mason_model::PartType,
    target: Pose,
}

/// Builds plans in a simulated world: the bundled arm on the origin, a pickup station, and the
/// parts placed so far.
pub struct Builder {
    config: BuildConfig,
    library: PartLibrary,
    kinematics: Kinematics,
    checker: CollisionChecker,
    world: World,
    station: Obstacle,
    reach_m: f32,
    shoulder: Vec3,
    rng: ChaCha8Rng,
    /// Asked before every control step whether to stop, and why ([`Builder::set_stop`]).
    stop: Option<StopFn>,
    /// The reason a build was stopped with, once it was.
    stopped: Option<&'static str>,
    /// The servos of the step under way (`BuildConfig::uncertainty`).
    servo: Option<Servo>,
    /// The cell's depth camera and its pose (`BuildConfig::camera`).
    camera: Option<(DepthCamera, Pose)>,
    /// Parts placed that the camera has yet to see: step, part, target.
    unseen: Vec<(usize, PartId, Pose)>,
    /// Its estimates, by step, for the report.
    seen: Vec<(usize, CameraEstimate)>,
    /// The camera's estimate of the part in the fingers at this step's handover.
    in_hand: Option<CameraEstimate>,
    /// The placed parts as the cell believes them (`BuildConfig::sensed_placer`): the camera's
    /// estimates, or their targets until (or where) it could not see them.
    believed: Vec<(PartId, Pose)>,
}

/// Says whether a build should stop now, and why.
pub type StopFn = Box<dyn Fn() -> Option<&'static str> + Send>;

fn sim(e: mason_sim::SimError) -> Failure {
    Failure::Simulation { message: e.to_string() }
}

impl Builder {
    /// A builder with the bundled robot and part library.
    pub fn new(config: BuildConfig) -> Result<Self, ConstructError> {
        Self::with_library(config, PartLibrary::default())
    }

    /// A builder with the bundled robot and the given part library.
    pub fn with_library(config: BuildConfig, library: PartLibrary) -> Result<Self, ConstructError> {
        config.validate("build settings")?;
        let camera = config
            .camera
            .as_ref()
            .map(|cell| cell.build())
            .transpose()
            .map_err(|e| ConstructError::Config(format!("build settings: camera: {e}")))?;
        let description = RobotDescription::bundled();
        let roles = RobotRoles::default();
        let chain = Chain::from_description(&description, &roles)?;
        if config.home_rad.len() != chain.dof() {
            return Err(ConstructError::Config(format!(
                "build settings: home_rad has {} angles: expected {}",
                config.home_rad.len(),
                chain.dof()
            )));
        }
        // A home outside the limits made every step fail as "no IK solution" (issue 40).
        if let Some((joint, angle)) =
            chain.joints.iter().zip(&config.home_rad).find(|(j, a)| !(j.lower..=j.upper).contains(*a))
        {
            return Err(ConstructError::Config(format!(
                "build settings: home_rad: joint `{}` at {angle} rad: expected {} to {} (the URDF's limits)",
                joint.name, joint.lower, joint.upper
            )));
        }
        let checker = CollisionChecker::new(&chain, config.clearance_m);
        let kinematics = Kinematics::new(chain);
        let mut world = World::with_robot(SimConfig::default(), &description, &roles, Pose::IDENTITY)?;
        let station = config.station.obstacle();
        world.add_obstacle(station.half_extents, station.pose);
        world.set_robot_configuration(&config.home_rad, 0.0)?;
        if let Some(contact) = checker.check(&config.home_rad, &Scene::with_ground(), &[]) {
            return Err(ConstructError::HomeCollides {
                home_rad: config.home_rad.clone(),
                contact: contact.to_string(),
            });
        }
        // The loaded arm's TCP reach, for naming an unreachable pose before any IK: the farthest
        // TCP from the shoulder over many configurations (1.48 m for the bundled UR10 and gripper,
        // past the data sheet's `BUNDLED_REACH_M` by the gripper), measured because any URDF loads.
        let chain = kinematics.chain();
        let shoulder = RobotDescription::bundled_shoulder_m();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let reach_m = (0..4000)
            .map(|_| {
                let q: Vec<f32> = chain.joints.iter().map(|j| rng.random_range(j.lower..=j.upper)).collect();
                chain.forward(&q).translation.distance(shoulder)
            })
            .fold(0.0, f32::max);
        Ok(Self {
            config,
            library,
            kinematics,
            checker,
            world,
            station,
            reach_m,
            shoulder,
            rng,
            stop: None,
            stopped: None,
            servo: None,
            camera,
            unseen: Vec::new(),
            seen: Vec::new(),
            in_hand: None,
            believed: Vec::new(),
        })
    }

    /// Asks `stop` before every control step whether to stop, and why (a server's deadline, a
    /// client that hung up): the build then ends with [`ConstructError::Stopped`] within a control
    /// step.
    pub fn set_stop(&mut self, stop: StopFn) {
        self.stop = Some(stop);
    }

    /// One control step of the world, unless the build is to stop.
    fn step_control(&mut self, arm_rad_s: &[f32], closure: f32) -> Result<(), Failure> {
        if let Some(reason) = self.stopped.or_else(|| self.stop.as_ref().and_then(|stop| stop())) {
            self.stopped = Some(reason);
            return Err(Failure::Simulation { message: format!("stopped ({reason})") });
        }
        match &mut self.servo {
            Some(servo) => {
                let acted = servo.command(arm_rad_s, &self.world.arm_velocity_limits());
                self.world.step_control(&acted, closure).map_err(sim)
            }
            None => self.world.step_control(arm_rad_s, closure).map_err(sim),
        }
    }

    /// The simulated world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The part library used.
    pub fn library(&self) -> &PartLibrary {
        &self.library
    }

    /// Builds `plan` step by step with `placer`; `observe` sees the world at each [`BuildEvent`].
    /// A step that fails is reported and the build goes on with the next; the plan itself must
    /// name known parts at targets that do not overlap (an error names the step otherwise).
    pub fn build(
        &mut self,
        plan: &Plan,
        placer: &mut dyn Placer,
        observe: &mut dyn FnMut(&World, BuildEvent),
    ) -> Result<BuildReport, ConstructError> {
        // Reach is reported per step, not refused for the whole plan.
        let limits = PlanLimits { max_reach_m: f32::INFINITY, ..PlanLimits::default() };
        plan.check(&self.library, &limits, "plan")?;
        let started = Instant::now();
        let sim_start = self.world.time_s();
        let mut steps = Vec::with_capacity(plan.len());
        // The parts in the structure, each with its step (for its pose at the end).
        let mut placed: Vec<(PartId, usize)> = Vec::new();
        let mut discarded = 0;
        self.stopped = None;
        for (i, step) in plan.steps().enumerate() {
            if let Some(reason) = self.stopped {
                return Err(ConstructError::Stopped { reason, steps_done: i - 1 });
            }
            let part_type = self.library.get(step.part).expect("checked").clone();
            let target = Pose::from_parts(step.position_m, step.orientation);
            let step_sim_start = self.world.time_s();
            let before: Vec<Vec3> = placed.iter().map(|(p, _)| self.part_pose(*p).translation).collect();
            let mut planning = Planning::default();
            let goal = StepGoal { index: i, type_id: step.part, part_type: &part_type, target };
            let outcome = self.build_step(&goal, placer, observe, &mut planning);
            let (part, mut failure) = match outcome {
                Ok(part) => (Some(part), None),
                Err((Some(part), failure)) => {
                    // Let go; a part that did not end at its target is cleared off the site so
                    // the station and the structure are free for the next step.
                    let _ = self.hold(self.config.gripper_s, 0.0);
                    let kept = self.within_tolerance(part, target);
                    if !kept {
                        self.discard(part, discarded);
                        discarded += 1;
                    }
                    // Best effort: the open gripper rises clear; if it cannot, the next step's
                    // planner says what is in the way.
                    let _ = self.retreat(&[part]);
                    (kept.then_some(part), Some(failure))
                }
                Err((None, failure)) => (None, Some(failure)),
            };
            if let Some(p) = part {
                placed.push((p, i));
                self.believed.push((p, target));
            }
            if let Err(f) = self.settle(self.config.settle_s) {
                failure.get_or_insert(f);
            }
            let disturbance_mm = placed
                .iter()
                .zip(&before)
                .map(|((p, _), b)| self.part_pose(*p).translation.distance(*b) * 1e3)
                .fold(0.0, f32::max);
            let errors = part.filter(|_| failure.is_none()).map(|p| {
                let pose = self.part_pose(p);
                (
                    pose.translation.distance(target.translation) * 1e3,
                    rotation_between(pose.rotation, target.rotation).to_degrees(),
                )
            });
            let success = failure.is_none()
                && errors.is_some_and(|(mm, deg)| {
                    mm <= self.config.position_tolerance_mm && deg <= self.config.rotation_tolerance_deg
                })
                && disturbance_mm <= self.config.disturbance_tolerance_mm;
            // A part placed without a failure but off its target is debris as well (a policy that
            // let go early, a part that toppled): cleared off the site once measured.
            if let Some(p) = part.filter(|&p| failure.is_none() && !self.within_tolerance(p, target)) {
                self.discard(p, discarded);
                discarded += 1;
                placed.pop();
                self.believed.pop();
            }
            // The camera sees the part once the arm has left it (the next step's move to the
            // pickup, or home at the end): from just above, the gripper hides half its top.
            if self.camera.is_some()
                && let Some(p) = part.filter(|_| failure.is_none())
            {
                self.unseen.push((i, p, target));
            }
            let arm_reset = !success && self.recover_the_arm(&mut planning);
            steps.push(StepReport {
                step: i,
                part: step.part.to_owned(),
                target_m: step.position_m.to_array(),
                success,
                position_error_mm: errors.map(|e| e.0),
                rotation_error_deg: errors.map(|e| e.1),
                disturbance_mm,
                planning_ms: planning.ms,
                planner_iterations: planning.iterations,
                sim_s: (self.world.time_s() - step_sim_start) as f32,
                failure,
                arm_reset,
                final_pose: None,
                camera: None,
                in_hand: self.in_hand.take(),
            });
            observe(&self.world, BuildEvent::StepDone(i));
        }
        if let Some(reason) = self.stopped {
            return Err(ConstructError::Stopped { reason, steps_done: plan.len() - 1 });
        }
        if !self.unseen.is_empty() {
            // Out of the camera's way, then the last parts' estimates.
            let (scene, home) = (self.scene(None, &[]), self.config.home_rad.clone());
            let _ = self.plan_and_move(&home, &scene, None, "return home", &mut Planning::default());
            self.look_at_unseen();
        }
        for (step, estimate) in self.seen.drain(..) {
            steps[step].camera = Some(estimate);
        }
        for &(part, step) in &placed {
            let pose = self.part_pose(part);
            let q = pose.rotation;
            steps[step].final_pose =
                Some(FinalPose { position_m: pose.translation.to_array(), orientation: [q.w, q.x, q.y, q.z] });
        }
        let succeeded = steps.iter().filter(|s| s.success).count();
        let max = |f: fn(&StepReport) -> Option<f32>| steps.iter().filter_map(f).reduce(f32::max);
        Ok(BuildReport {
            plan: if plan.name.is_empty() { "unnamed plan".into() } else { plan.name.clone() },
            placer: placer.name(),
            steps_total: steps.len(),
            steps_succeeded: succeeded,
            success: succeeded == steps.len(),
            max_position_error_mm: max(|s| s.position_error_mm),
            max_rotation_error_deg: max(|s| s.rotation_error_deg),
            sim_s: (self.world.time_s() - sim_start) as f32,
            wall_s: started.elapsed().as_secs_f64(),
            steps,
        })
    }

    /// After a failed step the arm may still be moving (its servos catching up with commands it
    /// could not follow) and may be left where the next step's path cannot start: touching the
    /// ground, a part or itself, or folded where no path is found. Every later step would fail
    /// for that alone. The build stops the arm where it is, as a protective stop would, and moves
    /// it home along a planned path; where none is found, it puts the arm at home, as an
    /// operator would jog it clear (and as the build clears a failed part off the site), unless
    /// home itself is blocked. Returns whether it had to.
    fn recover_the_arm(&mut self, planning: &mut Planning) -> bool {
        let q = self.joints();
        if self.world.set_robot_configuration(&q, 0.0).is_err() {
            return false;
        }
        let scene = self.scene(None, &[]);
        let home = self.config.home_rad.clone();
        if self.plan_and_move(&home, &scene, None, "return home", planning).is_ok() {
            return false;
        }
        self.checker.check(&home, &scene, &[]).is_none() && self.world.set_robot_configuration(&home, 0.0).is_ok()
    }

    /// Estimates the parts placed since the camera last looked, where the arm now stands.
    fn look_at_unseen(&mut self) {
        for (index, part, target) in std::mem::take(&mut self.unseen) {
            let (estimate, pose) = self.estimate_from_camera(part, target, index);
            if let (Some(pose), Some(belief)) = (pose, self.believed.iter_mut().find(|(p, _)| *p == part))
                && estimate.seen_share.is_some_and(|s| s >= mason_env::SEEN_SHARE)
            {
                belief.1 = pose;
            }
            self.seen.push((index, estimate));
        }
    }

    /// The cell camera's estimate of the part placed at step `index`, from its noisy depth, against
    /// the part's true pose (`seen_share` says how much of its top face the arm left in view).
    fn estimate_from_camera(&self, part: PartId, target: Pose, index: usize) -> (CameraEstimate, Option<Pose>) {
        let truth = self.part_pose(part);
        self.camera_estimate(part, index, 0x6361_6d65_7261, |cloud, part_type| {
            let estimate = mason_perception::estimate_top_face(cloud, part_type, target, &TopFaceConfig::default())?;
            Ok((estimate, estimate.pose, truth))
        })
    }

    /// The cell camera's estimate of where the part of step `index` sits in the fingers, around
    /// `tcp_from_expected` (the grasp it should sit at, or the last estimate), against the truth,
    /// both in the TCP's frame; `look` counts the looks of the step (for the noise's seed).
    fn estimate_in_hand(
        &self,
        part: PartId,
        tcp_from_expected: Pose,
        index: usize,
        look: u64,
    ) -> (CameraEstimate, Option<Pose>) {
        let tcp = self.world.tcp_state().map(|s| s.pose).unwrap_or(Pose::IDENTITY);
        let truth = tcp.inverse() * self.part_pose(part);
        self.camera_estimate(part, index, 0x6861_6e64 ^ look.wrapping_mul(0x9e37_79b9_7f4a_7c15), |cloud, part_type| {
            let (estimate, tcp_from_part) =
                mason_perception::estimate_in_hand(cloud, part_type, tcp, tcp_from_expected)?;
            Ok((estimate, tcp_from_part, truth))
        })
    }

    /// A camera estimate of `part`: `fit` takes the noisy cloud (its noise seeded by the build's
    /// seed, the step and `salt`) and gives the estimate with the pose to judge and the truth;
    /// the report's figures and that pose.
    fn camera_estimate(
        &self,
        part: PartId,
        index: usize,
        salt: u64,
        fit: impl Fn(&[CloudPoint], &mason_model::PartType) -> Result<(PartEstimate, Pose, Pose), PerceptionError>,
    ) -> (CameraEstimate, Option<Pose>) {
        let none = |problem: String| {
            (CameraEstimate { error_mm: None, error_deg: None, seen_share: None, problem: Some(problem) }, None)
        };
        let Some((camera, pose)) = &self.camera else { return none("no camera".into()) };
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed.wrapping_add(index as u64) ^ salt);
        let cloud =
            mason_perception::look(camera, *pose, &self.world, &self.config.uncertainty.depth, &mut rng, |_| true);
        let Some(part_type) = self.world.parts().get(part).map(|p| p.part_type.clone()) else {
            return none("no such part".into());
        };
        match fit(&cloud, &part_type) {
            Ok((estimate, judged, truth)) => (
                CameraEstimate {
                    error_mm: Some(judged.translation.distance(truth.translation) * 1e3),
                    error_deg: Some(rotation_between(judged.rotation, truth.rotation).to_degrees()),
                    seen_share: Some(estimate.seen_share),
                    problem: None,
                },
                Some(judged),
            ),
            Err(e) => none(e.to_string()),
        }
    }

    fn within_tolerance(&self, part: PartId, target: Pose) -> bool {
        let pose = self.part_pose(part);
        pose.translation.distance(target.translation) * 1e3 <= self.config.position_tolerance_mm
            && rotation_between(pose.rotation, target.rotation).to_degrees() <= self.config.rotation_tolerance_deg
    }

    /// Moves a failed part to the discard row behind the robot, 2 m away, resting on the ground.
    fn discard(&mut self, part: PartId, slot: usize) {
        let Some(p) = self.world.parts().get(part) else { return };
        let pose = self.part_pose(part);
        let bottom = p.part_type.vertical_extent(pose.rotation).0;
        let at = Vec3::new(-2.0, -1.0 + 0.5 * slot as f32, 0.001 - bottom);
        let _ = self.world.set_part_pose(part, Pose::from_parts(at, pose.rotation));
    }

    fn part_pose(&self, part: PartId) -> Pose {
        self.world.part_state(part).map(|s| s.pose).unwrap_or(Pose::IDENTITY)
    }

    /// One step. On failure, returns the part if it was put into the world (it stays where it is).
    fn build_step(
        &mut self,
        goal: &StepGoal<'_>,
        placer: &mut dyn Placer,
        observe: &mut dyn FnMut(&World, BuildEvent),
        planning: &mut Planning,
    ) -> Result<PartId, (Option<PartId>, Failure)> {
        let StepGoal { index, type_id, part_type, target } = *goal;
        let grasps = top_grasps(part_type, &target, &self.config.grasp)
            .map_err(|reason| (None, Failure::NotGraspable { detail: reason.to_string() }))?;
        // The part appears on the station in its target orientation, resting on the top.
        let bottom = part_type.vertical_extent(target.rotation).0;
        let [sx, sy, sz] = self.config.station.top_centre_m;
        let at_station = Pose::from_parts(Vec3::new(sx, sy, sz - bottom + 0.001), target.rotation);
        let held_extents = part_type.half_extents_m();
        let started = Instant::now();
        let motion = self.choose_motion(&grasps, at_station, target, held_extents);
        planning.ms += started.elapsed().as_secs_f64() * 1e3;
        let motion = motion.map_err(|f| (None, f))?;
        let part = self.world.add_part(type_id, part_type, at_station);
        let fail = |f: Failure| (Some(part), f);
        let uncertain = (!self.config.uncertainty.is_zero()).then(|| {
            self.config.uncertainty.draw(self.config.seed.wrapping_add(index as u64), self.world.arm_joint_count())
        });
        if let Some(draw) = &uncertain {
            draw.apply_to(&mut self.world, part).map_err(|e| fail(sim(e)))?;
            self.servo = draw.servo.clone();
        }
        self.settle(STATION_SETTLE_S).map_err(fail)?;
        observe(&self.world, BuildEvent::PartAtStation(index));

        // To the pregrasp pose around everything, the new part included.
        let scene = self.scene(None, &[]);
        self.plan_and_move(&motion.pregrasp, &scene, None, "move to the pickup", planning).map_err(fail)?;
        self.look_at_unseen();
        // Straight down around the part, close, lift straight up.
        let scene_without_part = self.scene(None, &[part]);
        self.straight_move(&motion.pick, &scene_without_part, 0.0, None, "descent to the part").map_err(fail)?;
        self.hold(self.config.gripper_s, 1.0).map_err(fail)?;
        if !self.world.is_grasped(part).map_err(|e| fail(sim(e)))? {
            return Err(fail(Failure::Slipped { stage: "grasp".into() }));
        }
        let held = HeldPart { half_extents: held_extents, tcp_from_part: motion.tcp_from_part };
        let lifting = Scene { held: None, ..self.scene(None, &[part]) };
        self.straight_move(&motion.lift, &lifting, 1.0, Some(part), "lift").map_err(|f| match f {
            Failure::Dropped { .. } => fail(Failure::Slipped { stage: "lift".into() }),
            f => fail(f),
        })?;
        if let Some(draw) = uncertain.as_ref().filter(|d| !d.grasp.is_zero()) {
            // Lifted clear of the station, the part sits in the fingers off the nominal grasp by
            // what was drawn (as a placement task's episode starts): neither the transport nor the
            // placer is told.
            let tcp = self.world.tcp_state().map_err(|e| fail(sim(e)))?.pose;
            let held_at = tcp * draw.grasp.apply(motion.tcp_from_part);
            self.world.set_part_pose(part, held_at).map_err(|e| fail(sim(e)))?;
            self.hold(self.config.gripper_s, 1.0).map_err(fail)?;
        }
        observe(&self.world, BuildEvent::Grasped(index));
        // Carry it above the target.
        let carrying = self.scene(Some(held), &[part]);
        self.plan_and_move(&motion.approach, &carrying, Some(part), "transport", planning).map_err(fail)?;
        if !self.world.is_grasped(part).map_err(|e| fail(sim(e)))? {
            return Err(fail(Failure::Dropped { stage: "transport".into() }));
        }
        observe(&self.world, BuildEvent::AtApproach(index));
        // Where the camera sees the part in the fingers: the grasp a sensed placer believes.
        let mut tcp_from_held = motion.tcp_from_part;
        if self.camera.is_some() {
            let (estimate, seen) = self.estimate_in_hand(part, motion.tcp_from_part, index, 0);
            tcp_from_held = seen.unwrap_or(tcp_from_held);
            self.in_hand = Some(estimate);
        }
        // The placer lowers it and lets go.
        let dt = self.world.config().control_dt_s;
        let steps = (self.config.place_timeout_s / dt).ceil() as usize;
        placer.begin(&self.world, part, target);
        let placer_error = |e: ConstructError| fail(Failure::Simulation { message: e.to_string() });
        for k in 0..steps {
            let scene = if self.config.sensed_placer {
                let tcp = self.world.tcp_state().map_err(|e| fail(sim(e)))?.pose;
                let held = tcp * tcp_from_held;
                let believed = self.believed.iter().map(|(_, pose)| *pose);
                if k > 0 && k % self.config.look_every_steps == 0 && clear_for_a_look(part_type, held, believed) {
                    let look = (k / self.config.look_every_steps) as u64;
                    tcp_from_held = self.estimate_in_hand(part, tcp_from_held, index, look).1.unwrap_or(tcp_from_held);
                }
                PlacerScene { part_type: part_type.clone(), held: tcp * tcp_from_held, placed: self.believed.clone() }
            } else {
                PlacerScene::truth(&self.world, part).map_err(placer_error)?
            };
            let action = placer.act(&self.world, &scene, target, &self.kinematics).map_err(placer_error)?;
            if action.release {
                break;
            }
            self.step_control(&action.arm_rad_s, 1.0).map_err(fail)?;
        }
        self.hold(self.config.gripper_s, 0.0).map_err(fail)?;
        self.retreat(&[part]).map_err(fail)?;
        Ok(part)
    }

    /// The open gripper straight up by the retreat height, `except` not checked (the part it
    /// just let go of, which its fingers still surround). Where that part slid up between the
    /// fingers (pressed onto what is under it), the gripper rises as much farther, so the
    /// fingertips clear its top as they do from a part held at the grasp's depth.
    fn retreat(&mut self, except: &[PartId]) -> Result<(), Failure> {
        let q = self.joints();
        let tcp = self.kinematics.forward(&q);
        // The highest top among the parts just let go of.
        let top = except
            .iter()
            .filter_map(|&p| {
                let part = self.world.parts().get(p)?;
                let pose = self.part_pose(p);
                Some(pose.translation.z + part.part_type.vertical_extent(pose.rotation).1)
            })
            .fold(f32::NEG_INFINITY, f32::max);
        let slid = (top - tcp.translation.z - self.config.grasp.depth_m).max(0.0);
        // Slips of a millimetre or less are within the fingers' margins.
        let mut extra = if slid > 0.001 { slid } else { 0.0 };
        // A part held turned in the fingers (`uncertainty`) was placed level with the gripper
        // tilted: its lower fingertip then hangs below where the nominal grasp leaves it, so the
        // arm rises until both clear the part's top by twice the planning clearance.
        if !self.config.uncertainty.is_zero()
            && let Ok(tips) = self.world.fingertip_poses()
        {
            let lowest = tips.iter().map(|t| t.translation.z).fold(f32::INFINITY, f32::min);
            let short =
                top + 2.0 * self.config.clearance_m + FINGERTIP_BELOW_GEL_M - (lowest + self.config.retreat_height_m);
            extra = extra.max(short);
        }
        let up = Pose::from_translation(Vec3::Z * (self.config.retreat_height_m + extra)) * tcp;
        let retreat =
            self.kinematics.nearest(&up, &q).ok_or_else(|| Failure::NoIkSolution { pose: "retreat".into() })?;
        let leaving = self.scene(None, except);
        self.straight_move(&retreat, &leaving, 0.0, None, "retreat")
    }

    /// The planning scene: the station and every part in the world at its current pose, except
    /// those in `except`; the ground; optionally a held part.
    fn scene(&self, held: Option<HeldPart>, except: &[PartId]) -> Scene {
        let mut obstacles = vec![self.station.clone()];
        for (i, part) in self.world.parts().iter().enumerate() {
            if except.contains(&i) {
                continue;
            }
            obstacles.push(Obstacle {
                name: format!("part {i}"),
                half_extents: part.part_type.half_extents_m(),
                pose: self.part_pose(i),
            });
        }
        Scene { obstacles, held, ground_z: Some(0.0) }
    }

    fn joints(&self) -> Vec<f32> {
        self.world.joint_state().map(|j| j.arm_rad).unwrap_or_else(|_| self.config.home_rad.clone())
    }

    /// Chooses the grasp and the configurations of a step, nearest the arm's current one, and
    /// tells which pose fails and why if none works.
    fn choose_motion(
        &self,
        grasps: &[Pose; 2],
        at_station: Pose,
        target: Pose,
        held_extents: Vec3,
    ) -> Result<StepMotion, Failure> {
        let raise = |pose: Pose, h: f32| Pose::from_translation(Vec3::Z * h) * pose;
        let current = self.joints();
        // The station part is an obstacle for the pregrasp, not for the pick itself.
        let mut station_scene = self.scene(None, &[]);
        station_scene.obstacles.push(Obstacle {
            name: "the new part".into(),
            half_extents: held_extents,
            pose: at_station,
        });
        let new_part = station_scene.obstacles.len() - 1;
        let target_scene = self.scene(None, &[]);
        let mut first_failure = None;
        let mut best: Option<(f32, StepMotion)> = None;
        for part_from_tcp in grasps {
            let tcp_from_part = part_from_tcp.inverse();
            let held = HeldPart { half_extents: held_extents, tcp_from_part };
            let carry_scene = Scene { held: Some(held), ..target_scene.clone() };
            let pick_tcp = at_station * *part_from_tcp;
            let place_tcp = target * *part_from_tcp;
            let attempt = (|| {
                let distance_m = place_tcp.translation.distance(self.shoulder);
                if distance_m > self.reach_m {
                    return Err(Failure::Unreachable { pose: "place".into(), distance_m, reach_m: self.reach_m });
                }
                let pick = self.solve("pickup", &pick_tcp, &current, &station_scene, &[new_part])?;
                let pregrasp = self.solve(
                    "pregrasp",
                    &raise(pick_tcp, self.config.pregrasp_height_m),
                    &pick,
                    &station_scene,
                    &[],
                )?;
                let lift = self.solve(
                    "lift",
                    &raise(pick_tcp, self.config.lift_height_m),
                    &pick,
                    &station_scene,
                    &[new_part],
                )?;
                let above = self.clear_height(target, held_extents) + self.config.approach_height_m;
                let approach = self.solve("approach", &raise(place_tcp, above), &lift, &carry_scene, &[])?;
                // At the target itself the part touches its neighbours: check the arm alone.
                self.solve("place", &place_tcp, &approach, &target_scene, &[])?;
                let cost = joint_distance(&current, &pregrasp) + joint_distance(&lift, &approach);
                Ok::<_, Failure>((cost, StepMotion { tcp_from_part, pregrasp, pick, lift, approach }))
            })();
            match attempt {
                Ok((cost, motion)) if best.as_ref().is_none_or(|(c, _)| cost < *c) => best = Some((cost, motion)),
                Ok(_) => {}
                Err(f) => {
                    first_failure.get_or_insert(f);
                }
            }
        }
        best.map(|(_, m)| m).ok_or_else(|| first_failure.expect("two grasps were tried"))
    }

    /// How far a part must rise above its target to clear the parts beside it
    /// ([`mason_motion::clear_height`], every part in the world, the planning clearance and 1 cm).
    fn clear_height(&self, target: Pose, half_extents: Vec3) -> f32 {
        let others =
            self.world.parts().iter().enumerate().map(|(i, part)| (self.part_pose(i), part.part_type.half_extents_m()));
        mason_motion::clear_height(target, half_extents, others, self.config.clearance_m + 0.01)
    }

    /// The collision-free IK solution for `tcp` nearest `near`, or why there is none.
    fn solve(
        &self,
        name: &str,
        tcp: &Pose,
        near: &[f32],
        scene: &Scene,
        ignore: &[usize],
    ) -> Result<Vec<f32>, Failure> {
        let distance_m = tcp.translation.distance(self.shoulder);
        if distance_m > self.reach_m {
            return Err(Failure::Unreachable { pose: name.into(), distance_m, reach_m: self.reach_m });
        }
        let mut solutions = Vec::with_capacity(8);
        self.kinematics.solve_all_near(tcp, near, &mut solutions);
        let mut candidates: Vec<Vec<f32>> = solutions.iter().map(|s| s.to_vec()).collect();
        if candidates.is_empty() {
            return Err(Failure::NoIkSolution { pose: name.into() });
        }
        candidates.sort_by(|a, b| joint_distance(a, near).total_cmp(&joint_distance(b, near)));
        let mut contact: Option<Contact> = None;
        for q in candidates {
            match self.checker.check(&q, scene, ignore) {
                None => return Ok(q),
                Some(c) => {
                    contact.get_or_insert(c);
                }
            }
        }
        Err(Failure::Collision { pose: name.into(), contact: contact.expect("at least one candidate") })
    }

    /// Plans from the current configuration to `goal` and follows the path, the gripper closed
    /// on `held_part` if there is one (and open otherwise).
    fn plan_and_move(
        &mut self,
        goal: &[f32],
        scene: &Scene,
        held_part: Option<PartId>,
        stage: &str,
        planning: &mut Planning,
    ) -> Result<(), Failure> {
        let start = self.joints();
        // Straight there if free; else up, across and down; else search.
        let planner = Planner::new(&self.checker, self.config.planner.clone())
            .with_paths_over(&self.kinematics, &[0.1, 0.25, 0.4]);
        let path = match planner.plan(&start, goal, scene, &[], self.rng.random()) {
            Ok(p) => p,
            Err(error) => return Err(Failure::NoPath { stage: stage.into(), error }),
        };
        planning.ms += path.planning_ms;
        planning.iterations += path.iterations;
        let closure = if held_part.is_some() { 1.0 } else { 0.0 };
        self.follow(&path.waypoints, closure, held_part, stage)
    }

    /// A straight joint-space move (short Cartesian moves stay within millimetres of the line),
    /// collision-checked first.
    fn straight_move(
        &mut self,
        goal: &[f32],
        scene: &Scene,
        closure: f32,
        held_part: Option<PartId>,
        stage: &str,
    ) -> Result<(), Failure> {
        let start = self.joints();
        if let Some((_, contact)) =
            self.checker.check_segment(&start, goal, self.config.planner.resolution_rad, scene, &[])
        {
            return Err(Failure::Collision { pose: stage.into(), contact });
        }
        self.follow(&[start, goal.to_vec()], closure, held_part, stage)
    }

    /// Follows waypoints timed under the limits, through the velocity servos: each control step
    /// commands the velocity that reaches the next reference sample.
    fn follow(
        &mut self,
        waypoints: &[Vec<f32>],
        closure: f32,
        held_part: Option<PartId>,
        stage: &str,
    ) -> Result<(), Failure> {
        let velocity: Vec<f32> =
            self.kinematics.chain().velocity_limits().iter().map(|v| v * self.config.speed_scale).collect();
        let acceleration = vec![self.config.acceleration_rad_s2; velocity.len()];
        let trajectory = Trajectory::new(waypoints, &velocity, &acceleration);
        let dt = self.world.config().control_dt_s;
        let steps = (trajectory.duration_s() / f64::from(dt)).ceil() as usize + 10;
        // Under servo uncertainty (a step of delay, other gains) the deadbeat law below would
        // ring: it tracks the reference's own velocity plus a quarter of the error a step, which
        // a step of delay leaves critically damped (error e' = e − e_prev / 4: a double root at ½).
        let uncertain_servos = self.servo.is_some();
        for k in 0..steps {
            let (reference, _) = trajectory.sample((k + 1) as f64 * f64::from(dt));
            let q = self.joints();
            let command: Vec<f32> = if uncertain_servos {
                let (now, _) = trajectory.sample(k as f64 * f64::from(dt));
                reference.iter().zip(&now).zip(&q).map(|((r, n), q)| (r - n) / dt + 0.25 * (n - q) / dt).collect()
            } else {
                reference.iter().zip(&q).map(|(r, q)| (r - q) / dt).collect()
            };
            self.step_control(&command, closure)?;
            if let Some(part) = held_part
                && k % GRASP_CHECK_EVERY == GRASP_CHECK_EVERY - 1
                && !self.world.is_grasped(part).map_err(sim)?
            {
                return Err(Failure::Dropped { stage: stage.into() });
            }
        }
        // Something the planner does not model (a finger, a part that moved) can stop the arm.
        let goal = waypoints.last().map(Vec::as_slice).unwrap_or_default();
        let off = self.joints().iter().zip(goal).map(|(q, g)| (q - g).abs()).fold(0.0, f32::max);
        if off > BLOCKED_RAD {
            return Err(Failure::Simulation {
                message: format!("the arm stopped {off:.3} rad short of the {stage} goal (blocked?)"),
            });
        }
        Ok(())
    }

    /// Holds the arm still for `seconds` with the gripper at `closure`.
    fn hold(&mut self, seconds: f32, closure: f32) -> Result<(), Failure> {
        let dt = self.world.config().control_dt_s;
        let n = self.kinematics.chain().dof();
        for _ in 0..(seconds / dt).ceil() as usize {
            self.step_control(&vec![0.0; n], closure)?;
        }
        Ok(())
    }

    /// Lets the world run with the arm holding still and the gripper as it is.
    fn settle(&mut self, seconds: f32) -> Result<(), Failure> {
        let closure = if self.world.joint_state().map(|j| j.gripper_rad > 0.02).unwrap_or(false) { 1.0 } else { 0.0 };
        self.hold(seconds, closure)
    }
}

#[cfg(test)]
mod shoulder_tests {
    use super::*;

    #[test]
    fn the_shoulder_from_the_urdf_is_the_kinematic_chains_first_frame() {
        let chain = Chain::from_description(&RobotDescription::bundled(), &RobotRoles::default()).unwrap();
        assert_eq!(chain.frames(&vec![0.0; chain.dof()])[1].translation, RobotDescription::bundled_shoulder_m());
    }
}

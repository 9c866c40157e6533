use std::f32::consts::{PI, TAU};

use mason_model::{PartLibrary, PartType, Plan, RobotDescription, RobotRoles};
use rapier3d::prelude::*;
use serde::Serialize;

use crate::robot::{AttachedFrame, RobotRig};
use crate::{SimConfig, SimError, Snapshot};

/// The inverse kinematics stops once an iteration moves the joints less than this, rad.
const IK_CONVERGED_STEP_RAD: f32 = 1e-7;
/// A solution must put the TCP within this of the goal, m ...
const IK_POSITION_TOLERANCE_M: f32 = 1e-4;
/// ... and turned within this, rad.
const IK_ROTATION_TOLERANCE_RAD: f32 = 1e-3;

/// Index of a part in the world, in the order parts were added.
pub type PartId = usize;

/// The normal force below which a pad does not count as touching a part, N.
pub const GRASP_CONTACT_THRESHOLD_N: f32 = 1.0;

/// A part in the world.
#[derive(Clone, Debug)]
pub struct Part {
    /// Part type id.
    pub type_id: String,
    /// Geometry and mass.
    pub part_type: PartType,
    pub(crate) body: RigidBodyHandle,
    pub(crate) collider: ColliderHandle,
}

/// Pose and velocity of a body.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BodyState {
    /// World pose.
    #[serde(with = "crate::pose_serde")]
    pub pose: Pose,
    /// Linear velocity, m/s.
    pub linear_m_s: Vector,
    /// Angular velocity, rad/s.
    pub angular_rad_s: Vector,
}

/// Joint state of the arm (action order) and the gripper driver.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointState {
    /// Arm joint angles, rad.
    pub arm_rad: Vec<f32>,
    /// Arm joint velocities, rad/s.
    pub arm_rad_s: Vec<f32>,
    /// Gripper driver angle, rad.
    pub gripper_rad: f32,
    /// Gripper driver velocity, rad/s.
    pub gripper_rad_s: f32,
}

/// What a collider belongs to, for renderers and reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    /// The ground plane.
    Ground,
    /// A robot link (index into the URDF-ordered link list).
    Robot(usize),
    /// A part.
    Part(PartId),
    /// A fixed obstacle (a pickup station, a table), in the order added.
    Obstacle(usize),
}

/// A rapier world holding the ground, optionally the robot, and parts.
///
/// Time advances in control steps ([`World::step_control`]) of several physics steps each.
pub struct World {
    pub(crate) config: SimConfig,
    pub(crate) physics: PhysicsWorld,
    pub(crate) robot: Option<RobotRig>,
    pub(crate) parts: Vec<Part>,
    pub(crate) ground: ColliderHandle,
    pub(crate) obstacles: Vec<ColliderHandle>,
    pub(crate) step: u64,
}

impl World {
    /// A world with the ground only.
    pub fn new(config: SimConfig) -> Result<Self, SimError> {
        check_config(&config)?;
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::from(config.gravity_m_s2);
        let p = &mut physics.integration_parameters;
        p.dt = config.physics_dt_s;
        p.num_solver_iterations = config.solver_substeps;
        p.num_internal_pgs_iterations = config.solver_iterations;
        p.contact_softness = SpringCoefficients::new(config.contact_natural_frequency_hz, config.contact_damping_ratio);
        p.static_contact_softness =
            SpringCoefficients::new(2.0 * config.contact_natural_frequency_hz, config.contact_damping_ratio);
        // Recycled contacts keep stale normals and produce phantom forces on a held part.
        p.contact_recycling = false;
        let ground_body = physics.bodies.insert(RigidBodyBuilder::fixed());
        let ground = physics.colliders.insert_with_parent(
            ColliderBuilder::cuboid(50.0, 50.0, 0.5)
                .translation(Vector::new(0.0, 0.0, -0.5))
                .friction(config.ground_friction),
            ground_body,
            &mut physics.bodies,
        );
        Ok(Self { config, physics, robot: None, parts: Vec::new(), ground, obstacles: Vec::new(), step: 0 })
    }

    /// A world with the robot at `world_from_base` in its configuration of all-zero joints, gripper open.
    pub fn with_robot(
        config: SimConfig,
        description: &RobotDescription,
        roles: &RobotRoles,
        world_from_base: Pose,
    ) -> Result<Self, SimError> {
        let mut world = Self::new(config)?;
        let p = &mut world.physics;
        let rig = RobotRig::insert(
            description,
            roles,
            world_from_base,
            &world.config,
            &mut p.bodies,
            &mut p.colliders,
            &mut p.multibody_joints,
        )?;
        world.robot = Some(rig);
        let zeros = vec![0.0; world.arm_joint_count()];
        world.set_robot_configuration(&zeros, 0.0)?;
        Ok(world)
    }

    /// Adds every step of a plan as a part resting at its target (checked against `library`).
    pub fn add_plan(&mut self, plan: &Plan, library: &PartLibrary) -> Result<Vec<PartId>, SimError> {
        plan.steps()
            .enumerate()
            .map(|(i, step)| {
                let part = library.get(step.part).ok_or_else(|| SimError::InvalidCommand {
                    field: "plan",
                    problem: format!("step {i}: unknown part type `{}`", step.part),
                })?;
                Ok(self.add_part(step.part, part, Pose::from_parts(step.position_m, step.orientation)))
            })
            .collect()
    }

    /// Adds a free part at a pose, at rest.
    pub fn add_part(&mut self, type_id: &str, part_type: &PartType, pose: Pose) -> PartId {
        let p = &mut self.physics;
        let body = p.bodies.insert(RigidBodyBuilder::dynamic().pose(pose).can_sleep(self.config.sleeping));
        let h = part_type.half_extents_m();
        let collider = p.colliders.insert_with_parent(
            ColliderBuilder::cuboid(h.x, h.y, h.z).density(part_type.density_kg_m3).friction(part_type.friction),
            body,
            &mut p.bodies,
        );
        self.parts.push(Part { type_id: type_id.to_owned(), part_type: part_type.clone(), body, collider });
        self.parts.len() - 1
    }

    /// Adds a fixed box (half extents in m) at a pose, with the ground's friction; returns its index.
    /// Snapshots taken before do not hold it: restoring one removes it from the physics.
    pub fn add_obstacle(&mut self, half_extents_m: Vector, pose: Pose) -> usize {
        let h = half_extents_m;
        let collider = self
            .physics
            .colliders
            .insert(ColliderBuilder::cuboid(h.x, h.y, h.z).position(pose).friction(self.config.ground_friction));
        self.obstacles.push(collider);
        self.obstacles.len() - 1
    }

    /// The settings this world runs with.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Physics steps taken since the world was built.
    pub fn physics_steps(&self) -> u64 {
        self.step
    }

    /// Simulated time in seconds.
    pub fn time_s(&self) -> f64 {
        self.step as f64 * f64::from(self.config.physics_dt_s)
    }

    /// The parts, in the order they were added.
    pub fn parts(&self) -> &[Part] {
        &self.parts
    }

    /// Whether the world has a robot.
    pub fn has_robot(&self) -> bool {
        self.robot.is_some()
    }

    fn rig(&self) -> Result<&RobotRig, SimError> {
        self.robot.as_ref().ok_or(SimError::NoRobot)
    }

    /// Number of arm joints (the length of a velocity command); 0 without a robot.
    pub fn arm_joint_count(&self) -> usize {
        self.robot.as_ref().map_or(0, |r| r.arm.len())
    }

    /// Arm joint names in action order.
    pub fn arm_joint_names(&self) -> Vec<&str> {
        self.robot.as_ref().map_or(Vec::new(), |r| r.arm.iter().map(|j| j.name.as_str()).collect())
    }

    /// Velocity limits of the arm joints, rad/s.
    pub fn arm_velocity_limits(&self) -> Vec<f32> {
        self.robot.as_ref().map_or(Vec::new(), |r| r.arm.iter().map(|j| j.limits.velocity).collect())
    }

    /// Teleports the robot to joint angles (rad, action order) and a gripper closure in [0, 1],
    /// at rest.
    pub fn set_robot_configuration(&mut self, arm_rad: &[f32], closure: f32) -> Result<(), SimError> {
        let n = self.arm_joint_count();
        let rig = self.robot.as_mut().ok_or(SimError::NoRobot)?;
        check_vector("arm_rad", arm_rad, n)?;
        if !closure.is_finite() {
            return Err(SimError::InvalidCommand {
                field: "closure",
                problem: format!("{closure}: expected a number in [0, 1]"),
            });
        }
        rig.set_configuration(arm_rad, closure, &mut self.physics.bodies, &mut self.physics.multibody_joints);
        Ok(())
    }

    /// Arm joint angles (action order, rad) that put the TCP at `world_from_tcp`, found by damped
    /// least squares on the multibody starting from `seed_rad`; the world is not changed.
    /// Fails unless the result is within 0.1 mm and 1 mrad of the target.
    pub fn inverse_kinematics(&self, world_from_tcp: &Pose, seed_rad: &[f32]) -> Result<Vec<f32>, SimError> {
        self.solve_ik(IkGoal::Pose(*world_from_tcp), seed_rad)
    }

    /// Arm joint angles that put the TCP's origin at `point`, whatever the orientation (the one
    /// nearest the seed's); otherwise as [`World::inverse_kinematics`].
    pub fn inverse_kinematics_position(&self, point: Vector, seed_rad: &[f32]) -> Result<Vec<f32>, SimError> {
        self.solve_ik(IkGoal::Position(point), seed_rad)
    }

    fn solve_ik(&self, goal: IkGoal, seed_rad: &[f32]) -> Result<Vec<f32>, SimError> {
        let rig = self.rig()?;
        check_vector("seed_rad", seed_rad, rig.arm.len())?;
        let mb = &self.physics.multibody_joints[rig.multibody];
        let bodies = &self.physics.bodies;
        let tcp_link = self.physics.multibody_joints.rigid_body_link(rig.tcp.body).ok_or(SimError::NoRobot)?.id;
        let body_from_tcp = rig.tcp.body_from_frame;
        let mut disp = DVector::zeros(mb.ndofs());
        for (j, seed) in rig.arm.iter().zip(seed_rad) {
            disp[mb.link(j.link_id).expect("arm link").assembly_id()] = seed - RobotRig::angle(mb, j.link_id);
        }
        let arm_links: Vec<usize> = rig.arm.iter().map(|j| j.link_id).collect();
        // One damped least-squares iteration per call, with each step capped (a trust region):
        // uncapped steps jump to far-away branches, e.g. elbow below the ground.
        let options = InverseKinematicsOption {
            damping: 1e-2,
            max_iters: 1,
            epsilon_linear: 1e-6,
            epsilon_angular: 1e-6,
            constrained_axes: match goal {
                IkGoal::Pose(_) => JointAxesMask::all(),
                IkGoal::Position(_) => JointAxesMask::LIN_AXES,
            },
        };
        // The body pose that puts the TCP at the goal; for a position goal, at the TCP's current
        // orientation (re-read every iteration, so the solution converges on the point).
        let body_target = |current_body: Pose| match goal {
            IkGoal::Pose(tcp) => tcp * body_from_tcp.inverse(),
            IkGoal::Position(p) => {
                let tcp_rotation = current_body.rotation * body_from_tcp.rotation;
                Pose::from_parts(p, tcp_rotation) * body_from_tcp.inverse()
            }
        };
        const MAX_STEP_RAD: f32 = 0.1;
        let mut target = body_target(mb.forward_kinematics_single_link(bodies, tcp_link, Some(disp.as_slice()), None));
        for _ in 0..300 {
            let current = mb.forward_kinematics_single_link(bodies, tcp_link, Some(disp.as_slice()), None);
            if matches!(goal, IkGoal::Position(_)) {
                target = body_target(current);
            }
            // rapier measures the rotation error as the angle of `target · current⁻¹` read from the
            // quaternion; with the two quaternions in opposite hemispheres that angle is near 2π and
            // the solver turns the wrist the long way round. Keep them in one hemisphere.
            if current.rotation.dot(target.rotation) < 0.0 {
                target.rotation = -target.rotation;
            }
            let before = disp.clone();
            mb.inverse_kinematics(bodies, tcp_link, &options, &target, |l| arm_links.contains(&l.link_id()), &mut disp);
            let step = (&disp - &before).norm();
            if step > MAX_STEP_RAD {
                disp = &before + (&disp - &before) * (MAX_STEP_RAD / step);
            }
            if step < IK_CONVERGED_STEP_RAD {
                break;
            }
        }
        let reached = mb.forward_kinematics_single_link(bodies, tcp_link, Some(disp.as_slice()), None);
        let target = body_target(reached);
        let reached_tcp = reached * body_from_tcp;
        let target_tcp = target * body_from_tcp;
        let position_error_m = reached_tcp.translation.distance(target_tcp.translation);
        let rotation_error_rad = rotation_between(reached.rotation, target.rotation);
        if !(position_error_m <= IK_POSITION_TOLERANCE_M && rotation_error_rad <= IK_ROTATION_TOLERANCE_RAD) {
            return Err(SimError::IkNotConverged { position_error_m, rotation_error_rad });
        }
        // Report each angle as the equivalent (mod 2π) nearest the seed, and within the limits.
        let mut solution = Vec::with_capacity(rig.arm.len());
        for (j, seed) in rig.arm.iter().zip(seed_rad) {
            let q = RobotRig::angle(mb, j.link_id) + disp[mb.link(j.link_id).expect("arm link").assembly_id()];
            let q = seed + (q - seed + PI).rem_euclid(TAU) - PI;
            if q < j.limits.lower || q > j.limits.upper {
                return Err(SimError::IkOutOfLimits { joint: j.name.clone(), angle_rad: q });
            }
            solution.push(q);
        }
        Ok(solution)
    }

    /// Teleports a part to a pose, at rest, and wakes it.
    pub fn set_part_pose(&mut self, part: PartId, pose: Pose) -> Result<(), SimError> {
        let body = self.parts.get(part).ok_or(SimError::NoPart(part))?.body;
        let rb = &mut self.physics.bodies[body];
        rb.set_position(pose, true);
        rb.set_linvel(Vector::ZERO, true);
        rb.set_angvel(AngVector::ZERO, true);
        Ok(())
    }

    /// Gives a part `mass_scale` times its type's mass (its density scaled, the inertia with it)
    /// and, if given, another friction coefficient; from the next physics step on.
    pub fn set_part_physics(&mut self, part: PartId, mass_scale: f32, friction: Option<f32>) -> Result<(), SimError> {
        let p = self.parts.get(part).ok_or(SimError::NoPart(part))?;
        if !(mass_scale.is_finite() && mass_scale > 0.0) {
            return Err(SimError::InvalidCommand {
                field: "mass_scale",
                problem: format!("{mass_scale}: expected > 0"),
            });
        }
        let density = p.part_type.density_kg_m3 * mass_scale;
        let collider = &mut self.physics.colliders[p.collider];
        collider.set_density(density);
        if let Some(f) = friction {
            collider.set_friction(f);
        }
        self.physics.bodies[p.body].wake_up(true);
        Ok(())
    }

    /// Sets the finger pads' friction coefficient (`SimConfig::pad_friction` at the start).
    pub fn set_pad_friction(&mut self, friction: f32) -> Result<(), SimError> {
        let rig = self.robot.as_ref().ok_or(SimError::NoRobot)?;
        for pad in rig.pads.iter().flatten() {
            self.physics.colliders[*pad].set_friction(friction);
        }
        Ok(())
    }

    /// Runs one control step: arm joint velocity targets (rad/s, clipped to the joint limits) and a
    /// gripper closure in [0, 1] (1 = closed), held for `control_dt_s`.
    pub fn step_control(&mut self, arm_rad_s: &[f32], gripper_closure: f32) -> Result<(), SimError> {
        if let Some(rig) = &mut self.robot {
            check_vector("arm_rad_s", arm_rad_s, rig.arm.len())?;
            if !gripper_closure.is_finite() {
                return Err(SimError::InvalidCommand {
                    field: "gripper",
                    problem: format!("{gripper_closure}: expected a closure in [0, 1]"),
                });
            }
            for (j, v) in rig.arm.iter_mut().zip(arm_rad_s) {
                j.command_rad_s = v.clamp(-j.limits.velocity, j.limits.velocity);
            }
            rig.gripper_target = gripper_closure.clamp(0.0, 1.0);
        } else if !arm_rad_s.is_empty() {
            return Err(SimError::NoRobot);
        }
        for _ in 0..self.config.substeps_per_control() {
            self.step_physics()?;
        }
        Ok(())
    }

    /// Simulates `seconds` with the current commands held.
    pub fn run_for(&mut self, seconds: f32) -> Result<(), SimError> {
        let steps = (seconds / self.config.physics_dt_s).round() as u64;
        for _ in 0..steps {
            self.step_physics()?;
        }
        Ok(())
    }

    /// One physics step, then the divergence check.
    pub fn step_physics(&mut self) -> Result<(), SimError> {
        if let Some(rig) = &mut self.robot {
            rig.drive(&mut self.physics.multibody_joints, &self.config);
        }
        self.physics.step();
        self.step += 1;
        self.check_divergence()
    }

    fn check_divergence(&self) -> Result<(), SimError> {
        let d = &self.config.divergence;
        let check = |body: RigidBodyHandle, name: &dyn Fn() -> String| -> Result<(), SimError> {
            let rb = &self.physics.bodies[body];
            let fail = |what: String| Err(SimError::Diverged { step: self.step, body: name(), what });
            let (p, v, w) = (rb.translation(), rb.linvel(), rb.angvel());
            if !(p.is_finite() && v.is_finite() && w.is_finite() && rb.rotation().is_finite()) {
                return fail(format!("non-finite state (position {p}, velocity {v}, angular velocity {w})"));
            }
            if p.length() > d.max_distance_m {
                return fail(format!("{:.1} m from the origin (bound {} m)", p.length(), d.max_distance_m));
            }
            if v.length() > d.max_linear_speed_m_s {
                return fail(format!("linear speed {:.1} m/s (bound {} m/s)", v.length(), d.max_linear_speed_m_s));
            }
            if w.length() > d.max_angular_speed_rad_s {
                return fail(format!(
                    "angular speed {:.1} rad/s (bound {} rad/s)",
                    w.length(),
                    d.max_angular_speed_rad_s
                ));
            }
            Ok(())
        };
        for (i, part) in self.parts.iter().enumerate() {
            check(part.body, &|| format!("part {i} ({})", part.type_id))?;
        }
        if let Some(rig) = &self.robot {
            for (body, name) in &rig.links {
                check(*body, &|| format!("link {name}"))?;
            }
        }
        Ok(())
    }

    /// Pose and velocity of a part.
    pub fn part_state(&self, part: PartId) -> Result<BodyState, SimError> {
        let body = self.parts.get(part).ok_or(SimError::NoPart(part))?.body;
        Ok(body_state(&self.physics.bodies[body]))
    }

    /// Whether every part sleeps (rapier's sleeping, `SimConfig::sleeping`): nothing moves them
    /// until something awake touches them, so a world of parts alone has come to rest for good.
    pub fn parts_asleep(&self) -> bool {
        self.parts.iter().all(|p| self.physics.bodies[p.body].is_sleeping())
    }

    /// Poses and velocities of all parts.
    pub fn part_states(&self) -> Vec<BodyState> {
        self.parts.iter().map(|p| body_state(&self.physics.bodies[p.body])).collect()
    }

    /// Arm and gripper joint positions and velocities.
    pub fn joint_state(&self) -> Result<JointState, SimError> {
        let rig = self.rig()?;
        let mb = &self.physics.multibody_joints[rig.multibody];
        Ok(JointState {
            arm_rad: rig.arm.iter().map(|j| RobotRig::angle(mb, j.link_id)).collect(),
            arm_rad_s: rig.arm.iter().map(|j| RobotRig::rate(mb, j.link_id)).collect(),
            gripper_rad: RobotRig::angle(mb, rig.gripper.link_id),
            gripper_rad_s: RobotRig::rate(mb, rig.gripper.link_id),
        })
    }

    /// The arm joints' position references the servos track, rad.
    pub fn servo_references(&self) -> Result<Vec<f32>, SimError> {
        Ok(self.rig()?.arm.iter().map(|j| j.reference_rad).collect())
    }

    fn frame_state(&self, frame: AttachedFrame) -> BodyState {
        let rb = &self.physics.bodies[frame.body];
        let pose = *rb.position() * frame.body_from_frame;
        BodyState { pose, linear_m_s: rb.velocity_at_point(pose.translation), angular_rad_s: rb.angvel() }
    }

    /// Tool centre point pose and velocity (`world_from_tcp`).
    pub fn tcp_state(&self) -> Result<BodyState, SimError> {
        Ok(self.frame_state(self.rig()?.tcp))
    }

    /// Fingertip sensor frames `[left, right]` (z towards the other finger).
    pub fn fingertip_poses(&self) -> Result<[Pose; 2], SimError> {
        let rig = self.rig()?;
        Ok(rig.fingertips.map(|f| self.frame_state(f).pose))
    }

    /// The robot's links in contact with anything but `part` (the ground, other parts, obstacles)
    /// after the last physics step, by URDF link name: what a start or a pose should not touch.
    pub fn robot_contacts_except(&self, part: PartId) -> Result<Vec<String>, SimError> {
        let rig = self.rig()?;
        let allowed = self.parts.get(part).ok_or(SimError::NoPart(part))?.collider;
        let robot: Vec<ColliderHandle> =
            rig.links.iter().flat_map(|(body, _)| self.physics.bodies[*body].colliders().iter().copied()).collect();
        let mut touching = Vec::new();
        for (body, name) in &rig.links {
            let hit = self.physics.bodies[*body].colliders().iter().any(|c| {
                self.physics.narrow_phase.contact_pairs_with(*c).any(|pair| {
                    let other = if pair.collider1 == *c { pair.collider2 } else { pair.collider1 };
                    other != allowed && !robot.contains(&other) && pair.has_any_active_contact()
                })
            });
            if hit {
                touching.push(name.clone());
            }
        }
        Ok(touching)
    }

    /// Normal contact force of each finger pad `[left, right]` on a part during the last physics step, N.
    pub fn finger_contact_forces(&self, part: PartId) -> Result<[f32; 2], SimError> {
        let rig = self.rig()?;
        let collider = self.parts.get(part).ok_or(SimError::NoPart(part))?.collider;
        let dt = self.config.physics_dt_s;
        Ok(rig.pads.clone().map(|pads| {
            pads.iter()
                .filter_map(|pad| self.physics.narrow_phase.contact_pair(*pad, collider))
                .map(|pair| pair.total_impulse_magnitude())
                .sum::<f32>()
                / dt
        }))
    }

    /// Whether both pads press on the part with at least [`GRASP_CONTACT_THRESHOLD_N`].
    pub fn is_grasped(&self, part: PartId) -> Result<bool, SimError> {
        Ok(self.finger_contact_forces(part)?.iter().all(|f| *f >= GRASP_CONTACT_THRESHOLD_N))
    }

    /// Every collider with its shape, world pose and owner, for drawing the scene. Poses come
    /// from the bodies, so they are current after a teleport too (collider poses lag until the
    /// next step).
    pub fn shapes(&self) -> Vec<(BodyKind, &dyn Shape, Pose)> {
        let pose_of = |c: ColliderHandle| {
            let c = &self.physics.colliders[c];
            let body = c.parent().map_or(Pose::IDENTITY, |b| *self.physics.bodies[b].position());
            (c.shape(), body * c.position_wrt_parent().copied().unwrap_or(Pose::IDENTITY))
        };
        let mut out = vec![];
        let (shape, pose) = pose_of(self.ground);
        out.push((BodyKind::Ground, shape, pose));
        if let Some(rig) = &self.robot {
            for (i, (body, _)) in rig.links.iter().enumerate() {
                for c in self.physics.bodies[*body].colliders() {
                    let (shape, pose) = pose_of(*c);
                    out.push((BodyKind::Robot(i), shape, pose));
                }
            }
        }
        for (i, part) in self.parts.iter().enumerate() {
            let (shape, pose) = pose_of(part.collider);
            out.push((BodyKind::Part(i), shape, pose));
        }
        // An obstacle added after a snapshot that was restored is gone from the collider set.
        for (i, collider) in self.obstacles.iter().enumerate() {
            if let Some(c) = self.physics.colliders.get(*collider) {
                out.push((BodyKind::Obstacle(i), c.shape(), *c.position()));
            }
        }
        out
    }

    /// Wakes every body (after teleporting things, sleeping bodies would not notice).
    pub fn wake_all(&mut self) {
        self.physics.wake_up_all(true);
    }

    /// A copy of the whole state, for episode resets.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot::of(self)
    }

    /// Returns to a snapshot taken from this world.
    pub fn restore(&mut self, snapshot: &Snapshot) {
        snapshot.restore_into(self);
    }
}

/// What inverse kinematics aims the TCP at.
#[derive(Clone, Copy)]
enum IkGoal {
    Pose(Pose),
    Position(Vector),
}

/// The angle of the rotation taking `a` to `b`, rad; accurate near zero, unlike an `acos` of the dot
/// product in f32 (about 0.5 mrad of noise).
pub fn rotation_between(a: Rotation, b: Rotation) -> f32 {
    let d = a.inverse() * b;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

fn body_state(rb: &RigidBody) -> BodyState {
    BodyState { pose: *rb.position(), linear_m_s: rb.linvel(), angular_rad_s: rb.angvel() }
}

fn check_vector(field: &'static str, values: &[f32], len: usize) -> Result<(), SimError> {
    if values.len() != len {
        return Err(SimError::InvalidCommand { field, problem: format!("{} values: expected {len}", values.len()) });
    }
    if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(SimError::InvalidCommand {
            field,
            problem: format!("element {i} is {v}: expected a finite number"),
        });
    }
    Ok(())
}

/// The shortest physics step a setting may ask for, s (10 kHz): with [`MAX_SOLVER_ITERATIONS`] it
/// bounds the work of a simulated second, so no setting turns a command into a hang.
const MIN_PHYSICS_DT_S: f32 = 1e-4;
/// The longest control step, s (the default is 0.05).
const MAX_CONTROL_DT_S: f32 = 1.0;
/// The most solver iterations a physics step may take, substeps × iterations (the defaults: 16
/// with the robot, 32 for structures).
const MAX_SOLVER_ITERATIONS: usize = 1024;

fn check_config(c: &SimConfig) -> Result<(), SimError> {
    use mason_model::limits::{FRICTION, out_of_range};
    let bad = |field, problem: String| Err(SimError::InvalidConfig { field, problem });
    if !(c.physics_dt_s.is_finite() && c.physics_dt_s >= MIN_PHYSICS_DT_S && c.physics_dt_s <= 0.1) {
        return bad("physics_dt_s", format!("{}: expected a step in [{MIN_PHYSICS_DT_S}, 0.1] s", c.physics_dt_s));
    }
    // A control step of 1e30 s was a whole multiple too, and one control step then never ended.
    if !(c.control_dt_s.is_finite() && c.control_dt_s <= MAX_CONTROL_DT_S) {
        return bad("control_dt_s", format!("{}: expected at most {MAX_CONTROL_DT_S} s", c.control_dt_s));
    }
    let ratio = c.control_dt_s / c.physics_dt_s;
    if !(ratio >= 1.0 && (ratio - ratio.round()).abs() < 1e-3) {
        return bad(
            "control_dt_s",
            format!("{}: expected a whole multiple of physics_dt_s {}", c.control_dt_s, c.physics_dt_s),
        );
    }
    if c.solver_substeps == 0 || c.solver_iterations == 0 {
        return bad("solver_substeps", "substeps and iterations must be at least 1".into());
    }
    if c.solver_substeps.saturating_mul(c.solver_iterations) > MAX_SOLVER_ITERATIONS {
        return bad(
            "solver_iterations",
            format!(
                "{} substeps × {} iterations: expected at most {MAX_SOLVER_ITERATIONS} a physics step",
                c.solver_substeps, c.solver_iterations
            ),
        );
    }
    // Found by the hostile settings test: a damping ratio of 1e30 turned the solver's contact
    // coefficients into NaN before the first step.
    let contact = [
        ("contact_natural_frequency_hz", c.contact_natural_frequency_hz, 1e5),
        ("contact_damping_ratio", c.contact_damping_ratio, 1e3),
    ];
    for (field, value, max) in contact {
        if !(value > 0.0 && value <= max) {
            return bad(field, format!("{value}: expected more than 0 and at most {max}"));
        }
    }
    for (field, value) in [("ground_friction", c.ground_friction), ("pad_friction", c.pad_friction)] {
        if let Some(problem) = out_of_range(value, &FRICTION, "") {
            return bad(field, problem);
        }
    }
    if !c.gravity_m_s2.iter().all(|g| g.is_finite() && g.abs() <= 100.0) {
        return bad("gravity_m_s2", format!("{:?}: expected finite components within ±100 m/s²", c.gravity_m_s2));
    }
    for (field, value) in [("servo.damping", c.servo.damping), ("gripper.damping", c.gripper.damping)] {
        if !(value.is_finite() && value >= 0.0) {
            return bad(field, format!("{value}: expected a finite value ≥ 0"));
        }
    }
    let positive = [
        ("servo.stiffness", c.servo.stiffness),
        ("servo.max_lead_rad", c.servo.max_lead_rad),
        ("gripper.stiffness", c.gripper.stiffness),
        ("divergence.max_linear_speed_m_s", c.divergence.max_linear_speed_m_s),
        ("divergence.max_angular_speed_rad_s", c.divergence.max_angular_speed_rad_s),
        ("divergence.max_distance_m", c.divergence.max_distance_m),
    ];
    if let Some((field, value)) = positive.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        return bad(field, format!("{value}: expected a finite value above 0"));
    }
    Ok(())
}

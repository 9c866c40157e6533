//! The arm and gripper inside a rapier world: handles, servo state and tool frames.

use std::collections::HashMap;

use mason_model::{JointLimits, RobotDescription, RobotRoles};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use crate::{SimConfig, SimError};

/// One servoed joint: its multibody link and the integrated position reference.
#[derive(Clone, Debug)]
pub(crate) struct ServoJoint {
    pub(crate) name: String,
    pub(crate) link_id: usize,
    pub(crate) limits: JointLimits,
    /// Position reference the PD motor tracks, rad.
    pub(crate) reference_rad: f32,
    /// Commanded velocity, rad/s (feed-forward and reference rate).
    pub(crate) command_rad_s: f32,
}

/// A joint that follows the gripper's driver: `q = multiplier · q_driver + offset`.
#[derive(Clone, Debug)]
pub(crate) struct MimicJoint {
    pub(crate) link_id: usize,
    pub(crate) multiplier: f32,
    pub(crate) offset: f32,
}

/// A frame rigidly attached to a body, e.g. the TCP on the gripper base.
#[derive(Clone, Copy, Debug)]
pub(crate) struct AttachedFrame {
    pub(crate) body: RigidBodyHandle,
    pub(crate) body_from_frame: Pose,
}

/// The robot as it lives in the world.
#[derive(Clone, Debug)]
pub(crate) struct RobotRig {
    pub(crate) multibody: MultibodyIndex,
    pub(crate) arm: Vec<ServoJoint>,
    pub(crate) gripper: ServoJoint,
    pub(crate) mimics: Vec<MimicJoint>,
    /// Gripper closure target in [0, 1].
    pub(crate) gripper_target: f32,
    pub(crate) tcp: AttachedFrame,
    pub(crate) fingertips: [AttachedFrame; 2],
    /// Colliders of the bodies carrying the fingertips: the pads that touch parts.
    pub(crate) pads: [Vec<ColliderHandle>; 2],
    /// Every link body with its URDF link name, in URDF order.
    pub(crate) links: Vec<(RigidBodyHandle, String)>,
}

impl RobotRig {
    /// Loads the URDF into the sets as one multibody with a fixed root at `world_from_base`.
    pub(crate) fn insert(
        description: &RobotDescription,
        roles: &RobotRoles,
        world_from_base: Pose,
        config: &SimConfig,
        bodies: &mut RigidBodySet,
        colliders: &mut ColliderSet,
        multibodies: &mut MultibodyJointSet,
    ) -> Result<Self, SimError> {
        let options = UrdfLoaderOptions {
            make_roots_fixed: true,
            shift: world_from_base,
            collider_blueprint: ColliderBuilder::default().density(0.0).friction(config.ground_friction),
            // The robot is always driven: never let it fall asleep.
            rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
            ..UrdfLoaderOptions::default()
        };
        let (urdf, _) = UrdfRobot::from_str(description.urdf(), options, description.mesh_dir())
            .map_err(|e| SimError::Urdf(e.to_string()))?;
        let urdf_links = &description.urdf_robot().links;
        let names: Vec<String> = urdf.links.iter().map(|l| urdf_links[l.urdf_link_index].name.clone()).collect();
        let handles = urdf.insert_using_multibody_joints(
            bodies,
            colliders,
            multibodies,
            UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let links: Vec<(RigidBodyHandle, String)> =
            handles.links.iter().zip(&names).map(|(h, n)| (h.body, n.clone())).collect();
        let body_of: HashMap<&str, RigidBodyHandle> = links.iter().map(|(h, n)| (n.as_str(), *h)).collect();
        let robot_name = description.name().to_owned();
        let invalid = |problem: String| {
            SimError::Model(mason_model::ModelError::InvalidRobot { robot: robot_name.clone(), problem })
        };

        let link_of_joint =
            |joint: &str, multibodies: &MultibodyJointSet| -> Result<(MultibodyIndex, usize), SimError> {
                let child = description.child_link(joint)?;
                let body = body_of.get(child).ok_or_else(|| invalid(format!("joint `{joint}` moves no body")))?;
                let link = multibodies
                    .rigid_body_link(*body)
                    .ok_or_else(|| invalid(format!("joint `{joint}` is not in the multibody")))?;
                Ok((link.multibody, link.id))
            };
        let servo = |name: &str, multibodies: &MultibodyJointSet| -> Result<ServoJoint, SimError> {
            let (_, link_id) = link_of_joint(name, multibodies)?;
            Ok(ServoJoint {
                name: name.to_owned(),
                link_id,
                limits: description.limits(name)?,
                reference_rad: 0.0,
                command_rad_s: 0.0,
            })
        };
        if roles.arm_joints.is_empty() {
            return Err(invalid("no arm joints configured".into()));
        }
        let (multibody, _) = link_of_joint(&roles.arm_joints[0], multibodies)?;
        let arm = roles.arm_joints.iter().map(|j| servo(j, multibodies)).collect::<Result<Vec<_>, _>>()?;
        let gripper = servo(&roles.gripper_joint, multibodies)?;
        let mimics = description
            .mimics_of(&roles.gripper_joint)
            .into_iter()
            .map(|(name, multiplier, offset)| {
                Ok(MimicJoint { link_id: link_of_joint(name, multibodies)?.1, multiplier, offset })
            })
            .collect::<Result<Vec<_>, SimError>>()?;

        let frame = |name: &str| -> Result<AttachedFrame, SimError> {
            let (link, body_from_frame) = description.frame_on_body(name, |l| body_of.contains_key(l))?;
            Ok(AttachedFrame { body: body_of[link.as_str()], body_from_frame })
        };
        let tcp = frame(&roles.tcp_frame)?;
        let fingertips = [frame(&roles.fingertip_frames[0])?, frame(&roles.fingertip_frames[1])?];
        let pads = fingertips.map(|f| bodies[f.body].colliders().to_vec());
        for pad in pads.iter().flatten() {
            let c = &mut colliders[*pad];
            c.set_friction(config.pad_friction);
            c.set_friction_combine_rule(CoefficientCombineRule::Max);
        }

        let mb = multibodies.get_multibody_mut(multibody).expect("just inserted");
        // Resolve the fixed root now: before this the root counts as a free joint with 6 DoFs.
        mb.forward_kinematics(bodies, true);
        // Every limit is a solver row each step, active or not. The arm's references are clamped to
        // the limits and the mimic joints follow the driver, so only the driver keeps its limit.
        for link_id in arm.iter().map(|j| j.link_id).chain(mimics.iter().map(|m| m.link_id)) {
            if let Some(link) = mb.link_mut(link_id) {
                link.joint.data.limit_axes.remove(JointAxesMask::ANG_X);
            }
        }
        for coupling in &mimics {
            mb.add_dof_coupling(MultibodyDofCoupling {
                link1: gripper.link_id,
                dof1: 0,
                axis1: JointAxis::AngX as usize,
                link2: coupling.link_id,
                dof2: 0,
                axis2: JointAxis::AngX as usize,
                coeff: coupling.multiplier,
                offset: coupling.offset,
            });
        }
        Ok(Self { multibody, arm, gripper, mimics, gripper_target: 0.0, tcp, fingertips, pads, links })
    }

    /// Joint angle of a link's revolute joint, rad.
    pub(crate) fn angle(mb: &Multibody, link_id: usize) -> f32 {
        mb.link(link_id).map_or(0.0, |l| l.joint.coords()[JointAxis::AngX as usize])
    }

    /// Joint velocity of a link's joint, rad/s.
    pub(crate) fn rate(mb: &Multibody, link_id: usize) -> f32 {
        mb.link(link_id).map_or(0.0, |l| mb.joint_velocity(l).get(0).copied().unwrap_or(0.0))
    }

    /// Gripper driver angle for a closure in [0, 1].
    pub(crate) fn gripper_angle(&self, closure: f32) -> f32 {
        let l = &self.gripper.limits;
        l.lower + closure.clamp(0.0, 1.0) * (l.upper - l.lower)
    }

    /// Advances the servo references by one physics step and writes the motors.
    pub(crate) fn drive(&mut self, multibodies: &mut MultibodyJointSet, config: &SimConfig) {
        let dt = config.physics_dt_s;
        let mb = multibodies.get_multibody_mut(self.multibody).expect("robot multibody exists");
        let servo = &config.servo;
        for j in &mut self.arm {
            let q = Self::angle(mb, j.link_id);
            j.reference_rad = (j.reference_rad + j.command_rad_s * dt)
                .clamp(q - servo.max_lead_rad, q + servo.max_lead_rad)
                .clamp(j.limits.lower, j.limits.upper);
            let data = &mut mb.link_mut(j.link_id).expect("arm link").joint.data;
            data.set_motor(JointAxis::AngX, j.reference_rad, j.command_rad_s, servo.stiffness, servo.damping);
            data.set_motor_max_force(JointAxis::AngX, j.limits.effort);
        }
        // The gripper reference moves towards its target no faster than the joint's velocity limit.
        let target = self.gripper_angle(self.gripper_target);
        let g = &mut self.gripper;
        let max_step = g.limits.velocity * dt;
        let step = (target - g.reference_rad).clamp(-max_step, max_step);
        g.reference_rad += step;
        g.command_rad_s = step / dt;
        let gc = &config.gripper;
        let data = &mut mb.link_mut(g.link_id).expect("gripper link").joint.data;
        data.set_motor(JointAxis::AngX, g.reference_rad, g.command_rad_s, gc.stiffness, gc.damping);
        data.set_motor_max_force(JointAxis::AngX, g.limits.effort);
        // Force-based: the gains are N·m/rad, so a squeeze saturates at the effort limit instead of
        // scaling with the fingers' tiny inertia.
        data.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
    }

    /// Teleports the joints (arm in action order, then the gripper closure) and zeroes all
    /// joint velocities; the servo references follow.
    pub(crate) fn set_configuration(
        &mut self,
        arm_rad: &[f32],
        closure: f32,
        bodies: &mut RigidBodySet,
        multibodies: &mut MultibodyJointSet,
    ) {
        let gripper_angle = self.gripper_angle(closure);
        let mb = multibodies.get_multibody_mut(self.multibody).expect("robot multibody exists");
        let mut disp = vec![0.0; mb.ndofs()];
        let mut set = |link_id: usize, target: f32| {
            if let Some(link) = mb.link(link_id) {
                disp[link.assembly_id()] = target - link.joint.coords()[JointAxis::AngX as usize];
            }
        };
        for (j, q) in self.arm.iter_mut().zip(arm_rad) {
            set(j.link_id, *q);
            j.reference_rad = *q;
            j.command_rad_s = 0.0;
        }
        set(self.gripper.link_id, gripper_angle);
        for m in &self.mimics {
            set(m.link_id, m.multiplier * gripper_angle + m.offset);
        }
        self.gripper.reference_rad = gripper_angle;
        self.gripper.command_rad_s = 0.0;
        self.gripper_target = closure.clamp(0.0, 1.0);
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(bodies, false);
        mb.update_rigid_bodies(bodies, true);
        for (handle, _) in &self.links {
            if let Some(rb) = bodies.get_mut(*handle) {
                rb.set_linvel(Vector::ZERO, true);
                rb.set_angvel(AngVector::ZERO, true);
            }
        }
    }
}

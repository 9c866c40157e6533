use rapier3d::prelude::*;
use sha2::{Digest, Sha256};

use crate::World;
use crate::robot::RobotRig;

/// A full copy of a world's state. Restoring it and stepping reproduces the original bit for bit.
#[derive(Clone)]
pub struct Snapshot {
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    robot: Option<RobotRig>,
    parts_len: usize,
    step: u64,
}

impl Snapshot {
    pub(crate) fn of(world: &World) -> Self {
        let p = &world.physics;
        Self {
            islands: p.islands.clone(),
            broad_phase: p.broad_phase.clone(),
            narrow_phase: p.narrow_phase.clone(),
            bodies: p.bodies.clone(),
            colliders: p.colliders.clone(),
            impulse_joints: p.impulse_joints.clone(),
            multibody_joints: p.multibody_joints.clone(),
            robot: world.robot.clone(),
            parts_len: world.parts.len(),
            step: world.step,
        }
    }

    pub(crate) fn restore_into(&self, world: &mut World) {
        assert_eq!(self.parts_len, world.parts.len(), "a snapshot restores only into the world it was taken from");
        let p = &mut world.physics;
        p.islands = self.islands.clone();
        p.broad_phase = self.broad_phase.clone();
        p.narrow_phase = self.narrow_phase.clone();
        p.bodies = self.bodies.clone();
        p.colliders = self.colliders.clone();
        p.impulse_joints = self.impulse_joints.clone();
        p.multibody_joints = self.multibody_joints.clone();
        // The pipeline only holds scratch buffers; a fresh one keeps restores independent of history.
        p.physics_pipeline = PhysicsPipeline::new();
        p.ccd_solver = CCDSolver::new();
        world.robot = self.robot.clone();
        world.step = self.step;
    }
}

impl World {
    /// SHA-256 (hex) over the bits of every body's pose and velocity, the robot's joint
    /// coordinates and servo references, and the step count. Equal digests mean equal states.
    pub fn digest(&self) -> String {
        let mut h = Sha256::new();
        let mut put = |values: &[f32]| {
            for v in values {
                h.update(v.to_bits().to_le_bytes());
            }
        };
        put(&[self.step as f32]);
        for (_, rb) in self.physics.bodies.iter() {
            let p = rb.position();
            put(&p.translation.to_array());
            put(&p.rotation.to_array());
            put(&rb.linvel().to_array());
            put(&rb.angvel().to_array());
        }
        if let Some(rig) = &self.robot {
            let mb = &self.physics.multibody_joints[rig.multibody];
            for link in mb.links() {
                put(&link.joint.coords());
            }
            put(mb.generalized_velocity().as_slice());
            for j in rig.arm.iter().chain([&rig.gripper]) {
                put(&[j.reference_rad, j.command_rad_s]);
            }
        }
        h.update(self.step.to_le_bytes());
        format!("{:x}", h.finalize())
    }
}

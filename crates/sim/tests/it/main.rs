//! Integration tests of the physics world (one binary, modules by topic).

mod depth_camera;
mod determinism;
mod divergence;
mod grasp;
mod kinematics;
mod multibody_patch;
mod servo;
mod stability;
mod tactile;
mod urdf;

use mason_model::{RobotDescription, RobotRoles};
use mason_sim::{SimConfig, World};
use rapier3d::math::Pose;

/// The bundled robot at the origin with the default settings.
pub fn robot_world() -> World {
    World::with_robot(SimConfig::default(), &RobotDescription::bundled(), &RobotRoles::default(), Pose::IDENTITY)
        .unwrap()
}

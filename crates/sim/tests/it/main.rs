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

/// Compares `digest` with the committed golden file `tests/golden/<name>.digest`, which
/// `MASON_BLESS=1` (re-)mints first; `changed` says what a mismatch means.
pub fn assert_golden_digest(name: &str, digest: &str, changed: &str) {
    let path = format!("{}/tests/golden/{name}.digest", env!("CARGO_MANIFEST_DIR"));
    if std::env::var_os("MASON_BLESS").is_some() {
        std::fs::write(&path, format!("{digest}\n")).unwrap();
    }
    let golden = std::fs::read_to_string(&path).expect("golden digest missing: mint it with MASON_BLESS=1");
    assert_eq!(digest, golden.trim(), "{changed}");
}

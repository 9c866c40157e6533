use mason_model::{DEFAULT_PART, PartType};
use mason_sim::scenarios::{TOOL_DOWN_RAD, UPRIGHT_RAD};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Pose, Vector};

use crate::{assert_golden_digest, robot_world};

/// The arm under seeded random velocity commands beside a falling part; returns the final digest.
fn run(seed: u64, controls: usize) -> String {
    let mut world = robot_world();
    world.set_robot_configuration(&TOOL_DOWN_RAD, 0.0).unwrap();
    world.add_part(DEFAULT_PART, &PartType::default(), Pose::from_translation(Vector::new(0.9, -0.4, 0.4)));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..controls {
        let v: Vec<f32> = (0..6).map(|_| rng.random_range(-0.5..0.5)).collect();
        world.step_control(&v, rng.random_range(0.0..1.0)).unwrap();
    }
    world.digest()
}

#[test]
fn same_seed_same_digest() {
    assert_eq!(run(7, 30), run(7, 30));
}

#[test]
fn different_seeds_different_digests() {
    assert_ne!(run(7, 30), run(8, 30));
}

#[test]
fn restoring_a_snapshot_reproduces_the_continuation() {
    let mut world = robot_world();
    world.set_robot_configuration(&UPRIGHT_RAD, 0.0).unwrap();
    world.add_part(DEFAULT_PART, &PartType::default(), Pose::from_translation(Vector::new(0.8, 0.0, 0.3)));
    let commands = [0.3, -0.2, 0.1, 0.4, -0.3, 0.2];
    for _ in 0..5 {
        world.step_control(&commands, 0.5).unwrap();
    }
    let snapshot = world.snapshot();
    let at_snapshot = world.digest();
    for _ in 0..10 {
        world.step_control(&commands, 1.0).unwrap();
    }
    let continued = world.digest();
    assert_ne!(continued, at_snapshot, "the world must have moved");
    world.restore(&snapshot);
    assert_eq!(world.digest(), at_snapshot);
    for _ in 0..10 {
        world.step_control(&commands, 1.0).unwrap();
    }
    assert_eq!(world.digest(), continued);
}

/// The digest of a fixed scene, committed so that a change of physics behaviour (a dependency
/// bump, a setting) is noticed. Re-mint after an intended change with
/// `MASON_BLESS=1 cargo test -p mason-sim --test it golden_digest`.
#[test]
fn golden_digest() {
    assert_golden_digest(
        "random_reach",
        &run(42, 20),
        "the stepped scene changed; if intended, re-mint with MASON_BLESS=1 cargo test -p mason-sim --test it golden_digest",
    );
}

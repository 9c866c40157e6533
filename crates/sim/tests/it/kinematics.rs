use mason_sim::rotation_between;
use mason_sim::scenarios::{TOOL_DOWN_RAD, UPRIGHT_RAD};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::robot_world;

#[test]
fn inverse_kinematics_recovers_poses_reached_by_known_configurations() {
    let mut world = robot_world();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..10 {
        let q: Vec<f32> = TOOL_DOWN_RAD.iter().map(|s| s + rng.random_range(-0.4..0.4)).collect();
        world.set_robot_configuration(&q, 0.0).unwrap();
        let target = world.tcp_state().unwrap().pose;
        let seed: Vec<f32> = q.iter().map(|v| v + rng.random_range(-0.1..0.1)).collect();
        let solution = world.inverse_kinematics(&target, &seed).unwrap();
        world.set_robot_configuration(&solution, 0.0).unwrap();
        let reached = world.tcp_state().unwrap().pose;
        assert!(
            reached.translation.distance(target.translation) < 2e-4,
            "{} m off",
            reached.translation.distance(target.translation)
        );
        assert!(rotation_between(reached.rotation, target.rotation) < 2e-3);
    }
}

#[test]
fn forward_kinematics_matches_the_ur10_geometry() {
    let mut world = robot_world();
    // All joints zero: the arm lies along +x; TCP at a2 + a3 forward, the shoulder, elbow and
    // wrist offsets plus d6 and the 0.18 m gripper sideways, d1 − d5 up.
    world.set_robot_configuration(&[0.0; 6], 0.0).unwrap();
    let p = world.tcp_state().unwrap().pose.translation;
    let expected = [0.612 + 0.5723, 0.220941 - 0.1719 + 0.1149 + 0.0922 + 0.18, 0.1273 - 0.1157];
    for (a, b) in p.to_array().iter().zip(expected) {
        assert!((a - b).abs() < 1e-4, "tcp {p} expected {expected:?}");
    }
    world.set_robot_configuration(&UPRIGHT_RAD, 0.0).unwrap();
    let up = world.tcp_state().unwrap().pose.translation;
    assert!((up.z - (0.1273 + 0.612 + 0.5723 + 0.1157)).abs() < 1e-4, "upright tcp {up}");
}

#[test]
fn unreachable_target_is_an_error() {
    let world = robot_world();
    let far = rapier3d::math::Pose::from_translation(rapier3d::math::Vector::new(3.0, 0.0, 0.5));
    let err = world.inverse_kinematics(&far, &TOOL_DOWN_RAD).unwrap_err();
    assert!(err.to_string().contains("did not converge"), "{err}");
}

#[test]
fn position_only_inverse_kinematics_reaches_a_point() {
    let mut world = robot_world();
    world.set_robot_configuration(&UPRIGHT_RAD, 0.0).unwrap();
    // A point in front of the upright arm, reached at whatever orientation is nearest.
    let point = rapier3d::math::Vector::new(0.3, 0.1, 1.0);
    let q = world.inverse_kinematics_position(point, &UPRIGHT_RAD).unwrap();
    world.set_robot_configuration(&q, 0.0).unwrap();
    let reached = world.tcp_state().unwrap().pose;
    assert!(reached.translation.distance(point) < 2e-4, "{} m off", reached.translation.distance(point));
}

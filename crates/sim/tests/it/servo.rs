use mason_sim::scenarios::{TOOL_DOWN_RAD, UPRIGHT_RAD};

use crate::robot_world;

#[test]
fn zero_velocity_holds_the_pose_against_gravity() {
    let mut world = robot_world();
    world.set_robot_configuration(&TOOL_DOWN_RAD, 0.0).unwrap();
    for _ in 0..100 {
        world.step_control(&[0.0; 6], 0.0).unwrap();
    }
    let q = world.joint_state().unwrap().arm_rad;
    for (a, b) in q.iter().zip(TOOL_DOWN_RAD) {
        assert!((a - b).abs() < 1e-4, "joint drifted {} rad in 5 s", (a - b).abs());
    }
}

#[test]
fn constant_velocity_commands_are_tracked() {
    let mut world = robot_world();
    world.set_robot_configuration(&UPRIGHT_RAD, 0.0).unwrap();
    let v = [0.4, -0.2, 0.3, 0.5, -0.4, 0.8];
    for _ in 0..10 {
        world.step_control(&v, 0.0).unwrap();
    }
    let state = world.joint_state().unwrap();
    for (i, (measured, commanded)) in state.arm_rad_s.iter().zip(v).enumerate() {
        assert!(
            (measured - commanded).abs() < 0.01 * commanded.abs() + 1e-3,
            "joint {i}: {measured} rad/s vs {commanded}"
        );
    }
    // After 0.5 s the joints sit where the integrated command puts them, to within a physics step.
    for (i, (q, (q0, vi))) in state.arm_rad.iter().zip(UPRIGHT_RAD.iter().zip(v)).enumerate() {
        let expected = q0 + vi * 0.5;
        assert!((q - expected).abs() < vi.abs() / 240.0 + 1e-3, "joint {i}: {q} rad vs {expected}");
    }
}

#[test]
#[allow(clippy::approx_constant)] // 3.142 rad/s is the UR10 datasheet limit, not π
fn commands_beyond_the_velocity_limits_are_clipped() {
    let mut world = robot_world();
    world.set_robot_configuration(&UPRIGHT_RAD, 0.0).unwrap();
    for _ in 0..4 {
        world.step_control(&[10.0, 0.0, 0.0, 0.0, 0.0, -10.0], 0.0).unwrap();
    }
    let v = world.joint_state().unwrap().arm_rad_s;
    let limits = world.arm_velocity_limits();
    assert_eq!(limits, [2.094, 2.094, 3.142, 3.142, 3.142, 3.142].map(|x: f64| x as f32));
    assert!((v[0] - limits[0]).abs() < 0.03, "shoulder pan at {} rad/s, limit {}", v[0], limits[0]);
    assert!((v[5] + limits[5]).abs() < 0.05, "wrist 3 at {} rad/s, limit {}", v[5], limits[5]);
}

#[test]
fn references_stop_at_the_joint_limits() {
    let mut world = robot_world();
    let mut q = UPRIGHT_RAD;
    q[0] = 6.2;
    world.set_robot_configuration(&q, 0.0).unwrap();
    for _ in 0..10 {
        world.step_control(&[2.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0).unwrap();
    }
    let reference = world.servo_references().unwrap()[0];
    assert!(reference <= std::f32::consts::TAU + 1e-6, "reference {reference} passed the 2π limit");
}

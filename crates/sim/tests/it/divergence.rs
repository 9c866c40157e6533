use mason_model::{DEFAULT_PART, PartType};
use mason_sim::{SimConfig, SimError, World};
use rapier3d::math::{Pose, Vector};

#[test]
fn a_body_past_the_speed_bound_is_reported_with_step_and_name() {
    let mut config = SimConfig::structures();
    config.divergence.max_linear_speed_m_s = 0.1;
    let mut world = World::new(config).unwrap();
    world.add_part(DEFAULT_PART, &PartType::default(), Pose::from_translation(Vector::new(0.0, 0.0, 2.0)));
    let err = world.run_for(1.0).unwrap_err();
    // Free fall passes 0.1 m/s after 0.1 / 9.81 s, the third step at 240 Hz.
    match &err {
        SimError::Diverged { step, body, what } => {
            assert_eq!(*step, 3, "{err}");
            assert_eq!(body, "part 0 (box)");
            assert!(what.contains("linear speed"), "{what}");
        }
        other => panic!("expected divergence, got {other}"),
    }
}

#[test]
fn interpenetrating_parts_are_pushed_apart_into_finite_resting_states() {
    let mut world = World::new(SimConfig::structures()).unwrap();
    let part = PartType::default();
    for _ in 0..2 {
        world.add_part(DEFAULT_PART, &part, Pose::from_translation(Vector::new(0.0, 0.0, 0.05)));
    }
    // Two boxes in one place: the contact solver separates them within the speed bound (so no
    // divergence is reported), and after 2 s they rest apart, every state finite.
    world.run_for(2.0).expect("separated within the divergence bounds");
    let states = world.part_states();
    for s in &states {
        assert!(s.pose.translation.is_finite() && s.linear_m_s.length() < 0.05, "{s:?}");
    }
    let apart = (states[0].pose.translation - states[1].pose.translation).abs();
    let size = part.half_extents_m() * 2.0;
    assert!(
        apart.x > size.x - 0.01 || apart.y > size.y - 0.01 || apart.z > size.z - 0.01,
        "still inside each other: centres {apart:?} apart"
    );
}

#[test]
fn bad_commands_are_errors() {
    let mut world = crate::robot_world();
    assert!(matches!(world.step_control(&[0.0; 5], 0.0), Err(SimError::InvalidCommand { field: "arm_rad_s", .. })));
    let err = world.step_control(&[0.0, f32::NAN, 0.0, 0.0, 0.0, 0.0], 0.0).unwrap_err();
    assert!(err.to_string().contains("element 1"), "{err}");
    assert!(matches!(world.step_control(&[0.0; 6], f32::NAN), Err(SimError::InvalidCommand { field: "gripper", .. })));
    let mut bare = World::new(SimConfig::default()).unwrap();
    assert!(matches!(bare.step_control(&[0.0; 6], 0.0), Err(SimError::NoRobot)));
}

#[test]
fn bad_settings_are_errors() {
    let config = SimConfig { control_dt_s: 0.03, ..SimConfig::default() };
    let err = World::new(config).err().expect("0.03 s is not a multiple of 1/240 s");
    assert!(err.to_string().contains("control_dt_s"), "{err}");
    // Issue 40: settings that hung a command, flung a wall 7 m, or passed for a divergence later.
    let d = SimConfig::default();
    let cases = [
        (SimConfig { physics_dt_s: 1e-9, control_dt_s: 1e-9, ..d.clone() }, "physics_dt_s"),
        (SimConfig { solver_substeps: 100_000_000, ..d.clone() }, "solver_iterations"),
        // Found by the hostile settings test: one control step of 1e30 s never ended.
        (SimConfig { control_dt_s: 1e30, ..d.clone() }, "control_dt_s"),
        (SimConfig { control_dt_s: f32::INFINITY, ..d.clone() }, "control_dt_s"),
        (SimConfig { contact_damping_ratio: 1e30, ..d.clone() }, "contact_damping_ratio"),
        (SimConfig { contact_natural_frequency_hz: f32::NAN, ..d.clone() }, "contact_natural_frequency_hz"),
        (SimConfig { solver_iterations: 1_000_000_000, ..d.clone() }, "solver_iterations"),
        (SimConfig { ground_friction: -1.0, ..d.clone() }, "ground_friction"),
        (SimConfig { ground_friction: 1e30, ..d.clone() }, "ground_friction"),
        (SimConfig { pad_friction: f32::NAN, ..d.clone() }, "pad_friction"),
        (SimConfig { gravity_m_s2: [0.0, 0.0, f32::INFINITY], ..d.clone() }, "gravity_m_s2"),
        (
            SimConfig { servo: mason_sim::ServoConfig { stiffness: f32::NAN, ..d.servo.clone() }, ..d.clone() },
            "servo.stiffness",
        ),
        (
            SimConfig {
                divergence: mason_sim::DivergenceConfig { max_distance_m: -1.0, ..d.divergence.clone() },
                ..d.clone()
            },
            "divergence.max_distance_m",
        ),
    ];
    for (config, field) in cases {
        let err = World::new(config).err().unwrap_or_else(|| panic!("{field}: accepted"));
        assert!(err.to_string().contains(field), "{field}: {err}");
    }
    assert!(World::new(SimConfig::structures()).is_ok(), "the structures' settings stay accepted");
}

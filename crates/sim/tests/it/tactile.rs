use mason_model::{DEFAULT_PART, PartType};
use mason_sim::scenarios::{TOOL_DOWN_RAD, tcp_from_top_grasp, tool_down};
use mason_sim::tactile::{FingertipSensors, TactileConfig};
use rapier3d::math::{Pose, Vector};

use crate::robot_world;

#[test]
fn the_fingertips_feel_a_squeezed_block_and_nothing_when_open() {
    let mut world = robot_world();
    let tcp = Pose::from_parts(Vector::new(0.65, 0.0, 0.13), tool_down());
    let q = world.inverse_kinematics(&tcp, &TOOL_DOWN_RAD).unwrap();
    world.set_robot_configuration(&q, 0.0).unwrap();
    world.add_part(DEFAULT_PART, &PartType::default(), tcp * tcp_from_top_grasp());
    let mut sensors = FingertipSensors::new(TactileConfig::default()).unwrap();
    for _ in 0..4 {
        world.step_control(&[0.0; 6], 0.0).unwrap();
    }
    let open = sensors.sense(&world, 1).unwrap();
    assert_eq!(open.forces_n, [0.0, 0.0]);
    for frame in &open.frames {
        assert_eq!(frame.contact_pixels(), 0);
    }
    for _ in 0..10 {
        world.step_control(&[0.0; 6], 1.0).unwrap();
    }
    let squeezed = sensors.sense(&world, 1).unwrap();
    let pixels = open.frames[0].width * open.frames[0].height;
    for (side, frame) in squeezed.frames.iter().enumerate() {
        // The block's 0.20 × 0.10 m face covers the whole gel.
        assert!(frame.contact_pixels() > pixels * 9 / 10, "side {side}: {} of {pixels} pixels", frame.contact_pixels());
        let peak = frame.pressed_m.iter().copied().fold(0.0, f32::max);
        assert!(
            (peak - squeezed.press_m[side]).abs() < 2e-4,
            "side {side}: peak {peak} m, press {} m",
            squeezed.press_m[side]
        );
        assert!(squeezed.press_m[side] > 0.0 && squeezed.press_m[side] <= 0.005);
        assert_ne!(frame.rgb, open.frames[side].rgb, "side {side}: pressing changed nothing");
    }
    // Same state and seed, same frames; another seed, other noise.
    assert_eq!(sensors.sense(&world, 1).unwrap(), squeezed);
    assert_ne!(sensors.sense(&world, 2).unwrap().frames[0].rgb, squeezed.frames[0].rgb);
}

#[test]
fn bad_tactile_settings_are_named() {
    let config = TactileConfig { force_at_full_press_n: 0.0, ..TactileConfig::default() };
    let err = FingertipSensors::new(config).err().unwrap().to_string();
    assert!(err.contains("force_at_full_press_n"), "{err}");
}

use mason_model::{DEFAULT_PART, PartType};
use mason_sim::SimConfig;
use mason_sim::scenarios::{self, TOOL_DOWN_RAD, tcp_from_top_grasp, tool_down};
use rapier3d::math::{Pose, Vector};

use crate::robot_world;

#[test]
fn held_block_stays_within_a_millimetre_and_a_fifth_of_a_degree_while_carried() {
    let full = scenarios::hold(SimConfig::default()).unwrap();
    let report = &full.outcome;
    assert!(report.grasped, "{report:?}");
    assert!(report.drift_mm <= 1.0, "drift {} mm", report.drift_mm);
    assert!(report.drift_deg <= 0.2, "drift {} deg", report.drift_deg);
    assert!(report.max_drift_mm <= 1.5, "max drift {} mm", report.max_drift_mm);
    for f in report.grip_force_n {
        assert!((40.0..250.0).contains(&f), "pad force {f} N");
    }
}

#[test]
fn open_gripper_does_not_touch_and_closed_gripper_squeezes() {
    let mut world = robot_world();
    let tcp = Pose::from_parts(Vector::new(0.65, 0.0, 0.13), tool_down());
    let q = world.inverse_kinematics(&tcp, &TOOL_DOWN_RAD).unwrap();
    world.set_robot_configuration(&q, 0.0).unwrap();
    let block = world.add_part(DEFAULT_PART, &PartType::default(), tcp * tcp_from_top_grasp());
    for _ in 0..4 {
        world.step_control(&[0.0; 6], 0.0).unwrap();
    }
    assert_eq!(world.finger_contact_forces(block).unwrap(), [0.0, 0.0]);
    assert!(!world.is_grasped(block).unwrap());
    for _ in 0..10 {
        world.step_control(&[0.0; 6], 1.0).unwrap();
    }
    assert!(world.is_grasped(block).unwrap(), "forces {:?}", world.finger_contact_forces(block).unwrap());
    // The pads stop on the block's 0.10 m faces: 50 mm either side of the TCP.
    let tips = world.fingertip_poses().unwrap();
    let gap = tips[0].translation.distance(tips[1].translation);
    assert!((gap - 0.100).abs() < 0.002, "pad gap {gap} m");
}

#[test]
fn gripper_closure_maps_linearly_onto_the_driver_range() {
    let mut world = robot_world();
    world.set_robot_configuration(&scenarios::UPRIGHT_RAD, 0.5).unwrap();
    let g = world.joint_state().unwrap().gripper_rad;
    assert!((g - 0.55).abs() < 1e-5, "half closed is half of 1.1 rad, got {g}");
    // With nothing between them, fully closed fingers meet near the centre: a ~106 mm stroke.
    world.set_robot_configuration(&scenarios::UPRIGHT_RAD, 0.0).unwrap();
    let open = world.fingertip_poses().unwrap();
    let open_gap = open[0].translation.distance(open[1].translation);
    assert!((open_gap - 0.106).abs() < 1e-3, "open pad gap {open_gap} m");
}

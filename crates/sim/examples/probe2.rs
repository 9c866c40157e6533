use mason_model::*; use mason_sim::*; use mason_sim::scenarios::*; use rapier3d::prelude::*;
fn main() {
    let mut world = World::with_robot(SimConfig::default(), &RobotDescription::bundled(), &RobotRoles::default(), Pose::IDENTITY).unwrap();
    let start_tcp = Pose::from_parts(Vector::new(0.65, 0.0, 0.13), tool_down());
    let q0 = world.inverse_kinematics(&start_tcp, &TOOL_DOWN_SEED_RAD).unwrap();
    world.set_robot_configuration(&q0, 0.0).unwrap();
    let part = PartType { friction: 1.0, ..PartType::default() };
    let b = world.add_part("box", &part, start_tcp * tcp_from_top_grasp());
    for i in 0..12 {
        world.step_control(&[0.0;6], 1.0).unwrap();
        let js = world.joint_state().unwrap();
        let tips = world.fingertip_poses().unwrap();
        println!("{i} g {:.3} tips {:?} {:?} f {:?} part {:?}", js.gripper_rad, tips[0].translation, tips[1].translation, world.finger_contact_forces(b).unwrap(), world.part_state(b).unwrap().pose.translation);
    }
}

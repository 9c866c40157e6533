//! The depth camera's estimates of placed parts against the simulator's true poses.

use mason_model::{PartLibrary, PartType};
use mason_perception::{TopFaceConfig, cloud, estimate_in_hand, estimate_top_face};
use mason_sim::depth_camera::{DepthCamera, DepthCameraConfig, looking_at};
use mason_sim::uncertainty::DepthNoise;
use mason_sim::{SimConfig, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Pose, Rotation, Vector};

/// Where the cell's camera stands: 1.9 m above the work area in front of the arm, looking straight
/// down (the side faces it sees are few and steep, and the depth noise runs along its rays).
fn camera_pose() -> Pose {
    looking_at(Vector::new(0.75, 0.0, 1.9), Vector::new(0.75, 0.0, 0.0), Vector::X)
}

/// The default wall's targets, each placed off by up to 2 mm and 0.5°, settled.
fn placed_wall(seed: u64) -> (World, Vec<Pose>) {
    let text = include_str!("../../../../assets/plans/default_wall.toml");
    let plan = mason_model::Plan::from_toml_str(text, "default_wall.toml").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut world = World::new(SimConfig::structures()).unwrap();
    let library = PartLibrary::default();
    let mut targets = Vec::new();
    for step in plan.steps() {
        let target = Pose::from_parts(step.position_m, step.orientation);
        let (dx, dy, yaw) = (
            rng.random_range(-0.002..0.002),
            rng.random_range(-0.002..0.002),
            rng.random_range(-0.5f32..0.5).to_radians(),
        );
        let off = Pose::from_parts(
            target.translation + Vector::new(dx, dy, 0.0005),
            Rotation::from_rotation_z(yaw) * target.rotation,
        );
        world.add_part(step.part, library.get(step.part).unwrap(), off);
        targets.push(target);
    }
    world.run_for(0.5).unwrap();
    (world, targets)
}

fn errors(estimate: Pose, truth: Pose) -> (f32, f32) {
    (
        estimate.translation.distance(truth.translation) * 1e3,
        mason_sim::rotation_between(estimate.rotation, truth.rotation).to_degrees(),
    )
}

/// Each part estimated as a build sees it, right after it is placed (the parts above it are not
/// there yet), from the L515's noisy depth, starting from its plan target.
#[test]
fn placed_parts_are_estimated_within_two_millimetres_from_noisy_depth() {
    let camera = DepthCamera::new(DepthCameraConfig::default()).unwrap();
    let part = PartType::default();
    let (mut worst, mut sum, mut n, mut worst_deg) = (0.0f32, 0.0f32, 0, 0.0f32);
    for seed in 0..3 {
        let (world, targets) = placed_wall(seed);
        let truths: Vec<Pose> = (0..targets.len()).map(|k| world.part_state(k).unwrap().pose).collect();
        for k in 0..targets.len() {
            // The world as it stood after step k: the later parts moved out of sight.
            let mut partial = World::new(SimConfig::structures()).unwrap();
            for truth in &truths[..=k] {
                partial.add_part("box", &part, *truth);
            }
            let mut frame = camera.capture(&partial, camera_pose());
            DepthNoise::l515().apply(&mut frame.depth_m, &mut ChaCha8Rng::seed_from_u64(seed * 10 + k as u64));
            let points = cloud(&frame, &camera.camera(camera_pose()));
            let estimate = estimate_top_face(&points, &part, targets[k], &TopFaceConfig::default()).unwrap();
            let (mm, deg) = errors(estimate.pose, truths[k]);
            let (plan_mm, _) = errors(targets[k], truths[k]);
            println!(
                "seed {seed} part {k}: {mm:.2} mm {deg:.2}° (the plan's target: {plan_mm:.2} mm), {} points, seen {:.2}",
                estimate.points, estimate.seen_share
            );
            worst = worst.max(mm);
            worst_deg = worst_deg.max(deg);
            sum += mm;
            n += 1;
        }
    }
    let mean = sum / n as f32;
    println!("mean {mean:.2} mm, worst {worst:.2} mm, {worst_deg:.2}°");
    assert!(mean <= 2.0 && worst <= 3.0 && worst_deg <= 1.0, "mean {mean} mm, worst {worst} mm, {worst_deg}°");
}

/// Without noise the fit is exact to the pixels' sampling.
#[test]
fn a_lone_part_is_estimated_to_a_fraction_of_a_millimetre_from_exact_depth() {
    let camera = DepthCamera::new(DepthCameraConfig::default()).unwrap();
    let part = PartType::default();
    let target = Pose::from_parts(
        Vector::new(0.8, 0.1, 0.1),
        Rotation::from_rotation_z(0.3) * Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2),
    );
    let truth = Pose::from_parts(
        target.translation + Vector::new(0.004, -0.003, 0.0),
        Rotation::from_rotation_z(0.02) * target.rotation,
    );
    let mut world = World::new(SimConfig::structures()).unwrap();
    world.add_part("box", &part, truth);
    let frame = camera.capture(&world, camera_pose());
    let points = cloud(&frame, &camera.camera(camera_pose()));
    let estimate = estimate_top_face(&points, &part, target, &TopFaceConfig::default()).unwrap();
    let (mm, deg) = errors(estimate.pose, truth);
    println!("{mm:.3} mm {deg:.3}°, seen {:.3}", estimate.seen_share);
    assert!(mm < 0.7 && deg < 0.3, "{mm} mm {deg}°");
    assert!((0.9..1.05).contains(&estimate.seen_share), "{}", estimate.seen_share);
    // Where nothing stands, it says so.
    let empty = World::new(SimConfig::structures()).unwrap();
    let points = cloud(&camera.capture(&empty, camera_pose()), &camera.camera(camera_pose()));
    assert!(estimate_top_face(&points, &part, target, &TopFaceConfig::default()).is_err());
}

/// The part in the gripper at the handover, seen from above past the gripper that hides the middle
/// of its top face: where it sits in the fingers (the example ranges: 15 mm along and across, 5°)
/// from the L515's noisy depth, against the simulator's truth, in the TCP's frame. The handovers
/// are within 0.7 m of the camera's nadir: farther out the views are steeper than it is placed for.
#[test]
fn a_held_part_is_estimated_in_the_fingers_past_the_gripper() {
    use mason_sim::scenarios::{TOOL_DOWN_RAD, tcp_from_top_grasp, tool_down};
    use mason_sim::uncertainty::GraspOffset;
    let camera = DepthCamera::new(DepthCameraConfig::default()).unwrap();
    let part = PartType::default();
    let description = mason_model::RobotDescription::bundled();
    let roles = mason_model::RobotRoles::default();
    let mut world = World::with_robot(SimConfig::default(), &description, &roles, Pose::IDENTITY).unwrap();
    let block = world.add_part("box", &part, Pose::from_translation(Vector::new(-2.0, 0.0, 0.2)));
    let nominal = tcp_from_top_grasp();
    // The fingers' opening where they touch the part's 0.10 m faces (as the placement tasks start).
    let touching = (0.003f32 / 0.06).asin() / 1.1;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut worst_mm, mut worst_deg, mut sum_mm, mut nominal_worst_mm) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    let cases = 12;
    for case in 0..cases {
        let bearing = rng.random_range(-0.8f32..0.8);
        let radius = rng.random_range(0.55f32..0.95);
        let yaw = rng.random_range(-1.5f32..1.5);
        let tcp = Pose::from_parts(
            Vector::new(radius * bearing.cos(), radius * bearing.sin(), rng.random_range(0.35..0.6)),
            Rotation::from_rotation_z(yaw) * tool_down(),
        );
        let offset = GraspOffset {
            along_m: rng.random_range(-0.015..0.015),
            across_m: rng.random_range(-0.015..0.008),
            rotation_rad: rng.random_range(-5f32..5.0).to_radians(),
        };
        let mut seed = TOOL_DOWN_RAD;
        seed[0] = bearing;
        seed[5] = bearing - yaw;
        let q = world.inverse_kinematics(&tcp, &seed).unwrap();
        world.set_robot_configuration(&q, touching).unwrap();
        world.set_part_pose(block, tcp * offset.apply(nominal)).unwrap();
        for _ in 0..2 {
            world.step_control(&[0.0; 6], 1.0).unwrap();
        }
        assert!(world.is_grasped(block).unwrap(), "case {case}");
        let tcp_now = world.tcp_state().unwrap().pose;
        let in_fingers = tcp_now.inverse() * world.part_state(block).unwrap().pose;
        let mut frame = camera.capture(&world, camera_pose());
        DepthNoise::l515().apply(&mut frame.depth_m, &mut rng);
        let points = cloud(&frame, &camera.camera(camera_pose()));
        let (estimate, tcp_from_part) = estimate_in_hand(&points, &part, tcp_now, nominal).unwrap();
        let (mm, deg) = errors(tcp_from_part, in_fingers);
        let (nominal_mm, _) = errors(nominal, in_fingers);
        println!(
            "case {case}: {mm:.2} mm {deg:.2}° (the nominal grasp: {nominal_mm:.1} mm), seen {:.2}",
            estimate.seen_share
        );
        worst_mm = worst_mm.max(mm);
        worst_deg = worst_deg.max(deg);
        nominal_worst_mm = nominal_worst_mm.max(nominal_mm);
        sum_mm += mm;
    }
    let mean_mm = sum_mm / cases as f32;
    println!("mean {mean_mm:.2} mm, worst {worst_mm:.2} mm {worst_deg:.2}° (nominal worst {nominal_worst_mm:.1} mm)");
    assert!(nominal_worst_mm > 10.0, "the grasps are off: {nominal_worst_mm} mm");
    assert!(mean_mm < 1.5 && worst_mm < 3.0 && worst_deg < 0.5, "{mean_mm} mm mean, {worst_mm} mm {worst_deg}° worst");
}

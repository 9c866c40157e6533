//! The depth camera's estimates of placed parts against the simulator's true poses.

use mason_model::{PartLibrary, PartType};
use mason_perception::{TopFaceConfig, cloud, estimate_top_face};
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

use mason_model::{DEFAULT_PART, PartType};
use mason_sim::{SimConfig, World, rotation_between, scenarios};
use rapier3d::math::{Pose, Vector};

#[test]
fn hundred_block_wall_stands_within_a_millimetre() {
    let report = scenarios::settle(&scenarios::running_bond(1, 10, 10), SimConfig::structures(), 5.0).unwrap();
    assert_eq!(report.parts, 100);
    assert!(report.max_displacement_mm <= 1.0, "{report:?}");
}

/// A block resting on another with `overhang` of its length past the lower block's edge:
/// returns how far the top block moved (mm) and turned (degrees) in 3 s.
fn top_block_motion(overhang: f32) -> (f32, f32) {
    let mut world = World::new(SimConfig::structures()).unwrap();
    let part = PartType::default();
    world.add_part(DEFAULT_PART, &part, Pose::from_translation(Vector::new(0.0, 0.0, 0.05)));
    let top =
        world.add_part(DEFAULT_PART, &part, Pose::from_translation(Vector::new(overhang * part.size_m[0], 0.0, 0.15)));
    let start = world.part_state(top).unwrap().pose;
    world.run_for(3.0).unwrap();
    let end = world.part_state(top).unwrap().pose;
    (end.translation.distance(start.translation) * 1e3, rotation_between(start.rotation, end.rotation).to_degrees())
}

#[test]
fn block_overhanging_49_percent_stays() {
    let (mm, deg) = top_block_motion(0.49);
    assert!(mm < 1.0 && deg < 0.5, "moved {mm} mm, turned {deg}°");
}

#[test]
fn block_overhanging_51_percent_tips_off() {
    let (mm, deg) = top_block_motion(0.51);
    assert!(deg > 10.0 && mm > 20.0, "moved only {mm} mm, turned {deg}°");
}

#[test]
fn a_part_dropped_on_a_fixed_obstacle_rests_on_its_top() {
    use mason_sim::BodyKind;
    let mut world = World::new(SimConfig::default()).unwrap();
    let table = world.add_obstacle(Vector::new(0.15, 0.15, 0.1), Pose::from_translation(Vector::new(0.5, 0.5, 0.1)));
    let part = world.add_part("box", &PartType::default(), Pose::from_translation(Vector::new(0.5, 0.5, 0.3)));
    world.run_for(1.5).unwrap();
    let rest = world.part_state(part).unwrap().pose.translation;
    // Table top at 0.2, the box's half height 0.05.
    assert!((rest.z - 0.25).abs() < 2e-3, "{rest:?}");
    assert!((rest.x - 0.5).abs() < 1e-3 && (rest.y - 0.5).abs() < 1e-3, "{rest:?}");
    assert!(world.shapes().iter().any(|(kind, _, _)| *kind == BodyKind::Obstacle(table)), "drawn with the scene");
}

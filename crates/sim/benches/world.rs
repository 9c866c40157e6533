use criterion::{BenchmarkId, Criterion, criterion_group};
use mason_model::{DEFAULT_PART, PartLibrary, PartType, RobotDescription, RobotRoles};
use mason_sim::scenarios::{self, TOOL_DOWN_RAD, tcp_from_top_grasp, tool_down};
use mason_sim::{SimConfig, World};
use rapier3d::math::{Pose, Vector};

/// The hold scene after closing: the arm squeezing a block, ready to move.
fn grasping_world() -> World {
    let mut world =
        World::with_robot(SimConfig::default(), &RobotDescription::bundled(), &RobotRoles::default(), Pose::IDENTITY)
            .unwrap();
    let tcp = Pose::from_parts(Vector::new(0.65, 0.0, 0.13), tool_down());
    let q = world.inverse_kinematics(&tcp, &TOOL_DOWN_RAD).unwrap();
    world.set_robot_configuration(&q, 0.0).unwrap();
    world.add_part(DEFAULT_PART, &PartType { friction: 1.0, ..PartType::default() }, tcp * tcp_from_top_grasp());
    for _ in 0..10 {
        world.step_control(&[0.0; 6], 1.0).unwrap();
    }
    world
}

fn physics(c: &mut Criterion) {
    let mut world = grasping_world();
    c.bench_function("control_step_grasping (12 physics steps)", |b| {
        b.iter(|| world.step_control(&[0.0, 0.0, 0.05, 0.0, 0.0, 0.0], 1.0).unwrap())
    });

    let world = grasping_world();
    let snapshot = world.snapshot();
    c.bench_function("snapshot_grasp_scene", |b| b.iter(|| world.snapshot()));
    let mut target = grasping_world();
    c.bench_function("restore_grasp_scene", |b| b.iter(|| target.restore(&snapshot)));
    c.bench_function("digest_grasp_scene", |b| b.iter(|| world.digest()));
    let seed = world.joint_state().unwrap().arm_rad;
    let goal = world.tcp_state().unwrap().pose.prepend_translation(Vector::new(0.0, 0.0, -0.01));
    c.bench_function("inverse_kinematics_1cm", |b| b.iter(|| world.inverse_kinematics(&goal, &seed).unwrap()));

    let mut group = c.benchmark_group("settle_wall_1s");
    group.sample_size(10);
    for (walls, courses, per_course) in [(1, 10, 10), (10, 10, 10)] {
        let plan = scenarios::running_bond(walls, courses, per_course);
        group.bench_with_input(BenchmarkId::from_parameter(plan.len()), &plan, |b, plan| {
            b.iter(|| {
                let mut world = World::new(SimConfig::structures()).unwrap();
                world.add_plan(plan, &PartLibrary::default()).unwrap();
                world.run_for(1.0).unwrap();
            })
        });
    }
    group.finish();
}

criterion_group!(benches, physics);

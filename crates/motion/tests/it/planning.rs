use glam::Vec3;
use glamx::Pose3 as Pose;
use mason_motion::{
    Chain, CollisionChecker, Contact, HeldPart, Kinematics, Obstacle, PlanError, Planner, PlannerConfig, Scene,
    Trajectory,
};

const TOOL_DOWN: [f32; 6] = [0.0, -2.0, 1.9, -1.47, -std::f32::consts::FRAC_PI_2, 0.0];

fn wall_between() -> (Vec<f32>, Vec<f32>, Scene) {
    // Tool down on the right and on the left of the base, a tall wall in front between them.
    let mut left = TOOL_DOWN.to_vec();
    left[0] = 0.9;
    let mut right = TOOL_DOWN.to_vec();
    right[0] = -0.9;
    let mut scene = Scene::with_ground();
    scene.obstacles.push(Obstacle {
        name: "wall".into(),
        half_extents: Vec3::new(0.3, 0.05, 0.45),
        pose: Pose::from_translation(Vec3::new(0.8, 0.0, 0.45)),
    });
    (right, left, scene)
}

#[test]
fn the_checker_finds_the_ground_an_obstacle_and_the_arm_itself() {
    let chain = Chain::bundled();
    let checker = CollisionChecker::new(&chain, 0.01);
    let scene = Scene::with_ground();
    assert_eq!(checker.check(&TOOL_DOWN, &scene, &[]), None);
    // Elbow folded under the shoulder: the forearm goes through the floor.
    let low = [0.0, 0.3, 0.0, 0.0, 0.0, 0.0];
    assert!(
        matches!(checker.check(&low, &scene, &[]), Some(Contact::Ground { .. })),
        "{:?}",
        checker.check(&low, &scene, &[])
    );
    // A box where the gripper is.
    let tcp = chain.forward(&TOOL_DOWN);
    let mut boxed = scene.clone();
    boxed.obstacles.push(Obstacle {
        name: "crate".into(),
        half_extents: Vec3::splat(0.05),
        pose: Pose::from_translation(tcp.translation),
    });
    assert!(
        matches!(checker.check(&TOOL_DOWN, &boxed, &[]), Some(Contact::Obstacle { ref obstacle, .. }) if obstacle == "crate")
    );
    assert_eq!(checker.check(&TOOL_DOWN, &boxed, &[0]), None, "ignored obstacles are skipped");
    // The elbow folded fully back: the wrist meets the upper arm.
    let folded = [0.0, -1.57, 3.1, 0.0, 0.0, 0.0];
    assert!(
        matches!(checker.check(&folded, &Scene::default(), &[]), Some(Contact::SelfCollision { .. })),
        "{:?}",
        checker.check(&folded, &Scene::default(), &[])
    );
}

#[test]
fn a_held_part_collides_with_what_it_is_carried_into() {
    let chain = Chain::bundled();
    let checker = CollisionChecker::new(&chain, 0.01);
    let held = HeldPart {
        half_extents: Vec3::new(0.05, 0.15, 0.1),
        tcp_from_part: Pose::from_translation(Vec3::new(0.0, 0.0, 0.03)),
    };
    let tcp = chain.forward(&TOOL_DOWN);
    // The part spans 0.13 below to 0.07 above the TCP; the block's top is 0.11 below it.
    let below = tcp.translation - Vec3::Z * 0.16;
    let mut scene = Scene { held: Some(held), ..Scene::with_ground() };
    scene.obstacles.push(Obstacle {
        name: "block".into(),
        half_extents: Vec3::splat(0.05),
        pose: Pose::from_translation(below),
    });
    let contact = checker.check(&TOOL_DOWN, &scene, &[]);
    assert!(matches!(contact, Some(Contact::Obstacle { ref link, .. }) if link == "held part"), "{contact:?}");
    scene.held = None;
    assert_eq!(checker.check(&TOOL_DOWN, &scene, &[]), None);
}

#[test]
fn the_planner_goes_around_a_wall_and_the_path_is_free_at_fine_resolution() {
    let chain = Chain::bundled();
    let checker = CollisionChecker::new(&chain, 0.01);
    let (start, goal, scene) = wall_between();
    assert!(checker.check_segment(&start, &goal, 0.02, &scene, &[]).is_some(), "the straight line must be blocked");
    let planner = Planner::new(&checker, PlannerConfig::default());
    let path = planner.plan(&start, &goal, &scene, &[], 7).expect("a path exists");
    assert!(path.iterations > 0 && path.waypoints.len() >= 3, "{path:?}");
    assert_eq!(path.waypoints.first().unwrap(), &start);
    assert_eq!(path.waypoints.last().unwrap(), &goal);
    let strict = CollisionChecker::new(&chain, 0.0);
    for pair in path.waypoints.windows(2) {
        assert_eq!(strict.check_segment(&pair[0], &pair[1], 0.002, &scene, &[]), None);
    }
    // Same seed, same path.
    assert_eq!(planner.plan(&start, &goal, &scene, &[], 7).unwrap().waypoints, path.waypoints);
}

#[test]
fn the_planner_says_which_end_collides_or_when_it_runs_out() {
    let chain = Chain::bundled();
    let checker = CollisionChecker::new(&chain, 0.01);
    let (start, goal, mut scene) = wall_between();
    let hurried = Planner::new(&checker, PlannerConfig { time_budget_s: 1e-9, ..PlannerConfig::default() });
    assert!(matches!(hurried.plan(&start, &goal, &scene, &[], 0), Err(PlanError::NotFound { iterations: 1, .. })));
    let planner = Planner::new(&checker, PlannerConfig::default());
    let tcp = chain.forward(&goal);
    scene.obstacles.push(Obstacle {
        name: "crate".into(),
        half_extents: Vec3::splat(0.05),
        pose: Pose::from_translation(tcp.translation),
    });
    assert!(matches!(planner.plan(&start, &goal, &scene, &[], 0), Err(PlanError::GoalInCollision { .. })));
    assert!(matches!(planner.plan(&goal, &start, &scene, &[], 0), Err(PlanError::StartInCollision { .. })));
}

#[test]
fn trajectories_respect_the_limits_and_end_at_rest_on_every_waypoint() {
    let waypoints = vec![vec![0.0, 0.0], vec![1.0, -0.2], vec![1.0, 0.5], vec![1.0, 0.5]];
    let velocity = [1.0, 0.5];
    let acceleration = [2.0, 2.0];
    let trajectory = Trajectory::new(&waypoints, &velocity, &acceleration);
    // Segment 1: joint 0 moves 1 rad at ≤ 1 rad/s, ≤ 2 rad/s²: 0.5 s ramps + 0.5 s cruise.
    // Segment 2: joint 1 moves 0.7 rad at ≤ 0.5 rad/s: 0.25 s ramps + 1.15 s cruise.
    assert!((trajectory.duration_s() - (1.5 + 1.65)).abs() < 1e-6, "{}", trajectory.duration_s());
    let dt = 1e-3;
    let mut previous = trajectory.sample(0.0);
    let mut t = dt;
    while t <= trajectory.duration_s() {
        let now = trajectory.sample(t);
        for j in 0..2 {
            assert!(now.1[j].abs() <= velocity[j] + 1e-4, "velocity at {t}: {:?}", now.1);
            assert!(((now.1[j] - previous.1[j]) / dt as f32).abs() <= acceleration[j] + 0.05, "acceleration at {t}");
        }
        previous = now;
        t += dt;
    }
    assert_eq!(trajectory.sample(1.5), (vec![1.0, -0.2], vec![0.0, 0.0]));
    assert_eq!(trajectory.sample(100.0), (vec![1.0, 0.5], vec![0.0, 0.0]));
    // The analytic IK on a planned path's end: the goal pose is reached.
    let k = Kinematics::bundled();
    assert!(k.nearest(&k.forward(&TOOL_DOWN), &TOOL_DOWN).is_some());
}

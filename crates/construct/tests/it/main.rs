//! Building plans end to end in the simulator.

use mason_construct::{BuildConfig, Builder, ScriptedPlacer, default_plan};

#[test]
fn the_default_wall_is_built_within_5_mm_and_2_degrees() {
    let mut builder = Builder::new(BuildConfig::default()).unwrap();
    let report = builder.build(&default_plan(), &mut ScriptedPlacer, &mut |_, _| {}).unwrap();
    println!("{}", report.to_markdown());
    assert!(report.success, "{}", report.to_markdown());
}

use mason_construct::{BuildReport, Failure};
use mason_model::{Plan, PlanStep, Quaternion};

fn on_edge(x: f64, y: f64, z: f64) -> PlanStep {
    PlanStep { part: "box".into(), position_m: [x, y, z], orientation: Quaternion { w: 0.5, x: 0.5, y: 0.5, z: 0.5 } }
}

fn build(plan: &Plan) -> BuildReport {
    let mut builder = Builder::new(BuildConfig::default()).unwrap();
    builder.build(plan, &mut ScriptedPlacer, &mut |_, _| {}).unwrap()
}

#[test]
fn steps_that_cannot_be_built_are_reported_with_their_reason_and_the_build_goes_on() {
    let plan = Plan {
        name: "trouble".into(),
        steps: vec![
            on_edge(0.75, -0.152, 0.10),
            // Far beyond the UR10's reach.
            on_edge(2.2, 0.0, 0.10),
            // Lying flat: 0.20 m across, wider than the fingers open.
            PlanStep { part: "box".into(), position_m: [0.6, -0.6, 0.05], orientation: Quaternion::default() },
            // Inside the pickup station.
            on_edge(0.1, 0.5, 0.10),
            on_edge(0.75, 0.152, 0.10),
        ],
    };
    let report = build(&plan);
    println!("{}", report.to_markdown());
    let reasons: Vec<Option<&Failure>> = report.steps.iter().map(|s| s.failure.as_ref()).collect();
    assert!(report.steps[0].success && report.steps[4].success, "{}", report.to_markdown());
    assert!(matches!(reasons[1], Some(Failure::Unreachable { .. })), "{:?}", reasons[1]);
    assert!(matches!(reasons[2], Some(Failure::NotGraspable { .. })), "{:?}", reasons[2]);
    assert!(matches!(reasons[3], Some(Failure::Collision { .. })), "{:?}", reasons[3]);
    assert_eq!(report.steps_succeeded, 2);
    assert!(!report.success);
    let md = report.to_markdown();
    assert!(md.contains("unreachable") && md.contains("not graspable") && md.contains("collision"), "{md}");
}

#[test]
fn the_same_seed_builds_the_same_wall() {
    let plan = Plan { name: "two".into(), steps: default_plan().steps[..2].to_vec() };
    let (a, b) = (build(&plan), build(&plan));
    for (x, y) in a.steps.iter().zip(&b.steps) {
        assert_eq!(
            (x.position_error_mm, x.rotation_error_deg, x.sim_s),
            (y.position_error_mm, y.rotation_error_deg, y.sim_s)
        );
        assert_eq!(x.planner_iterations, y.planner_iterations);
    }
}

#[test]
fn bricks_from_a_custom_library_lying_flat_are_built() {
    let library = mason_model::PartLibrary::from_toml_str(
        "[parts.brick]\nsize_m = [0.24, 0.08, 0.06]\ndensity_kg_m3 = 1800.0\n",
        "<test library>",
    )
    .unwrap();
    let turned = Quaternion { w: std::f64::consts::FRAC_1_SQRT_2, x: 0.0, y: 0.0, z: std::f64::consts::FRAC_1_SQRT_2 };
    let brick = |y: f64, z: f64| PlanStep { part: "brick".into(), position_m: [0.7, y, z], orientation: turned };
    let plan = Plan { name: "bricks".into(), steps: vec![brick(-0.124, 0.03), brick(0.124, 0.03), brick(0.0, 0.09)] };
    let mut builder = Builder::with_library(BuildConfig::default(), library).unwrap();
    let report = builder.build(&plan, &mut ScriptedPlacer, &mut |_, _| {}).unwrap();
    assert!(report.success, "{}", report.to_markdown());
}

#[test]
fn a_part_too_heavy_to_lift_slips_is_cleared_away_and_the_next_step_is_built() {
    let library = mason_model::PartLibrary::from_toml_str(
        "[parts.box]\nsize_m = [0.30, 0.20, 0.10]\ndensity_kg_m3 = 500.0\n\
         [parts.lead]\nsize_m = [0.30, 0.20, 0.10]\ndensity_kg_m3 = 22000.0\n",
        "<test library>",
    )
    .unwrap();
    let mut heavy = default_plan().steps[0].clone();
    heavy.part = "lead".into();
    let plan = Plan { name: "heavy".into(), steps: vec![heavy, default_plan().steps[1].clone()] };
    let mut builder = Builder::with_library(BuildConfig::default(), library).unwrap();
    let report = builder.build(&plan, &mut ScriptedPlacer, &mut |_, _| {}).unwrap();
    println!("{}", report.to_markdown());
    assert!(matches!(report.steps[0].failure, Some(Failure::Slipped { .. })), "{}", report.to_markdown());
    assert!(report.steps[1].success, "{}", report.to_markdown());
    // The 132 kg block (tungsten's density) lies in the discard row, not on the station or in the wall.
    let lead = builder.world().part_state(0).unwrap().pose.translation;
    assert!(lead.x < -1.5, "{lead:?}");
}

/// Issue 40: a home outside the joint limits was taken, and every step then failed as "no IK
/// solution"; it is refused by joint, and a home that collides is named as colliding.
#[test]
fn a_home_configuration_outside_the_limits_or_in_collision_is_refused_by_name() {
    let mut home = BuildConfig::default().home_rad;
    home[1] = 9.0;
    let err = Builder::new(BuildConfig { home_rad: home, ..BuildConfig::default() }).err().unwrap().to_string();
    assert!(err.contains("home_rad: joint `shoulder_lift_joint` at 9 rad") && err.contains("URDF's limits"), "{err}");
    // Shoulder lift at +90°: the arm points down into the ground.
    let mut home = BuildConfig::default().home_rad;
    home[1] = std::f32::consts::FRAC_PI_2;
    let err = Builder::new(BuildConfig { home_rad: home, ..BuildConfig::default() }).err().unwrap().to_string();
    assert!(err.contains("collid") || err.contains("contact"), "{err}");
}

/// A placer that, on its first placement, folds the arm until the gripper meets the upper arm
/// and lets go there (a policy gone wrong); later it places as the scripted one does.
struct FoldsTheArm {
    placements: usize,
    steps: usize,
    scripted: ScriptedPlacer,
}

impl mason_construct::Placer for FoldsTheArm {
    fn name(&self) -> String {
        "folds the arm, then scripted".into()
    }

    fn begin(&mut self, world: &mason_sim::World, part: mason_sim::PartId, target: glamx::Pose3) {
        self.placements += 1;
        self.steps = 0;
        self.scripted.begin(world, part, target);
    }

    fn act(
        &mut self,
        world: &mason_sim::World,
        scene: &mason_construct::PlacerScene,
        target: glamx::Pose3,
        kinematics: &mason_motion::Kinematics,
    ) -> Result<mason_construct::PlacerAction, mason_construct::ConstructError> {
        if self.placements > 1 {
            return self.scripted.act(world, scene, target, kinematics);
        }
        self.steps += 1;
        // A configuration where the right finger touches the upper arm (the collision checker's).
        const FOLDED: [f32; 6] = [-1.3117, -1.1280, 2.3712, -4.3070, 1.2888, -1.8557];
        let q = world.joint_state()?.arm_rad;
        let arm_rad_s = q.iter().zip(FOLDED).map(|(a, b)| ((b - a) / 0.3).clamp(-1.5, 1.5)).collect();
        Ok(mason_construct::PlacerAction { arm_rad_s, release: self.steps > 120 })
    }
}

/// The construction benchmark (issue 37) found that after a step failed with the arm left in
/// contact (the upper arm on the ground, in a 50-part build), every later step failed as
/// "start_in_collision"; left folded as here, the next step found no path to the pickup. Now a
/// failed step's arm is stopped and brought home (put there where no path leads), and the next
/// step is built.
#[test]
fn an_arm_left_folded_by_a_failed_step_is_brought_home_and_the_next_step_is_built() {
    let plan = Plan { name: "two".into(), steps: default_plan().steps[..2].to_vec() };
    let mut builder = Builder::new(BuildConfig::default()).unwrap();
    let mut placer = FoldsTheArm { placements: 0, steps: 0, scripted: ScriptedPlacer };
    let report = builder.build(&plan, &mut placer, &mut |_, _| {}).unwrap();
    let md = report.to_markdown();
    println!("{md}");
    assert!(!report.steps[0].success, "{md}");
    // A path home was found: the arm was not put there.
    assert!(!report.steps[0].arm_reset, "{md}");
    assert!(report.steps[1].success, "{md}");
    // The failed part lies in the discard row, off the site.
    assert!(builder.world().part_state(0).unwrap().pose.translation.x < -1.5);
}

/// `mason build --config assets/build/uncertain.toml`: the part sits off the nominal grasp, weighs
/// and grips differently and the servos lag and wander, and the scripted placer (reading the true
/// state) still builds the default wall; the same settings as the placement tasks' example.
#[test]
fn the_default_wall_is_built_under_the_example_uncertainty() {
    let text = include_str!("../../../../assets/build/uncertain.toml");
    let config: BuildConfig = toml::from_str(text).unwrap();
    let task: mason_env::PlacementConfig =
        toml::from_str(include_str!("../../../../assets/tasks/place_gnd_uncertain.toml")).unwrap();
    assert_eq!(config.uncertainty, task.uncertainty, "the build's example is the tasks'");
    config.validate("uncertain.toml").unwrap();
    let mut builder = Builder::new(config).unwrap();
    let uncertain = builder.build(&default_plan(), &mut ScriptedPlacer, &mut |_, _| {}).unwrap();
    println!("{}", uncertain.to_markdown());
    assert!(uncertain.success, "{}", uncertain.to_markdown());
    let nominal = build(&default_plan());
    let errors = |r: &BuildReport| r.steps.iter().map(|s| s.position_error_mm).collect::<Vec<_>>();
    assert_ne!(errors(&uncertain), errors(&nominal), "the uncertainty changed nothing");
    // The cell camera saw every placed part, through the L515's noise, within 3 mm, and where
    // each sat in the fingers at the handover (off the nominal grasp by up to 15 mm and 5°).
    for s in &uncertain.steps {
        for (what, seen) in [("placed", &s.camera), ("in hand", &s.in_hand)] {
            let seen = seen.as_ref().unwrap_or_else(|| panic!("step {}: no {what} estimate", s.step));
            assert!(
                seen.error_mm.is_some_and(|e| e <= 3.0) && seen.error_deg.is_some_and(|e| e <= 1.0),
                "step {}, {what}: {seen:?}",
                s.step
            );
        }
    }
    assert!(nominal.steps.iter().all(|s| s.camera.is_none() && s.in_hand.is_none()), "no camera unless asked");
}

/// A placer told only what the camera sees (`assets/build/sensed.toml`): the scripted placer, given the
/// grasp and the placed parts as estimated, builds the default wall under the example uncertainty
/// all the same, and its steps differ from those of the placer that reads the truth.
#[test]
fn the_default_wall_is_built_by_a_placer_told_only_what_the_camera_sees() {
    let sensed: BuildConfig = toml::from_str(include_str!("../../../../assets/build/sensed.toml")).unwrap();
    let config: BuildConfig = toml::from_str(include_str!("../../../../assets/build/uncertain.toml")).unwrap();
    assert_eq!(BuildConfig { sensed_placer: false, ..sensed.clone() }, config, "sensed.toml is uncertain.toml, sensed");
    let report = Builder::new(sensed).unwrap().build(&default_plan(), &mut ScriptedPlacer, &mut |_, _| {}).unwrap();
    println!("{}", report.to_markdown());
    assert!(report.success, "{}", report.to_markdown());
    let truth = Builder::new(config).unwrap().build(&default_plan(), &mut ScriptedPlacer, &mut |_, _| {}).unwrap();
    let errors = |r: &BuildReport| r.steps.iter().map(|s| s.position_error_mm).collect::<Vec<_>>();
    assert_ne!(errors(&report), errors(&truth), "the placer was told the truth");
    let no_camera = BuildConfig { sensed_placer: true, camera: None, ..BuildConfig::default() };
    let refused = Builder::new(no_camera).err().unwrap().to_string();
    assert!(refused.contains("sensed_placer") && refused.contains("[camera]"), "{refused}");
}

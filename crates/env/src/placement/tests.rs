//! The placement tasks' tests.

use super::*;
use crate::cost::CostConfig;
use crate::sensing::Sensing;

/// The example ranges (assets/tasks/place_gnd_uncertain.toml).
fn uncertain(variant: PlacementVariant) -> PlacementConfig {
    let text = include_str!("../../../../assets/tasks/place_gnd_uncertain.toml");
    let mut config: PlacementConfig = toml::from_str(text).unwrap();
    config.variant = variant;
    config
}

/// Under uncertainty the part sits off the nominal grasp by what was drawn for the seed, and
/// the scripted placer, reading the true state, still places it; its error grows with the
/// servos' delay and noise.
#[test]
fn uncertain_episodes_hold_the_part_off_the_nominal_grasp_and_still_place() {
    for variant in [PlacementVariant::Gnd, PlacementVariant::Structure] {
        let mut config = uncertain(variant);
        if variant == PlacementVariant::Structure {
            config.nearest_parts = crate::STRUCTURE_SLOTS;
        }
        let drawn = config.uncertainty.clone();
        let mut env = Placement::new(config).unwrap();
        let mut plain = Placement::new(match variant {
            PlacementVariant::Structure => PlacementConfig::structure(),
            v => PlacementConfig::new(v),
        })
        .unwrap();
        let (mut errors, mut largest_offset) = (Vec::new(), 0.0f32);
        for seed in 0..6 {
            env.reset(seed).unwrap();
            plain.reset(seed).unwrap();
            let grip = |e: &Placement| {
                let tcp = e.world.tcp_state().unwrap().pose;
                tcp.inverse() * e.world.part_state(e.block).unwrap().pose
            };
            let (held, nominal) = (grip(&env), grip(&plain));
            let d = held.translation - nominal.translation;
            let draw = drawn.draw(seed, 6);
            // Where the draw put it, to the few tenths of a millimetre the squeeze moves it.
            let expected = draw.grasp.apply(nominal).translation - nominal.translation;
            assert!((d - expected).length() < 0.002, "{variant:?} seed {seed}: {d} against {expected}");
            largest_offset = largest_offset.max(d.length());
            let info = loop {
                let step = env.step(&env.scripted_action().unwrap()).unwrap();
                if step.terminated || step.truncated {
                    break step.info;
                }
            };
            errors.push(info[key::FINAL_ERROR_M]);
        }
        assert!(largest_offset > 0.008, "{variant:?}: the grasp moved at most {largest_offset} m");
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        assert!(mean < 0.01, "{variant:?}: the scripted placer's mean error {mean} m: {errors:?}");
    }
}

/// With sensed state the observation holds the camera's estimates: the held part within a few
/// millimetres of the truth where the nominal grasp is centimetres off (looked at again every
/// 5 steps while clear of the placed parts), and the placed parts as seen. The scripted placer
/// places from the same estimates, and the episode's end reports the estimators' errors.
#[test]
fn sensed_observations_hold_the_cameras_estimates_and_the_scripted_placer_places_from_them() {
    let mut config = uncertain(PlacementVariant::Above);
    (config.placed_parts, config.course_yaws_deg) = (3, vec![0.0, 90.0, 180.0, 270.0]);
    config.sensing = Some(Sensing { scripted: ScriptedReads::Sensed, look_every_steps: 5, ..Sensing::default() });
    let mut env = Placement::new(config).unwrap();
    let layout = env.layout();
    let (mut off_nominal, mut errors, mut worst_in_hand, mut looks) = (0.0f32, Vec::new(), 0.0f64, 0);
    for seed in 0..6 {
        let obs = env.reset(seed).unwrap();
        let tcp = env.world.tcp_state().unwrap().pose;
        let truth = env.world.part_state(env.block).unwrap().pose;
        let (seen, _) = pose_from_9d(&obs[layout.held()]).unwrap();
        let nominal = (tcp * tcp_from_top_grasp()).translation;
        assert!(seen.distance(truth.translation) < 0.004, "seed {seed}: {seen} for {}", truth.translation);
        off_nominal = off_nominal.max(nominal.distance(truth.translation));
        let episode = env.episode.as_ref().unwrap();
        assert_eq!(episode.sensed.as_ref().unwrap().placed.len(), episode.placed.len());
        let info = loop {
            looks = looks.max(env.episode.as_ref().unwrap().sensed.as_ref().unwrap().looks);
            let step = env.step(&env.scripted_action().unwrap()).unwrap();
            if step.terminated || step.truncated {
                break step.info;
            }
        };
        worst_in_hand = worst_in_hand.max(info[key::IN_HAND_ERROR_MM]);
        assert!(info[key::IN_HAND_ERROR_DEG] < 1.0, "seed {seed}: {info:?}");
        if let Some(placed) = info.get(key::PLACED_ESTIMATE_ERROR_MM) {
            assert!(*placed < 3.0, "seed {seed}: the placed parts given {placed} mm off");
        }
        errors.push(info[key::FINAL_ERROR_M]);
    }
    assert!(off_nominal > 0.008, "the grasps were off by at most {off_nominal} m");
    assert!(looks >= 3, "the camera looked again while the part was clear: {looks} looks at most");
    assert!(worst_in_hand < 4.0, "in hand: {worst_in_hand} mm");
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(mean < 0.01, "the scripted placer on sensed state: mean {mean} m: {errors:?}");
}

#[test]
fn uncertainty_settings_out_of_range_are_named() {
    let mut config = uncertain(PlacementVariant::Gnd);
    config.uncertainty.part_friction = Some([2.0, 1.0]);
    let err = Placement::new(config).err().unwrap().to_string();
    assert!(err.contains("uncertainty.part_friction"), "{err}");
}

#[test]
fn fingertip_sensors_feel_the_held_part_until_it_is_let_go() {
    let mut config = PlacementConfig::new(PlacementVariant::Gnd);
    let mut tactile = TactileObservation::default();
    tactile.sensor.digit = mason_tactile::DigitConfig::with_size(80, 60);
    config.tactile = Some(tactile);
    let make = || Ok(Box::new(Placement::new(config.clone()).unwrap()) as Box<dyn Env>);
    mason_gym::check_env(&make, 1).unwrap();
    let mut env = Placement::new(config.clone()).unwrap();
    let plain = Placement::new(PlacementConfig::new(PlacementVariant::Gnd)).unwrap();
    assert_eq!(env.observation_space().dim(), plain.observation_space().dim() + 96);
    let touch = |obs: &[f32]| obs[65..65 + 96].iter().copied().fold(0.0f32, f32::max);
    let held = env.reset(0).unwrap();
    assert!(touch(&held) > 0.1, "holding the part presses the gels: {} mm", touch(&held));
    assert_eq!(env.sensor_images().len(), 2);
    let mut open = vec![0.0; 7];
    open[6] = -1.0;
    let mut last = held;
    for _ in 0..10 {
        let step = env.step(&open).unwrap();
        last = step.observation;
        if step.terminated {
            break;
        }
    }
    assert_eq!(touch(&last), 0.0, "the opened gripper still feels the part");
    let bad = PlacementConfig { tactile: Some(TactileObservation { grid: [0, 6], ..Default::default() }), ..config };
    assert!(Placement::new(bad).err().unwrap().to_string().contains("tactile.grid"));
}

#[test]
fn structure_sets_are_reproducible_and_disjoint() {
    let e = env(PlacementVariant::Gnd);
    let key = |p: Pose| (p.translation.x.to_bits(), p.translation.y.to_bits());
    let train: std::collections::HashSet<_> = TRAIN_STRUCTURES.map(|s| key(e.target_for_seed(s))).collect();
    assert_eq!(train.len(), 10_000, "training structures are distinct");
    for s in EVAL_STRUCTURES {
        assert!(!train.contains(&key(e.target_for_seed(s))), "evaluation structure {s} is also a training one");
        assert_eq!(key(e.target_for_seed(s)), key(e.target_for_seed(s)));
    }
    assert_eq!(EVAL_STRUCTURES.count(), 100);
}

fn env(variant: PlacementVariant) -> Placement {
    Placement::new(PlacementConfig::new(variant)).unwrap()
}

#[test]
fn every_variant_passes_check_env() {
    for variant in [PlacementVariant::Gnd, PlacementVariant::Air, PlacementVariant::Above] {
        let make = || Ok(Box::new(env(variant)) as Box<dyn Env>);
        mason_gym::check_env(&make, 1).unwrap_or_else(|e| panic!("{variant:?}: {e}"));
    }
}

/// The paper's starts (section V-B): the part held on the floor (gnd) or 0.30 m above it (air),
/// 0.5 m from a target on the floor, within the cube's bottom face; Mason's above the target.
#[test]
fn the_episode_starts_holding_the_part_half_a_metre_from_its_target() {
    for (variant, bottom_m) in
        [(PlacementVariant::Gnd, Some(0.003)), (PlacementVariant::Air, Some(0.30)), (PlacementVariant::Above, None)]
    {
        let mut e = env(variant);
        for seed in (0..8).chain(EVAL_STRUCTURES.start..EVAL_STRUCTURES.start + 4) {
            let obs = e.reset(seed).unwrap();
            let part = Vector::new(obs[36], obs[37], obs[38]);
            let target_at = 36 + 9 + 10 * 2;
            let target = Vector::new(obs[target_at], obs[target_at + 1], obs[target_at + 2]);
            let d = part.distance(target);
            assert!((d - 0.5).abs() < 0.01, "{variant:?} seed {seed}: {d} m");
            assert!((target.z - 0.10).abs() < 1e-5, "on the ground, standing on edge: {}", target.z);
            assert!((target.x - 0.8).abs() <= 0.3 + 1e-5 && target.y.abs() <= 0.3 + 1e-5);
            let bottom = part.z - 0.10;
            match bottom_m {
                // The grasp settles by a millimetre or so in the first steps.
                Some(h) => assert!((bottom - h).abs() < 0.002, "{variant:?} seed {seed}: bottom {bottom} m up"),
                None => assert!(part.z >= 0.15 && part.z > target.z + 0.15, "{variant:?} seed {seed}: {part:?}"),
            }
        }
    }
}

/// Every start's arm configuration is clear of the ground and of itself, by a checker other than
/// the one that drew it: rapier's contacts, after the start's settling steps.
#[test]
fn every_start_is_reachable_and_the_arm_touches_nothing_but_the_part() {
    for variant in [PlacementVariant::Gnd, PlacementVariant::Air] {
        let mut e = env(variant);
        for seed in 0..40 {
            e.reset(seed).unwrap_or_else(|err| panic!("{variant:?} seed {seed}: {err}"));
            let touching = e.world().robot_contacts_except(e.block).unwrap();
            assert!(touching.is_empty(), "{variant:?} seed {seed}: the arm touches {touching:?}");
        }
    }
}

#[test]
fn settings_a_task_cannot_draw_from_are_refused_by_name() {
    for (config, field) in [
        (PlacementConfig { cube_edge_m: -1.0, ..PlacementConfig::new(PlacementVariant::Gnd) }, "cube_edge_m"),
        (PlacementConfig { cube_edge_m: f32::NAN, ..PlacementConfig::new(PlacementVariant::Gnd) }, "cube_edge_m"),
        (
            PlacementConfig { start_height_m: Some(-0.1), ..PlacementConfig::new(PlacementVariant::Air) },
            "start_height_m",
        ),
        (PlacementConfig { start_distance_m: f32::INFINITY, ..PlacementConfig::wall() }, "start_distance_m"),
        (
            PlacementConfig { cube_bottom_centre_m: [0.8, f32::NAN, 0.0], ..PlacementConfig::wall() },
            "cube_bottom_centre_m",
        ),
        (PlacementConfig { steps: 0, ..PlacementConfig::new(PlacementVariant::Gnd) }, "steps"),
        // Found by the hostile settings test: the observation's length overflowed.
        (PlacementConfig { nearest_parts: usize::MAX, ..PlacementConfig::wall() }, "nearest_parts"),
        (PlacementConfig { placed_parts: 1 << 40, ..PlacementConfig::wall() }, "placed_parts"),
        (
            PlacementConfig {
                cost: CostConfig { alpha_pose: f32::NAN, ..CostConfig::default() },
                ..PlacementConfig::new(PlacementVariant::Gnd)
            },
            "cost.alpha_pose",
        ),
        (
            PlacementConfig {
                cost: CostConfig { phi_max_pose: 0.0, ..CostConfig::default() },
                ..PlacementConfig::new(PlacementVariant::Air)
            },
            "cost.phi_max_pose",
        ),
    ] {
        let err = Placement::new(config).err().expect("refused").to_string();
        assert!(err.contains(field), "{err}");
    }
}

#[test]
fn a_start_distance_shorter_than_the_rise_is_refused() {
    let config = PlacementConfig { start_distance_m: 0.2, ..PlacementConfig::new(PlacementVariant::Air) };
    let err = Placement::new(config).unwrap().reset(0).unwrap_err().to_string();
    assert!(err.contains("start_distance_m"), "{err}");
}

#[test]
fn the_scripted_controller_places_the_part_within_a_millimetre() {
    for variant in [PlacementVariant::Gnd, PlacementVariant::Air, PlacementVariant::Above] {
        let mut e = env(variant);
        e.reset(EVAL_STRUCTURES.start).unwrap();
        let mut final_error = None;
        for _ in 0..100 {
            let step = e.step(&e.scripted_action().unwrap()).unwrap();
            if let Some(err) = step.info.get(crate::info::FINAL_ERROR_M) {
                final_error = Some(*err);
                break;
            }
        }
        let err = final_error.unwrap();
        assert!(err < 0.001, "{variant:?}: final error {err} m");
    }
}

/// From the floor (gnd) the scripted placer carries the part without swinging it in the
/// fingers: a jolt at the start once tilted it until a corner caught the ground.
#[test]
fn the_scripted_placer_carries_a_part_from_the_floor_without_tilting_it() {
    let mut e = env(PlacementVariant::Gnd);
    for seed in EVAL_STRUCTURES.start..EVAL_STRUCTURES.start + 6 {
        e.reset(seed).unwrap();
        let target = e.target().unwrap();
        let mut tilt = 0.0f32;
        loop {
            let step = e.step(&e.scripted_action().unwrap()).unwrap();
            let part = e.world().part_state(e.block).unwrap().pose;
            tilt = tilt.max((part.rotation * Vector::Z).angle_between(target.rotation * Vector::Z).to_degrees());
            if let Some(err) = step.info.get(crate::info::FINAL_ERROR_M) {
                assert!(*err < 0.001, "seed {seed}: final error {err} m");
                break;
            }
        }
        assert!(tilt < 2.0, "seed {seed}: the part tilted {tilt}° in the fingers");
    }
}

#[test]
fn the_ik_seeds_bearing_is_the_wrists_offset_over_its_reach() {
    assert_eq!(TOOL_DOWN_TCP_BEARING_RAD, 0.164f32.atan2(0.430));
}

fn wall_env() -> Placement {
    Placement::new(PlacementConfig::wall()).unwrap()
}

#[test]
fn wall_structures_stand_parts_beside_or_under_the_target_and_show_them() {
    let mut e = wall_env();
    let single = env(PlacementVariant::Gnd);
    let mut layouts = std::collections::HashSet::new();
    let mut courses = std::collections::HashSet::new();
    for seed in 0..60 {
        let placed = e.placed_for_seed(seed);
        let target = e.target_for_seed(seed);
        let raised = target.translation.z > 0.15;
        let under = placed.iter().filter(|p| p.translation.z < target.translation.z - 0.1).count();
        layouts.insert((placed.len(), under));
        // The course runs along x or y; every placed part stands turned as the target.
        let course = target.rotation * Vector::X;
        courses.insert((course.x.round() as i32, course.y.round() as i32));
        assert!(course.z.abs() < 1e-5 && (course.x.abs() < 1e-5 || course.y.abs() < 1e-5), "{course:?}");
        // The target's place on the cube is the single-part task's; only its course changes.
        let flat = single.target_for_seed(seed).translation;
        assert_eq!((target.translation.x, target.translation.y), (flat.x, flat.y));
        assert_eq!(raised, under > 0, "seed {seed}: the target is one course up exactly when parts are under it");
        let obs = e.reset(seed).unwrap();
        // Presence flags of the two nearest-part slots, then the poses where they stand.
        assert_eq!((obs[45], obs[55]), (f32::from(!placed.is_empty()), f32::from(placed.len() >= 2)), "seed {seed}");
        for (k, pose) in placed.iter().enumerate() {
            assert!(pose.rotation.angle_between(target.rotation) < 1e-3);
            let stands = e.world().part_state(e.placed[k]).unwrap().pose;
            assert!(
                stands.translation.distance(pose.translation) < 1e-3,
                "seed {seed}: part {k} moved at reset from {pose:?} to {stands:?}; target {target:?}; tcp {:?}",
                e.world().tcp_state().unwrap().pose
            );
            let course_below = (target.translation.z - pose.translation.z - 0.2).abs() < 1e-4;
            let beside = (target.translation.z - pose.translation.z).abs() < 1e-4;
            assert!(course_below || beside, "seed {seed}: part {k} neither beside nor one course under");
        }
        // The two nearest parts are shown where they stand, nearest first.
        let mut distances: Vec<f32> = placed.iter().map(|p| p.translation.distance(target.translation)).collect();
        distances.sort_by(f32::total_cmp);
        for (slot, distance) in distances.iter().take(2).enumerate() {
            let at = 46 + 10 * slot;
            let shown = Vector::new(obs[at], obs[at + 1], obs[at + 2]);
            assert!(
                placed.iter().any(|p| p.translation.distance(shown) < 1e-3)
                    && (shown.distance(target.translation) - distance).abs() < 1e-3,
                "seed {seed}: slot {slot} shows {shown:?}"
            );
        }
    }
    assert!(layouts.len() >= 6, "layouts seen: {layouts:?}");
    assert_eq!(courses.len(), 4, "courses seen: {courses:?}");
}

#[test]
fn relative_positions_are_the_tcp_the_part_and_the_nearest_parts_from_the_target() {
    let mut e = wall_env();
    let seed = (0..100).find(|s| e.placed_for_seed(*s).len() >= 2).expect("a structure with two parts");
    let obs = e.reset(seed).unwrap();
    let target = e.target_for_seed(seed).translation;
    let placed = e.placed_for_seed(seed);
    let relative = e.relative_positions();
    assert_eq!(relative.len(), 4);
    let offsets: Vec<Vector> = relative
        .iter()
        .map(|r| Vector::from_slice(&obs[r.point..r.point + 3]) - Vector::from_slice(&obs[r.origin..r.origin + 3]))
        .collect();
    let tcp = e.world().tcp_state().unwrap().pose.translation;
    let part = e.world().part_state(e.block).unwrap().pose.translation;
    assert!(offsets[0].distance(tcp - target) < 1e-4 && offsets[1].distance(part - target) < 1e-4, "{offsets:?}");
    // The slots show two of the placed parts (nearest first; these two are equally near).
    for offset in &offsets[2..] {
        assert!(placed.iter().any(|p| offset.distance(p.translation - target) < 1e-3), "{offset:?}");
    }
    assert!(offsets[2].distance(offsets[3]) > 0.1 && offsets[2].length() <= offsets[3].length() + 1e-4);
}

#[test]
fn the_scripted_controller_places_into_a_wall_without_disturbing_it() {
    let mut e = wall_env();
    let mut worst = 0.0f64;
    for seed in EVAL_STRUCTURES.start..EVAL_STRUCTURES.start + 6 {
        e.reset(seed).unwrap();
        for _ in 0..100 {
            let step = e.step(&e.scripted_action().unwrap()).unwrap();
            if let Some(err) = step.info.get(crate::info::FINAL_ERROR_M) {
                assert!(
                    *err < 0.01,
                    "seed {seed}: final error {err} m; target {:?}, placed {:?}, part at {:?}",
                    e.target_for_seed(seed).translation,
                    e.placed_for_seed(seed).iter().map(|p| p.translation).collect::<Vec<_>>(),
                    e.world().part_state(e.block).unwrap().pose.translation
                );
                worst = worst.max(step.info.get(crate::info::DISTURBANCE_M).copied().unwrap_or(0.0));
                break;
            }
        }
    }
    assert!(worst < 0.005, "placed parts moved {worst} m");
}

#[test]
fn the_wall_variant_passes_check_env_and_the_paper_starts_take_placed_parts_too() {
    mason_gym::check_env(&|| Ok(Box::new(wall_env()) as Box<dyn Env>), 1).unwrap();
    for variant in [PlacementVariant::Gnd, PlacementVariant::Air] {
        let config = PlacementConfig { placed_parts: 3, ..PlacementConfig::new(variant) };
        mason_gym::check_env(&|| Ok(Box::new(Placement::new(config.clone()).unwrap()) as Box<dyn Env>), 1)
            .unwrap_or_else(|e| panic!("{variant:?}: {e}"));
    }
}

#[test]
fn opening_the_gripper_terminates_with_the_final_cost() {
    let mut e = env(PlacementVariant::Air);
    e.reset(1).unwrap();
    let held = e.step(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]).unwrap();
    assert!(!held.terminated && !held.truncated);
    let mut open = [0.0f32; 7];
    open[6] = -1.0;
    let mut last = None;
    for _ in 0..10 {
        let step = e.step(&open).unwrap();
        let done = step.terminated;
        last = Some(step);
        if done {
            break;
        }
    }
    let last = last.unwrap();
    assert!(last.terminated, "releasing ends the episode");
    let phi_f = last.info["final_cost"];
    assert!(phi_f > 0.0 && phi_f <= 0.95 + 1e-6, "φ_f {phi_f}");
    assert!(f64::from(-last.reward) >= phi_f, "the last reward includes −φ_f");
    assert!(matches!(e.step(&open), Err(EnvError::NotReset)));
}

//! Integration tests of stability checks.

use mason_model::{PartLibrary, Plan};
use mason_sim::scenarios::running_bond;
use mason_stability::{Block, StabilityConfig, blocks_from_json, blocks_from_plan, sequence, settle};
use rapier3d::math::{Pose, Vector};

fn at(x: f32, y: f32, z: f32) -> Pose {
    Pose::from_translation(Vector::new(x, y, z))
}

/// Two flat blocks, the top one hanging `overhang` of its length past the lower one's edge.
fn overhang(overhang: f32) -> Vec<Block> {
    vec![Block::new([0.3, 0.2, 0.1], at(0.0, 0.0, 0.05)), Block::new([0.3, 0.2, 0.1], at(0.3 * overhang, 0.0, 0.15))]
}

#[test]
fn stable_wall_stands_and_settles() {
    let blocks = blocks_from_plan(&running_bond(1, 5, 4), &PartLibrary::default()).unwrap();
    let report = settle(&blocks, &StabilityConfig::default()).unwrap();
    assert!(report.stable, "{report:?}");
    assert!(report.max_displacement_mm < 1.0);
    assert!(report.first_movers.is_empty());
    assert!(report.settle_time_s.is_some_and(|t| t < 1.0), "settled at {:?}", report.settle_time_s);
}

#[test]
fn collapsing_overhang_is_unstable_and_the_top_block_moves_first() {
    let report = settle(&overhang(0.6), &StabilityConfig::default()).unwrap();
    assert!(!report.stable);
    assert_eq!(report.first_movers, [1]);
    assert!(report.parts[1].failed && !report.parts[0].failed, "{:?}", report.parts);
    assert!(report.parts[1].peak_speed_m_s > 0.3);
}

#[test]
fn sequence_finds_the_first_step_that_fails() {
    // A stable base of two blocks, then a block hanging 60 % over the edge.
    let mut blocks =
        vec![Block::new([0.3, 0.2, 0.1], at(0.0, 0.0, 0.05)), Block::new([0.3, 0.2, 0.1], at(0.4, 0.0, 0.05))];
    blocks.push(Block::new([0.3, 0.2, 0.1], at(0.4 + 0.18, 0.0, 0.15)));
    blocks.push(Block::new([0.3, 0.2, 0.1], at(0.0, 0.0, 0.15)));
    let report = sequence(&blocks, &StabilityConfig::default()).unwrap();
    assert!(!report.stable);
    assert_eq!(report.first_failure, Some(2));
    assert_eq!(report.steps.len(), 3, "stops at the first failure");
    assert!(report.steps[..2].iter().all(|s| s.stable));
}

/// A structure whose parts all sleep ends its simulation there: the outcome of 60 s is that of 5 s,
/// part for part.
#[test]
fn a_structure_at_rest_reports_the_same_for_any_longer_time() {
    let blocks: Vec<Block> = (0..3).map(|k| Block::new([0.3, 0.2, 0.1], at(0.0, 0.0, 0.05 + 0.1 * k as f32))).collect();
    let short = settle(&blocks, &StabilityConfig { seconds: 5.0, ..StabilityConfig::default() }).unwrap();
    let long = settle(&blocks, &StabilityConfig { seconds: 60.0, ..StabilityConfig::default() }).unwrap();
    assert!(short.stable);
    assert_eq!(short.parts, long.parts);
    assert_eq!(short.settle_time_s, long.settle_time_s);
}

/// The partial structures run side by side on several threads: the same steps as on one, up to
/// the first failure, and the progress counts each in order.
#[test]
fn a_sequence_on_several_threads_reports_what_one_thread_does() {
    let mut blocks: Vec<Block> =
        (0..5).map(|i| Block::new([0.3, 0.2, 0.1], at(f32::from(i as u8) * 0.304, 0.0, 0.05))).collect();
    blocks.push(Block::new([0.3, 0.2, 0.1], at(4.0 * 0.304 + 0.2, 0.0, 0.15)));
    blocks.push(Block::new([0.3, 0.2, 0.1], at(0.0, 0.0, 0.15)));
    let config = StabilityConfig::default();
    let cancel = mason_stability::Cancel::new();
    let one = mason_stability::sequence_with_progress(&blocks, &config, &cancel, 1, &mut |_| {}).unwrap();
    assert_eq!(one.first_failure, Some(5));
    for threads in [2, 3, 7] {
        let mut seen = Vec::new();
        let many =
            mason_stability::sequence_with_progress(&blocks, &config, &cancel, threads, &mut |k| seen.push(k)).unwrap();
        assert_eq!((&many.steps, many.first_failure), (&one.steps, one.first_failure), "{threads} threads");
        assert_eq!(seen, (1..=6).collect::<Vec<_>>(), "{threads} threads");
    }
}

#[test]
fn a_structure_that_stands_only_when_complete_fails_in_sequence() {
    // A cantilever (centre 30 mm past the edge below) counterweighted by a block placed after
    // it (their joint centre 35 mm inside the edge): complete it stands; in plan order step 1 tips.
    let blocks = vec![
        Block::new([0.3, 0.2, 0.1], at(0.0, 0.0, 0.05)),
        Block::new([0.3, 0.2, 0.1], at(0.18, 0.0, 0.15)),
        Block::new([0.3, 0.2, 0.1], at(0.05, 0.0, 0.25)),
    ];
    let whole = settle(&blocks, &StabilityConfig::default()).unwrap();
    assert!(whole.stable, "the complete structure stands: {whole:?}");
    assert_eq!(sequence(&blocks, &StabilityConfig::default()).unwrap().first_failure, Some(1));
}

#[test]
fn compas_boxes_of_any_size_are_read() {
    let text = r#"[{"dtype": "compas.geometry/Box", "data": {"frame": {"point": [0, 0, 0.25], "xaxis": [1, 0, 0], "yaxis": [0, 1, 0]}, "xsize": 0.5, "ysize": 0.5, "zsize": 0.5}, "guid": "a"}]"#;
    let blocks = blocks_from_json(text, "cube.json", &PartLibrary::default()).unwrap();
    assert_eq!(blocks[0].part.size_m, [0.5, 0.5, 0.5]);
    assert!(settle(&blocks, &StabilityConfig::default()).unwrap().stable);
}

#[test]
fn compas_frames_place_default_parts() {
    let text = r#"[{"dtype": "compas.geometry/Frame", "data": {"point": [0, 0, 0.05], "xaxis": [1, 0, 0], "yaxis": [0, 1, 0]}, "guid": "f"}]"#;
    let blocks = blocks_from_json(text, "frames.json", &PartLibrary::default()).unwrap();
    assert_eq!(blocks[0].part.size_m, [0.3, 0.2, 0.1]);
    assert!((blocks[0].pose.translation.z - 0.05).abs() < 1e-7);
}

#[test]
fn block_lists_and_plans_are_read() {
    let list = r#"{"blocks": [{"size_m": [0.4, 0.2, 0.1], "position_m": [0, 0, 0.05], "density_kg_m3": 2400}]}"#;
    let blocks = blocks_from_json(list, "blocks.json", &PartLibrary::default()).unwrap();
    assert!((blocks[0].part.mass_kg() - 19.2).abs() < 1e-3);
    let plan = Plan::from_json_str(r#"{"steps": [{"part": "box", "position_m": [0.8, 0, 0.05]}]}"#, "p").unwrap();
    let text = plan.to_json();
    assert_eq!(blocks_from_json(&text, "plan.json", &PartLibrary::default()).unwrap().len(), 1);
}

#[test]
fn bad_blocks_and_settings_are_errors() {
    let err = settle(&[Block::new([0.3, f32::NAN, 0.1], at(0.0, 0.0, 0.05))], &StabilityConfig::default()).unwrap_err();
    assert!(err.to_string().contains("block 0: size_m"), "{err}");
    let config = StabilityConfig { seconds: -1.0, ..StabilityConfig::default() };
    assert!(settle(&overhang(0.0), &config).unwrap_err().to_string().contains("seconds"));
    let err = blocks_from_json(
        r#"[{"size_m": [1, 1, 1], "position_m": [0, 0, 0], "orientation": {"w": 3, "x": 0, "y": 0, "z": 0}}]"#,
        "b.json",
        &PartLibrary::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("block 0: orientation"), "{err}");
}

/// Issue 40: a block 5 m under the ground was accepted and simulated as it was thrown out.
#[test]
fn blocks_below_the_ground_are_refused_as_plans_are() {
    let library = PartLibrary::default();
    let at = |z: f32| format!(r#"[{{"size_m": [0.3, 0.2, 0.1], "position_m": [0, 0, {z}]}}]"#);
    let sunk = blocks_from_json(&at(-5.0), "sunk.json", &library).unwrap();
    let err = settle(&sunk, &StabilityConfig::default()).unwrap_err().to_string();
    assert!(err.contains("block 0") && err.contains("below the ground"), "{err}");
    // Resting on it (to its tolerance) is fine.
    let resting = blocks_from_json(&at(0.0495), "resting.json", &library).unwrap();
    assert!(settle(&resting, &StabilityConfig::default()).unwrap().stable);
    // Issue 40: a block 5 km away was simulated and reported as a divergence.
    let far = [Block::new([0.3, 0.2, 0.1], Pose::from_translation(Vector::new(5000.0, 0.0, 0.05)))];
    let err = settle(&far, &StabilityConfig::default()).unwrap_err().to_string();
    assert!(err.contains("block 0") && err.contains("5000 m from the origin"), "{err}");
}

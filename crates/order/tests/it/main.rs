//! The build-order search on structures given out of order, impossible ones, and generated ones.

use mason_model::PartLibrary;
use mason_order::{OrderConfig, find_order};
use mason_stability::{Block, Cancel, blocks_from_plan};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rapier3d::math::{Pose, Vector};

fn default_wall() -> Vec<Block> {
    blocks_from_plan(&mason_construct::default_plan(), &PartLibrary::default()).unwrap()
}

fn flat(x: f32, y: f32, z: f32) -> Block {
    Block::new([0.3, 0.2, 0.1], Pose::from_translation(Vector::new(x, y, z)))
}

/// Every part after all those under it, and every partial structure standing.
fn assert_valid(blocks: &[Block], order: &[usize]) {
    let mut sorted = order.to_vec();
    sorted.sort();
    assert_eq!(sorted, (0..blocks.len()).collect::<Vec<_>>(), "{order:?} is not an order of every part");
    let under = mason_order::below(blocks);
    for (k, &part) in order.iter().enumerate() {
        for below in &under[part] {
            assert!(order[..k].contains(below), "part {part} placed before part {below} under it: {order:?}");
        }
    }
    let ordered: Vec<Block> = order.iter().map(|&i| blocks[i].clone()).collect();
    let sequence = mason_stability::sequence(&ordered, &Default::default()).unwrap();
    assert!(sequence.stable, "a partial structure falls: {sequence:?}");
}

#[test]
fn a_shuffled_wall_gets_an_order_the_robot_builds() {
    let wall = default_wall();
    let shuffled: Vec<Block> = [3, 0, 2, 1].iter().map(|&i| wall[i].clone()).collect();
    let report = find_order(&shuffled, &OrderConfig::default(), &Cancel::new()).unwrap();
    assert!(report.found, "{report:?}");
    assert_valid(&shuffled, &report.order);
    assert_eq!(report.order, [1, 3, 0, 2], "course by course, each in the given order");
    assert_eq!((report.builds, report.build_steps), (1, 4));
    assert!(report.stability_checks >= 4, "{report:?}");
}

#[test]
fn a_floating_part_is_named_and_so_is_what_rests_on_it() {
    let blocks = [flat(0.7, -0.2, 0.05), flat(0.7, 0.3, 0.45), flat(0.7, 0.3, 0.55)];
    let report = find_order(&blocks, &OrderConfig { robot: false, ..Default::default() }, &Cancel::new()).unwrap();
    assert!(!report.found);
    assert_eq!(report.order, [0]);
    let reasons: Vec<(usize, &str)> = report.unplaceable.iter().map(|u| (u.part, u.reason.as_str())).collect();
    assert_eq!(reasons, [(1, "floating"), (2, "waits_for")], "{report:?}");
    assert!(report.unplaceable[1].detail.contains("[1]"), "{report:?}");
}

/// A cantilever held by a counterweight laid on its inner end: the counterweight cannot come
/// first (it rests on the cantilever), and the cantilever alone tips over. No order exists. With
/// the counterweight, the whole stands: the physics judges partial structures, not the whole.
#[test]
fn a_cantilever_that_needs_its_counterweight_first_has_no_order() {
    let block = |size: [f32; 3], y: f32, z: f32, density: f32| {
        let mut b = Block::new(size, Pose::from_translation(Vector::new(0.7, y, z)));
        b.part.density_kg_m3 = density;
        b
    };
    let blocks = [
        block([0.2, 0.3, 0.1], 0.0, 0.05, 500.0),
        block([0.2, 0.6, 0.1], 0.35, 0.15, 500.0),
        block([0.2, 0.2, 0.1], 0.1, 0.25, 8000.0),
    ];
    assert!(mason_stability::settle(&blocks, &Default::default()).unwrap().stable, "the whole stands");
    let report = find_order(&blocks, &OrderConfig { robot: false, ..Default::default() }, &Cancel::new()).unwrap();
    assert!(!report.found, "{report:?}");
    assert_eq!(report.order, [0]);
    let reasons: Vec<(usize, &str)> = report.unplaceable.iter().map(|u| (u.part, u.reason.as_str())).collect();
    assert_eq!(reasons, [(1, "unstable"), (2, "waits_for")], "{report:?}");
}

#[test]
fn a_part_out_of_reach_is_named_unreachable() {
    let mut blocks = default_wall();
    let mut far = blocks[0].clone();
    far.pose.translation.x = 2.5;
    blocks.push(far);
    let report = find_order(&blocks, &OrderConfig::default(), &Cancel::new()).unwrap();
    assert!(!report.found);
    assert_eq!(report.order.len(), 5, "every part stands: the order is whole");
    let reasons: Vec<(usize, &str)> = report.unplaceable.iter().map(|u| (u.part, u.reason.as_str())).collect();
    assert_eq!(reasons, [(4, "unreachable")], "{report:?}");
}

/// Generated structures of every kind, shuffled: the physics-only search orders each so that every
/// partial structure stands, and gives the same order for the same input.
#[test]
fn generated_structures_shuffled_are_ordered_so_every_partial_structure_stands() {
    let library = PartLibrary::default();
    let config = mason_structures::GeneratorConfig::default();
    for seed in 0..8u64 {
        let structure = mason_structures::generate(seed, &config);
        let mut blocks = blocks_from_plan(&structure.plan, &library).unwrap();
        blocks.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
        let search = OrderConfig { robot: false, ..Default::default() };
        let report = find_order(&blocks, &search, &Cancel::new()).unwrap();
        assert!(report.found, "seed {seed} ({:?}): {report:?}", structure.kind);
        assert_valid(&blocks, &report.order);
        assert_eq!(find_order(&blocks, &search, &Cancel::new()).unwrap().order, report.order, "seed {seed}");
    }
}

#[test]
fn a_search_past_its_deadline_stops_with_an_error() {
    let blocks: Vec<Block> =
        (0..12).map(|i| flat(0.5 + 0.31 * (i % 4) as f32, 0.0, 0.05 + 0.1 * (i / 4) as f32)).collect();
    let cancel = Cancel::with_deadline(std::time::Duration::ZERO);
    let err = find_order(&blocks, &OrderConfig::default(), &cancel).unwrap_err();
    assert!(err.to_string().contains("deadline"), "{err}");
}

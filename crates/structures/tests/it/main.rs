//! Generated plans as a user would take them: `mason plan check` and `mason stability --sequence`.

use mason_model::{PartLibrary, PlanLimits};
use mason_stability::{StabilityConfig, blocks_from_plan, sequence};
use mason_structures::{GeneratorConfig, Kind, Stance, generate};

/// One seed of every kind and stance, and the first 100 seeds as they come (seeds 8, 42, 45, 49,
/// 51, 70 and 92 were half-bond walls whose third course fell).
fn sample_seeds() -> Vec<u64> {
    let config = GeneratorConfig::default();
    let mut seen = std::collections::HashSet::new();
    let mut seeds: Vec<u64> = (0..100).collect();
    for seed in 0..400u64 {
        let s = generate(seed, &config);
        if seen.insert((s.kind, s.stance)) {
            seeds.push(seed);
        }
    }
    assert_eq!(seen.len(), 7 * 2);
    seeds
}

#[test]
fn every_generated_plan_passes_the_plan_check_and_every_prefix_stands() {
    let config = GeneratorConfig::default();
    let library = PartLibrary::default();
    let stability = StabilityConfig { seconds: 2.0, ..StabilityConfig::default() };
    for seed in sample_seeds() {
        let s = generate(seed, &config);
        let name = s.describe(seed);
        s.plan.check(&library, &PlanLimits::default(), &name).unwrap_or_else(|e| panic!("{name}: {e}"));
        let blocks = blocks_from_plan(&s.plan, &library).unwrap();
        let report = sequence(&blocks, &stability).unwrap();
        assert!(
            report.stable,
            "{name}: the prefix to step {:?} falls: {:?}",
            report.first_failure,
            report.steps.last()
        );
        assert_eq!(report.steps.len(), s.plan.len());
    }
}

#[test]
fn walls_are_running_bond_and_piers_turn_every_course() {
    let config = GeneratorConfig::default();
    let find = |kind: Kind, stance: Stance| {
        (0..2000)
            .map(|seed| generate(seed, &config))
            .find(|s| s.kind == kind && s.stance == stance && s.plan.len() >= 4)
    };
    let pier = find(Kind::Pier, Stance::OnEdge).expect("an on-edge pier of two courses");
    let steps: Vec<_> = pier.plan.steps().collect();
    let angle = steps[0].orientation.angle_between(steps[2].orientation).to_degrees();
    assert!((angle - 90.0).abs() < 0.1, "the second course turns a quarter: {angle}°");
    let wall = (0..2000)
        .map(|seed| generate(seed, &config))
        .find(|s| s.kind == Kind::Wall && s.plan.steps().filter(|p| p.position_m.z > 0.15).count() >= 1)
        .expect("a wall of two courses");
    let course = |z: f32| wall.plan.steps().filter(move |p| (p.position_m.z - z).abs() < 1e-3).count();
    let (first, second) = (course(0.1), course(0.3));
    assert!(second == first || second + 1 == first, "{first} then {second}");
}

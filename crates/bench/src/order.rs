//! The build-order benchmark (`mason bench construction`): the search on the bundled plans and on
//! generated structures of about 10, 20 and 50 parts, each given shuffled.

use std::time::Instant;

use mason_model::{PartLibrary, Plan};
use mason_stability::{Cancel, blocks_from_plan};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use serde::Serialize;

use mason_order::{OrderConfig, OrderError, find_order};

/// A structure to order and build.
#[derive(Clone, Debug)]
pub struct Case {
    /// Its name in the report.
    pub name: String,
    /// The plan in a buildable order (course by course).
    pub plan: Plan,
    /// The same parts shuffled, as a person might have drawn them.
    pub shuffled: Plan,
}

fn case(name: &str, plan: Plan, seed: u64) -> Case {
    let mut shuffled = plan.clone();
    shuffled.steps.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
    Case { name: name.to_owned(), plan, shuffled }
}

/// The first generated structure (seeds from 0) of at least `parts` parts, or the largest of the
/// first 2,000 (the generator's largest have 18).
fn generated(parts: usize) -> (u64, Plan) {
    let config = mason_structures::GeneratorConfig::default();
    let plans = (0..2000).map(|seed| (seed, mason_structures::generate(seed, &config).plan));
    let mut largest = (0, Plan { name: String::new(), steps: Vec::new() });
    for (seed, plan) in plans {
        if plan.len() >= parts {
            return (seed, plan);
        }
        if plan.len() > largest.1.len() {
            largest = (seed, plan);
        }
    }
    largest
}

/// Running-bond walls of parts on edge, each given as its courses' part counts, square to the
/// robot at 0.75 m, their bearings spread from −150° to 30° (clear of the pickup station at 82°).
fn ring_of_walls(walls: &[&[usize]]) -> Plan {
    let on_edge = glam::Quat::from_xyzw(0.5, 0.5, 0.5, 0.5);
    let (length, height, radius) = (0.304_f32, 0.2_f32, 0.75_f32);
    let mut steps = Vec::new();
    for (w, courses) in walls.iter().enumerate() {
        let bearing = (-150.0 + 180.0 * w as f32 / (walls.len().max(2) - 1) as f32).to_radians();
        let (s, c) = bearing.sin_cos();
        let q = glam::Quat::from_rotation_z(bearing) * on_edge;
        for (course, &count) in courses.iter().enumerate() {
            // Every second course a quarter of a part along: each part rests on two.
            let shift = if course % 2 == 1 { 0.25 } else { 0.0 };
            for k in 0..count {
                let along = (k as f32 - (count as f32 - 1.0) / 2.0 + shift) * length;
                let position = [radius * c - along * s, radius * s + along * c, height * (course as f32 + 0.5)];
                steps.push(mason_model::PlanStep {
                    part: mason_model::DEFAULT_PART.into(),
                    position_m: position.map(f64::from),
                    orientation: mason_model::Quaternion { w: q.w.into(), x: q.x.into(), y: q.y.into(), z: q.z.into() },
                });
            }
        }
    }
    Plan { name: format!("{} parts in {} walls", steps.len(), walls.len()), steps }
}

/// The bundled plans, generated structures of 10 and (the generator's largest) 18 parts, and 50
/// parts in three running-bond walls around the robot.
pub fn cases() -> Vec<Case> {
    let bundled = |text: &str, name: &str| Plan::from_toml_str(text, name).expect("the bundled plans parse");
    let (seed10, ten) = generated(10);
    let (seed20, twenty) = generated(20);
    vec![
        case("default_wall", bundled(include_str!("../../../assets/plans/default_wall.toml"), "default_wall"), 1),
        case("tall_wall", bundled(include_str!("../../../assets/plans/tall_wall.toml"), "tall_wall"), 2),
        case("edge_tower", bundled(include_str!("../../../assets/plans/edge_tower.toml"), "edge_tower"), 3),
        case(&format!("generated seed {seed10} ({} parts)", ten.len()), ten, 4),
        case(&format!("generated seed {seed20} ({} parts)", twenty.len()), twenty, 5),
        case("three walls (50 parts)", ring_of_walls(&[&[4, 4, 4, 4], &[4, 4, 4, 4, 2], &[4, 4, 4, 4]]), 6),
    ]
}

/// The search's figures on one case.
#[derive(Clone, Debug, Serialize)]
pub struct OrderFigures {
    /// The case.
    pub name: String,
    /// Its parts.
    pub parts: usize,
    /// Whether an order was found, and the search's counts (the last run's).
    pub found: bool,
    /// Partial structures simulated.
    pub stability_checks: usize,
    /// Robot builds simulated.
    pub builds: usize,
    /// Parts that could not be placed, as `part: reason`.
    pub unplaceable: Vec<String>,
    /// Wall-clock seconds of the search: the median and every run.
    pub wall_s: crate::Median,
}

/// The search on each case's shuffled parts, `runs` times, with the robot's confirmation
/// unless `physics_only`.
pub fn order_times(cases: &[Case], runs: usize, physics_only: bool) -> Result<Vec<OrderFigures>, OrderError> {
    let library = PartLibrary::default();
    let config = OrderConfig { robot: !physics_only, ..OrderConfig::default() };
    cases
        .iter()
        .map(|case| {
            let blocks = blocks_from_plan(&case.shuffled, &library)?;
            let mut times = Vec::new();
            let mut last = None;
            for _ in 0..runs.max(1) {
                let started = Instant::now();
                last = Some(find_order(&blocks, &config, &Cancel::new())?);
                times.push(started.elapsed().as_secs_f64());
            }
            let report = last.expect("at least one run");
            eprintln!("order search, physics only: {} ({} parts): {:.2} s", case.name, blocks.len(), times[0]);
            Ok(OrderFigures {
                name: case.name.clone(),
                parts: blocks.len(),
                found: report.found,
                stability_checks: report.stability_checks,
                builds: report.builds,
                unplaceable: report.unplaceable.iter().map(|u| format!("{}: {}", u.part, u.reason)).collect(),
                wall_s: crate::median(times),
            })
        })
        .collect()
}

//! The physics benchmark (`mason bench physics`): the reference scenes of [`mason_sim::scenarios`]
//! timed over several runs on one core, with the targets they are held to.

use crate::{Median, median};
use serde::Serialize;

use mason_sim::{SimConfig, SimError, scenarios};

/// What the physics benchmark measures.
#[derive(Clone, Debug)]
pub struct PhysicsBench {
    /// Runs per scene; medians are reported.
    pub runs: usize,
    /// Wall sizes to settle, blocks ([`wall_layout`]).
    pub walls: Vec<usize>,
    /// Simulated seconds of the `reach` and `wall` scenes.
    pub seconds: f32,
    /// Let resting blocks sleep in the `wall` scenes (peers without sleeping keep them awake).
    pub sleeping: bool,
    /// Settings of the `reach` and `hold` scenes (the walls use [`SimConfig::structures`]).
    pub robot: SimConfig,
}

/// The figures of [`physics`], as `mason bench physics` prints them.
#[derive(Clone, Debug, Serialize)]
pub struct PhysicsReport {
    /// Threads the scenes ran on.
    pub threads: usize,
    /// Whether the wall scenes let resting blocks sleep.
    pub wall_sleeping: bool,
    /// Runs per scene.
    pub runs: usize,
    /// Physics step of the `reach` and `hold` scenes, s.
    pub physics_dt_s: f32,
    /// The arm reaching under servo control.
    pub reach: ReachFigures,
    /// The grasped block carried: rate and drift.
    pub hold: HoldFigures,
    /// Walls settling.
    pub wall: Vec<WallFigures>,
    /// The targets, each met or not.
    pub targets: PhysicsTargets,
}

/// The reach scene's rate.
#[derive(Clone, Debug, Serialize)]
pub struct ReachFigures {
    /// Physics steps per second.
    pub steps_per_s: Median,
    /// Simulated seconds per wall-clock second: the rate that compares physics steps of different
    /// lengths.
    pub real_time_factor: Median,
    /// Simulated seconds.
    pub seconds: f32,
}

/// The hold scene: its rate over the runs, and its drift (the same every run).
#[derive(Clone, Debug, Serialize)]
pub struct HoldFigures {
    /// Physics steps per second.
    pub steps_per_s: Median,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: Median,
    /// The drift, forces and travel.
    #[serde(flatten)]
    pub outcome: scenarios::HoldOutcome,
    /// Physics steps of one run.
    pub physics_steps: u64,
}

/// One wall settling.
#[derive(Clone, Debug, Serialize)]
pub struct WallFigures {
    /// Blocks in the wall.
    pub blocks: usize,
    /// Wall-clock seconds.
    pub wall_s: Median,
    /// Simulated over wall-clock seconds.
    pub real_time_factor: Median,
    /// Largest block displacement, mm (the same every run).
    pub max_displacement_mm: f32,
}

/// The physics targets (the throughput issue's): `None` where the wall size was not run.
#[derive(Clone, Debug, Serialize)]
pub struct PhysicsTargets {
    /// The held block drifts at most 1 mm.
    pub hold_drift_mm_at_most_1: bool,
    /// … and at most 0.2°.
    pub hold_drift_deg_at_most_0_2: bool,
    /// The hold scene runs at least 30,000 physics steps/s (set at 240 Hz: `None` at other rates).
    pub hold_steps_per_s_at_least_30000: Option<bool>,
    /// A 100-block wall settles with no block moving over 1 mm.
    pub wall_100_max_displacement_mm_at_most_1: Option<bool>,
    /// A 1000-block wall settles 5 s in at most 2 s.
    pub wall_1000_wall_s_at_most_2: Option<bool>,
}

/// Walls, courses and blocks per course of the benchmark's wall of `blocks` blocks: two courses up
/// to 10 blocks, ten courses up to 100, then walls of 10 × 10.
pub fn wall_layout(blocks: usize) -> (usize, usize, usize) {
    match blocks {
        0..=10 => (1, 2, blocks.div_ceil(2).max(1)),
        11..=100 => (1, 10, blocks.div_ceil(10)),
        _ => (blocks.div_ceil(100), 10, 10),
    }
}

/// Runs the reach, hold and wall scenes `bench.runs` times each.
pub fn physics(bench: &PhysicsBench) -> Result<PhysicsReport, SimError> {
    let runs = bench.runs.max(1);
    let dt = f64::from(bench.robot.physics_dt_s);
    let reach =
        (0..runs as u64).map(|seed| Ok(scenarios::reach(bench.robot.clone(), bench.seconds, seed)?.steps_per_s));
    let reach = reach.collect::<Result<Vec<_>, SimError>>()?;
    let holds = (0..runs).map(|_| scenarios::hold(bench.robot.clone())).collect::<Result<Vec<_>, _>>()?;
    // Drift is deterministic; only the timings vary between runs.
    let h = holds[0].clone();
    let hold = HoldFigures {
        steps_per_s: median(holds.iter().map(|h| h.steps_per_s).collect()),
        real_time_factor: median(holds.iter().map(|h| h.steps_per_s * dt).collect()),
        outcome: h.outcome,
        physics_steps: h.physics_steps,
    };
    let mut walls = Vec::new();
    for &blocks in &bench.walls {
        let (w, c, b) = wall_layout(blocks);
        let plan = scenarios::running_bond(w, c, b);
        let config = SimConfig { sleeping: bench.sleeping, ..SimConfig::structures() };
        let reports = (0..runs)
            .map(|_| scenarios::settle(&plan, config.clone(), bench.seconds))
            .collect::<Result<Vec<_>, _>>()?;
        walls.push(WallFigures {
            blocks: plan.len(),
            max_displacement_mm: reports[0].max_displacement_mm,
            wall_s: median(reports.iter().map(|r| r.wall_s).collect()),
            real_time_factor: median(reports.iter().map(|r| r.real_time_factor).collect()),
        });
    }
    let find = |n: usize| walls.iter().find(|w| w.blocks == n);
    let targets = PhysicsTargets {
        hold_drift_mm_at_most_1: hold.outcome.drift_mm <= 1.0,
        hold_drift_deg_at_most_0_2: hold.outcome.drift_deg <= 0.2,
        hold_steps_per_s_at_least_30000: (bench.robot.physics_dt_s == SimConfig::default().physics_dt_s)
            .then_some(hold.steps_per_s.median >= 30_000.0),
        wall_100_max_displacement_mm_at_most_1: find(100).map(|w| w.max_displacement_mm <= 1.0),
        wall_1000_wall_s_at_most_2: find(1000).map(|w| w.wall_s.median <= 2.0),
    };
    Ok(PhysicsReport {
        threads: 1,
        wall_sleeping: bench.sleeping,
        runs,
        physics_dt_s: bench.robot.physics_dt_s,
        reach: ReachFigures {
            real_time_factor: median(reach.iter().map(|r| r * dt).collect()),
            steps_per_s: median(reach),
            seconds: bench.seconds,
        },
        hold,
        wall: walls,
        targets,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_layouts_hold_the_blocks_asked_for() {
        for blocks in [1, 10, 11, 100, 1000] {
            let (w, c, b) = wall_layout(blocks);
            assert!(w * c * b >= blocks, "{blocks}: {w} × {c} × {b}");
        }
        assert_eq!(wall_layout(1000), (10, 10, 10));
    }
}

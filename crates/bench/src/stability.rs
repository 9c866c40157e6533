//! The settle half of `mason bench stability`: wall-clock seconds to settle running-bond walls of
//! several sizes for the default time, with their outcome.

use crate::sim::wall_layout;
use crate::{Median, median};
use mason_sim::scenarios::running_bond;
use serde::Serialize;

use mason_stability::{StabilityConfig, StabilityError, blocks_from_plan, settle};

/// One wall settled `runs` times.
#[derive(Clone, Debug, Serialize)]
pub struct SettleFigures {
    /// Blocks in the wall.
    pub blocks: usize,
    /// Simulated seconds.
    pub seconds: f32,
    /// Wall-clock seconds.
    pub wall_s: Median,
    /// Whether it stood (the same every run).
    pub stable: bool,
    /// Largest displacement, mm.
    pub max_displacement_mm: f32,
}

/// Settles a wall of each size in `blocks` ([`wall_layout`]) `runs` times with the default
/// settings.
pub fn settle_walls(blocks: &[usize], runs: usize) -> Result<Vec<SettleFigures>, StabilityError> {
    let config = StabilityConfig::default();
    blocks
        .iter()
        .map(|&n| {
            let (w, c, b) = wall_layout(n);
            let structure = blocks_from_plan(&running_bond(w, c, b), &Default::default())?;
            let reports = (0..runs.max(1)).map(|_| settle(&structure, &config)).collect::<Result<Vec<_>, _>>()?;
            Ok(SettleFigures {
                blocks: structure.len(),
                seconds: config.seconds,
                wall_s: median(reports.iter().map(|r| r.wall_s).collect()),
                stable: reports[0].stable,
                max_displacement_mm: reports[0].max_displacement_mm,
            })
        })
        .collect()
}

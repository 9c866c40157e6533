//! The search: geometry first, the physics to confirm each partial structure, the robot to
//! confirm the order.

use std::time::Instant;

use mason_construct::{BuildConfig, Builder, ConstructError, Failure, ScriptedPlacer};
use mason_stability::{Block, Cancel, StabilityConfig, StabilityError};
use serde::Serialize;

use crate::geometry::{below, bottom_m, neighbours};

/// Parts whose lowest corners differ by less than this are on one level: the search places a
/// level before the next, and within one keeps the given order.
const LEVEL_M: f32 = 0.01;

/// A part resting on nothing this far above the ground floats.
const FLOATING_M: f32 = 0.005;

/// Parts this close to one another are in the way of the gripper placing either (the open
/// fingers stand 13 mm past a part's side).
const GRIPPER_GAP_M: f32 = 0.03;

/// How the search runs.
#[derive(Clone, Debug)]
pub struct OrderConfig {
    /// The check every partial structure must pass (`mason stability`'s defaults).
    pub stability: StabilityConfig,
    /// Confirm the order with the robot (a build with the scripted placer). Default true.
    pub robot: bool,
    /// The robot's settings for that build, in the frame the blocks are given in.
    pub build: BuildConfig,
    /// Times a part the robot could not place is moved ahead of its neighbours and the search
    /// run again. Default 3.
    pub max_repairs: usize,
}

impl Default for OrderConfig {
    fn default() -> Self {
        Self { stability: StabilityConfig::default(), robot: true, build: BuildConfig::default(), max_repairs: 3 }
    }
}

/// A part no order found could place, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Unplaceable {
    /// Its index in the input.
    pub part: usize,
    /// `floating` (nothing under it, above the ground), `unstable` (the partial structure with it
    /// does not stand), `waits_for` (a part under it cannot be placed), or the robot's reason as
    /// `mason build` names it (`unreachable`, `no_ik_solution`, `not_graspable`, `collision`, …).
    pub reason: String,
    /// What and where, for a person.
    pub detail: String,
}

/// The search's answer.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OrderReport {
    /// Whether every part can be placed in [`OrderReport::order`].
    pub found: bool,
    /// The build order, as indices into the input: every part when found, else those the search
    /// could place, in their order.
    pub order: Vec<usize>,
    /// The parts that cannot be placed, and why (empty when found).
    pub unplaceable: Vec<Unplaceable>,
    /// Partial structures simulated.
    pub stability_checks: usize,
    /// Robot builds simulated, and their steps in all.
    pub builds: usize,
    /// Steps those builds simulated.
    pub build_steps: usize,
    /// Wall-clock time, s.
    pub wall_s: f64,
}

/// What stops a search.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OrderError {
    /// A block or setting out of range, or a simulation that failed.
    #[error(transparent)]
    Stability(#[from] StabilityError),
    /// The robot's build could not be set up, or was stopped.
    #[error(transparent)]
    Build(#[from] ConstructError),
}

/// Whether a robot failure could go away in another order.
fn order_dependent(failure: Option<&Failure>) -> bool {
    !matches!(failure, Some(Failure::NotGraspable { .. } | Failure::Unreachable { .. } | Failure::NoIkSolution { .. }))
}

fn reason_name(failure: Option<&Failure>) -> String {
    failure
        .and_then(|f| serde_json::to_value(f).ok())
        .and_then(|v| v["reason"].as_str().map(str::to_owned))
        .unwrap_or_else(|| "out_of_tolerance".into())
}

/// Finds an order of `blocks` (their poses the targets, in the robot's frame when
/// [`OrderConfig::robot`] is set) in which each partial structure stands and the robot places every
/// part; `cancel` stops it (a deadline, a client that hung up).
pub fn find_order(blocks: &[Block], config: &OrderConfig, cancel: &Cancel) -> Result<OrderReport, OrderError> {
    let started = Instant::now();
    mason_stability::check_structure(blocks, &config.stability)?;
    let mut waits_for = below(blocks);
    let near = neighbours(blocks, GRIPPER_GAP_M);
    let mut report = OrderReport {
        found: false,
        order: Vec::new(),
        unplaceable: Vec::new(),
        stability_checks: 0,
        builds: 0,
        build_steps: 0,
        wall_s: 0.0,
    };
    for round in 0..=config.max_repairs {
        let (order, stuck) = stable_order(blocks, &waits_for, &config.stability, cancel, &mut report)?;
        report.order = order;
        report.unplaceable = stuck;
        if !report.unplaceable.is_empty() || !config.robot || blocks.is_empty() {
            break;
        }
        let order = report.order.clone();
        let failed = robot_failures(blocks, &order, config, cancel, &mut report)?;
        let Some((part, failure, _)) = failed.first().cloned() else { break };
        let repairable = order_dependent(failure.as_ref()) && round < config.max_repairs;
        // Move the part ahead of the neighbours placed before it, unless one of them lies under it.
        let ahead: Vec<usize> = report.order[..report.order.iter().position(|&p| p == part).unwrap_or(0)]
            .iter()
            .copied()
            .filter(|q| near[part].contains(q) && !depends_on(&waits_for, part, *q))
            .collect();
        if !repairable || ahead.is_empty() {
            report.unplaceable = failed
                .into_iter()
                .map(|(part, failure, detail)| Unplaceable { part, reason: reason_name(failure.as_ref()), detail })
                .collect();
            break;
        }
        for q in ahead {
            waits_for[q].push(part);
        }
    }
    report.found = report.unplaceable.is_empty() && report.order.len() == blocks.len();
    report.wall_s = started.elapsed().as_secs_f64();
    Ok(report)
}

/// Whether `part` waits, directly or through others, for `other`.
fn depends_on(waits_for: &[Vec<usize>], part: usize, other: usize) -> bool {
    let mut stack = vec![part];
    let mut seen = vec![false; waits_for.len()];
    while let Some(p) = stack.pop() {
        for &q in &waits_for[p] {
            if q == other {
                return true;
            }
            if !std::mem::replace(&mut seen[q], true) {
                stack.push(q);
            }
        }
    }
    false
}

/// Places, one at a time, the first ready part (all it waits for placed; lowest level first, then
/// the given order) whose partial structure stands. Returns the order and, when it stops short,
/// why each remaining part cannot be placed.
fn stable_order(
    blocks: &[Block],
    waits_for: &[Vec<usize>],
    stability: &StabilityConfig,
    cancel: &Cancel,
    report: &mut OrderReport,
) -> Result<(Vec<usize>, Vec<Unplaceable>), OrderError> {
    let n = blocks.len();
    let level: Vec<i64> = blocks.iter().map(|b| (bottom_m(b) / LEVEL_M).floor() as i64).collect();
    let mut placed = vec![false; n];
    let mut order: Vec<usize> = Vec::with_capacity(n);
    while order.len() < n {
        let mut ready: Vec<usize> = (0..n).filter(|&i| !placed[i] && waits_for[i].iter().all(|&j| placed[j])).collect();
        ready.sort_by_key(|&i| (level[i], i));
        let mut refused = Vec::new();
        let mut next = None;
        for &candidate in &ready {
            let prefix: Vec<Block> = order.iter().chain([&candidate]).map(|&i| blocks[i].clone()).collect();
            let verdict = mason_stability::settle_within(&prefix, stability, cancel)?;
            report.stability_checks += 1;
            if verdict.stable {
                next = Some(candidate);
                break;
            }
            let movers: Vec<usize> =
                verdict.first_movers.iter().map(|&m| order.get(m).copied().unwrap_or(candidate)).collect();
            refused.push((candidate, movers, verdict.max_displacement_mm));
        }
        let Some(part) = next else {
            return Ok((order, stuck(blocks, waits_for, &placed, &refused)));
        };
        placed[part] = true;
        order.push(part);
    }
    Ok((order, Vec::new()))
}

/// Why each part not placed cannot be: those tried did not stand; the others wait for them.
fn stuck(
    blocks: &[Block],
    waits_for: &[Vec<usize>],
    placed: &[bool],
    refused: &[(usize, Vec<usize>, f32)],
) -> Vec<Unplaceable> {
    let mut out: Vec<Unplaceable> = refused
        .iter()
        .map(|(part, movers, moved_mm)| {
            let floating = waits_for[*part].is_empty() && bottom_m(&blocks[*part]) > FLOATING_M;
            let (reason, detail) = if floating {
                (
                    "floating",
                    format!(
                        "nothing under it: its lowest corner is {:.3} m above the ground",
                        bottom_m(&blocks[*part])
                    ),
                )
            } else {
                (
                    "unstable",
                    format!(
                        "the structure with it does not stand: parts {movers:?} move first, up to {moved_mm:.1} mm"
                    ),
                )
            };
            Unplaceable { part: *part, reason: reason.into(), detail }
        })
        .collect();
    for part in (0..blocks.len()).filter(|&i| !placed[i] && !refused.iter().any(|r| r.0 == i)) {
        let missing: Vec<usize> = waits_for[part].iter().copied().filter(|&j| !placed[j]).collect();
        out.push(Unplaceable {
            part,
            reason: "waits_for".into(),
            detail: format!("it rests on parts {missing:?}, which cannot be placed first"),
        });
    }
    out.sort_by_key(|u| u.part);
    out
}

/// The robot's build of `order`: the failed steps' parts (input indices), with the failure.
fn robot_failures(
    blocks: &[Block],
    order: &[usize],
    config: &OrderConfig,
    cancel: &Cancel,
    report: &mut OrderReport,
) -> Result<Vec<(usize, Option<Failure>, String)>, OrderError> {
    let (library, plan) = mason_stability::plan_from_blocks("build order", order.iter().map(|&i| &blocks[i]));
    let mut builder = Builder::with_library(config.build.clone(), library)?;
    let token = cancel.clone();
    builder.set_stop(Box::new(move || token.stop_reason()));
    let built = builder.build(&plan, &mut ScriptedPlacer, &mut |_, _| {})?;
    report.builds += 1;
    report.build_steps += built.steps.len();
    Ok(built
        .steps
        .iter()
        .filter(|s| !s.success)
        .map(|s| {
            let detail = s.failure.as_ref().map_or_else(
                || {
                    format!(
                        "placed {:.1} mm and {:.1}° off, earlier parts moved {:.1} mm",
                        s.position_error_mm.unwrap_or(f32::NAN),
                        s.rotation_error_deg.unwrap_or(f32::NAN),
                        s.disturbance_mm
                    )
                },
                ToString::to_string,
            );
            (order[s.step], s.failure.clone(), detail)
        })
        .collect())
}

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mason_sim::{SimConfig, World, rotation_between};
use rapier3d::math::Pose;
use serde::{Deserialize, Serialize};

use crate::{Block, StabilityError};

/// Thresholds and duration of a stability check.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StabilityConfig {
    /// Simulated seconds. Default 5.
    pub seconds: f32,
    /// A part displaced more than this (mm) makes the structure unstable. Default 5.
    pub max_displacement_mm: f32,
    /// A part turned more than this (degrees) makes the structure unstable. Default 2.
    pub max_rotation_deg: f32,
    /// A part counts as having started to move once displaced this much (mm); the earliest such
    /// parts are where a failure starts. Default 1.
    pub moved_threshold_mm: f32,
    /// The structure has settled once every part is slower than this (m/s). Default 0.005.
    pub settled_speed_m_s: f32,
    /// Physics settings. Default: [`SimConfig::structures`] (4 substeps for tall stacks).
    pub sim: SimConfig,
}

impl Default for StabilityConfig {
    fn default() -> Self {
        Self {
            seconds: 5.0,
            max_displacement_mm: 5.0,
            max_rotation_deg: 2.0,
            moved_threshold_mm: 1.0,
            settled_speed_m_s: 0.005,
            sim: SimConfig::structures(),
        }
    }
}

impl StabilityConfig {
    fn check(&self) -> Result<(), StabilityError> {
        let bad = |what: &str, problem: String| Err(StabilityError::Invalid { what: what.into(), problem });
        let max = mason_model::limits::MAX_SIMULATED_S;
        if !(self.seconds.is_finite() && self.seconds > 0.0 && self.seconds <= max) {
            return bad("seconds", format!("{}: expected (0, {max}] seconds", self.seconds));
        }
        for (name, v) in [
            ("max_displacement_mm", self.max_displacement_mm),
            ("max_rotation_deg", self.max_rotation_deg),
            ("moved_threshold_mm", self.moved_threshold_mm),
            ("settled_speed_m_s", self.settled_speed_m_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, format!("{v}: expected a positive number"));
            }
        }
        Ok(())
    }
}

/// How one part fared.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PartOutcome {
    /// Index in the structure.
    pub index: usize,
    /// Box edge lengths, m.
    pub size_m: [f32; 3],
    /// Start position, m.
    pub initial_position_m: [f32; 3],
    /// Final position, m.
    pub final_position_m: [f32; 3],
    /// Final orientation, quaternion `[x, y, z, w]`.
    pub final_quaternion_xyzw: [f32; 4],
    /// Distance from start to end, mm.
    pub displacement_mm: f32,
    /// Rotation from start to end, degrees.
    pub rotation_deg: f32,
    /// Largest speed during the simulation, m/s.
    pub peak_speed_m_s: f32,
    /// When the part first moved past the moved threshold, s.
    pub moved_at_s: Option<f32>,
    /// Whether it exceeds the displacement or rotation threshold.
    pub failed: bool,
}

impl PartOutcome {
    /// The final pose.
    pub fn final_pose(&self) -> Pose {
        let q = self.final_quaternion_xyzw;
        Pose::from_parts(self.final_position_m.into(), rapier3d::math::Rotation::from_xyzw(q[0], q[1], q[2], q[3]))
    }
}

/// The verdict on a structure.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StabilityReport {
    /// Whether every part stayed within the thresholds.
    pub stable: bool,
    /// Parts that started to move first (indices): where a failure starts. Empty if none moved.
    pub first_movers: Vec<usize>,
    /// Time after which every part stayed slower than the settled speed; `None` if still moving.
    pub settle_time_s: Option<f32>,
    /// Largest displacement, mm.
    pub max_displacement_mm: f32,
    /// Largest rotation, degrees.
    pub max_rotation_deg: f32,
    /// Simulated seconds.
    pub seconds: f32,
    /// Wall-clock seconds the simulation took.
    pub wall_s: f64,
    /// The thresholds used, mm and degrees.
    pub thresholds: [f32; 2],
    /// Every part, in structure order.
    pub parts: Vec<PartOutcome>,
}

/// Stops a check early, when its deadline passes or when [`Cancel::cancel`] is called (by a server
/// whose client has gone). Clones share the flag.
#[derive(Clone, Debug, Default)]
pub struct Cancel {
    flag: Arc<AtomicBool>,
    deadline: Option<Instant>,
}

impl Cancel {
    /// Never cancelled unless [`Cancel::cancel`] is called.
    pub fn new() -> Self {
        Self::default()
    }

    /// Cancelled once `budget` of wall-clock time has passed from now.
    pub fn with_deadline(budget: Duration) -> Self {
        Self { flag: Arc::default(), deadline: Some(Instant::now() + budget) }
    }

    /// Asks the check to stop at its next physics step.
    pub fn cancel(&self) {
        self.flag.store(true, Ordering::Relaxed);
    }

    /// [`StabilityError::Stopped`]'s reason when the deadline passed.
    pub const DEADLINE: &'static str = "deadline passed";
    /// [`StabilityError::Stopped`]'s reason when [`Cancel::cancel`] was called.
    pub const CANCELLED: &'static str = "cancelled";

    /// Why the check should stop now, if it should. A passed deadline wins: whoever cancels when
    /// it passes (a server's own timeout) is then reported as the deadline.
    pub fn stop_reason(&self) -> Option<&'static str> {
        if self.deadline.is_some_and(|d| Instant::now() >= d) {
            Some(Self::DEADLINE)
        } else if self.flag.load(Ordering::Relaxed) {
            Some(Self::CANCELLED)
        } else {
            None
        }
    }
}

/// Interpenetration beyond which two blocks are a modelling error, not a structure: the solver
/// would throw them apart (and coincident copies cost it memory for every pair).
pub const MAX_INTERPENETRATION_M: f32 = 0.01;

/// Checks the settings, every block and the structure's size, and that no two blocks overlap by
/// more than [`MAX_INTERPENETRATION_M`].
pub fn check_structure(blocks: &[Block], config: &StabilityConfig) -> Result<(), StabilityError> {
    use mason_model::limits::MAX_PARTS;
    config.check()?;
    if blocks.len() > MAX_PARTS {
        return Err(StabilityError::Invalid {
            what: "structure".into(),
            problem: format!("{} parts: at most {MAX_PARTS}", blocks.len()),
        });
    }
    let ground_tolerance_m = mason_model::PlanLimits::default().ground_tolerance_m;
    for (i, b) in blocks.iter().enumerate() {
        b.check(i)?;
        // A block past the divergence bound would be reported as a divergence after its first
        // step (issue 40: a block 5 km away): it is bad input.
        let far = config.sim.divergence.max_distance_m;
        if b.pose.translation.length() > far {
            return Err(StabilityError::Invalid {
                what: format!("block {i}"),
                problem: format!(
                    "{:.0} m from the origin: expected within {far} m (the simulation's divergence.max_distance_m)",
                    b.pose.translation.length()
                ),
            });
        }
        // As plans: a part in the ground would be thrown out of it, not settle.
        let lowest = b.pose.translation.z + b.part.vertical_extent(b.pose.rotation).0;
        if lowest < -ground_tolerance_m {
            return Err(StabilityError::Invalid {
                what: format!("block {i}"),
                problem: format!(
                    "it reaches {:.1} mm below the ground (z = 0): at most {} mm",
                    -lowest * 1e3,
                    ground_tolerance_m * 1e3
                ),
            });
        }
    }
    let shapes: Vec<_> = blocks
        .iter()
        .map(|b| (rapier3d::parry::shape::Cuboid::new(b.part.half_extents_m()), b.part.half_extents_m().length()))
        .collect();
    for j in 1..blocks.len() {
        for i in 0..j {
            let (a, b) = (&blocks[i].pose, &blocks[j].pose);
            if a.translation.distance(b.translation) > shapes[i].1 + shapes[j].1 {
                continue;
            }
            let contact = rapier3d::parry::query::contact(a, &shapes[i].0, b, &shapes[j].0, 0.0)
                .expect("parry supports cuboid-cuboid contacts");
            if let Some(c) = contact.filter(|c| c.dist < -MAX_INTERPENETRATION_M) {
                return Err(StabilityError::Invalid {
                    what: format!("blocks {i} and {j}"),
                    problem: format!(
                        "they interpenetrate by {:.1} mm: at most {} mm",
                        -c.dist * 1e3,
                        MAX_INTERPENETRATION_M * 1e3
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Simulates the blocks (no robot) and reports how each moved.
pub fn settle(blocks: &[Block], config: &StabilityConfig) -> Result<StabilityReport, StabilityError> {
    settle_within(blocks, config, &Cancel::new())
}

/// [`settle`], stopping with [`StabilityError::Stopped`] when `cancel` says so.
pub fn settle_within(
    blocks: &[Block],
    config: &StabilityConfig,
    cancel: &Cancel,
) -> Result<StabilityReport, StabilityError> {
    check_structure(blocks, config)?;
    simulate(blocks, config, cancel)
}

fn simulate(blocks: &[Block], config: &StabilityConfig, cancel: &Cancel) -> Result<StabilityReport, StabilityError> {
    let mut world = World::new(config.sim.clone())?;
    for b in blocks {
        world.add_part("block", &b.part, b.pose);
    }
    let dt = config.sim.physics_dt_s;
    let steps = (config.seconds / dt).round() as u64;
    let n = blocks.len();
    let mut peak_speed = vec![0.0f32; n];
    let mut moved_at: Vec<Option<f32>> = vec![None; n];
    let mut last_fast_s: Option<f32> = Some(0.0);
    let started = Instant::now();
    for step in 1..=steps {
        if let Some(reason) = cancel.stop_reason() {
            return Err(StabilityError::Stopped { reason, simulated_s: (step - 1) as f32 * dt });
        }
        world.step_physics()?;
        let t = step as f32 * dt;
        let mut any_fast = false;
        for (i, state) in world.part_states().iter().enumerate() {
            let speed = state.linear_m_s.length();
            peak_speed[i] = peak_speed[i].max(speed);
            any_fast |= speed > config.settled_speed_m_s;
            if moved_at[i].is_none()
                && state.pose.translation.distance(blocks[i].pose.translation) * 1e3 > config.moved_threshold_mm
            {
                moved_at[i] = Some(t);
            }
        }
        if any_fast {
            last_fast_s = Some(t);
        }
        // Asleep, the parts stay exactly where they are for the rest of the time: the report is
        // the same as the whole run's, and a settled wall ends seconds early.
        if world.parts_asleep() {
            break;
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let settle_time_s = last_fast_s.filter(|t| *t < steps as f32 * dt - 0.5 * dt);
    let parts: Vec<PartOutcome> = world
        .part_states()
        .iter()
        .zip(blocks)
        .enumerate()
        .map(|(index, (state, block))| {
            let displacement_mm = state.pose.translation.distance(block.pose.translation) * 1e3;
            let rotation_deg = rotation_between(block.pose.rotation, state.pose.rotation).to_degrees();
            PartOutcome {
                index,
                size_m: block.part.size_m,
                initial_position_m: block.pose.translation.to_array(),
                final_position_m: state.pose.translation.to_array(),
                final_quaternion_xyzw: state.pose.rotation.to_array(),
                displacement_mm,
                rotation_deg,
                peak_speed_m_s: peak_speed[index],
                moved_at_s: moved_at[index],
                failed: displacement_mm > config.max_displacement_mm || rotation_deg > config.max_rotation_deg,
            }
        })
        .collect();
    let earliest = moved_at.iter().flatten().copied().fold(f32::INFINITY, f32::min);
    // Parts moving within one control period of the earliest count as moving together.
    let first_movers = moved_at
        .iter()
        .enumerate()
        .filter(|(_, t)| t.is_some_and(|t| t <= earliest + config.sim.control_dt_s))
        .map(|(i, _)| i)
        .collect();
    Ok(StabilityReport {
        stable: parts.iter().all(|p| !p.failed),
        first_movers,
        settle_time_s,
        max_displacement_mm: parts.iter().map(|p| p.displacement_mm).fold(0.0, f32::max),
        max_rotation_deg: parts.iter().map(|p| p.rotation_deg).fold(0.0, f32::max),
        seconds: config.seconds,
        wall_s,
        thresholds: [config.max_displacement_mm, config.max_rotation_deg],
        parts,
    })
}

/// One partial structure of a construction sequence.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SequenceStep {
    /// The step just placed (the structure holds steps 0..=step).
    pub step: usize,
    /// Whether the partial structure stands.
    pub stable: bool,
    /// Largest displacement, mm.
    pub max_displacement_mm: f32,
    /// Largest rotation, degrees.
    pub max_rotation_deg: f32,
    /// Where the failure starts, if it fails.
    pub first_movers: Vec<usize>,
}

/// Constructability: whether every partial structure, in plan order, stands.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SequenceReport {
    /// Whether every step's partial structure stands.
    pub stable: bool,
    /// The first step whose partial structure fails.
    pub first_failure: Option<usize>,
    /// The partial structures checked, up to and including the first failure.
    pub steps: Vec<SequenceStep>,
    /// Wall-clock seconds for all of them.
    pub wall_s: f64,
}

/// Builds the structure step by step in order, settling each partial structure; stops at the
/// first that fails.
pub fn sequence(blocks: &[Block], config: &StabilityConfig) -> Result<SequenceReport, StabilityError> {
    sequence_within(blocks, config, &Cancel::new())
}

/// [`sequence`], stopping with [`StabilityError::Stopped`] when `cancel` says so.
pub fn sequence_within(
    blocks: &[Block],
    config: &StabilityConfig,
    cancel: &Cancel,
) -> Result<SequenceReport, StabilityError> {
    sequence_with_progress(blocks, config, cancel, 1, &mut |_| {})
}

/// [`sequence_within`] on `threads` threads (each partial structure is simulated on its own, so
/// `threads` of them run at once; the report is the same on any number), calling `progress` with
/// the number of partial structures checked (`mason stability --sequence` shows it).
pub fn sequence_with_progress(
    blocks: &[Block],
    config: &StabilityConfig,
    cancel: &Cancel,
    threads: usize,
    progress: &mut dyn FnMut(usize),
) -> Result<SequenceReport, StabilityError> {
    check_structure(blocks, config)?;
    let started = Instant::now();
    let mut steps = Vec::with_capacity(blocks.len());
    let threads = threads.clamp(1, mason_model::limits::MAX_THREADS);
    'batches: for batch in (1..=blocks.len()).collect::<Vec<_>>().chunks(threads) {
        let reports: Vec<Result<StabilityReport, StabilityError>> = std::thread::scope(|scope| {
            let running: Vec<_> =
                batch.iter().map(|&k| scope.spawn(move || simulate(&blocks[..k], config, cancel))).collect();
            running.into_iter().map(|r| r.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))).collect()
        });
        for (&k, report) in batch.iter().zip(reports) {
            let report = report?;
            progress(k);
            steps.push(SequenceStep {
                step: k - 1,
                stable: report.stable,
                max_displacement_mm: report.max_displacement_mm,
                max_rotation_deg: report.max_rotation_deg,
                first_movers: if report.stable { Vec::new() } else { report.first_movers },
            });
            if !report.stable {
                break 'batches;
            }
        }
    }
    let first_failure = steps.iter().find(|s| !s.stable).map(|s| s.step);
    Ok(SequenceReport {
        stable: first_failure.is_none(),
        first_failure,
        steps,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

//! Random buildable construction plans inside the arm's reach, for learning to build whole
//! structures (design §8), and the situation each step of a plan places its part in.
//!
//! - [`generate`], [`GeneratorConfig`], [`Structure`]: a seeded random plan of one [`Kind`]
//!   (running-bond walls, pyramids, stairs, L and T corners, towers, piers) with its parts in one
//!   [`Stance`] (on edge, as a top grasp holds the default part, or standing upright), along any
//!   heading, every part within the UR10's reach and clear of the pickup station's side.
//! - [`Situation`], [`situation`]: where a step's part goes among the parts placed before it
//!   (beside how many, on how many, which course, heading, stance), for evaluation by situation.
//!
//! Every plan is ordered course by course, so that each prefix stands on what is below it; the
//! integration tests settle every prefix of generated plans under `mason-stability`.

mod situation;

use std::f32::consts::{FRAC_PI_2, TAU};

use glam::{Mat3, Quat, Vec3};
use mason_model::{DEFAULT_PART, PartType, Plan, PlanStep};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub use situation::{Situation, situation};

/// What a generated structure is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// A running-bond wall: 1–4 courses of 2–5 parts, each upper course half or a quarter of a
    /// part over; where half a part would overhang the course below, the course steps in.
    Wall,
    /// Courses of one part fewer each, half a part over: 2–5 parts at the bottom.
    Pyramid,
    /// Columns of falling height, each part on the one below.
    Stairs,
    /// A wall with a wing at right angles at one end, 1–2 courses.
    LCorner,
    /// A wall with a wing at right angles from its middle, 1–2 courses.
    TCorner,
    /// One part on another, 2–4 high.
    Tower,
    /// Two parts side by side a course, each course turned a quarter turn: 2–4 courses.
    Pier,
}

/// How a structure's parts stand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stance {
    /// Longest side along the course, shortest across (the default part: 0.30 × 0.10 footprint,
    /// 0.20 m tall): how a top grasp across the 0.10 m side holds it.
    OnEdge,
    /// Longest side vertical, shortest across the course (0.20 × 0.10 footprint, 0.30 m tall).
    Upright,
}

impl Stance {
    /// The part's rotation for a course along +x: the course runs along the part's longest
    /// horizontal side, its shortest side across.
    pub fn rotation(self) -> Quat {
        match self {
            // Part y (0.20) up, x (0.30) along the course.
            Self::OnEdge => Quat::from_rotation_x(FRAC_PI_2),
            // Part x (0.30) up, y (0.20) along the course: −120° about the diagonal.
            Self::Upright => Quat::from_xyzw(-0.5, -0.5, -0.5, 0.5),
        }
    }

    /// A part's extents in the course frame: along, across, height.
    fn extents(self, part: &PartType) -> Vec3 {
        Mat3::from_quat(self.rotation()).abs() * Vec3::from(part.size_m)
    }
}

/// Where generated structures may stand, and how they are built.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorConfig {
    /// Gap between neighbouring parts of a course, m. Default 0.004 (the bundled walls' joints).
    pub joint_m: f32,
    /// Gap between two parts side by side across their narrow sides (a pier's), m: a finger of
    /// the open gripper goes down between them. Default 0.025: the bundled gripper's open fingers
    /// are 10 mm thick with their inner faces 106 mm apart, so each stands 13 mm past a 100 mm
    /// part's side; 10 mm clearance and 2 mm spare.
    pub finger_gap_m: f32,
    /// Every part's centre at least this far from the base's vertical axis, m: clear of the
    /// arm's shoulder. Default 0.45.
    pub min_radius_m: f32,
    /// … and at most this far, m: the tool-down arm reaches over it. Default 1.0.
    pub max_radius_m: f32,
    /// The wrist, [`WRIST_ABOVE_TOP_M`] above a part's top at the handover, within this distance
    /// of the shoulder, m: tall structures stand nearer the base. Default 1.15 (UR10: 1.3 less the
    /// wrist's own offsets).
    pub max_wrist_reach_m: f32,
    /// Bearings (degrees about the vertical from +x) every part's centre lies between. Default
    /// `[-150, 60]`: the pickup station stands at 82° (`mason build`'s default).
    pub bearing_deg: [f32; 2],
    /// Share of structures whose parts stand upright. Default 0.3.
    pub upright_share: f32,
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        Self {
            joint_m: 0.004,
            finger_gap_m: 0.025,
            min_radius_m: 0.45,
            max_radius_m: 1.0,
            max_wrist_reach_m: 1.15,
            bearing_deg: [-150.0, 60.0],
            upright_share: 0.3,
        }
    }
}

impl GeneratorConfig {
    /// Refuses settings no structure can satisfy, naming the field.
    pub fn check(&self) -> Result<(), String> {
        let ok = |v: f32, lo: f32, hi: f32| v.is_finite() && (lo..=hi).contains(&v);
        let reach = mason_model::RobotDescription::BUNDLED_REACH_M;
        let problems = [
            ("joint_m", ok(self.joint_m, 0.0, 0.05), "0 to 0.05 m"),
            ("finger_gap_m", ok(self.finger_gap_m, 0.0, 0.05), "0 to 0.05 m"),
            ("min_radius_m", ok(self.min_radius_m, 0.3, reach), "0.3 m to the arm's reach, 1.3 m"),
            (
                "max_radius_m",
                ok(self.max_radius_m, self.min_radius_m + 0.2, reach),
                "0.2 m past min_radius_m, up to the arm's reach, 1.3 m",
            ),
            ("max_wrist_reach_m", ok(self.max_wrist_reach_m, 0.8, reach), "0.8 m to the arm's reach, 1.3 m"),
            ("upright_share", ok(self.upright_share, 0.0, 1.0), "0 to 1"),
            (
                "bearing_deg",
                ok(self.bearing_deg[0], -360.0, 360.0)
                    && ok(self.bearing_deg[1], self.bearing_deg[0] + 30.0, self.bearing_deg[0] + 360.0),
                "two finite angles, the second at least 30° past the first",
            ),
        ];
        match problems.iter().find(|(_, fine, _)| !fine) {
            Some((field, _, expected)) => Err(format!("structure setting `{field}`: expected {expected}")),
            None => Ok(()),
        }
    }
}

/// How far above a part's top the UR10's wrist stands at the handover: the approach height
/// (0.05) plus the tool-down gripper's length above the part's top (fingers 0.07 deep, gripper
/// and flange about 0.13).
pub const WRIST_ABOVE_TOP_M: f32 = 0.25;

/// A generated structure: its plan and what was drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct Structure {
    /// The plan, in building order (course by course).
    pub plan: Plan,
    /// What it is.
    pub kind: Kind,
    /// How its parts stand.
    pub stance: Stance,
    /// Direction of its main course, radians about the vertical from +x.
    pub heading_rad: f32,
}

/// A part in the structure's own frame: the main course along +x, on the ground.
#[derive(Clone, Copy, Debug)]
struct Local {
    x: f32,
    y: f32,
    course: usize,
    /// Turned a quarter turn about the vertical (its course along +y).
    turned: bool,
}

/// The sizes drawn for a structure, shrunk until it fits the reach.
#[derive(Clone, Copy, Debug)]
struct Size {
    blocks: usize,
    courses: usize,
    /// Upper courses' offset in parts (walls): 0.5 or 0.25.
    bond: f32,
    /// Parts in a corner's wing.
    wing: usize,
}

impl Size {
    /// One part fewer somewhere, or `None` when nothing is left to take.
    fn shrunk(self, kind: Kind) -> Option<Self> {
        let min_blocks = match kind {
            Kind::Wall | Kind::Pyramid | Kind::Stairs | Kind::LCorner | Kind::TCorner => 2,
            Kind::Tower | Kind::Pier => 1,
        };
        if self.courses > 1 && (self.courses >= self.blocks || self.blocks <= min_blocks) {
            Some(Self { courses: self.courses - 1, ..self })
        } else if self.wing > 1 {
            Some(Self { wing: self.wing - 1, ..self })
        } else if self.blocks > min_blocks {
            Some(Self { blocks: self.blocks - 1, ..self })
        } else if self.courses > 1 {
            Some(Self { courses: self.courses - 1, ..self })
        } else {
            None
        }
    }
}

/// The structure of seed `seed`: the same seed gives the same plan.
pub fn generate(seed: u64, config: &GeneratorConfig) -> Structure {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let part = PartType::default();
    let kinds = [
        (Kind::Wall, 30),
        (Kind::Pyramid, 12),
        (Kind::Stairs, 12),
        (Kind::LCorner, 12),
        (Kind::TCorner, 10),
        (Kind::Tower, 12),
        (Kind::Pier, 12),
    ];
    let total: u32 = kinds.iter().map(|k| k.1).sum();
    let mut pick = rng.random_range(0..total);
    let kind = kinds
        .iter()
        .find(|(_, w)| {
            let hit = pick < *w;
            pick = pick.saturating_sub(*w);
            hit
        })
        .map_or(Kind::Wall, |k| k.0);
    let stance = if rng.random::<f32>() < config.upright_share { Stance::Upright } else { Stance::OnEdge };
    let mut size = match kind {
        Kind::Wall => Size {
            blocks: rng.random_range(2..=5),
            courses: rng.random_range(1..=4),
            bond: if rng.random() { 0.5 } else { 0.25 },
            wing: 0,
        },
        Kind::Pyramid | Kind::Stairs => {
            let blocks = rng.random_range(2..=5);
            Size { blocks, courses: blocks.min(4), bond: 0.5, wing: 0 }
        }
        Kind::LCorner | Kind::TCorner => Size {
            blocks: rng.random_range(2..=4),
            courses: rng.random_range(1..=2),
            bond: 0.0,
            wing: rng.random_range(1..=3),
        },
        Kind::Tower | Kind::Pier => Size { blocks: 1, courses: rng.random_range(2..=4), bond: 0.0, wing: 0 },
    };
    let extents = stance.extents(&part);
    loop {
        let layout = layout(kind, size, extents, config);
        if let Some((heading_rad, plan)) = place(&layout, extents, stance, config, &mut rng) {
            return Structure { plan, kind, stance, heading_rad };
        }
        match size.shrunk(kind) {
            Some(smaller) => size = smaller,
            // A single part fits somewhere in any checked configuration's reach; this is only
            // reached with settings that leave no room at all.
            None => {
                let single = [Local { x: 0.0, y: 0.0, course: 0, turned: false }];
                let spot = place(&single, extents, stance, config, &mut rng);
                let (heading_rad, plan) = spot.unwrap_or_else(|| (0.0, single_plan(config, extents, stance)));
                return Structure { plan, kind: Kind::Tower, stance, heading_rad };
            }
        }
    }
}

/// The parts of a structure in its own frame, in building order, centred on the ground's origin.
fn layout(kind: Kind, size: Size, extents: Vec3, config: &GeneratorConfig) -> Vec<Local> {
    let (along, across, joint) = (extents.x, extents.y, config.joint_m);
    let pitch = along + joint;
    let n = size.blocks;
    let mut parts = Vec::new();
    let mut put = |x: f32, y: f32, course: usize, turned: bool| parts.push(Local { x, y, course, turned });
    match kind {
        Kind::Wall => {
            for k in 0..size.courses {
                let shift = if k % 2 == 1 { size.bond } else { 0.0 };
                let count = if shift == 0.5 { n - 1 } else { n };
                for i in 0..count {
                    put((i as f32 + shift) * pitch, 0.0, k, false);
                }
            }
        }
        Kind::Pyramid => {
            for k in 0..size.courses.min(n) {
                for i in 0..n - k {
                    put((i as f32 + 0.5 * k as f32) * pitch, 0.0, k, false);
                }
            }
        }
        Kind::Stairs => {
            for k in 0..size.courses.min(n) {
                for i in k..n {
                    put(i as f32 * pitch, 0.0, k, false);
                }
            }
        }
        Kind::LCorner | Kind::TCorner => {
            // The wing stands against the wall's side, flush with its end (L) or centred on its
            // middle part (T).
            let wing_x = match kind {
                Kind::LCorner => (n - 1) as f32 * pitch + 0.5 * (along - across),
                _ => ((n - 1) / 2) as f32 * pitch,
            };
            for k in 0..size.courses {
                for i in 0..n {
                    put(i as f32 * pitch, 0.0, k, false);
                }
                for j in 0..size.wing {
                    put(wing_x, 0.5 * across + joint + 0.5 * along + j as f32 * pitch, k, true);
                }
            }
        }
        Kind::Tower => {
            for k in 0..size.courses {
                put(0.0, 0.0, k, false);
            }
        }
        Kind::Pier => {
            let side = 0.5 * (across + config.finger_gap_m);
            for k in 0..size.courses {
                let turned = k % 2 == 1;
                for s in [-side, side] {
                    if turned { put(s, 0.0, k, true) } else { put(0.0, s, k, false) }
                }
            }
        }
    }
    let parts = supported(parts, extents, SUPPORT_MARGIN_M);
    let n = parts.len().max(1) as f32;
    let (cx, cy) = parts.iter().fold((0.0, 0.0), |(x, y), p| (x + p.x / n, y + p.y / n));
    parts.iter().map(|p| Local { x: p.x - cx, y: p.y - cy, ..*p }).collect()
}

/// How far inside what it rests on a part's centre of mass must be: 1 cm.
const SUPPORT_MARGIN_M: f32 = 0.01;

/// The parts (in course order) whose centre of mass lies over what is below them, `margin` inside
/// the extent of their overlaps with the course below, and none above a course left empty. A
/// half-bond wall's third course would otherwise put its end parts half over the course below,
/// their centre on its edge, where they fall (6.8 % of the first 500 plans had a step that fell).
fn supported(parts: Vec<Local>, extents: Vec3, margin: f32) -> Vec<Local> {
    let half =
        |p: &Local| if p.turned { (0.5 * extents.y, 0.5 * extents.x) } else { (0.5 * extents.x, 0.5 * extents.y) };
    let mut kept: Vec<Local> = Vec::with_capacity(parts.len());
    for p in parts {
        let (hx, hy) = half(&p);
        let mut region: Option<[f32; 4]> = None;
        for q in kept.iter().filter(|q| q.course + 1 == p.course) {
            let (qx, qy) = half(q);
            let (x0, x1) = ((p.x - hx).max(q.x - qx), (p.x + hx).min(q.x + qx));
            let (y0, y1) = ((p.y - hy).max(q.y - qy), (p.y + hy).min(q.y + qy));
            if x0 < x1 && y0 < y1 {
                region =
                    Some(region.map_or([x0, x1, y0, y1], |r| [r[0].min(x0), r[1].max(x1), r[2].min(y0), r[3].max(y1)]));
            }
        }
        let over = |[x0, x1, y0, y1]: [f32; 4]| {
            (x0 + margin..=x1 - margin).contains(&p.x) && (y0 + margin..=y1 - margin).contains(&p.y)
        };
        if p.course == 0 || region.is_some_and(over) {
            kept.push(p);
        }
    }
    kept
}

/// Draws a heading and a spot where every part is within reach; `None` after enough tries.
fn place(
    layout: &[Local],
    extents: Vec3,
    stance: Stance,
    config: &GeneratorConfig,
    rng: &mut ChaCha8Rng,
) -> Option<(f32, Plan)> {
    let shoulder_z = mason_model::RobotDescription::bundled_shoulder_m().z;
    let [lo, hi] = config.bearing_deg.map(f32::to_radians);
    for _ in 0..400 {
        let heading = rng.random_range(0.0..TAU);
        let bearing = rng.random_range(lo..=hi);
        let radius = rng.random_range(config.min_radius_m..=config.max_radius_m);
        let anchor = Vec3::new(radius * bearing.cos(), radius * bearing.sin(), 0.0);
        let poses = world_poses(layout, extents, stance, heading, anchor);
        let fits = poses.iter().all(|(centre, _)| {
            let r = Vec3::new(centre.x, centre.y, 0.0).length();
            let b = centre.y.atan2(centre.x);
            let wrist = Vec3::new(r, 0.0, centre.z + 0.5 * extents.z + WRIST_ABOVE_TOP_M - shoulder_z).length();
            (config.min_radius_m..=config.max_radius_m).contains(&r)
                && within_bearings(b, lo, hi)
                && wrist <= config.max_wrist_reach_m
        });
        if fits {
            return Some((heading, plan_of(&poses)));
        }
    }
    None
}

fn within_bearings(b: f32, lo: f32, hi: f32) -> bool {
    (0..3).any(|k| (lo..=hi).contains(&(b + (k as f32 - 1.0) * TAU)))
}

/// The parts' world centres and rotations.
fn world_poses(layout: &[Local], extents: Vec3, stance: Stance, heading: f32, anchor: Vec3) -> Vec<(Vec3, Quat)> {
    let turn = Quat::from_rotation_z(heading);
    layout
        .iter()
        .map(|p| {
            let yaw = if p.turned { heading + FRAC_PI_2 } else { heading };
            let centre = anchor + turn * Vec3::new(p.x, p.y, 0.0) + Vec3::Z * extents.z * (p.course as f32 + 0.5);
            (centre, Quat::from_rotation_z(yaw) * stance.rotation())
        })
        .collect()
}

/// Positions are written to a tenth of a millimetre, rotations to 9 digits: plans read back as
/// they were written.
fn plan_of(poses: &[(Vec3, Quat)]) -> Plan {
    let round = |v: f32, scale: f64| (f64::from(v) * scale).round() / scale;
    let steps = poses
        .iter()
        .map(|(c, q)| PlanStep {
            part: DEFAULT_PART.into(),
            position_m: [round(c.x, 1e4), round(c.y, 1e4), round(c.z, 1e4)],
            orientation: mason_model::Quaternion {
                w: round(q.w, 1e9),
                x: round(q.x, 1e9),
                y: round(q.y, 1e9),
                z: round(q.z, 1e9),
            },
        })
        .collect();
    Plan { name: String::new(), steps }
}

/// One part in front of the base, for settings that leave no spot the draws find.
fn single_plan(config: &GeneratorConfig, extents: Vec3, stance: Stance) -> Plan {
    let r = 0.5 * (config.min_radius_m + config.max_radius_m);
    let b = 0.5 * (config.bearing_deg[0] + config.bearing_deg[1]).to_radians();
    let centre = Vec3::new(r * b.cos(), r * b.sin(), 0.5 * extents.z);
    plan_of(&[(centre, stance.rotation())])
}

impl Structure {
    /// A name for reports: kind, stance, parts and seed.
    pub fn describe(&self, seed: u64) -> String {
        let stance = match self.stance {
            Stance::OnEdge => "on edge",
            Stance::Upright => "upright",
        };
        format!(
            "{:?} of {} parts {stance}, heading {:.0}°, seed {seed}",
            self.kind,
            self.plan.len(),
            self.heading_rad.to_degrees()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stances_stand_the_default_part_as_named() {
        let part = PartType::default();
        assert!(Stance::OnEdge.extents(&part).abs_diff_eq(Vec3::new(0.30, 0.10, 0.20), 1e-6));
        assert!(Stance::Upright.extents(&part).abs_diff_eq(Vec3::new(0.20, 0.10, 0.30), 1e-6));
    }

    #[test]
    fn the_same_seed_gives_the_same_plan_and_seeds_differ() {
        let config = GeneratorConfig::default();
        assert_eq!(generate(7, &config), generate(7, &config));
        let plans: std::collections::HashSet<String> = (0..50).map(|s| generate(s, &config).plan.to_json()).collect();
        assert_eq!(plans.len(), 50);
    }

    #[test]
    fn every_kind_and_stance_is_drawn_and_plans_stay_within_bounds() {
        let config = GeneratorConfig::default();
        let mut seen = std::collections::HashSet::new();
        for seed in 0..400 {
            let s = generate(seed, &config);
            seen.insert((s.kind, s.stance));
            assert!(!s.plan.is_empty() && s.plan.len() <= 20, "seed {seed}: {} parts", s.plan.len());
            for step in s.plan.steps() {
                let r = Vec3::new(step.position_m.x, step.position_m.y, 0.0).length();
                assert!((0.45 - 1e-3..=1.0 + 1e-3).contains(&r), "seed {seed}: radius {r}");
            }
        }
        assert_eq!(seen.len(), 14, "{seen:?}");
    }

    #[test]
    fn a_piers_parts_side_by_side_leave_a_finger_between_them() {
        let config = GeneratorConfig::default();
        for stance in [Stance::OnEdge, Stance::Upright] {
            let extents = stance.extents(&PartType::default());
            let parts = layout(Kind::Pier, Size { blocks: 1, courses: 2, bond: 0.0, wing: 0 }, extents, &config);
            for course in 0..2 {
                let pair: Vec<&Local> = parts.iter().filter(|p| p.course == course).collect();
                assert_eq!(pair.len(), 2);
                // Across their narrow sides: y in the first course, x in the turned second.
                let apart = (pair[0].x - pair[1].x).abs().max((pair[0].y - pair[1].y).abs());
                let gap = apart - extents.y;
                assert!((gap - config.finger_gap_m).abs() < 1e-6, "{stance:?} course {course}: {gap} m");
            }
        }
    }

    #[test]
    fn shrinking_ends_and_keeps_the_kinds_minimum() {
        for kind in [Kind::Wall, Kind::Pier, Kind::LCorner] {
            let mut size = Size { blocks: 5, courses: 4, bond: 0.5, wing: 3 };
            let mut steps = 0;
            while let Some(s) = size.shrunk(kind) {
                size = s;
                steps += 1;
                assert!(steps < 20);
            }
            assert_eq!(size.courses, 1);
        }
    }

    #[test]
    fn settings_out_of_range_are_named() {
        let bad = GeneratorConfig { max_radius_m: 0.5, ..GeneratorConfig::default() };
        assert!(bad.check().unwrap_err().contains("max_radius_m"));
        let bad = GeneratorConfig { upright_share: f32::NAN, ..GeneratorConfig::default() };
        assert!(bad.check().unwrap_err().contains("upright_share"));
        assert_eq!(GeneratorConfig::default().check(), Ok(()));
    }
}

//! The placement tasks' settings.

use mason_sim::SimConfig;
use mason_sim::tactile::TactileConfig;
use mason_sim::uncertainty::Uncertainty;
use serde::{Deserialize, Serialize};

use mason_gym::EnvError;

use super::{REACH_M, STRUCTURE_SLOTS};
use crate::cost::CostConfig;
use crate::sensing::Sensing;
use crate::structure::StructureSettings;

/// Where the held part starts. The target lies on the ground in every variant (on parts below it,
/// among placed parts), uniform on the bottom face of the target cube, as the source paper's
/// section V-B has it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlacementVariant {
    /// The paper's gnd (`place-gnd`): "the part starts laying on the floor", its bottom
    /// `start_height_m` (3 mm) above the ground, 0.5 m from its target.
    Gnd,
    /// The paper's air (`place-air`): "the part is around 30cm above the ground when the episode
    /// starts", its bottom `start_height_m` (0.30 m) up, 0.5 m from its target.
    Air,
    /// Mason's (`place-wall`): 0.5 m away, higher than the target, in any direction 20–69° above
    /// the horizontal, at least 0.15 m above the ground: clear of the parts placed around it.
    Above,
    /// Mason's (`place-structure`): the next part of a generated structure, handed over as `mason
    /// build` hands it over, among the settled parts before it ([`crate::StructureSettings`]).
    Structure,
}

/// The most part slots an observation may hold (`nearest_parts`; `place-structure` has 32), and
/// the most parts a task may place around its target (`placed_parts`).
const MAX_NEAREST_PARTS: usize = 64;
/// The most cells each way of the tactile grid (`tactile.grid`); the default is 8 × 6.
const MAX_TACTILE_CELLS: usize = 64;

/// Settings of the placement tasks; defaults as design §3.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacementConfig {
    /// Where the held part starts: `gnd`, `air` (the paper's) or `above` (the wall task's).
    pub variant: PlacementVariant,
    /// Longest episode in control steps (20 Hz). Default 100 (5 s).
    #[serde(default = "default_steps")]
    pub steps: usize,
    /// Centre of the bottom face of the 0.60 m target cube, world frame, m. The seed does not say
    /// where the cube sits; default `[0.8, 0, 0]`: 0.8 m in front of the base, well inside reach.
    #[serde(default = "default_cube_centre")]
    pub cube_bottom_centre_m: [f32; 3],
    /// Edge of the target cube, m: targets are uniform on its bottom face. Default 0.60.
    #[serde(default = "default_cube_edge")]
    pub cube_edge_m: f32,
    /// The held part's centre starts this far from its target's, m. Default 0.50.
    #[serde(default = "default_start_distance")]
    pub start_distance_m: f32,
    /// Height of the held part's bottom above the ground at the start, m (`gnd` and `air`).
    /// Default: 0.003 for `gnd` (held just clear of the floor, so the start drags nothing), 0.30
    /// for `air`.
    #[serde(default)]
    pub start_height_m: Option<f32>,
    /// Parts near the target shown in the observation (zero-padded, with a presence flag). Default 2.
    #[serde(default = "default_nearest")]
    pub nearest_parts: usize,
    /// Parts already placed around the target, as in a running-bond wall: each structure draws
    /// one layout with at most this many (none; beside it on the left, right or both; one part
    /// under it a quarter block off, or two under it on either side of the joint, the target
    /// then one course up). Their poses enter the observation's nearest-part slots and the
    /// final cost (disturbing them costs, design §3). Default 0 (single-part task).
    #[serde(default)]
    pub placed_parts: usize,
    /// Directions the target's course may run, degrees about the vertical from the top grasp's
    /// (along x, radially out in front of the arm), one drawn per structure. Default `[0]`; the
    /// wall task's `[0, 90, 180, 270]`: along x or y, held either way round (the gripper turned
    /// half a turn), as a plan's walls are.
    #[serde(default = "default_course_yaws")]
    pub course_yaws_deg: Vec<f32>,
    /// Fingertip DIGITs (design §4): when set, every step renders both sensors and the observation
    /// gains each one's pressed depth, pooled. Default: off, for training speed.
    #[serde(default)]
    pub tactile: Option<TactileObservation>,
    /// The structures and the handover of `place-structure`.
    #[serde(default)]
    pub structure: StructureSettings,
    /// What a real cell never knows exactly (the grasp in the fingers, masses, frictions, servo
    /// delay, gain and noise), drawn per episode from its seed. Default: none, every setting zero.
    #[serde(default)]
    pub uncertainty: Uncertainty,
    /// Placement from what the cell senses: when set, the observation's held part and placed
    /// parts are the depth camera's estimates (`crate::Sensing`), never the simulator's poses.
    /// Default: none, the true poses.
    #[serde(default)]
    pub sensing: Option<Sensing>,
    /// Cost weights and normalisers.
    #[serde(default)]
    pub cost: CostConfig,
    /// Physics settings.
    #[serde(default)]
    pub sim: SimConfig,
}

/// The tactile part of a placement observation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TactileObservation {
    /// The sensors' settings.
    pub sensor: TactileConfig,
    /// Each sensor's pressed depth enters the observation as the deepest press (mm) in each cell
    /// of a `[columns, rows]` grid over the gel, left sensor first. Default `[8, 6]`: 96 values.
    pub grid: [usize; 2],
}

impl Default for TactileObservation {
    fn default() -> Self {
        Self { sensor: TactileConfig::default(), grid: [8, 6] }
    }
}

fn default_steps() -> usize {
    100
}
fn default_cube_centre() -> [f32; 3] {
    [0.8, 0.0, 0.0]
}
fn default_cube_edge() -> f32 {
    0.6
}
fn default_start_distance() -> f32 {
    0.5
}
fn default_nearest() -> usize {
    2
}
fn default_course_yaws() -> Vec<f32> {
    vec![0.0]
}

impl PlacementConfig {
    /// The defaults of a variant.
    pub fn new(variant: PlacementVariant) -> Self {
        Self {
            variant,
            steps: default_steps(),
            cube_bottom_centre_m: default_cube_centre(),
            cube_edge_m: default_cube_edge(),
            start_distance_m: default_start_distance(),
            start_height_m: None,
            nearest_parts: default_nearest(),
            placed_parts: 0,
            course_yaws_deg: default_course_yaws(),
            tactile: None,
            structure: StructureSettings::default(),
            uncertainty: Uncertainty::default(),
            sensing: None,
            cost: CostConfig::default(),
            sim: SimConfig::default(),
        }
    }

    /// The structure task's settings (`place-structure`): every placed part in the observation's
    /// slots, up to 32.
    pub fn structure() -> Self {
        Self { nearest_parts: STRUCTURE_SLOTS, ..Self::new(PlacementVariant::Structure) }
    }

    /// The wall task's settings (`place-wall`): up to three parts placed around the target,
    /// courses along x or y, the part starting above them.
    pub fn wall() -> Self {
        Self { placed_parts: 3, course_yaws_deg: vec![0.0, 90.0, 180.0, 270.0], ..Self::new(PlacementVariant::Above) }
    }

    /// Refuses settings a task cannot run (instead of panicking when it draws from them), naming
    /// the field and the range expected.
    pub fn check(&self) -> Result<(), EnvError> {
        use mason_model::limits::{MAX_COORDINATE_M, out_of_range};
        let metres = [
            ("cube_edge_m", self.cube_edge_m, 0.0..=REACH_M),
            ("start_distance_m", self.start_distance_m, 0.0..=REACH_M),
            ("start_height_m", self.start_height(), 0.0..=REACH_M),
        ];
        let centre = self
            .cube_bottom_centre_m
            .iter()
            .map(|c| ("cube_bottom_centre_m", *c, -MAX_COORDINATE_M..=MAX_COORDINATE_M));
        for (field, value, range) in metres.into_iter().chain(centre) {
            if let Some(problem) = out_of_range(value, &range, "m") {
                return Err(EnvError::InvalidTask(format!("task setting `{field}` = {problem}")));
            }
        }
        if self.variant == PlacementVariant::Structure {
            self.structure.check().map_err(EnvError::InvalidTask)?;
        }
        if let Err(mason_sim::SimError::InvalidConfig { field, problem }) = self.uncertainty.check() {
            return Err(EnvError::InvalidTask(format!("task setting `uncertainty.{field}` = {problem}")));
        }
        // Found by the hostile settings test: a slot count near 2^64 overflowed the observation's
        // length.
        for (field, value) in [("nearest_parts", self.nearest_parts), ("placed_parts", self.placed_parts)] {
            if value > MAX_NEAREST_PARTS {
                return Err(EnvError::InvalidTask(format!(
                    "task setting `{field}` = {value}: expected at most {MAX_NEAREST_PARTS}"
                )));
            }
        }
        if let Some(grid) = self.tactile.as_ref().map(|t| t.grid).filter(|g| g.iter().any(|n| *n > MAX_TACTILE_CELLS)) {
            return Err(EnvError::InvalidTask(format!(
                "task setting `tactile.grid` = {grid:?}: expected at most {MAX_TACTILE_CELLS} cells each way"
            )));
        }
        crate::cost::check_episode(self.steps, &self.cost)
    }

    /// The held part's bottom above the ground at the start of a `gnd` or `air` episode, m.
    pub fn start_height(&self) -> f32 {
        self.start_height_m.unwrap_or(match self.variant {
            PlacementVariant::Air => 0.30,
            PlacementVariant::Gnd | PlacementVariant::Above | PlacementVariant::Structure => 0.003,
        })
    }
}

//! Settings of a build: the pickup station, the approach geometry, motion limits, tolerances.

use mason_motion::{GraspConfig, PlannerConfig};
use serde::{Deserialize, Serialize};

/// The default construction plan (`assets/plans/default_wall.toml`).
pub const DEFAULT_PLAN: &str = include_str!("../../../assets/plans/default_wall.toml");

/// How `mason build` runs a plan. Lengths in metres, angles in radians unless named otherwise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BuildConfig {
    /// The table where each next part appears.
    pub station: StationConfig,
    /// How parts are grasped.
    pub grasp: GraspConfig,
    /// Height above the pickup pose from which the gripper descends onto a part. Default 0.12.
    pub pregrasp_height_m: f32,
    /// Height the part is lifted straight up after grasping. Default 0.12.
    pub lift_height_m: f32,
    /// Height above its target from which the placer takes over. Default 0.05.
    pub approach_height_m: f32,
    /// Height the open gripper rises after releasing. Default 0.10.
    pub retreat_height_m: f32,
    /// Clearance kept from obstacles while planning. Default 0.01.
    pub clearance_m: f32,
    /// Fraction of the URDF's joint velocity limits used for planned motion. Default 0.5.
    pub speed_scale: f32,
    /// Joint acceleration limit for planned motion, rad/s². Default 2.0.
    pub acceleration_rad_s2: f32,
    /// The collision-free planner.
    pub planner: PlannerConfig,
    /// Seconds the gripper takes to close on a part, or to open. Default 0.6.
    pub gripper_s: f32,
    /// Longest time the placer may take from the approach pose to release, s. Default 8.
    pub place_timeout_s: f32,
    /// Seconds left to settle after each step before measuring it. Default 0.5.
    pub settle_s: f32,
    /// A step succeeds when its part ends within this distance of its target, mm. Default 5.
    pub position_tolerance_mm: f32,
    /// … and this angle, degrees. Default 2.
    pub rotation_tolerance_deg: f32,
    /// … and no earlier part moved farther than this during the step, mm. Default 5.
    pub disturbance_tolerance_mm: f32,
    /// Arm configuration at the start of a build (rad). Default: tool down in front of the base.
    pub home_rad: Vec<f32>,
    /// Seed of every random choice (the planner's samples, and each step's uncertainty). Default 0.
    pub seed: u64,
    /// What a real cell never knows exactly, drawn for each step from the seed and the step's
    /// index: where the part sits in the fingers once lifted, its mass and friction, the pads'
    /// friction, the servos' delay, gain and noise (`mason_sim::uncertainty`; the placement tasks
    /// take the same table). Default: none, every setting zero.
    pub uncertainty: mason_sim::uncertainty::Uncertainty,
    /// The cell's depth camera: when set, each placed part is estimated from its point cloud
    /// (`mason-perception`, with `uncertainty.depth`'s noise) once its step is done, and the step's
    /// report gives the estimate's error. Default: none.
    pub camera: Option<mason_sim::depth_camera::CellCamera>,
    /// The placer acts on what the camera tells, never the simulator's poses (needs `camera`): the
    /// part in the fingers where the camera last saw it (at the handover, then every
    /// `look_every_steps` while its top stands 35 mm over its neighbours'), the placed parts where
    /// it saw each once the arm had left (their targets where it saw less than 90 % of the top
    /// face), as `place-*` tasks with `sensing` show a policy. Default false.
    pub sensed_placer: bool,
    /// With `sensed_placer`: control steps between the camera's looks at the grasp. Default 5.
    pub look_every_steps: usize,
}

/// The pickup station: a fixed table whose top centre is where parts appear.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StationConfig {
    /// Centre of the table's top face, world frame. Default `[0.1, 0.7, 0.2]`.
    pub top_centre_m: [f32; 3],
    /// Table edge lengths x, y (the height follows from the top). Default `[0.3, 0.3]`.
    pub size_m: [f32; 2],
}

impl Default for StationConfig {
    fn default() -> Self {
        Self { top_centre_m: [0.1, 0.7, 0.2], size_m: [0.3, 0.3] }
    }
}

impl StationConfig {
    /// The table as a box from the ground to its top.
    pub fn obstacle(&self) -> mason_motion::Obstacle {
        let [x, y, top] = self.top_centre_m;
        mason_motion::Obstacle {
            name: "the station".into(),
            half_extents: glam::Vec3::new(self.size_m[0] * 0.5, self.size_m[1] * 0.5, top * 0.5),
            pose: glamx::Pose3::from_translation(glam::Vec3::new(x, y, top * 0.5)),
        }
    }
}

impl Default for BuildConfig {
    fn default() -> Self {
        Self {
            station: StationConfig::default(),
            grasp: GraspConfig::default(),
            pregrasp_height_m: 0.12,
            lift_height_m: 0.12,
            approach_height_m: 0.05,
            retreat_height_m: 0.10,
            clearance_m: 0.01,
            speed_scale: 0.5,
            acceleration_rad_s2: 2.0,
            planner: PlannerConfig::default(),
            gripper_s: 0.6,
            place_timeout_s: 8.0,
            settle_s: 0.5,
            position_tolerance_mm: 5.0,
            rotation_tolerance_deg: 2.0,
            disturbance_tolerance_mm: 5.0,
            home_rad: mason_sim::scenarios::TOOL_DOWN_RAD.to_vec(),
            seed: 0,
            uncertainty: mason_sim::uncertainty::Uncertainty::default(),
            camera: None,
            sensed_placer: false,
            look_every_steps: 5,
        }
    }
}

/// The finest collision-check spacing along a planned path, rad (the default is 0.02).
const MIN_RESOLUTION_RAD: f32 = 1e-4;
/// The longest a plan may search, s.
const MAX_PLANNING_S: f32 = 600.0;
/// The most tree nodes a plan may grow (the default is 5,000).
const MAX_PLANNER_ITERATIONS: usize = 1_000_000;

impl BuildConfig {
    /// Checks the numbers; `origin` names the file in errors.
    pub fn validate(&self, origin: &str) -> Result<(), crate::ConstructError> {
        self.problem(origin).map_err(crate::ConstructError::Config)
    }

    fn problem(&self, origin: &str) -> Result<(), String> {
        let positive = [
            ("pregrasp_height_m", self.pregrasp_height_m),
            ("lift_height_m", self.lift_height_m),
            ("approach_height_m", self.approach_height_m),
            ("retreat_height_m", self.retreat_height_m),
            ("speed_scale", self.speed_scale),
            ("acceleration_rad_s2", self.acceleration_rad_s2),
            ("gripper_s", self.gripper_s),
            ("place_timeout_s", self.place_timeout_s),
            ("position_tolerance_mm", self.position_tolerance_mm),
            ("rotation_tolerance_deg", self.rotation_tolerance_deg),
            ("disturbance_tolerance_mm", self.disturbance_tolerance_mm),
            ("grasp.depth_m", self.grasp.depth_m),
            ("grasp.max_width_m", self.grasp.max_width_m),
            ("grasp.fingertip_below_tcp_m", self.grasp.fingertip_below_tcp_m),
            ("station.size_m[0]", self.station.size_m[0]),
            ("station.size_m[1]", self.station.size_m[1]),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(format!("{origin}: {field} = {value}: expected a positive number"));
            }
        }
        // Durations the build simulates, each bounded as a simulation is ([`MAX_SIMULATED_S`]):
        // `settle_s = 1e9` ran for hours.
        let max_s = mason_model::limits::MAX_SIMULATED_S;
        let simulated =
            [("gripper_s", self.gripper_s), ("place_timeout_s", self.place_timeout_s), ("settle_s", self.settle_s)];
        if let Some((field, value)) = simulated.iter().find(|(_, v)| *v > max_s) {
            return Err(format!("{origin}: {field} = {value}: expected at most {max_s} simulated seconds"));
        }
        if let Err(mason_sim::SimError::InvalidConfig { field, problem }) = self.uncertainty.check() {
            return Err(format!("{origin}: uncertainty.{field} = {problem}"));
        }
        if self.sensed_placer && self.camera.is_none() {
            return Err(format!("{origin}: sensed_placer = true: the placer senses through the camera, set [camera]"));
        }
        if self.sensed_placer && self.look_every_steps == 0 {
            return Err(format!("{origin}: look_every_steps = 0: expected at least 1 control step"));
        }
        if !(self.clearance_m.is_finite() && self.clearance_m >= 0.0) {
            return Err(format!("{origin}: clearance_m = {}: expected a non-negative number", self.clearance_m));
        }
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0) {
            return Err(format!("{origin}: settle_s = {}: expected a non-negative number", self.settle_s));
        }
        if self.speed_scale > 1.0 {
            return Err(format!(
                "{origin}: speed_scale = {}: expected at most 1 (the URDF's limits)",
                self.speed_scale
            ));
        }
        if self.station.top_centre_m.iter().any(|v| !v.is_finite()) || self.station.top_centre_m[2] <= 0.0 {
            return Err(format!(
                "{origin}: station.top_centre_m = {:?}: expected finite numbers with a top above the ground",
                self.station.top_centre_m
            ));
        }
        if self.home_rad.iter().any(|v| !v.is_finite()) {
            return Err(format!("{origin}: home_rad = {:?}: expected finite angles", self.home_rad));
        }
        let p = &self.planner;
        if !(p.step_rad > 0.0 && p.resolution_rad > 0.0 && p.sampling_half_width_rad > 0.0 && p.time_budget_s > 0.0) {
            return Err(format!(
                "{origin}: planner: step_rad, resolution_rad, sampling_half_width_rad and time_budget_s must be positive"
            ));
        }
        // Work the planner's settings imply, bounded: collision checks per radian of path, the
        // tree's size, the time it may take (`resolution_rad = 1e-12` checked a segment forever).
        let bounds = [
            ("resolution_rad", p.resolution_rad, MIN_RESOLUTION_RAD, std::f32::consts::PI),
            ("step_rad", p.step_rad, MIN_RESOLUTION_RAD, std::f32::consts::TAU),
            ("sampling_half_width_rad", p.sampling_half_width_rad, MIN_RESOLUTION_RAD, std::f32::consts::TAU),
            ("time_budget_s", p.time_budget_s, 1e-3, MAX_PLANNING_S),
        ];
        if let Some((field, value, lo, hi)) = bounds.iter().find(|(_, v, lo, hi)| !(lo..=hi).contains(&v)) {
            return Err(format!("{origin}: planner.{field} = {value}: expected {lo} to {hi}"));
        }
        if !(1..=MAX_PLANNER_ITERATIONS).contains(&p.max_iterations) {
            return Err(format!(
                "{origin}: planner.max_iterations = {}: expected 1 to {MAX_PLANNER_ITERATIONS}",
                p.max_iterations
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_settings_are_the_defaults() {
        let config: BuildConfig = toml::from_str(include_str!("../../../assets/build/default.toml")).unwrap();
        let defaults = BuildConfig::default();
        assert_eq!(config.home_rad.len(), defaults.home_rad.len());
        for (a, b) in config.home_rad.iter().zip(&defaults.home_rad) {
            assert!((a - b).abs() < 1e-6);
        }
        assert_eq!(BuildConfig { home_rad: defaults.home_rad.clone(), ..config }, defaults);
        defaults.validate("defaults").unwrap();
    }

    #[test]
    fn bad_numbers_are_named() {
        let bad = BuildConfig { clearance_m: -1.0, ..BuildConfig::default() };
        assert!(bad.validate("b.toml").unwrap_err().to_string().contains("b.toml: clearance_m"));
        let bad = BuildConfig {
            station: StationConfig { top_centre_m: [0.0, 0.0, -0.1], ..Default::default() },
            ..BuildConfig::default()
        };
        assert!(bad.validate("b.toml").unwrap_err().to_string().contains("station.top_centre_m"));
    }

    /// Issue 40: `settle_s = 1e9`, `gripper_s = 1e9` and `planner.resolution_rad = 1e-12` were
    /// accepted and ran for hours.
    #[test]
    fn settings_implying_unbounded_work_are_refused_by_name() {
        let planner = |p: PlannerConfig| BuildConfig { planner: p, ..BuildConfig::default() };
        let cases = [
            (BuildConfig { settle_s: 1e9, ..BuildConfig::default() }, "settle_s"),
            (BuildConfig { gripper_s: 1e9, ..BuildConfig::default() }, "gripper_s"),
            (BuildConfig { place_timeout_s: 1e9, ..BuildConfig::default() }, "place_timeout_s"),
            (planner(PlannerConfig { resolution_rad: 1e-12, ..Default::default() }), "planner.resolution_rad"),
            (planner(PlannerConfig { time_budget_s: 1e9, ..Default::default() }), "planner.time_budget_s"),
            (planner(PlannerConfig { max_iterations: usize::MAX, ..Default::default() }), "planner.max_iterations"),
        ];
        for (config, field) in cases {
            let err = config.validate("b.toml").unwrap_err().to_string();
            assert!(err.contains(&format!("b.toml: {field} = ")) && err.contains("expected"), "{err}");
        }
        BuildConfig { settle_s: 600.0, ..BuildConfig::default() }.validate("b.toml").unwrap();
    }
}

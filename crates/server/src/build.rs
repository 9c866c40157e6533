//! The `build` component: can the UR10 with its gripper build this structure, in this order, and
//! where does it fail? The boxes in their order become a plan, in the robot's frame, and
//! mason-construct builds it as `mason build` does.

use std::path::{Path, PathBuf};

use mason_construct::{BuildConfig, BuildReport, Builder, Placer, PolicyPlacer, ScriptedPlacer};
use mason_model::Plan;
use mason_stability::{Block, Cancel};
use rapier3d::math::Pose;
use serde_json::Value;

use crate::hops::{HopsError, SolveRequest, output, plane_json, report_data, string_data};

/// The placer a request asks for when it names none.
pub(crate) const SCRIPTED: &str = "scripted";

/// Simulated seconds a build step takes on the default settings (grasp, carry, place, retreat:
/// the default wall's 4 steps simulate 56 s), for admission.
const SECONDS_PER_STEP: f64 = 14.0;

/// A build request read and checked.
pub(crate) struct BuildWork {
    /// The structure in the robot's frame.
    plan: Plan,
    library: mason_model::PartLibrary,
    /// The robot base's pose in the document, metres.
    base: Pose,
    /// Target poses in the document, metres (for the answer's planes).
    targets: Vec<Pose>,
    config: BuildConfig,
    /// `None` for the scripted placer, else the policy's directory.
    policy: Option<PathBuf>,
}

fn input_error(param: &str, problem: String) -> HopsError {
    HopsError::Input { param: param.into(), problem }
}

/// The one plane of an optional plane input.
fn optional_plane(request: &SolveRequest, param: &str) -> Result<Option<Pose>, HopsError> {
    match request.planes(param)?.as_slice() {
        [] => Ok(None),
        [plane] => Ok(Some(*plane)),
        many => Err(input_error(param, format!("{} planes: expected one", many.len()))),
    }
}

/// The shipped policy `name` in `policies`: a directory holding `policy.safetensors`. Names are
/// plain (letters, digits, `-`, `_`), never paths.
fn policy_dir(name: &str, policies: &Path) -> Result<PathBuf, HopsError> {
    let plain = !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    let dir = policies.join(name);
    if plain && dir.join(mason_td3::POLICY_FILE).is_file() {
        return Ok(dir);
    }
    let mut offered: Vec<String> = std::fs::read_dir(policies)
        .map(|entries| {
            entries
                .filter_map(Result::ok)
                .filter(|e| e.path().join(mason_td3::POLICY_FILE).is_file())
                .filter_map(|e| e.file_name().into_string().ok())
                .collect()
        })
        .unwrap_or_default();
    offered.sort();
    offered.insert(0, SCRIPTED.to_owned());
    Err(input_error(
        "Placer",
        format!("`{}`: not a placer this server has; expected one of {}", clip(name), offered.join(", ")),
    ))
}

fn clip(text: &str) -> String {
    text.chars().take(60).collect()
}

/// The robot base's pose in the document (`Base`, default the world's) and the build settings with
/// the pickup station (`Station`) in the robot's frame.
pub(crate) fn robot_frame(request: &SolveRequest) -> Result<(Pose, BuildConfig), HopsError> {
    let base = optional_plane(request, "Base")?.unwrap_or(Pose::IDENTITY);
    let mut config = BuildConfig::default();
    if let Some(station) = optional_plane(request, "Station")? {
        config.station.top_centre_m = (base.inverse() * station).translation.to_array();
    }
    config.validate("input `Station`").map_err(HopsError::Build)?;
    Ok((base, config))
}

/// Reads a build request: the boxes in their order, the placer, the base and the station.
pub(crate) fn prepare(request: &SolveRequest, blocks: Vec<Block>, policies: &Path) -> Result<BuildWork, HopsError> {
    let placer = request.text("Placer")?.unwrap_or_else(|| SCRIPTED.to_owned());
    let policy = match placer.trim() {
        SCRIPTED => None,
        name => Some(policy_dir(name, policies)?),
    };
    let (base, config) = robot_frame(request)?;
    let to_robot = base.inverse();
    let targets: Vec<Pose> = blocks.iter().map(|b| b.pose).collect();
    let in_robot_frame: Vec<Block> = blocks.into_iter().map(|b| Block { pose: to_robot * b.pose, ..b }).collect();
    let (library, plan) = mason_stability::plan_from_blocks("Grasshopper structure", &in_robot_frame);
    // Unknown parts cannot occur; overlapping targets and parts below the ground are named here.
    let limits = mason_model::PlanLimits { max_reach_m: f32::INFINITY, ..Default::default() };
    plan.check(&library, &limits, "the structure (in the robot's frame)").map_err(|e| HopsError::Build(e.into()))?;
    Ok(BuildWork { plan, library, base, targets, config, policy })
}

impl BuildWork {
    /// The work it asks for, in part-seconds, as the stability components count it.
    pub(crate) fn part_seconds(&self) -> f64 {
        self.plan.len() as f64 * SECONDS_PER_STEP
    }

    /// Builds the structure and gives the outputs.
    pub(crate) fn run(&self, cancel: &Cancel, metres_per_unit: f32) -> Result<Vec<Value>, HopsError> {
        let mut placer: Box<dyn Placer> = match &self.policy {
            None => Box::new(ScriptedPlacer),
            Some(dir) => {
                let (observation_dim, policy) = mason_td3::policy_fn(dir)
                    .map_err(|e| input_error("Placer", format!("loading {}: {e}", dir.display())))?;
                let name = dir.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
                Box::new(PolicyPlacer::new(name, observation_dim, policy).map_err(HopsError::Build)?)
            }
        };
        let mut builder = Builder::with_library(self.config.clone(), self.library.clone()).map_err(HopsError::Build)?;
        let token = cancel.clone();
        builder.set_stop(Box::new(move || token.stop_reason()));
        let report = builder.build(&self.plan, placer.as_mut(), &mut |_, _| {}).map_err(HopsError::Build)?;
        Ok(self.outputs(&report, metres_per_unit))
    }

    fn outputs(&self, report: &BuildReport, unit: f32) -> Vec<Value> {
        let steps = &report.steps;
        let failed: Vec<usize> = steps.iter().filter(|s| !s.success).map(|s| s.step).collect();
        // Where each part stands at the end, in the document; its target where it is not there.
        let finals =
            steps.iter().zip(&self.targets).map(|(s, target)| s.final_pose.map_or(*target, |p| self.base * p.pose()));
        let length = |mm: Option<f32>| mm.map_or(-1.0, |mm| mm * 1e-3 / unit).to_string();
        let reason = |s: &mason_construct::StepReport| {
            s.failure.as_ref().map_or_else(
                || {
                    if s.success {
                        String::new()
                    } else {
                        "out_of_tolerance: ended beyond the step's tolerances".into()
                    }
                },
                |f| {
                    let tag = serde_json::to_value(f).ok().and_then(|v| v["reason"].as_str().map(str::to_owned));
                    let tag = tag.unwrap_or_default();
                    let detail = f.to_string();
                    format!("{tag}: {}", detail.strip_prefix(&format!("{tag}: ")).unwrap_or(&detail))
                },
            )
        };
        vec![
            output("Success", "System.Boolean", steps.iter().map(|s| s.success.to_string())),
            output("StepsBuilt", "System.Int32", [report.steps_succeeded.to_string()]),
            output("FirstFailure", "System.Int32", [failed.first().map_or(-1, |&s| s as i64).to_string()]),
            output("Failed", "System.Int32", failed.iter().map(usize::to_string)),
            output("Failures", "System.String", steps.iter().map(|s| string_data(&reason(s)))),
            output("PositionErrors", "System.Double", steps.iter().map(|s| length(s.position_error_mm))),
            output(
                "RotationErrors",
                "System.Double",
                steps.iter().map(|s| s.rotation_error_deg.unwrap_or(-1.0).to_string()),
            ),
            output("Disturbances", "System.Double", steps.iter().map(|s| length(Some(s.disturbance_mm)))),
            output("Planes", "Rhino.Geometry.Plane", finals.map(|p| plane_json(&p, unit))),
            output("FailedPlanes", "Rhino.Geometry.Plane", failed.iter().map(|&i| plane_json(&self.targets[i], unit))),
            output("Report", "System.String", [report_data(report)]),
        ]
    }
}

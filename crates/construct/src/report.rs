//! The constructability report: per step what happened, in JSON and Markdown.

use std::fmt::Write;

use mason_motion::{Contact, PlanError};
use serde::Serialize;

/// Why a step failed.
#[derive(Clone, Debug, PartialEq, Serialize, thiserror::Error)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Failure {
    /// The grasp recipe does not fit the part as planned.
    #[error("not graspable: {detail}")]
    NotGraspable {
        /// Why.
        detail: String,
    },
    /// A pose lies beyond the arm's reach.
    #[error("unreachable: the {pose} pose is {distance_m:.3} m from the shoulder, beyond the arm's {reach_m:.3} m")]
    Unreachable {
        /// Which pose: pickup, pregrasp, lift, approach, place, retreat.
        pose: String,
        /// Its distance from the shoulder, m.
        distance_m: f32,
        /// The arm's reach, m.
        reach_m: f32,
    },
    /// Within reach, but no joint solution within limits.
    #[error("no IK solution within the joint limits for the {pose} pose")]
    NoIkSolution {
        /// Which pose.
        pose: String,
    },
    /// Every solution for a pose collides.
    #[error("collision at the {pose} pose: {contact}")]
    Collision {
        /// Which pose.
        pose: String,
        /// What the best solution hits.
        contact: Contact,
    },
    /// The planner found no collision-free motion.
    #[error("no path for the {stage}: {error}")]
    NoPath {
        /// Which motion: to pregrasp, transport, home.
        stage: String,
        /// The planner's answer.
        error: PlanError,
    },
    /// The fingers closed but do not hold the part, or it slipped out while lifting.
    #[error("slipped during the {stage}")]
    Slipped {
        /// grasp or lift.
        stage: String,
    },
    /// The part fell out of the gripper while it was carried.
    #[error("dropped during the {stage}")]
    Dropped {
        /// Which motion.
        stage: String,
    },
    /// The simulation diverged or refused a command.
    #[error("simulation: {message}")]
    Simulation {
        /// The simulator's message.
        message: String,
    },
}

/// One step of the plan as built.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepReport {
    /// Step index in the plan (0-based).
    pub step: usize,
    /// Part type id.
    pub part: String,
    /// Target position, m.
    pub target_m: [f32; 3],
    /// Whether the part ended within tolerance without disturbing earlier parts.
    pub success: bool,
    /// Distance of the part's final centre from its target, mm (absent if never placed).
    pub position_error_mm: Option<f32>,
    /// Angle between the part's final and target orientations, degrees.
    pub rotation_error_deg: Option<f32>,
    /// Largest movement of an earlier part during this step, mm.
    pub disturbance_mm: f32,
    /// Time spent choosing IK solutions and planning paths, ms.
    pub planning_ms: f64,
    /// Planner iterations (0 where straight segments were free).
    pub planner_iterations: usize,
    /// Simulated time of the step, s.
    pub sim_s: f32,
    /// Why it failed, if it did.
    pub failure: Option<Failure>,
    /// Whether the failure left the arm where no path could start (touching the ground, a part
    /// or the station), so that the build put it back at home before the next step, as an
    /// operator would: the later steps' results assume that help.
    pub arm_reset: bool,
    /// Where the part stands when the whole build is over (later steps may have moved it): its
    /// centre, m, and its orientation as a unit quaternion `[w, x, y, z]`. Absent for a part that
    /// never reached the structure or was cleared off the site after a failed step.
    pub final_pose: Option<FinalPose>,
    /// The depth camera's estimate of the placed part against its true pose, where
    /// `BuildConfig::camera` is set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraEstimate>,
    /// The depth camera's estimate, at the handover, of where the part sat in the fingers, against
    /// the truth (both in the TCP's frame), where `BuildConfig::camera` is set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub in_hand: Option<CameraEstimate>,
}

/// How well the cell's depth camera saw a placed part.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CameraEstimate {
    /// The estimated centre's distance from the true one, mm; absent where no estimate came out.
    pub error_mm: Option<f32>,
    /// The estimated orientation's angle from the true one, degrees.
    pub error_deg: Option<f32>,
    /// The share of the top face the camera saw (the arm hides some of it).
    pub seen_share: Option<f32>,
    /// Why there is no estimate.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub problem: Option<String>,
}

/// A part's pose at the end of a build.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FinalPose {
    /// Centre, m.
    pub position_m: [f32; 3],
    /// Unit quaternion, `[w, x, y, z]` (COMPAS's order).
    pub orientation: [f32; 4],
}

impl FinalPose {
    /// The pose in glam's types.
    pub fn pose(&self) -> glamx::Pose3 {
        let [w, x, y, z] = self.orientation;
        glamx::Pose3::from_parts(self.position_m.into(), glam::Quat::from_xyzw(x, y, z, w))
    }
}

/// The whole build.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BuildReport {
    /// The plan's name.
    pub plan: String,
    /// The placer used: `scripted` or the policy's path.
    pub placer: String,
    /// Steps in the plan.
    pub steps_total: usize,
    /// Steps that succeeded.
    pub steps_succeeded: usize,
    /// Whether every step succeeded.
    pub success: bool,
    /// Largest final error of a placed part, mm.
    pub max_position_error_mm: Option<f32>,
    /// Largest final angle error, degrees.
    pub max_rotation_error_deg: Option<f32>,
    /// Simulated time, s.
    pub sim_s: f32,
    /// Wall-clock time, s.
    pub wall_s: f64,
    /// Every step.
    pub steps: Vec<StepReport>,
}

impl BuildReport {
    /// The report as Markdown, for people.
    pub fn to_markdown(&self) -> String {
        let mut md = String::new();
        let verdict = if self.success { "built" } else { "not built" };
        let _ = writeln!(md, "# Constructability report: {}\n", self.plan);
        let _ = writeln!(
            md,
            "**{verdict}**: {} of {} steps succeeded; placer `{}`; {:.1} s simulated in {:.1} s.\n",
            self.steps_succeeded, self.steps_total, self.placer, self.sim_s, self.wall_s
        );
        let _ = writeln!(
            md,
            "| step | part | target (m) | result | error (mm) | error (°) | disturbance (mm) | planning (ms) | reason |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
        let number = |v: Option<f32>, digits: usize| v.map_or("–".to_owned(), |v| format!("{v:.digits$}"));
        for s in &self.steps {
            let [x, y, z] = s.target_m;
            let _ = writeln!(
                md,
                "| {} | {} | {x:.3}, {y:.3}, {z:.3} | {} | {} | {} | {:.2} | {:.1} | {} |",
                s.step,
                s.part,
                if s.success { "ok" } else { "**failed**" },
                number(s.position_error_mm, 2),
                number(s.rotation_error_deg, 2),
                s.disturbance_mm,
                s.planning_ms,
                s.failure.as_ref().map_or(String::new(), |f| f.to_string().replace('|', "/"))
                    + if s.arm_reset { "; the arm was left stuck and put back at home" } else { "" },
            );
        }
        type Of = fn(&StepReport) -> Option<&CameraEstimate>;
        let estimates: [(&str, &str, Of); 2] = [
            ("placed parts", "their true poses", |s| s.camera.as_ref()),
            ("grasps at the handover", "where the parts sat in the fingers", |s| s.in_hand.as_ref()),
        ];
        for (what, against, estimate) in estimates {
            let seen: Vec<f32> = self.steps.iter().filter_map(|s| estimate(s)?.error_mm).collect();
            if seen.is_empty() {
                continue;
            }
            let mean = seen.iter().sum::<f32>() / seen.len() as f32;
            let worst = seen.iter().copied().fold(0.0, f32::max);
            let _ = writeln!(
                md,
                "\nDepth camera: {} {what} estimated, {mean:.2} mm off {against} on average, {worst:.2} mm at worst.",
                seen.len()
            );
        }
        md
    }
}

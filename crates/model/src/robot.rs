use std::path::{Path, PathBuf};

use glam::{EulerRot, Quat, Vec3};
use glamx::Pose3;
use serde::{Deserialize, Serialize};

use crate::ModelError;

/// The bundled UR10 + RH-P12-RN description (see `assets/robots/`).
pub const DEFAULT_URDF: &str = include_str!("../../../assets/robots/ur10_rh_p12_rn.urdf");

/// Which parts of a URDF Mason drives: the arm's joints, the gripper's motor, the tool frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotRoles {
    /// URDF file to load; `None` uses the bundled UR10 + RH-P12-RN.
    pub urdf_path: Option<PathBuf>,
    /// The arm's revolute joints from base to flange, in action order. Default: the six UR joints.
    pub arm_joints: Vec<String>,
    /// The gripper joint driven by the motor; joints with `<mimic joint="...">` of it follow it.
    /// Default `rh_r1`.
    pub gripper_joint: String,
    /// Link (or frame) of the tool centre point between the fingertips. Default `tcp`.
    pub tcp_frame: String,
    /// Fingertip frames for tactile sensors, `[left, right]`. Default `fingertip_left`, `fingertip_right`.
    pub fingertip_frames: [String; 2],
}

impl Default for RobotRoles {
    fn default() -> Self {
        Self {
            urdf_path: None,
            arm_joints: [
                "shoulder_pan_joint",
                "shoulder_lift_joint",
                "elbow_joint",
                "wrist_1_joint",
                "wrist_2_joint",
                "wrist_3_joint",
            ]
            .map(String::from)
            .to_vec(),
            gripper_joint: "rh_r1".into(),
            tcp_frame: "tcp".into(),
            fingertip_frames: ["fingertip_left".into(), "fingertip_right".into()],
        }
    }
}

/// Limits of one joint as the URDF states them (rad, rad/s, N·m for revolute joints).
#[derive(Clone, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit.
    pub lower: f32,
    /// Upper position limit.
    pub upper: f32,
    /// Velocity limit (absolute).
    pub velocity: f32,
    /// Effort limit (absolute).
    pub effort: f32,
}

/// A parsed robot description: the URDF text and the facts Mason needs from it that
/// `rapier3d-urdf` does not carry (limits, mimic couplings, named frames).
#[derive(Clone, Debug)]
pub struct RobotDescription {
    urdf: String,
    mesh_dir: PathBuf,
    robot: urdf_rs::Robot,
}

impl RobotDescription {
    /// The bundled UR10 with its gripper.
    pub fn bundled() -> Self {
        Self::from_urdf_str(DEFAULT_URDF, Path::new("."), "<bundled>").expect("the bundled URDF is valid")
    }

    /// The bundled arm's reach from its shoulder, m: the UR10 data sheet's 1,300 mm, which plans,
    /// tasks and generated structures are bounded by. (`mason build` also measures its loaded
    /// arm's TCP, which reaches past this by the gripper's length, to name an unreachable pose.)
    pub const BUNDLED_REACH_M: f32 = 1.3;

    /// Where the bundled arm's shoulder stands, base frame: the origin of its first joint
    /// (`shoulder_pan_joint`, UR10's d1 = 0.1273 m up). Read once from the URDF.
    pub fn bundled_shoulder_m() -> Vec3 {
        static SHOULDER: std::sync::OnceLock<Vec3> = std::sync::OnceLock::new();
        *SHOULDER.get_or_init(|| {
            let robot = Self::bundled();
            let joint = robot
                .robot
                .joints
                .iter()
                .find(|j| j.name == "shoulder_pan_joint")
                .expect("the bundled arm's first joint");
            urdf_pose(&joint.origin).translation
        })
    }

    /// Loads the URDF named by `roles`, or the bundled one.
    pub fn load(roles: &RobotRoles) -> Result<Self, ModelError> {
        match &roles.urdf_path {
            None => Ok(Self::bundled()),
            Some(path) => Self::from_path(path),
        }
    }

    /// Loads a URDF file. Mesh references `package://NAME/...` resolve to the nearest folder named
    /// NAME at or above the file's folder, or beside one of its ancestors, as in a ROS package
    /// layout; `file://` prefixes are dropped.
    pub fn from_path(path: &Path) -> Result<Self, ModelError> {
        let text =
            crate::limits::read_input_file(path).map_err(|source| ModelError::Io { path: path.to_owned(), source })?;
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let origin = path.display().to_string();
        let text = resolve_mesh_uris(&text, dir, &origin)?;
        Self::from_urdf_str(&text, dir, &origin)
    }

    /// Parses URDF text; `mesh_dir` resolves relative mesh file names.
    pub fn from_urdf_str(text: &str, mesh_dir: &Path, origin: &str) -> Result<Self, ModelError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::parse(origin, "URDF", e))?;
        Ok(Self { urdf: text.to_owned(), mesh_dir: mesh_dir.to_owned(), robot })
    }

    /// The robot's name.
    pub fn name(&self) -> &str {
        &self.robot.name
    }

    /// The URDF text.
    pub fn urdf(&self) -> &str {
        &self.urdf
    }

    /// Directory for relative mesh paths.
    pub fn mesh_dir(&self) -> &Path {
        &self.mesh_dir
    }

    /// The parsed URDF.
    pub fn urdf_robot(&self) -> &urdf_rs::Robot {
        &self.robot
    }

    fn joint(&self, name: &str) -> Result<&urdf_rs::Joint, ModelError> {
        self.robot.joints.iter().find(|j| j.name == name).ok_or_else(|| self.invalid(format!("no joint `{name}`")))
    }

    fn invalid(&self, problem: String) -> ModelError {
        ModelError::InvalidRobot { robot: self.robot.name.clone(), problem }
    }

    /// Limits of a joint; velocity and effort must be positive.
    pub fn limits(&self, joint: &str) -> Result<JointLimits, ModelError> {
        let j = self.joint(joint)?;
        let l = &j.limit;
        if !(l.velocity > 0.0 && l.effort > 0.0 && l.lower <= l.upper) {
            return Err(self.invalid(format!(
                "joint `{joint}`: limits lower {} upper {} velocity {} effort {}: expected lower ≤ upper and positive velocity and effort",
                l.lower, l.upper, l.velocity, l.effort
            )));
        }
        Ok(JointLimits {
            lower: l.lower as f32,
            upper: l.upper as f32,
            velocity: l.velocity as f32,
            effort: l.effort as f32,
        })
    }

    /// The URDF child link of a joint.
    pub fn child_link(&self, joint: &str) -> Result<&str, ModelError> {
        Ok(&self.joint(joint)?.child.link)
    }

    /// Joints that mimic `driver`: `(name, multiplier, offset)`.
    pub fn mimics_of(&self, driver: &str) -> Vec<(&str, f32, f32)> {
        self.robot
            .joints
            .iter()
            .filter_map(|j| {
                let m = j.mimic.as_ref().filter(|m| m.joint == driver)?;
                Some((j.name.as_str(), m.multiplier.unwrap_or(1.0) as f32, m.offset.unwrap_or(0.0) as f32))
            })
            .collect()
    }

    /// Resolves a named frame (a URDF link) to the nearest ancestor link for which `has_body`
    /// holds, through fixed joints only: returns that link's name and `link_from_frame`.
    pub fn frame_on_body(&self, frame: &str, has_body: impl Fn(&str) -> bool) -> Result<(String, Pose3), ModelError> {
        if !self.robot.links.iter().any(|l| l.name == frame) {
            return Err(self.invalid(format!("no link or frame `{frame}`")));
        }
        let mut link = frame.to_owned();
        let mut link_from_frame = Pose3::IDENTITY;
        while !has_body(&link) {
            let joint = self
                .robot
                .joints
                .iter()
                .find(|j| j.child.link == link)
                .ok_or_else(|| self.invalid(format!("frame `{frame}` is not attached to any body")))?;
            if joint.joint_type != urdf_rs::JointType::Fixed {
                return Err(
                    self.invalid(format!("frame `{frame}` hangs from moving joint `{}` without a body", joint.name))
                );
            }
            link_from_frame = urdf_pose(&joint.origin) * link_from_frame;
            link = joint.parent.link.clone();
        }
        Ok((link, link_from_frame))
    }
}

/// Rewrites `package://` and `file://` mesh URIs into file paths.
fn resolve_mesh_uris(text: &str, dir: &Path, origin: &str) -> Result<String, ModelError> {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(i) = rest.find("package://") {
        out.push_str(&rest[..i]);
        let after = &rest[i + "package://".len()..];
        let name_end =
            after.find('/').ok_or_else(|| ModelError::parse(origin, "URDF", "`package://` URI without a path"))?;
        let package = &after[..name_end];
        let root = dir
            .ancestors()
            .find_map(|a| {
                if a.file_name().is_some_and(|n| n == package) {
                    Some(a.to_path_buf())
                } else {
                    Some(a.join(package)).filter(|p| p.is_dir())
                }
            })
            .ok_or_else(|| {
                ModelError::parse(
                    origin,
                    "URDF",
                    format!("mesh package `{package}` not found at or above {}", dir.display()),
                )
            })?;
        out.push_str(&root.display().to_string());
        rest = &after[name_end..];
    }
    out.push_str(rest);
    Ok(out.replace("file://", ""))
}

/// A URDF `<origin xyz rpy>` as a pose (rpy: fixed-axis roll about x, then pitch about y, then yaw about z).
pub fn urdf_pose(pose: &urdf_rs::Pose) -> Pose3 {
    let [x, y, z] = pose.xyz.0.map(|v| v as f32);
    let [r, p, yaw] = pose.rpy.0.map(|v| v as f32);
    Pose3::from_parts(Vec3::new(x, y, z), Quat::from_euler(EulerRot::ZYX, yaw, p, r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_robot_has_its_roles() {
        let robot = RobotDescription::bundled();
        let roles = RobotRoles::default();
        for j in &roles.arm_joints {
            robot.limits(j).unwrap();
        }
        assert_eq!(robot.limits("shoulder_pan_joint").unwrap().velocity, 2.094);
        assert_eq!(robot.limits("wrist_3_joint").unwrap().effort, 54.0);
        let mimics: Vec<_> = robot.mimics_of("rh_r1").into_iter().map(|m| m.0).collect();
        assert_eq!(mimics, ["rh_r2", "rh_l1", "rh_l2"]);
    }

    #[test]
    fn tcp_resolves_to_the_gripper_body() {
        let robot = RobotDescription::bundled();
        let (link, pose) = robot.frame_on_body("tcp", |l| l == "rh_p12_rn_base").unwrap();
        assert_eq!(link, "rh_p12_rn_base");
        assert!((pose.translation - Vec3::new(0.0, 0.0, 0.18)).length() < 1e-6);
    }

    #[test]
    fn every_link_has_mass_and_the_arm_masses_match_the_spec() {
        let robot = RobotDescription::bundled();
        let mass = |l: &str| robot.urdf_robot().links.iter().find(|x| x.name == l).unwrap().inertial.mass.value;
        let arm = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link"];
        let masses: Vec<f64> = arm.iter().map(|l| mass(l)).collect();
        assert_eq!(masses, [7.1, 12.7, 4.27, 2.0, 2.0, 0.365]);
        let gripper: f64 = robot
            .urdf_robot()
            .links
            .iter()
            .filter(|l| l.name.starts_with("rh_p12_rn"))
            .map(|l| l.inertial.mass.value)
            .sum();
        assert!((gripper - 0.5).abs() < 1e-9, "gripper mass {gripper}");
    }
}

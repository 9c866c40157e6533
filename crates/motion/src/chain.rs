//! The arm as a serial chain read from a URDF: forward kinematics, the Jacobian, and the collision
//! geometry carried by each moving frame.

use glam::{Quat, Vec3};
use glamx::Pose3 as Pose;
use mason_model::{RobotDescription, RobotRoles, urdf_pose};
use urdf_rs::{Geometry, JointType};

use crate::MotionError;

/// One revolute joint of the arm.
#[derive(Clone, Debug)]
pub struct ArmJoint {
    /// URDF name.
    pub name: String,
    /// Pose of the joint frame in the previous moving frame (fixed joints between them folded in).
    pub previous_from_joint: Pose,
    /// Rotation axis in the joint frame (unit).
    pub axis: Vec3,
    /// Position limits, rad.
    pub lower: f32,
    /// Position limits, rad.
    pub upper: f32,
    /// Velocity limit, rad/s.
    pub velocity: f32,
}

/// A collision primitive fixed to one moving frame of the chain.
#[derive(Clone, Debug)]
pub struct LinkShape {
    /// The URDF link it comes from.
    pub link: String,
    /// Moving frame index: 0 is the base, `k` the frame after arm joint `k` (1-based).
    pub frame: usize,
    /// Pose in that frame.
    pub frame_from_shape: Pose,
    /// The primitive.
    pub primitive: Primitive,
}

/// Collision primitives the planner checks. URDF cylinders become capsules of the same radius
/// whose segment spans the cylinder's length (a slightly larger, conservative volume that
/// parry tests much faster than a cylinder).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Primitive {
    /// A box with these half extents, m.
    Cuboid {
        /// Half extents, m.
        half_extents: Vec3,
    },
    /// A capsule along its local z axis.
    Capsule {
        /// Half length of the segment, m.
        half_length: f32,
        /// Radius, m.
        radius: f32,
    },
    /// A sphere.
    Ball {
        /// Radius, m.
        radius: f32,
    },
}

impl Primitive {
    /// Radius of a sphere about the shape's origin that contains it.
    pub fn bounding_radius(&self) -> f32 {
        match *self {
            Primitive::Cuboid { half_extents } => half_extents.length(),
            Primitive::Capsule { half_length, radius } => half_length + radius,
            Primitive::Ball { radius } => radius,
        }
    }
}

/// The arm from its base link to the tool centre point.
#[derive(Clone, Debug)]
pub struct Chain {
    /// The revolute joints, base to flange.
    pub joints: Vec<ArmJoint>,
    /// Pose of the TCP in the last moving frame.
    pub last_from_tcp: Pose,
    /// Collision shapes of every link that moves with (or is) the arm, the gripper at rest open.
    pub shapes: Vec<LinkShape>,
}

impl Chain {
    /// The bundled UR10 with its gripper.
    pub fn bundled() -> Self {
        Self::from_description(&RobotDescription::bundled(), &RobotRoles::default())
            .expect("the bundled robot is a chain")
    }

    /// Reads the chain from a URDF: the arm joints named by `roles` must lie, in order, on the
    /// path from the root link to the TCP frame, with only fixed joints between them. Every other
    /// link rides on the moving frame above it, with other movable joints (the fingers) at zero.
    pub fn from_description(description: &RobotDescription, roles: &RobotRoles) -> Result<Self, MotionError> {
        let urdf = description.urdf_robot();
        let invalid = |problem: String| MotionError::InvalidRobot { robot: urdf.name.clone(), problem };
        let parent_joint = |link: &str| urdf.joints.iter().find(|j| j.child.link == link);
        let root = urdf
            .links
            .iter()
            .find(|l| parent_joint(&l.name).is_none())
            .ok_or_else(|| invalid("no root link (every link has a parent)".into()))?;
        // Walk up from the TCP to the root, collecting joints.
        let mut path = Vec::new();
        let mut link = roles.tcp_frame.as_str();
        if !urdf.links.iter().any(|l| l.name == link) {
            return Err(invalid(format!("no TCP frame `{link}`")));
        }
        while let Some(joint) = parent_joint(link) {
            path.push(joint);
            link = &joint.parent.link;
            if path.len() > urdf.joints.len() {
                return Err(invalid("the joint tree has a cycle".into()));
            }
        }
        path.reverse();
        let mut joints = Vec::new();
        let mut pending = Pose::IDENTITY;
        for joint in &path {
            match joint.joint_type {
                JointType::Fixed => pending *= urdf_pose(&joint.origin),
                JointType::Revolute => {
                    let expected = roles.arm_joints.get(joints.len());
                    if expected != Some(&joint.name) {
                        return Err(invalid(format!(
                            "joint `{}` on the way to the TCP is not the next arm joint (expected {:?})",
                            joint.name, expected
                        )));
                    }
                    let limits = description.limits(&joint.name).map_err(|e| invalid(e.to_string()))?;
                    let axis = Vec3::from(joint.axis.xyz.0.map(|v| v as f32)).normalize_or_zero();
                    if axis == Vec3::ZERO {
                        return Err(invalid(format!("joint `{}` has a zero axis", joint.name)));
                    }
                    joints.push(ArmJoint {
                        name: joint.name.clone(),
                        previous_from_joint: pending * urdf_pose(&joint.origin),
                        axis,
                        lower: limits.lower,
                        upper: limits.upper,
                        velocity: limits.velocity,
                    });
                    pending = Pose::IDENTITY;
                }
                _ => {
                    return Err(invalid(format!(
                        "joint `{}` ({:?}) between base and TCP: only revolute arm joints and fixed joints are supported",
                        joint.name, joint.joint_type
                    )));
                }
            }
        }
        if joints.len() != roles.arm_joints.len() {
            return Err(invalid(format!(
                "found {} of the {} arm joints between root and TCP",
                joints.len(),
                roles.arm_joints.len()
            )));
        }
        // Every link's pose in the moving frame it rides on: depth-first from the root.
        let mut shapes = Vec::new();
        let mut stack = vec![(root.name.as_str(), 0usize, Pose::IDENTITY)];
        while let Some((name, frame, frame_from_link)) = stack.pop() {
            let link = urdf.links.iter().find(|l| l.name == name).expect("joint children are links");
            for collision in &link.collision {
                let primitive = match &collision.geometry {
                    Geometry::Box { size } => {
                        Primitive::Cuboid { half_extents: Vec3::from(size.0.map(|v| v as f32)) * 0.5 }
                    }
                    Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
                        Primitive::Capsule { half_length: *length as f32 * 0.5, radius: *radius as f32 }
                    }
                    Geometry::Sphere { radius } => Primitive::Ball { radius: *radius as f32 },
                    Geometry::Mesh { filename, .. } => {
                        return Err(invalid(format!(
                            "link `{name}`: mesh collision geometry (`{filename}`) is not supported by the planner; \
                             describe the link with boxes, cylinders, capsules or spheres"
                        )));
                    }
                };
                shapes.push(LinkShape {
                    link: name.to_owned(),
                    frame,
                    frame_from_shape: frame_from_link * urdf_pose(&collision.origin),
                    primitive,
                });
            }
            for joint in urdf.joints.iter().filter(|j| j.parent.link == name) {
                let arm_index = joints.iter().position(|a| a.name == joint.name);
                let child = joint.child.link.as_str();
                match arm_index {
                    Some(k) => stack.push((child, k + 1, Pose::IDENTITY)),
                    None => stack.push((child, frame, frame_from_link * urdf_pose(&joint.origin))),
                }
            }
        }
        Ok(Self { joints, last_from_tcp: pending, shapes })
    }

    /// Number of arm joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Poses of the moving frames in the base frame: `[base, after joint 1, …, after joint n]`.
    pub fn frames(&self, q: &[f32]) -> Vec<Pose> {
        let mut frames = Vec::with_capacity(self.joints.len() + 1);
        frames.push(Pose::IDENTITY);
        let mut pose = Pose::IDENTITY;
        for (joint, angle) in self.joints.iter().zip(q) {
            pose = pose * joint.previous_from_joint * Pose::from_rotation(Quat::from_axis_angle(joint.axis, *angle));
            frames.push(pose);
        }
        frames
    }

    /// `base_from_tcp` at joint angles `q`.
    pub fn forward(&self, q: &[f32]) -> Pose {
        *self.frames(q).last().expect("frames has the base") * self.last_from_tcp
    }

    /// Solves the TCP pose by damped least squares from `seed` (rad): the numerical fallback for
    /// any chain. Returns the angles within the limits, or `None` if it does not converge to
    /// 0.01 mm and 0.1 mrad.
    pub fn inverse_numerical(&self, base_from_tcp: &Pose, seed: &[f32]) -> Option<Vec<f32>> {
        let n = self.dof();
        let mut q: Vec<f64> = seed.iter().map(|v| f64::from(*v)).collect();
        for _ in 0..200 {
            let qf: Vec<f32> = q.iter().map(|v| *v as f32).collect();
            let frames = self.frames(&qf);
            let tcp = *frames.last()? * self.last_from_tcp;
            let dp = (base_from_tcp.translation - tcp.translation).as_dvec3();
            let dr = (base_from_tcp.rotation * tcp.rotation.inverse()).to_scaled_axis().as_dvec3();
            if dp.length() < 1e-5 && dr.length() < 1e-4 {
                let q: Vec<f32> = q.iter().map(|v| *v as f32).collect();
                return self.within_limits(&q).then_some(q);
            }
            // Geometric Jacobian, 6 × n, columns [axis × (p_tcp − p_joint); axis].
            let columns: Vec<[f64; 6]> = (0..n)
                .map(|k| {
                    let joint_pose = frames[k] * self.joints[k].previous_from_joint;
                    let axis = (joint_pose.rotation * self.joints[k].axis).as_dvec3();
                    let lever = (tcp.translation - joint_pose.translation).as_dvec3();
                    let v = axis.cross(lever);
                    [v.x, v.y, v.z, axis.x, axis.y, axis.z]
                })
                .collect();
            let error = [dp.x, dp.y, dp.z, dr.x, dr.y, dr.z];
            // Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e, with the 6 × 6 system solved by Gaussian elimination.
            let lambda2 = 1e-4;
            let mut a = [[0.0f64; 7]; 6];
            for (r, row) in a.iter_mut().enumerate() {
                for (c, cell) in row.iter_mut().take(6).enumerate() {
                    *cell = columns.iter().map(|col| col[r] * col[c]).sum::<f64>() + if r == c { lambda2 } else { 0.0 };
                }
                row[6] = error[r];
            }
            let y = solve6(a)?;
            let mut step: Vec<f64> = columns.iter().map(|col| (0..6).map(|r| col[r] * y[r]).sum()).collect();
            let norm = step.iter().map(|s| s * s).sum::<f64>().sqrt();
            if norm > 0.2 {
                step.iter_mut().for_each(|s| *s *= 0.2 / norm);
            }
            q.iter_mut().zip(&step).for_each(|(q, s)| *q += s);
        }
        None
    }

    /// Whether every angle lies within its joint's limits.
    pub fn within_limits(&self, q: &[f32]) -> bool {
        q.len() == self.dof() && self.joints.iter().zip(q).all(|(j, v)| (j.lower..=j.upper).contains(v))
    }

    /// Velocity limits, rad/s.
    pub fn velocity_limits(&self) -> Vec<f32> {
        self.joints.iter().map(|j| j.velocity).collect()
    }
}

/// Gaussian elimination with partial pivoting on an augmented 6 × 7 system.
fn solve6(mut a: [[f64; 7]; 6]) -> Option<[f64; 6]> {
    for c in 0..6 {
        let pivot = (c..6).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[pivot][c].abs() < 1e-12 {
            return None;
        }
        a.swap(c, pivot);
        let pivot_row = a[c];
        for row in a.iter_mut().skip(c + 1) {
            let f = row[c] / pivot_row[c];
            row.iter_mut().zip(&pivot_row).skip(c).for_each(|(x, p)| *x -= f * p);
        }
    }
    let mut x = [0.0; 6];
    for r in (0..6).rev() {
        x[r] = (a[r][6] - (r + 1..6).map(|k| a[r][k] * x[k]).sum::<f64>()) / a[r][r];
    }
    Some(x)
}

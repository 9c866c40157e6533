//! Collision checking of the arm, its gripper and a held part against the ground, fixed
//! obstacles (the pickup station, parts already placed) and itself, with parry3d.

use glam::{Quat, Vec3};
use glamx::Pose3 as Pose;
use parry3d::query;
use parry3d::shape::{Ball, Cuboid, Cylinder, Shape};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::{Chain, Primitive};

/// A fixed box in the robot's base frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// For reports: "station", "part 3", …
    pub name: String,
    /// Half extents, m.
    pub half_extents: Vec3,
    /// Pose in the base frame.
    pub pose: Pose,
}

/// A box held in the gripper, moving with the TCP.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeldPart {
    /// Half extents, m.
    pub half_extents: Vec3,
    /// Its pose in the TCP frame.
    pub tcp_from_part: Pose,
}

/// What the arm would hit.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "with", rename_all = "snake_case")]
pub enum Contact {
    /// A robot link (or the held part) below the ground plane's margin.
    Ground {
        /// URDF link, or "held part".
        link: String,
    },
    /// A link or the held part against an obstacle.
    Obstacle {
        /// URDF link, or "held part".
        link: String,
        /// The obstacle's name.
        obstacle: String,
    },
    /// Two links of the robot (or the held part and a link).
    SelfCollision {
        /// One link.
        a: String,
        /// The other.
        b: String,
    },
}

impl std::fmt::Display for Contact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Contact::Ground { link } => write!(f, "{link} hits the ground"),
            Contact::Obstacle { link, obstacle } => write!(f, "{link} hits {obstacle}"),
            Contact::SelfCollision { a, b } => write!(f, "{a} hits {b}"),
        }
    }
}

/// The world the arm moves in, in its base frame.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Fixed boxes.
    pub obstacles: Vec<Obstacle>,
    /// The part in the gripper, if any.
    pub held: Option<HeldPart>,
    /// Height of the ground plane in the base frame (the ground is checked unless `None`).
    pub ground_z: Option<f32>,
}

impl Scene {
    /// An empty scene with the ground at the base's height.
    pub fn with_ground() -> Self {
        Self { ground_z: Some(0.0), ..Self::default() }
    }
}

enum ParryShape {
    Cuboid(Cuboid),
    Cylinder(Cylinder),
    Ball(Ball),
}

impl ParryShape {
    fn as_shape(&self) -> &dyn Shape {
        match self {
            ParryShape::Cuboid(s) => s,
            ParryShape::Cylinder(s) => s,
            ParryShape::Ball(s) => s,
        }
    }

    /// Lowest z of the shape at `pose`.
    fn lowest_z(&self, pose: &Pose) -> f32 {
        match self {
            ParryShape::Cuboid(c) => {
                let h = c.half_extents;
                let m = glam::Mat3::from_quat(pose.rotation);
                pose.translation.z - (m.x_axis.z.abs() * h.x + m.y_axis.z.abs() * h.y + m.z_axis.z.abs() * h.z)
            }
            ParryShape::Cylinder(c) => {
                let axis_z = (pose.rotation * Vec3::Y).z;
                pose.translation.z - (c.half_height * axis_z.abs() + c.radius * (1.0 - axis_z * axis_z).max(0.0).sqrt())
            }
            ParryShape::Ball(b) => pose.translation.z - b.radius,
        }
    }
}

struct RobotShape {
    link: String,
    frame: usize,
    frame_from_shape: Pose,
    shape: ParryShape,
    radius: f32,
}

/// Checks configurations of one arm for collisions, keeping `margin` of clearance.
pub struct CollisionChecker {
    chain: Chain,
    shapes: Vec<RobotShape>,
    self_pairs: Vec<(usize, usize)>,
    margin: f32,
}

/// Frames that carry the base: never tested against the ground they stand on.
const BASE_FRAME: usize = 0;

impl CollisionChecker {
    /// A checker for `chain`. Link pairs one joint apart, or touching in at least half of 256
    /// random configurations (structurally overlapping, as MoveIt's setup assistant finds them),
    /// are not checked against each other.
    pub fn new(chain: &Chain, margin: f32) -> Self {
        let shapes: Vec<RobotShape> = chain
            .shapes
            .iter()
            .map(|s| {
                let (shape, frame_from_shape) = match s.primitive {
                    Primitive::Cuboid { half_extents } => {
                        (ParryShape::Cuboid(Cuboid::new(half_extents)), s.frame_from_shape)
                    }
                    // parry's cylinders run along y, URDF's along z.
                    Primitive::Capsule { half_length, radius } => (
                        ParryShape::Cylinder(Cylinder::new(half_length, radius)),
                        s.frame_from_shape * Pose::from_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)),
                    ),
                    Primitive::Ball { radius } => (ParryShape::Ball(Ball::new(radius)), s.frame_from_shape),
                };
                RobotShape {
                    link: s.link.clone(),
                    frame: s.frame,
                    frame_from_shape,
                    shape,
                    radius: s.primitive.bounding_radius(),
                }
            })
            .collect();
        let mut checker = Self { chain: chain.clone(), shapes, self_pairs: Vec::new(), margin };
        let candidates: Vec<(usize, usize)> = (0..checker.shapes.len())
            .flat_map(|a| (a + 1..checker.shapes.len()).map(move |b| (a, b)))
            .filter(|&(a, b)| checker.shapes[a].frame.abs_diff(checker.shapes[b].frame) >= 2)
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut hits = vec![0usize; candidates.len()];
        const SAMPLES: usize = 256;
        for _ in 0..SAMPLES {
            let q: Vec<f32> =
                chain.joints.iter().map(|j| rng.random_range(j.lower.max(-3.2)..=j.upper.min(3.2))).collect();
            let poses = checker.shape_poses(&q);
            for (hit, &(a, b)) in hits.iter_mut().zip(&candidates) {
                *hit += usize::from(checker.shapes_touch(a, &poses[a], b, &poses[b]));
            }
        }
        checker.self_pairs =
            candidates.into_iter().zip(hits).filter(|(_, hits)| *hits < SAMPLES / 2).map(|(pair, _)| pair).collect();
        checker
    }

    /// The clearance kept, m.
    pub fn margin(&self) -> f32 {
        self.margin
    }

    /// The chain checked.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    fn shape_poses(&self, q: &[f32]) -> Vec<Pose> {
        let frames = self.chain.frames(q);
        self.shapes.iter().map(|s| frames[s.frame] * s.frame_from_shape).collect()
    }

    fn shapes_touch(&self, a: usize, pa: &Pose, b: usize, pb: &Pose) -> bool {
        let (sa, sb) = (&self.shapes[a], &self.shapes[b]);
        if pa.translation.distance(pb.translation) > sa.radius + sb.radius + self.margin {
            return false;
        }
        within(pa, sa.shape.as_shape(), pb, sb.shape.as_shape(), self.margin)
    }

    /// The first contact at configuration `q`, or `None` if it is free. Obstacles named in
    /// `ignore` are skipped (the part about to be grasped, say).
    pub fn check(&self, q: &[f32], scene: &Scene, ignore: &[usize]) -> Option<Contact> {
        let frames = self.chain.frames(q);
        let poses: Vec<Pose> = self.shapes.iter().map(|s| frames[s.frame] * s.frame_from_shape).collect();
        let obstacles: Vec<(usize, &Obstacle, Cuboid, f32)> = scene
            .obstacles
            .iter()
            .enumerate()
            .filter(|(i, _)| !ignore.contains(i))
            .map(|(i, o)| (i, o, Cuboid::new(o.half_extents), o.half_extents.length()))
            .collect();
        for (shape, pose) in self.shapes.iter().zip(&poses) {
            if let Some(ground) = scene.ground_z
                && shape.frame != BASE_FRAME
                && shape.shape.lowest_z(pose) < ground + self.margin
            {
                return Some(Contact::Ground { link: shape.link.clone() });
            }
            if let Some(obstacle) = self.obstacle_hit(pose, shape.shape.as_shape(), shape.radius, &obstacles) {
                return Some(Contact::Obstacle { link: shape.link.clone(), obstacle });
            }
        }
        for &(a, b) in &self.self_pairs {
            if self.shapes_touch(a, &poses[a], b, &poses[b]) {
                return Some(Contact::SelfCollision { a: self.shapes[a].link.clone(), b: self.shapes[b].link.clone() });
            }
        }
        if let Some(held) = &scene.held {
            const HELD: &str = "held part";
            let tcp = *frames.last().expect("frames has the base") * self.chain.last_from_tcp;
            let pose = tcp * held.tcp_from_part;
            let cuboid = Cuboid::new(held.half_extents);
            let radius = held.half_extents.length();
            if let Some(ground) = scene.ground_z
                && ParryShape::Cuboid(cuboid).lowest_z(&pose) < ground + self.margin
            {
                return Some(Contact::Ground { link: HELD.into() });
            }
            if let Some(obstacle) = self.obstacle_hit(&pose, &cuboid, radius, &obstacles) {
                return Some(Contact::Obstacle { link: HELD.into(), obstacle });
            }
            // The part against the arm up to the forearm (the wrist and gripper hold it).
            let last = self.chain.dof();
            for (shape, shape_pose) in self.shapes.iter().zip(&poses).filter(|(s, _)| s.frame + 3 <= last) {
                if shape_pose.translation.distance(pose.translation) <= shape.radius + radius + self.margin
                    && within(shape_pose, shape.shape.as_shape(), &pose, &cuboid, self.margin)
                {
                    return Some(Contact::SelfCollision { a: HELD.into(), b: shape.link.clone() });
                }
            }
        }
        None
    }

    /// The first obstacle a shape at `pose` (bounding radius `radius`) comes within the margin of:
    /// a bounding-sphere test first, then the exact one.
    fn obstacle_hit(
        &self,
        pose: &Pose,
        shape: &dyn Shape,
        radius: f32,
        obstacles: &[(usize, &Obstacle, Cuboid, f32)],
    ) -> Option<String> {
        obstacles
            .iter()
            .find(|(_, obstacle, cuboid, obstacle_radius)| {
                pose.translation.distance(obstacle.pose.translation) <= radius + obstacle_radius + self.margin
                    && within(pose, shape, &obstacle.pose, cuboid, self.margin)
            })
            .map(|(_, obstacle, _, _)| obstacle.name.clone())
    }

    /// A contact on the straight joint-space segment from `a` to `b` (excluding `a`), sampled so
    /// that no joint moves more than `resolution` rad between samples; `None` if all are free.
    /// Samples are visited coarse to fine (the end, the middle, the quarters, …), which finds a
    /// blocked segment in few checks; the contact returned is the first found, at fraction `t`.
    pub fn check_segment(
        &self,
        a: &[f32],
        b: &[f32],
        resolution: f32,
        scene: &Scene,
        ignore: &[usize],
    ) -> Option<(f32, Contact)> {
        let longest = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        let n = (longest / resolution).ceil().max(1.0) as usize;
        let mut q = vec![0.0; a.len()];
        let mut sample = |i: usize| {
            let t = i as f32 / n as f32;
            q.iter_mut().zip(a.iter().zip(b)).for_each(|(q, (x, y))| *q = x + (y - x) * t);
            self.check(&q, scene, ignore).map(|contact| (t, contact))
        };
        if let Some(hit) = sample(n) {
            return Some(hit);
        }
        let mut stride = n.next_power_of_two();
        while stride > 1 {
            let half = stride / 2;
            // The midpoints of the previous level's intervals.
            for i in (half..n).step_by(stride) {
                if let Some(hit) = sample(i) {
                    return Some(hit);
                }
            }
            stride = half;
        }
        None
    }
}

/// Whether two shapes are within `margin` of each other (touching or overlapping included).
fn within(pa: &Pose, a: &dyn Shape, pb: &Pose, b: &dyn Shape, margin: f32) -> bool {
    if margin <= 0.0 {
        return query::intersection_test(pa, a, pb, b).map(|i| i.intersecting).unwrap_or(true);
    }
    query::distance(pa, a, pb, b).map(|d| d.distance <= margin).unwrap_or(true)
}

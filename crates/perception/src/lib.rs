//! What the cell's sensors tell about its parts.
//!
//! - [`cloud`]: a depth frame as world points, each with the area of the surface its pixel sees;
//!   [`look`]: the cell camera's noisy frame of a world, as such a cloud.
//! - [`estimate_in_hand`]: where the held part sits in the fingers, from the same fit.
//! - [`estimate_top_face`]: a placed part's pose from the depth camera, fitted around where the
//!   plan put it: its top face is segmented, its plane fitted, and its centre and heading taken
//!   from the face's area-weighted moments. A box's top face fixes all six degrees of freedom, and
//!   in a structure it is the face the camera always sees of the part placed last.
//!
//! The estimators are written here, by hand: the problem is a plane and a rectangle, and a general
//! registration library (ICP on the whole cloud) would need the same segmentation first.

use mason_model::PartType;
use mason_raster::Camera;
use mason_sim::depth_camera::{DepthCamera, DepthFrame};
use mason_sim::uncertainty::DepthNoise;
use mason_sim::{BodyKind, World};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Pose, Rotation, Vector};
use serde::Serialize;

/// A point of the cloud.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CloudPoint {
    /// World position, m.
    pub world_m: Vector,
    /// Where the camera saw it from, as a unit ray (world frame).
    pub ray: Vector,
    /// The area its pixel covers on a surface square to the ray, m²: depth² × cos(angle off the
    /// optical axis) / focal length². Weighing points by it (divided by the cosine of the
    /// surface's incidence) makes a face's sums its area's, however the perspective packs it.
    pub footprint_m2: f32,
}

/// The frame's readings (0: no reading) as world points seen by `camera`.
pub fn cloud(frame: &DepthFrame, camera: &Camera) -> Vec<CloudPoint> {
    let eye = camera.world_from_camera.translation;
    let focal_sq = camera.focal_px() * camera.focal_px();
    let mut points = Vec::with_capacity(frame.depth_m.len() / 2);
    for (i, &z) in frame.depth_m.iter().enumerate() {
        if z <= 0.0 {
            continue;
        }
        let (u, v) = ((i as u32 % frame.width) as f32 + 0.5, (i as u32 / frame.width) as f32 + 0.5);
        let in_camera = camera.unproject(u, v, z);
        let world_m = camera.world_from_camera * in_camera;
        let cos_off_axis = z / in_camera.length();
        points.push(CloudPoint {
            world_m,
            ray: (world_m - eye).normalize(),
            footprint_m2: z * z * cos_off_axis / focal_sq,
        });
    }
    points
}

/// What `camera` at `pose` sees of the bodies of `world` that `shown` keeps, through `noise`
/// (drawn from `rng`), as world points. Never the ground: seen from above it hides nothing, and its
/// pixels were most of a frame and four fifths of the time to make the cloud.
pub fn look(
    camera: &DepthCamera,
    pose: Pose,
    world: &World,
    noise: &DepthNoise,
    rng: &mut ChaCha8Rng,
    shown: impl Fn(BodyKind) -> bool,
) -> Vec<CloudPoint> {
    let mut frame = camera.capture_of(world, pose, |kind| kind != BodyKind::Ground && shown(kind));
    noise.apply(&mut frame.depth_m, rng);
    cloud(&frame, &camera.camera(pose))
}

/// Settings of [`estimate_top_face`].
#[derive(Clone, Debug, PartialEq)]
pub struct TopFaceConfig {
    /// Points count as the part's top face within this of its expected outline, m. It must be
    /// less than the joints between parts (4 mm), so the neighbours' tops stay out. Default 0.003.
    pub outline_gate_m: f32,
    /// … and within this of its expected height, m (the depth noise is 3 mm at 1.3 m). Default 0.012.
    pub height_gate_m: f32,
    /// Rounds of segmenting around the latest estimate and fitting again. Default 3.
    pub rounds: usize,
    /// Fewest points a fit takes. Default 100.
    pub min_points: usize,
    /// How far the part may stand from the expected pose along its top face's long side and in
    /// height, m: the first round's gates widen by it there. Default 0 (a placed part stands within a few millimetres of its target).
    pub search_m: f32,
    /// For a face whose middle or one end may be hidden (a held part, under the gripper and the
    /// wrist): its centre along its long side is taken from the points within this of its ends,
    /// m, from each end whose window is in view, instead of from the centroid of what is seen.
    /// Default none.
    pub end_window_m: Option<f32>,
    /// Held between fingers that close across the face's short side: the part's centre across it
    /// and its heading (the turn about the face's normal) stay the expected ones instead of coming
    /// from what is seen, which the fingers and a hidden end skew. The fingers centre what they
    /// hold and let it turn only about their closing axis, which tilts the face. Default false.
    pub pinned_across: bool,
}

impl Default for TopFaceConfig {
    fn default() -> Self {
        Self {
            outline_gate_m: 0.003,
            height_gate_m: 0.012,
            rounds: 3,
            min_points: 100,
            search_m: 0.0,
            end_window_m: None,
            pinned_across: false,
        }
    }
}

impl TopFaceConfig {
    /// For the part in the gripper, seen from above at the handover: the gripper hides the middle
    /// of its top face and the wrist often one end, so its centre along the face comes from 4 cm
    /// windows at the ends in view, its centre across and heading are the fingers', and the first round searches 2 cm
    /// around the nominal grasp (the grasp's offsets are up to 15 mm and 5°, which tilts the face's
    /// ends by 13 mm). Nothing else stands within 2 cm of a held part's top: it hovers 5 cm above
    /// its target.
    pub fn held() -> Self {
        Self {
            outline_gate_m: 0.004,
            rounds: 4,
            search_m: 0.02,
            end_window_m: Some(0.04),
            pinned_across: true,
            ..Self::default()
        }
    }
}

/// A part's pose as the camera sees it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PartEstimate {
    /// The estimated pose (the expected one's box axes, corrected).
    #[serde(skip)]
    pub pose: Pose,
    /// Points on its top face.
    pub points: usize,
    /// The top face's area as seen, as a share of the whole face's: under 1 where a neighbour
    /// or the arm hides part of it, which biases the centre towards what is seen.
    pub seen_share: f32,
    /// RMS distance of the face's points from the fitted plane, m.
    pub plane_rms_m: f32,
}

/// Why a part could not be estimated.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PerceptionError {
    /// Too few points where the part's top face should be.
    #[error(
        "{found} depth points on the part's top face where {needed} are needed: hidden, or not where the plan put it"
    )]
    TooFewPoints {
        /// Points found.
        found: usize,
        /// [`TopFaceConfig::min_points`].
        needed: usize,
    },
    /// Both ends of the part's top face are out of sight ([`TopFaceConfig::end_window_m`]).
    #[error("both ends of the part's top face are hidden (less than 85 % of each end window in view)")]
    EndHidden,
    /// The expected pose has no face up.
    #[error("no face of the part is up within 30° at its expected pose")]
    NoTopFace,
}

/// The pose of a box-shaped `part` standing near `expected` (world from part), from the points
/// of a cloud: its top face's points, segmented within the gates around the expected outline and
/// height, give the plane (height, tilt) by least squares and the centre and heading by their
/// area-weighted centroid and second moments; the part's centre lies half its height below the
/// face's. Each round segments again around the last estimate.
pub fn estimate_top_face(
    cloud: &[CloudPoint],
    part: &PartType,
    expected: Pose,
    config: &TopFaceConfig,
) -> Result<PartEstimate, PerceptionError> {
    let half = part.half_extents_m().to_array();
    let axes = [expected.rotation * Vector::X, expected.rotation * Vector::Y, expected.rotation * Vector::Z];
    let up_axis = (0..3).max_by(|&a, &b| axes[a].z.abs().total_cmp(&axes[b].z.abs())).expect("three axes");
    if axes[up_axis].z.abs() < 30f32.to_radians().cos() {
        return Err(PerceptionError::NoTopFace);
    }
    let (i, j) = match up_axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let (half_i, half_j, half_up) = (half[i], half[j], half[up_axis]);
    let mut pose = expected;
    let mut estimate = None;
    for round in 0..config.rounds.max(1) {
        let (u, v) = (pose.rotation * unit(i), pose.rotation * unit(j));
        let up = pose.rotation * unit(up_axis) * (pose.rotation * unit(up_axis)).z.signum();
        let top = pose.translation + up * half_up;
        // The first round searches along the face's long side and in height only: across it, a
        // placed part is pinned by its neighbours' joints and a held one by the fingers.
        let slack = if round == 0 { config.search_m } else { 0.0 };
        let (slack_i, slack_j) = if half_i >= half_j { (slack, 0.0) } else { (0.0, slack) };
        let face: Vec<&CloudPoint> = cloud
            .iter()
            .filter(|p| {
                let d = p.world_m - top;
                d.dot(up).abs() < config.height_gate_m + slack
                    && d.dot(u).abs() < half_i + config.outline_gate_m + slack_i
                    && d.dot(v).abs() < half_j + config.outline_gate_m + slack_j
            })
            .collect();
        if face.len() < config.min_points {
            return Err(PerceptionError::TooFewPoints { found: face.len(), needed: config.min_points });
        }
        // Side faces seen just below the top edge pass the height gate: a first plane, then only
        // the points within 2.5 robust standard deviations of it (the median absolute residual's).
        let first =
            fit_plane(&face, top, u, v, up).ok_or(PerceptionError::TooFewPoints { found: face.len(), needed: 3 })?;
        // A plane's height above `top` at offset `d`, and a point's distance above it.
        let height = |d: Vector, [a, b, c]: [f64; 3]| a as f32 + b as f32 * d.dot(u) + c as f32 * d.dot(v);
        let residual = |p: &CloudPoint, plane: [f64; 3]| {
            let d = p.world_m - top;
            d.dot(up) - height(d, plane)
        };
        let off: Vec<f32> = face.iter().map(|p| residual(p, first).abs()).collect();
        let mut sorted = off.clone();
        sorted.sort_by(f32::total_cmp);
        let sigma = (1.4826 * sorted[sorted.len() / 2]).max(2e-4);
        let face: Vec<&CloudPoint> =
            face.into_iter().zip(off).filter(|(_, r)| *r < 2.5 * sigma).map(|(p, _)| p).collect();
        if face.len() < config.min_points {
            return Err(PerceptionError::TooFewPoints { found: face.len(), needed: config.min_points });
        }
        let plane =
            fit_plane(&face, top, u, v, up).ok_or(PerceptionError::TooFewPoints { found: face.len(), needed: 3 })?;
        let [_, b, c] = plane;
        let n = (up - u * b as f32 - v * c as f32).normalize();
        // In the fitted plane: the area-weighted centroid and second moments of the face.
        let on_plane = |p: &CloudPoint| {
            let d = p.world_m - top;
            d - up * d.dot(up) + up * height(d, plane)
        };
        let weight = |p: &CloudPoint| face_weight(p, up);
        let (mut sum_w, mut centroid) = (0.0f64, [0.0f64; 2]);
        for p in &face {
            let q = on_plane(p);
            let w = f64::from(weight(p));
            sum_w += w;
            centroid[0] += w * f64::from(q.dot(u));
            centroid[1] += w * f64::from(q.dot(v));
        }
        let (cu, cv) = ((centroid[0] / sum_w) as f32, (centroid[1] / sum_w) as f32);
        // The face's centre: the centroid, or (the middle hidden) from its ends.
        let (mut centre_u, mut centre_v) = (cu, cv);
        if let Some(window) = config.end_window_m {
            // An end's window holds the face from `half − window` to its edge, so its centroid lies
            // halfway: the face's centre is `half − window / 2` further in. An end counts as in
            // view where the inner half of its window, inside the face however far off the part
            // is, shows at least 85 % of its area.
            let (long, half_long, half_short) =
                if half_i >= half_j { (u, half_i, half_j) } else { (v, half_j, half_i) };
            let mut ends = [(0.0f64, 0.0f64, 0.0f64); 2];
            for p in &face {
                let along = on_plane(p).dot(long);
                if along.abs() <= half_long - window {
                    continue;
                }
                let end = &mut ends[usize::from(along > 0.0)];
                let w = f64::from(weight(p));
                if along.abs() < half_long - 0.5 * window {
                    end.2 += w;
                }
                // A point below the face by more than the noise is likely on an end face, seen
                // obliquely right at the edge: it would pull the window's centroid out. (The cut
                // takes as many of the top face's points everywhere.)
                if residual(p, plane) > -sigma {
                    end.0 += w;
                    end.1 += w * f64::from(along);
                }
            }
            let inner_area = f64::from(2.0 * half_short * 0.5 * window);
            let centres: Vec<f32> = ends
                .iter()
                .zip([-1.0f32, 1.0])
                .filter(|((_, _, inner), _)| *inner >= 0.85 * inner_area)
                .map(|((w, sum, _), side)| (sum / w) as f32 - side * (half_long - 0.5 * window))
                .collect();
            if centres.is_empty() {
                return Err(PerceptionError::EndHidden);
            }
            let centre = centres.iter().sum::<f32>() / centres.len() as f32;
            let across = match (config.pinned_across, half_i >= half_j) {
                (true, _) => 0.0,
                (false, true) => cv,
                (false, false) => cu,
            };
            (centre_u, centre_v) = if half_i >= half_j { (centre, across) } else { (across, centre) };
        }
        let (mut suu, mut suv, mut svv) = (0.0f64, 0.0f64, 0.0f64);
        for p in &face {
            let q = on_plane(p);
            let (du, dv) = (f64::from(q.dot(u) - cu), f64::from(q.dot(v) - cv));
            let w = f64::from(weight(p));
            suu += w * du * du;
            suv += w * du * dv;
            svv += w * dv * dv;
        }
        // The principal axis of a rectangle's area lies along its long side (a square's is any:
        // keep the heading then). The turn from `u` to it, half the moments' angle.
        let turn = if (half_i - half_j).abs() > 0.01 {
            let angle = 0.5 * (2.0 * suv).atan2(suu - svv) as f32;
            if half_i >= half_j { angle } else { angle - std::f32::consts::FRAC_PI_2 }
        } else {
            0.0
        };
        let turn = if config.pinned_across { 0.0 } else { wrap_quarter(turn) };
        // On the fitted plane (tilted, it is not at height `a` away from the old centre).
        let in_face = u * centre_u + v * centre_v;
        let centre_top = top + in_face + up * height(in_face, plane);
        // The corrected axes: tilt `up` onto the plane's normal, then turn about it.
        let tilt = Rotation::from_rotation_arc(up, n);
        // The moments' angle runs from u towards v: a turn about u × v (up or down).
        let spin = u.cross(v).normalize();
        let rotation = Rotation::from_axis_angle(tilt * spin, turn) * tilt * pose.rotation;
        let centre = centre_top - n * half_up;
        let rms = (face.iter().map(|p| residual(p, plane).powi(2)).sum::<f32>() / face.len() as f32).sqrt();
        pose = Pose::from_parts(centre, rotation);
        let seen_share = (sum_w / f64::from(4.0 * half_i * half_j)) as f32;
        estimate = Some(PartEstimate { pose, points: face.len(), seen_share, plane_rms_m: rms });
    }
    estimate.ok_or(PerceptionError::TooFewPoints { found: 0, needed: config.min_points })
}

/// Where the part held at `tcp` sits in the fingers (TCP from part), seen in `cloud` around
/// `tcp_from_expected` (the nominal grasp, or the last estimate), with [`TopFaceConfig::held`].
pub fn estimate_in_hand(
    cloud: &[CloudPoint],
    part: &PartType,
    tcp: Pose,
    tcp_from_expected: Pose,
) -> Result<(PartEstimate, Pose), PerceptionError> {
    let estimate = estimate_top_face(cloud, part, tcp * tcp_from_expected, &TopFaceConfig::held())?;
    Ok((estimate, tcp.inverse() * estimate.pose))
}

/// A point's weight on a face of normal `up`: the area its pixel covers there.
fn face_weight(p: &CloudPoint, up: Vector) -> f32 {
    p.footprint_m2 / p.ray.dot(up).abs().max(0.2)
}

/// The plane through `face` as heights along `up` above `top`, `a + b·(d·u) + c·(d·v)`, by
/// area-weighted least squares (the 3 × 3 normal equations); `None` when they are singular.
fn fit_plane(face: &[&CloudPoint], top: Vector, u: Vector, v: Vector, up: Vector) -> Option<[f64; 3]> {
    let mut normal = [[0.0f64; 3]; 3];
    let mut rhs = [0.0f64; 3];
    for p in face {
        let d = p.world_m - top;
        let x = [1.0, f64::from(d.dot(u)), f64::from(d.dot(v))];
        let w = f64::from(face_weight(p, up));
        for r in 0..3 {
            for c in 0..3 {
                normal[r][c] += w * x[r] * x[c];
            }
            rhs[r] += w * x[r] * f64::from(d.dot(up));
        }
    }
    solve3(normal, rhs)
}

/// A turn folded into ±45°: a rectangle's moments fix its axis only up to a half turn, and the
/// expected heading is within a few degrees.
fn wrap_quarter(angle: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4};
    let mut a = angle;
    while a > FRAC_PI_4 {
        a -= FRAC_PI_2;
    }
    while a < -FRAC_PI_4 {
        a += FRAC_PI_2;
    }
    a
}

fn unit(axis: usize) -> Vector {
    [Vector::X, Vector::Y, Vector::Z][axis]
}

/// Solves a 3 × 3 system by Cramer's rule; `None` when it is singular.
fn solve3(m: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    if d.abs() < 1e-18 {
        return None;
    }
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let mut mk = m;
        for r in 0..3 {
            mk[r][k] = b[r];
        }
        *o = det(&mk) / d;
    }
    Some(out)
}

//! Closed-form inverse kinematics of the Universal Robots arms (UR3, UR5, UR10 and their like):
//! up to eight solutions per TCP pose.
//!
//! Derived on the standard DH model of the UR family (α = π/2, 0, 0, π/2, −π/2, 0; a = 0, a₂, a₃,
//! 0, 0, 0; d = d₁, 0, 0, d₄, d₅, d₆). The shoulder, elbow and wrist-1 axes are parallel, so the
//! wrist centre fixes θ₁ (two branches), the tool axis then θ₅ (two) and θ₆, and a planar
//! two-link problem θ₂, θ₃ (two) and θ₄. A URDF arm is matched to a DH table by checking the
//! chain's forward kinematics against it; the constant transforms between the URDF base and TCP
//! and the DH base and flange are measured then, so any tool on the flange works.

use glam::{DMat3, DVec3};
use glamx::Pose3 as Pose;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Chain;

/// DH lengths of a UR arm, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UrParameters {
    /// Shoulder height.
    pub d1: f64,
    /// Upper arm (negative, as UR publishes it).
    pub a2: f64,
    /// Forearm (negative).
    pub a3: f64,
    /// Wrist 1 offset.
    pub d4: f64,
    /// Wrist 2 offset.
    pub d5: f64,
    /// Wrist 3 to flange.
    pub d6: f64,
}

impl UrParameters {
    /// Universal Robots' published DH tables (CB3 and e-Series share them for UR3/5/10).
    pub const KNOWN: [(&'static str, UrParameters); 4] = [
        ("UR10", UrParameters { d1: 0.1273, a2: -0.612, a3: -0.5723, d4: 0.163941, d5: 0.1157, d6: 0.0922 }),
        ("UR5", UrParameters { d1: 0.089159, a2: -0.425, a3: -0.39225, d4: 0.10915, d5: 0.09465, d6: 0.0823 }),
        ("UR3", UrParameters { d1: 0.1519, a2: -0.24365, a3: -0.21325, d4: 0.11235, d5: 0.08535, d6: 0.0819 }),
        ("UR10e", UrParameters { d1: 0.1807, a2: -0.6127, a3: -0.57155, d4: 0.17415, d5: 0.11985, d6: 0.11655 }),
    ];

    /// `dh_base_from_flange` at joint angles `q` (f64).
    pub fn forward(&self, q: &[f64; 6]) -> (DMat3, DVec3) {
        let alpha =
            [std::f64::consts::FRAC_PI_2, 0.0, 0.0, std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2, 0.0];
        let a = [0.0, self.a2, self.a3, 0.0, 0.0, 0.0];
        let d = [self.d1, 0.0, 0.0, self.d4, self.d5, self.d6];
        let mut r = DMat3::IDENTITY;
        let mut p = DVec3::ZERO;
        for i in 0..6 {
            // T = Rz(θ) · Tz(d) · Tx(a) · Rx(α)
            let rz = DMat3::from_rotation_z(q[i]);
            p += r * (rz * DVec3::new(a[i], 0.0, 0.0) + DVec3::new(0.0, 0.0, d[i]));
            r = r * rz * DMat3::from_rotation_x(alpha[i]);
        }
        (r, p)
    }

    /// Every solution `q` (each angle in (−π, π]) with `forward(q)` = (`r`, `p`), up to eight,
    /// into `out`; returns how many. Near the wrist singularity (sin θ₅ ≈ 0) θ₆ is free and
    /// `theta6_hint` is used. Inputs that are reachable only up to rounding (elbow or wrist
    /// exactly stretched) are accepted within 1e-6 of the cosine's range.
    pub fn inverse(&self, r: &DMat3, p: DVec3, theta6_hint: f64, out: &mut [[f64; 6]; 8]) -> usize {
        let mut count = 0;
        let z6 = r.z_axis;
        let p5 = p - self.d6 * z6;
        let radius = (p5.x * p5.x + p5.y * p5.y).sqrt();
        if radius < self.d4.abs() {
            return 0;
        }
        // Sines and cosines come from the geometry (angle sums, ±√(1 − c²)); only the angles
        // reported cost a transcendental call, about half as many as a direct transcription.
        let phi = p5.y.atan2(p5.x);
        let (sin_phi, cos_phi) = (p5.y / radius, p5.x / radius);
        let sin_beta = self.d4 / radius;
        let cos_beta = (1.0 - sin_beta * sin_beta).max(0.0).sqrt();
        let beta = sin_beta.asin();
        for (theta1, cos_b) in [(phi + beta, cos_beta), (phi + std::f64::consts::PI - beta, -cos_beta)] {
            // θ1 = φ + β or φ + π − β: sin(π − β) = sin β, cos(π − β) = −cos β.
            let s1 = sin_phi * cos_b + cos_phi * sin_beta;
            let c1 = cos_phi * cos_b - sin_phi * sin_beta;
            let z1 = DVec3::new(s1, -c1, 0.0);
            let c5 = (p.dot(z1) - self.d4) / self.d6;
            if c5.abs() > 1.0 + 1e-6 {
                continue;
            }
            let c5 = c5.clamp(-1.0, 1.0);
            // T01 = Rz(θ1)·Tz(d1)·Rx(π/2): its inverse applied to the target, once per θ1.
            let r01 = DMat3::from_cols(DVec3::new(c1, s1, 0.0), DVec3::Z, DVec3::new(s1, -c1, 0.0));
            let r10 = r01.transpose();
            let r1 = r10 * *r;
            let p1 = r10 * (p - DVec3::new(0.0, 0.0, self.d1));
            let theta5 = c5.acos();
            let s5 = (1.0 - c5 * c5).max(0.0).sqrt();
            // θ6 for +θ5; for −θ5 both of its atan2 arguments change sign: θ6 + π.
            let (theta6, s6, c6) = if s5 < 1e-9 {
                let (s, c) = theta6_hint.sin_cos();
                (theta6_hint, s, c)
            } else {
                let (y6, x6) = (-r.y_axis.dot(z1) / s5, r.x_axis.dot(z1) / s5);
                let n = (y6 * y6 + x6 * x6).sqrt();
                (y6.atan2(x6), y6 / n, x6 / n)
            };
            let flipped = if s5 < 1e-9 { theta6 } else { theta6 + std::f64::consts::PI };
            let (s6f, c6f) = if s5 < 1e-9 { (s6, c6) } else { (-s6, -c6) };
            for (theta5, s5, theta6, s6, c6) in [(theta5, s5, theta6, s6, c6), (-theta5, -s5, flipped, s6f, c6f)] {
                // T46 = Rz(θ5)·Tz(d5)·Rx(−π/2)·Rz(θ6)·Tz(d6), written out.
                let r45 =
                    DMat3::from_cols(DVec3::new(c5, s5, 0.0), DVec3::new(0.0, 0.0, -1.0), DVec3::new(-s5, c5, 0.0));
                let r56 = DMat3::from_cols(DVec3::new(c6, s6, 0.0), DVec3::new(-s6, c6, 0.0), DVec3::Z);
                let r46 = r45 * r56;
                let p46 = r45 * DVec3::new(0.0, 0.0, self.d6) + DVec3::new(0.0, 0.0, self.d5);
                // Frame 4 in frame 1: T14 = T10 · T06 · T64.
                let r14 = r1 * r46.transpose();
                let p14 = p1 - r14 * p46;
                // The planar two-link problem in frame 1's xy plane.
                let (x, y) = (p14.x, p14.y);
                let c3 = (x * x + y * y - self.a2 * self.a2 - self.a3 * self.a3) / (2.0 * self.a2 * self.a3);
                if c3.abs() > 1.0 + 1e-6 {
                    continue;
                }
                let c3 = c3.clamp(-1.0, 1.0);
                let theta3 = c3.acos();
                let s3 = (1.0 - c3 * c3).max(0.0).sqrt();
                let x4 = r14.x_axis;
                let heading = x4.y.atan2(x4.x);
                let to_wrist = y.atan2(x);
                // atan2(a3·s3, a2 + a3·c3) for +θ3; for −θ3 it changes sign.
                let offset = (self.a3 * s3).atan2(self.a2 + self.a3 * c3);
                for (theta3, offset) in [(theta3, offset), (-theta3, -offset)] {
                    let theta2 = to_wrist - offset;
                    let theta4 = heading - theta2 - theta3;
                    out[count] = [theta1, theta2, theta3, theta4, theta5, theta6].map(wrap);
                    count += 1;
                }
            }
        }
        count
    }
}

/// Wraps an angle into (−π, π]. Loops rather than `rem_euclid`, whose `fmod` costs more than
/// the rest of an IK solve for the few turns angles here are off by.
pub fn wrap(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if !angle.is_finite() {
        return angle;
    }
    let mut a = angle;
    if a.abs() > 16.0 * TAU {
        a = (a + PI).rem_euclid(TAU) - PI;
    }
    while a > PI {
        a -= TAU;
    }
    while a <= -PI {
        a += TAU;
    }
    a
}

/// A URDF chain matched to a UR DH table: `urdf_base_from_tcp(q) = base · dh(q) · flange_from_tcp`.
#[derive(Clone, Debug)]
pub struct UrSolver {
    /// The matched table's name.
    pub model: &'static str,
    /// The DH lengths.
    pub parameters: UrParameters,
    base_r: DMat3,
    base_p: DVec3,
    flange_r: DMat3,
    flange_p: DVec3,
}

impl UrSolver {
    /// Matches `chain` against the known UR tables; `None` unless one reproduces the chain's
    /// forward kinematics to 1 µm at many random configurations.
    pub fn for_chain(chain: &Chain) -> Option<Self> {
        if chain.dof() != 6 {
            return None;
        }
        let urdf = |q: &[f64; 6]| {
            let pose = chain.forward(&q.map(|v| v as f32));
            (DMat3::from_quat(pose.rotation.as_dquat()), pose.translation.as_dvec3())
        };
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let samples: Vec<[f64; 6]> = (0..32).map(|_| std::array::from_fn(|_| rng.random_range(-3.0..3.0))).collect();
        UrParameters::KNOWN.iter().find_map(|(model, parameters)| {
            // The URDF base may be turned about z against the DH base (ROS's `base_link` is by π).
            [0.0, std::f64::consts::PI, std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2].iter().find_map(
                |yaw| {
                    let base_r = DMat3::from_rotation_z(*yaw);
                    let (r0, p0) = parameters.forward(&[0.0; 6]);
                    let (u0, t0) = urdf(&[0.0; 6]);
                    // u = B·D·F  ⇒  F = (B·D)⁻¹ · u
                    let (br, bp) = (base_r, DVec3::ZERO);
                    let bd_r = br * r0;
                    let bd_p = br * p0 + bp;
                    let flange_r = bd_r.transpose() * u0;
                    let flange_p = bd_r.transpose() * (t0 - bd_p);
                    let solver = Self { model, parameters: *parameters, base_r, base_p: bp, flange_r, flange_p };
                    samples
                        .iter()
                        .all(|q| {
                            let (ur, up) = urdf(q);
                            let (sr, sp) = solver.forward(q);
                            (ur - sr).abs().to_cols_array().iter().all(|e| *e < 1e-5) && (up - sp).length() < 1e-5
                        })
                        .then_some(solver)
                },
            )
        })
    }

    /// `urdf_base_from_tcp` in f64.
    pub fn forward(&self, q: &[f64; 6]) -> (DMat3, DVec3) {
        let (r, p) = self.parameters.forward(q);
        let r_bd = self.base_r * r;
        let p_bd = self.base_r * p + self.base_p;
        (r_bd * self.flange_r, r_bd * self.flange_p + p_bd)
    }

    /// All solutions for `base_from_tcp`, each angle in (−π, π], into `out`; returns how many.
    pub fn solve(&self, base_from_tcp: &Pose, theta6_hint: f64, out: &mut [[f64; 6]; 8]) -> usize {
        let r = DMat3::from_quat(base_from_tcp.rotation.as_dquat().normalize());
        let p = base_from_tcp.translation.as_dvec3();
        // dh_flange = B⁻¹ · tcp · F⁻¹
        let r_tcp_f = r * self.flange_r.transpose();
        let p_tcp_f = p - r_tcp_f * self.flange_p;
        let r_dh = self.base_r.transpose() * r_tcp_f;
        let p_dh = self.base_r.transpose() * (p_tcp_f - self.base_p);
        self.parameters.inverse(&r_dh, p_dh, theta6_hint, out)
    }
}

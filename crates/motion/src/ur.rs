//! Closed-form inverse kinematics of the Universal Robots arms (UR3, UR5, UR10 and their like):
//! up to eight solutions per TCP pose.
//!
//! Derived on the standard DH model of the UR family (α = π/2, 0, 0, π/2, −π/2, 0; a = 0, a₂, a₃,
//! 0, 0, 0; d = d₁, 0, 0, d₄, d₅, d₆). The shoulder, elbow and wrist-1 axes are parallel, so the
//! wrist centre fixes θ₁ (two branches), the tool axis then θ₅ (two) and θ₆, and a planar
//! two-link problem θ₂, θ₃ (two) and θ₄. A URDF arm is matched to a DH table by checking the
//! chain's forward kinematics against it; the constant transforms between the URDF base and TCP
//! and the DH base and flange are measured then, so any tool on the flange works.

use glam::{DMat3, DQuat, DVec3};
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

    /// Every solution `q` (each angle in (−π, π]) with `forward(q)` = (`r`, `p`), up to eight.
    /// Near the wrist singularity (sin θ₅ ≈ 0) θ₆ is free and `theta6_hint` is used.
    pub fn inverse(&self, r: &DMat3, p: DVec3, theta6_hint: f64, out: &mut Vec<[f64; 6]>) {
        out.clear();
        let z6 = r.z_axis;
        let p5 = p - self.d6 * z6;
        let radius = (p5.x * p5.x + p5.y * p5.y).sqrt();
        if radius < self.d4.abs() {
            return;
        }
        let phi = p5.y.atan2(p5.x);
        let beta = (self.d4 / radius).asin();
        for theta1 in [phi + beta, phi + std::f64::consts::PI - beta] {
            let (s1, c1) = theta1.sin_cos();
            let z1 = DVec3::new(s1, -c1, 0.0);
            let c5 = (p.dot(z1) - self.d4) / self.d6;
            if c5.abs() > 1.0 + 1e-6 {
                continue;
            }
            let base5 = c5.clamp(-1.0, 1.0).acos();
            for theta5 in [base5, -base5] {
                let s5 = theta5.sin();
                let theta6 =
                    if s5.abs() < 1e-9 { theta6_hint } else { (-r.y_axis.dot(z1) / s5).atan2(r.x_axis.dot(z1) / s5) };
                // Frame 4 in frame 1: strip T01 from the front and T45·T56 from the back.
                let (r01, p01) = self.link(0, theta1);
                let (r45, p45) = self.link(4, theta5);
                let (r56, p56) = self.link(5, theta6);
                let r46 = r45 * r56;
                let p46 = r45 * p56 + p45;
                let r14 = r01.transpose() * r * r46.transpose();
                let p14 = r01.transpose() * (p - r * (r46.transpose() * p46) - p01);
                // The planar two-link problem in frame 1's xy plane.
                let (x, y) = (p14.x, p14.y);
                let c3 = (x * x + y * y - self.a2 * self.a2 - self.a3 * self.a3) / (2.0 * self.a2 * self.a3);
                if c3.abs() > 1.0 + 1e-6 {
                    continue;
                }
                let base3 = c3.clamp(-1.0, 1.0).acos();
                for theta3 in [base3, -base3] {
                    let (s3, c3) = theta3.sin_cos();
                    let theta2 = y.atan2(x) - (self.a3 * s3).atan2(self.a2 + self.a3 * c3);
                    let x4 = r14.x_axis;
                    let theta4 = x4.y.atan2(x4.x) - theta2 - theta3;
                    out.push([theta1, theta2, theta3, theta4, theta5, theta6].map(wrap));
                }
            }
        }
    }

    /// DH transform of link `i` at angle `theta`.
    fn link(&self, i: usize, theta: f64) -> (DMat3, DVec3) {
        let alpha =
            [std::f64::consts::FRAC_PI_2, 0.0, 0.0, std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2, 0.0];
        let a = [0.0, self.a2, self.a3, 0.0, 0.0, 0.0];
        let d = [self.d1, 0.0, 0.0, self.d4, self.d5, self.d6];
        let rz = DMat3::from_rotation_z(theta);
        (rz * DMat3::from_rotation_x(alpha[i]), rz * DVec3::new(a[i], 0.0, 0.0) + DVec3::new(0.0, 0.0, d[i]))
    }
}

/// Wraps an angle into (−π, π].
pub fn wrap(angle: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let a = (angle + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI;
    if a <= -std::f64::consts::PI { a + tau } else { a }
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

    /// All solutions for `base_from_tcp`, each angle in (−π, π], into `out` (cleared first).
    pub fn solve(&self, base_from_tcp: &Pose, theta6_hint: f64, out: &mut Vec<[f64; 6]>) {
        let r = DMat3::from_quat(DQuat::from(base_from_tcp.rotation.as_dquat()).normalize());
        let p = base_from_tcp.translation.as_dvec3();
        // dh_flange = B⁻¹ · tcp · F⁻¹
        let r_tcp_f = r * self.flange_r.transpose();
        let p_tcp_f = p - r_tcp_f * self.flange_p;
        let r_dh = self.base_r.transpose() * r_tcp_f;
        let p_dh = self.base_r.transpose() * (p_tcp_f - self.base_p);
        self.parameters.inverse(&r_dh, p_dh, theta6_hint, out);
    }
}

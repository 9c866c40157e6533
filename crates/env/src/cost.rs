//! The costs of design §3, exactly: distance shaping, the placement task's final and intermediate
//! costs, and the path-finding cost. Rewards are their negatives.

use glam::{Quat, Vec3};
use mason_model::PartType;
use serde::{Deserialize, Serialize};

/// Weights and normalisers of the costs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostConfig {
    /// Weight of the final pose cost. Default 0.65.
    pub alpha_pose: f32,
    /// Weight of the final velocity cost. Default 0.3.
    pub alpha_vel: f32,
    /// Weight of the end effector's acceleration in the intermediate cost. Default 0.04.
    pub alpha_acc: f32,
    /// Constant cost per intermediate step. Default 0.01.
    pub alpha_time: f32,
    /// Normaliser of φ_pose, m². Default 0.5.
    pub phi_max_pose: f32,
    /// Normaliser of φ_vel, (m/s)² + (rad/s)². Default 1 + π.
    pub phi_max_vel: f32,
    /// Normaliser of φ_acc, per control step. Default 100.
    pub phi_max_acc: f32,
    /// Normaliser of the path-finding distance cost φ_ee. Default 0.4.
    pub phi_max_ee: f32,
}

/// The longest episode a task setting may ask for: 10 minutes at 20 Hz.
pub const MAX_EPISODE_STEPS: usize = 12_000;

impl CostConfig {
    /// Refuses weights that are negative or not finite, and normalisers that are not above 0:
    /// either gives every episode a NaN or an infinite cost.
    pub fn check(&self) -> Result<(), mason_gym::EnvError> {
        let weights = [
            ("alpha_pose", self.alpha_pose),
            ("alpha_vel", self.alpha_vel),
            ("alpha_acc", self.alpha_acc),
            ("alpha_time", self.alpha_time),
        ];
        let normalisers = [
            ("phi_max_pose", self.phi_max_pose),
            ("phi_max_vel", self.phi_max_vel),
            ("phi_max_acc", self.phi_max_acc),
            ("phi_max_ee", self.phi_max_ee),
        ];
        let bad = |field: &str, value: f32, expected: &str| {
            Err(mason_gym::EnvError::InvalidTask(format!("task setting `cost.{field}` = {value}: expected {expected}")))
        };
        if let Some((field, v)) = weights.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
            return bad(field, *v, "a finite weight ≥ 0");
        }
        if let Some((field, v)) = normalisers.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            return bad(field, *v, "a finite normaliser above 0");
        }
        Ok(())
    }
}

/// A task's episode length and costs checked: 1 to [`MAX_EPISODE_STEPS`] steps, and
/// [`CostConfig::check`].
pub fn check_episode(steps: usize, cost: &CostConfig) -> Result<(), mason_gym::EnvError> {
    if !(1..=MAX_EPISODE_STEPS).contains(&steps) {
        return Err(mason_gym::EnvError::InvalidTask(format!(
            "task setting `steps` = {steps}: expected 1 to {MAX_EPISODE_STEPS}"
        )));
    }
    cost.check()
}

impl Default for CostConfig {
    fn default() -> Self {
        Self {
            alpha_pose: 0.65,
            alpha_vel: 0.3,
            alpha_acc: 0.04,
            alpha_time: 0.01,
            phi_max_pose: 0.5,
            phi_max_vel: 1.0 + std::f32::consts::PI,
            phi_max_acc: 100.0,
            phi_max_ee: 0.4,
        }
    }
}

/// The offset inside the logarithm of δlog.
pub const DELTA_LOG_EPSILON: f32 = 1e-5;

/// Equation 1: `δlog(d²) = d² + 0.01 (ln(d² + 1e-5) − ln(1e-5))`, concave near zero so the learner
/// keeps improving at millimetre scale, quadratic far away. Takes the squared distance.
pub fn delta_log(d2: f32) -> f32 {
    d2 + 0.01 * ((d2 + DELTA_LOG_EPSILON).ln() - DELTA_LOG_EPSILON.ln())
}

/// Mean squared distance of a part's 8 bounding-box vertices at `pose` from where they are at
/// `target`: `d² = (1/8) Σ_j ‖m_j − m̃_j‖²`.
pub fn pose_error_sq(part: &PartType, pose: (Vec3, Quat), target: (Vec3, Quat)) -> f32 {
    part.local_vertices().iter().map(|v| (pose.0 + pose.1 * *v).distance_squared(target.0 + target.1 * *v)).sum::<f32>()
        / 8.0
}

/// `φ_pose = min{(1/P) Σ_k δlog(d_k²) / φmax_pose, 1}` over every part of the structure (the one
/// placed and those before it, so disturbing them costs). Empty: 0.
pub fn phi_pose(pose_errors_sq: &[f32], config: &CostConfig) -> f32 {
    phi_pose_of_sum(pose_errors_sq.iter().map(|d2| delta_log(*d2)).sum(), pose_errors_sq.len(), config)
}

/// [`phi_pose`] from the sum of the parts' `δlog(d_k²)` and their number `P` (0: 0).
pub fn phi_pose_of_sum(delta_log_sum: f32, parts: usize, config: &CostConfig) -> f32 {
    if parts == 0 {
        return 0.0;
    }
    (delta_log_sum / parts as f32 / config.phi_max_pose).min(1.0)
}

/// `φ_vel = min{(1/P) Σ_k (‖v_lin,k‖² + ‖v_ang,k‖²) / φmax_vel, 1}` at the final step.
pub fn phi_vel(velocities: &[(Vec3, Vec3)], config: &CostConfig) -> f32 {
    if velocities.is_empty() {
        return 0.0;
    }
    let mean =
        velocities.iter().map(|(v, w)| v.length_squared() + w.length_squared()).sum::<f32>() / velocities.len() as f32;
    (mean / config.phi_max_vel).min(1.0)
}

/// `φ_acc = (‖v_lin,t − v_lin,t−1‖² + ‖v_ang,t − v_ang,t−1‖²) / φmax_acc` of the end effector
/// between control steps.
pub fn phi_acc(previous: (Vec3, Vec3), current: (Vec3, Vec3), config: &CostConfig) -> f32 {
    ((current.0 - previous.0).length_squared() + (current.1 - previous.1).length_squared()) / config.phi_max_acc
}

/// Final cost `φ_f = α_pose φ_pose + α_vel φ_vel`.
pub fn final_cost(phi_pose: f32, phi_vel: f32, config: &CostConfig) -> f32 {
    config.alpha_pose * phi_pose + config.alpha_vel * phi_vel
}

/// Intermediate cost `φ_i = α_time + α_acc φ_acc`.
pub fn intermediate_cost(phi_acc: f32, config: &CostConfig) -> f32 {
    config.alpha_time + config.alpha_acc * phi_acc
}

/// Path finding's per-step cost `0.95 φ_ee + 0.05 φ_acc`, with `φ_ee = δlog(‖p_target − p_ee‖²) / φmax_ee`;
/// the episode's cost is the mean over its T steps.
pub fn path_cost(target: Vec3, tcp: Vec3, phi_acc: f32, config: &CostConfig) -> f32 {
    0.95 * delta_log(target.distance_squared(tcp)) / config.phi_max_ee + 0.05 * phi_acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn delta_log_by_hand() {
        assert_eq!(delta_log(0.0), 0.0);
        // d = 1 cm: 1e-4 + 0.01 ln(1.1e-4 / 1e-5) = 1e-4 + 0.01 ln 11.
        assert!((delta_log(1e-4) - (1e-4 + 0.01 * 11f32.ln())).abs() < 1e-6);
        // Far away it is the square plus a slowly growing log: at d = 1 m, 1 + 0.01 ln(1e5 + 1).
        assert!((delta_log(1.0) - (1.0 + 0.01 * 100_001f32.ln())).abs() < 1e-5);
    }

    #[test]
    fn a_part_shifted_by_a_known_offset() {
        let part = PartType::default();
        let target = (Vec3::new(0.8, 0.0, 0.05), Quat::IDENTITY);
        let shifted = (target.0 + Vec3::new(0.03, 0.04, 0.0), Quat::IDENTITY);
        // Every vertex moves by the same 5 cm: d² = 0.0025.
        assert!((pose_error_sq(&part, shifted, target) - 0.0025).abs() < 1e-7);
        // A half turn about z moves the corners of the 0.30 × 0.20 footprint by its diagonal.
        let turned = (target.0, Quat::from_rotation_z(std::f32::consts::PI));
        let diagonal_sq = 0.30f32.powi(2) + 0.20f32.powi(2);
        assert!((pose_error_sq(&part, turned, target) - diagonal_sq).abs() < 1e-5);
    }

    #[test]
    fn costs_clamp_at_one() {
        let c = CostConfig::default();
        assert_eq!(phi_pose(&[10.0, 10.0], &c), 1.0);
        assert_eq!(phi_vel(&[(Vec3::splat(10.0), Vec3::ZERO)], &c), 1.0);
        assert_eq!(phi_pose(&[], &c), 0.0);
        // A part at its target and one 5 cm off: the mean counts the disturbed one once in two.
        let expected = delta_log(0.0025) / 2.0 / 0.5;
        assert!((phi_pose(&[0.0, 0.0025], &c) - expected).abs() < 1e-7);
    }

    #[test]
    fn weighted_sums_use_the_spec_defaults() {
        let c = CostConfig::default();
        assert!((final_cost(1.0, 1.0, &c) - 0.95).abs() < 1e-6);
        assert!((intermediate_cost(0.0, &c) - 0.01).abs() < 1e-7);
        let acc = phi_acc((Vec3::ZERO, Vec3::ZERO), (Vec3::new(3.0, 4.0, 0.0), Vec3::ZERO), &c);
        assert!((acc - 0.25).abs() < 1e-7, "(3² + 4²) / 100");
        assert!((path_cost(Vec3::ZERO, Vec3::ZERO, acc, &c) - 0.05 * 0.25).abs() < 1e-7);
    }

    proptest! {
        #[test]
        fn delta_log_is_increasing_and_nonnegative(a in 0.0f32..10.0, b in 0.0f32..10.0) {
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            prop_assert!(delta_log(lo) >= 0.0);
            prop_assert!(delta_log(lo) <= delta_log(hi) + 1e-6);
        }

        #[test]
        fn phi_pose_stays_in_the_unit_interval(errors in prop::collection::vec(0.0f32..5.0, 1..20)) {
            let p = phi_pose(&errors, &CostConfig::default());
            prop_assert!((0.0..=1.0).contains(&p));
        }
    }
}

//! Inverse kinematics front: the closed form where the chain is a UR arm, damped least squares
//! otherwise; all solutions, or the one nearest the current configuration.

use std::f32::consts::TAU;

use glamx::Pose3 as Pose;

use crate::{Chain, UrSolver};

/// Forward and inverse kinematics of one arm.
#[derive(Clone, Debug)]
pub struct Kinematics {
    chain: Chain,
    ur: Option<UrSolver>,
}

impl Kinematics {
    /// Kinematics of `chain`, with the analytic solver when a UR table matches it.
    pub fn new(chain: Chain) -> Self {
        let ur = UrSolver::for_chain(&chain);
        Self { chain, ur }
    }

    /// The bundled UR10.
    pub fn bundled() -> Self {
        Self::new(Chain::bundled())
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The analytic solver, if the chain is a UR arm.
    pub fn analytic(&self) -> Option<&UrSolver> {
        self.ur.as_ref()
    }

    /// `base_from_tcp` at `q`.
    pub fn forward(&self, q: &[f32]) -> Pose {
        self.chain.forward(q)
    }

    /// Every analytic solution within the joint limits (each angle the equivalent mod 2π nearest
    /// zero that fits), into `out`; returns how many. Chains without a closed form give the
    /// numerical solution from the zero configuration, if any.
    pub fn solve_all(&self, base_from_tcp: &Pose, out: &mut Vec<[f32; 6]>) -> usize {
        self.solve_all_near(base_from_tcp, &[0.0; 6], out)
    }

    /// As [`Kinematics::solve_all`], each angle the equivalent nearest `reference`'s.
    pub fn solve_all_near(&self, base_from_tcp: &Pose, reference: &[f32], out: &mut Vec<[f32; 6]>) -> usize {
        out.clear();
        match &self.ur {
            Some(ur) => {
                let mut raw = [[0.0; 6]; 8];
                let n = ur.solve(base_from_tcp, f64::from(reference.get(5).copied().unwrap_or(0.0)), &mut raw);
                out.extend(raw[..n].iter().filter_map(|q| self.fit_limits(&q.map(|v| v as f32), reference)));
            }
            None => {
                if let Some(q) = self.chain.inverse_numerical(base_from_tcp, reference).and_then(|q| q.try_into().ok())
                {
                    out.push(q);
                }
            }
        }
        out.len()
    }

    /// The solution nearest `current` (largest single-joint change smallest, then the sum), each
    /// angle taken mod 2π nearest the current one within the limits; `None` if there is none.
    pub fn nearest(&self, base_from_tcp: &Pose, current: &[f32]) -> Option<Vec<f32>> {
        match &self.ur {
            Some(ur) => {
                let mut raw = [[0.0; 6]; 8];
                let n = ur.solve(base_from_tcp, f64::from(current.get(5).copied().unwrap_or(0.0)), &mut raw);
                raw[..n]
                    .iter()
                    .filter_map(|q| self.fit_limits(&q.map(|v| v as f32), current))
                    .min_by(|a, b| joint_distance(a, current).total_cmp(&joint_distance(b, current)))
                    .map(|q| q.to_vec())
            }
            None => self.chain.inverse_numerical(base_from_tcp, current),
        }
    }

    /// Each angle shifted by whole turns to lie nearest `reference` within the limits.
    fn fit_limits(&self, q: &[f32; 6], reference: &[f32]) -> Option<[f32; 6]> {
        let mut fitted = *q;
        for ((angle, joint), r) in fitted.iter_mut().zip(&self.chain.joints).zip(reference) {
            let base = r + crate::wrap(f64::from(*angle - r)) as f32;
            *angle = [base, base - TAU, base + TAU]
                .into_iter()
                .filter(|a| (joint.lower..=joint.upper).contains(a))
                .min_by(|a, b| (a - r).abs().total_cmp(&(b - r).abs()))?;
        }
        Some(fitted)
    }
}

/// Distance between configurations for choosing among solutions: the largest joint change, with
/// the total as a tie-breaker (it orders by the time a synchronised move takes).
pub fn joint_distance(a: &[f32], b: &[f32]) -> f32 {
    let (max, sum) = a.iter().zip(b).fold((0.0f32, 0.0f32), |(m, s), (x, y)| ((x - y).abs().max(m), s + (x - y).abs()));
    max + 1e-3 * sum
}

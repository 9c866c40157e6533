//! Observation normalisation: running statistics of every observation a run collects, and the
//! normalised input the networks see, `clip((x − mean) / max(std, 0.01), ±5)` (as the HER
//! baselines normalise). The statistics are saved with checkpoints and policies, so a loaded
//! policy sees its inputs exactly as in training.

use serde::{Deserialize, Serialize};

/// Normalised inputs are clipped to ±this.
pub const CLIP: f32 = 5.0;
/// The standard deviation is floored here, so constant inputs (padding, flags) map to 0.
pub const MIN_STD: f64 = 0.01;

/// Running mean and variance per observation entry (Welford's update, in f64).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObservationNormalizer {
    /// Observations seen.
    pub count: u64,
    /// Mean of each entry.
    pub mean: Vec<f64>,
    /// Sum of squared deviations from the mean of each entry.
    pub m2: Vec<f64>,
}

impl ObservationNormalizer {
    /// No observations yet: the identity until the first update.
    pub fn new(dim: usize) -> Self {
        Self { count: 0, mean: vec![0.0; dim], m2: vec![0.0; dim] }
    }

    /// Entries per observation.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Adds one observation to the statistics.
    pub fn update(&mut self, observation: &[f32]) {
        self.count += 1;
        let n = self.count as f64;
        for ((mean, m2), x) in self.mean.iter_mut().zip(&mut self.m2).zip(observation) {
            let x = f64::from(*x);
            let delta = x - *mean;
            *mean += delta / n;
            *m2 += delta * (x - *mean);
        }
    }

    /// The standard deviation of each entry (population), floored at 0.01; 1 before any update.
    pub fn std(&self) -> Vec<f64> {
        if self.count == 0 {
            return vec![1.0; self.dim()];
        }
        self.m2.iter().map(|m2| (m2 / self.count as f64).sqrt().max(MIN_STD)).collect()
    }

    /// Row-major observations (any number of rows), normalised.
    pub fn normalize(&self, observations: &[f32]) -> Vec<f32> {
        let mean: Vec<f32> = self.mean.iter().map(|m| *m as f32).collect();
        let scale: Vec<f32> = self.std().iter().map(|s| (1.0 / s) as f32).collect();
        observations
            .chunks(self.dim())
            .flat_map(|row| row.iter().zip(&mean).zip(&scale).map(|((x, m), s)| ((x - m) * s).clamp(-CLIP, CLIP)))
            .collect()
    }

    /// As [`Self::normalize`], the first `keep` values of each row passed through unchanged.
    pub fn normalize_from(&self, observations: &[f32], keep: usize) -> Vec<f32> {
        let mut out = self.normalize(observations);
        if keep > 0 {
            for (row, raw) in out.chunks_mut(self.dim()).zip(observations.chunks(self.dim())) {
                row[..keep].copy_from_slice(&raw[..keep]);
            }
        }
        out
    }

    /// Checks the statistics read from a file: `dim` entries, finite, variances ≥ 0.
    pub fn validate(&self, dim: usize) -> Result<(), String> {
        if self.mean.len() != dim || self.m2.len() != dim {
            return Err(format!(
                "observation statistics of {}/{} entries: expected {dim}",
                self.mean.len(),
                self.m2.len()
            ));
        }
        if self.mean.iter().chain(&self.m2).any(|v| !v.is_finite()) || self.m2.iter().any(|v| *v < 0.0) {
            return Err("observation statistics hold non-finite values or negative variances".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_statistics_match_a_hand_computation() {
        let mut n = ObservationNormalizer::new(2);
        assert_eq!(n.normalize(&[3.0, -4.0]), vec![3.0, -4.0], "the identity before any data");
        for row in [[1.0, 5.0], [2.0, 5.0], [6.0, 5.0]] {
            n.update(&row);
        }
        // Mean 3, population variance ((−2)² + (−1)² + 3²) / 3 = 14/3; the constant entry has std 0.
        assert_eq!(n.count, 3);
        assert!((n.mean[0] - 3.0).abs() < 1e-12 && (n.mean[1] - 5.0).abs() < 1e-12);
        assert!((n.std()[0] - (14.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(n.std()[1], MIN_STD, "a constant entry's std is floored");
        let out = n.normalize(&[3.0 + (14.0f32 / 3.0).sqrt(), 5.0, -100.0, 5.5]);
        assert!((out[0] - 1.0).abs() < 1e-5, "{out:?}");
        assert_eq!(out[1], 0.0);
        assert_eq!((out[2], out[3]), (-CLIP, CLIP), "clipped at ±5");
    }

    #[test]
    fn bad_statistics_are_named() {
        let mut n = ObservationNormalizer::new(2);
        assert!(n.validate(2).is_ok());
        assert!(n.validate(3).unwrap_err().contains("expected 3"));
        n.m2[1] = -1.0;
        assert!(n.validate(2).unwrap_err().contains("negative"));
    }
}

//! What the networks take: the observation and, with `relative_inputs`, the offsets between the
//! points the task names ([`mason_gym::Env::relative_positions`]: the held part from its target,
//! ...) on a symmetric log scale, `sign(d) · ln(1 + |d| / 1 mm)` per coordinate.
//!
//! A part a millimetre from a target a metre out is two inputs near 1 that differ in their third
//! digit: a network has to learn to cancel them to a thousandth before it can act on the
//! millimetre. The offset on a log scale spends the same input range on 1 → 2 mm as on 1 → 2 cm.
//! The offsets are computed from the observation alone, so the policy's input is still the
//! observation (design §3); they only change what its first layer sees.

use mason_gym::RelativePosition;
use serde::{Deserialize, Serialize};

/// The offset at which the log scale turns from linear to logarithmic.
pub const RELATIVE_SCALE_M: f32 = 0.001;

/// The observation's length and the offsets the networks take besides it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct NetworkInputs {
    /// Values in an observation.
    pub observation_dim: usize,
    /// The offsets added after the observation, in order.
    pub relative: Vec<RelativePosition>,
}

impl NetworkInputs {
    /// The observation alone.
    pub fn plain(observation_dim: usize) -> Self {
        Self { observation_dim, relative: Vec::new() }
    }

    /// Values the networks take per observation.
    pub fn dim(&self) -> usize {
        self.observation_dim + self.relative.iter().map(|r| r.len).sum::<usize>()
    }

    /// Checks that every point lies inside the observation.
    pub fn validate(&self) -> Result<(), String> {
        match self.relative.iter().find(|r| !r.fits(self.observation_dim)) {
            Some(r) => Err(format!(
                "relative position {r:?} is empty or reaches past the observation's {} values",
                self.observation_dim
            )),
            None => Ok(()),
        }
    }

    /// Row-major observations (any number of rows), each followed by its offsets.
    pub fn extend(&self, observations: &[f32]) -> Vec<f32> {
        if self.relative.is_empty() {
            return observations.to_vec();
        }
        let mut out = Vec::with_capacity(observations.len() / self.observation_dim.max(1) * self.dim());
        for row in observations.chunks(self.observation_dim) {
            out.extend_from_slice(row);
            for r in &self.relative {
                out.extend((0..r.len).map(|i| symlog(row[r.point + i] - row[r.origin + i])));
            }
        }
        out
    }
}

/// `sign(d) · ln(1 + |d| / RELATIVE_SCALE_M)`.
fn symlog(d: f32) -> f32 {
    d.signum() * (d.abs() / RELATIVE_SCALE_M).ln_1p()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_follow_the_observation_on_a_log_scale() {
        let inputs = NetworkInputs {
            observation_dim: 7,
            relative: vec![
                RelativePosition { point: 0, origin: 4, len: 3 },
                RelativePosition { point: 1, origin: 4, len: 3 },
            ],
        };
        assert_eq!(inputs.dim(), 13);
        // Point (1.001, 0.9, 1.0) from origin (1.0, 1.0, 1.0): +1 mm, −10 cm, 0.
        let row = [1.001, 0.9, 1.0, 5.0, 1.0, 1.0, 1.0];
        let out = inputs.extend(&[row, row].concat());
        assert_eq!(out.len(), 26);
        assert_eq!(&out[..7], &row, "the observation comes first, unchanged");
        let expected = [2f32.ln(), -(101f32.ln()), 0.0];
        for (got, want) in out[7..10].iter().zip(expected) {
            assert!((got - want).abs() < 2e-3, "{:?} vs {expected:?}", &out[7..10]);
        }
        // The second point (0.9, 1.0, 5.0): −10 cm, 0, +4 m.
        assert!((out[10] + 101f32.ln()).abs() < 2e-3 && out[11] == 0.0 && (out[12] - 4001f32.ln()).abs() < 1e-3);
        assert_eq!(&out[13..], &out[..13], "rows are independent");
        assert_eq!(NetworkInputs::plain(7).extend(&row), row.to_vec());
    }

    #[test]
    fn points_past_the_observation_are_named() {
        let inputs =
            NetworkInputs { observation_dim: 6, relative: vec![RelativePosition { point: 4, origin: 0, len: 3 }] };
        assert!(inputs.validate().unwrap_err().contains("past the observation's 6 values"));
        assert_eq!(NetworkInputs { observation_dim: 7, ..inputs.clone() }.validate(), Ok(()));
        let empty =
            NetworkInputs { observation_dim: 7, relative: vec![RelativePosition { point: 0, origin: 1, len: 0 }] };
        assert!(empty.validate().unwrap_err().contains("is empty"));
        let huge = NetworkInputs {
            observation_dim: 7,
            relative: vec![RelativePosition { point: 1, origin: 0, len: usize::MAX }],
        };
        assert!(huge.validate().is_err(), "no overflow");
    }
}

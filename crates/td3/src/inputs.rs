//! What the networks take: the observation and, with `relative_inputs`, the offsets between the
//! points the task names ([`mason_gym::Env::relative_positions`]: the held part from its target,
//! ...) on a symmetric log scale, `sign(d) · ln(1 + |d| / 1 mm)` per coordinate.
//!
//! A part a millimetre from a target a metre out is two inputs near 1 that differ in their third
//! digit: a network has to learn to cancel them to a thousandth before it can act on the
//! millimetre. The offset on a log scale spends the same input range on 1 → 2 mm as on 1 → 2 cm.
//! The offsets are computed from the observation alone, so the policy's input is still the
//! observation (design §3); they only change what its first layer sees.
//!
//! With a set encoder ([`SetInputs`]) the observation's set of slots (the placed parts) leaves the
//! flat input: the networks take each slot's presence flag, then each slot's values followed by its
//! offsets from the task's points on the same log scale (one element of the set each), then the
//! rest of the observation and the offsets of the points outside the set. Every element is laid
//! out alike, so one encoder reads them all, in any order.

use mason_gym::{ObservationSet, RelativePosition};
use serde::{Deserialize, Serialize};

/// The offset at which the log scale turns from linear to logarithmic.
pub const RELATIVE_SCALE_M: f32 = 0.001;

/// The observation's length and the offsets the networks take besides it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetworkInputs {
    /// Values in an observation.
    pub observation_dim: usize,
    /// The offsets added after the observation, in order.
    pub relative: Vec<RelativePosition>,
    /// The slots a set encoder reads, when the networks have one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub set: Option<SetInputs>,
}

/// The observation's set as a set encoder takes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SetInputs {
    /// The slots: each a presence flag and then a position (3 values) and more.
    pub slots: ObservationSet,
    /// Positions in the observation (3 values each) every slot's position is also given from, as
    /// offsets on the log scale: the target's, the held part's, the TCP's.
    pub origins: Vec<usize>,
    /// Widths of the encoder's layers (`set_encoder`).
    pub encoder: Vec<usize>,
    /// With a radius (m), each slot's flag reaches the encoder weighed by the cosine cutoff of its
    /// distance `d` from the first origin (the target): `½(cos(π d / r) + 1)` inside `r`, 0 beyond
    /// ([`cutoff_weight`]). A part's say in the pooled sum then falls smoothly to nothing with
    /// its distance. None: every present slot counts alike.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cutoff_m: Option<f32>,
}

impl SetInputs {
    /// Values of one element: the slot's values after its flag, then 3 per origin.
    pub fn element_dim(&self) -> usize {
        self.slots.len - 1 + 3 * self.origins.len()
    }

    /// Values of the set's part of a network input: the flags, then the elements.
    pub fn dim(&self) -> usize {
        self.slots.count * (1 + self.element_dim())
    }

    /// The encoder the networks read it with.
    pub fn encoder(&self) -> crate::SetEncoder {
        crate::SetEncoder { slots: self.slots.count, element: self.element_dim(), widths: self.encoder.clone() }
    }
}

impl NetworkInputs {
    /// The observation alone.
    pub fn plain(observation_dim: usize) -> Self {
        Self { observation_dim, relative: Vec::new(), set: None }
    }

    /// Values the networks take per observation.
    pub fn dim(&self) -> usize {
        match &self.set {
            None => self.observation_dim + self.relative.iter().map(|r| r.len).sum::<usize>(),
            Some(set) => {
                let outside = self.relative.iter().filter(|r| !self.in_set(r.point)).map(|r| r.len).sum::<usize>();
                set.dim() + self.observation_dim - set.slots.count * set.slots.len + outside
            }
        }
    }

    /// Values at the front of each network input that a set encoder reads ([`SetInputs::dim`]);
    /// 0 without one.
    pub fn set_dim(&self) -> usize {
        self.set.as_ref().map_or(0, SetInputs::dim)
    }

    fn in_set(&self, index: usize) -> bool {
        self.set.as_ref().is_some_and(|s| (s.slots.start..s.slots.end()).contains(&index))
    }

    /// Checks that every point lies inside the observation.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(set) = &self.set {
            if !set.slots.fits(self.observation_dim) || set.slots.len < 4 {
                return Err(format!(
                    "set {:?} does not fit the observation's {} values with a flag and a position a slot",
                    set.slots, self.observation_dim
                ));
            }
            if set.encoder.is_empty() || set.encoder.contains(&0) {
                return Err(format!("set encoder widths {:?}: expected positive widths", set.encoder));
            }
            if let Some(r) = set.cutoff_m.filter(|r| !(r.is_finite() && *r > 0.0)) {
                return Err(format!("set cutoff {r} m: expected a positive radius"));
            }
            if set.cutoff_m.is_some() && set.origins.is_empty() {
                return Err("a set cutoff needs an origin to measure from".into());
            }
            if let Some(o) = set.origins.iter().find(|o| o.checked_add(3).is_none_or(|end| end > self.observation_dim))
            {
                return Err(format!("set origin {o} reaches past the observation's {} values", self.observation_dim));
            }
        }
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
        if let Some(set) = &self.set {
            return self.extend_with_set(set, observations);
        }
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

impl NetworkInputs {
    fn extend_with_set(&self, set: &SetInputs, observations: &[f32]) -> Vec<f32> {
        let slots = set.slots;
        let mut out = Vec::with_capacity(observations.len() / self.observation_dim.max(1) * self.dim());
        for row in observations.chunks(self.observation_dim) {
            let slot = |k: usize| &row[slots.start + k * slots.len..slots.start + (k + 1) * slots.len];
            let weight = |values: &[f32]| match (set.cutoff_m, set.origins.first()) {
                (Some(r), Some(&o)) if values[0] != 0.0 => {
                    let d = (0..3).map(|i| (values[1 + i] - row[o + i]).powi(2)).sum::<f32>().sqrt();
                    values[0] * cutoff_weight(d, r)
                }
                _ => values[0],
            };
            out.extend((0..slots.count).map(|k| weight(slot(k))));
            for k in 0..slots.count {
                let values = slot(k);
                out.extend_from_slice(&values[1..]);
                for &o in &set.origins {
                    // An absent slot stays all zeros.
                    out.extend((0..3).map(|i| if values[0] == 0.0 { 0.0 } else { symlog(values[1 + i] - row[o + i]) }));
                }
            }
            out.extend_from_slice(&row[..slots.start]);
            out.extend_from_slice(&row[slots.end()..]);
            for r in self.relative.iter().filter(|r| !self.in_set(r.point)) {
                out.extend((0..r.len).map(|i| symlog(row[r.point + i] - row[r.origin + i])));
            }
        }
        out
    }
}

/// The cosine cutoff `½(cos(π d / r) + 1)` for `d < r`, else 0 (Behler 2011, as SchNet's): 1 at
/// the origin, falling with zero slope at both ends, so a part crossing `r` changes nothing abruptly.
pub fn cutoff_weight(d: f32, r: f32) -> f32 {
    if d < r { 0.5 * ((std::f32::consts::PI * d / r).cos() + 1.0) } else { 0.0 }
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
            set: None,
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
    fn a_set_leaves_the_flat_input_each_slot_with_its_offsets_from_the_origins() {
        // Observation: a point (0..3), two slots of a flag and a position (3..11), a target (11..14).
        let slots = ObservationSet { start: 3, count: 2, len: 4 };
        let inputs = NetworkInputs {
            observation_dim: 14,
            relative: vec![
                RelativePosition { point: 0, origin: 11, len: 3 },
                RelativePosition { point: 4, origin: 11, len: 3 },
            ],
            set: Some(SetInputs { slots, origins: vec![11, 0], encoder: vec![4], cutoff_m: None }),
        };
        assert_eq!(inputs.validate(), Ok(()));
        let set = inputs.set.as_ref().unwrap();
        assert_eq!((set.element_dim(), set.dim()), (3 + 6, 2 * 10));
        // The set's 20, the observation's 6 outside it, the point's offset (the slot's is in the set).
        assert_eq!(inputs.dim(), 20 + 6 + 3);
        let row = [0.0, 0.0, 0.0, 1.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let out = inputs.extend(&row);
        assert_eq!(out.len(), inputs.dim());
        assert_eq!(&out[..2], &[1.0, 0.0], "the flags first");
        assert_eq!(&out[2..5], &[0.001, 0.0, 0.0], "the present slot's position");
        assert!((out[5] - 2f32.ln()).abs() < 1e-3 && (out[8] - 2f32.ln()).abs() < 1e-3, "1 mm from both origins");
        assert!(out[11..20].iter().all(|v| *v == 0.0), "the absent slot stays zeros");
        assert_eq!(&out[20..26], &[0.0; 6], "the observation outside the set");
        let bad = NetworkInputs {
            set: Some(SetInputs {
                slots: ObservationSet { start: 10, count: 2, len: 4 },
                origins: vec![],
                encoder: vec![4],
                cutoff_m: None,
            }),
            ..inputs.clone()
        };
        assert!(bad.validate().unwrap_err().contains("does not fit"));
    }

    #[test]
    fn a_cutoff_weighs_each_flag_by_its_slots_distance_from_the_target() {
        // Two slots of a flag and a position (0..8), a target (8..11).
        let slots = ObservationSet { start: 0, count: 2, len: 4 };
        let set = SetInputs { slots, origins: vec![8], encoder: vec![4], cutoff_m: Some(1.0) };
        let inputs = NetworkInputs { observation_dim: 11, relative: vec![], set: Some(set.clone()) };
        assert_eq!(inputs.validate(), Ok(()));
        let row = [1.0, 1.5, 2.0, 0.0, 1.0, 2.0, 2.0, 0.0, 1.0, 2.0, 0.0];
        let out = inputs.extend(&row);
        // 0.5 m from the target: ½(cos(π/2) + 1); 2 m: beyond the radius.
        assert!((out[0] - 0.5).abs() < 1e-6 && out[1] == 0.0, "{:?}", &out[..2]);
        let at = |d: f32| cutoff_weight(d, 0.8);
        assert_eq!((at(0.0), at(0.8), at(3.0)), (1.0, 0.0, 0.0));
        assert!((0..80).all(|i| at(i as f32 * 0.01) >= at((i + 1) as f32 * 0.01)), "falls with the distance");
        let without = NetworkInputs { set: Some(SetInputs { cutoff_m: None, ..set.clone() }), ..inputs.clone() };
        assert_eq!(&without.extend(&row)[..2], &[1.0, 1.0]);
        for r in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let bad = NetworkInputs { set: Some(SetInputs { cutoff_m: Some(r), ..set.clone() }), ..inputs.clone() };
            assert!(bad.validate().unwrap_err().contains("positive radius"), "{r}");
        }
    }

    #[test]
    fn points_past_the_observation_are_named() {
        let inputs = NetworkInputs {
            observation_dim: 6,
            relative: vec![RelativePosition { point: 4, origin: 0, len: 3 }],
            set: None,
        };
        assert!(inputs.validate().unwrap_err().contains("past the observation's 6 values"));
        assert_eq!(NetworkInputs { observation_dim: 7, ..inputs.clone() }.validate(), Ok(()));
        let empty = NetworkInputs {
            observation_dim: 7,
            relative: vec![RelativePosition { point: 0, origin: 1, len: 0 }],
            set: None,
        };
        assert!(empty.validate().unwrap_err().contains("is empty"));
        let huge = NetworkInputs {
            observation_dim: 7,
            set: None,
            relative: vec![RelativePosition { point: 1, origin: 0, len: usize::MAX }],
        };
        assert!(huge.validate().is_err(), "no overflow");
    }
}

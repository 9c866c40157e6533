use rand::Rng;

/// A box in `R^n`: per-dimension inclusive bounds (infinite bounds allowed for observations).
#[derive(Clone, Debug, PartialEq)]
pub struct BoxSpace {
    /// Lower bounds.
    pub low: Vec<f32>,
    /// Upper bounds.
    pub high: Vec<f32>,
}

impl BoxSpace {
    /// The box `[low, high]^dim`.
    pub fn uniform(dim: usize, low: f32, high: f32) -> Self {
        Self { low: vec![low; dim], high: vec![high; dim] }
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Whether `x` has the right length, is finite and lies within the bounds.
    pub fn contains(&self, x: &[f32]) -> bool {
        x.len() == self.dim()
            && x.iter().zip(self.low.iter().zip(&self.high)).all(|(v, (lo, hi))| v.is_finite() && lo <= v && v <= hi)
    }

    /// A uniform sample; every bound must be finite.
    pub fn sample(&self, rng: &mut impl Rng) -> Vec<f32> {
        self.low.iter().zip(&self.high).map(|(lo, hi)| rng.random_range(*lo..=*hi)).collect()
    }

    /// Checks an action against this space: right length, finite (values outside the bounds are
    /// allowed and clipped by the environment, as Gymnasium's wrappers do).
    pub fn check_action(&self, action: &[f32]) -> Result<(), crate::EnvError> {
        if action.len() != self.dim() {
            return Err(crate::EnvError::InvalidAction(format!("{} values: expected {}", action.len(), self.dim())));
        }
        if let Some((i, v)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(crate::EnvError::InvalidAction(format!("element {i} is {v}: expected a finite number")));
        }
        Ok(())
    }
}

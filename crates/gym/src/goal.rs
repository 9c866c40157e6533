use std::ops::Range;

/// Where a goal-conditioned task's observation holds the goal the agent has achieved and the goal
/// it was given: what hindsight experience replay (SB3's `HerReplayBuffer`) relabels.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GoalLayout {
    /// The achieved goal's slice of the observation (e.g. the TCP position).
    pub achieved: Range<usize>,
    /// The desired goal's slice (the target); a policy sees it once, so Gymnasium's goal
    /// observation leaves it out of `observation`.
    pub desired: Range<usize>,
    /// The step-info figures the goal reward reads besides the goals (`phi_acc`, ...). A client
    /// that does not keep infos (SB3's hindsight buffer by default) gets them carried in the
    /// achieved goal (the Python package does so).
    pub info_keys: &'static [&'static str],
}

impl GoalLayout {
    /// Length of a goal.
    pub fn dim(&self) -> usize {
        self.desired.len()
    }

    /// The observation without the desired goal.
    pub fn observation_without_goal(&self, observation: &[f32]) -> Vec<f32> {
        let mut rest = observation[..self.desired.start].to_vec();
        rest.extend_from_slice(&observation[self.desired.end..]);
        rest
    }
}

use std::collections::BTreeMap;

use crate::{BoxSpace, EnvError, GoalLayout};

/// Extra per-step figures, e.g. `final_error_m` at the end of an episode.
pub type Info = BTreeMap<&'static str, f64>;

/// The result of one step.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The observation after the action.
    pub observation: Vec<f32>,
    /// Reward for the transition (the negative cost).
    pub reward: f32,
    /// The episode reached a terminal state (no bootstrapping past it).
    pub terminated: bool,
    /// The episode was cut by the time limit (bootstrapping continues).
    pub truncated: bool,
    /// Extra figures.
    pub info: Info,
}

/// Two positions in one frame within an observation, each as the offset of its first value:
/// the offset `observation[point..point + len] − observation[origin..origin + len]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RelativePosition {
    /// Where the point lies (e.g. the held part's position).
    pub point: usize,
    /// Where the point it is measured from lies (e.g. the target's position).
    pub origin: usize,
    /// Coordinates of each (3 in space).
    pub len: usize,
}

/// Slots of an observation that hold a set of like things (the parts placed before a target):
/// `count` slots of `len` values from `start`, each led by a presence flag (1 present; 0 absent,
/// the slot then all zeros). A learner may encode them invariant to their number and order
/// (`mason-td3`'s `set_encoder`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ObservationSet {
    /// Where the first slot starts.
    pub start: usize,
    /// Slots.
    pub count: usize,
    /// Values a slot, its flag included.
    pub len: usize,
}

impl ObservationSet {
    /// Where the slots end.
    pub fn end(&self) -> usize {
        self.start + self.count * self.len
    }

    /// Whether the slots lie inside an observation of `dim` values, each with a flag and more.
    pub fn fits(&self, dim: usize) -> bool {
        self.len > 1
            && self.count > 0
            && self.count.checked_mul(self.len).and_then(|n| n.checked_add(self.start)).is_some_and(|end| end <= dim)
    }
}

impl RelativePosition {
    /// Whether both points are non-empty and lie inside an observation of `dim` values.
    pub fn fits(&self, dim: usize) -> bool {
        self.len > 0 && self.point.max(self.origin).checked_add(self.len).is_some_and(|end| end <= dim)
    }
}

/// A picture of an environment: `width × height` RGB pixels, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `3 · width · height` bytes, top row first.
    pub rgb: Vec<u8>,
}

/// An episodic environment with box-shaped observations and actions in `[-1, 1]`.
///
/// Same seed, same episode: all randomness comes from the seed given to [`Env::reset`].
pub trait Env: Send {
    /// Observation space.
    fn observation_space(&self) -> &BoxSpace;
    /// Action space.
    fn action_space(&self) -> &BoxSpace;
    /// Longest episode, in steps (then `truncated`).
    fn max_episode_steps(&self) -> usize;
    /// Starts an episode from the seed and returns the first observation.
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError>;
    /// Applies an action (clipped to the action space) for one control step.
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError>;

    /// A picture of the current state, `width × height`; `None` for environments that do not draw.
    fn render(&self, width: u32, height: u32) -> Result<Option<Frame>, EnvError> {
        let _ = (width, height);
        Ok(None)
    }

    /// The latest images of the task's own sensors by name (e.g. `tactile_left`), for tasks that
    /// have them switched on; empty otherwise.
    fn sensor_images(&self) -> Vec<(&'static str, Frame)> {
        Vec::new()
    }

    /// A reference action for the current state from a scripted controller that may read the
    /// simulator's privileged state: the demonstrations and behaviour-cloning labels of training
    /// (`mason-td3`'s `warmup = "expert"`, `bc_labels`). An evaluated policy never sees it. `None`
    /// outside an episode or for tasks without one (the default).
    fn expert_action(&self) -> Option<Vec<f32>> {
        None
    }

    /// Where the observation holds the achieved and the desired goal, for goal-conditioned tasks
    /// (whose reward is then [`Env::goal_reward`] of them). Default: not goal-conditioned.
    fn goal_layout(&self) -> Option<GoalLayout> {
        None
    }

    /// Points of the observation whose offset from another one a network needs finely (the held
    /// part's from its target, a millimetre where both are a metre out): inputs a learner may add
    /// to the observation (`mason-td3`'s `relative_inputs`). Default: none.
    fn relative_positions(&self) -> Vec<RelativePosition> {
        Vec::new()
    }

    /// Slots of the observation that hold a set ([`ObservationSet`]). Default: none.
    fn observation_set(&self) -> Option<ObservationSet> {
        None
    }

    /// The reward a step would have earned had the desired goal been `desired`: a pure function
    /// of the goals and the step's `info`, equal to the step's reward for the goals its
    /// observation holds ([`crate::check_env`] checks). Only for goal-conditioned tasks.
    fn goal_reward(&self, achieved: &[f32], desired: &[f32], info: &Info) -> Result<f32, EnvError> {
        let _ = (achieved, desired, info);
        Err(EnvError::InvalidTask("this task is not goal-conditioned".into()))
    }
}

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{BoxSpace, Env, EnvError, GoalLayout, Info, RelativePosition, Step};

/// A point mass in the unit square pushed by a bounded force towards a goal: observation
/// `[x, y, vx, vy, goal_x, goal_y]`, action a force in `[-1, 1]²` (1 N on 1 kg), reward the
/// negative distance; terminates within 1 cm of the goal at under 5 cm/s, else 100 steps of 0.05 s.
#[derive(Clone, Debug)]
pub struct PointMassReach {
    observation_space: BoxSpace,
    action_space: BoxSpace,
    state: Option<[f32; 6]>,
    steps: usize,
}

const DT: f32 = 0.05;
const MAX_SPEED: f32 = 2.0;

impl Default for PointMassReach {
    fn default() -> Self {
        Self {
            observation_space: BoxSpace {
                low: vec![0.0, 0.0, -MAX_SPEED, -MAX_SPEED, 0.0, 0.0],
                high: vec![1.0, 1.0, MAX_SPEED, MAX_SPEED, 1.0, 1.0],
            },
            action_space: BoxSpace::uniform(2, -1.0, 1.0),
            state: None,
            steps: 0,
        }
    }
}

impl Env for PointMassReach {
    fn observation_space(&self) -> &BoxSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn max_episode_steps(&self) -> usize {
        100
    }

    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut u = || rng.random_range(0.1..0.9);
        let state = [u(), u(), 0.0, 0.0, u(), u()];
        self.state = Some(state);
        self.steps = 0;
        Ok(state.to_vec())
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        self.action_space.check_action(action)?;
        let [mut x, mut y, mut vx, mut vy, gx, gy] = self.state.ok_or(EnvError::NotReset)?;
        vx = (vx + action[0].clamp(-1.0, 1.0) * DT).clamp(-MAX_SPEED, MAX_SPEED);
        vy = (vy + action[1].clamp(-1.0, 1.0) * DT).clamp(-MAX_SPEED, MAX_SPEED);
        // The walls stop the mass.
        let (nx, ny) = (x + vx * DT, y + vy * DT);
        if !(0.0..=1.0).contains(&nx) {
            vx = 0.0;
        }
        if !(0.0..=1.0).contains(&ny) {
            vy = 0.0;
        }
        x = nx.clamp(0.0, 1.0);
        y = ny.clamp(0.0, 1.0);
        let distance = distance(&[x, y], &[gx, gy]);
        self.steps += 1;
        let terminated = distance < 0.01 && (vx * vx + vy * vy).sqrt() < 0.05;
        let truncated = !terminated && self.steps >= self.max_episode_steps();
        let state = [x, y, vx, vy, gx, gy];
        self.state = (!terminated && !truncated).then_some(state);
        let mut info = Info::new();
        info.insert(crate::info::DISTANCE_M, f64::from(distance));
        Ok(Step { observation: state.to_vec(), reward: -distance, terminated, truncated, info })
    }

    /// A proportional-derivative push towards the goal, saturated at the force limit.
    fn expert_action(&self) -> Option<Vec<f32>> {
        let [x, y, vx, vy, gx, gy] = self.state?;
        Some(vec![(4.0 * (gx - x) - 2.0 * vx).clamp(-1.0, 1.0), (4.0 * (gy - y) - 2.0 * vy).clamp(-1.0, 1.0)])
    }

    /// The position from the goal.
    fn relative_positions(&self) -> Vec<RelativePosition> {
        vec![RelativePosition { point: 0, origin: 4, len: 2 }]
    }

    /// Goal-conditioned: the position (0..2) is the achieved goal, the goal (4..6) the desired.
    fn goal_layout(&self) -> Option<GoalLayout> {
        Some(GoalLayout { achieved: 0..2, desired: 4..6, info_keys: &[] })
    }

    fn goal_reward(&self, achieved: &[f32], desired: &[f32], _info: &Info) -> Result<f32, EnvError> {
        if achieved.len() != 2 || desired.len() != 2 {
            return Err(EnvError::InvalidGoal(format!(
                "goals of {} and {} values: expected 2",
                achieved.len(),
                desired.len()
            )));
        }
        Ok(-distance(achieved, desired))
    }
}

fn distance(a: &[f32], b: &[f32]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

use std::f32::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{BoxSpace, Env, EnvError, Info, Step};

/// Pendulum swing-up as Gymnasium's `Pendulum-v1`: observation `[cos θ, sin θ, θ̇]`, one action in
/// `[-1, 1]` scaled to ±2 N·m, reward `−(θ² + 0.1 θ̇² + 0.001 u²)`, 200 steps of 0.05 s.
#[derive(Clone, Debug)]
pub struct Pendulum {
    observation_space: BoxSpace,
    action_space: BoxSpace,
    state: Option<(f32, f32)>,
    steps: usize,
}

const MAX_SPEED: f32 = 8.0;
const MAX_TORQUE: f32 = 2.0;
const DT: f32 = 0.05;
const G: f32 = 10.0;

impl Default for Pendulum {
    fn default() -> Self {
        Self {
            observation_space: BoxSpace { low: vec![-1.0, -1.0, -MAX_SPEED], high: vec![1.0, 1.0, MAX_SPEED] },
            action_space: BoxSpace::uniform(1, -1.0, 1.0),
            state: None,
            steps: 0,
        }
    }
}

fn observe((theta, speed): (f32, f32)) -> Vec<f32> {
    vec![theta.cos(), theta.sin(), speed]
}

/// An angle wrapped into `[-π, π)`.
fn wrap(theta: f32) -> f32 {
    (theta + PI).rem_euclid(2.0 * PI) - PI
}

impl Env for Pendulum {
    fn observation_space(&self) -> &BoxSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn max_episode_steps(&self) -> usize {
        200
    }

    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let state = (rng.random_range(-PI..PI), rng.random_range(-1.0..1.0));
        self.state = Some(state);
        self.steps = 0;
        Ok(observe(state))
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        self.action_space.check_action(action)?;
        let (theta, speed) = self.state.ok_or(EnvError::NotReset)?;
        let u = action[0].clamp(-1.0, 1.0) * MAX_TORQUE;
        let cost = wrap(theta).powi(2) + 0.1 * speed * speed + 0.001 * u * u;
        // Unit mass and length, semi-implicit Euler as Gymnasium does.
        let speed = (speed + (3.0 * G / 2.0 * theta.sin() + 3.0 * u) * DT).clamp(-MAX_SPEED, MAX_SPEED);
        let state = (theta + speed * DT, speed);
        self.steps += 1;
        let truncated = self.steps >= self.max_episode_steps();
        self.state = (!truncated).then_some(state);
        Ok(Step { observation: observe(state), reward: -cost, terminated: false, truncated, info: Info::new() })
    }
}

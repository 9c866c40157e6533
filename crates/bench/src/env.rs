//! The environment benchmarks (`mason bench env`, and the control steps of `mason bench
//! tactile`): control steps per second of a task, alone or in a vector env on several threads.

use crate::{Median, median};
use mason_gym::{EnvError, VecEnv};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Control steps per second of `envs` copies of `task` (with the TOML settings `config`, if given)
/// stepped together with random actions on `threads` threads: `runs` runs of `steps` steps (summed
/// over the environments) each.
pub fn control_steps_per_s(
    task: &str,
    config: Option<&str>,
    envs: usize,
    threads: usize,
    steps: usize,
    runs: usize,
) -> Result<Median, EnvError> {
    let envs = (0..envs.max(1)).map(|_| mason_env::make(task, config)).collect::<Result<Vec<_>, _>>()?;
    let mut vector = VecEnv::new(envs, threads)?;
    let mut rates = Vec::new();
    for run in 0..runs.max(1) as u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(run);
        vector.reset(run * 1000)?;
        let rounds = steps.div_ceil(vector.len());
        let started = std::time::Instant::now();
        for _ in 0..rounds {
            let actions: Vec<Vec<f32>> = (0..vector.len()).map(|_| vector.spaces().1.sample(&mut rng)).collect();
            vector.step(&actions)?;
        }
        rates.push((rounds * vector.len()) as f64 / started.elapsed().as_secs_f64());
    }
    Ok(median(rates))
}

/// Milliseconds per control step of `task` (with the TOML settings `config`, if given) holding
/// its part with the gripper closed: `runs` episodes of up to `steps` steps.
pub fn holding_step_ms(task: &str, config: Option<&str>, steps: usize, runs: usize) -> Result<Median, EnvError> {
    let mut env = mason_env::make(task, config)?;
    let mut hold = vec![0.0f32; env.action_space().dim()];
    *hold.last_mut().expect("an action") = 1.0;
    let steps = steps.min(env.max_episode_steps() - 1).max(1);
    let mut ms = vec![];
    for run in 0..runs.max(1) {
        env.reset(run as u64)?;
        let started = std::time::Instant::now();
        for _ in 0..steps {
            env.step(&hold)?;
        }
        ms.push(started.elapsed().as_secs_f64() * 1e3 / steps as f64);
    }
    Ok(median(ms))
}

//! Evaluation of the deterministic policy on a task's held-out structures.

use mason_gym::Env;
pub use mason_gym::MakeEnv;
use serde::{Deserialize, Serialize};

use crate::{Td3, Td3Error};

/// A task to train on: how to build it and which seeds are its unseen evaluation structures.
pub struct TaskSpec<'a> {
    /// Name, for logs and errors.
    pub name: String,
    /// Builds one environment.
    pub make: Box<MakeEnv<'a>>,
    /// Evaluation seeds (the structures training never sees).
    pub eval_seeds: Vec<u64>,
    /// An episode succeeds when its `final_error_m` is below this.
    pub success_threshold_m: f64,
}

/// One evaluation episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// The structure (seed).
    pub seed: u64,
    /// Sum of rewards.
    pub episode_return: f64,
    /// Steps taken.
    pub length: usize,
    /// The task's final error, where it reports one.
    pub final_error_m: Option<f64>,
    /// How far the parts placed before it moved, the farthest one's distance, where the task has
    /// such parts (`place-wall`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbance_m: Option<f64>,
    /// The return discounted as the critics count it, `Σ γᵗ rₜ`.
    #[serde(default)]
    pub discounted_return: f64,
    /// What the first critic expected of it at the start, `Q₁(s₀, μ(s₀))`, when the agent has
    /// trained critics (a loaded policy file holds the actor only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_start: Option<f64>,
    /// The figures of the episode's last step (its info), by name.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub final_info: std::collections::BTreeMap<String, f64>,
}

/// Figures of one evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Environment steps of training when it ran.
    pub step: u64,
    /// Episodes evaluated.
    pub episodes: usize,
    /// Mean return (SB3's `eval/mean_reward`).
    pub mean_reward: f64,
    /// Mean cost (the negative return).
    pub mean_cost: f64,
    /// Mean episode length.
    pub mean_ep_length: f64,
    /// Mean discounted return, and the mean of what the critic expected at the starts: how well
    /// the critic has learnt the task's (mostly terminal) cost.
    #[serde(default)]
    pub mean_discounted_return: f64,
    /// Mean `Q₁(s₀, μ(s₀))` over the episodes, when the agent has trained critics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_q_start: Option<f64>,
    /// Mean final error in metres, for tasks that report one.
    pub final_error_m: Option<f64>,
    /// Median final error in metres.
    pub median_final_error_m: Option<f64>,
    /// Share of episodes that ended within the success threshold.
    pub success_rate: Option<f64>,
    /// The farthest any placed part moved in any episode, for tasks with placed parts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_disturbance_m: Option<f64>,
    /// Wall-clock seconds of training behind the policy, when a training run evaluated it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_time_s: Option<f64>,
    /// Every episode.
    pub per_episode: Vec<EpisodeResult>,
}

/// Runs the deterministic policy once on every evaluation seed, on `threads` workers.
pub fn evaluate(agent: &Td3, task: &TaskSpec<'_>, step: u64, threads: usize) -> Result<EvalReport, Td3Error> {
    check_fits(agent, task)?;
    let seeds = &task.eval_seeds;
    let chunk = seeds.len().div_ceil(threads.max(1)).max(1);
    let results: Vec<Result<Vec<EpisodeResult>, Td3Error>> = std::thread::scope(|scope| {
        let handles: Vec<_> = seeds
            .chunks(chunk)
            .map(|seeds| {
                scope.spawn(move || -> Result<Vec<EpisodeResult>, Td3Error> {
                    let mut env = (task.make)().map_err(|e| Td3Error::env(&task.name, step, e))?;
                    seeds.iter().map(|&seed| episode(agent, env.as_mut(), seed, task, step)).collect()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("an evaluation worker panicked")).collect()
    });
    let mut per_episode = Vec::with_capacity(seeds.len());
    for r in results {
        per_episode.extend(r?);
    }
    Ok(summarise(step, per_episode, task.success_threshold_m))
}

/// The agent's observation and action sizes must be the task's.
fn check_fits(agent: &Td3, task: &TaskSpec<'_>) -> Result<(), Td3Error> {
    let env = (task.make)().map_err(|e| Td3Error::env(&task.name, 0, e))?;
    agent.check_fits(&task.name, env.observation_space().dim(), env.action_space().dim())
}

fn episode(
    agent: &Td3,
    env: &mut dyn Env,
    seed: u64,
    task: &TaskSpec<'_>,
    step: u64,
) -> Result<EpisodeResult, Td3Error> {
    let mut obs = env.reset(seed).map_err(|e| Td3Error::env(&task.name, step, e))?;
    let (mut total, mut discounted, mut discount, mut length) = (0.0, 0.0, 1.0, 0);
    let mut q_start = None;
    loop {
        let action = agent.act(&obs, 1);
        if length == 0 && !agent.actor_only {
            q_start = Some(f64::from(agent.q_value(&obs, &action)));
        }
        let s = env.step(&action).map_err(|e| Td3Error::env(&task.name, step, e))?;
        total += f64::from(s.reward);
        discounted += discount * f64::from(s.reward);
        discount *= agent.gamma();
        length += 1;
        if s.terminated || s.truncated {
            let final_error_m = s.info.get(mason_gym::info::FINAL_ERROR_M).copied();
            return Ok(EpisodeResult {
                seed,
                episode_return: total,
                length,
                final_error_m,
                disturbance_m: s.info.get(mason_gym::info::DISTURBANCE_M).copied(),
                discounted_return: discounted,
                q_start,
                final_info: s.info.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            });
        }
        obs = s.observation;
    }
}

/// Aggregates episodes into a report.
pub fn summarise(step: u64, per_episode: Vec<EpisodeResult>, success_threshold_m: f64) -> EvalReport {
    let n = per_episode.len().max(1) as f64;
    let mean = |f: &dyn Fn(&EpisodeResult) -> f64| per_episode.iter().map(f).sum::<f64>() / n;
    let mean_reward = mean(&|e| e.episode_return);
    let mut errors: Vec<f64> = per_episode.iter().filter_map(|e| e.final_error_m).collect();
    errors.sort_by(f64::total_cmp);
    let has_errors = !errors.is_empty() && errors.len() == per_episode.len();
    EvalReport {
        step,
        episodes: per_episode.len(),
        mean_reward,
        mean_cost: -mean_reward,
        mean_ep_length: mean(&|e| e.length as f64),
        mean_discounted_return: mean(&|e| e.discounted_return),
        mean_q_start: per_episode.iter().map(|e| e.q_start).sum::<Option<f64>>().map(|q| q / n),
        final_error_m: has_errors.then(|| errors.iter().sum::<f64>() / n),
        median_final_error_m: has_errors.then(|| mason_gym::upper_median(&errors)),
        success_rate: has_errors.then(|| errors.iter().filter(|e| **e < success_threshold_m).count() as f64 / n),
        max_disturbance_m: per_episode.iter().filter_map(|e| e.disturbance_m).reduce(f64::max),
        train_time_s: None,
        per_episode,
    }
}

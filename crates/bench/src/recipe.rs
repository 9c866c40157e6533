//! The fast recipe against plain TD3 on a toy goal task, at a fixed number of environment steps:
//! the scenario behind `mason bench recipe` (a benchmark, not a test: it measures learning).

use std::path::Path;

use burn::tensor::Device;
use mason_gym::{Env, PointMassReach};
use serde::Serialize;

use mason_td3::{BcLabels, TaskSpec, Td3Config, Td3Error, Trainer, Warmup};

/// One recipe's result on the toy task.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RecipeResult {
    /// `td3` or `fast`.
    pub recipe: &'static str,
    /// The training seed.
    pub seed: u64,
    /// Mean evaluation cost (the summed distance to the goal, m·steps) on 20 unseen goals.
    pub eval_cost: f64,
    /// Wall-clock seconds of training.
    pub train_s: f64,
}

/// The toy settings both recipes share: small networks and a short run of `steps`.
pub fn toy_settings(steps: u64, seed: u64) -> Td3Config {
    Td3Config {
        total_steps: steps,
        seed,
        buffer_size: steps as usize,
        learning_starts: steps / 10,
        batch_size: 128,
        train_freq: 100,
        gradient_steps: 50,
        hidden: vec![64, 64],
        action_noise_sigma: 0.1,
        learning_rate: 1e-3,
        eval_every: 0,
        eval_episodes: 20,
        checkpoint_every: 0,
        save_replay_buffer: false,
        ..Td3Config::default()
    }
}

/// The fast recipe's levers (`assets/td3/fast.toml`) on top of [`toy_settings`].
pub fn toy_fast_settings(steps: u64, seed: u64) -> Td3Config {
    Td3Config {
        warmup: Warmup::Expert,
        bc_labels: BcLabels::Visited,
        bc_weight: 1.0,
        normalize_observations: true,
        ..toy_settings(steps, seed)
    }
}

/// Trains plain TD3 and the fast recipe for `steps` on the point-mass goal task with `seed`, in
/// run directories `dir/td3-seedN` and `dir/fast-seedN`, and evaluates each on 20 goals it never
/// trained on.
pub fn compare_on_point_mass(
    steps: u64,
    seed: u64,
    dir: &Path,
    device: &Device,
) -> Result<Vec<RecipeResult>, Td3Error> {
    let task = TaskSpec {
        name: "point-mass".into(),
        make: Box::new(|| Ok(Box::new(PointMassReach::default()) as Box<dyn Env>)),
        eval_seeds: (1 << 32..(1 << 32) + 20).collect(),
        success_threshold_m: 0.01,
    };
    [("td3", toy_settings(steps, seed)), ("fast", toy_fast_settings(steps, seed))]
        .into_iter()
        .map(|(recipe, config)| {
            let mut trainer = Trainer::create(&task, config, &dir.join(format!("{recipe}-seed{seed}")), device)?;
            let summary = trainer.run(false)?;
            let eval = mason_td3::evaluate(trainer.agent(), &task, summary.steps, 1)?;
            Ok(RecipeResult { recipe, seed, eval_cost: eval.mean_cost, train_s: summary.time_s })
        })
        .collect()
}

/// The two recipes over several training seeds: the median evaluation cost of each, and whether
/// the fast recipe's is lower.
#[derive(Clone, Debug, Serialize)]
pub struct RecipeComparison {
    /// Median evaluation cost of plain TD3 over the seeds.
    pub eval_cost_td3: crate::Median,
    /// … of the fast recipe.
    pub eval_cost_fast: crate::Median,
    /// The verdict: the fast recipe's median below plain TD3's.
    pub fast_beats_td3: bool,
    /// Every run.
    pub runs: Vec<RecipeResult>,
}

/// [`compare_on_point_mass`] for training seeds `0..seeds`.
pub fn compare_over_seeds(steps: u64, seeds: u64, dir: &Path, device: &Device) -> Result<RecipeComparison, Td3Error> {
    let mut runs = Vec::new();
    for seed in 0..seeds {
        runs.extend(compare_on_point_mass(steps, seed, dir, device)?);
    }
    let cost = |recipe: &str| crate::median(runs.iter().filter(|r| r.recipe == recipe).map(|r| r.eval_cost).collect());
    let (eval_cost_td3, eval_cost_fast) = (cost("td3"), cost("fast"));
    let fast_beats_td3 = eval_cost_fast.median < eval_cost_td3.median;
    Ok(RecipeComparison { eval_cost_td3, eval_cost_fast, fast_beats_td3, runs })
}

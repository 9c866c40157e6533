//! Proof that the trainer learns: TD3 with the `pendulum` preset (rl-baselines3-zoo's settings,
//! 64-64 networks) swings the toy pendulum up within 20,000 steps, alternating rollouts and
//! updates or overlapping them.

use burn::tensor::Device;
use mason_gym::{Env, Pendulum};
use mason_td3::{TaskSpec, Td3Config, Trainer};

#[test]
fn td3_swings_the_pendulum_up_within_20000_steps() {
    swings_up(false);
}

/// The same with each rollout collected beside the previous one's gradient steps.
#[test]
fn td3_with_overlapped_rollouts_swings_the_pendulum_up_within_20000_steps_too() {
    swings_up(true);
}

fn swings_up(overlap_rollouts: bool) {
    let task = TaskSpec {
        name: "pendulum".into(),
        make: Box::new(|| Ok(Box::new(Pendulum::default()) as Box<dyn Env>)),
        eval_seeds: (1u64 << 32..(1u64 << 32) + 100).collect(),
        success_threshold_m: 0.01,
    };
    let config =
        Td3Config { eval_every: 0, checkpoint_every: 0, overlap_rollouts, ..Td3Config::preset("pendulum").unwrap() };
    assert_eq!(config.total_steps, 20_000);
    let dir = tempfile::tempdir().unwrap();
    let mut trainer = Trainer::create(&task, config, dir.path(), &Device::flex()).unwrap();
    trainer.run(false).unwrap();
    let report = trainer.evaluate_now().unwrap();
    eprintln!(
        "pendulum after 20,000 steps (overlap_rollouts = {overlap_rollouts}): mean return {:.1} over {} episodes",
        report.mean_reward, report.episodes
    );
    assert!(report.mean_reward > -200.0, "mean return {}", report.mean_reward);
}

//! The TD3 update against hand computation, determinism, checkpoints and resume.

use burn::tensor::Device;
use mason_gym::{Env, Pendulum};
use mason_td3::{Batch, TaskSpec, Td3, Td3Config, Trainer, tensor_to_vec};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

type Params = Vec<([usize; 3], Vec<f32>)>;

/// One member's forward pass on the host: `relu` between layers, optional `tanh` at the end.
fn host_forward(params: &Params, member: usize, x: &[f32], tanh: bool) -> Vec<f32> {
    let layers = params.len() / 2;
    let mut h = x.to_vec();
    for l in 0..layers {
        let ([_, fan_in, fan_out], w) = &params[2 * l];
        let b = &params[2 * l + 1].1;
        let (w, b) = (&w[member * fan_in * fan_out..], &b[member * fan_out..]);
        let mut out: Vec<f32> =
            (0..*fan_out).map(|j| b[j] + (0..*fan_in).map(|i| h[i] * w[i * fan_out + j]).sum::<f32>()).collect();
        if l + 1 < layers {
            out.iter_mut().for_each(|v| *v = v.max(0.0));
        } else if tanh {
            out.iter_mut().for_each(|v| *v = v.tanh());
        }
        h = out;
    }
    h
}

fn close(a: f32, b: f32, what: &str) {
    assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "{what}: {a} vs {b}");
}

#[test]
fn the_update_matches_a_hand_computed_tiny_case() {
    let config = Td3Config {
        hidden: vec![3],
        target_policy_noise: 5.0, // so that the ±0.5 clip is exercised
        learning_rate: 1e-3,
        ..Td3Config::default()
    };
    let device = Device::flex();
    let mut agent = Td3::new(1, 1, &config, &mut ChaCha8Rng::seed_from_u64(5), &device);
    let batch = Batch {
        len: 2,
        observations: vec![0.3, -0.7],
        actions: vec![0.5, -0.2],
        rewards: vec![1.0, -2.0],
        next_observations: vec![0.4, 0.9],
        dones: vec![0.0, 1.0],
        ..Batch::default()
    };
    let lr = 1e-3;
    let (gamma, tau, clip) = (0.99f32, 0.005f32, 0.5f32);
    let mut rng = ChaCha8Rng::seed_from_u64(9);

    for step in 1..=2 {
        let before = (agent.actor.to_vecs(), agent.critic.to_vecs());
        let targets_before = (agent.actor_target.to_vecs(), agent.critic_target.to_vecs());
        // The noise the update will draw, drawn again from a copy of its generator.
        let mut copy = rng.clone();
        let normal = Normal::new(0.0f32, 5.0).unwrap();
        let noise: Vec<f32> = (0..2).map(|_| normal.sample(&mut copy).clamp(-clip, clip)).collect();
        if step == 1 {
            assert!(noise.iter().any(|n| n.abs() == clip), "the clip is exercised: {noise:?}");
        }
        let mut expected_loss = 0.0;
        let mut y = Vec::new();
        for (i, noise) in noise.iter().enumerate() {
            let s2 = batch.next_observations[i];
            let a2 = (host_forward(&targets_before.0, 0, &[s2], true)[0] + noise).clamp(-1.0, 1.0);
            let q1 = host_forward(&targets_before.1, 0, &[s2, a2], false)[0];
            let q2 = host_forward(&targets_before.1, 1, &[s2, a2], false)[0];
            y.push(batch.rewards[i] + (1.0 - batch.dones[i]) * gamma * q1.min(q2));
        }
        assert_eq!(y[1], -2.0, "a terminated transition does not bootstrap");
        for k in 0..2 {
            for (i, y) in y.iter().enumerate() {
                let q = host_forward(&before.1, k, &[batch.observations[i], batch.actions[i]], false)[0];
                expected_loss += (q - y).powi(2) / 2.0;
            }
        }

        let losses = agent.train_step(&batch, &mut rng, lr);
        close(losses.critic, expected_loss, "critic loss");
        // Adam's first step moves every parameter with a gradient by lr·g/(|g| + ε) ≈ ±lr.
        if step == 1 {
            for (after, was) in agent.critic.to_vecs().iter().zip(&before.1) {
                for (a, b) in after.1.iter().zip(&was.1) {
                    let moved = (a - b).abs();
                    assert!(moved <= 1.0001 * lr as f32, "an Adam step is at most lr: {moved}");
                }
            }
            let moved: Vec<f32> =
                agent.critic.to_vecs()[0].1.iter().zip(&before.1[0].1).map(|(a, b)| (a - b).abs()).collect();
            assert!(moved.iter().any(|m| (m - lr as f32).abs() < 1e-6), "{moved:?}");
        }

        if step == 1 {
            assert_eq!(losses.actor, None, "policy delay 2: no actor update on the first step");
            assert_eq!(agent.actor.to_vecs(), before.0);
            assert_eq!((agent.actor_target.to_vecs(), agent.critic_target.to_vecs()), targets_before);
        } else {
            // Actor loss −mean Q₁(s, μ(s)) with the critic as just updated.
            let critic_now = agent.critic.to_vecs();
            let expected_actor: f32 = -(0..2)
                .map(|i| {
                    let s = batch.observations[i];
                    let a = host_forward(&before.0, 0, &[s], true)[0];
                    host_forward(&critic_now, 0, &[s, a], false)[0]
                })
                .sum::<f32>()
                / 2.0;
            close(losses.actor.expect("the second step updates the actor"), expected_actor, "actor loss");
            assert_ne!(agent.actor.to_vecs(), before.0);
            // Targets: (1 − τ)·target + τ·online, critics and actor.
            let pairs = [
                (agent.critic_target.to_vecs(), &targets_before.1, critic_now),
                (agent.actor_target.to_vecs(), &targets_before.0, agent.actor.to_vecs()),
            ];
            for (target, old, online) in pairs.iter() {
                for ((t, o), n) in target.iter().zip(old.iter()).zip(online.iter()) {
                    for ((t, o), n) in t.1.iter().zip(&o.1).zip(&n.1) {
                        close(*t, (1.0 - tau) * o + tau * n, "polyak");
                    }
                }
            }
        }
    }
    assert_eq!(agent.n_updates, 2);
}

/// A batch of one-dimensional observations (each its own next one, reward 0.5, not done) with
/// expert labels, the stored actions all 0.1.
fn labelled_batch(observations: &[f32], act_dim: usize, expert_actions: &[f32], expert_mask: &[f32]) -> Batch {
    let n = observations.len();
    Batch {
        len: n,
        observations: observations.to_vec(),
        actions: vec![0.1; n * act_dim],
        rewards: vec![0.5; n],
        next_observations: observations.to_vec(),
        dones: vec![0.0; n],
        expert_actions: expert_actions.to_vec(),
        expert_mask: expert_mask.to_vec(),
    }
}

#[test]
fn the_filtered_cloning_loss_on_normalised_observations_matches_a_hand_computation() {
    let config = Td3Config {
        hidden: vec![3],
        policy_delay: 1,
        bc_weight: 0.7,
        q_weight: 0.3,
        bc_q_filter: true,
        bc_labels: mason_td3::BcLabels::Visited,
        normalize_observations: true,
        ..Td3Config::default()
    };
    let mut agent = Td3::new(1, 1, &config, &mut ChaCha8Rng::seed_from_u64(3), &Device::flex());
    // Statistics of the observations 1 and 3: mean 2, std 1.
    let normalizer = agent.normalizer.as_mut().expect("normalisation is on");
    normalizer.update(&[1.0]);
    normalizer.update(&[3.0]);
    let n = 8;
    let observations: Vec<f32> = (0..n).map(|i| 0.5 * i as f32).collect();
    let expert_actions: Vec<f32> = (0..n).map(|i| -0.9 + 0.25 * i as f32).collect();
    // The last two are unlabelled: their expert actions must not count.
    let expert_mask = vec![1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0];
    let batch = labelled_batch(&observations, 1, &expert_actions, &expert_mask);
    let actor_before = agent.actor.to_vecs();
    let losses = agent.train_step(&batch, &mut ChaCha8Rng::seed_from_u64(4), 1e-3);
    // The actor loss uses the critic as just updated, on (s − 2) / 1.
    let critic = agent.critic.to_vecs();
    let (mut q_policy, mut cloned, mut passed) = (Vec::new(), 0.0f32, 0.0f32);
    for i in 0..n {
        let s = observations[i] - 2.0;
        let mu = host_forward(&actor_before, 0, &[s], true)[0];
        let q_pi = host_forward(&critic, 0, &[s, mu], false)[0];
        let q_expert = host_forward(&critic, 0, &[s, expert_actions[i]], false)[0];
        let w = expert_mask[i] * f32::from(q_expert > q_pi);
        cloned += w * (mu - expert_actions[i]).powi(2);
        passed += w;
        q_policy.push(q_pi);
    }
    let mean_q = q_policy.iter().sum::<f32>() / n as f32;
    let expected = -0.3 * mean_q + 0.7 * cloned / n as f32;
    assert!(passed > 0.0 && passed < 6.0, "the filter keeps some labels and drops others: {passed}");
    close(losses.actor.expect("policy delay 1"), expected, "actor loss");
    let (term, share) = losses.bc.expect("cloning is on");
    close(term, cloned / n as f32, "cloning term");
    close(share, passed / n as f32, "share cloned");
    // Without labels in the batch the loss is TD3's own.
    let plain = Batch { expert_actions: Vec::new(), expert_mask: Vec::new(), ..batch };
    assert_eq!(agent.train_step(&plain, &mut ChaCha8Rng::seed_from_u64(4), 1e-3).bc, None);
}

#[test]
fn the_absolute_cloning_loss_matches_a_hand_computation() {
    let config = Td3Config {
        hidden: vec![3],
        policy_delay: 1,
        bc_weight: 0.7,
        q_weight: 0.3,
        bc_labels: mason_td3::BcLabels::Visited,
        bc_distance: mason_td3::BcDistance::Absolute,
        ..Td3Config::default()
    };
    let mut agent = Td3::new(1, 2, &config, &mut ChaCha8Rng::seed_from_u64(3), &Device::flex());
    let n = 6;
    let observations: Vec<f32> = (0..n).map(|i| 0.4 * i as f32 - 1.0).collect();
    let expert_actions: Vec<f32> = (0..2 * n).map(|i| 0.9 - 0.15 * i as f32).collect();
    let expert_mask = vec![1.0, 1.0, 0.0, 1.0, 1.0, 1.0];
    let batch = labelled_batch(&observations, 2, &expert_actions, &expert_mask);
    let actor_before = agent.actor.to_vecs();
    let losses = agent.train_step(&batch, &mut ChaCha8Rng::seed_from_u64(4), 1e-3);
    let critic = agent.critic.to_vecs();
    let (mut mean_q, mut cloned) = (0.0f32, 0.0f32);
    for i in 0..n {
        let mu = host_forward(&actor_before, 0, &[observations[i]], true);
        mean_q += host_forward(&critic, 0, &[observations[i], mu[0], mu[1]], false)[0] / n as f32;
        // Σ over the action's components of |μ − aᴱ|, not its square.
        cloned += expert_mask[i] * (0..2).map(|j| (mu[j] - expert_actions[2 * i + j]).abs()).sum::<f32>();
    }
    close(losses.actor.expect("policy delay 1"), -0.3 * mean_q + 0.7 * cloned / n as f32, "actor loss");
    close(losses.bc.expect("cloning is on").0, cloned / n as f32, "cloning term");
}

#[test]
fn ddpg_has_one_critic_and_updates_the_actor_every_step() {
    let config = Td3Config { hidden: vec![4], ..Td3Config::ddpg() };
    let mut agent = Td3::new(2, 1, &config, &mut ChaCha8Rng::seed_from_u64(1), &Device::flex());
    assert_eq!(agent.critic.members, 1);
    let batch = Batch {
        len: 1,
        observations: vec![0.1, 0.2],
        actions: vec![0.3],
        rewards: vec![1.0],
        next_observations: vec![0.2, 0.1],
        dones: vec![0.0],
        ..Batch::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..3 {
        assert!(agent.train_step(&batch, &mut rng, 1e-3).actor.is_some());
    }
}

fn pendulum_task() -> TaskSpec<'static> {
    TaskSpec {
        name: "pendulum".into(),
        make: Box::new(|| Ok(Box::new(Pendulum::default()) as Box<dyn Env>)),
        eval_seeds: (100..102).collect(),
        success_threshold_m: 0.01,
    }
}

fn small(seed: u64) -> Td3Config {
    Td3Config {
        total_steps: 3000,
        seed,
        n_envs: 2,
        env_threads: 2,
        buffer_size: 5000,
        learning_starts: 500,
        batch_size: 32,
        train_freq: 125,
        gradient_steps: 15,
        hidden: vec![16, 16],
        action_noise_sigma: 0.1,
        learning_rate: 1e-3,
        eval_every: 1000,
        eval_episodes: 2,
        checkpoint_every: 1000,
        ..Td3Config::default()
    }
}

fn parameters(agent: &Td3) -> Vec<Params> {
    vec![agent.actor.to_vecs(), agent.critic.to_vecs(), agent.actor_target.to_vecs(), agent.critic_target.to_vecs()]
}

/// Adam's step count and moments of one parameter, on the host.
type Moments = Option<(usize, Vec<f32>, Vec<f32>)>;

fn adam_moments(agent: &Td3) -> Vec<Moments> {
    let opts = [&agent.actor_optimizer, &agent.critic_optimizer];
    opts.iter()
        .flat_map(|o| o.export())
        .map(|s| s.map(|(t, m, v)| (t, tensor_to_vec(&m).1, tensor_to_vec(&v).1)))
        .collect()
}

/// The rows of a run's log (`train.csv`, `eval.csv`) without the wall-clock columns.
fn log_rows(dir: &std::path::Path, file: &str) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join(file)).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let clocked = |k: usize| ["time_s", "fps", "train_time_s", "env_steps_s", "update_s"].contains(&header[k]);
    text.lines()
        .map(|l| l.split(',').enumerate().filter(|(k, _)| !clocked(*k)).map(|(_, c)| c).collect::<Vec<_>>().join(","))
        .collect()
}

fn train_rows(dir: &std::path::Path) -> Vec<String> {
    log_rows(dir, "train.csv")
}

/// An evaluation without its wall-clock time.
fn unclocked(report: Option<mason_td3::EvalReport>) -> Option<mason_td3::EvalReport> {
    report.map(|r| mason_td3::EvalReport { train_time_s: None, ..r })
}

#[test]
fn two_runs_with_one_seed_agree_bit_for_bit_and_another_seed_differs() {
    let task = pendulum_task();
    let device = Device::flex();
    let run = |seed: u64| {
        let dir = tempfile::tempdir().unwrap();
        let mut trainer = Trainer::create(&task, small(seed), dir.path(), &device).unwrap();
        let summary = trainer.run(false).unwrap();
        assert_eq!(summary.steps, 3000);
        assert_eq!(summary.gradient_steps, 15 * ((3000 - 500) / 250) as u64);
        (parameters(trainer.agent()), unclocked(summary.last_eval), train_rows(dir.path()))
    };
    let (a, b, c) = (run(1), run(1), run(2));
    assert_eq!(a, b);
    assert_ne!(a.0, c.0);
}

#[test]
fn the_number_of_training_threads_changes_the_speed_and_not_the_gradient_steps() {
    // The paper's networks and batch: large enough that the matrix products themselves split
    // across threads (burn-flex hands gemm its pool from 192³ multiply-adds up).
    let (obs, act) = (80, 7); // the seed's placement task's observation and action, as the update benchmark
    let config = Td3Config::paper();
    let batch = Batch::random(config.batch_size, obs, act, &mut ChaCha8Rng::seed_from_u64(4));
    let trained = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut agent = Td3::new(obs, act, &config, &mut rng, &Device::flex());
        let losses: Vec<_> = pool.install(|| (0..4).map(|_| agent.train_step(&batch, &mut rng, 1e-3)).collect());
        (parameters(&agent), adam_moments(&agent), losses)
    };
    let one = trained(1);
    assert_eq!(one, trained(2));
    assert_eq!(one, trained(3));
}

#[test]
fn bf16_products_train_close_to_f32_and_as_reproducibly() {
    let (obs, act) = (80, 7); // the seed's placement task's observation and action, as the update benchmark
    let config = Td3Config::paper();
    let bf16 = Td3Config { matmul_precision: mason_td3::MatmulPrecision::Bf16, ..config.clone() };
    if !mason_td3::bf16::available() {
        let refused = bf16.validate().expect_err("bf16 needs the CPU's instructions");
        assert!(refused.contains("AVX512-BF16"), "{refused}");
        return;
    }
    let batch = Batch::random(config.batch_size, obs, act, &mut ChaCha8Rng::seed_from_u64(4));
    let trained = |config: &Td3Config, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut agent = Td3::new(obs, act, config, &mut rng, &Device::flex());
        let losses: Vec<_> = pool.install(|| (0..4).map(|_| agent.train_step(&batch, &mut rng, 1e-3)).collect());
        (parameters(&agent), losses)
    };
    let (ours, reference) = (trained(&bf16, 1), trained(&config, 1));
    assert_eq!(ours, trained(&bf16, 2), "bf16 steps are the same bit for bit on any number of threads");
    assert_ne!(ours.0, reference.0, "the products ran in bf16");
    for (a, b) in ours.1.iter().zip(&reference.1) {
        assert!((a.critic - b.critic).abs() <= 0.02 * b.critic.abs(), "critic loss {} against {}", a.critic, b.critic);
        let (qa, qb) = (a.actor.unwrap_or(0.0), b.actor.unwrap_or(0.0));
        assert!((qa - qb).abs() <= 0.02 * qb.abs().max(1e-3), "actor loss {qa} against {qb}");
    }
}

#[test]
fn a_killed_run_resumes_exactly_as_if_never_stopped() {
    resumes_exactly(&pendulum_task(), small(3));
}

#[test]
fn overlapped_rollouts_are_reproducible_take_every_gradient_step_and_act_one_round_behind() {
    let task = pendulum_task();
    let device = Device::flex();
    let run = |overlap_rollouts: bool, train_threads: usize| {
        let dir = tempfile::tempdir().unwrap();
        let config = Td3Config { overlap_rollouts, train_threads, ..small(1) };
        let mut trainer = Trainer::create(&task, config, dir.path(), &device).unwrap();
        let summary = trainer.run(false).unwrap();
        assert_eq!(summary.gradient_steps, 15 * ((3000 - 500) / 250) as u64, "the last rollout's steps run too");
        let spent = trainer.time_spent();
        (parameters(trainer.agent()), train_rows(dir.path()), spent)
    };
    // Two training threads: one beside each rollout, both once it is collected.
    let (a, b, alternating) = (run(true, 1), run(true, 2), run(false, 1));
    assert_eq!((&a.0, &a.1), (&b.0, &b.1), "same seed, same result, whatever the threads' number and timing");
    assert_ne!(a.0, alternating.0, "the rollouts act with the policy from before the last gradient steps");
    assert!(a.2.overlapped_s > 0.0 && alternating.2.overlapped_s == 0.0);
}

#[test]
fn a_killed_overlapped_run_resumes_exactly_as_if_never_stopped() {
    resumes_exactly(&point_mass_task(), Td3Config { overlap_rollouts: true, ..small_fast(5) });
}

fn point_mass_task() -> TaskSpec<'static> {
    TaskSpec {
        name: "point-mass".into(),
        make: Box::new(|| Ok(Box::new(mason_gym::PointMassReach::default()) as Box<dyn Env>)),
        eval_seeds: (100..104).collect(),
        success_threshold_m: 0.01,
    }
}

/// `small`, with every part of the fast recipe on: expert warm-up, cloning labels on every
/// visited state, the Q filter, normalisation, relative inputs and a target error.
fn small_fast(seed: u64) -> Td3Config {
    Td3Config {
        warmup: mason_td3::Warmup::Expert,
        bc_labels: mason_td3::BcLabels::Visited,
        bc_weight: 1.0,
        normalize_observations: true,
        relative_inputs: true,
        target_error_m: Some(0.5),
        ..small(seed)
    }
}

#[test]
fn a_killed_run_with_demonstrations_cloning_normalisation_and_relative_inputs_resumes_exactly() {
    resumes_exactly(&point_mass_task(), small_fast(4));
}

fn resumes_exactly(task: &TaskSpec<'_>, config: Td3Config) {
    let device = Device::flex();
    let whole = tempfile::tempdir().unwrap();
    let mut uninterrupted = Trainer::create(task, config.clone(), whole.path(), &device).unwrap();
    let expected = uninterrupted.run(false).unwrap();

    let killed = tempfile::tempdir().unwrap();
    let saved = {
        let mut first = Trainer::create(task, config, killed.path(), &device).unwrap();
        first.run_until(2000, false).unwrap(); // checkpoints at 1000 and 2000
        let saved = (parameters(first.agent()), adam_moments(first.agent()), first.agent().n_updates);
        first.run_until(2750, false).unwrap(); // work lost to the "kill"
        saved
    };
    let mut resumed = Trainer::resume(task, killed.path(), &device).unwrap();
    assert_eq!(resumed.steps(), 2000);
    assert_eq!(
        (parameters(resumed.agent()), adam_moments(resumed.agent()), resumed.agent().n_updates),
        saved,
        "the checkpoint round-trips networks, targets, Adam's state and the update counter"
    );
    let summary = resumed.run(false).unwrap();
    assert_eq!(parameters(resumed.agent()), parameters(uninterrupted.agent()));
    assert_eq!(resumed.agent().normalizer, uninterrupted.agent().normalizer, "the observation statistics");
    assert_eq!(unclocked(summary.last_eval), unclocked(expected.last_eval));
    assert_eq!(
        summary.target_reached.as_ref().map(|t| t.step),
        expected.target_reached.as_ref().map(|t| t.step),
        "the target is first reached at the same step"
    );
    assert_eq!(train_rows(killed.path()), train_rows(whole.path()), "the log has no rows from the lost stretch");
    assert_eq!(log_rows(killed.path(), "eval.csv"), log_rows(whole.path(), "eval.csv"));
    assert!(killed.path().join("curves.png").exists() && killed.path().join("policy_3000.safetensors").exists());
    let events: Vec<_> = std::fs::read_dir(killed.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("events.out.tfevents"))
        .collect();
    assert_eq!(events.len(), 2, "one event file per session");
    for e in &events {
        let scalars = mason_td3::tensorboard::read_scalars(&e.path()).unwrap();
        assert!(scalars.iter().any(|(_, tag, _)| tag == "rollout/ep_rew_mean"));
    }
    // Issue 41: the run's last rollout has its row, and every evaluation column reaches TensorBoard.
    let total = uninterrupted.config().total_steps;
    assert!(train_rows(whole.path()).last().unwrap().starts_with(&format!("{total},")));
    let tags: std::collections::HashSet<String> = events
        .iter()
        .flat_map(|e| mason_td3::tensorboard::read_scalars(&e.path()).unwrap())
        .map(|(_, tag, _)| tag)
        .collect();
    for tag in ["eval/mean_discounted_return", "eval/mean_q_start"] {
        assert!(tags.contains(tag), "{tag} not in {tags:?}");
    }
}

#[test]
fn a_saved_policy_loads_and_acts_like_the_trained_one() {
    let task = pendulum_task();
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let mut trainer = Trainer::create(&task, Td3Config { total_steps: 1000, ..small(4) }, dir.path(), &device).unwrap();
    trainer.run(false).unwrap();
    let obs = [0.5, -0.5, 0.1, 1.0, 0.0, -2.0];
    let want = trainer.agent().act(&obs, 2);
    for source in [dir.path().to_owned(), dir.path().join("policy_1000.safetensors")] {
        let policy = mason_td3::load_policy(&source, &device).unwrap();
        assert_eq!(policy.act(&obs, 2), want, "{}", source.display());
        assert_eq!(mason_td3::trained_steps(&source), Some(1000), "{}", source.display());
    }
    // The run directory names its task and its steps, for the CLI to read.
    let run = mason_td3::RunDir::new(dir.path());
    assert_eq!((run.task().unwrap(), run.steps().unwrap()), (task.name.clone(), 1000));
    assert_eq!(run.policy_file(1000), dir.path().join("policy_1000.safetensors"));
    assert_eq!(run.task_settings(), None, "no task settings recorded");
    assert_eq!(mason_td3::trained_steps(&dir.path().join("missing.safetensors")), None);
    let report = mason_td3::evaluate(&mason_td3::load_policy(dir.path(), &device).unwrap(), &task, 1000, 1).unwrap();
    let trained = trainer.evaluate_now().unwrap();
    let episodes = |r: &mason_td3::EvalReport| {
        r.per_episode.iter().map(|e| (e.seed, e.episode_return, e.discounted_return, e.length)).collect::<Vec<_>>()
    };
    assert_eq!(episodes(&report), episodes(&trained));
    assert!(
        report.mean_q_start.is_none() && trained.mean_q_start.is_some(),
        "only trained critics' values are reported"
    );

    // A run directory is not overwritten, nor resumed while its trainer holds it; damaged
    // checkpoints are named.
    for err in [
        Trainer::create(&task, small(4), dir.path(), &device).err().unwrap().to_string(),
        Trainer::resume(&task, dir.path(), &device).err().unwrap().to_string(),
    ] {
        assert!(err.contains("is in use") && err.contains(&format!("process {}", std::process::id())), "{err}");
    }
    drop(trainer);
    let err = Trainer::create(&task, small(4), dir.path(), &device).err().unwrap().to_string();
    assert!(err.contains("already holds a run"), "{err}");
    Trainer::resume(&task, dir.path(), &device).expect("free once its trainer is gone");
    std::fs::write(dir.path().join("checkpoint.safetensors"), b"not a checkpoint").unwrap();
    let err = Trainer::resume(&task, dir.path(), &device).err().unwrap().to_string();
    assert!(err.contains("checkpoint.safetensors") && err.contains("safetensors"), "{err}");
}

/// A run that stopped before its first checkpoint can be neither resumed nor overwritten, and says
/// so; once removed, the directory takes a new run.
#[test]
fn a_run_stopped_before_its_first_checkpoint_is_named_as_such() {
    let task = pendulum_task();
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    drop(Trainer::create(&task, small(4), &run, &device).unwrap());
    for err in [
        Trainer::resume(&task, &run, &device).err().unwrap().to_string(),
        Trainer::create(&task, small(4), &run, &device).err().unwrap().to_string(),
    ] {
        assert!(err.contains("stopped before its first checkpoint") && err.contains("remove the directory"), "{err}");
    }
    std::fs::remove_dir_all(&run).unwrap();
    Trainer::create(&task, small(4), &run, &device).expect("a new run once it is removed");
}

/// The byte range of tensor `name`'s data in a safetensors file.
fn tensor_bytes(file: &[u8], name: &str) -> std::ops::Range<usize> {
    let header_len = u64::from_le_bytes(file[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&file[8..8 + header_len]).unwrap();
    let offsets = &header[name]["data_offsets"];
    let start = 8 + header_len + offsets[0].as_u64().unwrap() as usize;
    start..8 + header_len + offsets[1].as_u64().unwrap() as usize
}

/// A pendulum run of 1,000 steps, finished, in a fresh directory.
fn finished_pendulum_run(task: &TaskSpec<'_>, device: &Device) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    Trainer::create(task, Td3Config { total_steps: 1000, ..small(4) }, dir.path(), device).unwrap().run(false).unwrap();
    dir
}

#[test]
fn a_run_folder_with_only_its_csvs_gives_the_records_its_metrics_gave() {
    use mason_td3::log::{Record, TrainRow, read_records};
    let task = pendulum_task();
    let dir = tempfile::tempdir().unwrap();
    Trainer::create(&task, small(4), dir.path(), &Device::flex()).unwrap().run(false).unwrap();
    let from_jsonl = read_records(dir.path()).unwrap();
    std::fs::remove_file(dir.path().join("metrics.jsonl")).unwrap();
    let from_csv = read_records(dir.path()).unwrap();
    // The CSV keeps the clock to the millisecond and the rate to a tenth.
    let rounded = |records: Vec<Record>| -> Vec<Record> {
        let round =
            |t: TrainRow| TrainRow { time_s: (t.time_s * 1e3).round() / 1e3, fps: (t.fps * 10.0).round() / 10.0, ..t };
        records.into_iter().map(|r| if let Record::Train(t) = r { Record::Train(round(t)) } else { r }).collect()
    };
    assert!(
        from_jsonl.iter().any(|r| matches!(r, Record::Eval(_)))
            && from_jsonl.iter().any(|r| matches!(r, Record::Train(_)))
    );
    assert_eq!(rounded(from_csv), rounded(from_jsonl));
    std::fs::write(dir.path().join("eval.csv"), "step,episodes\nlots,2\n").unwrap();
    let err = read_records(dir.path()).unwrap_err();
    assert!(matches!(err, mason_td3::log::LogError::Parse { line: 2, .. }), "{err}");
}

/// Issue 16, defect 5: 64 flipped bytes were accepted silently, and 4 KB of 0xFF made the resumed
/// run diverge without naming the checkpoint.
#[test]
fn a_damaged_checkpoint_is_refused_naming_the_file_and_the_tensor() {
    let (task, device) = (pendulum_task(), Device::flex());
    let dir = finished_pendulum_run(&task, &device);
    let path = dir.path().join(mason_td3::CHECKPOINT_FILE);
    let intact = std::fs::read(&path).unwrap();
    let resume_error = |bytes: &[u8]| {
        std::fs::write(&path, bytes).unwrap();
        Trainer::resume(&task, dir.path(), &device).err().map(|e| e.to_string())
    };
    assert_eq!(resume_error(&intact), None, "the intact file resumes");
    // 64 bytes flipped in the replay buffer's observations, and 4 KB of 0xFF in the critic.
    let mut flipped = intact.clone();
    let buffer = tensor_bytes(&flipped, "buffer.observations");
    flipped[buffer.start + 100..buffer.start + 164].iter_mut().for_each(|b| *b ^= 0x5a);
    let err = resume_error(&flipped).expect("flipped bytes are refused");
    assert!(
        err.contains("checkpoint.safetensors") && err.contains("`buffer.observations` fails its checksum"),
        "{err}"
    );
    let mut blotted = intact.clone();
    let critic = tensor_bytes(&blotted, "critic.0");
    let end = critic.end.min(critic.start + 4096);
    blotted[critic.start..end].fill(0xff);
    let err = resume_error(&blotted).expect("0xFF bytes are refused");
    assert!(err.contains("checkpoint.safetensors") && err.contains("`critic.0` fails its checksum"), "{err}");
    // Damage to the header's metadata (the run's progress) is caught too.
    let text = String::from_utf8_lossy(&intact).into_owned();
    let at = text.find("num_timesteps").expect("progress is in the header");
    let mut edited = intact.clone();
    edited[at] = b'N';
    let err = resume_error(&edited).expect("edited metadata is refused");
    assert!(err.contains("metadata fails its checksum"), "{err}");
    // Issue 40: the checksums' key renamed (or removed) once switched verification off, so the
    // flipped bytes above then passed. The same length keeps the header's offsets valid.
    let at = text.find("\"crc32c\"").expect("the checksums are in the header");
    let mut renamed = flipped.clone();
    renamed[at + 4] = b'2';
    let err = resume_error(&renamed).expect("a file without its checksums is refused");
    assert!(err.contains("checkpoint.safetensors") && err.contains("no `crc32c` checksums"), "{err}");
}

/// Issue 16, defect 5: `mason train --resume RUN --steps N` exited 0 without training.
#[test]
fn a_resumed_run_extends_to_more_steps_and_refuses_fewer() {
    let (task, device) = (pendulum_task(), Device::flex());
    let dir = finished_pendulum_run(&task, &device);
    let mut resumed = Trainer::resume(&task, dir.path(), &device).unwrap();
    let err = resumed.extend_to(1000).unwrap_err().to_string();
    assert!(err.contains("done 1000 steps already"), "{err}");
    resumed.extend_to(1500).unwrap();
    assert_eq!(resumed.run(false).unwrap().steps, 1500);
    assert_eq!(mason_td3::read_config(dir.path()).unwrap().total_steps, 1500, "the extension is saved");
}

/// Issue 16, defect 1: evaluating a policy on a task of other sizes panicked in a reshape.
#[test]
fn evaluating_a_policy_on_a_task_it_does_not_fit_is_an_error() {
    let agent = Td3::new(3, 1, &small(1), &mut ChaCha8Rng::seed_from_u64(1), &Device::flex());
    let err = mason_td3::evaluate(&agent, &point_mass_task(), 0, 1).unwrap_err().to_string();
    assert!(err.contains("takes 3 observations and gives 1 actions") && err.contains("`point-mass`"), "{err}");
}

#[test]
fn a_shipped_policy_directory_carries_the_observation_statistics_and_relative_inputs() {
    let task = point_mass_task();
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let mut trainer =
        Trainer::create(&task, Td3Config { total_steps: 1000, ..small_fast(5) }, dir.path(), &device).unwrap();
    trainer.run(false).unwrap();
    let shipped = tempfile::tempdir().unwrap();
    std::fs::copy(dir.path().join("policy_1000.safetensors"), shipped.path().join(mason_td3::POLICY_FILE)).unwrap();
    let policy = mason_td3::load_policy(shipped.path(), &device).unwrap();
    assert_eq!(policy.inputs.relative, vec![mason_gym::RelativePosition { point: 0, origin: 4, len: 2 }]);
    assert_eq!((policy.dims(), policy.actor.sizes[0]), ((6, 2), 8), "six observations and two offsets");
    assert_eq!(policy.normalizer, trainer.agent().normalizer);
    assert!(policy.normalizer.as_ref().is_some_and(|n| n.count > 1000), "every collected observation counted");
    let obs = [0.2, 0.7, 0.1, -0.3, 0.5, 0.5];
    assert_eq!(policy.act(&obs, 1), trainer.agent().act(&obs, 1));
    // The same actor without its statistics acts differently: they are not decoration.
    let mut bare = policy.clone();
    bare.normalizer = None;
    assert_ne!(bare.act(&obs, 1), policy.act(&obs, 1));
    // A run whose task no longer offers the offsets it was trained with does not resume.
    drop(trainer);
    let plain = TaskSpec {
        make: Box::new(|| Ok(Box::new(WithoutRelative(mason_gym::PointMassReach::default())) as Box<dyn Env>)),
        ..point_mass_task()
    };
    let err = Trainer::resume(&plain, dir.path(), &device).err().unwrap().to_string();
    assert!(err.contains("the task now offers []") && err.contains("len: 2"), "{err}");
}

/// An environment as `E`, naming no relative positions.
struct WithoutRelative<E>(E);

impl<E: Env> Env for WithoutRelative<E> {
    fn observation_space(&self) -> &mason_gym::BoxSpace {
        self.0.observation_space()
    }
    fn action_space(&self) -> &mason_gym::BoxSpace {
        self.0.action_space()
    }
    fn max_episode_steps(&self) -> usize {
        self.0.max_episode_steps()
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, mason_gym::EnvError> {
        self.0.reset(seed)
    }
    fn step(&mut self, action: &[f32]) -> Result<mason_gym::Step, mason_gym::EnvError> {
        self.0.step(action)
    }
    fn expert_action(&self) -> Option<Vec<f32>> {
        self.0.expert_action()
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(
        std::env::var("MASON_HOSTILE_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(10_000)
    ))]

    /// Issue 16: checkpoint headers, damaged anywhere (length prefix, JSON, metadata, offsets),
    /// are refused with an error naming the file, or read intact; never a panic.
    #[test]
    fn damaged_checkpoint_headers_never_panic(
        edits in proptest::collection::vec((0usize..4096, proptest::num::u8::ANY), 1..6),
        cut in proptest::option::of(0usize..4096),
    ) {
        let mut bytes = small_checkpoint().clone();
        let header_end = 8 + u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        for (at, value) in edits {
            let at = at % header_end;
            bytes[at] = value;
        }
        if let Some(cut) = cut {
            bytes.truncate(cut.min(bytes.len()));
        }
        let path = std::path::Path::new("damaged.safetensors");
        match mason_td3::checkpoint::Loaded::from_bytes(bytes, path) {
            Ok(loaded) => {
                let _ = loaded.array("actor.0");
                let _ = loaded.metadata();
            }
            Err(e) => proptest::prop_assert!(e.to_string().contains("damaged.safetensors"), "{}", e),
        }
    }
}

/// The bytes of a tiny checkpoint-format file (two tensors, metadata), written once.
fn small_checkpoint() -> &'static Vec<u8> {
    static BYTES: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BYTES.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.safetensors");
        let mut set = mason_td3::checkpoint::TensorSet::default();
        set.push("actor.0", vec![2, 3], &[0.5, -1.0, 2.0, 0.0, 1.5, -0.25]);
        set.push("actor.1", vec![3], &[1.0, 2.0, 3.0]);
        let meta = [("format", mason_td3::checkpoint::FORMAT), ("progress", "{\"num_timesteps\": 5}")];
        set.write(&path, meta.iter().map(|(k, v)| ((*k).to_owned(), (*v).to_owned())).collect()).unwrap();
        std::fs::read(&path).unwrap()
    })
}

/// Issue 40: `buffer_size = 2⁶⁴ − 1` panicked ("capacity overflow"), `buffer_size = 10¹¹` and
/// `hidden = [100000, 100000]` aborted on allocation, and each left a directory that neither a
/// new run nor `--resume` took. They are refused with the memory they would need, and the
/// directory holds no run afterwards.
#[test]
fn settings_past_the_memory_ceiling_are_refused_before_the_run_directory_is_written() {
    let (task, device) = (pendulum_task(), Device::flex());
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    for config in [
        Td3Config { buffer_size: usize::MAX, ..small(0) },
        Td3Config { buffer_size: 100_000_000_000, ..small(0) },
        Td3Config { hidden: vec![100_000, 100_000], ..small(0) },
    ] {
        let err = Trainer::create(&task, config, &run, &device).err().expect("refused").to_string();
        assert!(err.contains("GB for the replay buffer and the networks: at most 17.2 GB"), "{err}");
        assert!(!run.exists(), "the refused run left {}", run.display());
    }
    assert!(Trainer::create(&task, small(0), &run, &device).is_ok(), "the directory takes a run after");
}

/// A toy with a set in its observation: steer a point in space to a goal among up to four
/// scattered markers, each a slot of a flag and a position. The markers do not matter to the
/// task; the networks must still read them as a set.
struct AmongMarkers {
    point: [f32; 3],
    goal: [f32; 3],
    markers: Vec<[f32; 3]>,
    /// Steps of the running episode; `None` before the first reset.
    steps: Option<usize>,
    spaces: (mason_gym::BoxSpace, mason_gym::BoxSpace),
}

const MARKER_SLOTS: usize = 4;

impl AmongMarkers {
    fn new() -> Self {
        let obs = mason_gym::BoxSpace::uniform(6 + 4 * MARKER_SLOTS, -10.0, 10.0);
        let spaces = (obs, mason_gym::BoxSpace::uniform(3, -1.0, 1.0));
        Self { point: [0.0; 3], goal: [0.0; 3], markers: Vec::new(), steps: None, spaces }
    }

    fn observe(&self) -> Vec<f32> {
        let mut obs: Vec<f32> = self.point.iter().chain(&self.goal).copied().collect();
        for k in 0..MARKER_SLOTS {
            match self.markers.get(k) {
                Some(m) => obs.extend([1.0, m[0], m[1], m[2]]),
                None => obs.extend([0.0; 4]),
            }
        }
        obs
    }

    fn distance(&self) -> f32 {
        self.point.iter().zip(&self.goal).map(|(p, g)| (p - g).powi(2)).sum::<f32>().sqrt()
    }
}

impl Env for AmongMarkers {
    fn observation_space(&self) -> &mason_gym::BoxSpace {
        &self.spaces.0
    }
    fn action_space(&self) -> &mason_gym::BoxSpace {
        &self.spaces.1
    }
    fn max_episode_steps(&self) -> usize {
        20
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, mason_gym::EnvError> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut draw = || [0, 1, 2].map(|_| rng.random_range(-1.0f32..1.0));
        (self.point, self.goal) = (draw(), draw());
        self.markers = (0..seed as usize % (MARKER_SLOTS + 1)).map(|_| draw()).collect();
        self.steps = Some(0);
        Ok(self.observe())
    }
    fn step(&mut self, action: &[f32]) -> Result<mason_gym::Step, mason_gym::EnvError> {
        let steps = self.steps.ok_or(mason_gym::EnvError::NotReset)? + 1;
        self.action_space().check_action(action)?;
        for (p, a) in self.point.iter_mut().zip(action) {
            *p += 0.1 * a.clamp(-1.0, 1.0);
        }
        let truncated = steps >= 20;
        self.steps = (!truncated).then_some(steps);
        let mut info = mason_gym::Info::new();
        if truncated {
            info.insert("final_error_m", f64::from(self.distance()));
        }
        Ok(mason_gym::Step {
            observation: self.observe(),
            reward: -self.distance(),
            terminated: false,
            truncated,
            info,
        })
    }
    fn expert_action(&self) -> Option<Vec<f32>> {
        Some(self.point.iter().zip(&self.goal).map(|(p, g)| ((g - p) * 10.0).clamp(-1.0, 1.0)).collect())
    }
    fn relative_positions(&self) -> Vec<mason_gym::RelativePosition> {
        vec![mason_gym::RelativePosition { point: 0, origin: 3, len: 3 }]
    }
    fn observation_set(&self) -> Option<mason_gym::ObservationSet> {
        Some(mason_gym::ObservationSet { start: 6, count: MARKER_SLOTS, len: 4 })
    }
}

fn markers_task() -> TaskSpec<'static> {
    TaskSpec {
        name: "among-markers".into(),
        make: Box::new(|| Ok(Box::new(AmongMarkers::new()) as Box<dyn Env>)),
        eval_seeds: (100..105).collect(),
        success_threshold_m: 0.01,
    }
}

#[test]
fn a_killed_run_with_a_set_encoder_resumes_exactly() {
    mason_gym::check_env(&|| Ok(Box::new(AmongMarkers::new()) as Box<dyn Env>), 1).unwrap();
    resumes_exactly(&markers_task(), Td3Config { set_encoder: vec![8, 8], ..small_fast(6) });
}

#[test]
fn a_policy_file_carries_its_set_encoder_and_acts_alike_for_the_markers_in_any_order() {
    let task = markers_task();
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let config = Td3Config { total_steps: 1000, set_encoder: vec![8, 8], ..small_fast(7) };
    Trainer::create(&task, config, dir.path(), &device).unwrap().run(false).unwrap();
    let shipped = tempfile::tempdir().unwrap();
    std::fs::copy(dir.path().join("policy_1000.safetensors"), shipped.path().join(mason_td3::POLICY_FILE)).unwrap();
    let policy = mason_td3::load_policy(shipped.path(), &device).unwrap();
    let set = policy.inputs.set.clone().expect("the policy reads a set");
    assert_eq!((set.slots.count, set.encoder.clone(), set.origins.clone()), (4, vec![8, 8], vec![3, 0]));
    assert_eq!(policy.actor.set.as_ref().map(|s| s.element), Some(3 + 6));
    let trained = mason_td3::load_policy(dir.path(), &device).unwrap();
    let obs = [
        0.1, 0.2, 0.3, -0.4, 0.5, 0.0, 1.0, 0.5, 0.5, 0.5, 1.0, -0.7, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ];
    assert_eq!(policy.act(&obs, 1), trained.act(&obs, 1));
    // The two markers the other way round, and in other slots: the same action, to rounding.
    let mut swapped = obs;
    swapped[6..10].copy_from_slice(&[0.0; 4]);
    swapped[14..18].copy_from_slice(&obs[10..14]);
    swapped[18..22].copy_from_slice(&obs[6..10]);
    swapped[10..14].copy_from_slice(&[0.0; 4]);
    for (a, b) in policy.act(&obs, 1).iter().zip(policy.act(&swapped, 1)) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
    // A task without a set cannot take `set_encoder`.
    let err = Trainer::create(
        &point_mass_task(),
        Td3Config { set_encoder: vec![8], ..small(1) },
        tempfile::tempdir().unwrap().path(),
        &device,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(err.contains("no observation set"), "{err}");
}

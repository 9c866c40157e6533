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

/// The training rows of a run's log without the wall-clock columns.
fn train_rows(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("train.csv"))
        .unwrap()
        .lines()
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            [&cells[..1], &cells[2..cells.len() - 1]].concat().join(",")
        })
        .collect()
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
        (parameters(trainer.agent()), summary.last_eval.unwrap(), train_rows(dir.path()))
    };
    let (a, b, c) = (run(1), run(1), run(2));
    assert_eq!(a, b);
    assert_ne!(a.0, c.0);
}

#[test]
fn a_killed_run_resumes_exactly_as_if_never_stopped() {
    let task = pendulum_task();
    let device = Device::flex();
    let whole = tempfile::tempdir().unwrap();
    let mut uninterrupted = Trainer::create(&task, small(3), whole.path(), &device).unwrap();
    let expected = uninterrupted.run(false).unwrap();

    let killed = tempfile::tempdir().unwrap();
    let saved = {
        let mut first = Trainer::create(&task, small(3), killed.path(), &device).unwrap();
        first.run_until(2000, false).unwrap(); // checkpoints at 1000 and 2000
        let saved = (parameters(first.agent()), adam_moments(first.agent()), first.agent().n_updates);
        first.run_until(2750, false).unwrap(); // work lost to the "kill"
        saved
    };
    let mut resumed = Trainer::resume(&task, killed.path(), &device).unwrap();
    assert_eq!(resumed.steps(), 2000);
    assert_eq!(
        (parameters(resumed.agent()), adam_moments(resumed.agent()), resumed.agent().n_updates),
        saved,
        "the checkpoint round-trips networks, targets, Adam's state and the update counter"
    );
    let summary = resumed.run(false).unwrap();
    assert_eq!(parameters(resumed.agent()), parameters(uninterrupted.agent()));
    assert_eq!(summary.last_eval, expected.last_eval);
    assert_eq!(train_rows(killed.path()), train_rows(whole.path()), "the log has no rows from the lost stretch");
    assert!(killed.path().join("curves.png").exists() && killed.path().join("policy_3000.safetensors").exists());
    let events: Vec<_> = std::fs::read_dir(killed.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("events.out.tfevents"))
        .collect();
    assert_eq!(events.len(), 2, "one event file per session");
    for e in events {
        let scalars = mason_td3::tensorboard::read_scalars(&e.path()).unwrap();
        assert!(scalars.iter().any(|(_, tag, _)| tag == "rollout/ep_rew_mean"));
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
    }
    let report = mason_td3::evaluate(&mason_td3::load_policy(dir.path(), &device).unwrap(), &task, 1000, 1).unwrap();
    assert_eq!(Some(&report), trainer.evaluate_now().ok().as_ref());

    // A run directory is not overwritten, and damaged checkpoints are named.
    let err = Trainer::create(&task, small(4), dir.path(), &device).err().unwrap().to_string();
    assert!(err.contains("already holds a run"), "{err}");
    std::fs::write(dir.path().join("checkpoint.safetensors"), b"not a checkpoint").unwrap();
    let err = Trainer::resume(&task, dir.path(), &device).err().unwrap().to_string();
    assert!(err.contains("checkpoint.safetensors") && err.contains("safetensors"), "{err}");
}

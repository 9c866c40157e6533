//! A rollout and the gradient steps after it, as the trainer runs them: alternating (the agent
//! acts and stores at once) or overlapped (a copy of the policy acts beside the updates, its
//! transitions staged until both are done), and the update side's pending figures.

use std::time::Instant;

use mason_gym::VecEnv;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::run::progress::{FinishedEpisode, PendingBc, PendingLosses, Progress};
use crate::run::trainer::TimeSpent;
use crate::{Batch, BcLabels, ReplayBuffer, Td3, Td3Config, Td3Error, Warmup};

/// Where a rollout's actions come from and where its transitions go.
pub(super) trait Rollout {
    /// The policy's actions for `n` observations, flat.
    fn act(&mut self, observations: &[f32], n: usize) -> Vec<f32>;
    /// One transition; `label` is the expert's action where the run stores labels; `observed` is
    /// the observation the policy sees next (the reset's, at an episode's end).
    #[allow(clippy::too_many_arguments)]
    fn record(
        &mut self,
        observation: &[f32],
        action: &[f32],
        reward: f32,
        next: &[f32],
        terminated: bool,
        label: Option<&[f32]>,
        observed: &[f32],
    );
}

/// Alternating rollouts and updates: the agent acts, and each transition is stored at once.
pub(super) struct Alternating<'t> {
    pub(super) agent: &'t mut Td3,
    pub(super) buffer: &'t mut ReplayBuffer,
    pub(super) pool: &'t rayon::ThreadPool,
}

impl Rollout for Alternating<'_> {
    fn act(&mut self, observations: &[f32], n: usize) -> Vec<f32> {
        self.pool.install(|| self.agent.act(observations, n))
    }

    fn record(
        &mut self,
        observation: &[f32],
        action: &[f32],
        reward: f32,
        next: &[f32],
        terminated: bool,
        label: Option<&[f32]>,
        observed: &[f32],
    ) {
        self.buffer.add(observation, action, reward, next, terminated);
        if let Some(label) = label {
            self.buffer.label_last(Some(label));
        }
        self.agent.observe(observed);
    }
}

/// A transition held back until the gradient steps beside its rollout are done.
pub(super) struct Staged {
    pub(super) observation: Vec<f32>,
    pub(super) action: Vec<f32>,
    pub(super) reward: f32,
    pub(super) next: Vec<f32>,
    pub(super) terminated: bool,
    pub(super) label: Option<Vec<f32>>,
    pub(super) observed: Vec<f32>,
}

/// A rollout beside gradient steps: a copy of the policy acts, and transitions are staged.
pub(super) struct Overlapped<'t> {
    pub(super) actor: &'t Td3,
    pub(super) staged: &'t mut Vec<Staged>,
}

impl Rollout for Overlapped<'_> {
    fn act(&mut self, observations: &[f32], n: usize) -> Vec<f32> {
        self.actor.act(observations, n)
    }

    fn record(
        &mut self,
        observation: &[f32],
        action: &[f32],
        reward: f32,
        next: &[f32],
        terminated: bool,
        label: Option<&[f32]>,
        observed: &[f32],
    ) {
        self.staged.push(Staged {
            observation: observation.to_vec(),
            action: action.to_vec(),
            reward,
            next: next.to_vec(),
            terminated,
            label: label.map(<[f32]>::to_vec),
            observed: observed.to_vec(),
        });
    }
}

/// The parts of a trainer a rollout changes.
pub(super) struct Collector<'t> {
    pub(super) config: &'t Td3Config,
    pub(super) task: &'t str,
    pub(super) venv: &'t mut VecEnv,
    pub(super) obs: &'t mut Vec<Vec<f32>>,
    pub(super) progress: &'t mut Progress,
    pub(super) rng: &'t mut ChaCha8Rng,
    pub(super) spent: &'t mut TimeSpent,
}

impl Collector<'_> {
    pub(super) fn steps(&self) -> u64 {
        self.progress.num_timesteps
    }

    /// `train_freq` steps of every environment (fewer at `until`).
    pub(super) fn collect(&mut self, until: u64, rollout: &mut dyn Rollout) -> Result<(), Td3Error> {
        let (n, act_dim) = (self.config.n_envs, self.progress.act_dim);
        let noise = Normal::new(0.0f32, self.config.action_noise_sigma as f32).expect("σ validated");
        for _ in 0..self.config.train_freq {
            if self.steps() >= until {
                break;
            }
            let warming_up = self.steps() < self.config.learning_starts;
            let expert_acts = warming_up && self.config.warmup == Warmup::Expert;
            let labels = match self.config.bc_labels {
                BcLabels::None => false,
                BcLabels::Demonstrations => expert_acts,
                BcLabels::Visited => true,
            };
            let experts = if expert_acts || labels {
                let clock = Instant::now();
                let experts = self.expert_actions()?;
                self.spent.expert_s += clock.elapsed().as_secs_f64();
                Some(experts)
            } else {
                None
            };
            let mut actions: Vec<Vec<f32>> = if expert_acts {
                experts.clone().expect("asked for above")
            } else if warming_up {
                (0..n).map(|_| (0..act_dim).map(|_| self.rng.random_range(-1.0f32..=1.0)).collect()).collect()
            } else {
                let flat: Vec<f32> = self.obs.concat();
                let clock = Instant::now();
                let policy = rollout.act(&flat, n);
                self.spent.actor_s += clock.elapsed().as_secs_f64();
                policy.chunks(act_dim).map(<[f32]>::to_vec).collect()
            };
            // Demonstrations are the expert's own actions: noise of a few millimetres a step would keep
            // it from ever meeting its release condition (3 mm).
            if self.config.action_noise_sigma > 0.0 && !expert_acts {
                for a in actions.iter_mut().flatten() {
                    *a = (*a + noise.sample(self.rng)).clamp(-1.0, 1.0);
                }
            }
            let step = self.steps();
            let clock = Instant::now();
            let steps = self.venv.step(&actions).map_err(|e| Td3Error::env(self.task, step, e))?;
            self.spent.env_steps_s += clock.elapsed().as_secs_f64();
            self.progress.num_timesteps += n as u64;
            for (i, (s, action)) in steps.into_iter().zip(actions).enumerate() {
                if !s.step.reward.is_finite() || s.step.observation.iter().any(|v| !v.is_finite()) {
                    return Err(Td3Error::Diverged {
                        step,
                        what: format!("env {i} returned a non-finite reward or observation"),
                    });
                }
                let label = if labels { experts.as_ref().map(|e| &e[i][..]) } else { None };
                let observed = s.reset_observation.as_ref().unwrap_or(&s.step.observation);
                rollout.record(
                    &self.obs[i],
                    &action,
                    s.step.reward,
                    &s.step.observation,
                    s.step.terminated,
                    label,
                    observed,
                );
                self.progress.running_returns[i] += f64::from(s.step.reward);
                self.progress.running_actions[i].push(action);
                match s.reset_observation {
                    Some(first) => {
                        let length = self.progress.running_actions[i].len();
                        let error = s.step.info.get(mason_gym::info::FINAL_ERROR_M).copied();
                        let episode_return = self.progress.running_returns[i];
                        self.progress.recent.push_back(FinishedEpisode {
                            episode_return,
                            length,
                            final_error_m: error,
                        });
                        if self.progress.recent.len() > 100 {
                            self.progress.recent.pop_front();
                        }
                        self.progress.episodes += 1;
                        self.progress.running_returns[i] = 0.0;
                        self.progress.running_actions[i].clear();
                        self.obs[i] = first;
                    }
                    None => self.obs[i] = s.step.observation,
                }
            }
        }
        Ok(())
    }

    /// Every environment's expert action for its current state.
    pub(super) fn expert_actions(&mut self) -> Result<Vec<Vec<f32>>, Td3Error> {
        let step = self.steps();
        let experts = self.venv.expert_actions().map_err(|e| Td3Error::env(self.task, step, e))?;
        experts
            .into_iter()
            .map(|e| {
                e.ok_or_else(|| {
                    Td3Error::Config(format!(
                        "task `{}` has no expert action: `warmup = \"expert\"` and `bc_labels` need one",
                        self.task
                    ))
                })
            })
            .collect()
    }
}

/// The update side of the trainer: what the gradient steps add to the log's pending figures,
/// and their time.
pub(super) struct Learner {
    pub(super) pending_losses: PendingLosses,
    pub(super) pending_bc: PendingBc,
    pub(super) spent: TimeSpent,
}

impl Learner {
    /// The `gradient_steps` due after a rollout, at environment step `step`, each on the pool
    /// `pool()` gives as it starts, with whether a rollout runs beside it.
    pub(super) fn train<'p>(
        &mut self,
        agent: &mut Td3,
        buffer: &ReplayBuffer,
        rng: &mut ChaCha8Rng,
        config: &Td3Config,
        step: u64,
        pool: impl Fn() -> (&'p rayon::ThreadPool, bool),
    ) -> Result<(), Td3Error> {
        let lr = config.learning_rate_at(step);
        let mut batch = Batch::default();
        for _ in 0..config.gradient_steps {
            let (pool, beside_rollout) = pool();
            let clock = Instant::now();
            let (losses, sampled) = pool.install(|| {
                buffer.sample(config.batch_size, rng, &mut batch);
                let sampled = Instant::now();
                (agent.train_step(&batch, rng, lr), sampled)
            });
            self.spent.sampling_s += (sampled - clock).as_secs_f64();
            self.spent.update_s += sampled.elapsed().as_secs_f64();
            if beside_rollout {
                self.spent.overlapped_s += clock.elapsed().as_secs_f64();
            }
            if !losses.critic.is_finite() || losses.actor.is_some_and(|a| !a.is_finite()) {
                return Err(Td3Error::Diverged {
                    step,
                    what: format!("gradient step {}: losses {losses:?}", agent.n_updates),
                });
            }
            let p = &mut self.pending_losses;
            p.critic_sum += f64::from(losses.critic);
            p.critic_count += 1;
            if let Some(a) = losses.actor {
                p.actor_sum += f64::from(a);
                p.actor_count += 1;
            }
            if let Some((term, share)) = losses.bc {
                let b = &mut self.pending_bc;
                b.term_sum += f64::from(term);
                b.share_sum += f64::from(share);
                b.count += 1;
            }
        }
        Ok(())
    }
}

/// The rollouts' random stream of `overlap_rollouts`: the run's seed, stream 1.
pub(super) fn acting_rng(seed: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(1);
    rng
}

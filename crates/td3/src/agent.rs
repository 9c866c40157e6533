//! The TD3 update, step for step as stable-baselines3's `TD3.train`:
//!
//! 1. target actions `clip(μ'(s') + clip(N(0, σ̃), ±c), ±1)`; target `y = r + γ(1 − d)·minᵢ Q'ᵢ(s', a')`;
//! 2. critic loss `Σᵢ mean((Qᵢ(s, a) − y)²)`, one Adam step over every critic;
//! 3. every `policy_delay` gradient steps (counted across calls): actor loss `−mean(Q₁(s, μ(s)))`,
//!    one Adam step, then Polyak updates of the critics' and the actor's targets.
//!
//! With behaviour cloning (`bc_weight` > 0, Nair et al. 2018) the actor loss is
//! `−q_weight · mean Q₁(s, μ(s)) + bc_weight · (1/n) Σ wᵢ ‖μ(sᵢ) − aᴱᵢ‖²` (or `Σ |μ(sᵢ) − aᴱᵢ|`
//! with `bc_distance = "absolute"`),
//! where `wᵢ` is 1 for a labelled transition whose expert action the critic rates above the
//! policy's (`Q₁(s, aᴱ) > Q₁(s, μ(s))`, the Q filter, when on) and 0 otherwise. With observation
//! normalisation the networks see [`ObservationNormalizer::normalize`]d observations.
//!
//! The targets are computed without autodiff, the critics are separate graphs (run in parallel),
//! and the actor loss treats the critic as a constant, so each backward pass records only what it
//! differentiates.

use burn::optim::{AdamConfig, AdamState, AdaptiveMomentumState, Optimizer};
use burn::tensor::{Device, Tensor};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use crate::fused;
use crate::nets::{Ensemble, tensor_from, tensor_to_vec};
use crate::{NetworkInputs, ObservationNormalizer, Td3Config};

/// Gradient steps between flushes of Adam's subnormal moments ([`Adam::flush_subnormal_moments`]):
/// a moment needs thousands of steps to decay into the subnormal range, and a flush costs about
/// one step's elementwise work.
pub const FLUSH_SUBNORMALS_EVERY: u64 = 1000;

/// A minibatch in row-major host arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Batch {
    /// Transitions in the batch.
    pub len: usize,
    /// `[len, obs]` observations.
    pub observations: Vec<f32>,
    /// `[len, act]` actions in `[-1, 1]`.
    pub actions: Vec<f32>,
    /// `[len]` rewards.
    pub rewards: Vec<f32>,
    /// `[len, obs]` next observations (the terminal one where an episode ended).
    pub next_observations: Vec<f32>,
    /// `[len]` 1 where the episode terminated (not where it was truncated).
    pub dones: Vec<f32>,
    /// `[len, act]` the expert's action at each observation, from a buffer with labels (else empty).
    pub expert_actions: Vec<f32>,
    /// `[len]` 1 where the transition has an expert label (empty without labels).
    pub expert_mask: Vec<f32>,
}

impl Batch {
    /// `len` transitions of values uniform in [−1, 1], none terminated: input for benchmarks.
    pub fn random(len: usize, obs: usize, act: usize, rng: &mut impl Rng) -> Self {
        let mut values = |k: usize| (0..k).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<_>>();
        Self {
            len,
            observations: values(len * obs),
            actions: values(len * act),
            rewards: values(len),
            next_observations: values(len * obs),
            dones: vec![0.0; len],
            expert_actions: Vec::new(),
            expert_mask: Vec::new(),
        }
    }
}

/// Losses of one gradient step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepLosses {
    /// The summed critic loss.
    pub critic: f32,
    /// The actor loss, on the steps that updated the actor.
    pub actor: Option<f32>,
    /// On those steps with behaviour cloning: the cloning term `(1/n) Σ wᵢ ‖μ(sᵢ) − aᴱᵢ‖²` and the
    /// share of the batch it applied to (labelled and, with the Q filter, passing it).
    pub bc: Option<(f32, f32)>,
}

/// The behaviour-cloning settings of an agent ([`Td3Config`]'s `bc_*` and `q_weight`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BehaviourCloning {
    /// Weight of the cloning term.
    pub weight: f32,
    /// Weight of the normalised critic term.
    pub q_weight: f32,
    /// Whether the Q filter applies.
    pub q_filter: bool,
    /// The distance between the policy's and the expert's actions.
    pub distance: crate::BcDistance,
}

/// Adam over a list of tensors, with its state kept where a checkpoint can reach it.
#[derive(Clone)]
pub struct Adam {
    adam: burn::optim::Adam,
    /// β₁, β₂ and ε, for the fused step.
    betas: (f32, f32),
    epsilon: f32,
    /// Per parameter: Adam's step count and moments (None before the first step).
    pub states: Vec<Option<AdamState<3>>>,
}

impl Adam {
    fn new(config: &Td3Config, params: usize) -> Self {
        let adam = AdamConfig::new()
            .with_beta_1(config.adam_betas.0)
            .with_beta_2(config.adam_betas.1)
            .with_epsilon(config.adam_eps)
            .build();
        Self { adam, betas: config.adam_betas, epsilon: config.adam_eps, states: vec![None; params] }
    }

    /// One step of every parameter: in one pass over each on the CPU ([`fused::adam`], burn's
    /// arithmetic), burn's `Adam` elsewhere.
    fn step(&mut self, lr: f64, params: &mut Vec<Tensor<3>>, grads: Vec<Tensor<3>>) {
        // Taking the tensors out lets both update them in place.
        let old = std::mem::take(params);
        for ((p, g), slot) in old.into_iter().zip(grads).zip(&mut self.states) {
            let state = slot.take();
            let fusable = fused::applies(&p)
                && fused::applies(&g)
                && state.as_ref().is_none_or(|s| {
                    let m = &s.momentum;
                    fused::applies(&m.moment_1) && fused::applies(&m.moment_2) && m.max_moment_2.is_none()
                });
            let next = if fusable {
                let time = state.as_ref().map_or(0, |s| s.momentum.time) + 1;
                let moments = state.map(|s| (s.momentum.moment_1, s.momentum.moment_2));
                let step = fused::AdamStep::new(self.betas.0, self.betas.1, self.epsilon, time, lr);
                let (updated, m, v) = fused::adam(p, &g, moments, step);
                params.push(updated);
                AdamState::new(AdaptiveMomentumState::new(time, m, v))
            } else {
                let (updated, next) = self.adam.step(lr, p, g, state);
                params.push(updated);
                next.expect("Adam keeps a state")
            };
            *slot = Some(next);
        }
    }

    /// Sets Adam's moments below the smallest normal `f32` to zero. A unit whose gradient stops
    /// (a ReLU that no input opens) keeps moments that decay into the subnormal range and stay
    /// there: `0.9 · 2⁻¹⁴⁹` rounds back to `2⁻¹⁴⁹`. Arithmetic on subnormals is many times
    /// slower on many x86 CPUs without flush-to-zero, which Rust leaves off (Intel's; the AMD
    /// EPYC here runs it at full speed, `mason bench td3`), and a third of a critic's second
    /// layer held them after 500k steps. At zero they contribute what they did (their
    /// update `m̂ / (√v̂ + ε)` was below 10⁻³⁰) and stay zero until a gradient returns.
    pub fn flush_subnormal_moments(&mut self) {
        let flush = |t: &Tensor<3>| {
            let subnormal = t.clone().abs().lower_elem(f32::MIN_POSITIVE);
            t.clone().mask_fill(subnormal, 0.0)
        };
        for state in self.states.iter_mut().flatten() {
            let momentum = &mut state.momentum;
            momentum.moment_1 = flush(&momentum.moment_1);
            momentum.moment_2 = flush(&momentum.moment_2);
        }
    }

    /// Adam's state as `(step count, first moments, second moments)` of every parameter.
    pub fn export(&self) -> Vec<Option<(usize, Tensor<3>, Tensor<3>)>> {
        self.states
            .iter()
            .map(|s| s.as_ref().map(|s| (s.momentum.time, s.momentum.moment_1.clone(), s.momentum.moment_2.clone())))
            .collect()
    }

    /// Restores what [`Self::export`] gave.
    pub fn import(&mut self, states: Vec<Option<(usize, Tensor<3>, Tensor<3>)>>) {
        self.states = states
            .into_iter()
            .map(|s| s.map(|(time, m, v)| AdamState::new(AdaptiveMomentumState::new(time, m, v))))
            .collect();
    }
}

/// Actor, critics, their targets and optimisers.
#[derive(Clone)]
pub struct Td3 {
    /// The policy `μ(s) ∈ [-1, 1]^act`.
    pub actor: Ensemble,
    /// The policy's slowly following copy.
    pub actor_target: Ensemble,
    /// The critics `Qᵢ(s, a)`, one ensemble.
    pub critic: Ensemble,
    /// The critics' slowly following copies.
    pub critic_target: Ensemble,
    /// The actor's optimiser.
    pub actor_optimizer: Adam,
    /// One optimiser over every critic, as SB3.
    pub critic_optimizer: Adam,
    /// Gradient steps so far (drives the policy delay across calls).
    pub n_updates: u64,
    /// What the networks take: the observation and any offsets within it.
    pub inputs: NetworkInputs,
    /// The statistics of the networks' inputs, when they see them normalised.
    pub normalizer: Option<ObservationNormalizer>,
    /// Behaviour cloning in the actor loss, when on.
    pub behaviour_cloning: Option<BehaviourCloning>,
    /// Loaded from a policy file: the actor alone, the critics untrained placeholders.
    pub actor_only: bool,
    gamma: f64,
    tau: f64,
    policy_delay: u64,
    target_noise: Option<(Normal<f32>, f32)>,
    device: Device,
}

impl Td3 {
    /// Fresh networks for the given dimensions; targets start as copies.
    pub fn new(obs_dim: usize, act_dim: usize, config: &Td3Config, rng: &mut impl Rng, device: &Device) -> Self {
        Self::with_inputs(NetworkInputs::plain(obs_dim), act_dim, config, rng, device)
    }

    /// Fresh networks taking `inputs`; targets start as copies.
    pub fn with_inputs(
        inputs: NetworkInputs,
        act_dim: usize,
        config: &Td3Config,
        rng: &mut impl Rng,
        device: &Device,
    ) -> Self {
        let input_dim = inputs.dim();
        let sizes = |input: usize, output: usize| -> Vec<usize> {
            std::iter::once(input).chain(config.hidden.iter().copied()).chain(std::iter::once(output)).collect()
        };
        let (actor, critic) = match inputs.set.as_ref().map(crate::SetInputs::encoder) {
            None => (
                Ensemble::new(1, &sizes(input_dim, act_dim), true, rng, device),
                Ensemble::new(config.n_critics, &sizes(input_dim + act_dim, 1), false, rng, device),
            ),
            Some(set) => {
                // The layers after the encoder take its sum and the input past the set.
                let after = input_dim - set.input_dim() + set.output_dim();
                let actor = Ensemble::with_set(1, set.clone(), &sizes(after, act_dim), true, rng, device);
                let critic = Ensemble::with_set(config.n_critics, set, &sizes(after + act_dim, 1), false, rng, device);
                (actor, critic)
            }
        };
        let actor = actor.with_precision(config.matmul_precision);
        let critic = critic.with_precision(config.matmul_precision);
        let target_noise = (config.target_policy_noise > 0.0).then(|| {
            (Normal::new(0.0, config.target_policy_noise as f32).expect("σ validated"), config.target_noise_clip as f32)
        });
        Self {
            actor_optimizer: Adam::new(config, actor.params.len()),
            critic_optimizer: Adam::new(config, critic.params.len()),
            actor_target: actor.clone(),
            critic_target: critic.clone(),
            actor,
            critic,
            n_updates: 0,
            inputs,
            normalizer: config.normalize_observations.then(|| ObservationNormalizer::new(input_dim)),
            behaviour_cloning: (config.bc_weight > 0.0).then_some(BehaviourCloning {
                weight: config.bc_weight as f32,
                q_weight: config.q_weight as f32,
                q_filter: config.bc_q_filter,
                distance: config.bc_distance,
            }),
            actor_only: false,
            gamma: config.gamma,
            tau: config.tau,
            policy_delay: config.policy_delay,
            target_noise,
            device: device.clone(),
        }
    }

    /// Observation and action dimensions.
    pub fn dims(&self) -> (usize, usize) {
        (self.inputs.observation_dim, *self.actor.sizes.last().expect("an actor has layers"))
    }

    /// An error unless the agent takes `obs_dim` observations and gives `act_dim` actions, as
    /// `task` has.
    pub fn check_fits(&self, task: &str, obs_dim: usize, act_dim: usize) -> Result<(), crate::Td3Error> {
        let (obs, act) = self.dims();
        if (obs, act) == (obs_dim, act_dim) {
            return Ok(());
        }
        Err(crate::Td3Error::Mismatch(format!(
            "the policy takes {obs} observations and gives {act} actions; task `{task}` has {obs_dim} and {act_dim}: \
             was it trained on another task?"
        )))
    }

    /// The device the networks live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The deterministic policy for `n` observations (row-major `[n, obs]`).
    pub fn act(&self, observations: &[f32], n: usize) -> Vec<f32> {
        let x = tensor_from(self.network_input(observations), [1, n, self.inputs.dim()], &self.device);
        crate::nets::tensor_to_vec(&self.actor.apply(x)).1
    }

    /// The first critic's value `Q₁(s, a)` of one observation and action.
    pub fn q_value(&self, observation: &[f32], action: &[f32]) -> f32 {
        let (obs_dim, act_dim) = (self.inputs.dim(), self.dims().1);
        let obs = tensor_from(self.network_input(observation), [1, 1, obs_dim], &self.device);
        let act = tensor_from(action.to_vec(), [1, 1, act_dim], &self.device);
        let q1 = Ensemble::member(&self.critic.params, 0);
        tensor_to_vec(&self.critic.forward(&q1, Tensor::cat(vec![obs, act], 2))).1[0]
    }

    /// The discount of the returns the critics estimate.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// Observations as the networks see them: with their offsets ([`NetworkInputs`]), normalised
    /// when the agent normalises.
    /// A set encoder's inputs are not normalised: a slot's statistics would depend on its place,
    /// and the encoder must read every slot alike (its values are poses and log-scale offsets).
    pub fn network_input(&self, observations: &[f32]) -> Vec<f32> {
        let inputs = self.inputs.extend(observations);
        match &self.normalizer {
            Some(n) => n.normalize_from(&inputs, self.inputs.set_dim()),
            None => inputs,
        }
    }

    /// Counts one observation in the normalisation statistics, when the agent normalises.
    pub fn observe(&mut self, observation: &[f32]) {
        if let Some(normalizer) = &mut self.normalizer {
            normalizer.update(&self.inputs.extend(observation));
        }
    }

    /// One gradient step on `batch`, drawing the target smoothing noise from `rng`.
    pub fn train_step(&mut self, batch: &Batch, rng: &mut impl Rng, lr: f64) -> StepLosses {
        let (obs_dim, act_dim) = (self.inputs.dim(), self.dims().1);
        let n = batch.len;
        let d = &self.device;
        let obs = tensor_from(self.network_input(&batch.observations), [1, n, obs_dim], d);
        let actions = tensor_from(batch.actions.clone(), [1, n, act_dim], d);
        let next_obs = tensor_from(self.network_input(&batch.next_observations), [1, n, obs_dim], d);
        let rewards = tensor_from(batch.rewards.clone(), [1, n, 1], d);
        let not_done = tensor_from(batch.dones.iter().map(|x| 1.0 - x).collect(), [1, n, 1], d);

        // Target: no graph at all.
        let mut next_actions = self.actor_target.apply(next_obs.clone());
        if let Some((normal, clip)) = &self.target_noise {
            let noise: Vec<f32> = (0..n * act_dim).map(|_| normal.sample(rng).clamp(-clip, *clip)).collect();
            next_actions = (next_actions + tensor_from(noise, [1, n, act_dim], d)).clamp(-1.0, 1.0);
        }
        let next_q = self.critic_target.apply(Tensor::cat(vec![next_obs, next_actions], 2)).min_dim(0);
        let target = rewards + not_done.mul(next_q).mul_scalar(self.gamma);

        // Critics: Σᵢ mean((Qᵢ − y)²). Each critic's gradient depends on its own term only, so the
        // critics run as separate graphs, in parallel where there are threads for it.
        let input = Tensor::cat(vec![obs.clone(), actions], 2);
        let (critic, critic_params) = (&self.critic, &self.critic.params);
        let member = |i: usize| -> (f32, Vec<Tensor<3>>) {
            let leaves: Vec<Tensor<3>> =
                Ensemble::member(critic_params, i).into_iter().map(|p| p.autodiff().require_grad()).collect();
            let q = critic.forward(&leaves, input.clone().autodiff());
            let loss = (q - target.clone().autodiff()).square().sum().div_scalar(n as f64);
            let value = loss.clone().into_scalar::<f32>();
            let grads = loss.backward();
            (value, leaves.iter().map(|l| l.grad(&grads).expect("every critic parameter has a gradient")).collect())
        };
        let members: Vec<(f32, Vec<Tensor<3>>)> = (0..self.critic.members).into_par_iter().map(member).collect();
        let critic_value = members.iter().map(|m| m.0).sum();
        let grads = (0..critic_params.len())
            .map(|j| Tensor::cat(members.iter().map(|m| m.1[j].clone()).collect(), 0))
            .collect();
        self.critic_optimizer.step(lr, &mut self.critic.params, grads);
        self.n_updates += 1;
        if self.n_updates.is_multiple_of(FLUSH_SUBNORMALS_EVERY) {
            self.critic_optimizer.flush_subnormal_moments();
            self.actor_optimizer.flush_subnormal_moments();
        }

        let (mut actor_value, mut bc_value) = (None, None);
        if self.n_updates.is_multiple_of(self.policy_delay) {
            let cloning = self
                .behaviour_cloning
                .filter(|_| batch.expert_mask.len() == n)
                .map(|bc| (bc, self.cloning_weights(&obs, batch, bc)));
            let leaves: Vec<Tensor<3>> =
                self.actor.params.iter().map(|p| p.clone().autodiff().require_grad()).collect();
            let obs = obs.autodiff();
            let policy_actions = self.actor.forward(&leaves, obs.clone());
            let q1: Vec<Tensor<3>> =
                Ensemble::member(&self.critic.params, 0).into_iter().map(|p| p.autodiff()).collect();
            let q = self.critic.forward(&q1, Tensor::cat(vec![obs, policy_actions.clone()], 2));
            let actor_loss = match cloning {
                None => q.mean().neg(),
                Some((bc, weights)) => {
                    let share = weights.iter().sum::<f32>() / n as f32;
                    let expert = tensor_from(batch.expert_actions.clone(), [1, n, act_dim], d).autodiff();
                    let w = tensor_from(weights, [1, n, 1], d).autodiff();
                    let gap = policy_actions - expert;
                    let gap = match bc.distance {
                        crate::BcDistance::Squared => gap.square(),
                        crate::BcDistance::Absolute => gap.abs(),
                    };
                    let cloned = gap.sum_dim(2).mul(w).sum().div_scalar(n as f64);
                    bc_value = Some((cloned.clone().into_scalar::<f32>(), share));
                    q.mean().mul_scalar(-bc.q_weight) + cloned.mul_scalar(bc.weight)
                }
            };
            actor_value = Some(actor_loss.clone().into_scalar::<f32>());
            let grads = actor_loss.backward();
            let grads = leaves.iter().map(|l| l.grad(&grads).expect("every actor parameter has a gradient")).collect();
            // The leaves share the parameters' buffers: dropped, they let Adam write in place.
            drop(leaves);
            self.actor_optimizer.step(lr, &mut self.actor.params, grads);
            self.critic_target.polyak_towards(&self.critic, self.tau);
            self.actor_target.polyak_towards(&self.actor, self.tau);
        }
        StepLosses { critic: critic_value, actor: actor_value, bc: bc_value }
    }

    /// Each transition's cloning weight: its label flag, times the Q filter's verdict when that is
    /// on. No graph.
    fn cloning_weights(&self, obs: &Tensor<3>, batch: &Batch, bc: BehaviourCloning) -> Vec<f32> {
        let mut weights = batch.expert_mask.clone();
        if bc.q_filter {
            let (n, act_dim) = (batch.len, self.dims().1);
            let q1 = Ensemble::member(&self.critic.params, 0);
            let q_of = |actions: Tensor<3>| {
                tensor_to_vec(&self.critic.forward(&q1, Tensor::cat(vec![obs.clone(), actions], 2))).1
            };
            let q_policy = q_of(self.actor.apply(obs.clone()));
            let q_expert = q_of(tensor_from(batch.expert_actions.clone(), [1, n, act_dim], &self.device));
            for ((w, qe), qp) in weights.iter_mut().zip(q_expert).zip(&q_policy) {
                if qe <= *qp {
                    *w = 0.0;
                }
            }
        }
        weights
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn flushing_zeroes_the_subnormal_moments_and_keeps_every_other_bit() {
        let device = Device::flex();
        let mut adam = Adam::new(&Td3Config::default(), 1);
        let tiny = f32::from_bits(1); // 2⁻¹⁴⁹, the smallest subnormal
        let m = [0.5, -tiny, 1e-39, f32::MIN_POSITIVE, -2.0e-38, 0.0];
        let v = [tiny, 3e-40, 1e-30, 0.25, f32::MIN_POSITIVE * 0.5, 7.0];
        adam.import(vec![Some((
            9,
            tensor_from(m.to_vec(), [1, 2, 3], &device),
            tensor_from(v.to_vec(), [1, 2, 3], &device),
        ))]);
        adam.flush_subnormal_moments();
        let (time, m, v) = adam.export().pop().flatten().unwrap();
        assert_eq!(time, 9);
        let bits = |t: &Tensor<3>| tensor_to_vec(t).1.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let want = |values: [f32; 6]| values.map(f32::to_bits).to_vec();
        assert_eq!(bits(&m), want([0.5, 0.0, 0.0, f32::MIN_POSITIVE, -2.0e-38, 0.0]));
        assert_eq!(bits(&v), want([0.0, 0.0, 1e-30, 0.25, 0.0, 7.0]));
        // And a moment left at 2⁻¹⁴⁹ indeed stays there under β₁ = 0.9: it does not decay away.
        assert_eq!(tiny * 0.9, tiny);
    }

    #[test]
    fn the_update_flushes_every_thousand_steps() {
        let device = Device::flex();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let config = Td3Config { hidden: vec![4], ..Td3Config::default() };
        let mut agent = Td3::new(2, 1, &config, &mut rng, &device);
        // The second observation is always 0: the critics' weights from it get no gradient, so
        // moments planted there stay subnormal until a flush.
        let mut batch = Batch::random(8, 2, 1, &mut rng);
        for o in batch.observations.iter_mut().chain(&mut batch.next_observations).skip(1).step_by(2) {
            *o = 0.0;
        }
        let subnormals = |agent: &Td3| {
            agent
                .critic_optimizer
                .export()
                .into_iter()
                .flatten()
                .flat_map(|(_, m, _)| tensor_to_vec(&m).1)
                .filter(|x| x.is_subnormal())
                .count()
        };
        for _ in 0..FLUSH_SUBNORMALS_EVERY - 2 {
            agent.train_step(&batch, &mut rng, 1e-4);
        }
        let mut states = agent.critic_optimizer.export();
        let (t, m, v) = states[0].take().unwrap();
        let planted = m.clone().mul_scalar(0.0).add_scalar(1e-40);
        states[0] = Some((t, planted, v));
        agent.critic_optimizer.import(states);
        agent.train_step(&batch, &mut rng, 1e-4);
        // Two critics × 4 hidden units weigh the zero input (units no input opens add their own).
        assert!(subnormals(&agent) >= 8, "the step before the thousandth keeps them");
        agent.train_step(&batch, &mut rng, 1e-4);
        assert_eq!(agent.n_updates, FLUSH_SUBNORMALS_EVERY);
        assert_eq!(subnormals(&agent), 0, "the thousandth step flushed them");
    }
}

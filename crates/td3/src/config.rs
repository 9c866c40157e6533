//! Training settings. The defaults are the seed's (design §6) on top of stable-baselines3's TD3
//! defaults; `assets/td3/*.toml` hold the presets in the form `mason train --config` reads.

use serde::{Deserialize, Serialize};

use crate::Td3Error;

/// Everything a run needs besides the task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Config {
    /// Environment steps (transitions) to train for.
    pub total_steps: u64,
    /// Seed of every random draw of the run (networks, exploration, sampling, episodes).
    pub seed: u64,
    /// The structures training episodes are drawn from: episode seeds wrap at this many (the
    /// source paper's 10,000, design §3), or `"unbounded"` (every episode a new one). Evaluation
    /// always runs on the unseen ones. Default 10000.
    pub train_structures: TrainStructures,
    /// Environments stepped together (SB3's `n_envs`).
    pub n_envs: usize,
    /// Worker threads stepping them.
    pub env_threads: usize,
    /// Discount.
    pub gamma: f64,
    /// Replay buffer capacity in transitions.
    pub buffer_size: usize,
    /// Uniformly random actions before this many steps; no training until past it.
    pub learning_starts: u64,
    /// Transitions per gradient step.
    pub batch_size: usize,
    /// Vectorised environment steps per rollout (SB3's `train_freq` in steps).
    pub train_freq: usize,
    /// Gradient steps after each rollout.
    pub gradient_steps: usize,
    /// Hidden layer widths of the actor and of each critic.
    pub hidden: Vec<usize>,
    /// Number of critics (2 for TD3, 1 for DDPG); the target uses their minimum.
    pub n_critics: usize,
    /// Gaussian exploration noise σ in the scaled `[-1, 1]` action space.
    pub action_noise_sigma: f64,
    /// Adam's learning rate at the start.
    pub learning_rate: f64,
    /// Factor applied to the learning rate every `lr_decay_every` steps.
    pub lr_decay_factor: f64,
    /// Steps between learning-rate decays.
    pub lr_decay_every: u64,
    /// Gradient steps per actor (and target) update.
    pub policy_delay: u64,
    /// σ of the target policy smoothing noise.
    pub target_policy_noise: f64,
    /// The smoothing noise is clipped to ±this.
    pub target_noise_clip: f64,
    /// Polyak coefficient of the target networks.
    pub tau: f64,
    /// Adam's ε (PyTorch's default; burn's own default is 1e-5).
    pub adam_eps: f32,
    /// Adam's β₁ and β₂.
    pub adam_betas: (f32, f32),
    /// Steps between evaluations on the task's unseen structures (0: never).
    pub eval_every: u64,
    /// Evaluation episodes (structures).
    pub eval_episodes: usize,
    /// Steps between checkpoints (0: only at the end).
    pub checkpoint_every: u64,
    /// Whether checkpoints include the replay buffer (needed to resume exactly).
    pub save_replay_buffer: bool,
    /// Threads for the network arithmetic (0: all cores). It changes the speed only: the gradient
    /// steps are the same bit for bit on any number of threads.
    pub train_threads: usize,
    /// Collect each rollout while the gradient steps of the one before run beside it; SB3, and
    /// the default, alternate the two. The rollout runs on its own thread (and `env_threads`);
    /// the gradient steps leave it one of the `train_threads` while it runs and take them all
    /// after, so `train_threads = 2` keeps two cores busy throughout.
    /// What it changes: a rollout acts with the policy and observation statistics from before
    /// those gradient steps (one round staler), the gradient steps do not yet sample the rollout
    /// being collected, and exploration noise and minibatches draw from two random streams.
    /// Default false.
    pub overlap_rollouts: bool,
    /// Precision of the networks' batch products: `f32`, or `bf16` (operands rounded to bf16, sums
    /// in f32; [`crate::bf16`]), which needs a CPU with AVX512-BF16 and burn's CPU backend.
    /// Parameters, optimiser and everything else stay f32. Default `f32`.
    pub matmul_precision: MatmulPrecision,
    /// How the first `learning_starts` steps act: `uniform` random actions (SB3), or the task's
    /// `expert` (its scripted controller, [`mason_gym::Env::expert_action`], without exploration
    /// noise), which fills the buffer with demonstrations. Default `uniform`.
    pub warmup: Warmup,
    /// Which stored transitions carry the expert's action as a behaviour-cloning label: `none`,
    /// `demonstrations` (the expert warm-up's), or `visited` (every state the run visits, as
    /// DAgger labels them). Default `none`.
    pub bc_labels: BcLabels,
    /// Weight of the behaviour-cloning term `mean ‖μ(s) − a_expert‖²` (over the labelled
    /// transitions of a batch) in the actor loss. Default 0: TD3's actor loss, untouched.
    pub bc_weight: f64,
    /// With `bc_weight` > 0: clone the expert only where the critic rates its action above the
    /// policy's, `Q₁(s, a_expert) > Q₁(s, μ(s))` (Nair et al. 2018's Q filter). Default false: with
    /// a critic still learning it removed all but 1–3 % of the labels (docs/td3/placement.md).
    pub bc_q_filter: bool,
    /// The cloning term's distance: `squared`, `‖μ(s) − a_expert‖²` (Nair et al.), or `absolute`,
    /// `Σ |μ(s) − a_expert|`, whose pull does not fade as the error shrinks: a small action
    /// missed near the target, where a placement is decided, counts as much as a large one far
    /// away (the L1 loss of Zhao et al. 2023's ACT, for the same reason). Default squared.
    pub bc_distance: BcDistance,
    /// With `bc_weight` > 0, the weight of the critic's term: actor loss
    /// `−q_weight · mean Q₁(s, μ(s)) + bc_weight · BC` (Nair et al.'s λ₁, λ₂). 0: pure imitation.
    /// Default 1.
    pub q_weight: f64,
    /// Feed the networks observations normalised by the running mean and standard deviation of
    /// every observation the run collected, clipped to ±5 σ; the statistics travel with the policy.
    /// Default false (SB3's TD3 does not normalise).
    pub normalize_observations: bool,
    /// Give the networks, besides the observation, the offsets between the points the task names
    /// (the held part, the TCP and the nearest parts, each from the target) on a log scale:
    /// `sign(d) · ln(1 + |d| / 1 mm)` per axis ([`crate::NetworkInputs`]). Default false.
    pub relative_inputs: bool,
    /// Widths of a set encoder's layers (Deep Sets, [`crate::SetEncoder`]) reading the task's
    /// observation set (the placed parts, `place-structure`) in any number and order, each slot
    /// with its offsets from the task's points (with `relative_inputs`). Empty: the networks take
    /// the slots flat, in the task's order (nearest first). Default empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub set_encoder: Vec<usize>,
    /// With `set_encoder`: the radius (m) around the target past which a placed part no longer
    /// reaches the encoder, its weight in the sum falling to 0 by a cosine on the way
    /// ([`crate::cutoff_weight`]). Default none: every part counts alike.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub set_cutoff_m: Option<f64>,
    /// Mean evaluation error (m) whose first attainment the run records: steps and wall-clock
    /// time (`mason train --target-error-mm`). Default: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_error_m: Option<f64>,
}

/// How many structures training draws from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TrainStructures {
    /// Episode seeds taken modulo this many: a fixed training set.
    Count(u64),
    /// Written `"unbounded"`: seeds never repeat.
    Named(Unbounded),
}

/// The one name [`TrainStructures::Named`] takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Unbounded {
    /// No wrap.
    Unbounded,
}

impl TrainStructures {
    /// The number of training structures, `None` when unbounded.
    pub fn count(self) -> Option<u64> {
        match self {
            Self::Count(n) => Some(n),
            Self::Named(Unbounded::Unbounded) => None,
        }
    }
}

impl Default for TrainStructures {
    fn default() -> Self {
        Self::Count(10_000)
    }
}

/// How the warm-up before `learning_starts` acts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Warmup {
    /// Uniformly random actions in `[-1, 1]` (SB3).
    #[default]
    Uniform,
    /// The task's expert, without exploration noise: demonstrations.
    Expert,
}

/// Which transitions carry behaviour-cloning labels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BcLabels {
    /// None: no behaviour cloning.
    #[default]
    None,
    /// The expert warm-up's transitions.
    Demonstrations,
    /// Every transition: the expert's action at each state the run visits (DAgger's labels).
    Visited,
}

/// The precision of the networks' matrix products.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MatmulPrecision {
    /// f32 throughout.
    #[default]
    F32,
    /// bf16 operands with f32 sums, for products of at least [`crate::bf16::MIN_DIM`] along each
    /// dimension.
    Bf16,
}

/// The distance between the policy's action and the expert's in the cloning term.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BcDistance {
    /// `‖μ(s) − a_expert‖²`.
    #[default]
    Squared,
    /// `Σ |μ(s) − a_expert|`.
    Absolute,
}

impl Default for Td3Config {
    fn default() -> Self {
        Self {
            total_steps: 1_000_000,
            seed: 0,
            train_structures: TrainStructures::default(),
            n_envs: 1,
            env_threads: 1,
            gamma: 0.99,
            buffer_size: 500_000,
            learning_starts: 4096,
            batch_size: 256,
            train_freq: 1024,
            gradient_steps: 100,
            hidden: vec![400, 300],
            n_critics: 2,
            action_noise_sigma: 0.01,
            learning_rate: 1e-4,
            lr_decay_factor: 1.0 / 10f64.sqrt(),
            lr_decay_every: 5_000_000,
            policy_delay: 2,
            target_policy_noise: 0.2,
            target_noise_clip: 0.5,
            tau: 0.005,
            adam_eps: 1e-8,
            adam_betas: (0.9, 0.999),
            eval_every: 100_000,
            eval_episodes: 100,
            checkpoint_every: 100_000,
            save_replay_buffer: true,
            train_threads: 1,
            overlap_rollouts: false,
            matmul_precision: MatmulPrecision::F32,
            warmup: Warmup::Uniform,
            bc_labels: BcLabels::None,
            bc_weight: 0.0,
            bc_q_filter: false,
            bc_distance: BcDistance::Squared,
            q_weight: 1.0,
            normalize_observations: false,
            relative_inputs: false,
            set_encoder: Vec::new(),
            set_cutoff_m: None,
            target_error_m: None,
        }
    }
}

impl Td3Config {
    /// The source paper's settings (design §6), `--preset paper`.
    pub fn paper() -> Self {
        Self::default()
    }

    /// DDPG as SB3 runs it: one critic, no target smoothing, actor updated every step.
    pub fn ddpg() -> Self {
        Self { n_critics: 1, policy_delay: 1, target_policy_noise: 0.0, target_noise_clip: 0.0, ..Self::default() }
    }

    /// Settings by preset name: `paper` (the source paper's), `ddpg`, `pendulum`, `fast` (demonstrations, behaviour
    /// cloning and normalisation for the placement tasks: `assets/td3/fast.toml`) or `structure`
    /// (`fast` with a set encoder, for `place-structure`: `assets/td3/structure.toml`).
    pub fn preset(name: &str) -> Result<Self, Td3Error> {
        match name {
            "paper" | "td3" => Ok(Self::paper()),
            "seed" => Err(Td3Error::Config("preset `seed` is now `paper`: the source paper's settings".into())),
            "ddpg" => Ok(Self::ddpg()),
            "pendulum" => Self::from_toml(include_str!("../../../assets/td3/pendulum.toml"), "pendulum preset"),
            "fast" => Self::from_toml(include_str!("../../../assets/td3/fast.toml"), "fast preset"),
            "structure" => Self::from_toml(include_str!("../../../assets/td3/structure.toml"), "structure preset"),
            other => Err(Td3Error::Config(format!(
                "unknown preset `{other}` (known: paper, ddpg, pendulum, fast, structure)"
            ))),
        }
    }

    /// Parses settings from TOML; `origin` names the source in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, Td3Error> {
        let config: Self = toml::from_str(text).map_err(|e| Td3Error::Config(format!("{origin}: {e}")))?;
        config.validate().map_err(|e| Td3Error::Config(format!("{origin}: {e}")))?;
        Ok(config)
    }

    /// The learning rate after `steps` environment steps: `lr · factor^⌊steps / every⌋`.
    pub fn learning_rate_at(&self, steps: u64) -> f64 {
        let decays = steps.checked_div(self.lr_decay_every).unwrap_or(0);
        self.learning_rate * self.lr_decay_factor.powi(decays.min(i32::MAX as u64) as i32)
    }

    /// Checks that every setting can run.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("n_envs", self.n_envs),
            ("env_threads", self.env_threads),
            ("buffer_size", self.buffer_size),
            ("batch_size", self.batch_size),
            ("train_freq", self.train_freq),
            ("n_critics", self.n_critics),
            ("eval_episodes", self.eval_episodes),
        ];
        if let Some((name, _)) = positive.iter().find(|(_, v)| *v == 0) {
            return Err(format!("`{name}` must be at least 1"));
        }
        if self.policy_delay == 0 {
            return Err("`policy_delay` must be at least 1".into());
        }
        if let Some(n) = self.train_structures.count()
            && !(1..=1 << 32).contains(&n)
        {
            return Err(format!(
                "`train_structures` = {n}: expected 1 … 2³² (the evaluation structures start at seed 2³²) or \"unbounded\""
            ));
        }
        if self.matmul_precision == MatmulPrecision::Bf16 && !crate::bf16::available() {
            return Err(
                "`matmul_precision` = \"bf16\" needs a CPU with AVX512-BF16, which this one lacks; use \"f32\"".into(),
            );
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(format!("`hidden` must list positive layer widths, got {:?}", self.hidden));
        }
        if self.set_encoder.contains(&0) {
            return Err(format!("`set_encoder` must list positive layer widths, got {:?}", self.set_encoder));
        }
        match self.set_cutoff_m {
            Some(r) if !(r.is_finite() && r > 0.0 && r <= 1e3) => {
                return Err(format!("`set_cutoff_m` = {r}: expected a radius in (0, 1000] m"));
            }
            Some(_) if self.set_encoder.is_empty() => {
                return Err("`set_cutoff_m` weighs the parts a set encoder reads: set `set_encoder` too".into());
            }
            _ => {}
        }
        let unit = [("gamma", self.gamma), ("tau", self.tau)];
        if let Some((name, v)) = unit.iter().find(|(_, v)| !(0.0..=1.0).contains(v)) {
            return Err(format!("`{name}` = {v}: expected a value in [0, 1]"));
        }
        let non_negative = [
            ("action_noise_sigma", self.action_noise_sigma),
            ("learning_rate", self.learning_rate),
            ("lr_decay_factor", self.lr_decay_factor),
            ("target_policy_noise", self.target_policy_noise),
            ("target_noise_clip", self.target_noise_clip),
            ("adam_eps", f64::from(self.adam_eps)),
        ];
        if let Some((name, v)) = non_negative.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
            return Err(format!("`{name}` = {v}: expected a finite value ≥ 0"));
        }
        let weights = [("bc_weight", self.bc_weight), ("q_weight", self.q_weight)];
        if let Some((name, v)) = weights.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
            return Err(format!("`{name}` = {v}: expected a finite value ≥ 0"));
        }
        if self.bc_weight > 0.0 && self.bc_labels == BcLabels::None {
            return Err("`bc_weight` > 0 needs labels: set `bc_labels` to \"demonstrations\" or \"visited\"".into());
        }
        if self.bc_labels == BcLabels::Demonstrations && self.warmup != Warmup::Expert {
            return Err("`bc_labels = \"demonstrations\"` needs `warmup = \"expert\"` to make them".into());
        }
        if let Some(e) = self.target_error_m.filter(|e| !(e.is_finite() && *e > 0.0)) {
            return Err(format!("`target_error_m` = {e}: expected a positive distance in metres"));
        }
        let (b1, b2) = self.adam_betas;
        if !((0.0..1.0).contains(&b1) && (0.0..1.0).contains(&b2)) {
            return Err(format!("`adam_betas` = ({b1}, {b2}): expected values in [0, 1)"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_seeds_settings() {
        let c = Td3Config::default();
        assert_eq!((c.gamma, c.buffer_size, c.learning_starts, c.batch_size), (0.99, 500_000, 4096, 256));
        assert_eq!((c.train_freq, c.gradient_steps, c.hidden.clone()), (1024, 100, vec![400, 300]));
        assert_eq!((c.action_noise_sigma, c.learning_rate, c.policy_delay), (0.01, 1e-4, 2));
        assert_eq!((c.target_policy_noise, c.target_noise_clip, c.tau, c.adam_eps), (0.2, 0.5, 0.005, 1e-8));
        assert!((c.lr_decay_factor - 1.0 / 10f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn the_learning_rate_steps_down_every_five_million_steps() {
        let c = Td3Config::default();
        assert_eq!(c.learning_rate_at(0), 1e-4);
        assert_eq!(c.learning_rate_at(4_999_999), 1e-4);
        assert!((c.learning_rate_at(5_000_000) - 1e-4 / 10f64.sqrt()).abs() < 1e-18);
        assert!((c.learning_rate_at(10_000_000) - 1e-5).abs() < 1e-18);
        assert!((c.learning_rate_at(14_999_999) - 1e-5).abs() < 1e-18);
    }

    #[test]
    fn presets_parse_and_bad_settings_are_named() {
        assert_eq!(Td3Config::preset("ddpg").unwrap().n_critics, 1);
        assert!(Td3Config::preset("pendulum").unwrap().total_steps <= 20_000);
        let paper: Td3Config = toml::from_str(include_str!("../../../assets/td3/paper.toml")).unwrap();
        assert_eq!((&paper, &Td3Config::preset("paper").unwrap()), (&Td3Config::default(), &Td3Config::default()));
        // "seed" named three things (the source's settings, RNG seeds, IK starts): the preset is `paper`.
        let renamed = Td3Config::preset("seed").unwrap_err().to_string();
        assert!(renamed.contains("now `paper`"), "{renamed}");
        let err = Td3Config::from_toml("gamma = 1.5", "run.toml").unwrap_err().to_string();
        assert!(err.contains("run.toml") && err.contains("gamma"), "{err}");
        let err = Td3Config::from_toml("batch = 3", "run.toml").unwrap_err().to_string();
        assert!(err.contains("unknown field") && err.contains("batch"), "{err}");
        let err = Td3Config::from_toml("hidden = []", "x").unwrap_err().to_string();
        assert!(err.contains("hidden"), "{err}");
        assert!(Td3Config::preset("ppo").is_err());
    }

    #[test]
    fn the_fast_preset_is_the_seeds_td3_with_demonstrations_cloning_normalisation_and_relative_inputs() {
        let structure = Td3Config::preset("structure").unwrap();
        let fast = Td3Config::preset("fast").unwrap();
        let expected =
            Td3Config { set_encoder: vec![64, 64], set_cutoff_m: Some(1.0), total_steps: 600_000, ..fast.clone() };
        assert_eq!(structure, expected);
        assert_eq!(
            (fast.warmup, fast.bc_labels, fast.normalize_observations, fast.relative_inputs),
            (Warmup::Expert, BcLabels::Visited, true, true)
        );
        assert!(fast.bc_weight > 0.0 && fast.learning_rate_at(149_999) == fast.learning_rate);
        assert!((fast.learning_rate_at(150_000) - fast.learning_rate / 10f64.sqrt()).abs() < 1e-12);
        // The TD3 update itself is the seed's.
        let seed = Td3Config::default();
        assert_eq!(
            (fast.gamma, fast.tau, fast.policy_delay, fast.n_critics),
            (seed.gamma, seed.tau, seed.policy_delay, 2)
        );
        assert_eq!(
            (fast.target_policy_noise, fast.target_noise_clip),
            (seed.target_policy_noise, seed.target_noise_clip)
        );
        let seed_file: Td3Config = toml::from_str(include_str!("../../../assets/td3/paper.toml")).unwrap();
        assert_eq!(seed_file.warmup, Warmup::Uniform, "the seed preset stays without the new levers");
        assert_eq!(
            (seed_file.bc_weight, seed_file.normalize_observations, seed_file.relative_inputs),
            (0.0, false, false)
        );
    }

    #[test]
    fn cloning_settings_that_cannot_work_are_refused() {
        let cloning = |labels: &str, warmup: &str| {
            Td3Config::from_toml(&format!("bc_weight = 1.0\nbc_labels = \"{labels}\"\nwarmup = \"{warmup}\"\n"), "x")
        };
        assert!(cloning("visited", "uniform").is_ok());
        assert!(cloning("none", "expert").unwrap_err().to_string().contains("bc_labels"));
        assert!(cloning("demonstrations", "uniform").unwrap_err().to_string().contains("warmup"));
        assert!(Td3Config::from_toml("q_weight = -1.0", "x").unwrap_err().to_string().contains("q_weight"));
        assert!(Td3Config::from_toml("target_error_m = 0.0", "x").unwrap_err().to_string().contains("target_error_m"));
    }
}

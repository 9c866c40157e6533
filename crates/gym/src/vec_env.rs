use crate::{Env, EnvError, Step};

/// One environment's step inside a [`VecEnv`]: when its episode ended, `step.observation` is the
/// final observation (for bootstrapping truncated episodes) and `reset_observation` the first
/// observation of the next episode, which started automatically.
#[derive(Clone, Debug, PartialEq)]
pub struct VecStep {
    /// The step as the environment returned it.
    pub step: Step,
    /// The next episode's first observation, if this step ended an episode.
    pub reset_observation: Option<Vec<f32>>,
}

/// N environments stepped in parallel on a pool of worker threads kept for the vector env's
/// life (no thread is spawned a step), with automatic resets.
///
/// Episode `k` of environment `i` is seeded `base_seed + k · N + i`, so a run is reproducible
/// whatever the thread timing; with a set of `S` structures ([`Self::with_structures`]) that seed
/// is taken modulo `S`.
pub struct VecEnv {
    envs: Vec<Box<dyn Env>>,
    /// The workers, with more than one thread.
    pool: Option<rayon::ThreadPool>,
    base_seed: u64,
    episodes: Vec<u64>,
    /// Seeds wrap at this many, when set.
    structures: Option<u64>,
}

impl VecEnv {
    /// Wraps environments (all of one task); `threads` ≥ 1 workers share them.
    pub fn new(envs: Vec<Box<dyn Env>>, threads: usize) -> Result<Self, EnvError> {
        let first = envs.first().ok_or_else(|| EnvError::InvalidTask("a vector env needs at least one env".into()))?;
        let (obs, act) = (first.observation_space().dim(), first.action_space().dim());
        if envs.iter().any(|e| e.observation_space().dim() != obs || e.action_space().dim() != act) {
            return Err(EnvError::InvalidTask("every env of a vector env must have the same spaces".into()));
        }
        let (n, threads) = (envs.len(), threads.clamp(1, envs.len()));
        let pool = match threads {
            1 => None,
            _ => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|i| format!("mason-env-{i}"))
                    .build()
                    .map_err(|e| EnvError::InvalidTask(format!("cannot start {threads} environment workers: {e}")))?,
            ),
        };
        Ok(Self { envs, pool, base_seed: 0, episodes: vec![0; n], structures: None })
    }

    /// Draws episodes from `structures` seeds only (`0 … structures − 1`, wrapping), or from all
    /// of them with `None`. A count of 0 is taken as 1.
    pub fn with_structures(mut self, structures: Option<u64>) -> Self {
        self.structures = structures.map(|n| n.max(1));
        self
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether there are none (never: construction needs one).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The environments' common spaces: `(observation, action)`.
    pub fn spaces(&self) -> (&crate::BoxSpace, &crate::BoxSpace) {
        (self.envs[0].observation_space(), self.envs[0].action_space())
    }

    /// The environments' [`crate::Env::relative_positions`].
    pub fn relative_positions(&self) -> Vec<crate::RelativePosition> {
        self.envs[0].relative_positions()
    }

    /// The set in the environments' observations ([`crate::Env::observation_set`]).
    pub fn observation_set(&self) -> Option<crate::ObservationSet> {
        self.envs[0].observation_set()
    }

    fn seed(&self, i: usize) -> u64 {
        self.seed_of(i, self.episodes[i])
    }

    /// The seed of environment `i`'s episode `k`.
    fn seed_of(&self, i: usize, k: u64) -> u64 {
        let seed = self.base_seed.wrapping_add(k.wrapping_mul(self.envs.len() as u64)).wrapping_add(i as u64);
        self.structures.map_or(seed, |n| seed % n)
    }

    /// Resets every environment; returns their first observations.
    pub fn reset(&mut self, base_seed: u64) -> Result<Vec<Vec<f32>>, EnvError> {
        self.base_seed = base_seed;
        self.episodes.fill(0);
        let seeds: Vec<u64> = (0..self.len()).map(|i| self.seed(i)).collect();
        self.parallel(|env, i| env.reset(seeds[i]))
    }

    /// Steps every environment with its action; ended episodes restart at once.
    pub fn step(&mut self, actions: &[Vec<f32>]) -> Result<Vec<VecStep>, EnvError> {
        if actions.len() != self.len() {
            return Err(EnvError::InvalidAction(format!("{} actions for {} envs", actions.len(), self.len())));
        }
        let next_seeds: Vec<u64> = (0..self.len()).map(|i| self.seed_of(i, self.episodes[i] + 1)).collect();
        let steps = self.parallel(|env, i| {
            let step = env.step(&actions[i])?;
            let reset_observation =
                if step.terminated || step.truncated { Some(env.reset(next_seeds[i])?) } else { None };
            Ok(VecStep { step, reset_observation })
        })?;
        for (i, s) in steps.iter().enumerate() {
            if s.reset_observation.is_some() {
                self.episodes[i] += 1;
            }
        }
        Ok(steps)
    }

    /// Each environment's [`Env::expert_action`] for the state it is in now.
    pub fn expert_actions(&mut self) -> Result<Vec<Option<Vec<f32>>>, EnvError> {
        self.parallel(|env, _| Ok(env.expert_action()))
    }

    /// The base seed and the episodes each environment has finished: with the actions of the
    /// running episodes, all it takes to rebuild every environment's state ([`Self::restore`]).
    pub fn episode_counts(&self) -> (u64, &[u64]) {
        (self.base_seed, &self.episodes)
    }

    /// Rebuilds the state [`Self::episode_counts`] described: each environment restarts its
    /// running episode from its seed and replays `actions[i]` (environments are deterministic).
    /// Returns the current observations.
    pub fn restore(
        &mut self,
        base_seed: u64,
        episodes: Vec<u64>,
        actions: &[Vec<Vec<f32>>],
    ) -> Result<Vec<Vec<f32>>, EnvError> {
        if episodes.len() != self.len() || actions.len() != self.len() {
            return Err(EnvError::InvalidTask(format!(
                "restoring {} envs from {} episode counts and {} action lists",
                self.len(),
                episodes.len(),
                actions.len()
            )));
        }
        self.base_seed = base_seed;
        self.episodes = episodes;
        let seeds: Vec<u64> = (0..self.len()).map(|i| self.seed(i)).collect();
        self.parallel(|env, i| {
            let mut observation = env.reset(seeds[i])?;
            for (k, action) in actions[i].iter().enumerate() {
                let step = env.step(action)?;
                if step.terminated || step.truncated {
                    return Err(EnvError::Nonconforming(format!(
                        "env {i}: the replayed episode ended at step {k} of {}; the environment is not deterministic",
                        actions[i].len()
                    )));
                }
                observation = step.observation;
            }
            Ok(observation)
        })
    }

    /// Runs `f` on every environment, in chunks over the worker threads, in env order.
    fn parallel<T: Send>(
        &mut self,
        f: impl Fn(&mut dyn Env, usize) -> Result<T, EnvError> + Sync,
    ) -> Result<Vec<T>, EnvError> {
        use rayon::prelude::*;
        let Some(pool) = &self.pool else {
            // One worker: this thread.
            return self.envs.iter_mut().enumerate().map(|(i, env)| f(env.as_mut(), i)).collect();
        };
        let chunk = self.envs.len().div_ceil(pool.current_num_threads());
        let results: Vec<Vec<Result<T, EnvError>>> = pool.install(|| {
            self.envs
                .par_chunks_mut(chunk)
                .enumerate()
                .map(|(c, envs)| envs.iter_mut().enumerate().map(|(j, env)| f(env.as_mut(), c * chunk + j)).collect())
                .collect()
        });
        results.into_iter().flatten().collect()
    }
}

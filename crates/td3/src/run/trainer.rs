//! The training loop, as stable-baselines3's `OffPolicyAlgorithm.learn` with TD3:
//! rollouts of `train_freq` vectorised steps (uniform random actions before `learning_starts`,
//! then the policy plus Gaussian noise, clipped to ±1), each followed by `gradient_steps` updates
//! once more than `learning_starts` steps are stored. Truncated episodes bootstrap from their final
//! observation; terminated ones do not.
//!
//! Beyond SB3 (all off in the seed's settings): the warm-up can act with the task's expert
//! (demonstrations), transitions can carry the expert's action as a behaviour-cloning label (the
//! warm-up's, or every visited state's as DAgger), observations can be normalised by running
//! statistics, and a target error records when the evaluation first reaches it.
//!
//! With `overlap_rollouts` a rollout (`Collector`) runs beside the previous rollout's gradient
//! steps (`Learner`) on their own threads: it acts with a copy of the policy from before them,
//! and its transitions are staged until both are done, so every run stays reproducible.
//!
//! A run lives in a directory ([`crate::RunDir`]).

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use burn::tensor::Device;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use mason_gym::VecEnv;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{self, Loaded, TensorSet};
use crate::log::{RunLog, TrainRow};
use crate::run::dir::{RunDir, progress_of, read_config, save_policy};
use crate::run::lock::RunLock;
use crate::run::progress::{FinishedEpisode, PendingBc, PendingLosses, Progress, RngState};
use crate::run::rollout::{Alternating, Collector, Learner, Overlapped, Rollout, acting_rng};
use crate::{BcLabels, EvalReport, NetworkInputs, ReplayBuffer, TaskSpec, Td3, Td3Config, Td3Error, evaluate};

/// The first evaluation within the run's target error (`target_error_m`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetReached {
    /// The target, m.
    pub target_error_m: f64,
    /// The evaluation's mean final error, m.
    pub final_error_m: f64,
    /// Environment steps it took.
    pub step: u64,
    /// Wall-clock minutes of training it took.
    pub minutes: f64,
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunSummary {
    /// Environment steps done.
    pub steps: u64,
    /// Gradient steps done.
    pub gradient_steps: u64,
    /// Wall-clock seconds, across resumes.
    pub time_s: f64,
    /// The last evaluation, if any ran.
    pub last_eval: Option<EvalReport>,
    /// When the evaluation first reached the target error, if one was set and reached.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_reached: Option<TargetReached>,
    /// Where this session's training time went (since the last resume, if it resumed).
    pub time_spent: TimeSpent,
}

/// Where a session's training time went, in seconds: what `mason bench train` reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeSpent {
    /// Stepping the environments (with their automatic resets).
    pub env_steps_s: f64,
    /// The actor's inference for the rollouts' actions.
    pub actor_s: f64,
    /// The task's expert: demonstrations and cloning labels.
    pub expert_s: f64,
    /// Drawing minibatches from the replay buffer.
    pub sampling_s: f64,
    /// The gradient steps.
    pub update_s: f64,
    /// Everything else in the rollouts and updates: noise, the buffer's writes, statistics, logs.
    pub other_s: f64,
    /// With `overlap_rollouts`: the gradient steps (sampling included) that started while a
    /// rollout was being collected, counted in `sampling_s` and `update_s` too, so the parts sum
    /// to more than the wall-clock.
    #[serde(default)]
    pub overlapped_s: f64,
}

impl TimeSpent {
    /// The parts timed one by one (all but `other_s`).
    fn timed_s(&self) -> f64 {
        self.env_steps_s + self.actor_s + self.expert_s + self.sampling_s + self.update_s - self.overlapped_s
    }
}

/// A training run in progress.
pub struct Trainer<'a> {
    task: &'a TaskSpec<'a>,
    config: Td3Config,
    dir: PathBuf,
    agent: Td3,
    buffer: ReplayBuffer,
    rng: ChaCha8Rng,
    /// The rollouts' own random stream, with `overlap_rollouts` (else `rng` serves both).
    act_rng: ChaCha8Rng,
    venv: VecEnv,
    obs: Vec<Vec<f32>>,
    progress: Progress,
    log: RunLog,
    pools: TrainPools,
    last_eval: Option<EvalReport>,
    spent: TimeSpent,
    /// `spent` at the last log row.
    logged_spent: TimeSpent,
    /// This process's hold on the run directory: no other writer while it trains.
    _lock: RunLock,
}

impl<'a> Trainer<'a> {
    /// Starts a run in `dir` (created; it must not hold a run already).
    pub fn create(task: &'a TaskSpec<'a>, config: Td3Config, dir: &Path, device: &Device) -> Result<Self, Td3Error> {
        config.validate().map_err(Td3Error::Config)?;
        if RunDir::new(dir).config_file().exists() {
            // A run is there: being trained, resumable, or stopped before its first checkpoint.
            let _held = RunLock::take(dir)?;
            RunDir::new(dir).refuse_existing()?;
        }
        let io = |source| Td3Error::Io { path: dir.to_owned(), source };
        if dir.exists() && !dir.is_dir() {
            return Err(Td3Error::Config(format!(
                "run directory {}: a file is there, not a directory: give --dir a folder",
                dir.display()
            )));
        }
        // Everything that can refuse the settings runs before the directory holds a run.
        let mut venv = make_venv(task, &config)?;
        let (obs_dim, act_dim) = (venv.spaces().0.dim(), venv.spaces().1.dim());
        check_memory(&config, obs_dim, act_dim)?;
        std::fs::create_dir_all(dir).map_err(io)?;
        // Checked again under the lock: another process may have started a run here meanwhile.
        let lock = RunLock::take(dir)?;
        RunDir::new(dir).refuse_existing()?;
        RunDir::new(dir).write_config(&task.name, &config)?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let act_rng = acting_rng(config.seed);
        let mut agent =
            Td3::with_inputs(network_inputs(&task.name, &config, &venv)?, act_dim, &config, &mut rng, device);
        let obs = venv.reset(config.seed).map_err(|e| Td3Error::env(&task.name, 0, e))?;
        obs.iter().for_each(|o| agent.observe(o));
        let n = config.n_envs;
        let progress = Progress {
            task: task.name.clone(),
            obs_dim,
            act_dim,
            num_timesteps: 0,
            episodes: 0,
            rng_seed: [0; 32],
            rng_stream: 0,
            rng_word_pos: String::new(),
            env_base_seed: config.seed,
            env_episodes: vec![0; n],
            running_actions: vec![Vec::new(); n],
            running_returns: vec![0.0; n],
            recent: VecDeque::new(),
            pending_losses: PendingLosses::default(),
            next_log: log_every(&config),
            next_eval: config.eval_every,
            next_checkpoint: config.checkpoint_every,
            pending_bc: PendingBc::default(),
            target_reached: None,
            time_s: 0.0,
            last_log_time_s: 0.0,
            last_log_step: 0,
            train_due: false,
            act_rng: None,
        };
        Ok(Self {
            buffer: new_buffer(&config, obs_dim, act_dim),
            pools: TrainPools::new(config.train_threads)?,
            log: RunLog::open(dir, None).map_err(io)?,
            task,
            config,
            dir: dir.to_owned(),
            agent,
            rng,
            act_rng,
            venv,
            obs,
            progress,
            last_eval: None,
            spent: TimeSpent::default(),
            logged_spent: TimeSpent::default(),
            _lock: lock,
        })
    }

    /// Reopens the run in `dir` at its latest checkpoint.
    pub fn resume(task: &'a TaskSpec<'a>, dir: &Path, device: &Device) -> Result<Self, Td3Error> {
        let config = read_config(dir)?;
        let lock = RunLock::take(dir)?;
        if !RunDir::new(dir).checkpoint_file().exists() {
            return Err(Td3Error::RunWithoutCheckpoint { dir: dir.to_owned() });
        }
        let loaded = Loaded::read(&RunDir::new(dir).checkpoint_file())?;
        let meta = loaded.metadata()?;
        if let Some(saved) = meta.get("config").and_then(|t| toml::from_str::<Td3Config>(t).ok()) {
            let edited = edited_settings(&saved, &config);
            if !edited.is_empty() {
                eprintln!(
                    "note: {} differs from the checkpoint's settings in {}: the run continues with the file's",
                    RunDir::new(dir).config_file().display(),
                    edited.join(", ")
                );
            }
        }
        let progress: Progress =
            progress_of(&loaded)?.ok_or_else(|| loaded.error("metadata has no `progress`".into()))?;
        if progress.task != task.name {
            return Err(Td3Error::OtherTask { dir: dir.to_owned(), trained: progress.task, given: task.name.clone() });
        }
        let mut venv = make_venv(task, &config)?;
        if (venv.spaces().0.dim(), venv.spaces().1.dim()) != (progress.obs_dim, progress.act_dim) {
            return Err(Td3Error::Mismatch(format!(
                "task `{}` now has observation/action dimensions {}/{}, the run was trained with {}/{}",
                task.name,
                venv.spaces().0.dim(),
                venv.spaces().1.dim(),
                progress.obs_dim,
                progress.act_dim
            )));
        }
        check_memory(&config, progress.obs_dim, progress.act_dim)?;
        let inputs = network_inputs(&task.name, &config, &venv)?;
        let mut agent = Td3::with_inputs(inputs, progress.act_dim, &config, &mut ChaCha8Rng::seed_from_u64(0), device);
        checkpoint::load_agent(&loaded, &mut agent)?;
        let mut buffer = new_buffer(&config, progress.obs_dim, progress.act_dim);
        if !checkpoint::load_buffer(&loaded, &mut buffer)? && progress.num_timesteps > 0 {
            eprintln!(
                "note: the checkpoint has no replay buffer (save_replay_buffer = false): training continues from an empty one"
            );
        }
        let restore = |state: RngState| state.restore().map_err(|e| loaded.error(e));
        let rng = restore(RngState {
            seed: progress.rng_seed,
            stream: progress.rng_stream,
            word_pos: progress.rng_word_pos.clone(),
        })?;
        let act_rng = match progress.act_rng.clone() {
            Some(state) => restore(state)?,
            None => acting_rng(config.seed),
        };
        let obs = venv
            .restore(progress.env_base_seed, progress.env_episodes.clone(), &progress.running_actions)
            .map_err(|e| Td3Error::env(&task.name, progress.num_timesteps, e))?;
        let io = |source| Td3Error::Io { path: dir.to_owned(), source };
        Ok(Self {
            log: RunLog::open(dir, Some(progress.num_timesteps)).map_err(io)?,
            pools: TrainPools::new(config.train_threads)?,
            task,
            config,
            dir: dir.to_owned(),
            agent,
            buffer,
            rng,
            act_rng,
            venv,
            obs,
            progress,
            last_eval: None,
            spent: TimeSpent::default(),
            logged_spent: TimeSpent::default(),
            _lock: lock,
        })
    }

    /// Runs the gradient steps on `threads` threads from now on (0: all cores), for this session
    /// (the run's `config.toml` keeps its own). The number changes the speed only: the gradient
    /// steps come out the same bit for bit on any number of threads.
    pub fn set_train_threads(&mut self, threads: usize) -> Result<(), Td3Error> {
        self.pools = TrainPools::new(threads)?;
        self.config.train_threads = threads;
        Ok(())
    }

    /// Where this session's training time went (since the trainer was created or resumed).
    pub fn time_spent(&self) -> TimeSpent {
        self.spent
    }

    /// The agent being trained.
    pub fn agent(&self) -> &Td3 {
        &self.agent
    }

    /// Environment steps so far.
    pub fn steps(&self) -> u64 {
        self.progress.num_timesteps
    }

    /// The run's settings.
    pub fn config(&self) -> &Td3Config {
        &self.config
    }

    /// Extends a run to `total_steps` environment steps in all (its config.toml rewritten); refused
    /// unless that is more than it has done.
    pub fn extend_to(&mut self, total_steps: u64) -> Result<(), Td3Error> {
        if total_steps <= self.steps() {
            return Err(Td3Error::Config(format!(
                "total steps {total_steps}: the run in {} has done {} steps already; give more to extend it",
                self.dir.display(),
                self.steps()
            )));
        }
        self.config.total_steps = total_steps;
        RunDir::new(&self.dir).write_config(&self.task.name, &self.config)
    }

    /// Trains to `total_steps`, then evaluates, checkpoints and draws the curves.
    pub fn run(&mut self, show_progress: bool) -> Result<RunSummary, Td3Error> {
        let total = self.config.total_steps;
        self.run_until(total, show_progress)?;
        if self.last_eval.as_ref().is_none_or(|e| e.step != self.steps()) && self.config.eval_every > 0 {
            self.evaluate_now()?;
        }
        self.save_checkpoint()?;
        self.draw_curves()?;
        Ok(RunSummary {
            steps: self.steps(),
            gradient_steps: self.agent.n_updates,
            time_s: self.progress.time_s,
            last_eval: self.last_eval.clone().map(|e| EvalReport { per_episode: Vec::new(), ..e }),
            target_reached: self.progress.target_reached.clone(),
            time_spent: self.spent,
        })
    }

    /// Trains until `steps` environment steps (at most the configured total), with the periodic
    /// evaluations and checkpoints due on the way but no final checkpoint.
    pub fn run_until(&mut self, steps: u64, show_progress: bool) -> Result<(), Td3Error> {
        let until = steps.min(self.config.total_steps);
        let bar = progress_bar(show_progress, self.config.total_steps, self.steps());
        while self.steps() < until {
            let started = Instant::now();
            let before = self.spent;
            if !self.config.overlap_rollouts {
                self.collect_rollout(until)?;
                if self.steps() > self.config.learning_starts {
                    self.train_now()?;
                }
            } else {
                if self.progress.train_due {
                    self.overlapped_cycle(until)?;
                } else {
                    self.collect_rollout(until)?;
                }
                self.progress.train_due = self.steps() > self.config.learning_starts;
                // The run's last rollout gets its gradient steps alone, as alternating gives them.
                if self.progress.train_due && self.steps() >= self.config.total_steps {
                    self.train_now()?;
                    self.progress.train_due = false;
                }
            }
            let elapsed = started.elapsed().as_secs_f64();
            self.progress.time_s += elapsed;
            self.spent.other_s += elapsed - (self.spent.timed_s() - before.timed_s());
            self.after_rollout()?;
            bar.set_position(self.steps());
            bar.set_message(self.status());
        }
        bar.finish_and_clear();
        Ok(())
    }

    /// One rollout with the current policy, its transitions stored as they come.
    fn collect_rollout(&mut self, until: u64) -> Result<(), Td3Error> {
        let mut sink = Alternating { agent: &mut self.agent, buffer: &mut self.buffer, pool: &self.pools.all };
        let mut collector = Collector {
            config: &self.config,
            task: &self.task.name,
            venv: &mut self.venv,
            obs: &mut self.obs,
            progress: &mut self.progress,
            rng: &mut self.rng,
            spent: &mut self.spent,
        };
        collector.collect(until, &mut sink)
    }

    /// One rollout beside the previous rollout's gradient steps (`overlap_rollouts`): it acts with
    /// a copy of the policy from before them and stores its transitions once both are done. The
    /// gradient steps leave the rollout a thread while it runs and take all of them after.
    fn overlapped_cycle(&mut self, until: u64) -> Result<(), Td3Error> {
        let actor = self.agent.clone();
        let mut staged = Vec::new();
        let mut learner = Learner {
            pending_losses: std::mem::take(&mut self.progress.pending_losses),
            pending_bc: std::mem::take(&mut self.progress.pending_bc),
            spent: TimeSpent::default(),
        };
        let step = self.steps();
        let pools = &self.pools;
        let (agent, buffer, rng, config) = (&mut self.agent, &self.buffer, &mut self.rng, &self.config);
        let mut collector = Collector {
            config: &self.config,
            task: &self.task.name,
            venv: &mut self.venv,
            obs: &mut self.obs,
            progress: &mut self.progress,
            rng: &mut self.act_rng,
            spent: &mut self.spent,
        };
        let collecting = AtomicBool::new(true);
        let (trained, collected) = std::thread::scope(|scope| {
            let learning = scope.spawn(|| {
                learner.train(agent, buffer, rng, config, step, || {
                    if collecting.load(Ordering::Acquire) {
                        (&*pools.beside_rollout, true)
                    } else {
                        (&*pools.all, false)
                    }
                })
            });
            let collected = collector.collect(until, &mut Overlapped { actor: &actor, staged: &mut staged });
            collecting.store(false, Ordering::Release);
            (learning.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)), collected)
        });
        self.progress.pending_losses = learner.pending_losses;
        self.progress.pending_bc = learner.pending_bc;
        let learned = learner.spent;
        self.spent.sampling_s += learned.sampling_s;
        self.spent.update_s += learned.update_s;
        self.spent.overlapped_s += learned.overlapped_s;
        trained?;
        collected?;
        let mut store = Alternating { agent: &mut self.agent, buffer: &mut self.buffer, pool: &self.pools.all };
        for t in staged {
            store.record(&t.observation, &t.action, t.reward, &t.next, t.terminated, t.label.as_deref(), &t.observed);
        }
        Ok(())
    }

    /// The gradient steps due after a rollout, on the training threads.
    fn train_now(&mut self) -> Result<(), Td3Error> {
        let mut learner = Learner {
            pending_losses: self.progress.pending_losses,
            pending_bc: self.progress.pending_bc,
            spent: self.spent,
        };
        let (step, pool) = (self.steps(), &*self.pools.all);
        let trained = learner.train(&mut self.agent, &self.buffer, &mut self.rng, &self.config, step, || (pool, false));
        (self.progress.pending_losses, self.progress.pending_bc, self.spent) =
            (learner.pending_losses, learner.pending_bc, learner.spent);
        trained
    }

    fn after_rollout(&mut self) -> Result<(), Td3Error> {
        let step = self.steps();
        // The run's last rollout gets its row too, short of a log period or not (issue 41: a
        // 3,000-step run logged 1,024 and 2,048 only).
        if step >= self.progress.next_log || step >= self.config.total_steps {
            self.log_row()?;
            let every = log_every(&self.config);
            self.progress.next_log = (step / every + 1) * every;
        }
        if self.config.eval_every > 0 && step >= self.progress.next_eval {
            self.evaluate_now()?;
            self.progress.next_eval = (step / self.config.eval_every + 1) * self.config.eval_every;
        }
        if self.config.checkpoint_every > 0 && step >= self.progress.next_checkpoint {
            self.progress.next_checkpoint = (step / self.config.checkpoint_every + 1) * self.config.checkpoint_every;
            self.save_checkpoint()?;
        }
        Ok(())
    }

    fn log_row(&mut self) -> Result<(), Td3Error> {
        let p = &mut self.progress;
        let recent = &p.recent;
        let mean = |f: &dyn Fn(&FinishedEpisode) -> Option<f64>| {
            let v: Vec<f64> = recent.iter().filter_map(f).collect();
            (!v.is_empty() && v.len() == recent.len()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let PendingLosses { actor_sum: a_sum, actor_count: a_n, critic_sum: c_sum, critic_count: c_n } =
            p.pending_losses;
        let PendingBc { term_sum: bc_sum, share_sum, count: bc_n } = p.pending_bc;
        let dt = (p.time_s - p.last_log_time_s).max(1e-9);
        let row = TrainRow {
            step: p.num_timesteps,
            time_s: p.time_s,
            episodes: p.episodes,
            ep_rew_mean: mean(&|e| Some(e.episode_return)),
            ep_len_mean: mean(&|e| Some(e.length as f64)),
            ep_final_error_m: mean(&|e| e.final_error_m),
            actor_loss: (a_n > 0).then(|| a_sum / a_n as f64),
            critic_loss: (c_n > 0).then(|| c_sum / c_n as f64),
            learning_rate: self.config.learning_rate_at(p.num_timesteps),
            n_updates: self.agent.n_updates,
            fps: (p.num_timesteps - p.last_log_step) as f64 / dt,
            bc_loss: (bc_n > 0).then(|| bc_sum / bc_n as f64),
            bc_share: (bc_n > 0).then(|| share_sum / bc_n as f64),
            env_steps_s: Some(self.spent.env_steps_s - self.logged_spent.env_steps_s),
            update_s: Some(
                self.spent.sampling_s + self.spent.update_s - self.logged_spent.sampling_s - self.logged_spent.update_s,
            ),
        };
        self.logged_spent = self.spent;
        p.pending_losses = PendingLosses::default();
        p.pending_bc = PendingBc::default();
        p.last_log_time_s = p.time_s;
        p.last_log_step = p.num_timesteps;
        self.log.train(&row).map_err(|e| self.io_error(e))
    }

    /// Evaluates the current policy on the task's unseen structures and logs it.
    pub fn evaluate_now(&mut self) -> Result<EvalReport, Td3Error> {
        let step = self.steps();
        let (agent, task, threads) = (&self.agent, self.task, self.config.env_threads);
        let mut report = self.pools.all.install(|| evaluate(agent, task, step, threads))?;
        report.train_time_s = Some(self.progress.time_s);
        if let (Some(target), Some(error), None) =
            (self.config.target_error_m, report.final_error_m, &self.progress.target_reached)
            && error <= target
        {
            self.progress.target_reached = Some(TargetReached {
                target_error_m: target,
                final_error_m: error,
                step,
                minutes: self.progress.time_s / 60.0,
            });
        }
        self.log.eval(&report).map_err(|e| self.io_error(e))?;
        std::fs::write(self.dir.join("eval_latest.json"), serde_json::to_string_pretty(&report).expect("plain data"))
            .map_err(|e| self.io_error(e))?;
        self.last_eval = Some(report.clone());
        Ok(report)
    }

    /// Writes `checkpoint.safetensors` and `policy_<steps>.safetensors`.
    pub fn save_checkpoint(&mut self) -> Result<(), Td3Error> {
        let (base, episodes) = self.venv.episode_counts();
        self.progress.env_base_seed = base;
        self.progress.env_episodes = episodes.to_vec();
        self.progress.rng_seed = self.rng.get_seed();
        self.progress.rng_stream = self.rng.get_stream();
        self.progress.rng_word_pos = self.rng.get_word_pos().to_string();
        if self.config.overlap_rollouts {
            self.progress.act_rng = Some(RngState::of(&self.act_rng));
        }
        let mut set = TensorSet::default();
        let mut meta = checkpoint::push_agent(&mut set, &self.agent);
        if self.config.save_replay_buffer {
            meta.extend(checkpoint::push_buffer(&mut set, &self.buffer));
        }
        meta.insert("format".into(), checkpoint::FORMAT.into());
        meta.insert("progress".into(), serde_json::to_string(&self.progress).expect("plain data"));
        meta.insert("config".into(), toml::to_string(&self.config).expect("plain data"));
        set.write(&RunDir::new(&self.dir).checkpoint_file(), meta)?;
        save_policy(&self.agent, &RunDir::new(&self.dir).policy_file(self.steps()), &self.task.name, self.steps())
    }

    /// Draws `curves.png` from the run's logs.
    pub fn draw_curves(&self) -> Result<PathBuf, Td3Error> {
        let records = crate::log::read_records(&self.dir)?;
        let path = self.dir.join("curves.png");
        let title = format!("TD3 on {} ({} steps)", self.task.name, self.steps());
        crate::plot::learning_curves(&records, &title, &path)?;
        Ok(path)
    }

    fn status(&self) -> String {
        let ret = self.progress.recent.iter().map(|e| e.episode_return).sum::<f64>()
            / self.progress.recent.len().max(1) as f64;
        let mut s = format!("ep_rew_mean {ret:.2}");
        if let Some(e) = self.last_eval.as_ref().and_then(|e| e.final_error_m) {
            s += &format!(" · eval error {:.1} mm", e * 1e3);
        }
        if let Some(t) = &self.progress.target_reached {
            s += &format!(" · reached {:.1} mm at {} steps, {:.1} min", t.target_error_m * 1e3, t.step, t.minutes);
        }
        s
    }

    fn io_error(&self, e: std::io::Error) -> Td3Error {
        Td3Error::Io { path: self.dir.clone(), source: e }
    }
}

/// The observation and, with `relative_inputs`, the task's offsets within it.
///
/// With `set_encoder`, the task's observation set goes to the encoder, each slot with its offsets
/// from the points the task measures from (the origins of its relative positions) and from its
/// points outside the set (the TCP, the held part).
fn network_inputs(task: &str, config: &Td3Config, venv: &VecEnv) -> Result<NetworkInputs, Td3Error> {
    let relative = if config.relative_inputs { venv.relative_positions() } else { Vec::new() };
    let set = match (config.set_encoder.is_empty(), venv.observation_set()) {
        (true, _) => None,
        (false, None) => {
            return Err(Td3Error::Config(format!(
                "task `{task}` has no observation set for `set_encoder` to read (place-structure has)"
            )));
        }
        (false, Some(slots)) => {
            let in_set = |i: usize| (slots.start..slots.end()).contains(&i);
            let mut origins: Vec<usize> = relative.iter().map(|r| r.origin).collect();
            origins.extend(relative.iter().map(|r| r.point).filter(|p| !in_set(*p)));
            let mut seen = std::collections::HashSet::new();
            origins.retain(|o| seen.insert(*o));
            let cutoff_m = config.set_cutoff_m.map(|r| r as f32);
            Some(crate::SetInputs { slots, origins, encoder: config.set_encoder.clone(), cutoff_m })
        }
    };
    let inputs = NetworkInputs { observation_dim: venv.spaces().0.dim(), relative, set };
    inputs.validate().map_err(|e| Td3Error::Config(format!("task `{task}`: {e}")))?;
    Ok(inputs)
}

/// The settings of `now` that differ from `saved`, by name, but for those a resume may change by
/// its own flags (`--steps`, `--train-threads`).
fn edited_settings(saved: &Td3Config, now: &Td3Config) -> Vec<String> {
    let (Ok(serde_json::Value::Object(saved)), Ok(serde_json::Value::Object(now))) =
        (serde_json::to_value(saved), serde_json::to_value(now))
    else {
        return Vec::new();
    };
    let mut keys: Vec<&String> = saved.keys().chain(now.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| !["total_steps", "train_threads"].contains(&k.as_str()) && saved.get(*k) != now.get(*k))
        .map(|k| format!("`{k}`"))
        .collect()
}

/// The most memory a run's replay buffer and networks may ask for: two thirds of this project's
/// 24 GiB machines. The paper's settings need 0.35 GB on the placement tasks.
pub const MAX_RUN_MEMORY_BYTES: u128 = 16 << 30;

/// Refuses settings whose buffer and networks would not fit under [`MAX_RUN_MEMORY_BYTES`], with
/// the figure they would need, before anything is allocated (an allocation that large aborts the
/// process, and one past `usize` panicked).
fn check_memory(config: &Td3Config, obs_dim: usize, act_dim: usize) -> Result<(), Td3Error> {
    let (obs, act) = (obs_dim as u128, act_dim as u128);
    let labels = if config.bc_labels == BcLabels::None { 0 } else { act + 1 };
    let buffer_floats = config.buffer_size as u128 * (2 * obs + act + 2 + labels);
    // Each network's weights and biases, held as parameters, gradients, a target copy and Adam's
    // two moments.
    let layers = |input: u128, output: u128| {
        let mut widths = vec![input];
        widths.extend(config.hidden.iter().map(|h| *h as u128));
        widths.push(output);
        widths.windows(2).map(|w| w[0] * w[1] + w[1]).sum::<u128>()
    };
    let encoder = std::iter::once(obs).chain(config.set_encoder.iter().map(|w| *w as u128)).collect::<Vec<_>>();
    let encoder = encoder.windows(2).map(|w| w[0] * w[1] + w[1]).sum::<u128>();
    let network_floats = 5 * (1 + config.n_critics as u128) * encoder
        + 5 * (layers(obs, act) + config.n_critics as u128 * layers(obs + act, 1));
    let bytes = 4 * (buffer_floats + network_floats);
    if bytes > MAX_RUN_MEMORY_BYTES {
        return Err(Td3Error::Config(format!(
            "buffer_size = {} and hidden = {:?} need {:.1} GB for the replay buffer and the networks: at most {:.1} GB",
            config.buffer_size,
            config.hidden,
            bytes as f64 / 1e9,
            MAX_RUN_MEMORY_BYTES as f64 / 1e9
        )));
    }
    Ok(())
}

fn new_buffer(config: &Td3Config, obs_dim: usize, act_dim: usize) -> ReplayBuffer {
    match config.bc_labels {
        BcLabels::None => ReplayBuffer::new(config.buffer_size, obs_dim, act_dim),
        _ => ReplayBuffer::with_expert_labels(config.buffer_size, obs_dim, act_dim),
    }
}

/// Steps between log rows: every rollout, or every 1024 steps when rollouts are shorter.
fn log_every(config: &Td3Config) -> u64 {
    ((config.train_freq * config.n_envs) as u64).max(1024)
}

fn make_venv(task: &TaskSpec<'_>, config: &Td3Config) -> Result<VecEnv, Td3Error> {
    let envs = (0..config.n_envs)
        .map(|_| (task.make)())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Td3Error::env(&task.name, 0, e))?;
    Ok(VecEnv::new(envs, config.env_threads)
        .map_err(|e| Td3Error::env(&task.name, 0, e))?
        .with_structures(config.train_structures.count()))
}

/// The training threads: all of them, and one fewer for the gradient steps that run beside a
/// rollout (`overlap_rollouts`), so the rollout's thread and theirs together use the same cores.
/// Only speed depends on which: a gradient step gives the same bits on any number of threads.
struct TrainPools {
    all: std::sync::Arc<rayon::ThreadPool>,
    beside_rollout: std::sync::Arc<rayon::ThreadPool>,
}

impl TrainPools {
    /// For `threads` training threads (0: all cores).
    fn new(threads: usize) -> Result<Self, Td3Error> {
        let all = thread_pool(threads)?;
        let n = all.current_num_threads();
        let beside_rollout = if n > 1 { thread_pool(n - 1)? } else { all.clone() };
        Ok(Self { all, beside_rollout })
    }
}

/// A rayon pool of `threads` threads (0: one per core), named for the training runs.
pub fn thread_pool(threads: usize) -> Result<std::sync::Arc<rayon::ThreadPool>, Td3Error> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map(std::sync::Arc::new)
        .map_err(|source| Td3Error::Threads { threads, source })
}

fn progress_bar(show: bool, total: u64, at: u64) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(
        Some(total),
        if show { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() },
    );
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {human_pos}/{human_len} steps · {per_sec} · ETA {eta} · {msg}")
            .expect("a valid template"),
    );
    bar.set_position(at);
    bar.reset_eta();
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_steps_beside_a_rollout_leave_it_one_thread_and_keep_one() {
        for (threads, all, beside) in [(1, 1, 1), (2, 2, 1), (3, 3, 2)] {
            let pools = TrainPools::new(threads).unwrap();
            assert_eq!((pools.all.current_num_threads(), pools.beside_rollout.current_num_threads()), (all, beside));
        }
    }
}

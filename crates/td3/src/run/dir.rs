//! A run's directory and its policy files: the one place that knows their layout.
//!
//! A run directory holds `config.toml` (the settings, the task on its first line), `task.toml`
//! (the task settings it was started with, when they were not the task's defaults),
//! `checkpoint.safetensors` (the latest checkpoint, enough to resume exactly),
//! `policy_<steps>.safetensors` (the actor at each checkpoint), the logs of [`crate::log`],
//! `curves.png` and, while it trains, `train.lock`. A shipped policy's directory holds its
//! `policy.safetensors`, the run's `config.toml` and its evaluation.

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::{self, Loaded, TensorSet};
use crate::run::progress::Progress;
use crate::{Td3, Td3Config, Td3Error};

/// The run's settings file in its directory.
pub const CONFIG_FILE: &str = "config.toml";
/// The latest full checkpoint in a run directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.safetensors";
/// The task settings a run was started with (`mason train --task-config`), kept in its directory.
pub const TASK_SETTINGS_FILE: &str = "task.toml";
/// The policy file of a shipped policy's directory (`assets/policies/<task>/`).
pub const POLICY_FILE: &str = "policy.safetensors";

/// The first line of `config.toml` names the task: `# task = "<name>"` (a comment, so the rest
/// stays a plain [`Td3Config`]).
const TASK_LINE: (&str, &str) = ("# task = \"", "\"");

/// A run's directory (which need not hold a run yet).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunDir {
    path: PathBuf,
}

impl RunDir {
    /// The run directory at `path`.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into() }
    }

    /// Where it is.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Its settings file, [`CONFIG_FILE`].
    pub fn config_file(&self) -> PathBuf {
        self.path.join(CONFIG_FILE)
    }

    /// Its latest checkpoint, [`CHECKPOINT_FILE`].
    pub fn checkpoint_file(&self) -> PathBuf {
        self.path.join(CHECKPOINT_FILE)
    }

    /// The actor saved at `steps` environment steps.
    pub fn policy_file(&self, steps: u64) -> PathBuf {
        self.path.join(format!("policy_{steps}.safetensors"))
    }

    /// Where the run keeps its task settings; [`RunDir::task_settings`] says whether it has them.
    pub fn task_settings_file(&self) -> PathBuf {
        self.path.join(TASK_SETTINGS_FILE)
    }

    /// The task settings the run was started with, if they were not the task's defaults.
    pub fn task_settings(&self) -> Option<PathBuf> {
        Some(self.task_settings_file()).filter(|p| p.exists())
    }

    /// Keeps a copy of the task settings `from` in the run, so that a resume continues on them.
    pub fn record_task_settings(&self, from: &Path) -> Result<(), Td3Error> {
        std::fs::copy(from, self.task_settings_file()).map(|_| ()).map_err(|source| self.io(source))
    }

    /// The run's settings.
    pub fn config(&self) -> Result<Td3Config, Td3Error> {
        let path = self.config_file();
        Td3Config::from_toml(&self.read_config_text()?, &path.display().to_string())
    }

    /// The task the run trains on.
    pub fn task(&self) -> Result<String, Td3Error> {
        let path = self.config_file();
        self.read_config_text()?
            .lines()
            .next()
            .and_then(|l| l.strip_prefix(TASK_LINE.0)?.strip_suffix(TASK_LINE.1))
            .map(str::to_owned)
            .ok_or_else(|| Td3Error::Config(format!("{}: no `# task = \"…\"` first line", path.display())))
    }

    /// Environment steps at the run's latest checkpoint.
    pub fn steps(&self) -> Result<u64, Td3Error> {
        Ok(self.progress()?.num_timesteps)
    }

    pub(crate) fn progress(&self) -> Result<Progress, Td3Error> {
        let loaded = Loaded::read(&self.checkpoint_file())?;
        progress_of(&loaded)?.ok_or_else(|| loaded.error("metadata has no `progress`".into()))
    }

    pub(crate) fn write_config(&self, task: &str, config: &Td3Config) -> Result<(), Td3Error> {
        let text = toml::to_string(config).map_err(|e| Td3Error::Config(e.to_string()))?;
        std::fs::write(self.config_file(), format!("{}{task}{}\n{text}", TASK_LINE.0, TASK_LINE.1))
            .map_err(|source| self.io(source))
    }

    /// Refuses a new run here when a run was started here, saying whether it can be resumed.
    pub(crate) fn refuse_existing(&self) -> Result<(), Td3Error> {
        match (self.config_file().exists(), self.checkpoint_file().exists()) {
            (false, _) => Ok(()),
            (true, true) => Err(Td3Error::RunExists { dir: self.path.clone() }),
            (true, false) => Err(Td3Error::RunWithoutCheckpoint { dir: self.path.clone() }),
        }
    }

    fn read_config_text(&self) -> Result<String, Td3Error> {
        let path = self.config_file();
        std::fs::read_to_string(&path).map_err(|source| Td3Error::NotARun { path, dir: self.path.clone(), source })
    }

    fn io(&self, source: std::io::Error) -> Td3Error {
        Td3Error::Io { path: self.path.clone(), source }
    }
}

/// Reads a run's settings.
pub fn read_config(dir: &Path) -> Result<Td3Config, Td3Error> {
    RunDir::new(dir).config()
}

pub(crate) fn progress_of(loaded: &Loaded) -> Result<Option<Progress>, Td3Error> {
    let meta = loaded.metadata()?;
    meta.get("progress")
        .map(|text| serde_json::from_str(text).map_err(|e| loaded.error(format!("`progress`: {e}"))))
        .transpose()
}

/// The file a policy path names: a run directory's latest checkpoint, a shipped policy's
/// [`POLICY_FILE`], or the file itself.
fn policy_source(path: &Path) -> PathBuf {
    let run = RunDir::new(path);
    match path.is_dir() {
        true if !run.checkpoint_file().exists() && path.join(POLICY_FILE).exists() => path.join(POLICY_FILE),
        true => run.checkpoint_file(),
        false => path.to_owned(),
    }
}

/// The environment steps a policy was trained for: a run's latest checkpoint's, a checkpoint's or
/// a policy file's (`policy_<steps>.safetensors` and shipped policies record them), where known.
pub fn trained_steps(path: &Path) -> Option<u64> {
    let loaded = Loaded::read(&policy_source(path)).ok()?;
    if let Ok(Some(progress)) = progress_of(&loaded) {
        return Some(progress.num_timesteps);
    }
    loaded.metadata().ok()?.get("steps")?.parse().ok()
}

/// Writes the actor alone (what `mason eval` and a placement controller need), with the task and
/// the environment steps it was trained for.
pub fn save_policy(agent: &Td3, path: &Path, task: &str, steps: u64) -> Result<(), Td3Error> {
    let mut set = TensorSet::default();
    set.push_network("actor", &agent.actor);
    let mut meta = checkpoint::policy_metadata(agent);
    meta.insert("format".to_owned(), checkpoint::FORMAT.to_owned());
    meta.insert("task".to_owned(), task.to_owned());
    meta.insert("steps".to_owned(), steps.to_string());
    set.write(path, meta)
}

/// Loads the policy of a run directory (its latest checkpoint), of a shipped policy's directory
/// (its [`POLICY_FILE`]) or of a policy file.
pub fn load_policy(path: &Path, device: &Device) -> Result<Td3, Td3Error> {
    let loaded = Loaded::read(&policy_source(path))?;
    let meta = loaded.metadata()?;
    let sizes: Vec<usize> = meta
        .get("sizes")
        .and_then(|s| serde_json::from_str(s).ok())
        .filter(|s: &Vec<usize>| s.len() >= 2)
        .ok_or_else(|| loaded.error("metadata `sizes` (the actor's layer widths) missing or malformed".into()))?;
    let (input_dim, act) = (sizes[0], sizes[sizes.len() - 1]);
    let inputs = checkpoint::load_inputs(&loaded, input_dim)?;
    let network_dim = inputs.dim();
    let config = Td3Config { hidden: sizes[1..sizes.len() - 1].to_vec(), ..Td3Config::default() };
    let mut agent = Td3::with_inputs(inputs, act, &config, &mut ChaCha8Rng::seed_from_u64(0), device);
    loaded.network_into("actor", &mut agent.actor, device)?;
    agent.normalizer = checkpoint::load_normalizer(&loaded, network_dim)?;
    agent.actor_only = true;
    Ok(agent)
}

/// A policy as a function of one observation: observation in, action in [−1, 1] out.
pub type ActFn = Box<dyn FnMut(&[f32]) -> Vec<f32>>;

/// A policy ([`load_policy`]) on the CPU as a function of one observation, for the builder's
/// placer: its observation size, and the function.
pub fn policy_fn(path: &Path) -> Result<(usize, ActFn), Td3Error> {
    let agent = load_policy(path, &Device::flex())?;
    let (observation_dim, _) = agent.dims();
    Ok((observation_dim, Box::new(move |observation| agent.act(observation, 1))))
}

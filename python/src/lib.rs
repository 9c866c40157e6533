//! `mason._core`: the Rust side of Mason's Python package. The Gymnasium classes, the id
//! registration and the conversions users see live in `python/mason/`; this module keeps to
//! what must be fast or must be Mason's own code:
//!
//! - `Env`: one task (`mason_env::make`), stepped with the GIL released;
//! - `VecEnv`: N tasks stepped on threads with same-step automatic resets (`mason_gym::VecEnv`);
//! - goal rewards for hindsight relabelling, vectorised over a batch;
//! - `Policy`: a trained policy (`mason train`'s actor with its observation statistics) acting;
//! - the plan model and the stability check, JSON in and out.

use std::collections::BTreeMap;
use std::sync::Mutex;

use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use mason_gym::{EnvError, Info};

/// Every info key a task reports; Python's info dicts are read back through it (the Rust
/// [`Info`] is keyed by static names).
const INFO_KEYS: &[&str] = mason_env::info::ALL;

/// An episode counts as a success (`info["is_success"]`, what SB3 logs) within this distance of
/// its target: the 1 cm Mason's baselines and evaluations report.
const SUCCESS_DISTANCE_M: f64 = 0.01;

fn to_py(e: EnvError) -> PyErr {
    match e {
        EnvError::InvalidAction(_) | EnvError::InvalidGoal(_) | EnvError::InvalidTask(_) => {
            PyValueError::new_err(e.to_string())
        }
        other => PyRuntimeError::new_err(mason_gym::with_causes(&other)),
    }
}

fn info_dict<'py>(py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (key, value) in info {
        dict.set_item(*key, *value)?;
    }
    if let Some(d) = info.get(mason_env::info::DISTANCE_M) {
        dict.set_item("is_success", *d < SUCCESS_DISTANCE_M)?;
    }
    Ok(dict)
}

/// Reads back the figures a goal reward needs from a Python info dict.
fn info_from_dict(dict: &Bound<'_, PyDict>) -> PyResult<Info> {
    let mut info = Info::new();
    for key in INFO_KEYS {
        if let Some(value) = dict.get_item(key)? {
            info.insert(key, value.extract::<f64>()?);
        }
    }
    Ok(info)
}

fn action_vec(action: &PyReadonlyArray1<'_, f32>) -> PyResult<Vec<f32>> {
    Ok(action.as_slice().map_err(|e| PyValueError::new_err(format!("action: {e}")))?.to_vec())
}

/// One Mason task. `python/mason/envs.py` wraps it in a `gymnasium.Env`.
#[pyclass(module = "mason._core")]
struct Env {
    inner: Mutex<Box<dyn mason_gym::Env>>,
    task: String,
}

impl Env {
    fn with<T>(&self, f: impl FnOnce(&mut dyn mason_gym::Env) -> T) -> T {
        let mut env = self.inner.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        f(env.as_mut())
    }
}

#[pymethods]
impl Env {
    /// `Env(task, config_toml=None)`: a registered task (`mason env list`), its settings
    /// optionally overridden by a TOML document.
    #[new]
    #[pyo3(signature = (task, config_toml = None))]
    fn new(task: &str, config_toml: Option<&str>) -> PyResult<Self> {
        let env = mason_env::make(task, config_toml).map_err(to_py)?;
        Ok(Self { inner: Mutex::new(env), task: task.to_owned() })
    }

    /// The task's name.
    #[getter]
    fn task(&self) -> &str {
        &self.task
    }

    /// `(low, high)` of the observation space, float32.
    fn observation_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        self.with(|e| {
            let s = e.observation_space();
            (PyArray1::from_slice(py, &s.low), PyArray1::from_slice(py, &s.high))
        })
    }

    /// `(low, high)` of the action space, float32.
    fn action_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        self.with(|e| {
            let s = e.action_space();
            (PyArray1::from_slice(py, &s.low), PyArray1::from_slice(py, &s.high))
        })
    }

    /// Longest episode, in steps.
    #[getter]
    fn max_episode_steps(&self) -> usize {
        self.with(|e| e.max_episode_steps())
    }

    /// `((achieved_start, achieved_end), (desired_start, desired_end))` slices of the observation
    /// for goal-conditioned tasks, else `None`.
    #[getter]
    fn goal_layout(&self) -> Option<((usize, usize), (usize, usize))> {
        self.with(|e| e.goal_layout()).map(|g| ((g.achieved.start, g.achieved.end), (g.desired.start, g.desired.end)))
    }

    /// The step-info keys a goal-conditioned task's reward reads besides the goals; `None` for
    /// other tasks.
    #[getter]
    fn goal_info_keys(&self) -> Option<Vec<&'static str>> {
        self.with(|e| e.goal_layout()).map(|g| g.info_keys.to_vec())
    }

    /// A picture of the current state as a `(height, width, 3)` uint8 array; `None` for tasks
    /// that do not draw.
    fn render<'py>(&self, py: Python<'py>, width: u32, height: u32) -> PyResult<Option<Bound<'py, PyArray3<u8>>>> {
        let Some(frame) = py.detach(|| self.with(|e| e.render(width, height))).map_err(to_py)? else {
            return Ok(None);
        };
        let image = PyArray1::from_vec(py, frame.rgb);
        Ok(Some(image.reshape([frame.height as usize, frame.width as usize, 3])?))
    }

    /// The task's own sensors' latest images (`tactile_left`, `tactile_right` when the task's
    /// `tactile` setting is on), each `(height, width, 3)` uint8.
    fn sensor_images<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for (name, frame) in self.with(|e| e.sensor_images()) {
            let image = PyArray1::from_vec(py, frame.rgb).reshape([frame.height as usize, frame.width as usize, 3])?;
            dict.set_item(name, image)?;
        }
        Ok(dict)
    }

    /// Starts an episode; returns the first observation (a new float32 array).
    fn reset<'py>(&self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let obs = py.detach(|| self.with(|e| e.reset(seed))).map_err(to_py)?;
        Ok(PyArray1::from_vec(py, obs))
    }

    /// One control step: `(observation, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, Bound<'py, PyDict>)> {
        let action = action_vec(&action)?;
        let step = py.detach(|| self.with(|e| e.step(&action))).map_err(to_py)?;
        let info = info_dict(py, &step.info)?;
        Ok((PyArray1::from_vec(py, step.observation), f64::from(step.reward), step.terminated, step.truncated, info))
    }

    /// Seconds per step of `steps` steps of `action` run inside Rust (resetting from `seed`, `seed
    /// + 1`, ... as episodes end): the Rust-side figure the Python overhead is measured against.
    fn time_steps(&self, py: Python<'_>, steps: usize, action: PyReadonlyArray1<'_, f32>, seed: u64) -> PyResult<f64> {
        let action = action_vec(&action)?;
        py.detach(|| {
            self.with(|e| {
                let mut episode = seed;
                e.reset(episode)?;
                let started = std::time::Instant::now();
                for _ in 0..steps {
                    let step = e.step(&action)?;
                    if step.terminated || step.truncated {
                        episode += 1;
                        e.reset(episode)?;
                    }
                }
                Ok(started.elapsed().as_secs_f64() / steps.max(1) as f64)
            })
        })
        .map_err(to_py)
    }

    /// Rewards had the desired goals been `desired`: achieved and desired goals as `(N, g)`
    /// float32 arrays (or one goal each as `(g,)`), `infos` the steps' info dicts.
    fn goal_rewards<'py>(
        &self,
        py: Python<'py>,
        achieved: PyReadonlyArray2<'py, f32>,
        desired: PyReadonlyArray2<'py, f32>,
        infos: &Bound<'py, PyList>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let (n, g) = (achieved.shape()[0], achieved.shape()[1]);
        if desired.shape() != [n, g] || infos.len() != n {
            return Err(PyValueError::new_err(format!(
                "compute_reward: achieved goals {:?}, desired goals {:?} and {} infos: expected the same number of each, goals of one length",
                achieved.shape(),
                desired.shape(),
                infos.len()
            )));
        }
        let infos: Vec<Info> = infos.iter().map(|d| info_from_dict(d.cast::<PyDict>()?)).collect::<PyResult<_>>()?;
        let (a, d) = (achieved.as_array(), desired.as_array());
        let rewards = self.with(|e| {
            (0..n)
                .map(|i| {
                    let (ai, di) = (a.row(i).to_vec(), d.row(i).to_vec());
                    e.goal_reward(&ai, &di, &infos[i])
                })
                .collect::<Result<Vec<f32>, EnvError>>()
        });
        Ok(PyArray1::from_vec(py, rewards.map_err(to_py)?))
    }
}

/// N copies of one task stepped on threads, restarting ended episodes in the same step.
#[pyclass(module = "mason._core")]
struct VecEnv {
    inner: Mutex<mason_gym::VecEnv>,
    max_episode_steps: usize,
}

#[pymethods]
impl VecEnv {
    /// `VecEnv(task, num_envs, threads=None, config_toml=None)`; threads default to the cores.
    #[new]
    #[pyo3(signature = (task, num_envs, threads = None, config_toml = None))]
    fn new(task: &str, num_envs: usize, threads: Option<usize>, config_toml: Option<&str>) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let max = mason_model::limits::MAX_THREADS;
        if let Some(t) = threads.filter(|t| !(1..=max).contains(t)) {
            return Err(PyValueError::new_err(format!("threads = {t}: expected 1 to {max}")));
        }
        let envs = (0..num_envs).map(|_| mason_env::make(task, config_toml)).collect::<Result<Vec<_>, _>>();
        let envs = envs.map_err(to_py)?;
        let max_episode_steps = envs[0].max_episode_steps();
        let threads =
            threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).min(num_envs);
        let inner = mason_gym::VecEnv::new(envs, threads).map_err(to_py)?;
        Ok(Self { inner: Mutex::new(inner), max_episode_steps })
    }

    /// Each environment's episode length T, in control steps.
    #[getter]
    fn max_episode_steps(&self) -> usize {
        self.max_episode_steps
    }

    /// `(low, high)` of one environment's observation space, float32.
    fn observation_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let env = self.lock();
        let s = env.spaces().0;
        (PyArray1::from_slice(py, &s.low), PyArray1::from_slice(py, &s.high))
    }

    /// `(low, high)` of one environment's action space, float32.
    fn action_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let env = self.lock();
        let s = env.spaces().1;
        (PyArray1::from_slice(py, &s.low), PyArray1::from_slice(py, &s.high))
    }

    /// Resets every environment (environment `i`'s first episode gets seed `seed + i`); returns
    /// the `(N, obs_dim)` observations.
    fn reset<'py>(&self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let obs = py.detach(|| self.lock().reset(seed)).map_err(to_py)?;
        PyArray2::from_vec2(py, &obs).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// Seconds per step of all N environments, `steps` times with `actions`, inside Rust.
    fn time_steps(&self, py: Python<'_>, steps: usize, actions: PyReadonlyArray2<'_, f32>, seed: u64) -> PyResult<f64> {
        let actions: Vec<Vec<f32>> = actions.as_array().rows().into_iter().map(|r| r.to_vec()).collect();
        py.detach(|| {
            let mut env = self.lock();
            env.reset(seed)?;
            let started = std::time::Instant::now();
            for _ in 0..steps {
                env.step(&actions)?;
            }
            Ok(started.elapsed().as_secs_f64() / steps.max(1) as f64)
        })
        .map_err(to_py)
    }

    /// Steps all with `(N, act_dim)` float32 actions. Returns `(observations, rewards,
    /// terminated, truncated, final_observations, infos)`: where an episode ended, its row of
    /// `observations` is the next episode's first and `final_observations` holds the last one
    /// (zeros elsewhere); `infos` maps each key to `(values, present)` arrays, the keys of ended
    /// episodes under `"final_info"`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyDict>,
    )> {
        let actions: Vec<Vec<f32>> = actions.as_array().rows().into_iter().map(|r| r.to_vec()).collect();
        let steps = py.detach(|| self.lock().step(&actions)).map_err(to_py)?;
        let n = steps.len();
        let dim = steps.first().map_or(0, |s| s.step.observation.len());
        let mut observations = Vec::with_capacity(n);
        let mut final_observations = Vec::with_capacity(n);
        let (mut rewards, mut terminated, mut truncated) = (Vec::new(), Vec::new(), Vec::new());
        // key → (values, present), for running and for ended episodes.
        let mut running: BTreeMap<&str, (Vec<f64>, Vec<bool>)> = BTreeMap::new();
        let mut ended: BTreeMap<&str, (Vec<f64>, Vec<bool>)> = BTreeMap::new();
        for (i, s) in steps.into_iter().enumerate() {
            rewards.push(f64::from(s.step.reward));
            terminated.push(s.step.terminated);
            truncated.push(s.step.truncated);
            let table = if s.reset_observation.is_some() { &mut ended } else { &mut running };
            for (key, value) in s.step.info {
                let (values, present) = table.entry(key).or_insert_with(|| (vec![0.0; n], vec![false; n]));
                values[i] = value;
                present[i] = true;
            }
            match s.reset_observation {
                Some(first) => {
                    final_observations.push(s.step.observation);
                    observations.push(first);
                }
                None => {
                    final_observations.push(vec![0.0; dim]);
                    observations.push(s.step.observation);
                }
            }
        }
        let table_dict = |table: BTreeMap<&str, (Vec<f64>, Vec<bool>)>| -> PyResult<Bound<'py, PyDict>> {
            let dict = PyDict::new(py);
            for (key, (values, present)) in table {
                // `is_success` wherever a step reports its distance, as for one env.
                if key == mason_env::info::DISTANCE_M {
                    let success: Vec<bool> = values.iter().map(|d| *d < SUCCESS_DISTANCE_M).collect();
                    dict.set_item(
                        "is_success",
                        (PyArray1::from_vec(py, success), PyArray1::from_vec(py, present.clone())),
                    )?;
                }
                dict.set_item(key, (PyArray1::from_vec(py, values), PyArray1::from_vec(py, present)))?;
            }
            Ok(dict)
        };
        let infos = table_dict(running)?;
        infos.set_item("final_info", table_dict(ended)?)?;
        let array2 =
            |rows: Vec<Vec<f32>>| PyArray2::from_vec2(py, &rows).map_err(|e| PyRuntimeError::new_err(e.to_string()));
        Ok((
            array2(observations)?,
            PyArray1::from_vec(py, rewards),
            PyArray1::from_vec(py, terminated),
            PyArray1::from_vec(py, truncated),
            array2(final_observations)?,
            infos,
        ))
    }
}

impl VecEnv {
    fn lock(&self) -> std::sync::MutexGuard<'_, mason_gym::VecEnv> {
        self.inner.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

/// The registered tasks: `[(name, description, uses_physics)]`.
/// A trained deterministic policy: `mason train`'s actor, with the observation statistics it was
/// trained with, as `mason eval` and `mason build --policy` load it.
#[pyclass(module = "mason._core")]
struct Policy {
    /// Boxed: the agent's tensors are aligned to 64 bytes, more than a Python object's memory.
    agent: Mutex<Box<mason_td3::Td3>>,
}

#[pymethods]
impl Policy {
    /// `Policy.load(path)`: a shipped policy's folder (`assets/policies/place-gnd`), a run folder
    /// (its latest checkpoint) or a `policy_<steps>.safetensors` file.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        let device = burn::tensor::Device::flex();
        let agent =
            mason_td3::load_policy(&path, &device).map_err(|e| PyValueError::new_err(mason_gym::with_causes(&e)))?;
        Ok(Self { agent: Mutex::new(Box::new(agent)) })
    }

    /// `(observation_dim, action_dim)`.
    #[getter]
    fn dims(&self) -> (usize, usize) {
        self.agent.lock().unwrap_or_else(|p| p.into_inner()).dims()
    }

    /// The actions (float32 in [−1, 1]) for a `[n, observation_dim]` batch of observations.
    fn act_batch<'py>(
        &self,
        py: Python<'py>,
        observations: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (n, width) = (observations.shape()[0], observations.shape()[1]);
        let flat: Vec<f32> = observations.as_array().iter().copied().collect();
        if flat.iter().any(|v| !v.is_finite()) {
            return Err(PyValueError::new_err("observations hold NaN or infinite values"));
        }
        let (actions, act_dim) = py
            .detach(|| {
                let agent = self.agent.lock().unwrap_or_else(|p| p.into_inner());
                let (obs_dim, act_dim) = agent.dims();
                if width != obs_dim {
                    return Err(format!("observations of {width} values: this policy takes {obs_dim}"));
                }
                Ok((agent.act(&flat, n), act_dim))
            })
            .map_err(PyValueError::new_err)?;
        PyArray1::from_vec(py, actions).reshape([n, act_dim])
    }
}

#[pyfunction]
fn tasks() -> Vec<(&'static str, &'static str, bool, usize)> {
    mason_env::TASKS.iter().map(|t| (t.name, t.description, t.physics, t.steps)).collect()
}

fn model_error(e: mason_model::ModelError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Parses and checks a construction plan (`format` "json" or "toml") against the default part
/// library and limits; returns it as canonical JSON.
#[pyfunction]
#[pyo3(signature = (text, format = "json", origin = "<python>"))]
fn parse_plan(text: &str, format: &str, origin: &str) -> PyResult<String> {
    let plan = match format {
        "json" => mason_model::Plan::from_json_str(text, origin),
        "toml" => mason_model::Plan::from_toml_str(text, origin),
        other => return Err(PyValueError::new_err(format!("{origin}: format `{other}`: expected json or toml"))),
    }
    .map_err(model_error)?;
    plan.check(&mason_model::PartLibrary::default(), &mason_model::PlanLimits::default(), origin)
        .map_err(model_error)?;
    Ok(plan.to_json())
}

/// Will it stand? Settles a structure (JSON: a plan, COMPAS boxes or frames, or a list of
/// blocks) for `seconds` and returns the stability report as JSON; with `in_order`, settles every
/// partial structure of the plan order and returns the sequence report (the first step that
/// fails, if any).
#[pyfunction]
#[pyo3(signature = (text, origin = "<python>", seconds = None, max_displacement_mm = None, max_rotation_deg = None, in_order = false))]
fn stability(
    py: Python<'_>,
    text: &str,
    origin: &str,
    seconds: Option<f32>,
    max_displacement_mm: Option<f32>,
    max_rotation_deg: Option<f32>,
    in_order: bool,
) -> PyResult<String> {
    let blocks = mason_stability::blocks_from_json(text, origin, &mason_model::PartLibrary::default())
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let defaults = mason_stability::StabilityConfig::default();
    let config = mason_stability::StabilityConfig {
        seconds: seconds.unwrap_or(defaults.seconds),
        max_displacement_mm: max_displacement_mm.unwrap_or(defaults.max_displacement_mm),
        max_rotation_deg: max_rotation_deg.unwrap_or(defaults.max_rotation_deg),
        ..defaults
    };
    let json = |r: Result<String, serde_json::Error>| r.map_err(|e| PyRuntimeError::new_err(e.to_string()));
    if in_order {
        let report = py.detach(|| mason_stability::sequence(&blocks, &config)).map_err(stability_error)?;
        json(serde_json::to_string(&report))
    } else {
        let report = py.detach(|| mason_stability::settle(&blocks, &config)).map_err(stability_error)?;
        json(serde_json::to_string(&report))
    }
}

/// Bad input is a ValueError, as the parsers raise it; a simulation that failed is not.
fn stability_error(e: mason_stability::StabilityError) -> PyErr {
    match e {
        mason_stability::StabilityError::Invalid { .. } | mason_stability::StabilityError::Model(_) => {
            PyValueError::new_err(e.to_string())
        }
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// Can the robot build it? Builds a structure (JSON, as [`stability`] takes it) in its order with
/// the UR10 (`mason build`): `policy`, a shipped policy's directory or a run, places each part
/// instead of the scripted placer. Returns the constructability report as JSON.
#[pyfunction]
#[pyo3(signature = (text, origin = "<python>", policy = None))]
fn build(text: &str, origin: &str, policy: Option<std::path::PathBuf>) -> PyResult<String> {
    let blocks = mason_stability::blocks_from_json(text, origin, &mason_model::PartLibrary::default())
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let (library, plan) = mason_stability::plan_from_blocks(origin, &blocks);
    let mut placer: Box<dyn mason_construct::Placer> = match &policy {
        None => Box::new(mason_construct::ScriptedPlacer),
        Some(path) => {
            let (observation_dim, act) =
                mason_td3::policy_fn(path).map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?;
            let placer = mason_construct::PolicyPlacer::new(path.display().to_string(), observation_dim, act)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            Box::new(placer)
        }
    };
    let failed = |e: mason_construct::ConstructError| match e {
        mason_construct::ConstructError::Plan(_) | mason_construct::ConstructError::Config(_) => {
            PyValueError::new_err(e.to_string())
        }
        other => PyRuntimeError::new_err(other.to_string()),
    };
    let mut builder = mason_construct::Builder::with_library(Default::default(), library).map_err(failed)?;
    // A policy is not `Send`, so the build holds the interpreter.
    let report = builder.build(&plan, placer.as_mut(), &mut |_, _| {}).map_err(failed)?;
    serde_json::to_string(&report).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// In what order can it be built? Finds an order of the structure's parts (JSON, as [`stability`]
/// takes it; their order only breaks ties) in which every partial structure stands and, with
/// `robot`, the UR10 places every part. Returns the search's report as JSON.
#[pyfunction]
#[pyo3(signature = (text, origin = "<python>", robot = true))]
fn order(py: Python<'_>, text: &str, origin: &str, robot: bool) -> PyResult<String> {
    let blocks = mason_stability::blocks_from_json(text, origin, &mason_model::PartLibrary::default())
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let config = mason_order::OrderConfig { robot, ..Default::default() };
    let report = py.detach(|| mason_order::find_order(&blocks, &config, &mason_stability::Cancel::new())).map_err(
        |e| match e {
            mason_order::OrderError::Stability(e) => stability_error(e),
            other => PyRuntimeError::new_err(other.to_string()),
        },
    )?;
    serde_json::to_string(&report).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add_class::<Policy>()?;
    m.add_function(wrap_pyfunction!(tasks, m)?)?;
    m.add_function(wrap_pyfunction!(parse_plan, m)?)?;
    m.add_function(wrap_pyfunction!(stability, m)?)?;
    m.add_function(wrap_pyfunction!(build, m)?)?;
    m.add_function(wrap_pyfunction!(order, m)?)?;
    m.add("SUCCESS_DISTANCE_M", SUCCESS_DISTANCE_M)?;
    // The stability check's defaults, as the CLI and the Hops components take them.
    let stability = mason_stability::StabilityConfig::default();
    m.add("STABILITY_DEFAULTS", (stability.seconds, stability.max_displacement_mm, stability.max_rotation_deg))?;
    Ok(())
}

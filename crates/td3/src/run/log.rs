//! What a run writes as it goes: `metrics.jsonl` (every record), `train.csv` and `eval.csv`, and a
//! TensorBoard event file with stable-baselines3's tag names.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::EvalReport;
use crate::tensorboard::EventWriter;

/// Training figures since the previous row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainRow {
    /// Environment steps so far.
    pub step: u64,
    /// Wall-clock seconds of training so far (across resumes).
    pub time_s: f64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Mean return of the last 100 episodes (SB3's `rollout/ep_rew_mean`).
    pub ep_rew_mean: Option<f64>,
    /// Mean length of the last 100 episodes.
    pub ep_len_mean: Option<f64>,
    /// Mean final error of the last 100 episodes, for tasks that report one.
    pub ep_final_error_m: Option<f64>,
    /// Mean actor loss of the gradient steps since the last row.
    pub actor_loss: Option<f64>,
    /// Mean critic loss of the gradient steps since the last row.
    pub critic_loss: Option<f64>,
    /// Learning rate in force.
    pub learning_rate: f64,
    /// Gradient steps so far.
    pub n_updates: u64,
    /// Environment steps per second since the last row, training included.
    pub fps: f64,
    /// Mean behaviour-cloning term of the actor updates since the last row, when cloning.
    #[serde(default)]
    pub bc_loss: Option<f64>,
    /// Mean share of each batch the cloning term applied to (labelled, passing the Q filter).
    #[serde(default)]
    pub bc_share: Option<f64>,
    /// Seconds since the last row spent stepping the environments.
    #[serde(default)]
    pub env_steps_s: Option<f64>,
    /// Seconds since the last row spent in gradient steps, sampling included (with
    /// `overlap_rollouts` partly beside the rollouts, so the two can add up to more than the
    /// interval).
    #[serde(default)]
    pub update_s: Option<f64>,
}

/// One line of `metrics.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Record {
    /// Training progress.
    Train(TrainRow),
    /// An evaluation (without its per-episode list).
    Eval(EvalReport),
}

impl Record {
    /// The environment step it was logged at.
    pub fn step(&self) -> u64 {
        match self {
            Self::Train(r) => r.step,
            Self::Eval(r) => r.step,
        }
    }
}

/// The run directory's log files, open for appending.
pub struct RunLog {
    dir: PathBuf,
    jsonl: BufWriter<File>,
    train_csv: BufWriter<File>,
    eval_csv: BufWriter<File>,
    /// Created with the first scalars, so that a run refused after it opened its logs (a
    /// complete run resumed without `--steps`) leaves no empty event file.
    events: Option<EventWriter>,
    resumed_at: Option<u64>,
}

const TRAIN_HEADER: &str = "step,time_s,episodes,ep_rew_mean,ep_len_mean,ep_final_error_m,actor_loss,critic_loss,\
                            learning_rate,n_updates,fps,bc_loss,bc_share,env_steps_s,update_s";
const EVAL_HEADER: &str = "step,episodes,mean_reward,mean_cost,mean_ep_length,final_error_m,median_final_error_m,success_rate,train_time_s,\
     mean_discounted_return,mean_q_start";

impl RunLog {
    /// Opens the logs of `dir`. A resumed run (`resumed_at`) first drops what was logged after its
    /// checkpoint, since that stretch is about to be computed again.
    pub fn open(dir: &Path, resumed_at: Option<u64>) -> std::io::Result<Self> {
        let step = resumed_at.unwrap_or(0);
        let keep_jsonl = |line: &str| serde_json::from_str::<Record>(line).is_ok_and(|r| r.step() <= step);
        let keep_csv =
            |line: &str| line.split(',').next().and_then(|s| s.parse::<u64>().ok()).is_some_and(|s| s <= step);
        let jsonl = open_truncated(&dir.join("metrics.jsonl"), None, &keep_jsonl)?;
        let train_csv = open_truncated(&dir.join("train.csv"), Some(TRAIN_HEADER), &keep_csv)?;
        let eval_csv = open_truncated(&dir.join("eval.csv"), Some(EVAL_HEADER), &keep_csv)?;
        Ok(Self { dir: dir.to_owned(), jsonl, train_csv, eval_csv, events: None, resumed_at })
    }

    fn events(&mut self) -> std::io::Result<&mut EventWriter> {
        if self.events.is_none() {
            self.events = Some(EventWriter::create(&self.dir, self.resumed_at)?);
        }
        Ok(self.events.as_mut().expect("created above"))
    }

    /// The run directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Logs training progress.
    pub fn train(&mut self, row: &TrainRow) -> std::io::Result<()> {
        writeln!(self.jsonl, "{}", serde_json::to_string(&Record::Train(row.clone()))?)?;
        let o = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
        writeln!(
            self.train_csv,
            "{},{:.3},{},{},{},{},{},{},{},{},{:.1},{},{},{},{}",
            row.step,
            row.time_s,
            row.episodes,
            o(row.ep_rew_mean),
            o(row.ep_len_mean),
            o(row.ep_final_error_m),
            o(row.actor_loss),
            o(row.critic_loss),
            row.learning_rate,
            row.n_updates,
            row.fps,
            o(row.bc_loss),
            o(row.bc_share),
            o(row.env_steps_s),
            o(row.update_s)
        )?;
        let mut scalars = vec![
            ("time/fps", row.fps),
            ("train/learning_rate", row.learning_rate),
            ("train/n_updates", row.n_updates as f64),
        ];
        let optional = [
            ("rollout/ep_rew_mean", row.ep_rew_mean),
            ("rollout/ep_len_mean", row.ep_len_mean),
            ("rollout/final_error_m", row.ep_final_error_m),
            ("train/actor_loss", row.actor_loss),
            ("train/critic_loss", row.critic_loss),
            ("train/bc_loss", row.bc_loss),
            ("train/bc_share", row.bc_share),
            ("time/env_steps_s", row.env_steps_s),
            ("time/update_s", row.update_s),
        ];
        scalars.extend(optional.iter().filter_map(|(k, v)| v.map(|v| (*k, v))));
        self.events()?.scalars(row.step, &scalars)?;
        self.flush()
    }

    /// Logs an evaluation.
    pub fn eval(&mut self, report: &EvalReport) -> std::io::Result<()> {
        let summary = EvalReport { per_episode: Vec::new(), ..report.clone() };
        writeln!(self.jsonl, "{}", serde_json::to_string(&Record::Eval(summary))?)?;
        let o = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
        writeln!(
            self.eval_csv,
            "{},{},{},{},{},{},{},{},{},{},{}",
            report.step,
            report.episodes,
            report.mean_reward,
            report.mean_cost,
            report.mean_ep_length,
            o(report.final_error_m),
            o(report.median_final_error_m),
            o(report.success_rate),
            o(report.train_time_s),
            report.mean_discounted_return,
            o(report.mean_q_start)
        )?;
        let mut scalars = vec![
            ("eval/mean_reward", report.mean_reward),
            ("eval/mean_cost", report.mean_cost),
            ("eval/mean_ep_length", report.mean_ep_length),
        ];
        if let (Some(e), Some(s)) = (report.final_error_m, report.success_rate) {
            scalars.extend([("eval/final_error_m", e), ("eval/success_rate", s)]);
        }
        // Every column of eval.csv (issue 41: the median, the discounted return and the critic's
        // value never reached TensorBoard).
        scalars.push(("eval/mean_discounted_return", report.mean_discounted_return));
        let optional =
            [("eval/median_final_error_m", report.median_final_error_m), ("eval/mean_q_start", report.mean_q_start)];
        scalars.extend(optional.iter().filter_map(|(k, v)| v.map(|v| (*k, v))));
        self.events()?.scalars(report.step, &scalars)?;
        self.flush()
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.jsonl.flush()?;
        self.train_csv.flush()?;
        self.eval_csv.flush()?;
        self.events.as_mut().map_or(Ok(()), EventWriter::flush)
    }
}

/// A run's metrics that cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file cannot be read (is the folder a run directory made by `mason train`?).
    #[error("{}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The reason.
        source: std::io::Error,
    },
    /// A line is not a record.
    #[error("{} line {line}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Its line, from 1.
        line: usize,
        /// The reason.
        source: serde_json::Error,
    },
    /// A TensorBoard event file that does not decode.
    #[error("{}: {what}", path.display())]
    Events {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the byte offset.
        what: String,
    },
}

/// Every record of a run: its `metrics.jsonl`, or, in a folder that keeps only the CSVs (the runs
/// under `docs/`), `train.csv` and `eval.csv`. The CSVs round `time_s` to milliseconds and `fps`
/// to a tenth, and hold no `max_disturbance_m`.
pub fn read_records(dir: &Path) -> Result<Vec<Record>, LogError> {
    let path = dir.join("metrics.jsonl");
    if !path.exists() && dir.join("eval.csv").exists() {
        return read_csv_records(dir);
    }
    let text = std::fs::read_to_string(&path).map_err(|source| LogError::Read { path: path.clone(), source })?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|source| LogError::Parse { path: path.clone(), line: i + 1, source })
        })
        .collect()
}

/// The records of `train.csv` (if there is one) and `eval.csv`, in step order.
fn read_csv_records(dir: &Path) -> Result<Vec<Record>, LogError> {
    let mut records = Vec::new();
    for (file, kind) in [("train.csv", "train"), ("eval.csv", "eval")] {
        let path = dir.join(file);
        if kind == "train" && !path.exists() {
            continue;
        }
        let text = std::fs::read_to_string(&path).map_err(|source| LogError::Read { path: path.clone(), source })?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let mut row = serde_json::Map::new();
            row.insert("kind".into(), kind.into());
            for (key, cell) in header.iter().zip(line.split(',')) {
                row.insert((*key).into(), csv_value(cell));
            }
            if kind == "eval" {
                row.insert("per_episode".into(), serde_json::Value::Array(Vec::new()));
            }
            let record = serde_json::from_value(row.into()).map_err(|source| LogError::Parse {
                path: path.clone(),
                line: i + 2,
                source,
            })?;
            records.push(record);
        }
    }
    records.sort_by_key(Record::step);
    Ok(records)
}

/// A CSV cell as the JSON value it was written from: empty is null (an absent figure).
fn csv_value(cell: &str) -> serde_json::Value {
    if cell.is_empty() {
        return serde_json::Value::Null;
    }
    if let Ok(n) = cell.parse::<u64>() {
        return n.into();
    }
    cell.parse::<f64>().ok().and_then(serde_json::Number::from_f64).map_or_else(|| cell.into(), Into::into)
}

/// Opens `path` for appending after keeping only the lines `keep` accepts (and the header).
fn open_truncated(path: &Path, header: Option<&str>, keep: &dyn Fn(&str) -> bool) -> std::io::Result<BufWriter<File>> {
    let old = std::fs::read_to_string(path).unwrap_or_default();
    let mut text = String::new();
    if let Some(h) = header {
        text.push_str(h);
        text.push('\n');
    }
    for line in old.lines().filter(|l| Some(*l) != header && keep(l)) {
        text.push_str(line);
        text.push('\n');
    }
    std::fs::write(path, text)?;
    Ok(BufWriter::new(OpenOptions::new().append(true).open(path)?))
}

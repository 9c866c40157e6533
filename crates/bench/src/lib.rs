//! What every benchmark suite shares. Each crate keeps its own scenarios as library code (a
//! `bench` module, or `mason_sim::scenarios`); the `mason bench` command only parses options and
//! prints their reports.
//!
//! - [`Median`]: the median of several runs, with the runs (these machines are shared and noisy).
//! - [`cpu_name`]: the CPU's model and wide vector units, printed beside every figure.
//! - [`run_peer`]: a Python peer benchmark (SB3 + PyTorch) run in the same session, its JSON read.
//!
//! ```
//! let m = mason_bench::median(vec![3.0, 1.0, 2.0]);
//! assert_eq!(m.median, 2.0);
//! assert_eq!(m.runs, [3.0, 1.0, 2.0]);
//! ```

use std::path::Path;

use serde::Serialize;

/// The median of several runs, and the runs in the order they ran.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Median {
    /// The middle run (the upper middle of an even count).
    pub median: f64,
    /// Every run.
    pub runs: Vec<f64>,
}

/// The median of `runs`; NaN sorts last. An empty list has a NaN median.
pub fn median(runs: Vec<f64>) -> Median {
    let mut sorted = runs.clone();
    sorted.sort_by(f64::total_cmp);
    Median { median: sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN), runs }
}

/// The CPU's model name (from /proc/cpuinfo) and its wide vector units, for the figures beside it.
pub fn cpu_name() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = info
        .lines()
        .find_map(|l| l.strip_prefix("model name").and_then(|r| r.split_once(':')).map(|(_, m)| m.trim().to_owned()))
        .unwrap_or_else(|| "unknown CPU".into());
    let flags: Vec<&str> =
        info.lines().find(|l| l.starts_with("flags")).map_or(vec![], |l| l.split_whitespace().collect());
    let wide: Vec<&str> = ["avx2", "avx512f", "amx_tile"].into_iter().filter(|f| flags.contains(f)).collect();
    format!("{model} ({})", wide.join(", "))
}

/// A peer benchmark that did not run or did not print JSON.
#[derive(Debug, thiserror::Error)]
#[error("the SB3 peer `{command}` failed: {what}")]
pub struct PeerError {
    /// The script and its options.
    pub command: String,
    /// Why: the interpreter's error, the script's stderr, or the JSON error.
    pub what: String,
}

/// Runs a Python peer benchmark (`args`: its script and options) and reads the JSON it prints.
pub fn run_peer(python: &Path, args: &[&str]) -> Result<serde_json::Value, PeerError> {
    let failed = |what: String| PeerError { command: args.join(" "), what };
    let output = std::process::Command::new(python).args(args).output().map_err(|e| failed(e.to_string()))?;
    if !output.status.success() {
        return Err(failed(String::from_utf8_lossy(&output.stderr).into_owned()));
    }
    serde_json::from_slice(&output.stdout).map_err(|e| failed(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_is_the_middle_run_and_keeps_the_runs() {
        assert_eq!(median(vec![5.0, 1.0, 4.0, 2.0]).median, 4.0);
        assert_eq!(median(vec![7.0]).median, 7.0);
        assert!(median(vec![]).median.is_nan());
    }

    #[test]
    fn a_peer_that_fails_is_an_error_naming_it() {
        let error = run_peer(Path::new("/nonexistent/python"), &["peer.py", "--runs", "3"]).unwrap_err();
        assert_eq!(error.command, "peer.py --runs 3");
    }
}

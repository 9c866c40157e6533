//! Mason's benchmark suites, apart from the product crates they time: each suite here runs the
//! scenarios of one crate and returns a report that `mason bench …` prints as JSON, with what every
//! suite shares.
//!
//! - [`Median`]: the median of several runs, with the runs (these machines are shared and noisy).
//! - [`cpu_name`]: the CPU's model and wide vector units, printed beside every figure.
//! - [`run_peer`]: a Python peer benchmark (SB3 + PyTorch) run in the same session, its JSON read.
//! - The suites: [`sim`] (the physics scenes: hold, reach, walls; `mason bench physics`),
//!   [`stability`] and [`server`] (walls settled, Hops requests per second; `mason bench
//!   stability`), [`env`](mod@env) (control steps per second), [`td3`] (gradient steps per second against
//!   the matrix products' ceiling, training throughput), [`recipe`] (the fast recipe against plain
//!   TD3 on a toy goal task), [`construct`] (IK, collision checks, the default build; `mason bench
//!   motion`), [`order`] (the build-order search; `mason bench construction`), [`tactile`] (DIGIT
//!   frames), `tactile_gpu` (the same on the GPU, with the `gpu` feature).
//!
//! ```
//! let m = mason_bench::median(vec![3.0, 1.0, 2.0]);
//! assert_eq!(m.median, 2.0);
//! assert_eq!(m.runs, [3.0, 1.0, 2.0]);
//! ```

pub mod construct;
pub mod env;
pub mod order;
pub mod recipe;
pub mod server;
pub mod sim;
pub mod stability;
pub mod tactile;
#[cfg(feature = "gpu")]
pub mod tactile_gpu;
pub mod td3;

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
    Median { median: mason_gym::upper_median(&runs), runs }
}

/// The CPU's model name, family and model (from /proc/cpuinfo: virtual machines often name only
/// "AMD EPYC", and the family and model tell Zen 1 from Zen 4) and its wide vector units, for the
/// figures beside it.
pub fn cpu_name() -> String {
    cpu_name_in(&std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default())
}

/// [`cpu_name`] from the text of a /proc/cpuinfo.
fn cpu_name_in(info: &str) -> String {
    let field = |name: &str| {
        info.lines().find_map(|l| {
            let (key, value) = l.split_once(':')?;
            (key.trim() == name).then(|| value.trim().to_owned())
        })
    };
    let model = field("model name").unwrap_or_else(|| "unknown CPU".into());
    let flags = field("flags").unwrap_or_default();
    let flags: Vec<&str> = flags.split_whitespace().collect();
    let mut about: Vec<String> = ["avx2", "avx512f", "avx512_bf16", "amx_tile"]
        .into_iter()
        .filter(|f| flags.contains(f))
        .map(str::to_owned)
        .collect();
    if let (Some(family), Some(number)) = (field("cpu family"), field("model")) {
        about.push(format!("family {family} model {number}"));
    }
    if about.is_empty() { model } else { format!("{model} ({})", about.join(", ")) }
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
    fn the_cpu_is_named_with_its_generation_and_wide_units() {
        let zen4 = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 17\n\
                    model name\t: AMD EPYC\nflags\t\t: fpu avx2 avx512f avx512_bf16 avx512vl\n\nprocessor\t: 1\n";
        assert_eq!(cpu_name_in(zen4), "AMD EPYC (avx2, avx512f, avx512_bf16, family 25 model 17)");
        let bare = "model name\t: Some CPU\nflags\t\t: sse2 avx2\n";
        assert_eq!(cpu_name_in(bare), "Some CPU (avx2)");
        assert_eq!(cpu_name_in(""), "unknown CPU");
    }

    #[test]
    fn a_peer_that_fails_is_an_error_naming_it() {
        let error = run_peer(Path::new("/nonexistent/python"), &["peer.py", "--runs", "3"]).unwrap_err();
        assert_eq!(error.command, "peer.py --runs 3");
    }
}

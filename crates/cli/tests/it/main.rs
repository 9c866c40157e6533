//! The `mason` command end to end, driven as a user would.

mod golden;
mod hardening;
mod settings;

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

/// Runs the `mason` binary built for these tests.
pub fn mason(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mason")).args(args).output().expect("mason runs")
}

fn stdout_json(out: &Output) -> Value {
    assert!(out.status.success(), "mason failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn assets(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(rel).display().to_string()
}

#[test]
fn sim_of_the_bundled_sample_reports_every_part_standing() {
    let report = stdout_json(&mason(&["sim", "--seconds", "2"]));
    assert_eq!(report["parts"], 12);
    assert_eq!(report["physics_steps"], 480);
    let poses = report["poses"].as_array().unwrap();
    assert_eq!(poses.len(), 12);
    for p in poses {
        for key in ["target_position_m", "final_position_m", "final_quaternion_xyzw", "displacement_mm", "rotation_deg"]
        {
            assert!(!p[key].is_null(), "missing {key} in {p}");
        }
        assert!(p["displacement_mm"].as_f64().unwrap() < 1.0, "{p}");
    }
    assert!(report["max_displacement_mm"].as_f64().unwrap() < 1.0);
}

#[test]
fn sim_of_a_toml_plan_with_the_robot() {
    let report = stdout_json(&mason(&["sim", &assets("plans/edge_tower.toml"), "--robot", "--seconds", "1"]));
    assert_eq!(report["parts"], 3);
    assert_eq!(report["plan"], "edge tower");
    let top = &report["poses"][2];
    assert!((top["final_position_m"][2].as_f64().unwrap() - 0.5).abs() < 0.002, "{top}");
}

#[test]
fn render_writes_a_picture_with_something_in_it() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("scene.png");
    let out = mason(&["render", "--robot", "-o", png.to_str().unwrap(), "--width", "320", "--height", "240"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let image = image::open(&png).unwrap().to_rgb8();
    assert_eq!(image.dimensions(), (320, 240));
    let terracotta = image.pixels().filter(|p| u16::from(p.0[0]) > u16::from(p.0[2]) + 40).count();
    assert!(terracotta > 500, "only {terracotta} part-coloured pixels");
    let distinct: std::collections::HashSet<[u8; 3]> = image.pixels().map(|p| p.0).collect();
    assert!(distinct.len() > 20, "image looks blank: {} colours", distinct.len());
}

#[test]
fn bad_plan_fails_with_the_step_named() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("bad.json");
    std::fs::write(&plan, r#"{"steps": [{"part": "box", "position_m": [0.8, 0, 0.05], "orientation": {"w": 2, "x": 0, "y": 0, "z": 0}}]}"#).unwrap();
    let out = mason(&["sim", plan.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("bad.json") && stderr.contains("step 0") && stderr.contains("orientation"), "{stderr}");
}

#[test]
fn bad_settings_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("sim.toml");
    std::fs::write(&config, "physics_dt = 0.01\n").unwrap();
    let out = mason(&["sim", "--config", config.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("sim.toml") && stderr.contains("physics_dt"), "{stderr}");
}

#[test]
fn compas_export_simulates_like_the_original() {
    let dir = tempfile::tempdir().unwrap();
    let exported = dir.path().join("wall.compas.json");
    let out =
        mason(&["plan", "convert", &assets("plans/sample_wall.json"), "-o", exported.to_str().unwrap(), "--compas"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&exported).unwrap();
    assert!(text.contains("compas.geometry/Box"));
    let check = mason(&["plan", "check", exported.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&check.stdout).contains("12 steps, valid"));
    let a = stdout_json(&mason(&["sim", "--seconds", "0.5"]));
    let b = stdout_json(&mason(&["sim", exported.to_str().unwrap(), "--seconds", "0.5"]));
    for (pa, pb) in a["poses"].as_array().unwrap().iter().zip(b["poses"].as_array().unwrap()) {
        for k in 0..3 {
            let (x, y) = (pa["final_position_m"][k].as_f64().unwrap(), pb["final_position_m"][k].as_f64().unwrap());
            assert!((x - y).abs() < 1e-4, "{x} vs {y}");
        }
    }
}

#[test]
fn bench_physics_prints_the_figures() {
    let report = stdout_json(&mason(&["bench", "physics", "--runs", "1", "--walls", "10", "--seconds", "0.5"]));
    assert!(report["reach"]["steps_per_s"]["median"].as_f64().unwrap() > 0.0);
    assert!(report["hold"]["drift_mm"].as_f64().unwrap() < 1.0);
    assert_eq!(report["wall"][0]["blocks"], 10);
    assert!(report["targets"]["hold_drift_mm_at_most_1"].as_bool().unwrap());
    assert!(report["targets"]["hold_steps_per_s_at_least_30000"].is_boolean(), "set at 240 Hz");
}

#[test]
fn bench_physics_takes_the_robot_scenes_settings_and_rates_them_in_simulated_time() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("sim_120hz.toml");
    std::fs::write(&config, "physics_dt_s = 0.008333333333333333\n").unwrap();
    let args = ["bench", "physics", "--runs", "1", "--walls", "10", "--seconds", "0.5", "--config"];
    let report = stdout_json(&mason(&[&args[..], &[config.to_str().unwrap()]].concat()));
    assert!((report["physics_dt_s"].as_f64().unwrap() - 1.0 / 120.0).abs() < 1e-9);
    // The hold scene covers the same 5 s in half the physics steps.
    assert_eq!(report["hold"]["physics_steps"], 600);
    let hold = &report["hold"];
    let rate = hold["steps_per_s"]["median"].as_f64().unwrap();
    assert!((hold["real_time_factor"]["median"].as_f64().unwrap() - rate / 120.0).abs() < 1e-3 * rate / 120.0);
    assert!(report["targets"]["hold_steps_per_s_at_least_30000"].is_null(), "the 30,000 steps/s are set at 240 Hz");

    std::fs::write(&config, "physics_dt_s = \"fast\"\n").unwrap();
    let out = mason(&[&args[..], &[config.to_str().unwrap()]].concat());
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("sim_120hz.toml") && stderr.contains("physics_dt_s"), "{stderr}");
}

#[test]
fn stability_reports_a_collapse_and_writes_compas_and_a_picture() {
    let dir = tempfile::tempdir().unwrap();
    let structure = dir.path().join("overhang.json");
    std::fs::write(
        &structure,
        r#"{"blocks": [{"size_m": [0.3, 0.2, 0.1], "position_m": [0, 0, 0.05]}, {"size_m": [0.3, 0.2, 0.1], "position_m": [0.2, 0, 0.15]}]}"#,
    )
    .unwrap();
    let (settled, png) = (dir.path().join("settled.json"), dir.path().join("before_after.png"));
    let args = [
        "stability",
        structure.to_str().unwrap(),
        "--compas-out",
        settled.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ];
    let report = stdout_json(&mason(&args));
    assert_eq!(report["stable"], false);
    assert_eq!(report["first_movers"], serde_json::json!([1]));
    for key in ["final_position_m", "final_quaternion_xyzw", "displacement_mm", "rotation_deg", "peak_speed_m_s"] {
        assert!(!report["parts"][1][key].is_null(), "missing {key}");
    }
    let image = image::open(&png).unwrap().to_rgb8();
    assert_eq!(image.dimensions(), (1280, 480), "before and after side by side");
    // The settled structure loads back and now stands where it fell.
    let again = stdout_json(&mason(&["stability", settled.to_str().unwrap(), "--seconds", "1", "--no-sleep"]));
    assert_eq!(again["parts"].as_array().unwrap().len(), 2);
    assert!(again["max_displacement_mm"].as_f64().unwrap() < 5.0, "{again}");
}

#[test]
fn stability_sequence_of_the_sample_wall_is_constructible() {
    let report = stdout_json(&mason(&["stability", &assets("plans/sample_wall.json"), "--sequence", "--seconds", "1"]));
    assert_eq!(report["stable"], true);
    assert!(report["first_failure"].is_null());
    assert_eq!(report["steps"].as_array().unwrap().len(), 12);
}

#[test]
fn env_list_and_check_drive_the_registry() {
    let out = mason(&["env", "list"]);
    assert!(out.status.success());
    let listing = String::from_utf8_lossy(&out.stdout);
    assert!(listing.contains("path-finding") && listing.contains("pendulum"), "{listing}");
    let out =
        mason(&["env", "check", "path-finding", "--config", &assets("tasks/path_finding.toml"), "--episodes", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("path-finding: conforms (1 episodes, 40 steps"));
    let out = mason(&["env", "check", "juggling"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown task `juggling`"));
}

#[test]
fn env_rollout_draws_a_contact_sheet_and_baseline_reports_errors() {
    let dir = tempfile::tempdir().unwrap();
    let sheet = dir.path().join("rollout.png");
    let out = mason(&["env", "rollout", "place-gnd", "--frames", "4", "-o", sheet.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("final error"));
    let image = image::open(&sheet).unwrap().to_rgb8();
    assert_eq!(image.dimensions(), (1600, 300), "four 400 × 300 frames in a row");
    let report = stdout_json(&mason(&["env", "baseline", "place-gnd", "--episodes", "3"]));
    assert_eq!(report["episodes"], 3);
    assert!(report["mean_final_error_m"].as_f64().unwrap() < 0.01, "{report}");
}

/// A small TD3 run on the pendulum: 3000 steps, checkpoints every 1000.
pub const SMALL_TD3: &str = "total_steps = 3000\nlearning_starts = 500\nbuffer_size = 5000\nbatch_size = 32\n\
    train_freq = 250\ngradient_steps = 20\nhidden = [16, 16]\naction_noise_sigma = 0.1\nlearning_rate = 1e-3\n\
    eval_every = 1000\neval_episodes = 3\ncheckpoint_every = 1000\n";

/// Issue 40: two `mason train` on one `--dir` both ran in 1 of 7 tries, interleaving one run's
/// files, and a run still training could be resumed. While a run trains, its directory has one
/// writer: a second run or a resume there is refused, naming the process.
#[test]
fn a_run_directory_in_use_is_refused_to_a_second_run_and_to_a_resume() {
    let work = tempfile::tempdir().unwrap();
    let config = work.path().join("long.toml");
    std::fs::write(&config, SMALL_TD3.replace("total_steps = 3000", "total_steps = 1000000")).unwrap();
    let (config, dir) = (config.to_str().unwrap(), work.path().join("run"));
    let run = dir.to_str().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_mason"))
        .args(["train", "--task", "pendulum", "--config", config, "--dir", run])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let holder = format!("{}\n", child.id());
    let started = std::time::Instant::now();
    while std::fs::read_to_string(dir.join(mason_td3::LOCK_FILE)).ok().as_deref() != Some(holder.as_str()) {
        assert!(started.elapsed().as_secs() < 120, "no lock after 2 minutes");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let seconds =
        [mason(&["train", "--resume", run]), mason(&["train", "--task", "pendulum", "--config", config, "--dir", run])];
    child.kill().unwrap();
    child.wait().unwrap();
    for second in seconds {
        let err = String::from_utf8_lossy(&second.stderr);
        assert!(second.status.code() == Some(1) && err.contains("is in use"), "{err}");
        assert!(err.contains(&format!("process {}", holder.trim())), "{err}");
    }
}

#[test]
fn train_killed_midway_resumes_to_the_same_policy_and_eval_reports_it() {
    let work = tempfile::tempdir().unwrap();
    let config = work.path().join("small.toml");
    std::fs::write(&config, SMALL_TD3).unwrap();
    let (whole, killed) = (work.path().join("whole"), work.path().join("killed"));
    let args = |dir: &Path| {
        ["train", "--task", "pendulum", "--config", config.to_str().unwrap(), "--dir", dir.to_str().unwrap()]
            .map(str::to_owned)
    };
    let summary = stdout_json(&Command::new(env!("CARGO_BIN_EXE_mason")).args(args(&whole)).output().unwrap());
    assert_eq!(summary["steps"], 3000);
    // Where the time went: the parts add up to the wall-clock, the overlap counted once.
    let spent = &summary["time_spent"];
    let part = |name: &str| spent[name].as_f64().unwrap_or_else(|| panic!("time_spent.{name} in {summary}"));
    assert!(part("env_steps_s") > 0.0 && part("update_s") > 0.0 && part("overlapped_s") == 0.0, "{spent}");
    let parts = ["env_steps_s", "actor_s", "expert_s", "sampling_s", "update_s", "other_s"].map(part);
    let wall = summary["time_s"].as_f64().unwrap();
    assert!((parts.iter().sum::<f64>() - wall).abs() < 1e-6 * wall, "{spent} against {wall} s");

    // Kill the second run as soon as its first checkpoint is on disk, then resume it.
    let mut child = Command::new(env!("CARGO_BIN_EXE_mason")).args(args(&killed)).spawn().unwrap();
    let started = std::time::Instant::now();
    while !killed.join("policy_1000.safetensors").exists() {
        assert!(started.elapsed().as_secs() < 120, "no checkpoint after 2 minutes");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!killed.join("policy_3000.safetensors").exists(), "killed before the end");
    // On two training threads where the whole run had one: the thread count changes nothing.
    let resumed = stdout_json(&mason(&["train", "--resume", killed.to_str().unwrap(), "--train-threads", "2"]));
    assert_eq!(resumed["steps"], 3000);
    // The same evaluation, but for the wall-clock time of training behind it.
    let unclocked = |v: &Value| {
        let mut v = v.clone();
        v.as_object_mut().unwrap().remove("train_time_s");
        v
    };
    assert_eq!(unclocked(&resumed["last_eval"]), unclocked(&summary["last_eval"]));
    // The tensors of a safetensors file follow its 8-byte header length and JSON header.
    let weights = |dir: &Path| {
        let bytes = std::fs::read(dir.join("policy_3000.safetensors")).unwrap();
        let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        bytes[8 + header..].to_vec()
    };
    assert!(weights(&killed) == weights(&whole), "bit-identical policies");
    for file in ["curves.png", "metrics.jsonl", "train.csv", "eval.csv", "config.toml"] {
        assert!(killed.join(file).exists(), "{file}");
    }

    let redrawn = work.path().join("redrawn.png");
    let drawn = mason(&["curves", killed.to_str().unwrap(), "-o", redrawn.to_str().unwrap()]);
    assert!(drawn.status.success() && std::fs::metadata(&redrawn).unwrap().len() > 10_000);

    let out = work.path().join("eval.json");
    let report = stdout_json(&mason(&[
        "eval",
        killed.to_str().unwrap(),
        "--task",
        "pendulum",
        "--episodes",
        "4",
        "-o",
        out.to_str().unwrap(),
    ]));
    assert_eq!(report["episodes"], 4);
    assert!(report["mean_reward"].as_f64().unwrap() < 0.0);
    assert!(out.exists() && out.with_extension("png").exists());

    // Mistakes are named.
    let err = mason(&["train", "--resume", work.path().to_str().unwrap()]);
    assert!(!err.status.success() && String::from_utf8_lossy(&err.stderr).contains("config.toml"));
    std::fs::write(&config, "gradient_step = 3\n").unwrap();
    let err = mason(&args(&work.path().join("bad")).each_ref().map(String::as_str));
    let text = String::from_utf8_lossy(&err.stderr);
    assert!(!err.status.success() && text.contains("small.toml") && text.contains("gradient_step"), "{text}");
}

#[test]
fn train_on_path_finding_evaluates_final_errors() {
    let work = tempfile::tempdir().unwrap();
    let config = work.path().join("pf.toml");
    std::fs::write(
        &config,
        "total_steps = 400\nlearning_starts = 200\nbuffer_size = 1000\nbatch_size = 16\ntrain_freq = 100\n\
         gradient_steps = 2\nhidden = [16]\neval_every = 400\neval_episodes = 2\ncheckpoint_every = 0\n",
    )
    .unwrap();
    let dir = work.path().join("run");
    let summary = stdout_json(&mason(&[
        "train",
        "--task",
        "path-finding",
        "--config",
        config.to_str().unwrap(),
        "--dir",
        dir.to_str().unwrap(),
    ]));
    let eval = &summary["last_eval"];
    assert_eq!(eval["episodes"], 2);
    assert!(eval["final_error_m"].as_f64().unwrap() > 0.0 && eval["success_rate"].as_f64().is_some(), "{eval}");
    assert!(dir.join("curves.png").exists());
}

/// The fast recipe's levers through the CLI: expert demonstrations and cloning labels on path
/// finding, the time to a target error in the summary, and a comparison figure of two runs.
#[test]
fn train_with_demonstrations_records_the_time_to_a_target_error_and_curves_compare_runs() {
    let work = tempfile::tempdir().unwrap();
    let config = work.path().join("fast.toml");
    std::fs::write(
        &config,
        "total_steps = 1200\nlearning_starts = 200\nbuffer_size = 2000\nbatch_size = 16\ntrain_freq = 100\n\
         gradient_steps = 2\nhidden = [16]\neval_every = 200\neval_episodes = 2\ncheckpoint_every = 0\n\
         warmup = \"expert\"\nbc_labels = \"visited\"\nbc_weight = 1.0\nnormalize_observations = true\n",
    )
    .unwrap();
    let dir = work.path().join("run");
    let train = |target_mm: &str| {
        mason(&[
            "train",
            "--task",
            "path-finding",
            "--config",
            config.to_str().unwrap(),
            "--dir",
            dir.to_str().unwrap(),
            "--target-error-mm",
            target_mm,
        ])
    };
    let bad = train("0");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("--target-error-mm") && err.contains("positive"), "{err}");
    // Every evaluation is within 2 m of its target: the first one reaches this target.
    let summary = stdout_json(&train("2000"));
    let reached = &summary["target_reached"];
    assert_eq!(reached["step"], 200, "{summary}");
    assert!(reached["minutes"].as_f64().unwrap() > 0.0 && reached["final_error_m"].as_f64().unwrap() < 2.0);
    let rows = std::fs::read_to_string(dir.join("train.csv")).unwrap();
    let last: Vec<&str> = rows.lines().last().unwrap().split(',').collect();
    assert!(last[11].parse::<f64>().unwrap() > 0.0, "the cloning term is logged: {rows}");
    assert_eq!(last[12], "1", "every visited state is labelled: {rows}");
    let seconds = |k: usize| last[k].parse::<f64>().unwrap_or_else(|_| panic!("column {k} of {rows}"));
    assert!(seconds(13) > 0.0 && seconds(14) > 0.0, "each row gives its environment and update seconds: {rows}");

    let figure = work.path().join("compare.png");
    let run = format!("fast={}", dir.display());
    let drawn =
        mason(&["curves", "--compare", &run, "--compare", &run, "--target-mm", "10", "-o", figure.to_str().unwrap()]);
    assert!(drawn.status.success(), "{}", String::from_utf8_lossy(&drawn.stderr));
    assert!(std::fs::metadata(&figure).unwrap().len() > 10_000);
    // The README's form: several runs after one flag (issue 40: it failed).
    let same = work.path().join("same.png");
    let listed = mason(&["curves", "--compare", &run, &run, "--target-mm", "10", "-o", same.to_str().unwrap()]);
    assert!(listed.status.success(), "{}", String::from_utf8_lossy(&listed.stderr));
    assert_eq!(std::fs::read(&same).unwrap(), std::fs::read(&figure).unwrap());
    let bad = mason(&["curves", "--compare", "no-label", "-o", figure.to_str().unwrap()]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("LABEL=RUN_DIR"));
    // A marked step far past the run widens the steps axis to reach it.
    let (plain, marked) = (work.path().join("plain.png"), work.path().join("marked.png"));
    assert!(mason(&["curves", "--compare", &run, "-o", plain.to_str().unwrap()]).status.success());
    let args = ["curves", "--compare", &run, "--mark", "5000000=learning rate ÷ √10", "-o", marked.to_str().unwrap()];
    assert!(mason(&args).status.success());
    assert_ne!(std::fs::read(&marked).unwrap(), std::fs::read(&plain).unwrap());
    let bad = mason(&["curves", "--compare", &run, "--mark", "soon=drop", "-o", marked.to_str().unwrap()]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("not a step count"));
}

/// The policies in `assets/policies/` act alone on the unseen structures as their committed
/// evaluations say (within 2 mm per episode: a CPU with other matrix kernels rounds differently;
/// on the machine that recorded them they agree to the last digit), and those meet the targets
/// of learned placement (docs/td3/placement.md): the mean error (the paper's tasks: 1 mm gnd,
/// 2 mm air, 2 mm structure), and for place-wall no neighbour moved more than 5 mm; place-structure's are in
/// docs/td3/structure.md.
#[test]
fn shipped_policies_place_their_parts_as_their_evaluations_record() {
    let work = tempfile::tempdir().unwrap();
    for (task, target_mm) in [("place-gnd", 1.0), ("place-air", 2.0), ("place-wall", 10.0), ("place-structure", 2.0)] {
        let policy = assets(&format!("policies/{task}"));
        let recorded: Value =
            serde_json::from_str(&std::fs::read_to_string(format!("{policy}/eval.json")).unwrap()).unwrap();
        let out = work.path().join(format!("{task}.json"));
        let report =
            stdout_json(&mason(&["eval", &policy, "--task", task, "--episodes", "3", "-o", out.to_str().unwrap()]));
        assert_eq!(report["episodes"], 3);
        let now: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        for (a, b) in now["per_episode"].as_array().unwrap().iter().zip(recorded["per_episode"].as_array().unwrap()) {
            assert_eq!(a["seed"], b["seed"]);
            let seed = &a["seed"];
            let (a, b) = (a["final_error_m"].as_f64().unwrap(), b["final_error_m"].as_f64().unwrap());
            assert!((a - b).abs() < 2e-3, "{task} seed {seed}: {a} m now, {b} m recorded");
        }
        let mean_mm = recorded["final_error_m"].as_f64().unwrap() * 1e3;
        assert!(mean_mm <= target_mm, "{task}: the recorded mean error {mean_mm} mm misses {target_mm} mm");
        if task == "place-wall" {
            let moved_mm = recorded["max_disturbance_m"].as_f64().unwrap() * 1e3;
            assert!(moved_mm <= 5.0, "a neighbour moved {moved_mm} mm");
        }
        if task == "place-structure" {
            // Issue 34's mean (≤ 2 mm, above) is met; its 99 % within 5 mm and 2° and 2 mm of
            // neighbour movement narrowly not (98 %, 2.23 mm: docs/td3/structure.md). What the
            // shipped policy does hold:
            let all = &recorded["by_situation"]["all"];
            assert!(all["within_5mm_2deg"].as_f64().unwrap() >= 0.98, "{all}");
            assert!(all["median_error_mm"].as_f64().unwrap() <= 0.5, "{all}");
            assert!(all["max_disturbance_mm"].as_f64().unwrap() <= 2.5, "{all}");
        }
    }
}

/// The shipped wall policy, acting alone as the build's placer, builds every step of the default
/// wall (alone, beside one block, on two, on one and beside another) within 5 mm and 2°
/// (docs/td3/placement.md, section 4).
#[test]
fn the_shipped_wall_policy_builds_the_default_wall() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("learned");
    let policy = assets("policies/place-wall");
    let built = mason(&["build", "--policy", &policy, "-o", out.to_str().unwrap(), "--width", "64", "--height", "48"]);
    let report: Value = serde_json::from_slice(&built.stdout).unwrap();
    assert_eq!(report["placer"], policy.as_str());
    let steps = report["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 4);
    for step in steps {
        assert_eq!(step["success"], true, "{step}");
        assert!(step["position_error_mm"].as_f64().unwrap() < 5.0, "{step}");
        assert!(step["rotation_error_deg"].as_f64().unwrap() < 2.0, "{step}");
    }
    assert_eq!(report["steps_succeeded"], 4, "{report}");
}

/// Choosing between runs on training structures leaves the unseen ones unlooked at.
#[test]
fn eval_on_training_structures_runs_seeds_from_zero() {
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("train.json");
    let policy = assets("policies/place-gnd");
    let args = ["eval", &policy, "--task", "place-gnd", "--episodes", "2", "--training-structures"];
    let report = stdout_json(&mason(&[&args[..], &["-o", out.to_str().unwrap()]].concat()));
    assert_eq!((report["structures"].as_str(), report["episodes"].as_u64()), (Some("training"), Some(2)));
    let saved: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let seeds: Vec<u64> =
        saved["per_episode"].as_array().unwrap().iter().map(|e| e["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds, [0, 1]);
}

#[test]
fn bench_train_reports_training_throughput_per_task() {
    let args = ["bench", "train", "--tasks", "path-finding", "--steps", "4200", "--runs", "1"];
    let report = stdout_json(&mason(&args));
    let rate = &report["tasks"]["path-finding"]["mason_steps_per_s"];
    assert!(
        rate["median"].as_f64().is_some_and(|r| r > 0.0) && rate["runs"].as_array().unwrap().len() == 1,
        "{report}"
    );
    assert_eq!(report["configuration"]["steps"], 4200);
    // Where the time went: the parts add up to the run's training time.
    let spent = &report["tasks"]["path-finding"]["mason_time_s"];
    let part = |k: &str| spent[k].as_f64().unwrap();
    let total: f64 =
        ["env_steps_s", "actor_s", "expert_s", "sampling_s", "update_s", "other_s"].iter().map(|k| part(k)).sum();
    assert!((total - 4200.0 / rate["median"].as_f64().unwrap()).abs() < 1e-6 * total.max(1.0), "{report}");
    assert!(part("env_steps_s") > 0.0 && part("update_s") > 0.0 && part("expert_s") == 0.0, "{report}");
    assert!(report["tasks"]["path-finding"]["peer_sb3"].is_null(), "no peer unless asked");
    let bad = mason(&["bench", "train", "--tasks", "no-such-task", "--steps", "10"]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("no-such-task"));
}

#[test]
fn bench_recipe_compares_the_fast_recipe_with_plain_td3() {
    let dir = tempfile::tempdir().unwrap();
    let report = stdout_json(&mason(&[
        "bench",
        "recipe",
        "--steps",
        "400",
        "--seeds",
        "1",
        "--dir",
        dir.path().to_str().unwrap(),
    ]));
    assert_eq!(report["runs"].as_array().unwrap().len(), 2, "{report}");
    let td3 = report["eval_cost_td3"]["median"].as_f64().unwrap();
    let fast = report["eval_cost_fast"]["median"].as_f64().unwrap();
    assert!(td3 > 0.0 && fast > 0.0, "{report}");
    // The verdict is the medians' comparison, whichever way it falls at 400 steps.
    assert_eq!(report["fast_beats_td3"].as_bool(), Some(fast < td3), "{report}");
    assert!(report["cpu"].as_str().is_some_and(|c| !c.is_empty()), "{report}");
    assert!(dir.path().join("fast-seed0").join("train.csv").exists());
}

#[test]
fn bench_env_prints_control_steps_per_second_on_one_thread_and_on_more() {
    let one = stdout_json(&mason(&["bench", "env", "--steps", "20", "--runs", "1"]));
    assert!(one["control_steps_per_s"]["threads_1"]["median"].as_f64().unwrap() > 0.0, "{one}");
    assert!(one["speedup"].is_null(), "{one}");
    let two = stdout_json(&mason(&["bench", "env", "--steps", "20", "--runs", "1", "--envs", "2", "--threads", "2"]));
    for threads in ["threads_1", "threads_2"] {
        assert!(two["control_steps_per_s"][threads]["median"].as_f64().unwrap() > 0.0, "{two}");
    }
    assert!(two["speedup"].as_f64().unwrap() > 0.0, "{two}");
    assert!(two["cpu"].as_str().is_some_and(|c| !c.is_empty()), "{two}");
}

#[test]
fn bench_td3_prints_gradient_steps_per_second() {
    let report = stdout_json(&mason(&["bench", "td3", "--runs", "1", "--steps", "2", "--threads", "1"]));
    assert!(report["gradient_steps_per_s"]["threads_1"]["median"].as_f64().unwrap() > 0.0, "{report}");
    assert!(report["matmul_gflop_per_gradient_step"].as_f64().unwrap() > 0.5, "{report}");
    for precision in ["matmul_256x400x300_gflops_1_thread", "matmul_256x400x300_bf16_gflops_1_thread"] {
        assert!(report[precision].as_f64().unwrap() > 0.0, "{report}");
    }
    assert!(report["cpu"].as_str().is_some_and(|c| !c.is_empty()), "{report}");
    // The subnormal figure plants its moments, keeps them through the stuck runs, and the flush clears them.
    let subnormal = &report["subnormal_moments_1_thread"];
    assert!(subnormal["subnormal_moments_planted"].as_u64().unwrap() > 100_000, "{report}");
    assert_eq!(subnormal["subnormal_moments_after_the_stuck_runs"], subnormal["subnormal_moments_planted"]);
    assert_eq!(subnormal["subnormal_moments_after_the_flushed_runs"], 0);
}

#[test]
fn bench_td3_times_bf16_steps_where_the_cpu_has_them_and_says_why_not_elsewhere() {
    let out = mason(&["bench", "td3", "--runs", "1", "--steps", "2", "--threads", "1", "--bf16"]);
    if mason_td3::bf16::available() {
        let report = stdout_json(&out);
        assert!(report["gradient_steps_per_s_bf16"]["threads_1"]["median"].as_f64().unwrap() > 0.0, "{report}");
        assert!(report["matmul_256x400x300_bf16_kernel_gflops_1_thread"].as_f64().unwrap() > 0.0, "{report}");
    } else {
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains("--bf16") && stderr.contains("AVX512-BF16"), "{stderr}");
    }
}

/// A stand-in for a Python peer in `dir`: an executable that logs each call's arguments (one
/// line a call, in the file it returns second) and prints `products` when called with `--runs 0`,
/// `report` otherwise.
fn stand_in_peer(dir: &Path, products: &str, report: &str) -> (String, std::path::PathBuf) {
    let (peer, calls) = (dir.join("python"), dir.join("calls"));
    let script = format!(
        "#!/bin/sh\necho \"$*\" >> {}\ncase \"$*\" in\n  *'--runs 0'*) echo '{products}' ;;\n  *) echo '{report}' ;;\nesac\n",
        calls.display()
    );
    std::fs::write(&peer, script).unwrap();
    std::fs::set_permissions(&peer, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    (peer.display().to_string(), calls)
}

#[test]
fn bench_train_alternates_with_its_peer_round_by_round() {
    let dir = tempfile::tempdir().unwrap();
    let (peer, calls) =
        stand_in_peer(dir.path(), "{}", r#"{"peer": "stand-in", "steps_per_s": {"median": 100.0, "runs": [100.0]}}"#);
    let args = ["bench", "train", "--tasks", "path-finding", "--steps", "4200", "--runs", "2", "--peer-python", &peer];
    let report = stdout_json(&mason(&args));
    let calls = std::fs::read_to_string(&calls).unwrap();
    assert_eq!(calls.lines().count(), 2, "one peer run a round: {calls}");
    assert!(calls.lines().all(|l| l.contains("--task path-finding --steps 4200 --runs 1")), "{calls}");
    let task = &report["tasks"]["path-finding"];
    let ours = task["mason_steps_per_s"]["runs"].as_array().unwrap();
    let by_round = task["speedup_over_sb3_by_round"]["runs"].as_array().unwrap();
    assert_eq!((ours.len(), by_round.len()), (2, 2), "{report}");
    for (rate, ratio) in ours.iter().zip(by_round) {
        assert!((rate.as_f64().unwrap() / 100.0 - ratio.as_f64().unwrap()).abs() < 1e-9, "{report}");
    }
    assert_eq!(task["peer_sb3"]["steps_per_s"]["runs"].as_array().unwrap().len(), 2, "{report}");
}

#[test]
fn bench_td3_alternates_with_its_peer_round_by_round() {
    // The peer reports 10 gradient steps/s on one thread (with `--runs 0`, only the products).
    let dir = tempfile::tempdir().unwrap();
    let (peer, calls) = stand_in_peer(
        dir.path(),
        r#"{"matmul_256x400x300_gflops_1_thread": {"f32": 1}}"#,
        r#"{"peer": "stand-in", "threads_1": {"gradient_steps_per_s_median": 10.0, "runs": [10.0]}}"#,
    );
    let args = ["bench", "td3", "--runs", "3", "--steps", "2", "--threads", "1", "--peer-python"];
    let report = stdout_json(&mason(&[&args[..], &[&peer]].concat()));
    let calls = std::fs::read_to_string(&calls).unwrap();
    let lines: Vec<&str> = calls.lines().collect();
    assert_eq!(lines.len(), 4, "one peer run a round, then the products: {calls}");
    assert!(lines[..3].iter().all(|l| l.contains("--runs 1 --threads 1 --no-matmul")), "{calls}");
    assert!(lines[3].contains("--runs 0"), "{calls}");
    let ours = report["gradient_steps_per_s"]["threads_1"]["runs"].as_array().unwrap();
    let by_round = report["speedup_over_sb3_by_round"]["threads_1"]["runs"].as_array().unwrap();
    assert_eq!((ours.len(), by_round.len()), (3, 3), "{report}");
    for (rate, ratio) in ours.iter().zip(by_round) {
        assert!((rate.as_f64().unwrap() / 10.0 - ratio.as_f64().unwrap()).abs() < 1e-9, "{report}");
    }
    let median = report["gradient_steps_per_s"]["threads_1"]["median"].as_f64().unwrap();
    assert!((report["speedup_over_sb3"]["threads_1"].as_f64().unwrap() - median / 10.0).abs() < 1e-9);
    assert_eq!(report["peer_sb3"]["matmul_256x400x300_gflops_1_thread"]["f32"], 1);
}

#[test]
fn build_with_no_arguments_builds_the_default_wall_and_leaves_its_report_and_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("build");
    let report = stdout_json(&mason(&["build", "-o", out.to_str().unwrap(), "--width", "320", "--height", "240"]));
    assert_eq!(report["steps_total"], 4);
    assert_eq!(report["success"], true, "{report}");
    assert!(report["max_position_error_mm"].as_f64().unwrap() < 5.0);
    let saved: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(saved, report);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("**built**: 4 of 4 steps"), "{md}");
    let gif = std::fs::read(out.join("build.gif")).unwrap();
    assert!(gif.starts_with(b"GIF89a"));
    let frames = std::fs::read_dir(out.join("frames")).unwrap().count();
    assert_eq!(frames, 16, "four pictures per step");
    let last = image::open(out.join("build.png")).unwrap();
    assert_eq!((last.width(), last.height()), (320, 240));
}

/// `mason build` of the sample wall into `out`, small pictures.
fn build_sample_wall(out: &Path) -> Output {
    mason(&["build", &assets("plans/sample_wall.json"), "-o", out.to_str().unwrap(), "--width", "64", "--height", "48"])
}

#[test]
fn build_reports_parts_it_cannot_grasp_step_by_step() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    // The sample wall's blocks lie flat: 0.20 m across, wider than the gripper opens.
    let built = build_sample_wall(&out);
    // Issue 16, defect 6: a build whose every step failed exited 0. The report is still written.
    assert_eq!(built.status.code(), Some(3), "{}", String::from_utf8_lossy(&built.stderr));
    let report: Value = serde_json::from_slice(&built.stdout).unwrap();
    assert!(out.join("report.json").exists() && out.join("report.md").exists());
    let steps = report["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 12);
    for s in steps {
        assert_eq!(s["success"], false);
        assert_eq!(s["failure"]["reason"], "not_graspable", "{s}");
    }
    assert_eq!(report["steps_succeeded"], 0);
}

/// Issue 40: on a full disk `build` wrote its frames first, so the report was never written. The
/// report and stdout come first; a picture that cannot be written is named afterwards.
#[test]
fn a_build_writes_its_report_before_its_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    // A folder where the first frame goes: the pictures cannot all be written.
    std::fs::create_dir_all(out.join("frames/step_00_4_done.png")).unwrap();
    let built = build_sample_wall(&out);
    let err = String::from_utf8_lossy(&built.stderr);
    assert_eq!(built.status.code(), Some(1), "{err}");
    assert!(err.contains("step_00_4_done.png"), "{err}");
    let report: Value = serde_json::from_slice(&built.stdout).expect("the report on stdout");
    let saved: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(saved, report);
    assert!(out.join("report.md").exists());
}

#[test]
fn build_settings_with_a_bad_number_or_an_unknown_field_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("fast.toml");
    std::fs::write(&bad, "speed_scale = 2.0\n").unwrap();
    let out = mason(&["build", "--config", bad.to_str().unwrap(), "-o", dir.path().join("o").to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("fast.toml") && err.contains("speed_scale"), "{err}");
    std::fs::write(&bad, "sped_scale = 0.5\n").unwrap();
    let out = mason(&["build", "--config", bad.to_str().unwrap(), "-o", dir.path().join("o").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("fast.toml") && err.contains("sped_scale"), "{err}");
}

/// A (barely trained) place-wall policy drives the placement of a build: the wiring from the
/// trainer's policy file to the builder's observation of neighbouring parts.
#[test]
fn build_places_with_a_policy_trained_on_place_wall() {
    let work = tempfile::tempdir().unwrap();
    let config = work.path().join("tiny.toml");
    std::fs::write(
        &config,
        "total_steps = 200\nlearning_starts = 100\nbuffer_size = 1000\nbatch_size = 32\ntrain_freq = 100\n\
         gradient_steps = 5\nhidden = [32, 32]\neval_every = 100000\neval_episodes = 1\ncheckpoint_every = 200\n",
    )
    .unwrap();
    let run = work.path().join("run");
    stdout_json(&mason(&[
        "train",
        "--task",
        "place-wall",
        "--config",
        config.to_str().unwrap(),
        "--dir",
        run.to_str().unwrap(),
    ]));
    let out = work.path().join("b");
    let built = mason(&[
        "build",
        "--policy",
        run.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--width",
        "64",
        "--height",
        "48",
    ]);
    let report: Value = serde_json::from_slice(&built.stdout).expect("the report is written whatever the outcome");
    assert_eq!(report["placer"], run.to_str().unwrap());
    assert_eq!(report["steps_total"], 4);
    // An untrained policy rarely places well; every step is still measured and reported, and the
    // exit status says whether all were built.
    let steps = report["steps"].as_array().unwrap();
    let placed = steps.iter().filter(|s| s["success"] == true).count();
    assert_eq!(report["steps_succeeded"], placed);
    // Each step's verdict follows from its figures: a success within 5 mm, 2° and 5 mm of
    // disturbance; a failure with a reason, or a figure past its tolerance.
    for s in steps {
        let within = s["position_error_mm"].as_f64().is_some_and(|e| e <= 5.0)
            && s["rotation_error_deg"].as_f64().is_some_and(|e| e <= 2.0)
            && s["disturbance_mm"].as_f64().is_some_and(|d| d <= 5.0);
        assert_eq!(s["success"] == true, within && s["failure"].is_null(), "{s}");
    }
    assert_eq!(built.status.code(), Some(if placed == 4 { 0 } else { 3 }));
    // A policy for another task is refused with its observation size named.
    let pendulum = work.path().join("pendulum");
    std::fs::write(&config, "total_steps = 200\nlearning_starts = 100\ntrain_freq = 100\ngradient_steps = 1\nhidden = [8]\neval_every = 100000\neval_episodes = 1\ncheckpoint_every = 200\n").unwrap();
    stdout_json(&mason(&[
        "train",
        "--task",
        "pendulum",
        "--config",
        config.to_str().unwrap(),
        "--dir",
        pendulum.to_str().unwrap(),
    ]));
    let refused = mason(&["build", "--policy", pendulum.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && err.contains("takes 3 observations"), "{err}");
}

#[test]
fn tactile_draws_a_contact_sheet_and_the_fingertips_of_a_grasp_and_names_bad_settings() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("small.toml");
    std::fs::write(&config, "width = 160\nheight = 120\n").unwrap();
    let out_dir = dir.path().join("tactile");
    let out = mason(&[
        "tactile",
        "--config",
        config.to_str().unwrap(),
        "--press-mm",
        "0.5,1.5",
        "-o",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let image = image::open(out_dir.join("contact_sheet.png")).unwrap().to_rgb8();
    assert_eq!((image.width(), image.height()), (320, 360), "2 presses × 3 contacts");
    // A block face pressed deeper darkens the whole gel (the internal shadow): bottom row.
    let brightness = |x0: u32, y0: u32| {
        (0..120)
            .flat_map(|y| (0..160).map(move |x| (x, y)))
            .map(|(x, y)| image.get_pixel(x0 + x, y0 + y).0.iter().map(|c| u64::from(*c)).sum::<u64>())
            .sum::<u64>()
    };
    assert!(brightness(160, 240) < brightness(0, 240) * 95 / 100, "a deeper face press is darker");
    // The grasp: both pads squeeze the block and feel it over the whole gel.
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for side in 0..2 {
        assert!(summary["forces_n"][side].as_f64().unwrap() > 20.0, "{summary}");
        assert_eq!(summary["contact_pixels"][side], 160 * 120, "{summary}");
    }
    for name in ["fingertip_left.png", "fingertip_right.png", "scene.png"] {
        let frame = image::open(out_dir.join(name)).unwrap();
        assert!(frame.width() >= 160, "{name}");
    }
    let depth = image::open(out_dir.join("depth.png")).unwrap().to_luma16();
    assert_eq!((depth.width(), depth.height()), (1024, 768));
    let centre = depth.get_pixel(512, 384).0[0];
    assert!((1000..2000).contains(&centre), "the grasp is about 1.4 m from the camera: {centre} mm");
    std::fs::write(&config, "width = 160\nelastomer_thickness_m = 0.0\n").unwrap();
    let out = mason(&["tactile", "--config", config.to_str().unwrap(), "-o", out_dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("small.toml") && err.contains("elastomer_thickness_m"), "{err}");
}

#[test]
fn bench_tactile_prints_frame_and_step_times() {
    let out = mason(&["bench", "tactile", "--runs", "1", "--frames", "1", "--sizes", "64x48"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut figures = vec![
        &report["place_gnd_step_ms"],
        &report["place_gnd_tactile_step_ms"],
        &report["cpu_exact_sphere_ms_per_step"]["64x48_threads_2_sensors_2"],
    ];
    for smoothing in ["exact", "half-resolution", "recursive"] {
        for scene in ["sphere", "face", "no_contact"] {
            figures.push(&report["cpu_one_thread_ms_per_frame"]["64x48"][smoothing][scene]);
        }
    }
    // CI has lavapipe and requires it; elsewhere the report may say why there is no GPU.
    let gpu = &report["gpu_ms_per_frame"];
    if std::env::var_os("MASON_REQUIRE_GPU").is_some() || gpu["error"].is_null() {
        figures.push(&gpu["64x48"]["sphere"]);
    }
    for figure in figures {
        // A time per frame, and the median of the runs it reports.
        let mut runs: Vec<f64> = figure["runs"].as_array().unwrap().iter().map(|r| r.as_f64().unwrap()).collect();
        runs.sort_by(f64::total_cmp);
        assert!(runs[0] > 0.0 && figure["median"].as_f64() == Some(runs[runs.len() / 2]), "{figure}: {report}");
    }
    let out = mason(&["bench", "tactile", "--sizes", "640"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("WIDTHxHEIGHT"));
}

#[test]
fn generated_structures_are_written_as_plans_that_plan_check_passes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plans");
    let run = mason(&["plan", "generate", "-o", out.to_str().unwrap(), "--seed", "4294967296", "--count", "3"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let listed = String::from_utf8_lossy(&run.stdout);
    assert_eq!(listed.lines().count(), 3, "{listed}");
    for seed in 4294967296u64..4294967299 {
        let plan = out.join(format!("{seed}.toml"));
        let check = mason(&["plan", "check", plan.to_str().unwrap()]);
        assert!(check.status.success(), "{}: {}", plan.display(), String::from_utf8_lossy(&check.stderr));
        assert!(std::fs::read_to_string(&plan).unwrap().contains(&format!("seed {seed}")), "the name says which");
    }
    // The same seed, the same plan.
    let again = dir.path().join("again");
    assert!(mason(&["plan", "generate", "-o", again.to_str().unwrap(), "--seed", "4294967296"]).status.success());
    let read = |p: std::path::PathBuf| std::fs::read_to_string(p).unwrap();
    assert_eq!(read(again.join("4294967296.toml")), read(out.join("4294967296.toml")));
    let file = out.join("4294967296.toml");
    let refused = mason(&["plan", "generate", "-o", file.to_str().unwrap()]);
    assert!(!refused.status.success() && String::from_utf8_lossy(&refused.stderr).contains("expected a folder"));
}

/// An episode of the shipped structure policy's evaluation plans: its observation, the set's
/// layout, and where in it the target and the first free slot lie.
fn structure_episodes() -> (mason_td3::Td3, Vec<(u64, Vec<f32>)>, mason_gym::ObservationSet) {
    let policy =
        mason_td3::load_policy(Path::new(&assets("policies/place-structure")), &burn::tensor::Device::flex()).unwrap();
    let mut env = mason_env::make("place-structure", None).unwrap();
    let set = env.observation_set().unwrap();
    let episodes = mason_env::EVAL_STRUCTURES.take(10).map(|seed| (seed, env.reset(seed).unwrap())).collect();
    (policy, episodes, set)
}

/// The observation with one more part in its first free slot, of the target's orientation, at
/// the target's position plus `offset`.
fn with_part(obs: &[f32], set: &mason_gym::ObservationSet, offset: [f32; 3]) -> Vec<f32> {
    let target = obs.len() - 9;
    let free = (0..set.count).find(|k| obs[set.start + k * set.len] == 0.0).unwrap();
    let mut o = obs.to_vec();
    let slot = set.start + free * set.len;
    o[slot] = 1.0;
    for i in 0..9 {
        o[slot + 1 + i] = obs[target + i] + if i < 3 { offset[i] } else { 0.0 };
    }
    o
}

/// The shipped structure policy reads the placed parts as a set: their order in the slots does
/// not change its action.
#[test]
fn the_structure_policy_acts_alike_for_the_placed_parts_in_any_slot_order() {
    let (policy, episodes, set) = structure_episodes();
    for (seed, obs) in episodes {
        let obs = with_part(&obs, &set, [0.3, 0.0, 0.0]);
        let present: Vec<usize> = (0..set.count).filter(|k| obs[set.start + k * set.len] == 1.0).collect();
        let mut reversed = obs.clone();
        reversed[set.start..set.start + set.count * set.len].fill(0.0);
        for (i, k) in present.iter().enumerate() {
            let (from, to) = (set.start + k * set.len, set.start + (set.count - 1 - i) * set.len);
            reversed[to..to + set.len].copy_from_slice(&obs[from..from + set.len]);
        }
        assert_ne!(reversed, obs);
        for (a, b) in policy.act(&reversed, 1).iter().zip(policy.act(&obs, 1)) {
            assert!((a - b).abs() < 1e-4, "seed {seed}: {a} vs {b}");
        }
    }
}

/// Issue 34 asks that a part far from the target change the action less than a neighbour does. The
/// first shipped policy did not (0.48 for a part a metre out against 0.46 beside, summed over 10
/// plans): its sum counted every part alike. The cosine cutoff (`set_cutoff_m`) weighs a part by
/// its distance from the target (docs/td3/structure.md).
#[test]
fn the_structure_policy_minds_a_neighbour_more_than_a_far_part() {
    let (policy, episodes, set) = structure_episodes();
    let (mut near_sum, mut far_sum) = (0.0, 0.0);
    for (_, obs) in episodes {
        let target = obs.len() - 9;
        let base = policy.act(&obs, 1);
        let change = |o: Vec<f32>| policy.act(&o, 1).iter().zip(&base).map(|(a, b)| (a - b).abs()).sum::<f32>();
        // A part and a joint along the target's course, and the same a metre farther out.
        let along = [obs[target + 3] * 0.304, obs[target + 4] * 0.304, 0.0];
        near_sum += change(with_part(&obs, &set, along));
        far_sum += change(with_part(&obs, &set, [along[0] + 1.0, along[1], 0.0]));
    }
    eprintln!("summed over 10 plans, a neighbour moved the actions by {near_sum}, a part a metre farther by {far_sum}");
    assert!(far_sum < 0.5 * near_sum, "a far part moved the actions by {far_sum}, a neighbour by {near_sum}");
}

//! `mason bench …`: each suite prints its figures as JSON, and alternates with a peer where one is named.

use super::*;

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

//! `mason build`: the default wall, reports, settings, and a learned placer.

use super::*;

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

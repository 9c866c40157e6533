//! The `mason` command end to end, driven as a user would.

mod bench;
mod build;
mod golden;
mod hardening;
mod learning;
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

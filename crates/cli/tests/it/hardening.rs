//! Issue 16's hostile inputs, each refused with a message that names what is wrong, and never a
//! panic (exit status 101).

use std::path::Path;
use std::process::Output;

use super::{SMALL_TD3, assets, mason};

/// The command failed the way a user should see: status 1 (or 2 for clap), no panic, and stderr
/// mentioning each of `mentions`.
fn refused(out: &Output, mentions: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(matches!(out.status.code(), Some(1 | 2)), "status {:?}: {err}", out.status.code());
    assert!(!err.contains("panicked"), "{err}");
    for m in mentions {
        assert!(err.contains(m), "stderr should mention `{m}`: {err}");
    }
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// A pendulum run of 200 steps: a policy for a task other than the placement ones.
fn pendulum_run(dir: &Path) -> String {
    let config = write(dir, "tiny.toml", &SMALL_TD3.replace("total_steps = 3000", "total_steps = 600"));
    let run = dir.join("pendulum").display().to_string();
    let out = mason(&["train", "--task", "pendulum", "--config", &config, "--dir", &run]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    run
}

/// Defect 1: `mason eval` of a pendulum run on path finding panicked in a reshape (exit 101).
#[test]
fn eval_of_a_policy_for_another_task_is_refused_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let run = pendulum_run(dir.path());
    let out = dir.path().join("e.json").display().to_string();
    for task in ["path-finding", "point-mass", "place-gnd"] {
        refused(&mason(&["eval", &run, "--task", task, "--episodes", "1", "-o", &out]), &["policy does not fit", task]);
    }
    // Defect 5: `--resume RUN --steps N` did nothing, silently. Now it extends the run, and a
    // complete run resumed without it is refused.
    let event_files = || {
        std::fs::read_dir(&run)
            .unwrap()
            .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with("events.out"))
            .count()
    };
    assert_eq!(event_files(), 1);
    refused(&mason(&["train", "--resume", &run]), &["is complete (600 of 600 steps)", "--steps"]);
    refused(&mason(&["train", "--resume", &run, "--steps", "600"]), &["done 600 steps already"]);
    // Issue 40: each refused resume left an empty TensorBoard event file.
    assert_eq!(event_files(), 1);
    let extended = mason(&["train", "--resume", &run, "--steps", "800"]);
    assert!(extended.status.success(), "{}", String::from_utf8_lossy(&extended.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&extended.stdout).unwrap();
    assert_eq!(summary["steps"], 800);
}

/// Defect 6: `--episodes 1000000000` was capped at 100 silently, `--episodes 0` reported a mean of
/// nothing, and `--threads 0` was accepted.
#[test]
fn eval_episodes_and_threads_out_of_range_are_refused() {
    for (flag, value) in
        [("--episodes", "0"), ("--episodes", "1000000000"), ("--threads", "0"), ("--threads", "100000")]
    {
        let out = mason(&["eval", "nowhere", "--task", "place-gnd", flag, value]);
        refused(&out, &[flag, value]);
    }
    refused(&mason(&["env", "baseline", "place-gnd", "--episodes", "101"]), &["--episodes", "101"]);
}

/// Defect 3: `mason sim --seconds 1e30` never finished.
#[test]
fn sim_refuses_seconds_beyond_the_limit() {
    refused(&mason(&["sim", "--seconds", "1e30"]), &["--seconds", "expected 0 to 600 seconds"]);
    refused(&mason(&["render", "--seconds", "inf", "-o", "/dev/null"]), &["--seconds"]);
}

/// Defect 6: `mason sim` given a list of blocks said `[0]: invalid type: map, expected a string`.
#[test]
fn sim_of_a_block_list_says_it_is_a_structure_for_stability() {
    let dir = tempfile::tempdir().unwrap();
    let blocks = write(dir.path(), "blocks.json", r#"[{"size_m": [0.3, 0.2, 0.1], "position_m": [0.5, 0, 0.05]}]"#);
    refused(&mason(&["sim", &blocks]), &["blocks.json", "structure for `mason stability`"]);
}

/// Defect 2: 2,000 coincident boxes ran past 120 s at 2.5 GB in `mason stability`.
#[test]
fn stability_refuses_too_many_or_coincident_boxes_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let block =
        r#"{"size_m": [0.3, 0.2, 0.1], "position_m": [0.5, 0, 0.05], "orientation": {"w": 1, "x": 0, "y": 0, "z": 0}}"#;
    let many = write(dir.path(), "many.json", &format!("[{}]", vec![block; 2000].join(",")));
    refused(&mason(&["stability", &many, "--seconds", "1"]), &["2000 parts: at most 1000"]);
    let some = write(dir.path(), "some.json", &format!("[{}]", [block; 10].join(",")));
    refused(&mason(&["stability", &some, "--seconds", "1"]), &["blocks 0 and 1", "interpenetrate by 100.0 mm"]);
}

/// Defect 4: a density of 1e30 left a floating slab "stable", and sizes of 1e30 were accepted.
#[test]
fn absurd_part_values_are_refused_naming_the_library_and_the_part() {
    let dir = tempfile::tempdir().unwrap();
    for (field, part) in [
        ("density_kg_m3", "size_m = [0.3, 0.2, 0.1]\ndensity_kg_m3 = 1e30"),
        ("size_m", "size_m = [1e30, 0.2, 0.1]\ndensity_kg_m3 = 500.0"),
    ] {
        let library = write(dir.path(), "lib.toml", &format!("[parts.box]\n{part}\n"));
        refused(&mason(&["sim", "--parts", &library]), &["lib.toml", "part `box`", field]);
    }
    let block = r#"[{"size_m": [0.3, 0.2, 0.1], "position_m": [0.5, 0, 0.125], "density_kg_m3": 1e30}]"#;
    let floating = write(dir.path(), "floating.json", block);
    refused(&mason(&["stability", &floating]), &["block 0", "density_kg_m3"]);
}

/// Defect 6: `mason build` went ahead with plans that `mason plan check` rejects.
#[test]
fn build_refuses_a_plan_that_plan_check_rejects_before_the_arm_moves() {
    let dir = tempfile::tempdir().unwrap();
    let plan = write(
        dir.path(),
        "far.toml",
        "[[steps]]\npart = \"box\"\nposition_m = [0.8, 0.0, 0.05]\n[[steps]]\npart = \"box\"\nposition_m = [5.0, 0.0, 0.05]\n",
    );
    let check = mason(&["plan", "check", &plan]);
    refused(&check, &["far.toml", "step 1", "out of reach"]);
    let out = dir.path().join("b");
    refused(&mason(&["build", &plan, "-o", out.to_str().unwrap()]), &["far.toml", "step 1", "out of reach"]);
    assert!(!out.join("report.json").exists(), "nothing was built");
}

/// `mason … | head`: a reader that goes away ends the output quietly, with no panic.
#[test]
fn output_into_a_closed_pipe_ends_quietly() {
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_mason"))
        .args(["env", "baseline", "place-gnd", "--episodes", "1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the reading end before the episode is done and anything is written.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !err.contains("panicked"), "status {:?}: {err}", out.status);
}

/// Issue 40: `mason serve --max-seconds=nan` (or 0, −1) started, then answered every request with
/// a 500 that blamed the client's `Seconds`. It is refused before it binds.
#[test]
fn serve_refuses_a_max_seconds_it_could_not_serve() {
    for value in ["nan", "0", "-1", "1e9"] {
        let out = mason(&["serve", "--port", "0", &format!("--max-seconds={value}")]);
        refused(&out, &["--max-seconds", "max_seconds", "expected more than 0 and at most 600"]);
    }
}

/// Issue 40: a settings file that would hang the simulation, or fling a wall 7 m, is refused by
/// name before anything runs.
#[test]
fn sim_settings_that_would_hang_or_fling_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for (setting, field) in [
        ("physics_dt_s = 1e-9\ncontrol_dt_s = 1e-9", "physics_dt_s"),
        ("solver_substeps = 100000000", "solver_iterations"),
        ("solver_iterations = 1000000000", "solver_iterations"),
        ("ground_friction = -1.0", "ground_friction"),
    ] {
        let config = write(dir.path(), "s.toml", setting);
        refused(&mason(&["sim", "--config", &config, "--seconds", "1"]), &[field]);
    }
}

/// Issue 41: `stability --sequence --compas-out x.json --png x.png` exited 0 and wrote neither.
#[test]
fn stability_refuses_outputs_a_sequence_check_does_not_write() {
    let dir = tempfile::tempdir().unwrap();
    let (json, png) = (dir.path().join("x.json"), dir.path().join("x.png"));
    let wall = assets("plans/sample_wall.json");
    for extra in [["--compas-out", json.to_str().unwrap()], ["--png", png.to_str().unwrap()]] {
        let out = mason(&[&["stability", &wall, "--sequence"], &extra[..]].concat());
        refused(&out, &["--sequence", extra[0]]);
    }
    assert!(!json.exists() && !png.exists());
}

/// Issue 40: `--dir` naming a file answered "File exists (os error 17)"; an empty plan was
/// "valid", built as "built" with a 0-byte GIF, and converted to COMPAS `[]` that Mason cannot read
/// back; a plan saved with a byte-order mark was "expected value at line 1 column 1".
#[test]
fn a_file_for_a_run_directory_and_an_empty_plan_are_refused_and_a_bom_is_read_past() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "not-a-dir", "");
    refused(
        &mason(&["train", "--task", "pendulum", "--steps", "10", "--dir", &file]),
        &["not-a-dir", "not a directory"],
    );
    let empty = write(dir.path(), "empty.json", r#"{"steps": []}"#);
    let out = dir.path().join("out.json").display().to_string();
    for args in [
        vec!["plan", "check", &empty],
        vec!["plan", "convert", &empty, "--compas", "-o", &out],
        vec!["build", &empty, "-o", &out],
    ] {
        refused(&mason(&args), &["empty.json", "no steps"]);
    }
    let wall = std::fs::read_to_string(assets("plans/sample_wall.json")).unwrap();
    let bom = write(dir.path(), "bom.json", &format!("\u{feff}{wall}"));
    let checked = mason(&["plan", "check", &bom]);
    assert!(checked.status.success(), "{}", String::from_utf8_lossy(&checked.stderr));
}

/// Issue 40: `--resume` of a run trained with `--task-config` continued on the task's defaults (a
/// 120 Hz run resumed at 240 Hz), with no warning. The run keeps its settings and resumes on them;
/// other settings given at resume are refused.
#[test]
fn a_run_resumes_and_evaluates_on_the_task_settings_it_was_trained_on() {
    let dir = tempfile::tempdir().unwrap();
    let td3 = write(dir.path(), "td3.toml", &SMALL_TD3.replace("total_steps = 3000", "total_steps = 600"));
    let short = write(dir.path(), "short.toml", "steps = 20\n");
    let other = write(dir.path(), "other.toml", "steps = 30\n");
    let run = dir.path().join("run").display().to_string();
    let trained = mason(&["train", "--task", "path-finding", "--config", &td3, "--task-config", &short, "--dir", &run]);
    assert!(trained.status.success(), "{}", String::from_utf8_lossy(&trained.stderr));
    assert_eq!(std::fs::read_to_string(dir.path().join("run/task.toml")).unwrap(), "steps = 20\n");
    let refused_resume = mason(&["train", "--resume", &run, "--steps", "800", "--task-config", &other]);
    refused(&refused_resume, &["other.toml", "differ"]);
    let resumed = mason(&["train", "--resume", &run, "--steps", "800"]);
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&resumed.stdout).unwrap();
    assert_eq!(summary["last_eval"]["mean_ep_length"], 20.0, "{summary}");
    let out = dir.path().join("e.json").display().to_string();
    assert!(mason(&["eval", &run, "--task", "path-finding", "--episodes", "2", "-o", &out]).status.success());
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(report["mean_ep_length"], 20.0, "{report}");
}

/// Issue 40: causes were printed twice, "Is a directory (os error 21): Is a directory (os error 21)".
#[test]
fn an_error_says_its_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = mason(&["plan", "check", dir.path().to_str().unwrap()]);
    refused(&out, &["Is a directory"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("Is a directory").count(), 1, "{err}");
}

/// Issue 40: `--resume` followed an edited `config.toml` (`learning_rate = 0.5`) with no note,
/// though the checkpoint keeps the settings it was trained with. It names the edited settings.
#[test]
fn a_resume_names_the_settings_edited_since_the_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let run = pendulum_run(dir.path());
    let config = Path::new(&run).join("config.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    let rate = text.lines().find(|l| l.starts_with("learning_rate =")).unwrap().to_owned();
    std::fs::write(&config, text.replace(&rate, "learning_rate = 0.5")).unwrap();
    let resumed = mason(&["train", "--resume", &run, "--steps", "700"]);
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{err}");
    assert!(err.contains("differs from the checkpoint's settings in `learning_rate`"), "{err}");
    let again = mason(&["train", "--resume", &run, "--steps", "800"]);
    assert!(!String::from_utf8_lossy(&again.stderr).contains("differs"), "the extension itself is no edit");
}

/// Issue 40: `stability … --png /nodir/x.png` (or `--compas-out`) simulated for 8 s, then failed and
/// printed nothing; `eval -o /nodir/e.json` failed only after every episode had run. The outputs
/// are checked first.
#[test]
fn outputs_into_missing_folders_are_refused_before_the_work() {
    let wall = assets("plans/sample_wall.json");
    for flag in ["--png", "--compas-out"] {
        let out = mason(&["stability", &wall, flag, "/nodir/x.out"]);
        refused(&out, &[flag, "/nodir", "does not exist"]);
        assert!(out.stdout.is_empty(), "no report: the simulation did not run");
    }
    let policy = assets("policies/place-gnd");
    refused(
        &mason(&["eval", &policy, "--task", "place-gnd", "-o", "/nodir/e.json"]),
        &["-o", "/nodir", "does not exist"],
    );
    refused(&mason(&["env", "rollout", "place-gnd", "-o", "/nodir/r.png"]), &["-o", "/nodir"]);
}

/// Issue 40: a 100 MB JSON plan took 2.4 GB before its refusal, `plan check /dev/zero` read until
/// memory ran out, and a one-line bad TOML of 100 MB echoed 200 MB to stderr. Input files are
/// read up to 16 MiB, and errors quote at most a short excerpt of a line.
#[test]
fn oversized_and_endless_inputs_are_refused_and_errors_quote_a_short_excerpt() {
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.json");
    std::fs::write(&big, vec![b' '; (16 << 20) + 1]).unwrap();
    let big = big.display().to_string();
    refused(&mason(&["plan", "check", &big]), &["big.json", "over 16 MiB"]);
    refused(&mason(&["stability", &big]), &["big.json", "over 16 MiB"]);
    refused(&mason(&["plan", "check", "/dev/zero"]), &["/dev/zero", "over 16 MiB"]);
    // One line of 1 MB that TOML cannot parse.
    let line = write(dir.path(), "line.toml", &format!("name = \"{}", "x".repeat(1 << 20)));
    let out = mason(&["plan", "check", &line]);
    refused(&out, &["line.toml"]);
    assert!(out.stderr.len() < 4096, "{} bytes of stderr", out.stderr.len());
}

/// Issue 41: `stability --compas-out` and `plan convert --compas` gave every box a new guid and the
/// name `Box`, and `plan convert` to TOML wrote 0.15199999511241913 for 0.152. Boxes keep their
/// identity and the numbers their decimals.
#[test]
fn compas_boxes_keep_their_guid_and_name_through_stability_and_convert() {
    let dir = tempfile::tempdir().unwrap();
    let boxes: Vec<serde_json::Value> = (0..2)
        .map(|i| {
            serde_json::json!({"dtype": "compas.geometry/Box", "guid": format!("baa13d49-0000-4000-8000-00000000000{i}"),
                "name": format!("north-{i}"),
                "data": {"frame": {"point": [0.8, -0.152 + 0.304 * f64::from(i), 0.05], "xaxis": [1, 0, 0], "yaxis": [0, 1, 0]},
                         "xsize": 0.3, "ysize": 0.2, "zsize": 0.1}})
        })
        .collect();
    let input = write(dir.path(), "boxes.json", &serde_json::Value::Array(boxes).to_string());
    let settled = dir.path().join("settled.json").display().to_string();
    let converted = dir.path().join("converted.json").display().to_string();
    assert!(mason(&["stability", &input, "--compas-out", &settled]).status.success());
    assert!(mason(&["plan", "convert", &input, "-o", &converted, "--compas"]).status.success());
    for out in [&settled, &converted] {
        let boxes: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap();
        for i in 0..2 {
            assert_eq!(boxes[i]["guid"], format!("baa13d49-0000-4000-8000-00000000000{i}"), "{out}");
            assert_eq!(boxes[i]["name"], format!("north-{i}"), "{out}");
        }
    }
    let toml = dir.path().join("w.toml").display().to_string();
    assert!(mason(&["plan", "convert", &input, "-o", &toml]).status.success());
    let text = std::fs::read_to_string(&toml).unwrap();
    assert!(text.contains("-0.152") && !text.contains("0.15199"), "{text}");
}

/// Issue 40: values out of range exited 1, where the README promises 2 for bad arguments, as clap
/// gives for the ones it checks itself.
#[test]
fn arguments_out_of_range_exit_2_like_clap_s_own_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.txt").display().to_string();
    let (wall, policy) = (assets("plans/default_wall.toml"), assets("policies/place-gnd"));
    for (args, mention) in [
        (vec!["sim", "--seconds", "1e9"], "--seconds 1000000000: expected 0 to 600 seconds"),
        (vec!["build", "--width", "0", "-o", &out], "picture size 0×480"),
        (vec!["tactile", "--press-mm", "50", "-o", &out], "--press-mm [50.0]"),
        (vec!["plan", "convert", &wall, "-o", &out], "must end in .json or .toml"),
        (vec!["eval", &policy, "--episodes", "0"], "0 is not in 1..=100"),
    ] {
        let result = mason(&args);
        let err = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(mention), "{args:?}: {err}");
    }
}

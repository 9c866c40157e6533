//! Training, resuming, evaluating and the shipped policies, through the CLI.

use super::*;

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
/// docs/td3/structure.md. `place-gnd-sensed` acts on what the camera sees (its `task.toml`), and
/// beats the scripted placer given the same (1.34 mm, docs/sensing.md) as the camera's errors allow.
#[test]
fn shipped_policies_place_their_parts_as_their_evaluations_record() {
    let work = tempfile::tempdir().unwrap();
    let shipped = [
        ("place-gnd", "place-gnd", 1.0),
        ("place-air", "place-air", 2.0),
        ("place-wall", "place-wall", 10.0),
        ("place-structure", "place-structure", 2.0),
        ("place-gnd-sensed", "place-gnd", 1.2),
    ];
    for (dir, task, target_mm) in shipped {
        let policy = assets(&format!("policies/{dir}"));
        let recorded: Value =
            serde_json::from_str(&std::fs::read_to_string(format!("{policy}/eval.json")).unwrap()).unwrap();
        let out = work.path().join(format!("{dir}.json"));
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
        if dir == "place-gnd-sensed" {
            let sensing = &now["sensing"];
            assert!(sensing["in_hand_mean_mm"].as_f64().unwrap() <= 2.0, "it was sensed: {sensing}");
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

//! Issue 40, item 7: hostile settings files. Each case is a settings file as a user writes it
//! (the defaults, every field named) with some fields given wrong values: NaN, infinities,
//! negatives, zeros, huge numbers, the wrong type, lists of the wrong length. Each is read the way
//! the command reads it, and if accepted, used: refused with an error, or run, never a panic.

use proptest::prelude::*;

/// Values a field may be given in place of its own.
fn hostile_value() -> impl Strategy<Value = toml::Value> {
    use toml::Value;
    prop_oneof![
        Just(Value::Float(f64::NAN)),
        Just(Value::Float(f64::INFINITY)),
        Just(Value::Float(f64::NEG_INFINITY)),
        Just(Value::Float(-1.0)),
        Just(Value::Float(0.0)),
        Just(Value::Float(1e30)),
        Just(Value::Float(1e-12)),
        Just(Value::Integer(0)),
        Just(Value::Integer(-1)),
        Just(Value::Integer(i64::MAX)),
        Just(Value::String("fast".into())),
        Just(Value::Boolean(true)),
        Just(Value::Array(Vec::new())),
        Just(Value::Array(vec![Value::Float(1.0); 7])),
        (-1e6f64..1e6).prop_map(Value::Float),
    ]
}

/// Every leaf of a table, as the path of keys to it.
fn leaves(table: &toml::Table, prefix: &[String], out: &mut Vec<Vec<String>>) {
    for (key, value) in table {
        let path: Vec<String> = prefix.iter().cloned().chain([key.clone()]).collect();
        match value {
            toml::Value::Table(inner) => leaves(inner, &path, out),
            _ => out.push(path),
        }
    }
}

/// `defaults` written out, with the leaves chosen by `picks` set to `values`.
fn spoiled(defaults: &impl serde::Serialize, picks: &[(usize, toml::Value)]) -> String {
    let mut table = toml::Table::try_from(defaults).expect("settings serialise");
    let mut paths = Vec::new();
    leaves(&table, &[], &mut paths);
    for (pick, value) in picks {
        let path = &paths[pick % paths.len()];
        let mut at = &mut table;
        for key in &path[..path.len() - 1] {
            at = at.get_mut(key).and_then(toml::Value::as_table_mut).expect("a table on the path");
        }
        at.insert(path[path.len() - 1].clone(), value.clone());
    }
    toml::to_string(&table).expect("a table serialises")
}

fn picks() -> impl Strategy<Value = Vec<(usize, toml::Value)>> {
    prop::collection::vec((any::<usize>(), hostile_value()), 1..4)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// `mason sim --config`: accepted settings build a world that steps, or fails by name.
    #[test]
    fn hostile_simulation_settings_never_panic(picks in picks()) {
        let text = spoiled(&mason_sim::SimConfig::default(), &picks);
        if let Ok(config) = toml::from_str::<mason_sim::SimConfig>(&text)
            && let Ok(mut world) = mason_sim::World::new(config)
        {
            let pose = rapier3d::math::Pose::from_translation(rapier3d::math::Vector::new(0.0, 0.0, 0.2));
            world.add_part("box", &mason_model::PartType::default(), pose);
            for _ in 0..5 {
                if world.step_physics().is_err() {
                    break;
                }
            }
        }
    }

    /// `mason train --config`: settings are parsed and checked without a panic.
    #[test]
    fn hostile_training_settings_never_panic(picks in picks()) {
        let text = spoiled(&mason_td3::Td3Config::preset("fast").unwrap(), &picks);
        if let Ok(config) = mason_td3::Td3Config::from_toml(&text, "t.toml") {
            prop_assert!(config.validate().is_ok());
        }
    }

    /// `--task-config`: accepted placement settings make a task that resets and steps.
    #[test]
    fn hostile_task_settings_never_panic(picks in picks()) {
        let text = spoiled(&mason_env::PlacementConfig::new(mason_env::PlacementVariant::Gnd), &picks);
        if let Ok(mut env) = mason_env::make("place-gnd", Some(&text))
            && env.reset(0).is_ok()
        {
            let _ = env.step(&vec![0.0; env.action_space().dim()]);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// `mason build --config`: settings are checked, and the accepted ones make a builder.
    #[test]
    fn hostile_build_settings_never_panic(picks in picks()) {
        let text = spoiled(&mason_construct::BuildConfig::default(), &picks);
        if let Ok(config) = toml::from_str::<mason_construct::BuildConfig>(&text)
            && config.validate("b.toml").is_ok()
        {
            let _ = mason_construct::Builder::new(config);
        }
    }
}

/// The files the generator spoils are accepted unspoiled, so each case reaches the code that uses
/// the settings, not only the parser.
#[test]
fn the_settings_files_before_spoiling_are_accepted() {
    let sim = spoiled(&mason_sim::SimConfig::default(), &[]);
    mason_sim::World::new(toml::from_str(&sim).unwrap()).unwrap();
    mason_td3::Td3Config::from_toml(&spoiled(&mason_td3::Td3Config::preset("fast").unwrap(), &[]), "t.toml").unwrap();
    let task = spoiled(&mason_env::PlacementConfig::new(mason_env::PlacementVariant::Gnd), &[]);
    mason_env::make("place-gnd", Some(&task)).unwrap().reset(0).unwrap();
    let build: mason_construct::BuildConfig =
        toml::from_str(&spoiled(&mason_construct::BuildConfig::default(), &[])).unwrap();
    build.validate("b.toml").unwrap();
}

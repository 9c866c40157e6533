//! One test per kind of bad plan: each error names the origin, the step and the field.

use mason_model::{ModelError, PartLibrary, Plan, PlanLimits};

fn check_json(text: &str) -> Result<(), ModelError> {
    Plan::from_json_str(text, "plan.json")?.check(&PartLibrary::default(), &PlanLimits::default(), "plan.json")
}

fn assert_mentions(err: ModelError, words: &[&str]) {
    let message = err.to_string();
    for w in words {
        assert!(message.contains(w), "`{message}` should mention `{w}`");
    }
}

#[test]
fn unknown_part_type() {
    let err = check_json(r#"{"steps": [{"part": "box", "position_m": [0.8, 0, 0.05]}, {"part": "arch", "position_m": [0.8, 0.5, 0.05]}]}"#).unwrap_err();
    assert_mentions(err, &["plan.json", "step 1", "part", "`arch`", "known: box"]);
}

#[test]
fn nan_position_in_toml() {
    let text = "[[steps]]\npart = \"box\"\nposition_m = [0.8, nan, 0.05]\n";
    let err = Plan::from_toml_str(text, "plan.toml").unwrap_err();
    assert_mentions(err, &["plan.toml", "step 0", "position_m", "finite"]);
}

#[test]
fn infinite_position_in_toml() {
    let text = "[[steps]]\npart = \"box\"\nposition_m = [0.8, 0.0, inf]\n";
    assert_mentions(Plan::from_toml_str(text, "plan.toml").unwrap_err(), &["step 0", "position_m"]);
}

#[test]
fn non_unit_quaternion() {
    let err = check_json(r#"{"steps": [{"part": "box", "position_m": [0.8, 0, 0.05], "orientation": {"w": 0.9, "x": 0, "y": 0, "z": 0}}]}"#).unwrap_err();
    assert_mentions(err, &["step 0", "orientation", "norm 0.9000", "unit quaternion"]);
}

#[test]
fn nan_quaternion_in_toml() {
    let text = "[[steps]]\npart = \"box\"\nposition_m = [0.8, 0.0, 0.05]\norientation = { w = nan, x = 0.0, y = 0.0, z = 0.0 }\n";
    assert_mentions(Plan::from_toml_str(text, "plan.toml").unwrap_err(), &["step 0", "orientation", "finite"]);
}

#[test]
fn overlapping_parts() {
    let err = check_json(r#"{"steps": [{"part": "box", "position_m": [0.8, 0, 0.05]}, {"part": "box", "position_m": [0.8, 0.1, 0.05]}]}"#).unwrap_err();
    assert!(matches!(err, ModelError::Overlap { first: 0, second: 1, .. }));
    assert_mentions(err, &["step 1", "overlaps step 0", "100.0 mm"]);
}

#[test]
fn out_of_reach() {
    let err = check_json(r#"{"steps": [{"part": "box", "position_m": [2.0, 0, 0.05]}]}"#).unwrap_err();
    assert_mentions(err, &["step 0", "position_m", "out of reach"]);
}

#[test]
fn below_the_ground() {
    let err = check_json(r#"{"steps": [{"part": "box", "position_m": [0.8, 0, 0.0]}]}"#).unwrap_err();
    assert_mentions(err, &["step 0", "below the ground"]);
}

#[test]
fn malformed_json_names_line_and_column() {
    let err = Plan::from_json_str("{\"steps\": [\n  {\"part\": \"box\",, }]}", "plan.json").unwrap_err();
    assert_mentions(err, &["plan.json", "malformed JSON", "line 2"]);
}

#[test]
fn a_wrong_length_position_names_the_step_and_field() {
    let text = r#"{"steps": [{"part": "box", "position_m": [0.8, 0, 0.05]},
                         {"part": "box", "position_m": [0.8, 0]}]}"#;
    let err = Plan::from_json_str(text, "plan.json").unwrap_err();
    assert_mentions(err, &["steps[1].position_m", "expected a list of exactly 3 numbers", "line 2"]);
}

#[test]
fn unknown_field_is_rejected() {
    let err =
        Plan::from_json_str(r#"{"steps": [{"part": "box", "position": [0.8, 0, 0.05]}]}"#, "plan.json").unwrap_err();
    assert_mentions(err, &["unknown field `position`"]);
}

#[test]
fn malformed_toml() {
    let err = Plan::from_toml_str("[[steps]\npart = ", "plan.toml").unwrap_err();
    assert_mentions(err, &["plan.toml", "malformed TOML"]);
}

#[test]
fn malformed_compas() {
    let err = Plan::from_json_str(r#"[{"dtype": "compas.geometry/Box", "data": {"frame": {"point": [0, 0], "xaxis": [1, 0, 0], "yaxis": [0, 1, 0]}, "xsize": 0.3, "ysize": 0.2, "zsize": 0.1}}]"#, "wall.json").unwrap_err();
    assert_mentions(err, &["wall.json: item 0", "COMPAS JSON", "`point`"]);
}

#[test]
fn compas_box_of_unknown_size() {
    let err = Plan::from_json_str(r#"[{"dtype": "compas.geometry/Box", "data": {"frame": {"point": [0.8, 0, 0.5], "xaxis": [1, 0, 0], "yaxis": [0, 1, 0]}, "xsize": 1, "ysize": 1, "zsize": 1}}]"#, "wall.json").unwrap_err();
    assert_mentions(err, &["step 0", "no part type of size"]);
}

#[test]
fn unknown_file_extension() {
    let dir = std::env::temp_dir().join(format!("mason-model-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("plan.yaml");
    std::fs::write(&path, "steps: []").unwrap();
    assert_mentions(Plan::from_path(&path).unwrap_err(), &["plan.yaml", "unknown file format"]);
    assert_mentions(Plan::from_path(&dir.join("missing.json")).unwrap_err(), &["missing.json", "cannot access"]);
}

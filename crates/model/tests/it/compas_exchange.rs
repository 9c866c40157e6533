use mason_model::compas::{self, CompasBox};
use mason_model::{PartLibrary, Plan};

const SAMPLE: &str = include_str!("../../../../assets/plans/sample_wall.json");
const TOWER: &str = include_str!("../../../../assets/plans/edge_tower.toml");

fn assert_same_poses(a: &Plan, b: &Plan) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.steps().zip(b.steps()) {
        assert_eq!(x.part, y.part);
        assert!(x.position_m.distance(y.position_m) < 1e-6);
        assert!(x.orientation.angle_between(y.orientation) < 1e-3);
    }
}

#[test]
fn plans_round_trip_through_compas_boxes() {
    let library = PartLibrary::default();
    for plan in [Plan::from_json_str(SAMPLE, "sample").unwrap(), Plan::from_toml_str(TOWER, "tower").unwrap()] {
        let value = compas::plan_to_value(&plan, &library, &[]).unwrap();
        let text = serde_json::to_string(&value).unwrap();
        let back = Plan::from_json_str(&text, "exported.json").unwrap();
        assert_same_poses(&plan, &back);
    }
}

#[test]
fn written_boxes_are_compas2_envelopes() {
    let plan = Plan::from_toml_str(TOWER, "tower").unwrap();
    let value = compas::plan_to_value(&plan, &PartLibrary::default(), &[]).unwrap();
    let first = &value[0];
    assert_eq!(first["dtype"], "compas.geometry/Box");
    assert!(first["guid"].as_str().unwrap().len() == 36);
    let data = &first["data"];
    assert_eq!(data["xsize"], 0.3, "the decimal as written, not 0.3_f32 widened");
    // The part stands on edge: its y axis (0.20 m) points up, so the frame's y axis is +z.
    let yaxis: Vec<f64> = data["frame"]["yaxis"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!((yaxis[2] - 1.0).abs() < 1e-6, "{yaxis:?}");
    let parsed = CompasBox::from_compas(first, "t").unwrap();
    assert_eq!(parsed.size_m, [0.3, 0.2, 0.1]);
}

#[test]
fn compas1_value_envelopes_are_read() {
    let text = r#"{"dtype": "compas.geometry/Box", "value": {"frame": {"point": [0.8, 0.0, 0.05], "xaxis": [1, 0, 0], "yaxis": [0, 1, 0]}, "xsize": 0.3, "ysize": 0.2, "zsize": 0.1}, "guid": "x"}"#;
    let plan = Plan::from_json_str(text, "compas1.json").unwrap();
    assert_eq!(plan.len(), 1);
    assert_eq!(plan.steps[0].part, "box");
}

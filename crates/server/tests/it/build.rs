//! Issue 37: the `build` component over HTTP, as Hops sends it: can the robot build this?

use serde_json::{Value, json};

use crate::{Reaction, hang_up_while_simulating, http, output, reaction, start, status};

/// The shipped policies, as `mason serve` finds them from the repository.
fn policies() -> std::path::PathBuf {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/policies").into()
}

/// A plane item at `origin` (mm) with axes `x` and `y`.
fn plane(origin: [f64; 3], x: [f64; 3], y: [f64; 3]) -> Value {
    let v = |v: [f64; 3]| json!({"X": v[0], "Y": v[1], "Z": v[2]});
    let data = json!({"Origin": v(origin), "XAxis": v(x), "YAxis": v(y), "ZAxis": v([0.0, 0.0, 0.0])});
    json!({"type": "Rhino.Geometry.Plane", "data": data.to_string()})
}

/// The default wall's parts as Grasshopper has them: 300 × 200 × 100 mm boxes on edge (their X
/// along the world's Y, their Y up), centres in millimetres, turned by `turn` (radians about the
/// vertical) and moved by `offset` (mm), in the document.
fn wall(extra: &[[f64; 3]], turn: f64, offset: [f64; 3]) -> Vec<Value> {
    let (s, c) = turn.sin_cos();
    let rotate = |v: [f64; 3]| [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]];
    let centres = [[750.0, -152.0, 100.0], [750.0, 152.0, 100.0], [750.0, -77.0, 300.0], [750.0, 227.0, 300.0]];
    centres
        .iter()
        .chain(extra)
        .map(|p| {
            let r = rotate(*p);
            plane([r[0] + offset[0], r[1] + offset[1], r[2] + offset[2]], rotate([0.0, 1.0, 0.0]), [0.0, 0.0, 1.0])
        })
        .collect()
}

fn build_request(planes: Vec<Value>, extra: &[(&str, Value)]) -> Value {
    let number = |v: f64| json!([{"type": "System.Double", "data": v.to_string()}]);
    let mut values = vec![
        json!({"ParamName": "Planes", "InnerTree": {"{0}": planes}}),
        json!({"ParamName": "SizeX", "InnerTree": {"{0}": number(300.0)}}),
        json!({"ParamName": "SizeY", "InnerTree": {"{0}": number(200.0)}}),
        json!({"ParamName": "SizeZ", "InnerTree": {"{0}": number(100.0)}}),
    ];
    values.extend(extra.iter().map(|(name, tree)| json!({"ParamName": name, "InnerTree": {"{0}": tree}})));
    json!({"absolutetolerance": 0.001, "angletolerance": 1.0, "modelunits": "Millimeters", "dataversion": 7,
        "pointer": "build", "values": values})
}

async fn build(addr: std::net::SocketAddr, request: &Value) -> Value {
    let (code, body) = http(addr, "POST", "/solve", request.to_string().as_bytes()).await;
    assert_eq!(code, 200, "{body}");
    serde_json::from_str(&body).unwrap()
}

fn numbers(answer: &Value, name: &str) -> Vec<f64> {
    output(answer, name).iter().map(|v| v.parse().unwrap()).collect()
}

fn origin(plane: &str) -> [f64; 3] {
    let p: Value = serde_json::from_str(plane).unwrap();
    ["X", "Y", "Z"].map(|k| p["Origin"][k].as_f64().unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_buildable_wall_gets_every_step_a_success_and_its_planes_back_in_model_units() {
    let addr = start(Default::default()).await;
    let (_, meta) = http(addr, "GET", "/build", b"").await;
    let outputs = serde_json::from_str::<Value>(&meta).unwrap()["Outputs"].as_array().unwrap().len();
    let answer = build(addr, &build_request(wall(&[], 0.0, [0.0; 3]), &[])).await;
    assert_eq!(reaction(200, &answer.to_string(), outputs), Reaction::Shows { errors: vec![] });
    assert_eq!(output(&answer, "Success"), ["true"; 4]);
    assert_eq!((output(&answer, "StepsBuilt"), output(&answer, "FirstFailure")), (vec!["4"], vec!["-1"]));
    assert!(output(&answer, "Failed").is_empty() && output(&answer, "FailedPlanes").is_empty());
    for error in numbers(&answer, "PositionErrors") {
        assert!((0.0..5.0).contains(&error), "{error} mm");
    }
    let targets = wall(&[], 0.0, [0.0; 3]);
    for (got, target) in output(&answer, "Planes").iter().zip(&targets) {
        let (got, want) = (origin(got), origin(target["data"].as_str().unwrap()));
        assert!((0..3).all(|k| (got[k] - want[k]).abs() < 5.0), "{got:?} against {want:?}");
    }
    let report: Value =
        serde_json::from_str(&serde_json::from_str::<String>(output(&answer, "Report")[0]).unwrap()).unwrap();
    assert_eq!(report["steps_succeeded"], 4, "{report}");
}

/// The same wall with the robot standing elsewhere and turned: built the same, and answered in the
/// document's frame.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_robot_base_and_the_station_move_with_their_planes() {
    let addr = start(Default::default()).await;
    let (turn, offset) = (std::f64::consts::FRAC_PI_2, [2000.0, -1000.0, 0.0]);
    let (s, c) = turn.sin_cos();
    let base = plane(offset, [c, s, 0.0], [-s, c, 0.0]);
    // The default station (100, 700, 200) mm in the robot's frame, moved with it.
    let station = plane(
        [offset[0] + c * 100.0 - s * 700.0, offset[1] + s * 100.0 + c * 700.0, 200.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
    );
    let targets = wall(&[], turn, offset);
    let request = build_request(targets.clone(), &[("Base", json!([base])), ("Station", json!([station]))]);
    let answer = build(addr, &request).await;
    assert_eq!(output(&answer, "Success"), ["true"; 4], "{:?}", output(&answer, "Failures"));
    for (got, target) in output(&answer, "Planes").iter().zip(&targets) {
        let (got, want) = (origin(got), origin(target["data"].as_str().unwrap()));
        assert!((0..3).all(|k| (got[k] - want[k]).abs() < 5.0), "{got:?} against {want:?}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_part_out_of_reach_is_unreachable_at_its_index_and_the_rest_is_built() {
    let addr = start(Default::default()).await;
    let far = [2500.0, 0.0, 100.0];
    let answer = build(addr, &build_request(wall(&[far], 0.0, [0.0; 3]), &[])).await;
    assert_eq!(output(&answer, "Success"), ["true", "true", "true", "true", "false"]);
    assert_eq!((output(&answer, "FirstFailure"), output(&answer, "Failed")), (vec!["4"], vec!["4"]));
    let failures: Vec<String> =
        output(&answer, "Failures").iter().map(|f| serde_json::from_str::<String>(f).unwrap()).collect();
    assert!(failures[..4].iter().all(String::is_empty), "{failures:?}");
    assert!(failures[4].starts_with("unreachable: "), "{failures:?}");
    assert_eq!(numbers(&answer, "PositionErrors")[4], -1.0);
    let failed = output(&answer, "FailedPlanes");
    assert_eq!(failed.len(), 1);
    assert!((origin(failed[0])[0] - far[0]).abs() < 1e-3, "{failed:?}");
}

#[tokio::test]
async fn a_placer_the_server_does_not_have_is_named_with_those_it_has() {
    let addr = start(mason_server::ServerConfig { policies: policies(), ..Default::default() }).await;
    for name in ["place-everything", "../place-gnd", "/etc"] {
        let text = json!([{"type": "System.String", "data": serde_json::to_string(name).unwrap()}]);
        let request = build_request(wall(&[], 0.0, [0.0; 3]), &[("Placer", text)]);
        let (code, body) = http(addr, "POST", "/solve", request.to_string().as_bytes()).await;
        assert_eq!(code, 400, "{name}: {body}");
        match reaction(code, &body, 11) {
            Reaction::Shows { errors } => {
                assert!(errors[0].contains("Placer") && errors[0].contains("scripted, place-air"), "{errors:?}")
            }
            other => panic!("{name}: Hops {other:?}"),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_hangs_up_cancels_its_build() {
    let addr = start(Default::default()).await;
    // The wall takes seconds of simulation: hung up once it runs, it stops within a control step.
    hang_up_while_simulating(addr, &build_request(wall(&[], 0.0, [0.0; 3]), &[])).await;
    assert_eq!(status(addr).await["finished"], 0);
}

fn order_request(planes: Vec<Value>) -> Value {
    let mut request = build_request(planes, &[]);
    request["pointer"] = "order".into();
    request
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shuffled_wall_gets_an_order_in_which_every_step_builds() {
    let addr = start(Default::default()).await;
    let wall = wall(&[], 0.0, [0.0; 3]);
    let shuffled: Vec<Value> = [3, 0, 2, 1].iter().map(|&i| wall[i].clone()).collect();
    let answer = build(addr, &order_request(shuffled.clone())).await;
    assert_eq!(output(&answer, "Found"), ["true"]);
    assert_eq!(output(&answer, "Order"), ["1", "3", "0", "2"], "course by course");
    assert!(output(&answer, "Unplaceable").is_empty());
    // The planes in that order build, step by step, with the build component.
    let ordered: Vec<Value> = [1, 3, 0, 2].iter().map(|&i| shuffled[i].clone()).collect();
    let built = build(addr, &build_request(ordered, &[])).await;
    assert_eq!(output(&built, "Success"), ["true"; 4]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_floating_part_gets_no_order_and_is_named() {
    let addr = start(Default::default()).await;
    let floating = [750.0, 600.0, 500.0];
    let answer = build(addr, &order_request(wall(&[floating], 0.0, [0.0; 3]))).await;
    assert_eq!(output(&answer, "Found"), ["false"]);
    assert_eq!(output(&answer, "Unplaceable"), ["4"]);
    let reason: String = serde_json::from_str(output(&answer, "Reasons")[0]).unwrap();
    assert!(reason.starts_with("floating: nothing under it"), "{reason}");
    assert_eq!(output(&answer, "Order").len(), 4, "the rest is ordered");
    let planes = output(&answer, "UnplaceablePlanes");
    assert!((origin(planes[0])[2] - floating[2]).abs() < 1e-3, "{planes:?}");
}

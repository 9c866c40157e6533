//! The Hops service end to end over real HTTP on loopback, with requests shaped as Hops sends them.

use std::net::SocketAddr;

use serde_json::{Value, json};

mod build;
mod hops_rules;
#[path = "../../../model/tests/it/hostile_json.rs"]
mod hostile_json;

use hops_rules::{Reaction, reaction};

const SETTLE_REQUEST: &str = include_str!("../golden/settle_request.json");

/// Starts a server on a free loopback port; it lives as long as the test's runtime.
async fn start(config: mason_server::ServerConfig) -> SocketAddr {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(mason_server::serve(listener, config));
    addr
}

/// One HTTP/1.1 exchange: status code and body.
async fn http(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> (u16, String) {
    mason_server::client::request(addr, method, path, body).await.expect("the server answers")
}

async fn solve(addr: SocketAddr, request: &Value) -> (u16, Value) {
    let (status, body) = http(addr, "POST", "/solve", request.to_string().as_bytes()).await;
    (status, serde_json::from_str(&body).unwrap_or_else(|e| panic!("not JSON ({e}): {body}")))
}

/// The items of output `name`: their `data` strings.
fn output<'v>(answer: &'v Value, name: &str) -> Vec<&'v str> {
    let tree = answer["values"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["ParamName"] == name)
        .unwrap_or_else(|| panic!("no output {name}"));
    tree["InnerTree"]["0"].as_array().unwrap().iter().map(|i| i["data"].as_str().unwrap()).collect()
}

fn number(v: f64) -> Value {
    json!({"type": "System.Double", "data": v.to_string()})
}

/// A settle request for flat 300 × 200 × 100 mm boxes centred at `centres` (mm), 2 s.
fn boxes_request(pointer: &str, centres: &[[f64; 3]]) -> Value {
    mason_server::client::boxes_request(pointer, centres, 2.0)
}

#[tokio::test]
async fn metadata_is_served_as_hops_expects() {
    let addr = start(Default::default()).await;
    let (status, body) = http(addr, "GET", "/", b"").await;
    assert_eq!(status, 200);
    let list: Value = serde_json::from_str(&body).unwrap();
    let uris: Vec<&str> = list.as_array().unwrap().iter().map(|c| c["Uri"].as_str().unwrap()).collect();
    assert_eq!(uris, ["/settle", "/sequence", "/build", "/order"]);
    let (status, body) = http(addr, "GET", "/settle", b"").await;
    assert_eq!(status, 200);
    let meta: Value = serde_json::from_str(&body).unwrap();
    for key in ["Uri", "Name", "Nickname", "Description", "Category", "Subcategory", "Inputs", "Outputs"] {
        assert!(!meta[key].is_null(), "missing {key}");
    }
    let planes = &meta["Inputs"][0];
    assert_eq!(planes["Name"], "Planes");
    assert_eq!(planes["ParamType"], "Plane");
    assert_eq!(planes["AtMost"], 2_147_483_647);
    let seconds = meta["Inputs"].as_array().unwrap().iter().find(|p| p["Name"] == "Seconds").unwrap();
    assert_eq!((seconds["AtMost"].as_i64(), seconds["Default"].as_f64()), (Some(1), Some(5.0)));
    assert_eq!(http(addr, "GET", "/nothing", b"").await.0, 404);
    // Issue 37: Plan was required (`AtLeast 1` without a default), so Grasshopper refused to solve
    // the Planes route unless Plan was connected too. Every input may be left unconnected.
    for component in list.as_array().unwrap() {
        for input in component["Inputs"].as_array().unwrap() {
            assert!(hops_rules::may_be_left_unconnected(input), "{}: {input}", component["Uri"]);
        }
    }
}

/// A Hops session as the Grasshopper component drives it: metadata, then one solve per item of an
/// item input (a list of two Seconds), list inputs spread over branches, data as Newtonsoft writes
/// it (`"300.0"`, an unconnected input's empty tree), newer clients' `POST /<component>`, and the
/// metadata fetched again after a 500 whose first error is "Bad inputs".
#[tokio::test]
async fn a_hops_session_runs_one_solve_per_item_and_recovers_from_bad_inputs() {
    let addr = start(Default::default()).await;
    let (_, body) = http(addr, "GET", "/settle", b"").await;
    let meta: Value = serde_json::from_str(&body).unwrap();
    let access = |name: &str| {
        let p = meta["Inputs"].as_array().unwrap().iter().find(|p| p["Name"] == name).unwrap();
        (p["AtLeast"].as_i64().unwrap(), p["AtMost"].as_i64().unwrap())
    };
    // Hops gives item access to AtLeast 1, AtMost 1 exactly (compute.rhino3d's AccessFromInput);
    // those carry a default. Plan, with none, is a list of at most one so that it is optional.
    for item in ["Seconds", "MaxDisplacement", "MaxRotation"] {
        assert_eq!(access(item), (1, 1), "{item}");
    }
    assert_eq!(access("Plan"), (0, 1));
    for list in ["Planes", "SizeX", "SizeY", "SizeZ"] {
        assert_eq!(access(list), (0, 2_147_483_647), "{list}");
    }
    let plane = |x: f64, z: f64| {
        json!({"type": "Rhino.Geometry.Plane", "data": format!(
            "{{\"Origin\":{{\"X\":{x:.1},\"Y\":0.0,\"Z\":{z:.1}}},\"XAxis\":{{\"X\":1.0,\"Y\":0.0,\"Z\":0.0}},\
             \"YAxis\":{{\"X\":0.0,\"Y\":1.0,\"Z\":0.0}},\"ZAxis\":{{\"X\":0.0,\"Y\":0.0,\"Z\":1.0}}}}")})
    };
    let newtonsoft = |v: &str| json!([{"type": "System.Double", "data": v}]);
    let request = |seconds: &str, extra: Option<(&str, Value)>| {
        let mut values = vec![
            // Two branches of one list input: both blocks, in path order.
            json!({"ParamName": "Planes", "InnerTree": {"{0;1}": [plane(400.0, 50.0)], "{0;0}": [plane(0.0, 50.0)]}}),
            json!({"ParamName": "SizeX", "InnerTree": {"{0}": newtonsoft("300.0")}}),
            json!({"ParamName": "SizeY", "InnerTree": {"{0}": newtonsoft("200.0")}}),
            json!({"ParamName": "SizeZ", "InnerTree": {"{0}": newtonsoft("100.0")}}),
            json!({"ParamName": "Plan", "InnerTree": {}}),
            json!({"ParamName": "Seconds", "InnerTree": {"{0}": newtonsoft(seconds)}}),
        ];
        values.extend(extra.map(|(name, tree)| json!({"ParamName": name, "InnerTree": tree})));
        json!({"absolutetolerance": 0.001, "angletolerance": 1.0, "modelunits": "Millimeters",
            "dataversion": 7, "pointer": "/settle", "cachesolve": false, "recursionlevel": 0, "values": values})
    };
    // A list of two Seconds on an item input: two requests, one item each; the newer clients post
    // to the component's path.
    for (path, seconds) in [("/solve", "1.0"), ("/settle", "2.0")] {
        let (status, body) = http(addr, "POST", path, request(seconds, None).to_string().as_bytes()).await;
        assert_eq!(status, 200, "{path}: {body}");
        let answer: Value = serde_json::from_str(&body).unwrap();
        assert_eq!(output(&answer, "Stable"), ["true"]);
        assert_eq!(output(&answer, "Planes").len(), 2, "both branches' planes");
        let report: Value =
            serde_json::from_str(&serde_json::from_str::<String>(output(&answer, "Report")[0]).unwrap()).unwrap();
        assert_eq!(report["seconds"].as_f64(), Some(seconds.parse().unwrap()), "{report}");
    }
    // A definition gone stale (an input the component no longer has): "Bad inputs", so Hops reads
    // the metadata again, and the corrected request solves.
    let stale = request("1.0", Some(("Duration", json!({"{0}": newtonsoft("3.0")}))));
    let (status, body) = http(addr, "POST", "/solve", stale.to_string().as_bytes()).await;
    assert_eq!(reaction(status, &body, 6), Reaction::Rebuilds, "{status} {body}");
    let errors: Value = serde_json::from_str(&body).unwrap();
    assert_eq!(errors["errors"][0], "Bad inputs");
    assert!(errors["errors"][1].as_str().unwrap().contains("Duration"), "{body}");
    let (status, again) = http(addr, "GET", "/settle", b"").await;
    assert_eq!((status, serde_json::from_str::<Value>(&again).unwrap()), (200, meta.clone()));
    assert_eq!(http(addr, "POST", "/settle", request("1.0", None).to_string().as_bytes()).await.0, 200);
    // Posting to a component that does not exist is a 404 in Hops's JSON form.
    let (status, body) = http(addr, "POST", "/explode", request("1.0", None).to_string().as_bytes()).await;
    assert_eq!(status, 404);
    assert!(serde_json::from_str::<Value>(&body).unwrap()["errors"][0].as_str().unwrap().contains("explode"));
}

#[tokio::test]
async fn golden_hops_request_for_a_stable_wall() {
    let addr = start(Default::default()).await;
    let (status, answer) = solve(addr, &serde_json::from_str(SETTLE_REQUEST).unwrap()).await;
    assert_eq!(status, 200, "{answer}");
    assert_eq!(output(&answer, "Stable"), ["true"]);
    let planes = output(&answer, "Planes");
    assert_eq!(planes.len(), 3);
    // Millimetres in, millimetres out: the top block's centre is still about 150 mm up.
    let top: Value = serde_json::from_str(planes[2]).unwrap();
    assert!((top["Origin"]["Z"].as_f64().unwrap() - 150.0).abs() < 1.0, "{top}");
    for d in output(&answer, "Displacements") {
        assert!(d.parse::<f64>().unwrap() < 1.0, "displacement {d} mm");
    }
    let report_text: String = serde_json::from_str(output(&answer, "Report")[0]).unwrap();
    let report: Value = serde_json::from_str(&report_text).unwrap();
    assert_eq!(report["parts"].as_array().unwrap().len(), 3);
}

#[tokio::test]
async fn collapsing_overhang_is_unstable_and_names_the_part_that_moved_first() {
    let addr = start(Default::default()).await;
    let (status, answer) = solve(addr, &boxes_request("settle", &[[0.0, 0.0, 50.0], [200.0, 0.0, 150.0]])).await;
    assert_eq!(status, 200, "{answer}");
    assert_eq!(output(&answer, "Stable"), ["false"]);
    assert_eq!(output(&answer, "FirstMovers"), ["1"]);
}

#[tokio::test]
async fn sequence_reports_the_first_step_that_fails() {
    let addr = start(Default::default()).await;
    // Base, a block hanging 60 % over the base's edge, then its counterweight too late.
    let plan = json!({"blocks": [
        {"size_m": [0.3, 0.2, 0.1], "position_m": [0.0, 0.0, 0.05]},
        {"size_m": [0.3, 0.2, 0.1], "position_m": [0.18, 0.0, 0.15]},
        {"size_m": [0.3, 0.2, 0.1], "position_m": [0.05, 0.0, 0.25]}]});
    let request = json!({"pointer": "sequence", "modelunits": "Meters", "values": [
        {"ParamName": "Plan", "InnerTree": {"0": [{"type": "System.String", "data": serde_json::to_string(&plan.to_string()).unwrap()}]}}]});
    let (status, answer) = solve(addr, &request).await;
    assert_eq!(status, 200, "{answer}");
    assert_eq!(output(&answer, "Stable"), ["false"]);
    assert_eq!(output(&answer, "FirstFailure"), ["1"]);
}

#[tokio::test]
async fn bad_and_hostile_requests_get_clear_errors_and_the_server_keeps_serving() {
    let addr = start(mason_server::ServerConfig { max_body_bytes: 1 << 20, ..Default::default() }).await;
    let good = boxes_request("settle", &[[0.0, 0.0, 50.0]]);
    let mut nan = good.clone();
    nan["values"][1]["InnerTree"]["{0}"][0]["data"] = "NaN".into();
    let mut wrong_type = good.clone();
    wrong_type["values"][4]["InnerTree"]["{0}"][0]["data"] = "\"five\"".into();
    let mut too_long = good.clone();
    too_long["values"][4]["InnerTree"]["{0}"][0]["data"] = "1e9".into();
    let mut mismatched = good.clone();
    mismatched["values"][2]["InnerTree"]["{0}"] = json!([number(1.0), number(2.0)]);
    let mut bad_plane = good.clone();
    bad_plane["values"][0]["InnerTree"]["{0}"][0]["data"] = r#"{"Origin": {"X": 0}}"#.into();
    let mut unknown = good.clone();
    unknown["pointer"] = "explode".into();
    let mut no_parts = good.clone();
    no_parts["values"][0]["InnerTree"]["{0}"] = json!([]);
    let mut units = good.clone();
    units["modelunits"] = "Furlongs".into();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("not JSON", b"{\"pointer\": ".to_vec(), "not JSON"),
        ("no pointer", br#"{"values": []}"#.to_vec(), "pointer"),
        ("NaN size", nan.to_string().into_bytes(), "SizeX"),
        ("wrong type", wrong_type.to_string().into_bytes(), "Seconds"),
        ("too long", too_long.to_string().into_bytes(), "Seconds"),
        ("mismatched counts", mismatched.to_string().into_bytes(), "SizeY"),
        ("bad plane", bad_plane.to_string().into_bytes(), "Planes"),
        ("unknown component", unknown.to_string().into_bytes(), "explode"),
        ("no parts", no_parts.to_string().into_bytes(), "no parts"),
        ("unknown units", units.to_string().into_bytes(), "Furlongs"),
    ];
    for (what, body, mention) in cases {
        let (status, text) = http(addr, "POST", "/solve", &body).await;
        let expected = if what == "unknown component" { 404 } else { 400 };
        assert_eq!(status, expected, "{what}: {text}");
        shown_by_hops(status, &text, mention, what);
    }
    // An enormous count of items is refused before any work.
    let many: Vec<Value> = (0..200_001).map(|_| json!({"type": "System.Double", "data": "1"})).collect();
    let huge = json!({"pointer": "settle", "values": [{"ParamName": "SizeX", "InnerTree": {"0": many}}]}).to_string();
    let big_server = start(mason_server::ServerConfig { max_body_bytes: 16 << 20, ..Default::default() }).await;
    let (status, text) = http(big_server, "POST", "/solve", huge.as_bytes()).await;
    assert_eq!(status, 400);
    shown_by_hops(status, &text, "more than 200000 items", "200,001 items");
    // A body over the limit is refused with 413, in Hops's JSON error form.
    let (status, text) = http(addr, "POST", "/solve", &vec![b' '; 2 << 20]).await;
    assert_eq!(status, 413);
    shown_by_hops(status, &text, "request body over 1048576 bytes", "413");
    // Still serving.
    let (status, answer) = solve(addr, &good).await;
    assert_eq!(status, 200);
    assert_eq!(output(&answer, "Stable"), ["true"]);
}

/// Issue 37: every validation error was a 500 whose first error was "Bad inputs", which makes
/// Hops fetch the metadata, rebuild the component and send the same inputs again: a typo looped.
/// Hops must show the error and stop; `what` names the case.
fn shown_by_hops(status: u16, body: &str, mention: &str, what: &str) {
    match reaction(status, body, 6) {
        Reaction::Shows { errors } => {
            assert!(errors.iter().any(|e| e.contains(mention)), "{what}: {errors:?} should mention {mention}")
        }
        other => panic!("{what}: Hops {other:?} on {status} {body}"),
    }
}

/// Issue 37: `/settle/`, with a trailing slash, was a 404 without a content type, which Hops
/// reports as "Unable to connect to server". The path is the component's; older clients solve
/// it at `/settle/solve`, newer ones at `/solve` with the pointer `settle/`.
#[tokio::test]
async fn a_component_path_with_a_trailing_slash_is_the_component() {
    let addr = start(Default::default()).await;
    let reply = mason_server::client::send(addr, "GET", "/settle/", b"").await.unwrap();
    assert_eq!((reply.status, reply.header("content-type")), (200, Some("application/json")), "{}", reply.body);
    assert_eq!(serde_json::from_str::<Value>(&reply.body).unwrap()["Uri"], "/settle");
    let mut request = boxes_request("settle/", &[[0.0, 0.0, 50.0]]);
    for path in ["/solve", "/settle/solve", "/settle/"] {
        request["pointer"] = if path == "/solve" { "settle/".into() } else { "/settle/".into() };
        let (status, body) = http(addr, "POST", path, request.to_string().as_bytes()).await;
        assert_eq!(status, 200, "{path}: {body}");
        assert_eq!(output(&serde_json::from_str(&body).unwrap(), "Stable"), ["true"], "{path}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn simultaneous_solves_each_get_their_own_answer() {
    let addr = start(Default::default()).await;
    let tasks: Vec<_> = (1..=12usize)
        .map(|n| {
            // n blocks side by side: each answer must carry exactly n planes.
            let centres: Vec<[f64; 3]> = (0..n).map(|i| [i as f64 * 400.0, 0.0, 50.0]).collect();
            let request = boxes_request("settle", &centres);
            tokio::spawn(async move { (n, solve(addr, &request).await) })
        })
        .collect();
    for task in tasks {
        let (n, (status, answer)) = task.await.unwrap();
        assert_eq!(status, 200);
        assert_eq!(output(&answer, "Planes").len(), n);
        assert_eq!(output(&answer, "Stable"), ["true"]);
    }
}

/// A slow structure: 1,000 boxes in a loose cloud that falls and tumbles for a minute (seconds of
/// computing, even in release).
fn tumbling_request() -> Value {
    let centres: Vec<[f64; 3]> = (0..1000)
        .map(|i| [(i % 10) as f64 * 350.0, ((i / 10) % 10) as f64 * 250.0, 100.0 + (i / 100) as f64 * 400.0])
        .collect();
    let mut request = boxes_request("settle", &centres);
    request["values"][4]["InnerTree"]["{0}"][0]["data"] = "60".into();
    request
}

async fn status(addr: SocketAddr) -> Value {
    serde_json::from_str(&http(addr, "GET", "/status", b"").await.1).unwrap()
}

/// Waits (up to 60 s) until `GET /status` shows `field` equal to `want`.
async fn until(addr: SocketAddr, field: &str, want: u64) -> Value {
    for _ in 0..1200 {
        let now = status(addr).await;
        if now[field] == want {
            return now;
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    panic!("`{field}` never became {want}: {}", status(addr).await)
}

/// Issue 16, defect 2: a request could keep the server simulating with no deadline.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_solve_past_its_deadline_is_stopped_and_answered() {
    let addr = start(mason_server::ServerConfig { request_timeout_s: 0.3, ..Default::default() }).await;
    let (code, answer) = solve(addr, &tumbling_request()).await;
    assert_eq!(code, 504, "{answer}");
    shown_by_hops(code, &answer.to_string(), "", "past the deadline");
    assert!(answer.to_string().contains("0.3 s") || answer.to_string().contains("deadline"), "{answer}");
    let now = until(addr, "simulating", 0).await;
    assert_eq!((now["past_deadline"].as_u64(), now["finished"].as_u64()), (Some(1), Some(0)), "{now}");
}

/// Sends `request` and hangs up once its simulation runs (sooner, the request may be dropped
/// before it starts); it must then be counted cancelled and stopped, not run to its end.
async fn hang_up_while_simulating(addr: SocketAddr, request: &Value) {
    let body = request.to_string();
    let connection = mason_server::client::send_without_reading(addr, "/solve", body.as_bytes()).await.unwrap();
    until(addr, "simulating", 1).await;
    drop(connection);
    let now = until(addr, "cancelled", 1).await;
    assert_eq!(now["finished"], 0, "{now}");
    until(addr, "simulating", 0).await;
}

/// Issue 16, defect 2: a client that had gone left its simulation running.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_hangs_up_cancels_its_solve() {
    let addr = start(Default::default()).await;
    // The structure takes seconds to simulate.
    hang_up_while_simulating(addr, &tumbling_request()).await;
    let (code, answer) = solve(addr, &boxes_request("settle", &[[0.0, 0.0, 50.0]])).await;
    assert_eq!((code, output(&answer, "Stable")), (200, vec!["true"]));
}

/// Issue 16: requests beyond the bound were queued without end.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_beyond_the_bound_gets_503_with_retry_after() {
    let config = mason_server::ServerConfig { concurrent_solves: 1, queued_solves: 0, ..Default::default() };
    let addr = start(config).await;
    let slow = tokio::spawn(async move { solve(addr, &tumbling_request()).await });
    until(addr, "simulating", 1).await;
    let body = boxes_request("settle", &[[0.0, 0.0, 50.0]]).to_string();
    let busy = mason_server::client::send(addr, "POST", "/solve", body.as_bytes()).await.unwrap();
    assert_eq!(busy.status, 503, "{}", busy.body);
    shown_by_hops(busy.status, &busy.body, "busy", "503");
    assert_eq!(busy.header("retry-after"), Some("2"));
    let errors: Value = serde_json::from_str(&busy.body).unwrap();
    assert!(errors["errors"][0].as_str().unwrap().starts_with("busy"), "{}", busy.body);
    slow.abort();
    until(addr, "simulating", 0).await;
    assert_eq!(solve(addr, &boxes_request("settle", &[[0.0, 0.0, 50.0]])).await.0, 200);
}

/// Issue 16, defect 2: 2,000 coincident boxes simulated for minutes and grew to 385 MB.
#[tokio::test]
async fn coincident_and_too_many_boxes_are_refused_before_any_work() {
    let addr = start(Default::default()).await;
    let (status_code, answer) = solve(addr, &boxes_request("settle", &[[0.0, 0.0, 50.0]; 2000])).await;
    assert_eq!(status_code, 400);
    assert!(answer.to_string().contains("at most 1000"), "{answer}");
    let (status_code, answer) = solve(addr, &boxes_request("settle", &[[0.0, 0.0, 50.0]; 20])).await;
    assert_eq!(status_code, 400);
    assert!(answer.to_string().contains("blocks 0 and 1") && answer.to_string().contains("interpenetrate"), "{answer}");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(hostile_json::cases()))]

    /// Issue 16: Hops request bodies, generated hostile, parse to a request or to an error naming
    /// the field; never a panic.
    #[test]
    fn hops_request_bodies_never_panic(value in hostile_json::hostile_json()) {
        match mason_server::SolveRequest::parse(&value) {
            Ok(request) => {
                // The inputs a solve reads, read the same way.
                for param in ["SizeX", "SizeY", "SizeZ", "Seconds"] {
                    let _ = request.numbers(param);
                }
                let _ = request.planes("Planes");
                let _ = request.text("Plan");
            }
            Err(e) => proptest::prop_assert!(!e.to_string().is_empty()),
        }
        let _ = mason_stability::blocks_from_json(&value.to_string(), "b.json", &Default::default());
    }
}

/// Issue 16: the server under a mixed load of valid and hostile requests: every answer correct,
/// memory bounded, and the small requests' latency reported. The full soak (1,000 requests) is
/// `cargo bench -p mason-server --bench soak`.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_short_soak_of_valid_and_hostile_requests_answers_every_one_correctly() {
    let addr = start(mason_server::ServerConfig { request_timeout_s: 1.0, ..Default::default() }).await;
    let report = mason_server::client::soak(addr, &mason_server::client::soak_cases(), 80, 8).await;
    assert!(report.wrong.is_empty(), "wrong answers: {:?}", report.wrong);
    let resident = mason_server::client::resident_bytes().unwrap_or(0);
    assert!(resident < 1 << 30, "resident memory {} MB", resident >> 20);
    eprintln!("short soak: {report:?}, resident {} MB", resident >> 20);
    until(addr, "simulating", 0).await;
}

/// Reads a connection until the server closes it or `within` passes: what it answered, and
/// whether it closed.
async fn read_until_closed(stream: &mut tokio::net::TcpStream, within: std::time::Duration) -> (String, bool) {
    use tokio::io::AsyncReadExt;
    let mut raw = Vec::new();
    let closed = tokio::time::timeout(within, stream.read_to_end(&mut raw)).await.is_ok();
    (String::from_utf8_lossy(&raw).into_owned(), closed)
}

/// Issue 40: idle sockets, half-sent headers and a body at 1 byte every 3 s all stayed open past
/// 60 s. Now an idle connection and a half-sent head are closed after the header timeout, and a
/// body not received in time is answered 408 in Hops's JSON form.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_clients_are_closed_or_answered_at_their_timeouts() {
    use tokio::io::AsyncWriteExt;
    let config = mason_server::ServerConfig { header_timeout_s: 0.3, body_timeout_s: 0.3, ..Default::default() };
    let addr = start(config).await;
    let wait = std::time::Duration::from_secs(10);
    let mut idle = tokio::net::TcpStream::connect(addr).await.unwrap();
    let mut half_head = tokio::net::TcpStream::connect(addr).await.unwrap();
    half_head.write_all(b"POST /solve HTTP/1.1\r\nHost: localhost\r\n").await.unwrap();
    let mut slow_body = tokio::net::TcpStream::connect(addr).await.unwrap();
    slow_body.write_all(b"POST /solve HTTP/1.1\r\nHost: localhost\r\nContent-Length: 1000\r\n\r\n{").await.unwrap();
    assert_eq!(read_until_closed(&mut idle, wait).await, (String::new(), true), "idle");
    assert!(read_until_closed(&mut half_head, wait).await.1, "half-sent head");
    let (answer, _) = read_until_closed(&mut slow_body, wait).await;
    assert!(answer.starts_with("HTTP/1.1 408"), "{answer}");
    let body = answer.split_once("\r\n\r\n").map_or("", |(_, body)| body);
    assert!(body.contains("request body not received within 0.3 s"), "{answer}");
    shown_by_hops(408, body, "Request timeout", "slow body");
    // A keep-alive connection is closed once it idles after its answer, too.
    let mut kept = tokio::net::TcpStream::connect(addr).await.unwrap();
    kept.write_all(b"GET /status HTTP/1.1\r\nHost: localhost\r\n\r\n").await.unwrap();
    let (answer, closed) = read_until_closed(&mut kept, wait).await;
    assert!(answer.starts_with("HTTP/1.1 200") && closed, "{answer}");
    assert_eq!(http(addr, "GET", "/status", b"").await.0, 200, "still serving");
}

/// Issue 40: 1,100 idle connections under `ulimit -n 1024` made a normal solve time out, with
/// nothing logged. Connections past the limit are answered 503 in JSON and closed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_past_the_limit_are_answered_503_and_closed() {
    let addr = start(mason_server::ServerConfig { max_connections: 3, ..Default::default() }).await;
    let mut idle = Vec::new();
    for _ in 0..3 {
        idle.push(tokio::net::TcpStream::connect(addr).await.unwrap());
    }
    // The server counts a connection once it has accepted it: one more opened before all three
    // were accepted takes a slot itself, and the next is refused.
    let mut answer = String::new();
    for _ in 0..5 {
        let mut extra = tokio::net::TcpStream::connect(addr).await.unwrap();
        let (text, closed) = read_until_closed(&mut extra, std::time::Duration::from_secs(2)).await;
        if closed && text.starts_with("HTTP/1.1 503") {
            answer = text;
            break;
        }
        idle.push(extra);
    }
    assert!(answer.starts_with("HTTP/1.1 503"), "no connection was refused");
    let body = answer.split_once("\r\n\r\n").unwrap().1;
    let errors: Value = serde_json::from_str(body).unwrap();
    assert!(errors["errors"][0].as_str().unwrap().contains("too many connections"), "{body}");
    drop(idle);
    tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    let (code, answer) = solve(addr, &boxes_request("settle", &[[0.0, 0.0, 50.0]])).await;
    assert_eq!((code, output(&answer, "Stable")), (200, vec!["true"]));
}

/// Issue 40: the 404 and 405 answers had empty bodies. Every error is in Hops's JSON form.
#[tokio::test]
async fn unknown_routes_and_methods_are_answered_in_json() {
    let addr = start(Default::default()).await;
    for (method, path, code, mention) in
        [("GET", "/settle/deeper", 404, "no route /settle/deeper"), ("DELETE", "/solve", 405, "DELETE /solve")]
    {
        let reply = mason_server::client::send(addr, method, path, b"").await.unwrap();
        assert_eq!(reply.status, code, "{method} {path}: {}", reply.body);
        assert_eq!(reply.header("content-type"), Some("application/json"), "{method} {path}");
        let errors: Value = serde_json::from_str(&reply.body).unwrap();
        assert!(errors["errors"][0].as_str().unwrap().contains(mention), "{}", reply.body);
        shown_by_hops(reply.status, &reply.body, mention, path);
    }
}

/// Issue 40: the 414 and 431 answers had empty bodies (hyper wrote them). Now a request head past
/// the server's limits is answered in the same JSON as every other error, and the connection
/// then serves the next request.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn long_paths_and_oversized_headers_are_answered_in_json() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let addr = start(Default::default()).await;
    let long_path = format!("/settle?{}", "x".repeat(mason_server::MAX_URI_BYTES));
    let many: String = (0..=mason_server::MAX_HEADERS).map(|i| format!("x-field-{i}: {i}\r\n")).collect();
    let large = format!("x-large: {}\r\n", "y".repeat(mason_server::MAX_HEADER_BYTES));
    for (path, extra, code, mention) in [
        (long_path.as_str(), "", 414, "at most 8192"),
        ("/", many.as_str(), 431, "103 header fields"),
        ("/", large.as_str(), 431, "at most 100 fields of 65536 bytes"),
    ] {
        let mut stream = tokio::net::TcpStream::connect(addr).await.unwrap();
        let head = format!("GET {path} HTTP/1.1\r\nHost: localhost\r\n{extra}Connection: close\r\n\r\n");
        stream.write_all(head.as_bytes()).await.unwrap();
        let mut raw = Vec::new();
        stream.read_to_end(&mut raw).await.unwrap();
        let raw = String::from_utf8_lossy(&raw);
        let (answer_head, body) = raw.split_once("\r\n\r\n").unwrap_or_else(|| panic!("no answer: {raw}"));
        assert!(answer_head.starts_with(&format!("HTTP/1.1 {code} ")), "{answer_head}");
        assert!(answer_head.to_ascii_lowercase().contains("content-type: application/json"), "{answer_head}");
        let errors: Value = serde_json::from_str(body).unwrap_or_else(|e| panic!("{code}: not JSON ({e}): {body}"));
        assert!(errors["errors"][0].as_str().unwrap().contains(mention), "{body}");
        shown_by_hops(code, body, mention, path);
    }
    // The server still answers, and a head just within the limits is served.
    let (code, _) = http(addr, "GET", &format!("/settle?{}", "x".repeat(100)), b"").await;
    assert_eq!(code, 200);
}

/// Issue 40: `/status` missed the cancelled requests that were still queued (10 hang-ups counted
/// 2), and a small body asking for much work (192 blocks for 60 s) took the small requests'
/// lane. Now every admitted request that is hung up on counts, and the lanes go by work.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn queued_hang_ups_are_counted_and_heavy_small_bodies_leave_the_small_lane_free() {
    let config = mason_server::ServerConfig { concurrent_solves: 1, queued_solves: 8, ..Default::default() };
    let addr = start(config).await;
    let heavy = tumbling_request().to_string();
    // 40 boxes falling for 60 s: a body of a few kilobytes, 2,400 part-seconds of work.
    let small_but_heavy = mason_server::client::small_but_heavy_request().to_string();
    assert!(small_but_heavy.len() < 16 << 10, "{} bytes", small_but_heavy.len());
    let running = mason_server::client::send_without_reading(addr, "/solve", heavy.as_bytes()).await.unwrap();
    until(addr, "simulating", 1).await;
    let mut queued = Vec::new();
    for _ in 0..3 {
        queued.push(
            mason_server::client::send_without_reading(addr, "/solve", small_but_heavy.as_bytes()).await.unwrap(),
        );
    }
    until(addr, "admitted", 4).await;
    // The large lane is busy with a heavy solve and three waiting: a one-box solve still runs.
    let (code, answer) = solve(addr, &boxes_request("settle", &[[0.0, 0.0, 50.0]])).await;
    assert_eq!((code, output(&answer, "Stable")), (200, vec!["true"]));
    let now = status(addr).await;
    assert_eq!((now["finished"].as_u64(), now["simulating"].as_u64()), (Some(1), Some(1)), "{now}");
    drop(queued);
    until(addr, "cancelled", 3).await;
    drop(running);
    let now = until(addr, "cancelled", 4).await;
    assert_eq!(now["finished"], 1, "{now}");
    until(addr, "admitted", 0).await;
}

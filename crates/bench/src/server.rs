//! The server's benchmark (the `server` half of `mason bench stability`): Hops solves per second
//! of a small structure, several requests in flight, over HTTP on the loopback.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::Serialize;

use mason_server::{ServerConfig, client, serve};

/// Simulated seconds of each benchmark solve.
pub const SOLVE_SECONDS: f64 = 5.0;

/// What [`solve_rate`] measures.
#[derive(Clone, Debug, Serialize)]
pub struct SolveRate {
    /// Blocks in the structure.
    pub structure_blocks: usize,
    /// Seconds simulated per solve.
    pub seconds_simulated: f64,
    /// Requests sent.
    pub requests: usize,
    /// Requests in flight at once.
    pub concurrency: usize,
    /// Requests answered per second of wall-clock time.
    pub requests_per_s: f64,
    /// Requests not answered with 200.
    pub failures: usize,
}

/// Starts a server on a free loopback port and sends it `requests` settle solves of the boxes
/// centred at `centres_mm` (mm), `concurrency` at a time.
pub fn solve_rate(centres_mm: &[[f64; 3]], requests: usize, concurrency: usize) -> std::io::Result<SolveRate> {
    let body = client::boxes_request("settle", centres_mm, SOLVE_SECONDS).to_string();
    let runtime = tokio::runtime::Runtime::new()?;
    let (requests_per_s, failures) = runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
        let addr = listener.local_addr()?;
        tokio::spawn(serve(listener, ServerConfig::default()));
        let started = std::time::Instant::now();
        let next = Arc::new(AtomicUsize::new(0));
        let workers: Vec<_> = (0..concurrency.max(1))
            .map(|_| {
                let (next, body) = (next.clone(), body.clone());
                tokio::spawn(async move {
                    let mut failures = 0;
                    while next.fetch_add(1, Ordering::Relaxed) < requests {
                        match client::request(addr, "POST", "/solve", body.as_bytes()).await {
                            Ok((200, _)) => {}
                            _ => failures += 1,
                        }
                    }
                    failures
                })
            })
            .collect();
        let mut failures = 0;
        for w in workers {
            failures += w.await.map_err(std::io::Error::other)?;
        }
        Ok::<_, std::io::Error>((requests as f64 / started.elapsed().as_secs_f64(), failures))
    })?;
    Ok(SolveRate {
        structure_blocks: centres_mm.len(),
        seconds_simulated: SOLVE_SECONDS,
        requests,
        concurrency,
        requests_per_s,
        failures,
    })
}

/// The `build` and `order` components' request times on one structure (`mason bench construction`).
#[derive(Clone, Debug, Serialize)]
pub struct ConstructionTimes {
    /// The structure.
    pub name: String,
    /// Its parts.
    pub parts: usize,
    /// `build` of the plan in its order: wall-clock seconds per request, median and runs.
    pub build_s: crate::Median,
    /// Its steps built, as the last answer's `StepsBuilt`.
    pub steps_built: u64,
    /// `order` of the parts shuffled (with the robot's confirmation): seconds per request.
    pub order_s: crate::Median,
    /// Whether the last answer found an order, and the work it reported.
    pub order_found: bool,
    /// Partial structures the search simulated.
    pub stability_checks: u64,
    /// Robot builds it simulated.
    pub builds: u64,
}

fn plan_request(pointer: &str, plan: &mason_model::Plan) -> String {
    let text = serde_json::to_string(&plan.to_json()).expect("strings serialise");
    serde_json::json!({"pointer": pointer, "modelunits": "Meters", "values": [
        {"ParamName": "Plan", "InnerTree": {"{0}": [{"type": "System.String", "data": text}]}}]})
    .to_string()
}

/// The first item of output `name` of a Hops answer.
fn first_item(answer: &serde_json::Value, name: &str) -> Option<String> {
    let tree = answer["values"].as_array()?.iter().find(|v| v["ParamName"] == name)?;
    tree["InnerTree"]["0"][0]["data"].as_str().map(str::to_owned)
}

/// Starts a server on a free loopback port and times, `runs` times each, a `build` request of each
/// case's plan and an `order` request of its shuffled parts, one at a time.
pub fn construction_times(cases: &[crate::order::Case], runs: usize) -> std::io::Result<Vec<ConstructionTimes>> {
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
        let addr = listener.local_addr()?;
        tokio::spawn(serve(listener, ServerConfig::default()));
        let mut figures = Vec::new();
        for case in cases {
            let time = |pointer: &'static str, plan: &mason_model::Plan| {
                let body = plan_request(pointer, plan);
                async move {
                    let mut times = Vec::new();
                    let mut answer = serde_json::Value::Null;
                    for _ in 0..runs.max(1) {
                        let started = std::time::Instant::now();
                        let (status, text) = client::request(addr, "POST", "/solve", body.as_bytes()).await?;
                        times.push(started.elapsed().as_secs_f64());
                        if status != 200 {
                            return Err(std::io::Error::other(format!("{pointer}: HTTP {status}: {text}")));
                        }
                        answer = serde_json::from_str(&text).map_err(std::io::Error::other)?;
                    }
                    Ok::<_, std::io::Error>((crate::median(times), answer))
                }
            };
            let (build_s, built) = time("build", &case.plan).await?;
            let (order_s, ordered) = time("order", &case.shuffled).await?;
            let report: serde_json::Value = first_item(&ordered, "Report")
                .and_then(|r| serde_json::from_str::<String>(&r).ok())
                .and_then(|r| serde_json::from_str(&r).ok())
                .unwrap_or_default();
            figures.push(ConstructionTimes {
                name: case.name.clone(),
                parts: case.plan.len(),
                build_s,
                steps_built: first_item(&built, "StepsBuilt").and_then(|s| s.parse().ok()).unwrap_or(0),
                order_s,
                order_found: report["found"].as_bool().unwrap_or(false),
                stability_checks: report["stability_checks"].as_u64().unwrap_or(0),
                builds: report["builds"].as_u64().unwrap_or(0),
            });
        }
        Ok(figures)
    })
}

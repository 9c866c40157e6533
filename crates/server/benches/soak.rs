//! The Hops server's soak: 1,000 requests (`SOAK_REQUESTS`), 8 in flight, cycling through valid
//! small structures and hostile ones (`mason_server::client::soak_cases`), on loopback, while
//! 1,000 idle connections (`SOAK_IDLE`) stay open and two clients keep sending small bodies of
//! heavy work. Prints JSON: wrong answers (must be none), the small requests' latency (issue 40's
//! target: p99 under 100 ms) and the resident memory.
//!
//! `cargo bench -p mason-server --bench soak`

fn main() {
    let setting = |name: &str, default: usize| std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default);
    let (requests, idle) = (setting("SOAK_REQUESTS", 1000), setting("SOAK_IDLE", 1000));
    let runtime = tokio::runtime::Runtime::new().expect("a tokio runtime");
    let (report, resident) = runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("a loopback port");
        let addr = listener.local_addr().expect("its address");
        let config = mason_server::ServerConfig { request_timeout_s: 1.0, ..Default::default() };
        tokio::spawn(mason_server::serve(listener, config));
        let before = mason_server::client::resident_bytes();
        let mut hostile = mason_server::client::hold_idle_connections(addr, idle);
        let heavy = mason_server::client::small_but_heavy_request().to_string().into_bytes();
        hostile.extend((0..2).map(|_| mason_server::client::repeat_request(addr, heavy.clone())));
        // Let the idle connections open before the measured requests.
        tokio::time::sleep(std::time::Duration::from_secs(1)).await;
        let report = mason_server::client::soak(addr, &mason_server::client::soak_cases(), requests, 8).await;
        hostile.iter().for_each(tokio::task::JoinHandle::abort);
        (report, (before, mason_server::client::resident_bytes()))
    });
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find_map(|l| l.strip_prefix("model name").map(|m| m.trim_start_matches([' ', '\t', ':']).to_owned()))
        })
        .unwrap_or_default();
    let out = serde_json::json!({
        "cpu": cpu,
        "cores": std::thread::available_parallelism().map_or(1, |n| n.get()),
        "soak": report,
        "idle_connections": idle,
        "heavy_clients": 2,
        "resident_mb": {"before": resident.0.map(|b| b >> 20), "after": resident.1.map(|b| b >> 20)},
    });
    println!("{}", serde_json::to_string_pretty(&out).expect("plain data"));
    assert!(report.wrong.is_empty(), "wrong answers: {:?}", report.wrong);
}

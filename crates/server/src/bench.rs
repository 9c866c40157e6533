//! The server's benchmark (the `server` half of `mason bench stability`): Hops solves per second
//! of a small structure, several requests in flight, over HTTP on the loopback.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::Serialize;

use crate::{ServerConfig, client, serve};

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

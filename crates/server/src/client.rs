//! A minimal HTTP/1.1 client for talking to the service on loopback from tests and benchmarks
//! (one request per connection), so they need no HTTP client crate.

use std::net::SocketAddr;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// One answer: its status, the header lines and the body.
pub struct Reply {
    /// HTTP status code (0 if the answer was not HTTP).
    pub status: u16,
    /// The header block, as sent.
    pub head: String,
    /// The body.
    pub body: String,
}

impl Reply {
    /// The value of header `name` (case-insensitive).
    pub fn header(&self, name: &str) -> Option<&str> {
        self.head.lines().find_map(|l| {
            let (key, value) = l.split_once(':')?;
            key.trim().eq_ignore_ascii_case(name).then(|| value.trim())
        })
    }
}

/// Sends one request and returns the status code and body.
pub async fn request(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> std::io::Result<(u16, String)> {
    send(addr, method, path, body).await.map(|r| (r.status, r.body))
}

/// Sends one request and returns the whole answer.
pub async fn send(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> std::io::Result<Reply> {
    let mut stream = TcpStream::connect(addr).await?;
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    // The server may answer and close before reading an oversized body: keep going to read it.
    let sent = stream.write_all(head.as_bytes()).await.and(stream.write_all(body).await);
    let mut raw = Vec::new();
    let read = stream.read_to_end(&mut raw).await;
    if raw.is_empty() {
        sent?;
        read?;
    }
    let text = String::from_utf8_lossy(&raw).into_owned();
    let status = text.split(' ').nth(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    Ok(Reply { status, head: head.to_owned(), body: body.to_owned() })
}

/// Sends a request and returns the open connection without reading the answer: dropping it hangs
/// up, as a client that gives up does.
pub async fn send_without_reading(addr: SocketAddr, path: &str, body: &[u8]) -> std::io::Result<TcpStream> {
    let mut stream = TcpStream::connect(addr).await?;
    let head = format!(
        "POST {path} HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes()).await?;
    stream.write_all(body).await?;
    stream.flush().await?;
    Ok(stream)
}

/// A Hops `settle` or `sequence` request, as Grasshopper sends it, for flat 300 × 200 × 100 mm
/// boxes centred at `centres` (millimetres), simulated for `seconds`.
pub fn boxes_request(pointer: &str, centres: &[[f64; 3]], seconds: f64) -> serde_json::Value {
    use serde_json::json;
    let plane = |c: &[f64; 3]| {
        let data = json!({"Origin": {"X": c[0], "Y": c[1], "Z": c[2]}, "XAxis": {"X": 1, "Y": 0, "Z": 0},
            "YAxis": {"X": 0, "Y": 1, "Z": 0}, "ZAxis": {"X": 0, "Y": 0, "Z": 1}});
        json!({"type": "Rhino.Geometry.Plane", "data": data.to_string()})
    };
    let number = |v: f64| json!([{"type": "System.Double", "data": v.to_string()}]);
    json!({"absolutetolerance": 0.001, "angletolerance": 1.0, "modelunits": "Millimeters", "dataversion": 7,
        "pointer": pointer,
        "values": [
            {"ParamName": "Planes", "InnerTree": {"{0}": centres.iter().map(plane).collect::<Vec<_>>()}},
            {"ParamName": "SizeX", "InnerTree": {"{0}": number(300.0)}},
            {"ParamName": "SizeY", "InnerTree": {"{0}": number(200.0)}},
            {"ParamName": "SizeZ", "InnerTree": {"{0}": number(100.0)}},
            {"ParamName": "Seconds", "InnerTree": {"{0}": number(seconds)}}]})
}

/// One kind of request in a [`soak`]: its body and the status it must be answered with.
#[derive(Clone, Debug)]
pub struct SoakCase {
    /// A name for the report.
    pub name: &'static str,
    /// The `POST /solve` body.
    pub body: Vec<u8>,
    /// The status a correct answer has.
    pub status: u16,
    /// Whether its latency counts among the small requests'.
    pub small: bool,
}

/// What a [`soak`] measured.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SoakReport {
    /// Requests sent.
    pub requests: usize,
    /// Requests in flight at once.
    pub in_flight: usize,
    /// Answers with another status than their case's, as `name: status`.
    pub wrong: Vec<String>,
    /// Latencies of the small cases' requests: median, 99th percentile and largest, milliseconds.
    pub small_ms: [f64; 3],
    /// Wall-clock seconds for all of them.
    pub wall_s: f64,
}

/// Sends `requests` requests cycling through `cases`, `in_flight` at a time, and checks each
/// answer's status.
pub async fn soak(addr: SocketAddr, cases: &[SoakCase], requests: usize, in_flight: usize) -> SoakReport {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let started = std::time::Instant::now();
    let (next, cases) = (Arc::new(AtomicUsize::new(0)), Arc::new(cases.to_vec()));
    let workers: Vec<_> = (0..in_flight.max(1))
        .map(|_| {
            let (next, cases) = (next.clone(), cases.clone());
            tokio::spawn(async move {
                let (mut wrong, mut small) = (Vec::new(), Vec::new());
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= requests {
                        return (wrong, small);
                    }
                    let case = &cases[i % cases.len()];
                    let sent = std::time::Instant::now();
                    let status = send(addr, "POST", "/solve", &case.body).await.map_or(0, |r| r.status);
                    if case.small {
                        small.push(sent.elapsed().as_secs_f64() * 1e3);
                    }
                    if status != case.status {
                        wrong.push(format!("{}: {status}", case.name));
                    }
                }
            })
        })
        .collect();
    let (mut wrong, mut small) = (Vec::new(), Vec::new());
    for w in workers {
        let (w, s) = w.await.expect("a soak worker panicked");
        wrong.extend(w);
        small.extend(s);
    }
    small.sort_by(f64::total_cmp);
    let at = |q: f64| small.get(((small.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(f64::NAN);
    SoakReport {
        requests,
        in_flight,
        wrong,
        small_ms: [at(0.5), at(0.99), at(1.0)],
        wall_s: started.elapsed().as_secs_f64(),
    }
}

/// The mixed load of the soak test and benchmark: small valid structures (one box, a 10-box wall),
/// and hostile ones: not JSON, too many parts, coincident boxes, an unknown component, and a
/// 1,000-box cloud that runs until the server's deadline.
pub fn soak_cases() -> Vec<SoakCase> {
    let wall: Vec<[f64; 3]> = (0..10)
        .map(|i| [(i % 5) as f64 * 304.0 + if i >= 5 { 152.0 } else { 0.0 }, 0.0, 50.0 + (i / 5) as f64 * 100.0])
        .collect();
    let cloud: Vec<[f64; 3]> = (0..1000)
        .map(|i| [(i % 10) as f64 * 350.0, ((i / 10) % 10) as f64 * 250.0, 100.0 + (i / 100) as f64 * 400.0])
        .collect();
    let mut unknown = boxes_request("explode", &[[0.0, 0.0, 50.0]], 1.0);
    unknown["pointer"] = "explode".into();
    let body = |v: serde_json::Value| v.to_string().into_bytes();
    vec![
        SoakCase {
            name: "one box",
            body: body(boxes_request("settle", &[[0.0, 0.0, 50.0]], 1.0)),
            status: 200,
            small: true,
        },
        SoakCase { name: "not JSON", body: b"{\"pointer\": ".to_vec(), status: 400, small: false },
        SoakCase { name: "10-box wall", body: body(boxes_request("settle", &wall, 2.0)), status: 200, small: true },
        SoakCase {
            name: "2000 parts",
            body: body(boxes_request("settle", &[[0.0, 0.0, 50.0]; 2000], 1.0)),
            status: 400,
            small: false,
        },
        SoakCase {
            name: "one box, sequence",
            body: body(boxes_request("sequence", &[[0.0, 0.0, 50.0]], 1.0)),
            status: 200,
            small: true,
        },
        SoakCase {
            name: "coincident",
            body: body(boxes_request("settle", &[[0.0, 0.0, 50.0]; 50], 1.0)),
            status: 400,
            small: false,
        },
        SoakCase { name: "unknown component", body: body(unknown), status: 404, small: true },
        SoakCase {
            name: "1000-box cloud",
            body: body(boxes_request("settle", &cloud, 60.0)),
            status: 504,
            small: false,
        },
    ]
}

/// Keeps `n` connections to `addr` open and silent, each opened again when the server closes it,
/// until the returned handles are aborted: the idle clients of the soak benchmark.
pub fn hold_idle_connections(addr: SocketAddr, n: usize) -> Vec<tokio::task::JoinHandle<()>> {
    (0..n)
        .map(|_| {
            tokio::spawn(async move {
                loop {
                    match TcpStream::connect(addr).await {
                        Ok(mut stream) => {
                            let _ = stream.read_to_end(&mut Vec::new()).await;
                        }
                        Err(_) => tokio::time::sleep(std::time::Duration::from_millis(100)).await,
                    }
                }
            })
        })
        .collect()
}

/// Sends `body` to `/solve` again and again until aborted: a client keeping the server's heavy
/// lane busy.
pub fn repeat_request(addr: SocketAddr, body: Vec<u8>) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        loop {
            let _ = send(addr, "POST", "/solve", &body).await;
        }
    })
}

/// A settle request whose body is small (about 4 KB) and whose work is not: 40 boxes dropped
/// from half a metre, simulated for 60 s.
pub fn small_but_heavy_request() -> serde_json::Value {
    let centres: Vec<[f64; 3]> = (0..40).map(|i| [f64::from(i) * 350.0, 0.0, 500.0]).collect();
    boxes_request("settle", &centres, 60.0)
}

/// The resident memory of this process, bytes (Linux; `None` elsewhere).
pub fn resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: u64 =
        status.lines().find_map(|l| l.strip_prefix("VmRSS:"))?.trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kb * 1024)
}

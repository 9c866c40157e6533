//! A Hops-compatible HTTP service (axum on tokio) so Grasshopper can ask whether a structure
//! stands, whether the robot can build it and in what order: `GET /` lists the components,
//! `GET /<name>` gives one component's metadata, and `POST /solve` runs the component named by
//! the request's `"pointer"`.
//!
//! - [`serve`], [`router`], [`ServerConfig`]: the service, its deadlines and admission.
//! - [`components`], [`Component`]: `settle`, `sequence`, `build` and `order`, as Hops describes
//!   them.
//! - [`SolveRequest`], [`HopsError`], [`units_to_metres`]: Hops's wire format.
//! - [`client`]: a minimal HTTP client and request builder (tests, benchmark, soak).
//!
//! ```no_run
//! # async fn run() -> std::io::Result<()> {
//! let listener = tokio::net::TcpListener::bind("127.0.0.1:8000").await?;
//! mason_server::serve(listener, mason_server::ServerConfig::default()).await
//! # }
//! ```

mod build;
pub mod client;
mod components;
mod hops;
mod order;
mod solve;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Json, Response};
use axum::routing::{get, post};
use serde_json::{Value, json};
use tokio::sync::Semaphore;

pub use components::{Component, LIST, Param, component, components};
pub use hops::{HopsError, SolveRequest, units_to_metres};

/// Limits of the service.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// Largest request body, bytes. Default 2 MiB: 1,000 parts as Hops sends planes and sizes take
    /// about 450 KB, as a plan about 200 KB; a body is read whole before it is parsed.
    pub max_body_bytes: usize,
    /// A solve still running after this many seconds is stopped and answered with an error.
    /// Default 120.
    pub request_timeout_s: f64,
    /// Solves simulated at once, in each of two lanes: small requests (up to 16 KiB of body) and
    /// the others. Default: the number of cores.
    pub concurrent_solves: usize,
    /// Solves that may wait for one of those; a request beyond them is answered 503 with
    /// `Retry-After`. Default 32.
    pub queued_solves: usize,
    /// Largest structure, parts. Default and ceiling [`mason_model::limits::MAX_PARTS`].
    pub max_parts: usize,
    /// Longest simulated time a request may ask for, seconds. Default 60.
    pub max_seconds: f32,
    /// A connection that has not sent a whole request head this long after it opened, or after
    /// its last answer, is closed: idle sockets and half-sent headers. Seconds; default 10.
    pub header_timeout_s: f64,
    /// A request body not received whole this long after its head is answered 408. Seconds;
    /// default 30 (2 MiB at 70 KB/s).
    pub body_timeout_s: f64,
    /// Connections open at once; one more is answered 503 and closed, and the refusal logged.
    /// Default: the process's open-files limit less 128 for its other files, 64 to 10,000
    /// (896 under the common 1,024); 512 where the limit cannot be read.
    pub max_connections: usize,
    /// Where the `build` component finds the policies a request names (`Placer`): one directory
    /// per policy, holding its `policy.safetensors`. Default `assets/policies`, the shipped ones
    /// when the server runs from the repository.
    pub policies: std::path::PathBuf,
}

impl ServerConfig {
    /// Refuses settings the service cannot run with, naming the setting: a `max_seconds` of NaN
    /// or 0 would answer every request with an error that blames the client.
    pub fn check(&self) -> Result<(), String> {
        use mason_model::limits::{MAX_PARTS, MAX_SIMULATED_S};
        if !(self.max_seconds > 0.0 && self.max_seconds <= MAX_SIMULATED_S) {
            return Err(format!(
                "max_seconds = {}: expected more than 0 and at most {MAX_SIMULATED_S}",
                self.max_seconds
            ));
        }
        if !(self.request_timeout_s.is_finite() && self.request_timeout_s > 0.0) {
            return Err(format!("request_timeout_s = {}: expected a finite time above 0", self.request_timeout_s));
        }
        if !(1..=MAX_PARTS).contains(&self.max_parts) {
            return Err(format!("max_parts = {}: expected 1 to {MAX_PARTS}", self.max_parts));
        }
        if self.concurrent_solves == 0 || self.max_body_bytes == 0 || self.max_connections == 0 {
            return Err("concurrent_solves, max_body_bytes and max_connections must be at least 1".into());
        }
        for (name, value) in [("header_timeout_s", self.header_timeout_s), ("body_timeout_s", self.body_timeout_s)] {
            if !(value.is_finite() && value > 0.0 && value <= 3600.0) {
                return Err(format!("{name} = {value}: expected more than 0 and at most 3600 s"));
            }
        }
        Ok(())
    }
}

impl Default for ServerConfig {
    fn default() -> Self {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        Self {
            max_body_bytes: 2 << 20,
            request_timeout_s: 120.0,
            concurrent_solves: cores,
            queued_solves: 32,
            max_parts: mason_model::limits::MAX_PARTS,
            max_seconds: 60.0,
            header_timeout_s: 10.0,
            body_timeout_s: 30.0,
            max_connections: default_max_connections(),
            policies: "assets/policies".into(),
        }
    }
}

/// [`ServerConfig::max_connections`]'s default, from the soft open-files limit (Linux's
/// `/proc/self/limits`, read instead of calling `getrlimit` through unsafe code).
fn default_max_connections() -> usize {
    let soft = std::fs::read_to_string("/proc/self/limits").ok().and_then(|limits| {
        let line = limits.lines().find(|l| l.starts_with("Max open files"))?;
        match line.split_whitespace().nth(3)? {
            "unlimited" => Some(usize::MAX),
            n => n.parse::<usize>().ok(),
        }
    });
    soft.map_or(512, |n| n.saturating_sub(128).clamp(64, 10_000))
}

/// A solve of at most this many part-seconds (40 parts for the default 5 s) is small: it runs in
/// a lane of its own beside the large ones, so that no queue of heavy solves holds it up.
const SMALL_PART_SECONDS: f64 = 200.0;

/// Seconds a client told the service is busy should wait before it asks again.
const RETRY_AFTER_S: u32 = 2;

struct AppState {
    config: ServerConfig,
    /// Solves running.
    running: Semaphore,
    /// Small solves running in their own lane, so that a queue of large ones never holds them up.
    running_small: Semaphore,
    /// Solves running or waiting to: a request that finds none free is turned away.
    admitted: Semaphore,
    /// Simulations still computing, cancelled ones included until they stop.
    simulating: AtomicUsize,
    /// Simulations ended, finished (answered or not) or stopped at their deadline, and admitted
    /// requests cancelled when their client hung up, waiting or simulating.
    ended: [AtomicUsize; 3],
}

/// Counts a simulation in [`AppState::simulating`] while it lives.
struct Simulating(Arc<AppState>);

impl Simulating {
    fn start(state: Arc<AppState>) -> Self {
        state.simulating.fetch_add(1, Ordering::SeqCst);
        Self(state)
    }
}

impl Drop for Simulating {
    fn drop(&mut self) {
        self.0.simulating.fetch_sub(1, Ordering::SeqCst);
    }
}

/// The service's routes.
pub fn router(config: ServerConfig) -> Router {
    let running = config.concurrent_solves.max(1);
    let state = Arc::new(AppState {
        running: Semaphore::new(running),
        running_small: Semaphore::new(running),
        admitted: Semaphore::new(running + config.queued_solves),
        simulating: AtomicUsize::new(0),
        ended: Default::default(),
        config,
    });
    Router::new()
        .route("/", get(list))
        .route("/status", get(status))
        .route("/solve", post(solve))
        // Newer ghhops clients POST to the component's own path. A path given with a trailing
        // slash (`http://host/settle/`) is read as the same component, and older Hops clients
        // solve it at `/settle/solve` (the path up to its last slash, then `solve`).
        .route("/{name}", get(metadata).post(solve_component))
        .route("/{name}/", get(metadata).post(solve_component))
        .route("/{name}/solve", post(solve))
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .with_state(state)
        .layer(axum::middleware::from_fn(head_limits))
}

/// Longest request target (path and query) answered, bytes; a longer one is answered 414.
pub const MAX_URI_BYTES: usize = 8 << 10;
/// Most header fields in a request, and their largest total size (names, values and the
/// separators), bytes; past either the request is answered 431.
pub const MAX_HEADERS: usize = 100;
/// See [`MAX_HEADERS`].
pub const MAX_HEADER_BYTES: usize = 64 << 10;

/// Refuses a request whose head passes [`MAX_URI_BYTES`], [`MAX_HEADERS`] or [`MAX_HEADER_BYTES`]
/// with the JSON answer every other error gets. hyper refuses heads past its own, larger bounds
/// (set in [`serve`]) itself, with an empty body it writes before any service sees the request;
/// these limits sit below them so that a client meets ours.
async fn head_limits(request: axum::extract::Request, next: axum::middleware::Next) -> Response {
    let target = request.uri().path_and_query().map_or(0, |p| p.as_str().len());
    if target > MAX_URI_BYTES {
        return error_response(
            StatusCode::URI_TOO_LONG,
            vec![format!("the request's path is {target} bytes: at most {MAX_URI_BYTES} are answered")],
        );
    }
    let headers = request.headers();
    let bytes: usize = headers.iter().map(|(name, value)| name.as_str().len() + value.len() + 4).sum();
    if headers.len() > MAX_HEADERS || bytes > MAX_HEADER_BYTES {
        return error_response(
            StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE,
            vec![format!(
                "{} header fields of {bytes} bytes: at most {MAX_HEADERS} fields of {MAX_HEADER_BYTES} bytes are answered",
                headers.len()
            )],
        );
    }
    next.run(request).await
}

/// The answer to a connection beyond [`ServerConfig::max_connections`], written before it closes.
fn too_many_connections() -> Vec<u8> {
    let body =
        json!({"values": [], "errors": ["busy: too many connections open; retry later"], "warnings": []}).to_string();
    format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\nretry-after: {RETRY_AFTER_S}\r\n\
         connection: close\r\ncontent-length: {}\r\n\r\n{body}",
        body.len()
    )
    .into_bytes()
}

/// Serves until the listener fails; refuses settings [`ServerConfig::check`] refuses before it
/// answers anything.
///
/// Each connection is HTTP/1.1 with keep-alive, closed when a request head has not arrived
/// [`ServerConfig::header_timeout_s`] after it opened or after its last answer. A client that
/// half-closes its side after sending is taken as gone and its solve cancelled: on the wire it
/// looks as a hang-up does until an answer is written, and Grasshopper cancels a solve by hanging up.
pub async fn serve(listener: tokio::net::TcpListener, config: ServerConfig) -> std::io::Result<()> {
    config
        .check()
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("server settings: {e}")))?;
    let header_timeout = Duration::from_secs_f64(config.header_timeout_s);
    let open = Arc::new(Semaphore::new(config.max_connections));
    let max_connections = config.max_connections;
    let app = router(config);
    loop {
        let (stream, peer) = match listener.accept().await {
            Ok(accepted) => accepted,
            // Out of file descriptors or a connection reset before it was accepted: the listener
            // itself is fine (as axum::serve does).
            Err(e) if !is_fatal_accept_error(&e) => {
                eprintln!("mason serve: accept failed ({e}); retrying");
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
            Err(e) => return Err(e),
        };
        let Ok(permit) = open.clone().try_acquire_owned() else {
            eprintln!("mason serve: refused a connection from {peer}: {max_connections} open (max_connections)");
            tokio::spawn(async move {
                use tokio::io::AsyncWriteExt;
                let mut stream = stream;
                let _ = tokio::time::timeout(Duration::from_secs(1), stream.write_all(&too_many_connections())).await;
            });
            continue;
        };
        let service = hyper_util::service::TowerToHyperService::new(app.clone());
        tokio::spawn(async move {
            let mut builder = hyper::server::conn::http1::Builder::new();
            builder
                .timer(hyper_util::rt::TokioTimer::new())
                .header_read_timeout(header_timeout)
                .keep_alive(true)
                // Above the limit `head_limits` answers in JSON (hyper's own 431 has no body); its
                // ~400 kB head buffer and 64 KiB request target are above the others already.
                .max_headers(4 * MAX_HEADERS);
            let _ = builder.serve_connection(hyper_util::rt::TokioIo::new(stream), service).await;
            drop(permit);
        });
    }
}

/// Whether an accept error ends the service: anything but running out of descriptors or memory
/// and a connection that went before it was accepted.
fn is_fatal_accept_error(e: &std::io::Error) -> bool {
    use std::io::ErrorKind::*;
    let transient = matches!(e.kind(), ConnectionAborted | ConnectionReset | Interrupted | WouldBlock | OutOfMemory);
    // EMFILE and ENFILE (too many open files) come as `Other` / `Uncategorized`.
    !(transient || matches!(e.raw_os_error(), Some(23 | 24)))
}

async fn not_found(uri: axum::http::Uri) -> Response {
    error_response(
        StatusCode::NOT_FOUND,
        vec![format!("no route {}: the routes are /, /status, /solve and /<component>", uri.path())],
    )
}

async fn method_not_allowed(method: axum::http::Method, uri: axum::http::Uri) -> Response {
    error_response(
        StatusCode::METHOD_NOT_ALLOWED,
        vec![format!("{method} {}: components are read with GET and solved with POST", uri.path())],
    )
}

/// `GET /status`: the load, for operators and tests (Hops never asks for it).
async fn status(State(state): State<Arc<AppState>>) -> Json<Value> {
    let config = &state.config;
    Json(json!({
        "simulating": state.simulating.load(Ordering::SeqCst),
        "finished": state.ended[FINISHED].load(Ordering::SeqCst),
        "past_deadline": state.ended[PAST_DEADLINE].load(Ordering::SeqCst),
        "cancelled": state.ended[CANCELLED].load(Ordering::SeqCst),
        "admitted": config.concurrent_solves.max(1) + config.queued_solves - state.admitted.available_permits(),
        "concurrent_solves": config.concurrent_solves,
        "queued_solves": config.queued_solves,
    }))
}

async fn list() -> Json<Vec<Component>> {
    Json(components())
}

async fn metadata(Path(name): Path<String>) -> Response {
    match component(&name) {
        Some(c) => Json(c).into_response(),
        None => error_response(StatusCode::NOT_FOUND, vec![format!("no component `{name}`")]),
    }
}

/// Every error answer, whatever its status, as Hops reads a solve's answer (Resthopper's
/// `Schema`: values, errors, warnings; an answer that does not parse as one fails in Hops with
/// "could not reach the compute server"). Hops shows the errors on the component and stops,
/// except after a 500 whose first error is "Bad inputs" ([`stale_definition`]).
fn error_response(status: StatusCode, errors: Vec<String>) -> Response {
    (status, Json(json!({ "values": [], "errors": errors, "warnings": [] }))).into_response()
}

/// A request made against a definition that changed: an HTTP 500 whose first error is "Bad
/// inputs", on which Hops fetches the metadata again, rebuilds the component's inputs and solves
/// again (compute.rhino3d's `RemoteDefinition.Solve`). Any other error must not say so, or a typo
/// would loop through metadata, rebuild and solve for ever.
fn stale_definition(detail: String) -> Response {
    error_response(StatusCode::INTERNAL_SERVER_ERROR, vec!["Bad inputs".to_owned(), detail])
}

/// The answer to a request that failed: "Bad inputs" for a stale definition only; 400 for any
/// other input error, 404 for a component the server does not offer, 422 for a structure the
/// physics cannot simulate (it diverged), 504 for a solve stopped at its deadline.
fn refusal(error: &HopsError) -> Response {
    use mason_stability::StabilityError;
    let status = match error {
        HopsError::StaleDefinition { .. } => return stale_definition(error.to_string()),
        HopsError::UnknownComponent { .. } => StatusCode::NOT_FOUND,
        HopsError::Stability(StabilityError::Stopped { reason, .. })
            if *reason == mason_stability::Cancel::DEADLINE =>
        {
            StatusCode::GATEWAY_TIMEOUT
        }
        HopsError::Stability(StabilityError::Sim(_)) => StatusCode::UNPROCESSABLE_ENTITY,
        _ => StatusCode::BAD_REQUEST,
    };
    error_response(status, vec![error.to_string()])
}

/// Cancels the solve when dropped (axum drops the handler's future when the client hangs up), and
/// counts the request as cancelled unless it was answered: waiting in the queue or simulating.
struct CancelOnDrop {
    cancel: mason_stability::Cancel,
    state: Arc<AppState>,
    answered: bool,
}

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.cancel.cancel();
        if !self.answered {
            self.state.ended[CANCELLED].fetch_add(1, Ordering::SeqCst);
        }
    }
}

/// Indices of [`AppState::ended`].
const FINISHED: usize = 0;
const PAST_DEADLINE: usize = 1;
const CANCELLED: usize = 2;

/// `POST /<component>`: a solve of that component, whatever the body's `pointer` says.
async fn solve_component(
    state: State<Arc<AppState>>,
    Path(name): Path<String>,
    headers: axum::http::HeaderMap,
    body: axum::body::Body,
) -> Response {
    if component(&name).is_none() {
        return error_response(StatusCode::NOT_FOUND, vec![format!("no component `{name}`")]);
    }
    answer(state, Some(name), headers, body).await
}

/// `POST /solve`: the component named by the body's `pointer`.
async fn solve(state: State<Arc<AppState>>, headers: axum::http::HeaderMap, body: axum::body::Body) -> Response {
    answer(state, None, headers, body).await
}

/// The request body, whole, within the size limit and the body deadline.
async fn read_body(
    config: &ServerConfig,
    headers: &axum::http::HeaderMap,
    body: axum::body::Body,
) -> Result<Bytes, Response> {
    let limit = config.max_body_bytes;
    let too_large = || error_response(StatusCode::PAYLOAD_TOO_LARGE, vec![format!("request body over {limit} bytes")]);
    let declared = headers.get(axum::http::header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()?.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(too_large());
    }
    let deadline = Duration::from_secs_f64(config.body_timeout_s);
    match tokio::time::timeout(deadline, axum::body::to_bytes(body, limit)).await {
        Ok(Ok(bytes)) => Ok(bytes),
        Ok(Err(e)) if is_length_limit(&e) => Err(too_large()),
        Ok(Err(e)) => Err(error_response(StatusCode::BAD_REQUEST, vec![format!("request body: {e}")])),
        Err(_) => Err(error_response(
            StatusCode::REQUEST_TIMEOUT,
            vec![format!("request body not received within {} s", config.body_timeout_s)],
        )),
    }
}

/// Whether reading the body stopped at its size limit (http-body-util's `Limited`, which
/// `axum::body::to_bytes` reads through).
fn is_length_limit(e: &axum::Error) -> bool {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(c) = cause {
        if c.is::<http_body_util::LengthLimitError>() {
            return true;
        }
        cause = c.source();
    }
    false
}

async fn answer(
    State(state): State<Arc<AppState>>,
    component: Option<String>,
    headers: axum::http::HeaderMap,
    body: axum::body::Body,
) -> Response {
    let body = match read_body(&state.config, &headers, body).await {
        Ok(b) => b,
        Err(refusal) => return refusal,
    };
    let Ok(_admitted) = state.admitted.try_acquire() else {
        let mut busy = error_response(
            StatusCode::SERVICE_UNAVAILABLE,
            vec![format!(
                "busy: {} solves running and {} waiting; retry in {RETRY_AFTER_S} s",
                state.config.concurrent_solves, state.config.queued_solves
            )],
        );
        busy.headers_mut().insert(axum::http::header::RETRY_AFTER, RETRY_AFTER_S.into());
        return busy;
    };
    let timeout = Duration::from_secs_f64(state.config.request_timeout_s);
    // The deadline counts from arrival, waiting included.
    let mut guard =
        CancelOnDrop { cancel: mason_stability::Cancel::with_deadline(timeout), state: state.clone(), answered: false };
    let response = solve_admitted(&state, component, body, &guard.cancel, timeout).await;
    guard.answered = true;
    response
}

/// Parses, queues by its work and simulates an admitted request.
async fn solve_admitted(
    state: &Arc<AppState>,
    component: Option<String>,
    body: Bytes,
    cancel: &mason_stability::Cancel,
    timeout: Duration,
) -> Response {
    // Parsing up to max_body_bytes takes milliseconds: off the threads that serve connections.
    let config = state.config.clone();
    let prepared = tokio::task::spawn_blocking(move || -> Result<solve::Prepared, Response> {
        let mut request: Value = serde_json::from_slice(&body)
            .map_err(|e| error_response(StatusCode::BAD_REQUEST, vec![format!("request is not JSON: {e}")]))?;
        if let (Some(name), Some(object)) = (&component, request.as_object_mut()) {
            object.insert("pointer".into(), Value::String(name.clone()));
        }
        let request = SolveRequest::parse(&request).map_err(|e| refusal(&e))?;
        solve::prepare(&request, &config).map_err(|e| refusal(&e))
    })
    .await;
    let prepared = match prepared {
        Ok(Ok(p)) => p,
        Ok(Err(refused)) => return refused,
        Err(join) => return server_error(format!("request parser failed: {join}")),
    };
    let lane = if prepared.part_seconds() <= SMALL_PART_SECONDS { &state.running_small } else { &state.running };
    let Ok(_running) = lane.acquire().await else {
        return error_response(StatusCode::SERVICE_UNAVAILABLE, vec!["server is shutting down".into()]);
    };
    let (token, counted) = (cancel.clone(), state.clone());
    let work = tokio::task::spawn_blocking(move || {
        let simulating = Simulating::start(counted);
        let answer = prepared.run(&token);
        // A cancelled solve is counted by its request's guard, answered or not.
        let ended = match &answer {
            Err(HopsError::Stability(mason_stability::StabilityError::Stopped { reason, .. }))
            | Err(HopsError::Build(mason_construct::ConstructError::Stopped { reason, .. })) => {
                (*reason == mason_stability::Cancel::DEADLINE).then_some(PAST_DEADLINE)
            }
            _ => Some(FINISHED),
        };
        if let Some(ended) = ended {
            simulating.0.ended[ended].fetch_add(1, Ordering::SeqCst);
        }
        answer
    });
    match tokio::time::timeout(timeout, work).await {
        Ok(Ok(Ok(answer))) => Json(answer).into_response(),
        Ok(Ok(Err(e))) => refusal(&e),
        Ok(Err(join)) => server_error(format!("solver failed: {join}")),
        Err(_) => error_response(
            StatusCode::GATEWAY_TIMEOUT,
            vec![format!("solve took longer than {} s", state.config.request_timeout_s)],
        ),
    }
}

/// A failure of the server itself (a task that panicked): a 500 that does not say "Bad inputs".
fn server_error(detail: String) -> Response {
    error_response(StatusCode::INTERNAL_SERVER_ERROR, vec![detail])
}

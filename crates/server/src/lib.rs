//! A Hops-compatible HTTP service (axum on tokio) so Grasshopper can ask whether a structure
//! stands: `GET /` lists the components, `GET /<name>` gives one component's metadata, and
//! `POST /solve` runs the component named by the request's `"pointer"`.
//!
//! - [`serve`], [`router`], [`ServerConfig`]: the service, its deadlines and admission.
//! - [`components`], [`Component`]: `settle` and `sequence`, as Hops describes them.
//! - [`SolveRequest`], [`HopsError`], [`units_to_metres`]: Hops's wire format.
//! - [`client`]: a minimal HTTP client and request builder (tests, benchmark, soak).
//! - [`bench`](mod@bench): solves per second (`mason bench stability`).
//!
//! ```no_run
//! # async fn run() -> std::io::Result<()> {
//! let listener = tokio::net::TcpListener::bind("127.0.0.1:8000").await?;
//! mason_server::serve(listener, mason_server::ServerConfig::default()).await
//! # }
//! ```

pub mod bench;
pub mod client;
mod components;
mod hops;
mod solve;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use axum::Router;
use axum::extract::{DefaultBodyLimit, Path, State};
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
    /// Largest request body, bytes. Default 16 MiB.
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
        if self.concurrent_solves == 0 || self.max_body_bytes == 0 {
            return Err("concurrent_solves and max_body_bytes must be at least 1".into());
        }
        Ok(())
    }
}

impl Default for ServerConfig {
    fn default() -> Self {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        Self {
            max_body_bytes: 16 << 20,
            request_timeout_s: 120.0,
            concurrent_solves: cores,
            queued_solves: 32,
            max_parts: mason_model::limits::MAX_PARTS,
            max_seconds: 60.0,
        }
    }
}

/// A request body up to this size (about 40 parts as Hops sends planes) is a small solve: it runs
/// in a lane of its own beside the large ones.
const SMALL_BODY_BYTES: usize = 16 << 10;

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
    /// Simulations ended: finished (answered or not), stopped at their deadline, cancelled when
    /// their client hung up.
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
    let limit = config.max_body_bytes;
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
        // Newer ghhops clients POST to the component's own path.
        .route("/{name}", get(metadata).post(solve_component))
        .layer(DefaultBodyLimit::max(limit))
        .with_state(state)
}

/// Serves until the listener fails.
/// Serves until the listener fails; refuses settings [`ServerConfig::check`] refuses before it
/// answers anything.
pub async fn serve(listener: tokio::net::TcpListener, config: ServerConfig) -> std::io::Result<()> {
    config
        .check()
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("server settings: {e}")))?;
    axum::serve(listener, router(config)).await
}

/// `GET /status`: the load, for operators and tests (Hops never asks for it).
async fn status(State(state): State<Arc<AppState>>) -> Json<Value> {
    let config = &state.config;
    Json(json!({
        "simulating": state.simulating.load(Ordering::SeqCst),
        "finished": state.ended[0].load(Ordering::SeqCst),
        "past_deadline": state.ended[1].load(Ordering::SeqCst),
        "cancelled": state.ended[2].load(Ordering::SeqCst),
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
        None => (StatusCode::NOT_FOUND, Json(json!({"errors": [format!("no component `{name}`")]}))).into_response(),
    }
}

/// Hops re-reads a component's metadata after an HTTP 500 carrying `{"errors": [...]}`.
fn bad_inputs(details: Vec<String>) -> Response {
    let mut errors = vec!["Bad inputs".to_owned()];
    errors.extend(details);
    error_response(StatusCode::INTERNAL_SERVER_ERROR, errors)
}

/// Every error answer in Hops's JSON form, whatever its status.
fn error_response(status: StatusCode, errors: Vec<String>) -> Response {
    (status, Json(json!({ "errors": errors }))).into_response()
}

/// Cancels the solve when dropped: axum drops the handler's future when the client disconnects.
struct CancelOnDrop(mason_stability::Cancel);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.cancel();
    }
}

/// `POST /<component>`: a solve of that component, whatever the body's `pointer` says.
async fn solve_component(
    state: State<Arc<AppState>>,
    Path(name): Path<String>,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> Response {
    if component(&name).is_none() {
        return error_response(StatusCode::NOT_FOUND, vec![format!("no component `{name}`")]);
    }
    answer(state, Some(name), body).await
}

/// `POST /solve`: the component named by the body's `pointer`.
async fn solve(
    state: State<Arc<AppState>>,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> Response {
    answer(state, None, body).await
}

async fn answer(
    State(state): State<Arc<AppState>>,
    component: Option<String>,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> Response {
    let body = match body {
        Ok(b) => b,
        Err(rejection) => return error_response(rejection.status(), vec![rejection.body_text()]),
    };
    let request: Value = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => return bad_inputs(vec![format!("request is not JSON: {e}")]),
    };
    let mut request: Value = request;
    if let (Some(name), Some(object)) = (&component, request.as_object_mut()) {
        object.insert("pointer".into(), Value::String(name.clone()));
    }
    let request = match SolveRequest::parse(&request) {
        Ok(r) => r,
        Err(e) => return bad_inputs(vec![e.to_string()]),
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
    let cancel = CancelOnDrop(mason_stability::Cancel::with_deadline(timeout));
    let lane = if body.len() <= SMALL_BODY_BYTES { &state.running_small } else { &state.running };
    let Ok(_running) = lane.acquire().await else {
        return bad_inputs(vec!["server is shutting down".into()]);
    };
    let (token, counted) = (cancel.0.clone(), state.clone());
    let work = tokio::task::spawn_blocking(move || {
        let simulating = Simulating::start(counted);
        let answer = solve::run(&request, &simulating.0.config, &token);
        let ended = match &answer {
            Err(HopsError::Stability(mason_stability::StabilityError::Stopped { reason, .. })) => {
                if *reason == mason_stability::Cancel::DEADLINE { 1 } else { 2 }
            }
            _ => 0,
        };
        simulating.0.ended[ended].fetch_add(1, Ordering::SeqCst);
        answer
    });
    match tokio::time::timeout(timeout, work).await {
        Ok(Ok(Ok(answer))) => Json(answer).into_response(),
        Ok(Ok(Err(e))) => bad_inputs(vec![e.to_string()]),
        Ok(Err(join)) => bad_inputs(vec![format!("solver failed: {join}")]),
        Err(_) => bad_inputs(vec![format!("solve took longer than {} s", state.config.request_timeout_s)]),
    }
}

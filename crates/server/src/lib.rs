//! A Hops-compatible HTTP service (axum on tokio) so Grasshopper can ask whether a structure
//! stands: `GET /` lists the components, `GET /<name>` gives one component's metadata, and
//! `POST /solve` runs the component named by the request's `"pointer"`.
//!
//! ```no_run
//! # async fn run() -> std::io::Result<()> {
//! let listener = tokio::net::TcpListener::bind("127.0.0.1:8000").await?;
//! mason_server::serve(listener, mason_server::ServerConfig::default()).await
//! # }
//! ```

pub mod client;
mod components;
mod hops;
mod solve;

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::{DefaultBodyLimit, Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Json, Response};
use axum::routing::{get, post};
use serde_json::{Value, json};
use tokio::sync::Semaphore;

pub use components::{Component, LIST, Param, components};
pub use hops::{HopsError, SolveRequest, units_to_metres};

/// Limits of the service.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// Largest request body, bytes. Default 16 MiB.
    pub max_body_bytes: usize,
    /// A solve taking longer than this answers with an error, seconds. Default 120.
    pub request_timeout_s: f64,
    /// Solves simulated at once; more wait their turn. Default: the number of cores.
    pub concurrent_solves: usize,
    /// Largest structure, parts. Default 5000.
    pub max_parts: usize,
    /// Longest simulated time a request may ask for, seconds. Default 60.
    pub max_seconds: f32,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            max_body_bytes: 16 << 20,
            request_timeout_s: 120.0,
            concurrent_solves: std::thread::available_parallelism().map_or(2, |n| n.get()),
            max_parts: 5000,
            max_seconds: 60.0,
        }
    }
}

struct AppState {
    config: ServerConfig,
    permits: Semaphore,
}

/// The service's routes.
pub fn router(config: ServerConfig) -> Router {
    let limit = config.max_body_bytes;
    let state = Arc::new(AppState { permits: Semaphore::new(config.concurrent_solves.max(1)), config });
    Router::new()
        .route("/", get(list))
        .route("/solve", post(solve))
        .route("/{name}", get(metadata))
        .layer(DefaultBodyLimit::max(limit))
        .with_state(state)
}

/// Serves until the listener fails.
pub async fn serve(listener: tokio::net::TcpListener, config: ServerConfig) -> std::io::Result<()> {
    axum::serve(listener, router(config)).await
}

async fn list() -> Json<Vec<Component>> {
    Json(components())
}

async fn metadata(Path(name): Path<String>) -> Response {
    match components().into_iter().find(|c| c.uri.trim_start_matches('/') == name) {
        Some(c) => Json(c).into_response(),
        None => (StatusCode::NOT_FOUND, Json(json!({"errors": [format!("no component `{name}`")]}))).into_response(),
    }
}

/// Hops re-reads a component's metadata after an HTTP 500 carrying `{"errors": [...]}`.
fn bad_inputs(details: Vec<String>) -> Response {
    let mut errors = vec!["Bad inputs".to_owned()];
    errors.extend(details);
    (StatusCode::INTERNAL_SERVER_ERROR, Json(json!({ "errors": errors }))).into_response()
}

async fn solve(State(state): State<Arc<AppState>>, body: axum::body::Bytes) -> Response {
    let request: Value = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => return bad_inputs(vec![format!("request is not JSON: {e}")]),
    };
    let request = match SolveRequest::parse(&request) {
        Ok(r) => r,
        Err(e) => return bad_inputs(vec![e.to_string()]),
    };
    let Ok(_permit) = state.permits.acquire().await else {
        return bad_inputs(vec!["server is shutting down".into()]);
    };
    let config = state.config.clone();
    let work = tokio::task::spawn_blocking(move || solve::run(&request, &config));
    match tokio::time::timeout(Duration::from_secs_f64(state.config.request_timeout_s), work).await {
        Ok(Ok(Ok(answer))) => Json(answer).into_response(),
        Ok(Ok(Err(e))) => bad_inputs(vec![e.to_string()]),
        Ok(Err(join)) => bad_inputs(vec![format!("solver failed: {join}")]),
        Err(_) => bad_inputs(vec![format!("solve took longer than {} s", state.config.request_timeout_s)]),
    }
}

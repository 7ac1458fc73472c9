//! Operational endpoints, open even when auth is on: liveness, readiness, Prometheus metrics and
//! the OpenAPI document the service implements.

use axum::Json;
use axum::extract::State;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};

use crate::server::state::AppState;

/// The contract, embedded at build time so the served document is the one the binary was
/// built and tested against.
pub const OPENAPI_YAML: &str = include_str!("../../../openapi.yaml");

/// `GET /healthz`: the process is up and answering.
pub(super) async fn healthz() -> Response {
    Json(serde_json::json!({"status": "ok"})).into_response()
}

/// `GET /readyz`: database and model loaded and not shutting down.
pub(super) async fn readyz(State(state): State<AppState>) -> Response {
    match state.readiness() {
        Ok(()) => Json(serde_json::json!({"status": "ready"})).into_response(),
        Err(error) => error.into_response(),
    }
}

/// `GET /metrics`: Prometheus text exposition.
pub(super) async fn metrics(State(state): State<AppState>) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
        )],
        state.render_metrics(),
    )
        .into_response()
}

/// `GET /openapi.yaml`.
pub(super) async fn openapi() -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/yaml"),
        )],
        OPENAPI_YAML,
    )
        .into_response()
}

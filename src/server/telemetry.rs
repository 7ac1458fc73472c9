//! Logs and metrics of the service.
//!
//! Logs: `tracing`, one span per request carrying its method, path and request id (the
//! `TraceLayer` in `startup`), so the engine's own events land inside it. Metrics: a Prometheus
//! recorder installed once per process, and a middleware counting requests and timing them by
//! route template (never the raw path, which would make the label set unbounded) and status.
//! The pool publishes queue depth and busy workers itself.

use std::sync::OnceLock;
use std::time::Instant;

use axum::extract::{MatchedPath, Request};
use axum::middleware::Next;
use axum::response::Response;
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};

/// When a request arrived; its deadline counts from here.
#[derive(Debug, Clone, Copy)]
pub struct Arrival(pub Instant);

/// Latency buckets in seconds: from cheap GETs to long clips near the deadline.
const LATENCY_BUCKETS_S: &[f64] = &[
    0.001, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0,
];

/// The process's Prometheus handle, installing the recorder on first use.
///
/// The recorder is global (the `metrics` facade has one per process), so several servers in one
/// process — the integration tests — share it.
pub fn metrics_handle() -> PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE
        .get_or_init(|| {
            let builder = PrometheusBuilder::new()
                .set_buckets_for_metric(
                    Matcher::Full("http_request_duration_seconds".into()),
                    LATENCY_BUCKETS_S,
                )
                .unwrap_or_else(|_| PrometheusBuilder::new());
            let recorder = builder.build_recorder();
            let handle = recorder.handle();
            if metrics::set_global_recorder(recorder).is_err() {
                tracing::warn!("another metrics recorder is installed; /metrics will be empty");
            }
            handle
        })
        .clone()
}

/// Longest client-chosen request id that is echoed.
pub const MAX_REQUEST_ID_LEN: usize = 128;

/// Middleware (outermost): drops a client `X-Request-Id` that is empty, longer than
/// [`MAX_REQUEST_ID_LEN`] or not printable ASCII without spaces, so that a UUID is generated
/// instead and log lines stay greppable.
pub async fn sanitize_request_id(mut request: Request, next: Next) -> Response {
    let usable = request.headers().get("x-request-id").is_none_or(|v| {
        let bytes = v.as_bytes();
        !bytes.is_empty()
            && bytes.len() <= MAX_REQUEST_ID_LEN
            && bytes.iter().all(|b| (0x21..=0x7e).contains(b))
    });
    if !usable {
        request.headers_mut().remove("x-request-id");
    }
    next.run(request).await
}

/// Middleware: stamps the arrival time and records `http_requests_total` and
/// `http_request_duration_seconds` by method, route template and status.
pub async fn track(mut request: Request, next: Next) -> Response {
    let arrival = Instant::now();
    request.extensions_mut().insert(Arrival(arrival));
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map_or_else(|| "unmatched".to_owned(), |p| p.as_str().to_owned());
    let method = request.method().as_str().to_owned();
    let response = next.run(request).await;
    let status = response.status().as_u16().to_string();
    let labels = [("method", method), ("route", route), ("status", status)];
    metrics::counter!("http_requests_total", &labels).increment(1);
    metrics::histogram!("http_request_duration_seconds", &labels)
        .record(arrival.elapsed().as_secs_f64());
    response
}

/// Installs a `tracing` subscriber writing to stderr, filtered by `RUST_LOG` or else `default`
/// (e.g. `"info"`). Does nothing if the process already has one.
pub fn init_subscriber(default: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

//! Building and running the service: the shared state, the router with its layers, binding the
//! listener, and graceful shutdown.
//!
//! [`app`] builds the whole router from an [`AppState`] so tests can drive it with `oneshot`;
//! [`Application::build`] binds the listener (port 0 in tests) and [`Application::run_until_stopped`]
//! serves until [`AppState::begin_shutdown`] is called — on SIGTERM/SIGINT in [`run`]. Shutdown
//! marks the service not ready, stops accepting connections, lets in-flight requests finish
//! (each is bounded by its deadline) and returns.

use std::io;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::http::Request;
use axum::middleware::{from_fn, from_fn_with_state};
use axum::response::{IntoResponse, Response};
use tokio::net::TcpListener;
use tower::ServiceBuilder;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::compression::CompressionLayer;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::{DefaultOnResponse, TraceLayer};

use super::configuration::{ServeArgs, Settings};
use super::error::{self, ApiError};
use super::pool::panic_message;
use super::routes::{self, ROUTES};
pub use super::state::AppState;
use super::{auth, telemetry};
use crate::lanes::LaneSizes;
use crate::pipeline::GestureService;

/// The router with every route of [`ROUTES`] and the layers, outermost first: request id (a
/// usable client id kept, else a UUID; copied to the response), trace span, metrics, compression, CORS, the error envelope,
/// auth, panic catching, and the body limit multipart reads obey.
pub fn app(state: AppState) -> Router {
    let mut router = Router::new();
    for route in ROUTES {
        router = router.route(route.path, (route.handler)());
    }
    let settings = state.settings();
    let layers = ServiceBuilder::new()
        .layer(from_fn(telemetry::sanitize_request_id))
        .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(
            TraceLayer::new_for_http()
                // One line per request at `info` (`-v`): status and latency, inside the span.
                .on_response(DefaultOnResponse::new().level(tracing::Level::INFO))
                // Not tower-http's default of an ERROR line per 5xx: shed load (503) and
                // deadlines (504) are expected under pressure, and internal errors are logged
                // by the envelope with their cause.
                .on_failure(())
                .make_span_with(|request: &Request<_>| {
                    let id = request
                        .headers()
                        .get("x-request-id")
                        .and_then(|v| v.to_str().ok())
                        .unwrap_or("");
                    tracing::info_span!(
                        "request",
                        method = %request.method(),
                        path = %request.uri().path(),
                        request_id = %id,
                    )
                }),
        )
        .layer(from_fn(telemetry::track))
        .layer(CompressionLayer::new())
        .option_layer(auth::cors_layer(&settings.cors))
        .layer(from_fn_with_state(
            routes::methods_for as error::AllowedMethods,
            error::envelope,
        ))
        .layer(from_fn_with_state(state.clone(), auth::require_bearer))
        .layer(CatchPanicLayer::custom(
            |panic: Box<dyn std::any::Any + Send>| {
                ApiError::internal(format!(
                    "handler panicked: {}",
                    panic_message(panic.as_ref())
                ))
                .into_response()
            },
        ))
        .layer(DefaultBodyLimit::max(settings.max_body_bytes));
    router.fallback(not_found).layer(layers).with_state(state)
}

async fn not_found() -> Response {
    ApiError::NotFound("no such route; GET /openapi.yaml describes the API".into()).into_response()
}

/// A bound, not yet serving, service.
#[derive(Debug)]
pub struct Application {
    listener: TcpListener,
    state: AppState,
}

impl Application {
    /// Binds `settings.addr` (port 0 picks a free port).
    ///
    /// # Errors
    /// The bind failure.
    pub async fn build(state: AppState) -> io::Result<Self> {
        let listener = TcpListener::bind(state.settings().addr).await?;
        Ok(Self { listener, state })
    }

    /// The address actually bound.
    ///
    /// # Errors
    /// When the socket cannot report it.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// The shared state (to install the engine or start shutdown).
    pub fn state(&self) -> &AppState {
        &self.state
    }

    /// Serves until shutdown is requested and every in-flight request has finished.
    ///
    /// # Errors
    /// An I/O failure of the listener.
    pub async fn run_until_stopped(self) -> io::Result<()> {
        let state = self.state.clone();
        let metrics = state.metrics_handle();
        // Histograms are buffered until drained; draining them regularly keeps memory flat
        // between scrapes.
        let upkeep = tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_secs(5));
            loop {
                tick.tick().await;
                metrics.run_upkeep();
            }
        });
        let result = axum::serve(self.listener, app(self.state))
            .with_graceful_shutdown(async move { state.shutdown_requested().await })
            .await;
        upkeep.abort();
        result
    }
}

/// Resolves on SIGTERM or SIGINT (Ctrl-C).
pub async fn shutdown_signal() {
    let ctrl_c = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut signal) => {
                signal.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = terminate => {},
    }
}

/// Why [`run`] stopped with an error; the command line maps the first three to "the user's
/// input is at fault" and the last to an internal failure.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A flag that cannot be used.
    #[error(transparent)]
    Config(#[from] super::configuration::ConfigError),
    /// The address cannot be bound (in use, not local, no permission).
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// Why not.
        source: io::Error,
    },
    /// The engine (database, model) could not be loaded.
    #[error("{0:#}")]
    Load(anyhow::Error),
    /// The server failed while running.
    #[error("server failure: {0}")]
    Serve(String),
}

/// The `serve` subcommand: validates `args`, binds, loads the engine with `load` (given the lanes
/// the settings size: one per worker) on a blocking thread while `/healthz` already answers (and `/readyz` says not ready), then serves until
/// SIGTERM/SIGINT and returns once in-flight requests have finished.
///
/// # Errors
/// [`RunError`]: bad settings, a failed bind, a failure of `load` (the server then stops), or a
/// failure while serving.
pub async fn run<L>(args: ServeArgs, load: L) -> Result<(), RunError>
where
    L: FnOnce(LaneSizes) -> anyhow::Result<Arc<dyn GestureService>> + Send + 'static,
{
    let settings = Settings::from_args(&args)?;
    eprintln!("expressgesture serve: {settings}");
    if settings.oversubscribes_cores() {
        tracing::warn!(
            cores = crate::lanes::available_cores(),
            "workers × engine threads exceed the cores: requests will slow each other down"
        );
    }
    let lanes = settings.lane_sizes();
    let app = Application::build(AppState::new(settings))
        .await
        .map_err(|source| RunError::Bind {
            addr: args.addr,
            source,
        })?;
    let state = app.state().clone();
    if let Ok(addr) = app.local_addr() {
        eprintln!("expressgesture serve: listening on http://{addr}");
    }
    let server = tokio::spawn(app.run_until_stopped());
    let signals = {
        let state = state.clone();
        tokio::spawn(async move {
            shutdown_signal().await;
            tracing::info!("shutdown requested: draining in-flight requests");
            state.begin_shutdown();
        })
    };
    let loaded = match tokio::task::spawn_blocking(move || load(lanes)).await {
        Ok(result) => result.map_err(RunError::Load),
        Err(join) => Err(RunError::Load(anyhow::anyhow!(
            "loading the engine panicked: {join}"
        ))),
    };
    if let Err(error) = loaded.map(|service| state.set_service(service)) {
        state.begin_shutdown();
        let _ = server.await;
        signals.abort();
        return Err(error);
    }
    tracing::info!("database and model loaded; ready");
    let result = server.await;
    signals.abort();
    match result {
        Ok(Ok(())) => {
            eprintln!("expressgesture serve: stopped");
            Ok(())
        }
        Ok(Err(io)) => Err(RunError::Serve(io.to_string())),
        Err(join) => Err(RunError::Serve(join.to_string())),
    }
}

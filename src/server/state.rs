//! What every handler shares: the settings, the worker pool, the engine once it is loaded, and
//! the shutdown state. Its own module so that routes, auth and startup all depend on it and it
//! on none of them.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use metrics_exporter_prometheus::PrometheusHandle;
use tokio::sync::watch;

use super::configuration::Settings;
use super::error::ApiError;
use super::pool::WorkerPool;
use super::rigs::RigStore;
use super::telemetry;
use crate::pipeline::GestureService;

/// What every handler shares: settings, the pool, the engine once loaded, and the shutdown state.
#[derive(Clone)]
pub struct AppState {
    inner: Arc<Inner>,
}

struct Inner {
    settings: Settings,
    pool: Arc<WorkerPool>,
    rigs: RigStore,
    service: OnceLock<Arc<dyn GestureService>>,
    draining: AtomicBool,
    shutdown: watch::Sender<bool>,
    metrics: PrometheusHandle,
}

impl std::fmt::Debug for AppState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AppState")
            .field("settings", &self.inner.settings)
            .field("ready", &self.readiness().is_ok())
            .finish_non_exhaustive()
    }
}

impl AppState {
    /// State for `settings`, with no engine yet (not ready).
    pub fn new(settings: Settings) -> Self {
        let pool = WorkerPool::new(settings.workers, settings.queue);
        let rigs = RigStore::new(settings.max_rigs);
        Self {
            inner: Arc::new(Inner {
                settings,
                pool,
                rigs,
                service: OnceLock::new(),
                draining: AtomicBool::new(false),
                shutdown: watch::channel(false).0,
                metrics: telemetry::metrics_handle(),
            }),
        }
    }

    /// State with the engine already loaded.
    pub fn with_service(settings: Settings, service: Arc<dyn GestureService>) -> Self {
        let state = Self::new(settings);
        state.set_service(service);
        state
    }

    /// The settings in force.
    pub fn settings(&self) -> &Settings {
        &self.inner.settings
    }

    /// The worker pool.
    pub fn pool(&self) -> &Arc<WorkerPool> {
        &self.inner.pool
    }

    /// The characters clients uploaded.
    pub fn rigs(&self) -> &RigStore {
        &self.inner.rigs
    }

    /// Installs the loaded engine; the service becomes ready. Returns false if one was already
    /// installed (the first stays).
    pub fn set_service(&self, service: Arc<dyn GestureService>) -> bool {
        self.inner.service.set(service).is_ok()
    }

    /// The engine.
    ///
    /// # Errors
    /// [`ApiError::NotReady`] while it is still loading.
    pub fn service(&self) -> Result<Arc<dyn GestureService>, ApiError> {
        self.inner.service.get().cloned().ok_or(ApiError::NotReady(
            "the gesture database and model are still loading",
        ))
    }

    /// Whether `/readyz` passes.
    ///
    /// # Errors
    /// [`ApiError::NotReady`] saying why not.
    pub fn readiness(&self) -> Result<(), ApiError> {
        if self.inner.draining.load(Ordering::SeqCst) {
            return Err(ApiError::NotReady("the service is shutting down"));
        }
        self.service().map(|_| ())
    }

    /// Starts graceful shutdown: readiness fails at once, the listener stops accepting, and
    /// in-flight requests finish.
    pub fn begin_shutdown(&self) {
        self.inner.draining.store(true, Ordering::SeqCst);
        self.inner.shutdown.send_replace(true);
    }

    /// Resolves once [`AppState::begin_shutdown`] has been called.
    pub async fn shutdown_requested(&self) {
        let mut rx = self.inner.shutdown.subscribe();
        // An error means the sender is gone, which cannot happen while `self` holds it.
        let _ = rx.wait_for(|stop| *stop).await;
    }

    /// The Prometheus recorder's handle (for its upkeep task).
    pub fn metrics_handle(&self) -> PrometheusHandle {
        self.inner.metrics.clone()
    }

    /// The Prometheus text exposition.
    pub fn render_metrics(&self) -> String {
        let pool = self.pool();
        // Set at every scrape, from this state's pool: a gauge set before the recorder was
        // installed would be lost, and several servers in one process share the recorder.
        metrics::gauge!("expressgesture_workers").set(pool.worker_count() as f64);
        metrics::gauge!("expressgesture_queue_capacity").set(pool.queue_capacity() as f64);
        metrics::gauge!("expressgesture_queue_depth").set(pool.queue_depth() as f64);
        metrics::gauge!("expressgesture_busy_workers").set(pool.busy_workers() as f64);
        self.inner.metrics.render()
    }
}

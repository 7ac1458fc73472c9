//! The HTTP service of `docs/architecture.md` §4 (axum on tokio), over any
//! [`GestureService`](crate::pipeline::GestureService).
//!
//! The engine stays synchronous and knows nothing of HTTP: this module parses requests, runs the
//! engine on a bounded worker pool with admission before the body is read, maps every error to
//! its status in one place, and adds what a service needs around it — request ids, logs, metrics,
//! compression, bearer auth, CORS and graceful shutdown. `openapi.yaml` at the crate root is the
//! contract and is served as written.

mod auth;
pub mod configuration;
pub mod error;
pub mod negotiate;
pub mod pool;
pub mod probe;
pub mod rigs;
pub mod routes;
pub mod startup;
pub mod state;
pub mod telemetry;

pub use configuration::{ServeArgs, Settings};
pub use probe::{probe, probe_blocking};
pub use startup::{AppState, Application, RunError, app, run};

//! The routes of `docs/architecture.md` §4, one table: method, path, the statuses each can answer
//! with (the OpenAPI drift test holds `openapi.yaml` to it) and its handler.

use axum::http::Method;
use axum::routing::{MethodRouter, get, post};

use super::state::AppState;

mod database;
mod gestures;
pub mod ops;
mod page;
mod rigs;

/// One route of the API.
#[derive(Debug, Clone)]
pub struct RouteSpec {
    /// The HTTP method.
    pub method: Method,
    /// The path template, as axum and OpenAPI spell it (`{id}`).
    pub path: &'static str,
    /// Every status the route can answer with.
    pub statuses: &'static [u16],
    /// Its handler; the router is built from this table alone, so no route exists without its
    /// entry here.
    pub(super) handler: fn() -> MethodRouter<AppState>,
}

// The /v1 routes share the engine's failure modes: a refused query, auth, negotiation, the pool,
// the deadline.
const V1_GET: &[u16] = &[200, 400, 401, 406, 500, 503, 504];

/// Every route, in the order of `docs/architecture.md` §4.
pub const ROUTES: &[RouteSpec] = &[
    RouteSpec {
        method: Method::POST,
        path: "/v1/gestures",
        statuses: &[200, 400, 401, 404, 406, 413, 415, 422, 500, 503, 504],
        handler: || post(gestures::generate),
    },
    RouteSpec {
        method: Method::POST,
        path: "/v1/rigs",
        statuses: &[201, 400, 401, 406, 413, 422, 500, 503, 504],
        handler: || post(rigs::store),
    },
    RouteSpec {
        method: Method::GET,
        path: "/v1/database",
        statuses: V1_GET,
        handler: || get(database::summary),
    },
    RouteSpec {
        method: Method::GET,
        path: "/v1/database/gestures/{id}",
        statuses: &[200, 400, 401, 404, 406, 500, 503, 504],
        handler: || get(database::gesture),
    },
    RouteSpec {
        method: Method::GET,
        path: "/v1/model",
        statuses: V1_GET,
        handler: || get(database::model),
    },
    RouteSpec {
        method: Method::GET,
        path: "/healthz",
        statuses: &[200],
        handler: || get(ops::healthz),
    },
    RouteSpec {
        method: Method::GET,
        path: "/readyz",
        statuses: &[200, 503],
        handler: || get(ops::readyz),
    },
    RouteSpec {
        method: Method::GET,
        path: "/metrics",
        statuses: &[200],
        handler: || get(ops::metrics),
    },
    RouteSpec {
        method: Method::GET,
        path: "/openapi.yaml",
        statuses: &[200],
        handler: || get(ops::openapi),
    },
    RouteSpec {
        method: Method::GET,
        path: "/",
        statuses: &[200, 400],
        handler: || get(page::index),
    },
    RouteSpec {
        method: Method::GET,
        path: "/web/{*file}",
        statuses: &[200, 400, 404],
        handler: || get(page::asset),
    },
];

/// The methods [`ROUTES`] has for a request path (`{…}` segments match any one segment, a
/// final `{*…}` the rest of the path).
pub fn methods_for(path: &str) -> Vec<&'static str> {
    let matches = |template: &str| {
        let (mut t, mut p) = (template.split('/'), path.split('/'));
        loop {
            match (t.next(), p.next()) {
                (None, None) => return true,
                (Some(a), Some(b)) if a.starts_with("{*") => return !b.is_empty(),
                (Some(a), Some(b)) if a == b || (a.starts_with('{') && !b.is_empty()) => {}
                _ => return false,
            }
        }
    };
    ROUTES
        .iter()
        .filter(|r| matches(r.path))
        .map(|r| r.method.as_str())
        .collect()
}

/// Paths served without a bearer token when auth is on (besides the page's files, see
/// [`is_open`]): the page asks for the token itself.
pub const OPEN_PATHS: &[&str] = &["/healthz", "/readyz", "/metrics", "/openapi.yaml", "/"];

/// Whether `path` is served without a bearer token when auth is on.
pub fn is_open(path: &str) -> bool {
    OPEN_PATHS.contains(&path) || path.starts_with(page::ASSET_PREFIX)
}

pub use gestures::WARNINGS_HEADER;

//! `GET /` and `GET /web/{*file}`: the page for trying the service in a browser (pick, drop or
//! record a recording; watch the figure gesture in sync with it over the Schedule's timeline)
//! and the static files it loads — its script and the vendored three.js modules. Everything is
//! embedded at build time, so the binary serves the page from any directory and needs no CDN.

use axum::extract::{Path, RawQuery};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use crate::server::error::ApiError;
use crate::server::negotiate;

/// Where the page's files are served from.
pub const ASSET_PREFIX: &str = "/web/";

/// One embedded file of the page.
struct Asset {
    /// The path under [`ASSET_PREFIX`].
    path: &'static str,
    media_type: &'static str,
    bytes: &'static [u8],
}

const JS: &str = "text/javascript; charset=utf-8";

macro_rules! asset {
    ($path:literal, $media_type:expr) => {
        Asset {
            path: $path,
            media_type: $media_type,
            bytes: include_bytes!(concat!("../../../web/", $path)),
        }
    };
}

/// Every file the page loads; three.js r187 from npm, only the modules the page imports (and
/// theirs), with its licence.
const ASSETS: &[Asset] = &[
    asset!("app.js", JS),
    asset!("style.css", "text/css; charset=utf-8"),
    asset!("vendor/three/build/three.module.js", JS),
    asset!("vendor/three/build/three.core.js", JS),
    asset!("vendor/three/examples/jsm/controls/OrbitControls.js", JS),
    asset!("vendor/three/examples/jsm/loaders/BVHLoader.js", JS),
    asset!("vendor/three/examples/jsm/loaders/GLTFLoader.js", JS),
    asset!("vendor/three/examples/jsm/utils/BufferGeometryUtils.js", JS),
    asset!("vendor/three/examples/jsm/utils/SkeletonUtils.js", JS),
    asset!("vendor/three/LICENSE", "text/plain; charset=utf-8"),
];

const INDEX_HTML: &str = include_str!("../../../web/index.html");

/// `GET /`: the page.
pub(super) async fn index(RawQuery(query): RawQuery) -> Response {
    match negotiate::query_pairs(query.as_deref(), &[]) {
        Ok(_) => embedded("text/html; charset=utf-8", INDEX_HTML.as_bytes()),
        Err(error) => error.into_response(),
    }
}

/// `GET /web/{*file}`: one of the page's files.
pub(super) async fn asset(Path(file): Path<String>, RawQuery(query): RawQuery) -> Response {
    if let Err(error) = negotiate::query_pairs(query.as_deref(), &[]) {
        return error.into_response();
    }
    match ASSETS.iter().find(|a| a.path == file) {
        Some(asset) => embedded(asset.media_type, asset.bytes),
        None => ApiError::NotFound(format!(
            "no file {ASSET_PREFIX}{file}; the page's files are {}",
            ASSETS.iter().map(|a| a.path).collect::<Vec<_>>().join(", ")
        ))
        .into_response(),
    }
}

fn embedded(media_type: &'static str, bytes: &'static [u8]) -> Response {
    (
        StatusCode::OK,
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(media_type)),
            // Served from the binary: a new binary may serve new files under the same names.
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        bytes,
    )
        .into_response()
}

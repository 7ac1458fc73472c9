//! `probe URL`: exit 0 iff the URL answers 2xx within 2 s — the container's HEALTHCHECK without
//! curl. Plain HTTP only (the probe targets the service on loopback).

use std::time::Duration;

use axum::body::Bytes;
use http_body_util::Empty;
use hyper_util::client::legacy::Client;
use hyper_util::rt::TokioExecutor;

/// The time a probe waits for the answer, connecting included.
pub const PROBE_TIMEOUT: Duration = Duration::from_secs(2);

/// Whether a GET of `url` answers 2xx within [`PROBE_TIMEOUT`].
pub async fn probe(url: &str) -> bool {
    let Ok(uri) = url.parse::<axum::http::Uri>() else {
        return false;
    };
    if uri.scheme_str() != Some("http") {
        return false;
    }
    let client = Client::builder(TokioExecutor::new()).build_http::<Empty<Bytes>>();
    matches!(
        tokio::time::timeout(PROBE_TIMEOUT, client.get(uri)).await,
        Ok(Ok(response)) if response.status().is_success()
    )
}

/// [`probe`] on a runtime of its own, for a synchronous caller (the command line).
pub fn probe_blocking(url: &str) -> bool {
    match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime.block_on(probe(url)),
        Err(_) => false,
    }
}

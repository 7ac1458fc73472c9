//! `GET /v1/database`, `GET /v1/database/gestures/{id}` (`?format=json|bvh`) and `GET /v1/model`:
//! what the serving database and model are.
//!
//! These are cheap next to a generation, but they are still engine calls (a stroke's BVH is
//! rendered on request), so they take a pool place and run on a worker like any other.

use axum::Extension;
use axum::body::Body;
use axum::extract::{Path, RawQuery, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use crate::pipeline::GestureService;
use crate::server::error::ApiError;
use crate::server::negotiate::{self, FORMAT_PARAM, Format};
use crate::server::state::AppState;
use crate::server::telemetry::Arrival;

/// Runs `job` on the pool within the request's deadline.
async fn on_pool<T, F>(state: &AppState, arrival: Option<Arrival>, job: F) -> Result<T, ApiError>
where
    T: Send + 'static,
    F: FnOnce(&dyn GestureService) -> T + Send + 'static,
{
    let arrival = arrival.map_or_else(std::time::Instant::now, |a| a.0);
    let service = state.service()?;
    let admission = state.pool().try_admit()?;
    let deadline = state.settings().deadline;
    tokio::time::timeout_at(
        (arrival + deadline).into(),
        admission.run(move || job(service.as_ref())),
    )
    .await
    .map_err(|_| ApiError::DeadlineExceeded(deadline))?
}

fn reply(body: impl Into<Body>, format: Format) -> Response {
    (
        StatusCode::OK,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static(format.media_type()),
        )],
        body.into(),
    )
        .into_response()
}

fn json(value: &serde_json::Value) -> Result<Response, ApiError> {
    let body =
        serde_json::to_vec(value).map_err(|e| ApiError::internal_from("JSON serialisation", e))?;
    Ok(reply(body, Format::Json))
}

/// `GET /v1/database`.
pub(super) async fn summary(
    State(state): State<AppState>,
    RawQuery(query): RawQuery,
    arrival: Option<Extension<Arrival>>,
    headers: HeaderMap,
) -> Response {
    metadata(state, query, arrival, headers, |s| s.database_json()).await
}

/// `GET /v1/model`.
pub(super) async fn model(
    State(state): State<AppState>,
    RawQuery(query): RawQuery,
    arrival: Option<Extension<Arrival>>,
    headers: HeaderMap,
) -> Response {
    metadata(state, query, arrival, headers, |s| s.model_json()).await
}

/// A JSON document the engine describes itself with, read on the worker pool.
async fn metadata(
    state: AppState,
    query: Option<String>,
    arrival: Option<Extension<Arrival>>,
    headers: HeaderMap,
    describe: fn(&dyn GestureService) -> serde_json::Value,
) -> Response {
    let result = async {
        // These routes take no parameters; an unknown one is refused as on every route.
        negotiate::query_pairs(query.as_deref(), &[])?;
        negotiate::negotiate(None, &headers, &[Format::Json])?;
        let value = on_pool(&state, arrival.map(|a| a.0), describe).await?;
        json(&value)
    };
    result.await.unwrap_or_else(IntoResponse::into_response)
}

/// `GET /v1/database/gestures/{id}`.
pub(super) async fn gesture(
    State(state): State<AppState>,
    Path(raw_id): Path<String>,
    RawQuery(query): RawQuery,
    arrival: Option<Extension<Arrival>>,
    headers: HeaderMap,
) -> Response {
    let arrival = arrival.map(|a| a.0);
    let result = async {
        // Plain decimal digits only (`parse` would also take "+5").
        let canonical = raw_id.bytes().all(|b| b.is_ascii_digit())
            && (raw_id == "0" || !raw_id.starts_with('0'));
        let id: u32 = canonical
            .then(|| raw_id.parse().ok())
            .flatten()
            .ok_or_else(|| ApiError::InvalidParameter {
                name: "id".into(),
                message: format!(
                    "id must be an integer between 0 and {}, got {raw_id:?}",
                    u32::MAX
                ),
            })?;
        let mut explicit = None;
        for (_, value) in negotiate::query_pairs(query.as_deref(), &[FORMAT_PARAM])? {
            explicit = Some(negotiate::format_value(&FORMAT_PARAM, &value)?);
        }
        let format = negotiate::negotiate(explicit, &headers, &[Format::Json, Format::Bvh])?;
        let missing = || {
            ApiError::NotFound(format!(
                "no gesture with id {id}; GET /v1/database says how many there are (ids start at 0)"
            ))
        };
        match format {
            Format::Json => {
                let value = on_pool(&state, arrival, move |s| s.gesture_json(id)).await?;
                json(&value.ok_or_else(missing)?)
            }
            // GLB is not offered on this route; a stroke's motion is BVH.
            Format::Bvh | Format::Glb => {
                let bvh = on_pool(&state, arrival, move |s| s.gesture_bvh(id)).await?;
                Ok(reply(bvh.ok_or_else(missing)?, Format::Bvh))
            }
        }
    };
    result.await.unwrap_or_else(IntoResponse::into_response)
}

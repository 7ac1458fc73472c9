//! `POST /v1/rigs`: a character's skeleton (BVH, GLB or glTF JSON) in, its content id and the
//! joints found for each role out (201), for `rig=ID` on `POST /v1/gestures`.
//!
//! The bytes decide the format, as for audio: `Content-Type` is not consulted. The body is read
//! within the rig size limit (`--max-rig-mib`) and parsed on the worker pool, after admission,
//! within the deadline, like every other piece of CPU work.

use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use http_body_util::{BodyExt, LengthLimitError, Limited};

use crate::digest::sha256_id;
use crate::motion::character::{Character, CharacterError};
use crate::server::error::ApiError;
use crate::server::negotiate::{self, Format};
use crate::server::state::AppState;
use crate::server::telemetry::Arrival;

/// The handler.
#[tracing::instrument(name = "store_rig", skip_all)]
pub(super) async fn store(State(state): State<AppState>, request: Request) -> Response {
    match store_inner(state, request).await {
        Ok(response) => response,
        Err(error) => error.into_response(),
    }
}

async fn store_inner(state: AppState, request: Request) -> Result<Response, ApiError> {
    let arrival = request
        .extensions()
        .get::<Arrival>()
        .map_or_else(std::time::Instant::now, |a| a.0);
    negotiate::query_pairs(request.uri().query(), &[])?;
    negotiate::negotiate(None, request.headers(), &[Format::Json])?;
    let limit = state.settings().max_rig_bytes;
    let declared = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    if declared.is_some_and(|length| length > limit as u64) {
        return Err(ApiError::BodyTooLarge { limit_bytes: limit });
    }
    let admission = state.pool().try_admit()?;
    let deadline = state.settings().deadline;
    let work = async move {
        let bytes = match Limited::new(request.into_body(), limit).collect().await {
            Ok(collected) => collected.to_bytes(),
            Err(e) if e.downcast_ref::<LengthLimitError>().is_some() => {
                return Err(ApiError::BodyTooLarge { limit_bytes: limit });
            }
            Err(e) => {
                return Err(ApiError::BadRequest(format!(
                    "the request body could not be read: {e}"
                )));
            }
        };
        if bytes.is_empty() {
            return Err(ApiError::EmptyBody);
        }
        admission
            .run(move || {
                let id = sha256_id(&bytes);
                Character::read(&bytes).map(|c| (id, c))
            })
            .await
    };
    let (id, character) = tokio::time::timeout_at((arrival + deadline).into(), work)
        .await
        .map_err(|_| ApiError::DeadlineExceeded(deadline))??
        .map_err(|e| match e {
            CharacterError::NotHumanoid(_) => ApiError::NotHumanoid(e.to_string()),
            _ => ApiError::InvalidRig(e.to_string()),
        })?;
    let answer = serde_json::json!({
        "id": id,
        "format": character.format(),
        "joints": character.skeleton().joint_count(),
        "roles": character.role_names(),
    });
    let evicted = state.rigs().insert(&id, character);
    if evicted > 0 {
        tracing::info!(evicted, "rig store full: the oldest rig was evicted");
    }
    let body = serde_json::to_vec(&answer)
        .map_err(|e| ApiError::internal_from("JSON serialisation", e))?;
    let mut response = (StatusCode::CREATED, Body::from(body)).into_response();
    response.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(Format::Json.media_type()),
    );
    Ok(response)
}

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

use std::sync::LazyLock;

use crate::digest::{sha256, sha256_id, sha256_id_of_parts};
use crate::motion::character::{Character, CharacterError};
use crate::motion::retarget::RetargetError;
use crate::motion::{JointMap, RoleError};
use crate::server::error::ApiError;
use crate::server::negotiate::{self, Format, QueryParam};
use crate::server::state::AppState;
use crate::server::telemetry::Arrival;

/// The query parameters: a joint name for any of the joint map's roles (`left_wrist=Hand_L`),
/// for a skeleton whose names no convention covers.
pub static JOINT_NAME_PARAMS: LazyLock<Vec<QueryParam>> = LazyLock::new(|| {
    JointMap::NAME_KEYS
        .iter()
        .map(|&name| QueryParam {
            name,
            kind: crate::tuning::Kind::Text,
            doc: "The skeleton's joint for this role, when names and structure do not find it",
        })
        .collect()
});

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
    let names = negotiate::query_pairs(request.uri().query(), &JOINT_NAME_PARAMS)?;
    let mut map = JointMap::default();
    // In the order of the table, whatever the query's: the id depends on the names, not on it.
    let mut named: Vec<(&str, String)> = Vec::with_capacity(names.len());
    for key in JointMap::NAME_KEYS {
        let Some((_, value)) = names.iter().find(|(p, _)| p.name == key) else {
            continue;
        };
        let value = value.trim();
        if value.is_empty() || value.chars().any(char::is_control) {
            return Err(ApiError::InvalidParameter {
                name: key.to_owned(),
                message: format!(
                    "{key} must name a joint of the skeleton (no control characters), got {value:?}"
                ),
            });
        }
        if let Some(slot) = map.name_mut(key) {
            *slot = Some(value.to_owned());
        }
        named.push((key, value.to_owned()));
    }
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
                let id = rig_id(&bytes, &named);
                Character::read_with(&bytes, &map).map(|c| (id, c))
            })
            .await
    };
    let (id, character) = tokio::time::timeout_at((arrival + deadline).into(), work)
        .await
        .map_err(|_| ApiError::DeadlineExceeded(deadline))??
        .map_err(|e| match &e {
            CharacterError::NotHumanoid(RetargetError::Roles {
                error: RoleError::NotFound { key, .. },
                ..
            }) => ApiError::NotHumanoid(format!(
                "{e}; here, name it with the query parameter {key}=JointName"
            )),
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

/// The id of a stored character: the `sha256:` of the file's bytes; with joints named, of the
/// bytes' 32-byte SHA-256 followed by a line `\nkey=name` per named role in the order of the
/// joint map's keys. The fixed-length digest keeps file and names apart, and names hold no
/// control characters, so no two (file, names) pairs share a text.
fn rig_id(bytes: &[u8], named: &[(&str, String)]) -> String {
    if named.is_empty() {
        return sha256_id(bytes);
    }
    let digest = sha256(bytes);
    let lines: String = named
        .iter()
        .map(|(key, name)| format!("\n{key}={name}"))
        .collect();
    sha256_id_of_parts(&[&digest, lines.as_bytes()])
}

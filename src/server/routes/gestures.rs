//! `POST /v1/gestures`: audio in, Schedule JSON, BVH or glTF binary out.
//!
//! The order of work is what keeps the service bounded: query, `Accept` and `Content-Type` are
//! checked first (no body needed), then a pool place is taken — refused at once with 503 when
//! there is none — and only then is the body read, within the size limit and the deadline, and
//! handed to the engine on a worker.

use axum::body::{Body, Bytes};
use axum::extract::{FromRequest, Multipart, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use http_body_util::{BodyExt, LengthLimitError, Limited};

use crate::pipeline::Generated;
use crate::schedule::Warning;
use crate::server::error::ApiError;
use crate::server::negotiate::{self, BodyKind, Format};
use crate::server::state::AppState;
use crate::server::telemetry::Arrival;

/// Header carrying an animation answer's warnings.
pub const WARNINGS_HEADER: &str = "x-expressgesture-warnings";

/// The handler.
#[tracing::instrument(name = "generate", skip_all)]
pub(super) async fn generate(State(state): State<AppState>, request: Request) -> Response {
    match generate_inner(state, request).await {
        Ok(response) => response,
        Err(error) => error.into_response(),
    }
}

async fn generate_inner(state: AppState, request: Request) -> Result<Response, ApiError> {
    let arrival = request
        .extensions()
        .get::<Arrival>()
        .map_or_else(std::time::Instant::now, |a| a.0);
    let settings = state.settings();
    let query = negotiate::generate_request(request.uri().query(), settings.max_audio_s)?;
    let engine_request = query.request;
    // On a stored character the animation is BVH on its skeleton (the GLB is the standard
    // rig's).
    let character = match &query.rig {
        Some(id) => Some(
            state
                .rigs()
                .get(id)
                .ok_or_else(|| ApiError::UnknownRig(id.clone()))?,
        ),
        None => None,
    };
    if character.is_some() && query.format == Some(Format::Glb) {
        return Err(ApiError::InvalidParameter {
            name: "rig".into(),
            message: "rig writes the animation as BVH on the character; ask format=bvh (or json \
                      for the Schedule), or leave rig out for GLB on the standard rig"
                .into(),
        });
    }
    let offers: &[Format] = if character.is_some() {
        &[Format::Json, Format::Bvh]
    } else {
        &[Format::Json, Format::Bvh, Format::Glb]
    };
    let format = negotiate::negotiate(query.format, request.headers(), offers)?;
    let kind = negotiate::body_kind(request.headers())?;
    let limit = settings.max_body_bytes;
    if let Some(length) = content_length(request.headers())
        && length > limit as u64
    {
        return Err(ApiError::BodyTooLarge { limit_bytes: limit });
    }
    let service = state.service()?;
    let admission = state.pool().try_admit()?;
    let deadline = settings.deadline;
    let work = async move {
        let audio = read_audio(request, kind, limit).await?;
        if audio.is_empty() {
            return Err(ApiError::EmptyBody);
        }
        tracing::debug!(bytes = audio.len(), "audio received");
        let animation = format.animation();
        admission
            .run(move || match (&character, animation) {
                (Some(character), Some(_)) => {
                    service.generate_on_character(&audio, &engine_request, character)
                }
                _ => service.generate(&audio, &engine_request, animation),
            })
            .await?
            .map_err(ApiError::from)
    };
    let generated = tokio::time::timeout_at((arrival + deadline).into(), work)
        .await
        .map_err(|_| ApiError::DeadlineExceeded(deadline))??;
    render(generated, format)
}

fn content_length(headers: &HeaderMap) -> Option<u64> {
    headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse().ok())
}

/// The audio bytes of the body, raw or from multipart field `audio`, at most `limit` bytes.
async fn read_audio(request: Request, kind: BodyKind, limit: usize) -> Result<Bytes, ApiError> {
    match kind {
        BodyKind::Raw => {
            let body = Limited::new(request.into_body(), limit);
            match body.collect().await {
                Ok(collected) => Ok(collected.to_bytes()),
                Err(e) if e.downcast_ref::<LengthLimitError>().is_some() => {
                    Err(ApiError::BodyTooLarge { limit_bytes: limit })
                }
                Err(e) => Err(ApiError::BadRequest(format!(
                    "the request body could not be read: {e}"
                ))),
            }
        }
        BodyKind::Multipart => {
            // The router's `DefaultBodyLimit` bounds the whole multipart body.
            let mut multipart = Multipart::from_request(request, &())
                .await
                .map_err(|e| ApiError::InvalidMultipart(e.body_text()))?;
            let multipart_error = |e: axum::extract::multipart::MultipartError| {
                if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                    ApiError::BodyTooLarge { limit_bytes: limit }
                } else {
                    ApiError::InvalidMultipart(format!(
                        "the multipart body cannot be read: {}",
                        e.body_text()
                    ))
                }
            };
            while let Some(field) = multipart.next_field().await.map_err(multipart_error)? {
                if field.name() == Some("audio") {
                    return field.bytes().await.map_err(multipart_error);
                }
            }
            Err(ApiError::InvalidMultipart(
                "the multipart body has no field named `audio`; put the audio file there".into(),
            ))
        }
    }
}

fn render(generated: Generated, format: Format) -> Result<Response, ApiError> {
    match format {
        Format::Json => {
            let body = serde_json::to_vec(&generated.schedule)
                .map_err(|e| ApiError::internal_from("schedule serialisation", e))?;
            Ok(with_type(Body::from(body), Format::Json, None))
        }
        Format::Bvh | Format::Glb => {
            let animation = generated
                .animation
                .ok_or_else(|| ApiError::internal("the engine returned no animation file"))?;
            let warnings = (!generated.schedule.warnings.is_empty())
                .then(|| warnings_header(&generated.schedule.warnings));
            Ok(with_type(Body::from(animation), format, warnings))
        }
    }
}

fn with_type(body: Body, format: Format, warnings: Option<HeaderValue>) -> Response {
    let mut response = (StatusCode::OK, body).into_response();
    let headers = response.headers_mut();
    headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(format.media_type()),
    );
    if let Some(value) = warnings {
        headers.insert(WARNINGS_HEADER, value);
    }
    response
}

/// Warnings in the header at most: a long clip can drop hundreds of slots, and common clients
/// refuse header lines of more than 8–64 KiB.
pub const WARNINGS_IN_HEADER: usize = 10;

/// Warnings as one header value: `code: message` entries separated by `, `, with `%`, `,` and
/// every byte outside printable ASCII percent-encoded inside an entry (header values are ASCII).
/// The first [`WARNINGS_IN_HEADER`], then `more: K further warnings …` when there are more.
pub fn warnings_header(warnings: &[Warning]) -> HeaderValue {
    let further = warnings.len().saturating_sub(WARNINGS_IN_HEADER);
    let more = (further > 0)
        .then(|| format!("more: {further} further warnings (the JSON answer lists every one)"));
    let entries: Vec<String> = warnings
        .iter()
        .take(WARNINGS_IN_HEADER)
        .map(|w| format!("{}: {}", w.code, w.message))
        .chain(more)
        .map(|entry| {
            let mut out = String::with_capacity(entry.len());
            for byte in entry.bytes() {
                if (0x20..0x7f).contains(&byte) && byte != b'%' && byte != b',' {
                    out.push(char::from(byte));
                } else {
                    out.push_str(&format!("%{byte:02X}"));
                }
            }
            out
        })
        .collect();
    // Every byte is printable ASCII by construction, so this cannot fail; the fallback keeps the
    // answer well-formed regardless.
    HeaderValue::from_str(&entries.join(", "))
        .unwrap_or_else(|_| HeaderValue::from_static("warnings_unencodable"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warnings_header_is_ascii_and_reversible() {
        let warnings = [
            Warning {
                code: "no_pitch_peaks",
                message: "no peak ≥ 0.5 Hz, 100%".into(),
            },
            Warning {
                code: "slot_dropped",
                message: "x".into(),
            },
        ];
        let value = warnings_header(&warnings);
        assert_eq!(
            value.to_str().unwrap(),
            "no_pitch_peaks: no peak %E2%89%A5 0.5 Hz%2C 100%25, slot_dropped: x"
        );
    }

    #[test]
    fn warnings_header_stays_short_for_many_warnings() {
        let warnings: Vec<Warning> = (0..900)
            .map(|i| Warning {
                code: "slot_dropped",
                message: format!("no stroke fits the slot at {i}.00 s (at most 0.07 s of room)"),
            })
            .collect();
        let value = warnings_header(&warnings);
        let text = value.to_str().unwrap();
        assert_eq!(text.matches("slot_dropped: ").count(), WARNINGS_IN_HEADER);
        assert!(text.ends_with("more: 890 further warnings (the JSON answer lists every one)"));
        assert!(text.len() < 1024, "{} bytes", text.len());
    }
}

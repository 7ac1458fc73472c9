//! The service's one error type and the JSON envelope every error response carries.
//!
//! [`ApiError::status_and_code`] is the single place where an error becomes an HTTP status and a
//! stable snake_case code (`docs/architecture.md` §4). Handlers return `ApiError`; its
//! `IntoResponse` only sets the status and headers and stores the error in the response's
//! extensions. The [`envelope`] middleware then writes the body
//! `{"error":{"code","message","request_id"}}` — for handler errors and for every response the
//! framework produced on its own (unknown route, wrong method, extractor rejections) — and logs
//! internal errors inside the request's span, so `into_response` has no side effects and internal
//! details never reach the client.

use std::sync::Arc;
use std::time::Duration;

use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use crate::audio::AudioError;
use crate::pipeline::PipelineError;

/// Every `(status, code)` pair an error response can carry, for the OpenAPI drift test and the
/// documentation. [`ApiError::status_and_code`] never produces a pair outside this list.
pub const CODES: &[(u16, &str)] = &[
    (400, "invalid_parameter"),
    (400, "empty_body"),
    (400, "invalid_multipart"),
    (400, "unknown_speaker"),
    (400, "unknown_label"),
    (400, "bad_request"),
    (400, "invalid_rig"),
    (401, "unauthorized"),
    (404, "not_found"),
    (404, "unknown_rig"),
    (405, "method_not_allowed"),
    (406, "not_acceptable"),
    (413, "body_too_large"),
    (413, "audio_too_long"),
    (415, "unsupported_media_type"),
    (415, "unsupported_audio"),
    (422, "audio_too_short"),
    (422, "invalid_samples"),
    (422, "sample_rate_too_low"),
    (422, "not_humanoid"),
    (500, "internal_error"),
    (503, "overloaded"),
    (503, "not_ready"),
    (504, "deadline_exceeded"),
];

/// Why a request failed. Each variant's doc names the status it produces.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// 400 `invalid_parameter`: a query or path value out of range or of the wrong type.
    #[error("{message}")]
    InvalidParameter {
        /// The parameter's name as in the query string.
        name: String,
        /// What was wrong and the allowed range.
        message: String,
    },
    /// 400 `empty_body`: no audio in the request.
    #[error(
        "the request body is empty; send the audio file as the body or as multipart field `audio`"
    )]
    EmptyBody,
    /// 400 `invalid_multipart`: a multipart body that cannot be read or lacks the `audio` field.
    #[error("{0}")]
    InvalidMultipart(String),
    /// 400 `bad_request`: the body could not be read (the client went away mid-upload, …).
    #[error("{0}")]
    BadRequest(String),
    /// 400 `invalid_rig`: a `POST /v1/rigs` body that is no readable BVH, GLB or glTF
    /// skeleton.
    #[error("{0}; send a BVH, GLB or glTF file with a humanoid skeleton")]
    InvalidRig(String),
    /// 422 `not_humanoid`: a readable skeleton whose humanoid roles cannot be found (the message
    /// names the missing one).
    #[error("{0}")]
    NotHumanoid(String),
    /// 404 `unknown_rig`: `rig=ID` names no stored character.
    #[error(
        "no stored rig {0:?}: upload the character with POST /v1/rigs (the store keeps a bounded \
         number, the oldest is evicted first) and use the id it answers"
    )]
    UnknownRig(String),
    /// 401 `unauthorized`, with `WWW-Authenticate: Bearer`.
    #[error("missing or wrong bearer token; send `Authorization: Bearer <key>`")]
    Unauthorized,
    /// 404 `not_found`: no such route or gesture.
    #[error("{0}")]
    NotFound(String),
    /// 406 `not_acceptable`: the `Accept` header allows no format this route serves.
    #[error("{0}")]
    NotAcceptable(String),
    /// 413 `body_too_large`.
    #[error("the request body is larger than the limit of {limit_bytes} bytes")]
    BodyTooLarge {
        /// The limit in force.
        limit_bytes: usize,
    },
    /// 415 `unsupported_media_type`: a `Content-Type` this route does not take.
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// The engine's verdict on the request: 400, 413, 415, 422 or 500 by its kind.
    #[error("{}", pipeline_message(.0))]
    Pipeline(#[source] PipelineError),
    /// 503 `overloaded`, with `Retry-After: 1`: every worker and queue place is taken.
    #[error("the service is at capacity; retry in a second")]
    Overloaded,
    /// 503 `not_ready`, with `Retry-After: 1`: still loading, or shutting down.
    #[error("{0}")]
    NotReady(&'static str),
    /// 504 `deadline_exceeded`.
    #[error("the request did not finish within its deadline of {} s (queueing included)", .0.as_secs_f64())]
    DeadlineExceeded(Duration),
    /// 500 `internal_error`: logged with its detail and causes; the client sees a generic
    /// message.
    #[error("{message}")]
    Internal {
        /// What failed.
        message: String,
        /// Why, when another error says so.
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
    /// A response the framework produced without a handler error (unknown route, 405,
    /// extractor rejections), given the envelope here.
    #[error("{message}")]
    Framework {
        /// The framework's status.
        status: StatusCode,
        /// What the framework said, or a description of the status.
        message: String,
    },
}

fn pipeline_message(error: &PipelineError) -> String {
    match error {
        PipelineError::Audio(
            AudioError::NotWav(_)
            | AudioError::UnsupportedEncoding(_)
            | AudioError::Truncated { .. }
            | AudioError::StreamTruncated { .. }
            | AudioError::CorruptStream { .. },
        ) => format!(
            "{error}; send a complete WAV (PCM 8/16/24/32-bit or 32-bit float), FLAC, MP3 or Ogg \
             Vorbis file (any channel count, at least 8 kHz)"
        ),
        _ => error.to_string(),
    }
}

impl ApiError {
    /// The status and stable code of this error: the one mapping from errors to HTTP.
    pub fn status_and_code(&self) -> (StatusCode, &'static str) {
        use AudioError as A;
        use PipelineError as P;
        match self {
            Self::InvalidParameter { .. } | Self::Pipeline(P::InvalidParameter { .. }) => {
                (StatusCode::BAD_REQUEST, "invalid_parameter")
            }
            Self::EmptyBody => (StatusCode::BAD_REQUEST, "empty_body"),
            Self::InvalidMultipart(_) => (StatusCode::BAD_REQUEST, "invalid_multipart"),
            Self::Pipeline(P::UnknownSpeaker { .. }) => {
                (StatusCode::BAD_REQUEST, "unknown_speaker")
            }
            Self::Pipeline(P::UnknownLabel { .. }) => (StatusCode::BAD_REQUEST, "unknown_label"),
            Self::BadRequest(_) => (StatusCode::BAD_REQUEST, "bad_request"),
            Self::InvalidRig(_) => (StatusCode::BAD_REQUEST, "invalid_rig"),
            Self::NotHumanoid(_) => (StatusCode::UNPROCESSABLE_ENTITY, "not_humanoid"),
            Self::UnknownRig(_) => (StatusCode::NOT_FOUND, "unknown_rig"),
            Self::Unauthorized => (StatusCode::UNAUTHORIZED, "unauthorized"),
            Self::NotFound(_) => (StatusCode::NOT_FOUND, "not_found"),
            Self::NotAcceptable(_) => (StatusCode::NOT_ACCEPTABLE, "not_acceptable"),
            Self::BodyTooLarge { .. } => (StatusCode::PAYLOAD_TOO_LARGE, "body_too_large"),
            Self::Pipeline(P::Audio(A::TooLong { .. })) => {
                (StatusCode::PAYLOAD_TOO_LARGE, "audio_too_long")
            }
            Self::UnsupportedMediaType(_) => {
                (StatusCode::UNSUPPORTED_MEDIA_TYPE, "unsupported_media_type")
            }
            Self::Pipeline(P::Audio(
                A::NotAudio { .. }
                | A::UnsupportedFormat(_)
                | A::NotWav(_)
                | A::UnsupportedEncoding(_)
                | A::Truncated { .. }
                | A::StreamTruncated { .. }
                | A::CorruptStream { .. },
            )) => (StatusCode::UNSUPPORTED_MEDIA_TYPE, "unsupported_audio"),
            // A header without samples decodes but holds 0 s of audio: too short to analyse.
            Self::Pipeline(P::Audio(A::TooShort { .. } | A::NoSamples)) => {
                (StatusCode::UNPROCESSABLE_ENTITY, "audio_too_short")
            }
            Self::Pipeline(P::Audio(A::InvalidSamples { .. })) => {
                (StatusCode::UNPROCESSABLE_ENTITY, "invalid_samples")
            }
            Self::Pipeline(P::Audio(A::SampleRateTooLow { .. })) => {
                (StatusCode::UNPROCESSABLE_ENTITY, "sample_rate_too_low")
            }
            // Bytes in a request are never read from a file, so an unreadable file is the
            // service's own failure.
            Self::Internal { .. }
            | Self::Pipeline(P::Internal { .. } | P::Audio(A::Unreadable(_))) => {
                (StatusCode::INTERNAL_SERVER_ERROR, "internal_error")
            }
            Self::Overloaded => (StatusCode::SERVICE_UNAVAILABLE, "overloaded"),
            Self::NotReady(_) => (StatusCode::SERVICE_UNAVAILABLE, "not_ready"),
            Self::DeadlineExceeded(_) => (StatusCode::GATEWAY_TIMEOUT, "deadline_exceeded"),
            Self::Framework { status, .. } => match *status {
                StatusCode::NOT_FOUND => (*status, "not_found"),
                StatusCode::METHOD_NOT_ALLOWED => (*status, "method_not_allowed"),
                StatusCode::NOT_ACCEPTABLE => (*status, "not_acceptable"),
                StatusCode::PAYLOAD_TOO_LARGE => (*status, "body_too_large"),
                StatusCode::UNSUPPORTED_MEDIA_TYPE => (*status, "unsupported_media_type"),
                StatusCode::UNAUTHORIZED => (*status, "unauthorized"),
                StatusCode::SERVICE_UNAVAILABLE => (*status, "not_ready"),
                StatusCode::GATEWAY_TIMEOUT => (*status, "deadline_exceeded"),
                s if s.is_server_error() => (StatusCode::INTERNAL_SERVER_ERROR, "internal_error"),
                // Any other client error the framework raises (400, 422 from an extractor) is a
                // request the client must fix.
                _ => (StatusCode::BAD_REQUEST, "bad_request"),
            },
        }
    }

    /// The message the client sees: internal details stay in the log.
    fn public_message(&self) -> String {
        match self.status_and_code().1 {
            "internal_error" => {
                "an internal error occurred; it has been logged with this request id".to_string()
            }
            _ => self.to_string(),
        }
    }
}

impl ApiError {
    /// A 500 with nothing behind it but `message`.
    pub fn internal(message: impl Into<String>) -> Self {
        Self::Internal {
            message: message.into(),
            source: None,
        }
    }

    /// A 500 caused by `source`, while doing what `message` says.
    pub fn internal_from(
        message: impl Into<String>,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        Self::Internal {
            message: message.into(),
            source: Some(Box::new(source)),
        }
    }
}

/// An error and its causes, outermost first, joined by `: ` (a cause that only repeats the
/// message before it is left out).
fn with_causes(error: &(dyn std::error::Error + 'static)) -> String {
    let mut text = error.to_string();
    let mut last = text.clone();
    let mut cause = error.source();
    while let Some(e) = cause {
        let message = e.to_string();
        if message != last && !last.ends_with(&message) {
            text.push_str(": ");
            text.push_str(&message);
        }
        last = message;
        cause = e.source();
    }
    text
}

impl From<PipelineError> for ApiError {
    fn from(error: PipelineError) -> Self {
        Self::Pipeline(error)
    }
}

/// The error as the response extension [`envelope`] renders.
#[derive(Debug, Clone)]
struct Rendered(Arc<ApiError>);

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let (status, _) = self.status_and_code();
        let mut response = status.into_response();
        let headers = response.headers_mut();
        match status {
            StatusCode::UNAUTHORIZED => {
                headers.insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
            }
            StatusCode::SERVICE_UNAVAILABLE => {
                headers.insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
            }
            _ => {}
        }
        response.extensions_mut().insert(Rendered(Arc::new(self)));
        response
    }
}

#[derive(Serialize)]
struct Envelope<'a> {
    error: ErrorBody<'a>,
}

#[derive(Serialize)]
struct ErrorBody<'a> {
    code: &'a str,
    message: String,
    request_id: &'a str,
}

/// Longest framework message carried over into an envelope.
const FRAMEWORK_MESSAGE_LIMIT: usize = 4096;

/// The methods the route table allows on a path, for a 405's message. Given to [`envelope`] as
/// its state, so that this module does not depend on the routes (whose handlers return errors).
pub type AllowedMethods = fn(&str) -> Vec<&'static str>;

/// Middleware: gives every error response (status ≥ 400) the JSON envelope, with the request id
/// of the request, and logs internal errors with their causes.
pub async fn envelope(
    State(allowed): State<AllowedMethods>,
    request: Request,
    next: Next,
) -> Response {
    let request_id = request
        .headers()
        .get("x-request-id")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_owned();
    let method = request.method().clone();
    let path = request.uri().path().to_owned();
    let response = next.run(request).await;
    let status = response.status();
    if !(status.is_client_error() || status.is_server_error()) {
        return response;
    }
    let (mut parts, body) = response.into_parts();
    let error = match parts.extensions.remove::<Rendered>() {
        Some(Rendered(error)) => error,
        None => {
            let text = axum::body::to_bytes(body, FRAMEWORK_MESSAGE_LIMIT)
                .await
                .map(|b| String::from_utf8_lossy(&b).trim().to_owned())
                .unwrap_or_default();
            Arc::new(ApiError::Framework {
                status,
                message: framework_message(status, &text, &method, &path, allowed),
            })
        }
    };
    let (status, code) = error.status_and_code();
    if status.is_server_error() && code == "internal_error" {
        tracing::error!(error = %with_causes(error.as_ref()), "internal error");
    }
    let body = Envelope {
        error: ErrorBody {
            code,
            message: error.public_message(),
            request_id: &request_id,
        },
    };
    let bytes = serde_json::to_vec(&body).unwrap_or_default();
    parts.status = status;
    parts.headers.remove(header::CONTENT_LENGTH);
    parts.headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/json"),
    );
    Response::from_parts(parts, Body::from(bytes))
}

fn framework_message(
    status: StatusCode,
    text: &str,
    method: &axum::http::Method,
    path: &str,
    allowed: AllowedMethods,
) -> String {
    match status {
        StatusCode::METHOD_NOT_ALLOWED => {
            // From the route table: the `Allow` header is added after this middleware has run.
            let allowed = allowed(path).join(", ");
            format!("method {method} is not allowed on {path}; allowed: {allowed}")
        }
        StatusCode::NOT_FOUND if text.is_empty() => {
            "no such route; see GET /openapi.yaml for the API".to_string()
        }
        _ if text.is_empty() => status
            .canonical_reason()
            .unwrap_or("request failed")
            .to_string(),
        _ => text.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn every_variant() -> Vec<ApiError> {
        let audio = [
            AudioError::Unreadable("x".into()),
            AudioError::NotWav("x".into()),
            AudioError::NotAudio { found: "x".into() },
            AudioError::UnsupportedFormat("Ogg Opus"),
            AudioError::StreamTruncated {
                format: "MP3",
                decoded_s: 1.0,
                declared_s: Some(2.0),
            },
            AudioError::CorruptStream {
                format: "FLAC",
                at_s: 1.0,
                message: "x".into(),
            },
            AudioError::UnsupportedEncoding("x".into()),
            AudioError::Truncated {
                declared: 2,
                decoded: 1,
            },
            AudioError::NoSamples,
            AudioError::TooShort { duration_s: 0.05 },
            AudioError::InvalidSamples {
                index: 0,
                time_s: 0.0,
                value: f32::NAN,
            },
            AudioError::SampleRateTooLow { rate_hz: 4000 },
            AudioError::TooLong {
                duration_s: 700.0,
                limit_s: 600.0,
            },
        ];
        let mut all: Vec<ApiError> = audio
            .into_iter()
            .map(|a| ApiError::Pipeline(PipelineError::Audio(a)))
            .collect();
        all.extend([
            ApiError::Pipeline(PipelineError::InvalidParameter {
                name: "fps",
                message: "m".into(),
            }),
            ApiError::Pipeline(PipelineError::UnknownSpeaker {
                found: "a".into(),
                known: "b".into(),
            }),
            ApiError::Pipeline(PipelineError::UnknownLabel {
                found: "a".into(),
                known: "b".into(),
            }),
            ApiError::Pipeline(PipelineError::Internal {
                context: "x",
                source: "y".into(),
            }),
            ApiError::InvalidParameter {
                name: "n".into(),
                message: "m".into(),
            },
            ApiError::EmptyBody,
            ApiError::InvalidMultipart("m".into()),
            ApiError::BadRequest("m".into()),
            ApiError::InvalidRig("m".into()),
            ApiError::NotHumanoid("m".into()),
            ApiError::UnknownRig("m".into()),
            ApiError::Unauthorized,
            ApiError::NotFound("m".into()),
            ApiError::NotAcceptable("m".into()),
            ApiError::BodyTooLarge { limit_bytes: 1 },
            ApiError::UnsupportedMediaType("m".into()),
            ApiError::Overloaded,
            ApiError::NotReady("m"),
            ApiError::DeadlineExceeded(Duration::from_secs(1)),
            ApiError::internal("m"),
        ]);
        for status in 400..600 {
            if let Ok(status) = StatusCode::from_u16(status) {
                all.push(ApiError::Framework {
                    status,
                    message: String::new(),
                });
            }
        }
        all
    }

    #[test]
    fn every_error_maps_to_a_listed_status_and_code() {
        for error in every_variant() {
            let (status, code) = error.status_and_code();
            assert!(
                CODES.contains(&(status.as_u16(), code)),
                "{error:?} → {status} {code} is not in CODES"
            );
        }
    }

    #[test]
    fn every_listed_code_is_produced_by_some_error() {
        let produced: Vec<(u16, &str)> = every_variant()
            .iter()
            .map(|e| {
                let (s, c) = e.status_and_code();
                (s.as_u16(), c)
            })
            .collect();
        for pair in CODES {
            assert!(produced.contains(pair), "{pair:?} is never produced");
        }
    }

    #[test]
    fn internal_details_are_not_sent() {
        let error = ApiError::internal("database row 7 is corrupt at offset 99");
        assert!(!error.public_message().contains("offset 99"));
    }

    #[test]
    fn the_log_of_an_internal_error_carries_every_cause() {
        let io = std::io::Error::other("disk sector 12 unreadable");
        let error = ApiError::Pipeline(PipelineError::internal("synthesis")(io));
        assert_eq!(error.status_and_code().1, "internal_error");
        assert_eq!(
            with_causes(&error),
            "internal error: synthesis: disk sector 12 unreadable"
        );
        let wrapped = ApiError::internal_from("schedule serialisation", std::fmt::Error);
        assert!(with_causes(&wrapped).starts_with("schedule serialisation: "));
    }
}

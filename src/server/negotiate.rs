//! Request parsing that is the same on every route: the output format (query `format` over
//! `Accept`), the tuning parameters of the query string, and the request body's kind.
//!
//! The query is parsed by hand rather than with serde so that every bad value becomes a 400
//! `invalid_parameter` naming the parameter and its allowed range, and unknown or repeated
//! parameters are refused instead of silently ignored. The names, ranges and defaults are those
//! of [`tuning`] ([`GENERATE_PARAMS`] adds `rig` and `format`), which the OpenAPI drift test also reads.

use axum::http::{HeaderMap, header};

use std::sync::LazyLock;

use super::error::ApiError;
use crate::pipeline::{AnimationFormat, GenerateRequest, SCALE_NAMES};
use crate::tuning::{self, Kind, Value};

/// An output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `application/json`.
    Json,
    /// `application/x-bvh`.
    Bvh,
    /// `model/gltf-binary`.
    Glb,
}

impl Format {
    /// The media type sent in `Content-Type`.
    pub fn media_type(self) -> &'static str {
        match self {
            Self::Json => "application/json",
            Self::Bvh => "application/x-bvh",
            Self::Glb => "model/gltf-binary",
        }
    }

    fn query_name(self) -> &'static str {
        match self {
            Self::Json => "json",
            Self::Bvh => "bvh",
            Self::Glb => "glb",
        }
    }

    /// The animation file this format is, if it is one.
    pub fn animation(self) -> Option<AnimationFormat> {
        match self {
            Self::Json => None,
            Self::Bvh => Some(AnimationFormat::Bvh),
            Self::Glb => Some(AnimationFormat::Glb),
        }
    }
}

/// One query parameter: a tuning parameter of [`tuning`], or `format`.
pub type QueryParam = tuning::Param;

/// Every query parameter of `POST /v1/gestures`: the [`tuning`] table, `rig` and `format`.
pub static GENERATE_PARAMS: LazyLock<Vec<QueryParam>> = LazyLock::new(|| {
    let mut params = tuning::ALL.to_vec();
    params.push(RIG_PARAM);
    params.push(GENERATE_FORMAT_PARAM);
    params
});

/// `rig=ID`: a character stored by `POST /v1/rigs`. Not a tuning parameter (it chooses the
/// skeleton the animation is written on, not how gestures are made), so it lives here.
pub const RIG_PARAM: QueryParam = QueryParam {
    name: "rig",
    kind: Kind::Text,
    doc: "Id of a stored character (`POST /v1/rigs`): the animation is written on its skeleton",
};

/// `format=json|bvh`, on the database's stroke route.
pub const FORMAT_PARAM: QueryParam = QueryParam {
    name: "format",
    kind: Kind::Enum {
        words: &["json", "bvh"],
        default: "json",
    },
    doc: "Output format; wins over `Accept`",
};

/// `format=json|bvh|glb`, on `POST /v1/gestures`.
pub const GENERATE_FORMAT_PARAM: QueryParam = QueryParam {
    name: "format",
    kind: Kind::Enum {
        words: &["json", "bvh", "glb"],
        default: "json",
    },
    doc: "Output format; wins over `Accept`",
};

fn invalid(param: &QueryParam, raw: &str) -> ApiError {
    tuning::Invalid {
        name: param.name,
        expected: param.describe(),
        found: format!("{raw:?}"),
    }
    .into()
}

impl From<tuning::Invalid> for ApiError {
    fn from(e: tuning::Invalid) -> Self {
        Self::InvalidParameter {
            name: e.name.to_string(),
            message: e.to_string(),
        }
    }
}

/// The query string as name/value pairs, decoded; refuses repeated names and names not in
/// `allowed`.
///
/// # Errors
/// [`ApiError::InvalidParameter`] for an undecodable, unknown or repeated parameter.
pub fn query_pairs(
    query: Option<&str>,
    allowed: &[QueryParam],
) -> Result<Vec<(QueryParam, String)>, ApiError> {
    let pairs: Vec<(String, String)> =
        serde_urlencoded::from_str(query.unwrap_or("")).map_err(|e| {
            ApiError::InvalidParameter {
                name: "query".into(),
                message: format!("the query string cannot be decoded: {e}"),
            }
        })?;
    let mut seen: Vec<(QueryParam, String)> = Vec::with_capacity(pairs.len());
    for (name, value) in pairs {
        let Some(param) = allowed.iter().find(|p| p.name == name) else {
            let known: Vec<&str> = allowed.iter().map(|p| p.name).collect();
            return Err(ApiError::InvalidParameter {
                message: format!(
                    "unknown query parameter {name:?}; this route takes: {}",
                    if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    }
                ),
                name,
            });
        };
        if seen.iter().any(|(p, _)| p.name == name) {
            return Err(ApiError::InvalidParameter {
                message: format!("query parameter {name:?} is given more than once"),
                name,
            });
        }
        seen.push((*param, value));
    }
    Ok(seen)
}

/// The `format` parameter's value, one of the words `param` allows.
///
/// # Errors
/// [`ApiError::InvalidParameter`] for any other word.
pub fn format_value(param: &QueryParam, raw: &str) -> Result<Format, ApiError> {
    let allowed = match param.kind {
        Kind::Enum { words, .. } => words.contains(&raw),
        _ => false,
    };
    match raw {
        "json" if allowed => Ok(Format::Json),
        "bvh" if allowed => Ok(Format::Bvh),
        "glb" if allowed => Ok(Format::Glb),
        _ => Err(invalid(param, raw)),
    }
}

/// The query of `POST /v1/gestures`, parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerateQuery {
    /// The engine's request.
    pub request: GenerateRequest,
    /// The explicit `format`, if any.
    pub format: Option<Format>,
    /// The `rig` id (a stored character, `POST /v1/rigs`), if any.
    pub rig: Option<String>,
}

/// Parses the query of `POST /v1/gestures` into the engine's request (ranges checked by
/// [`GenerateRequest::validate`]), the explicit format and the rig, if any.
///
/// # Errors
/// [`ApiError::InvalidParameter`] naming the first bad parameter and its range.
pub fn generate_request(query: Option<&str>, max_audio_s: f64) -> Result<GenerateQuery, ApiError> {
    let mut request = GenerateRequest {
        max_audio_s,
        ..GenerateRequest::default()
    };
    let mut format = None;
    let mut rig = None;
    for (param, raw) in query_pairs(query, &GENERATE_PARAMS)? {
        if param.name == "format" {
            format = Some(format_value(&param, &raw)?);
            continue;
        }
        // Parsed and range-checked by the table; only the field to set is chosen here.
        match (param.name, param.parse(&raw)?) {
            ("peak_prominence", Value::Number(v)) => request.peak_prominence = v,
            ("peak_min_distance_s", Value::Number(v)) => request.peak_min_distance_s = v,
            ("fps", Value::Number(v)) => request.fps = Some(v),
            ("match_mode", Value::Word(w)) => {
                request.match_mode = w.parse().map_err(|()| invalid(&param, &raw))?;
            }
            ("speaker", Value::Text(name)) => request.speaker = Some(name),
            ("labels", Value::Text(list)) => {
                request.labels = Some(
                    crate::pipeline::parse_labels(&list).ok_or_else(|| invalid(&param, &raw))?,
                );
            }
            ("no_repeat", Value::Bool(b)) => request.no_repeat = b,
            ("seed", Value::U64(seed)) => request.seed = Some(seed),
            ("rig", Value::Text(id)) => rig = Some(id),
            (name, Value::Number(v)) => {
                let i = (SCALE_NAMES.iter().position(|s| *s == name))
                    .ok_or_else(|| invalid(&param, &raw))?;
                request.scale[i] = v;
            }
            _ => return Err(invalid(&param, &raw)),
        }
    }
    request.validate()?;
    Ok(GenerateQuery {
        request,
        format,
        rig,
    })
}

/// The format to answer in: the query's `format` when given, else the best of `offers` that
/// `Accept` allows (`q` values honoured, ties to the earlier offer), `offers[0]` without `Accept`.
///
/// # Errors
/// [`ApiError::NotAcceptable`] when `Accept` allows none of `offers`.
pub fn negotiate(
    explicit: Option<Format>,
    headers: &HeaderMap,
    offers: &[Format],
) -> Result<Format, ApiError> {
    if let Some(format) = explicit {
        return Ok(format);
    }
    let accept: Vec<&str> = headers
        .get_all(header::ACCEPT)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .collect();
    let ranges: Vec<(String, f32)> = accept
        .iter()
        .flat_map(|v| v.split(','))
        .filter_map(media_range)
        .collect();
    if ranges.is_empty() {
        return Ok(offers[0]);
    }
    let mut best: Option<(Format, f32)> = None;
    for &offer in offers {
        let q = quality(offer.media_type(), &ranges);
        if q > 0.0 && best.is_none_or(|(_, b)| q > b) {
            best = Some((offer, q));
        }
    }
    best.map(|(f, _)| f).ok_or_else(|| {
        let names: Vec<&str> = offers.iter().map(|f| f.media_type()).collect();
        let query: Vec<&str> = offers.iter().map(|f| f.query_name()).collect();
        ApiError::NotAcceptable(format!(
            "Accept allows none of {}; send one of them in Accept{}",
            names.join(", "),
            if offers.len() > 1 {
                format!(" or use ?format={}", query.join("|"))
            } else {
                String::new()
            }
        ))
    })
}

/// `type/subtype;q=…` → (lower-case range, q); `None` for an element that cannot be read.
fn media_range(element: &str) -> Option<(String, f32)> {
    let mut parts = element.split(';');
    let range = parts.next()?.trim().to_ascii_lowercase();
    if !range.contains('/') {
        return None;
    }
    let mut q = 1.0;
    for param in parts {
        if let Some((name, value)) = param.split_once('=')
            && name.trim().eq_ignore_ascii_case("q")
        {
            q = value
                .trim()
                .parse::<f32>()
                .ok()
                .filter(|q| (0.0..=1.0).contains(q))?;
        }
    }
    Some((range, q))
}

/// The q of the most specific range matching `media` (exact, then `type/*`, then `*/*`).
fn quality(media: &str, ranges: &[(String, f32)]) -> f32 {
    let major = media.split('/').next().unwrap_or("");
    let specificity = |range: &str| {
        if range == media {
            Some(3)
        } else if range.strip_suffix("/*") == Some(major) {
            Some(2)
        } else if range == "*/*" {
            Some(1)
        } else {
            None
        }
    };
    ranges
        .iter()
        .filter_map(|(r, q)| specificity(r).map(|s| (s, *q)))
        .max_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)))
        .map_or(0.0, |(_, q)| q)
}

/// How the audio travels in the body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyKind {
    /// The audio file is the body.
    Raw,
    /// `multipart/form-data`, the file in field `audio`.
    Multipart,
}

/// Raw audio media types accepted as the body. The type only says that the body is the audio
/// file itself: the bytes decide which format it is (a WAV sent as `audio/mpeg` is decoded as
/// WAV), because browsers and HTTP clients often label audio by file name, or not at all.
pub const RAW_AUDIO_TYPES: &[&str] = &[
    "audio/wav",
    "audio/x-wav",
    "audio/wave",
    "audio/vnd.wave",
    "audio/flac",
    "audio/x-flac",
    "audio/mpeg",
    "audio/mp3",
    "audio/ogg",
    "audio/vorbis",
    "application/ogg",
    "application/octet-stream",
];

/// The body's kind from `Content-Type`.
///
/// # Errors
/// [`ApiError::UnsupportedMediaType`] for a missing or unsupported `Content-Type`.
pub fn body_kind(headers: &HeaderMap) -> Result<BodyKind, ApiError> {
    let raw = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let essence = raw
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    if RAW_AUDIO_TYPES.contains(&essence.as_str()) {
        Ok(BodyKind::Raw)
    } else if essence == "multipart/form-data" {
        Ok(BodyKind::Multipart)
    } else {
        Err(ApiError::UnsupportedMediaType(format!(
            "Content-Type {} is not accepted; send the audio file (WAV, FLAC, MP3 or Ogg Vorbis) \
             with Content-Type {} or as multipart/form-data field `audio`",
            if raw.is_empty() {
                "(none)".to_string()
            } else {
                format!("{raw:?}")
            },
            RAW_AUDIO_TYPES.join(", ")
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::MatchMode;
    use axum::http::HeaderValue;

    fn accept(value: &str) -> HeaderMap {
        let mut headers = HeaderMap::new();
        headers.insert(header::ACCEPT, HeaderValue::from_str(value).unwrap());
        headers
    }

    const BOTH: &[Format] = &[Format::Json, Format::Bvh];

    #[test]
    fn accept_picks_the_highest_quality_and_the_query_wins() {
        assert_eq!(
            negotiate(None, &HeaderMap::new(), BOTH).unwrap(),
            Format::Json
        );
        assert_eq!(
            negotiate(None, &accept("application/x-bvh"), BOTH).unwrap(),
            Format::Bvh
        );
        assert_eq!(
            negotiate(
                None,
                &accept("application/json;q=0.4, application/x-bvh;q=0.9"),
                BOTH
            )
            .unwrap(),
            Format::Bvh
        );
        assert_eq!(negotiate(None, &accept("*/*"), BOTH).unwrap(), Format::Json);
        assert_eq!(
            negotiate(
                None,
                &accept("application/*;q=0.5, application/json;q=0"),
                BOTH
            )
            .unwrap(),
            Format::Bvh
        );
        assert_eq!(
            negotiate(Some(Format::Bvh), &accept("application/json"), BOTH).unwrap(),
            Format::Bvh
        );
        assert!(matches!(
            negotiate(None, &accept("text/html"), BOTH),
            Err(ApiError::NotAcceptable(_))
        ));
    }

    #[test]
    fn bad_query_values_name_the_parameter_and_its_range() {
        let cases = [
            ("fps=0", "fps", "between 1 and 240"),
            ("fps=abc", "fps", "between 1 and 240"),
            (
                "peak_min_distance_s=NaN",
                "peak_min_distance_s",
                "between 0.1 and 10",
            ),
            ("scale_size=11", "scale_size", "between 0 and 10"),
            ("seed=-1", "seed", "integer"),
            ("match_mode=best", "match_mode", "rank, distance"),
            ("no_repeat=yes", "no_repeat", "true or false"),
            ("format=xml", "format", "json, bvh"),
            ("colour=red", "colour", "unknown"),
            ("fps=30&fps=25", "fps", "more than once"),
            ("speaker=", "speaker", "non-empty"),
        ];
        for (query, name, hint) in cases {
            let found = match generate_request(Some(query), 600.0) {
                Err(ApiError::InvalidParameter { name, message }) => Some((name, message)),
                Err(ApiError::Pipeline(crate::pipeline::PipelineError::InvalidParameter {
                    name,
                    message,
                })) => Some((name.to_string(), message)),
                _ => None,
            };
            match found {
                Some((n, message)) if n == name => {
                    assert!(message.contains(hint), "{query}: {message}");
                }
                other => panic!("{query}: {other:?}"),
            }
        }
    }

    #[test]
    fn a_full_query_fills_every_setting() {
        let GenerateQuery {
            request,
            format,
            rig,
        } = generate_request(
            Some(
                "peak_prominence=2&peak_min_distance_s=0.5&match_mode=distance&speaker=a%20b\
                 &scale_velocity=2&scale_hand_opening=0&no_repeat=true&fps=60&seed=7&format=bvh\
                 &rig=sha256:ab",
            ),
            100.0,
        )
        .unwrap();
        assert_eq!(format, Some(Format::Bvh));
        assert_eq!(rig.as_deref(), Some("sha256:ab"));
        assert_eq!(request.peak_prominence, 2.0);
        assert_eq!(request.peak_min_distance_s, 0.5);
        assert_eq!(request.match_mode, MatchMode::Distance);
        assert_eq!(request.speaker.as_deref(), Some("a b"));
        assert_eq!(request.scale, [2.0, 1.0, 1.0, 1.0, 0.0]);
        assert!(request.no_repeat);
        assert_eq!(request.fps, Some(60.0));
        assert_eq!(request.seed, Some(7));
        assert_eq!(request.max_audio_s, 100.0);
    }

    #[test]
    fn content_types_are_sorted_into_raw_multipart_or_refused() {
        let with = |ct: &str| {
            let mut h = HeaderMap::new();
            h.insert(header::CONTENT_TYPE, HeaderValue::from_str(ct).unwrap());
            body_kind(&h)
        };
        assert_eq!(with("audio/wav").unwrap(), BodyKind::Raw);
        assert_eq!(with("Audio/X-WAV; codec=1").unwrap(), BodyKind::Raw);
        assert_eq!(
            with("multipart/form-data; boundary=x").unwrap(),
            BodyKind::Multipart
        );
        assert!(with("text/plain").is_err());
        assert!(body_kind(&HeaderMap::new()).is_err());
    }
}

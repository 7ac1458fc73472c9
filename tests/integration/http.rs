//! The HTTP service over a real socket (port 0), end to end: every route and status of
//! `docs/architecture.md` §4, the bad inputs, admission and overload, the deadline, graceful
//! shutdown (in-process and of the real `run` on SIGTERM), auth, CORS, request ids, compression,
//! metrics, and the drift between `openapi.yaml` and the router.
//!
//! The engine is [`TestEngine`]: it decodes with the real `audio::decode` (so bad audio takes the
//! real error paths), tracks pitch with the real `pitch::PitchTracker`, places slots with the
//! real `timing::slots`, and builds a real `Schedule` from them. Its other behaviours block,
//! sleep or panic to exercise admission, deadlines and shutdown. `spawn_app` (in `helpers`) takes
//! the service as a parameter; `http_engine.rs` runs the real engine behind it.

use std::io::Cursor;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use expressgesture::audio::{self, DecodeLimits};
use expressgesture::motion::character::Character;
use expressgesture::motion::{BodySpace, Unit, UpAxis};
use expressgesture::pipeline::{
    AnimationFormat, GenerateRequest, Generated, GestureService, PipelineError,
};
use expressgesture::pitch::{PitchSettings, PitchTracker};
use expressgesture::schedule::{
    AudioInfo, DatabaseInfo, Match, ModelInfo, ParameterValues, Preparation, PreparationFrom,
    Present, SCHEMA, Schedule, ScheduledGesture, Warning,
};
use expressgesture::segment::Hand;
use expressgesture::server::negotiate::GENERATE_PARAMS;
use expressgesture::server::routes::ROUTES;
use expressgesture::server::{AppState, ServeArgs, Settings};
use expressgesture::timing::{self, PeakSettings};
use expressgesture::tuning::Kind;
use reqwest::StatusCode;
use serde_json::Value;

use crate::helpers::{TestApp, error_code, spawn_app};

// ---------------------------------------------------------------------------------------------
// The test engine

/// What [`TestEngine::generate`] does besides the real work.
#[derive(Clone)]
enum Behaviour {
    /// Just the work.
    Real,
    /// Waits until the gate opens (counting entries), then works.
    Gate(Arc<Gate>),
    /// Sleeps, then works.
    Sleep(Duration),
    /// Panics (no real input can make the real engine do this; the server must contain it).
    Panic,
}

#[derive(Default)]
struct Gate {
    open: Mutex<bool>,
    opened: Condvar,
    entered: AtomicUsize,
}

impl Gate {
    fn open(&self) {
        *self.open.lock().unwrap() = true;
        self.opened.notify_all();
    }

    fn wait(&self) {
        self.entered.fetch_add(1, Ordering::SeqCst);
        let mut open = self.open.lock().unwrap();
        while !*open {
            open = self.opened.wait(open).unwrap();
        }
    }
}

struct TestEngine {
    behaviour: Behaviour,
    started: AtomicUsize,
}

const SPEAKER: &str = "test-speaker";
const GESTURES: u32 = 4;
const FPS: f64 = 30.0;

impl TestEngine {
    fn new(behaviour: Behaviour) -> Arc<Self> {
        Arc::new(Self {
            behaviour,
            started: AtomicUsize::new(0),
        })
    }
}

fn values(v: f64) -> ParameterValues {
    ParameterValues::from_array([v; 5], &[true, true, true, true, false])
}

impl TestEngine {
    fn work(
        &self,
        bytes: &[u8],
        request: &GenerateRequest,
        animation: Option<AnimationFormat>,
    ) -> Result<Generated, PipelineError> {
        request.validate()?;
        if let Some(speaker) = &request.speaker
            && speaker != SPEAKER
        {
            return Err(PipelineError::UnknownSpeaker {
                found: speaker.clone(),
                known: SPEAKER.into(),
            });
        }
        let clip = audio::decode(
            bytes,
            &DecodeLimits {
                max_duration_s: request.max_audio_s,
            },
        )?;
        let duration_s = clip.duration_s();
        let track = PitchTracker::new(clip.sample_rate_hz(), PitchSettings::default())
            .map_err(PipelineError::internal("pitch tracker"))?
            .track(clip.samples());
        let settings = PeakSettings {
            prominence_hz: request.peak_prominence,
            min_distance_s: request.peak_min_distance_s,
        };
        let found = timing::slots(&track, duration_s, &settings)
            .map_err(PipelineError::internal("timing"))?;
        let mut warnings = Vec::new();
        if found.slots.is_empty() {
            warnings.push(Warning {
                code: "no_pitch_peaks",
                message: "no pitch peaks: the audio has no voiced speech ≥ 0.5 Hz prominence"
                    .into(),
            });
        }
        let mut gestures = Vec::new();
        for slot in &found.slots {
            let length = slot.max_stroke_s.min(0.6);
            if length < 0.2 {
                warnings.push(Warning {
                    code: "slot_dropped",
                    message: format!("no stroke fits the slot at {:.2} s", slot.pitch_peak_s),
                });
                continue;
            }
            let stroke = timing::place_stroke(slot.pitch_peak_s, length);
            let index = gestures.len();
            let predicted: Vec<f64> = request.scale.iter().map(|s| (0.5 * s).min(1.0)).collect();
            gestures.push(ScheduledGesture {
                index,
                pitch_peak_s: slot.pitch_peak_s,
                window: slot.window,
                preparation: Preparation {
                    present: Present,
                    start_s: (stroke.start_s - 0.3).max(0.0),
                    end_s: stroke.start_s,
                    from: PreparationFrom::Rest,
                },
                stroke: stroke.into(),
                retraction: None,
                predicted: ParameterValues::from_array(
                    [
                        predicted[0],
                        predicted[1],
                        predicted[2],
                        predicted[3],
                        predicted[4],
                    ],
                    &[true, true, true, true, false],
                ),
                matched: Match {
                    gesture_id: index as u32 % GESTURES,
                    source: "test/clip.bvh".into(),
                    speaker: SPEAKER.into(),
                    label: None,
                    hand: Hand::Right,
                    normalized: values(0.5),
                    raw: values(1.0),
                    score: 10.0,
                    candidates_considered: GESTURES as usize,
                },
            });
        }
        let fps = request.fps.unwrap_or(FPS);
        let schedule = Schedule {
            schema: SCHEMA,
            audio: AudioInfo {
                duration_s,
                sample_rate_hz: clip.source_rate_hz(),
                analysis_rate_hz: clip.sample_rate_hz(),
            },
            fps,
            database: DatabaseInfo {
                id: "sha256:test".into(),
                gestures: GESTURES as usize,
                parameters: vec![
                    "velocity".into(),
                    "acceleration".into(),
                    "size".into(),
                    "swivel".into(),
                ],
                license: "test data".into(),
            },
            model: ModelInfo {
                id: "prior.json sha256:test".into(),
                kind: "prior".into(),
            },
            settings: request.schedule_settings(),
            gestures,
            warnings,
        };
        let bvh = bvh_text((duration_s * fps).ceil() as usize + 1, fps);
        let animation = match animation {
            None => None,
            Some(AnimationFormat::Bvh) => Some(bvh.into_bytes()),
            Some(AnimationFormat::Glb) => {
                let motion = expressgesture::motion::bvh::parse(bvh.as_bytes())
                    .map_err(PipelineError::internal("test BVH"))?;
                let space = BodySpace {
                    unit: Unit::Cm,
                    unit_detected: false,
                    up: UpAxis::Y,
                };
                Some(
                    expressgesture::motion::glb::write(&motion, &space, &schedule)
                        .map_err(PipelineError::internal("GLB output"))?,
                )
            }
        };
        Ok(Generated {
            schedule,
            animation,
        })
    }
}

fn bvh_text(frames: usize, fps: f64) -> String {
    let mut out = format!(
        "HIERARCHY\nROOT Hips\n{{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition \
         Zrotation Xrotation Yrotation\n  End Site\n  {{\n    OFFSET 0 10 0\n  }}\n}}\nMOTION\n\
         Frames: {frames}\nFrame Time: {:.6}\n",
        1.0 / fps
    );
    for _ in 0..frames {
        out.push_str("0 90 0 0 0 0\n");
    }
    out
}

impl GestureService for TestEngine {
    fn generate(
        &self,
        audio: &[u8],
        request: &GenerateRequest,
        animation: Option<AnimationFormat>,
    ) -> Result<Generated, PipelineError> {
        self.started.fetch_add(1, Ordering::SeqCst);
        match &self.behaviour {
            Behaviour::Real => {}
            Behaviour::Gate(gate) => gate.wait(),
            Behaviour::Sleep(d) => std::thread::sleep(*d),
            Behaviour::Panic => panic!("test engine told to panic"),
        }
        self.work(audio, request, animation)
    }

    fn generate_on_character(
        &self,
        audio: &[u8],
        request: &GenerateRequest,
        character: &Character,
    ) -> Result<Generated, PipelineError> {
        let generated = self.generate(audio, request, None)?;
        // The engine's output skeleton is the standard rig: its T-pose for every frame.
        let fps = generated.schedule.fps;
        let frames = (generated.schedule.audio.duration_s * fps).ceil() as usize + 1;
        let pose = expressgesture::motion::rig::t_pose(1.0 / fps);
        let values = pose.frame(0).repeat(frames);
        let motion =
            expressgesture::motion::Motion::new(pose.skeleton().clone(), 1.0 / fps, values)
                .map_err(PipelineError::internal("test motion"))?;
        let bvh = character
            .write_bvh(&motion)
            .map_err(PipelineError::internal("retargeting"))?;
        Ok(Generated {
            animation: Some(bvh.into_bytes()),
            ..generated
        })
    }

    fn database_json(&self) -> Value {
        serde_json::json!({"gestures": GESTURES, "fps": FPS, "speakers": [SPEAKER]})
    }

    fn gesture_json(&self, id: u32) -> Option<Value> {
        (id < GESTURES).then(|| {
            serde_json::json!({
                "id": id, "source": "test/clip.bvh", "start_frame": 10 * id,
                "end_frame": 10 * id + 9, "hand": "right", "speaker": SPEAKER,
                "raw": {"velocity": 1.0, "size": 0.4}, "normalized": {"velocity": 0.5, "size": 0.5}
            })
        })
    }

    fn gesture_bvh(&self, id: u32) -> Option<String> {
        (id < GESTURES).then(|| bvh_text(10, FPS))
    }

    fn model_json(&self) -> Value {
        serde_json::json!({"kind": "prior", "feature_set": "eGeMAPSv02"})
    }
}

/// The service the end-to-end tests run against. To run them on the real engine, return it here
/// (e.g. `Arc::new(Engine::load(db, model)?)`).
pub(crate) fn engine() -> Arc<dyn GestureService> {
    TestEngine::new(Behaviour::Real)
}

// ---------------------------------------------------------------------------------------------
// Audio fixtures, made in memory

/// Mono 16-bit PCM WAV of `seconds` of a voiced, pitch-modulated harmonic signal: f0 moves
/// 110–170 Hz with a 2.5 s period, so the pitch contour has a peak every 2.5 s.
pub(crate) fn speech_like(seconds: f64, rate: u32, channels: u16) -> Vec<u8> {
    let n = (seconds * f64::from(rate)) as usize;
    let mut phase = 0.0f64;
    let mut samples = Vec::with_capacity(n);
    for i in 0..n {
        let t = i as f64 / f64::from(rate);
        let f0 = 140.0 + 30.0 * (2.0 * std::f64::consts::PI * t / 2.5).sin();
        phase += 2.0 * std::f64::consts::PI * f0 / f64::from(rate);
        let v = (1..=5)
            .map(|h| (phase * h as f64).sin() / h as f64)
            .sum::<f64>()
            * 0.3;
        samples.push(v);
    }
    wav_i16(&samples, rate, channels)
}

fn wav_i16(samples: &[f64], rate: u32, channels: u16) -> Vec<u8> {
    let spec = hound::WavSpec {
        channels,
        sample_rate: rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut out = Cursor::new(Vec::new());
    let mut writer = hound::WavWriter::new(&mut out, spec).unwrap();
    for &v in samples {
        for _ in 0..channels {
            writer.write_sample((v * 32767.0) as i16).unwrap();
        }
    }
    writer.finalize().unwrap();
    out.into_inner()
}

fn wav_f32(samples: &[f32], rate: u32) -> Vec<u8> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: rate,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let mut out = Cursor::new(Vec::new());
    let mut writer = hound::WavWriter::new(&mut out, spec).unwrap();
    for &v in samples {
        writer.write_sample(v).unwrap();
    }
    writer.finalize().unwrap();
    out.into_inner()
}

fn silence(seconds: f64) -> Vec<u8> {
    wav_i16(&vec![0.0; (seconds * 16000.0) as usize], 16000, 1)
}

// ---------------------------------------------------------------------------------------------
// Generation

#[tokio::test]
async fn speech_gives_a_schedule_with_gestures_and_is_deterministic() {
    let app = spawn_app(engine(), |_| {}).await;
    let wav = speech_like(6.0, 16000, 1);
    let first = app.post_wav("", wav.clone()).await;
    assert_eq!(first.status(), StatusCode::OK);
    assert_eq!(first.headers()["content-type"], "application/json");
    let first = first.bytes().await.unwrap();
    let second = app.post_wav("", wav).await.bytes().await.unwrap();
    assert_eq!(first, second, "same input, same answer");
    let schedule: Value = serde_json::from_slice(&first).unwrap();
    assert_eq!(schedule["schema"], "expressgesture.schedule/2");
    let gestures = schedule["gestures"].as_array().unwrap();
    assert!(gestures.len() >= 2, "{schedule}");
    assert!(!String::from_utf8_lossy(&first).contains("null"));
}

#[tokio::test]
async fn query_format_beats_accept_and_accept_selects_bvh() {
    let app = spawn_app(engine(), |_| {}).await;
    let wav = speech_like(3.0, 16000, 1);
    let post = |query: &'static str, accept: &'static str| {
        app.client
            .post(app.url(&format!("/v1/gestures{query}")))
            .header("content-type", "audio/x-wav")
            .header("accept", accept)
            .body(wav.clone())
            .send()
    };
    let bvh = post("", "application/x-bvh").await.unwrap();
    assert_eq!(bvh.status(), StatusCode::OK);
    assert_eq!(bvh.headers()["content-type"], "application/x-bvh");
    assert!(bvh.text().await.unwrap().starts_with("HIERARCHY"));
    let json = post("?format=json", "application/x-bvh").await.unwrap();
    assert_eq!(json.headers()["content-type"], "application/json");
    let bvh = post("?format=bvh", "application/json").await.unwrap();
    assert_eq!(bvh.headers()["content-type"], "application/x-bvh");
    let refused = post("", "text/html").await.unwrap();
    assert_eq!(
        error_code(refused).await,
        (StatusCode::NOT_ACCEPTABLE, "not_acceptable".into())
    );
}

#[tokio::test]
async fn glb_is_served_for_format_glb_and_for_accept_model_gltf_binary() {
    let app = spawn_app(engine(), |_| {}).await;
    let wav = speech_like(3.0, 16000, 1);
    let post = |query: &'static str, accept: &'static str| {
        app.client
            .post(app.url(&format!("/v1/gestures{query}")))
            .header("content-type", "audio/wav")
            .header("accept", accept)
            .body(wav.clone())
            .send()
    };
    for (query, accept) in [
        ("?format=glb", "application/json"),
        ("", "model/gltf-binary"),
    ] {
        let glb = post(query, accept).await.unwrap();
        assert_eq!(glb.status(), StatusCode::OK, "{query} {accept}");
        assert_eq!(glb.headers()["content-type"], "model/gltf-binary");
        let bytes = glb.bytes().await.unwrap();
        let doc = gltf::Gltf::from_slice(&bytes).expect("a GLB file");
        let extras = doc.document.as_json().asset.extras.as_ref().unwrap();
        let schedule: Value = serde_json::from_str(extras.get()).unwrap();
        assert!(
            schedule["gestures"].is_array(),
            "the Schedule in asset.extras"
        );
        assert_eq!(doc.animations().count(), 1);
    }
    // The database's strokes stay BVH/JSON: `glb` is not a format of that route.
    let refused = app.get("/v1/database/gestures/1?format=glb").await;
    assert_eq!(
        error_code(refused).await,
        (StatusCode::BAD_REQUEST, "invalid_parameter".into())
    );
}

#[tokio::test]
async fn multipart_field_audio_is_accepted_and_its_absence_is_a_400() {
    let app = spawn_app(engine(), |_| {}).await;
    let form = reqwest::multipart::Form::new().part(
        "audio",
        reqwest::multipart::Part::bytes(speech_like(3.0, 16000, 1)).file_name("a.wav"),
    );
    let ok = app
        .client
        .post(app.url("/v1/gestures"))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(ok.status(), StatusCode::OK);
    let form = reqwest::multipart::Form::new().text("other", "x");
    let missing = app
        .client
        .post(app.url("/v1/gestures"))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(
        error_code(missing).await,
        (StatusCode::BAD_REQUEST, "invalid_multipart".into())
    );
}

#[tokio::test]
async fn bad_audio_takes_the_documented_status() {
    let app = spawn_app(engine(), |a| a.max_audio_s = 5.0).await;
    let mut truncated = speech_like(1.0, 16000, 1);
    truncated.truncate(truncated.len() / 2);
    let mut nan = vec![0.1f32; 16000];
    nan[4000] = f32::NAN;
    let cases: Vec<(&str, Vec<u8>, StatusCode, &str)> = vec![
        (
            "garbage",
            b"this is not audio at all, just text".to_vec(),
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported_audio",
        ),
        (
            "truncated",
            truncated,
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported_audio",
        ),
        ("empty", Vec::new(), StatusCode::BAD_REQUEST, "empty_body"),
        (
            "0.05 s",
            speech_like(0.05, 16000, 1),
            StatusCode::UNPROCESSABLE_ENTITY,
            "audio_too_short",
        ),
        (
            "NaN",
            wav_f32(&nan, 16000),
            StatusCode::UNPROCESSABLE_ENTITY,
            "invalid_samples",
        ),
        (
            "4 kHz",
            speech_like(1.0, 4000, 1),
            StatusCode::UNPROCESSABLE_ENTITY,
            "sample_rate_too_low",
        ),
        (
            "6 s over a 5 s limit",
            silence(6.0),
            StatusCode::PAYLOAD_TOO_LARGE,
            "audio_too_long",
        ),
    ];
    for (name, wav, status, code) in cases {
        let response = app.post_wav("", wav).await;
        assert_eq!(
            error_code(response).await,
            (status, code.to_string()),
            "{name}"
        );
    }
    // The service is still healthy after all of that.
    assert_eq!(app.get("/healthz").await.status(), StatusCode::OK);
}

#[tokio::test]
async fn wrong_content_type_is_a_415() {
    let app = spawn_app(engine(), |_| {}).await;
    for content_type in [Some("text/plain"), Some("application/json"), None] {
        let mut request = app
            .client
            .post(app.url("/v1/gestures"))
            .body(speech_like(1.0, 16000, 1));
        if let Some(ct) = content_type {
            request = request.header("content-type", ct);
        }
        let response = request.send().await.unwrap();
        assert_eq!(
            error_code(response).await,
            (
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported_media_type".into()
            ),
            "{content_type:?}"
        );
    }
}

#[tokio::test]
async fn oversized_bodies_are_413_by_length_and_by_streamed_size() {
    let app = spawn_app(engine(), |a| a.max_body_mib = 1).await;
    let big = vec![0u8; (1 << 20) + 1];
    let declared = app.post_wav("", big.clone()).await;
    assert_eq!(
        error_code(declared).await,
        (StatusCode::PAYLOAD_TOO_LARGE, "body_too_large".into())
    );
    // Chunked, so no Content-Length: the limit must hold while streaming.
    let chunks: Vec<Result<Vec<u8>, std::io::Error>> =
        big.chunks(64 * 1024).map(|c| Ok(c.to_vec())).collect();
    let streamed = app
        .client
        .post(app.url("/v1/gestures"))
        .header("content-type", "application/octet-stream")
        .body(reqwest::Body::wrap_stream(futures_util::stream::iter(
            chunks,
        )))
        .send()
        .await
        .unwrap();
    assert_eq!(
        error_code(streamed).await,
        (StatusCode::PAYLOAD_TOO_LARGE, "body_too_large".into())
    );
    let form = reqwest::multipart::Form::new().part(
        "audio",
        reqwest::multipart::Part::bytes(big).file_name("a.wav"),
    );
    let multipart = app
        .client
        .post(app.url("/v1/gestures"))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(
        error_code(multipart).await,
        (StatusCode::PAYLOAD_TOO_LARGE, "body_too_large".into())
    );
}

#[tokio::test]
async fn silence_is_200_with_zero_gestures_and_a_warning_also_in_the_bvh_header() {
    let app = spawn_app(engine(), |_| {}).await;
    let json: Value = app.post_wav("", silence(2.0)).await.json().await.unwrap();
    assert_eq!(json["gestures"].as_array().unwrap().len(), 0);
    assert_eq!(json["warnings"][0]["code"], "no_pitch_peaks");
    let bvh = app.post_wav("?format=bvh", silence(2.0)).await;
    assert_eq!(bvh.status(), StatusCode::OK);
    let warnings = bvh.headers()["x-expressgesture-warnings"].to_str().unwrap();
    assert!(warnings.starts_with("no_pitch_peaks: "), "{warnings}");
    let text = bvh.text().await.unwrap();
    assert!(text.contains("Frames: 61"), "a full-length animation");
}

#[tokio::test]
async fn stereo_44k_and_8k_mono_are_accepted() {
    let app = spawn_app(engine(), |_| {}).await;
    for (rate, channels) in [(44100, 2), (8000, 1)] {
        let response = app.post_wav("", speech_like(3.0, rate, channels)).await;
        assert_eq!(response.status(), StatusCode::OK, "{rate} Hz × {channels}");
        let json: Value = response.json().await.unwrap();
        assert_eq!(json["audio"]["sample_rate_hz"], rate);
        assert_eq!(json["audio"]["analysis_rate_hz"], 16000);
    }
}

#[tokio::test]
async fn bad_query_values_are_400_naming_the_parameter() {
    let app = spawn_app(engine(), |_| {}).await;
    for (query, name) in [
        ("?fps=0", "fps"),
        ("?fps=abc", "fps"),
        ("?seed=-1", "seed"),
        ("?peak_min_distance_s=11", "peak_min_distance_s"),
        ("?scale_swivel=-0.5", "scale_swivel"),
        ("?match_mode=closest", "match_mode"),
        ("?volume=11", "volume"),
    ] {
        let response = app.post_wav(query, speech_like(1.0, 16000, 1)).await;
        let status = response.status();
        let body: Value = response.json().await.unwrap();
        assert_eq!(status, StatusCode::BAD_REQUEST, "{query}");
        assert_eq!(body["error"]["code"], "invalid_parameter", "{query}");
        let message = body["error"]["message"].as_str().unwrap();
        assert!(message.contains(name), "{query}: {message}");
    }
    let unknown = app
        .post_wav("?speaker=nobody", speech_like(1.0, 16000, 1))
        .await;
    assert_eq!(
        error_code(unknown).await,
        (StatusCode::BAD_REQUEST, "unknown_speaker".into())
    );
    let known = app
        .post_wav(
            &format!("?speaker={SPEAKER}&seed=3&match_mode=distance&no_repeat=true"),
            speech_like(1.0, 16000, 1),
        )
        .await;
    assert_eq!(known.status(), StatusCode::OK);
    let json: Value = known.json().await.unwrap();
    assert_eq!(json["settings"]["speaker"], SPEAKER);
    assert_eq!(json["settings"]["seed"], 3);
    assert_eq!(json["settings"]["match_mode"], "distance");
}

#[tokio::test]
async fn an_engine_panic_is_a_logged_500_and_the_service_survives() {
    let app = spawn_app(TestEngine::new(Behaviour::Panic), |_| {}).await;
    let response = app.post_wav("", speech_like(1.0, 16000, 1)).await;
    let (status, code) = error_code(response).await;
    assert_eq!(
        (status, code.as_str()),
        (StatusCode::INTERNAL_SERVER_ERROR, "internal_error")
    );
    assert_eq!(app.get("/healthz").await.status(), StatusCode::OK);
    assert_eq!(app.state.pool().busy_workers(), 0);
}

// ---------------------------------------------------------------------------------------------
// Database, model and operational routes

#[tokio::test]
async fn database_model_and_gesture_routes() {
    let app = spawn_app(engine(), |_| {}).await;
    let db: Value = app.get("/v1/database").await.json().await.unwrap();
    assert_eq!(db["gestures"], GESTURES);
    let model: Value = app.get("/v1/model").await.json().await.unwrap();
    assert_eq!(model["kind"], "prior");
    let entry = app.get("/v1/database/gestures/1").await;
    assert_eq!(entry.status(), StatusCode::OK);
    assert_eq!(entry.json::<Value>().await.unwrap()["id"], 1);
    let bvh = app.get("/v1/database/gestures/1?format=bvh").await;
    assert_eq!(bvh.headers()["content-type"], "application/x-bvh");
    let by_accept = app
        .client
        .get(app.url("/v1/database/gestures/2"))
        .header("accept", "application/x-bvh")
        .send()
        .await
        .unwrap();
    assert_eq!(by_accept.headers()["content-type"], "application/x-bvh");
    let cases = [
        (
            "/v1/database/gestures/99",
            StatusCode::NOT_FOUND,
            "not_found",
        ),
        (
            "/v1/database/gestures/abc",
            StatusCode::BAD_REQUEST,
            "invalid_parameter",
        ),
        (
            "/v1/database/gestures/1?format=csv",
            StatusCode::BAD_REQUEST,
            "invalid_parameter",
        ),
        ("/v1/nothing-here", StatusCode::NOT_FOUND, "not_found"),
    ];
    for (path, status, code) in cases {
        assert_eq!(
            error_code(app.get(path).await).await,
            (status, code.into()),
            "{path}"
        );
    }
    let not_json = app
        .client
        .get(app.url("/v1/model"))
        .header("accept", "application/x-bvh")
        .send()
        .await
        .unwrap();
    assert_eq!(error_code(not_json).await.0, StatusCode::NOT_ACCEPTABLE);
}

#[tokio::test]
async fn wrong_method_is_a_405_envelope_with_allow() {
    let app = spawn_app(engine(), |_| {}).await;
    let response = app
        .client
        .get(app.url("/v1/gestures"))
        .send()
        .await
        .unwrap();
    assert_eq!(response.headers()["allow"], "POST");
    let body: Value = response.json().await.unwrap();
    assert_eq!(body["error"]["code"], "method_not_allowed");
    assert_eq!(
        body["error"]["message"],
        "method GET is not allowed on /v1/gestures; allowed: POST"
    );
    let response = app.client.delete(app.url("/healthz")).send().await.unwrap();
    assert_eq!(error_code(response).await.0, StatusCode::METHOD_NOT_ALLOWED);
    let response = app
        .client
        .delete(app.url("/v1/database/gestures/3"))
        .send()
        .await
        .unwrap();
    let body: Value = response.json().await.unwrap();
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .ends_with("allowed: GET"),
        "{body}"
    );
}

#[tokio::test]
async fn metadata_routes_refuse_query_parameters_and_ids_must_be_plain_digits() {
    let app = spawn_app(engine(), |_| {}).await;
    for path in ["/v1/database?format=bvh", "/v1/model?x=1"] {
        let response = app.get(path).await;
        assert_eq!(
            error_code(response).await,
            (StatusCode::BAD_REQUEST, "invalid_parameter".into()),
            "{path}"
        );
    }
    for id in ["+1", "01", "1e0", "%201"] {
        let response = app.get(&format!("/v1/database/gestures/{id}")).await;
        assert_eq!(
            error_code(response).await.0,
            StatusCode::BAD_REQUEST,
            "{id}"
        );
    }
}

#[tokio::test]
async fn health_readiness_metrics_and_openapi() {
    let app = spawn_app(engine(), |_| {}).await;
    let health: Value = app.get("/healthz").await.json().await.unwrap();
    assert_eq!(health["status"], "ok");
    let ready: Value = app.get("/readyz").await.json().await.unwrap();
    assert_eq!(ready["status"], "ready");
    let served = app.get("/openapi.yaml").await;
    assert_eq!(served.headers()["content-type"], "application/yaml");
    assert_eq!(
        served.text().await.unwrap(),
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml")).unwrap()
    );
    app.post_wav("", speech_like(1.0, 16000, 1)).await;
    let metrics = app.get("/metrics").await.text().await.unwrap();
    for needle in [
        "http_requests_total{method=\"POST\",route=\"/v1/gestures\",status=\"200\"}",
        "http_request_duration_seconds_bucket{method=\"POST\",route=\"/v1/gestures\",status=\"200\"",
        "expressgesture_queue_depth",
        "expressgesture_busy_workers",
        "expressgesture_workers",
        "expressgesture_queue_capacity",
    ] {
        assert!(metrics.contains(needle), "{needle} missing from\n{metrics}");
    }
}

#[tokio::test]
async fn readiness_fails_while_loading_and_while_draining() {
    use tower::ServiceExt;
    let args = ServeArgs::default();
    let state = AppState::new(Settings::from_args(&args).unwrap());
    let readyz = || {
        axum::http::Request::get("/readyz")
            .body(axum::body::Body::empty())
            .unwrap()
    };
    let loading = expressgesture::server::app(state.clone())
        .oneshot(readyz())
        .await
        .unwrap();
    assert_eq!(
        loading.status(),
        axum::http::StatusCode::SERVICE_UNAVAILABLE
    );
    assert_eq!(loading.headers()["retry-after"], "1");
    state.set_service(engine());
    let ready = expressgesture::server::app(state.clone())
        .oneshot(readyz())
        .await
        .unwrap();
    assert_eq!(ready.status(), axum::http::StatusCode::OK);
    state.begin_shutdown();
    let draining = expressgesture::server::app(state)
        .oneshot(readyz())
        .await
        .unwrap();
    assert_eq!(
        draining.status(),
        axum::http::StatusCode::SERVICE_UNAVAILABLE
    );
    let body = axum::body::to_bytes(draining.into_body(), 4096)
        .await
        .unwrap();
    let body: Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(body["error"]["code"], "not_ready");
}

// ---------------------------------------------------------------------------------------------
// Admission, deadline, shutdown

#[tokio::test]
async fn beyond_workers_plus_queue_the_answer_is_an_immediate_503_and_the_rest_complete() {
    let gate = Arc::new(Gate::default());
    let app = spawn_app(TestEngine::new(Behaviour::Gate(Arc::clone(&gate))), |a| {
        a.workers = Some(1);
        a.queue = Some(2);
    })
    .await;
    let wav = speech_like(1.0, 16000, 1);
    // One running, two queued: the pool is full.
    let held: Vec<_> = (0..3)
        .map(|_| {
            let request = app
                .client
                .post(app.url("/v1/gestures"))
                .header("content-type", "audio/wav")
                .body(wav.clone());
            tokio::spawn(request.send())
        })
        .collect();
    let start = Instant::now();
    while !(gate.entered.load(Ordering::SeqCst) == 1 && app.state.pool().queue_depth() == 2) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "requests never filled the pool"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let started = Instant::now();
    let refused = app.post_wav("", wav.clone()).await;
    assert!(
        started.elapsed() < Duration::from_secs(1),
        "503 must be immediate"
    );
    assert_eq!(refused.headers()["retry-after"], "1");
    assert_eq!(
        error_code(refused).await,
        (StatusCode::SERVICE_UNAVAILABLE, "overloaded".into())
    );
    // Admission comes before the body: a body that never arrives is refused just as fast.
    let refused = post_endless_body(&app, Duration::from_secs(2))
        .await
        .expect("503 without waiting for the body");
    assert_eq!(refused.status(), StatusCode::SERVICE_UNAVAILABLE);
    // Health stays green while saturated.
    assert_eq!(app.get("/healthz").await.status(), StatusCode::OK);
    gate.open();
    for request in held {
        assert_eq!(request.await.unwrap().unwrap().status(), StatusCode::OK);
    }
    assert_eq!(app.post_wav("", wav).await.status(), StatusCode::OK);
}

/// POSTs a WAV upload whose body never arrives; `None` if no response came within `wait`.
async fn post_endless_body(app: &TestApp, wait: Duration) -> Option<reqwest::Response> {
    let endless = futures_util::stream::pending::<Result<Vec<u8>, std::io::Error>>();
    let sent = app
        .client
        .post(app.url("/v1/gestures"))
        .header("content-type", "audio/wav")
        .body(reqwest::Body::wrap_stream(endless))
        .send();
    Some(tokio::time::timeout(wait, sent).await.ok()?.unwrap())
}

#[tokio::test]
async fn the_deadline_counts_queue_time_and_gives_504() {
    let app = spawn_app(
        TestEngine::new(Behaviour::Sleep(Duration::from_millis(1500))),
        |a| {
            a.workers = Some(1);
            a.deadline_s = 1.0;
        },
    )
    .await;
    let wav = speech_like(1.0, 16000, 1);
    let started = Instant::now();
    let (running, queued) = tokio::join!(app.post_wav("", wav.clone()), async {
        tokio::time::sleep(Duration::from_millis(100)).await;
        app.post_wav("", wav.clone()).await
    });
    assert!(
        started.elapsed() < Duration::from_millis(1400),
        "504 at the deadline, not later"
    );
    for response in [running, queued] {
        assert_eq!(
            error_code(response).await,
            (StatusCode::GATEWAY_TIMEOUT, "deadline_exceeded".into())
        );
    }
    // The upload counts too: a body that never finishes ends at the deadline.
    let slow = post_endless_body(&app, Duration::from_secs(5))
        .await
        .expect("504 at the deadline");
    assert_eq!(slow.status(), StatusCode::GATEWAY_TIMEOUT);
}

#[tokio::test]
async fn graceful_shutdown_finishes_in_flight_requests_then_stops() {
    let engine = TestEngine::new(Behaviour::Sleep(Duration::from_millis(700)));
    let app = spawn_app(engine.clone(), |_| {}).await;
    let request = app
        .client
        .post(app.url("/v1/gestures"))
        .header("content-type", "audio/wav")
        .body(speech_like(1.0, 16000, 1))
        .send();
    let in_flight = tokio::spawn(request);
    while engine.started.load(Ordering::SeqCst) == 0 {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let health_url = app.url("/healthz");
    app.state.begin_shutdown();
    let response = in_flight.await.unwrap().unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    let stopped = tokio::time::timeout(Duration::from_secs(5), app.server)
        .await
        .expect("server stops after the in-flight request");
    stopped.unwrap().unwrap();
    assert!(
        reqwest::Client::new()
            .get(&health_url)
            .send()
            .await
            .is_err(),
        "no new connections after shutdown"
    );
}

/// Runs the real `serve` path (`server::run`, signals included) when the test binary is
/// re-executed by `sigterm_stops_the_real_server_with_exit_0`, or by hand for external tools
/// (schemathesis, load generators):
/// `EXPRESSGESTURE_TEST_SERVE=1 EXPRESSGESTURE_ADDR=127.0.0.1:8099 cargo test --release --test
///  integration -- --ignored --exact http::serve_test_engine_until_sigterm --nocapture`.
#[test]
#[ignore = "a server for other processes; see its doc comment"]
fn serve_test_engine_until_sigterm() {
    if std::env::var_os("EXPRESSGESTURE_TEST_SERVE").is_none() {
        return;
    }
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        serve: ServeArgs,
    }
    use clap::Parser;
    let args = Cli::parse_from(["serve"]).serve;
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let result = runtime.block_on(expressgesture::server::run(args, |_| Ok(engine())));
    result.unwrap();
}

#[test]
fn sigterm_stops_the_real_server_with_exit_0() {
    let port = {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        listener.local_addr().unwrap().port()
    };
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "http::serve_test_engine_until_sigterm",
            "--nocapture",
        ])
        .env("EXPRESSGESTURE_TEST_SERVE", "1")
        .env("EXPRESSGESTURE_ADDR", format!("127.0.0.1:{port}"))
        .env("EXPRESSGESTURE_API_KEY", "not-in-the-log")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let url = format!("http://127.0.0.1:{port}/readyz");
    let start = Instant::now();
    while !expressgesture::server::probe_blocking(&url) {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "server never became ready"
        );
        if let Some(status) = child.try_wait().unwrap() {
            panic!("server exited early: {status}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(!expressgesture::server::probe_blocking(&format!(
        "http://127.0.0.1:{port}/nope"
    )));
    let kill = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "exit status {:?}\n{stderr}",
        output.status
    );
    assert!(stderr.contains("api_key=<redacted>"), "{stderr}");
    assert!(!stderr.contains("not-in-the-log"), "{stderr}");
    assert!(stderr.contains("stopped"), "{stderr}");
}

// ---------------------------------------------------------------------------------------------
// Auth, CORS, request ids, compression

#[tokio::test]
async fn bearer_auth_guards_the_api_but_not_the_operational_routes() {
    let app = spawn_app(engine(), |a| a.api_key = Some("k3y".into())).await;
    let bare = app.get("/v1/database").await;
    assert_eq!(bare.headers()["www-authenticate"], "Bearer");
    assert_eq!(
        error_code(bare).await,
        (StatusCode::UNAUTHORIZED, "unauthorized".into())
    );
    let wrong = app
        .client
        .get(app.url("/v1/model"))
        .bearer_auth("nope")
        .send()
        .await
        .unwrap();
    assert_eq!(wrong.status(), StatusCode::UNAUTHORIZED);
    let post = app.post_wav("", speech_like(1.0, 16000, 1)).await;
    assert_eq!(post.status(), StatusCode::UNAUTHORIZED);
    let right = app
        .client
        .get(app.url("/v1/model"))
        .bearer_auth("k3y")
        .send()
        .await
        .unwrap();
    assert_eq!(right.status(), StatusCode::OK);
    for open in ["/healthz", "/readyz", "/metrics", "/openapi.yaml"] {
        assert_eq!(app.get(open).await.status(), StatusCode::OK, "{open}");
    }
    // Without a key configured, no token is needed.
    let open = spawn_app(engine(), |_| {}).await;
    assert_eq!(open.get("/v1/model").await.status(), StatusCode::OK);
}

#[tokio::test]
async fn cors_preflight_allows_listed_origins_only() {
    let app = spawn_app(engine(), |a| {
        a.cors_origin = vec![
            "https://game.example".into(),
            "http://localhost:3000".into(),
        ];
        a.api_key = Some("k".into());
    })
    .await;
    let preflight = |origin: &'static str| {
        app.client
            .request(reqwest::Method::OPTIONS, app.url("/v1/gestures"))
            .header("origin", origin)
            .header("access-control-request-method", "POST")
            .header(
                "access-control-request-headers",
                "authorization, content-type",
            )
            .send()
    };
    let allowed = preflight("https://game.example").await.unwrap();
    assert!(allowed.status().is_success(), "{}", allowed.status());
    let headers = allowed.headers();
    assert_eq!(
        headers["access-control-allow-origin"],
        "https://game.example"
    );
    assert!(
        headers["access-control-allow-methods"]
            .to_str()
            .unwrap()
            .contains("POST")
    );
    assert!(
        headers["access-control-allow-headers"]
            .to_str()
            .unwrap()
            .contains("authorization")
    );
    let refused = preflight("https://evil.example").await.unwrap();
    assert!(
        refused
            .headers()
            .get("access-control-allow-origin")
            .is_none()
    );
    // Actual requests from an allowed origin expose the headers a browser client reads.
    let actual = app
        .client
        .get(app.url("/healthz"))
        .header("origin", "http://localhost:3000")
        .send()
        .await
        .unwrap();
    assert_eq!(
        actual.headers()["access-control-allow-origin"],
        "http://localhost:3000"
    );
    assert!(
        actual.headers()["access-control-expose-headers"]
            .to_str()
            .unwrap()
            .contains("x-request-id")
    );
}

#[tokio::test]
async fn request_ids_are_echoed_or_generated_on_every_response() {
    let app = spawn_app(engine(), |_| {}).await;
    let echoed = app
        .client
        .get(app.url("/v1/nothing"))
        .header("x-request-id", "client-chosen-42")
        .send()
        .await
        .unwrap();
    assert_eq!(echoed.headers()["x-request-id"], "client-chosen-42");
    let body: Value = echoed.json().await.unwrap();
    assert_eq!(body["error"]["request_id"], "client-chosen-42");
    for unusable in ["", "has space", &"x".repeat(129)] {
        let replaced = app
            .client
            .get(app.url("/healthz"))
            .header("x-request-id", unusable)
            .send()
            .await
            .unwrap();
        assert_eq!(
            replaced.headers()["x-request-id"].len(),
            36,
            "{unusable:?} replaced by a UUID"
        );
    }
    let a = app.get("/healthz").await;
    let b = app.get("/healthz").await;
    let (a, b) = (&a.headers()["x-request-id"], &b.headers()["x-request-id"]);
    assert_eq!(a.len(), 36, "a UUID");
    assert_ne!(a, b);
}

#[tokio::test]
async fn responses_are_compressed_when_accepted() {
    let app = spawn_app(engine(), |_| {}).await;
    // A client that does not decompress, to see the wire.
    let raw = reqwest::Client::builder()
        .no_gzip()
        .no_brotli()
        .build()
        .unwrap();
    for encoding in ["gzip", "br"] {
        let response = raw
            .get(app.url("/openapi.yaml"))
            .header("accept-encoding", encoding)
            .send()
            .await
            .unwrap();
        assert_eq!(response.headers()["content-encoding"], encoding);
        let wire = response.bytes().await.unwrap();
        assert!(wire.len() < expressgesture::server::routes::ops::OPENAPI_YAML.len() / 2);
    }
    let plain = raw.get(app.url("/openapi.yaml")).send().await.unwrap();
    assert!(plain.headers().get("content-encoding").is_none());
    // And the decompressing client gets the document back intact.
    let text = app
        .client
        .get(app.url("/openapi.yaml"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert_eq!(text, expressgesture::server::routes::ops::OPENAPI_YAML);
}

// ---------------------------------------------------------------------------------------------
// OpenAPI drift

fn openapi() -> Value {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml")).unwrap();
    serde_norway::from_str(&text).expect("openapi.yaml parses")
}

/// Follows a local `$ref` once.
fn resolve<'a>(doc: &'a Value, node: &'a Value) -> &'a Value {
    match node.get("$ref").and_then(Value::as_str) {
        Some(pointer) => doc
            .pointer(pointer.trim_start_matches('#'))
            .unwrap_or_else(|| panic!("dangling $ref {pointer}")),
        None => node,
    }
}

#[test]
fn openapi_documents_exactly_the_routes_and_their_statuses() {
    let doc = openapi();
    assert_eq!(doc["openapi"], "3.1.0");
    let paths = doc["paths"].as_object().unwrap();
    let mut documented = Vec::new();
    for (path, item) in paths {
        for (method, operation) in item.as_object().unwrap() {
            let mut statuses: Vec<u16> = operation["responses"]
                .as_object()
                .unwrap()
                .keys()
                .map(|s| s.parse().unwrap())
                .collect();
            statuses.sort_unstable();
            documented.push((method.to_uppercase(), path.clone(), statuses));
        }
    }
    documented.sort();
    let mut routed: Vec<(String, String, Vec<u16>)> = ROUTES
        .iter()
        .map(|r| {
            let mut s = r.statuses.to_vec();
            s.sort_unstable();
            // OpenAPI has no catch-all segment: axum's `{*file}` is documented as `{file}`.
            (r.method.to_string(), r.path.replace("{*", "{"), s)
        })
        .collect();
    routed.sort();
    assert_eq!(documented, routed);
    // Every documented response says which headers it carries, X-Request-Id included.
    for (path, item) in paths {
        for (method, operation) in item.as_object().unwrap() {
            for (status, response) in operation["responses"].as_object().unwrap() {
                let response = resolve(&doc, response);
                assert!(
                    response["headers"].get("X-Request-Id").is_some(),
                    "{method} {path} {status} lacks X-Request-Id"
                );
            }
        }
    }
}

#[test]
fn openapi_error_codes_are_the_servers() {
    let doc = openapi();
    let mut documented: Vec<&str> = doc
        .pointer("/components/schemas/Error/properties/error/properties/code/enum")
        .unwrap()
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let mut served: Vec<&str> = expressgesture::server::error::CODES
        .iter()
        .map(|(_, c)| *c)
        .collect();
    documented.sort_unstable();
    served.sort_unstable();
    served.dedup();
    assert_eq!(documented, served);
}

#[test]
fn openapi_names_the_joint_parameters_of_post_rigs_as_the_joint_map_does() {
    let doc = openapi();
    let names: Vec<String> = doc["paths"]["/v1/rigs"]["post"]["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| resolve(&doc, p))
        .filter(|p| p["in"] == "query")
        .map(|p| p["name"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(names, expressgesture::motion::JointMap::NAME_KEYS);
}

#[test]
fn openapi_query_parameters_match_the_parser_and_the_engines_ranges() {
    let doc = openapi();
    let operation = &doc["paths"]["/v1/gestures"]["post"];
    let params: Vec<&Value> = operation["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| resolve(&doc, p))
        .filter(|p| p["in"] == "query")
        .collect();
    let names: Vec<&str> = params.iter().map(|p| p["name"].as_str().unwrap()).collect();
    // The table of tuning parameters (and `format`): names, order, ranges and defaults.
    let parsed: Vec<&str> = GENERATE_PARAMS.iter().map(|p| p.name).collect();
    assert_eq!(names, parsed, "same parameters, same order");
    for (doc_param, param) in params.iter().zip(GENERATE_PARAMS.iter()) {
        let schema = &doc_param["schema"];
        let name = param.name;
        match param.kind {
            Kind::Number {
                min, max, default, ..
            } => {
                assert_eq!(schema["type"], "number", "{name}");
                assert_eq!(schema["minimum"].as_f64(), Some(min), "{name}");
                assert_eq!(schema["maximum"].as_f64(), max, "{name}");
                assert_eq!(schema["default"].as_f64(), default, "{name}");
                // The engine's own validation agrees with the documented range.
                let accepts = |v: f64| {
                    expressgesture::server::negotiate::generate_request(
                        Some(&format!("{name}={v}")),
                        600.0,
                    )
                    .is_ok()
                };
                assert!(accepts(min), "{name}={min} refused");
                assert!(!accepts(min - 1e-9), "{name} below {min} accepted");
                if let Some(max) = max {
                    assert!(accepts(max), "{name}={max} refused");
                    assert!(!accepts(max + 1e-9), "{name} above {max} accepted");
                }
            }
            Kind::U64 => {
                assert_eq!(schema["type"], "integer");
                assert_eq!(schema["minimum"], 0);
                assert_eq!(schema["maximum"].as_u64(), Some(u64::MAX));
                assert!(schema.get("default").is_none(), "{name}");
            }
            Kind::Bool => {
                assert_eq!(schema["type"], "boolean");
                assert_eq!(schema["default"], false, "{name}");
            }
            Kind::Enum { words, default } => {
                let listed: Vec<&str> = schema["enum"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_str().unwrap())
                    .collect();
                assert_eq!(listed, words, "{name}");
                assert_eq!(schema["default"], default, "{name}");
            }
            Kind::Text => {
                assert_eq!(schema["type"], "string");
                assert_eq!(schema["minLength"], 1);
            }
        }
    }
    // Every setting of the engine's request is reachable from the query.
    let GenerateRequest {
        peak_prominence: _,
        peak_min_distance_s: _,
        match_mode: _,
        speaker: _,
        labels: _,
        scale,
        no_repeat: _,
        fps: _,
        seed: _,
        max_audio_s: _, // a server limit (--max-audio-s), not a query parameter
    } = GenerateRequest::default();
    assert_eq!(scale.len(), 5);
    for name in [
        "peak_prominence",
        "peak_min_distance_s",
        "match_mode",
        "speaker",
        "labels",
        "no_repeat",
        "fps",
        "seed",
    ]
    .into_iter()
    .chain(expressgesture::pipeline::SCALE_NAMES)
    {
        assert!(parsed.contains(&name), "{name} not a query parameter");
    }
    // Raw body types documented = accepted.
    let mut body: Vec<&str> = operation["requestBody"]["content"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    body.sort_unstable();
    let mut accepted: Vec<&str> = expressgesture::server::negotiate::RAW_AUDIO_TYPES.to_vec();
    accepted.push("multipart/form-data");
    accepted.sort_unstable();
    assert_eq!(body, accepted);
}

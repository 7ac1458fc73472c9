//! The HTTP service on the real engine (the shipped database and prior model), over a real socket:
//! a recording of speech answers the same Schedule, BVH and GLB bytes as the engine gives for it
//! (the BVH also as the command line), the GLB passes the Khronos validator, and the engine's own
//! refusals reach the client as their documented statuses. The rest of the HTTP contract is `http.rs`, on its controllable test engine.

use std::sync::Arc;

use expressgesture::motion::bvh;
use expressgesture::pipeline::{AnimationFormat, GenerateRequest, GestureService};
use reqwest::StatusCode;
use serde_json::Value;

use crate::helpers::{assert_gltf_valid, error_code, example_wav, real_engine, run_cli, spawn_app};

#[tokio::test]
async fn a_real_recording_answers_the_engines_schedule_bvh_and_glb() {
    let engine = Arc::new(real_engine());
    let wav = std::fs::read(example_wav()).unwrap();
    let generate = |format| {
        engine
            .generate(&wav, &GenerateRequest::default(), Some(format))
            .unwrap()
    };
    let (expected, expected_glb) = (
        generate(AnimationFormat::Bvh),
        generate(AnimationFormat::Glb),
    );
    let app = spawn_app(engine, |_| {}).await;

    let response = app.post_wav("", wav.clone()).await;
    assert_eq!(response.status(), StatusCode::OK);
    assert_eq!(response.headers()["content-type"], "application/json");
    let schedule: Value = response.json().await.unwrap();
    assert_eq!(schedule, serde_json::to_value(&expected.schedule).unwrap());
    assert_eq!(schedule["schema"], "expressgesture.schedule/2");
    let gestures = schedule["gestures"].as_array().unwrap();
    assert!(gestures.len() >= 2, "{} gestures", gestures.len());
    assert!(gestures.iter().all(|g| g["match"]["gesture_id"].is_u64()));

    // The GLB: the engine's bytes, and the Khronos validator finds no error in them.
    let response = app.post_wav("?format=glb", wav.clone()).await;
    assert_eq!(response.status(), StatusCode::OK);
    assert_eq!(response.headers()["content-type"], "model/gltf-binary");
    let glb = response.bytes().await.unwrap();
    assert_eq!(Some(&glb[..]), expected_glb.animation.as_deref());
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("answer.glb"), &glb).unwrap();
    assert_gltf_valid(&dir.path().join("answer.glb"));

    let response = app.post_wav("?format=bvh", wav).await;
    assert_eq!(response.status(), StatusCode::OK);
    assert_eq!(response.headers()["content-type"], "application/x-bvh");
    let text = response.text().await.unwrap();
    assert_eq!(Some(text.as_bytes()), expected.animation.as_deref());
    let motion = bvh::parse(text.as_bytes()).expect("the answer is a BVH file");
    let fps = schedule["fps"].as_f64().unwrap();
    let duration_s = schedule["audio"]["duration_s"].as_f64().unwrap();
    assert!(
        (motion.frames() as f64 - duration_s * fps).abs() <= 1.0,
        "{} frames for {duration_s} s at {fps} fps",
        motion.frames()
    );

    // The command line runs the same code path: the same bytes.
    let cli = run_cli(&["generate", example_wav().to_str().unwrap()]);
    assert!(
        cli.status.success(),
        "{}",
        String::from_utf8_lossy(&cli.stderr)
    );
    assert_eq!(String::from_utf8(cli.stdout).unwrap(), text);
}

#[tokio::test]
async fn the_real_engines_refusals_take_their_documented_statuses() {
    let app = spawn_app(Arc::new(real_engine()), |_| {}).await;
    let wav = std::fs::read(example_wav()).unwrap();

    let unknown_speaker = app.post_wav("?speaker=nobody", wav.clone()).await;
    assert_eq!(
        error_code(unknown_speaker).await,
        (StatusCode::BAD_REQUEST, "unknown_speaker".into())
    );
    let not_audio = app.post_wav("", b"RIFF but not really".to_vec()).await;
    assert_eq!(
        error_code(not_audio).await,
        (
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported_audio".into()
        )
    );
    // The service is still whole afterwards.
    assert_eq!(app.post_wav("", wav).await.status(), StatusCode::OK);
}

#[tokio::test]
async fn the_metadata_routes_describe_the_shipped_database_and_model() {
    let engine = Arc::new(real_engine());
    let (database, model) = (engine.database_json(), engine.model_json());
    let app = spawn_app(engine, |_| {}).await;

    let served: Value = app.get("/v1/database").await.json().await.unwrap();
    assert_eq!(served, database);
    let served: Value = app.get("/v1/model").await.json().await.unwrap();
    assert_eq!(served, model);
    assert_eq!(served["kind"], "prior");
    let gesture = app.get("/v1/database/gestures/0?format=bvh").await;
    assert_eq!(gesture.status(), StatusCode::OK);
    bvh::parse(gesture.text().await.unwrap().as_bytes()).expect("a stroke's motion is BVH");
}

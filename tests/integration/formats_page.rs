//! First contact on the real engine (the built-in database and model): every audio format gives
//! the WAV's gestures, over the CLI's code path and over HTTP; the page at `/` and its files;
//! and the page in a real browser (Debian's chromium, driven by Playwright for Python).
//!
//! Fixtures: `tests/fixtures/audio/` (see its README.md), all made from
//! `examples/speech_lj001-0001.wav`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use expressgesture::builtin::Source;
use expressgesture::pipeline::{AnimationFormat, Engine, GenerateRequest, GestureService};
use serde_json::Value;

use crate::helpers::{TestApp, example_wav, repo, spawn_app};

fn fixture(name: &str) -> PathBuf {
    crate::helpers::fixture("audio", name)
}

fn engine() -> Arc<dyn GestureService> {
    Arc::new(Engine::load(Source::BuiltIn, Source::BuiltIn).expect("the built-in defaults load"))
}

/// Gesture count and BVH frame count of one generation.
fn gestures_and_frames(service: &dyn GestureService, audio: &[u8]) -> (usize, usize) {
    let generated = service
        .generate(
            audio,
            &GenerateRequest::default(),
            Some(AnimationFormat::Bvh),
        )
        .unwrap_or_else(|e| panic!("generation failed: {e}"));
    let bvh = String::from_utf8(generated.animation.unwrap()).unwrap();
    let frames = bvh
        .lines()
        .find_map(|l| l.strip_prefix("Frames:"))
        .and_then(|n| n.trim().parse().ok())
        .expect("a Frames: line");
    (generated.schedule.gestures.len(), frames)
}

#[test]
fn every_format_of_the_recording_gives_the_wavs_gestures() {
    let service = engine();
    let wav = std::fs::read(example_wav()).unwrap();
    let (gestures, frames) = gestures_and_frames(service.as_ref(), &wav);
    assert!(gestures >= 3, "{gestures} gestures in 9.7 s of speech");
    for name in ["lj001-0001.flac", "lj001-0001.mp3", "lj001-0001.ogg"] {
        let bytes = std::fs::read(fixture(name)).unwrap();
        let (g, f) = gestures_and_frames(service.as_ref(), &bytes);
        println!("{name}: {g} gestures, {f} frames (WAV: {gestures}, {frames})");
        assert!(
            g.abs_diff(gestures) <= 1,
            "{name}: {g} gestures, WAV {gestures}"
        );
        assert!(f.abs_diff(frames) <= 2, "{name}: {f} frames, WAV {frames}");
    }
}

// ---------------------------------------------------------------------------------------------
// Over HTTP

/// The service on the built-in defaults, on a random port.
async fn start(configure: impl FnOnce(&mut expressgesture::server::ServeArgs)) -> TestApp {
    spawn_app(engine(), configure).await
}

async fn stop(app: TestApp) {
    app.state.begin_shutdown();
    app.server.await.unwrap().unwrap();
}

async fn post_audio(base: &str, content_type: &str, body: Vec<u8>) -> (u16, Value) {
    let response = reqwest::Client::new()
        .post(format!("{base}/v1/gestures"))
        .header("content-type", content_type)
        .body(body)
        .send()
        .await
        .unwrap();
    let status = response.status().as_u16();
    (status, response.json().await.unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_audio_type_is_a_200_and_the_bytes_decide_the_format() {
    let server = start(|_| {}).await;
    let cases = [
        (example_wav(), "audio/wav"),
        (fixture("lj001-0001.mp3"), "audio/mpeg"),
        (fixture("lj001-0001.flac"), "audio/flac"),
        (fixture("lj001-0001.ogg"), "audio/ogg"),
        (fixture("lj001-0001.mp3"), "application/octet-stream"),
        // A Content-Type that disagrees with the content: the content decides.
        (fixture("lj001-0001.ogg"), "audio/mpeg"),
    ];
    for (path, content_type) in cases {
        let (status, body) =
            post_audio(&server.base, content_type, std::fs::read(&path).unwrap()).await;
        assert_eq!(status, 200, "{} as {content_type}: {body}", path.display());
        assert!(body["gestures"].as_array().unwrap().len() >= 3, "{body}");
    }

    let opus = std::fs::read(fixture("lj001-0001-1s.opus")).unwrap();
    let (status, body) = post_audio(&server.base, "audio/ogg", opus).await;
    assert_eq!(status, 415, "{body}");
    assert_eq!(body["error"]["code"], "unsupported_audio");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(message.contains("Ogg Opus is not supported"), "{message}");

    let mut mp3 = std::fs::read(fixture("lj001-0001.mp3")).unwrap();
    mp3.truncate(mp3.len() / 2);
    let (status, body) = post_audio(&server.base, "audio/mpeg", mp3).await;
    assert_eq!(status, 415, "{body}");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(message.contains("MP3 stream truncated at"), "{message}");

    let (status, body) = post_audio(&server.base, "audio/mpeg", b"<html>hi</html>".to_vec()).await;
    assert_eq!(status, 415, "{body}");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(message.contains("not a supported audio file"), "{message}");
    stop(server).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_and_its_files_are_served_without_the_token() {
    let server = start(|args| args.api_key = Some("page-test-key".into())).await;
    let client = reqwest::Client::new();
    let get = |path: &str| client.get(format!("{}{path}", server.base)).send();

    let page = get("/").await.unwrap();
    assert_eq!(page.status(), 200);
    assert!(
        page.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/html")
    );
    let html = page.text().await.unwrap();
    assert_eq!(
        html.matches("type=\"file\"").count(),
        1,
        "exactly one file input"
    );
    assert!(
        !html.contains("https://"),
        "the page loads nothing from elsewhere"
    );

    for file in [
        "/web/app.js",
        "/web/vendor/three/build/three.module.js",
        "/web/vendor/three/examples/jsm/loaders/BVHLoader.js",
        "/web/vendor/three/LICENSE",
    ] {
        let response = get(file).await.unwrap();
        assert_eq!(response.status(), 200, "{file}");
    }
    let missing = get("/web/nothing.js").await.unwrap();
    assert_eq!(missing.status(), 404);
    let query = get("/?x=1").await.unwrap();
    assert_eq!(query.status(), 400);
    // The API itself still needs the token.
    let api = get("/v1/model").await.unwrap();
    assert_eq!(api.status(), 401);
    stop(server).await;
}

// ---------------------------------------------------------------------------------------------
// In a real browser

/// The Python with Playwright that `.ci/run` installs (or `EXPRESSGESTURE_BROWSER_PYTHON`).
fn browser_python() -> Option<PathBuf> {
    let python = std::env::var_os("EXPRESSGESTURE_BROWSER_PYTHON")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME").map(|home| {
                PathBuf::from(home).join(".cache/expressgesture/browser-venv/bin/python")
            })
        })?;
    (python.exists() && Path::new("/usr/bin/chromium").exists()).then_some(python)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_in_headless_chromium_animates_the_recording() {
    let Some(python) = browser_python() else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set but chromium or the Playwright venv is missing (.ci/run installs them)"
        );
        println!("skipped: /usr/bin/chromium or the Playwright venv is not installed");
        return;
    };
    let token = "browser-test-key";
    let server = start(|args| {
        args.api_key = Some(token.into());
        args.cors_origin = vec!["http://localhost:3000".into()];
    })
    .await;
    let screenshot = Path::new(env!("CARGO_TARGET_TMPDIR")).join("page.png");
    let script = repo("tests/browser/page_check.py");
    let args = [
        script.into_os_string(),
        format!("{}/", server.base).into(),
        example_wav().into_os_string(),
        screenshot.clone().into_os_string(),
        token.into(),
    ];
    let output = tokio::task::spawn_blocking(move || {
        std::process::Command::new(python)
            .args(args)
            .output()
            .expect("python runs")
    })
    .await
    .unwrap();
    println!("{}", String::from_utf8_lossy(&output.stdout));
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(screenshot.exists());
    stop(server).await;
}

//! What the test modules share: paths into the repository, its fixtures and the optional shared
//! data, decoding, the binary, the real engine, and the HTTP harness (`spawn_app`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

use expressgesture::audio::{Clip, DecodeLimits, decode_file};
use expressgesture::pipeline::{Engine, GestureService};
use expressgesture::server::{AppState, Application, ServeArgs, Settings};
use reqwest::StatusCode;
use serde_json::Value;

// ---------------------------------------------------------------------------------------------
// Files

/// A path inside the repository.
pub fn repo(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// A committed fixture: `tests/fixtures/<folder>/<name>` (each folder's README names its sources).
pub fn fixture(folder: &str, name: &str) -> PathBuf {
    repo("tests/fixtures").join(folder).join(name)
}

/// A path under `../shared`, when that tree is present; tests that sweep it print `skipped: …`
/// and pass without it.
/// `EXPRESSGESTURE_SHARED_DIR` names another place for it (a worktree's `../shared` is not the
/// repository's).
pub fn shared(relative: &str) -> Option<PathBuf> {
    let root = std::env::var_os("EXPRESSGESTURE_SHARED_DIR")
        .map_or_else(|| repo("../shared"), PathBuf::from);
    let path = root.join(relative);
    path.exists().then_some(path)
}

/// The public-domain speech sample the README's run command uses.
pub fn example_wav() -> PathBuf {
    repo("examples/speech_lj001-0001.wav")
}

/// `path` decoded with the default limits; panics naming the file.
pub fn decode(path: &Path) -> Clip {
    decode_file(path, &DecodeLimits::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

// ---------------------------------------------------------------------------------------------
// The binary

pub fn binary() -> Command {
    Command::new(env!("CARGO_BIN_EXE_expressgesture"))
}

/// Runs the binary with `args` and waits for it.
pub fn run_cli(args: &[&str]) -> Output {
    binary().args(args).output().expect("the binary runs")
}

/// Runs the binary with `args`, failing the test with its stderr unless it exits 0.
pub fn run_cli_ok(args: &[&str]) -> Output {
    let output = run_cli(args);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// The last line on stderr: where the CLI puts its one-line `error: …`.
pub fn stderr_last_line(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr)
        .lines()
        .last()
        .unwrap_or_default()
        .to_owned()
}

// ---------------------------------------------------------------------------------------------
// External checkers

/// Whether an external checker can run here. Without it a test is skipped locally (it prints
/// `skipped: …`), but under CI (the environment variable `CI` set, as `.ci/run` does) a missing
/// checker is a failure.
pub fn checker_available(what: &str, available: bool, install: &str) -> bool {
    if available {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "CI is set but {what} is missing: {install}"
    );
    eprintln!("skipped: {what} is not installed ({install})");
    false
}

/// The Khronos glTF-Validator's report (JSON) on the file at `path`, after asserting that it
/// found no errors; `None` when node or the validator is missing (see [`checker_available`]).
pub fn assert_gltf_valid(path: &Path) -> Option<Value> {
    let node = Command::new("node")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    let validator = repo(".ci/node_modules/gltf-validator").is_dir();
    if !checker_available(
        "the Khronos glTF-Validator (node + .ci/node_modules/gltf-validator)",
        node && validator,
        "`npm ci --prefix .ci`, as .ci/run does",
    ) {
        return None;
    }
    let output = Command::new("node")
        .arg(repo(".ci/validate-gltf.mjs"))
        .arg(path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&output.stdout);
    let report: Value = serde_json::from_str(&text).unwrap_or_else(|e| {
        panic!(
            "the validator's report ({e}): {text}{}",
            String::from_utf8_lossy(&output.stderr)
        )
    });
    assert_eq!(report["issues"]["numErrors"], 0, "{text}");
    eprintln!(
        "glTF-Validator on {}: {} errors, {} warnings, {} infos",
        path.display(),
        report["issues"]["numErrors"],
        report["issues"]["numWarnings"],
        report["issues"]["numInfos"]
    );
    Some(report)
}

// ---------------------------------------------------------------------------------------------
// The real engine

/// The engine on the shipped database and model, as `generate` and `serve` load it by default.
pub fn real_engine() -> Engine<expressgesture::db::TableBytes> {
    Engine::load(repo("db/default.egdb"), repo("models/prior.json"))
        .expect("the shipped database and model load")
}

// ---------------------------------------------------------------------------------------------
// HTTP over a real socket

pub struct TestApp {
    pub base: String,
    pub state: AppState,
    pub client: reqwest::Client,
    pub server: tokio::task::JoinHandle<std::io::Result<()>>,
}

/// Starts the service on a random port with `service` and the settings `configure` leaves.
pub async fn spawn_app(
    service: Arc<dyn GestureService>,
    configure: impl FnOnce(&mut ServeArgs),
) -> TestApp {
    let mut args = ServeArgs {
        // A random free port, so tests run in parallel.
        addr: "127.0.0.1:0".parse().unwrap(),
        workers: Some(2),
        ..ServeArgs::default()
    };
    configure(&mut args);
    let settings = Settings::from_args(&args).expect("test settings");
    let app = Application::build(AppState::with_service(settings, service))
        .await
        .expect("bind");
    let base = format!("http://{}", app.local_addr().unwrap());
    let state = app.state().clone();
    let server = tokio::spawn(app.run_until_stopped());
    TestApp {
        base,
        state,
        client: reqwest::Client::new(),
        server,
    }
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.client.get(self.url(path)).send().await.unwrap()
    }

    pub async fn post_wav(&self, query: &str, wav: Vec<u8>) -> reqwest::Response {
        self.client
            .post(self.url(&format!("/v1/gestures{query}")))
            .header("content-type", "audio/wav")
            .body(wav)
            .send()
            .await
            .unwrap()
    }
}

/// The error envelope's code, checking its shape and that it carries the response's request id.
pub async fn error_code(response: reqwest::Response) -> (StatusCode, String) {
    let status = response.status();
    let header_id = response
        .headers()
        .get("x-request-id")
        .expect("x-request-id on every response")
        .to_str()
        .unwrap()
        .to_owned();
    assert_eq!(
        response.headers()["content-type"],
        "application/json",
        "error content type"
    );
    let body: Value = response.json().await.unwrap();
    let error = &body["error"];
    assert_eq!(error["request_id"], header_id.as_str(), "{body}");
    assert!(
        error["message"].as_str().is_some_and(|m| !m.is_empty()),
        "{body}"
    );
    let code = error["code"].as_str().unwrap().to_owned();
    assert!(
        expressgesture::server::error::CODES.contains(&(status.as_u16(), code.as_str())),
        "{status} {code} not a listed pair"
    );
    (status, code)
}

/// A character the role code was not tuned on, as a GLB: the standard rig renamed to Unity
/// Humanoid bone names (`Chest`, `UpperChest`, `LeftUpperArm`, `LeftLowerArm`, `LeftUpperLeg`,
/// `LeftToes` …) with a `mixamorig:`-style namespace (`unity:`), its arms lowered 45° into an
/// A-pose, scaled to 90 %, written by `motion::glb` (metres, the rest pose as bind pose).
pub fn unity_apose_glb() -> Vec<u8> {
    use expressgesture::motion::{BodySpace, Motion, Skeleton, Unit, UpAxis, retarget, rig};
    use glam::{DQuat, DVec3};
    let standard = rig::standard_rig();
    let rename = |name: &str| {
        let unity = [
            ("Spine1", "Chest"),
            ("Spine2", "UpperChest"),
            ("LeftArm", "LeftUpperArm"),
            ("RightArm", "RightUpperArm"),
            ("LeftForeArm", "LeftLowerArm"),
            ("RightForeArm", "RightLowerArm"),
            ("LeftUpLeg", "LeftUpperLeg"),
            ("RightUpLeg", "RightUpperLeg"),
            ("LeftLeg", "LeftLowerLeg"),
            ("RightLeg", "RightLowerLeg"),
            ("LeftToeBase", "LeftToes"),
            ("RightToeBase", "RightToes"),
        ];
        let base = unity
            .iter()
            .find(|(from, _)| *from == name)
            .map_or(name, |(_, to)| to);
        format!("unity:{base}")
    };
    let arms = [
        (standard.find("LeftArm").unwrap(), -45f64),
        (standard.find("RightArm").unwrap(), 45f64),
    ];
    let joints = standard
        .joints()
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let mut j = j.clone();
            if !j.end_site {
                j.name = rename(&j.name);
            }
            let mut offset = DVec3::from_array(j.offset) * 0.9;
            for (arm, deg) in arms {
                if standard.is_descendant(i, arm) {
                    offset = DQuat::from_rotation_z(deg.to_radians()) * offset;
                }
            }
            j.offset = offset.to_array();
            j
        })
        .collect();
    let skeleton = Skeleton::new(joints).unwrap();
    let pose = retarget::bind_pose(&skeleton);
    let motion = Motion::new(skeleton, 1.0 / 30.0, pose).unwrap();
    let space = BodySpace {
        unit: Unit::Cm,
        unit_detected: false,
        up: UpAxis::Y,
    };
    expressgesture::motion::glb::write(&motion, &space, &serde_json::json!({})).unwrap()
}

/// The standard rig with its arm joints renamed to what no naming convention knows (the
/// wrists `Gripper_A` and `Gripper_B`): a character that needs a joint map.
pub fn robot_rig() -> Vec<u8> {
    let text = std::fs::read_to_string(repo("db/rig.bvh")).unwrap();
    let mut text = text;
    for (from, to) in [
        ("LeftShoulder", "Clav_A"),
        ("RightShoulder", "Clav_B"),
        ("LeftArm", "Link1_A"),
        ("RightArm", "Link1_B"),
        ("LeftForeArm", "Link2_A"),
        ("RightForeArm", "Link2_B"),
        ("LeftHand\n", "Gripper_A\n"),
        ("RightHand\n", "Gripper_B\n"),
    ] {
        text = text.replace(&format!("JOINT {from}"), &format!("JOINT {to}"));
    }
    text.into_bytes()
}

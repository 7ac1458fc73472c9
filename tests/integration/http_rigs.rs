//! `POST /v1/rigs` and `rig=ID` on `POST /v1/gestures` (`docs/architecture.md` §4): a stored
//! character by content id, BVH on its skeleton, and a specific 4xx for every bad upload.

use expressgesture::digest::{sha256, sha256_id, sha256_id_of_parts};
use expressgesture::motion::bvh;
use reqwest::StatusCode;
use serde_json::Value;

use crate::helpers::{TestApp, error_code, fixture, robot_rig, spawn_app, unity_apose_glb};
use crate::http::{engine, speech_like};

async fn upload(app: &TestApp, body: Vec<u8>) -> reqwest::Response {
    upload_with(app, "", body).await
}

/// `POST /v1/rigs` with a query string (`?left_wrist=…`, or empty).
async fn upload_with(app: &TestApp, query: &str, body: Vec<u8>) -> reqwest::Response {
    app.client
        .post(app.url(&format!("/v1/rigs{query}")))
        .header("content-type", "application/octet-stream")
        .body(body)
        .send()
        .await
        .unwrap()
}

/// The BVH answer for `seconds` of speech on the stored character `id`.
async fn animate_on(app: &TestApp, id: &str, seconds: f64) -> expressgesture::motion::Motion {
    let animation = app
        .post_wav(
            &format!("?rig={id}&format=bvh"),
            speech_like(seconds, 16_000, 1),
        )
        .await;
    assert_eq!(animation.status(), StatusCode::OK);
    bvh::parse(&animation.bytes().await.unwrap()).unwrap()
}

fn cmu() -> Vec<u8> {
    std::fs::read(fixture("motion", "cmu_daz_apose.bvh")).unwrap()
}

#[tokio::test]
async fn a_stored_bvh_rig_animates_on_its_own_skeleton() {
    let app = spawn_app(engine(), |_| {}).await;
    let bytes = cmu();
    let stored = upload(&app, bytes.clone()).await;
    assert_eq!(stored.status(), StatusCode::CREATED);
    assert_eq!(stored.headers()["content-type"], "application/json");
    let answer: Value = stored.json().await.unwrap();
    let id = answer["id"].as_str().unwrap().to_owned();
    assert_eq!(id, sha256_id(&bytes), "the id is the content hash");
    assert_eq!(answer["format"], "bvh");
    // CMU's lCollar is the clavicle and lShoulder the upper arm.
    assert_eq!(answer["roles"]["left_clavicle"], "lCollar");
    assert_eq!(answer["roles"]["left_shoulder"], "lShoulder");
    assert_eq!(answer["roles"]["head"], "head");
    // The same bytes again: the same id.
    let again: Value = upload(&app, bytes.clone()).await.json().await.unwrap();
    assert_eq!(again["id"], id.as_str());

    let animation = app
        .post_wav(
            &format!("?rig={id}&format=bvh"),
            speech_like(3.0, 16_000, 1),
        )
        .await;
    assert_eq!(animation.status(), StatusCode::OK);
    assert_eq!(animation.headers()["content-type"], "application/x-bvh");
    let on_rig = bvh::parse(&animation.bytes().await.unwrap()).unwrap();
    let rig = bvh::parse(&bytes).unwrap();
    assert_eq!(on_rig.skeleton(), rig.skeleton());
    assert!(on_rig.frames() > 80);
    // The Schedule is the same with or without a rig.
    let json = app
        .post_wav(&format!("?rig={id}"), speech_like(3.0, 16_000, 1))
        .await;
    assert_eq!(json.status(), StatusCode::OK);
    assert_eq!(json.headers()["content-type"], "application/json");
}

#[tokio::test]
async fn a_glb_rig_is_stored_with_its_joint_names() {
    let app = spawn_app(engine(), |_| {}).await;
    let stored = upload(&app, unity_apose_glb()).await;
    assert_eq!(stored.status(), StatusCode::CREATED);
    let answer: Value = stored.json().await.unwrap();
    assert_eq!(answer["format"], "glb");
    assert_eq!(answer["joints"], 52);
    assert_eq!(answer["roles"]["left_shoulder"], "unity:LeftUpperArm");
    assert_eq!(answer["roles"]["right_ankle"], "unity:RightFoot");
    let id = answer["id"].as_str().unwrap();
    let on_rig = animate_on(&app, id, 2.0).await;
    assert_eq!(on_rig.skeleton().joints()[0].name, "unity:Hips");
    assert_eq!(on_rig.skeleton().joint_count(), 52);
}

#[tokio::test]
async fn joints_no_convention_finds_are_named_in_the_query() {
    let app = spawn_app(engine(), |_| {}).await;
    let bytes = robot_rig();
    let post = |query: &'static str| upload_with(&app, query, bytes.clone());
    // Unnamed, the wrists are not found, and the message says how to name them here.
    let refused = post("").await;
    assert_eq!(refused.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let body: Value = refused.json().await.unwrap();
    let message = body["error"]["message"].as_str().unwrap();
    assert!(
        message.contains("name it with the query parameter left_wrist=JointName"),
        "{message}"
    );

    // Named (in any order), the rest follows from the structure.
    let stored = post("?right_wrist=Gripper_B&left_wrist=Gripper_A").await;
    assert_eq!(stored.status(), StatusCode::CREATED);
    let answer: Value = stored.json().await.unwrap();
    assert_eq!(answer["roles"]["left_wrist"], "Gripper_A");
    assert_eq!(answer["roles"]["right_elbow"], "Link2_B");
    let id = answer["id"].as_str().unwrap().to_owned();
    // The id covers the names: the bytes' digest, then a line per named role in the keys' order.
    assert_eq!(
        id,
        sha256_id_of_parts(&[
            &sha256(&bytes),
            b"\nleft_wrist=Gripper_A\nright_wrist=Gripper_B"
        ])
    );
    assert_ne!(id, sha256_id(&bytes));
    let on_rig = animate_on(&app, &id, 2.0).await;
    assert_eq!(on_rig.skeleton(), bvh::parse(&bytes).unwrap().skeleton());

    // A name the skeleton lacks, an empty name and an unknown role are refused, each saying so.
    let missing = post("?left_wrist=NoSuchJoint&right_wrist=Gripper_B").await;
    assert_eq!(missing.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let body: Value = missing.json().await.unwrap();
    let message = body["error"]["message"].as_str().unwrap();
    assert!(message.contains("NoSuchJoint"), "{message}");
    for query in [
        "?left_wrist=",
        "?left_wrist=A%0Aright_wrist%3DB",
        "?left_hand=Gripper_A",
    ] {
        let (status, code) = error_code(post(query).await).await;
        assert_eq!(
            (status, code.as_str()),
            (StatusCode::BAD_REQUEST, "invalid_parameter"),
            "{query}"
        );
    }
}

#[tokio::test]
async fn bad_uploads_get_specific_codes() {
    let app = spawn_app(engine(), |a| a.max_rig_mib = 1).await;
    let (status, code) = error_code(upload(&app, b"\x00\x01 not a skeleton".to_vec()).await).await;
    assert_eq!(
        (status, code.as_str()),
        (StatusCode::BAD_REQUEST, "invalid_rig")
    );
    let mut glb = unity_apose_glb();
    glb.truncate(glb.len() / 2);
    let (status, code) = error_code(upload(&app, glb).await).await;
    assert_eq!(
        (status, code.as_str()),
        (StatusCode::BAD_REQUEST, "invalid_rig")
    );
    let snake = b"HIERARCHY\nROOT Head\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nJOINT Tail\n{\nOFFSET 0 0 -10\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 0 -5\n}\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0 0 0 0 0 0 0\n";
    let refused = upload(&app, snake.to_vec()).await;
    assert_eq!(refused.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let body: Value = refused.json().await.unwrap();
    assert_eq!(body["error"]["code"], "not_humanoid");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(message.contains("left wrist"), "{message}");
    let (status, code) = error_code(upload(&app, vec![b' '; 2 << 20]).await).await;
    assert_eq!(
        (status, code.as_str()),
        (StatusCode::PAYLOAD_TOO_LARGE, "body_too_large")
    );
    let (status, code) = error_code(upload(&app, Vec::new()).await).await;
    assert_eq!(
        (status, code.as_str()),
        (StatusCode::BAD_REQUEST, "empty_body")
    );
}

#[tokio::test]
async fn unknown_or_evicted_rigs_and_glb_with_a_rig_are_refused() {
    let app = spawn_app(engine(), |a| a.max_rigs = 1).await;
    let wav = || speech_like(1.0, 16_000, 1);
    let (status, code) = error_code(app.post_wav("?rig=sha256:00&format=bvh", wav()).await).await;
    assert_eq!(
        (status, code.as_str()),
        (StatusCode::NOT_FOUND, "unknown_rig")
    );
    let first: Value = upload(&app, cmu()).await.json().await.unwrap();
    let first = first["id"].as_str().unwrap().to_owned();
    let (status, code) = error_code(
        app.post_wav(&format!("?rig={first}&format=glb"), wav())
            .await,
    )
    .await;
    assert_eq!(
        (status, code.as_str()),
        (StatusCode::BAD_REQUEST, "invalid_parameter")
    );
    // A store of one: the next upload evicts the first.
    let second = upload(&app, unity_apose_glb()).await;
    assert_eq!(second.status(), StatusCode::CREATED);
    let (status, code) = error_code(
        app.post_wav(&format!("?rig={first}&format=bvh"), wav())
            .await,
    )
    .await;
    assert_eq!(
        (status, code.as_str()),
        (StatusCode::NOT_FOUND, "unknown_rig")
    );
}

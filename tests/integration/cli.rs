//! The command line as a user meets it: exit codes, the one-line error, output formats and files.

use std::path::{Path, PathBuf};

use crate::helpers::{
    assert_gltf_valid, binary, example_wav, run_cli as run, run_cli_ok as run_ok, stderr_last_line,
};

fn write_temp(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn pitch_writes_one_csv_row_per_praat_frame() {
    let output = run_ok(&["pitch", example_wav().to_str().unwrap()]);
    let csv = String::from_utf8(output.stdout).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("time,f0"));
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let (t, f) = l.split_once(',').unwrap();
            (t.parse().unwrap(), f.parse().unwrap())
        })
        .collect();
    // 9.655 s at 16 kHz: floor((9.655 − 0.04) / 0.01) + 1 frames, 10 ms apart.
    let duration = 154_480.0 / 16_000.0;
    let expected = ((duration - 0.04) / 0.01f64).floor() as usize + 1;
    assert_eq!(rows.len(), expected);
    assert!(
        rows.windows(2)
            .all(|w| (w[1].0 - w[0].0 - 0.01).abs() < 1e-9)
    );
    let voiced = rows.iter().filter(|r| r.1 > 0.0).count();
    assert!(
        voiced > rows.len() / 3,
        "only {voiced} voiced frames in speech"
    );
    assert!(
        rows.iter()
            .all(|r| r.1 == 0.0 || (75.0..600.0).contains(&r.1))
    );
}

#[test]
fn timing_writes_peaks_and_slots_as_json() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("timing.json");
    let output = run_ok(&[
        "timing",
        example_wav().to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(output.stdout.is_empty());
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let peaks = json["peaks"].as_array().unwrap();
    let slots = json["slots"].as_array().unwrap();
    assert!(peaks.len() >= 4, "{} peaks in 9.7 s of speech", peaks.len());
    assert_eq!(peaks.len(), slots.len());
    for (peak, slot) in peaks.iter().zip(slots) {
        let t = peak["time_s"].as_f64().unwrap();
        assert!(peak["f0_hz"].as_f64().unwrap() > 0.0);
        assert!(peak["prominence_hz"].as_f64().unwrap() >= 0.5);
        assert_eq!(slot["pitch_peak_s"].as_f64().unwrap(), t);
        let start = slot["window"]["start_s"].as_f64().unwrap();
        let end = slot["window"]["end_s"].as_f64().unwrap();
        assert!(start <= t && t <= end);
        assert!(slot["max_stroke_s"].as_f64().unwrap() > 0.0);
    }
    let times: Vec<f64> = peaks
        .iter()
        .map(|p| p["time_s"].as_f64().unwrap())
        .collect();
    assert!(times.windows(2).all(|w| w[1] - w[0] > 1.1));
}

#[test]
fn the_same_input_gives_the_same_bytes() {
    let a = run(&["timing", example_wav().to_str().unwrap()]);
    let b = run(&["timing", example_wav().to_str().unwrap()]);
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
}

#[test]
fn bad_audio_exits_2_with_one_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let garbage = write_temp(&dir, "garbage.wav", b"this is not audio at all");
    let output = run(&["pitch", garbage.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    let last = stderr_last_line(&output);
    assert!(last.starts_with("error: "), "{last}");
    assert!(last.contains("not a supported audio file"), "{last}");
    assert!(last.contains("garbage.wav"), "{last}");

    let missing = dir.path().join("missing.wav");
    let output = run(&["timing", missing.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr_last_line(&output).contains("cannot read"));
}

#[test]
fn audio_over_the_limit_is_refused() {
    let output = run(&[
        "pitch",
        example_wav().to_str().unwrap(),
        "--max-audio-s",
        "5",
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr_last_line(&output).contains("the limit is 5 s"));
}

#[test]
fn bad_flags_exit_2_with_the_error_last() {
    let output = run(&[
        "timing",
        example_wav().to_str().unwrap(),
        "--peak-min-distance-s",
        "20",
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr_last_line(&output).contains("between 0.1 and 10 s"));

    let output = run(&["pitch", "--no-such-flag"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr_last_line(&output).starts_with("error: "));

    // No subcommand: clap shows the help; the last line still says what is wrong.
    let output = run(&[]);
    assert_eq!(output.status.code(), Some(2));
    assert_eq!(
        stderr_last_line(&output),
        "error: a subcommand is required (listed above)"
    );
    // A missing argument: the list clap prints under its error line is joined to it.
    let output = run(&["db", "build", "x.bvh", "-o", "x.egdb"]);
    assert_eq!(output.status.code(), Some(2));
    let last = stderr_last_line(&output);
    assert!(
        last.starts_with("error: the following required arguments were not provided: ")
            && last.contains("--strokes"),
        "{last}"
    );
}

#[test]
fn a_segments_file_with_a_byte_order_mark_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let plain = write_temp(&dir, "plain.csv", b"start,end\n0,1\n");
    let bom = write_temp(&dir, "bom.csv", b"\xef\xbb\xbfstart,end\r\n0,1\r\n");
    let features = |segments: &Path| {
        let output = run(&[
            "features",
            example_wav().to_str().unwrap(),
            "--segments",
            segments.to_str().unwrap(),
        ]);
        assert_eq!(output.status.code(), Some(0), "{output:?}");
        output.stdout
    };
    assert_eq!(features(&bom), features(&plain));
}

#[test]
fn an_error_is_not_repeated_along_its_causes() {
    let dir = tempfile::tempdir().unwrap();
    let not_a_db = write_temp(&dir, "x.egdb", b"RIFF....WAVEfmt ");
    let output = run(&[
        "generate",
        example_wav().to_str().unwrap(),
        "--db",
        not_a_db.to_str().unwrap(),
        "-o",
        dir.path().join("o.bvh").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    let last = stderr_last_line(&output);
    assert_eq!(
        last.matches("not an ExpressGesture database").count(),
        1,
        "{last}"
    );
}

#[test]
fn an_unwritable_output_is_the_users_error_and_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("no/such/folder/out.csv");
    let output = run(&[
        "pitch",
        example_wav().to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr_last_line(&output).contains("cannot write"));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn generate_writes_both_outputs_or_neither() {
    let dir = tempfile::tempdir().unwrap();
    let schedule = dir.path().join("out.json");
    let output = run(&[
        "generate",
        example_wav().to_str().unwrap(),
        "--schedule",
        schedule.to_str().unwrap(),
        "-o",
        dir.path().join("no/such/folder/out.bvh").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr_last_line(&output).contains("cannot write"));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn help_and_version_exit_0() {
    assert!(run(&["--help"]).status.success());
    assert!(run(&["--version"]).status.success());
    assert!(run(&["pitch", "--help"]).status.success());
}

#[test]
fn generate_glb_passes_the_khronos_validator_and_matches_the_bvh() {
    let dir = tempfile::tempdir().unwrap();
    let (glb, bvh, schedule) = (
        dir.path().join("out.glb"),
        dir.path().join("out.bvh"),
        dir.path().join("out.json"),
    );
    let wav = example_wav();
    for (out, with_schedule) in [(&glb, true), (&bvh, false)] {
        let mut args = vec![
            "generate",
            wav.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ];
        if with_schedule {
            args.extend(["--schedule", schedule.to_str().unwrap()]);
        }
        let output = run(&args);
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
    }

    if assert_gltf_valid(&glb).is_none() {
        return;
    }

    // The GLB holds the BVH's skeleton and motion, and the Schedule.
    let bytes = std::fs::read(&glb).unwrap();
    let motion = expressgesture::motion::bvh::parse(&std::fs::read(&bvh).unwrap()).unwrap();
    let doc = gltf::Gltf::from_slice(&bytes).unwrap();
    let skin = doc.skins().next().expect("a skin");
    let joints: Vec<&str> = skin.joints().map(|n| n.name().unwrap()).collect();
    let bvh_joints: Vec<&str> = motion
        .skeleton()
        .joints()
        .iter()
        .filter(|j| !j.end_site)
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(joints, bvh_joints);
    assert!(
        doc.nodes()
            .any(|n| n.mesh().is_some() && n.skin().is_some()),
        "a skinned mesh"
    );
    let animation = doc.animations().next().expect("an animation");
    let bin = gltf::binary::Glb::from_slice(&bytes).unwrap().bin.unwrap();
    let times: Vec<f32> = animation
        .channels()
        .next()
        .unwrap()
        .reader(|_| Some(&bin))
        .read_inputs()
        .unwrap()
        .collect();
    assert_eq!(times.len(), motion.frames());
    let schedule: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&schedule).unwrap()).unwrap();
    let duration_s = schedule["audio"]["duration_s"].as_f64().unwrap();
    let last = f64::from(*times.last().unwrap());
    assert!(
        (last - duration_s).abs() <= motion.frame_time_s() + 1e-6,
        "the animation ends at {last} s, the audio at {duration_s} s"
    );
    let extras = doc.document.as_json().asset.extras.as_ref().unwrap();
    let embedded: serde_json::Value = serde_json::from_str(extras.get()).unwrap();
    assert_eq!(embedded, schedule, "the Schedule in asset.extras");
}

#[test]
fn generate_runs_from_any_directory_on_every_format_and_on_stdin() {
    // The built-in database and model: no flags, a working directory without db/ or models/.
    let dir = tempfile::tempdir().unwrap();
    let fixtures = crate::helpers::repo("tests/fixtures/audio");
    let frames = |bvh: &[u8]| -> usize {
        String::from_utf8_lossy(bvh)
            .lines()
            .find_map(|l| l.strip_prefix("Frames:"))
            .and_then(|n| n.trim().parse().ok())
            .expect("a Frames: line")
    };
    let wav = binary()
        .current_dir(dir.path())
        .env_remove("EXPRESSGESTURE_DB")
        .env_remove("EXPRESSGESTURE_MODEL")
        .args(["generate", example_wav().to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        wav.status.success(),
        "{}",
        String::from_utf8_lossy(&wav.stderr)
    );
    for name in ["lj001-0001.mp3", "lj001-0001.flac", "lj001-0001.ogg"] {
        let output = binary()
            .current_dir(dir.path())
            .args(["generate", fixtures.join(name).to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            output.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert!(
            frames(&output.stdout).abs_diff(frames(&wav.stdout)) <= 2,
            "{name}"
        );
    }
    let mut child = binary()
        .current_dir(dir.path())
        .args(["generate", "-"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mp3 = std::fs::read(fixtures.join("lj001-0001.mp3")).unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || std::io::Write::write_all(&mut stdin, &mp3));
    let piped = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(piped.status.success());
    assert!(frames(&piped.stdout).abs_diff(frames(&wav.stdout)) <= 2);
}

#[test]
fn db_inspect_and_verify_name_the_builtin_database() {
    let output = run_ok(&["db", "verify", "@builtin"]);
    assert!(String::from_utf8_lossy(&output.stdout).starts_with("ok: @builtin: "));
    let output = run(&["db", "inspect", "@builtin", "--json"]);
    assert!(output.status.success());
    let summary: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert!(summary["id"].as_str().unwrap().starts_with("sha256:"));
}

#[test]
fn generate_writes_the_standard_rig_or_the_users_rig_as_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let standard = dir.path().join("standard.bvh");
    run_ok(&[
        "generate",
        example_wav().to_str().unwrap(),
        "-o",
        standard.to_str().unwrap(),
    ]);
    let on_standard =
        expressgesture::motion::bvh::parse(&std::fs::read(&standard).unwrap()).unwrap();
    // The standard rig, its root's offset aside (the root's position channels carry it).
    let standard_rig = expressgesture::motion::rig::standard_rig();
    let written = on_standard.skeleton();
    assert!(written.same_topology(&standard_rig));
    for (a, b) in written.joints().iter().zip(standard_rig.joints()).skip(1) {
        assert_eq!(a, b);
    }
    assert_eq!(written.joint_count(), 52);
    // Every rotation channel at zero is the T-pose: Y up, arms horizontal along ±X, facing +Z.
    let zero = expressgesture::motion::retarget::bind_pose(written);
    let mut fk = expressgesture::motion::fk::ForwardKinematics::new(written);
    let p = fk.pose(written, &zero).to_vec();
    let at = |name: &str| p[written.find(name).unwrap()];
    for (side, sign) in [("Left", 1.0), ("Right", -1.0)] {
        let (shoulder, hand) = (at(&format!("{side}Arm")), at(&format!("{side}Hand")));
        let arm = hand - shoulder;
        assert!(arm.x * sign > 50.0, "{side} arm {arm}");
        assert!(
            arm.y.abs() < 0.5 && arm.z.abs() < 0.5,
            "{side} arm not along X: {arm}"
        );
        let toe = at(&format!("{side}ToeBase")) - at(&format!("{side}Foot"));
        assert!(
            toe.z > 5.0 && toe.x.abs() < 0.5,
            "{side} foot not facing +Z: {toe}"
        );
    }
    let trunk = at("Head") - at("Hips");
    assert!(
        trunk.y > 50.0 && trunk.x.abs() < 0.5 && trunk.z.abs() < 5.0,
        "trunk {trunk}"
    );

    // `generate --rig RIG -o OUT.bvh`, read back.
    let on = |rig: &Path, name: &str| {
        let out = dir.path().join(name);
        run_ok(&[
            "generate",
            example_wav().to_str().unwrap(),
            "--rig",
            rig.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        expressgesture::motion::bvh::parse(&std::fs::read(&out).unwrap()).unwrap()
    };
    let rig_path = crate::helpers::fixture("motion", "cmu_daz_apose.bvh");
    let rig = expressgesture::motion::bvh::parse(&std::fs::read(&rig_path).unwrap()).unwrap();
    let on_rig = on(&rig_path, "cmu.bvh");
    assert_eq!(on_rig.skeleton(), rig.skeleton());
    assert_eq!(on_rig.frames(), on_standard.frames());

    // A GLB character: BVH on its skin's joints, names and hierarchy.
    let glb = write_temp(&dir, "unity.glb", &crate::helpers::unity_apose_glb());
    let on_glb = on(&glb, "unity.bvh");
    let names: Vec<&str> = on_glb
        .skeleton()
        .joints()
        .iter()
        .filter(|j| !j.end_site)
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(names.len(), 52);
    assert_eq!(names[0], "unity:Hips");
    assert!(names.contains(&"unity:LeftUpperArm") && names.contains(&"unity:RightToes"));
    assert_eq!(on_glb.frames(), on_standard.frames());
}

#[test]
fn a_joint_map_names_the_joints_of_a_rig_no_convention_covers() {
    let dir = tempfile::tempdir().unwrap();
    let rig = write_temp(&dir, "robot.bvh", &crate::helpers::robot_rig());
    let map = write_temp(
        &dir,
        "map.json",
        br#"{"left_wrist": "Gripper_A", "right_wrist": "Gripper_B"}"#,
    );
    let out = dir.path().join("robot_out.bvh");
    let (wav, rig, map, out_s) = (
        example_wav(),
        rig.to_str().unwrap().to_owned(),
        map.to_str().unwrap().to_owned(),
        out.to_str().unwrap().to_owned(),
    );
    let without = [
        "generate",
        wav.to_str().unwrap(),
        "--rig",
        &rig,
        "-o",
        &out_s,
    ];
    let output = run(&without);
    assert_eq!(output.status.code(), Some(2));
    let message = String::from_utf8_lossy(&output.stderr).to_string();
    assert!(message.contains("name it in a joint map"), "{message}");
    let mut with = without.to_vec();
    with.extend(["--joint-map", &map]);
    run_ok(&with);
    let written = expressgesture::motion::bvh::parse(&std::fs::read(&out).unwrap()).unwrap();
    let rig = expressgesture::motion::bvh::parse(&crate::helpers::robot_rig()).unwrap();
    assert_eq!(written.skeleton(), rig.skeleton());
    // A joint map belongs to --rig.
    let output = run(&["generate", wav.to_str().unwrap(), "--joint-map", &map]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("--rig"));
    // Unit and up are the character's own; a map that sets them is refused, not ignored.
    let with_up = write_temp(
        &dir,
        "up.json",
        br#"{"left_wrist": "Gripper_A", "up": "z"}"#,
    );
    let mut args = without.to_vec();
    args.extend(["--joint-map", with_up.to_str().unwrap()]);
    let output = run(&args);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("joint names only"));
}

#[test]
fn a_rig_without_arms_is_refused_naming_the_missing_role() {
    let dir = tempfile::tempdir().unwrap();
    let snake = write_temp(
        &dir,
        "snake.bvh",
        b"HIERARCHY\nROOT Head\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nJOINT Tail\n{\nOFFSET 0 0 -10\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 0 -5\n}\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0 0 0 0 0 0 0\n",
    );
    let output = run(&[
        "generate",
        example_wav().to_str().unwrap(),
        "--rig",
        snake.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    let last = stderr_last_line(&output);
    assert!(
        last.contains("--rig") && last.contains("left wrist"),
        "{last}"
    );
}

#[test]
fn a_rig_with_glb_output_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let rig_path = crate::helpers::fixture("motion", "cmu_daz_apose.bvh");
    let out = dir.path().join("cmu.glb");
    let output = run(&[
        "generate",
        example_wav().to_str().unwrap(),
        "--rig",
        rig_path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    let last = stderr_last_line(&output);
    assert!(last.contains("--rig writes BVH only"), "{last}");
    assert!(!out.exists());
}

#[test]
fn labels_restrict_the_strokes_and_an_unknown_one_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let schedule = dir.path().join("s.json");
    let output = run(&[
        "generate",
        example_wav().to_str().unwrap(),
        "--labels",
        "beat,palm_up",
        "-o",
        dir.path().join("o.bvh").to_str().unwrap(),
        "--schedule",
        schedule.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(0), "{output:?}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&schedule).unwrap()).unwrap();
    let gestures = json["gestures"].as_array().unwrap();
    assert!(!gestures.is_empty());
    for g in gestures {
        let label = g["match"]["label"].as_str().unwrap();
        assert!(label == "beat" || label == "palm_up", "{label}");
    }
    assert_eq!(
        json["settings"]["labels"],
        serde_json::json!(["beat", "palm_up"])
    );
    let output = run(&[
        "generate",
        example_wav().to_str().unwrap(),
        "--labels",
        "beat,wave",
        "-o",
        dir.path().join("x.bvh").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    let last = stderr_last_line(&output);
    assert!(
        last.starts_with("error: ") && last.contains("\"wave\"") && last.contains("palm_up"),
        "{last}"
    );
}

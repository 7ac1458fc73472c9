//! The Unity client's engine-free C# (`clients/unity/Runtime/Schedule.cs`, `WavEncoder.cs`),
//! compiled with mono's `mcs` and run with `mono` against the golden Schedule: JsonUtility's
//! semantics emulated (`clients/unity/Tests~/ScheduleTests.cs`), present and absent phases,
//! labels, parameter lists, and a WAV-encoder round trip. Skipped without mono locally; under CI
//! (the environment variable `CI` set) a missing mono is a failure.

use std::process::Command;

use crate::helpers::{checker_available, fixture, repo};

fn runs(program: &str, arg: &str) -> bool {
    Command::new(program)
        .arg(arg)
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn the_csharp_data_classes_read_the_golden_schedule_as_jsonutility_would() {
    if !checker_available(
        "mono (mcs + mono)",
        runs("mcs", "--version") && runs("mono", "--version"),
        "apt-get install mono-mcs mono-runtime, as .ci/run does",
    ) {
        return;
    }
    let client = repo("clients/unity");
    let dir = tempfile::tempdir().unwrap();
    let exe = dir.path().join("ScheduleTests.exe");
    let compiled = Command::new("mcs")
        .arg("-nologo")
        .arg("-warnaserror")
        .arg(format!("-out:{}", exe.display()))
        .arg(client.join("Runtime/Schedule.cs"))
        .arg(client.join("Runtime/WavEncoder.cs"))
        .arg(client.join("Tests~/ScheduleTests.cs"))
        .output()
        .unwrap();
    assert!(
        compiled.status.success(),
        "mcs: {}{}",
        String::from_utf8_lossy(&compiled.stdout),
        String::from_utf8_lossy(&compiled.stderr)
    );
    // The pipeline's own golden Schedule (schema 2), see tests/fixtures/README-clients.md.
    let golden = fixture("pipeline", "lj001-0001.schedule.json");
    let ran = Command::new("mono")
        .arg(&exe)
        .arg(&golden)
        .output()
        .unwrap();
    assert!(
        ran.status.success(),
        "{}{}",
        String::from_utf8_lossy(&ran.stdout),
        String::from_utf8_lossy(&ran.stderr)
    );
}

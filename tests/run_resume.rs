//! `dem run` end to end for the engine's run-time features: mesh walls from STL, a run split
//! with `--steps` and `--resume` (or resumed to go on longer) equal to the run in one piece, Ctrl-C (a real SIGINT) stopping
//! cleanly, and run-time failures (a malformed STL, an unwritable output folder) as clear
//! messages with a non-zero exit.

use std::path::PathBuf;
use std::process::Command;

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dem-run-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn summary(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary is JSON")
}

#[test]
fn the_mesh_hopper_case_runs() {
    let out = tmp("hopper");
    let o = dem()
        .arg("run")
        .arg(root().join("cases/clump_hopper.dem"))
        .args(["--steps", "200", "--threads", "1", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["status"], "ok");
    assert_eq!(s["steps"], 200);
    assert!(out.join("hopper_walls_000000.vtp").exists());
    let vtp = std::fs::read_to_string(out.join("hopper_walls_000000.vtp")).expect("walls");
    // The hopper's 4 triangles plus the gate and floor planes clipped to the box.
    assert!(vtp.contains("NumberOfPolys=\"6\""), "{vtp}");
}

#[test]
fn steps_then_resume_equals_one_run() {
    let case = root().join("cases/settle.dem");
    let run = |out: &PathBuf, extra: &[&str]| {
        let o = dem()
            .arg("run")
            .arg(&case)
            .args(["--set", "count=400", "--out"])
            .arg(out)
            .args(extra)
            .output()
            .expect("runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let one = tmp("one");
    run(&one, &["--steps", "700"]);
    let two = tmp("two");
    let first = run(&two, &["--steps", "350"]);
    let ckpt = two.join("restart.ckpt");
    let ck = ckpt.to_string_lossy().into_owned();
    // The printed command repeats the `--set` values and the output folder (without them
    // the checkpoint is refused, or the run goes on in another folder).
    let hint = first
        .lines()
        .find_map(|l| l.split_once("continue with: ").map(|(_, c)| c.to_string()))
        .unwrap_or_default();
    assert!(ckpt.exists(), "{first}");
    assert_eq!(
        hint,
        format!(
            "dem run {} --set count=400 --out {} --resume {ck}",
            case.display(),
            two.display()
        )
    );
    run(&two, &["--steps", "350", "--resume", &ck]);
    assert_eq!(summary(&two)["start_step"], 350);
    // The record (kinetic energy and contacts every 100 steps, full precision) of the split
    // run is the record of the run in one piece, byte for byte.
    let a = std::fs::read_to_string(one.join("settle.csv")).expect("csv");
    let b = std::fs::read_to_string(two.join("settle.csv")).expect("csv");
    assert_eq!(a.lines().count(), 1 + 8);
    assert_eq!(a, b);
    // Resuming another case's checkpoint is refused.
    let o = dem()
        .arg("run")
        .arg(&case)
        .args(["--set", "count=500", "--resume", &ck, "--out"])
        .arg(tmp("other"))
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(1));
    // The message names what differs, by the scene's own path, with both values.
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("different scene"), "{err}");
    assert!(
        err.contains("groups[beads].placement.count: 400 in the checkpoint, 500 now"),
        "{err}"
    );
    // A longer run is not another scene: stopped at 350 steps of a 5 ms run, then resumed
    // as a 7 ms run, it equals the 700 steps in one piece, byte for byte.
    let three = tmp("three");
    run(&three, &["--set", "duration=5 ms", "--steps", "350"]);
    let ck3 = three.join("restart.ckpt").to_string_lossy().into_owned();
    run(&three, &["--set", "duration=7 ms", "--resume", &ck3]);
    assert_eq!(summary(&three)["start_step"], 350);
    assert_eq!(summary(&three)["steps"], 350);
    let c = std::fs::read_to_string(three.join("settle.csv")).expect("csv");
    assert_eq!(a, c);
    // A run that ends before the checkpoint (a mistyped duration) is refused, not run as
    // zero steps that say `ok`.
    let o = dem()
        .arg("run")
        .arg(&case)
        .args([
            "--set",
            "count=400",
            "--set",
            "duration=2 ms",
            "--resume",
            &ck3,
            "--out",
        ])
        .arg(tmp("short"))
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the checkpoint is at t = 0.0035 s, past this run's end at 0.002 s"),
        "{err}"
    );
}

#[cfg(unix)]
#[test]
fn ctrl_c_stops_cleanly_with_a_frame_a_checkpoint_and_status_interrupted() {
    let out = tmp("sigint");
    // Long enough (20 000 steps of 20 000 beads) that it is still running when interrupted.
    let child = dem()
        .arg("run")
        .arg(root().join("cases/settle.dem"))
        .args(["--set", "count=20000", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starts");
    // Wait until the run has started stepping (the first frame is written at t = 0).
    let t0 = std::time::Instant::now();
    while !out.join("settle.pvd").exists() {
        assert!(t0.elapsed().as_secs() < 120, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(killed.success());
    let o = child.wait_with_output().expect("exits");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let s = summary(&out);
    assert_eq!(s["status"], "interrupted", "{s}");
    assert!(s["steps"].as_u64().unwrap_or(0) < 20000);
    assert!(out.join("restart.ckpt").exists());
    // The final frame at the stop time besides the one at t = 0.
    assert!(out.join("settle_000001.vtu").exists(), "{err}");
    assert!(err.contains("--resume"), "{err}");
    // No half-written file is left behind.
    let tmps: Vec<_> = std::fs::read_dir(&out)
        .expect("out")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(tmps.is_empty(), "{tmps:?}");
}

#[test]
fn run_time_failures_are_clear_messages() {
    // A malformed STL (the checker only sees that the file exists; the engine reads it).
    let dir = tmp("badstl");
    let src = std::fs::read_to_string(root().join("cases/clump_hopper.dem")).expect("case");
    std::fs::write(dir.join("case.dem"), src).expect("write");
    std::fs::write(
        dir.join("hopper.stl"),
        "solid hopper\n facet normal 0 0 1\n outer loop\n vertex 0 0 zero\n",
    )
    .expect("write");
    let o = dem()
        .arg("run")
        .arg(dir.join("case.dem"))
        .args(["--steps", "1", "--out"])
        .arg(dir.join("out"))
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("hopper.stl") && err.contains("line 4"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    // An output folder that cannot be created.
    let blocker = dir.join("file");
    std::fs::write(&blocker, "x").expect("write");
    let o = dem()
        .arg("run")
        .arg(root().join("cases/settle.dem"))
        .args(["--steps", "1", "--set", "count=10", "--out"])
        .arg(blocker.join("sub"))
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot create output folder"), "{err}");
}

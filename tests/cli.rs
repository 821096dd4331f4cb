//! End-to-end tests of the `dem` program: every example case checks and is formatted, the
//! README's example is a valid case, exit codes and JSON diagnostics are what CI relies on,
//! and `dem run` writes its outputs.

use std::path::{Path, PathBuf};
use std::process::Command;

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn cases() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("cases"))
        .expect("cases/ exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "dem"))
        .collect();
    v.sort();
    v
}

/// Asserts that a finished `dem` command succeeded, showing its stderr otherwise.
fn assert_ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The `summary.json` a run wrote to `dir`.
fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary"))
        .expect("json")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dem-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

#[test]
fn every_example_case_checks_clean_and_is_formatted() {
    let all = cases();
    assert!(all.len() >= 5, "the issue asks for five example cases");
    for c in &all {
        let out = dem()
            .arg("check")
            .arg("--deny-warnings")
            .arg(c)
            .output()
            .expect("runs");
        assert!(
            out.status.success(),
            "{} does not check:\n{}",
            c.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let out = dem()
            .arg("fmt")
            .arg("--check")
            .arg(c)
            .output()
            .expect("runs");
        assert!(
            out.status.success(),
            "{} is not formatted:\n{}",
            c.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn readme_example_is_a_valid_case() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README");
    let start = readme.find("```dem\n").expect("a dem block") + 7;
    let end = start + readme[start..].find("```").expect("closed block");
    let dir = tmp("readme");
    let f = dir.join("readme.dem");
    std::fs::write(&f, &readme[start..end]).expect("write");
    let out = dem().arg("check").arg(&f).output().expect("runs");
    assert!(
        out.status.success(),
        "README example:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(readme.contains("cargo run --release -- run cases/settle.dem"));
    assert!(readme.contains("cargo test --release --workspace"));
    let ci = std::fs::read_to_string(root().join(".ci/run")).expect(".ci/run");
    assert!(
        ci.contains("cargo test --release --workspace"),
        ".ci/run runs the README's test command"
    );
}

#[test]
fn check_exit_codes_and_json() {
    let dir = tmp("codes");
    let bad = dir.join("bad.dem");
    let src = std::fs::read_to_string(root().join("cases/settle.dem")).expect("settle");
    // Two independent mistakes: both must be reported.
    let broken = src
        .replace("radius = 1 mm", "radius = 1 mmm")
        .replace("poisson = 0.3", "poisson = 0.7");
    std::fs::write(&bad, &broken).expect("write");
    let out = dem()
        .args(["check", "--format", "json"])
        .arg(&bad)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8_lossy(&out.stdout);
    let objs: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect();
    let codes: Vec<&str> = objs.iter().filter_map(|o| o["code"].as_str()).collect();
    assert!(
        codes.contains(&"E0101") && codes.contains(&"E0301"),
        "{codes:?}"
    );
    let unit = objs.iter().find(|o| o["code"] == "E0101").expect("E0101");
    let (s, e) = (
        unit["span"]["start"].as_u64().expect("start") as usize,
        unit["span"]["end"].as_u64().expect("end") as usize,
    );
    assert_eq!(&broken[s..e], "mmm");
    assert_eq!(unit["help"], "did you mean `mm`?");
    assert_eq!(unit["severity"], "error");
    let line = broken[..s].matches('\n').count() + 1;
    assert_eq!(unit["line"].as_u64(), Some(line as u64));
    // Usage errors exit 2: a missing file, a malformed --set, an unknown flag.
    let out = dem()
        .args(["check", "/nonexistent/case.dem"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let out = dem()
        .args(["check", "--set", "oops"])
        .arg(root().join("cases/settle.dem"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let out = dem().args(["check", "--bogus"]).output().expect("runs");
    assert_eq!(out.status.code(), Some(2));
    // A clean case exits 0; an override of the wrong dimension is an error.
    let settle = root().join("cases/settle.dem");
    assert_eq!(
        dem()
            .arg("check")
            .arg(&settle)
            .output()
            .expect("runs")
            .status
            .code(),
        Some(0)
    );
    let out = dem()
        .args(["check", "--set", "dt=5 mm"])
        .arg(&settle)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("E0702"));
    // Several cases, one without the parameter: the message names that case.
    let plain = tmp("noparam").join("plain.dem");
    let text = std::fs::read_to_string(&settle).expect("settle");
    std::fs::write(
        &plain,
        text.replace("param count", "param n")
            .replace("count = count", "count = n"),
    )
    .expect("write");
    let out = dem()
        .args(["check", "--set", "count=5"])
        .arg(&settle)
        .arg(&plain)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("E0701"), "{err}");
    assert!(
        err.contains(&format!("--set, for {}", plain.display())),
        "{err}"
    );
}

#[test]
fn fmt_rewrites_and_check_detects() {
    let dir = tmp("fmt");
    let f = dir.join("messy.dem");
    let src = std::fs::read_to_string(root().join("cases/settle.dem")).expect("settle");
    let messy = src
        .replace("material glass { density", "material   glass {density")
        .replace("\n\n", "\n\n\n\n");
    std::fs::write(&f, &messy).expect("write");
    assert_eq!(
        dem()
            .args(["fmt", "--check"])
            .arg(&f)
            .output()
            .expect("runs")
            .status
            .code(),
        Some(1)
    );
    assert!(dem()
        .arg("fmt")
        .arg(&f)
        .output()
        .expect("runs")
        .status
        .success());
    assert_eq!(std::fs::read_to_string(&f).expect("read"), src);
    assert!(dem()
        .args(["fmt", "--check"])
        .arg(&f)
        .output()
        .expect("runs")
        .status
        .success());
}

#[test]
fn run_writes_vtk_csv_and_summary() {
    let dir = tmp("run");
    let out = dem()
        .args([
            "run",
            "--set",
            "count=300",
            "--steps",
            "400",
            "--threads",
            "2",
            "--out",
        ])
        .arg(&dir)
        .arg(root().join("cases/settle.dem"))
        .output()
        .expect("runs");
    assert_ok(&out);
    let summary = summary(&dir);
    assert_eq!(summary["status"], "ok");
    assert_eq!(summary["particles"], 300);
    assert_eq!(summary["steps"], 400);
    // 400 steps of 10 µs.
    assert!((summary["simulated_time_s"].as_f64().expect("time") - 4e-3).abs() < 1e-12);
    assert!(Path::new(&dir.join("settle.pvd")).is_file());
    assert!(Path::new(&dir.join("settle.csv")).is_file());
    // Where the time went: every phase a sphere settling goes through took some, none of
    // them is negative, and they add up to the wall time (the timed intervals are disjoint
    // and lie within it; the rest is `other_s`), to the rounding of a few thousand sums.
    let phases = &summary["time_by_phase"];
    let wall = summary["wall_time_s"].as_f64().expect("wall");
    let mut total = 0.0;
    for name in [
        "integrate_s",
        "neighbor_s",
        "pairs_s",
        "exact_s",
        "walls_s",
        "laws_s",
        "sums_s",
        "output_s",
        "other_s",
    ] {
        let t = phases[name]
            .as_f64()
            .unwrap_or_else(|| panic!("{name}: {phases}"));
        assert!(t >= 0.0, "{name}: {t}");
        total += t;
    }
    assert!(
        (total - wall).abs() <= 1e-9 * wall.max(1.0),
        "{total} vs {wall}"
    );
    // (Not `neighbor_s`: the first build comes before the loop, and 400 steps may need no other.)
    for name in ["integrate_s", "pairs_s", "walls_s", "laws_s", "output_s"] {
        assert!(phases[name].as_f64() > Some(0.0), "{name}: {phases}");
    }
    // Spheres have no exact narrow phase.
    assert_eq!(phases["exact_s"].as_f64(), Some(0.0), "{phases}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("time by phase: integrate "), "{err}");
}

#[test]
fn run_refuses_a_case_with_errors() {
    let dir = tmp("runbad");
    let f = dir.join("bad.dem");
    let src = std::fs::read_to_string(root().join("cases/settle.dem")).expect("settle");
    std::fs::write(
        &f,
        src.replace("law = hertz_mindlin", "law = hertz_mindlinn"),
    )
    .expect("write");
    let out = dem()
        .arg("run")
        .arg(&f)
        .arg("--out")
        .arg(&dir)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("did you mean `hertz_mindlin`?"), "{err}");
    assert!(!dir.join("summary.json").exists());
}

/// Particles a lattice puts behind a plane wall, or outside a drum they should fill, are
/// refused before the first step with the wall's name (before, the run stopped on an overlap
/// of many radii, which named no cause); `check` refuses them first (E0311).
#[test]
fn run_refuses_particles_that_start_behind_a_wall() {
    let dir = tmp("behind");
    let src = std::fs::read_to_string(root().join("cases/settle.dem")).expect("settle");
    for (name, wall) in [
        (
            "mid",
            "wall mid = plane { point = (0, 0, 20) mm, normal = (0, 0, 1), material = glass }",
        ),
        (
            "drum",
            "wall drum = cylinder { center = (30, 30, 150) mm, axis = z, radius = 20 mm, material = glass }",
        ),
    ] {
        let f = dir.join(format!("{name}.dem"));
        let case = src.replace("domain box", &format!("{wall}\ndomain box"));
        std::fs::write(&f, case).expect("write");
        let out = dem()
            .arg("run")
            .arg(&f)
            .args(["--set", "count=2000", "--steps", "1", "--out"])
            .arg(dir.join(name))
            .output()
            .expect("runs");
        assert_eq!(out.status.code(), Some(1));
        let err = String::from_utf8_lossy(&out.stderr);
        // `check`'s E0311 now, before the engine (which refuses it too:
        // runtime/tests/engine.rs).
        assert!(
            err.contains("E0311")
                && err.contains(&format!(
                    "the lattice of group `beads` puts a particle on the wrong side of wall `{name}`"
                )),
            "{err}"
        );
    }
    // The same plane facing down, above the lattice, is fine.
    let f = dir.join("lid.dem");
    let lid = "wall lid = plane { point = (0, 0, 290) mm, normal = (0, 0, -1), material = glass }";
    std::fs::write(&f, src.replace("domain box", &format!("{lid}\ndomain box"))).expect("write");
    let out = dem()
        .arg("run")
        .arg(&f)
        .args(["--set", "count=2000", "--steps", "1", "--out"])
        .arg(dir.join("lid"))
        .output()
        .expect("runs");
    assert_ok(&out);
}

/// The lane kernels give the same bits at every instruction-set level (`DEM_SIMD` caps it):
/// 400 spheroids settling for 6 000 steps on 2 threads, with pair and wall contacts (the
/// ellipsoid lanes, the 16-lane free rotation of symmetric tops), by AVX-512 or AVX where the
/// CPU has them and by the baseline.
#[test]
fn simd_levels_give_the_same_bits() {
    let run = |level: Option<&str>| {
        let dir = tmp(&format!("simd_{}", level.unwrap_or("auto")));
        let mut cmd = dem();
        cmd.args([
            "run",
            "--set",
            "count=400",
            "--steps",
            "6000",
            "--threads",
            "2",
            "--out",
        ])
        .arg(&dir)
        .arg(root().join("cases/settle_ellipsoids.dem"));
        match level {
            Some(l) => cmd.env("DEM_SIMD", l),
            None => cmd.env_remove("DEM_SIMD"),
        };
        let out = cmd.output().expect("runs");
        assert_ok(&out);
        let summary = summary(&dir);
        let contacts = summary["contacts_final"].as_u64().expect("contacts");
        let energy = summary["kinetic_energy_final_j"].as_f64().expect("energy");
        // Ellipsoids go through the exact narrow phase, and it is timed.
        let exact = summary["time_by_phase"]["exact_s"].as_f64();
        assert!(exact > Some(0.0), "{exact:?}");
        (contacts, energy.to_bits())
    };
    let auto = run(None);
    assert!(auto.0 > 50, "too few contacts to test anything: {}", auto.0);
    assert_eq!(run(Some("off")), auto);
    assert_eq!(run(Some("avx")), auto);
}

/// Ellipsoids near the box's faces (1 500 of them: about 600 wall candidates, enough for the
/// planes' parallel blocks) give the same records on one, two and three threads: the wall
/// contacts are joined in order of wall and candidate whatever the threads.
#[test]
fn ellipsoids_at_the_walls_give_the_same_bits_on_any_number_of_threads() {
    let run = |threads: &str| {
        let dir = tmp(&format!("walls_threads_{threads}"));
        let out = dem()
            .args([
                "run",
                "--set",
                "count=1500",
                "--steps",
                "5000",
                "--threads",
                threads,
            ])
            .arg("--out")
            .arg(&dir)
            .arg(root().join("cases/settle_ellipsoids.dem"))
            .output()
            .expect("runs");
        assert_ok(&out);
        let summary = summary(&dir);
        let walls = summary["time_by_phase"]["walls_s"].as_f64();
        assert!(walls > Some(0.0), "{walls:?}");
        std::fs::read(dir.join("settle.csv")).expect("records")
    };
    let one = run("1");
    let text = String::from_utf8_lossy(&one);
    // The bottom layers reach the floor after 40 ms: contacts in the last record.
    let last = text.lines().last().unwrap_or("");
    let contacts: u64 = last
        .rsplit(',')
        .next()
        .and_then(|c| c.trim().parse().ok())
        .unwrap_or(0);
    assert!(contacts > 100, "too few contacts to test anything: {last}");
    assert!(one == run("2"), "2 threads");
    assert!(one == run("3"), "3 threads");
}

/// `dem bench cases/settle_ellipsoids.dem ARGS`, which must succeed: its stdout.
fn bench_ellipsoids(args: &[&str]) -> String {
    let out = dem()
        .arg("bench")
        .arg(root().join("cases/settle_ellipsoids.dem"))
        .args(args)
        .output()
        .expect("runs");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// The line of a bench report that starts with `name` (after its indent).
fn report_line<'a>(stdout: &'a str, name: &str) -> &'a str {
    stdout
        .lines()
        .find(|l| l.trim_start().starts_with(&format!("{name} ")))
        .unwrap_or_else(|| panic!("no {name} line in {stdout}"))
}

/// `dem bench --baseline` steps the case and its baseline in interleaved slices (here two:
/// 100 steps and 50) and prints both rates and their ratio; particle counts are those of the
/// overrides, so the two sides really are different scenes.
#[test]
fn bench_against_a_baseline_prints_both_rates_and_the_ratio() {
    let stdout = bench_ellipsoids(&[
        "--set",
        "count=60",
        "--baseline",
        "aspect=1",
        "--steps",
        "150",
        "--repeat",
        "1",
        "--threads",
        "1",
    ]);
    assert!(
        stdout.contains("150 steps, 1 thread, median of 1 runs (case and baseline interleaved in slices of 100 steps)"),
        "{stdout}"
    );
    assert!(stdout.contains("case / baseline (aspect=1): "), "{stdout}");
    for side in ["case", "baseline"] {
        let line = report_line(&stdout, side);
        assert!(line.contains("(60 particles,"), "{line}");
        let rate: f64 = line
            .split_whitespace()
            .nth(1)
            .and_then(|r| r.parse().ok())
            .unwrap_or_else(|| panic!("no rate in {line}"));
        assert!(rate > 0.0 && rate.is_finite(), "{line}");
    }
}

/// A baseline override that names no parameter is refused with the parameter's name.
#[test]
fn bench_with_an_unknown_baseline_parameter_fails_clearly() {
    let out = dem()
        .arg("bench")
        .arg(root().join("cases/settle_ellipsoids.dem"))
        .args(["--baseline", "no_such_param=1", "--steps", "10"])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("no_such_param"), "{stderr}");
}

/// `dem bench` without a baseline steps the JIT-compiled laws and the hand-written kernels
/// side by side (interleaved) and reports both against the JIT.
#[test]
fn bench_of_the_law_variants_reports_jit_and_native() {
    let stdout = bench_ellipsoids(&[
        "--set",
        "count=60",
        "--steps",
        "150",
        "--repeat",
        "1",
        "--threads",
        "1",
    ]);
    assert!(
        stdout.contains("60 particles, 150 steps, 1 thread,")
            && stdout.contains("(the variants interleaved in slices of 100 steps)"),
        "{stdout}"
    );
    assert!(
        report_line(&stdout, "jit").ends_with("1.000× the JIT's time"),
        "{stdout}"
    );
    assert!(
        report_line(&stdout, "native").contains("particle-steps/s"),
        "{stdout}"
    );
}

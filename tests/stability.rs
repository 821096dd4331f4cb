//! Where methods fail: each test drives a method past its limit through `dem run` and asserts
//! that the monitors stop the run with the right named cause, exit status 3, a diagnosis that
//! names the fix, and no NaN or infinity in any file written.

use std::path::{Path, PathBuf};
use std::process::Command;

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dem-stab-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

struct Run {
    code: Option<i32>,
    stderr: String,
    summary: serde_json::Value,
    out: PathBuf,
}

fn run(dir: &Path, case: &str, files: &[(&str, &str)]) -> Run {
    for (n, text) in files {
        std::fs::write(dir.join(n), text).expect("write");
    }
    let f = dir.join("case.dem");
    std::fs::write(&f, case).expect("write");
    let out = dir.join("out");
    let o = dem()
        .args(["run", "--threads", "1", "--out"])
        .arg(&out)
        .arg(&f)
        .output()
        .expect("runs");
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    Run {
        code: o.status.code(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        summary: serde_json::from_str(&text).expect("JSON"),
        out,
    }
}

/// No file of the run holds a NaN or an infinity.
fn assert_no_non_finite(dir: &Path) {
    for e in std::fs::read_dir(dir).expect("out dir").flatten() {
        // serde_json writes a non-finite number as `null`, so summary.json cannot hold one
        // (its messages may name NaN in words).
        if e.path().extension().is_some_and(|x| x == "json") {
            continue;
        }
        let text = std::fs::read_to_string(e.path()).unwrap_or_default();
        for tok in text.split(|c: char| c.is_whitespace() || c == ',' || c == '"') {
            let t = tok.to_ascii_lowercase();
            assert!(
                !(t == "nan" || t == "inf" || t == "-inf" || t == "infinity"),
                "{} holds `{tok}`",
                e.path().display()
            );
        }
    }
}

/// A sphere of radius 1 mm and 2500 kg/m³ resting on the floor on a linear spring of stiffness
/// 1000 N/m without damping (linear_spring_dashpot, e = 1): the contact is a harmonic
/// oscillator with ω = √(k/m), and velocity Verlet is stable exactly for dt < 2/ω.
fn spring_case(dt: f64) -> (String, String) {
    let case = format!(
        r#"case spring
gravity = (0, 0, -9.81) m/s^2
material glass {{ density = 2500 kg/m^3, young = 50 MPa, poisson = 0.3 }}
pair glass ~ glass {{ law = linear_spring_dashpot, kn = 1000 N/m, restitution = 1, friction = 0 }}
shape bead = sphere {{ radius = 1 mm }}
domain box {{ min = (-5, -5, 0) mm, max = (5, 5, 10) mm, walls = glass }}
particles one {{ shape = bead, material = glass, file {{ path = "one.txt" }} }}
schedule {{
    dt = {dt:e} s
    run {:e} s
    every {:e} s: write vtk "bead"
    every {:e} s: record kinetic_energy -> "energy.csv"
}}
"#,
        dt * 2000.0,
        dt * 200.0,
        dt * 20.0,
    );
    // Start 1.5 static deflections deep: the sphere oscillates about equilibrium without
    // leaving the floor (amplitude half a deflection).
    let m = 4.0 / 3.0 * std::f64::consts::PI * 1e-9 * 2500.0;
    let deflection = m * 9.81 / 1000.0;
    (
        case,
        format!("0 0 {:.17e} 0 0 0\n", 1e-3 - 1.5 * deflection),
    )
}

fn spring_dt_critical() -> f64 {
    let m = 4.0 / 3.0 * std::f64::consts::PI * 1e-9 * 2500.0;
    2.0 / (1000.0 / m).sqrt()
}

/// Below the Verlet limit 2/ω the run completes (status ok, 2000 steps); 10 % above it the
/// oscillation grows by a factor of about 1.6 a step and the monitors stop it (energy growth
/// or overlap), within the first 200 steps.
#[test]
fn time_step_beyond_the_verlet_limit_is_detected() {
    let dtc = spring_dt_critical();
    for (f, stable) in [(0.5, true), (0.95, true), (1.1, false), (2.0, false)] {
        let dir = tmp(&format!("spring{f}"));
        let (case, state) = spring_case(f * dtc);
        let r = run(&dir, &case, &[("one.txt", &state)]);
        let status = r.summary["status"].as_str().expect("status").to_string();
        if stable {
            assert_eq!(status, "ok", "dt = {f} × 2/ω: {}", r.stderr);
            assert_eq!(r.code, Some(0));
            assert_eq!(r.summary["steps"], 2000);
        } else {
            assert!(
                status == "unstable: energy growth without a source"
                    || status == "unstable: overlap beyond half a radius",
                "dt = {f} × 2/ω: {status}"
            );
            assert_eq!(r.code, Some(3));
            assert!(r.summary["instability"]["step"].as_u64().expect("step") <= 200);
            assert!(r.stderr.contains("likely cause"), "{}", r.stderr);
        }
        assert_no_non_finite(&r.out);
    }
}

/// Two spheres placed with their centres 1.2 radii apart overlap by 80 % of a radius before
/// the first step: detected at step 0 and diagnosed as a placement problem.
#[test]
fn particles_created_overlapping_are_detected() {
    let dir = tmp("overlap");
    let case = r#"case overlap
gravity = (0, 0, -9.81) m/s^2
material glass { density = 2500 kg/m^3, young = 50 MPa, poisson = 0.3 }
pair glass ~ glass { law = hertz_mindlin, restitution = 0.5, friction = 0.5 }
shape bead = sphere { radius = 1 mm }
domain box { min = (-5, -5, 0) mm, max = (5, 5, 10) mm, walls = glass }
particles two { shape = bead, material = glass, file { path = "two.txt" } }
schedule {
    dt = 1 us
    run 1 ms
    every 0.1 ms: write vtk "beads"
}
"#;
    let r = run(
        &dir,
        case,
        &[("two.txt", "0 0 0.003 0 0 0\n0.0012 0 0.003 0 0 0\n")],
    );
    assert_eq!(r.code, Some(3));
    assert_eq!(
        r.summary["status"],
        "unstable: overlap beyond half a radius"
    );
    assert_eq!(r.summary["instability"]["step"], 0);
    let ratio = r.summary["instability"]["ratio"].as_f64().expect("ratio");
    assert!((ratio - 0.8).abs() < 1e-9, "{ratio}");
    assert!(r.stderr.contains("overlap from the start"), "{}", r.stderr);
    // The last frame is written, and finite.
    assert!(r.out.join("beads_000000.vtu").exists());
    assert_no_non_finite(&r.out);
}

/// Heavy beads dropped on a floor of a material ten thousand times too soft sink through it:
/// the overlap monitor (or the leak monitor, if one gets through between checks) stops the
/// run, and the diagnosis points at the wall's stiffness.
#[test]
fn walls_so_soft_that_particles_sink_through_are_detected() {
    let dir = tmp("soft");
    let case = r#"case soft
gravity = (0, 0, -9.81) m/s^2
material steel { density = 7800 kg/m^3, young = 200 GPa, poisson = 0.3 }
material jelly { density = 1000 kg/m^3, young = 2 kPa, poisson = 0.3 }
pair steel ~ steel { law = hertz_mindlin, restitution = 0.5, friction = 0.5 }
pair steel ~ jelly { law = hertz_mindlin, restitution = 0.5, friction = 0.5 }
shape ball = sphere { radius = 1 mm }
domain box { min = (0, 0, 0) mm, max = (10, 10, 20) mm, walls = jelly }
particles balls {
    shape = ball
    material = steel
    lattice { spacing = 2.5 mm, count = 16, region = box { min = (0, 0, 2) mm, max = (10, 10, 20) mm } }
}
schedule {
    dt = 0.2 us // 18 % of the steel beads' Rayleigh time: the step is not the problem
    run 0.1 s
    every 5 ms: write vtk "balls"
}
"#;
    let r = run(&dir, case, &[]);
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    let status = r.summary["status"].as_str().expect("status");
    assert!(
        status == "unstable: overlap beyond half a radius"
            || status == "unstable: particles leaked through the walls",
        "{status}"
    );
    assert!(r.stderr.contains("wall stiffness"), "{}", r.stderr);
    assert_no_non_finite(&r.out);
}

/// A clump of ten spheres almost on top of each other (centres 0.05 radii apart) is, against a
/// floor, ten springs in parallel on the mass of little more than one sphere: ω grows by √10,
/// so a step at 60 % of a single sphere's Verlet limit is 1.9× the clump's. `dem plan` warns
/// (W0304) and the run is stopped.
#[test]
fn a_clump_stiffened_by_overlapping_spheres_is_detected() {
    let dir = tmp("clump");
    let spheres: Vec<String> = (0..10)
        .map(|k| {
            format!(
                "sphere {{ center = ({:.2}, 0, 0) mm, radius = 1 mm }}",
                0.05 * k as f64
            )
        })
        .collect();
    let dt = 0.6 * spring_dt_critical();
    let case = format!(
        r#"case clump
gravity = (0, 0, -9.81) m/s^2
material glass {{ density = 2500 kg/m^3, young = 50 MPa, poisson = 0.3 }}
pair glass ~ glass {{ law = linear_spring_dashpot, kn = 1000 N/m, restitution = 1, friction = 0 }}
shape stack = clump {{ {} }}
domain box {{ min = (-5, -5, 0) mm, max = (5, 5, 10) mm, walls = glass }}
particles one {{ shape = stack, material = glass, file {{ path = "one.txt" }} }}
schedule {{
    dt = {dt:e} s
    run {:e} s
    every {:e} s: write vtk "clump"
}}
"#,
        spheres.join(", "),
        dt * 3000.0,
        dt * 300.0
    );
    std::fs::write(dir.join("one.txt"), "0 0 0.0009999 0 0 0\n").expect("write");
    std::fs::write(dir.join("case.dem"), &case).expect("write");
    let plan = dem()
        .args(["plan", "--format", "json", "--threads", "1"])
        .arg(dir.join("case.dem"))
        .output()
        .expect("runs");
    let v: serde_json::Value = serde_json::from_slice(&plan.stdout).expect("JSON");
    assert!(
        v["warnings"]
            .as_array()
            .expect("array")
            .iter()
            .any(|w| w["code"] == "W0304"),
        "{v}"
    );
    let r = run(&dir, &case, &[]);
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    assert!(r.summary["status"]
        .as_str()
        .expect("status")
        .starts_with("unstable: "));
    assert_no_non_finite(&r.out);
}

/// A law that takes the square root of a negative number while bodies approach returns NaN:
/// the run stops at once with `non-finite contact force`, and the program traces the fault back
/// to the statement of the law (name, file and line, the value, the contact's inputs).
#[test]
fn a_law_returning_nan_is_traced_to_its_statement() {
    let dir = tmp("nan");
    let case = r#"case faulty
gravity = (0, 0, -9.81) m/s^2
material sand { density = 2650 kg/m^3, young = 10 MPa, poisson = 0.25 }
law bad for contact {
    let k = 1e4 N/m
    let c = sqrt(-overlap_rate * 1 s/m) * 0.01 kg/s // NaN while the bodies approach
    normal_force = k * overlap + c * overlap_rate
}
pair sand ~ sand { law = bad }
shape grain = sphere { radius = 1 mm }
domain box { min = (0, 0, 0) mm, max = (10, 10, 20) mm, walls = sand }
particles grains { shape = grain, material = sand, lattice { spacing = 2.2 mm, count = 10 } }
schedule {
    dt = 2 us
    run 50 ms
    every 1 ms: write vtk "grains"
}
"#;
    let r = run(&dir, case, &[]);
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    assert_eq!(r.summary["status"], "unstable: non-finite contact force");
    assert!(r.stderr.contains("in law `bad`"), "{}", r.stderr);
    assert!(r.stderr.contains("case.dem:6"), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("`let c = sqrt(-overlap_rate * 1 s/m) * 0.01 kg/s` gives c = [NaN]"),
        "{}",
        r.stderr
    );
    assert_no_non_finite(&r.out);
}

/// A sphere created 25 % of its radius into a floor: the energy stored in that overlap is
/// released at the first step, which the energy monitor sees as growth without a source.
/// The diagnosis names the start's overlap (it blamed the contact law before), and `dem
/// plan`'s probe reports it (W0306; it sampled the overlap only after the sphere had been
/// pushed out).
#[test]
fn a_particle_created_inside_a_wall_is_named_as_such() {
    let case = r#"case inside
gravity = (0, 0, -9.81) m/s^2
material rock { density = 2600 kg/m^3, young = 5 MPa, poisson = 0.25 }
material steel { density = 7800 kg/m^3, young = 200 GPa, poisson = 0.3 }
pair rock ~ rock { law = hertz_mindlin, restitution = 0.4, friction = 0.5 }
pair rock ~ steel { law = hertz_mindlin, restitution = 0.4, friction = 0.3 }
shape ball = sphere { radius = 2 mm }
domain box { min = (-10, -10, -10) mm, max = (10, 10, 10) mm }
wall floor = plane { point = (0, 0, 0) mm, normal = (0, 0, 1), material = steel }
particles c {
    shape = ball
    material = rock
    lattice { spacing = 6 mm, margin = 1.5 mm, count = 1, region = box { min = (-2, -2, 0) mm, max = (2, 2, 5) mm } }
}
schedule {
    dt = 20 us
    run 10 ms
    every 20 us: record time, kinetic_energy -> "o.csv"
}
"#;
    let dir = tmp("inside");
    let r = run(&dir, case, &[]);
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    assert_eq!(r.summary["instability"]["cause"], "energy_growth");
    let ratio = r.summary["instability"]["start_overlap_ratio"]
        .as_f64()
        .unwrap_or(0.0);
    assert!((ratio - 0.25).abs() < 1e-9, "{ratio}");
    assert!(
        r.stderr
            .contains("likely cause: particles start overlapping (each other or a wall) by up to 25 % of a radius"),
        "{}",
        r.stderr
    );
    assert_no_non_finite(&r.out);
    let o = dem()
        .args(["plan", "--threads", "1"])
        .arg(dir.join("case.dem"))
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("W0306") && err.contains("overlaps reached 25.0 % of a radius"),
        "{err}"
    );
}

/// A sphere thrown at 2 m/s onto a floor through a linear spring of 1 N/m: it sinks past half
/// its radius (v√(m/k) ≈ 19 mm against a 2 mm radius). The material's 5 MPa would also be too
/// soft under Hertz, but no law reads it: the diagnosis names the laws with a stiffness of
/// their own and the spring as the remedy, not a stiffer Young's modulus as it did before.
#[test]
fn a_soft_spring_law_is_blamed_and_not_the_young_modulus() {
    let case = r#"case soft
gravity = (0, 0, -9.81) m/s^2
material rock { density = 2600 kg/m^3, young = 5 MPa, poisson = 0.25 }
material steel { density = 7800 kg/m^3, young = 200 GPa, poisson = 0.3 }
pair rock ~ rock { law = linear_spring_dashpot, restitution = 0.4, friction = 0.5, kn = 1 N/m }
pair rock ~ steel { law = linear_spring_dashpot, restitution = 0.4, friction = 0.3, kn = 1 N/m }
shape ball = sphere { radius = 2 mm }
domain box { min = (-10, -10, -10) mm, max = (10, 10, 10) mm }
wall floor = plane { point = (0, 0, 0) mm, normal = (0, 0, 1), material = steel }
particles c {
    shape = ball
    material = rock
    lattice { spacing = 6 mm, margin = 1.5 mm, count = 1, region = box { min = (-2, -2, 2.5) mm, max = (2, 2, 8) mm } }
    velocity = (0, 0, -2) m/s
}
schedule {
    dt = 10 us
    run 10 ms
}
"#;
    let dir = tmp("soft_spring");
    let r = run(&dir, case, &[]);
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    assert_eq!(r.summary["instability"]["cause"], "overlap");
    assert!(
        r.stderr.contains(
            "likely cause: the contact laws of rock ~ rock (`linear_spring_dashpot`) and rock ~ steel (`linear_spring_dashpot`) set their own stiffness, so the Hertz estimates of the materials do not apply: stiffen the spring"
        ),
        "{}",
        r.stderr
    );
    assert!(!r.stderr.contains("young ≥"), "{}", r.stderr);
}

/// A cube dropped onto a free corner of an open square plate (an STL of two triangles), in
/// eight orientations: each run ends `ok` with overlaps of a few per cent of the bounding
/// radius (Hertz at 1.5 m/s on a 5 MPa rock: about 10 %). Before, three of the eight jumped
/// in one step to an overlap of twice the radius, the normal pointing down: the edge or vertex
/// sub-problem of `mesh_convex` took the direction through the cube's own top to the plate's
/// far side, which an open plate's free edges and corners allow.
#[test]
fn a_cube_landing_on_a_free_corner_of_a_mesh_stays_in_range() {
    let plate = "solid plate
 facet normal 0 0 1
  outer loop
   vertex -20 -20 0
   vertex 20 -20 0
   vertex 20 20 0
  endloop
 endfacet
 facet normal 0 0 1
  outer loop
   vertex -20 -20 0
   vertex 20 20 0
   vertex -20 20 0
  endloop
 endfacet
endsolid plate
";
    let case = r#"case corner
param seed = 1
gravity = (0, 0, -9.81) m/s^2
material rock { density = 2600 kg/m^3, young = 5 MPa, poisson = 0.25 }
material steel { density = 7800 kg/m^3, young = 200 GPa, poisson = 0.3 }
pair rock ~ rock { law = hertz_mindlin, restitution = 0.4, friction = 0.5 }
pair rock ~ steel { law = hertz_mindlin, restitution = 0.4, friction = 0.3 }
shape cube = polyhedron {
    vertices = [(-1.5, -1.5, -1.5) mm, (1.5, -1.5, -1.5) mm, (-1.5, 1.5, -1.5) mm, (1.5, 1.5, -1.5) mm,
                (-1.5, -1.5, 1.5) mm, (1.5, -1.5, 1.5) mm, (-1.5, 1.5, 1.5) mm, (1.5, 1.5, 1.5) mm]
}
domain box { min = (-30, -30, -30) mm, max = (30, 30, 30) mm }
wall floor = mesh { file = "plate.stl", scale = 0.001, material = steel }
particles c {
    shape = cube
    material = rock
    orientation = random { seed = seed }
    velocity = (-0.3, 0, -1.5) m/s
    file { path = "start.txt" }
}
schedule {
    dt = 20 us
    run 10 ms
}
"#;
    let dir = tmp("corner");
    std::fs::write(dir.join("plate.stl"), plate).expect("write");
    std::fs::write(dir.join("start.txt"), "-0.0198 -0.0198 0.0035 0 0 0\n").expect("write");
    std::fs::write(dir.join("case.dem"), case).expect("write");
    for seed in 1..=8 {
        let out = dir.join(format!("out{seed}"));
        let o = dem()
            .args([
                "run",
                "--threads",
                "1",
                "--set",
                &format!("seed={seed}"),
                "--out",
            ])
            .arg(&out)
            .arg(dir.join("case.dem"))
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "seed {seed}: {err}");
        let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
        let s: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        let ratio = s["max_overlap_ratio"].as_f64().unwrap_or(f64::NAN);
        assert!(ratio < 0.15, "seed {seed}: overlap {ratio}");
    }
}

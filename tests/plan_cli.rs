//! `dem plan` end to end: one JSON object for CI, warnings with codes and spans into the case,
//! exit codes, and no simulation output written.

use std::path::PathBuf;
use std::process::Command;

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dem-plan-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn case(dt: &str) -> String {
    format!(
        r#"case probe
gravity = (0, 0, -9.81) m/s^2
material glass {{ density = 2500 kg/m^3, young = 50 MPa, poisson = 0.3 }}
pair glass ~ glass {{ law = hertz_mindlin, restitution = 0.5, friction = 0.5 }}
shape bead = sphere {{ radius = 1 mm }}
domain box {{ min = (0, 0, 0) mm, max = (20, 20, 20) mm, walls = glass }}
particles beads {{
    shape = bead
    material = glass
    lattice {{ spacing = 2.2 mm, count = 200 }}
}}
schedule {{
    dt = {dt}
    run 10 ms
    every 1 ms: write vtk "beads"
}}
"#
    )
}

fn plan_json(src: &str, name: &str, extra: &[&str]) -> (Option<i32>, serde_json::Value, PathBuf) {
    let dir = tmp(name);
    let f = dir.join("probe.dem");
    std::fs::write(&f, src).expect("write");
    let out = dem()
        .current_dir(&dir)
        .args(["plan", "--format", "json", "--threads", "1"])
        .args(extra)
        .arg(&f)
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().count(), 1, "one JSON object: {text}");
    let v: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    (out.status.code(), v, dir)
}

/// A sound case: the report has the pipeline, the law, the time-step fractions (checked against
/// the Rayleigh formula here), the probe's figures; no warnings; nothing is written.
#[test]
fn plan_reports_pipeline_time_step_and_probe_without_writing() {
    let (code, v, dir) = plan_json(&case("2 us"), "ok", &[]);
    assert_eq!(code, Some(0), "{v}");
    assert_eq!(v["case"], "probe");
    assert_eq!(v["laws"][0]["law"], "hertz_mindlin");
    assert_eq!(v["laws"][0]["history"], true);
    assert_eq!(v["shape_pairs"][0]["kernel"], "sphere–sphere, analytic");
    // Identical spheres: the single-radius fast path is listed among the reductions.
    assert!(v["reductions"]
        .as_array()
        .expect("array")
        .iter()
        .any(|r| r["what"] == "spheres"
            && r["why"]
                .as_str()
                .is_some_and(|w| w.contains("single-radius fast path"))));
    let g = &v["timestep"]["groups"][0];
    // T_R = π R √(ρ/G) / (0.1631 ν + 0.8766), G = E / (2 (1 + ν)).
    let gm: f64 = 50e6 / 2.6;
    let tr = std::f64::consts::PI * 1e-3 * (2500.0 / gm).sqrt() / (0.1631 * 0.3 + 0.8766);
    let frac = g["dt_over_rayleigh"].as_f64().expect("number");
    assert!((frac - 2e-6 / tr).abs() < 1e-12, "{frac}");
    assert!(v["warnings"].as_array().expect("array").is_empty(), "{v}");
    let p = &v["probe"];
    assert_eq!(p["steps"], 300);
    assert_eq!(p["schedule_steps"], 5000);
    assert_eq!(p["particles"], 200);
    assert_eq!(p["vtk_frames"], 11);
    assert!(p["vtk_frame_bytes"].as_u64().expect("number") > 200 * 10);
    assert!(p["projected_wall_s"].as_f64().expect("number") > 0.0);
    // The probe writes nothing: no output folder appears.
    let entries: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name())
        .collect();
    assert_eq!(entries.len(), 1, "{entries:?}");
}

/// A time step of 30 % of the Rayleigh time draws W0301, pointing at the `dt` statement, with
/// the material as a second label and a suggested bound; `--deny-warnings` makes it exit 4.
#[test]
fn a_long_time_step_warns_with_a_span() {
    let gm: f64 = 50e6 / 2.6;
    let tr = std::f64::consts::PI * 1e-3 * (2500.0 / gm).sqrt() / (0.1631 * 0.3 + 0.8766);
    let dt = format!("{:.4} us", 0.3 * tr * 1e6);
    let src = case(&dt);
    let (code, v, _) = plan_json(&src, "long", &[]);
    assert_eq!(code, Some(0));
    let w: Vec<&serde_json::Value> = v["warnings"]
        .as_array()
        .expect("array")
        .iter()
        .filter(|w| w["code"] == "W0301")
        .collect();
    assert_eq!(w.len(), 1, "{v}");
    let s = w[0]["span"]["start"].as_u64().expect("start") as usize;
    let e = w[0]["span"]["end"].as_u64().expect("end") as usize;
    assert!(src[s..e].starts_with("dt = "), "span on `{}`", &src[s..e]);
    assert!(w[0]["message"]
        .as_str()
        .expect("message")
        .contains("0.30× the Rayleigh time of material glass"));
    assert!(w[0]["help"].as_str().expect("help").contains("dt = auto"));
    let (code, _, _) = plan_json(&src, "deny", &["--deny-warnings"]);
    assert_eq!(code, Some(4));
}

/// A soft material draws W0303 (its Hertz overlap at the impact speed, and a stiffer
/// modulus as the remedy) only where a law of that material reads the moduli: a linear
/// spring of its own stiffness does not care about Young's modulus.
#[test]
fn a_soft_material_warns_only_under_a_hertz_law() {
    let codes = |src: &str, name: &str| -> Vec<String> {
        let (_, v, _) = plan_json(src, name, &[]);
        v["warnings"]
            .as_array()
            .expect("array")
            .iter()
            .filter_map(|w| w["code"].as_str().map(str::to_string))
            .collect()
    };
    let soft = case("2 us").replace("young = 50 MPa", "young = 0.5 MPa");
    assert!(codes(&soft, "soft_hertz").contains(&"W0303".to_string()));
    let spring = soft.replace("law = hertz_mindlin", "law = linear_spring_dashpot");
    assert!(!codes(&spring, "soft_spring").contains(&"W0303".to_string()));
}

/// `dt = auto` with a law that never reads `young_eff` (a spring of its own stiffness): the
/// Hertz-based estimate draws W0311 on the `dt` statement, with the pair as a label; a
/// Hertz law, or a fixed dt, does not.
#[test]
fn auto_dt_with_a_law_of_its_own_stiffness_warns() {
    let src = case("auto").replace(
        "law = hertz_mindlin, restitution = 0.5, friction = 0.5",
        "law = linear_spring_dashpot, kn = 2e4 N/m, restitution = 0.5, friction = 0.5",
    );
    let (_, v, _) = plan_json(&src, "auto-lsd", &[]);
    let w = v["warnings"]
        .as_array()
        .expect("array")
        .iter()
        .find(|w| w["code"] == "W0311")
        .cloned()
        .unwrap_or_else(|| panic!("no W0311 in {v}"));
    let m = w["message"].as_str().expect("message");
    assert!(
        m.contains("law `linear_spring_dashpot` of glass ~ glass does not read `young_eff`"),
        "{m}"
    );
    let s = w["span"]["start"].as_u64().expect("start") as usize;
    let e = w["span"]["end"].as_u64().expect("end") as usize;
    assert_eq!(&src[s..e], "dt = auto", "{w}");
    let (_, v, _) = plan_json(&case("auto"), "auto-hertz", &[]);
    assert!(
        !v["warnings"]
            .as_array()
            .expect("array")
            .iter()
            .any(|w| w["code"] == "W0311"),
        "{v}"
    );
    let fixed = src.replace("dt = auto", "dt = 2 us");
    let (_, v, _) = plan_json(&fixed, "fixed-lsd", &[]);
    assert!(
        !v["warnings"]
            .as_array()
            .expect("array")
            .iter()
            .any(|w| w["code"] == "W0311"),
        "{v}"
    );
}

/// A case with errors is not planned: exit 1.
#[test]
fn a_broken_case_is_not_planned() {
    let src = case("2 us").replace("poisson = 0.3", "poisson = 0.7");
    let dir = tmp("broken");
    let f = dir.join("b.dem");
    std::fs::write(&f, src).expect("write");
    let out = dem().arg("plan").arg(&f).output().expect("runs");
    assert_eq!(out.status.code(), Some(1));
}

/// A probe that blows up says why, as `dem run` does: the likely cause (here a time step
/// eight times the Rayleigh time) and the fix.
#[test]
fn an_unstable_probe_names_its_likely_cause() {
    let src = case("1 ms").replace("young = 50 MPa", "young = 5 MPa");
    let dir = tmp("unstable");
    let f = dir.join("u.dem");
    std::fs::write(&f, src).expect("write");
    let out = dem()
        .args(["plan", "--threads", "1"])
        .arg(&f)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("error: the scene cannot run: unstable at step")
            && err.contains("likely cause: dt is")
            && err.contains("the Rayleigh time of material glass"),
        "{err}"
    );
}

/// Ellipsoids with polyhedra (error E0307 before the smooth–polyhedron kernel): the case
/// plans, the mixed pair names its kernel, and the probe runs the engine on the mixed scene.
#[test]
fn ellipsoids_with_polyhedra_get_the_mixed_kernel() {
    let src = case("2 us")
        .replace(
            "shape bead = sphere { radius = 1 mm }",
            "shape bead = polyhedron { vertices = [(-1, -1, -1) mm, (1, -1, -1) mm, (-1, 1, -1) mm, (1, 1, -1) mm, (-1, -1, 1) mm, (1, -1, 1) mm, (-1, 1, 1) mm, (1, 1, 1) mm] }\nshape egg = ellipsoid { semi_axes = (2, 1, 1) mm }",
        )
        .replace(
            "lattice { spacing = 2.2 mm, count = 200 }",
            "lattice { region = box { min = (0, 0, 0) mm, max = (20, 20, 9) mm }, spacing = 4.5 mm, count = 12 }\n}\nparticles eggs {\n    shape = egg\n    material = glass\n    lattice { region = box { min = (0, 0, 11) mm, max = (20, 20, 20) mm }, spacing = 4.5 mm, count = 12 }",
        );
    let (code, v, _) = plan_json(&src, "mixed", &[]);
    assert_eq!(code, Some(0), "{v}");
    let pairs = v["shape_pairs"].as_array().expect("shape pairs");
    let mixed = pairs
        .iter()
        .find(|p| p["a"] == "bead" && p["b"] == "egg")
        .unwrap_or_else(|| panic!("no bead–egg pair in {v}"));
    let k = mixed["kernel"].as_str().expect("kernel");
    assert!(
        k.starts_with(
            "polyhedron–ellipsoid: separating-axis gap maximised over the polyhedron's faces"
        ),
        "{k}"
    );
    assert!(v["probe"]["steps"].as_u64().unwrap_or(0) > 0, "{v}");
}

/// A polyhedron case plans with the separating-axis kernel and the vertex–plane wall kernel,
/// and its probe runs (the engine builds and steps polyhedra).
#[test]
fn polyhedra_get_their_kernels() {
    let src = case("2 us")
        .replace(
            "shape bead = sphere { radius = 1 mm }",
            "shape bead = polyhedron { vertices = [(-1, -1, -1) mm, (1, -1, -1) mm, (-1, 1, -1) mm, (1, 1, -1) mm, (-1, -1, 1) mm, (1, -1, 1) mm, (-1, 1, 1) mm, (1, 1, 1) mm] }",
        )
        .replace(
            "spacing = 2.2 mm, count = 200",
            "spacing = 4.5 mm, count = 20",
        );
    let (code, v, _) = plan_json(&src, "poly", &[]);
    assert_eq!(code, Some(0), "{v}");
    let k = v["shape_pairs"][0]["kernel"].as_str().expect("kernel");
    assert!(
        k.starts_with("polyhedron–polyhedron: separating-axis test"),
        "{k}"
    );
    assert!(v["shape_pairs"][1]["kernel"]
        .as_str()
        .expect("kernel")
        .starts_with("polyhedron–plane: exact"));
    assert!(v["probe"]["steps"].as_u64().unwrap_or(0) > 0, "{v}");
    // In a drum a cube meets the wall exactly (`polytope::poly_cylinder`): the plan names
    // the kernel, and no W0309 (retired) is given.
    let src = src.replace(
        "particles beads",
        "wall drum = cylinder { center = (10, 10, 10) mm, axis = (0, 0, 1), radius = 15 mm, inside = true, material = glass }\nparticles beads",
    );
    let (_, v, _) = plan_json(&src, "poly-drum", &[]);
    assert!(
        !v["warnings"]
            .as_array()
            .expect("array")
            .iter()
            .any(|w| w["code"] == "W0309"),
        "{v}"
    );
    assert!(
        v["shape_pairs"]
            .as_array()
            .expect("array")
            .iter()
            .any(|p| p["kernel"]
                .as_str()
                .is_some_and(|k| k.starts_with("polyhedron–cylinder: exact"))),
        "{v}"
    );
    // A rounded hull of 120 points (a golden-spiral sphere): above 64 vertices, W0310 on
    // the shape's name.
    let n = 120;
    let pts: Vec<String> = (0..n)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = k as f64 * 2.399_963_229_728_653;
            format!("({:.6}, {:.6}, {:.6}) mm", r * phi.cos(), r * phi.sin(), z)
        })
        .collect();
    let src = case("2 us")
        .replace(
            "shape bead = sphere { radius = 1 mm }",
            &format!(
                "shape bead = polyhedron {{ vertices = [{}] }}",
                pts.join(", ")
            ),
        )
        .replace(
            "spacing = 2.2 mm, count = 200",
            "spacing = 4.5 mm, count = 20",
        );
    let (_, v, _) = plan_json(&src, "poly-round", &[]);
    let w = v["warnings"]
        .as_array()
        .expect("array")
        .iter()
        .find(|w| w["code"] == "W0310")
        .cloned()
        .unwrap_or_else(|| panic!("no W0310 in {v}"));
    let m = w["message"].as_str().expect("message");
    assert!(m.starts_with("polyhedron bead has 120 vertices"), "{m}");
    assert!(m.contains("the cost of its contacts grows"), "{m}");
    let s = w["span"]["start"].as_u64().expect("start") as usize;
    let e = w["span"]["end"].as_u64().expect("end") as usize;
    assert_eq!(&src[s..e], "bead", "{w}");
}

/// An ellipsoid case: the plan names the exact-surface kernels; a superquadric beyond the
/// tested range (aspect 6, blockiness 10) draws W0308 on the shape's name, and no W0309 in
/// a tight drum (it meets cylinders exactly, as polyhedra do).
#[test]
fn exact_shapes_get_their_kernels_and_range_warnings() {
    let src = case("2 us")
        .replace(
            "shape bead = sphere { radius = 1 mm }",
            "shape bead = ellipsoid { semi_axes = (2, 1, 1) mm }",
        )
        .replace(
            "spacing = 2.2 mm, count = 200",
            "spacing = 4.5 mm, count = 20",
        );
    let (code, v, _) = plan_json(&src, "ell", &[]);
    assert_eq!(code, Some(0), "{v}");
    let k = v["shape_pairs"][0]["kernel"].as_str().expect("kernel");
    assert!(
        k.starts_with("ellipsoid–ellipsoid: separating-axis Newton"),
        "{k}"
    );
    assert!(v["shape_pairs"][1]["kernel"]
        .as_str()
        .expect("kernel")
        .starts_with("ellipsoid–plane: exact"));

    let src = case("2 us")
        .replace(
            "shape bead = sphere { radius = 1 mm }",
            "shape bead = superquadric { semi_axes = (3, 0.5, 0.5) mm, blockiness = (10, 10) }",
        )
        .replace("spacing = 2.2 mm, count = 200", "spacing = 6.5 mm, count = 8")
        .replace(
            "particles beads",
            "wall drum = cylinder { center = (10, 10, 10) mm, axis = (0, 0, 1), radius = 15 mm, inside = true, material = glass }\nparticles beads",
        );
    let (_, v, _) = plan_json(&src, "sq", &[]);
    let find = |code: &str| -> serde_json::Value {
        v["warnings"]
            .as_array()
            .expect("array")
            .iter()
            .find(|w| w["code"] == code)
            .cloned()
            .unwrap_or_else(|| panic!("no {code} in {v}"))
    };
    let span_text = |w: &serde_json::Value| {
        let s = w["span"]["start"].as_u64().expect("start") as usize;
        let e = w["span"]["end"].as_u64().expect("end") as usize;
        src[s..e].to_string()
    };
    let w = find("W0308");
    assert_eq!(span_text(&w), "bead");
    let m = w["message"].as_str().expect("message");
    assert!(m.contains("aspect ratio 6.00, blockiness 10.000"), "{m}");
    // The superquadric meets the drum exactly (`contact_sq::cylinder_overlap`): no W0309,
    // though its tangent plane would err by L²/(2R) = (3 mm)² / 30 mm, 60 % of its 0.5 mm
    // semi-axis.
    assert!(
        !v["warnings"]
            .as_array()
            .expect("array")
            .iter()
            .any(|w| w["code"] == "W0309"),
        "{v}"
    );
}

/// The memory estimate: the engine's per-item model of the probe's own state against the
/// measured peak of S1 (20 000 beads). The model leaves out vector growth slack and transient
/// buffers, so it reads low: 0.6–1.05 of the measured peak (measured 0.76). The schedule's
/// estimate, for a settled bed of every particle plus one VTK frame, is larger still.
#[test]
fn memory_estimate_tracks_the_measured_peak() {
    let case = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/settle.dem");
    let out = dem()
        .args(["plan", "--format", "json", "--threads", "1"])
        .arg(&case)
        .output()
        .expect("runs");
    let v: serde_json::Value =
        serde_json::from_str(&String::from_utf8_lossy(&out.stdout)).expect("JSON");
    let p = &v["probe"];
    let peak = p["peak_memory_bytes"].as_f64().expect("peak");
    let now = p["estimated_memory_now_bytes"].as_f64().expect("estimate");
    let end = p["estimated_peak_memory_bytes"].as_f64().expect("estimate");
    assert_eq!(p["schedule_particles"], 20000);
    let r = now / peak;
    assert!(
        (0.6..=1.05).contains(&r),
        "estimate {now} vs measured {peak}: {r}"
    );
    assert!(end > now, "{end} vs {now}");
}

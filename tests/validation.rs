//! Validation of the released pipeline against theory and published results (issue 3,
//! "Validation"). Every test writes a `.dem` case as text, checks it with
//! `dem_compiler::check_source`, assembles its contact laws with the JIT-compiled stdlib `.dem`
//! laws (`LawEngine::Jit`, `Specialise::PerPair`, exactly what `dem run` does), builds a
//! `dem_runtime::Simulation` and steps it, then compares with theory. Each assertion states
//! its tolerance and where the tolerance comes from.
//!
//! Tests:
//! - Chung & Ooi (2011) benchmark tests 1–4 (`shared/reference/chung_ooi.md`): elastic
//!   sphere–sphere and sphere–plane impact against Hertz theory, restitution e = 0.2 … 1.0,
//!   oblique impact at 5° … 85° against rigid-body impulse theory in the gross-sliding regime;
//! - a sphere on an incline: rolling without slip (a = 5/7 g sin θ) and sliding
//!   (a = g (sin θ − μ cos θ));
//! - energy conservation with e = 1 and μ = 0 over 10⁵ steps (kinetic + potential + Hertz
//!   elastic energy);
//! - the packing fraction of a settled bed of frictional spheres (μ = 0.5).
//!
//! "Rigid" planes (Chung & Ooi tests 2–4). The theory is that of a sphere of modulus E and
//! Poisson ratio ν on a rigid plane: E* = E/(1 − ν²), G* = E/(2(2 − ν)(1 + ν)) = G/(2 − ν).
//! The engine forms E* = 1/((1 − ν₁²)/E₁ + (1 − ν₂²)/E₂) and G* likewise from both materials,
//! so here sphere and wall are both given 2 E (and the sphere's ν): then E* and G* are *exactly*
//! the rigid-plane values of a sphere of modulus E (the LIGGGHTS-PFM choice in
//! `shared/reference/chung_ooi.md`; Yade's 1000 × E wall would leave a 0.1 % error in E*). A
//! sphere's own modulus enters nothing else in a one-sphere scene but the time step, which the
//! tests set themselves.

use dem_compiler::kernels::{assemble, LawEngine, Specialise};
use dem_compiler::{check_source, Options};
use dem_runtime::math::Vec3;
use dem_runtime::scene::TimeStep;
use dem_runtime::Simulation;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------------
// Pipeline helpers
// ---------------------------------------------------------------------------------------------

/// A fresh temporary folder for one test's case files.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dem-validation-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// A number as case-language text, exactly (Rust's shortest round-trip form, `1.5e-7`).
fn num(x: f64) -> String {
    format!("{x:e}")
}

/// Writes a particle state file (`x y z vx vy vz wx wy wz` per line, SI) into `dir`.
fn write_particles(dir: &Path, file: &str, rows: &[([f64; 3], [f64; 3], [f64; 3])]) {
    let mut s = String::from("# x y z vx vy vz wx wy wz (SI)\n");
    for (p, v, w) in rows {
        for x in p.iter().chain(v).chain(w) {
            s.push_str(&format!("{x:.17e} "));
        }
        s.push('\n');
    }
    std::fs::write(dir.join(file), s).expect("write particle file");
}

/// A case compiled and built as `dem run` does it.
struct Built {
    sim: Simulation,
    dt: f64,
}

/// Checks `src` (paths relative to `dir`), lowers it, JIT-compiles its laws and builds the
/// simulation. Panics with the rendered diagnostics if the case does not check.
fn build(name: &str, src: &str, dir: &Path) -> Built {
    let checked = check_source(
        src.as_bytes(),
        &Options {
            overrides: vec![],
            base_dir: Some(dir.to_path_buf()),
        },
    );
    let rendered: Vec<String> = checked
        .diagnostics
        .iter()
        .map(|d| d.render(name, src, false))
        .collect();
    assert!(
        !checked.has_errors(),
        "case {name} does not check:\n{}\n--- case ---\n{src}",
        rendered.join("\n")
    );
    // Warnings are not expected either: they would mean the case says something it does not
    // mean (an unused pair parameter, an unused material …).
    assert!(
        rendered.is_empty(),
        "case {name} has warnings:\n{}",
        rendered.join("\n")
    );
    let mut scene = checked.scene.expect("a checked case has a scene");
    dem_compiler::plan::reduce(&mut scene);
    let dt = match scene.schedule.dt {
        TimeStep::Fixed(dt) => dt,
        TimeStep::Auto => dem_compiler::timestep::auto_dt(&scene).expect("auto dt"),
    };
    let laws = assemble(&scene, &checked.laws, LawEngine::Jit, Specialise::PerPair)
        .expect("laws assemble")
        .laws;
    let sim = Simulation::new(&scene, laws, dt, Path::new("")).expect("simulation builds");
    Built { sim, dt }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn sphere_mass(rho: f64, r: f64) -> f64 {
    rho * 4.0 / 3.0 * PI * r.powi(3)
}

// ---------------------------------------------------------------------------------------------
// Hertz theory and impacts
// ---------------------------------------------------------------------------------------------

/// Hertz elastic impact (Johnson 1985, *Contact Mechanics*, §11.1) at
/// relative normal approach speed `v`: δ_max = (15 m* v² / (16 E* √R*))^{2/5},
/// F_max = (4/3) E* √R* δ_max^{3/2}, t_c = 2.9432 δ_max / v, where
/// 2.9432 = 2 ∫₀¹ (1 − x^{5/2})^{−1/2} dx = (4/5) √π Γ(2/5) / Γ(9/10).
/// Returns (t_c, δ_max, F_max).
fn hertz(mstar: f64, rstar: f64, estar: f64, v: f64) -> (f64, f64, f64) {
    let dmax = (15.0 * mstar * v * v / (16.0 * estar * rstar.sqrt())).powf(0.4);
    let fmax = 4.0 / 3.0 * estar * rstar.sqrt() * dmax.powf(1.5);
    (HERTZ_TC * dmax / v, dmax, fmax)
}

/// 2 ∫₀¹ (1 − x^{5/2})^{−1/2} dx, evaluated in [`hertz_constant_is_2_9432`].
const HERTZ_TC: f64 = 2.943_275_18;

/// E* of two materials, as the engine forms it (and as Johnson defines it).
fn young_eff(e1: f64, nu1: f64, e2: f64, nu2: f64) -> f64 {
    1.0 / ((1.0 - nu1 * nu1) / e1 + (1.0 - nu2 * nu2) / e2)
}

/// What one impact gives: contact time (from the zero crossings of the geometric overlap,
/// interpolated linearly between steps), peak overlap, peak force on particle 0, and the
/// velocity and spin of particle 0 after the contact.
#[derive(Debug)]
struct Impact {
    contact_time: f64,
    max_overlap: f64,
    max_force: f64,
    vel: Vec3,
    omega: Vec3,
}

/// Steps `sim` through one impact. `overlap` is the geometric overlap (negative: a gap)
/// computed from the particle positions. The engine's contact list is checked against it.
fn run_impact(
    sim: &mut Simulation,
    max_steps: usize,
    overlap: impl Fn(&Simulation) -> f64,
) -> Impact {
    let dt = sim.dt();
    let mut prev = overlap(sim);
    assert!(prev < 0.0, "the bodies start apart");
    let (mut t_in, mut t_out) = (None, None);
    let (mut dmax, mut fmax) = (0.0f64, 0.0f64);
    for k in 1..=max_steps {
        sim.step().expect("step");
        let d = overlap(sim);
        let t = k as f64 * dt;
        // The engine's contact list agrees with the geometry (away from round-off at δ = 0).
        if d.abs() > 1e-9 * dmax.max(1e-12) {
            assert_eq!(
                !sim.contacts().is_empty(),
                d > 0.0,
                "step {k}: δ = {d}, contacts {:?}",
                sim.contacts().len()
            );
        }
        if d > 0.0 {
            if t_in.is_none() {
                t_in = Some(t - dt * d / (d - prev));
            }
            dmax = dmax.max(d);
            fmax = fmax.max(sim.particles().force[0].norm());
        } else if prev > 0.0 && t_in.is_some() {
            t_out = Some(t - dt * d / (d - prev));
            // This step's force evaluation found no contact, so its closing half kick added
            // nothing: the velocities are final.
            break;
        }
        prev = d;
    }
    let (t_in, t_out) = (
        t_in.expect("the contact began"),
        t_out.expect("the contact ended"),
    );
    let p = sim.particles();
    Impact {
        contact_time: t_out - t_in,
        max_overlap: dmax,
        max_force: fmax,
        vel: p.vel[0],
        omega: p.omega[0],
    }
}

#[test]
fn hertz_constant_is_2_9432() {
    // 2 ∫₀¹ (1 − x^{5/2})^{−1/2} dx with x = 1 − u² (removes the end singularity):
    // = 2 ∫₀¹ 2u (1 − (1 − u²)^{5/2})^{−1/2} du, Simpson's rule on 20 000 intervals.
    let f = |u: f64| {
        if u == 0.0 {
            // limit: 1 − (1 − u²)^{5/2} ≈ (5/2) u², so 2u / √((5/2) u²) = 2/√(5/2)
            2.0 / (2.5f64).sqrt()
        } else {
            2.0 * u / (1.0 - (1.0 - u * u).powf(2.5)).sqrt()
        }
    };
    let n = 20_000;
    let h = 1.0 / n as f64;
    let mut s = f(0.0) + f(1.0);
    for i in 1..n {
        s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    let c = 2.0 * s * h / 3.0;
    // Tolerance 1e-7: Simpson's error at this resolution is far below it, and the constant is
    // quoted to 9 digits ((4/5) √π Γ(2/5)/Γ(9/10) = 2.9432752; Johnson 1985 rounds to 2.94).
    assert!((c - HERTZ_TC).abs() < 1e-7, "2∫ = {c}");
}

/// A case with one particle group placed from `balls.txt` and the given walls.
#[allow(clippy::too_many_arguments)]
fn impact_case(
    name: &str,
    (rho, young, nu): (f64, f64, f64),
    wall_young: Option<f64>,
    radius: f64,
    restitution: f64,
    friction: f64,
    half_box: f64,
    dt: f64,
) -> String {
    let mut s = format!(
        "case {name}\n\
         material ball {{ density = {} kg/m^3, young = {} Pa, poisson = {} }}\n\
         pair ball ~ ball {{ law = hertz_mindlin, restitution = {}, friction = {} }}\n\
         shape s = sphere {{ radius = {} m }}\n\
         domain box {{ min = (-{h}, -{h}, -{h}) m, max = ({h}, {h}, {h}) m }}\n\
         particles balls {{ shape = s, material = ball, file {{ path = \"balls.txt\" }} }}\n\
         schedule {{\n    dt = {} s\n    run 1 s\n}}\n",
        num(rho),
        num(young),
        num(nu),
        num(restitution),
        num(friction),
        num(radius),
        num(dt),
        h = num(half_box),
    );
    if let Some(ew) = wall_young {
        s.push_str(&format!(
            "material plate {{ density = {} kg/m^3, young = {} Pa, poisson = {} }}\n\
             pair ball ~ plate {{ law = hertz_mindlin, restitution = {}, friction = {} }}\n\
             wall floor = plane {{ point = (0, 0, 0) m, normal = (0, 0, 1), material = plate }}\n",
            num(rho),
            num(ew),
            num(nu),
            num(restitution),
            num(friction),
        ));
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Chung & Ooi test 1: elastic normal impact of two identical spheres
// ---------------------------------------------------------------------------------------------

#[test]
fn chung_ooi_1_two_identical_spheres_head_on() {
    // R = 10 mm, ±10 m/s head-on, e = 1 (chung_ooi.md test 1); glass and limestone.
    let (r, v) = (0.010, 10.0);
    for (label, mat) in [
        ("glass", (2800.0, 48e9, 0.20)),
        ("limestone", (2500.0, 20e9, 0.25)),
    ] {
        let (rho, young, nu) = mat;
        let m = sphere_mass(rho, r);
        let estar = young_eff(young, nu, young, nu);
        let (tc, dmax, fmax) = hertz(m / 2.0, r / 2.0, estar, 2.0 * v);
        let dt = tc / 1000.0;
        let dir = tmp(&format!("co1-{label}"));
        let gap = 3.0 * v * dt;
        write_particles(
            &dir,
            "balls.txt",
            &[
                ([-r - gap, 0.0, 0.0], [v, 0.0, 0.0], [0.0; 3]),
                ([r + gap, 0.0, 0.0], [-v, 0.0, 0.0], [0.0; 3]),
            ],
        );
        let src = impact_case("co1", mat, None, r, 1.0, 0.0, 0.1, dt);
        let mut b = build("co1.dem", &src, &dir);
        assert_eq!(b.sim.particles().len(), 2);
        let out = run_impact(&mut b.sim, 10_000, |s| {
            let p = &s.particles().pos;
            2.0 * r - (p[1] - p[0]).norm()
        });
        eprintln!(
            "Chung & Ooi 1 ({label}): t_c {:.6e} s (Hertz {tc:.6e}, err {:.2e}), δ_max {:.6e} m \
             (Hertz {dmax:.6e}, err {:.2e}), F_max {:.6e} N (Hertz {fmax:.6e}, err {:.2e}), \
             v_out {:.6} m/s",
            out.contact_time,
            rel(out.contact_time, tc),
            out.max_overlap,
            rel(out.max_overlap, dmax),
            out.max_force,
            rel(out.max_force, fmax),
            out.vel.x
        );
        // Tolerance 0.1 %. Source: with e = 1 the law is the Hertz force exactly, so the only
        // error is the time discretisation at t_c/dt = 1000: velocity Verlet's O((dt/t_c)²)
        // and the sampling of the (flat) peak, both ~1e-6 (measured: 5e-7); the zero
        // crossings are interpolated between steps, good to O((dt/t_c)²) as well. 0.1 % is
        // well inside the accuracy to which Chung & Ooi (2011) compare codes with theory.
        assert!(
            rel(out.contact_time, tc) < 1e-3,
            "{label}: t_c {out:?} vs {tc}"
        );
        assert!(
            rel(out.max_overlap, dmax) < 1e-3,
            "{label}: δ_max {out:?} vs {dmax}"
        );
        assert!(
            rel(out.max_force, fmax) < 1e-3,
            "{label}: F_max {out:?} vs {fmax}"
        );
        // e = 1: the sphere rebounds with the speed it came in with. Tolerance 1e-4: energy is
        // conserved by velocity Verlet up to O((dt/t_c)²) over one contact.
        assert!(rel(-out.vel.x, v) < 1e-4, "{label}: rebound {out:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// Chung & Ooi test 2: elastic normal impact of a sphere on a rigid plane
// ---------------------------------------------------------------------------------------------

#[test]
fn chung_ooi_2_sphere_on_rigid_plane() {
    // R = 0.10 m, 0.2 m/s, e = 1, μ = 0 (chung_ooi.md test 2); Al alloy and Mg alloy.
    let (r, v) = (0.10, 0.2);
    for (label, mat) in [
        ("al_alloy", (2699.0, 70e9, 0.30)),
        ("mg_alloy", (1800.0, 40e9, 0.35)),
    ] {
        let (rho, young, nu) = mat;
        let m = sphere_mass(rho, r);
        // Rigid plane: E* = E/(1 − ν²) (module comment: both bodies get 2 E).
        let estar = young / (1.0 - nu * nu);
        assert!(rel(young_eff(2.0 * young, nu, 2.0 * young, nu), estar) < 1e-15);
        let (tc, dmax, fmax) = hertz(m, r, estar, v);
        let dt = tc / 1000.0;
        let dir = tmp(&format!("co2-{label}"));
        write_particles(
            &dir,
            "balls.txt",
            &[([0.0, 0.0, r + 3.0 * v * dt], [0.0, 0.0, -v], [0.0; 3])],
        );
        let src = impact_case(
            "co2",
            (rho, 2.0 * young, nu),
            Some(2.0 * young),
            r,
            1.0,
            0.0,
            1.0,
            dt,
        );
        let mut b = build("co2.dem", &src, &dir);
        let out = run_impact(&mut b.sim, 10_000, |s| r - s.particles().pos[0].z);
        eprintln!(
            "Chung & Ooi 2 ({label}): t_c {:.6e} s (Hertz {tc:.6e}, err {:.2e}), δ_max {:.6e} m \
             (Hertz {dmax:.6e}, err {:.2e}), F_max {:.6e} N (Hertz {fmax:.6e}, err {:.2e}), \
             v_out {:.6} m/s",
            out.contact_time,
            rel(out.contact_time, tc),
            out.max_overlap,
            rel(out.max_overlap, dmax),
            out.max_force,
            rel(out.max_force, fmax),
            out.vel.z
        );
        // Tolerances as in test 1 (same resolution t_c/dt = 1000, same reasoning).
        assert!(
            rel(out.contact_time, tc) < 1e-3,
            "{label}: t_c {out:?} vs {tc}"
        );
        assert!(
            rel(out.max_overlap, dmax) < 1e-3,
            "{label}: δ_max {out:?} vs {dmax}"
        );
        assert!(
            rel(out.max_force, fmax) < 1e-3,
            "{label}: F_max {out:?} vs {fmax}"
        );
        assert!(rel(out.vel.z, v) < 1e-4, "{label}: rebound {out:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// Chung & Ooi test 3: normal impact with restitution
// ---------------------------------------------------------------------------------------------

#[test]
fn chung_ooi_3_restitution_on_plane() {
    // R = 2.5 mm on a plane at 3.9 m/s, e = 0.2 … 1.0, μ = 0 (chung_ooi.md test 3); Al oxide
    // and cast iron.
    let (r, v) = (0.0025, 3.9);
    for (label, mat) in [
        ("al_oxide", (4000.0, 380e9, 0.23)),
        ("cast_iron", (7000.0, 100e9, 0.25)),
    ] {
        let (rho, young, nu) = mat;
        let m = sphere_mass(rho, r);
        let (tc, _, _) = hertz(m, r, young / (1.0 - nu * nu), v);
        let dt = tc / 500.0;
        for k in 2..=10 {
            let e_in = k as f64 / 10.0;
            let dir = tmp(&format!("co3-{label}-{k}"));
            write_particles(
                &dir,
                "balls.txt",
                &[([0.0, 0.0, r + 3.0 * v * dt], [0.0, 0.0, -v], [0.0; 3])],
            );
            let src = impact_case(
                "co3",
                (rho, 2.0 * young, nu),
                Some(2.0 * young),
                r,
                e_in,
                0.0,
                0.05,
                dt,
            );
            let mut b = build("co3.dem", &src, &dir);
            let out = run_impact(&mut b.sim, 10_000, |s| r - s.particles().pos[0].z);
            let e_out = out.vel.z / v;
            eprintln!(
                "Chung & Ooi 3 ({label}): e_in {e_in:.1} e_out {e_out:.5} (err {:+.2e}), t_c/t_Hertz {:.4}",
                (e_out - e_in) / e_in,
                out.contact_time / tc
            );
            // Tolerance 0.5 % of e. Source: the damping γn = −2√(5/6) β √(Sn m*) with
            // β = ln e/√(ln² e + π²) (Tsuji et al. 1992 form, as in LIGGGHTS) makes the
            // restitution independent of the impact speed, but its β(e) is the linear-spring
            // relation with a prefactor fitted for Hertz, so the realised e differs from the
            // input by a small residual of the law itself, largest at small e (measured:
            // −0.17 % at e = 0.2, ≤ 0.04 % for e ≥ 0.3). The discretisation (t_c/dt = 500)
            // adds ~1e-6. Chung & Ooi's criterion is that the measured e equal the input.
            assert!(
                (e_out - e_in).abs() < 0.005 * e_in,
                "{label}: e_in {e_in} e_out {e_out}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Chung & Ooi test 4: oblique impact at constant speed, varying angle
// ---------------------------------------------------------------------------------------------

/// Rigid-body impulse theory of a sphere (I = 2/5 m R², no initial spin) hitting a rigid plane
/// with normal restitution `e` and Coulomb friction `mu`, in gross sliding throughout the
/// contact (Maw, Barber & Fawcett 1976, Wear 38, 101; Chung & Ooi 2011), at
/// incident angle θ from the normal, speed V, v_n = V cos θ, v_t = V sin θ:
///   normal impulse J_n = m (1 + e) v_n, tangential impulse J_t = μ J_n against the slip;
///   v_t' = v_t − μ (1 + e) v_n,  ω' = R J_t / I = (5/2) μ (1 + e) v_n / R,
///   contact-point slip after: v_t' − R ω' = v_t − (7/2) μ (1 + e) v_n,
/// so gross sliding lasts the whole contact iff tan θ ≥ (7/2) μ (1 + e). Then
///   tangential restitution of the contact point e_t = (v_t' − R ω')/v_t
///                                                   = 1 − (7/2) μ (1 + e)/tan θ,
///   rebound angle (of the centre's velocity, from the normal) tan θ' = (tan θ − μ(1 + e))/e.
struct Oblique {
    vt_out: f64,
    omega_out: f64,
    et: f64,
    rebound_deg: f64,
}

fn oblique_theory(theta: f64, v: f64, r: f64, mu: f64, e: f64) -> Oblique {
    let (vn, vt) = (v * theta.cos(), v * theta.sin());
    let vt_out = vt - mu * (1.0 + e) * vn;
    let omega_out = 2.5 * mu * (1.0 + e) * vn / r;
    Oblique {
        vt_out,
        omega_out,
        et: (vt_out - r * omega_out) / vt,
        rebound_deg: (vt_out / (e * vn)).atan().to_degrees(),
    }
}

#[test]
fn chung_ooi_4_oblique_impact_varying_angle() {
    // R = 2.5 mm on a plane, 3.9 m/s at 5° … 85° from the normal, μ = 0.092, e = 0.98
    // (chung_ooi.md test 4); Al oxide and Al alloy.
    let (r, v, mu, e) = (0.0025, 3.9, 0.092f64, 0.98f64);
    let threshold_deg = (3.5 * mu * (1.0 + e)).atan().to_degrees(); // 32.5°
    let mut checked = 0;
    for (label, mat) in [
        ("al_oxide", (4000.0, 380e9, 0.23)),
        ("al_alloy", (2700.0, 70e9, 0.33)),
    ] {
        let (rho, young, nu) = mat;
        let m = sphere_mass(rho, r);
        let (tc, _, _) = hertz(m, r, young / (1.0 - nu * nu), v);
        let dt = tc / 500.0;
        for k in 1..=17 {
            let deg = 5.0 * k as f64;
            let th = deg.to_radians();
            let dir = tmp(&format!("co4-{label}-{k}"));
            let z0 = r + 3.0 * v * dt;
            write_particles(
                &dir,
                "balls.txt",
                &[([0.0, 0.0, z0], [v * th.sin(), 0.0, -v * th.cos()], [0.0; 3])],
            );
            let src = impact_case(
                "co4",
                (rho, 2.0 * young, nu),
                Some(2.0 * young),
                r,
                e,
                mu,
                0.05,
                dt,
            );
            let mut b = build("co4.dem", &src, &dir);
            let out = run_impact(&mut b.sim, 10_000, |s| r - s.particles().pos[0].z);
            let (vn, vt) = (v * th.cos(), v * th.sin());
            let en = out.vel.z / vn;
            let et = (out.vel.x - r * out.omega.y) / vt;
            let rebound = (out.vel.x / out.vel.z).atan().to_degrees();
            let t = oblique_theory(th, v, r, mu, e);
            let sliding = deg > threshold_deg;
            eprintln!(
                "Chung & Ooi 4 ({label}) θ = {deg:>2}°: e_n {en:.5}, v_t' {:.5} m/s (theory {:.5}), \
                 ω' {:.2} rad/s (theory {:.2}), e_t {et:+.5} (theory {:+.5}), rebound {rebound:.3}° \
                 (theory {:.3}°){}",
                out.vel.x,
                t.vt_out,
                out.omega.y,
                t.omega_out,
                t.et,
                t.rebound_deg,
                if sliding { "" } else { "  [sticking regime: not compared]" }
            );
            // The normal restitution is e at every angle (the normal force does not depend on
            // the tangential one); tolerance 0.5 % as in test 3.
            assert!((en - e).abs() < 0.005 * e, "{label} θ {deg}: e_n {en}");
            // Out-of-plane components stay zero (symmetry).
            assert!(
                out.vel.y.abs() < 1e-12 && out.omega.x.abs() < 1e-9 && out.omega.z.abs() < 1e-9
            );
            if !sliding {
                // Below tan θ = (7/2) μ (1 + e) the contact point sticks and the rigid-body
                // result (rolling, e_t = 0) does not describe a Mindlin contact: its
                // tangential compliance stores and returns energy (e_t < 0 possible, Maw et
                // al. 1976), so there is no exact value to compare with (here the Mindlin
                // result happens to follow the sliding formula down to 30° but departs by 25 %
                // in e_t at 25°). What holds everywhere: friction cannot reverse the centre's tangential
                // velocity or exceed the Coulomb bound on the impulse.
                // (The friction impulse is μ ∫|F_n| dt, a little above μ J_n because of the
                // attractive tail of the unclipped normal force: 1e-3 of v_t allowed.)
                assert!(
                    out.vel.x > 0.0 && out.vel.x >= t.vt_out - 1e-3 * vt,
                    "{label} θ {deg}: v_t' {} below the sliding bound {}",
                    out.vel.x,
                    t.vt_out
                );
                assert!(
                    out.omega.y > 0.0 && r * out.omega.y <= r * t.omega_out + 1e-3 * vt,
                    "{label} θ {deg}: ω' {} above the sliding bound {}",
                    out.omega.y,
                    t.omega_out
                );
                continue;
            }
            checked += 1;
            // Tolerance 0.5 % of the incident tangential speed (v_t', R ω', e_t) and 0.1° in
            // the rebound angle. Source: in gross sliding the model differs from the rigid-body
            // theory only by (i) the friction impulse μ ∫|F_n| dt, a little above μ J_n through
            // the attractive tail of the unclipped LIGGGHTS-form normal force (small at
            // e = 0.98), (ii) the first steps, before the tangential spring reaches the
            // Coulomb limit, and (iii) the torque arm R − δ/2 instead of R (δ_max/R ≈ 3–5e-3
            // here). Measured: v_t' within 5e-5 v_t, R ω' within 1.2e-3 v_t, e_t within
            // 1.1e-3, rebound angle within 2e-3°; the impact is resolved by t_c/dt = 500.
            assert!(
                (out.vel.x - t.vt_out).abs() < 5e-3 * vt,
                "{label} θ {deg}: v_t' {} vs {}",
                out.vel.x,
                t.vt_out
            );
            assert!(
                (r * out.omega.y - r * t.omega_out).abs() < 5e-3 * vt,
                "{label} θ {deg}: ω' {} vs {}",
                out.omega.y,
                t.omega_out
            );
            assert!(
                (et - t.et).abs() < 5e-3,
                "{label} θ {deg}: e_t {et} vs {}",
                t.et
            );
            assert!(
                (rebound - t.rebound_deg).abs() < 0.1,
                "{label} θ {deg}: rebound {rebound}° vs {}°",
                t.rebound_deg
            );
        }
    }
    assert_eq!(checked, 2 * 11, "θ = 35° … 85° compared for both materials");
}

// ---------------------------------------------------------------------------------------------
// A sphere on an incline
// ---------------------------------------------------------------------------------------------

/// Least-squares slope of y against x.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// Runs a sphere (R = 5 mm) from rest on a plane, with gravity tilted by θ = 20° about y (so
/// the plane z = 0 is the incline and x points down the slope). Returns the fitted
/// acceleration along x, the fitted angular acceleration about y, and the largest slip speed
/// |v_x − R ω_y| over the fitting window, after a 0.05 s transient.
fn incline(mu: f64) -> (f64, f64, f64) {
    let r = 0.005;
    let dir = tmp(&format!("incline-{mu}"));
    write_particles(&dir, "ball.txt", &[([0.0, 0.0, r], [0.0; 3], [0.0; 3])]);
    let src = format!(
        "case incline\n\
         param theta = 20 deg\n\
         gravity = 9.81 m/s^2 * (sin(theta), 0, -cos(theta))\n\
         material glass {{ density = 2500 kg/m^3, young = 50 MPa, poisson = 0.3 }}\n\
         pair glass ~ glass {{ law = hertz_mindlin, restitution = 0.5, friction = {} }}\n\
         shape bead = sphere {{ radius = 5 mm }}\n\
         domain box {{ min = (-0.05, -0.05, -0.05) m, max = (0.5, 0.05, 0.05) m }}\n\
         wall slope = plane {{ point = (0, 0, 0) m, normal = (0, 0, 1), material = glass }}\n\
         particles ball {{ shape = bead, material = glass, file {{ path = \"ball.txt\" }} }}\n\
         schedule {{\n    dt = auto\n    run 0.3 s\n}}\n",
        num(mu)
    );
    let mut b = build("incline.dem", &src, &dir);
    let steps = (0.3 / b.dt).ceil() as usize;
    let (mut t, mut vx, mut wy) = (vec![], vec![], vec![]);
    let mut slip: f64 = 0.0;
    for k in 1..=steps {
        b.sim.step().expect("step");
        let time = k as f64 * b.dt;
        if time >= 0.05 {
            let p = b.sim.particles();
            t.push(time);
            vx.push(p.vel[0].x);
            wy.push(p.omega[0].y);
            slip = slip.max((p.vel[0].x - r * p.omega[0].y).abs());
            assert_eq!(b.sim.contacts().len(), 1, "the ball stays on the slope");
        }
    }
    (slope(&t, &vx), slope(&t, &wy), slip)
}

#[test]
fn sphere_rolls_or_slides_down_an_incline() {
    let (g, th, r) = (9.81f64, 20f64.to_radians(), 0.005);
    let mu_c = 2.0 / 7.0 * th.tan(); // 0.104: rolling without slip needs μ ≥ (2/7) tan θ
                                     // Rolling without slip (μ = 0.5 > μ_c): a = (5/7) g sin θ, from m a = m g sin θ − F and
                                     // I α = F R with a = α R, I = (2/5) m R² (elementary rigid-body dynamics).
    let (a, alpha, slip) = incline(0.5);
    let a_roll = 5.0 / 7.0 * g * th.sin();
    eprintln!(
        "incline μ = 0.5: a = {a:.5} m/s² (theory {a_roll:.5}, err {:.2e}), αR = {:.5}, max slip {slip:.2e} m/s",
        rel(a, a_roll),
        alpha * r
    );
    // Tolerance 0.2 %. Source: the fit averages the tangential (Mindlin spring) and normal
    // oscillations, whose periods (~1e-4 s) are far shorter than the 0.25 s window; the
    // remaining error is the fit over a decaying transient, ~1e-4. No rolling resistance in
    // hertz_mindlin, so nothing else slows the ball.
    assert!(rel(a, a_roll) < 2e-3, "rolling: a = {a} vs {a_roll}");
    assert!(
        rel(alpha * r, a_roll) < 2e-3,
        "rolling: αR = {} vs {a_roll}",
        alpha * r
    );
    // Rolling without slip: the contact point is (nearly) at rest — at most the micro-slip of
    // the Mindlin spring, far below the ball's speed (≈ 0.7 m/s at the end).
    assert!(slip < 1e-3, "rolling: contact point slips at {slip} m/s");

    // Sliding (μ = 0.05 < μ_c): a = g (sin θ − μ cos θ), α = (5/2) μ g cos θ / R.
    let mu = 0.05;
    assert!(mu < mu_c);
    let (a, alpha, _) = incline(mu);
    let a_slide = g * (th.sin() - mu * th.cos());
    let alpha_slide = 2.5 * mu * g * th.cos() / r;
    eprintln!(
        "incline μ = 0.05: a = {a:.5} m/s² (theory {a_slide:.5}, err {:.2e}), α = {alpha:.3} rad/s² \
         (theory {alpha_slide:.3}, err {:.2e})",
        rel(a, a_slide),
        rel(alpha, alpha_slide)
    );
    // Tolerance 0.2 %, as above. (α comes out 3e-4 low: the engine applies the friction at
    // the contact point R − δ/2 from the centre, and the rigid-body formula uses R.)
    assert!(rel(a, a_slide) < 2e-3, "sliding: a = {a} vs {a_slide}");
    assert!(
        rel(alpha, alpha_slide) < 2e-3,
        "sliding: α = {alpha} vs {alpha_slide}"
    );
}

// ---------------------------------------------------------------------------------------------
// Energy conservation: e = 1, μ = 0, 10⁵ steps
// ---------------------------------------------------------------------------------------------

/// Elastic energy stored in the current Hertz contacts: U = (8/15) E* √R* δ^{5/2}, the
/// integral of F = (4/3) E* √R* δ^{3/2} (Johnson 1985, §4.2).
fn hertz_energy(sim: &Simulation) -> f64 {
    sim.contacts()
        .iter()
        .map(|c| 8.0 / 15.0 * c.young_eff * c.reduced_radius.sqrt() * c.overlap.max(0.0).powf(2.5))
        .sum()
}

#[test]
fn energy_is_conserved_without_dissipation() {
    let dir = tmp("energy");
    let src = "case energy\n\
         gravity = (0, 0, -9.81) m/s^2\n\
         material glass { density = 2500 kg/m^3, young = 50 MPa, poisson = 0.3 }\n\
         pair glass ~ glass { law = hertz_mindlin, restitution = 1, friction = 0 }\n\
         shape bead = sphere { radius = 5 mm }\n\
         domain box { min = (0, 0, 0) mm, max = (60, 60, 60) mm, walls = glass }\n\
         particles beads {\n\
             shape = bead\n\
             material = glass\n\
             lattice { spacing = 15 mm, count = 27 }\n\
             velocity = random { amplitude = 0.5 m/s, seed = 3 }\n\
         }\n\
         schedule {\n    dt = auto\n    run 10 s\n}\n";
    let mut b = build("energy.dem", src, &dir);
    assert_eq!(b.sim.particles().len(), 27);
    let total = |s: &Simulation| {
        let st = s.stats();
        st.kinetic_energy + st.rotational_energy + st.potential_energy + hertz_energy(s)
    };
    let e0 = total(&b.sim);
    let (mut worst, mut collisions, mut in_contact) = (0.0f64, 0usize, 0usize);
    for k in 1..=100_000 {
        b.sim.step().expect("step");
        let n = b.sim.contacts().len();
        if n > in_contact {
            collisions += n - in_contact;
        }
        in_contact = n;
        if k % 50 == 0 {
            worst = worst.max((total(&b.sim) - e0).abs() / e0);
        }
    }
    let drift = (total(&b.sim) - e0) / e0;
    eprintln!(
        "energy: dt = {:.3e} s, {collisions} contact starts in 1e5 steps, worst |ΔE|/E0 = {worst:.2e}, \
         final ΔE/E0 = {drift:+.2e}, rotational {:.2e} J",
        b.dt,
        b.sim.stats().rotational_energy
    );
    assert!(
        collisions > 200,
        "the test needs many collisions, got {collisions}"
    );
    // μ = 0 and no damping: nothing can spin the spheres up.
    assert!(b.sim.stats().rotational_energy < 1e-12 * e0);
    // Tolerance 1e-3 of the total (kinetic + gravitational from the floor + elastic) energy.
    // Source: velocity Verlet is symplectic, so for a smooth potential the energy error stays
    // bounded at O((dt/t_c)²) without secular drift (Hairer, Lubich & Wanner 2006, *Geometric Numerical Integration*, ch. IX);
    // the Hertz potential is only C¹ at δ = 0 (U ∝ δ^{5/2}), so each contact start or end
    // leaves a small error of random sign, and over the ~3000 contacts here these add up like
    // a random walk instead of cancelling. Measured at dt = auto (t_c/dt ≳ 20): worst
    // 1.8e-4 over the run, 4e-6 at the end — bounded, no drift. 1e-3 is 5× the measured
    // worst and still catches a systematic leak as small as 1e-8 of the energy per step.
    assert!(worst < 1e-3, "energy error {worst:e}");
}

// ---------------------------------------------------------------------------------------------
// Packing fraction of a settled bed of frictional spheres
// ---------------------------------------------------------------------------------------------

/// Volume of the sphere (centre z `zc`, radius `r`) between the planes z = `a` and z = `b`.
fn sphere_slab_volume(zc: f64, r: f64, a: f64, b: f64) -> f64 {
    let lo = (a - zc).max(-r);
    let hi = (b - zc).min(r);
    if hi <= lo {
        return 0.0;
    }
    let f = |u: f64| PI * (r * r * u - u * u * u / 3.0);
    f(hi) - f(lo)
}

#[test]
fn sphere_slab_volume_is_exact() {
    let r = 2.0;
    let whole = 4.0 / 3.0 * PI * r * r * r;
    assert!(rel(sphere_slab_volume(0.0, r, -5.0, 5.0), whole) < 1e-14);
    assert!(rel(sphere_slab_volume(0.0, r, 0.0, 5.0), whole / 2.0) < 1e-14);
    assert_eq!(sphere_slab_volume(0.0, r, 3.0, 5.0), 0.0);
    // cap of height h: π h² (3r − h)/3
    let h = 0.5;
    assert!(
        rel(
            sphere_slab_volume(0.0, r, r - h, 9.0),
            PI * h * h * (3.0 * r - h) / 3.0
        ) < 1e-14
    );
}

#[test]
fn settled_bed_packing_fraction_is_in_the_random_packing_band() {
    // 400 glass spheres (d = 10 mm, μ = 0.5, e = 0.5) placed at random in a 8 d × 8 d
    // periodic column and settled under gravity onto the floor.
    let (r, lx, n) = (0.005, 0.08, 600usize);
    let dir = tmp("packing");
    let src = format!(
        "case packing\n\
         gravity = (0, 0, -9.81) m/s^2\n\
         material glass {{ density = 2500 kg/m^3, young = 20 MPa, poisson = 0.3 }}\n\
         pair glass ~ glass {{ law = hertz_mindlin, restitution = 0.5, friction = 0.5 }}\n\
         shape bead = sphere {{ radius = 5 mm }}\n\
         domain box {{ min = (0, 0, 0) mm, max = (80, 80, 250) mm, walls = glass, periodic = [x, y] }}\n\
         particles beads {{\n\
             shape = bead\n\
             material = glass\n\
             random {{ count = {n}, seed = 7, region = box {{ min = (0, 0, 0) mm, max = (80, 80, 200) mm }} }}\n\
         }}\n\
         schedule {{\n    dt = auto\n    run 2 s\n}}\n"
    );
    let mut b = build("packing.dem", &src, &dir);
    assert_eq!(b.sim.particles().len(), n);
    let m = b.sim.particles().mass[0];
    // Settled: kinetic energy below 1e-6 of the bed's weight times a diameter.
    let ke_settled = 1e-6 * n as f64 * m * 9.81 * 2.0 * r;
    let (mut t, mut settled) = (0.0, false);
    while t < 2.0 {
        for _ in 0..500 {
            b.sim.step().expect("step");
        }
        t = b.sim.time();
        let st = b.sim.stats();
        if t > 0.3 && st.kinetic_energy + st.rotational_energy < ke_settled {
            settled = true;
            break;
        }
    }
    let st = b.sim.stats();
    assert!(
        settled,
        "bed not settled after {t} s: KE {}",
        st.kinetic_energy
    );
    assert_eq!(st.particles, n, "no particle lost");
    let p = b.sim.particles();
    let top = p.pos.iter().map(|x| x.z).fold(f64::NEG_INFINITY, f64::max);
    // Measure away from the floor and the free surface (each perturbs the packing over about
    // two diameters; Silbert 2010 measures bulk φ the same way).
    let (z_lo, z_hi) = (4.0 * r, top - 4.0 * r);
    assert!(z_hi - z_lo > 4.0 * r, "bed too shallow: top {top}");
    let solid: f64 = p
        .pos
        .iter()
        .map(|x| sphere_slab_volume(x.z, r, z_lo, z_hi))
        .sum();
    let phi = solid / (lx * lx * (z_hi - z_lo));
    eprintln!(
        "packing: settled at t = {t:.3} s ({} steps, dt {:.3e} s), bed top {:.1} mm, φ = {phi:.4} \
         in z ∈ [{:.1}, {:.1}] mm, mean coordination {:.2}, max overlap/R {:.2e}",
        b.sim.steps(),
        b.dt,
        top * 1e3,
        z_lo * 1e3,
        z_hi * 1e3,
        st.mean_coordination,
        st.max_overlap_ratio
    );
    // Band 0.55 … 0.64. Source: frictional spheres jam between random loose packing
    // (φ_RLP ≈ 0.55 for μ ≥ 0.5; Silbert 2010, Soft Matter 6, 2918; Song, Wang &
    // Makse 2008, Nature 453, 629: 0.536 in the μ → ∞ limit) and random close packing
    // (φ_RCP ≈ 0.64, the μ = 0 limit); poured beds of glass beads lie at 0.58–0.62.
    assert!((0.55..=0.64).contains(&phi), "φ = {phi}");
    // The contacts are resolved (overlaps a small fraction of the radius), so φ is that of
    // the packing and not of the spheres' compression.
    assert!(
        st.max_overlap_ratio < 0.02,
        "overlap ratio {}",
        st.max_overlap_ratio
    );
}

// ---------------------------------------------------------------------------------------------
// Torque-free rotation of a clump
// ---------------------------------------------------------------------------------------------

#[test]
fn torque_free_clump_conserves_energy_and_angular_momentum() {
    // An asymmetric three-sphere clump (three distinct principal moments) spinning about a
    // direction that is no principal axis: it tumbles (Euler's equations, Landau & Lifshitz,
    // *Mechanics*, ch. VI), its angular velocity wanders in space, while L (space frame) and the
    // kinetic energy ½ ω·L stay constant. No gravity, no contacts; 10⁵ steps.
    let dir = tmp("clump");
    let src = "case tumble\n\
         material steel { density = 7800 kg/m^3, young = 200 GPa, poisson = 0.3 }\n\
         pair steel ~ steel { law = hertz_mindlin, restitution = 0.5, friction = 0.5 }\n\
         shape odd = clump {\n\
             sphere { center = (-2, 0, 0) mm, radius = 1.5 mm }\n\
             sphere { center = (1.5, 0, 0) mm, radius = 1.2 mm }\n\
             sphere { center = (0, 2.5, 0) mm, radius = 1.2 mm }\n\
         }\n\
         domain box { min = (-50, -50, -50) mm, max = (50, 50, 50) mm }\n\
         particles one {\n\
             shape = odd\n\
             material = steel\n\
             lattice { spacing = 10 mm, count = 1, region = box { min = (-5, -5, -5) mm, max = (5, 5, 5) mm } }\n\
             angular_velocity = (3, 4, 5) rad/s\n\
         }\n\
         schedule {\n    dt = 100 us\n    run 10 s\n}\n";
    let mut b = build("tumble.dem", src, &dir);
    assert_eq!(b.sim.particles().len(), 1);
    let inertia = b.sim.particles().inertia[0];
    let (i0, i1, i2) = (inertia.x, inertia.y, inertia.z);
    let distinct = (i0 - i1).abs().min((i1 - i2).abs()).min((i0 - i2).abs()) / i0.max(i1).max(i2);
    assert!(
        distinct > 0.05,
        "principal moments {inertia:?} are not distinct enough"
    );
    let l0 = b.sim.particles().angmom[0];
    let w0 = b.sim.particles().omega[0];
    let e0 = b.sim.stats().rotational_energy;
    let (mut worst_e, mut worst_l, mut max_turn) = (0.0f64, 0.0f64, 0.0f64);
    for k in 1..=100_000 {
        b.sim.step().expect("step");
        if k % 100 == 0 {
            let p = b.sim.particles();
            worst_e = worst_e.max(rel(b.sim.stats().rotational_energy, e0));
            worst_l = worst_l.max((p.angmom[0] - l0).norm() / l0.norm());
            let w = p.omega[0];
            max_turn = max_turn.max((w.dot(w0) / (w.norm() * w0.norm())).clamp(-1.0, 1.0).acos());
        }
    }
    eprintln!(
        "clump: principal moments {inertia:?}, worst |ΔE|/E {worst_e:.2e}, worst |ΔL|/|L| \
         {worst_l:.2e}, ω turned up to {:.1}° in space",
        max_turn.to_degrees()
    );
    // Not vacuous: the angular velocity really moves in space (it would not for a sphere or
    // for a spin about a principal axis).
    assert!(
        max_turn > 10f64.to_radians(),
        "ω turned only {max_turn} rad"
    );
    // Without torque, L changes only by round-off (the kicks add T dt = 0). Tolerance 1e-12.
    assert!(worst_l < 1e-12, "|ΔL|/|L| = {worst_l:e}");
    // Energy: the body-frame splitting of Euler's equations conserves ½ ω·L to the accuracy
    // of the rotation scheme, O((|ω| dt)²) ≈ 5e-7 per step bounded over the run for a
    // symmetric splitting. Tolerance 1e-6.
    assert!(worst_e < 1e-6, "|ΔE|/E = {worst_e:e}");
}

// ---------------------------------------------------------------------------------------------
// Feng's contact-volume law (stdlib `feng_volume`, JIT-compiled): cubes face to face
// ---------------------------------------------------------------------------------------------

/// Two cubes of edge L = 2 mm meet face to face at ±v through the stdlib `feng_volume` law:
/// W = kv V gives the constant force kv L² (|S| = L² for a face contact), so the contact lasts
/// t_c = 2 m* (2v) / (kv L²), the largest overlap is m* (2v)² / (2 kv L²), and the cubes
/// rebound at ±v (elementary mechanics of a constant force; 1 % for the partial first and
/// last steps at dt = t_c / 1000, rebound 1e-3). This runs the whole pipeline: the law reads
/// `contact_area`, so the compiler marks it and the engine computes the intersection.
#[test]
fn feng_volume_cubes_meet_a_constant_force() {
    let (half, v, kv, rho) = (1e-3, 0.2f64, 1e9, 2500.0);
    let l = 2.0 * half;
    let m = rho * l * l * l;
    let mstar = m / 2.0;
    let tc = 2.0 * mstar * (2.0 * v) / (kv * l * l);
    let dmax = mstar * (2.0 * v) * (2.0 * v) / (2.0 * kv * l * l);
    let dt = tc / 1000.0;
    let dir = tmp("feng-cubes");
    let gap = 3.0 * v * dt;
    write_particles(
        &dir,
        "cubes.txt",
        &[
            ([-half - gap, 0.0, 0.0], [v, 0.0, 0.0], [0.0; 3]),
            ([half + gap, 0.0, 0.0], [-v, 0.0, 0.0], [0.0; 3]),
        ],
    );
    let mut verts = vec![];
    for k in 0..8 {
        let s = |b: usize| if k >> b & 1 == 1 { half } else { -half };
        verts.push(format!("({}, {}, {}) m", num(s(0)), num(s(1)), num(s(2))));
    }
    let src = format!(
        "case feng\n\
         material rock {{ density = {} kg/m^3, young = 1 GPa, poisson = 0.25 }}\n\
         pair rock ~ rock {{ law = feng_volume, kv = {} Pa, friction = 0 }}\n\
         shape cube = polyhedron {{ vertices = [{}] }}\n\
         domain box {{ min = (-0.05, -0.05, -0.05) m, max = (0.05, 0.05, 0.05) m }}\n\
         particles cubes {{ shape = cube, material = rock, file {{ path = \"cubes.txt\" }} }}\n\
         schedule {{\n    dt = {} s\n    run 1 s\n}}\n",
        num(rho),
        num(kv),
        verts.join(", "),
        num(dt),
    );
    let mut b = build("feng", &src, &dir);
    let (mut steps, mut dm, mut started) = (0usize, 0.0f64, false);
    for _ in 0..100_000 {
        b.sim.step().expect("step");
        match b.sim.contacts().first() {
            Some(c) => {
                started = true;
                steps += 1;
                dm = dm.max(c.overlap);
                assert!(rel(c.contact_area, l * l) < 1e-9, "{c:?}");
            }
            None if started => break,
            None => {}
        }
    }
    assert!(started, "the cubes met");
    let t = steps as f64 * b.dt;
    assert!(rel(t, tc) < 0.01, "t_c {t} vs {tc}");
    assert!(rel(dm, dmax) < 0.01, "δ_max {dm} vs {dmax}");
    let p = b.sim.particles();
    assert!(rel(-p.vel[0].x, v) < 1e-3, "rebound {:?}", p.vel[0]);
    assert!(rel(p.vel[1].x, v) < 1e-3, "rebound {:?}", p.vel[1]);
}

/// A cube of half side h = 1 mm rests face down at the bottom of a drum (radius R = 20 mm,
/// axis y) through `feng_volume`. Its cross-section across the axis is a square whose outer
/// side, at distance x1 from the axis, reaches past the circle only near its corners; the
/// circle's arcs inside the square are its whole width 2h less the chord 2√(R² − x1²) it runs
/// outside, so the area vector of the cube's boundary past the wall is 2h (2h − 2√(R² − x1²))
/// along −z, and the contact force kv times that (Feng's W = kv V). At rest it carries the
/// weight: √(R² − x1²) = h − mg/(4 kv h), which kv = mg/(2h²) puts at h/2 (elementary
/// geometry and statics; the slices are exact to about 1e-12, the damped oscillation decays
/// as e^(−84) over the run: tolerance 1e-9 on the height and the area). The tangent plane
/// the engine used before met the flat face with a force kv 4h² = 2mg as soon as it touched,
/// so the face sat on the plane at R, 6 µm (3e-4) lower: the test tells the two apart.
#[test]
fn feng_volume_cube_rests_in_a_drum_on_its_corners() {
    let (h, rho, r) = (1e-3f64, 2500.0, 20e-3f64);
    let m = rho * 8.0 * h * h * h;
    let g = 9.81;
    let kv = m * g / (2.0 * h * h);
    let chord = h - m * g / (4.0 * kv * h);
    let x1 = (r * r - chord * chord).sqrt();
    let z_rest = -(x1 - h);
    let dir = tmp("feng-drum");
    write_particles(
        &dir,
        "cube.txt",
        &[([0.0, 0.0, -18.95e-3], [0.0; 3], [0.0; 3])],
    );
    let mut verts = vec![];
    for k in 0..8 {
        let s = |b: usize| if k >> b & 1 == 1 { h } else { -h };
        verts.push(format!("({}, {}, {}) m", num(s(0)), num(s(1)), num(s(2))));
    }
    let src = format!(
        "case feng_drum\n\
         gravity = (0, 0, -9.81) m/s^2\n\
         material rock {{ density = {} kg/m^3, young = 1 GPa, poisson = 0.25 }}\n\
         pair rock ~ rock {{ law = feng_volume, kv = {kv} Pa, cn = 0.02 kg/s, friction = 0 }}\n\
         shape cube = polyhedron {{ vertices = [{}] }}\n\
         domain box {{ min = (-0.03, -0.03, -0.03) m, max = (0.03, 0.03, 0.03) m }}\n\
         wall drum = cylinder {{ center = (0, 0, 0) m, axis = y, radius = {} m, length = 0.04 m, material = rock }}\n\
         particles cubes {{ shape = cube, material = rock, file {{ path = \"cube.txt\" }} }}\n\
         schedule {{\n    dt = 10 us\n    run 0.2 s\n}}\n",
        num(rho),
        verts.join(", "),
        num(r),
        kv = num(kv),
    );
    let mut b = build("feng_drum", &src, &dir);
    for _ in 0..20_000 {
        b.sim.step().expect("step");
    }
    let z = b.sim.particles().pos[0].z;
    assert!(
        rel(z, z_rest) < 1e-9,
        "rests at z = {z}, statics say {z_rest}"
    );
    let c = b.sim.contacts();
    assert_eq!(c.len(), 1, "{c:?}");
    let area = 2.0 * h * (2.0 * h - 2.0 * chord);
    assert!(rel(c[0].contact_area, area) < 1e-9, "{:?} vs {area}", c[0]);
    assert!(
        (c[0].normal - Vec3::new(0.0, 0.0, 1.0)).norm() < 1e-9,
        "{:?}",
        c[0]
    );
}

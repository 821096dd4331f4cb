//! Planning: critical times against independent derivations, the exact reductions, and the
//! `dt = auto` rule.

use dem_compiler::plan::{auto_dt, hertz_overlap, hertz_time, impact_speed, reduce};
use dem_compiler::timestep::{rayleigh_time, smallest_radius};
use dem_compiler::{check_source, Options};
use dem_runtime::scene::{Scene, ShapeKind};

/// Integrates a head-on Hertz collision of two identical spheres, m* δ'' = −(4/3) E* √R* δ^1.5,
/// with classical RK4 at 10⁵ steps per contact; returns (contact time, largest overlap).
fn integrate(r: f64, rho: f64, e: f64, nu: f64, v: f64) -> (f64, f64) {
    let m = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) * rho / 2.0;
    let rs = r / 2.0;
    let es = e / (2.0 * (1.0 - nu * nu));
    let k = 4.0 / 3.0 * es * rs.sqrt();
    let acc = |d: f64| if d > 0.0 { -k * d.powf(1.5) / m } else { 0.0 };
    let dt = hertz_time(r, rho, e, nu, v) / 1e5;
    let (mut d, mut u, mut t, mut dmax) = (0.0f64, v, 0.0, 0.0f64);
    loop {
        let (k1d, k1u) = (u, acc(d));
        let (k2d, k2u) = (u + 0.5 * dt * k1u, acc(d + 0.5 * dt * k1d));
        let (k3d, k3u) = (u + 0.5 * dt * k2u, acc(d + 0.5 * dt * k2d));
        let (k4d, k4u) = (u + dt * k3u, acc(d + dt * k3d));
        let nd = d + dt / 6.0 * (k1d + 2.0 * k2d + 2.0 * k3d + k4d);
        u += dt / 6.0 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u);
        t += dt;
        dmax = dmax.max(nd);
        if nd <= 0.0 && t > dt * 10.0 {
            // Linear interpolation of the crossing.
            return (t - dt * nd / (nd - d), dmax);
        }
        d = nd;
    }
}

/// Hertz contact time and largest overlap against a direct integration of the Hertz equation
/// of motion, for Chung & Ooi test 1 (glass, R = 10 mm, ±10 m/s, i.e. 20 m/s relative — the
/// formula takes the approach speed) and a soft S1 bead: the constant 2.87 is the rounded
/// 2.868 of the exact Beta-function integral (Johnson 1985, §11.4), so 0.2 %; the overlap
/// formula is exact, 1e-6 (the integration's resolution).
#[test]
fn hertz_time_and_overlap_match_direct_integration() {
    for (r, rho, e, nu, v) in [
        (0.01, 2800.0, 48e9, 0.2, 20.0),
        (0.001, 2500.0, 5e6, 0.3, 1.1),
        (0.1, 2699.0, 70e9, 0.3, 0.2),
    ] {
        let (t, d) = integrate(r, rho, e, nu, v);
        let tf = hertz_time(r, rho, e, nu, v);
        let df = hertz_overlap(r, rho, e, nu, v);
        assert!((t - tf).abs() / t < 2e-3, "contact time {t} vs {tf}");
        assert!((d - df).abs() / d < 1e-6, "overlap {d} vs {df}");
    }
}

/// The Rayleigh time of the S1 bead by hand: G = E/(2(1+ν)) = 1.923 MPa,
/// T = π R √(ρ/G)/(0.1631 ν + 0.8766) = 1.224e-4 s (Li, Xu & Thornton 2005).
#[test]
fn rayleigh_time_of_the_s1_bead() {
    let t = rayleigh_time(1e-3, 2500.0, 5e6, 0.3);
    let g: f64 = 5e6 / 2.6;
    let want = std::f64::consts::PI * 1e-3 * (2500.0 / g).sqrt() / (0.1631 * 0.3 + 0.8766);
    assert!((t - want).abs() < 1e-15);
    assert!((t - 1.224e-4).abs() < 1e-7, "{t}");
}

fn scene(src: &str) -> Scene {
    let c = check_source(src.as_bytes(), &Options::default());
    assert!(!c.has_errors(), "{:?}", c.diagnostics);
    c.scene.expect("a scene")
}

const BASE: &str = r#"case t
gravity = (0, 0, -9.81) m/s^2
material glass { density = 2500 kg/m^3, young = 5 MPa, poisson = 0.3 }
pair glass ~ glass { law = hertz_mindlin, restitution = 0.5, friction = 0.5 }
domain box { min = (0, 0, 0) mm, max = (60, 60, 300) mm, walls = glass }
schedule { dt = auto; run 1 ms }
"#;

/// A clump of one centred sphere becomes that sphere; a superquadric of blockiness (2, 2)
/// becomes an ellipsoid; an ellipsoid of equal semi-axes becomes a sphere; nothing else
/// changes.
#[test]
fn exact_reductions() {
    let src = format!(
        "{BASE}
shape one = clump {{ sphere {{ center = (0, 0, 0) mm, radius = 1 mm }} }}
shape two = clump {{ sphere {{ center = (0, 0, 0) mm, radius = 1 mm }}, sphere {{ center = (1, 0, 0) mm, radius = 1 mm }} }}
shape sq = superquadric {{ semi_axes = (2, 1, 1) mm, blockiness = (2, 2) }}
shape sq4 = superquadric {{ semi_axes = (2, 1, 1) mm, blockiness = (4, 4) }}
shape ball = ellipsoid {{ semi_axes = (1, 1, 1) mm }}
particles a {{ shape = one, material = glass, lattice {{ spacing = 3 mm, count = 2 }} }}
particles b {{ shape = two, material = glass, lattice {{ spacing = 3 mm, count = 2, region = box {{ min = (0, 0, 100) mm, max = (60, 60, 200) mm }} }} }}
particles c {{ shape = sq, material = glass, lattice {{ spacing = 5 mm, count = 2, region = box {{ min = (0, 0, 200) mm, max = (60, 60, 230) mm }} }} }}
particles d {{ shape = sq4, material = glass, lattice {{ spacing = 5 mm, count = 2, region = box {{ min = (0, 0, 230) mm, max = (60, 60, 260) mm }} }} }}
particles e {{ shape = ball, material = glass, lattice {{ spacing = 5 mm, count = 2, region = box {{ min = (0, 0, 260) mm, max = (60, 60, 300) mm }} }} }}
"
    );
    let mut s = scene(&src);
    let r = reduce(&mut s);
    let kind = |n: &str| {
        s.shapes
            .iter()
            .find(|x| x.name == n)
            .map(|x| x.kind.clone())
            .expect("shape")
    };
    assert_eq!(kind("one"), ShapeKind::Sphere { radius: 1e-3 });
    assert!(matches!(kind("two"), ShapeKind::Clump { .. }));
    assert!(matches!(kind("sq"), ShapeKind::Ellipsoid { .. }));
    assert!(matches!(kind("sq4"), ShapeKind::Superquadric { .. }));
    assert_eq!(kind("ball"), ShapeKind::Sphere { radius: 1e-3 });
    assert_eq!(r.len(), 3, "{r:?}");
}

/// The expected impact speed of a lattice of S1 beads is the fall from the top of the filled
/// layers: 28 layers of 2.2 mm from a 1.1 mm margin, so h = 62.7 mm and v = √(2 g h) with the
/// ±0.05 m/s start (√3 × 0.05 in magnitude) added in quadrature.
#[test]
fn impact_speed_of_a_lattice_fall() {
    let src = format!(
        "{BASE}
shape bead = sphere {{ radius = 1 mm }}
particles beads {{ shape = bead, material = glass, lattice {{ spacing = 2.2 mm, margin = 1.1 mm, count = 20000 }}, velocity = random {{ amplitude = 0.05 m/s, seed = 1 }} }}
"
    );
    let s = scene(&src);
    let v = impact_speed(&s, 0);
    let layers = (20000.0f64 / (27.0 * 27.0)).ceil();
    let h = 1.1e-3 + 2.2e-3 * layers;
    let want = (3.0 * 0.05f64.powi(2) + 2.0 * 9.81 * h).sqrt();
    assert!((v - want).abs() < 1e-12, "{v} vs {want}");
    // dt = auto honours both bounds and reaches one of them.
    let dt = auto_dt(&s).expect("particles");
    let tr = rayleigh_time(1e-3, 2500.0, 5e6, 0.3);
    let th = hertz_time(1e-3, 2500.0, 5e6, 0.3, v);
    assert!(dt <= 0.1 * tr + 1e-18 && dt <= 0.05 * th + 1e-18);
    assert!((dt - (0.1 * tr).min(0.05 * th)).abs() < 1e-18);
}

/// `clump_of(grain, spheres = 10)` of a 2:1:1 ellipsoid becomes an explicit clump of ten
/// spheres whose union volume is within 3 % of the ellipsoid's (the fit's bound at N = 10,
/// runtime/tests/geometry.rs), and the engine builds it.
#[test]
fn clump_of_becomes_an_explicit_clump() {
    let src = format!(
        "{BASE}
shape grain = ellipsoid {{ semi_axes = (2, 1, 1) mm }}
shape grain10 = clump_of(grain, spheres = 10)
particles a {{ shape = grain10, material = glass, lattice {{ spacing = 5 mm, count = 4 }} }}
"
    );
    let mut s = scene(&src);
    let r = reduce(&mut s);
    let ShapeKind::Clump { spheres } = &s.shapes[1].kind else {
        panic!("not reduced: {:?}", s.shapes[1].kind)
    };
    assert_eq!(spheres.len(), 10);
    assert!(r
        .iter()
        .any(|x| x.what == "shape grain10" && x.why.contains("clump_of")));
    let info = dem_runtime::shapes::ShapeInfo::new(&s.shapes[1]).expect("engine accepts it");
    let exact = 4.0 / 3.0 * std::f64::consts::PI * 2e-3 * 1e-3 * 1e-3;
    assert!(
        (info.volume - exact).abs() / exact < 0.03,
        "{}",
        info.volume / exact
    );
    let laws = dem_compiler::kernels::assemble(
        &s,
        &check_source(src.as_bytes(), &Options::default()).laws,
        dem_compiler::kernels::LawEngine::Jit,
        dem_compiler::kernels::Specialise::PerPair,
    )
    .expect("laws")
    .laws;
    let mut sim =
        dem_runtime::Simulation::new(&s, laws, 1e-6, std::path::Path::new("")).expect("builds");
    for _ in 0..10 {
        sim.step().expect("steps");
    }
    assert_eq!(sim.particles().len(), 4);
}

/// The radius `dt = auto` sizes a polyhedron's step by is its inradius, as an ellipsoid's is
/// its smallest semi-axis: a cube of half side 1 mm gives 1 mm (not the corners' √3 mm), and
/// a regular octahedron of circumradius 1 mm gives 1/√3 mm (its face planes' distance from
/// the centre; exact up to round-off, 1e-12 relative).
#[test]
fn a_polyhedron_sizes_the_step_by_its_inradius() {
    let src = format!(
        "{BASE}shape cube = polyhedron {{ vertices = [(-1, -1, -1) mm, (1, -1, -1) mm, (-1, 1, -1) mm, (1, 1, -1) mm, (-1, -1, 1) mm, (1, -1, 1) mm, (-1, 1, 1) mm, (1, 1, 1) mm] }}
shape octa = polyhedron {{ vertices = [(1, 0, 0) mm, (-1, 0, 0) mm, (0, 1, 0) mm, (0, -1, 0) mm, (0, 0, 1) mm, (0, 0, -1) mm] }}
particles a {{
    shape = cube, material = glass
    lattice {{ spacing = 4 mm, count = 1 }}
}}
particles b {{
    shape = octa, material = glass
    lattice {{ spacing = 4 mm, count = 1, region = box {{ min = (0, 0, 100) mm, max = (10, 10, 110) mm }} }}
}}
"
    );
    let sc = scene(&src);
    let r_cube = smallest_radius(&sc, 0);
    let r_octa = smallest_radius(&sc, 1);
    assert!((r_cube - 1e-3).abs() < 1e-15, "{r_cube}");
    assert!((r_octa - 1e-3 / 3f64.sqrt()).abs() < 1e-15, "{r_octa}");
}

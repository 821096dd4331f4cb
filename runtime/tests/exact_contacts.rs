//! Ellipsoids and superquadrics in the engine (issue 5): contacts of exact surfaces against
//! analytic values.
//!
//! Hertz theory (Johnson 1985, §4.2 and §11.1) for two bodies whose surfaces near the contact
//! are paraboloids of Gaussian radii R₁, R₂ (each with equal principal radii here, so the
//! contact is circular): R* = 1/(1/R₁ + 1/R₂), δ_max = (15 m* v² / (16 E* √R*))^{2/5},
//! t_c = 2.9432752 δ_max / v, and at rest under a load W, δ = (3W / (4 E* √R*))^{2/3}.
//! Radii of curvature of an ellipsoid with semi-axes (a, b, b): at the tip of the a axis
//! b²/a in every direction; at the tip of a b axis a²/b and b (Gaussian radius a).

mod common;

use common::*;
use dem_runtime::contact::effective_moduli;
use dem_runtime::math::{Quat, Vec3};
use dem_runtime::reference::hertz_mindlin;
use dem_runtime::scene::*;
use dem_runtime::Simulation;

struct Impact {
    contact_time: f64,
    max_overlap: f64,
    v_out: Vec3,
    omega_out: f64,
}

/// Particle 0 at −x moving +v (plus `side`, spinning at `spin`), particle 1 at +x moving −v,
/// tips `reach0`/`reach1` from the centres along x, four steps' travel apart.
fn approaching(
    sc: &Scene,
    dt: f64,
    reach: [f64; 2],
    v: f64,
    (side, spin): (Vec3, Vec3),
) -> Simulation {
    let mut sim = Simulation::new(
        sc,
        vec![hertz_mindlin(1.0, 0.0)],
        dt,
        std::path::Path::new("."),
    )
    .expect("simulation");
    let gap = 4.0 * v * dt;
    sim.set_particle_state(
        0,
        Vec3::new(-reach[0] - gap, 0.0, 0.0),
        Vec3::new(v, 0.0, 0.0) + side,
        spin,
    )
    .expect("state");
    sim.set_particle_state(
        1,
        Vec3::new(reach[1] + gap, 0.0, 0.0),
        Vec3::new(-v, 0.0, 0.0),
        Vec3::ZERO,
    )
    .expect("state");
    sim
}

/// [`approaching`] head on; steps until the contact is over.
fn head_on(sc: &Scene, dt: f64, reach: [f64; 2], v: f64) -> Impact {
    let mut sim = approaching(sc, dt, reach, v, (Vec3::ZERO, Vec3::ZERO));
    let (mut steps_in, mut dmax, mut started) = (0usize, 0.0f64, false);
    for _ in 0..200_000 {
        sim.step().expect("step");
        let c = sim.contacts();
        if let Some(c) = c.first() {
            started = true;
            steps_in += 1;
            dmax = dmax.max(c.overlap);
        } else if started {
            break;
        }
    }
    assert!(started, "no contact happened");
    let p = sim.particles();
    Impact {
        contact_time: steps_in as f64 * dt,
        max_overlap: dmax,
        v_out: p.vel[0],
        omega_out: p.omega[0].norm().max(p.omega[1].norm()),
    }
}

fn hertz(mstar: f64, rstar: f64, estar: f64, v: f64) -> (f64, f64) {
    let dmax = (15.0 * mstar * v * v / (16.0 * estar * rstar.sqrt())).powf(0.4);
    (2.943_275_2 * dmax / v, dmax)
}

/// Two prolate spheroids (2:1:1) meeting tip to tip along their long axes: a Hertz contact
/// of two tips of radius b²/a. Tolerance 1.5 %: Hertz theory is the small-overlap limit of
/// the exact surfaces (δ/R = 2 % here, so the paraboloid approximation differs by O(δ/R)
/// from the real tip), the time resolution is t_c/1000.
#[test]
fn spheroid_tips_collide_as_hertz_predicts() {
    let (a, b, young, v) = (2e-3, 1e-3, 48e9, 0.2);
    let sc = scene_of(vec![ellipsoid(a, b, b), ellipsoid(a, b, b)], young, 0.05);
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * a * b * b;
    let (estar, _) = effective_moduli(young, 0.3, young, 0.3);
    let r_tip = b * b / a;
    let (tc, dmax) = hertz(m / 2.0, r_tip / 2.0, estar, 2.0 * v);
    let out = head_on(&sc, tc / 1000.0, [a, a], v);
    assert!(
        rel(out.contact_time, tc) < 0.015,
        "t_c {} vs {tc}",
        out.contact_time
    );
    assert!(
        rel(out.max_overlap, dmax) < 0.015,
        "δ_max {} vs {dmax}",
        out.max_overlap
    );
    // Elastic (e = 1) and symmetric: the particle rebounds at −v without spin.
    assert!(rel(-out.v_out.x, v) < 1e-3, "rebound {:?}", out.v_out);
    assert!(out.omega_out < 1e-6, "spin {}", out.omega_out);
}

/// A sphere against a spheroid's tip: the mixed kernel, R* = 1/(1/r + a/b²).
#[test]
fn sphere_meets_spheroid_tip_as_hertz_predicts() {
    let (a, b, r, young, v) = (2e-3, 1e-3, 1e-3, 48e9, 0.2);
    let sc = scene_of(
        vec![ShapeKind::Sphere { radius: r }, ellipsoid(a, b, b)],
        young,
        0.05,
    );
    let m1 = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let m2 = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * a * b * b;
    let (estar, _) = effective_moduli(young, 0.3, young, 0.3);
    let rstar = 1.0 / (1.0 / r + a / (b * b));
    let (tc, dmax) = hertz(m1 * m2 / (m1 + m2), rstar, estar, 2.0 * v);
    let out = head_on(&sc, tc / 1000.0, [r, a], v);
    assert!(
        rel(out.contact_time, tc) < 0.015,
        "t_c {} vs {tc}",
        out.contact_time
    );
    assert!(
        rel(out.max_overlap, dmax) < 0.015,
        "δ_max {} vs {dmax}",
        out.max_overlap
    );
}

/// A superquadric of blockiness (2, 2) is the ellipsoid: the same impact gives the same bits.
/// A blockiness a hair above 2 takes the general superquadric formulas (powers, implicit
/// curvatures) and must agree with the ellipsoid's closed forms to 1e-6.
#[test]
fn superquadric_of_blockiness_two_is_the_ellipsoid() {
    let (a, b, young, v) = (2e-3, 1e-3, 48e9, 0.2);
    let sq = |n: f64| ShapeKind::Superquadric {
        semi_axes: [a, b, b],
        blockiness: [n, n],
    };
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * a * b * b;
    let (estar, _) = effective_moduli(young, 0.3, young, 0.3);
    let (tc, _) = hertz(m / 2.0, b * b / a / 2.0, estar, 2.0 * v);
    let dt = tc / 500.0;
    let e = head_on(
        &scene_of(vec![ellipsoid(a, b, b); 2], young, 0.05),
        dt,
        [a, a],
        v,
    );
    let s = head_on(&scene_of(vec![sq(2.0); 2], young, 0.05), dt, [a, a], v);
    assert_eq!(e.max_overlap.to_bits(), s.max_overlap.to_bits());
    assert_eq!(e.v_out.x.to_bits(), s.v_out.x.to_bits());
    assert_eq!(e.contact_time, s.contact_time);
    // The general formulas at a generic surface point (at an axis tip a superquadric of
    // blockiness above 2 is flat, a true discontinuity in the blockiness): both bodies turned.
    let turned = |kind: ShapeKind| {
        let mut sc = scene_of(vec![kind; 2], young, 0.05);
        let axis = Vec3::new(1.0, 2.0, 3.0);
        let q = Quat::from_axis_angle(axis / axis.norm(), 0.7);
        for g in &mut sc.groups {
            g.orientation = OrientationInit::Fixed([q.w, q.x, q.y, q.z]);
        }
        head_on(&sc, dt, [a, a], v)
    };
    let e = turned(ellipsoid(a, b, b));
    let g = turned(sq(2.0 + 1e-9));
    assert!(
        rel(g.max_overlap, e.max_overlap) < 1e-5,
        "{} vs {}",
        g.max_overlap,
        e.max_overlap
    );
    assert!(
        (g.v_out - e.v_out).norm() < 1e-5 * v,
        "{:?} vs {:?}",
        g.v_out,
        e.v_out
    );
}

/// A single ellipsoid under gravity on the floor of a box, settling from a small drop.
fn settle_on_floor(kind: ShapeKind, q: Quat, z0: f64, young: f64, steps: usize) -> Simulation {
    let mut sc = scene_of(vec![kind], young, 0.02);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.domain.walls = Some(0);
    sc.groups[0].orientation = OrientationInit::Fixed([q.w, q.x, q.y, q.z]);
    let dt = 2e-6;
    let mut sim = Simulation::new(
        &sc,
        vec![hertz_mindlin(0.3, 0.5)],
        dt,
        std::path::Path::new("."),
    )
    .expect("simulation");
    sim.set_particle_state(0, Vec3::new(0.0, 0.0, -0.02 + z0), Vec3::ZERO, Vec3::ZERO)
        .expect("state");
    for _ in 0..steps {
        sim.step().expect("step");
    }
    sim
}

/// An ellipsoid lying on its side rests at the height c − δ, δ the Hertz static overlap
/// under its weight with the Gaussian radius ab/c of the bottom point. Tolerance: 1 % of δ
/// (the dashpot has died out; what remains is the quasi-static Hertz balance).
#[test]
fn ellipsoid_rests_on_the_floor_at_the_hertz_overlap() {
    let (a, b, c, young) = (2e-3, 1e-3, 1e-3, 5e6);
    let sim = settle_on_floor(ellipsoid(a, b, c), Quat::IDENTITY, c * 1.01, young, 60_000);
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * a * b * c;
    let (estar, _) = effective_moduli(young, 0.3, young, 0.3);
    let r = a * b / c;
    let delta = (3.0 * m * 9.81 / (4.0 * estar * r.sqrt())).powf(2.0 / 3.0);
    let z = sim.particles().pos[0].z + 0.02;
    assert!(
        (c - z - delta).abs() < 0.01 * delta,
        "rest overlap {} vs Hertz {delta}",
        c - z
    );
    assert!(sim.particles().vel[0].norm() < 1e-5);
}

/// A tilted ellipsoid pressed into the box's floor: the engine's wall record (the closed
/// form from the per-sphere lookup) has the bits of the general superquadric functions, the
/// deepest point by `Placed::support` and `plane_overlap`, the Hertz radius the Gaussian
/// radius there (bounded by the bounding radius), and agrees with the closed-form signed
/// distance to 1e-12 of the overlap.
#[test]
fn a_tilted_ellipsoid_on_the_floor_has_the_general_functions_bits() {
    use dem_runtime::geometry::contact_sq::{ellipsoid_plane_distance, plane_overlap, Placed};
    let (a, b, c) = (2e-3, 1e-3, 0.7e-3);
    let axis = Vec3::new(0.3, 1.0, -0.2);
    let q = Quat::from_axis_angle(axis / axis.norm(), 0.7);
    let mut sim = settle_on_floor(ellipsoid(a, b, c), q, 0.02, 5e6, 0);
    let sq = dem_runtime::geometry::superquadric::Superquadric::ellipsoid(Vec3::new(a, b, c))
        .expect("ellipsoid");
    let probe = Placed {
        shape: &sq,
        position: Vec3::ZERO,
        orientation: q,
    };
    let low = probe.support(Vec3::new(0.0, 0.0, -1.0));
    let x = Vec3::new(0.1e-3, -0.2e-3, -0.02 - low.z - 2e-5);
    sim.set_particle_state(0, x, Vec3::ZERO, Vec3::ZERO)
        .expect("state");
    sim.step().expect("step");
    let contacts = sim.contacts();
    assert_eq!(contacts.len(), 1, "{contacts:?}");
    let got = &contacts[0];
    let p = sim.particles();
    let placed = Placed {
        shape: &sq,
        position: p.pos[0],
        orientation: p.quat[0],
    };
    let (point, normal) = (Vec3::new(0.0, 0.0, -0.02), Vec3::new(0.0, 0.0, 1.0));
    let want = plane_overlap(&placed, point, normal).expect("overlapping");
    assert_eq!(got.overlap.to_bits(), (-want.distance).to_bits());
    assert_eq!(got.normal, normal);
    let radius = want.radius_b.min(sim.shapes()[0].bounding_radius);
    assert_eq!(got.reduced_radius.to_bits(), radius.to_bits());
    assert_eq!(got.lever_a, want.point - p.pos[0]);
    let closed = -ellipsoid_plane_distance(sq.semi_axes, p.pos[0], p.quat[0], point, normal);
    assert!(
        (got.overlap - closed).abs() < 1e-12 * closed,
        "overlap {} against {closed}",
        got.overlap
    );
}

/// The ellipsoid of `ellipsoid_rests_on_the_floor_at_the_hertz_overlap` on a mesh floor (a
/// square of two triangles whose shared diagonal runs under the body) instead of the box: a
/// flat patch is met through its plane, so the same Hertz overlap (1 % of δ) with one contact.
#[test]
fn ellipsoid_rests_on_a_mesh_floor_at_the_hertz_overlap() {
    let (a, b, c, young) = (2e-3, 1e-3, 1e-3, 5e6);
    let z0 = -0.015;
    let sim = settle_on_mesh_floor(
        "floor-mesh",
        ellipsoid(a, b, c),
        young,
        z0,
        c * 1.01,
        60_000,
    );
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * a * b * c;
    let (estar, _) = effective_moduli(young, 0.3, young, 0.3);
    let delta = (3.0 * m * 9.81 / (4.0 * estar * (a * b / c).sqrt())).powf(2.0 / 3.0);
    let z = sim.particles().pos[0].z - z0;
    assert!(
        (c - z - delta).abs() < 0.01 * delta,
        "rest overlap {} vs Hertz {delta}",
        c - z
    );
    assert_eq!(sim.contacts().len(), 1, "{:?}", sim.contacts());
    assert!(sim.particles().vel[0].norm() < 1e-5);
}

/// A spheroid lying along a 90° V-groove of two mesh planes touches both: two contacts, and
/// at rest it sits on the groove's axis with both overlaps equal (symmetry) and each normal
/// force W/√2 (statics).
#[test]
fn a_spheroid_in_a_mesh_groove_touches_both_sides() {
    let (a, b, young) = (2e-3, 1e-3, 5e6);
    let mut sc = scene_of(vec![ellipsoid(a, b, b)], young, 0.02);
    sc.gravity = [0.0, 0.0, -9.81];
    let z0 = -0.015;
    let (l, h) = (0.01, 0.008);
    // Planes y = ±(z − z0), along x.
    sc.walls.push(mesh_wall(
        "groove",
        &[
            [[-l, 0.0, z0], [l, 0.0, z0], [l, h, z0 + h]],
            [[-l, 0.0, z0], [l, h, z0 + h], [-l, h, z0 + h]],
            [[-l, 0.0, z0], [-l, -h, z0 + h], [l, -h, z0 + h]],
            [[-l, 0.0, z0], [l, -h, z0 + h], [l, 0.0, z0]],
        ],
    ));
    let mut sim = Simulation::new(
        &sc,
        vec![hertz_mindlin(0.3, 0.5)],
        2e-6,
        std::path::Path::new("."),
    )
    .expect("simulation");
    sim.set_particle_state(
        0,
        Vec3::new(0.0, 2e-4, z0 + b * 2f64.sqrt() + 1e-4),
        Vec3::ZERO,
        Vec3::ZERO,
    )
    .expect("state");
    for _ in 0..80_000 {
        sim.step().expect("step");
    }
    let c = sim.contacts();
    assert_eq!(c.len(), 2, "{c:?}");
    assert!(
        (c[0].overlap - c[1].overlap).abs() < 0.02 * c[0].overlap,
        "{c:?}"
    );
    let y = sim.particles().pos[0].y;
    assert!(y.abs() < 1e-3 * b, "off the axis: {y}");
}

/// The period of small rocking of a spheroid (semi-axes a, c, c) lying on the floor, from the
/// zero crossings of its tilt after `settle` s. Released at `tilt0` from its resting height.
fn rocking_period(mu: f64, tilt0: f64) -> f64 {
    let (a, c) = (2e-3, 1e-3);
    let tilt = Quat::from_axis_angle(Vec3::new(0.0, 1.0, 0.0), tilt0);
    let mut sc = scene_of(vec![ellipsoid(a, c, c)], 5e6, 0.02);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.domain.walls = Some(0);
    sc.groups[0].orientation = OrientationInit::Fixed([tilt.w, tilt.x, tilt.y, tilt.z]);
    let dt = 2e-6;
    let mut sim = Simulation::new(
        &sc,
        vec![hertz_mindlin(0.3, mu)],
        dt,
        std::path::Path::new("."),
    )
    .expect("simulation");
    let h = (a * a * tilt0.sin().powi(2) + c * c * tilt0.cos().powi(2)).sqrt();
    sim.set_particle_state(0, Vec3::new(0.0, 0.0, -0.02 + h), Vec3::ZERO, Vec3::ZERO)
        .expect("state");
    let mut crossings = vec![];
    let mut last = f64::NAN;
    for _ in 0..150_000 {
        sim.step().expect("step");
        let axis = sim.particles().quat[0].rotate(Vec3::new(1.0, 0.0, 0.0));
        let th = axis.z.asin();
        if sim.time() > 0.02 && last.is_finite() && (last < 0.0) != (th < 0.0) {
            // Linear interpolation of the crossing within the step.
            crossings.push(sim.time() - dt * th / (th - last));
        }
        last = th;
    }
    assert!(crossings.len() >= 5, "no rocking: {crossings:?}");
    let n = crossings.len() - 1;
    2.0 * (crossings[n] - crossings[0]) / n as f64
}

/// Small rocking of a spheroid (a = 2c) on the floor. The centre of mass rises as
/// h(θ) ≈ c + (a² − c²) θ² / (2c), so with rolling without slip (rotation about the contact
/// point, moment I_y + m c²) ω² = m g (a² − c²)/c / (I_y + m c²), I_y = m (a² + c²)/5:
/// period 51.8 ms. Frictionless, the centre of mass moves only vertically (to second order)
/// and the moment is I_y: period 36.6 ms. Tolerance 2 %: the amplitude (2°) changes the
/// period by O(θ²) ≈ 0.1 %, the Hertz compliance by O(δ/c) ≈ 0.1 %.
#[test]
fn spheroid_rocks_on_the_floor_at_the_analytic_period() {
    let (a, c, g) = (2e-3f64, 1e-3f64, 9.81);
    let iy = (a * a + c * c) / 5.0;
    let k = g * (a * a - c * c) / c;
    let rolling = 2.0 * std::f64::consts::PI / (k / (iy + c * c)).sqrt();
    let sliding = 2.0 * std::f64::consts::PI / (k / iy).sqrt();
    let t_roll = rocking_period(0.5, 2f64.to_radians());
    assert!(
        rel(t_roll, rolling) < 0.02,
        "rolling period {t_roll} vs {rolling}"
    );
    let t_slide = rocking_period(0.0, 2f64.to_radians());
    assert!(
        rel(t_slide, sliding) < 0.02,
        "sliding period {t_slide} vs {sliding}"
    );
}

/// A blocky superquadric (blockiness 4, a rounded cube) dropped on a face rests on it: the
/// flat face's radius is capped at the bounding radius, the contact stays finite and stable.
#[test]
fn blocky_superquadric_rests_on_a_face() {
    let h = 1e-3;
    let kind = ShapeKind::Superquadric {
        semi_axes: [h, h, h],
        blockiness: [4.0, 4.0],
    };
    let sim = settle_on_floor(kind, Quat::IDENTITY, 1.05 * h, 5e6, 60_000);
    let p = sim.particles();
    let z = p.pos[0].z + 0.02;
    assert!(rel(z, h) < 0.01, "height {z} vs {h}");
    assert!(p.vel[0].norm() < 1e-5 && p.omega[0].norm() < 1e-3);
}

/// Elastic, frictionless ellipsoids and spheres colliding in a closed box without gravity:
/// the depth-based contact force acts along the common normal through the witness points,
/// so it is conservative (torques included), and the total kinetic energy (translation and
/// rotation) is kept to the integrator's error. Tolerance 0.5 % over 20 000 steps at
/// dt = t_c/40 with about a hundred contacts.
#[test]
fn elastic_ellipsoids_conserve_energy() {
    let young = 1e7;
    let mut sc = scene_of(
        vec![
            ellipsoid(2e-3, 1e-3, 1e-3),
            ellipsoid(1.5e-3, 1e-3, 0.6e-3),
            ShapeKind::Sphere { radius: 1e-3 },
        ],
        young,
        0.006,
    );
    sc.domain.walls = Some(0);
    scatter_groups(&mut sc, |_| 4, 0.3, [7, 11, 13]);
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-9;
    let (estar, _) = effective_moduli(young, 0.3, young, 0.3);
    let (tc, _) = hertz(m / 2.0, 0.25e-3, estar, 0.6);
    let mut sim = Simulation::new(
        &sc,
        vec![hertz_mindlin(1.0, 0.0)],
        tc / 40.0,
        std::path::Path::new("."),
    )
    .expect("simulation");
    let (e0, e1, touched) = energy_over_steps(&mut sim, 20_000);
    assert!(
        touched > 1000,
        "too few contacts to test anything: {touched}"
    );
    assert!(rel(e1, e0) < 5e-3, "energy {e0} → {e1}");
}

/// Final positions, velocities, orientations and angular velocities (bits), the pairs the skip
/// left out, and the contacts summed over the steps, for `count` bodies of each of `shapes`
/// settling under gravity with friction in a closed box for `steps` steps, with or without
/// the skip, and with the uniform-scene fast paths on (`fast`) or off.
fn settle_with(
    shapes: Vec<ShapeKind>,
    count: u64,
    steps: usize,
    skip: bool,
    fast: bool,
) -> (Vec<u64>, u64, usize) {
    let young = 1e7;
    let mut sc = scene_of(shapes, young, 0.006);
    sc.domain.walls = Some(0);
    sc.gravity = [0.0, 0.0, -9.81];
    scatter_groups(&mut sc, |_| count, 0.2, [3, 5, 17]);
    let mut sim = Simulation::new(
        &sc,
        vec![hertz_mindlin(0.5, 0.3)],
        gas_time_step(young),
        std::path::Path::new("."),
    )
    .expect("simulation");
    sim.set_separation_skip(skip);
    sim.set_uniform_paths(fast);
    let mut contacts = 0;
    for _ in 0..steps {
        sim.step().expect("step");
        contacts += sim.stats().contacts;
    }
    let p = sim.particles();
    let bits: Vec<u64> = (0..p.len())
        .flat_map(|i| {
            let (x, v, q, w) = (p.pos[i], p.vel[i], p.quat[i], p.omega[i]);
            [
                x.x, x.y, x.z, v.x, v.y, v.z, q.w, q.x, q.y, q.z, w.x, w.y, w.z,
            ]
        })
        .map(f64::to_bits)
        .collect();
    (bits, sim.skipped_pairs(), contacts)
}

/// [`settle_with`] on the fast paths.
fn settle_with_skip(
    shapes: Vec<ShapeKind>,
    count: u64,
    steps: usize,
    skip: bool,
) -> (Vec<u64>, u64, usize) {
    settle_with(shapes, count, steps, skip, true)
}

/// A bed of one grain shape (every collision sphere an ellipsoid's bounding sphere, all of
/// one radius) finds its candidate pairs by the distance test alone, four at a time: it
/// gives the bits of the general overlap pass over 20 000 steps of 7 prolate ellipsoids
/// settling with friction.
#[test]
fn one_grain_shape_takes_the_general_paths_bits() {
    let shapes = || vec![ellipsoid(2e-3, 1e-3, 1e-3)];
    let (fast, _, contacts) = settle_with(shapes(), 7, 20_000, true, true);
    let (general, _, _) = settle_with(shapes(), 7, 20_000, true, false);
    assert!(
        contacts > 1000,
        "too few contacts to test anything: {contacts}"
    );
    assert!(fast == general, "the fast overlap pass changed the result");
}

/// The skip of candidate pairs known to be apart (`exact::Travel`: apart along a direction by
/// more than the bodies have moved since) is exact: ellipsoids, an oblate body and spheres
/// settling under gravity with friction in a closed box give the same bits with and without
/// it, over 6 000 steps in which it skips some 14 000 candidate tests (5 000 required).
#[test]
fn skipping_pairs_known_apart_changes_no_result() {
    let shapes = || {
        vec![
            ellipsoid(2e-3, 1e-3, 1e-3),
            ellipsoid(1.5e-3, 1e-3, 0.6e-3),
            ShapeKind::Sphere { radius: 1e-3 },
        ]
    };
    let (with, skipped, contacts) = settle_with_skip(shapes(), 4, 6000, true);
    let (without, none, _) = settle_with_skip(shapes(), 4, 6000, false);
    assert_eq!(none, 0);
    assert!(
        contacts > 1000,
        "too few contacts to test anything: {contacts}"
    );
    assert!(skipped > 5000, "the skip hardly acted: {skipped} pairs");
    assert!(with == without, "the skip changed the result");
}

/// The same for polyhedra (cubes and icosahedra, whose warm separating axes give the gap)
/// with spheres, eight of each over 20 000 steps: some 139 000 skips (100 000 required).
#[test]
fn skipping_polyhedron_pairs_known_apart_changes_no_result() {
    let shapes = || {
        vec![
            cube(0.8e-3),
            icosahedron(1.1e-3),
            ShapeKind::Sphere { radius: 1e-3 },
        ]
    };
    let (with, skipped, contacts) = settle_with_skip(shapes(), 8, 20_000, true);
    let (without, none, _) = settle_with_skip(shapes(), 8, 20_000, false);
    assert_eq!(none, 0);
    assert!(
        contacts > 10_000,
        "too few contacts to test anything: {contacts}"
    );
    assert!(skipped > 100_000, "the skip hardly acted: {skipped} pairs");
    assert!(with == without, "the skip changed the result");
}

/// A tilted spheroid whose end reaches over an edge of a turning mesh cube (an STL box
/// spinning about a vertical axis off its centre, so that both the mesh frame's rotation and
/// its origin move): the engine's contact is the exact one, with the overlap and normal of
/// the body–polyhedron contact (`sq_poly` against the same cube in its current pose) to
/// 1e-9 of the overlap and 1e-6 (the searches' tolerances), and a single contact. Printed:
/// the overlap the tangent plane at the bounding sphere's closest point gives (the method used
/// before): measured 2.23e-4 m against the exact 1.27e-5 m, 18 times too deep.
#[test]
fn a_spheroid_over_a_turning_mesh_cubes_edge_meets_the_edge() {
    use dem_runtime::geometry::contact_sq::Placed;
    use dem_runtime::geometry::polyhedron::ConvexPolyhedron;
    use dem_runtime::geometry::polytope::Polytope;
    use dem_runtime::geometry::sq_poly::{sq_poly, PlacedPolytope, Radii, Search};
    use dem_runtime::geometry::superquadric::Superquadric;
    use dem_runtime::walls::WallGeom;
    let (a, b) = (2e-3, 1e-3);
    let h = 3e-3;
    let centre = Vec3::new(4e-3, 0.0, -0.01);
    let corners: Vec<Vec3> = cube_vertices(h)
        .iter()
        .map(|v| Vec3::new(v[0], v[1], v[2]) + centre)
        .collect();
    let hull = ConvexPolyhedron::from_points(&corners).expect("hull");
    let tris: Vec<[[f64; 3]; 3]> = (0..hull.triangles().len())
        .map(|t| hull.triangle(t).map(|v| v.to_array()))
        .collect();
    let mut sc = scene_of(vec![ellipsoid(a, b, b)], 5e6, 0.02);
    let mut wall = mesh_wall("spinning-cube", &tris);
    wall.motion = Some(Motion::Rotate {
        origin: [0.0; 3],
        axis: [0.0, 0.0, 1.0],
        omega: 50.0,
    });
    wall.moving_from_start = true;
    sc.walls.push(wall);
    let mut sim = Simulation::new(
        &sc,
        vec![hertz_mindlin(0.3, 0.5)],
        1e-5,
        std::path::Path::new("."),
    )
    .expect("simulation");
    sim.set_particle_state(0, Vec3::new(0.0, 0.0, 0.015), Vec3::ZERO, Vec3::ZERO)
        .expect("state");
    // Turn the cube by about a radian first.
    for _ in 0..2000 {
        sim.step().expect("step");
    }
    let pose = |sim: &Simulation| match &sim.walls()[0].geom {
        WallGeom::Mesh {
            rotation, origin, ..
        } => (*rotation, *origin),
        _ => unreachable!(),
    };
    let cube = Polytope::from_hull(&hull, centre, Quat::IDENTITY).expect("polytope");
    let sq = Superquadric::ellipsoid(Vec3::new(a, b, b)).expect("shape");
    let radii = Radii { outer: a, inner: b };
    let tilt = Quat::from_axis_angle(Vec3::new(1.0, -1.0, 0.0) / 2f64.sqrt(), 0.7);
    // Distance of the spheroid from the cube in its pose (r, o): centre at `x`, orientation
    // `q` (the polytope's vertices are about the cube's centre in the mesh frame).
    let contact = |(r, o): (Quat, Vec3), x: Vec3, q: Quat| {
        let body = Placed {
            shape: &sq,
            position: x,
            orientation: q,
        };
        let placed = PlacedPolytope {
            poly: &cube,
            center: o + r.rotate(centre),
            orientation: r,
        };
        sq_poly(&body, radii, &placed, None, Search::Distance).expect("distance")
    };
    // Over the edge x = y = h of the cube, from outside and above it, at 1 % of b.
    let (r, o) = pose(&sim);
    let edge = o + r.rotate(centre + Vec3::new(h, h, h * 0.2));
    let dir = r.rotate(Vec3::new(1.0, 1.0, 0.6) / 1.6f64.sqrt());
    let q = r.compose(tilt);
    let (mut lo, mut hi) = (0.0, 2.0 * a);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if contact((r, o), edge + dir * mid, q).distance < -0.01 * b {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let x = edge + dir * lo;
    sim.set_particle_state(0, x, Vec3::ZERO, Vec3::ZERO)
        .expect("state");
    sim.set_particle_orientation(0, q).expect("orientation");
    sim.step().expect("step");
    let now = pose(&sim);
    let exact = contact(now, sim.particles().pos[0], sim.particles().quat[0]);
    let c = sim.contacts();
    {
        let (r, o) = now;
        let x = sim.particles().pos[0];
        let mesh = dem_runtime::mesh::TriMesh::new(
            tris.iter()
                .map(|t| t.map(|v| Vec3::new(v[0], v[1], v[2])))
                .collect(),
        )
        .expect("mesh");
        let mut hits = Vec::new();
        let local = r.rotate_inv(x - o);
        mesh.sphere_contacts(local, a, &mut Default::default(), &mut hits);
        for hit in &hits {
            let point = r.rotate(hit.point) + o;
            let plane = dem_runtime::geometry::contact_sq::ellipsoid_plane_distance(
                sq.semi_axes,
                x,
                sim.particles().quat[0],
                point,
                r.rotate(hit.normal),
            );
            eprintln!(
                "tangent plane: overlap {:.4e} m; exact {:.4e} m",
                -plane, -exact.distance
            );
        }
    }
    assert_eq!(c.len(), 1, "{c:?}");
    assert!(exact.distance < 0.0);
    assert!(
        (c[0].overlap + exact.distance).abs() < 1e-9 * exact.distance.abs(),
        "overlap {} against the polyhedron's {}",
        c[0].overlap,
        -exact.distance
    );
    assert!(
        (c[0].normal + exact.normal).norm() < 1e-6,
        "{:?} against {:?}",
        c[0].normal,
        exact.normal
    );
}

/// A mesh floor that spans a periodic axis continues across the periodic face: a tilted
/// spheroid whose lowest point lies beyond the face (its centre inside the box, near the
/// face, on either side) rests on the floor's other end. One contact, the face's plane
/// contact (closed form, to 1e-9 of the overlap), with the floor's normal; the floor's end
/// edges on the periodic faces are the cut, not the surface's, and give none.
#[test]
fn a_periodic_mesh_floor_continues_across_the_face() {
    use dem_runtime::geometry::contact_sq::{ellipsoid_plane_distance, Placed};
    use dem_runtime::geometry::superquadric::Superquadric;
    let (a, b) = (2e-3, 1e-3);
    let (half, z0) = (0.02, -0.015);
    let mut sc = scene_of(vec![ellipsoid(a, b, b)], 5e6, half);
    sc.domain.periodic = [true, false, false];
    sc.domain.walls = None;
    sc.walls.push(mesh_wall(
        "periodic-floor",
        &[
            [[-half, -0.01, z0], [half, -0.01, z0], [half, 0.01, z0]],
            [[-half, -0.01, z0], [half, 0.01, z0], [-half, 0.01, z0]],
        ],
    ));
    let sq = Superquadric::ellipsoid(Vec3::new(a, b, b)).expect("shape");
    for side in [1.0, -1.0] {
        let mut sim = Simulation::new(
            &sc,
            vec![hertz_mindlin(0.3, 0.5)],
            1e-6,
            std::path::Path::new("."),
        )
        .expect("simulation");
        // Tilted about y so that the lowest point lies towards the face at x = side·half.
        let q = Quat::from_axis_angle(Vec3::new(0.0, 1.0, 0.0), side * 0.35);
        let probe = Placed {
            shape: &sq,
            position: Vec3::ZERO,
            orientation: q,
        };
        let low = probe.support(Vec3::new(0.0, 0.0, -1.0));
        let delta = 1e-5;
        let x = Vec3::new(side * (half - 0.3e-3), 0.0, z0 - low.z - delta);
        assert!(
            side * (x.x + low.x) > half,
            "the lowest point is beyond the face"
        );
        sim.set_particle_state(0, x, Vec3::ZERO, Vec3::ZERO)
            .expect("state");
        sim.set_particle_orientation(0, q).expect("orientation");
        sim.step().expect("step");
        let c = sim.contacts();
        assert_eq!(c.len(), 1, "side {side}: {c:?}");
        let p = sim.particles();
        let expected = -ellipsoid_plane_distance(
            sq.semi_axes,
            p.pos[0],
            p.quat[0],
            Vec3::new(0.0, 0.0, z0),
            Vec3::new(0.0, 0.0, 1.0),
        );
        assert!(
            (c[0].overlap - expected).abs() < 1e-9 * expected,
            "side {side}: overlap {} against {expected}",
            c[0].overlap
        );
        assert!((c[0].normal - Vec3::new(0.0, 0.0, 1.0)).norm() < 1e-12);
    }
}

/// Elastic, frictionless spheroids thrown from the corners of a closed box at an icosahedral
/// mesh obstacle in its middle (no gravity) strike its faces, edges and vertices. With a
/// linear spring on the depth (no damping, no friction: the force is −k·δ along the normal,
/// the gradient of k·δ²/2 where δ is the signed distance, whose normal turns continuously from
/// one face's to the next over a convex surface) the exact mesh contact is conservative, and
/// the kinetic energy (translation and rotation) is kept to the integrator's error, which must
/// fall with the step: measured 1.7e-4 at dt = 4 µs and 3.6e-5 at 2 µs (3.6e-6 at 1 µs) over
/// 0.08 s with some 300–600 contact-steps at edges or vertices. Asserted: below 1e-4 at 2 µs
/// and at least three times smaller than at 4 µs (second order), with edge or vertex contacts
/// (normals along no face normal) as well as face contacts. (With Hertz, whose stiffness
/// follows the curvature at the turning contact point, the model itself is not conservative
/// for spinning bodies; not tested here.)
#[test]
fn elastic_spheroids_around_a_mesh_obstacle_conserve_energy() {
    let err_4 = obstacle_energy_error(4e-6);
    let err_2 = obstacle_energy_error(2e-6);
    assert!(err_2 < 1e-4, "energy error {err_2} at dt = 2 µs");
    assert!(
        err_2 < err_4 / 3.0,
        "energy error {err_4} at 4 µs, {err_2} at 2 µs"
    );
}

/// The relative change of the kinetic energy over 0.08 s of the obstacle scene of
/// `elastic_spheroids_around_a_mesh_obstacle_conserve_energy` at step `dt`.
fn obstacle_energy_error(dt: f64) -> f64 {
    use dem_runtime::geometry::polyhedron::ConvexPolyhedron;
    let mut sc = scene_of(vec![ellipsoid(2e-3, 1e-3, 1e-3); 8], 1e7, 0.006);
    sc.domain.walls = Some(0);
    let ico: Vec<Vec3> = icosahedron_vertices(2.5e-3)
        .iter()
        .map(|v| Vec3::new(v[0], v[1], v[2]))
        .collect();
    let hull = ConvexPolyhedron::from_points(&ico).expect("hull");
    let tris: Vec<[[f64; 3]; 3]> = (0..hull.triangles().len())
        .map(|t| hull.triangle(t).map(|v| v.to_array()))
        .collect();
    let normals: Vec<Vec3> = (0..hull.triangles().len())
        .map(|t| {
            let [a, b, c] = hull.triangle(t);
            let n = (b - a).cross(c - a);
            n / n.norm()
        })
        .collect();
    sc.walls.push(mesh_wall("obstacle", &tris));
    let mut sim = Simulation::new(
        &sc,
        vec![dem_runtime::reference::linear_spring_dashpot(
            1.0, 0.0, 2000.0, 0.0,
        )],
        dt,
        std::path::Path::new("."),
    )
    .expect("simulation");
    let mut rng = dem_runtime::rng::Rng::new(29);
    for k in 0..8 {
        let s = |b: usize| if k >> b & 1 == 1 { 1.0 } else { -1.0 };
        let x = Vec3::new(s(0), s(1), s(2)) * 3.5e-3;
        // Towards the obstacle, off its centre by up to 2 mm, at 0.3 m/s.
        let aim = Vec3::new(
            rng.uniform(-2e-3, 2e-3),
            rng.uniform(-2e-3, 2e-3),
            rng.uniform(-2e-3, 2e-3),
        );
        let v = (aim - x) * (0.3 / (aim - x).norm());
        sim.set_particle_state(k, x, v, Vec3::ZERO).expect("state");
        let axis = Vec3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 1.0);
        let q = Quat::from_axis_angle(axis / axis.norm(), rng.uniform(0.0, 3.0));
        sim.set_particle_orientation(k, q).expect("orientation");
    }
    let wall = sim
        .walls()
        .iter()
        .position(|w| w.name == "obstacle")
        .expect("the obstacle");
    let e0 = sim.mechanical_energy();
    let (mut faces, mut others) = (0usize, 0usize);
    for _ in 0..(0.08 / dt).round() as usize {
        sim.step().expect("step");
        for c in sim.contacts() {
            if c.wall && c.b as usize == wall {
                if normals.iter().any(|n| c.normal.dot(*n).abs() > 1.0 - 1e-9) {
                    faces += 1;
                } else {
                    others += 1;
                }
            }
        }
    }
    assert!(
        faces > 100 && others > 100,
        "mesh contact-steps: {faces} at faces, {others} at edges or vertices"
    );
    rel(sim.mechanical_energy(), e0)
}

/// The contact record of an exact pair carries the kinematics at the contact point: two
/// spheroids meet tip to tip along x, particle 0 moving (v, w, 0) and spinning at s about z,
/// particle 1 moving (−v, 0, 0). At the first step in contact the force has acted for less
/// than a step, so rigid-body kinematics give, with the normal n = (−1, 0, 0) from 1 towards
/// 0 and the contact point at 0's tip, lever (a, 0, 0): overlap rate 2v, tangential velocity
/// (0, w + s·a, 0) (the tip's velocity ω × lever adds to w), relative spin (0, 0, s) and
/// reduced mass m/2. Tolerance 1e-3 of the speeds: the velocity change of that step and the
/// tip's turn by s·t before contact, both below 1e-4 here; the normal to 1e-4, as the tips
/// slide apart sideways by w·t before they meet, which tilts the normal by about
/// w·t/(2b²/a) = 3e-5; 1e-12 for the reduced mass (two roundings).
#[test]
fn exact_pair_records_carry_the_contact_kinematics() {
    let (a, b, young) = (2e-3, 1e-3, 48e9);
    let (v, w, s) = (0.2, 0.05, 10.0);
    let sc = scene_of(vec![ellipsoid(a, b, b), ellipsoid(a, b, b)], young, 0.05);
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * a * b * b;
    let side_and_spin = (Vec3::new(0.0, w, 0.0), Vec3::new(0.0, 0.0, s));
    let mut sim = approaching(&sc, 1e-7, [a, a], v, side_and_spin);
    let mut record = None;
    for _ in 0..100 {
        sim.step().expect("step");
        if let Some(c) = sim.contacts().first() {
            record = Some(*c);
            break;
        }
    }
    let c = record.expect("the spheroids met");
    let (estar, _) = effective_moduli(young, 0.3, young, 0.3);
    assert!(
        (c.normal - Vec3::new(-1.0, 0.0, 0.0)).norm() < 1e-4,
        "{c:?}"
    );
    assert!(rel(c.overlap_rate, 2.0 * v) < 1e-3, "{c:?}");
    let vt = Vec3::new(0.0, w + s * a, 0.0);
    assert!(
        (c.tangential_velocity - vt).norm() < 1e-3 * vt.norm(),
        "{c:?}"
    );
    assert!((c.relative_angular_velocity - Vec3::new(0.0, 0.0, s)).norm() < 1e-3 * s);
    assert!(rel(c.reduced_mass, m / 2.0) < 1e-12, "{c:?}");
    assert!(rel(c.young_eff, estar) < 1e-12, "{c:?}");
    assert!(
        (c.lever_a - Vec3::new(a, 0.0, 0.0)).norm() < 1e-3 * a,
        "{c:?}"
    );
    assert!(c.ratio > 0.0 && c.ratio < 1e-3, "{c:?}");
}

/// A cube under a law on the overlap volume straddles the bend of a mesh of two flat patches
/// (planes z = z0 ∓ α y on either side of y = 0, two triangles each), a ridge and a valley.
/// The patches' contacts together share with it what the solid behind the mesh holds,
/// computed apart from the engine: the ridge's solid is convex (the roof below both planes:
/// a prism, `poly_poly_volume`), the valley's the union of the half-spaces below each plane,
/// |A ∩ (H1 ∪ H2)| = |A ∩ H1| + |A ∩ H2| − |A ∩ H1 ∩ H2| (`poly_plane_volume` twice, less the
/// roof); the area vectors add the same way (exact: 1e-12). The tangent planes of the two
/// patches, before, cut the whole cube each: 3.9 times the volume at the ridge, 2 % more at
/// the valley (checked to differ by more than 1 %).
#[test]
fn a_cube_across_a_mesh_bend_shares_what_lies_behind_it() {
    use dem_runtime::geometry::overlap_volume::{poly_plane_volume, poly_poly_volume};
    use dem_runtime::reference::feng_volume;
    let (h, l, z0, alpha) = (1e-3, 0.01, -5e-3, 0.3);
    let turn = Quat::from_axis_angle(
        Vec3::new(0.3, -0.5, 0.8) / Vec3::new(0.3, -0.5, 0.8).norm(),
        0.4,
    )
    .normalized();
    for ridge in [true, false] {
        let mut sc = scene_of(vec![cube(h)], 5e6, 0.02);
        sc.groups[0].orientation = OrientationInit::Fixed([turn.w, turn.x, turn.y, turn.z]);
        let zy = |y: f64| {
            if ridge {
                z0 - alpha * y.abs()
            } else {
                z0 + alpha * y.abs()
            }
        };
        let v = |x: f64, y: f64| [x, y, zy(y)];
        sc.walls.push(mesh_wall(
            if ridge { "ridge" } else { "valley" },
            &[
                [v(-l, -l), v(l, -l), v(l, 0.0)],
                [v(-l, -l), v(l, 0.0), v(-l, 0.0)],
                [v(-l, 0.0), v(l, 0.0), v(l, l)],
                [v(-l, 0.0), v(l, l), v(-l, l)],
            ],
        ));
        let mut sim = Simulation::new(
            &sc,
            vec![feng_volume(1e5, 0.0)],
            1e-9,
            std::path::Path::new("."),
        )
        .expect("simulation");
        let x0 = Vec3::new(0.2 * h, 0.3 * h, z0 + if ridge { 0.7 * h } else { 1.1 * h });
        sim.set_particle_state(0, x0, Vec3::ZERO, Vec3::ZERO)
            .expect("state");
        sim.step().expect("step");
        let (x, q) = (sim.particles().pos[0], sim.particles().quat[0]);
        let c = sim.contacts();
        assert_eq!(c.len(), 2, "one contact per patch: {c:?}");
        let volume: f64 = c.iter().map(|k| k.overlap_volume).sum();
        let area = c
            .iter()
            .fold(Vec3::ZERO, |s, k| s - k.normal * k.contact_area);
        // The roof below both planes within the mesh, as a convex prism along x.
        let deep = z0 - 0.02;
        let mut pts = Vec::new();
        for xx in [-l, l] {
            for (y, z) in [
                (-l, z0 - alpha * l),
                (0.0, z0),
                (l, z0 - alpha * l),
                (l, deep),
                (-l, deep),
            ] {
                pts.push(Vec3::new(xx, y, z));
            }
        }
        let roof = hull_polytope(&pts);
        let hull =
            dem_runtime::geometry::polyhedron::ConvexPolyhedron::from_points(&pts).expect("roof");
        let body = cube_polytope(h);
        let down = Vec3::new(0.0, 0.0, -1.0);
        let shared = poly_poly_volume(&body, x, q, &roof, hull.centroid(), Quat::IDENTITY, down);
        let cut =
            |nrm: Vec3| poly_plane_volume(&body, x, q, Vec3::new(0.0, 0.0, z0), nrm).expect("cut");
        // The two planes' normals (up, the cube's side): z = z0 ∓ α y on the side y > 0.
        let s = if ridge { 1.0 } else { -1.0 };
        let n_pos = Vec3::new(0.0, s * alpha, 1.0) / (1.0 + alpha * alpha).sqrt();
        let n_neg = Vec3::new(0.0, -s * alpha, 1.0) / (1.0 + alpha * alpha).sqrt();
        let (c1, c2) = (cut(n_pos), cut(n_neg));
        let (want_v, want_s) = if ridge {
            let s = shared.expect("the cube reaches into the roof");
            (s.volume, s.area)
        } else {
            let (sv, ss) = shared.map_or((0.0, Vec3::ZERO), |s| (s.volume, s.area));
            (c1.volume + c2.volume - sv, c1.area + c2.area - ss)
        };
        // What the two patches' tangent planes gave: each plane's whole cut.
        let planes = c1.volume + c2.volume;
        assert!(rel(planes, want_v) > 0.01, "{planes} {want_v}");
        assert!(rel(volume, want_v) < 1e-12, "{volume} vs {want_v} ({c:?})");
        assert!(
            (area - want_s).norm() < 1e-12 * want_s.norm(),
            "{area:?} vs {want_s:?}"
        );
        assert!(want_v > 0.0);
    }
}

/// A tilted cube under a law on the overlap volume hangs over the rim of a flat mesh (the
/// square x ∈ [−l, 0], z = z0, two triangles): only the part over the mesh counts. Its volume
/// is what the cube shares with the box x ≤ 0, z ≤ z0 under the mesh (`poly_poly_volume`,
/// 1e-12), and the contact's overlap is the depth of that part, less than that of the cube's
/// lowest corner, which hangs beyond the rim. *Why:* the infinite plane's depth grew as a
/// grain slid off a hopper's outlet while its volume shrank, and the run stopped as unstable.
#[test]
fn a_cube_over_a_mesh_rim_counts_only_the_part_over_the_mesh() {
    use dem_runtime::geometry::overlap_volume::poly_poly_volume;
    use dem_runtime::reference::feng_volume;
    let (h, l, z0) = (1e-3, 0.01, -5e-3);
    let turn = Quat::from_axis_angle(Vec3::new(0.0, 1.0, 0.0), 0.5).normalized();
    let mut sc = scene_of(vec![cube(h)], 5e6, 0.02);
    sc.groups[0].orientation = OrientationInit::Fixed([turn.w, turn.x, turn.y, turn.z]);
    sc.walls.push(mesh_wall(
        "rim",
        &[
            [[-l, -l, z0], [0.0, -l, z0], [0.0, l, z0]],
            [[-l, -l, z0], [0.0, l, z0], [-l, l, z0]],
        ],
    ));
    let mut sim = Simulation::new(
        &sc,
        vec![feng_volume(1e5, 0.0)],
        1e-9,
        std::path::Path::new("."),
    )
    .expect("simulation");
    sim.set_particle_state(
        0,
        Vec3::new(-0.2 * h, 0.0, z0 + 1.1 * h),
        Vec3::ZERO,
        Vec3::ZERO,
    )
    .expect("state");
    sim.step().expect("step");
    let (x, q) = (sim.particles().pos[0], sim.particles().quat[0]);
    let c = sim.contacts();
    assert_eq!(c.len(), 1, "{c:?}");
    let mut pts = Vec::new();
    for xx in [-l, 0.0] {
        for yy in [-l, l] {
            for zz in [z0 - 0.01, z0] {
                pts.push(Vec3::new(xx, yy, zz));
            }
        }
    }
    let under = hull_polytope(&pts);
    let centroid = Vec3::new(-0.5 * l, 0.0, z0 - 0.005);
    let body = cube_polytope(h);
    let want = poly_poly_volume(
        &body,
        x,
        q,
        &under,
        centroid,
        Quat::IDENTITY,
        Vec3::new(0.0, 0.0, -1.0),
    )
    .expect("shared");
    assert!(
        rel(c[0].overlap_volume, want.volume) < 1e-12,
        "{c:?} {want:?}"
    );
    let lowest = (0..8)
        .map(|k| {
            let s = |b: usize| if k >> b & 1 == 1 { h } else { -h };
            (x + q.rotate(Vec3::new(s(0), s(1), s(2)))).z
        })
        .fold(f64::INFINITY, f64::min);
    assert!(
        c[0].overlap > 0.0 && c[0].overlap < z0 - lowest - 0.1 * h,
        "{c:?} lowest {lowest}"
    );
}

/// Cubes under a law on the overlap volume near the faces and corners of a box periodic in x
/// and y, over a mesh floor that spans the box: the floor continues across the faces, so a
/// cube shares with it what it shares with the infinite plane of the floor
/// (`poly_plane_volume`, a kernel of its own: volume to 1e-12, or 1e-15 of the cube's volume
/// for a sliver, line of action to 1e-9 of the cube's size), though parts of it lie beyond
/// the faces. One contact, along the floor's
/// normal, its overlap the depth of the lowest corner. First a cube at a corner with parts
/// beyond both faces (asserted), then 60 random orientations and places within 1.5 half-sides
/// of a face. Without the body's periodic images the parts beyond the faces went uncounted
/// (the corner cube's volume came out at 35 % of the plane's).
#[test]
fn cubes_at_periodic_faces_share_with_the_floor_what_the_plane_takes() {
    use dem_runtime::geometry::overlap_volume::poly_plane_volume;
    use dem_runtime::reference::feng_volume;
    use dem_runtime::rng::Rng;
    let (h, half, z0) = (1e-3, 0.01, -5e-3);
    let mut sc = scene_of(vec![cube(h)], 5e6, half);
    sc.domain.periodic = [true, true, false];
    sc.domain.walls = None;
    sc.walls.push(mesh_wall(
        "periodic-corner",
        &[
            [[-half, -half, z0], [half, -half, z0], [half, half, z0]],
            [[-half, -half, z0], [half, half, z0], [-half, half, z0]],
        ],
    ));
    let mut sim = Simulation::new(
        &sc,
        vec![feng_volume(1e5, 0.0)],
        1e-9,
        std::path::Path::new("."),
    )
    .expect("simulation");
    let axis = Vec3::new(0.3, -0.5, 0.8);
    let mut configs = vec![(
        Vec3::new(half - 0.1 * h, half - 0.2 * h, z0 + 0.5 * h),
        Quat::from_axis_angle(axis / axis.norm(), 0.7).normalized(),
    )];
    let mut rng = Rng::new(41);
    for _ in 0..60 {
        let q = Quat::from_rotation_vector(Vec3::new(
            rng.uniform(-3.0, 3.0),
            rng.uniform(-3.0, 3.0),
            rng.uniform(-3.0, 3.0),
        ));
        let near = |rng: &mut Rng| {
            let side = if rng.uniform(0.0, 1.0) < 0.5 {
                -1.0
            } else {
                1.0
            };
            side * (half - rng.uniform(0.0, 1.5) * h)
        };
        let x = Vec3::new(
            near(&mut rng),
            near(&mut rng),
            z0 + rng.uniform(1.0, 1.7) * h,
        );
        configs.push((x, q));
    }
    let up = Vec3::new(0.0, 0.0, 1.0);
    let mut counted = 0;
    for (k, &(x0, q0)) in configs.iter().enumerate() {
        sim.set_particle_state(0, x0, Vec3::ZERO, Vec3::ZERO)
            .expect("state");
        sim.set_particle_orientation(0, q0).expect("orientation");
        sim.step().expect("step");
        let (x, q) = (sim.particles().pos[0], sim.particles().quat[0]);
        let c = sim.contacts();
        let corners: Vec<Vec3> = (0..8)
            .map(|k| {
                let s = |b: usize| if k >> b & 1 == 1 { h } else { -h };
                x + q.rotate(Vec3::new(s(0), s(1), s(2)))
            })
            .collect();
        let Some(want) = poly_plane_volume(&cube_polytope(h), x, q, Vec3::new(0.0, 0.0, z0), up)
        else {
            assert!(c.is_empty(), "{k}: {c:?}");
            continue;
        };
        if k == 0 {
            // The cut reaches across both faces: corners below the floor beyond each.
            let below: Vec<&Vec3> = corners.iter().filter(|p| p.z < z0).collect();
            assert!(
                below.iter().any(|p| p.x > half) && below.iter().any(|p| p.y > half),
                "{below:?}"
            );
        }
        assert_eq!(c.len(), 1, "{k}: {c:?}");
        // (With a floor at the rounding of the body's own sums, for the slivers.)
        let cube_volume = 8.0 * h * h * h;
        assert!(
            (c[0].overlap_volume - want.volume).abs() < 1e-12 * want.volume + 1e-15 * cube_volume,
            "{k}: {} against {}",
            c[0].overlap_volume,
            want.volume
        );
        assert!((c[0].normal - up).norm() < 1e-12, "{k}: {:?}", c[0].normal);
        // The contact point, from the particle centre (one sphere, no offset).
        let off = x + c[0].lever_a - want.point;
        assert!(
            off.x.abs() < 1e-9 * h && off.y.abs() < 1e-9 * h,
            "{k}: {off:?}"
        );
        let lowest = corners.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        assert!(
            (c[0].overlap - (z0 - lowest)).abs() < 1e-12 * (z0 - lowest) + 1e-15 * h,
            "{k}: {c:?} lowest {lowest}"
        );
        counted += 1;
    }
    assert!(
        counted > 40,
        "{counted} of the placements touched the floor"
    );
}

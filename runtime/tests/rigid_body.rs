//! Mass properties of clumps (union of spheres) and rigid-body rotation.

mod common;

use common::*;
use dem_runtime::math::{Quat, Vec3};
use dem_runtime::reference::hertz_mindlin;
use dem_runtime::scene::*;
use dem_runtime::shapes::{sphere_union_moments, sphere_union_moments_brute, ShapeInfo};
use dem_runtime::Simulation;
use std::f64::consts::PI;

fn clump(spheres: &[([f64; 3], f64)]) -> Shape {
    Shape {
        name: "c".into(),
        kind: ShapeKind::Clump {
            spheres: spheres
                .iter()
                .map(|(c, r)| ClumpSphere {
                    center: *c,
                    radius: *r,
                })
                .collect(),
        },
    }
}

#[test]
fn two_sphere_clump_volume_is_the_lens_formula() {
    // Two equal spheres r at distance d: V = 2·(4/3)πr³ − π(4r + d)(2r − d)²/12
    // (lens volume, e.g. Weisstein, "Sphere-Sphere Intersection"). Tolerance 1e-12 (closed form).
    let (r, d) = (0.5e-3, 0.6e-3);
    let info = ShapeInfo::new(&clump(&[
        ([-d / 2.0, 0.0, 0.0], r),
        ([d / 2.0, 0.0, 0.0], r),
    ]))
    .unwrap();
    let v = 2.0 * 4.0 / 3.0 * PI * r.powi(3) - PI * (4.0 * r + d) * (2.0 * r - d).powi(2) / 12.0;
    assert!(
        (info.volume - v).abs() < 1e-12 * v,
        "{} vs {v}",
        info.volume
    );
    assert!(info.com.norm() < 1e-15);
    // Unequal spheres: general lens V = π(r1+r2−d)²(d²+2d r2−3r2²+2d r1+6r1r2−3r1²)/(12d).
    let (r1, r2, d) = (1.0, 0.6, 1.1);
    let info = ShapeInfo::new(&clump(&[([0.0; 3], r1), ([d, 0.0, 0.0], r2)])).unwrap();
    let lens = PI
        * (r1 + r2 - d).powi(2)
        * (d * d + 2.0 * d * r2 - 3.0 * r2 * r2 + 2.0 * d * r1 + 6.0 * r1 * r2 - 3.0 * r1 * r1)
        / (12.0 * d);
    let v = 4.0 / 3.0 * PI * (r1.powi(3) + r2.powi(3)) - lens;
    assert!((info.volume - v).abs() < 1e-12 * v);
}

#[test]
fn union_inertia_matches_brute_force_integration() {
    // Closed form (lens) and the grid overcount (three mutually overlapping spheres) against a
    // brute-force midpoint integration of the indicator on 140³ cells: agreement to 1 % (the
    // brute-force grid's own error is ~0.3 % at this resolution).
    let cases: Vec<Vec<(Vec3, f64)>> = vec![
        vec![
            (Vec3::new(0.0, 0.0, 0.0), 1.0),
            (Vec3::new(1.2, 0.3, 0.0), 0.7),
        ],
        vec![
            (Vec3::new(0.0, 0.0, 0.0), 1.0),
            (Vec3::new(1.0, 0.0, 0.0), 0.8),
            (Vec3::new(0.5, 0.8, 0.2), 0.6),
        ],
    ];
    for s in cases {
        let a = sphere_union_moments(&s, 160);
        let b = sphere_union_moments_brute(&s, 140);
        assert!((a.volume - b.volume).abs() < 0.01 * b.volume);
        let (ca, cb) = (a.centroid(), b.centroid());
        assert!((ca - cb).norm() < 0.01);
        let (ia, ib) = (a.inertia_about_centroid(), b.inertia_about_centroid());
        let scale = ib[0][0] + ib[1][1] + ib[2][2];
        for r in 0..3 {
            for c in 0..3 {
                assert!(
                    (ia[r][c] - ib[r][c]).abs() < 0.01 * scale,
                    "I[{r}][{c}] {} vs {}",
                    ia[r][c],
                    ib[r][c]
                );
            }
        }
    }
}

#[test]
fn sphere_inertia_and_principal_frame() {
    // A sphere: I = 2/5 m r² exactly (per unit density: 8π r⁵/15).
    let info = ShapeInfo::new(&Shape {
        name: "s".into(),
        kind: ShapeKind::Sphere { radius: 0.3 },
    })
    .unwrap();
    assert!(info.isotropic);
    assert!((info.principal_inertia.x - 8.0 * PI * 0.3f64.powi(5) / 15.0).abs() < 1e-15);
    // A clump along y: the smallest principal moment is about the long axis, which the body
    // frame maps to body x (moments ascending).
    let info = ShapeInfo::new(&clump(&[([0.0, -1.0, 0.0], 0.5), ([0.0, 1.0, 0.0], 0.5)])).unwrap();
    let long_axis = info.body_to_shape.rotate(Vec3::new(1.0, 0.0, 0.0));
    assert!((long_axis.y.abs() - 1.0).abs() < 1e-12);
}

#[test]
fn degenerate_polyhedra_are_clear_errors() {
    let mut sc = scene(vec![material("m", 1000.0, 1e7, 0.3)], 0.01, &[[0, 0]], 1.0);
    // Four vertices in one plane enclose no volume: the engine says so, naming the shape.
    sc.shapes[0].kind = ShapeKind::Polyhedron {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ],
    };
    // Only shapes a group uses are prepared (an unused one may be a `clump_of` base).
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [-1.0; 3],
            max: [1.0; 3],
        },
        0.5,
        0.0,
        1,
    ));
    let err = Simulation::new(
        &sc,
        vec![hertz_mindlin(0.5, 0.5)],
        1e-5,
        std::path::Path::new("."),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains(&format!("shape `{}`", sc.shapes[0].name)) && err.contains("coplanar"),
        "{err}"
    );
}

#[test]
fn torque_free_asymmetric_clump_conserves_energy_and_momentum() {
    // Free rigid body with three distinct principal moments spinning near its unstable middle
    // axis. The splitting integrator is symplectic: energy error bounded, O((ω dt)²); here
    // ω·dt ≈ 1e-3; measured ~1e-8, bound 1e-6. |L| is conserved to round-off (1e-12),
    // and |q| = 1 to 1e-14 (renormalised every step).
    let mut sc = scene(vec![material("m", 1000.0, 1e7, 0.3)], 0.01, &[[0, 0]], 10.0);
    sc.shapes[0] = clump(&[
        ([0.0, 0.0, 0.0], 0.01),
        ([0.015, 0.0, 0.0], 0.008),
        ([0.0, 0.012, 0.0], 0.005),
    ]);
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [-1.0; 3],
            max: [1.0; 3],
        },
        0.1,
        1.0,
        1,
    ));
    let mut sim = Simulation::new(
        &sc,
        vec![hertz_mindlin(0.5, 0.5)],
        1e-4,
        std::path::Path::new("."),
    )
    .unwrap();
    let inertia = sim.particles().inertia[0];
    assert!(inertia.x < inertia.y && inertia.y < inertia.z);
    sim.set_particle_orientation(0, Quat::from_axis_angle(Vec3::new(0.0, 0.6, 0.8), 0.3))
        .unwrap();
    let q = sim.particles().quat[0];
    // Mostly about the middle body axis, slightly perturbed.
    let w = q.rotate(Vec3::new(0.05, 10.0, 0.05));
    sim.set_particle_state(0, Vec3::ZERO, Vec3::ZERO, w)
        .unwrap();
    let e0 = sim.stats().rotational_energy;
    let l0 = sim.particles().angmom[0];
    let mut emax: f64 = 0.0;
    let mut flipped = false;
    for _ in 0..30_000 {
        sim.step().unwrap();
        let e = sim.stats().rotational_energy;
        emax = emax.max((e - e0).abs() / e0);
        let wb = sim.particles().quat[0].rotate_inv(sim.particles().omega[0]);
        if wb.y < 0.0 {
            flipped = true;
        }
    }
    let p = sim.particles();
    eprintln!("energy drift {emax}");
    assert!(emax < 1e-6, "energy drift {emax}");
    assert!((p.angmom[0] - l0).norm() < 1e-12 * l0.norm());
    assert!((p.quat[0].norm() - 1.0).abs() < 1e-14);
    // The intermediate-axis (Dzhanibekov) flip shows the Euler equations are really integrated;
    // ω += T/I would keep spinning about the same axis.
    assert!(flipped, "no intermediate-axis flip");
}

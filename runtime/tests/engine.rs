//! Engine behaviour: placement, input errors, contact history, determinism, a small settling
//! run with its output files.

mod common;

use common::*;
use dem_runtime::math::Vec3;
use dem_runtime::placement::{lattice, parse_particle_text};
use dem_runtime::reference::hertz_mindlin;
use dem_runtime::scene::*;
use dem_runtime::{RunOptions, RuntimeError, Simulation};
use std::path::Path;

#[test]
fn lattice_follows_s1() {
    // S1.md: box 60 × 60 × 300 mm, spacing 2.2 mm, first centre 1.1 mm from the walls,
    // x first, then y, then z: 27 × 27 per layer, 28 layers (the last partial). Exact up to
    // the round-off of margin + i·spacing (1e-15 m).
    let region = Aabb {
        min: [0.0; 3],
        max: [0.06, 0.06, 0.3],
    };
    let p = lattice("beads", &region, 2.2e-3, 1.1e-3, 20_000).unwrap();
    assert_eq!(p.len(), 20_000);
    let close = |a: Vec3, b: [f64; 3]| (a - Vec3::from_array(b)).norm() < 1e-15;
    assert!(close(p[0], [1.1e-3, 1.1e-3, 1.1e-3]));
    assert!(close(p[26], [1.1e-3 + 26.0 * 2.2e-3, 1.1e-3, 1.1e-3]));
    assert!(close(p[27], [1.1e-3, 3.3e-3, 1.1e-3]));
    assert!(close(p[729], [1.1e-3, 1.1e-3, 3.3e-3]));
    // 19 999 = 27·729 + 11·27 + 19.
    assert!(close(
        p[19_999],
        [
            1.1e-3 + 19.0 * 2.2e-3,
            1.1e-3 + 11.0 * 2.2e-3,
            1.1e-3 + 27.0 * 2.2e-3
        ]
    ));
    let layers = p
        .iter()
        .map(|x| ((x.z - 1.1e-3) / 2.2e-3).round() as i64)
        .max()
        .unwrap()
        + 1;
    assert_eq!(layers, 28);
    // More than fits is an error, not a silent truncation.
    let small = Aabb {
        min: [0.0; 3],
        max: [0.01, 0.01, 0.01],
    };
    let err = lattice("beads", &small, 2.2e-3, 1.1e-3, 1000)
        .unwrap_err()
        .to_string();
    assert!(err.contains("holds only 64"), "{err}");
}

#[test]
fn particle_file_errors_have_line_numbers() {
    let f = Path::new("init.txt");
    let ok =
        parse_particle_text("# header\n0 0 0 1 2 3\n\n1 1 1 0 0 0 0.5 0 0 # spin\n", f).unwrap();
    assert_eq!(ok.len(), 2);
    assert_eq!(ok[1].omega, Some(Vec3::new(0.5, 0.0, 0.0)));
    let msg = |t: &str| parse_particle_text(t, f).unwrap_err().to_string();
    let e = msg("0 0 0 0 0 0\n1 2 3\n");
    assert!(
        e.contains("line 2") && e.contains("expected 6 numbers"),
        "{e}"
    );
    let e = msg("0 0 0 0 0 0\n\n0 0 x 0 0 0\n");
    assert!(
        e.contains("line 3") && e.contains("`x` is not a number"),
        "{e}"
    );
    let e = msg("0 0 inf 0 0 0\n");
    assert!(e.contains("line 1") && e.contains("not a finite"), "{e}");
    // A missing file through the scene: an I/O error naming the file.
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], 1e-3, &[[0, 0]], 0.1);
    let mut g = lattice_group(
        0,
        0,
        Aabb {
            min: [0.0; 3],
            max: [0.0; 3],
        },
        1.0,
        0.0,
        0,
    );
    g.placement = Placement::File {
        path: "no-such-file.txt".into(),
    };
    sc.groups.push(g);
    let e = Simulation::new(
        &sc,
        vec![hertz_mindlin(0.5, 0.5)],
        1e-5,
        Path::new("/nonexistent"),
    )
    .unwrap_err();
    assert!(matches!(e, RuntimeError::Io { .. }), "{e}");
    assert!(e.to_string().contains("no-such-file.txt"));
}

#[test]
fn particle_file_placement_reads_state() {
    let dir = scratch("file-placement");
    std::fs::write(
        dir.join("init.txt"),
        "0.01 0.02 0.03 0.1 0 0\n-0.01 0 0 0 0 0 0 0 7\n",
    )
    .unwrap();
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], 1e-3, &[[0, 0]], 0.1);
    let mut g = lattice_group(
        0,
        0,
        Aabb {
            min: [0.0; 3],
            max: [0.0; 3],
        },
        1.0,
        0.0,
        0,
    );
    g.placement = Placement::File {
        path: "init.txt".into(),
    };
    sc.groups.push(g);
    let sim = Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, &dir).unwrap();
    let p = sim.particles();
    assert_eq!(p.len(), 2);
    assert_eq!(p.pos[0], Vec3::new(0.01, 0.02, 0.03));
    assert_eq!(p.vel[0], Vec3::new(0.1, 0.0, 0.0));
    assert_eq!(p.omega[1], Vec3::new(0.0, 0.0, 7.0));
}

/// Two spheres sliding past each other: an oblique, frictional contact.
fn oblique_pair(skin: Option<f64>) -> Simulation {
    let r = 1e-3;
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 0.1);
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [-0.05; 3],
            max: [0.05; 3],
        },
        0.01,
        0.0,
        2,
    ));
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-6, Path::new(".")).unwrap();
    if let Some(s) = skin {
        sim.set_skin(s).unwrap();
    }
    sim.set_particle_state(
        0,
        Vec3::new(-0.004, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::ZERO,
    )
    .unwrap();
    sim.set_particle_state(1, Vec3::new(0.0, 1.9e-3, 0.0), Vec3::ZERO, Vec3::ZERO)
        .unwrap();
    sim
}

#[test]
fn history_survives_rebuilds_and_is_dropped_on_separation() {
    // Tiny skin: the list is rebuilt nearly every step; huge skin: never during the contact.
    // The trajectories must agree bit for bit (the history is keyed by the pair, not the list).
    let mut a = oblique_pair(Some(1e-7));
    let mut b = oblique_pair(Some(0.02));
    let key = 1u64; // spheres 0 and 1: 0 << 32 | 1
    let (mut seen, mut ended) = (false, false);
    for _ in 0..8000 {
        a.step().unwrap();
        b.step().unwrap();
        assert_eq!(a.particles().pos[0], b.particles().pos[0]);
        match a.contact_state(key) {
            Some(s) => {
                assert!(!ended, "contact came back");
                seen = true;
                assert!(s.iter().any(|v| *v != 0.0));
            }
            None if seen => ended = true,
            None => {}
        }
    }
    assert!(
        seen && ended,
        "no complete contact (seen {seen}, ended {ended})"
    );
    assert!(a.neighbor_rebuilds() > 100 * b.neighbor_rebuilds().max(1) / 10);
    // After separation the history is gone; a fresh contact starts from the initial state:
    // after one step its spring is exactly v_t·dt (projected), not the old value.
    assert!(a.contact_state(key).is_none());
    a.set_particle_state(
        0,
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(0.5, 0.0, 0.0),
        Vec3::ZERO,
    )
    .unwrap();
    a.set_particle_state(1, Vec3::new(0.0, 1.99e-3, 0.0), Vec3::ZERO, Vec3::ZERO)
        .unwrap();
    a.step().unwrap();
    let s = a.contact_state(key).expect("in contact");
    let c = a.contacts()[0];
    assert!((s[0] - c.tangential_velocity.x * a.dt()).abs() < 1e-3 * (0.5 * a.dt()));
}

fn settle_scene(count: u64) -> Scene {
    settle_scene_spaced(count, 2.02e-3)
}

fn settle_scene_spaced(count: u64, spacing: f64) -> Scene {
    // S1-like: 2 mm beads, E = 5 MPa, ν = 0.3, e = 0.5, μ = 0.5, a closed box; a dense lattice
    // (`settle_scene`: spacing 2.02 mm) so that contacts form in the first steps.
    let r = 1e-3;
    let mut sc = scene(vec![material("glass", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 0.0);
    sc.name = "settle".into();
    sc.gravity = [0.0, 0.0, -9.81];
    sc.domain = Domain {
        min: [0.0; 3],
        max: [0.02, 0.02, 0.1],
        periodic: [false; 3],
        walls: Some(0),
    };
    let mut g = lattice_group(
        0,
        0,
        Aabb {
            min: [0.0; 3],
            max: [0.02, 0.02, 0.1],
        },
        spacing,
        1.0e-3,
        count,
    );
    g.velocity = VectorInit::Random {
        amplitude: 0.05,
        seed: 12345,
    };
    sc.groups.push(g);
    sc.schedule.end_time = 200.0 * 1e-5;
    sc
}

/// Positions, velocities and angular velocities after `steps` steps of `settle_scene(count)`
/// on `threads` threads.
fn settled_state(threads: usize, count: u64, steps: u64, spacing: f64) -> Vec<[f64; 3]> {
    let sc = settle_scene_spaced(count, spacing);
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new(".")).unwrap();
    let opts = RunOptions {
        out_dir: scratch(&format!("threads{threads}_{count}")),
        max_steps: Some(steps),
        threads,
        ..Default::default()
    };
    sim.run_schedule(&opts, &mut |_| {}).unwrap();
    state_of(&sim)
}

/// Positions, velocities and angular velocities of `sim`'s particles.
fn state_of(sim: &Simulation) -> Vec<[f64; 3]> {
    let p = sim.particles();
    p.pos
        .iter()
        .chain(p.vel.iter())
        .chain(p.omega.iter())
        .map(|v| v.to_array())
        .collect()
}

fn assert_same_bits(a: &[[f64; 3]], b: &[[f64; 3]], what: &str) {
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        for c in 0..3 {
            assert_eq!(x[c].to_bits(), y[c].to_bits(), "{what}: value {k}");
        }
    }
}

/// `step_n` defers each step's closing half kick into the next step's kick and drift, as a
/// run does; it must give the bits of one `step` after another (the same additions from the
/// same forces), including the time and the contacts' count.
#[test]
fn step_n_has_the_bits_of_single_steps() {
    let sc = settle_scene(300);
    let new = || Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new(".")).unwrap();
    let (mut a, mut b) = (new(), new());
    for _ in 0..150 {
        a.step().unwrap();
    }
    b.step_n(100).unwrap();
    b.step_n(50).unwrap();
    assert_eq!(a.steps(), b.steps());
    assert_eq!(a.time().to_bits(), b.time().to_bits());
    assert!(a.stats().contacts > 100, "contacts {}", a.stats().contacts);
    assert_eq!(a.stats().contacts, b.stats().contacts);
    assert_same_bits(&state_of(&a), &state_of(&b), "step_n");
    // Zero steps change nothing.
    b.step_n(0).unwrap();
    assert_same_bits(&state_of(&a), &state_of(&b), "step_n(0)");
}

/// The contacts are taken in the order of their pair (i, j), whatever list found them, and
/// the wall contacts in the order of their sphere: so when and how often the neighbour list
/// is rebuilt, and how many candidates it holds, changes no bit of a settling bed with
/// walls. A skin of 0.02 mm (a build every few steps) and one of 2 mm (candidates two
/// diameters apart) against the default half radius; the bed must be in contact and the
/// small skin must rebuild far more often, or the test shows nothing.
#[test]
fn a_bed_has_the_same_bits_for_any_neighbour_skin() {
    let sc = settle_scene(300);
    let with_skin = |skin: Option<f64>| {
        let mut sim =
            Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new(".")).unwrap();
        if let Some(s) = skin {
            sim.set_skin(s).unwrap();
        }
        sim.step_n(200).unwrap();
        sim
    };
    let base = with_skin(None);
    assert!(
        base.stats().contacts > 100,
        "contacts {}",
        base.stats().contacts
    );
    assert!(
        base.stats().wall_contacts > 10,
        "wall contacts {}",
        base.stats().wall_contacts
    );
    for skin in [2e-5, 2e-3] {
        let other = with_skin(Some(skin));
        assert_same_bits(
            &state_of(&base),
            &state_of(&other),
            &format!("skin {skin} m"),
        );
        assert_eq!(base.stats().contacts, other.stats().contacts);
        if skin < base.skin() {
            let (a, b) = (base.neighbor_rebuilds(), other.neighbor_rebuilds());
            assert!(b >= 10 * a, "rebuilds {a} and {b} (skin {skin} m)");
        }
    }
}

#[test]
fn same_result_with_one_and_two_threads() {
    // Bitwise: forces are summed in contact order and kernels run on fixed chunks.
    let a = settled_state(1, 300, 60, 2.02e-3);
    let b = settled_state(2, 300, 60, 2.02e-3);
    assert_eq!(a.len(), 900);
    assert_same_bits(&a, &b, "2 threads");
}

/// A bed in contact within a few steps (lattice spacing 2.0005 mm for 2 mm beads: 2 700 to
/// 3 800 contacts, 21 to 30 chunks): on two threads the second worker adds straight to the
/// particles out of the front worker's reach, on three a third leaves records from the back,
/// and the split point moves from step to step with the workers' speeds. None of that may
/// change a bit.
#[test]
fn a_dense_bed_has_the_same_bits_on_one_two_and_three_threads() {
    let a = settled_state(1, 2000, 60, 2.0005e-3);
    for threads in [2, 3] {
        let b = settled_state(threads, 2000, 60, 2.0005e-3);
        assert_same_bits(&a, &b, &format!("{threads} threads"));
    }
}

#[test]
fn settling_run_writes_outputs() {
    let mut sc = settle_scene(500);
    sc.schedule.outputs = vec![
        Output {
            every: 50e-5,
            kind: OutputKind::Vtk {
                path: "out/settle".into(),
            },
        },
        Output {
            every: 10e-5,
            kind: OutputKind::Record {
                quantities: vec![
                    "kinetic_energy".into(),
                    "potential_energy".into(),
                    "rotational_energy".into(),
                    "contacts".into(),
                    "max_overlap_ratio".into(),
                ],
                path: "out/settle.csv".into(),
            },
        },
    ];
    let dir = scratch("settle");
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new(".")).unwrap();
    let mut calls = 0;
    let summary = sim
        .run_schedule(
            &RunOptions {
                out_dir: dir.clone(),
                max_steps: None,
                threads: 2,
                ..Default::default()
            },
            &mut |_| calls += 1,
        )
        .unwrap();
    assert_eq!(summary.steps, 200);
    assert_eq!(summary.particles, 500);
    assert!(
        summary.contacts_final > 100,
        "contacts {}",
        summary.contacts_final
    );
    assert!(calls >= 100);
    let json = serde_json::to_string(&summary).unwrap();
    assert!(json.contains("\"status\":\"ok\"") && json.contains("particle_steps_per_s"));
    for p in &sim.particles().pos {
        assert!(p.is_finite());
    }
    // CSV: header with units, one row at t = 0 and every 10 steps.
    let csv = std::fs::read_to_string(dir.join("out/settle.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "time [s],kinetic_energy [J],potential_energy [J],rotational_energy [J],contacts [1],max_overlap_ratio [1]");
    assert_eq!(lines.len(), 1 + 21);
    let rows: Vec<Vec<f64>> = lines[1..]
        .iter()
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // Mechanical energy (kinetic + rotational + potential) only decreases once contacts
    // dissipate; allow 1e-3 of the kinetic scale for the integrator's bounded energy error.
    let total: Vec<f64> = rows.iter().map(|r| r[1] + r[2] + r[3]).collect();
    let scale = rows.iter().map(|r| r[1]).fold(0.0, f64::max);
    for w in total.windows(2).skip(1) {
        assert!(
            w[1] <= w[0] + 1e-3 * scale,
            "energy rose: {} -> {}",
            w[0],
            w[1]
        );
    }
    assert!(total[total.len() - 1] < total[1]);
    // VTK: five frames (t = 0, 0.5, 1, 1.5, 2 ms), each with 500 points; a .pvd listing them.
    let pvd = std::fs::read_to_string(dir.join("out/settle.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 5);
    let vtu = std::fs::read_to_string(dir.join("out/settle_000004.vtu")).unwrap();
    assert!(vtu.starts_with("<?xml") && vtu.trim_end().ends_with("</VTKFile>"));
    assert!(vtu.contains("NumberOfPoints=\"500\""));
    for name in [
        "id",
        "group",
        "radius",
        "velocity",
        "angular_velocity",
        "orientation",
        "rotation",
        "force",
    ] {
        assert!(vtu.contains(&format!("Name=\"{name}\"")), "{name}");
    }
    assert_eq!(
        vtu.matches("<DataArray").count(),
        vtu.matches("</DataArray>").count()
    );
    assert!(!dir.join("out/settle_000004.vtu.tmp").exists());
}

#[test]
fn unwritable_output_folder_is_an_error() {
    let mut sc = settle_scene(10);
    sc.schedule.outputs = vec![Output {
        every: 1e-4,
        kind: OutputKind::Vtk { path: "f".into() },
    }];
    let dir = scratch("unwritable");
    let blocker = dir.join("file");
    std::fs::write(&blocker, "x").unwrap();
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new(".")).unwrap();
    let e = sim
        .run_schedule(
            &RunOptions {
                out_dir: blocker.join("sub"),
                max_steps: Some(1),
                threads: 1,
                ..Default::default()
            },
            &mut |_| {},
        )
        .unwrap_err();
    assert!(matches!(e, RuntimeError::Io { .. }), "{e}");
}

/// The engine refuses on its own (without the compiler's E0311) a lattice that starts
/// particles behind a plane wall, naming the wall.
#[test]
fn a_lattice_behind_a_plane_wall_is_refused() {
    let r = 1e-3;
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 0.01);
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [-0.005; 3],
            max: [0.005; 3],
        },
        0.004,
        0.0,
        2,
    ));
    sc.walls.push(Wall {
        name: "mid".into(),
        kind: WallKind::Plane {
            point: [0.0, 0.0, 0.009],
            normal: [0.0, 0.0, 1.0],
        },
        material: 0,
        motion: None,
        moving_from_start: false,
        remove_at: None,
    });
    let e = Simulation::new(&sc, vec![hertz_mindlin(0.9, 0.0)], 1e-5, Path::new("."))
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("a particle starts on the wrong side of wall `mid`"),
        "{e}"
    );
}

/// A periodic slab too thin for the minimum image (spheres of radius 1 mm across 4.5 mm of
/// y: it must exceed 2 × (2 mm + 0.5 mm) = 5 mm) is refused before the first step, naming
/// the axis by its letter and the length needed.
#[test]
fn a_too_thin_periodic_slab_is_refused_naming_its_axis() {
    let r = 1e-3;
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 0.01);
    sc.domain.min[1] = -0.00225;
    sc.domain.max[1] = 0.00225;
    sc.domain.periodic = [false, true, false];
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [-0.005, -0.002, -0.005],
            max: [0.005, 0.002, 0.005],
        },
        0.004,
        0.0,
        2,
    ));
    let e = Simulation::new(&sc, vec![hertz_mindlin(0.9, 0.0)], 1e-5, Path::new("."))
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("the periodic box is 0.0045 m long along y, it must exceed 0.005 m"),
        "{e}"
    );
}

#[test]
fn periodic_axes_wrap_and_interact_across() {
    // Two spheres touching across the periodic x faces push each other apart through the
    // boundary (minimum image), and positions stay inside the box.
    let r = 1e-3;
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 0.01);
    sc.domain.periodic = [true, false, false];
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [-0.005; 3],
            max: [0.005; 3],
        },
        0.004,
        0.0,
        2,
    ));
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.9, 0.0)], 1e-6, Path::new(".")).unwrap();
    sim.set_particle_state(
        0,
        Vec3::new(-0.01 + 0.95e-3, 0.0, 0.0),
        Vec3::ZERO,
        Vec3::ZERO,
    )
    .unwrap();
    sim.set_particle_state(
        1,
        Vec3::new(0.01 - 0.95e-3, 0.0, 0.0),
        Vec3::ZERO,
        Vec3::ZERO,
    )
    .unwrap();
    sim.step().unwrap();
    assert_eq!(sim.stats().contacts, 1);
    for _ in 0..2000 {
        sim.step().unwrap();
    }
    let p = sim.particles();
    // Particle 0 was pushed in +x, particle 1 in −x (through the periodic face).
    assert!(p.vel[0].x > 0.0 && p.vel[1].x < 0.0);
    for x in &p.pos {
        assert!(x.x >= -0.01 && x.x < 0.01);
    }
}

#[test]
fn random_placement_is_seeded_and_errors_when_full() {
    let r = 1e-3;
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 0.05);
    let mut g = lattice_group(
        0,
        0,
        Aabb {
            min: [0.0; 3],
            max: [0.0; 3],
        },
        1.0,
        0.0,
        0,
    );
    g.placement = Placement::Random {
        region: Aabb {
            min: [-0.01; 3],
            max: [0.01; 3],
        },
        count: 100,
        seed: 3,
    };
    sc.groups.push(g);
    let a = Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new(".")).unwrap();
    let b = Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new(".")).unwrap();
    assert_eq!(a.particles().pos, b.particles().pos);
    assert_eq!(a.stats().contacts, 0);
    if let Placement::Random { count, .. } = &mut sc.groups[0].placement {
        *count = 900; // ~47 % solid fraction: beyond random sequential placement (~38 %)
    }
    let e = Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new(".")).unwrap_err();
    assert!(e.to_string().contains("without overlap"), "{e}");
}

/// A simulation of `sc` (Hertz–Mindlin, dt = 1 µs) that the packing tests read without
/// stepping.
fn still(sc: &Scene) -> Simulation {
    Simulation::new(
        sc,
        vec![hertz_mindlin(0.5, 0.5)],
        1e-6,
        std::path::Path::new("."),
    )
    .expect("simulation")
}

/// The packing fraction of a simple cubic lattice of touching spheres is π/6 (0.5236). The
/// core (one diameter in from the side walls and floor, one below the top at twice the mean
/// centre height) here spans whole lattice cells, so the count is exact up to rounding.
#[test]
fn packing_fraction_of_a_cubic_lattice_is_pi_over_6() {
    let r = 1.25e-3;
    let mut sc = scene(vec![material("glass", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 1.0);
    sc.domain.min = [0.0, 0.0, 0.0];
    sc.domain.max = [0.025, 0.025, 0.04];
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [0.0, 0.0, 0.0],
            max: [0.025, 0.025, 0.04],
        },
        2.0 * r,
        r,
        1000,
    ));
    let sim = still(&sc);
    assert_eq!(sim.particles().len(), 1000);
    let phi = sim.packing_fraction().expect("a core");
    assert!(
        (phi - std::f64::consts::PI / 6.0).abs() < 1e-9,
        "packing fraction {phi}"
    );
}

/// The packing fraction has the same bits on any number of threads (the bodies' shares are
/// summed in particle order; a parallel sum's order, and so its last bits, follows how the
/// work was split).
#[test]
fn packing_fraction_has_the_same_bits_on_any_number_of_threads() {
    let r = 1e-3;
    let mut sc = scene(vec![material("glass", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 1.0);
    sc.domain.min = [0.0, 0.0, 0.0];
    sc.domain.max = [0.04, 0.04, 0.04];
    let mut g = lattice_group(
        0,
        0,
        Aabb {
            min: [0.0, 0.0, 0.0],
            max: [0.04, 0.04, 0.04],
        },
        2.2e-3,
        1.1e-3,
        3000,
    );
    g.placement = dem_runtime::scene::Placement::Random {
        region: Aabb {
            min: [0.0, 0.0, 0.0],
            max: [0.04, 0.04, 0.04],
        },
        count: 3000,
        seed: 7,
    };
    sc.groups.push(g);
    let sim = still(&sc);
    assert_eq!(sim.particles().len(), 3000);
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool")
            .install(|| sim.packing_fraction().expect("a core").to_bits())
    };
    let one = on(1);
    assert!(f64::from_bits(one) > 0.05, "{}", f64::from_bits(one));
    for threads in [2, 3, 4, 7] {
        assert_eq!(on(threads), one, "{threads} threads");
    }
}

/// Glass spheres of radius 1 mm on a lattice (spacing 2.2 mm) in the box from the origin to
/// `max`, filled up to `fill_top`, with random velocities, under gravity; walls of material 0
/// when `walls`.
fn falling_spheres(
    max: [f64; 3],
    fill_top: f64,
    count: u64,
    amplitude: f64,
    seed: u64,
    walls: bool,
) -> Scene {
    let r = 1e-3;
    let mut sc = scene(vec![material("glass", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 1.0);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.domain.min = [0.0, 0.0, 0.0];
    sc.domain.max = max;
    sc.domain.walls = walls.then_some(0);
    let mut g = lattice_group(
        0,
        0,
        Aabb {
            min: [0.0, 0.0, 0.0],
            max: [max[0], max[1], fill_top],
        },
        2.2e-3,
        1.1e-3,
        count,
    );
    g.velocity = VectorInit::Random { amplitude, seed };
    sc.groups.push(g);
    sc
}

/// A simulation of `sc` with the uniform-scene fast paths on or off.
fn with_paths(sc: &Scene, fast: bool) -> Simulation {
    let mut sim = Simulation::new(sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new("."))
        .expect("simulation");
    sim.set_uniform_paths(fast);
    sim
}

/// The bits of every particle's position, velocity, angular velocity and orientation.
fn state_bits(sim: &Simulation) -> Vec<u64> {
    let p = sim.particles();
    (0..p.len())
        .flat_map(|i| {
            [p.pos[i], p.vel[i], p.omega[i]]
                .into_iter()
                .flat_map(|v| v.to_array().map(f64::to_bits))
                .chain(p.quat[i].to_array().map(f64::to_bits))
        })
        .collect()
}

/// The uniform-scene fast paths (identical plain spheres: no radii, owners, offsets or masses
/// read per pair or contact) give the bits of the general path.
#[test]
fn uniform_paths_give_the_general_paths_bits() {
    let sc = falling_spheres([0.022, 0.022, 0.06], 0.06, 500, 0.2, 3, true);
    let run = |fast: bool| {
        let mut sim = with_paths(&sc, fast);
        let mut touched = 0;
        for _ in 0..2000 {
            sim.step().expect("step");
            touched += sim.stats().contacts;
        }
        (state_bits(&sim), touched)
    };
    let (fast, touched) = run(true);
    let (general, _) = run(false);
    assert!(
        touched > 1000,
        "too few contacts to test anything: {touched}"
    );
    assert_eq!(fast, general);
}

/// Plain spheres falling out of a box without walls: the fused drift's lost-particle and
/// rebuild checks find what the separate passes find (same particles lost, same bits of the
/// rest), and particles are lost at all.
#[test]
fn plain_spheres_leaving_the_box_are_lost_on_both_paths() {
    let sc = falling_spheres([0.02, 0.02, 0.03], 0.01, 300, 0.3, 4, false);
    let run = |fast: bool| {
        let mut sim = with_paths(&sc, fast);
        for _ in 0..6000 {
            sim.step().expect("step");
        }
        (
            sim.lost_particles().0,
            sim.particles().len(),
            state_bits(&sim),
        )
    };
    let (lost_fast, n_fast, fast) = run(true);
    let (lost_general, n_general, general) = run(false);
    assert!(lost_fast > 0, "no particle left the box");
    assert_eq!((lost_fast, n_fast), (lost_general, n_general));
    assert_eq!(fast, general);
}

/// A core cut through the middle of one layer of spheres: the particles' volume clipped to
/// it, not whole particles counted by their centres. 8 × 8 spheres of radius r = 1.25 mm on
/// a square lattice of spacing 2r, centres at z0 = 2r + 0.1r: the core (one diameter in from
/// the walls and floor, one below twice the mean height) is the slab z0 ± 0.1r, whose solid
/// fraction is the slab's share of each sphere, π r³ (0.2 − 0.002/3), over its cell, (2r)² ·
/// 0.2r: 0.7828. Counting whole spheres by their centres gave 5.2 here. The two faces that
/// cut each sphere are normal to one axis, which `runtime::packing` clips exactly (1e-12).
#[test]
fn packing_fraction_clips_the_particles_to_the_core() {
    let r = 1.25e-3;
    let z0 = 2.0 * r + 0.1 * r;
    let mut sc = scene(vec![material("glass", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 1.0);
    sc.domain.min = [0.0, 0.0, 0.0];
    sc.domain.max = [0.025, 0.025, 0.04];
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [0.0, 0.0, 0.0],
            max: [0.025, 0.025, 2.0 * z0],
        },
        2.0 * r,
        r,
        100,
    ));
    sc.groups[0].placement = match sc.groups[0].placement.clone() {
        dem_runtime::scene::Placement::Lattice {
            region,
            spacing,
            count,
            ..
        } => dem_runtime::scene::Placement::Lattice {
            region: Aabb {
                min: [
                    region.min[0] - (z0 - r),
                    region.min[1] - (z0 - r),
                    region.min[2],
                ],
                max: [
                    region.max[0] + (z0 - r),
                    region.max[1] + (z0 - r),
                    region.max[2],
                ],
            },
            spacing,
            margin: z0,
            count,
        },
        p => p,
    };
    let sim = still(&sc);
    assert_eq!(sim.particles().len(), 100);
    assert!(sim.particles().pos.iter().all(|x| (x.z - z0).abs() < 1e-12));
    let phi = sim.packing_fraction().expect("a core");
    let slab = std::f64::consts::PI * r.powi(3) * (0.2 - 0.002 / 3.0);
    let exact = slab / (4.0 * r * r * 0.2 * r);
    assert!(
        (phi - exact).abs() < 1e-12,
        "packing fraction {phi}, exact {exact}"
    );
}

//! Checkpoints and resume (a run split in two equals the run in one piece, bit for bit), the
//! stop flag (what Ctrl-C raises), lost-particle removal, and output errors.

mod common;

use common::*;
use dem_runtime::math::Vec3;
use dem_runtime::reference::hertz_mindlin;
use dem_runtime::scene::*;
use dem_runtime::{RunOptions, RuntimeError, Simulation};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

const DT: f64 = 5e-6;

/// Everything at once: poured spheres with random velocities, randomly placed and oriented
/// clumps, a translating side wall, a rotating mesh turntable, a floor removed by an event
/// (after which particles fall out of the open domain and are removed), VTK, CSV and
/// checkpoint outputs.
fn busy_scene(dir: &Path) -> Scene {
    std::fs::write(
        dir.join("table.stl"),
        "solid t\n facet normal 0 0 1\n  outer loop\n   vertex -0.006 -0.006 -0.004\n   vertex 0.006 -0.006 -0.004\n   vertex 0.006 0.006 -0.004\n  endloop\n endfacet\n facet normal 0 0 1\n  outer loop\n   vertex -0.006 -0.006 -0.004\n   vertex 0.006 0.006 -0.004\n   vertex -0.006 0.006 -0.004\n  endloop\n endfacet\nendsolid t\n",
    )
    .unwrap();
    let r = 1e-3;
    let mut sc = scene(
        vec![
            // Stiff enough that the 5 m/s pour stays below the engine's overlap monitor
            // (half a radius; 5 MPa glass reaches it).
            material("glass", 2500.0, 5e7, 0.3),
            material("steel", 7800.0, 200e9, 0.3),
        ],
        r,
        &[[0, 0], [0, 1]],
        0.0,
    );
    sc.name = "busy".into();
    sc.gravity = [0.0, 0.0, -9.81];
    sc.domain = Domain {
        min: [-0.012, -0.012, -0.01],
        max: [0.012, 0.012, 0.02],
        periodic: [false, true, false],
        walls: None,
    };
    sc.shapes.push(Shape {
        name: "rice".into(),
        kind: ShapeKind::Clump {
            spheres: vec![
                ClumpSphere {
                    center: [-0.6e-3, 0.0, 0.0],
                    radius: 0.5e-3,
                },
                ClumpSphere {
                    center: [0.6e-3, 0.0, 0.0],
                    radius: 0.5e-3,
                },
            ],
        },
    });
    let wall = |name: &str, kind: WallKind| Wall {
        name: name.into(),
        kind,
        material: 1,
        motion: None,
        moving_from_start: false,
        remove_at: None,
    };
    let mut side = wall(
        "side",
        WallKind::Plane {
            point: [-0.01, 0.0, 0.0],
            normal: [1.0, 0.0, 0.0],
        },
    );
    side.motion = Some(Motion::Translate {
        velocity: [0.5, 0.0, 0.0],
    });
    side.moving_from_start = true;
    let mut table = wall(
        "table",
        WallKind::Mesh {
            path: dir.join("table.stl").to_string_lossy().into_owned(),
            scale: 1.0,
        },
    );
    table.motion = Some(Motion::Rotate {
        origin: [0.0; 3],
        axis: [0.0, 0.0, 1.0],
        omega: 20.0,
    });
    table.moving_from_start = true;
    sc.walls = vec![
        side,
        table,
        wall(
            "floor",
            WallKind::Plane {
                point: [0.0, 0.0, 0.0],
                normal: [0.0, 0.0, 1.0],
            },
        ),
    ];
    sc.schedule.events.push(Event {
        time: 0.8e-3,
        action: EventAction::RemoveWall(2),
    });
    sc.groups.push(Group {
        name: "poured".into(),
        shape: 0,
        material: 0,
        placement: Placement::Pour {
            region: Aabb {
                min: [-0.008, -0.012, 0.004],
                max: [0.008, 0.012, 0.012],
            },
            rate: 40000.0,
            count: 80,
            start: 0.0,
            seed: 9,
            velocity: [0.0, 0.0, -5.0],
        },
        velocity: VectorInit::Random {
            amplitude: 0.3,
            seed: 5,
        },
        angular_velocity: VectorInit::Fixed([0.0; 3]),
        orientation: OrientationInit::Fixed([1.0, 0.0, 0.0, 0.0]),
    });
    sc.groups.push(Group {
        name: "rice".into(),
        shape: 1,
        material: 0,
        placement: Placement::Random {
            region: Aabb {
                min: [-0.008, -0.012, 0.0012],
                max: [0.008, 0.012, 0.004],
            },
            count: 20,
            seed: 2,
        },
        velocity: VectorInit::Fixed([0.0, 0.0, -1.0]),
        angular_velocity: VectorInit::Random {
            amplitude: 50.0,
            seed: 8,
        },
        orientation: OrientationInit::Random { seed: 3 },
    });
    sc.schedule.end_time = 1000.0 * DT;
    sc.schedule.outputs = vec![
        Output {
            every: 100.0 * DT,
            kind: OutputKind::Vtk {
                path: "vtk/busy".into(),
            },
        },
        Output {
            every: 10.0 * DT,
            kind: OutputKind::Record {
                quantities: vec![
                    "kinetic_energy".into(),
                    "contacts".into(),
                    "particles".into(),
                ],
                path: "busy.csv".into(),
            },
        },
        Output {
            every: 300.0 * DT,
            kind: OutputKind::Checkpoint {
                path: "ckpt/busy".into(),
            },
        },
    ];
    sc
}

fn laws() -> Vec<dem_runtime::law::ContactLaw> {
    vec![hertz_mindlin(0.5, 0.5), hertz_mindlin(0.4, 0.3)]
}

fn opts(dir: &Path) -> RunOptions {
    RunOptions {
        out_dir: dir.to_path_buf(),
        threads: 2,
        ..Default::default()
    }
}

/// Every bit of the particle state, in a comparable form.
fn state(sim: &Simulation) -> Vec<u64> {
    let p = sim.particles();
    let mut v: Vec<u64> = p.id.clone();
    for i in 0..p.len() {
        for x in [
            p.pos[i],
            p.vel[i],
            p.omega[i],
            p.angular_momentum(i),
            p.force[i],
            p.torque[i],
        ] {
            v.extend(x.to_array().map(f64::to_bits));
        }
        v.extend(p.quat[i].to_array().map(f64::to_bits));
    }
    v.push(sim.steps());
    v.push(sim.time().to_bits());
    v.push(sim.contacts().len() as u64);
    v
}

fn read(p: PathBuf) -> String {
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn a_run_split_in_two_equals_the_run_in_one_piece() {
    let src = scratch("split-src");
    let sc = busy_scene(&src);
    // In one piece.
    let whole = scratch("split-whole");
    let mut a = Simulation::new(&sc, laws(), DT, Path::new(".")).unwrap();
    let sa = a.run_schedule(&opts(&whole), &mut |_| {}).unwrap();
    assert_eq!(sa.steps, 1000);
    let (lost, records) = a.lost_particles();
    assert!(
        lost > 0,
        "the scene is meant to lose particles after the floor goes"
    );
    assert!(records.iter().all(|l| l.position[2] < -0.01));
    // In two: 737 steps (not an output boundary), a checkpoint, then resumed in a fresh
    // simulation (another process would do the same).
    let split = scratch("split-two");
    let mut b = Simulation::new(&sc, laws(), DT, Path::new(".")).unwrap();
    let s1 = b
        .run_schedule(
            &RunOptions {
                max_steps: Some(737),
                checkpoint_at_steps_limit: true,
                ..opts(&split)
            },
            &mut |_| {},
        )
        .unwrap();
    assert_eq!(s1.steps, 737);
    // Particles are lost both before and after the split.
    assert!(
        s1.lost_particles > 0 && s1.lost_particles < sa.lost_particles,
        "lost {} of {}",
        s1.lost_particles,
        sa.lost_particles
    );
    let ckpt = PathBuf::from(s1.checkpoint.expect("a checkpoint at the steps limit"));
    assert_eq!(ckpt, split.join("ckpt/busy.ckpt"));
    drop(b);
    let mut c = Simulation::resume(&sc, laws(), DT, Path::new("."), &ckpt).unwrap();
    assert_eq!(c.steps(), 737);
    let s2 = c.run_schedule(&opts(&split), &mut |_| {}).unwrap();
    assert_eq!((s2.start_step, s2.steps), (737, 263));
    // Bit for bit: every particle's state, the lost records, and the outputs.
    assert_eq!(state(&a), state(&c));
    assert_eq!(a.lost_particles().0, c.lost_particles().0);
    assert_eq!(a.lost_particles().1, c.lost_particles().1);
    assert_eq!(read(whole.join("busy.csv")), read(split.join("busy.csv")));
    assert_eq!(
        read(whole.join("vtk/busy.pvd")),
        read(split.join("vtk/busy.pvd"))
    );
    assert_eq!(
        read(whole.join("vtk/busy_walls.pvd")),
        read(split.join("vtk/busy_walls.pvd"))
    );
    assert_eq!(
        read(whole.join("vtk/busy_000007.vtu")),
        read(split.join("vtk/busy_000007.vtu"))
    );
    // The scheduled checkpoint (last at step 900) resumes too, to the same end.
    let mut d = Simulation::resume(
        &sc,
        laws(),
        DT,
        Path::new("."),
        &whole.join("ckpt/busy.ckpt"),
    )
    .unwrap();
    assert_eq!(d.steps(), 900);
    d.run_schedule(&opts(&scratch("split-late")), &mut |_| {})
        .unwrap();
    assert_eq!(state(&a), state(&d));
}

/// A run defers each step's closing half kick into the next step's pass and settles it
/// where the state is read (checks, outputs, progress, pours, the end): it must end in the
/// bits of stepping one settled step at a time, through pours, moving walls, the removed
/// floor and lost particles (the busy scene) and for ellipsoids (their rotation lanes).
#[test]
fn a_run_equals_stepping_one_step_at_a_time() {
    let src = scratch("deferred-src");
    let busy = busy_scene(&src);
    let mut pile = ellipsoid_pile();
    pile.schedule.end_time = 1.0;
    for (sc, steps, dt) in [(&busy, 1000u64, DT), (&pile, 1500, 2e-6)] {
        let law = || laws()[..sc.interactions.len()].to_vec();
        let mut a = Simulation::new(sc, law(), dt, Path::new(".")).unwrap();
        for _ in 0..steps {
            a.step().unwrap();
        }
        let dir = scratch(&format!("deferred-{}", sc.name));
        let mut b = Simulation::new(sc, law(), dt, Path::new(".")).unwrap();
        let sb = b
            .run_schedule(
                &RunOptions {
                    max_steps: Some(steps),
                    ..opts(&dir)
                },
                &mut |_| {},
            )
            .unwrap();
        assert_eq!(sb.steps, steps);
        assert!(a.particles().len() > 10, "{}: particles remain", sc.name);
        assert_eq!(state(&a), state(&b), "{}", sc.name);
    }
}

#[test]
fn bad_checkpoints_are_clear_errors() {
    let src = scratch("ckpt-bad");
    let sc = busy_scene(&src);
    let mut a = Simulation::new(&sc, laws(), DT, Path::new(".")).unwrap();
    let s = a
        .run_schedule(
            &RunOptions {
                max_steps: Some(20),
                checkpoint_at_steps_limit: true,
                ..opts(&src)
            },
            &mut |_| {},
        )
        .unwrap();
    let good = PathBuf::from(s.checkpoint.unwrap());
    // Another scene (a parameter changed), another dt.
    let mut other = sc.clone();
    other.gravity[2] = -9.0;
    let e = Simulation::resume(&other, laws(), DT, Path::new("."), &good).unwrap_err();
    assert!(e.to_string().contains("different scene"), "{e}");
    assert!(
        e.to_string()
            .contains("gravity[2]: -9.81 in the checkpoint, -9.0 now"),
        "{e}"
    );
    let e = Simulation::resume(&sc, laws(), 2.0 * DT, Path::new("."), &good).unwrap_err();
    assert!(e.to_string().contains("different scene"), "{e}");
    assert!(e.to_string().contains("dt: "), "{e}");
    // A pair's parameter is named by the pair's materials and the parameter's name.
    let mut other = sc.clone();
    other.interactions[0].params = vec![("friction".into(), 0.9)];
    let names = |k: usize| sc.materials[sc.interactions[0].materials[k]].name.clone();
    let e = Simulation::resume(&other, laws(), DT, Path::new("."), &good).unwrap_err();
    let want = format!(
        "interactions[{} ~ {}].params.friction: absent in the checkpoint, 0.9 now",
        names(0),
        names(1)
    );
    assert!(e.to_string().contains(&want), "{e}");
    // Another end time is the same scene: the run goes on to the new end.
    let mut longer = sc.clone();
    longer.schedule.end_time *= 2.0;
    assert!(Simulation::resume(&longer, laws(), DT, Path::new("."), &good).is_ok());
    // Corrupt, truncated, foreign, missing.
    let bytes = std::fs::read(&good).unwrap();
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 0x10;
    for (name, b, want) in [
        ("flipped.ckpt", flipped, "checksum"),
        ("cut.ckpt", bytes[..bytes.len() - 100].to_vec(), "checksum"),
        (
            "text.ckpt",
            b"not a checkpoint at all".to_vec(),
            "bad magic",
        ),
    ] {
        let p = src.join(name);
        std::fs::write(&p, b).unwrap();
        let e = Simulation::resume(&sc, laws(), DT, Path::new("."), &p).unwrap_err();
        assert!(matches!(e, RuntimeError::Checkpoint { .. }), "{e}");
        assert!(
            e.to_string().contains(want) && e.to_string().contains(name),
            "{e}"
        );
    }
    let e =
        Simulation::resume(&sc, laws(), DT, Path::new("."), &src.join("none.ckpt")).unwrap_err();
    assert!(matches!(e, RuntimeError::Io { .. }), "{e}");
}

#[test]
fn the_stop_flag_ends_the_run_with_a_frame_and_a_checkpoint() {
    let src = scratch("stop-src");
    let sc = busy_scene(&src);
    let whole = scratch("stop-whole");
    let mut a = Simulation::new(&sc, laws(), DT, Path::new(".")).unwrap();
    a.run_schedule(&opts(&whole), &mut |_| {}).unwrap();

    // The flag is raised from the progress callback (as a Ctrl-C handler would, from another
    // thread); the run stops before its next step.
    let dir = scratch("stop-run");
    let flag = Arc::new(AtomicBool::new(false));
    let mut b = Simulation::new(&sc, laws(), DT, Path::new(".")).unwrap();
    let f2 = flag.clone();
    let s = b
        .run_schedule(
            &RunOptions {
                stop: Some(flag.clone()),
                ..opts(&dir)
            },
            &mut move |p| {
                if p.step >= 420 {
                    f2.store(true, Ordering::SeqCst);
                }
            },
        )
        .unwrap();
    assert_eq!(s.status, "interrupted");
    assert_eq!(s.steps, 420);
    assert_eq!(b.steps(), 420);
    // A final frame at the stop time besides the scheduled ones (t = 0 … 400 steps).
    let pvd = read(dir.join("vtk/busy.pvd"));
    assert_eq!(pvd.matches("<DataSet").count(), 6, "{pvd}");
    assert!(dir.join("vtk/busy_000005.vtu").exists());
    // The CSV is complete up to the stop: a row every 10 steps from 0 to 420.
    assert_eq!(read(dir.join("busy.csv")).lines().count(), 1 + 43);
    let ckpt = PathBuf::from(s.checkpoint.clone().expect("checkpoint"));
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(json["status"], "interrupted");
    // Resumed, it ends where the uninterrupted run ended.
    let mut c = Simulation::resume(&sc, laws(), DT, Path::new("."), &ckpt).unwrap();
    c.run_schedule(&opts(&dir), &mut |_| {}).unwrap();
    assert_eq!(state(&a), state(&c));
}

/// Three spheres in an open box: 0 flies out through a face; 1 and 2 slide on a floor with
/// friction (wall contacts with tangential history).
fn three(with_leaver: bool) -> Simulation {
    let r = 1e-3;
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 0.01);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.walls.push(Wall {
        name: "floor".into(),
        kind: WallKind::Plane {
            point: [0.0, 0.0, -0.005],
            normal: [0.0, 0.0, 1.0],
        },
        material: 0,
        motion: None,
        moving_from_start: false,
        remove_at: None,
    });
    // Placed above the floor (the engine refuses particles behind a wall), then moved.
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [-0.01, -0.01, -0.004],
            max: [0.01; 3],
        },
        4e-3,
        1e-3,
        3,
    ));
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-6, Path::new(".")).unwrap();
    let (x0, v0) = if with_leaver {
        (Vec3::new(0.008, 0.0, 0.005), Vec3::new(3.0, 0.0, 0.0))
    } else {
        (Vec3::new(-0.008, 0.008, 0.005), Vec3::ZERO)
    };
    let z = -0.005 + r;
    sim.set_particle_state(0, x0, v0, Vec3::ZERO).unwrap();
    sim.set_particle_state(
        1,
        Vec3::new(0.0, 0.0, z),
        Vec3::new(0.2, 0.0, 0.0),
        Vec3::ZERO,
    )
    .unwrap();
    sim.set_particle_state(
        2,
        Vec3::new(0.0, -0.005, z),
        Vec3::new(-0.1, 0.0, 0.0),
        Vec3::ZERO,
    )
    .unwrap();
    sim
}

#[test]
fn particles_leaving_the_domain_are_removed_and_reported_without_disturbing_the_rest() {
    let mut a = three(true);
    let mut b = three(false);
    for _ in 0..1500 {
        a.step().unwrap();
        b.step().unwrap();
    }
    // Particle 0 crossed x = 0.01 after (0.01 − 0.008) / 3 s ≈ 667 steps and was removed.
    let (n, lost) = a.lost_particles();
    assert_eq!(n, 1);
    assert_eq!(lost[0].id, 0);
    assert!(lost[0].position[0] > 0.01);
    assert!((lost[0].step as i64 - 667).abs() <= 2, "{lost:?}");
    assert_eq!(a.particles().len(), 2);
    assert_eq!(a.particles().id, vec![1, 2]);
    assert_eq!(b.lost_particles().0, 0);
    assert_eq!(a.stats().particles, 2);
    // The sliding spheres' wall histories were remapped (their indices shifted): the two
    // runs agree bit for bit on particles 1 and 2, which a dropped history would break.
    assert_eq!(a.stats().wall_contacts, 2);
    let key = dem_runtime::contact::wall_key(0, 0, 0); // floor, sphere 0 after the shift
    assert!(a
        .contact_state(key)
        .is_some_and(|s| s.iter().any(|v| *v != 0.0)));
    for (i, j) in [(0, 1), (1, 2)] {
        assert_eq!(a.particles().pos[i], b.particles().pos[j]);
        assert_eq!(a.particles().vel[i], b.particles().vel[j]);
        assert_eq!(a.particles().omega[i], b.particles().omega[j]);
    }
}

#[test]
fn an_unwritable_record_path_is_a_clear_error() {
    let dir = scratch("unwritable-csv");
    std::fs::write(dir.join("blocker"), "x").unwrap();
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], 1e-3, &[[0, 0]], 0.01);
    sc.schedule.end_time = 1e-5;
    sc.schedule.outputs = vec![Output {
        every: 1e-6,
        kind: OutputKind::Record {
            quantities: vec!["contacts".into()],
            path: "blocker/series.csv".into(),
        },
    }];
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-6, Path::new(".")).unwrap();
    let e = sim.run_schedule(&opts(&dir), &mut |_| {}).unwrap_err();
    assert!(matches!(e, RuntimeError::Io { .. }), "{e}");
    assert!(e.to_string().contains("blocker"), "{e}");
}

/// A pile of ellipsoids and spheres: exact-surface contacts, warm-started from the last
/// step's normals.
fn ellipsoid_pile() -> Scene {
    pile(ShapeKind::Ellipsoid {
        semi_axes: [2e-3, 1e-3, 0.8e-3],
    })
}

/// Spheres and grains of `kind` poured into a narrow column.
fn pile(kind: ShapeKind) -> Scene {
    let mut sc = scene(
        vec![material("m", 2500.0, 5e6, 0.3)],
        1e-3,
        &[[0, 0]],
        0.008,
    );
    // A narrow column, so that the grains pile up.
    sc.domain.min = [-0.004, -0.004, -0.008];
    sc.domain.max = [0.004, 0.004, 0.03];
    sc.gravity = [0.0, 0.0, -9.81];
    sc.domain.walls = Some(0);
    sc.shapes.push(Shape {
        name: "grain".into(),
        kind,
    });
    for (k, shape) in [(0usize, 1usize), (1, 0)] {
        let mut g = lattice_group(
            shape,
            0,
            Aabb {
                min: [-0.006; 3],
                max: [0.006; 3],
            },
            4.2e-3,
            2.1e-3,
            8,
        );
        g.name = format!("g{k}");
        g.placement = Placement::Random {
            region: Aabb {
                min: [-0.0035, -0.0035, -0.0075],
                max: [0.0035, 0.0035, 0.029],
            },
            count: 8,
            seed: 21 + k as u64,
        };
        g.orientation = OrientationInit::Random { seed: 5 + k as u64 };
        g.velocity = VectorInit::Random {
            amplitude: 0.5,
            seed: 9 + k as u64,
        };
        sc.groups.push(g);
    }
    sc
}

/// Runs `sc` for 6 000 steps in one piece and split at step 3 777 through a checkpoint
/// (under the scratch folder `name`), and asserts that both end in the same bits; the pile
/// must see pair contacts.
fn split_run_equals_whole(sc: &Scene, name: &str) {
    let law = || vec![hertz_mindlin(0.5, 0.5)];
    let dt = 2e-6;
    let mut a = Simulation::new(sc, law(), dt, Path::new(".")).unwrap();
    let mut touched = 0;
    for _ in 0..6000 {
        a.step().unwrap();
        touched += a.stats().contacts;
    }
    assert!(touched > 300, "pair contacts over the run: {touched}");
    let dir = scratch(name);
    let mut b = Simulation::new(sc, law(), dt, Path::new(".")).unwrap();
    for _ in 0..3777 {
        b.step().unwrap();
    }
    let ckpt = dir.join("split.ckpt");
    b.write_checkpoint(&ckpt).unwrap();
    drop(b);
    let mut c = Simulation::resume(sc, law(), dt, Path::new("."), &ckpt).unwrap();
    for _ in 3777..6000 {
        c.step().unwrap();
    }
    assert_eq!(state(&a), state(&c));
}

/// Ellipsoids resume bit for bit: the warm starts of their Newton ascents are part of the
/// checkpoint, and keyed by pair, so the neighbour list's rebuild at load changes nothing.
#[test]
fn ellipsoids_resume_bit_for_bit() {
    split_run_equals_whole(&ellipsoid_pile(), "exact-resume");
}

/// Polyhedra (irregular 10-vertex hulls) resume bit for bit: their separating-axis warm
/// starts go through the same pair-keyed, checkpointed store as the ellipsoids'.
#[test]
fn polyhedra_resume_bit_for_bit() {
    let vertices = vec![
        [1.9e-3, 0.1e-3, 0.0],
        [-1.7e-3, 0.2e-3, 0.1e-3],
        [0.2e-3, 1.1e-3, 0.3e-3],
        [0.1e-3, -1.0e-3, -0.2e-3],
        [0.3e-3, 0.1e-3, 0.9e-3],
        [-0.2e-3, 0.0, -0.8e-3],
        [1.0e-3, 0.7e-3, -0.5e-3],
        [-1.0e-3, -0.6e-3, 0.5e-3],
        [0.9e-3, -0.6e-3, 0.6e-3],
        [-0.8e-3, 0.7e-3, -0.6e-3],
    ];
    split_run_equals_whole(&pile(ShapeKind::Polyhedron { vertices }), "poly-resume");
}

/// Ellipsoids with polyhedra (and spheres) resume bit for bit: the smooth–polyhedron kernel's
/// warm starts (last step's normal or separating direction) go through the same pair-keyed,
/// checkpointed store.
#[test]
fn ellipsoids_with_polyhedra_resume_bit_for_bit() {
    let mut sc = ellipsoid_pile();
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let s = 1.1e-3 / (1.0 + g * g).sqrt();
    let mut vertices = vec![];
    for &(a, b) in &[(1.0, g), (-1.0, g), (1.0, -g), (-1.0, -g)] {
        vertices.push([0.0, a * s, b * s]);
        vertices.push([a * s, b * s, 0.0]);
        vertices.push([b * s, 0.0, a * s]);
    }
    sc.shapes.push(Shape {
        name: "gem".into(),
        kind: ShapeKind::Polyhedron { vertices },
    });
    let mut gem = sc.groups[1].clone();
    gem.name = "gems".into();
    gem.shape = 2;
    gem.placement = Placement::Random {
        region: Aabb {
            min: [-0.0035, -0.0035, 0.03],
            max: [0.0035, 0.0035, 0.045],
        },
        count: 6,
        seed: 77,
    };
    // Thrown down onto the pile, so that they meet the ellipsoids within the run.
    gem.velocity = VectorInit::Fixed([0.0, 0.0, -1.5]);
    sc.domain.max[2] = 0.046;
    sc.groups.push(gem);
    let mut probe = Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 2e-6, Path::new("."))
        .expect("simulation");
    let mut mixed = 0;
    for _ in 0..6000 {
        probe.step().expect("step");
        let shape = |s: u32| probe.particles().shape[probe.spheres().owner[s as usize] as usize];
        mixed += probe
            .contacts()
            .iter()
            .filter(|c| !c.wall && [shape(c.a), shape(c.b)].contains(&2))
            .filter(|c| [shape(c.a), shape(c.b)].contains(&1))
            .count();
    }
    println!("ellipsoid–polyhedron contact-steps: {mixed}");
    assert!(mixed > 50, "ellipsoid–polyhedron contact-steps: {mixed}");
    split_run_equals_whole(&sc, "mixed-resume");
}

/// Two ellipsoids lying on a floor, one on the other in a sheared contact, and a sphere that
/// leaves the domain (`with_leaver`) or rests far away.
fn two_ellipsoids(with_leaver: bool) -> Simulation {
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], 1e-3, &[[0, 0]], 0.01);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.walls.push(Wall {
        name: "floor".into(),
        kind: WallKind::Plane {
            point: [0.0, 0.0, -0.005],
            normal: [0.0, 0.0, 1.0],
        },
        material: 0,
        motion: None,
        moving_from_start: false,
        remove_at: None,
    });
    sc.shapes.push(Shape {
        name: "grain".into(),
        kind: ShapeKind::Ellipsoid {
            semi_axes: [2e-3, 1e-3, 1e-3],
        },
    });
    // Above the floor (the engine refuses particles behind a wall), then moved.
    let region = Aabb {
        min: [-0.01, -0.01, -0.004],
        max: [0.01; 3],
    };
    sc.groups.push(lattice_group(0, 0, region, 5e-3, 1e-3, 1));
    let mut g = lattice_group(1, 0, region, 5e-3, 2e-3, 2);
    g.name = "grains".into();
    sc.groups.push(g);
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-6, Path::new(".")).unwrap();
    let (x0, v0) = if with_leaver {
        (Vec3::new(0.008, 0.0, 0.005), Vec3::new(3.0, 0.0, 0.0))
    } else {
        (Vec3::new(-0.008, 0.008, 0.005), Vec3::ZERO)
    };
    sim.set_particle_state(0, x0, v0, Vec3::ZERO).unwrap();
    let z = -0.005 + 1e-3;
    sim.set_particle_state(
        1,
        Vec3::new(0.0, 0.0, z),
        Vec3::new(0.05, 0.0, 0.0),
        Vec3::ZERO,
    )
    .unwrap();
    sim.set_particle_state(
        2,
        Vec3::new(0.0, 0.0, z + 1.999e-3),
        Vec3::new(-0.05, 0.0, 0.0),
        Vec3::ZERO,
    )
    .unwrap();
    sim
}

/// When a particle leaves and the arrays shift, the history of an ellipsoid pair (its key
/// carries the exact-surface bit) and its warm start are renamed, not dropped: the pair goes
/// on bit for bit as in the run without the leaver.
#[test]
fn exact_pair_history_survives_particle_removal() {
    let mut a = two_ellipsoids(true);
    let mut b = two_ellipsoids(false);
    for _ in 0..1500 {
        a.step().unwrap();
        b.step().unwrap();
    }
    assert_eq!(a.lost_particles().0, 1);
    assert_eq!(a.stats().contacts, 1, "the ellipsoids are in contact");
    let key = dem_runtime::exact::pair_key(0, 1);
    assert!(a
        .contact_state(key)
        .is_some_and(|s| s.iter().any(|v| *v != 0.0)));
    for (i, j) in [(0, 1), (1, 2)] {
        assert_eq!(a.particles().pos[i], b.particles().pos[j]);
        assert_eq!(a.particles().vel[i], b.particles().vel[j]);
        assert_eq!(a.particles().omega[i], b.particles().omega[j]);
    }
}

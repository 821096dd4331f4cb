//! Moving walls (a rotating drum started by an event) and clumps colliding through their
//! spheres.

mod common;

use common::*;
use dem_runtime::math::{Quat, Vec3};
use dem_runtime::reference::hertz_mindlin;
use dem_runtime::scene::*;
use dem_runtime::Simulation;
use std::path::Path;

#[test]
fn rotating_drum_drags_a_resting_sphere_once_started() {
    // Drum of radius 50 mm about y, ω = 2 rad/s started at t = 20 ms by an event. Before, the
    // sphere rests at the bottom; after, friction at the wall (whose velocity at the contact
    // point, ω ŷ × (0, 0, −R) = −ωR x̂, enters the relative velocity) drags it along −x.
    let r = 5e-3;
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 0.1);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.walls.push(Wall {
        name: "drum".into(),
        kind: WallKind::Cylinder {
            center: [0.0; 3],
            axis: [0.0, 1.0, 0.0],
            radius: 0.05,
            length: None,
            inside: true,
        },
        material: 0,
        motion: Some(Motion::Rotate {
            origin: [0.0; 3],
            axis: [0.0, 1.0, 0.0],
            omega: 2.0,
        }),
        moving_from_start: false,
        remove_at: None,
    });
    sc.schedule.events.push(Event {
        time: 0.02,
        action: EventAction::StartMotion(0),
    });
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [-0.01; 3],
            max: [0.01; 3],
        },
        0.1,
        0.01,
        1,
    ));
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.3, 0.5)], 1e-5, Path::new(".")).unwrap();
    sim.set_particle_state(0, Vec3::new(0.0, 0.0, -0.05 + r), Vec3::ZERO, Vec3::ZERO)
        .unwrap();
    for _ in 0..1990 {
        sim.step().unwrap();
    }
    // Resting: no horizontal motion (1e-9 m/s: round-off only, the wall is still).
    assert!(sim.particles().vel[0].x.abs() < 1e-9);
    assert_eq!(sim.stats().wall_contacts, 1);
    for _ in 0..3000 {
        sim.step().unwrap();
    }
    let p = sim.particles();
    assert!(p.vel[0].x < -1e-3, "not dragged: {:?}", p.vel[0]);
    // The tangential force at the contact point also spins the sphere up about the drum axis.
    assert!(p.omega[0].y.abs() > 0.1, "no spin: {:?}", p.omega[0]);
}

#[test]
fn two_sphere_clump_falls_and_comes_to_rest_on_both_spheres() {
    // A dumbbell dropped tilted on the floor of a closed box settles lying flat: both spheres
    // touch the floor, the centre of mass is one radius high (within the Hertz overlap under
    // its weight, < 1 % of r), and the motion has died out (e = 0.3, μ = 0.5).
    let r = 1e-3;
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 0.0);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.domain = Domain {
        min: [-0.01, -0.01, 0.0],
        max: [0.01, 0.01, 0.02],
        periodic: [false; 3],
        walls: Some(0),
    };
    sc.shapes[0].kind = ShapeKind::Clump {
        spheres: vec![
            ClumpSphere {
                center: [-0.8e-3, 0.0, 0.0],
                radius: r,
            },
            ClumpSphere {
                center: [0.8e-3, 0.0, 0.0],
                radius: r,
            },
        ],
    };
    sc.groups.push(lattice_group(
        0,
        0,
        Aabb {
            min: [-0.005, -0.005, 0.0],
            max: [0.005, 0.005, 0.02],
        },
        0.01,
        0.005,
        1,
    ));
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.3, 0.5)], 1e-5, Path::new(".")).unwrap();
    assert_eq!(sim.spheres().len(), 2);
    sim.set_particle_orientation(0, Quat::from_axis_angle(Vec3::new(0.0, 1.0, 0.0), 0.5))
        .unwrap();
    sim.set_particle_state(0, Vec3::new(0.0, 0.0, 3e-3), Vec3::ZERO, Vec3::ZERO)
        .unwrap();
    for _ in 0..30_000 {
        sim.step().unwrap();
    }
    let st = sim.stats();
    assert_eq!(st.wall_contacts, 2, "both spheres on the floor");
    assert!(
        (sim.particles().pos[0].z - r).abs() < 0.01 * r,
        "z = {}",
        sim.particles().pos[0].z
    );
    assert!(st.max_velocity < 1e-3, "still moving: {}", st.max_velocity);
}

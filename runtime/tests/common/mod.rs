//! Helpers shared by the integration tests: hand-built scenes, shapes and contact bodies,
//! and the set-ups several tests run.
#![allow(dead_code)]

use dem_runtime::contact::effective_moduli;
use dem_runtime::geometry::polyhedron::ConvexPolyhedron;
use dem_runtime::geometry::polytope::Polytope;
use dem_runtime::math::{Quat, Vec3};
use dem_runtime::reference::hertz_mindlin;
use dem_runtime::scene::*;
use dem_runtime::Simulation;

/// A material.
pub fn material(name: &str, density: f64, young: f64, poisson: f64) -> Material {
    Material {
        name: name.into(),
        density,
        young,
        poisson,
        yield_stress: None,
    }
}

/// A scene with the given materials and one sphere shape of radius `r`, an open box, no
/// gravity, no groups, one interaction per listed material pair.
pub fn scene(materials: Vec<Material>, r: f64, pairs: &[[usize; 2]], half: f64) -> Scene {
    Scene {
        name: "test".into(),
        gravity: [0.0, 0.0, 0.0],
        materials,
        shapes: vec![Shape {
            name: "ball".into(),
            kind: ShapeKind::Sphere { radius: r },
        }],
        domain: Domain {
            min: [-half, -half, -half],
            max: [half, half, half],
            periodic: [false; 3],
            walls: None,
        },
        walls: vec![],
        groups: vec![],
        interactions: pairs
            .iter()
            .map(|m| Interaction {
                materials: *m,
                law: "hertz_mindlin".into(),
                params: vec![],
            })
            .collect(),
        fluid: None,
        coupling: None,
        schedule: Schedule {
            dt: TimeStep::Fixed(1e-6),
            end_time: 0.0,
            events: vec![],
            outputs: vec![],
        },
    }
}

/// A group placed on a lattice (all at rest unless set later).
pub fn lattice_group(
    shape: usize,
    material: usize,
    region: Aabb,
    spacing: f64,
    margin: f64,
    count: u64,
) -> Group {
    Group {
        name: "g".into(),
        shape,
        material,
        placement: Placement::Lattice {
            region,
            spacing,
            margin,
            count,
        },
        velocity: VectorInit::Fixed([0.0; 3]),
        angular_velocity: VectorInit::Fixed([0.0; 3]),
        orientation: OrientationInit::Fixed([1.0, 0.0, 0.0, 0.0]),
    }
}

/// A scratch folder unique to the test.
pub fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dem-runtime-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

/// A scene of `shapes`, one material, one interaction, no gravity; one group per
/// (shape, lattice region) with one particle each.
pub fn scene_of(shapes: Vec<ShapeKind>, young: f64, half: f64) -> Scene {
    let mut sc = scene(
        vec![material("glass", 2500.0, young, 0.3)],
        1e-3,
        &[[0, 0]],
        half,
    );
    let n = shapes.len();
    sc.shapes = shapes
        .into_iter()
        .enumerate()
        .map(|(k, kind)| Shape {
            name: format!("s{k}"),
            kind,
        })
        .collect();
    for k in 0..n {
        let x = -half + (k as f64 + 0.5) * 2.0 * half / n as f64;
        let mut g = lattice_group(
            k,
            0,
            Aabb {
                min: [x - 0.01 * half, -0.01 * half, -0.01 * half],
                max: [x + 0.01 * half, 0.01 * half, 0.01 * half],
            },
            half,
            0.0,
            1,
        );
        g.name = format!("g{k}");
        sc.groups.push(g);
    }
    sc
}

/// A triangle-mesh wall of the given triangles (an ASCII STL written to a scratch folder).
pub fn mesh_wall(name: &str, tris: &[[[f64; 3]; 3]]) -> Wall {
    let dir = scratch(name);
    let mut stl = String::from("solid m\n");
    for t in tris {
        stl.push_str("facet normal 0 0 0\nouter loop\n");
        for v in t {
            stl.push_str(&format!("vertex {} {} {}\n", v[0], v[1], v[2]));
        }
        stl.push_str("endloop\nendfacet\n");
    }
    stl.push_str("endsolid m\n");
    let path = dir.join("m.stl");
    std::fs::write(&path, stl).expect("write stl");
    Wall {
        name: name.into(),
        kind: WallKind::Mesh {
            path: path.to_string_lossy().into_owned(),
            scale: 1.0,
        },
        material: 0,
        motion: None,
        moving_from_start: false,
        remove_at: None,
    }
}

/// |a − b| / |b|: the error of `a` relative to the reference value `b`.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The eight corners of the cube of half side `h` centred at the origin (corner k has the
/// sign of bit j of k on axis j).
pub fn cube_vertices(h: f64) -> Vec<[f64; 3]> {
    let mut vertices = vec![];
    for k in 0..8 {
        let s = |b: usize| if k >> b & 1 == 1 { h } else { -h };
        vertices.push([s(0), s(1), s(2)]);
    }
    vertices
}

/// The twelve vertices of the regular icosahedron of circumradius `r` centred at the origin
/// (the cyclic permutations of (0, ±1, ±φ), φ the golden ratio, scaled to radius `r`).
pub fn icosahedron_vertices(r: f64) -> Vec<[f64; 3]> {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    dem_runtime::geometry::polyhedron::icosahedron_vertices(r / (1.0 + g * g).sqrt())
        .into_iter()
        .map(|v| v.to_array())
        .collect()
}

/// The scene shape of the cube of half side `h` (`cube_vertices`).
pub fn cube(h: f64) -> ShapeKind {
    ShapeKind::Polyhedron {
        vertices: cube_vertices(h),
    }
}

/// The scene shape of the regular icosahedron of circumradius `r` (`icosahedron_vertices`).
pub fn icosahedron(r: f64) -> ShapeKind {
    ShapeKind::Polyhedron {
        vertices: icosahedron_vertices(r),
    }
}

/// The scene shape of the ellipsoid of semi-axes `a`, `b`, `c` along the body x, y, z axes.
pub fn ellipsoid(a: f64, b: f64, c: f64) -> ShapeKind {
    ShapeKind::Ellipsoid {
        semi_axes: [a, b, c],
    }
}

/// The contact body (faces and edges) of the convex hull of `points`, about the hull's
/// centroid and unturned.
pub fn hull_polytope(points: &[Vec3]) -> Polytope {
    let hull = ConvexPolyhedron::from_points(points).expect("hull");
    let c = hull.centroid();
    Polytope::from_hull(&hull, c, Quat::IDENTITY).expect("topology")
}

/// The contact body of the cube of half side `h` centred at the origin (`cube_vertices`).
pub fn cube_polytope(h: f64) -> Polytope {
    hull_polytope(&to_points(&cube_vertices(h)))
}

/// The contact body of the regular icosahedron of circumradius `r` (12 vertices, 20 faces,
/// 30 edges; `icosahedron_vertices`).
pub fn icosahedron_polytope(r: f64) -> Polytope {
    hull_polytope(&to_points(&icosahedron_vertices(r)))
}

fn to_points(vertices: &[[f64; 3]]) -> Vec<Vec3> {
    vertices
        .iter()
        .map(|v| Vec3::new(v[0], v[1], v[2]))
        .collect()
}

/// Scatters every group of `sc` at random over the cube of half side 5 mm about the origin
/// (inside the 6 mm box of the gas tests): `count(shape)` particles, random velocities of
/// amplitude `amplitude` and random orientations. The group of shape k seeds its placement
/// with `seeds[0] + k`, its velocities with `seeds[1] + k`, its orientations with `seeds[2] + k`.
pub fn scatter_groups(
    sc: &mut Scene,
    count: impl Fn(usize) -> u64,
    amplitude: f64,
    seeds: [u64; 3],
) {
    for g in &mut sc.groups {
        g.placement = Placement::Random {
            region: Aabb {
                min: [-0.005; 3],
                max: [0.005; 3],
            },
            count: count(g.shape),
            seed: seeds[0] + g.shape as u64,
        };
        g.velocity = VectorInit::Random {
            amplitude,
            seed: seeds[1] + g.shape as u64,
        };
        g.orientation = OrientationInit::Random {
            seed: seeds[2] + g.shape as u64,
        };
    }
}

/// The time step of the elastic gas tests: t_c/40, t_c the Hertz contact time of two spheres
/// of radius 1 mm of the `scene_of` material with Young's modulus `young` (m* = m/2,
/// R* = 0.5 mm) meeting head on at 0.6 m/s (Johnson 1985, §11.1).
pub fn gas_time_step(young: f64) -> f64 {
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-9;
    let (estar, _) = effective_moduli(young, 0.3, young, 0.3);
    let dmax = (15.0 * (m / 2.0) * 0.36 / (16.0 * estar * 0.5e-3f64.sqrt())).powf(0.4);
    let tc = 2.943_275_2 * dmax / 0.6;
    tc / 40.0
}

/// Steps `sim` `steps` times: its mechanical energy before and after, and the number of
/// contacts summed over the steps.
pub fn energy_over_steps(sim: &mut Simulation, steps: usize) -> (f64, f64, usize) {
    let e0 = sim.mechanical_energy();
    let mut touched = 0usize;
    for _ in 0..steps {
        sim.step().expect("step");
        touched += sim.stats().contacts;
    }
    (e0, sim.mechanical_energy(), touched)
}

/// A flat square mesh floor at height `z` over [−`half`, `half`]² in x and y: two triangles
/// whose shared diagonal runs under the origin.
pub fn square_mesh_floor(name: &str, z: f64, half: f64) -> Wall {
    let (p, q) = (-half, half);
    mesh_wall(
        name,
        &[
            [[p, p, z], [q, p, z], [q, q, z]],
            [[p, p, z], [q, q, z], [p, q, z]],
        ],
    )
}

/// One body of shape `kind` (the `scene_of` material with Young's modulus `young`, 20 mm box
/// without walls) under gravity, released at rest with its centre `lift` above a
/// `square_mesh_floor` named `name` of half side 10 mm at height `z0`, after `steps` steps of
/// 2 µs with `hertz_mindlin(0.3, 0.5)`.
pub fn settle_on_mesh_floor(
    name: &str,
    kind: ShapeKind,
    young: f64,
    z0: f64,
    lift: f64,
    steps: usize,
) -> Simulation {
    let mut sc = scene_of(vec![kind], young, 0.02);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.walls.push(square_mesh_floor(name, z0, 0.01));
    let mut sim = Simulation::new(
        &sc,
        vec![hertz_mindlin(0.3, 0.5)],
        2e-6,
        std::path::Path::new("."),
    )
    .expect("simulation");
    sim.set_particle_state(0, Vec3::new(0.0, 0.0, z0 + lift), Vec3::ZERO, Vec3::ZERO)
        .expect("state");
    for _ in 0..steps {
        sim.step().expect("step");
    }
    sim
}

/// A random unit vector (rejection sampling in the unit ball, away from its centre).
pub fn unit(rng: &mut dem_runtime::rng::Rng) -> Vec3 {
    loop {
        let p = Vec3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        );
        let n = p.norm();
        if n > 0.1 && n <= 1.0 {
            return p / n;
        }
    }
}

/// A random orientation: a random axis and angle.
pub fn quat(rng: &mut dem_runtime::rng::Rng) -> Quat {
    Quat::from_axis_angle(unit(rng), rng.uniform(0.0, std::f64::consts::TAU))
}

//! Helpers shared by the integration tests: hand-built scenes.
#![allow(dead_code)]

use dem_runtime::scene::*;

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

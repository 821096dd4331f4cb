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

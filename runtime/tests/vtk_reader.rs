//! The VTK output loads in a real VTK reader: the `vtk` Python package's XML readers
//! (vtkXMLUnstructuredGridReader, vtkXMLPolyDataReader, and VTK's XML parser for the `.pvd`
//! series), driven by `vtk_check.py` beside this file. `.ci/run` installs the package; where it
//! is missing this test fails and says how to install it (set `DEM_PYTHON` to pick the
//! interpreter).

mod common;

use common::*;
use dem_runtime::reference::hertz_mindlin;
use dem_runtime::scene::*;
use dem_runtime::{RunOptions, Simulation};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A Python interpreter that can `import vtk`.
fn python_with_vtk() -> String {
    let mut tried = Vec::new();
    let candidates: Vec<String> = match std::env::var("DEM_PYTHON") {
        Ok(p) => vec![p],
        Err(_) => ["/usr/bin/python3", "python3", "python"]
            .map(String::from)
            .to_vec(),
    };
    for py in candidates {
        let ok = Command::new(&py)
            .args(["-c", "import vtk"])
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return py;
        }
        tried.push(py);
    }
    panic!(
        "no Python with the `vtk` package (tried {tried:?}): install it with \
         `apt-get install python3-vtk9` or `pip install vtk` (as .ci/run does), or set DEM_PYTHON"
    );
}

fn check(py: &str, files: &[PathBuf]) -> (bool, Vec<serde_json::Value>, String) {
    run_check(py, &[], files)
}

/// [`check`] with every point's coordinates and point array's values as read
/// (`point_coords`, `point_values`).
fn check_values(py: &str, files: &[PathBuf]) -> (bool, Vec<serde_json::Value>, String) {
    run_check(py, &["--values"], files)
}

fn run_check(
    py: &str,
    flags: &[&str],
    files: &[PathBuf],
) -> (bool, Vec<serde_json::Value>, String) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/vtk_check.py");
    let out = Command::new(py)
        .arg(script)
        .args(flags)
        .args(files)
        .output()
        .expect("python runs");
    let items = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect();
    (
        out.status.success(),
        items,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn vtk_frames_and_walls_load_in_the_vtk_reader() {
    let py = python_with_vtk();
    let dir = scratch("vtk-reader");
    // A mesh wall (a tilted square), rotating about z so that every frame has new walls.
    std::fs::write(
        dir.join("ramp.stl"),
        "solid ramp\n facet normal 0 0 1\n  outer loop\n   vertex -0.02 -0.02 -0.03\n   vertex 0.02 -0.02 -0.02\n   vertex 0.02 0.02 -0.02\n  endloop\n endfacet\n facet normal 0 0 1\n  outer loop\n   vertex -0.02 -0.02 -0.03\n   vertex 0.02 0.02 -0.02\n   vertex -0.02 0.02 -0.03\n  endloop\n endfacet\nendsolid ramp\n",
    )
    .unwrap();
    let r = 1e-3;
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], r, &[[0, 0]], 0.04);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.domain.walls = Some(0);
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
    let region = Aabb {
        min: [-0.01, -0.01, 0.0],
        max: [0.01, 0.01, 0.01],
    };
    sc.groups
        .push(lattice_group(0, 0, region, 3e-3, 1.5e-3, 20));
    let mut clumps = lattice_group(1, 0, region, 3e-3, 1.5e-3, 10);
    clumps.name = "rice".into();
    clumps.placement = Placement::Random {
        region: Aabb {
            min: [-0.01, -0.01, 0.015],
            max: [0.01, 0.01, 0.025],
        },
        count: 10,
        seed: 4,
    };
    sc.groups.push(clumps);
    sc.walls = vec![
        Wall {
            name: "ramp".into(),
            kind: WallKind::Mesh {
                path: dir.join("ramp.stl").to_string_lossy().into_owned(),
                scale: 1.0,
            },
            material: 0,
            motion: Some(Motion::Rotate {
                origin: [0.0; 3],
                axis: [0.0, 0.0, 1.0],
                omega: 3.0,
            }),
            moving_from_start: true,
            remove_at: None,
        },
        Wall {
            name: "drum".into(),
            kind: WallKind::Cylinder {
                center: [0.0; 3],
                axis: [0.0, 1.0, 0.0],
                radius: 0.035,
                length: Some(0.05),
                inside: true,
            },
            material: 0,
            motion: None,
            moving_from_start: false,
            remove_at: None,
        },
        Wall {
            name: "tilted".into(),
            kind: WallKind::Plane {
                point: [0.0, 0.0, -0.035],
                normal: [0.1, 0.0, 1.0],
            },
            material: 0,
            motion: None,
            moving_from_start: false,
            remove_at: None,
        },
    ];
    sc.schedule.end_time = 40e-5;
    sc.schedule.outputs = vec![Output {
        every: 10e-5,
        kind: OutputKind::Vtk {
            path: "vtk/run".into(),
        },
    }];
    let mut sim =
        Simulation::new(&sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new(".")).unwrap();
    let spheres = sim.spheres().len();
    assert_eq!(spheres, 20 + 2 * 10);
    sim.run_schedule(
        &RunOptions {
            out_dir: dir.clone(),
            threads: 1,
            ..Default::default()
        },
        &mut |_| {},
    )
    .unwrap();
    let (ok, items, err) = check(
        &py,
        &[dir.join("vtk/run.pvd"), dir.join("vtk/run_walls.pvd")],
    );
    assert!(ok, "the VTK reader rejected the output:\n{err}");
    let frames: Vec<_> = items
        .iter()
        .filter(|i| i["type"] == "vtkUnstructuredGrid")
        .collect();
    let walls: Vec<_> = items
        .iter()
        .filter(|i| i["type"] == "vtkPolyData")
        .collect();
    // Frames at t = 0, 0.1, 0.2, 0.3, 0.4 ms, each with a point per collision sphere.
    assert_eq!(frames.len(), 5, "{items:?}");
    for f in &frames {
        assert_eq!(f["points"], spheres);
        assert_eq!(f["cells"], spheres);
        for (name, comps) in [
            ("id", 1),
            ("group", 1),
            ("radius", 1),
            ("velocity", 3),
            ("angular_velocity", 3),
            ("orientation", 4),
            ("rotation", 9),
            ("force", 3),
        ] {
            assert_eq!(f["point_arrays"][name], comps, "{name} in {}", f["file"]);
        }
    }
    // Walls: 6 box faces + the clipped plane + 48 cylinder quads + 2 mesh triangles; the
    // rotating mesh makes each frame's walls file new.
    assert_eq!(walls.len(), 5);
    for w in &walls {
        assert_eq!(w["cells"], 6 + 1 + 48 + 2, "{w}");
        assert_eq!(w["cell_arrays"]["wall"], 1);
        assert_eq!(w["cell_arrays"]["box_face"], 1);
    }
    let mut files: Vec<&str> = walls.iter().filter_map(|w| w["file"].as_str()).collect();
    files.dedup();
    assert_eq!(files.len(), 5, "a new walls file per frame: {files:?}");

    // The values as the reader decodes them (binary arrays: the exact bits) are the state at
    // the last frame, which is the end of the run.
    let (ok, items, err) = check_values(&py, &[dir.join("vtk/run_000004.vtu")]);
    assert!(ok, "{err}");
    let last = &items[0];
    let (p, s) = (sim.particles(), sim.spheres());
    let num = |v: &serde_json::Value| v.as_f64().expect("a number");
    let tuple = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array().expect("a tuple").iter().map(num).collect()
    };
    for k in 0..spheres {
        let o = s.owner[k] as usize;
        // A clump's sphere centres are formed again from its pose after the last frame
        // (which can round one unit in the last place differently).
        let pos = s.pos[k];
        let read = tuple(&last["point_coords"][k]);
        for (a, b) in read.iter().zip([pos.x, pos.y, pos.z]) {
            assert!(
                (a - b).abs() <= 2.0 * f64::EPSILON * b.abs(),
                "sphere {k}: {read:?} {pos:?}"
            );
        }
        let v = p.vel[o];
        assert_eq!(
            tuple(&last["point_values"]["velocity"][k]),
            [v.x, v.y, v.z],
            "sphere {k}"
        );
        assert_eq!(tuple(&last["point_values"]["radius"][k]), [s.radius[k]]);
        assert_eq!(tuple(&last["point_values"]["id"][k]), [p.id[o] as f64]);
    }

    // The check can fail: a truncated frame and a frame with a broken array are rejected.
    let good = std::fs::read_to_string(dir.join("vtk/run_000001.vtu")).unwrap();
    let cut = dir.join("cut.vtu");
    std::fs::write(&cut, &good[..good.len() / 2]).unwrap();
    let (ok, _, err) = check(&py, &[cut]);
    assert!(!ok, "a truncated file was accepted");
    assert!(err.contains("rejected"), "{err}");
    // The velocity array without its values (its header still counts them all).
    let bent = dir.join("bent.vtu");
    let at = good.find("Name=\"velocity\"").expect("a velocity array");
    let from = at + good[at..].find('>').unwrap() + 2;
    let to = from + good[from..].find('\n').unwrap();
    let header = 12; // base64 of the 8-byte header
    std::fs::write(&bent, format!("{}{}", &good[..from + header], &good[to..])).unwrap();
    let (ok, _, _) = check(&py, &[bent]);
    assert!(!ok, "a frame with undecodable arrays was accepted");
}

/// Runs `sc` for 2e-4 s with a VTK series `path` every 1e-4 s (three frames) into `dir`.
fn write_three_frames(sc: &mut Scene, dir: &Path, path: &str) {
    sc.schedule.end_time = 2e-4;
    sc.schedule.outputs = vec![Output {
        every: 1e-4,
        kind: OutputKind::Vtk { path: path.into() },
    }];
    let mut sim = Simulation::new(sc, vec![hertz_mindlin(0.5, 0.5)], 1e-5, Path::new(".")).unwrap();
    sim.run_schedule(
        &RunOptions {
            out_dir: dir.to_path_buf(),
            threads: 1,
            ..Default::default()
        },
        &mut |_| {},
    )
    .unwrap();
}

/// Ellipsoids and spheres together: one point per ellipsoid, and the semi-axes and
/// blockiness arrays a glyph needs, read back by the VTK reader.
#[test]
fn ellipsoid_frames_carry_semi_axes_and_blockiness() {
    let py = python_with_vtk();
    let dir = scratch("vtk-ellipsoids");
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], 1e-3, &[[0, 0]], 0.02);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.domain.walls = Some(0);
    sc.shapes.push(Shape {
        name: "grain".into(),
        kind: ShapeKind::Superquadric {
            semi_axes: [2e-3, 1e-3, 1e-3],
            blockiness: [4.0, 3.0],
        },
    });
    let region = Aabb {
        min: [-0.015, -0.015, -0.015],
        max: [0.015, 0.015, 0.015],
    };
    sc.groups.push(lattice_group(0, 0, region, 5e-3, 2.5e-3, 6));
    let mut grains = lattice_group(1, 0, region, 5e-3, 2.5e-3, 6);
    grains.name = "grains".into();
    grains.placement = Placement::Random {
        region,
        count: 6,
        seed: 3,
    };
    sc.groups.push(grains);
    write_three_frames(&mut sc, &dir, "vtk/e");
    let (ok, items, err) = check(&py, &[dir.join("vtk/e.pvd")]);
    assert!(ok, "the VTK reader rejected the output:\n{err}");
    assert_eq!(items.len(), 3, "{items:?}");
    for f in &items {
        assert_eq!(f["points"], 12);
        assert_eq!(f["point_arrays"]["semi_axes"], 3, "{f}");
        assert_eq!(f["point_arrays"]["blockiness"], 2, "{f}");
    }
    // Spheres as (r, r, r) and (2, 2), the grains with their own semi-axes and blockiness.
    let (ok, items, err) = check_values(&py, &[dir.join("vtk/e_000000.vtu")]);
    assert!(ok, "{err}");
    let vals = &items[0]["point_values"];
    let tuple = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .expect("a tuple")
            .iter()
            .map(|x| x.as_f64().expect("a number"))
            .collect()
    };
    let mut kinds: Vec<(Vec<f64>, Vec<f64>)> = (0..12)
        .map(|k| (tuple(&vals["semi_axes"][k]), tuple(&vals["blockiness"][k])))
        .collect();
    kinds.sort_by(|a, b| a.partial_cmp(b).unwrap());
    kinds.dedup();
    assert_eq!(
        kinds,
        [
            (vec![1e-3, 1e-3, 1e-3], vec![2.0, 2.0]),
            (vec![2e-3, 1e-3, 1e-3], vec![4.0, 3.0])
        ]
    );
}

/// Polyhedra: besides the frame of centres, each frame writes the particles' faces as
/// polydata in world coordinates (`PREFIX_shapes_NNNNNN.vtp` and its `.pvd`); the VTK reader
/// loads them with one polygon per face and the particle id per polygon.
#[test]
fn polyhedron_surfaces_load_in_the_vtk_reader() {
    let py = python_with_vtk();
    let dir = scratch("vtk-polyhedra");
    let mut sc = scene(vec![material("m", 2500.0, 5e6, 0.3)], 1e-3, &[[0, 0]], 0.02);
    sc.gravity = [0.0, 0.0, -9.81];
    sc.domain.walls = Some(0);
    let h = 1e-3;
    let mut vertices = vec![];
    for k in 0..8 {
        let s = |b: usize| if k >> b & 1 == 1 { h } else { -h };
        vertices.push([s(0), 1.5 * s(1), 2.0 * s(2)]);
    }
    sc.shapes.push(Shape {
        name: "brick".into(),
        kind: ShapeKind::Polyhedron { vertices },
    });
    let region = Aabb {
        min: [-0.015, -0.015, -0.015],
        max: [0.015, 0.015, 0.015],
    };
    let mut bricks = lattice_group(1, 0, region, 6e-3, 3e-3, 5);
    bricks.name = "bricks".into();
    bricks.orientation = OrientationInit::Random { seed: 2 };
    sc.groups.push(bricks);
    write_three_frames(&mut sc, &dir, "vtk/p");
    let (ok, items, err) = check(&py, &[dir.join("vtk/p_shapes.pvd")]);
    assert!(ok, "the VTK reader rejected the output:\n{err}");
    assert_eq!(items.len(), 3, "{items:?}");
    for f in &items {
        assert_eq!(f["points"], 5 * 8, "{f}");
        assert_eq!(f["cells"], 5 * 6, "{f}");
        assert_eq!(f["cell_arrays"]["id"], 1, "{f}");
    }
    // Six quadrilaterals per brick (the hull's triangles merged into faces).
    let text = std::fs::read_to_string(dir.join("vtk/p_shapes_000000.vtp")).unwrap();
    assert!(text.contains("NumberOfPolys=\"30\""), "{}", &text[..300]);
}

//! Cost of one polyhedron–cylinder contact under a law on the overlap volume
//! (`geometry::cylinder_volume::poly_cylinder_volume`): the cubes of the drum of
//! `docs/performance.md` (half-side 0.9 mm) inside a drum of radius 20 mm, at random
//! orientations and places around the axis, each pushed out until its farthest vertex is a
//! given depth past the radius (1 % and 10 % of the half-side), timed over many calls. With
//! `-- pillar`, the same cubes outside a pillar of radius 5 mm; with `-- ico`, the
//! icosahedra of `cases/settle_polyhedra.dem` (circumradius 1.18 mm) instead of cubes. Prints the time per call and
//! the sum of the volumes and area vectors (a change that keeps the arithmetic keeps them).
//!
//! `cargo run --release --example cylinder_volume_bench [-- pillar] [ico]`

use dem_runtime::geometry::cylinder_volume::poly_cylinder_volume;
use dem_runtime::geometry::polyhedron::{icosahedron_vertices, ConvexPolyhedron};
use dem_runtime::geometry::polytope::Polytope;
use dem_runtime::math::{Quat, Vec3};
use dem_runtime::rng::Rng;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let h = 0.9e-3;
    let pts: Vec<Vec3> = if std::env::args().any(|a| a == "ico") {
        icosahedron_vertices(0.62155e-3)
    } else {
        (0..8)
            .map(|k| {
                let s = |b: usize| if k >> b & 1 == 1 { h } else { -h };
                Vec3::new(s(0), s(1), s(2))
            })
            .collect()
    };
    let hull = ConvexPolyhedron::from_points(&pts)?;
    let cube = Polytope::from_hull(&hull, hull.centroid(), Quat::IDENTITY)?;
    let pillar = std::env::args().any(|a| a == "pillar");
    let (radius, inside) = if pillar { (5e-3, false) } else { (20e-3, true) };
    let (centre, axis) = (Vec3::ZERO, Vec3::new(0.0, 1.0, 0.0));
    let mut rng = Rng::new(7);
    for depth in [0.01 * h, 0.1 * h] {
        let n = 2000;
        let mut cases = Vec::with_capacity(n);
        while cases.len() < n {
            let q = Quat::from_rotation_vector(Vec3::new(
                rng.uniform(-3.0, 3.0),
                rng.uniform(-3.0, 3.0),
                rng.uniform(-3.0, 3.0),
            ));
            let phi = rng.uniform(0.0, std::f64::consts::TAU);
            let dir = Vec3::new(phi.cos(), 0.0, phi.sin());
            // The vertices' reach past the radius (a drum: farthest from the axis; a pillar:
            // nearest), as the centre moves out along `dir`.
            let reach = |rho: f64| {
                let c = dir * rho;
                let d = cube.vertices.iter().map(|v| {
                    let p = c + q.rotate(*v);
                    (p.x * p.x + p.z * p.z).sqrt()
                });
                if inside {
                    d.fold(0.0, f64::max) - radius
                } else {
                    radius - d.fold(f64::INFINITY, f64::min)
                }
            };
            // Bisection on the centre's distance from the axis for the reach `depth`.
            let (mut lo, mut hi) = if inside {
                (radius - 3.0 * h, radius)
            } else {
                (radius + 3.0 * h, radius)
            };
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if reach(mid) < depth {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let y = rng.uniform(-2e-3, 2e-3);
            cases.push((dir * (0.5 * (lo + hi)) + Vec3::new(0.0, y, 0.0), q));
        }
        let run = || {
            let (mut v, mut a) = (0.0, Vec3::ZERO);
            for &(c, q) in &cases {
                if let Some(r) = poly_cylinder_volume(&cube, c, q, (centre, axis, radius), inside) {
                    v += r.volume;
                    a += r.area;
                }
            }
            (v, a)
        };
        let (v, a) = run();
        let reps = 10;
        let t = Instant::now();
        for _ in 0..reps {
            std::hint::black_box(run());
        }
        let per = t.elapsed().as_secs_f64() / (reps * n) as f64;
        println!(
            "depth {:.0} % of the half-side: {:.2} µs per call; sum of volumes {:e} m³, of areas ({:e}, {:e}, {:e}) m²",
            depth / h * 100.0,
            per * 1e6,
            v,
            a.x,
            a.y,
            a.z
        );
    }
    Ok(())
}

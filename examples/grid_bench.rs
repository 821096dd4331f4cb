//! The neighbour-list build (`NeighborList::build`) on a bed like S1's in its middle phase:
//! spheres of radius 1 mm on a cubic lattice of spacing 2.05 mm with every centre jittered
//! by up to ±0.1 mm, in S1's box, skin 0.5 mm, on one thread, best of 50 builds. Prints the
//! pairs found and nanoseconds per sphere and build.
//!
//! `cargo run --release --example grid_bench [-- SPHERES]` (default 20 000)

use dem_runtime::grid::{NeighborList, PeriodicBox};
use dem_runtime::math::Vec3;
use dem_runtime::particles::Spheres;
use dem_runtime::rng::Rng;
use std::time::Instant;

const REPEAT: usize = 50;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = match std::env::args().nth(1) {
        Some(a) => a.parse()?,
        None => 20_000,
    };
    let (r, a, jitter) = (1e-3, 2.05e-3, 1e-4);
    let pbox = PeriodicBox::new(Vec3::ZERO, Vec3::new(0.06, 0.06, 0.3), [false; 3]);
    let per_row = ((0.06 - 2.0 * r) / a) as usize + 1;
    let mut rng = Rng::new(11);
    let mut s = Spheres::default();
    for k in 0..n {
        let (ix, iy, iz) = (
            k % per_row,
            (k / per_row) % per_row,
            k / (per_row * per_row),
        );
        let mut j = || rng.uniform(-jitter, jitter);
        let c = Vec3::new(
            r + 0.1e-3 + ix as f64 * a + j(),
            r + 0.1e-3 + iy as f64 * a + j(),
            r + 0.1e-3 + iz as f64 * a + j(),
        );
        s.owner.push(k as u32);
        s.body_offset.push(Vec3::ZERO);
        s.offset.push(Vec3::ZERO);
        s.pos.push(c);
        s.radius.push(r);
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    pool.install(|| {
        let mut list = NeighborList::new(0.5 * r);
        let best = (0..REPEAT)
            .map(|_| {
                let t = Instant::now();
                list.build(&s, &pbox);
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        println!(
            "{n} spheres, {} pairs: {:.1} ns per sphere and build",
            list.pairs.len(),
            best / n as f64 * 1e9
        );
    });
    Ok(())
}

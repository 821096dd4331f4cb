//! The cost of `dem run`'s stability monitors against a step (issue 6 asks for < 2 %), on S1d
//! (`cases/settle_dense.dem`, 20 000 beads, 4.7 contacts each): the full check (finiteness of
//! every position and velocity, the mechanical energy) runs every 10 steps
//! (`monitor::CHECK_EVERY`); the overlap check every step reads one number the force pass
//! already keeps. Prints the mean step time, the mean full-check time and the share.
//!
//! `cargo run --release --example monitor_cost [THREADS]`

use dem_compiler::kernels::{assemble, LawEngine, Specialise};
use dem_compiler::{check_source, Options};
use std::path::Path;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/settle_dense.dem");
    let opts = Options {
        overrides: vec![],
        base_dir: case.parent().map(Path::to_path_buf),
    };
    let checked = check_source(&std::fs::read(&case)?, &opts);
    let mut scene = checked.scene.ok_or("the case does not check")?;
    dem_compiler::plan::reduce(&mut scene);
    let dt = match scene.schedule.dt {
        dem_runtime::scene::TimeStep::Fixed(dt) => dt,
        dem_runtime::scene::TimeStep::Auto => {
            dem_compiler::timestep::auto_dt(&scene).ok_or("no time step")?
        }
    };
    let laws = assemble(&scene, &checked.laws, LawEngine::Jit, Specialise::PerPair)?.laws;
    let threads = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let mut sim = dem_runtime::Simulation::new(&scene, laws, dt, Path::new(""))?;
        let steps = 500;
        let t = Instant::now();
        for _ in 0..steps {
            sim.step()?;
        }
        let step = t.elapsed().as_secs_f64() / steps as f64;
        // The full check's work: `mechanical_energy` is the same pass as the finiteness
        // test (`Simulation::scan_state`).
        let reps = 500;
        let t = Instant::now();
        let mut sink = 0.0;
        for _ in 0..reps {
            sink += sim.mechanical_energy();
        }
        let check = t.elapsed().as_secs_f64() / reps as f64;
        println!(
            "S1d, {threads} thread(s): step {:.3} ms, full check {:.1} µs every {} steps: {:.3} % of a step ({sink:.3e})",
            step * 1e3,
            check * 1e6,
            dem_runtime::monitor::CHECK_EVERY,
            100.0 * check / dem_runtime::monitor::CHECK_EVERY as f64 / step
        );
        Ok(())
    })
    .map_err(|e| e.to_string())?;
    Ok(())
}

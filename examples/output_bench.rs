//! The cost of one VTK frame (`output::vtu_text`, the text of a `.vtu` file) of S1's 20 000
//! beads (`cases/settle.dem`), on one thread and on two: the best of 30 builds each, and
//! the frame's size. A run of S1 writes 21 such frames.
//!
//! `cargo run --release --example output_bench`

use dem_compiler::kernels::{assemble, LawEngine, Specialise};
use dem_compiler::{check_source, Options};
use std::path::Path;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/settle.dem");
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
    let mut sim = dem_runtime::Simulation::new(&scene, laws, dt, Path::new(""))?;
    for _ in 0..20 {
        sim.step()?;
    }
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let (best, len) = pool.install(|| {
            let mut best = f64::INFINITY;
            let mut len = 0;
            for _ in 0..30 {
                let t = Instant::now();
                let text =
                    dem_runtime::output::vtu_text(sim.particles(), sim.spheres(), sim.shapes());
                best = best.min(t.elapsed().as_secs_f64());
                len = text.len();
            }
            let mut write = f64::INFINITY;
            for k in 0..10 {
                let text =
                    dem_runtime::output::vtu_text(sim.particles(), sim.spheres(), sim.shapes());
                let t = Instant::now();
                let path = std::env::temp_dir().join(format!("output_bench_{k}.vtu"));
                let _ = dem_runtime::output::write_atomic(&path, text.as_bytes());
                write = write.min(t.elapsed().as_secs_f64());
                let _ = std::fs::remove_file(&path);
            }
            println!("write {:.2} ms", write * 1e3);
            (best, len)
        });
        println!(
            "S1 frame, {threads} thread(s): {:.2} ms ({:.2} MB)",
            best * 1e3,
            len as f64 / 1e6
        );
    }
    Ok(())
}

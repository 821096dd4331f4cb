//! `dem bench`: measured figures for docs/performance.md.
//!
//! - law compile times: lowering plus code generation of every stdlib law, alone and all in
//!   one module;
//! - the same case stepped with its contact laws JIT-compiled, hand-written in Rust behind the
//!   same C ABI (the runtime's reference kernels, where the law has one), and interpreted,
//!   as ratios against the JIT measured in the same invocation;
//! - with `--baseline NAME=VALUE`, the case against itself under further overrides (say
//!   ellipsoids against spheres, `aspect=1`), as a ratio of particle-steps/s.
//!
//! The simulations compared live side by side and take turns in slices of a hundred steps
//! ([`SLICE_STEPS`]), so that drift on a shared machine hits all alike.

use dem_compiler::kernels::{assemble, LawEngine, Specialise};
use dem_compiler::laws::CheckedLaw;
use dem_runtime::law::ContactLaw;
use dem_runtime::scene::Scene;
use dem_runtime::timers::PhaseTimes;
use std::path::Path;
use std::time::Instant;

/// What to measure.
pub struct BenchOptions {
    /// Steps per run.
    pub steps: u64,
    /// Runs per variant (the median is reported).
    pub repeat: usize,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Also run the interpreter (slow).
    pub interp: bool,
}

/// The median (of an even count, the mean of the middle two; NaN for none).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => v[n / 2],
        _ => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Per law: name, lowering µs, code generation µs.
pub type LawTimes = Vec<(String, f64, f64)>;

/// Compile times of the stdlib: per law (medians of `repeat`), then all laws in one module.
pub fn compile_times(repeat: usize) -> Result<(LawTimes, f64), String> {
    let laws = dem_compiler::stdlib::laws();
    let mut per = vec![];
    // Warm the JIT once: the first module of a process pays for one-time set-up.
    if let Some(l) = laws.first() {
        let ir = dem_compiler::ir::lower(&l.law, dem_compiler::ir::Params::Block)
            .map_err(|e| e.to_string())?;
        dem_compiler::jit::compile(&[&ir]).map_err(|e| e.to_string())?;
    }
    for l in laws {
        let mut lower_t = vec![];
        let mut jit_t = vec![];
        for _ in 0..repeat.max(1) {
            let t = Instant::now();
            let ir = dem_compiler::ir::lower(&l.law, dem_compiler::ir::Params::Block)
                .map_err(|e| e.to_string())?;
            lower_t.push(t.elapsed().as_secs_f64() * 1e6);
            let t = Instant::now();
            dem_compiler::jit::compile(&[&ir]).map_err(|e| e.to_string())?;
            jit_t.push(t.elapsed().as_secs_f64() * 1e6);
        }
        per.push((l.law.name.clone(), median(&mut lower_t), median(&mut jit_t)));
    }
    let mut all = vec![];
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let irs: Result<Vec<_>, _> = laws
            .iter()
            .map(|l| dem_compiler::ir::lower(&l.law, dem_compiler::ir::Params::Block))
            .collect();
        let irs = irs.map_err(|e| e.to_string())?;
        let refs: Vec<_> = irs.iter().collect();
        dem_compiler::jit::compile(&refs).map_err(|e| e.to_string())?;
        all.push(t.elapsed().as_secs_f64() * 1e6);
    }
    Ok((per, median(&mut all)))
}

/// The runtime's hand-written kernels for the scene's laws, if every law has one.
fn native(scene: &Scene) -> Option<Vec<ContactLaw>> {
    scene
        .interactions
        .iter()
        .map(|i| {
            let p = |n: &str| i.params.iter().find(|(k, _)| k == n).map(|(_, v)| *v);
            match i.law.as_str() {
                "hertz_mindlin" => Some(dem_runtime::reference::hertz_mindlin(
                    p("restitution")?,
                    p("friction")?,
                )),
                "linear_spring_dashpot" => Some(dem_runtime::reference::linear_spring_dashpot(
                    p("restitution")?,
                    p("friction")?,
                    p("kn")?,
                    p("ct")?,
                )),
                _ => None,
            }
        })
        .collect()
}

/// Law evaluation alone: the kernels of interaction 0 over the contacts `geom` (as the engine
/// lays them out), `reps` times; returns ns per contact for each variant.
fn kernel_times(
    variants: &[(&str, ContactLaw)],
    geom: &[dem_runtime::contact::ContactGeom],
    dt: f64,
    reps: usize,
) -> Vec<(String, f64)> {
    use dem_runtime::law::{CONTACT_INPUT_COLUMNS, CONTACT_OUTPUT_COLUMNS};
    let g: Vec<_> = geom.iter().filter(|c| c.interaction == 0).collect();
    let n = g.len();
    let rows: Vec<[f64; CONTACT_INPUT_COLUMNS]> = g.iter().map(|x| x.law_inputs(dt)).collect();
    let cols: Vec<Vec<f64>> = (0..CONTACT_INPUT_COLUMNS)
        .map(|c| rows.iter().map(|r| r[c]).collect())
        .collect();
    let mut out = vec![];
    for (name, law) in variants {
        let mut state: Vec<Vec<f64>> = (0..law.state_columns()).map(|_| vec![0.0; n]).collect();
        let mut outs: Vec<Vec<f64>> = vec![vec![0.0; n]; CONTACT_OUTPUT_COLUMNS];
        let ip: Vec<*const f64> = cols.iter().map(|c| c.as_ptr()).collect();
        let sp: Vec<*mut f64> = state.iter_mut().map(|c| c.as_mut_ptr()).collect();
        let op: Vec<*mut f64> = outs.iter_mut().map(|c| c.as_mut_ptr()).collect();
        let t = Instant::now();
        for _ in 0..reps {
            // SAFETY: 18 input columns, the law's state columns and 7 output columns of n
            // values each; the law's own parameter block.
            unsafe {
                law.call(
                    n,
                    ip.as_ptr(),
                    law.params.as_ptr(),
                    sp.as_ptr(),
                    op.as_ptr(),
                );
            }
        }
        let ns = t.elapsed().as_secs_f64() * 1e9 / (reps as f64 * n.max(1) as f64);
        out.push((name.to_string(), ns));
    }
    out
}

/// Runs the benchmark of a checked case and prints the figures.
pub fn run(
    scene: &Scene,
    laws: &[CheckedLaw],
    dt: f64,
    base: &Path,
    o: &BenchOptions,
) -> Result<(), String> {
    let (per, all) = compile_times(o.repeat.max(5))?;
    println!(
        "law compile times (lower + codegen, median of {} runs):",
        o.repeat.max(5)
    );
    for (name, lo, jit) in &per {
        println!("  {name:<32} lower {lo:>8.1} µs  codegen {jit:>8.1} µs");
    }
    println!(
        "  all {} stdlib laws in one module: {:.2} ms",
        per.len(),
        all / 1e3
    );

    let mut builder = rayon::ThreadPoolBuilder::new();
    if o.threads > 0 {
        builder = builder.num_threads(o.threads);
    }
    let pool = builder.build().map_err(|e| e.to_string())?;
    let threads = pool.current_num_threads();
    let mut particles = 0usize;
    let has_native = native(scene).is_some();
    let mut variants: Vec<&str> = vec!["jit"];
    if has_native {
        variants.push("native");
    }
    if o.interp {
        variants.push("interp");
    }
    let mut times: Vec<Vec<f64>> = vec![vec![]; variants.len()];
    let mut contacts = vec![];
    for rep in 0..o.repeat.max(1) {
        let mut sides = Vec::with_capacity(variants.len());
        for name in &variants {
            let laws = match *name {
                "jit" => {
                    assemble(scene, laws, LawEngine::Jit, Specialise::PerPair)
                        .map_err(|e| e.to_string())?
                        .laws
                }
                "interp" => {
                    assemble(scene, laws, LawEngine::Interp, Specialise::PerPair)
                        .map_err(|e| e.to_string())?
                        .laws
                }
                _ => native(scene).ok_or("no native kernels")?,
            };
            sides.push((scene, laws, dt));
        }
        let mut r = interleaved_run(sides, base, o.steps, &pool)?;
        for (v, name) in variants.iter().enumerate() {
            eprintln!(
                "  run {}/{} {name:<7} {:.3} s",
                rep + 1,
                o.repeat.max(1),
                r.seconds[v]
            );
            times[v].push(r.seconds[v]);
        }
        particles = r.particles[0];
        contacts = std::mem::take(&mut r.contacts[0]);
    }
    let med: Vec<f64> = times.iter_mut().map(|t| median(t)).collect();
    println!(
        "{}: {particles} particles, {} steps, {threads} thread{}, {} contacts at the end; median of {} runs (the variants interleaved in slices of {SLICE_STEPS} steps)",
        scene.name,
        o.steps,
        if threads == 1 { "" } else { "s" },
        contacts.len(),
        o.repeat.max(1)
    );
    for (v, name) in variants.iter().enumerate() {
        let rate = particles as f64 * o.steps as f64 / med[v];
        println!(
            "  {name:<7} {:>8.3} s  {:>10.3e} particle-steps/s  {:>6.3}× the JIT's time",
            med[v],
            rate,
            med[v] / med[0]
        );
    }
    if !has_native {
        println!("  (no hand-written kernel for this case's laws: native not run)");
    }
    // The law alone, on the contacts of the final state.
    let mut kv: Vec<(&str, ContactLaw)> = vec![];
    let first = |v: Vec<ContactLaw>| v.into_iter().next();
    if let Some(l) = first(
        assemble(scene, laws, LawEngine::Jit, Specialise::PerPair)
            .map_err(|e| e.to_string())?
            .laws,
    ) {
        kv.push(("jit", l));
    }
    if let Some(l) = first(
        assemble(scene, laws, LawEngine::Jit, Specialise::Generic)
            .map_err(|e| e.to_string())?
            .laws,
    ) {
        kv.push(("jit-generic", l));
    }
    if let Some(l) = native(scene).and_then(first) {
        kv.push(("native", l));
    }
    if let Some(l) = first(
        assemble(scene, laws, LawEngine::Interp, Specialise::PerPair)
            .map_err(|e| e.to_string())?
            .laws,
    ) {
        kv.push(("interp", l));
    }
    let n0 = contacts.iter().filter(|c| c.interaction == 0).count();
    if n0 > 0 && !kv.is_empty() {
        let reps = (2_000_000 / n0).clamp(3, 2000);
        let mut all: Vec<Vec<f64>> = vec![vec![]; kv.len()];
        for _ in 0..5 {
            for (k, (_, ns)) in kernel_times(&kv, &contacts, dt, reps)
                .into_iter()
                .enumerate()
            {
                all[k].push(ns);
            }
        }
        println!(
            "law evaluation alone (interaction 0, {n0} contacts × {reps} calls, median of 5, 1 thread):"
        );
        let jit = median(&mut all[0].clone());
        for (k, (name, _)) in kv.iter().enumerate() {
            let m = median(&mut all[k]);
            println!(
                "  {name:<12} {m:>8.2} ns/contact  {:>6.2}× the JIT's time",
                m / jit
            );
        }
    }
    Ok(())
}

/// One side of a comparison: the scene, its checked laws and time step.
pub type Variant<'a> = (&'a Scene, &'a [CheckedLaw], f64);

/// Steps per slice of an interleaved comparison: short against the minutes over which a
/// shared machine's speed drifts, long against the cost of a switch (each side's state
/// comes back into the cache).
pub const SLICE_STEPS: u64 = 100;

/// What one interleaved run measured, per side: seconds spent stepping, contacts and
/// particles at the end.
struct Interleaved {
    seconds: Vec<f64>,
    contacts: Vec<Vec<dem_runtime::contact::ContactGeom>>,
    particles: Vec<usize>,
    /// Where each side's stepping time went (`other` what the phases leave of `seconds`).
    phases: Vec<PhaseTimes>,
}

/// Every side stepped `steps` times in slices of [`SLICE_STEPS`], taking turns (which side
/// goes first rotates), each side's stepping timed on its own. *Why:* on a shared machine
/// whose speed changes by half within minutes, whole runs one after the other compared the
/// sides at different speeds; slices of a fraction of a second see the same machine.
fn interleaved_run(
    sides: Vec<(&Scene, Vec<ContactLaw>, f64)>,
    base: &Path,
    steps: u64,
    pool: &rayon::ThreadPool,
) -> Result<Interleaved, String> {
    pool.install(|| {
        let mut sims = Vec::with_capacity(sides.len());
        for (scene, laws, dt) in sides {
            sims.push(
                dem_runtime::Simulation::new(scene, laws, dt, base).map_err(|e| e.to_string())?,
            );
        }
        let n = sims.len();
        // The set-up's first force evaluation is not the stepping's.
        let start: Vec<PhaseTimes> = sims.iter().map(|s| s.phase_times()).collect();
        let mut seconds = vec![0.0f64; n];
        let mut done = 0;
        let mut first = 0;
        while done < steps {
            let len = SLICE_STEPS.min(steps - done);
            for k in (0..n).map(|k| (first + k) % n) {
                let t = Instant::now();
                // As a run steps (the closing half kicks deferred), not as `step` does.
                sims[k].step_n(len).map_err(|e| e.to_string())?;
                seconds[k] += t.elapsed().as_secs_f64();
            }
            done += len;
            first = (first + 1) % n.max(1);
        }
        let phases = (0..n)
            .map(|k| sims[k].phase_times().since(&start[k], seconds[k]))
            .collect();
        Ok(Interleaved {
            seconds,
            phases,
            contacts: sims.iter().map(|s| s.contacts().to_vec()).collect(),
            particles: sims.iter().map(|s| s.particles().len()).collect(),
        })
    })
}

/// The case against its baseline (the same case under further overrides, named `label`):
/// `o.repeat` runs of `o.steps` steps of both sides with JIT-compiled laws, interleaved in
/// slices ([`interleaved_run`]); prints each side's median particle-steps/s and the median
/// of the runs' ratios case / baseline.
pub fn compare(
    case: Variant,
    baseline: Variant,
    label: &str,
    base: &Path,
    o: &BenchOptions,
) -> Result<(), String> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if o.threads > 0 {
        builder = builder.num_threads(o.threads);
    }
    let pool = builder.build().map_err(|e| e.to_string())?;
    let threads = pool.current_num_threads();
    let mut rates: Vec<Vec<f64>> = vec![vec![]; 2];
    let mut ratios = vec![];
    let mut last = None;
    for rep in 0..o.repeat.max(1) {
        let laws = |(scene, laws, _): Variant| {
            assemble(scene, laws, LawEngine::Jit, Specialise::PerPair)
                .map(|a| a.laws)
                .map_err(|e| e.to_string())
        };
        let sides = vec![
            (case.0, laws(case)?, case.2),
            (baseline.0, laws(baseline)?, baseline.2),
        ];
        let r = interleaved_run(sides, base, o.steps, &pool)?;
        let rate = |k: usize| r.particles[k] as f64 * o.steps as f64 / r.seconds[k];
        for (k, name) in ["case", "baseline"].iter().enumerate() {
            eprintln!(
                "  run {}/{} {name:<8} {:.3} s  {:.3e} particle-steps/s",
                rep + 1,
                o.repeat.max(1),
                r.seconds[k],
                rate(k)
            );
            rates[k].push(rate(k));
        }
        ratios.push(rate(0) / rate(1));
        last = Some(r);
    }
    let med: Vec<f64> = rates.iter_mut().map(|r| median(r)).collect();
    let last = last.ok_or("no run")?;
    println!(
        "{}: {} steps, {threads} thread{}, median of {} runs (case and baseline interleaved in slices of {SLICE_STEPS} steps)",
        case.0.name,
        o.steps,
        if threads == 1 { "" } else { "s" },
        o.repeat.max(1)
    );
    for (k, name) in ["case", "baseline"].iter().enumerate() {
        println!(
            "  {name:<8} {:>10.3e} particle-steps/s  ({} particles, {} contacts at the end)",
            med[k],
            last.particles[k],
            last.contacts[k].len()
        );
    }
    println!(
        "  case / baseline ({label}): {:.3}× the baseline's particle-steps/s",
        median(&mut ratios)
    );
    for line in phase_table(&last.phases, last.seconds.as_slice(), o.steps) {
        println!("{line}");
    }
    Ok(())
}

/// Where a step of each side went in the last run, by phase: microseconds per step and the
/// share of the side's stepping time, for the phases that hold at least 0.5 % of either
/// side's. *Why:* a ratio says how much slower the case is, the phases say where.
fn phase_table(phases: &[PhaseTimes], seconds: &[f64], steps: u64) -> Vec<String> {
    let steps = steps.max(1) as f64;
    let mut lines = vec![
        "  time per step by phase (last run):".to_string(),
        format!("    {:<10} {:>21}   {:>21}", "", "case", "baseline"),
    ];
    let rows: Vec<[(&str, f64); 9]> = phases.iter().map(|p| p.rows()).collect();
    for r in 0..9 {
        let share = |k: usize| {
            if seconds[k] > 0.0 {
                rows[k][r].1 / seconds[k]
            } else {
                0.0
            }
        };
        if (0..rows.len()).all(|k| share(k) < 0.005) {
            continue;
        }
        let cell = |k: usize| {
            format!(
                "{:>9.1} µs ({:>4.1} %)",
                1e6 * rows[k][r].1 / steps,
                100.0 * share(k)
            )
        };
        let cells: Vec<String> = (0..rows.len()).map(cell).collect();
        lines.push(format!("    {:<10} {}", rows[0][r].0, cells.join("   ")));
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        // Two runs: their mean, not the larger one.
        assert_eq!(median(&mut [0.2083, 0.2064]), 0.5 * (0.2064 + 0.2083));
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }
}

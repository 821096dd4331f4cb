//! `dem plan`: a dry run for people and CI. Compiles the case (JIT included), applies the
//! compiler's reductions, builds the scene, runs a short probe without writing outputs, and
//! reports the pipeline, the time step against the critical times, memory, projected wall
//! time and output volume, with warnings that point into the case.

use dem_compiler::kernels::{assemble, LawEngine, Specialise};
use dem_compiler::plan::{static_plan, static_warnings, StaticPlan};
use dem_grammar::Diagnostic;
use dem_runtime::scene::{OutputKind, Scene};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// What the probe measured.
#[derive(Debug, Clone, Serialize)]
pub struct Probe {
    /// Steps run.
    pub steps: u64,
    /// Wall time of those steps, s.
    pub wall_s: f64,
    /// Wall time per step, s.
    pub per_step_s: f64,
    /// Steps of the whole schedule.
    pub schedule_steps: u64,
    /// Projected wall time of the whole schedule from the probe's rate, s (contacts usually
    /// grow as a bed forms, so read it as a lower bound for settling scenes).
    pub projected_wall_s: f64,
    /// Particles at the end of the probe.
    pub particles: usize,
    /// Contacts at the end of the probe.
    pub contacts: usize,
    /// Largest overlap over the radius seen in the probe.
    pub max_overlap_ratio: f64,
    /// Neighbour-list skin, m.
    pub skin_m: f64,
    /// Neighbour-list rebuilds during the probe.
    pub rebuilds: u64,
    /// Largest particle speed at the end of the probe, m/s.
    pub max_speed_m_s: f64,
    /// Largest travel per step at that speed over the skin (a rebuild is due at 0.5).
    pub travel_per_step_over_skin: f64,
    /// Particles lost through the domain's open faces during the probe.
    pub lost_particles: u64,
    /// Peak resident memory of this process after the probe, bytes (Linux `VmHWM`).
    pub peak_memory_bytes: Option<u64>,
    /// Memory per particle at that peak, bytes.
    pub memory_per_particle_bytes: Option<f64>,
    /// Estimate of the process's memory at the probe's end (resident memory before the scene
    /// was built plus the engine's [`dem_runtime::engine::MemoryModel`] of the probe's
    /// particles, spheres, pairs and contacts), bytes: to compare with the measured peak.
    pub estimated_memory_now_bytes: Option<u64>,
    /// Estimated peak of the whole schedule, bytes: every particle the schedule creates, in a
    /// settled bed (at least 4 neighbour pairs and 3.5 contacts per collision sphere), plus
    /// the text of one VTK frame (built in memory before it is written) if it writes frames.
    pub estimated_peak_memory_bytes: Option<u64>,
    /// Particles the schedule creates in all.
    pub schedule_particles: u64,
    /// Bytes one VTK frame of the current state takes.
    pub vtk_frame_bytes: usize,
    /// VTK frames the schedule writes.
    pub vtk_frames: u64,
    /// Estimated VTK output of the whole schedule, bytes.
    pub vtk_output_bytes: u64,
}

/// The whole report, as `--format json` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Case name.
    pub case: String,
    /// What needs no run.
    #[serde(flatten)]
    pub plan: StaticPlan,
    /// What the probe measured (absent when the scene could not be built).
    pub probe: Option<Probe>,
    /// Why the probe did not run, if it did not.
    pub probe_error: Option<String>,
    /// Compile time of the laws: lowering and code generation, µs.
    pub law_compile_us: f64,
}

/// A memory figure of this process from `/proc/self/status` (Linux), bytes.
fn status_kb(field: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(field))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

fn peak_rss() -> Option<u64> {
    status_kb("VmHWM:")
}

fn current_rss() -> Option<u64> {
    status_kb("VmRSS:")
}

/// Runs the probe: at most `max_steps` steps or `max_secs` seconds. `checked` are the case's
/// checked laws (for the diagnosis of an instability), `laws` their kernels.
pub fn probe(
    scene: &Scene,
    (checked, laws): (
        &[dem_compiler::laws::CheckedLaw],
        Vec<dem_runtime::law::ContactLaw>,
    ),
    dt: f64,
    base: &Path,
    threads: usize,
    max_steps: u64,
    max_secs: f64,
) -> Result<Probe, String> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if threads > 0 {
        builder = builder.num_threads(threads);
    }
    let pool = builder.build().map_err(|e| e.to_string())?;
    pool.install(|| {
        let before = current_rss();
        let mut sim =
            dem_runtime::Simulation::new(scene, laws, dt, base).map_err(|e| e.to_string())?;
        let placed = sim.particles().len() as u64;
        let schedule_steps = (scene.schedule.end_time / dt).round().max(0.0) as u64;
        let limit = max_steps.min(schedule_steps.max(1));
        let t = Instant::now();
        let mut steps = 0;
        let mut max_overlap: f64 = 0.0;
        while steps < limit && t.elapsed().as_secs_f64() < max_secs {
            // An instability is told with its likely cause, as `dem run` tells it.
            sim.step().map_err(|e| match e {
                dem_runtime::RuntimeError::Unstable { step, time, what } => {
                    let f = dem_runtime::monitor::Failure::new(what, step, time);
                    format!(
                        "unstable at step {step} (t = {time:.4e} s): {}; likely cause: {}",
                        f.message,
                        dem_compiler::plan::diagnose(scene, checked, dt, &f)
                    )
                }
                e => e.to_string(),
            })?;
            steps += 1;
            if steps % 10 == 0 || steps == limit {
                max_overlap = max_overlap.max(sim.stats().max_overlap_ratio);
            }
        }
        let wall = t.elapsed().as_secs_f64();
        let stats = sim.stats();
        // Every evaluation's, the start's included (a particle created in a wall is pushed
        // out within a few steps, between two of the samples above).
        max_overlap = max_overlap
            .max(stats.max_overlap_ratio)
            .max(sim.max_overlap_seen());
        let per_step = wall / steps.max(1) as f64;
        // Before the frame text below is built: the probe writes no frames.
        let peak = peak_rss();
        let vtk_frame_bytes =
            dem_runtime::output::vtu_text(sim.particles(), sim.spheres(), sim.shapes()).len();
        let vtk_frames: u64 = scene
            .schedule
            .outputs
            .iter()
            .filter(|o| matches!(o.kind, OutputKind::Vtk { .. }))
            .map(|o| (scene.schedule.end_time / o.every).floor() as u64 + 1)
            .sum();
        let skin = sim.skin();
        // Every particle the schedule creates: the pours' counts on top of what was placed.
        let poured: u64 = scene
            .groups
            .iter()
            .map(|g| match g.placement {
                dem_runtime::scene::Placement::Pour { count, .. } => count,
                _ => 0,
            })
            .sum();
        let schedule_particles = placed + poured;
        let model = sim.memory_model();
        let (n, ns) = (stats.particles as u64, sim.spheres().len() as u64);
        let (np, nc) = (
            sim.neighbor_pairs() as u64,
            stats.contacts + stats.wall_contacts,
        );
        let spp = if n > 0 { ns as f64 / n as f64 } else { 1.0 };
        let sf = schedule_particles as f64 * spp;
        let per_sphere = |x: u64, floor: f64| {
            if ns > 0 {
                (x as f64 / ns as f64).max(floor)
            } else {
                floor
            }
        };
        // A VTK frame is built in memory before it is written: its text is part of the peak.
        let frame = if vtk_frames > 0 {
            vtk_frame_bytes as u64
        } else {
            0
        };
        let frame_final = (frame as f64 * schedule_particles as f64 / n.max(1) as f64) as u64;
        let final_bytes = frame_final
            + model.bytes(
                schedule_particles,
                sf as u64,
                (sf * per_sphere(np, 4.0)) as u64,
                (sf * per_sphere(nc as u64, 3.5)) as u64,
            );
        Ok(Probe {
            steps,
            wall_s: wall,
            per_step_s: per_step,
            schedule_steps,
            projected_wall_s: per_step * schedule_steps as f64,
            particles: stats.particles,
            contacts: stats.contacts + stats.wall_contacts,
            max_overlap_ratio: max_overlap,
            skin_m: skin,
            rebuilds: sim.neighbor_rebuilds(),
            max_speed_m_s: stats.max_velocity,
            travel_per_step_over_skin: if skin > 0.0 {
                stats.max_velocity * dt / skin
            } else {
                f64::INFINITY
            },
            lost_particles: sim.lost_particles().0,
            peak_memory_bytes: peak,
            memory_per_particle_bytes: peak.map(|p| p as f64 / stats.particles.max(1) as f64),
            estimated_memory_now_bytes: before.map(|b| b + model.bytes(n, ns, np, nc as u64)),
            estimated_peak_memory_bytes: before.map(|b| b + final_bytes),
            schedule_particles,
            vtk_frame_bytes,
            vtk_frames,
            vtk_output_bytes: vtk_frame_bytes as u64 * vtk_frames,
        })
    })
}

/// Warnings from the probe's measurements; `at` is where they point (the schedule's `dt`).
pub fn probe_warnings(p: &Probe, at: dem_grammar::ast::Span) -> Vec<Diagnostic> {
    let mut out = vec![];
    if p.travel_per_step_over_skin > 0.5 {
        out.push(
            Diagnostic::warning(
                "W0305",
                format!(
                    "the fastest particle ({:.3} m/s) travels {:.2}× the neighbour skin per step: contacts can be missed",
                    p.max_speed_m_s, p.travel_per_step_over_skin
                ),
                at,
                "step too long for the skin",
            )
            .with_help(format!(
                "use dt ≤ {:.3e} s",
                0.5 * p.skin_m / p.max_speed_m_s.max(1e-300)
            )),
        );
    }
    if p.max_overlap_ratio > dem_compiler::plan::OVERLAP_WARN {
        out.push(
            Diagnostic::warning(
                "W0306",
                format!(
                    "overlaps reached {:.1} % of a radius within {} probe steps",
                    p.max_overlap_ratio * 100.0,
                    p.steps
                ),
                at,
                "",
            )
            .with_help("particles created overlapping, a material too soft, or dt too long"),
        );
    }
    if p.lost_particles > 0 {
        out.push(Diagnostic::warning(
            "W0307",
            format!(
                "{} particles left the domain within {} probe steps",
                p.lost_particles, p.steps
            ),
            at,
            "",
        ));
    }
    out
}

/// Builds the report of a checked case; returns it with every warning.
pub fn report(
    file: &dem_grammar::ast::File,
    mut scene: Scene,
    laws: &[dem_compiler::laws::CheckedLaw],
    base: &Path,
    threads: usize,
) -> Result<(Report, Vec<Diagnostic>), String> {
    let reductions = dem_compiler::plan::reduce(&mut scene);
    let (dt, auto) = dem_compiler::plan::time_step(&scene)
        .ok_or("dt = auto needs particles to size the time step")?;
    let assembled =
        assemble(&scene, laws, LawEngine::Jit, Specialise::PerPair).map_err(|e| e.to_string())?;
    let plan = static_plan(&scene, reductions, &assembled.info, dt, auto);
    let mut warnings = static_warnings(file, &scene, &plan);
    let at = dem_compiler::plan::dt_span(file);
    let (probe, probe_error) = match probe(
        &scene,
        (laws, assembled.laws.clone()),
        dt,
        base,
        threads,
        300,
        3.0,
    ) {
        Ok(p) => {
            warnings.extend(probe_warnings(&p, at));
            (Some(p), None)
        }
        Err(e) => (None, Some(e)),
    };
    Ok((
        Report {
            case: scene.name.clone(),
            plan,
            probe,
            probe_error,
            law_compile_us: assembled.lower_us + assembled.codegen_us,
        },
        warnings,
    ))
}

fn si_bytes(b: f64) -> String {
    if b >= 1e9 {
        format!("{:.2} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else if b >= 1e3 {
        format!("{:.1} kB", b / 1e3)
    } else {
        format!("{b:.0} B")
    }
}

/// The report for people.
pub fn print_human(r: &Report) {
    println!("plan for case {}", r.case);
    println!("pipeline:");
    for s in &r.plan.stages {
        println!("  - {s}");
    }
    println!("narrow phase:");
    for p in &r.plan.shape_pairs {
        println!("  {} – {}: {}", p.a, p.b, p.kernel);
    }
    println!(
        "contact laws ({:.2} ms to compile):",
        r.law_compile_us / 1e3
    );
    for l in &r.plan.laws {
        println!(
            "  {} ~ {}: {}{}{}, {} live IR nodes, {} constant powers reduced",
            l.materials[0],
            l.materials[1],
            l.law,
            if l.history {
                format!(", history ({} state columns)", l.state_columns)
            } else {
                ", no history".into()
            },
            if l.rolling_torque {
                ", rolling torque"
            } else {
                ""
            },
            l.live_nodes,
            l.powers_reduced
        );
    }
    println!("reductions:");
    for x in &r.plan.reductions {
        println!("  - {}: {}", x.what, x.why);
    }
    let ts = &r.plan.timestep;
    println!(
        "time step: dt = {:.3e} s{}",
        ts.dt_s,
        if ts.auto { " (auto)" } else { "" }
    );
    println!("  {}", ts.rule);
    for g in &ts.groups {
        println!(
            "  group {} ({} {}, R = {:.3e} m): dt = {:.1} % of T_Rayleigh {:.3e} s, {:.1} % of T_Hertz {:.3e} s at {:.2} m/s; impact overlap {:.2} % of R",
            g.group,
            g.material,
            g.shape,
            g.radius_m,
            g.dt_over_rayleigh * 100.0,
            g.rayleigh_s,
            g.dt_over_hertz * 100.0,
            g.hertz_s,
            g.impact_speed_m_s,
            g.impact_overlap_ratio * 100.0
        );
    }
    match (&r.probe, &r.probe_error) {
        (Some(p), _) => {
            println!(
                "probe: {} steps in {:.2} s ({:.3e} s/step), {} particles, {} contacts",
                p.steps, p.wall_s, p.per_step_s, p.particles, p.contacts
            );
            println!(
                "  projected wall time of the schedule ({} steps): {:.1} s",
                p.schedule_steps, p.projected_wall_s
            );
            println!(
                "  neighbour skin {:.3e} m, {} rebuilds; fastest particle travels {:.3} skins per step",
                p.skin_m, p.rebuilds, p.travel_per_step_over_skin
            );
            println!(
                "  largest overlap {:.3} % of a radius; {} particles lost",
                p.max_overlap_ratio * 100.0,
                p.lost_particles
            );
            if let (Some(m), Some(pp)) = (p.peak_memory_bytes, p.memory_per_particle_bytes) {
                println!(
                    "  peak memory {} ({:.0} B per particle)",
                    si_bytes(m as f64),
                    pp
                );
            }
            if let (Some(now), Some(end)) =
                (p.estimated_memory_now_bytes, p.estimated_peak_memory_bytes)
            {
                println!(
                    "  memory estimate: {} at the probe's end; {} for the schedule's {} particles in a settled bed",
                    si_bytes(now as f64),
                    si_bytes(end as f64),
                    p.schedule_particles
                );
            }
            println!(
                "  output: {} VTK frames of {} = {}",
                p.vtk_frames,
                si_bytes(p.vtk_frame_bytes as f64),
                si_bytes(p.vtk_output_bytes as f64)
            );
        }
        (None, Some(e)) => println!("probe: not run: {e}"),
        (None, None) => {}
    }
}

//! `dem`: check, format and run case files of the dem language.
//!
//! `dem check` reports every diagnostic of a case (also as JSON for CI), `dem fmt` formats
//! canonically, `dem run` compiles a case and runs its schedule.

use clap::{Parser, Subcommand, ValueEnum};
use dem_compiler::{check_source, Checked, Options};
use dem_grammar::Diagnostic;
use dem_runtime::law::ContactLaw;
use dem_runtime::scene::{Scene, TimeStep};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

mod bench;
mod explain;
mod plan;

#[derive(Parser)]
#[command(
    name = "dem",
    version,
    about = "A typed case language for DEM and CFD-DEM simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    /// Diagnostics with source excerpts, for people.
    Human,
    /// JSON for CI: `check` prints one object per diagnostic, one per line; `plan` prints
    /// one report object, its warnings in an array.
    Json,
}

#[derive(Subcommand)]
enum Command {
    /// Check cases: names, units, types, ranges. Exit 0 when clean, 1 on errors, 2 on usage errors.
    Check {
        /// Case files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Output format of the diagnostics.
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
        /// Override a parameter: NAME=VALUE (value with units, e.g. count=5000 or dt="5 us").
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Treat warnings as errors (exit 4 when there are warnings but no errors).
        #[arg(long)]
        deny_warnings: bool,
    },
    /// Format cases canonically (in place), keeping comments.
    Fmt {
        /// Case files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Do not write; exit 1 if a file is not formatted.
        #[arg(long)]
        check: bool,
    },
    /// Dry run: compile everything, probe a few hundred steps, and report the pipeline, the time
    /// step against the critical times, memory, projected wall time and warnings. Writes no
    /// simulation output. Exit 0 fine, 1 errors, 4 warnings with --deny-warnings.
    Plan {
        /// The case file.
        case: PathBuf,
        /// Output format.
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
        /// Override a parameter: NAME=VALUE.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Treat warnings as errors (exit 4).
        #[arg(long)]
        deny_warnings: bool,
        /// Worker threads for the probe (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Measure: law compile times, and the case stepped with JIT-compiled, hand-written
    /// (where available) and interpreted contact laws, alternating; prints ratios.
    Bench {
        /// The case file.
        case: PathBuf,
        /// Steps per run.
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Runs per variant (the median is reported).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Also run the law interpreter (slow).
        #[arg(long)]
        interp: bool,
        /// Override a parameter: NAME=VALUE.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Instead of the law variants, compare the case with itself under these further
        /// overrides (the baseline), both stepped in interleaved slices: e.g.
        /// `--baseline aspect=1`.
        #[arg(long = "baseline", value_name = "NAME=VALUE")]
        baseline: Vec<String>,
    },
    /// Compile a case and run its schedule.
    Run {
        /// The case file.
        case: PathBuf,
        /// Output folder (default: ./out/CASE, under the current directory).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Run only N steps: the first N, or with --resume N more from the checkpoint.
        #[arg(long)]
        steps: Option<u64>,
        /// Override a parameter: NAME=VALUE.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// How contact laws execute: JIT-compiled machine code, or the IR interpreter.
        #[arg(long, value_enum, default_value = "jit")]
        laws: Laws,
        /// Continue from a checkpoint (written by a `checkpoint` output, at Ctrl-C, or at the
        /// end of a `--steps` run) of the same case, bit for bit.
        #[arg(long, value_name = "FILE")]
        resume: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Laws {
    /// Cranelift machine code, the pair's parameters folded in (the default).
    Jit,
    /// The law IR interpreter: slower, for debugging a law.
    Interp,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check {
            files,
            format,
            set,
            deny_warnings,
        } => cmd_check(&files, format, &set, deny_warnings),
        Command::Fmt { files, check } => cmd_fmt(&files, check),
        Command::Plan {
            case,
            format,
            set,
            deny_warnings,
            threads,
        } => cmd_plan(&case, format, &set, deny_warnings, threads),
        Command::Bench {
            case,
            steps,
            repeat,
            threads,
            interp,
            set,
            baseline,
        } => cmd_bench(
            &case,
            &bench::BenchOptions {
                steps,
                repeat,
                threads,
                interp,
            },
            &set,
            &baseline,
        ),
        Command::Run {
            case,
            out,
            threads,
            steps,
            set,
            laws,
            resume,
        } => cmd_run(&case, out, threads, steps, &set, laws, resume.as_deref()),
    }
}

fn parse_sets(set: &[String]) -> Result<Vec<(String, String)>, String> {
    set.iter()
        .map(|s| match s.split_once('=') {
            Some((n, v)) if !n.trim().is_empty() => {
                Ok((n.trim().to_string(), v.trim().to_string()))
            }
            _ => Err(format!("--set expects NAME=VALUE, got `{s}`")),
        })
        .collect()
}

fn color() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none()
}

fn options_for(path: &Path, overrides: Vec<(String, String)>) -> Options {
    let base = path.parent().map(|p| {
        if p.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            p.to_path_buf()
        }
    });
    Options {
        overrides,
        base_dir: base,
    }
}

/// Prints the diagnostics of a check; returns (errors, warnings).
fn report(name: &str, source: &str, checked: &Checked, format: Format) -> (usize, usize) {
    let mut errors = 0;
    let mut warnings = 0;
    let mut out = std::io::stdout().lock();
    let mut emit = |file: &str, src: &str, d: &Diagnostic| {
        if d.is_error() {
            errors += 1;
        } else {
            warnings += 1;
        }
        match format {
            Format::Json => {
                let _ = writeln!(out, "{}", d.to_json(file, src));
            }
            Format::Human => eprint!("{}", d.render(file, src, color())),
        }
    };
    for d in &checked.diagnostics {
        emit(name, source, d);
    }
    for (text, d) in &checked.override_diagnostics {
        // The JSON form keeps `"file":"--set"` (language.md); a person checking several
        // cases is told which one the value was for.
        match format {
            Format::Json => emit("--set", text, d),
            Format::Human => emit(&format!("--set, for {name}"), text, d),
        }
    }
    (errors, warnings)
}

fn read_case(path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

fn cmd_check(files: &[PathBuf], format: Format, set: &[String], deny_warnings: bool) -> ExitCode {
    let overrides = match parse_sets(set) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let (mut errors, mut warnings, mut usage) = (0, 0, false);
    for f in files {
        let bytes = match read_case(f) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("error: {e}");
                usage = true;
                continue;
            }
        };
        let checked = check_source(&bytes, &options_for(f, overrides.clone()));
        let source = String::from_utf8_lossy(&bytes);
        let (e, w) = report(&f.display().to_string(), &source, &checked, format);
        errors += e;
        warnings += w;
        if format == Format::Human && e == 0 {
            eprintln!(
                "{}: ok{}",
                f.display(),
                if w > 0 {
                    format!(" ({w} warning{})", if w == 1 { "" } else { "s" })
                } else {
                    String::new()
                }
            );
        }
    }
    if usage {
        ExitCode::from(2)
    } else if errors > 0 {
        ExitCode::from(1)
    } else if deny_warnings && warnings > 0 {
        ExitCode::from(4)
    } else {
        ExitCode::SUCCESS
    }
}

fn cmd_fmt(files: &[PathBuf], check: bool) -> ExitCode {
    let mut code = ExitCode::SUCCESS;
    for f in files {
        let bytes = match read_case(f) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        };
        let name = f.display().to_string();
        let result = dem_grammar::decode(&bytes)
            .and_then(|src| dem_grammar::format(src).map(|out| (src.to_string(), out)));
        match result {
            Err(d) => {
                eprint!(
                    "{}",
                    d.render(&name, &String::from_utf8_lossy(&bytes), color())
                );
                code = ExitCode::from(1);
            }
            Ok((src, out)) if out != src => {
                if check {
                    eprintln!("{name}: not formatted (run `dem fmt {name}`)");
                    code = ExitCode::from(1);
                } else if let Err(e) = write_atomic(f, out.as_bytes()) {
                    eprintln!("error: cannot write {name}: {e}");
                    code = ExitCode::from(1);
                } else {
                    eprintln!("{name}: formatted");
                }
            }
            Ok(_) => {}
        }
    }
    code
}

fn write_atomic(path: &Path, data: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("dem.tmp");
    std::fs::write(&tmp, data)?;
    std::fs::rename(&tmp, path)
}

/// The contact laws of a scene's interactions, compiled from their `.dem` source.
fn kernels(
    scene: &Scene,
    laws: &[dem_compiler::laws::CheckedLaw],
    engine: Laws,
) -> Result<Vec<ContactLaw>, String> {
    use dem_compiler::kernels::{assemble, LawEngine, Specialise};
    let engine = match engine {
        Laws::Jit => LawEngine::Jit,
        Laws::Interp => LawEngine::Interp,
    };
    match assemble(scene, laws, engine, Specialise::PerPair) {
        Ok(a) => Ok(a.laws),
        // Machine code is an optimisation: where the JIT cannot run (an unsupported host),
        // the interpreter gives the same results, slower.
        Err(dem_compiler::kernels::AssembleError::Jit(e)) => {
            eprintln!("warning: {e}; running the laws in the interpreter instead");
            assemble(scene, laws, LawEngine::Interp, Specialise::PerPair)
                .map(|a| a.laws)
                .map_err(|e| e.to_string())
        }
        Err(e) => Err(e.to_string()),
    }
}

/// A checked case ready to run: its laws, its text, the reduced scene and the time step.
struct Loaded {
    laws: Vec<dem_compiler::laws::CheckedLaw>,
    source: String,
    scene: Scene,
    dt: f64,
}

/// Reads, checks and reduces a case for `run` and `bench`, printing its diagnostics; on
/// failure, the exit status (2 for usage, 1 for errors in the case).
fn load(case: &Path, set: &[String], tell_dt: bool) -> Result<Loaded, ExitCode> {
    let overrides = parse_sets(set).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })?;
    let bytes = read_case(case).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })?;
    let checked = check_source(&bytes, &options_for(case, overrides));
    let source = String::from_utf8_lossy(&bytes).into_owned();
    let (errors, _) = report(
        &case.display().to_string(),
        &source,
        &checked,
        Format::Human,
    );
    let Some(mut scene) = checked.scene.filter(|_| errors == 0) else {
        eprintln!("error: {} has errors; nothing was run", case.display());
        return Err(ExitCode::from(1));
    };
    for s in &checked.studies {
        eprintln!(
            "note: study `{s}` is checked but not executed by this version of dem; the schedule runs once, with the parameters as declared or set"
        );
    }
    // Exact simplifications (a one-sphere clump is a sphere, …); `dem plan` lists them.
    dem_compiler::plan::reduce(&mut scene);
    let dt = match scene.schedule.dt {
        TimeStep::Fixed(dt) => dt,
        TimeStep::Auto => match dem_compiler::timestep::auto_dt(&scene) {
            Some(dt) => {
                if tell_dt {
                    eprintln!(
                        "dt = auto: {dt:.3e} s (the smaller of {:.0} % of the smallest Rayleigh time and {:.0} % of the smallest Hertz time; `dem plan` shows both)",
                        dem_compiler::timestep::AUTO_FRACTION * 100.0,
                        dem_compiler::plan::AUTO_HERTZ_FRACTION * 100.0
                    );
                }
                dt
            }
            None => {
                eprintln!("error: dt = auto needs particles to size the time step");
                return Err(ExitCode::from(1));
            }
        },
    };
    Ok(Loaded {
        laws: checked.laws,
        source,
        scene,
        dt,
    })
}

/// The command that continues a run from its checkpoint `ckpt`: the same case, the same
/// `--set` values (the checkpoint is refused for any other scene) and the same output folder
/// (where the series and records go on), each argument quoted for a POSIX shell.
fn resume_hint(case: &Path, set: &[String], out: Option<&Path>, ckpt: &str) -> String {
    let mut words = vec![
        "dem".to_string(),
        "run".to_string(),
        shell_word(&case.display().to_string()),
    ];
    for s in set {
        words.push("--set".into());
        words.push(shell_word(s));
    }
    if let Some(o) = out {
        words.push("--out".into());
        words.push(shell_word(&o.display().to_string()));
    }
    words.push("--resume".into());
    words.push(shell_word(ckpt));
    words.join(" ")
}

/// `w` as one word of a POSIX shell command: as it is when it has only characters no shell
/// treats specially, else in single quotes.
fn shell_word(w: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "_-./=:,+@%".contains(c);
    if !w.is_empty() && w.chars().all(plain) {
        w.to_string()
    } else {
        format!("'{}'", w.replace('\'', "'\\''"))
    }
}

fn cmd_run(
    case: &Path,
    out: Option<PathBuf>,
    threads: usize,
    steps: Option<u64>,
    set: &[String],
    law_engine: Laws,
    resume: Option<&Path>,
) -> ExitCode {
    let Loaded {
        laws: checked_laws,
        source,
        scene,
        dt,
    } = match load(case, set, true) {
        Ok(l) => l,
        Err(code) => return code,
    };
    let laws = match kernels(&scene, &checked_laws, law_engine) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let out_given = out.clone();
    let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        eprintln!(
            "error: cannot create output folder {}: {e}",
            out_dir.display()
        );
        return ExitCode::from(1);
    }
    // The compiler has already resolved the scene's file paths against the case's folder,
    // so the engine must not join them to it a second time.
    let base = Path::new("");
    let built = match resume {
        Some(ckpt) => dem_runtime::Simulation::resume(&scene, laws, dt, base, ckpt),
        None => dem_runtime::Simulation::new(&scene, laws, dt, base),
    };
    let mut sim = match built {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    if resume.is_some() {
        eprintln!("resumed at step {} (t = {:.6} s)", sim.steps(), sim.time());
        // A run whose end the checkpoint has passed would take no step and say `ok`: most
        // often a `--set` of the duration mistyped.
        let end = scene.schedule.end_time;
        if sim.time() > end + 0.5 * dt {
            eprintln!(
                "error: the checkpoint is at t = {} s, past this run's end at {} s: nothing would be run; lengthen the run (its `run` durations, or the parameter they read with --set)",
                dem_runtime::output::time_text(sim.time()),
                dem_runtime::output::time_text(end)
            );
            return ExitCode::from(1);
        }
        if sim.time() > end - 0.5 * dt {
            eprintln!(
                "note: the checkpoint is at this run's end (t = {} s): nothing is left to run; lengthen the run to go on",
                dem_runtime::output::time_text(end)
            );
        }
    }
    // Ctrl-C raises the stop flag: the engine finishes the step, writes a final frame and a
    // checkpoint, and returns `interrupted`. A second Ctrl-C exits at once.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    {
        let stop = stop.clone();
        let handler = ctrlc::set_handler(move || {
            if stop.swap(true, std::sync::atomic::Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
        if let Err(e) = handler {
            eprintln!("warning: Ctrl-C will not stop the run cleanly: {e}");
        }
    }
    let opts = dem_runtime::RunOptions {
        out_dir: out_dir.clone(),
        max_steps: steps,
        threads,
        stop: Some(stop),
        checkpoint_at_steps_limit: true,
    };
    let start = Instant::now();
    let mut last = Instant::now();
    let mut lost_seen = 0u64;
    let tty = std::io::stderr().is_terminal();
    let mut progress = |p: &dem_runtime::Progress| {
        let now = Instant::now();
        let new_lost = p.lost > lost_seen;
        if now.duration_since(last).as_secs_f64() < if tty { 0.25 } else { 5.0 }
            && p.step < p.total_steps
            && !new_lost
        {
            return;
        }
        last = now;
        let el = now.duration_since(start).as_secs_f64().max(1e-9);
        let frac = p.step as f64 / p.total_steps.max(1) as f64;
        let eta = if frac > 0.0 {
            el * (1.0 - frac) / frac
        } else {
            0.0
        };
        let rate = p.particles as f64 * p.step as f64 / el;
        let bar: String = (0..30)
            .map(|i| if (i as f64) < frac * 30.0 { '#' } else { '.' })
            .collect();
        let lost = if p.lost > 0 {
            format!("  lost {}", p.lost)
        } else {
            String::new()
        };
        let line = format!(
            "[{bar}] step {}/{}  t = {:.4} s  ETA {:.0} s  {:.2e} particle-steps/s  contacts {}{lost}",
            p.step, p.total_steps, p.time, eta, rate, p.contacts
        );
        if tty {
            eprint!("\r{line}   ");
        } else {
            eprintln!("{line}");
        }
        if new_lost {
            if tty {
                eprintln!();
            }
            eprintln!(
                "warning: {} particle(s) left the domain and were removed (details in summary.json)",
                p.lost - lost_seen
            );
            lost_seen = p.lost;
        }
    };
    let result = sim.run_schedule(&opts, &mut progress);
    if tty {
        eprintln!();
    }
    match result {
        Ok(summary) => {
            let json = serde_json::to_string_pretty(&summary).unwrap_or_else(|_| "{}".into());
            let path = out_dir.join("summary.json");
            if let Err(e) = write_atomic(&path, json.as_bytes()) {
                eprintln!("error: cannot write {}: {e}", path.display());
                return ExitCode::from(1);
            }
            eprintln!(
                "{}: {} steps, {} particles, {:.3} s simulated in {:.2} s ({:.3e} particle-steps/s); summary in {}",
                summary.case,
                summary.steps,
                summary.particles,
                summary.simulated_time_s,
                summary.wall_time_s,
                summary.particle_steps_per_s,
                path.display()
            );
            eprintln!(
                "{}",
                phase_line(&summary.time_by_phase, summary.wall_time_s)
            );
            if summary.lost_particles > 0 {
                eprintln!(
                    "{} particle(s) left the domain and were removed",
                    summary.lost_particles
                );
            }
            if let Some(c) = &summary.checkpoint {
                eprintln!(
                    "checkpoint {c}; continue with: {}",
                    resume_hint(case, set, out_given.as_deref(), c)
                );
            }
            if summary.status == "interrupted" {
                eprintln!("interrupted at step {}", sim.steps());
                return ExitCode::from(130);
            }
            if let Some(f) = &summary.instability {
                eprintln!(
                    "error: unstable at step {} (t = {:.4e} s): {}",
                    f.step, f.time, f.message
                );
                eprintln!(
                    "  likely cause: {}",
                    dem_compiler::plan::diagnose(&scene, &checked_laws, dt, f)
                );
                if let dem_runtime::monitor::Instability::NonFiniteForce { particle } = f.what {
                    if let Some(why) = explain::non_finite_force(
                        &scene,
                        &checked_laws,
                        &sim,
                        particle,
                        &case.display().to_string(),
                        &source,
                    ) {
                        eprintln!("  {why}");
                    }
                }
                return ExitCode::from(3);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            let failed =
                serde_json::json!({ "case": scene.name, "status": format!("failed: {e}") });
            let _ = write_atomic(&out_dir.join("summary.json"), failed.to_string().as_bytes());
            ExitCode::from(3)
        }
    }
}

/// One line saying where a run's wall time went, phase by phase (those that took at least
/// half a percent), as seconds and shares of `wall`.
fn phase_line(t: &dem_runtime::timers::PhaseTimes, wall: f64) -> String {
    let parts: Vec<String> = t
        .rows()
        .iter()
        .filter(|(_, s)| *s > 0.005 * wall)
        .map(|(name, s)| {
            let share = if wall > 0.0 { 100.0 * s / wall } else { 0.0 };
            format!("{name} {s:.2} s ({share:.0}%)")
        })
        .collect();
    format!("time by phase: {}", parts.join(" | "))
}

fn cmd_bench(
    case: &Path,
    o: &bench::BenchOptions,
    set: &[String],
    baseline: &[String],
) -> ExitCode {
    let Loaded {
        laws, scene, dt, ..
    } = match load(case, set, false) {
        Ok(l) => l,
        Err(code) => return code,
    };
    // The compiler has resolved the scene's file paths against the case's folder already.
    let base = Path::new("");
    let result = if baseline.is_empty() {
        bench::run(&scene, &laws, dt, base, o)
    } else {
        let both: Vec<String> = set.iter().chain(baseline).cloned().collect();
        let b = match load(case, &both, false) {
            Ok(l) => l,
            Err(code) => return code,
        };
        bench::compare(
            (&scene, &laws, dt),
            (&b.scene, &b.laws, b.dt),
            &baseline.join(" "),
            base,
            o,
        )
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn cmd_plan(
    case: &Path,
    format: Format,
    set: &[String],
    deny_warnings: bool,
    threads: usize,
) -> ExitCode {
    let overrides = match parse_sets(set) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let bytes = match read_case(case) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let name = case.display().to_string();
    let checked = check_source(&bytes, &options_for(case, overrides));
    let source = String::from_utf8_lossy(&bytes).into_owned();
    let (errors, mut warnings) = report(&name, &source, &checked, format);
    let file = match (errors, dem_grammar::parse_bytes(&bytes)) {
        (0, Ok(f)) => f,
        _ => {
            if format == Format::Human {
                eprintln!("error: {} has errors; nothing was planned", case.display());
            }
            return ExitCode::from(1);
        }
    };
    let Some(scene) = checked.scene else {
        return ExitCode::from(1);
    };
    let (rep, extra) = match plan::report(&file, scene, &checked.laws, Path::new(""), threads) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    warnings += extra.len();
    match format {
        Format::Human => {
            for d in &extra {
                eprint!("{}", d.render(&name, &source, color()));
            }
            plan::print_human(&rep);
        }
        Format::Json => {
            let mut v = serde_json::to_value(&rep).unwrap_or(serde_json::Value::Null);
            let diags: Vec<serde_json::Value> = extra
                .iter()
                .filter_map(|d| serde_json::from_str(&d.to_json(&name, &source)).ok())
                .collect();
            if let serde_json::Value::Object(m) = &mut v {
                m.insert("warnings".into(), serde_json::Value::Array(diags));
            }
            println!("{v}");
        }
    }
    if rep.probe.is_none() {
        if let Some(e) = &rep.probe_error {
            eprintln!("error: the scene cannot run: {e}");
        }
        return ExitCode::from(1);
    }
    if deny_warnings && warnings > 0 {
        return ExitCode::from(4);
    }
    ExitCode::SUCCESS
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The resume hint is a command a POSIX shell reads back word for word: plain words as
    /// they are, others in single quotes, a quote inside as `'\''`.
    #[test]
    fn the_resume_hint_quotes_what_a_shell_would_split() {
        assert_eq!(shell_word("count=400"), "count=400");
        assert_eq!(shell_word("name=two words"), "'name=two words'");
        assert_eq!(shell_word("it's"), "'it'\\''s'");
        assert_eq!(shell_word(""), "''");
        let hint = resume_hint(
            Path::new("cases/settle.dem"),
            &["count=400".into(), "dt=5 us".into()],
            Some(Path::new("/tmp/my run")),
            "/tmp/my run/restart.ckpt",
        );
        assert_eq!(
            hint,
            "dem run cases/settle.dem --set count=400 --set 'dt=5 us' --out '/tmp/my run' --resume '/tmp/my run/restart.ckpt'"
        );
    }
}

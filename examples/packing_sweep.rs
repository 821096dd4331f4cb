//! Packing fraction of poured spheroids against aspect ratio (issue 5; Zhou, Yang, Zou & Yu
//! 2011, Powder Technol. 214, 421, report maxima near 0.6 (oblate) and 1.8 (prolate) with a
//! minimum at 1, the sphere). Runs `cases/ellipsoid_packing.dem` once per aspect ratio with
//! `--set aspect=… count=… width=20mm seed=…` overrides, to the end of its schedule without
//! writing outputs, and prints a CSV (aspect, seed, particles, packing fraction of the bed's
//! core, final kinetic energy, wall time); with `--svg FILE` also draws the chart: every run as
//! a dot and the mean over seeds per aspect ratio as the line. `--merge FILE` adds the rows of
//! an earlier CSV (one without a seed column is seed 9, the case's default) to the chart;
//! with `--no-run` only the merged rows are charted.
//!
//! `cargo run --release --example packing_sweep -- [COUNT] [--aspects 1,1.8,3] [--width 30mm]
//!  [--set duration=1.5s …] [--case variant.dem]
//!  [--seeds 9,21] [--merge old.csv] [--svg docs/data/packing_vs_aspect.svg] > new.csv`

use dem_compiler::kernels::{assemble, LawEngine, Specialise};
use dem_compiler::{check_source, Options};
use std::path::Path;
use std::time::Instant;

const ASPECTS: [f64; 9] = [0.4, 0.6, 0.8, 1.0, 1.25, 1.5, 1.8, 2.2, 3.0];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let count: u64 = match args.first().filter(|a| !a.starts_with("--")) {
        Some(c) => c.parse()?,
        None => 1200,
    };
    // The value after a flag, if given.
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let svg = value("--svg");
    // `--aspects 1,1.8,3` runs a subset.
    let aspects: Vec<f64> = match args.iter().position(|a| a == "--aspects") {
        Some(i) => args
            .get(i + 1)
            .ok_or("--aspects needs a list")?
            .split(',')
            .map(str::parse)
            .collect::<Result<_, _>>()?,
        None => ASPECTS.to_vec(),
    };
    // `--width 30mm` sets the box's footprint (default 20 mm).
    let width = value("--width").unwrap_or_else(|| "20 mm".into());
    // `--set NAME=VALUE` (repeatable) overrides any other parameter of the case, e.g.
    // `--set duration=1.5s` for long grains that need longer to settle.
    let extra: Vec<(String, String)> = args
        .windows(2)
        .filter(|w| w[0] == "--set")
        .map(|w| {
            w[1].split_once('=')
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .ok_or_else(|| format!("--set needs NAME=VALUE, got `{}`", w[1]))
        })
        .collect::<Result<_, _>>()?;
    // `--seeds 9,21` repeats every point with these pour seeds (default: the case's 9).
    let seeds: Vec<u64> = match args.iter().position(|a| a == "--seeds") {
        Some(i) => args
            .get(i + 1)
            .ok_or("--seeds needs a list")?
            .split(',')
            .map(str::parse)
            .collect::<Result<_, _>>()?,
        None => vec![9],
    };
    let mut points: Vec<(f64, f64)> = vec![];
    if let Some(i) = args.iter().position(|a| a == "--merge") {
        let path = args.get(i + 1).ok_or("--merge needs a CSV file")?;
        points.extend(read_points(&std::fs::read_to_string(path)?)?);
    }
    // `--case FILE`: a variant of the case (another law, say) with the same parameters.
    let case = value("--case").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/ellipsoid_packing.dem"),
        std::path::PathBuf::from,
    );
    let src = std::fs::read(&case)?;
    println!("aspect,seed,particles,packing_fraction,kinetic_energy_final_j,wall_time_s");
    let no_run = args.iter().any(|a| a == "--no-run");
    let runs = aspects
        .iter()
        .filter(|_| !no_run)
        .flat_map(|&a| seeds.iter().map(move |&s| (a, s)));
    for (aspect, seed) in runs {
        let opts = Options {
            overrides: vec![
                ("aspect".into(), format!("{aspect}")),
                ("count".into(), format!("{count}")),
                ("width".into(), width.clone()),
                ("seed".into(), format!("{seed}")),
            ]
            .into_iter()
            .chain(extra.iter().cloned())
            .collect(),
            base_dir: case.parent().map(Path::to_path_buf),
        };
        let checked = check_source(&src, &opts);
        let mut scene = checked.scene.ok_or("the packing case does not check")?;
        dem_compiler::plan::reduce(&mut scene);
        let dt = match scene.schedule.dt {
            dem_runtime::scene::TimeStep::Fixed(dt) => dt,
            dem_runtime::scene::TimeStep::Auto => {
                dem_compiler::timestep::auto_dt(&scene).ok_or("no time step")?
            }
        };
        let laws = assemble(&scene, &checked.laws, LawEngine::Jit, Specialise::PerPair)?.laws;
        let t = Instant::now();
        let mut sim = dem_runtime::Simulation::new(&scene, laws, dt, Path::new(""))?;
        while sim.time() < scene.schedule.end_time {
            sim.step()?;
        }
        let wall = t.elapsed().as_secs_f64();
        let phi = sim.packing_fraction().unwrap_or(f64::NAN);
        let st = sim.stats();
        println!(
            "{aspect},{seed},{},{phi:.4},{:.3e},{wall:.1}",
            st.particles, st.kinetic_energy
        );
        points.push((aspect, phi));
    }
    if let Some(path) = svg {
        std::fs::write(&path, chart(&points, count, &width))?;
        eprintln!("chart written to {path}");
    }
    Ok(())
}

/// The (aspect, packing fraction) rows of a CSV written by this program, with or without
/// the seed column.
fn read_points(csv: &str) -> Result<Vec<(f64, f64)>, Box<dyn std::error::Error>> {
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().ok_or("empty CSV")?.split(',').collect();
    let col = |name: &str| head.iter().position(|h| h.trim() == name);
    let (ia, ip) = (
        col("aspect").ok_or("no aspect column")?,
        col("packing_fraction").ok_or("no packing_fraction column")?,
    );
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let get = |k: usize| -> Result<f64, Box<dyn std::error::Error>> {
                Ok(f.get(k).ok_or("short row")?.trim().parse()?)
            };
            Ok((get(ia)?, get(ip)?))
        })
        .collect()
}

/// The mean packing fraction per aspect ratio (runs that failed to settle, below 0.5, left
/// out), sorted by aspect ratio.
fn means(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut by: Vec<(f64, Vec<f64>)> = vec![];
    for &(a, p) in points.iter().filter(|(_, p)| *p > 0.5) {
        match by.iter_mut().find(|(x, _)| *x == a) {
            Some((_, v)) => v.push(p),
            None => by.push((a, vec![p])),
        }
    }
    by.sort_by(|x, y| x.0.total_cmp(&y.0));
    by.into_iter()
        .map(|(a, v)| (a, v.iter().sum::<f64>() / v.len() as f64))
        .collect()
}

/// A chart of packing fraction against aspect ratio (log x axis), as plain SVG: each run a
/// dot, the mean per aspect ratio the line.
fn chart(runs: &[(f64, f64)], count: u64, width: &str) -> String {
    let points = means(runs);
    let (w, h, m) = (560.0, 360.0, 60.0);
    let (x0, x1) = (0.3f64.ln(), 3.5f64.ln());
    let (y0, y1) = (0.45, 0.75);
    let px = |a: f64| m + (a.ln() - x0) / (x1 - x0) * (w - 1.5 * m);
    let py = |p: f64| h - m - (p - y0) / (y1 - y0) * (h - 1.6 * m);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"14\">Poured spheroids ({count} per bed, {width} box): packing fraction of the core</text>\n",
        w / 2.0
    );
    s += &format!(
        "<line x1=\"{m}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/>\n<line x1=\"{m}\" y1=\"{}\" x2=\"{m}\" y2=\"{}\" stroke=\"black\"/>\n",
        h - m,
        w - 0.5 * m,
        h - m,
        h - m,
        0.6 * m
    );
    for a in [0.4, 0.6, 1.0, 1.8, 3.0] {
        s += &format!(
            "<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\" stroke=\"#ccc\"/><text x=\"{0}\" y=\"{3}\" text-anchor=\"middle\">{a}</text>\n",
            px(a),
            h - m,
            0.6 * m,
            h - m + 16.0
        );
    }
    for k in 0..=6 {
        let p = y0 + k as f64 * 0.05;
        s += &format!(
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{p:.2}</text>\n",
            m - 6.0,
            py(p) + 4.0
        );
    }
    s += &format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">aspect ratio a/b (semi-axes (a, b, b); log scale)</text>\n",
        w / 2.0,
        h - 18.0
    );
    let line: Vec<String> = points
        .iter()
        .filter(|(_, p)| p.is_finite())
        .map(|&(a, p)| format!("{:.1},{:.1}", px(a), py(p)))
        .collect();
    s += &format!(
        "<polyline fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"2\" points=\"{}\"/>\n",
        line.join(" ")
    );
    for &(a, p) in runs.iter().filter(|(_, p)| p.is_finite() && *p > y0) {
        s += &format!(
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"none\" stroke=\"#1f77b4\"><title>{a}: {p:.4}</title></circle>\n",
            px(a),
            py(p)
        );
    }
    for &(a, p) in &points {
        s += &format!(
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"#1f77b4\"><title>{a}: mean {p:.4}</title></circle>\n",
            px(a),
            py(p)
        );
    }
    s += "</svg>\n";
    s
}

//! A contact law's compiled kernel on one chunk of S1-like contacts (128, the engine's chunk),
//! the stdlib `hertz_mindlin` against the same law with a variant body, both JIT-compiled
//! with the interaction's parameters and moduli folded in (as `dem run` builds them), best
//! of 20 000 calls each, alternated: nanoseconds per contact. Short and CPU-bound, so the
//! best time holds on a shared machine where whole runs drift.
//!
//! `cargo run --release --example law_bench`

use dem_compiler::ir::{columns, input_ports, lower, Params};
use dem_compiler::{jit, stdlib};
use dem_runtime::law::ContactKernel;
use dem_runtime::rng::Rng;
use std::time::Instant;

/// The stdlib law with the damping's two square roots √(Sn m*) and √(St m*) written as
/// √(2 E*) √(a m*) and √(8 G*) √(a m*): with E* and G* folded in, one square root per contact.
const VARIANT: &str = r#"law hertz_mindlin for contact {
    state shear: Vec3 m = 0
    let a = sqrt(max(0, reduced_radius * overlap))
    let sn = 2 * young_eff * a
    let st = 8 * shear_eff * a
    let beta = ln(restitution) / sqrt(ln(restitution)^2 + pi^2)
    let root = sqrt(a * reduced_mass)
    let gn = -2 * sqrt(5 / 6) * beta * sqrt(2 * young_eff) * root
    let gt = -2 * sqrt(5 / 6) * beta * sqrt(8 * shear_eff) * root
    normal_force = 2 / 3 * sn * overlap + gn * overlap_rate
    shear = tangent_part(shear + tangential_velocity * dt, normal)
    let cap = friction * abs(normal_force)
    let spring = st * norm(shear)
    let ft = -st * shear - gt * tangential_velocity
    if spring > cap {
        let r = cap / spring
        ft = -st * shear * r
        shear = shear * r
    }
    tangential_force = ft
}"#;

const N: usize = 128;
const CALLS: usize = 20_000;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let std_law = &stdlib::find("hertz_mindlin")
        .ok_or("no stdlib hertz_mindlin")?
        .law;
    let file = dem_grammar::parse(VARIANT).map_err(|e| format!("{e:?}"))?;
    let Some(dem_grammar::ast::Item::Law(l)) = file.items.into_iter().next() else {
        return Err("not a law".into());
    };
    let variant = dem_compiler::laws::check_law(&l).map_err(|e| format!("{e:?}"))?;
    // S1: glass on glass, E = 5 MPa, ν = 0.3; restitution and friction 0.5.
    let moduli = dem_runtime::contact::effective_moduli(5e6, 0.3, 5e6, 0.3);
    let params = [0.5, 0.5];
    let pair = Params::Pair {
        params: &params,
        moduli,
    };
    let (a, b) = (lower(std_law, pair.clone())?, lower(&variant, pair)?);
    let code = jit::compile(&[&a, &b])?;
    let mut rng = Rng::new(3);
    let cols = columns(&input_ports(a.kind));
    let inputs: Vec<Vec<f64>> = cols
        .iter()
        .map(|c| {
            (0..N)
                .map(|_| match c.as_str() {
                    "overlap" => rng.uniform(0.0, 2e-5),
                    "overlap_rate" => rng.uniform(-0.05, 0.05),
                    "normal.x" | "normal.y" => rng.uniform(-0.3, 0.3),
                    "normal.z" => 0.9,
                    "reduced_radius" => 5e-4,
                    "reduced_mass" => 5.2e-6,
                    "young_eff" => moduli.0,
                    "shear_eff" => moduli.1,
                    "dt" => 1e-5,
                    _ => rng.uniform(-0.01, 0.01),
                })
                .collect()
        })
        .collect();
    let state0: Vec<Vec<f64>> = (0..3)
        .map(|_| (0..N).map(|_| rng.uniform(-2e-6, 2e-6)).collect())
        .collect();
    let time = |k: ContactKernel, state: &mut Vec<Vec<f64>>, out: &mut Vec<Vec<f64>>| {
        let ip: Vec<*const f64> = inputs.iter().map(|c| c.as_ptr()).collect();
        state.clone_from(&state0);
        let sp: Vec<*mut f64> = state.iter_mut().map(|c| c.as_mut_ptr()).collect();
        let op: Vec<*mut f64> = out.iter_mut().map(|c| c.as_mut_ptr()).collect();
        let t = Instant::now();
        // SAFETY: 18 input, 3 state and 7 output columns of N values; the parameter block
        // is not read (folded in).
        unsafe { k(N, ip.as_ptr(), params.as_ptr(), sp.as_ptr(), op.as_ptr()) };
        t.elapsed().as_secs_f64()
    };
    let (mut sa, mut sb) = (state0.clone(), state0.clone());
    let (mut oa, mut ob) = (vec![vec![0.0; N]; 7], vec![vec![0.0; N]; 7]);
    let (mut ta, mut tb) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..CALLS {
        ta = ta.min(time(code.kernels[0], &mut sa, &mut oa));
        tb = tb.min(time(code.kernels[1], &mut sb, &mut ob));
    }
    let worst = oa
        .iter()
        .flatten()
        .zip(ob.iter().flatten())
        .map(|(x, y)| ((x - y) / x.abs().max(1e-300)).abs())
        .filter(|d| d.is_finite())
        .fold(0.0, f64::max);
    println!(
        "stdlib {:.2} ns per contact, variant {:.2} ({:.3}x); largest relative difference of the outputs {worst:.1e}",
        ta / N as f64 * 1e9,
        tb / N as f64 * 1e9,
        ta / tb
    );
    Ok(())
}

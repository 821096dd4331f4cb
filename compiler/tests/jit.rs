//! The law compiler: the JIT against the interpreter on every stdlib law, both against the
//! hand-written reference kernels of the runtime, the optimiser's rewrites, and laws that
//! divide by zero or overflow.

use dem_compiler::interp::Program;
use dem_compiler::ir::{columns, input_ports, lower, param_layout, Func, LawIr, Node, Params};
use dem_compiler::laws::{check_law, CheckedLaw};
use dem_compiler::{jit, stdlib};
use dem_runtime::law::ContactKernel;

/// xorshift64*: a small seeded generator, so that failures reproduce.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.next()).exp()
    }
}

/// A plausible random value for an input column or parameter of a law, by name.
fn sample(name: &str, r: &mut Rng) -> f64 {
    let base = name.split('.').next().unwrap_or(name);
    match base {
        "overlap" => {
            // Mostly touching, sometimes exactly zero.
            if r.next() < 0.02 {
                0.0
            } else {
                r.uniform(0.0, 1e-4)
            }
        }
        "overlap_rate" => r.uniform(-1.0, 1.0),
        "normal" => r.uniform(-1.0, 1.0),
        "tangential_velocity" => r.uniform(-0.5, 0.5),
        "relative_angular_velocity" | "angular_velocity" | "fluid_vorticity" => {
            r.uniform(-100.0, 100.0)
        }
        "reduced_radius" => r.log_uniform(1e-4, 1e-2),
        "reduced_mass" => r.log_uniform(1e-7, 1e-2),
        "young_eff" => r.log_uniform(1e6, 1e10),
        "shear_eff" => r.log_uniform(4e5, 4e9),
        "dt" => r.log_uniform(1e-7, 1e-5),
        "restitution" => r.uniform(0.05, 1.0),
        "friction" => r.uniform(0.0, 1.0),
        "rolling_friction" => r.uniform(0.0, 0.1),
        "cohesion_energy_density" => r.uniform(0.0, 1e6),
        "reynolds" => r.log_uniform(1e-3, 1e5),
        "porosity" => r.uniform(0.36, 1.0),
        "slip_velocity" => r.uniform(-2.0, 2.0),
        "fluid_density" => r.log_uniform(1.0, 1000.0),
        "fluid_viscosity" => r.log_uniform(1e-5, 1e-2),
        "diameter" => r.log_uniform(1e-4, 1e-2),
        "sphericity" | "crosswise_sphericity" | "lengthwise_sphericity" => r.uniform(0.5, 1.0),
        "projected_area" => r.log_uniform(1e-8, 1e-4),
        "volume" => r.log_uniform(1e-12, 1e-6),
        _ => r.uniform(0.1, 1.0),
    }
}

/// Unit normals where the law reads a normal (the engine always passes unit normals).
fn normalise(cols: &[String], vals: &mut [Vec<f64>]) {
    if let Some(x) = cols.iter().position(|c| c == "normal.x") {
        for k in 0..vals[x].len() {
            let n = (vals[x][k].powi(2) + vals[x + 1][k].powi(2) + vals[x + 2][k].powi(2)).sqrt();
            for c in 0..3 {
                vals[x + c][k] /= n;
            }
        }
    }
}

/// Runs a kernel (or the interpreter) on column data; returns the output and state columns.
fn run_batch(
    kernel: Option<ContactKernel>,
    prog: &Program,
    ir: &LawIr,
    inputs: &[Vec<f64>],
    params: &[f64],
    state0: &[Vec<f64>],
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let n = inputs.first().map(|c| c.len()).unwrap_or(0);
    let mut state: Vec<Vec<f64>> = state0.to_vec();
    let mut out: Vec<Vec<f64>> = vec![vec![0.0; n]; ir.outputs.len()];
    let ip: Vec<*const f64> = inputs.iter().map(|c| c.as_ptr()).collect();
    let sp: Vec<*mut f64> = state.iter_mut().map(|c| c.as_mut_ptr()).collect();
    let op: Vec<*mut f64> = out.iter_mut().map(|c| c.as_mut_ptr()).collect();
    let pp = if params.is_empty() {
        [0.0f64].as_ptr()
    } else {
        params.as_ptr()
    };
    // SAFETY: every column holds n values, the parameter block the law's slots.
    unsafe {
        match kernel {
            Some(k) => k(n, ip.as_ptr(), pp, sp.as_ptr(), op.as_ptr()),
            None => {
                dem_runtime::law::BatchLaw::eval(prog, n, ip.as_ptr(), pp, sp.as_ptr(), op.as_ptr())
            }
        }
    }
    (out, state)
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    same(a, b) || (a - b).abs() <= rel * a.abs().max(b.abs()) + abs
}

fn random_inputs(ir: &LawIr, n: usize, r: &mut Rng) -> Vec<Vec<f64>> {
    let cols = columns(&input_ports(ir.kind));
    assert_eq!(cols.len(), ir.input_columns);
    let mut v: Vec<Vec<f64>> = cols
        .iter()
        .map(|c| (0..n).map(|_| sample(c, r)).collect())
        .collect();
    normalise(&cols, &mut v);
    v
}

fn random_params(law: &CheckedLaw, r: &mut Rng) -> Vec<f64> {
    param_layout(law)
        .iter()
        .map(|name| {
            law.params
                .iter()
                .find(|p| &p.name == name)
                .and_then(|p| p.default)
                .map(|d| d * r.uniform(0.5, 2.0))
                .unwrap_or_else(|| sample(name, r))
        })
        .collect()
}

fn random_state(ir: &LawIr, n: usize, r: &mut Rng) -> Vec<Vec<f64>> {
    ir.states
        .iter()
        .map(|_| (0..n).map(|_| r.uniform(-2e-5, 2e-5)).collect())
        .collect()
}

/// JIT and interpreter agree bit for bit on ≥ 10⁵ random inputs for every stdlib law
/// (issue 4 asks for 1e-12 relative; they evaluate the same graph with the same IEEE
/// operations and host functions, so any difference at all is a code-generation bug), with
/// the parameters read from the block and with them folded in.
#[test]
fn jit_matches_interpreter_on_every_stdlib_law() {
    let laws = stdlib::laws();
    assert!(laws.len() >= 7);
    let mut r = Rng(0x9e37_79b9_7f4a_7c15);
    for sl in laws {
        let law = &sl.law;
        for batch in 0..10 {
            let params = random_params(law, &mut r);
            let generic = lower(law, Params::Block).unwrap();
            let fixed = lower(law, Params::Fixed(&params)).unwrap();
            let compiled = jit::compile(&[&generic, &fixed]).unwrap();
            // Odd: the kernels' two-lane loop and their scalar tail both run.
            let n = 10_001;
            let inputs = random_inputs(&generic, n, &mut r);
            let state0 = random_state(&generic, n, &mut r);
            let pg = Program::new(&generic);
            let pf = Program::new(&fixed);
            let (oi, si) = run_batch(None, &pg, &generic, &inputs, &params, &state0);
            let (oj, sj) = run_batch(
                Some(compiled.kernels[0]),
                &pg,
                &generic,
                &inputs,
                &params,
                &state0,
            );
            let (of, sf) = run_batch(
                Some(compiled.kernels[1]),
                &pf,
                &fixed,
                &inputs,
                &params,
                &state0,
            );
            let (ofi, sfi) = run_batch(None, &pf, &fixed, &inputs, &params, &state0);
            for (c, (name, _)) in generic.outputs.iter().enumerate() {
                for k in 0..n {
                    assert!(
                        same(oi[c][k], oj[c][k]),
                        "{} batch {batch}: {name}[{k}] interp {} jit {}",
                        law.name,
                        oi[c][k],
                        oj[c][k]
                    );
                    assert!(
                        same(ofi[c][k], of[c][k]),
                        "{} specialised: {name}",
                        law.name
                    );
                    // Folding evaluates the same operations at compile time; the power
                    // rewrites change rounding by a few ulp at most.
                    assert!(
                        close(oi[c][k], of[c][k], 1e-12, 1e-300),
                        "{} batch {batch}: {name}[{k}] generic {} specialised {}",
                        law.name,
                        oi[c][k],
                        of[c][k]
                    );
                }
            }
            for s in 0..si.len() {
                for k in 0..n {
                    assert!(same(si[s][k], sj[s][k]), "{} state {s}", law.name);
                    assert!(same(sfi[s][k], sf[s][k]), "{} state {s}", law.name);
                    assert!(close(si[s][k], sf[s][k], 1e-12, 1e-300));
                }
            }
        }
    }
}

/// Runs `steps` consecutive steps of a contact law on the same contacts (the state carried
/// from step to step, inputs redrawn each step) with both a compiled law and a reference
/// kernel; asserts agreement to `rel`.
fn against_reference(name: &str, reference: ContactKernel, rel: f64) {
    let law = &stdlib::find(name).unwrap().law;
    let mut r = Rng(42);
    for _ in 0..10 {
        let params = random_params(law, &mut r);
        let ir = lower(law, Params::Fixed(&params)).unwrap();
        let compiled = jit::compile(&[&ir]).unwrap();
        let prog = Program::new(&ir);
        let n = 2_000;
        let mut sj: Vec<Vec<f64>> = vec![vec![0.0; n]; ir.states.len()];
        let mut sr = sj.clone();
        for _step in 0..5 {
            let inputs = random_inputs(&ir, n, &mut r);
            let (oj, nj) = run_batch(Some(compiled.kernels[0]), &prog, &ir, &inputs, &params, &sj);
            let (or, nr) = run_batch(Some(reference), &prog, &ir, &inputs, &params, &sr);
            // 1e-12 relative, or 1e-13 of the column's largest value: the state is carried
            // over 5 steps and `ξ + v_t dt` or `kn δ + γn δ̇` can nearly cancel, which turns
            // an ulp of difference into a large relative one.
            let scale = |cols: &[Vec<f64>], c: usize| {
                cols[c].iter().fold(0.0f64, |m, x| m.max(x.abs())) * 1e-13
            };
            for c in 0..ir.outputs.len() {
                let floor = scale(&or, c);
                for k in 0..n {
                    assert!(
                        close(oj[c][k], or[c][k], rel, floor),
                        "{name}: {}[{k}] jit {} reference {} (params {params:?})",
                        ir.outputs[c].0,
                        oj[c][k],
                        or[c][k]
                    );
                }
            }
            for s in 0..nj.len() {
                let floor = scale(&nr, s);
                for k in 0..n {
                    assert!(
                        close(nj[s][k], nr[s][k], rel, floor),
                        "{name}: state {s}[{k}] jit {} reference {}",
                        nj[s][k],
                        nr[s][k]
                    );
                }
            }
            sj = nj;
            sr = nr;
        }
    }
}

/// The stdlib Hertz–Mindlin, JIT-compiled, against the runtime's hand-written Rust
/// transcription of LIGGGHTS 3.8 `model hertz tangential history` (`reference.rs`), over
/// 10⁵ contact-steps with the tangential spring carried: 1e-12 relative (the two differ only
/// in rounding: `unit(ξ)·μ|Fn|` against `ξ·μ|Fn|/(St|ξ|)`, constant powers as square roots).
#[test]
fn hertz_mindlin_matches_the_liggghts_reference() {
    against_reference(
        "hertz_mindlin",
        dem_runtime::reference::hertz_mindlin_kernel,
        1e-12,
    );
}

/// The stdlib linear spring–dashpot against the runtime's reference kernel: 1e-12 relative.
#[test]
fn linear_spring_dashpot_matches_the_reference() {
    against_reference(
        "linear_spring_dashpot",
        dem_runtime::reference::linear_spring_dashpot_kernel,
        1e-12,
    );
}

fn law(src: &str) -> CheckedLaw {
    let f = dem_grammar::parse(src).unwrap();
    match f.items.into_iter().next() {
        Some(dem_grammar::ast::Item::Law(l)) => check_law(&l).unwrap(),
        _ => panic!("not a law"),
    }
}

fn live_nodes(ir: &LawIr) -> Vec<Node> {
    ir.live.iter().map(|&i| *ir.graph.node(i)).collect()
}

fn calls(ir: &LawIr, f: Func) -> usize {
    live_nodes(ir)
        .iter()
        .filter(|n| matches!(n, Node::Call1(g, _) | Node::Call2(g, _, _) if *g == f))
        .count()
}

fn count(ir: &LawIr, pred: impl Fn(&Node) -> bool) -> usize {
    live_nodes(ir).iter().filter(|n| pred(n)).count()
}

/// Constant powers become multiplications and square roots; `pow` stays only for an exponent
/// that is not a multiple of 1/4 or not constant.
#[test]
fn constant_powers_are_strength_reduced() {
    let cases: &[(&str, usize, usize, usize)] = &[
        // exponent, sqrt count, pow calls, divisions
        ("2", 0, 0, 0),
        ("1.5", 1, 0, 0),
        ("0.5", 1, 0, 0),
        ("0.25", 2, 0, 0),
        ("0.75", 2, 0, 0),
        ("7", 0, 0, 0),
        ("-2", 0, 0, 1),
        ("-0.5", 1, 0, 1),
        ("0.687", 0, 1, 0),
        ("(1/3)", 0, 1, 0),
    ];
    for &(e, sqrts, pows, divs) in cases {
        let l = law(&format!(
            "law p for drag {{ drag_coefficient = reynolds^{e} }}"
        ));
        let ir = lower(&l, Params::Block).unwrap();
        assert_eq!(count(&ir, |n| matches!(n, Node::Sqrt(_))), sqrts, "x^{e}");
        assert_eq!(calls(&ir, Func::Pow), pows, "x^{e}");
        assert_eq!(count(&ir, |n| matches!(n, Node::Div(..))), divs, "x^{e}");
        // And the value is right: 1e-14 relative against powf (a few ulp of the chain).
        let x: f64 = 3.7;
        let want = x.powf(match e {
            "(1/3)" => 1.0 / 3.0,
            e => e.parse().unwrap(),
        });
        let got = dem_compiler::interp::eval_named(&l, &[], &[("reynolds", x)], None)
            .unwrap()
            .get("drag_coefficient")
            .unwrap();
        assert!(
            (got - want).abs() <= 1e-14 * want.abs(),
            "x^{e}: {got} vs {want}"
        );
    }
    // x^7 by repeated squaring: x², x⁴, then x·x²·x⁴ — four multiplications.
    let l = law("law p for drag { drag_coefficient = reynolds^7 }");
    let ir = lower(&l, Params::Block).unwrap();
    assert_eq!(count(&ir, |n| matches!(n, Node::Mul(..))), 4);
}

/// With the pair's parameters folded in, Hertz–Mindlin evaluates no `ln` or `pow` per contact
/// (β and the damping prefactor are constants), and the only square roots left are those of
/// the contact (a, √(Sn m*), √(St m*), |ξ|).
#[test]
fn specialisation_folds_the_pair_parameters() {
    let l = &stdlib::find("hertz_mindlin").unwrap().law;
    let generic = lower(l, Params::Block).unwrap();
    let fixed = lower(l, Params::Fixed(&[0.5, 0.5])).unwrap();
    assert_eq!(calls(&generic, Func::Ln), 1, "ln(e) once, shared");
    assert_eq!(calls(&fixed, Func::Ln), 0);
    assert_eq!(count(&fixed, |n| matches!(n, Node::Param(_))), 0);
    assert!(fixed.live.len() < generic.live.len());
    assert_eq!(count(&fixed, |n| matches!(n, Node::Sqrt(_))), 4);
    assert!(fixed.graph.stats.folded > 0);
}

/// Identical subexpressions are computed once.
#[test]
fn common_subexpressions_are_shared() {
    let l = law("law c for contact {
            let a = sqrt(reduced_radius * overlap)
            let b = sqrt(overlap * reduced_radius)
            normal_force = young_eff * a * overlap + young_eff * b * overlap
        }");
    let ir = lower(&l, Params::Block).unwrap();
    assert_eq!(count(&ir, |n| matches!(n, Node::Sqrt(_))), 1);
    assert!(ir.graph.stats.shared > 0);
}

/// Outputs a law does not write are not computed, and are absent from the kernel's stores;
/// dead lets cost nothing.
#[test]
fn dead_code_is_eliminated() {
    let l = law("law d for contact {
            let unused = exp(ln(overlap_rate * 1 s/m) * 3.3)
            normal_force = young_eff * overlap * reduced_radius
        }");
    let ir = lower(&l, Params::Block).unwrap();
    assert_eq!(calls(&ir, Func::Exp), 0);
    assert_eq!(calls(&ir, Func::Ln), 0);
    let written: Vec<&str> = ir
        .outputs
        .iter()
        .filter(|(_, id)| id.is_some())
        .map(|(n, _)| n.as_str())
        .collect();
    assert_eq!(written, ["normal_force"]);
}

/// `if` statements become selects that merge every variable assigned in a branch; `else if`
/// chains take the first true condition.
#[test]
fn branches_merge_like_the_source_says() {
    let l = law(
        "law b for drag {
            let cd = 0
            if reynolds < 1 { cd = 1 } else if reynolds < 10 { cd = 2 } else if reynolds < 100 { cd = 3 } else { cd = 4 }
            drag_coefficient = cd + if porosity > 0.5 { 10 } else { 20 }
        }",
    );
    for (re, eps, want) in [
        (0.5, 0.9, 11.0),
        (5.0, 0.9, 12.0),
        (50.0, 0.1, 23.0),
        (500.0, 0.1, 24.0),
        (f64::NAN, 0.9, 14.0),
    ] {
        let e =
            dem_compiler::interp::eval_named(&l, &[], &[("reynolds", re), ("porosity", eps)], None)
                .unwrap();
        assert_eq!(e.get("drag_coefficient"), Some(want), "Re = {re}");
    }
}

/// Division by zero, the square root of a negative number, `ln(0)` and an overflowing power
/// give IEEE results (∞, NaN, −∞, ∞) in both the JIT and the interpreter: defined values the
/// run's monitors can report, never a crash of the process.
#[test]
fn arithmetic_faults_give_defined_values() {
    let l = law(
        "law f for drag {
            drag_force = (porosity / reynolds + 0 * ln(porosity - porosity), sqrt(reynolds), pow(10, 400 * reynolds)) N
        }",
    );
    let ir = lower(&l, Params::Block).unwrap();
    let compiled = jit::compile(&[&ir]).unwrap();
    let prog = Program::new(&ir);
    let cols = columns(&input_ports(ir.kind));
    let mut inputs: Vec<Vec<f64>> = cols.iter().map(|_| vec![1.0]).collect();
    let mut check = |re: f64, want: [f64; 4]| {
        inputs[0] = vec![re];
        let (oj, _) = run_batch(Some(compiled.kernels[0]), &prog, &ir, &inputs, &[], &[]);
        let (oi, _) = run_batch(None, &prog, &ir, &inputs, &[], &[]);
        // Column 0 is drag_coefficient, never written: it stays as the caller passed it.
        assert_eq!(oj[0][0], 0.0);
        for c in 1..4 {
            assert!(same(oj[c][0], oi[c][0]), "Re = {re}, column {c}");
            assert!(
                same(oj[c][0], want[c]),
                "Re = {re}, column {c}: {}",
                oj[c][0]
            );
        }
    };
    let (inf, nan) = (f64::INFINITY, f64::NAN);
    // ln 0 = −∞ and 0·(−∞) = NaN; √−0 = −0; 10^−0 = 1.
    check(-0.0, [0.0, nan, -0.0, 1.0]);
    // 10^800 overflows to +∞.
    check(2.0, [0.0, nan, 2f64.sqrt(), inf]);
    // √−1 = NaN; 10^−400 underflows to 0.
    check(-1.0, [0.0, nan, nan, 0.0]);
    // Division by zero alone: 1/−0 = −∞.
    let l = law("law g for drag { drag_coefficient = porosity / reynolds }");
    let ir = lower(&l, Params::Block).unwrap();
    let compiled = jit::compile(&[&ir]).unwrap();
    let prog = Program::new(&ir);
    let mut inputs: Vec<Vec<f64>> = cols.iter().map(|_| vec![1.0]).collect();
    inputs[0] = vec![-0.0];
    let (oj, _) = run_batch(Some(compiled.kernels[0]), &prog, &ir, &inputs, &[], &[]);
    assert_eq!(oj[0][0], -inf);
}

/// A kernel over zero contacts touches nothing; large batches are handled in one call.
#[test]
fn batch_sizes() {
    let l = &stdlib::find("hertz_mindlin").unwrap().law;
    let ir = lower(l, Params::Fixed(&[0.7, 0.3])).unwrap();
    let compiled = jit::compile(&[&ir]).unwrap();
    let prog = Program::new(&ir);
    let mut r = Rng(7);
    for n in [0usize, 1, 3, 1024, 100_000] {
        let inputs = random_inputs(&ir, n, &mut r);
        let st = vec![vec![0.0; n]; 3];
        let (oj, _) = run_batch(Some(compiled.kernels[0]), &prog, &ir, &inputs, &[], &st);
        let (oi, _) = run_batch(None, &prog, &ir, &inputs, &[], &st);
        assert_eq!(oj, oi);
    }
}

/// An interaction's effective moduli folded in (`Params::Pair`, what `kernels::assemble`
/// builds) give the bits of the same kernel reading them from the `young_eff` and
/// `shear_eff` columns, for every stdlib contact law: the folding evaluates the same
/// operations on the same values.
#[test]
fn folded_moduli_give_the_columns_bits() {
    let mut r = Rng(0x5eed_0fe5);
    let mut laws = 0;
    for sl in stdlib::laws() {
        let law = &sl.law;
        let params = random_params(law, &mut r);
        let fixed = lower(law, Params::Fixed(&params)).unwrap();
        let cols = columns(&input_ports(fixed.kind));
        let at = |name: &str| cols.iter().position(|c| c == name);
        let (Some(ye_c), Some(ge_c)) = (at("young_eff"), at("shear_eff")) else {
            continue;
        };
        laws += 1;
        let moduli = (r.uniform(1e5, 1e10), r.uniform(1e5, 1e10));
        let pair = lower(
            law,
            Params::Pair {
                params: &params,
                moduli,
            },
        )
        .unwrap();
        let compiled = jit::compile(&[&fixed, &pair]).unwrap();
        let n = 4_001;
        let mut inputs = random_inputs(&fixed, n, &mut r);
        inputs[ye_c].fill(moduli.0);
        inputs[ge_c].fill(moduli.1);
        let state0 = random_state(&fixed, n, &mut r);
        let (pf, pp) = (Program::new(&fixed), Program::new(&pair));
        let (of, sf) = run_batch(
            Some(compiled.kernels[0]),
            &pf,
            &fixed,
            &inputs,
            &params,
            &state0,
        );
        let (op, sp) = run_batch(
            Some(compiled.kernels[1]),
            &pp,
            &pair,
            &inputs,
            &params,
            &state0,
        );
        let (oi, si) = run_batch(None, &pp, &pair, &inputs, &params, &state0);
        for (c, (name, _)) in fixed.outputs.iter().enumerate() {
            for k in 0..n {
                assert!(same(of[c][k], op[c][k]), "{} {name}[{k}]", law.name);
                assert!(same(oi[c][k], op[c][k]), "{} interp {name}[{k}]", law.name);
            }
        }
        for s in 0..sf.len() {
            for k in 0..n {
                assert!(same(sf[s][k], sp[s][k]), "{} state {s}", law.name);
                assert!(same(si[s][k], sp[s][k]), "{} interp state {s}", law.name);
            }
        }
    }
    assert!(laws >= 6, "{laws} stdlib laws read the moduli");
}

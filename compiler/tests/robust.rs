//! The checker never panics on bad input and refuses unbounded sizes before allocating:
//! arbitrary bytes, mutated cases, pathological but parseable cases. (The parser's side is in
//! grammar/tests/robust.rs.)

use dem_compiler::{check_source, Checked, Options};
use proptest::prelude::*;

const SETTLE: &str = include_str!("../../cases/settle.dem");

fn check(bytes: &[u8]) -> Checked {
    let c = check_source(bytes, &Options::default());
    for d in &c.diagnostics {
        assert!(
            !d.message.is_empty() && d.code != "E0000",
            "a silent diagnostic escaped: {d:?}"
        );
        let sp = d.span();
        assert!(
            sp.start <= sp.end && sp.end <= bytes.len() + 1,
            "{d:?} points outside the input"
        );
        if let Ok(text) = std::str::from_utf8(bytes) {
            let _ = d.render("x.dem", text, false);
        }
    }
    if c.diagnostics.iter().any(|d| d.is_error()) {
        assert!(c.scene.is_none());
    }
    c
}

fn codes(c: &Checked) -> Vec<&'static str> {
    c.diagnostics.iter().map(|d| d.code).collect()
}

fn settle_with(from: &str, to: &str) -> String {
    assert!(SETTLE.contains(from), "{from}");
    SETTLE.replacen(from, to, 1)
}

#[test]
fn settle_checks() {
    let c = check(SETTLE.as_bytes());
    assert!(c.diagnostics.is_empty(), "{:?}", c.diagnostics);
    assert!(c.scene.is_some());
}

#[test]
fn a_trillion_particles_are_refused_up_front() {
    let c = check(settle_with("param count = 20000", "param count = 1e12").as_bytes());
    assert!(codes(&c).contains(&"E0302"), "{:?}", c.diagnostics);
    // Across groups the total is bounded too, without overflow.
    let two = format!(
        "{SETTLE}\nparticles more {{\n    shape = bead, material = glass\n    random {{ count = 900000000 }}\n}}\nparticles most {{\n    shape = bead, material = glass\n    random {{ count = 900000000 }}\n}}\n"
    );
    let c = check(two.as_bytes());
    assert!(
        codes(&c).contains(&"E0302") || codes(&c).contains(&"E0303"),
        "{:?}",
        c.diagnostics
    );
}

#[test]
fn huge_grids_and_clumps_are_refused() {
    let fluid = "fluid air { density = 1.2 kg/m^3, viscosity = 1.8e-5 Pa*s, cells = (100000, 100000, 100000) }\n";
    let c = check(format!("{SETTLE}{fluid}").as_bytes());
    assert!(codes(&c).contains(&"E0302"), "{:?}", c.diagnostics);
    let c = check(settle_with("run duration", "run 1e30 s").as_bytes());
    assert!(codes(&c).contains(&"E0302"), "{:?}", c.diagnostics);
}

#[test]
fn pathological_values_do_not_panic() {
    for (from, to) in [
        ("param count = 20000", "param count = -1"),
        ("param count = 20000", "param count = 0.5"),
        ("param count = 20000", "param count = 1e308 * 10"),
        ("param count = 20000", "param count = 0 / 0"),
        ("param count = 20000", "param count = 18446744073709551616"),
        ("param dt = 10 us", "param dt = 0 s"),
        ("param dt = 10 us", "param dt = 1e-300 s"),
        ("param dt = 10 us", "param dt = -1 s"),
        ("param dt = 10 us", "param dt = 1 km^999"),
        ("param dt = 10 us", "param dt = 1 m^-9223372036854775808"),
        ("param dt = 10 us", "param dt = (1 m^999999) * (1 m^999999)"),
        ("param dt = 10 us", "param dt = dt"),
        ("spacing = 2.2 mm", "spacing = 1e-300 mm"),
        ("max = (60, 60, 300) mm", "max = (1e308, 1e308, 1e308) m"),
        ("radius = 1 mm", "radius = 1e-320 mm"),
        ("seed = 12345", "seed = 1e300"),
        ("every 10 ms", "every 1e-300 s"),
    ] {
        let src = settle_with(from, to);
        let c = check(src.as_bytes());
        // Either an error, or a scene whose numbers are finite.
        if let Some(scene) = &c.scene {
            assert!(scene.schedule.end_time.is_finite(), "{to}");
        }
    }
}

#[test]
fn deep_but_allowed_expressions_check() {
    let n = dem_grammar::parse::MAX_NESTING - 1;
    let deep = format!("{}1 us{}", "(".repeat(n), ")".repeat(n));
    check(settle_with("param dt = 10 us", &format!("param dt = {deep}")).as_bytes());
    let chain = format!(
        "{}1 us",
        "1 us + ".repeat(dem_compiler::eval::MAX_EVAL_DEPTH - 2)
    );
    let c = check(settle_with("param dt = 10 us", &format!("param dt = {chain}")).as_bytes());
    assert!(
        c.diagnostics.iter().all(|d| !d.is_error()),
        "{:?}",
        c.diagnostics
    );
    // Deeper than evaluation allows but parseable: refused with E0004, without overflow.
    let chain = format!(
        "{}1 us",
        "1 us + ".repeat(dem_grammar::parse::MAX_EXPR_DEPTH - 8)
    );
    let c = check(settle_with("param dt = 10 us", &format!("param dt = {chain}")).as_bytes());
    assert!(codes(&c).contains(&"E0004"), "{:?}", c.diagnostics);
    let law = format!(
        "law deep for contact {{\n    normal_force = {}1 N{}\n}}\n",
        "max(0 N, ".repeat(n - 1),
        ")".repeat(n - 1)
    );
    let c = check(format!("{}{law}", settle_with("law = hertz_mindlin", "law = deep")).as_bytes());
    assert!(
        c.diagnostics.iter().all(|d| !d.is_error()),
        "{:?}",
        c.diagnostics
    );
    let elifs = format!(
        "law deep for contact {{\n    if overlap > 0 m {{ normal_force = 1 N }}{} else {{ normal_force = 0 N }}\n}}\n",
        " else if overlap > 1 m { normal_force = 2 N }".repeat(20_000)
    );
    let c = check(
        format!(
            "{}{elifs}",
            settle_with("law = hertz_mindlin", "law = deep")
        )
        .as_bytes(),
    );
    assert!(
        c.diagnostics.iter().all(|d| !d.is_error()),
        "{:?}",
        c.diagnostics
    );
}

#[test]
fn cyclic_and_self_referencing_parameters() {
    let c = check(settle_with("param dt = 10 us", "param dt = dt * 2").as_bytes());
    assert!(codes(&c).contains(&"E0210"), "{:?}", c.diagnostics);
    let ring = (0..10)
        .map(|i| format!("param p{i} = p{} + 1", (i + 1) % 10))
        .collect::<Vec<_>>()
        .join("\n");
    let c = check(format!("{SETTLE}{ring}\n").as_bytes());
    assert!(codes(&c).contains(&"E0210"), "{:?}", c.diagnostics);
    // A long chain is refused at a bounded depth (once), not by overflowing the stack.
    let chain = (0..100_000)
        .map(|i| format!("param p{i} = p{} + 1", i + 1))
        .collect::<Vec<_>>()
        .join("\n");
    let c = check(format!("{SETTLE}{chain}\nparam p100000 = 1\n").as_bytes());
    assert_eq!(
        codes(&c).iter().filter(|c| **c == "E0004").count(),
        1,
        "{:?}",
        &c.diagnostics[..c.diagnostics.len().min(5)]
    );
    // A chain within the limit evaluates.
    let n = dem_compiler::case::MAX_PARAM_DEPTH - 2;
    let chain = (0..n)
        .map(|i| format!("param p{i} = p{} + 1", i + 1))
        .collect::<Vec<_>>()
        .join("\n");
    let c = check(format!("{SETTLE}{chain}\nparam p{n} = 1\n").as_bytes());
    assert!(
        c.diagnostics.iter().all(|d| !d.is_error()),
        "{:?}",
        c.diagnostics
    );
}

#[test]
fn overrides_never_panic() {
    for (name, value) in [
        ("count", "((((((("),
        ("count", "1e999"),
        ("count", "\"x"),
        ("count", ""),
        ("dt", "dt"),
        ("count", "count + 1"),
        ("", "1"),
    ] {
        let c = check_source(
            SETTLE.as_bytes(),
            &Options {
                overrides: vec![(name.into(), value.into())],
                ..Default::default()
            },
        );
        assert!(c.has_errors(), "--set {name}={value}");
        assert!(c.scene.is_none());
    }
}

// ------------------------------------------------------------------ random input

const TOKENS: &[&str] = &[
    "case",
    "param",
    "material",
    "pair",
    "shape",
    "domain",
    "particles",
    "law",
    "for",
    "contact",
    "drag",
    "schedule",
    "let",
    "state",
    "if",
    "else",
    "dt",
    "run",
    "every",
    "at",
    "glass",
    "bead",
    "count",
    "=",
    "~",
    "(",
    ")",
    "{",
    "}",
    ",",
    ";",
    ":",
    "->",
    "+",
    "-",
    "*",
    "/",
    "^",
    "<",
    "1",
    "0",
    "2.5",
    "1e12",
    "mm",
    "kg/m^3",
    "\"x\"",
    "\n",
    "sphere",
    "lattice",
    "random",
    "radius",
    "normal_force",
    "overlap",
];

#[path = "../../tests/support/fuzz.rs"]
mod fuzz;
use fuzz::{fuzz_cases, fuzz_seed};

proptest! {
    #![proptest_config(ProptestConfig { cases: fuzz_cases(256), rng_seed: fuzz_seed(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        check(&bytes);
    }

    #[test]
    fn token_soup_never_panics(t in prop::collection::vec(prop::sample::select(TOKENS), 0..60)) {
        check(t.join(" ").as_bytes());
    }

    #[test]
    fn mutated_settle_never_panics(edits in prop::collection::vec((any::<usize>(), 0..6usize, prop::sample::select(TOKENS)), 1..5)) {
        let mut b = SETTLE.as_bytes().to_vec();
        for (at, del, tok) in edits {
            let at = at % (b.len() + 1);
            let end = (at + del).min(b.len());
            b.splice(at..end, tok.bytes());
        }
        check(&b);
    }

    #[test]
    fn settle_with_random_numbers(count in 0u64..3_000_000_000_000, mm in -10.0f64..100.0, e in -1.0f64..2.0) {
        let src = settle_with("param count = 20000", &format!("param count = {count}"));
        let src = src.replacen("radius = 1 mm", &format!("radius = {mm} mm"), 1).replacen("restitution = 0.5", &format!("restitution = {e}"), 1);
        check(src.as_bytes());
    }
}

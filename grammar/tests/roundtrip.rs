//! The formatter: idempotent, meaning-preserving (same syntax tree), and keeps every comment;
//! on every case and stdlib file and on generated cases.

use dem_grammar::ast::File;
use dem_grammar::{format, parse};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

/// Every `.dem` file under `dir`, recursively.
fn dem_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let p = e.unwrap().path();
        if p.is_dir() {
            dem_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "dem") {
            out.push(p);
        }
    }
}

fn repo_files() -> Vec<(String, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut paths = vec![];
    dem_files(&root.join("cases"), &mut paths);
    dem_files(&root.join("stdlib"), &mut paths);
    paths.sort();
    assert!(
        paths.len() >= 8,
        "cases/ and stdlib/ hold at least 8 files: {paths:?}"
    );
    paths
        .into_iter()
        .map(|p| {
            (
                p.display().to_string(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect()
}

fn parsed(name: &str, src: &str) -> File {
    parse(src).unwrap_or_else(|d| panic!("{}", d.render(name, src, false)))
}

fn comment_texts(f: &File) -> Vec<String> {
    f.comments.iter().map(|c| c.text.clone()).collect()
}

/// Formats `src` and checks: the output parses to the same tree with the same comments, and
/// formatting it again changes nothing. Returns the output.
fn assert_round_trip(name: &str, src: &str) -> String {
    let before = parsed(name, src);
    let out = format(src).unwrap_or_else(|d| panic!("{}", d.render(name, src, false)));
    let after = parse(&out).unwrap_or_else(|d| {
        panic!(
            "formatted {name} does not parse:\n{}\n{out}",
            d.render(name, &out, false)
        )
    });
    assert_eq!(
        before.items, after.items,
        "formatting {name} changed its meaning:\n--- input\n{src}\n--- output\n{out}"
    );
    assert_eq!(
        comment_texts(&before),
        comment_texts(&after),
        "formatting {name} lost or reordered comments:\n{out}"
    );
    let again = format(&out).unwrap();
    assert_eq!(
        out, again,
        "formatting {name} is not idempotent:\n--- once\n{out}\n--- twice\n{again}"
    );
    out
}

#[test]
fn repository_files_round_trip() {
    for (name, src) in repo_files() {
        assert_round_trip(&name, &src);
    }
}

#[test]
fn repository_files_are_formatted() {
    // `dem fmt --check` holds for the shipped files.
    for (name, src) in repo_files() {
        assert_eq!(
            format(&src).unwrap(),
            src,
            "{name} is not in canonical form"
        );
    }
}

#[test]
fn canonical_layout() {
    let src = "case   t\nmaterial glass{density=2500 kg/m^3,young=5 MPa}\nparam x = (1+2)*3 mm\nlaw l for contact {normal_force=-x^2*1 N}\n";
    let out = assert_round_trip("layout", src);
    assert_eq!(
        out,
        "case t\nmaterial glass { density = 2500 kg/m^3, young = 5 MPa }\nparam x = (1 + 2) * 3 mm\nlaw l for contact {\n    normal_force = -x^2 * 1 N\n}\n"
    );
}

// ------------------------------------------------------------------ comments

/// Formats and checks that every comment of the input is in the output, in order.
fn assert_comments_kept(name: &str, src: &str) -> String {
    let out = assert_round_trip(name, src);
    let mut from = 0;
    for c in comment_texts(&parsed(name, src)) {
        match out[from..].find(&c) {
            Some(i) => from += i + c.len(),
            None => panic!("comment {c:?} lost or moved out of order:\n{out}"),
        }
    }
    out
}

#[test]
fn trailing_and_own_line_comments() {
    let out = assert_comments_kept(
        "trailing",
        "// head\ncase t // the name\n\n// before a param\nparam count = 100 // overridable\nparam dt = 10 us\n// at the end\n",
    );
    assert!(out.contains("param count = 100 // overridable\n"), "{out}");
    assert!(out.starts_with("// head\ncase t // the name\n"), "{out}");
}

#[test]
fn comment_in_the_middle_of_an_expression() {
    let out = assert_comments_kept(
        "mid",
        "param x = 1 mm + /* half */ 2 mm\nparam y = (1, // x\n 2, 3) m\n",
    );
    assert!(out.contains("/* half */"), "{out}");
    let out = assert_comments_kept(
        "mid-law",
        "law l for contact {\n    normal_force = 1 N * // scale\n        overlap / 1 m\n}\n",
    );
    assert!(out.contains("// scale"), "{out}");
}

#[test]
fn block_comments() {
    assert_comments_kept("block", "/* a block\n   over lines */\ncase t\nmaterial glass { /* inside */ density = 2500 kg/m^3 }\n");
    assert_comments_kept(
        "block-law",
        "law l /* name */ for contact { /* first */ normal_force = 1 N /* last */ }\n",
    );
}

#[test]
fn comments_before_a_closing_brace() {
    let out = assert_comments_kept(
        "closing",
        "particles beads {\n    shape = bead\n    lattice { count = 10 }\n    // last word\n}\nlaw l for contact {\n    normal_force = 1 N\n    // end of law\n}\nschedule {\n    run 1 s\n    // end of schedule\n}\n",
    );
    assert!(out.contains("    // last word\n}"), "{out}");
    assert!(out.contains("    // end of law\n}"), "{out}");
    assert!(out.contains("    // end of schedule\n}"), "{out}");
}

#[test]
fn comments_in_if_statements_and_empty_bodies() {
    assert_comments_kept(
        "if",
        "law l for contact {\n    if overlap > 0 m { // positive\n        normal_force = 1 N\n    } else {\n        // nothing\n        normal_force = 0 N\n    }\n}\n",
    );
    assert_comments_kept(
        "empty",
        "material glass {\n    // to do\n}\nlaw l for contact {\n    // empty\n}\n",
    );
    assert_comments_kept("cond", "law l for contact {\n    if overlap /* depth */ > 0 m { normal_force = 1 N } else { normal_force = 0 N }\n}\n");
}

#[test]
fn comments_in_the_schedule() {
    assert_comments_kept(
        "schedule",
        "schedule {\n    // step\n    dt = 10 us\n    run 1 s // long\n    every 1 ms: /* often */ record time -> \"t.csv\"\n}\n",
    );
}

#[test]
fn empty_and_comment_only_files() {
    assert_eq!(format("").unwrap(), "");
    assert_eq!(format("\n\n  \n").unwrap(), "");
    assert_comments_kept("only", "// just a comment\n");
    assert_comments_kept("only-block", "/* x */");
}

// ------------------------------------------------------------------ generated cases

const NAMES: &[&str] = &["a", "b", "glass", "count", "rho_p", "v1", "k"];
const UNITS: &[&str] = &[
    "m", "mm", "kg/m^3", "m/s^2", "N/m", "Pa*s", "us", "m^(1/2)", "µm", "m^-1", "MPa",
];
const NUMBERS: &[&str] = &["0", "1", "2.5", "1e4", ".5", "3.", "1.8e-5", "10"];
const BINOPS: &[&str] = &[
    "+", "-", "*", "/", "^", "<", "<=", ">", ">=", "==", "!=", "&&", "||",
];
const FUNCS: &[&str] = &["sqrt", "max", "min", "ln", "norm"];

fn name() -> impl Strategy<Value = String> {
    prop::sample::select(NAMES).prop_map(String::from)
}

fn unit() -> impl Strategy<Value = String> {
    prop::sample::select(UNITS).prop_map(String::from)
}

fn leaf() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (prop::sample::select(NUMBERS), prop::option::of(unit())).prop_map(|(n, u)| match u {
            Some(u) => format!("{n} {u}"),
            None => n.to_string(),
        }),
        3 => name(),
        1 => prop::sample::select(&["\"out\"", "\"a \\\"b\\\"\"", "\"tab\\t\""][..]).prop_map(String::from),
    ]
}

/// Expression text, with or without redundant parentheses: the parser decides the tree.
fn expr() -> impl Strategy<Value = String> {
    leaf().prop_recursive(4, 48, 3, |e| {
        prop_oneof![
            (e.clone(), prop::sample::select(BINOPS), e.clone())
                .prop_map(|(a, op, b)| format!("{a} {op} {b}")),
            (e.clone(), prop::sample::select(BINOPS), e.clone())
                .prop_map(|(a, op, b)| format!("({a}) {op} ({b})")),
            e.clone().prop_map(|a| format!("-{a}")),
            e.clone().prop_map(|a| format!("!({a})")),
            (e.clone(), prop::option::of(unit())).prop_map(|(a, u)| format!(
                "({a}) {}",
                u.unwrap_or_default()
            )
            .trim_end()
            .to_string()),
            (e.clone(), e.clone(), e.clone(), prop::option::of(unit())).prop_map(|(a, b, c, u)| {
                format!("({a}, {b}, {c}) {}", u.unwrap_or_default())
                    .trim_end()
                    .to_string()
            }),
            (
                prop::sample::select(FUNCS),
                prop::collection::vec(e.clone(), 1..3)
            )
                .prop_map(|(f, args)| format!("{f}({})", args.join(", "))),
            (name(), prop::sample::select(&["x", "y", "z"][..]))
                .prop_map(|(n, m)| format!("{n}.{m}")),
            (e.clone(), prop::sample::select(&["x", "y", "z"][..]))
                .prop_map(|(a, m)| format!("({a}).{m}")),
            (e.clone(), e.clone(), e.clone())
                .prop_map(|(c, a, b)| format!("if {c} {{ {a} }} else {{ {b} }}")),
            (e.clone(), e.clone(), e.clone(), e.clone(), e).prop_map(|(c, a, d, b, o)| format!(
                "if {c} {{ {a} }} else if {d} {{ {b} }} else {{ {o} }}"
            )),
        ]
    })
}

fn sep() -> impl Strategy<Value = &'static str> {
    prop::sample::select(&[", ", "\n", "; ", ",\n"][..])
}

fn field() -> impl Strategy<Value = String> {
    (name(), expr()).prop_map(|(k, v)| format!("{k} = {v}"))
}

/// A body entry: a field, a list, a constructor or a nested block.
fn entry() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => field(),
        1 => (name(), prop::collection::vec(expr(), 0..3)).prop_map(|(k, v)| format!("{k} = [{}]", v.join(", "))),
        1 => (name(), name(), prop::collection::vec(field(), 0..3)).prop_map(|(k, c, fs)| format!("{k} = {c} {{ {} }}", fs.join(", "))),
        1 => (name(), prop::option::of(name()), prop::collection::vec(field(), 0..3))
            .prop_map(|(k, n, fs)| format!("{k} {}{{\n{}\n}}", n.map(|n| n + " ").unwrap_or_default(), fs.join("\n"))),
    ]
}

fn body() -> impl Strategy<Value = String> {
    (prop::collection::vec((entry(), sep()), 0..4)).prop_map(|es| {
        let mut s = String::from("{ ");
        for (e, sep) in es {
            s.push_str(&e);
            s.push_str(sep);
        }
        s.push('}');
        s
    })
}

fn ty() -> impl Strategy<Value = String> {
    prop::sample::select(
        &[
            "m", "N/m", "1", "Vec3 m", "Vec3", "1/s", "kg*m^2", "m^(1/2)",
        ][..],
    )
    .prop_map(String::from)
}

fn stmt() -> impl Strategy<Value = String> {
    let simple = prop_oneof![
        (name(), prop::option::of(ty()), expr()).prop_map(|(n, t, e)| match t {
            Some(t) => format!("let {n}: {t} = {e}"),
            None => format!("let {n} = {e}"),
        }),
        (name(), ty(), expr()).prop_map(|(n, t, e)| format!("state {n}: {t} = {e}")),
        (name(), expr()).prop_map(|(n, e)| format!("{n} = {e}")),
    ];
    simple.prop_recursive(2, 12, 3, |s| {
        (
            expr(),
            prop::collection::vec(s.clone(), 0..3),
            prop::option::of((expr(), prop::collection::vec(s.clone(), 0..2))),
            prop::option::of(prop::collection::vec(s, 0..2)),
        )
            .prop_map(|(c, body, elif, other)| {
                let mut out = format!("if {c} {{ {} }}", body.join("; "));
                if let Some((c2, b2)) = elif {
                    out.push_str(&format!(" else if {c2} {{\n{}\n}}", b2.join("\n")));
                }
                if let Some(o) = other {
                    out.push_str(&format!(" else {{ {} }}", o.join("; ")));
                }
                out
            })
    })
}

fn law() -> impl Strategy<Value = String> {
    let param = (name(), prop::option::of(ty()), prop::option::of(expr())).prop_map(|(n, t, d)| {
        let mut s = n;
        if let Some(t) = t {
            s.push_str(&format!(": {t}"));
        }
        if let Some(d) = d {
            s.push_str(&format!(" = {d}"));
        }
        s
    });
    (
        name(),
        prop::option::of(prop::collection::vec(param, 0..3)),
        prop::sample::select(&["contact", "drag", "lift"][..]),
        prop::collection::vec(stmt(), 0..5),
    )
        .prop_map(|(n, ps, kind, stmts)| {
            let ps = ps
                .map(|p| format!("({})", p.join(", ")))
                .unwrap_or_default();
            format!("law {n}{ps} for {kind} {{\n{}\n}}", stmts.join("\n"))
        })
}

fn action() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("write vtk \"frames\"".to_string()),
        (prop::collection::vec(name(), 1..3), any::<bool>()).prop_map(|(q, arrow)| format!(
            "record {}{}\"s.csv\"",
            q.join(", "),
            if arrow { " -> " } else { " " }
        )),
        Just("checkpoint \"ck\"".to_string()),
        name().prop_map(|w| format!("remove {w}")),
    ]
}

fn schedule() -> impl Strategy<Value = String> {
    let st = prop_oneof![
        expr().prop_map(|e| format!("dt = {e}")),
        expr().prop_map(|e| format!("run {e}")),
        (
            prop::sample::select(&["at", "every"][..]),
            expr(),
            prop::collection::vec(action(), 1..3)
        )
            .prop_map(|(w, t, a)| format!("{w} {t}: {}", a.join(", "))),
    ];
    prop::collection::vec(st, 0..4).prop_map(|s| format!("schedule {{\n{}\n}}", s.join("\n")))
}

fn item() -> impl Strategy<Value = String> {
    prop_oneof![
        name().prop_map(|n| format!("case {n}")),
        (name(), expr()).prop_map(|(n, e)| format!("param {n} = {e}")),
        expr().prop_map(|e| format!("gravity = {e}")),
        (name(), body()).prop_map(|(n, b)| format!("material {n} {b}")),
        (name(), name(), body()).prop_map(|(a, b, body)| format!("pair {a} ~ {b} {body}")),
        (name(), name(), body()).prop_map(|(n, k, b)| format!("shape {n} = {k} {b}")),
        (name(), body()).prop_map(|(n, b)| format!("particles {n} {b}")),
        law(),
        schedule(),
    ]
}

fn case() -> impl Strategy<Value = String> {
    prop::collection::vec(item(), 0..6).prop_map(|items| items.join("\n") + "\n")
}

#[path = "../../tests/support/fuzz.rs"]
mod fuzz;
use fuzz::{fuzz_cases, fuzz_seed};

proptest! {
    #![proptest_config(ProptestConfig { cases: fuzz_cases(384), rng_seed: fuzz_seed(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn generated_expressions_round_trip(e in expr()) {
        let src = format!("param p = {e}\n");
        assert_round_trip("expr", &src);
    }

    #[test]
    fn generated_cases_round_trip(src in case()) {
        assert_round_trip("generated", &src);
    }
}

#[test]
fn separators_that_carry_meaning_are_kept() {
    // Without the `;`, `g` would take `gravity` as its name, and `write` would take `run`.
    let out = assert_round_trip(
        "semi",
        "case t\ng; gravity = (0, 0, -9.81) m/s^2\nbare; schedule { every 1 ms: write; run 1 s }\n",
    );
    assert!(out.contains("g;\n"), "{out}");
    assert!(out.contains("write;\n"), "{out}");
}

#[test]
fn power_of_a_quantity_keeps_its_meaning() {
    // `2 mm ^ 2` is (2 mm)², not 2 mm²: the formatter must not glue the `^` to the unit.
    let out = assert_round_trip(
        "pow",
        "param x = 2 mm ^ 2\nparam y = (1, 2, 3) m ^ 2\nparam z = 2 mm^2\n",
    );
    assert!(
        out.contains("param x = 2 mm ^ 2\n") && out.contains("param z = 2 mm^2\n"),
        "{out}"
    );
}

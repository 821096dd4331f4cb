//! Bad input never panics, hangs or exhausts the stack: arbitrary bytes, mutated cases, and
//! pathological nesting, on the default 2 MB stack of a test thread. (The checker's side of
//! this is in compiler/tests/robust.rs.)

use dem_grammar::parse::{MAX_EXPR_DEPTH, MAX_NESTING, MAX_SOURCE_BYTES};
use dem_grammar::{format, parse, parse_bytes, parse_expr, Diagnostic};
use proptest::prelude::*;

const SETTLE: &str = include_str!("../../cases/settle.dem");

/// Parses and, when that succeeds, formats; any diagnostic must point inside the input.
fn exercise(bytes: &[u8]) -> Result<(), Diagnostic> {
    let r = parse_bytes(bytes);
    match &r {
        Err(d) => {
            assert!(
                d.code.starts_with("E000"),
                "a parse error has an E000x code: {d:?}"
            );
            assert!(!d.message.is_empty());
            let sp = d.span();
            assert!(
                sp.start <= sp.end && sp.end <= bytes.len() + 1,
                "span {sp:?} outside the input of {} bytes",
                bytes.len()
            );
            if let Ok(text) = std::str::from_utf8(bytes) {
                // Rendering must not panic either.
                let _ = d.render("x.dem", text, false);
                let _ = d.to_json("x.dem", text);
            }
        }
        Ok(_) => {
            let text = std::str::from_utf8(bytes).unwrap();
            let _ = format(text).expect("what parses, formats");
        }
    }
    r.map(|_| ())
}

fn err(src: &str) -> Diagnostic {
    exercise(src.as_bytes()).expect_err("should not parse")
}

fn law_with(expr: &str) -> String {
    format!("law l for contact {{\n    normal_force = {expr}\n}}\n")
}

// ------------------------------------------------------------------ limits

#[test]
fn bracket_nesting() {
    // 100 000 levels: rejected by the linear pre-scan, before the recursive parser.
    let deep = format!("param x = {}1{}", "(".repeat(100_000), ")".repeat(100_000));
    let d = err(&deep);
    assert_eq!(d.code, "E0004");
    assert_eq!(d.span().start, "param x = ".len() + MAX_NESTING);
    for open in ["[", "{"] {
        let d = err(&open.repeat(100_000));
        assert_eq!(d.code, "E0004");
    }
    // At the limit everything works, on a 2 MB stack: parentheses, lists, blocks, ifs.
    let n = MAX_NESTING;
    exercise(format!("param x = {}1{}", "(".repeat(n), ")".repeat(n)).as_bytes()).unwrap();
    exercise(format!("param x = {}1{}", "[".repeat(n), "]".repeat(n)).as_bytes()).unwrap();
    exercise(format!("a {}{}", "b {".repeat(n), "}".repeat(n)).as_bytes()).unwrap();
    exercise(
        law_with(&format!(
            "{}1 N{}",
            "sqrt((".repeat((n - 1) / 2),
            "))".repeat((n - 1) / 2)
        ))
        .as_bytes(),
    )
    .unwrap();
    let ifs = format!(
        "law l for contact {{\n{}normal_force = 1 N{}\n}}",
        "if overlap > 0 m {\n".repeat(n - 1),
        "\n}".repeat(n - 1)
    );
    exercise(ifs.as_bytes()).unwrap();
    exercise(
        law_with(&format!(
            "{}1 N{}",
            "if a { ".repeat(n - 1),
            " } else { 0 N }".repeat(n - 1)
        ))
        .as_bytes(),
    )
    .unwrap();
    assert_eq!(
        err(&format!(
            "param x = {}1{}",
            "(".repeat(n + 1),
            ")".repeat(n + 1)
        ))
        .code,
        "E0004"
    );
}

#[test]
fn long_prefix_chains() {
    let d = err(&format!("param x = {}1", "-".repeat(100_000)));
    assert_eq!(d.code, "E0004");
    assert_eq!(
        err(&format!("param x = {}true", "!".repeat(100_000))).code,
        "E0004"
    );
    // Well within the limit: fine.
    exercise(format!("param x = {}1", "-".repeat(MAX_EXPR_DEPTH / 2)).as_bytes()).unwrap();
}

#[test]
fn long_operator_chains() {
    let d = err(&format!("param x = {}1", "1+".repeat(100_000)));
    assert_eq!(d.code, "E0004");
    let d = err(&format!("param x = {}x", "x^".repeat(100_000)));
    assert_eq!(d.code, "E0004");
    let d = err(&format!("param x = {}x", "x - -".repeat(50_000)));
    assert_eq!(d.code, "E0004");
    exercise(format!("param x = {}1", "1 + ".repeat(MAX_EXPR_DEPTH / 2)).as_bytes()).unwrap();
    exercise(format!("param x = {}2", "2^".repeat(MAX_EXPR_DEPTH / 2)).as_bytes()).unwrap();
}

#[test]
fn long_member_chains() {
    let d = err(&format!("param x = v{}", ".x".repeat(100_000)));
    assert_eq!(d.code, "E0004");
}

#[test]
fn depth_is_per_expression_not_per_file() {
    // Many shallow expressions are no deeper than one.
    let many = (0..2 * MAX_EXPR_DEPTH)
        .map(|i| format!("param p{i} = v.x + (1 + 2) * -3"))
        .collect::<Vec<_>>()
        .join("\n");
    exercise(many.as_bytes()).unwrap();
    let stmts = (0..2 * MAX_EXPR_DEPTH)
        .map(|i| format!("    let a{i} = normal.x * -overlap"))
        .collect::<Vec<_>>()
        .join("\n");
    exercise(format!("law l for contact {{\n{stmts}\n    normal_force = 1 N\n}}\n").as_bytes())
        .unwrap();
    let ifs = (0..2 * MAX_EXPR_DEPTH)
        .map(|_| "    if overlap > 0 m { normal_force = 1 N }")
        .collect::<Vec<_>>()
        .join("\n");
    exercise(format!("law l for contact {{\n{ifs}\n}}\n").as_bytes()).unwrap();
}

#[test]
fn long_else_if_chains() {
    let n = 50_000;
    let stmt = format!("law l for contact {{\n    if overlap > 0 m {{ normal_force = 1 N }}{} else {{ normal_force = 0 N }}\n}}\n", " else if overlap > 1 m { normal_force = 2 N }".repeat(n));
    let file = parse(&stmt).expect("a long else-if chain is fine");
    assert_eq!(file.items.len(), 1);
    let expr = law_with(&format!(
        "if overlap > 0 m {{ 1 N }}{} else {{ 0 N }}",
        " else if overlap > 1 m { 2 N }".repeat(n)
    ));
    parse(&expr).expect("a long else-if expression is fine");
}

#[test]
fn huge_file_is_refused_cheaply() {
    let mut big = Vec::with_capacity(50 << 20);
    while big.len() < 50 << 20 {
        big.extend_from_slice(SETTLE.as_bytes());
    }
    let d = parse_bytes(&big).unwrap_err();
    assert_eq!(d.code, "E0003");
    assert!(
        d.message
            .contains(&format!("at most {MAX_SOURCE_BYTES} bytes")),
        "{d:?}"
    );
    // The text entry point refuses it too.
    let text = std::str::from_utf8(&big).unwrap();
    assert_eq!(parse(text).unwrap_err().code, "E0003");
    assert_eq!(format(text).unwrap_err().code, "E0003");
}

#[test]
fn empty_and_blank_files() {
    for src in ["", " ", "\n\n\n", "\u{FEFF}", "// only a comment", "/* */"] {
        let f = parse(src).unwrap_or_else(|d| panic!("{src:?}: {d}"));
        assert!(f.items.is_empty(), "{src:?}");
    }
}

#[test]
fn not_utf8_and_nul_bytes() {
    let mut bytes = SETTLE.as_bytes().to_vec();
    bytes.insert(100, 0xc3);
    bytes.insert(101, 0x28);
    let d = exercise(&bytes).unwrap_err();
    assert_eq!((d.code, d.span().start), ("E0002", 100));
    let d = exercise(&[0xff, 0xfe, 0x00, 0x00]).unwrap_err();
    assert_eq!(d.code, "E0002");
    let d = err("case t\nparam x = 1\0\n");
    assert_eq!((d.code, d.span().start), ("E0002", 18));
    assert!(d.message.contains("NUL"));
}

#[test]
fn unterminated_strings_and_comments() {
    let d = err("schedule { every 1 ms: write vtk \"out\n}");
    assert_eq!(
        (d.code, d.message.as_str()),
        ("E0001", "unterminated string")
    );
    let d = err("case t \"abc");
    assert_eq!(d.message, "unterminated string");
    let d = err("case t\n/* no end\n");
    assert_eq!(
        (d.code, d.message.as_str()),
        ("E0001", "unterminated block comment")
    );
    assert_eq!(d.span().start, 7);
    // An escaped quote does not end the string; a trailing backslash does not run off the end.
    assert_eq!(err("param s = \"a\\\"").message, "unterminated string");
    assert_eq!(err("param s = \"a\\").message, "unterminated string");
}

#[test]
fn huge_numbers() {
    let d = err("param x = 1e999");
    assert_eq!(
        (d.code, d.message.as_str()),
        ("E0005", "number `1e999` is out of range")
    );
    let d = err(&format!("param x = {}", "9".repeat(400)));
    assert_eq!(d.code, "E0005");
    // Tiny numbers underflow to zero quietly, which is what f64 does.
    parse("param x = 1e-999").unwrap();
    assert_eq!(parse_expr("1e999 m").unwrap_err().code, "E0005");
}

#[test]
fn override_expressions() {
    assert_eq!(parse_expr(&"(".repeat(100_000)).unwrap_err().code, "E0004");
    assert_eq!(parse_expr("5 +").unwrap_err().code, "E0001");
    assert_eq!(parse_expr("5 6").unwrap_err().code, "E0001");
    assert_eq!(parse_expr("\"x").unwrap_err().code, "E0001");
    parse_expr("  5000  ").unwrap();
    parse_expr("(1, 2, 3) mm").unwrap();
}

// ------------------------------------------------------------------ random input

/// Tokens of the language, for inputs that get further into the parser than random bytes.
const TOKENS: &[&str] = &[
    "case", "param", "law", "for", "contact", "drag", "schedule", "let", "state", "if", "else",
    "dt", "run", "every", "at", "x", "glass", "=", "==", "~", "(", ")", "{", "}", "[", "]", ",",
    ";", ":", ".", "->", "+", "-", "*", "/", "^", "<", ">=", "&&", "!", "1", "2.5", "1e4", "1e999",
    "mm", "kg/m^3", "m^(1/2)", "µm", "\"s\"", "\"", "//c", "/*", "*/", "\n", " ", "Vec3", "°",
];

fn token_soup() -> impl Strategy<Value = String> {
    prop::collection::vec(prop::sample::select(TOKENS), 0..60).prop_map(|t| t.join(" "))
}

/// A mutation of a source: delete, insert or replace a byte range or a token.
#[derive(Debug, Clone)]
enum Edit {
    Delete(usize, usize),
    Insert(usize, &'static str),
    Replace(usize, usize, &'static str),
    Byte(usize, u8),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let edit = prop_oneof![
        (any::<usize>(), 1..12usize).prop_map(|(a, n)| Edit::Delete(a, n)),
        (any::<usize>(), prop::sample::select(TOKENS)).prop_map(|(a, t)| Edit::Insert(a, t)),
        (any::<usize>(), 1..8usize, prop::sample::select(TOKENS))
            .prop_map(|(a, n, t)| Edit::Replace(a, n, t)),
        (any::<usize>(), any::<u8>()).prop_map(|(a, b)| Edit::Byte(a, b)),
    ];
    prop::collection::vec(edit, 1..6)
}

/// Applies edits to `src` (positions taken modulo its length).
fn mutate(src: &str, edits: &[Edit]) -> Vec<u8> {
    let mut b = src.as_bytes().to_vec();
    for e in edits {
        let len = b.len().max(1);
        match *e {
            Edit::Delete(a, n) => {
                let a = a % len;
                let end = (a + n).min(b.len());
                if a < end {
                    b.drain(a..end);
                }
            }
            Edit::Insert(a, t) => {
                let a = (a % (b.len() + 1)).min(b.len());
                b.splice(a..a, t.bytes());
            }
            Edit::Replace(a, n, t) => {
                let a = (a % len).min(b.len());
                let end = (a + n).min(b.len());
                b.splice(a..end, t.bytes());
            }
            Edit::Byte(a, v) => {
                if !b.is_empty() {
                    let a = a % b.len();
                    b[a] = v;
                }
            }
        }
    }
    b
}

#[path = "../../tests/support/fuzz.rs"]
mod fuzz;
use fuzz::{fuzz_cases, fuzz_seed};

proptest! {
    #![proptest_config(ProptestConfig { cases: fuzz_cases(512), rng_seed: fuzz_seed(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let _ = exercise(&bytes);
    }

    #[test]
    fn arbitrary_text_never_panics(s in "\\PC{0,200}") {
        let _ = exercise(s.as_bytes());
        let _ = parse_expr(&s);
    }

    #[test]
    fn token_soup_never_panics(s in token_soup()) {
        let _ = exercise(s.as_bytes());
        let _ = parse_expr(&s);
    }

    #[test]
    fn mutated_settle_never_panics(e in edits()) {
        let bytes = mutate(SETTLE, &e);
        if exercise(&bytes).is_ok() {
            // What still parses still round-trips through the formatter.
            let text = std::str::from_utf8(&bytes).unwrap();
            let out = format(text).unwrap();
            prop_assert_eq!(parse(&out).unwrap().items, parse(text).unwrap().items);
        }
    }
}

/// A number ending in a point with its unit attached (`10.s`, found by the fuzz test) keeps
/// the unit attached when formatted: `10. s` would read back as a member access.
#[test]
fn trailing_point_number_with_unit_round_trips() {
    let src = "case c\nparam dt = 10.s\n";
    let out = format(src).unwrap();
    assert_eq!(
        parse(&out).unwrap().items,
        parse(src).unwrap().items,
        "{out}"
    );
}

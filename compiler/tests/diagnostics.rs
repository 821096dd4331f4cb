//! One test per diagnostic code: each feeds a small case (a valid base case, mutated) through
//! `check_source` and checks the code, the message, the primary span and, where it matters,
//! the help line.

use dem_compiler::{check_source, Checked, Options};
use dem_grammar::Diagnostic;
use std::path::PathBuf;

/// A small valid case; the tests mutate it.
const BASE: &str = r#"case t
param count = 100
param dt = 10 us
gravity = (0, 0, -9.81) m/s^2
material glass { density = 2500 kg/m^3, young = 5 MPa, poisson = 0.3 }
pair glass ~ glass { law = hertz_mindlin, restitution = 0.5, friction = 0.5 }
shape bead = sphere { radius = 1 mm }
domain box { min = (0, 0, 0) mm, max = (60, 60, 300) mm, walls = glass }
particles beads {
    shape = bead, material = glass
    lattice { spacing = 2.2 mm, margin = 1.1 mm, count = count }
}
schedule {
    dt = dt
    run 0.1 s
    every 10 ms: write vtk "out"
}
"#;

/// `src` with `from` (which must occur exactly once) replaced by `to`.
fn replace(src: &str, from: &str, to: &str) -> String {
    assert_eq!(
        src.matches(from).count(),
        1,
        "`{from}` must occur exactly once in:\n{src}"
    );
    src.replacen(from, to, 1)
}

/// The base case with one replacement.
fn base_with(from: &str, to: &str) -> String {
    replace(BASE, from, to)
}

/// The base case with more declarations appended.
fn base_plus(extra: &str) -> String {
    format!("{BASE}{extra}\n")
}

fn check_with(src: &str, opts: &Options) -> Checked {
    check_source(src.as_bytes(), opts)
}

fn check(src: &str) -> Checked {
    check_with(src, &Options::default())
}

fn listing(src: &str, c: &Checked) -> String {
    let mut s = String::new();
    for d in &c.diagnostics {
        let sp = d.span();
        s.push_str(&format!(
            "  {} {:?} at {:?} help={:?}\n",
            d.code,
            d.message,
            src.get(sp.start..sp.end),
            d.help
        ));
    }
    for (t, d) in &c.override_diagnostics {
        s.push_str(&format!("  --set {t}: {} {:?}\n", d.code, d.message));
    }
    s
}

/// The text the diagnostic's primary span covers.
fn slice<'a>(src: &'a str, d: &Diagnostic) -> &'a str {
    let sp = d.span();
    src.get(sp.start..sp.end)
        .unwrap_or_else(|| panic!("span {sp:?} of {} is not within the source", d.code))
}

/// The one diagnostic with `code`; checks its message (substring) and the text it points at.
fn expect_in(src: &str, c: &Checked, code: &str, message: &str, at: &str) -> Diagnostic {
    let found: Vec<&Diagnostic> = c.diagnostics.iter().filter(|d| d.code == code).collect();
    assert!(
        !found.is_empty(),
        "expected {code} for:\n{src}\ngot:\n{}",
        listing(src, c)
    );
    let d = found
        .iter()
        .find(|d| d.message.contains(message))
        .unwrap_or_else(|| {
            panic!(
                "no {code} whose message contains {message:?}; got:\n{}",
                listing(src, c)
            )
        });
    assert_eq!(
        slice(src, d),
        at,
        "{code} points at the wrong text; got:\n{}",
        listing(src, c)
    );
    assert!(
        c.scene.is_none() || !d.is_error(),
        "a case with an error has no scene"
    );
    (*d).clone()
}

/// Checks `src` and expects the diagnostic.
fn expect(src: &str, code: &str, message: &str, at: &str) -> Diagnostic {
    let c = check(src);
    expect_in(src, &c, code, message, at)
}

/// The text of the `schedule { … }` item of `src`.
fn schedule_text(src: &str) -> &str {
    let start = src.find("schedule {").expect("a schedule");
    let end = start + src[start..].find("\n}").expect("end of the schedule") + 2;
    &src[start..end]
}

fn help(d: &Diagnostic) -> &str {
    d.help.as_deref().unwrap_or("")
}

/// A law appended to the base case and used by its pair.
fn with_contact_law(law: &str) -> String {
    let src = base_with("law = hertz_mindlin", "law = mine");
    format!("{src}{law}\n")
}

/// A fresh empty temporary folder.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-diag-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

// ------------------------------------------------------------------ the base itself

#[test]
fn base_case_is_clean() {
    let c = check(BASE);
    assert!(c.diagnostics.is_empty(), "{}", listing(BASE, &c));
    assert!(c.scene.is_some());
}

#[test]
fn no_diagnostic_is_silent() {
    // E0000 marks an error already reported elsewhere; it must never reach the user.
    for src in [
        base_with("param count = 100", "param count = 1 mmm"),
        base_with("count = count", "count = nope"),
    ] {
        let c = check(&src);
        assert!(!c.diagnostics.is_empty());
        assert!(
            c.diagnostics
                .iter()
                .all(|d| d.code != "E0000" && !d.message.is_empty()),
            "{}",
            listing(&src, &c)
        );
    }
}

#[test]
fn several_errors_in_one_run() {
    let src = replace(
        &replace(
            &base_with("poisson = 0.3", "poisson = 0.7"),
            "radius = 1 mm",
            "radius = 1 mmm",
        ),
        "material = glass\n",
        "material = glas\n",
    );
    let src = replace(&src, "run 0.1 s", "run 0.1 m");
    let c = check(&src);
    let codes: Vec<&str> = c.diagnostics.iter().map(|d| d.code).collect();
    for code in ["E0301", "E0101", "E0203", "E0111"] {
        assert!(
            codes.contains(&code),
            "missing {code}:\n{}",
            listing(&src, &c)
        );
    }
    assert!(c.scene.is_none());
    // Diagnostics come in source order.
    let starts: Vec<usize> = c.diagnostics.iter().map(|d| d.span().start).collect();
    let mut sorted = starts.clone();
    sorted.sort();
    assert_eq!(starts, sorted);
}

// ------------------------------------------------------------------ E00xx: syntax

#[test]
fn e0001_syntax_error() {
    let src = base_with("poisson = 0.3", "poisson = }");
    let d = expect(&src, "E0001", "unexpected `}`", "}");
    assert!(d.labels[0].text.contains("expected"), "{:?}", d.labels);
}

#[test]
fn e0001_double_equals_help() {
    let src = base_with("poisson = 0.3", "poisson == 0.3");
    let d = expect(&src, "E0001", "unexpected `=`", "=");
    assert!(help(&d).contains("`==` compares"), "{d:?}");
    let src = with_contact_law("law mine for contact { if overlap = 0 m { normal_force = 0 N } }");
    let d = expect(&src, "E0001", "unexpected `=`", "=");
    assert!(help(&d).contains("`==` compares"), "{d:?}");
}

#[test]
fn e0001_number_after_value_help() {
    let src = base_with("poisson = 0.3", "poisson = 0.3 0.4");
    let d = expect(&src, "E0001", "unexpected `0.4`", "0.4");
    assert!(help(&d).contains("forget an operator"), "{d:?}");
}

#[test]
fn e0001_unterminated_string_and_comment() {
    let src = base_with("write vtk \"out\"", "write vtk \"out");
    let d = expect(&src, "E0001", "unterminated string", "\"");
    assert!(help(&d).contains("same line"));
    let src = base_plus("/* never closed");
    let d = expect(&src, "E0001", "unterminated block comment", "/*");
    assert!(help(&d).contains("*/"));
}

#[test]
fn e0002_not_utf8_and_nul() {
    let mut bytes = BASE.as_bytes().to_vec();
    let at = BASE.find("glass").unwrap();
    bytes[at] = 0xff;
    let c = check_source(&bytes, &Options::default());
    assert_eq!(c.diagnostics.len(), 1);
    let d = &c.diagnostics[0];
    assert_eq!(
        (d.code, d.message.as_str()),
        ("E0002", "the file is not valid UTF-8 text")
    );
    assert_eq!((d.span().start, d.span().end), (at, at + 1));

    let src = base_with("case t", "case t\0");
    let d = expect(&src, "E0002", "NUL byte", "\0");
    assert!(help(&d).contains("binary"));
}

#[test]
fn e0003_file_too_large() {
    let mut bytes = BASE.as_bytes().to_vec();
    bytes.resize(dem_grammar::parse::MAX_SOURCE_BYTES + 1, b' ');
    let c = check_source(&bytes, &Options::default());
    assert_eq!(c.diagnostics.len(), 1);
    assert_eq!(c.diagnostics[0].code, "E0003");
    assert!(c.diagnostics[0].message.contains("file too large"));
}

#[test]
fn e0004_nested_too_deeply() {
    let deep = format!("{}1{}", "(".repeat(100), ")".repeat(100));
    let src = base_with("param count = 100", &format!("param count = {deep}"));
    let d = expect(&src, "E0004", "nested too deeply", "(");
    assert!(help(&d).contains("let"));
}

#[test]
fn e0005_number_out_of_range() {
    let src = base_with("param count = 100", "param count = 1e999");
    let d = expect(&src, "E0005", "number `1e999` is out of range", "1e999");
    assert!(help(&d).contains("1.8e308"));
}

// ------------------------------------------------------------------ E01xx: units and types

#[test]
fn e0101_unknown_unit_with_suggestion() {
    let src = base_with("radius = 1 mm", "radius = 1 mmm");
    let d = expect(&src, "E0101", "unknown unit `mmm`", "mmm");
    assert_eq!(help(&d), "did you mean `mm`?");
    // Inside a compound unit the span is the bad factor only.
    let src = base_with("2500 kg/m^3", "2500 kgg/m^3");
    let d = expect(&src, "E0101", "unknown unit `kgg`", "kgg");
    assert_eq!(help(&d), "did you mean `kg`?");
    // Nothing close: the help lists the units.
    let src = base_with("radius = 1 mm", "radius = 1 zorglub");
    let d = expect(&src, "E0101", "unknown unit `zorglub`", "zorglub");
    assert!(help(&d).contains("SI symbols"), "{d:?}");
}

#[test]
fn e0102_unit_exponent() {
    let src = base_with("2500 kg/m^3", "2500 kg/m^0.1234567");
    let d = expect(
        &src,
        "E0102",
        "unsupported exponent `0.1234567`",
        "m^0.1234567",
    );
    assert!(help(&d).contains("m^(1/2)"));
    let src = base_with("2500 kg/m^3", "2500 kg/m^(1/0)");
    expect(&src, "E0102", "unsupported exponent", "m^(1/0)");
    let src = base_with(
        "param count = 100",
        "param x = (1 m^999999) * (1 m^999999)\nparam count = 100",
    );
    expect(&src, "E0102", "out of range", "(1 m^999999) * (1 m^999999)");
}

#[test]
fn e0110_dimension_mismatch() {
    let src = base_with(
        "param count = 100",
        "param x = 1 mm + 1 s\nparam count = 100",
    );
    let d = expect(&src, "E0110", "cannot add length (m) and time (s)", "1 s");
    // Both operands are labelled.
    let texts: Vec<&str> = d
        .labels
        .iter()
        .map(|l| &src[l.span.start..l.span.end])
        .collect();
    assert_eq!(texts, ["1 s", "1 mm"]);
    assert!(!d.labels[1].primary);
    // In a tuple.
    let src = base_with("(0, 0, -9.81) m/s^2", "(1 m, 0, 1 s)");
    expect(&src, "E0110", "cannot mix length (m) and time (s)", "1 s");
}

#[test]
fn e0111_wrong_dimension() {
    let src = base_with("2500 kg/m^3", "2500 kg");
    let d = expect(
        &src,
        "E0111",
        "`density` of material `glass` must be a density (kg/m^3), but this is a mass (kg)",
        "2500 kg",
    );
    assert_eq!(help(&d), "write it in units of kg/m^3");
    let src = base_with("run 0.1 s", "run 0.1 m");
    expect(
        &src,
        "E0111",
        "`run` of the schedule must be a time (s)",
        "0.1 m",
    );
}

/// The article fits the dimension ("an acceleration", "a dimensionless number"), and the
/// help for a frequency names units a value can write (there is no `1/s` in values).
#[test]
fn e0111_reads_as_english_and_helps_with_writable_units() {
    let src = base_with("(0, 0, -9.81) m/s^2", "(0, 0, -9.81) m/s");
    expect(
        &src,
        "E0111",
        "`gravity` of the case must be an acceleration (m/s^2), but this is a velocity (m/s)",
        "(0, 0, -9.81) m/s",
    );
    let src = base_with("run 0.1 s", "run 0.1");
    expect(
        &src,
        "E0111",
        "must be a time (s), but this is a dimensionless number",
        "0.1",
    );
    let src = base_plus(
        "wall drum = cylinder { center = (30, 30, 150) mm, axis = z, radius = 29 mm, material = glass, motion = rotate { axis = z, speed = 30 } }",
    );
    let d = expect(&src, "E0111", "`speed` of the motion of wall `drum`", "30");
    assert_eq!(
        help(&d),
        "write it in units of Hz (a rate), or rad/s or rpm (an angular speed)"
    );
}

/// A rotating cylinder turns about its own axis unless an `origin` is given (a drum away
/// from the world origin would orbit it); a plane still turns about the world origin.
#[test]
fn a_rotating_cylinder_turns_about_its_own_axis_by_default() {
    use dem_runtime::scene::Motion;
    let origin_of = |wall: &str| {
        let src = base_plus(wall);
        let c = check(&src);
        let listed = listing(&src, &c);
        let scene = c.scene.unwrap_or_else(|| panic!("{listed}"));
        match scene.walls.last().and_then(|w| w.motion.clone()) {
            Some(Motion::Rotate { origin, .. }) => origin,
            other => panic!("{other:?}"),
        }
    };
    let o = origin_of("wall drum = cylinder { center = (30, 30, 150) mm, axis = z, radius = 45 mm, material = glass, motion = rotate { axis = z, speed = 30 rpm } }");
    assert!(
        (o[0] - 0.03).abs() < 1e-15 && (o[1] - 0.03).abs() < 1e-15 && (o[2] - 0.15).abs() < 1e-15,
        "{o:?}"
    );
    let o = origin_of("wall drum = cylinder { center = (30, 30, 150) mm, axis = z, radius = 45 mm, material = glass, motion = rotate { origin = (0, 0, 0) mm, axis = z, speed = 30 rpm } }");
    assert_eq!(o, [0.0; 3]);
    let o = origin_of("wall paddle = plane { point = (0, 30, 10) mm, normal = (1, 0, 0), material = glass, motion = rotate { axis = z, speed = 30 rpm } }");
    assert_eq!(o, [0.0; 3]);
}

/// `Hz` in an angular speed would silently be rad/s (2π times slower than one turn a
/// second): refused where it is written, in a wall's rotation and in particles' spin.
#[test]
fn e0120_hertz_for_an_angular_speed() {
    let src = base_plus(
        "wall drum = cylinder { center = (30, 30, 150) mm, axis = z, radius = 29 mm, material = glass, motion = rotate { axis = z, speed = 1 Hz } }",
    );
    let d = expect(
        &src,
        "E0120",
        "`speed` is an angular speed: `Hz` would read as radians, not turns, per second",
        "Hz",
    );
    assert!(help(&d).contains("60 rpm"), "{}", help(&d));
    let src = base_with(
        "shape = bead, material = glass",
        "shape = bead, material = glass, angular_velocity = (0, 0, 2) kHz",
    );
    expect(&src, "E0120", "`kHz` would read as radians", "kHz");
    let src = base_with(
        "shape = bead, material = glass",
        "shape = bead, material = glass, angular_velocity = random { amplitude = 5 Hz, seed = 1 }",
    );
    expect(&src, "E0120", "`amplitude` is an angular speed", "Hz");
    // Through a parameter, and through a `--set` value given to one.
    let drum = "wall drum = cylinder { center = (30, 30, 150) mm, axis = z, radius = 29 mm, material = glass, motion = rotate { axis = z, speed = spin } }";
    let src = base_plus(&format!("param spin = 2 * turn\nparam turn = 5 Hz\n{drum}"));
    let d = expect(
        &src,
        "E0120",
        "`speed` is an angular speed, and parameter `turn` is written in `Hz`",
        "Hz",
    );
    assert_eq!(
        src.get(d.labels[1].span.start..d.labels[1].span.end),
        Some("spin")
    );
    let src = base_plus(&format!("param spin = 30 rpm\n{drum}"));
    assert!(!check(&src).diagnostics.iter().any(|d| d.code == "E0120"));
    let c = check_with(
        &src,
        &Options {
            overrides: vec![("spin".into(), "0.5 Hz".into())],
            ..Default::default()
        },
    );
    expect_in(
        &src,
        &c,
        "E0120",
        "the value given to parameter `spin` is in `Hz`",
        "spin",
    );
    // rpm and rad/s are fine.
    let src = base_plus(
        "wall drum = cylinder { center = (30, 30, 150) mm, axis = z, radius = 29 mm, material = glass, motion = rotate { axis = z, speed = 60 rpm } }",
    );
    assert!(!check(&src).diagnostics.iter().any(|d| d.code == "E0120"));
}

/// The opposite mistake: a pour's rate of particles in `rpm` (or `rad/s`) would count 2π
/// per turn, `600 rpm` inserting 62.8 particles a second instead of the 10 meant. Refused
/// where written and through a parameter; `Hz` is fine.
#[test]
fn e0120_turns_for_a_rate_of_particles() {
    let pour = |rate: &str| {
        base_with(
            "    lattice { spacing = 2.2 mm, margin = 1.1 mm, count = count }",
            &format!("    pour {{ count = 50, rate = {rate}, region = box {{ min = (0, 0, 40) mm, max = (20, 20, 60) mm }} }}"),
        )
    };
    let src = pour("600 rpm");
    let d = expect(
        &src,
        "E0120",
        "`rate` is a rate of particles: `rpm` would count radians, 2π a turn, not particles",
        "rpm",
    );
    assert!(help(&d).contains("`10 Hz`"), "{}", help(&d));
    expect(
        &pour("10 rad/s"),
        "E0120",
        "`rad` would count radians",
        "rad",
    );
    let src = format!("param feed = 600 rpm\n{}", pour("feed"));
    let d = expect(
        &src,
        "E0120",
        "`rate` is a rate of particles, and parameter `feed` is written in `rpm`",
        "rpm",
    );
    assert_eq!(
        src.get(d.labels[1].span.start..d.labels[1].span.end),
        Some("feed")
    );
    let src = pour("10 Hz");
    assert!(
        !check(&src).diagnostics.iter().any(|d| d.code == "E0120"),
        "{}",
        listing(&src, &check(&src))
    );
}

#[test]
fn e0112_dimensional_exponent_or_argument() {
    let src = base_with("param count = 100", "param x = 2^(1 s)\nparam count = 100");
    expect(
        &src,
        "E0112",
        "an exponent must be dimensionless, not a time (s)",
        "(1 s)",
    );
    let src = base_with("param count = 100", "param x = exp(1 m)\nparam count = 100");
    expect(
        &src,
        "E0112",
        "`exp` needs a dimensionless argument, not a length (m)",
        "1 m",
    );
}

#[test]
fn e0113_irrational_power_of_a_dimension() {
    let src = base_with("param count = 100", "param x = (1 m)^pi\nparam count = 100");
    let d = expect(
        &src,
        "E0113",
        "cannot raise a length (m) to the power 3.14159",
        "pi",
    );
    assert!(help(&d).contains("rational exponent"));
}

#[test]
fn e0114_wrong_kind_of_operand() {
    let src = base_with(
        "param count = 100",
        "param x = \"a\" + 1\nparam count = 100",
    );
    expect(
        &src,
        "E0114",
        "cannot add a string and a number",
        "\"a\" + 1",
    );
}

#[test]
fn e0115_wrong_argument_count() {
    let src = base_with(
        "param count = 100",
        "param x = sqrt(1, 2)\nparam count = 100",
    );
    expect(
        &src,
        "E0115",
        "`sqrt` takes 1 argument, not 2",
        "sqrt(1, 2)",
    );
}

#[test]
fn e0116_unknown_function() {
    let src = base_with("param count = 100", "param x = norm(1)\nparam count = 100");
    let d = expect(
        &src,
        "E0116",
        "`norm` cannot be used in a declaration value",
        "norm",
    );
    assert!(help(&d).contains("sqrt"));
    let src =
        with_contact_law("law mine for contact { normal_force = sqr(overlap) * 1 N/m^(1/2) }");
    let d = expect(&src, "E0116", "unknown function `sqr`", "sqr");
    assert_eq!(help(&d), "did you mean `sqrt`?");
}

#[test]
fn e0117_not_a_truth_value() {
    let src = base_with(
        "param count = 100",
        "param x = if 1 { 2 } else { 3 }\nparam count = 100",
    );
    expect(
        &src,
        "E0117",
        "a condition must be true or false, not a number",
        "1",
    );
    let src =
        with_contact_law("law mine for contact { normal_force = if overlap { 1 N } else { 0 N } }");
    expect(
        &src,
        "E0117",
        "a condition must be a comparison or truth value, not a length (m)",
        "overlap",
    );
}

#[test]
fn e0118_scaled_unit_in_a_type() {
    let src =
        with_contact_law("law mine(k: kN/mm = 1 kN/mm) for contact { normal_force = k * overlap }");
    let d = expect(&src, "E0118", "`kN/mm` is not an SI unit", "kN/mm");
    assert_eq!(help(&d), "write the SI form: N/m");
}

#[test]
fn e0119_division_by_literal_zero() {
    let src = with_contact_law("law mine for contact { normal_force = 1 N * overlap / 0 }");
    expect(&src, "E0119", "division by the literal 0", "0");
}

// ------------------------------------------------------------------ E02xx: names and fields

#[test]
fn e0201_unknown_declaration() {
    let src = base_with("material glass", "materail glass");
    let d = expect(&src, "E0201", "unknown declaration `materail`", "materail");
    assert_eq!(help(&d), "did you mean `material`?");
}

#[test]
fn e0202_declared_twice() {
    let src = base_with(
        "shape bead = sphere { radius = 1 mm }",
        "shape bead = sphere { radius = 1 mm }\nshape bead = sphere { radius = 2 mm }",
    );
    let d = expect(&src, "E0202", "shape `bead` is declared twice", "bead");
    // The primary span is the second declaration; the first is labelled.
    assert!(d.span().start > src.find("shape bead").unwrap() + 6);
    assert_eq!(d.labels.len(), 2);
}

#[test]
fn e0203_unknown_reference() {
    let src = base_with("material = glass\n", "material = glas\n");
    let d = expect(&src, "E0203", "unknown material `glas`", "glas");
    assert_eq!(help(&d), "did you mean `glass`?");
    // The start of a longer name, and a unit's exponent written without `^`.
    let src = base_with("law = hertz_mindlin", "law = hertz");
    let d = expect(&src, "E0203", "unknown contact law `hertz`", "hertz");
    assert_eq!(help(&d), "did you mean `hertz_mindlin`?");
    let src = base_with("2500 kg/m^3", "2500 kg/m3");
    let d = expect(&src, "E0203", "unknown name `m3`", "m3");
    assert_eq!(
        help(&d),
        "did you mean `m^3`? (a unit's exponent follows `^`)"
    );
    // A misspelt parameter, in arithmetic and as a bare value.
    let src = base_with("count = count", "count = 2 * cont");
    let d = expect(&src, "E0203", "unknown name `cont`", "cont");
    assert_eq!(help(&d), "did you mean `count`?");
    let src = base_with("count = count", "count = cont");
    let d = expect(&src, "E0203", "unknown name `cont`", "cont");
    assert_eq!(help(&d), "did you mean `count`?");
    let src = base_with("law = hertz_mindlin", "law = hertz_mindlim");
    let d = expect(
        &src,
        "E0203",
        "unknown contact law `hertz_mindlim`",
        "hertz_mindlim",
    );
    assert_eq!(help(&d), "did you mean `hertz_mindlin`?");
}

#[test]
fn e0204_unknown_field() {
    let src = base_with("density = 2500", "densty = 2500");
    let d = expect(
        &src,
        "E0204",
        "material `glass` has no field `densty`",
        "densty",
    );
    assert_eq!(help(&d), "did you mean `density`?");
}

#[test]
fn e0205_missing_field() {
    let src = base_with(", poisson = 0.3", "");
    let d = expect(
        &src,
        "E0205",
        "material `glass` needs `poisson`",
        "material glass",
    );
    assert_eq!(help(&d), "add `poisson = 0.3`");
}

#[test]
fn e0206_field_given_twice() {
    let src = base_with("poisson = 0.3", "poisson = 0.3, poisson = 0.2");
    let d = expect(
        &src,
        "E0206",
        "`poisson` is given twice in material `glass`",
        "poisson",
    );
    assert!(d.span().start > src.find("poisson").unwrap());
    // A periodic axis twice, on its second mention.
    let src = base_with("walls = glass }", "walls = glass, periodic = [x, y, x] }");
    let d = expect(&src, "E0206", "periodic axis `x` is given twice", "x");
    assert!(d.span().start > src.find("[x").unwrap() + 1);
}

#[test]
fn e0207_wrong_kind_of_value() {
    let src = base_with("radius = 1 mm", "radius = \"big\"");
    let d = expect(
        &src,
        "E0207",
        "`radius` must be a length (m), not a string",
        "\"big\"",
    );
    assert!(help(&d).contains("unit of m"));
}

#[test]
fn e0208_no_case_name() {
    let src = base_with("case t\n", "");
    let d = expect(&src, "E0208", "the case has no name", "");
    assert_eq!(help(&d), "start the file with `case NAME`");
}

#[test]
fn e0209_one_of_a_kind() {
    let src = base_plus("gravity = (0, 0, -1) m/s^2");
    expect(&src, "E0209", "a case has one `gravity`", "gravity");
    let src = base_plus("schedule { dt = dt; run 1 s }");
    expect(
        &src,
        "E0209",
        "a case has one `schedule`",
        "schedule { dt = dt; run 1 s }",
    );
}

#[test]
fn e0210_parameter_cycle() {
    let src = base_with(
        "param count = 100",
        "param count = other\nparam other = count",
    );
    let c = check(&src);
    let d = c
        .diagnostics
        .iter()
        .find(|d| d.code == "E0210")
        .unwrap_or_else(|| panic!("{}", listing(&src, &c)));
    assert!(d.message.contains("depends on itself"), "{d:?}");
    assert!(["count", "other"].contains(&slice(&src, d)));
}

// ------------------------------------------------------------------ E03xx: ranges, limits, files

#[test]
fn e0301_out_of_range() {
    let src = base_with("poisson = 0.3", "poisson = 0.7");
    expect(
        &src,
        "E0301",
        "`poisson` must be in [0, 0.5); this is 0.7",
        "0.7",
    );
    let src = base_with("radius = 1 mm", "radius = -1 mm");
    // The value in SI, with its unit.
    expect(
        &src,
        "E0301",
        "`radius` must be positive; this is -0.001 m",
        "-1 mm",
    );
    let src = base_with("max = (60, 60, 300) mm", "max = (60, 0, 300) mm");
    expect(
        &src,
        "E0301",
        "the domain's `max` must exceed its `min`",
        "(60, 0, 300) mm",
    );
}

#[test]
fn e0302_too_many_particles_before_allocation() {
    let src = base_with("param count = 100", "param count = 1e12");
    let d = expect(
        &src,
        "E0302",
        "`count` is 1e12, more than the limit of 1e9",
        "count",
    );
    assert!(help(&d).contains("reduce"));
    let src = base_with("run 0.1 s", "run 1e9 s");
    expect(&src, "E0302", "the schedule needs", schedule_text(&src));
}

#[test]
fn e0303_placement_does_not_fit() {
    let src = base_with("param count = 100", "param count = 100000");
    let d = expect(&src, "E0303", "fewer than the 100000 asked for", "count");
    assert!(help(&d).contains("reduce `count`"));
    let src = base_with(
        "lattice { spacing = 2.2 mm, margin = 1.1 mm, count = count }",
        "random { count = 300000 }",
    );
    expect(&src, "E0303", "random placement jams at 38 %", "300000");
    // In a 10 mm cube of 1 mm spheres the room is (10 − 1)³ mm³: 85 spheres are 49 % of it
    // (35 % of the cube, which passed before and `run` then refused, placing 66); 60 are
    // 34 %, near what `run` reaches (W0102); 50 are 29 %, fine.
    let small = |n: u32| {
        base_with(
            "lattice { spacing = 2.2 mm, margin = 1.1 mm, count = count }",
            &format!("random {{ count = {n}, region = box {{ min = (0, 0, 0) mm, max = (10, 10, 10) mm }} }}"),
        )
    };
    expect(
        &small(85),
        "E0303",
        "85 particles would fill 49 % of the region (less one radius along each axis)",
        "85",
    );
    expect(
        &small(60),
        "W0102",
        "60 particles would fill 34 % of the region (less one radius along each axis): `run` may not place them all",
        "60",
    );
    let c = check(&small(50));
    assert!(c.diagnostics.is_empty(), "{}", listing(&small(50), &c));
}

/// A mesh wall whose STL is in millimetres, without `scale`: read as metres it passes the
/// 60 mm domain by (its bounding box encloses the domain, but no triangle meets it), so the
/// walls would silently not be there. With `scale = 0.001` it is accepted.
#[test]
fn e0310_a_mesh_wall_outside_the_domain() {
    let dir = temp_dir("e0310");
    // A V-shaped hopper from the slot at z = 0 (x = ±4 mm) up to x = ±50 at z = 80 mm.
    let stl = "solid v
facet normal 0 0 1
outer loop
vertex -4 0 0
vertex -50 0 80
vertex -50 60 80
endloop
endfacet
facet normal 0 0 1
outer loop
vertex 4 0 0
vertex 50 60 80
vertex 50 0 80
endloop
endfacet
endsolid v
";
    std::fs::write(dir.join("v.stl"), stl).unwrap();
    let opts = Options {
        base_dir: Some(dir.clone()),
        ..Default::default()
    };
    let src = base_plus("wall hopper = mesh { file = \"v.stl\", material = glass }");
    let c = check_with(&src, &opts);
    let d = expect_in(
        &src,
        &c,
        "E0310",
        "mesh wall `hopper` does not reach into the domain: its triangles span (-50, 0, 0) m to (50, 60, 80) m",
        "hopper",
    );
    assert!(
        help(&d).contains("give the wall `scale = 0.001`"),
        "{}",
        help(&d)
    );
    let src = base_plus("wall hopper = mesh { file = \"v.stl\", scale = 0.001, material = glass }");
    let c = check_with(&src, &opts);
    assert!(
        !c.diagnostics.iter().any(|d| d.code == "E0310"),
        "{}",
        listing(&src, &c)
    );
}

/// A lattice that starts particles behind a wall is refused by `check`, as `run` would
/// refuse it: a plane whose normal points away from the beads, and a drum the lattice's
/// region pokes out of. The error names the particle's place and labels the wall.
#[test]
fn e0311_a_lattice_behind_a_wall() {
    let src = base_plus(
        "wall lid = plane { point = (0, 0, 100) mm, normal = (0, 0, 1), material = glass }",
    );
    let d = expect(
        &src,
        "E0311",
        "the lattice of group `beads` puts a particle on the wrong side of wall `lid`, at (0.0011, 0.0011, 0.0011) m",
        "beads",
    );
    assert_eq!(
        src.get(d.labels[1].span.start..d.labels[1].span.end),
        Some("lid")
    );
    // Turned to face the beads, the plane is fine.
    let src = base_plus(
        "wall lid = plane { point = (0, 0, 100) mm, normal = (0, 0, -1), material = glass }",
    );
    assert!(!check(&src).diagnostics.iter().any(|d| d.code == "E0311"));
    // A drum of radius 20 mm about the box's axis: the lattice's corner beads are outside.
    let src = base_plus(
        "wall drum = cylinder { center = (30, 30, 150) mm, axis = z, radius = 20 mm, material = glass }",
    );
    expect(&src, "E0311", "on the wrong side of wall `drum`", "beads");
    // A particle file's centre behind the plane, the same way.
    let dir = temp_dir("e0311");
    std::fs::write(dir.join("start.txt"), "0.03 0.03 0.05 0 0 0\n").unwrap();
    let src = base_with(
        "lattice { spacing = 2.2 mm, margin = 1.1 mm, count = count }",
        "file { path = \"start.txt\" }",
    );
    let src = format!(
        "{src}wall lid = plane {{ point = (0, 0, 100) mm, normal = (0, 0, 1), material = glass }}\n"
    );
    let opts = Options {
        base_dir: Some(dir),
        ..Default::default()
    };
    let c = check_with(&src, &opts);
    expect_in(
        &src,
        &c,
        "E0311",
        "the particle file of group `beads` puts a particle on the wrong side of wall `lid`, at (0.03, 0.03, 0.05) m",
        "beads",
    );
}

#[test]
fn e0304_file_not_found() {
    let dir = temp_dir("e0304");
    let src = base_with(
        "lattice { spacing = 2.2 mm, margin = 1.1 mm, count = count }",
        "file { path = \"start.txt\" }",
    );
    let opts = Options {
        base_dir: Some(dir.clone()),
        ..Default::default()
    };
    let c = check_with(&src, &opts);
    let d = expect_in(
        &src,
        &c,
        "E0304",
        "particle file `start.txt` not found",
        "\"start.txt\"",
    );
    assert!(
        help(&d).contains(&dir.join("start.txt").display().to_string()),
        "{d:?}"
    );
    // With the file present, the error goes away.
    std::fs::write(dir.join("start.txt"), "0 0 0\n").unwrap();
    let c = check_with(&src, &opts);
    assert!(
        !c.diagnostics.iter().any(|d| d.code == "E0304"),
        "{}",
        listing(&src, &c)
    );
}

#[test]
fn e0305_region_outside_domain() {
    let src = base_with(
        "count = count }",
        "count = count, region = box { min = (0, 0, 0) mm, max = (10, 10, 400) mm } }",
    );
    expect(
        &src,
        "E0305",
        "the region reaches outside the domain",
        "{ min = (0, 0, 0) mm, max = (10, 10, 400) mm }",
    );
}

/// The case with its particles read from `text` (written as `state.txt` in a folder of its
/// own), checked.
fn check_particle_file(name: &str, text: &str) -> (String, Checked) {
    let dir = temp_dir(name);
    std::fs::write(dir.join("state.txt"), text).unwrap();
    let src = base_with(
        "lattice { spacing = 2.2 mm, margin = 1.1 mm, count = count }",
        "file { path = \"state.txt\" }",
    );
    let c = check_with(
        &src,
        &Options {
            base_dir: Some(dir),
            ..Default::default()
        },
    );
    (src, c)
}

/// A particle file is read by `check` as the run reads it: a centre outside the domain (here
/// millimetres written where metres are read) is E0305 at the path.
#[test]
fn e0305_a_particle_file_outside_the_domain() {
    let (src, c) = check_particle_file("e0305f", "0.01 0.01 0.01 0 0 0\n10 10 10 0 0 0\n");
    let d = expect_in(
        &src,
        &c,
        "E0305",
        "particle 2 of `state.txt` (2 in all) lies outside the domain, at (10, 10, 10) m",
        "\"state.txt\"",
    );
    assert!(help(&d).contains("metres"));
    let (_, c) = check_particle_file("e0305ok", "# x y z vx vy vz\n0.01 0.01 0.01 0 0 0\n");
    assert!(c.diagnostics.is_empty() && c.scene.is_some());
}

/// A malformed particle file is E0309 with the line, at the path.
#[test]
fn e0309_a_malformed_particle_file() {
    let (src, c) = check_particle_file("e0309a", "0.01 0.01 0.01 0 0 0\nfoo bar\n");
    expect_in(
        &src,
        &c,
        "E0309",
        "cannot read particle file `state.txt`: line 2: `foo` is not a number",
        "\"state.txt\"",
    );
    let (src, c) = check_particle_file("e0309b", "0.01 0.01 0.01 0 0\n");
    expect_in(
        &src,
        &c,
        "E0309",
        "line 1: expected 6 numbers (x y z vx vy vz) or 9 (… wx wy wz), found 5",
        "\"state.txt\"",
    );
}

#[test]
fn e0306_unreadable_mesh() {
    let dir = temp_dir("e0306");
    std::fs::write(dir.join("bad.stl"), b"not an stl").unwrap();
    let src = base_with(
        "shape bead = sphere { radius = 1 mm }",
        "shape bead = polyhedron { mesh = \"bad.stl\" }",
    );
    let c = check_with(
        &src,
        &Options {
            base_dir: Some(dir),
            ..Default::default()
        },
    );
    expect_in(
        &src,
        &c,
        "E0306",
        "cannot read mesh `bad.stl`",
        "\"bad.stl\"",
    );
    assert!(!c.diagnostics.iter().any(|d| d.code == "E0304"));
}

/// E0307 (ellipsoid or superquadric particles with polyhedron particles) is retired: the
/// engine has the smooth–polyhedron kernel (`geometry::sq_poly`), so such a case checks clean
/// and gives a scene with both groups.
#[test]
fn e0307_retired_smooth_bodies_and_polyhedra_check_clean() {
    for smooth in [
        "ellipsoid { semi_axes = (2, 1, 1) mm }",
        "superquadric { semi_axes = (2, 1, 1) mm, blockiness = (4, 4) }",
    ] {
        let src = base_plus(&format!(
            "shape egg = {smooth}\n\
             shape gem = polyhedron {{ vertices = [(0, 0, 0) mm, (1, 0, 0) mm, (0, 1, 0) mm, (0, 0, 1) mm] }}\n\
             particles eggs {{\n    shape = egg, material = glass\n    lattice {{ spacing = 5 mm, margin = 3 mm, count = 4 }}\n}}\n\
             particles gems {{\n    shape = gem, material = glass\n    lattice {{ spacing = 5 mm, margin = 3 mm, count = 4 }}\n}}"
        ));
        let c = check(&src);
        assert!(!c.has_errors(), "{}", listing(&src, &c));
        assert!(
            c.diagnostics.iter().all(|d| d.code != "E0307"),
            "{}",
            listing(&src, &c)
        );
        let scene = c.scene.expect("a scene");
        assert!(scene.groups.iter().any(|g| g.name == "eggs"));
        assert!(scene.groups.iter().any(|g| g.name == "gems"));
    }
}

/// Polyhedron vertices that span no volume are refused by `check`, at the vertices (before,
/// only `run` found them, with no code and no span).
#[test]
fn e0308_a_polyhedron_that_is_not_a_solid() {
    for (verts, why) in [
        (
            "[(0, 0, 0) mm, (1, 0, 0) mm, (0, 1, 0) mm, (1, 1, 0) mm]",
            "coplanar",
        ),
        (
            "[(0, 0, 0) mm, (1, 1, 1) mm, (2, 2, 2) mm, (3, 3, 3) mm]",
            "collinear",
        ),
        (
            "[(1, 1, 1) mm, (1, 1, 1) mm, (1, 1, 1) mm, (1, 1, 1) mm]",
            "coincide",
        ),
    ] {
        let src = base_with(
            "shape bead = sphere { radius = 1 mm }",
            &format!("shape bead = polyhedron {{ vertices = {verts} }}"),
        );
        let d = expect(&src, "E0308", "shape `bead` is not a solid", verts);
        assert!(d.message.contains(why), "{}", d.message);
    }
    let src = base_with(
        "shape bead = sphere { radius = 1 mm }",
        "shape bead = polyhedron { vertices = [(0, 0, 0) mm, (1, 0, 0) mm, (0, 1, 0) mm, (0, 0, 1) mm] }",
    );
    assert!(!check(&src).diagnostics.iter().any(|d| d.code == "E0308"));
}

// ------------------------------------------------------------------ E04xx: interactions

#[test]
fn e0401_missing_interaction() {
    let src = base_with(
        "pair glass ~ glass { law = hertz_mindlin, restitution = 0.5, friction = 0.5 }\n",
        "",
    );
    let d = expect(
        &src,
        "E0401",
        "no interaction for `glass` ~ `glass`",
        "particles beads",
    );
    assert!(help(&d).contains("pair glass ~ glass"));
}

#[test]
fn e0403_law_of_the_wrong_kind() {
    let src = base_with("law = hertz_mindlin", "law = schiller_naumann");
    let d = expect(
        &src,
        "E0403",
        "`schiller_naumann` is a drag law; a pair needs a contact law",
        "schiller_naumann",
    );
    assert!(help(&d).contains("hertz_mindlin"));
}

#[test]
fn e0404_volume_law_on_shapes_without_a_volume() {
    let volume_law = base_with(
        "law = hertz_mindlin, restitution = 0.5, friction = 0.5",
        "law = feng_volume, kv = 1 GPa, friction = 0.5",
    );
    // Ellipsoids have no overlap-volume kernel.
    let src = replace(
        &volume_law,
        "shape bead = sphere { radius = 1 mm }",
        "shape bead = ellipsoid { semi_axes = (2, 1, 1) mm }",
    );
    let d = expect(
        &src,
        "E0404",
        "law `feng_volume` reads the overlap volume, which dem computes only for sphere–sphere and polyhedron–polyhedron pairs",
        "feng_volume",
    );
    assert!(help(&d).contains("hertz_mindlin"), "{d:?}");
    let l = d.labels[1].span;
    assert_eq!(&src[l.start..l.end], "particles beads");
    assert!(
        d.labels[1].text.contains("bead particles"),
        "{:?}",
        d.labels
    );
    // Spheres meeting polyhedra under one such law: the two groups are named.
    let src = volume_law.clone()
        + "shape cube = polyhedron { vertices = [(0, 0, 0) mm, (1, 0, 0) mm, (0, 1, 0) mm, (0, 0, 1) mm] }\n\
         particles cubes {\n    shape = cube, material = glass\n    lattice { spacing = 2.2 mm, margin = 1.1 mm, count = 10 }\n}\n";
    let d = expect(
        &src,
        "E0404",
        "law `feng_volume` reads the overlap volume",
        "feng_volume",
    );
    assert_eq!(d.labels.len(), 3, "{:?}", d.labels);
    assert!(
        d.labels[1].text.contains("particles meet"),
        "{:?}",
        d.labels
    );
    // Spheres alone, and polyhedra alone, are fine.
    let c = check(&volume_law);
    assert!(!c.has_errors(), "{}", listing(&volume_law, &c));
}

// ------------------------------------------------------------------ E05xx: laws

#[test]
fn e0501_unknown_name_in_a_law() {
    let src = with_contact_law("law mine for contact { normal_force = 1 N * reynolds }");
    let d = expect(
        &src,
        "E0501",
        "unknown name `reynolds` in a contact law",
        "reynolds",
    );
    assert_eq!(
        help(&d),
        "`reynolds` is an input of drag laws, not of contact laws"
    );
    let src = with_contact_law("law mine for contact { normal_force = 1 N/m * overlapp }");
    let d = expect(&src, "E0501", "unknown name `overlapp`", "overlapp");
    assert_eq!(help(&d), "did you mean `overlap`?");
}

#[test]
fn e0502_required_output_not_set() {
    let src = with_contact_law("law mine for contact { let x = overlap }");
    let d = expect(
        &src,
        "E0502",
        "contact law `mine` never sets `normal_force`",
        "mine",
    );
    assert!(help(&d).contains("normal_force = …"));
}

#[test]
fn e0503_assignment_to_an_input() {
    let src = with_contact_law("law mine for contact { overlap = 1 m\n normal_force = 0 N }");
    let d = expect(
        &src,
        "E0503",
        "cannot assign to `overlap`: it is an input",
        "overlap",
    );
    assert!(help(&d).contains("let my_overlap"));
}

#[test]
fn e0505_unknown_law_kind() {
    let src = with_contact_law("law mine for contcat { normal_force = 0 N }");
    let d = expect(&src, "E0505", "unknown law kind `contcat`", "contcat");
    assert!(help(&d).starts_with("did you mean `contact`?"));
}

#[test]
fn e0506_name_defined_twice() {
    let src = with_contact_law("law mine for contact { let overlap = 1 m\n normal_force = 0 N }");
    expect(
        &src,
        "E0506",
        "`overlap` is an input of contact laws",
        "overlap",
    );
    let src = with_contact_law("law mine(k = 1 N, k = 2 N) for contact { normal_force = k }");
    let d = expect(&src, "E0506", "parameter `k` is declared twice", "k");
    assert!(d.span().start > src.find("(k").unwrap() + 1);
}

#[test]
fn e0508_parameter_without_type_or_default() {
    let src = with_contact_law("law mine(k) for contact { normal_force = k * 1 N }");
    let d = expect(
        &src,
        "E0508",
        "parameter `k` needs a type or a default",
        "k",
    );
    assert!(help(&d).contains("k: N/m"));
}

#[test]
fn e0509_output_read_before_set() {
    let src =
        with_contact_law("law mine for contact { let f = normal_force\n normal_force = 1 N }");
    expect(
        &src,
        "E0509",
        "`normal_force` is read before it is set",
        "normal_force",
    );
}

#[test]
fn e0510_state_inside_a_branch() {
    let src = with_contact_law(
        "law mine for contact { if overlap > 0 m { state s: m = 0 }\n normal_force = 0 N }",
    );
    expect(
        &src,
        "E0510",
        "`state` must be declared at the top level",
        "state s: m = 0",
    );
}

#[test]
fn e0511_state_in_a_drag_law() {
    let src = replace(
        &base_plus(
            "fluid air { density = 1.2 kg/m^3, viscosity = 1.8e-5 Pa*s, cells = (6, 6, 30) }\n\
             coupling unresolved { fluid = air, drag = mydrag, fluid_dt = 50 * dt }\n\
             law mydrag for drag { state s: m = 0\n drag_coefficient = 1 }",
        ),
        "case t",
        "case t",
    );
    let d = expect(
        &src,
        "E0511",
        "drag laws have no per-contact state",
        "state s: m = 0",
    );
    assert!(help(&d).contains("only contact laws"));
}

#[test]
fn e0512_state_initial_value_not_constant() {
    let src =
        with_contact_law("law mine for contact { state s: m = overlap\n normal_force = 0 N }");
    expect(
        &src,
        "E0512",
        "the initial value of a state must be a constant",
        "overlap",
    );
}

// ------------------------------------------------------------------ E06xx: schedule

#[test]
fn e0601_schedule_never_runs() {
    let src = base_with("    run 0.1 s\n", "");
    let d = expect(
        &src,
        "E0601",
        "the schedule never runs",
        schedule_text(&src),
    );
    assert_eq!(help(&d), "add `run 0.1 s`");
    let src = base_with(&BASE[BASE.find("schedule {").unwrap()..], "");
    expect(&src, "E0601", "the case has no schedule", "");
}

#[test]
fn e0602_unknown_action() {
    let src = base_with("write vtk", "wirte vtk");
    let d = expect(&src, "E0602", "unknown action `wirte`", "wirte");
    assert_eq!(help(&d), "did you mean `write`?");
    let src = base_with("write vtk", "write vtx");
    expect(&src, "E0602", "unknown output format `vtx`", "vtx");
}

#[test]
fn e0603_unknown_quantity() {
    let src = base_with(
        "every 10 ms: write vtk \"out\"",
        "every 1 ms: record kinetic_enrgy -> \"e.csv\"",
    );
    let d = expect(
        &src,
        "E0603",
        "unknown quantity `kinetic_enrgy`",
        "kinetic_enrgy",
    );
    assert_eq!(help(&d), "did you mean `kinetic_energy`?");
}

#[test]
fn e0605_no_time_step() {
    let src = base_with("    dt = dt\n", "");
    let d = expect(
        &src,
        "E0605",
        "the schedule has no time step",
        schedule_text(&src),
    );
    assert!(help(&d).contains("dt = 10 us"));
}

/// Two outputs that write one file: the second is refused, labelled with the first; the
/// paths compare as the files they name (`./e.csv` is `e.csv`, a VTK prefix `f` writes
/// `f.pvd`, a checkpoint `r` writes `r.ckpt`), and no output may write the run's summary.
#[test]
fn e0606_two_outputs_write_one_file() {
    let src = base_with(
        "every 10 ms: write vtk \"out\"",
        "every 1 ms: record kinetic_energy -> \"e.csv\"\n    every 2 ms: record time -> \"./e.csv\"",
    );
    let c = check(&src);
    let d = expect_in(
        &src,
        &c,
        "E0606",
        "two outputs write `e.csv`",
        "\"./e.csv\"",
    );
    assert_eq!(d.labels.len(), 2);
    assert_eq!(
        src.get(d.labels[1].span.start..d.labels[1].span.end),
        Some("\"e.csv\"")
    );
    assert!(!d.labels[1].primary);
    let src = base_with(
        "every 10 ms: write vtk \"out\"",
        "every 10 ms: write vtk \"f\", record time -> \"f.pvd\"",
    );
    expect(&src, "E0606", "two outputs write `f.pvd`", "\"f.pvd\"");
    let src = base_with(
        "every 10 ms: write vtk \"out\"",
        "every 10 ms: record time -> \"summary.json\"",
    );
    expect(
        &src,
        "E0606",
        "`summary.json` is the run's summary",
        "\"summary.json\"",
    );
    // Different files are fine.
    let src = base_with(
        "every 10 ms: write vtk \"out\"",
        "every 10 ms: write vtk \"out\", record time -> \"a/e.csv\", checkpoint \"out\"",
    );
    assert!(!check(&src).diagnostics.iter().any(|d| d.code == "E0606"));
}

/// A study's values are checked as `--set` would check them: a value the case cannot take
/// is an error at the value, labelled where the case uses it; the study's name is kept.
#[test]
fn a_study_value_out_of_range_is_an_error_at_the_value() {
    let src = base_with(
        "pair glass ~ glass { law = hertz_mindlin, restitution = 0.5, friction = 0.5 }",
        "param e = 0.5\npair glass ~ glass { law = hertz_mindlin, restitution = e, friction = 0.5 }",
    );
    let src = format!(
        "{src}study sweep {{\n    vary {{ e = [0.2, 0.5, 1.5] }}\n    measure = [kinetic_energy_final_j]\n}}\n"
    );
    let c = check(&src);
    let d = expect_in(
        &src,
        &c,
        "E0301",
        "study `sweep` sets `e` = 1.5: `restitution` must be in (0, 1]; this is 1.5",
        "1.5",
    );
    assert_eq!(
        src.get(d.labels[1].span.start..d.labels[1].span.end),
        Some("e")
    );
    assert!(c.scene.is_none());
    // In range: the case checks clean and names its study.
    let ok = src.replace("1.5]", "0.8]");
    let c = check(&ok);
    assert!(c.diagnostics.is_empty(), "{}", listing(&ok, &c));
    assert_eq!(c.studies, vec!["sweep".to_string()]);
}

/// An output path is relative to the output folder and stays in it.
#[test]
fn e0207_an_output_path_outside_the_output_folder() {
    for path in ["../up/f", "/tmp/abs.csv", "a/../../b"] {
        let src = base_with("write vtk \"out\"", &format!("write vtk \"{path}\""));
        let d = expect(
            &src,
            "E0207",
            "an output path must stay inside the output folder",
            &format!("\"{path}\""),
        );
        assert!(help(&d).contains("--out"));
    }
}

// ------------------------------------------------------------------ E07xx: --set overrides

fn check_set(name: &str, value: &str) -> Checked {
    check_with(
        BASE,
        &Options {
            overrides: vec![(name.into(), value.into())],
            ..Default::default()
        },
    )
}

#[test]
fn override_that_works() {
    let c = check_set("count", "5000");
    assert!(
        c.override_diagnostics.is_empty() && c.diagnostics.is_empty(),
        "{}",
        listing(BASE, &c)
    );
    let scene = c.scene.expect("scene");
    let n = match &scene.groups[0].placement {
        dem_runtime::scene::Placement::Lattice { count, .. } => *count,
        other => panic!("{other:?}"),
    };
    assert_eq!(n, 5000);
}

#[test]
fn e0701_unknown_parameter() {
    let c = check_set("cont", "5000");
    assert!(c.scene.is_none() && c.has_errors());
    let (text, d) = &c.override_diagnostics[0];
    assert_eq!(text, "cont=5000");
    assert_eq!(d.code, "E0701");
    assert!(
        d.message.contains("the case has no parameter `cont`"),
        "{d:?}"
    );
    assert_eq!(&text[d.span().start..d.span().end], "cont");
    assert_eq!(help(d), "did you mean `count`?");
}

#[test]
fn e0702_override_of_the_wrong_dimension() {
    let c = check_set("dt", "5");
    let (text, d) = c
        .override_diagnostics
        .iter()
        .find(|(_, d)| d.code == "E0702")
        .unwrap_or_else(|| panic!("{}", listing(BASE, &c)));
    assert_eq!(text, "5");
    assert!(
        d.message
            .contains("`--set dt` gives a number, but the parameter is a time (s)"),
        "{d:?}"
    );
    assert_eq!(&text[d.span().start..d.span().end], "5");
    // A bare 0 fits any dimension, as in a field: it passes the kind check (and `dt` then
    // meets its own range).
    let c = check_set("dt", "0");
    assert!(
        !c.override_diagnostics
            .iter()
            .any(|(_, d)| d.code == "E0702"),
        "{}",
        listing(BASE, &c)
    );
    assert!(
        c.diagnostics.iter().any(|d| d.code == "E0301"),
        "{}",
        listing(BASE, &c)
    );
    // A syntax error in the override is reported against the override's text.
    let c = check_set("count", "5 +");
    let (text, d) = &c.override_diagnostics[0];
    assert_eq!((text.as_str(), d.code), ("5 +", "E0001"));
    // A unit error in the override too, and it does not leak into the file's diagnostics.
    let c = check_set("dt", "5 uss");
    let (text, d) = &c.override_diagnostics[0];
    assert_eq!(d.code, "E0101");
    assert_eq!(&text[d.span().start..d.span().end], "uss");
    assert!(
        c.diagnostics.iter().all(|d| d.code != "E0101"),
        "{}",
        listing(BASE, &c)
    );
}

// ------------------------------------------------------------------ warnings

fn expect_warning(src: &str, code: &str, message: &str, at: &str) -> Diagnostic {
    let c = check(src);
    let d = expect_in(src, &c, code, message, at);
    assert!(!d.is_error(), "{code} is a warning");
    // A warning alone does not stop the case.
    if !c.diagnostics.iter().any(|d| d.is_error()) {
        assert!(c.scene.is_some(), "{}", listing(src, &c));
    }
    d
}

#[test]
fn w0001_unused() {
    let src = base_plus("material steel { density = 7800 kg/m^3, young = 200 GPa, poisson = 0.3 }");
    expect_warning(&src, "W0001", "material `steel` is never used", "steel");
    let src = base_plus("shape big = sphere { radius = 2 mm }");
    expect_warning(&src, "W0001", "shape `big` is never used", "big");
    let src = base_plus("law spare for contact { normal_force = 0 N }");
    expect_warning(&src, "W0001", "law `spare` is never used", "spare");
}

#[test]
fn w0003_pair_parameter_the_law_ignores() {
    let src = base_with(
        "friction = 0.5 }",
        "friction = 0.5, rolling_friction = 0.1 }",
    );
    expect_warning(
        &src,
        "W0003",
        "law `hertz_mindlin` does not use `rolling_friction`",
        "rolling_friction",
    );
}

#[test]
fn w0004_no_particles() {
    let start = BASE.find("particles beads").unwrap();
    let end = BASE.find("schedule").unwrap();
    let src = base_with(&BASE[start..end], "");
    let c = check(&src);
    let d = expect_in(&src, &c, "W0004", "the case declares no particles", "");
    assert!(!d.is_error());
}

/// A lattice tighter than the particles' bounding diameter is an error, as the engine
/// refuses it (W0101 before, which `check` passed and `run` refused); random placement is
/// limited on the bounding spheres' volume, which the engine keeps apart.
#[test]
fn e0303_overlapping_lattice_and_random_fill_of_bounding_spheres() {
    let src = base_with("spacing = 2.2 mm", "spacing = 1.5 mm");
    let d = expect(
        &src,
        "E0303",
        "lattice spacing 1.5 mm is less than the particle's bounding diameter 2 mm",
        "1.5 mm",
    );
    assert!(help(&d).contains("at least 2 mm"));
    // A clump's size here is about its frame's origin, not its centre of mass as `run`'s:
    // a warning.
    let src = base_with("spacing = 2.2 mm", "spacing = 3 mm").replace(
        "shape bead = sphere { radius = 1 mm }",
        "shape bead = clump { sphere { center = (0, 0, 0) mm, radius = 1 mm }, sphere { center = (1, 0, 0) mm, radius = 1 mm } }",
    );
    expect_warning(
        &src,
        "W0101",
        "lattice spacing 3 mm is less than the particle size 4 mm",
        "3 mm",
    );
    // Ellipsoids of 3 : 1 : 1 at 20 % of their volume are 60 % of their bounding spheres'.
    let n = (0.2 * 0.06 * 0.06 * 0.3 / (4.0 / 3.0 * std::f64::consts::PI * 3e-9)) as u64;
    let src = base_with(
        "lattice { spacing = 2.2 mm, margin = 1.1 mm, count = count }",
        &format!("random {{ count = {n}, seed = 1 }}"),
    );
    let src = src.replace(
        "shape bead = sphere { radius = 1 mm }",
        "shape bead = ellipsoid { semi_axes = (3, 1, 1) mm }",
    );
    expect(
        &src,
        "E0303",
        "particles' bounding spheres would fill",
        &n.to_string(),
    );
}

#[test]
fn w0201_event_after_the_end() {
    let src = replace(
        &base_plus(
            "wall gate = plane { point = (0, 0, 100) mm, normal = (0, 0, 1), material = glass }",
        ),
        "    run 0.1 s\n",
        "    run 0.1 s\n    at 1 s: remove gate\n",
    );
    // The label is the `at` statement, not the whole schedule.
    expect_warning(
        &src,
        "W0201",
        "an event at 1 s is after the end of the run (0.1 s)",
        "at 1 s: remove gate",
    );
}

/// A wall removed twice (by two events, or by an event after its own `remove_at`): said at
/// the second removal, with both times.
#[test]
fn w0203_a_wall_removed_twice() {
    let src = replace(
        &base_plus(
            "wall gate = plane { point = (0, 0, 100) mm, normal = (0, 0, 1), material = glass }",
        ),
        "    run 0.1 s\n",
        "    run 0.1 s\n    at 5 ms: remove gate\n    at 6 ms: remove gate\n",
    );
    let d = expect_warning(
        &src,
        "W0203",
        "wall `gate` is removed twice (at 0.005 s and at 0.006 s); it is gone after the first",
        "gate",
    );
    assert!(d.span().start > src.find("6 ms").unwrap());
    let src = replace(
        &base_plus(
            "wall gate = plane { point = (0, 0, 100) mm, normal = (0, 0, 1), material = glass, remove_at = 2 ms }",
        ),
        "    run 0.1 s\n",
        "    run 0.1 s\n    at 5 ms: remove gate\n",
    );
    expect_warning(&src, "W0203", "(at 0.002 s and at 0.005 s)", "gate");
}

/// A run that is not a whole number of steps is rounded up to one: said when that runs more
/// than 1 % past the end, with the run and the time step labelled and the figures in six
/// digits.
#[test]
fn w0202_run_not_a_whole_number_of_steps() {
    let src = base_with("run 0.1 s", "run 10 us");
    let src = replace(&src, "param dt = 10 us", "param dt = 7 us");
    let d = expect_warning(
        &src,
        "W0202",
        "the run (1e-5 s) is not a whole number of steps of dt = 7e-6 s: it runs 2 steps, to 1.4e-5 s",
        "run 10 us",
    );
    assert_eq!(
        src.get(d.labels[1].span.start..d.labels[1].span.end),
        Some("dt = dt")
    );
    let src = base_with("run 0.1 s", "run 1 ms");
    let src = replace(&src, "param dt = 10 us", "param dt = 1 s");
    expect_warning(&src, "W0202", "it runs 1 step, to 1 s", "run 1 ms");
    // Sums of runs that are whole numbers of steps, up to rounding, are fine, and so is a
    // long run that ends within a step of its end (under 1 %).
    let src = base_with("run 0.1 s", "run 0.1 s\n    run 0.2 s");
    assert!(!check(&src).diagnostics.iter().any(|d| d.code == "W0202"));
    let src = replace(&src, "param dt = 10 us", "param dt = 7 us");
    assert!(!check(&src).diagnostics.iter().any(|d| d.code == "W0202"));
}

//! The law type checker: dimensions, outputs on every path, names, state.

use dem_compiler::laws::{check_law, CheckedLaw, LawKind, Ty};
use dem_compiler::units::Dim;
use dem_grammar::ast::Item;
use dem_grammar::Diagnostic;

const LENGTH: Dim = Dim::of(0, 1, 0, 0);

/// Parses `src` (one law) and checks it.
fn check(src: &str) -> Result<CheckedLaw, Vec<Diagnostic>> {
    let file =
        dem_grammar::parse(src).unwrap_or_else(|d| panic!("{}", d.render("law.dem", src, false)));
    let laws: Vec<_> = file
        .items
        .iter()
        .filter_map(|i| match i {
            Item::Law(l) => Some(l),
            _ => None,
        })
        .collect();
    assert_eq!(laws.len(), 1, "one law expected in:\n{src}");
    check_law(laws[0])
}

fn listing(src: &str, ds: &[Diagnostic]) -> String {
    ds.iter()
        .map(|d| {
            format!(
                "  {} {:?} at {:?}\n",
                d.code,
                d.message,
                &src[d.span().start..d.span().end]
            )
        })
        .collect()
}

fn ok(src: &str) -> CheckedLaw {
    check(src).unwrap_or_else(|ds| panic!("law should check:\n{src}\n{}", listing(src, &ds)))
}

/// The law fails with a diagnostic of `code` whose message contains `message` and whose
/// primary span covers exactly `at`.
fn fails(src: &str, code: &str, message: &str, at: &str) -> Diagnostic {
    let ds = match check(src) {
        Ok(_) => panic!("law should fail with {code}:\n{src}"),
        Err(ds) => ds,
    };
    let d = ds
        .iter()
        .find(|d| d.code == code && d.message.contains(message))
        .unwrap_or_else(|| {
            panic!(
                "no {code} {message:?} for:\n{src}\ngot:\n{}",
                listing(src, &ds)
            )
        });
    assert_eq!(
        &src[d.span().start..d.span().end],
        at,
        "{code} points at the wrong text:\n{}",
        listing(src, &ds)
    );
    d.clone()
}

/// A contact law around `body`.
fn contact(body: &str) -> String {
    format!("law l for contact {{\n{body}\n}}\n")
}

fn labels<'a>(src: &'a str, d: &Diagnostic) -> Vec<&'a str> {
    d.labels
        .iter()
        .map(|l| &src[l.span.start..l.span.end])
        .collect()
}

// ------------------------------------------------------------------ the examples of DESIGN.md

#[test]
fn design_spring_dashpot() {
    let l = ok(r#"
law spring_dashpot(k: N/m = 1e4 N/m, e = 0.5) for contact {
    let zeta = -ln(e) / sqrt(pi^2 + ln(e)^2)
    let c = 2 * zeta * sqrt(k * reduced_mass)
    normal_force = k * overlap + c * overlap_rate            // N, along the normal
}
"#);
    assert_eq!(l.kind, LawKind::Contact);
    assert_eq!(l.params.len(), 2);
    assert_eq!(l.params[0].ty, Ty::Scalar(Dim::of(1, 0, -2, 0)));
    assert_eq!(l.params[1].ty, Ty::Scalar(Dim::NONE));
    assert_eq!(l.params[1].default, Some(0.5));
    assert!(l.states.is_empty());
    let reads: Vec<&str> = l.reads.iter().map(|s| s.as_str()).collect();
    assert_eq!(reads, ["overlap", "overlap_rate", "reduced_mass"]);
    assert_eq!(l.writes.iter().collect::<Vec<_>>(), ["normal_force"]);
}

#[test]
fn design_hertz_mindlin() {
    let l = ok(r#"
law hertz_mindlin for contact {
    state shear: Vec3 m = 0
    let a  = sqrt(reduced_radius * overlap)
    let sn = 2 * young_eff * a
    let st = 8 * shear_eff * a
    let beta = ln(restitution) / sqrt(ln(restitution)^2 + pi^2)
    let gn = -2 * sqrt(5/6) * beta * sqrt(sn * reduced_mass)
    normal_force = max(0 N, 2/3 * sn * overlap + gn * overlap_rate)   // overlap_rate > 0 approaching
    shear = tangent_part(shear, normal) + tangential_velocity * dt
    let gt = -2 * sqrt(5/6) * beta * sqrt(st * reduced_mass)
    let ft = -st * shear - gt * tangential_velocity
    let cap = friction * abs(normal_force)
    if norm(ft) > cap { ft = cap * unit(ft); shear = -(ft + gt * tangential_velocity) / st }
    tangential_force = ft
}
"#);
    assert_eq!(l.states.len(), 1);
    assert_eq!(l.states[0].ty, Ty::Vec3(LENGTH));
    assert!(l.writes.contains("tangential_force"));
    assert!(
        l.reads.contains("friction") && l.reads.contains("restitution") && l.reads.contains("dt")
    );
}

#[test]
fn design_schiller_naumann() {
    let l = ok(r#"
law schiller_naumann for drag {
    drag_coefficient = if reynolds < 1000 { 24 / reynolds * (1 + 0.15 * reynolds^0.687) } else { 0.44 }
}
"#);
    assert_eq!(l.kind, LawKind::Drag);
    assert!(l.states.is_empty());
}

#[test]
fn rational_powers_of_dimensions() {
    // overlap^1.5 is m^(3/2); a stiffness in N/m^1.5 makes it a force.
    ok(&contact("normal_force = 1e5 N/m^1.5 * overlap^1.5"));
    ok(&contact("normal_force = 1e5 N/m^(3/2) * sqrt(overlap)^3"));
    ok(&contact("normal_force = 1e5 N/m^1.5 * pow(overlap, 3/2)"));
    fails(
        &contact("normal_force = 1e5 N/m^1.5 * overlap^1.4"),
        "E0111",
        "`normal_force` must be a force (N)",
        "1e5 N/m^1.5 * overlap^1.4",
    );
}

// ------------------------------------------------------------------ dimension errors

#[test]
fn adding_a_length_and_a_time() {
    let src = contact("let x = 1 mm + 1 s\nnormal_force = 0 N");
    let d = fails(&src, "E0110", "cannot add length (m) and time (s)", "1 s");
    assert_eq!(labels(&src, &d), ["1 s", "1 mm"]);
}

#[test]
fn one_error_not_a_cascade() {
    let src = contact("normal_force = (1 mm + 1 s) * 1 N/m");
    let ds = check(&src).unwrap_err();
    assert_eq!(ds.len(), 1, "{}", listing(&src, &ds));
}

#[test]
fn normal_force_must_be_a_force() {
    let src = contact("normal_force = overlap");
    let d = fails(
        &src,
        "E0111",
        "`normal_force` must be a force (N), but this is a length (m)",
        "overlap",
    );
    assert_eq!(labels(&src, &d), ["overlap", "normal_force"]);
    fails(
        &contact("normal_force = 1 N\ntangential_force = 1 N"),
        "E0111",
        "must be a vector of force (N)",
        "1 N",
    );
}

#[test]
fn exp_of_a_length() {
    let d = fails(
        &contact("normal_force = 1 N * exp(overlap)"),
        "E0112",
        "`exp` needs a dimensionless argument, not a length (m)",
        "overlap",
    );
    assert!(d.help.unwrap().contains("reference value"));
    fails(
        &contact("normal_force = 1 N * ln(overlap_rate)"),
        "E0112",
        "`ln` needs a dimensionless argument",
        "overlap_rate",
    );
    ok(&contact("normal_force = 1 N * exp(overlap / 1 mm)"));
}

#[test]
fn dimensional_exponent() {
    fails(
        &contact("normal_force = 1 N * 2^overlap"),
        "E0112",
        "an exponent must be dimensionless, not a length (m)",
        "overlap",
    );
}

#[test]
fn non_constant_exponent_on_a_dimensional_base() {
    let src = contact("normal_force = 1 N/m * overlap^restitution");
    let d = fails(
        &src,
        "E0113",
        "a length (m) can only be raised to a constant power",
        "restitution",
    );
    assert_eq!(labels(&src, &d), ["restitution", "overlap"]);
    // A dimensionless base may take any dimensionless power.
    ok(&contact(
        "normal_force = 1 N * (overlap / 1 mm)^restitution",
    ));
    // A constant that is not a simple fraction.
    fails(
        &contact("normal_force = 1 N/m * overlap^pi"),
        "E0113",
        "cannot raise a length (m) to the power",
        "pi",
    );
}

#[test]
fn vectors_and_scalars() {
    fails(
        &contact("normal_force = 1 N\nlet v = normal * normal"),
        "E0114",
        "cannot multiply two vectors",
        "normal * normal",
    );
    fails(
        &contact("normal_force = 1 N\nlet v = normal + 1"),
        "E0114",
        "cannot add a dimensionless vector and a dimensionless",
        "normal + 1",
    );
    fails(
        &contact("normal_force = 1 N * norm(overlap)"),
        "E0114",
        "`norm` needs a vector",
        "overlap",
    );
    fails(
        &contact("normal_force = 1 N\nlet v = (1 m, 1 s, 0)"),
        "E0110",
        "vector components must share a dimension",
        "1 s",
    );
    fails(
        &contact("normal_force = 1 N\nlet v = (1, 2) m"),
        "E0114",
        "a vector has 3 components, not 2",
        "(1, 2) m",
    );
    ok(&contact("normal_force = 1 N * dot(normal, unit(tangential_velocity))\ntangential_force = cross(normal, (0, 0, 1) N)"));
}

#[test]
fn conditions_and_branches() {
    fails(
        &contact("normal_force = if overlap { 1 N } else { 0 N }"),
        "E0117",
        "a condition must be a comparison or truth value, not a length (m)",
        "overlap",
    );
    fails(
        &contact("normal_force = if overlap > 0 m { 1 N } else { 1 m }"),
        "E0110",
        "the branches of this `if` differ",
        "1 m",
    );
    fails(
        &contact("normal_force = if overlap > 1 s { 1 N } else { 0 N }"),
        "E0110",
        "cannot compare length (m) and time (s)",
        "1 s",
    );
    ok(&contact("normal_force = if overlap > 0 m && overlap_rate > 0 m/s { 1 N } else if overlap > 1 mm { 2 N } else { 0 }"));
}

#[test]
fn declared_types() {
    fails(
        &contact("let k: N/m = 1 N\nnormal_force = k * overlap"),
        "E0111",
        "`k` is declared as stiffness (N/m) but its value is a force (N)",
        "1 N",
    );
    fails(
        "law l(k: N/m = 1 m) for contact { normal_force = k * overlap }",
        "E0111",
        "default of `k` is a length (m), but the parameter is declared as stiffness (N/m)",
        "1 m",
    );
    fails(
        "law l(k: mm = 1 mm) for contact { normal_force = 1 N }",
        "E0118",
        "`mm` is not an SI unit",
        "mm",
    );
    fails(
        "law l(v: Vec3 m = 0) for contact { normal_force = 1 N }",
        "E0508",
        "law parameters are scalars",
        "v: Vec3 m = 0",
    );
    fails(
        &contact("let x = 1 N\nx = 1 m\nnormal_force = x"),
        "E0111",
        "`x` is a force (N), but the new value is a length (m)",
        "1 m",
    );
}

// ------------------------------------------------------------------ names

#[test]
fn unknown_input_with_the_kind_hint() {
    let d = fails(
        &contact("normal_force = 1 N * reynolds"),
        "E0501",
        "unknown name `reynolds` in a contact law",
        "reynolds",
    );
    assert_eq!(
        d.help.as_deref(),
        Some("`reynolds` is an input of drag laws, not of contact laws")
    );
    let d = fails(
        "law d for drag { drag_coefficient = overlap / 1 m }",
        "E0501",
        "unknown name `overlap` in a drag law",
        "overlap",
    );
    assert_eq!(
        d.help.as_deref(),
        Some("`overlap` is an input of contact laws, not of drag laws")
    );
    let d = fails(
        &contact("normal_force = 1 N/m * overlapp"),
        "E0501",
        "unknown name `overlapp`",
        "overlapp",
    );
    assert_eq!(d.help.as_deref(), Some("did you mean `overlap`?"));
    let d = fails(
        &contact("normal_force = 1 N * zzzzzz"),
        "E0501",
        "unknown name `zzzzzz`",
        "zzzzzz",
    );
    assert!(d
        .help
        .unwrap()
        .starts_with("inputs of contact laws: overlap, overlap_rate"));
}

#[test]
fn lets_are_scoped_to_their_block() {
    fails(
        &contact("if overlap > 0 m { let f = 1 N }\nnormal_force = f"),
        "E0501",
        "unknown name `f`",
        "f",
    );
    fails(
        &contact("let f = 1 N\nlet f = 2 N\nnormal_force = f"),
        "E0506",
        "`f` is already defined",
        "f",
    );
    fails(
        &contact("let normal_force = 1 N"),
        "E0506",
        "`normal_force` is an output",
        "normal_force",
    );
    fails(
        "law l(overlap = 1) for contact { normal_force = 1 N }",
        "E0506",
        "`overlap` is already an input of contact laws",
        "overlap",
    );
    fails(
        "law l(normal_force = 1 N) for contact { normal_force = 1 N }",
        "E0506",
        "`normal_force` is an output of contact laws",
        "normal_force",
    );
}

#[test]
fn unknown_law_kind() {
    let d = fails(
        "law l for contcat { normal_force = 1 N }",
        "E0505",
        "unknown law kind `contcat`",
        "contcat",
    );
    assert!(d.help.unwrap().starts_with("did you mean `contact`?"));
}

#[test]
fn unknown_function() {
    let d = fails(
        &contact("normal_force = 1 N * sqr(overlap / 1 m)"),
        "E0116",
        "unknown function `sqr`",
        "sqr",
    );
    assert_eq!(d.help.as_deref(), Some("did you mean `sqrt`?"));
    fails(
        &contact("normal_force = max(1 N)"),
        "E0115",
        "`max` needs at least two arguments",
        "max(1 N)",
    );
    fails(
        &contact("normal_force = 1 N * sqrt(1, 2)"),
        "E0115",
        "`sqrt` takes 1 argument, not 2",
        "sqrt(1, 2)",
    );
    fails(
        &contact("normal_force = max(1 N, 1 m)"),
        "E0110",
        "cannot take the `max` of force (N) and length (m)",
        "1 m",
    );
    // N·m is named as what it is in a law, a torque as often as an energy.
    fails(
        &contact("normal_force = max(1 N, 1 J)"),
        "E0110",
        "cannot take the `max` of force (N) and energy or torque (J or N*m)",
        "1 J",
    );
}

// ------------------------------------------------------------------ outputs and assignment

#[test]
fn required_output_never_set() {
    let src = contact("let x = overlap");
    let d = fails(
        &src,
        "E0502",
        "contact law `l` never sets `normal_force`",
        "l",
    );
    assert!(d.help.unwrap().contains("force (N)"));
    fails(
        "law s for lift { let x = 1 }",
        "E0502",
        "lift law `s` never sets `lift_force`",
        "s",
    );
    fails(
        "law d for drag { let x = 1 }",
        "E0502",
        "drag law `d` must set `drag_coefficient` or `drag_force` on every path",
        "d",
    );
}

#[test]
fn required_output_unset_on_one_branch() {
    fails(
        &contact("if overlap > 0 m { normal_force = 1 N }"),
        "E0502",
        "`normal_force` is not set on every path through the law",
        "l",
    );
    fails(&contact("if overlap > 0 m { normal_force = 1 N } else if overlap > 1 m { let x = 1 } else { normal_force = 0 N }"), "E0502", "not set on every path", "l");
    ok(&contact(
        "if overlap > 0 m { normal_force = 1 N } else { normal_force = 0 N }",
    ));
    ok(&contact("if overlap > 0 m { normal_force = 1 N } else if overlap > 1 m { normal_force = 2 N } else { normal_force = 0 N }"));
    ok(&contact(
        "normal_force = 0 N\nif overlap > 0 m { normal_force = 1 N }",
    ));
    fails(
        "law d for drag { if reynolds > 1 { drag_coefficient = 1 } }",
        "E0502",
        "must set `drag_coefficient` or `drag_force` on every path",
        "d",
    );
    fails(
        "law d for drag { if reynolds > 1 { drag_coefficient = 1 } else { drag_force = (0, 0, 0) N } }",
        "E0502",
        "either `drag_coefficient` or `drag_force`, not both",
        "d",
    );
}

#[test]
fn output_read_before_set() {
    let d = fails(
        &contact("let f = normal_force\nnormal_force = 1 N"),
        "E0509",
        "`normal_force` is read before it is set",
        "normal_force",
    );
    assert!(d.help.unwrap().contains("earlier"));
    fails(
        &contact(
            "if overlap > 0 m { normal_force = 1 N }\nlet f = normal_force\nnormal_force = 1 N",
        ),
        "E0509",
        "read before it is set",
        "normal_force",
    );
    ok(&contact("normal_force = 1 N\nlet f = 2 * normal_force"));
}

#[test]
fn assignment_to_an_input_or_parameter() {
    let d = fails(
        &contact("overlap = 1 m\nnormal_force = 1 N"),
        "E0503",
        "cannot assign to `overlap`: it is an input",
        "overlap",
    );
    assert_eq!(
        d.help.as_deref(),
        Some("declare a new value: `let my_overlap = …`")
    );
    fails(
        "law l(k = 1 N) for contact { k = 2 N\nnormal_force = k }",
        "E0503",
        "cannot assign to `k`: it is a parameter",
        "k",
    );
    let d = fails(
        &contact("normal_forse = 1 N"),
        "E0503",
        "`normal_forse` is not an output, a `let` or a `state`",
        "normal_forse",
    );
    assert_eq!(d.help.as_deref(), Some("did you mean `normal_force`?"));
}

#[test]
fn parameter_needs_a_type_or_default() {
    fails(
        "law l(k) for contact { normal_force = 1 N }",
        "E0508",
        "parameter `k` needs a type or a default",
        "k",
    );
    fails(
        "law l(k = \"x\") for contact { normal_force = 1 N }",
        "E0508",
        "a parameter default must be a number, not a string",
        "\"x\"",
    );
}

// ------------------------------------------------------------------ state

#[test]
fn state_inside_an_if() {
    fails(
        &contact("normal_force = 1 N\nif overlap > 0 m { state s: m = 0 }"),
        "E0510",
        "`state` must be declared at the top level of the law body",
        "state s: m = 0",
    );
}

#[test]
fn state_in_a_drag_law() {
    let d = fails(
        "law d for drag { state s: m = 0\ndrag_coefficient = 1 }",
        "E0511",
        "drag laws have no per-contact state",
        "state s: m = 0",
    );
    assert_eq!(
        d.help.as_deref(),
        Some("only contact laws keep state between steps")
    );
    fails(
        "law s for lift { state s: m = 0\nlift_force = (0, 0, 0) N }",
        "E0511",
        "lift laws have no per-contact state",
        "state s: m = 0",
    );
}

#[test]
fn state_initial_value() {
    fails(
        &contact("state s: m = overlap\nnormal_force = 1 N"),
        "E0512",
        "the initial value of a state must be a constant",
        "overlap",
    );
    fails(
        &contact("state s: m = 2 * overlap\nnormal_force = 1 N"),
        "E0512",
        "must be a constant",
        "2 * overlap",
    );
    fails(
        &contact("state s: Vec3 m = 1 s\nnormal_force = 1 N"),
        "E0111",
        "state `s` is vector of length (m) but its initial value is a time (s)",
        "1 s",
    );
    let l = ok(&contact(
        "state s: Vec3 m = (0, 0, 1) mm\nstate n: 1 = 0\nnormal_force = 1 N",
    ));
    assert_eq!(
        l.states.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
        ["s", "n"]
    );
    assert_eq!(l.states[1].ty, Ty::Scalar(Dim::NONE));
}

#[test]
fn every_error_of_a_law_is_reported() {
    let src =
        contact("let a = 1 mm + 1 s\nlet b = exp(overlap)\noverlap = 1 m\nstate s: m = overlap");
    let ds = check(&src).unwrap_err();
    let codes: Vec<&str> = ds.iter().map(|d| d.code).collect();
    for c in ["E0110", "E0112", "E0503", "E0512", "E0502"] {
        assert!(codes.contains(&c), "missing {c}:\n{}", listing(&src, &ds));
    }
}

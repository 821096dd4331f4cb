//! Dimensions with rational exponents, unit conversion to SI, unit suggestions, and the
//! stdlib laws (all of them check, all of them are embedded).

use dem_compiler::eval::{eval, CVal, NoEnv};
use dem_compiler::units::{did_you_mean, lookup, resolve, Dim, Ratio};
use std::f64::consts::PI;

const ONE: Dim = Dim::NONE;
const LENGTH: Dim = Dim::of(0, 1, 0, 0);
const MASS: Dim = Dim::of(1, 0, 0, 0);
const TIME: Dim = Dim::of(0, 0, 1, 0);
const FREQ: Dim = Dim::of(0, 0, -1, 0);
const PRESSURE: Dim = Dim::of(1, -1, -2, 0);
const VOLUME: Dim = Dim::of(0, 3, 0, 0);

fn r(n: i64, d: i64) -> Ratio {
    Ratio::new(n, d).unwrap()
}

/// The value of a constant expression such as `2.2 mm`, in SI, with its dimension.
fn si(text: &str) -> (f64, Dim) {
    let e = dem_grammar::parse_expr(text).unwrap_or_else(|d| panic!("{text}: {d}"));
    match eval(&e, &NoEnv).unwrap_or_else(|d| panic!("{text}: {d}")) {
        CVal::Num(x, d) => (x, d),
        other => panic!("{text}: {other:?}"),
    }
}

fn assert_si(text: &str, want: f64, dim: Dim) {
    let (x, d) = si(text);
    assert_eq!(d, dim, "dimension of {text}");
    assert!(
        (x - want).abs() <= 1e-12 * want.abs(),
        "{text} = {x}, want {want}"
    );
}

/// The diagnostic for a unit that does not resolve.
fn unit_error(text: &str) -> dem_grammar::Diagnostic {
    let e = dem_grammar::parse_expr(text).unwrap_or_else(|d| panic!("{text}: {d}"));
    match &e.kind {
        dem_grammar::ast::ExprKind::Number { unit: Some(u), .. } => resolve(u).expect_err(text),
        other => panic!("{text}: {other:?}"),
    }
}

// ------------------------------------------------------------------ rationals and dimensions

#[test]
fn ratios_are_normalised() {
    assert_eq!(r(2, 4), r(1, 2));
    assert_eq!(r(3, -6), r(-1, 2));
    assert_eq!(r(0, 5), Ratio::ZERO);
    assert_eq!(r(1, 2).den, 2);
    assert!(Ratio::new(1, 0).is_none());
    assert_eq!(r(1, 2).add(r(1, 3)), Some(r(5, 6)));
    assert_eq!(r(2, 3).mul(r(3, 4)), Some(r(1, 2)));
    assert_eq!(r(1, 2).neg(), r(-1, 2));
    assert_eq!(r(-3, 4).to_string(), "(-3/4)");
    assert_eq!(Ratio::int(3).to_string(), "3");
}

#[test]
fn ratios_out_of_range_are_none() {
    assert!(Ratio::new(2_000_000, 1).is_none());
    assert!(Ratio::new(1, 2_000_000).is_none());
    assert!(Ratio::new(i64::MIN, 1).is_none(), "no overflow on i64::MIN");
    assert!(Ratio::new(5, i64::MIN).is_none());
    assert_eq!(Ratio::new(i64::MIN, i64::MIN), Some(Ratio::ONE));
    assert!(r(999_999, 1).add(r(999_999, 1)).is_none());
    assert!(r(1, 999_983).add(r(1, 999_979)).is_none());
    assert!(r(1_000_000, 1).mul(r(1_000_000, 1)).is_none());
}

#[test]
fn ratio_from_float() {
    assert_eq!(Ratio::from_f64(0.5), Some(r(1, 2)));
    assert_eq!(Ratio::from_f64(1.5), Some(r(3, 2)));
    assert_eq!(Ratio::from_f64(-0.25), Some(r(-1, 4)));
    assert_eq!(Ratio::from_f64(0.687), Some(r(687, 1000)));
    assert_eq!(Ratio::from_f64(1.0 / 3.0), Some(r(1, 3)));
    assert_eq!(Ratio::from_f64(PI), None);
    assert_eq!(Ratio::from_f64(f64::NAN), None);
    assert_eq!(Ratio::from_f64(f64::INFINITY), None);
    assert_eq!(Ratio::from_f64(1e7), None);
}

#[test]
fn dimension_algebra() {
    let m = LENGTH;
    let half = m.powr(r(1, 2)).unwrap();
    assert_eq!(half.0[1], r(1, 2));
    assert_eq!(half.mul(half), Some(m), "m^(1/2) * m^(1/2) = m");
    assert_eq!(m.powr(r(3, 2)).unwrap().div(half), Some(m));
    assert_eq!(m.div(m), Some(ONE));
    assert!(m.div(m).unwrap().is_none());
    let force = Dim::of(1, 1, -2, 0);
    assert_eq!(
        MASS.mul(LENGTH)
            .and_then(|x| x.div(TIME))
            .and_then(|x| x.div(TIME)),
        Some(force)
    );
    // sqrt(stiffness * mass) is a damping coefficient.
    let stiffness = Dim::of(1, 0, -2, 0);
    assert_eq!(
        stiffness.mul(MASS).and_then(|d| d.powr(r(1, 2))),
        Some(Dim::of(1, 0, -1, 0))
    );
    assert_eq!(ONE.powr(r(7, 3)), Some(ONE));
}

#[test]
fn dimension_overflow_is_none() {
    let big = LENGTH.powr(Ratio::int(1_000_000)).unwrap();
    assert!(big.mul(LENGTH).is_none());
    assert!(big.powr(Ratio::int(2)).is_none());
    assert!(LENGTH
        .powr(r(1, 999_983))
        .unwrap()
        .mul(LENGTH.powr(r(1, 999_979)).unwrap())
        .is_none());
}

#[test]
fn dimension_names() {
    assert_eq!(Dim::of(1, 1, -2, 0).to_string(), "force (N)");
    assert_eq!(ONE.to_string(), "dimensionless");
    assert_eq!(Dim::of(1, -3, 0, 0).si(), "kg/m^3");
    assert_eq!(LENGTH.powr(r(3, 2)).unwrap().to_string(), "m^(3/2)");
    assert_eq!(Dim::of(1, 3, 0, 0).si(), "kg*m^3");
}

// ------------------------------------------------------------------ units

#[test]
fn lengths_and_prefixes() {
    assert_si("1 m", 1.0, LENGTH);
    assert_si("2.2 mm", 2.2e-3, LENGTH);
    assert_si("1 cm", 1e-2, LENGTH);
    assert_si("1 km", 1e3, LENGTH);
    assert_si("1 nm", 1e-9, LENGTH);
    for micro in ["5 µm", "5 um", "5 μm"] {
        assert_si(micro, 5e-6, LENGTH);
    }
}

#[test]
fn pressures_masses_times() {
    assert_si("5 kPa", 5e3, PRESSURE);
    assert_si("5 MPa", 5e6, PRESSURE);
    assert_si("70 GPa", 7e10, PRESSURE);
    assert_si("2 bar", 2e5, PRESSURE);
    assert_si("1 mbar", 100.0, PRESSURE);
    assert_si("1 atm", 101_325.0, PRESSURE);
    assert_si("3 g", 3e-3, MASS);
    assert_si("3 kg", 3.0, MASS);
    assert_si("3 mg", 3e-6, MASS);
    assert_si("10 us", 1e-5, TIME);
    assert_si("10 µs", 1e-5, TIME);
    assert_si("10 ms", 1e-2, TIME);
    assert_si("2 min", 120.0, TIME);
    assert_si("1 h", 3600.0, TIME);
}

#[test]
fn angles_speeds_volumes() {
    assert_si("180 deg", PI, ONE);
    assert_si("90 °", PI / 2.0, ONE);
    assert_si("1 rad", 1.0, ONE);
    assert_si("1 rev", 2.0 * PI, ONE);
    assert_si("1 rpm", 2.0 * PI / 60.0, FREQ);
    assert_si("60 rpm", 2.0 * PI, FREQ);
    assert_si("50 Hz", 50.0, FREQ);
    assert_si("2 L", 2e-3, VOLUME);
    assert_si("2 mL", 2e-6, VOLUME);
}

#[test]
fn compound_units() {
    assert_si("1.8e-5 Pa*s", 1.8e-5, Dim::of(1, -1, -1, 0));
    assert_si("1 cP", 1e-3, Dim::of(1, -1, -1, 0));
    assert_si("2500 kg/m^3", 2500.0, Dim::of(1, -3, 0, 0));
    assert_si("2.5 g/cm^3", 2500.0, Dim::of(1, -3, 0, 0));
    assert_si("9.81 m/s^2", 9.81, Dim::of(0, 1, -2, 0));
    assert_si("1e4 N/m", 1e4, Dim::of(1, 0, -2, 0));
    assert_si("1 N*m", 1.0, Dim::of(1, 2, -2, 0));
    assert_si("1 kg*m^2", 1.0, Dim::of(1, 2, 0, 0));
    assert_si("0.1 J/m^2", 0.1, Dim::of(1, 0, -2, 0));
    assert_si("1 m^-1", 1.0, Dim::of(0, -1, 0, 0));
    assert_si("4 mm^2", 4e-6, Dim::of(0, 2, 0, 0));
    assert_si("1 m^(1/2)", 1.0, LENGTH.powr(r(1, 2)).unwrap());
    assert_si("1 mm^0.5", 1e-3f64.sqrt(), LENGTH.powr(r(1, 2)).unwrap());
}

#[test]
fn units_on_tuples_and_parentheses() {
    let e = dem_grammar::parse_expr("(0, 0, -9.81) m/s^2").unwrap();
    assert_eq!(
        eval(&e, &NoEnv).unwrap(),
        CVal::Tuple(vec![0.0, 0.0, -9.81], Dim::of(0, 1, -2, 0))
    );
    let e = dem_grammar::parse_expr("(1, 2, 3) mm").unwrap();
    match eval(&e, &NoEnv).unwrap() {
        CVal::Tuple(v, d) => {
            assert_eq!(d, LENGTH);
            assert!((v[2] - 3e-3).abs() < 1e-15);
        }
        other => panic!("{other:?}"),
    }
    assert_si("(1 + 2) mm", 3e-3, LENGTH);
    assert_si("2 * 3 mm", 6e-3, LENGTH);
    assert_si("sqrt(4 m^2)", 2.0, LENGTH);
    assert_si("cbrt(8 m^3)", 2.0, LENGTH);
    assert_si("(4 mm)^0.5", 4e-3f64.sqrt(), LENGTH.powr(r(1, 2)).unwrap());
}

#[test]
fn every_unit_symbol_looks_up() {
    for s in [
        "m", "g", "s", "K", "N", "Pa", "J", "W", "Hz", "rad", "deg", "°", "rev", "rpm", "bar",
        "atm", "L", "l", "min", "h", "t", "P",
    ] {
        assert!(lookup(s).is_some(), "{s}");
    }
    // Units that take no prefix.
    for s in ["kdeg", "krpm", "kmin", "katm", "kt", "mh"] {
        assert!(lookup(s).is_none(), "{s} should not be a unit");
    }
    assert!(lookup("").is_none());
}

#[test]
fn unknown_unit_suggestions() {
    for (typo, want) in [
        ("mmm", "mm"),
        ("Mpa", "MPa"),
        ("kPA", "kPa"),
        ("kgg", "kg"),
        ("kn", "kN"),
        ("rmp", "rpm"),
    ] {
        let d = unit_error(&format!("1 {typo}"));
        assert_eq!(d.code, "E0101");
        assert_eq!(d.message, format!("unknown unit `{typo}`"));
        assert_eq!(
            d.help.as_deref(),
            Some(format!("did you mean `{want}`?").as_str()),
            "{typo}"
        );
    }
    let d = unit_error("1 furlong");
    assert!(d.help.unwrap().contains("SI symbols"));
    assert_eq!(
        did_you_mean("glas", ["glass", "steel"]),
        Some("glass".into())
    );
    assert_eq!(did_you_mean("x", ["glass", "steel"]), None);
    assert_eq!(
        did_you_mean("glass", ["glass"]),
        None,
        "an exact match is no suggestion"
    );
}

#[test]
fn unit_exponent_errors() {
    let d = unit_error("1 m^-9223372036854775808");
    assert_eq!(d.code, "E0102");
    let d = unit_error("1 m^(1/0)");
    assert_eq!(d.code, "E0102");
    let d = unit_error("1 m^0.1234567");
    assert_eq!(d.code, "E0102");
    let d = unit_error("1 m^99999999999999999999");
    assert_eq!(d.code, "E0102");
}

// ------------------------------------------------------------------ stdlib

#[test]
fn every_stdlib_law_checks() {
    let problems = dem_compiler::stdlib_problems();
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn every_stdlib_file_is_embedded_and_loaded() {
    use dem_compiler::stdlib::{laws, SOURCES};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../stdlib");
    let mut on_disk = vec![];
    for kind in std::fs::read_dir(&root).unwrap() {
        let kind = kind.unwrap().path();
        if !kind.is_dir() {
            continue;
        }
        for f in std::fs::read_dir(&kind).unwrap() {
            let f = f.unwrap().path();
            if f.extension().is_some_and(|e| e == "dem") {
                on_disk.push(
                    f.strip_prefix(&root)
                        .unwrap()
                        .to_string_lossy()
                        .replace('\\', "/"),
                );
            }
        }
    }
    on_disk.sort();
    let mut embedded: Vec<String> = SOURCES.iter().map(|(f, _)| f.to_string()).collect();
    embedded.sort();
    assert_eq!(on_disk, embedded, "stdlib/ and stdlib::SOURCES differ");
    for (file, src) in SOURCES {
        let disk = std::fs::read_to_string(root.join(file)).unwrap();
        assert_eq!(&disk, src, "{file}");
        assert!(
            laws().iter().any(|l| l.file == *file),
            "no law loaded from {file}"
        );
    }
    // One law per file, named after it, of the kind of its folder.
    assert_eq!(laws().len(), SOURCES.len());
    for l in laws() {
        let (kind, name) = l.file.trim_end_matches(".dem").split_once('/').unwrap();
        assert_eq!(l.law.name, name);
        assert_eq!(l.law.kind.name(), kind);
        assert_eq!(
            dem_compiler::stdlib::find(name).map(|s| s.file),
            Some(l.file)
        );
    }
}

#[test]
fn stdlib_history_only_where_needed() {
    use dem_compiler::laws::Ty;
    let find = |n: &str| &dem_compiler::stdlib::find(n).unwrap().law;
    let hm = find("hertz_mindlin");
    assert_eq!(hm.states.len(), 1);
    assert_eq!(hm.states[0].name, "shear");
    assert_eq!(hm.states[0].ty, Ty::Vec3(LENGTH));
    assert!(hm.reads.contains("restitution") && hm.reads.contains("friction"));
    assert!(!hm.reads.contains("rolling_friction"));
    assert!(find("linear_spring_dashpot").states.is_empty());
    assert_eq!(find("linear_spring_dashpot_history").states.len(), 1);
    let lsd = find("linear_spring_dashpot");
    let kn = lsd.params.iter().find(|p| p.name == "kn").unwrap();
    assert_eq!(kn.ty, Ty::Scalar(Dim::of(1, 0, -2, 0)));
    assert_eq!(kn.default, Some(1e4));
    assert!(find("di_felice").writes.contains("drag_force"));
    assert!(find("schiller_naumann").writes.contains("drag_coefficient"));
}

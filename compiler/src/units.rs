//! Physical dimensions with rational exponents, and the units a case may write.
//!
//! Every literal is converted to SI once, here: `2.2 mm` becomes 0.0022 with dimension L.

use dem_grammar::ast::{Span, Unit};
use dem_grammar::Diagnostic;
use std::fmt;

/// A rational number p/q in lowest terms with q > 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Ratio {
    /// Numerator.
    pub num: i64,
    /// Denominator (> 0).
    pub den: i64,
}

fn gcd(a: i64, b: i64) -> i128 {
    let (mut a, mut b) = (a.unsigned_abs(), b.unsigned_abs());
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a.max(1) as i128
}

/// Largest exponent magnitude and denominator accepted, so that arithmetic cannot overflow.
const MAX_EXP: i64 = 1_000_000;

// Checked arithmetic returns `Option`, so these are methods rather than the std operator traits.
#[allow(clippy::should_implement_trait)]
impl Ratio {
    /// Zero.
    pub const ZERO: Ratio = Ratio { num: 0, den: 1 };
    /// One.
    pub const ONE: Ratio = Ratio { num: 1, den: 1 };

    /// p/q, normalised; `None` if q = 0 or the result is out of range.
    pub fn new(num: i64, den: i64) -> Option<Ratio> {
        if den == 0 {
            return None;
        }
        // In i128, so that i64::MIN (an exponent `m^-9223372036854775808`) cannot overflow.
        let g = gcd(num, den);
        let (mut n, mut d) = (num as i128 / g, den as i128 / g);
        if d < 0 {
            n = -n;
            d = -d;
        }
        if n.abs() > MAX_EXP as i128 || d > MAX_EXP as i128 {
            return None;
        }
        Some(Ratio {
            num: n as i64,
            den: d as i64,
        })
    }
    /// An integer.
    pub fn int(n: i64) -> Ratio {
        Ratio { num: n, den: 1 }
    }
    /// Sum.
    pub fn add(self, o: Ratio) -> Option<Ratio> {
        Ratio::new(
            self.num
                .checked_mul(o.den)?
                .checked_add(o.num.checked_mul(self.den)?)?,
            self.den.checked_mul(o.den)?,
        )
    }
    /// Product.
    pub fn mul(self, o: Ratio) -> Option<Ratio> {
        Ratio::new(self.num.checked_mul(o.num)?, self.den.checked_mul(o.den)?)
    }
    /// Negation.
    pub fn neg(self) -> Ratio {
        Ratio {
            num: -self.num,
            den: self.den,
        }
    }
    /// Whether zero.
    pub fn is_zero(self) -> bool {
        self.num == 0
    }
    /// As a float.
    pub fn to_f64(self) -> f64 {
        self.num as f64 / self.den as f64
    }
    /// The nearest simple fraction to `x` (denominator ≤ 1000), if `x` is that close to one.
    pub fn from_f64(x: f64) -> Option<Ratio> {
        if !x.is_finite() || x.abs() > MAX_EXP as f64 {
            return None;
        }
        for den in 1..=1000i64 {
            let n = (x * den as f64).round();
            if ((n / den as f64) - x).abs() < 1e-9 * x.abs().max(1.0) {
                return Ratio::new(n as i64, den);
            }
        }
        None
    }
}

impl fmt::Display for Ratio {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.den == 1 {
            write!(f, "{}", self.num)
        } else {
            write!(f, "({}/{})", self.num, self.den)
        }
    }
}

/// Names of the base dimensions, in order, with their SI base units.
pub const BASE: [(&str, &str); 4] = [
    ("mass", "kg"),
    ("length", "m"),
    ("time", "s"),
    ("temperature", "K"),
];

/// A physical dimension: exponents of mass, length, time and temperature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Dim(pub [Ratio; 4]);

impl Default for Ratio {
    fn default() -> Self {
        Ratio::ZERO
    }
}

#[allow(clippy::should_implement_trait)]
impl Dim {
    /// Dimensionless.
    pub const NONE: Dim = Dim([Ratio::ZERO; 4]);

    /// From integer exponents of M, L, T, Θ.
    pub const fn of(m: i64, l: i64, t: i64, k: i64) -> Dim {
        Dim([
            Ratio { num: m, den: 1 },
            Ratio { num: l, den: 1 },
            Ratio { num: t, den: 1 },
            Ratio { num: k, den: 1 },
        ])
    }
    /// Product of dimensions.
    pub fn mul(self, o: Dim) -> Option<Dim> {
        let mut r = [Ratio::ZERO; 4];
        for (i, x) in r.iter_mut().enumerate() {
            *x = self.0[i].add(o.0[i])?;
        }
        Some(Dim(r))
    }
    /// Quotient of dimensions.
    pub fn div(self, o: Dim) -> Option<Dim> {
        self.mul(o.powr(Ratio::int(-1))?)
    }
    /// Power with a rational exponent.
    pub fn powr(self, e: Ratio) -> Option<Dim> {
        let mut r = [Ratio::ZERO; 4];
        for (i, x) in r.iter_mut().enumerate() {
            *x = self.0[i].mul(e)?;
        }
        Some(Dim(r))
    }
    /// Whether dimensionless.
    pub fn is_none(&self) -> bool {
        self.0.iter().all(|r| r.is_zero())
    }
}

/// Common dimensions and what a person calls them, for messages.
const NAMED: &[(Dim, &str, &str)] = &[
    (Dim::of(0, 0, 0, 0), "dimensionless", "1"),
    (Dim::of(1, 0, 0, 0), "mass", "kg"),
    (Dim::of(0, 1, 0, 0), "length", "m"),
    (Dim::of(0, 0, 1, 0), "time", "s"),
    (Dim::of(0, 0, 0, 1), "temperature", "K"),
    (Dim::of(0, 2, 0, 0), "area", "m^2"),
    (Dim::of(0, 3, 0, 0), "volume", "m^3"),
    (Dim::of(0, 1, -1, 0), "velocity", "m/s"),
    (Dim::of(0, 1, -2, 0), "acceleration", "m/s^2"),
    (Dim::of(0, 0, -1, 0), "frequency", "1/s"),
    (Dim::of(1, -3, 0, 0), "density", "kg/m^3"),
    (Dim::of(1, 1, -2, 0), "force", "N"),
    (Dim::of(1, -1, -2, 0), "pressure", "Pa"),
    (Dim::of(1, 2, -2, 0), "energy", "J"),
    (Dim::of(1, 2, -3, 0), "power", "W"),
    (Dim::of(1, 0, -2, 0), "stiffness", "N/m"),
    (Dim::of(1, 0, -1, 0), "damping", "kg/s"),
    (Dim::of(1, -1, -1, 0), "viscosity", "Pa*s"),
    (Dim::of(1, 2, 0, 0), "moment of inertia", "kg*m^2"),
    (Dim::of(1, 1, -1, 0), "momentum", "kg*m/s"),
    (Dim::of(0, 2, -1, 0), "kinematic viscosity", "m^2/s"),
    (Dim::of(0, 0, -2, 0), "angular acceleration", "1/s^2"),
];

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // N·m is a torque as often as an energy here (`rolling_torque`).
        if *self == Dim::of(1, 2, -2, 0) {
            return write!(f, "energy or torque (J or N*m)");
        }
        if let Some((_, name, unit)) = NAMED.iter().find(|(d, _, _)| d == self) {
            return if *unit == "1" {
                write!(f, "{name}")
            } else {
                write!(f, "{name} ({unit})")
            };
        }
        write!(f, "{}", self.si())
    }
}

impl Dim {
    /// The dimension after an indefinite article, for messages: "a length (m)", "an
    /// acceleration (m/s^2)", "a dimensionless number".
    pub fn with_article(&self) -> String {
        if *self == Dim::NONE {
            return "a dimensionless number".into();
        }
        let text = self.to_string();
        let vowel = text.starts_with(['a', 'e', 'i', 'o', 'u']);
        format!("{} {text}", if vowel { "an" } else { "a" })
    }

    /// How a value of this dimension can be written, for a help line: the SI unit, except
    /// where a value cannot write it (there is no `1/s` in values).
    pub fn value_unit(&self) -> String {
        if *self == Dim::of(0, 0, -1, 0) {
            return "Hz (a rate), or rad/s or rpm (an angular speed)".into();
        }
        if *self == Dim::of(0, 0, -2, 0) {
            return "rad/s^2".into();
        }
        self.si()
    }

    /// The dimension written in SI base units, such as `kg*m^-1*s^-2`.
    pub fn si(&self) -> String {
        if let Some((_, _, unit)) = NAMED.iter().find(|(d, _, _)| d == self) {
            return unit.to_string();
        }
        let mut parts = Vec::new();
        for (i, (_, u)) in BASE.iter().enumerate() {
            let e = self.0[i];
            if e.is_zero() {
                continue;
            }
            if e == Ratio::ONE {
                parts.push(u.to_string());
            } else {
                parts.push(format!("{u}^{e}"));
            }
        }
        if parts.is_empty() {
            "1".into()
        } else {
            parts.join("*")
        }
    }
}

struct UnitDef {
    symbol: &'static str,
    factor: f64,
    dim: Dim,
    prefixable: bool,
}

const fn u(symbol: &'static str, factor: f64, dim: Dim, prefixable: bool) -> UnitDef {
    UnitDef {
        symbol,
        factor,
        dim,
        prefixable,
    }
}

const PI: f64 = std::f64::consts::PI;

/// The units a case can write. Prefixed forms (`mm`, `kPa`, `µs`) are derived from these.
const UNITS: &[UnitDef] = &[
    u("m", 1.0, Dim::of(0, 1, 0, 0), true),
    u("g", 1e-3, Dim::of(1, 0, 0, 0), true),
    u("s", 1.0, Dim::of(0, 0, 1, 0), true),
    u("K", 1.0, Dim::of(0, 0, 0, 1), true),
    u("N", 1.0, Dim::of(1, 1, -2, 0), true),
    u("Pa", 1.0, Dim::of(1, -1, -2, 0), true),
    u("J", 1.0, Dim::of(1, 2, -2, 0), true),
    u("W", 1.0, Dim::of(1, 2, -3, 0), true),
    u("Hz", 1.0, Dim::of(0, 0, -1, 0), true),
    u("rad", 1.0, Dim::NONE, true),
    u("deg", PI / 180.0, Dim::NONE, false),
    u("°", PI / 180.0, Dim::NONE, false),
    u("rev", 2.0 * PI, Dim::NONE, false),
    u("rpm", 2.0 * PI / 60.0, Dim::of(0, 0, -1, 0), false),
    u("bar", 1e5, Dim::of(1, -1, -2, 0), true),
    u("atm", 101_325.0, Dim::of(1, -1, -2, 0), false),
    u("L", 1e-3, Dim::of(0, 3, 0, 0), true),
    u("l", 1e-3, Dim::of(0, 3, 0, 0), true),
    u("min", 60.0, Dim::of(0, 0, 1, 0), false),
    u("h", 3600.0, Dim::of(0, 0, 1, 0), false),
    u("t", 1e3, Dim::of(1, 0, 0, 0), false),
    u("P", 0.1, Dim::of(1, -1, -1, 0), true),
];

const PREFIXES: &[(&str, f64)] = &[
    ("Y", 1e24),
    ("Z", 1e21),
    ("E", 1e18),
    ("P", 1e15),
    ("T", 1e12),
    ("G", 1e9),
    ("M", 1e6),
    ("k", 1e3),
    ("h", 1e2),
    ("da", 1e1),
    ("d", 1e-1),
    ("c", 1e-2),
    ("m", 1e-3),
    ("µ", 1e-6),
    ("μ", 1e-6),
    ("u", 1e-6),
    ("n", 1e-9),
    ("p", 1e-12),
    ("f", 1e-15),
    ("a", 1e-18),
];

/// Looks up a single unit symbol (with an optional SI prefix): its SI factor and dimension.
pub fn lookup(symbol: &str) -> Option<(f64, Dim)> {
    if let Some(d) = UNITS.iter().find(|d| d.symbol == symbol) {
        return Some((d.factor, d.dim));
    }
    for (p, f) in PREFIXES {
        if let Some(rest) = symbol.strip_prefix(p) {
            if let Some(d) = UNITS.iter().find(|d| d.symbol == rest && d.prefixable) {
                return Some((f * d.factor, d.dim));
            }
        }
    }
    None
}

/// Symbols offered in "did you mean" suggestions.
fn suggestion_pool() -> Vec<String> {
    let mut v: Vec<String> = UNITS.iter().map(|d| d.symbol.to_string()).collect();
    for s in [
        "mm", "um", "µm", "nm", "cm", "km", "mg", "kg", "ms", "us", "µs", "ns", "kN", "mN", "kPa",
        "MPa", "GPa", "mbar", "kJ", "mJ", "kW", "kHz", "mL", "cP", "mPa",
    ] {
        v.push(s.to_string());
    }
    v
}

/// The closest of `candidates` to `name`, if any is close enough to be a likely typo.
pub fn did_you_mean<'a, I: IntoIterator<Item = &'a str>>(
    name: &str,
    candidates: I,
) -> Option<String> {
    let limit = (name.chars().count() / 3).max(1);
    let lower = name.to_lowercase();
    let mut best: Option<(usize, &str)> = None;
    let mut prefix: Option<&str> = None;
    for c in candidates {
        if c == name {
            continue;
        }
        let d = if c.to_lowercase() == lower {
            0
        } else {
            strsim::damerau_levenshtein(name, c)
        };
        if d <= limit && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
        // A name written as the start of a longer one (`hertz` for `hertz_mindlin`): the
        // shortest such, when nothing is closer by spelling.
        if name.chars().count() >= 3
            && c.starts_with(name)
            && c[name.len()..].starts_with('_')
            && prefix.is_none_or(|p: &str| c.len() < p.len())
        {
            prefix = Some(c);
        }
    }
    best.map(|(_, c)| c).or(prefix).map(str::to_string)
}

fn parse_exponent(text: &str) -> Option<Ratio> {
    let t = text.trim();
    if let Some(inner) = t.strip_prefix('(').and_then(|t| t.strip_suffix(')')) {
        let (a, b) = inner.split_once('/')?;
        return Ratio::new(a.trim().parse().ok()?, b.trim().parse().ok()?);
    }
    if let Ok(i) = t.parse::<i64>() {
        return Ratio::new(i, 1);
    }
    Ratio::from_f64(t.parse().ok()?)
}

/// Resolves a written unit to its SI factor and dimension.
pub fn resolve(unit: &Unit) -> Result<(f64, Dim), Diagnostic> {
    let mut factor = 1.0;
    let mut dim = Dim::NONE;
    for f in &unit.factors {
        let Some((fac, d)) = lookup(&f.symbol) else {
            let pool = suggestion_pool();
            let hint = did_you_mean(&f.symbol, pool.iter().map(|s| s.as_str()));
            let mut diag = Diagnostic::error(
                "E0101",
                format!("unknown unit `{}`", f.symbol),
                sym_span(f),
                "not a unit dem knows",
            );
            diag = match hint {
                Some(h) => diag.with_help(format!("did you mean `{h}`?")),
                None => diag.with_help(
                    "units are SI symbols with optional prefixes (m, mm, kg, s, ms, N, Pa, MPa, J, W, Hz), \
                     and g, deg, rad, rpm, bar, L, min, h; combine them with * / ^ (kg/m^3)",
                ),
            };
            return Err(diag);
        };
        let mut e = match &f.exponent {
            Some(t) => parse_exponent(t).ok_or_else(|| {
                Diagnostic::error("E0102", format!("unsupported exponent `{t}`"), f.span, "exponent")
                    .with_help("write an integer (m^3), a decimal (m^0.5) or a fraction in parentheses (m^(1/2))")
            })?,
            None => Ratio::ONE,
        };
        if f.divide {
            e = e.neg();
        }
        factor *= fac.powf(e.to_f64());
        dim = d.powr(e).and_then(|de| dim.mul(de)).ok_or_else(|| {
            Diagnostic::error("E0102", "unit exponent out of range", f.span, "too large")
        })?;
    }
    if unit.reciprocal {
        factor = 1.0 / factor;
        dim = dim.powr(Ratio::int(-1)).unwrap_or(dim);
    }
    Ok((factor, dim))
}

fn sym_span(f: &dem_grammar::ast::UnitFactor) -> Span {
    Span::new(f.span.start, f.span.start + f.symbol.len())
}

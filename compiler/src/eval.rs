//! Evaluation of constant expressions: the values of declarations and parameters.
//!
//! Case-level expressions are computed once, at compile time, in SI units with their
//! dimensions checked: `fluid_dt = 50 * dt`, `count = count`, `(0, 0, -9.81) m/s^2`.

use crate::units::{did_you_mean, resolve, Dim, Ratio};
use dem_grammar::ast::{BinOp, Expr, ExprKind, Ident, Span, UnOp, Unit};
use dem_grammar::Diagnostic;

/// A constant value.
#[derive(Debug, Clone, PartialEq)]
pub enum CVal {
    /// A number with its dimension, in SI.
    Num(f64, Dim),
    /// A tuple of numbers of one dimension (a vector when it has three), in SI.
    Tuple(Vec<f64>, Dim),
    /// A string.
    Str(String),
    /// A bare name that is not a parameter (a material, shape, keyword …).
    Name(Ident),
    /// A truth value.
    Bool(bool),
}

impl CVal {
    /// A short description of the kind of value, for messages.
    pub fn describe(&self) -> String {
        match self {
            CVal::Num(_, d) if d.is_none() => "a number".into(),
            CVal::Num(_, d) => format!("a {d}"),
            CVal::Tuple(v, d) if d.is_none() => format!("a {}-tuple", v.len()),
            CVal::Tuple(v, d) => format!("a {}-tuple of {d}", v.len()),
            CVal::Str(_) => "a string".into(),
            CVal::Name(i) => format!("the name `{}`", i.name),
            CVal::Bool(_) => "a truth value".into(),
        }
    }
}

/// Where names in an expression get their values.
pub trait Env {
    /// The value of a name, if the environment defines it (`Some(Err)`: it does, but failed).
    fn lookup(&self, name: &Ident) -> Option<Result<CVal, Diagnostic>>;
    /// Names the environment defines, for suggestions.
    fn names(&self) -> Vec<String>;
    /// The expression a parameter's value comes from, and whether it is an override
    /// (`--set` or a study's value, whose spans are not in the case file).
    fn param_expr(&self, _name: &str) -> Option<(&Expr, bool)> {
        None
    }
}

/// An environment with no names (only `pi`, `true`, `false`).
pub struct NoEnv;

impl Env for NoEnv {
    fn lookup(&self, _: &Ident) -> Option<Result<CVal, Diagnostic>> {
        None
    }
    fn names(&self) -> Vec<String> {
        vec![]
    }
}

type R = Result<CVal, Diagnostic>;

fn apply_unit(unit: &Option<Unit>) -> Result<(f64, Dim), Diagnostic> {
    match unit {
        Some(u) => resolve(u),
        None => Ok((1.0, Dim::NONE)),
    }
}

/// An error for a dimension mismatch between two operands.
pub fn mismatch(op: &str, a: Span, da: &str, b: Span, db: &str) -> Diagnostic {
    Diagnostic::error(
        "E0110",
        format!("cannot {op} {da} and {db}"),
        b,
        db.to_string(),
    )
    .with_label(a, da.to_string())
    .with_help("both sides must have the same dimension; check the units")
}

/// Deepest recursion of [`eval`], parameters referring to parameters included: bounds the
/// stack a case can use (a debug build spends ~10 KB a level; test threads have 2 MB).
pub const MAX_EVAL_DEPTH: usize = 64;

thread_local! {
    static DEPTH: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

struct DepthGuard;

impl Drop for DepthGuard {
    fn drop(&mut self) {
        DEPTH.with(|d| d.set(d.get().saturating_sub(1)));
    }
}

/// Evaluates a constant expression.
pub fn eval(e: &Expr, env: &dyn Env) -> R {
    let depth = DEPTH.with(|d| {
        d.set(d.get() + 1);
        d.get()
    });
    let _guard = DepthGuard;
    if depth > MAX_EVAL_DEPTH {
        return Err(Diagnostic::error(
            "E0004",
            format!("value nested too deeply to evaluate (more than {MAX_EVAL_DEPTH} levels)"),
            e.span,
            "too deep",
        )
        .with_help("split it into parameters (`param NAME = …`) or simplify it"));
    }
    eval_inner(e, env)
}

fn eval_inner(e: &Expr, env: &dyn Env) -> R {
    let span = e.span;
    match &e.kind {
        ExprKind::Number { value, unit, .. } => {
            let (f, d) = apply_unit(unit)?;
            Ok(CVal::Num(value * f, d))
        }
        ExprKind::Tuple { items, unit, .. } => {
            let (f, ud) = apply_unit(unit)?;
            let mut vals = Vec::with_capacity(items.len());
            let mut dim: Option<(Dim, Span)> = None;
            for it in items {
                match eval(it, env)? {
                    CVal::Num(v, d) => {
                        // An unadorned 0 fits any dimension: `(0, 0, 1 m)`.
                        let zero = v == 0.0 && d.is_none();
                        if !zero {
                            match dim {
                                None => dim = Some((d, it.span)),
                                Some((d0, s0)) if d0 != d => {
                                    return Err(mismatch(
                                        "mix",
                                        s0,
                                        &d0.to_string(),
                                        it.span,
                                        &d.to_string(),
                                    ))
                                }
                                _ => {}
                            }
                        }
                        vals.push(v * f);
                    }
                    other => {
                        return Err(Diagnostic::error(
                            "E0207",
                            format!("a tuple holds numbers, not {}", other.describe()),
                            it.span,
                            "not a number",
                        ))
                    }
                }
            }
            let d = dim.map(|(d, _)| d).unwrap_or(Dim::NONE);
            let d = d.mul(ud).ok_or_else(|| overflow(span))?;
            Ok(CVal::Tuple(vals, d))
        }
        ExprKind::Paren { inner, unit } => {
            let v = eval(inner, env)?;
            if unit.is_none() {
                return Ok(v);
            }
            let (f, d) = apply_unit(unit)?;
            scale(v, f, d, span)
        }
        ExprKind::Str(s) => Ok(CVal::Str(s.clone())),
        ExprKind::Var(id) => {
            if let Some(v) = env.lookup(id) {
                return v;
            }
            Ok(match id.name.as_str() {
                "pi" => CVal::Num(std::f64::consts::PI, Dim::NONE),
                "true" => CVal::Bool(true),
                "false" => CVal::Bool(false),
                _ => CVal::Name(id.clone()),
            })
        }
        ExprKind::Unary { op, expr } => {
            let v = number(eval(expr, env)?, expr.span, env)?;
            match (op, v) {
                (UnOp::Neg, CVal::Num(x, d)) => Ok(CVal::Num(-x, d)),
                (UnOp::Neg, CVal::Tuple(x, d)) => {
                    Ok(CVal::Tuple(x.iter().map(|v| -v).collect(), d))
                }
                (UnOp::Not, CVal::Bool(b)) => Ok(CVal::Bool(!b)),
                (_, v) => Err(Diagnostic::error(
                    "E0207",
                    format!("this operator does not apply to {}", v.describe()),
                    span,
                    "",
                )),
            }
        }
        ExprKind::Binary { op, lhs, rhs } => {
            let a = number(eval(lhs, env)?, lhs.span, env)?;
            let b = number(eval(rhs, env)?, rhs.span, env)?;
            binary(*op, a, lhs.span, b, rhs.span, span)
        }
        ExprKind::If {
            branches,
            otherwise,
        } => {
            for (c, v) in branches {
                match eval(c, env)? {
                    CVal::Bool(true) => return eval(v, env),
                    CVal::Bool(false) => {}
                    other => {
                        return Err(Diagnostic::error(
                            "E0117",
                            format!(
                                "a condition must be true or false, not {}",
                                other.describe()
                            ),
                            c.span,
                            "",
                        ))
                    }
                }
            }
            eval(otherwise, env)
        }
        ExprKind::Member { expr, member } => {
            let v = number(eval(expr, env)?, expr.span, env)?;
            let idx = match member.name.as_str() {
                "x" => 0,
                "y" => 1,
                "z" => 2,
                _ => {
                    return Err(Diagnostic::error(
                        "E0207",
                        format!("unknown component `{}`", member.name),
                        member.span,
                        "",
                    )
                    .with_help("components are .x, .y and .z"))
                }
            };
            match v {
                CVal::Tuple(t, d) if idx < t.len() => Ok(CVal::Num(t[idx], d)),
                v => Err(Diagnostic::error(
                    "E0207",
                    format!("{} has no component `{}`", v.describe(), member.name),
                    span,
                    "",
                )),
            }
        }
        ExprKind::Call { func, args } => {
            let mut vals = Vec::new();
            for a in args {
                if let Some(n) = &a.name {
                    return Err(Diagnostic::error(
                        "E0207",
                        format!("`{}` takes no named arguments", func.name),
                        n.span,
                        "",
                    ));
                }
                vals.push((
                    number(eval(&a.value, env)?, a.value.span, env)?,
                    a.value.span,
                ));
            }
            call(func, &vals, span)
        }
    }
}

fn overflow(span: Span) -> Diagnostic {
    Diagnostic::error("E0102", "dimension exponent out of range", span, "")
}

fn scale(v: CVal, f: f64, d: Dim, span: Span) -> R {
    match v {
        CVal::Num(x, d0) => Ok(CVal::Num(x * f, d0.mul(d).ok_or_else(|| overflow(span))?)),
        CVal::Tuple(x, d0) => Ok(CVal::Tuple(
            x.iter().map(|v| v * f).collect(),
            d0.mul(d).ok_or_else(|| overflow(span))?,
        )),
        v => Err(Diagnostic::error(
            "E0207",
            format!("a unit cannot apply to {}", v.describe()),
            span,
            "",
        )),
    }
}

/// `m3` → `m^3`: a name that is a unit symbol followed by an integer exponent.
fn unit_power(name: &str) -> Option<String> {
    let digits = name.len() - name.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    let (base, exp) = name.split_at(name.len() - digits);
    (digits > 0 && !base.is_empty() && crate::units::lookup(base).is_some())
        .then(|| format!("{base}^{exp}"))
}

/// Rejects bare names where a number is needed, with a suggestion.
fn number(v: CVal, span: Span, env: &dyn Env) -> R {
    match v {
        CVal::Name(id) => {
            let names = env.names();
            let hint = did_you_mean(&id.name, names.iter().map(|s| s.as_str()));
            Err(Diagnostic::error(
                "E0203",
                format!("unknown name `{}`", id.name),
                span,
                "not a parameter",
            )
            .with_help(match (hint, unit_power(&id.name)) {
                // `kg/m3`: a unit symbol with its exponent written without `^`.
                (_, Some(u)) => format!("did you mean `{u}`? (a unit's exponent follows `^`)"),
                (Some(h), None) => format!("did you mean `{h}`?"),
                (None, None) => {
                    "only parameters (`param NAME = …`) and `pi` can be used in arithmetic".into()
                }
            }))
        }
        v => Ok(v),
    }
}

fn binary(op: BinOp, a: CVal, sa: Span, b: CVal, sb: Span, span: Span) -> R {
    use CVal::*;
    let opname = match op {
        BinOp::Add => "add",
        BinOp::Sub => "subtract",
        _ => "compare",
    };
    match op {
        BinOp::Add | BinOp::Sub => {
            let sign = if op == BinOp::Add { 1.0 } else { -1.0 };
            match (a, b) {
                (Num(x, dx), Num(y, dy)) => {
                    let d = same(dx, x, dy, y).ok_or_else(|| {
                        mismatch(opname, sa, &dx.to_string(), sb, &dy.to_string())
                    })?;
                    Ok(Num(x + sign * y, d))
                }
                (Tuple(x, dx), Tuple(y, dy)) if x.len() == y.len() => {
                    if dx != dy {
                        return Err(mismatch(opname, sa, &dx.to_string(), sb, &dy.to_string()));
                    }
                    Ok(Tuple(
                        x.iter().zip(&y).map(|(p, q)| p + sign * q).collect(),
                        dx,
                    ))
                }
                (a, b) => Err(Diagnostic::error(
                    "E0114",
                    format!("cannot {opname} {} and {}", a.describe(), b.describe()),
                    span,
                    "",
                )),
            }
        }
        BinOp::Mul | BinOp::Div => {
            #[allow(clippy::type_complexity)]
            let (f, dop): (fn(f64, f64) -> f64, fn(Dim, Dim) -> Option<Dim>) = if op == BinOp::Mul {
                (|x, y| x * y, |a, b| a.mul(b))
            } else {
                (|x, y| x / y, |a, b| a.div(b))
            };
            match (a, b) {
                (Num(x, dx), Num(y, dy)) => {
                    Ok(Num(f(x, y), dop(dx, dy).ok_or_else(|| overflow(span))?))
                }
                (Tuple(x, dx), Num(y, dy)) => Ok(Tuple(
                    x.iter().map(|p| f(*p, y)).collect(),
                    dop(dx, dy).ok_or_else(|| overflow(span))?,
                )),
                (Num(x, dx), Tuple(y, dy)) if op == BinOp::Mul => Ok(Tuple(
                    y.iter().map(|q| x * q).collect(),
                    dop(dx, dy).ok_or_else(|| overflow(span))?,
                )),
                (a, b) => Err(Diagnostic::error(
                    "E0114",
                    format!(
                        "cannot {} {} and {}",
                        if op == BinOp::Mul {
                            "multiply"
                        } else {
                            "divide"
                        },
                        a.describe(),
                        b.describe()
                    ),
                    span,
                    "",
                )),
            }
        }
        BinOp::Pow => match (a, b) {
            (Num(x, dx), Num(y, dy)) => {
                if !dy.is_none() {
                    return Err(Diagnostic::error(
                        "E0112",
                        format!(
                            "an exponent must be dimensionless, not {}",
                            dy.with_article()
                        ),
                        sb,
                        "",
                    ));
                }
                let d = if dx.is_none() {
                    Dim::NONE
                } else {
                    let r = Ratio::from_f64(y).ok_or_else(|| {
                        Diagnostic::error(
                            "E0113",
                            format!("cannot raise a {dx} to the power {y}"),
                            sb,
                            "not a simple fraction",
                        )
                        .with_help("a quantity with a dimension needs a simple rational exponent")
                    })?;
                    dx.powr(r).ok_or_else(|| overflow(span))?
                };
                Ok(Num(x.powf(y), d))
            }
            (a, b) => Err(Diagnostic::error(
                "E0114",
                format!("cannot raise {} to {}", a.describe(), b.describe()),
                span,
                "",
            )),
        },
        BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne => match (a, b) {
            (Num(x, dx), Num(y, dy)) => {
                same(dx, x, dy, y)
                    .ok_or_else(|| mismatch("compare", sa, &dx.to_string(), sb, &dy.to_string()))?;
                Ok(Bool(match op {
                    BinOp::Lt => x < y,
                    BinOp::Le => x <= y,
                    BinOp::Gt => x > y,
                    BinOp::Ge => x >= y,
                    BinOp::Eq => x == y,
                    _ => x != y,
                }))
            }
            (Bool(x), Bool(y)) if matches!(op, BinOp::Eq | BinOp::Ne) => {
                Ok(Bool((x == y) == (op == BinOp::Eq)))
            }
            (a, b) => Err(Diagnostic::error(
                "E0114",
                format!("cannot compare {} and {}", a.describe(), b.describe()),
                span,
                "",
            )),
        },
        BinOp::And | BinOp::Or => match (a, b) {
            (Bool(x), Bool(y)) => Ok(Bool(if op == BinOp::And { x && y } else { x || y })),
            (a, b) => Err(Diagnostic::error(
                "E0117",
                format!(
                    "`&&` and `||` need truth values, not {} and {}",
                    a.describe(),
                    b.describe()
                ),
                span,
                "",
            )),
        },
    }
}

/// The common dimension of two operands; an unadorned 0 fits any dimension.
fn same(dx: Dim, x: f64, dy: Dim, y: f64) -> Option<Dim> {
    if dx == dy {
        Some(dx)
    } else if x == 0.0 && dx.is_none() {
        Some(dy)
    } else if y == 0.0 && dy.is_none() {
        Some(dx)
    } else {
        None
    }
}

fn call(func: &Ident, args: &[(CVal, Span)], span: Span) -> R {
    let name = func.name.as_str();
    let arity = |n: usize| -> Result<(), Diagnostic> {
        if args.len() != n {
            Err(Diagnostic::error(
                "E0115",
                format!(
                    "`{name}` takes {n} argument{}, not {}",
                    if n == 1 { "" } else { "s" },
                    args.len()
                ),
                span,
                "",
            ))
        } else {
            Ok(())
        }
    };
    let scalar = |i: usize| -> Result<(f64, Dim), Diagnostic> {
        match &args[i].0 {
            CVal::Num(x, d) => Ok((*x, *d)),
            v => Err(Diagnostic::error(
                "E0114",
                format!("`{name}` needs a number, not {}", v.describe()),
                args[i].1,
                "",
            )),
        }
    };
    let dimless = |i: usize| -> Result<f64, Diagnostic> {
        let (x, d) = scalar(i)?;
        if !d.is_none() {
            return Err(Diagnostic::error(
                "E0112",
                format!(
                    "`{name}` needs a dimensionless argument, not {}",
                    d.with_article()
                ),
                args[i].1,
                d.si(),
            ));
        }
        Ok(x)
    };
    let root = |k: i64| -> R {
        arity(1)?;
        let (x, d) = scalar(0)?;
        let d = d
            .powr(Ratio::new(1, k).unwrap_or(Ratio::ONE))
            .ok_or_else(|| overflow(span))?;
        Ok(CVal::Num(if k == 2 { x.sqrt() } else { x.cbrt() }, d))
    };
    match name {
        "sqrt" => root(2),
        "cbrt" => root(3),
        "exp" | "ln" | "log10" | "sin" | "cos" | "tan" | "tanh" | "erf" => {
            arity(1)?;
            let x = dimless(0)?;
            Ok(CVal::Num(
                match name {
                    "exp" => x.exp(),
                    "ln" => x.ln(),
                    "log10" => x.log10(),
                    "sin" => x.sin(),
                    "cos" => x.cos(),
                    "tan" => x.tan(),
                    "tanh" => x.tanh(),
                    _ => erf(x),
                },
                Dim::NONE,
            ))
        }
        "abs" => {
            arity(1)?;
            let (x, d) = scalar(0)?;
            Ok(CVal::Num(x.abs(), d))
        }
        "min" | "max" => {
            if args.is_empty() {
                return Err(Diagnostic::error("E0115", format!("`{name}` needs at least one argument"), span, ""));
            }
            let (mut acc, mut d) = scalar(0)?;
            for i in 1..args.len() {
                let (x, dx) = scalar(i)?;
                d = same(d, acc, dx, x).ok_or_else(|| mismatch(&format!("take the `{name}` of"), args[0].1, &d.to_string(), args[i].1, &dx.to_string()))?;
                acc = if name == "min" { acc.min(x) } else { acc.max(x) };
            }
            Ok(CVal::Num(acc, d))
        }
        "pow" => {
            arity(2)?;
            binary(BinOp::Pow, args[0].0.clone(), args[0].1, args[1].0.clone(), args[1].1, span)
        }
        "atan2" => {
            arity(2)?;
            let (y, dy) = scalar(0)?;
            let (x, dx) = scalar(1)?;
            same(dy, y, dx, x).ok_or_else(|| mismatch("take `atan2` of", args[0].1, &dy.to_string(), args[1].1, &dx.to_string()))?;
            Ok(CVal::Num(y.atan2(x), Dim::NONE))
        }
        _ => Err(Diagnostic::error("E0116", format!("`{name}` cannot be used in a declaration value"), func.span, "")
            .with_help("values may use arithmetic and sqrt, cbrt, exp, ln, log10, sin, cos, tan, abs, min, max, pow, atan2")),
    }
}

/// The error function (Abramowitz & Stegun 7.1.26 is too coarse; this uses the
/// complementary-error continued fraction via `erfc` series with 1e-15 relative accuracy).
pub fn erf(x: f64) -> f64 {
    // Maclaurin series for |x| < 2.5, asymptotic continued fraction beyond.
    if x.is_nan() {
        return x;
    }
    let ax = x.abs();
    let r = if ax < 2.5 {
        let mut term = ax;
        let mut sum = ax;
        let x2 = ax * ax;
        let mut n = 0.0;
        while term.abs() > 1e-17 * sum.abs() {
            n += 1.0;
            term *= -x2 / n;
            sum += term / (2.0 * n + 1.0);
            if n > 200.0 {
                break;
            }
        }
        sum * 2.0 / std::f64::consts::PI.sqrt()
    } else {
        // erfc(x) = exp(-x²)/√π · 1/(x + 1/2/(x + 1/(x + 3/2/(x + …)))) (Lentz, 60 terms).
        let mut f = ax;
        for k in (1..60).rev() {
            f = ax + (k as f64 / 2.0) / f;
        }
        1.0 - (-ax * ax).exp() / std::f64::consts::PI.sqrt() / f
    };
    if x < 0.0 {
        -r
    } else {
        r
    }
}

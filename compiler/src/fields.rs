//! Typed access to the fields of a declaration body, with the diagnostics a person needs:
//! unknown and duplicate fields, missing required ones, wrong kinds of value, wrong
//! dimensions and values out of their physical range.

use crate::eval::{eval, CVal, Env};
use crate::units::{did_you_mean, Dim};
use dem_grammar::ast::{Block, Body, Entry, Expr, ExprKind, Field, Ident, Span, UnitFactor, Value};
use dem_grammar::Diagnostic;

/// A body being read, with what it belongs to (for messages).
pub struct Fields<'a> {
    /// The body.
    pub body: &'a Body,
    /// "material `glass`", for messages.
    pub what: String,
    /// Where the owner is declared (for "missing field" errors).
    pub owner: Span,
}

/// An inclusive or exclusive bound of a range check.
#[derive(Debug, Clone, Copy)]
pub enum Bound {
    /// No bound.
    None,
    /// x ≥ v.
    Incl(f64),
    /// x > v.
    Excl(f64),
}

impl<'a> Fields<'a> {
    /// Starts reading `body`; reports unknown, duplicate and misplaced entries.
    pub fn new(
        body: &'a Body,
        what: impl Into<String>,
        owner: Span,
        fields: &[&str],
        blocks: &[&str],
        diags: &mut Vec<Diagnostic>,
    ) -> Self {
        let what = what.into();
        let mut seen: Vec<(&str, Span)> = Vec::new();
        for e in &body.entries {
            let (name, span, is_block) = match e {
                Entry::Field(f) => (f.key.name.as_str(), f.key.span, false),
                Entry::Block(b) => (b.kind.name.as_str(), b.kind.span, true),
            };
            let known = if is_block {
                blocks.contains(&name)
            } else {
                fields.contains(&name)
            };
            if !known {
                let wrong_form = if is_block {
                    fields.contains(&name)
                } else {
                    blocks.contains(&name)
                };
                let d = if wrong_form {
                    if is_block {
                        Diagnostic::error(
                            "E0207",
                            format!("`{name}` is a field of {what}: write `{name} = …`"),
                            span,
                            "written as a block",
                        )
                    } else {
                        Diagnostic::error(
                            "E0207",
                            format!("`{name}` is a block of {what}: write `{name} {{ … }}`"),
                            span,
                            "written as a field",
                        )
                    }
                } else {
                    let all: Vec<&str> = fields.iter().chain(blocks).copied().collect();
                    let hint = did_you_mean(name, all.iter().copied());
                    Diagnostic::error(
                        "E0204",
                        format!(
                            "{what} has no {} `{name}`",
                            if is_block { "block" } else { "field" }
                        ),
                        span,
                        "unknown",
                    )
                    .with_help(match hint {
                        Some(h) => format!("did you mean `{h}`?"),
                        None => format!("known here: {}", all.join(", ")),
                    })
                };
                diags.push(d);
                continue;
            }
            if !is_block {
                if let Some((_, first)) = seen.iter().find(|(n, _)| *n == name) {
                    diags.push(
                        Diagnostic::error(
                            "E0206",
                            format!("`{name}` is given twice in {what}"),
                            span,
                            "second value",
                        )
                        .with_label(*first, "first value"),
                    );
                }
                seen.push((name, span));
            }
        }
        Fields { body, what, owner }
    }

    /// The field `key`, if present (the first one).
    pub fn get(&self, key: &str) -> Option<&'a Field> {
        self.body.fields().find(|f| f.key.name == key)
    }

    /// The unit factors written in field `key`'s value (not those behind a parameter's name).
    pub fn unit_factors(&self, key: &str) -> Vec<&'a UnitFactor> {
        let mut out = Vec::new();
        if let Some(Field {
            value: Value::Expr(e),
            ..
        }) = self.get(key)
        {
            expr_units(e, &mut out);
        }
        out
    }

    /// The names (parameters, or anything else) written in field `key`'s value.
    pub fn names_in(&self, key: &str) -> Vec<String> {
        let (mut units, mut names) = (Vec::new(), Vec::new());
        if let Some(Field {
            value: Value::Expr(e),
            ..
        }) = self.get(key)
        {
            expr_parts(e, &mut units, &mut names);
        }
        names.into_iter().map(|n| n.name.clone()).collect()
    }

    /// Blocks of a kind.
    pub fn blocks(&self, kind: &'a str) -> impl Iterator<Item = &'a Block> + 'a {
        self.body.blocks().filter(move |b| b.kind.name == kind)
    }

    /// Reports a missing required field.
    pub fn missing(&self, key: &str, example: &str, diags: &mut Vec<Diagnostic>) {
        diags.push(
            Diagnostic::error(
                "E0205",
                format!("{} needs `{key}`", self.what),
                self.owner,
                format!("`{key}` missing"),
            )
            .with_help(format!("add `{key} = {example}`")),
        );
    }

    /// Evaluates a field's value as a constant, if it is an expression.
    pub fn value(
        &self,
        key: &str,
        env: &dyn Env,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<(CVal, Span)> {
        let f = self.get(key)?;
        match &f.value {
            Value::Expr(e) => match eval(e, env) {
                Ok(v) => Some((v, e.span)),
                Err(d) => {
                    diags.push(d);
                    None
                }
            },
            other => {
                diags.push(Diagnostic::error(
                    "E0207",
                    format!("`{key}` of {} takes a single value", self.what),
                    other.span(),
                    "not a single value",
                ));
                None
            }
        }
    }

    /// Reports a bare name that is close to a parameter's name as a likely typo of it
    /// (`count = cont`), instead of "must be a number, not the name `cont`".
    fn misspelt_param(&self, v: &CVal, env: &dyn Env, diags: &mut Vec<Diagnostic>) -> bool {
        let CVal::Name(id) = v else { return false };
        let names = env.names();
        let Some(h) = did_you_mean(&id.name, names.iter().map(|s| s.as_str())) else {
            return false;
        };
        diags.push(
            Diagnostic::error(
                "E0203",
                format!("unknown name `{}`", id.name),
                id.span,
                "not a parameter",
            )
            .with_help(format!("did you mean `{h}`?")),
        );
        true
    }

    /// A scalar of dimension `dim` in SI, range-checked.
    #[allow(clippy::too_many_arguments)]
    pub fn num(
        &self,
        key: &str,
        dim: Dim,
        lo: Bound,
        hi: Bound,
        required: Option<&str>,
        env: &dyn Env,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<f64> {
        let Some((v, span)) = self.value(key, env, diags) else {
            if let (Some(ex), None) = (required, self.get(key)) {
                self.missing(key, ex, diags);
            }
            return None;
        };
        if self.misspelt_param(&v, env, diags) {
            return None;
        }
        let x = match v {
            CVal::Num(x, d) if d == dim || (x == 0.0 && d.is_none()) => x,
            CVal::Num(_, d) => {
                diags.push(wrong_dim(key, &self.what, dim, d, span));
                return None;
            }
            other => {
                diags.push(
                    Diagnostic::error(
                        "E0207",
                        format!(
                            "`{key}` must be {}, not {}",
                            dim.with_article(),
                            other.describe()
                        ),
                        span,
                        other.describe(),
                    )
                    .with_help(format!(
                        "write a number with a unit of {}",
                        dim.value_unit()
                    )),
                );
                return None;
            }
        };
        check_range(key, (x, dim), lo, hi, span, diags)?;
        Some(x)
    }

    /// A positive scalar of dimension `dim` in SI (the common case: sizes, moduli, densities).
    pub fn positive(
        &self,
        key: &str,
        dim: Dim,
        required: Option<&str>,
        env: &dyn Env,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<f64> {
        self.num(
            key,
            dim,
            Bound::Excl(0.0),
            Bound::None,
            required,
            env,
            diags,
        )
    }

    /// A whole number ≥ `min`, at most `max`.
    #[allow(clippy::too_many_arguments)]
    pub fn int(
        &self,
        key: &str,
        min: u64,
        max: u64,
        required: Option<&str>,
        env: &dyn Env,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<u64> {
        let Some((v, span)) = self.value(key, env, diags) else {
            if let (Some(ex), None) = (required, self.get(key)) {
                self.missing(key, ex, diags);
            }
            return None;
        };
        if self.misspelt_param(&v, env, diags) {
            return None;
        }
        to_int(key, &v, span, min, max, diags)
    }

    /// A tuple of `n` numbers of dimension `dim`.
    pub fn tuple(
        &self,
        key: &str,
        n: usize,
        dim: Dim,
        required: Option<&str>,
        env: &dyn Env,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<Vec<f64>> {
        let Some((v, span)) = self.value(key, env, diags) else {
            if let (Some(ex), None) = (required, self.get(key)) {
                self.missing(key, ex, diags);
            }
            return None;
        };
        if self.misspelt_param(&v, env, diags) {
            return None;
        }
        to_tuple(key, &self.what, &v, span, n, dim, diags)
    }

    /// A 3-vector of dimension `dim`.
    pub fn vec3(
        &self,
        key: &str,
        dim: Dim,
        required: Option<&str>,
        env: &dyn Env,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<[f64; 3]> {
        self.tuple(key, 3, dim, required, env, diags)
            .map(|v| [v[0], v[1], v[2]])
    }

    /// A bare name (a reference to a material, shape, …, or a keyword value).
    pub fn name(
        &self,
        key: &str,
        required: Option<&str>,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<Ident> {
        let Some(f) = self.get(key) else {
            if let Some(ex) = required {
                self.missing(key, ex, diags);
            }
            return None;
        };
        match &f.value {
            Value::Expr(e) => match &e.kind {
                dem_grammar::ast::ExprKind::Var(id) => Some(id.clone()),
                _ => {
                    diags.push(
                        Diagnostic::error(
                            "E0207",
                            format!("`{key}` of {} must be a name", self.what),
                            e.span,
                            "not a name",
                        )
                        .with_help(
                            required
                                .map(|r| format!("for example `{key} = {r}`"))
                                .unwrap_or_default(),
                        ),
                    );
                    None
                }
            },
            other => {
                diags.push(Diagnostic::error(
                    "E0207",
                    format!("`{key}` of {} must be a name", self.what),
                    other.span(),
                    "not a name",
                ));
                None
            }
        }
    }

    /// A string.
    pub fn string(
        &self,
        key: &str,
        required: Option<&str>,
        env: &dyn Env,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<(String, Span)> {
        let Some((v, span)) = self.value(key, env, diags) else {
            if let (Some(ex), None) = (required, self.get(key)) {
                self.missing(key, ex, diags);
            }
            return None;
        };
        match v {
            CVal::Str(s) => Some((s, span)),
            other => {
                diags.push(
                    Diagnostic::error(
                        "E0207",
                        format!("`{key}` must be a string, not {}", other.describe()),
                        span,
                        "",
                    )
                    .with_help(format!("write `{key} = \"…\"`")),
                );
                None
            }
        }
    }

    /// `true` or `false`.
    pub fn boolean(&self, key: &str, env: &dyn Env, diags: &mut Vec<Diagnostic>) -> Option<bool> {
        let (v, span) = self.value(key, env, diags)?;
        match v {
            CVal::Bool(b) => Some(b),
            other => {
                diags.push(Diagnostic::error(
                    "E0207",
                    format!("`{key}` must be true or false, not {}", other.describe()),
                    span,
                    "",
                ));
                None
            }
        }
    }
}

/// An error for a value of the wrong dimension.
pub fn wrong_dim(key: &str, what: &str, want: Dim, got: Dim, span: Span) -> Diagnostic {
    Diagnostic::error(
        "E0111",
        format!(
            "`{key}` of {what} must be {}, but this is {}",
            want.with_article(),
            got.with_article()
        ),
        span,
        format!("{got}"),
    )
    .with_help(format!("write it in units of {}", want.value_unit()))
}

/// Checks `lo ≤/< x ≤/< hi`.
pub fn check_range(
    key: &str,
    (x, dim): (f64, Dim),
    lo: Bound,
    hi: Bound,
    span: Span,
    diags: &mut Vec<Diagnostic>,
) -> Option<()> {
    let ok_lo = match lo {
        Bound::None => true,
        Bound::Incl(v) => x >= v,
        Bound::Excl(v) => x > v,
    };
    let ok_hi = match hi {
        Bound::None => true,
        Bound::Incl(v) => x <= v,
        Bound::Excl(v) => x < v,
    };
    if ok_lo && ok_hi && x.is_finite() {
        return Some(());
    }
    let l = match lo {
        Bound::None => "(-∞".to_string(),
        Bound::Incl(v) => format!("[{v}"),
        Bound::Excl(v) => format!("({v}"),
    };
    let h = match hi {
        Bound::None => "∞)".to_string(),
        Bound::Incl(v) => format!("{v}]"),
        Bound::Excl(v) => format!("{v})"),
    };
    let range = if matches!(hi, Bound::None) {
        match lo {
            Bound::Excl(0.0) => "positive".to_string(),
            Bound::Incl(0.0) => "zero or more".to_string(),
            _ => format!("in {l}, {h}"),
        }
    } else {
        format!("in {l}, {h}")
    };
    diags.push(Diagnostic::error(
        "E0301",
        format!(
            "`{key}` must be {range}; this is {}{}",
            fmt_num(x),
            if dim == Dim::NONE {
                String::new()
            } else {
                format!(" {}", dim.si())
            }
        ),
        span,
        "out of range",
    ));
    None
}

/// A number in short form for messages.
pub fn fmt_num(x: f64) -> String {
    // Six significant digits: a message has no use for the last bits of a sum
    // (`1.0000000000000002e14` steps).
    let x = if x.is_finite() {
        format!("{x:.5e}").parse().unwrap_or(x)
    } else {
        x
    };
    if x != 0.0 && (x.abs() >= 1e6 || x.abs() < 1e-3) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A whole number in [min, max].
pub fn to_int(
    key: &str,
    v: &CVal,
    span: Span,
    min: u64,
    max: u64,
    diags: &mut Vec<Diagnostic>,
) -> Option<u64> {
    match v {
        CVal::Num(x, d) if d.is_none() => {
            if x.fract() != 0.0 || !x.is_finite() {
                diags.push(Diagnostic::error(
                    "E0207",
                    format!("`{key}` must be a whole number, not {}", fmt_num(*x)),
                    span,
                    "not whole",
                ));
                return None;
            }
            if *x < min as f64 {
                diags.push(Diagnostic::error(
                    "E0301",
                    format!("`{key}` must be at least {min}; this is {}", fmt_num(*x)),
                    span,
                    "too small",
                ));
                return None;
            }
            if *x > max as f64 {
                diags.push(
                    Diagnostic::error(
                        "E0302",
                        format!(
                            "`{key}` is {}, more than the limit of {}",
                            fmt_num(*x),
                            fmt_num(max as f64)
                        ),
                        span,
                        "too large",
                    )
                    .with_help("dem refuses sizes it could not allocate; reduce the value"),
                );
                return None;
            }
            Some(*x as u64)
        }
        other => {
            diags.push(Diagnostic::error(
                "E0207",
                format!("`{key}` must be a whole number, not {}", other.describe()),
                span,
                "",
            ));
            None
        }
    }
}

/// A tuple of `n` numbers of dimension `dim`.
pub fn to_tuple(
    key: &str,
    what: &str,
    v: &CVal,
    span: Span,
    n: usize,
    dim: Dim,
    diags: &mut Vec<Diagnostic>,
) -> Option<Vec<f64>> {
    match v {
        CVal::Tuple(t, d) if t.len() == n => {
            if *d != dim && !(d.is_none() && t.iter().all(|x| *x == 0.0)) {
                diags.push(wrong_dim(key, what, dim, *d, span));
                return None;
            }
            if t.iter().any(|x| !x.is_finite()) {
                diags.push(Diagnostic::error(
                    "E0301",
                    format!("`{key}` has a component that is not finite"),
                    span,
                    "",
                ));
                return None;
            }
            Some(t.clone())
        }
        CVal::Tuple(t, _) => {
            diags.push(Diagnostic::error(
                "E0207",
                format!("`{key}` needs {n} components, not {}", t.len()),
                span,
                "",
            ));
            None
        }
        other => {
            let example = if n == 3 {
                format!("(0, 0, 0) {}", dim.si())
            } else {
                format!("a tuple of {n}")
            };
            diags.push(
                Diagnostic::error(
                    "E0207",
                    format!("`{key}` must be a tuple of {n}, not {}", other.describe()),
                    span,
                    "",
                )
                .with_help(format!("for example `{key} = {example}`")),
            );
            None
        }
    }
}

/// The unit factors written anywhere in `e`.
fn expr_units<'a>(e: &'a Expr, out: &mut Vec<&'a UnitFactor>) {
    let mut names = Vec::new();
    expr_parts(e, out, &mut names);
}

/// The unit factors and the names written anywhere in `e`.
pub fn expr_parts<'a>(e: &'a Expr, units: &mut Vec<&'a UnitFactor>, names: &mut Vec<&'a Ident>) {
    match &e.kind {
        ExprKind::Number { unit, .. } => units.extend(unit.iter().flat_map(|u| &u.factors)),
        ExprKind::Tuple { items, unit, .. } => {
            for i in items {
                expr_parts(i, units, names);
            }
            units.extend(unit.iter().flat_map(|u| &u.factors));
        }
        ExprKind::Paren { inner, unit } => {
            expr_parts(inner, units, names);
            units.extend(unit.iter().flat_map(|u| &u.factors));
        }
        ExprKind::Call { args, .. } => {
            for a in args {
                expr_parts(&a.value, units, names);
            }
        }
        ExprKind::Unary { expr, .. } | ExprKind::Member { expr, .. } => {
            expr_parts(expr, units, names)
        }
        ExprKind::Binary { lhs, rhs, .. } => {
            expr_parts(lhs, units, names);
            expr_parts(rhs, units, names);
        }
        ExprKind::If {
            branches,
            otherwise,
        } => {
            for (c, v) in branches {
                expr_parts(c, units, names);
                expr_parts(v, units, names);
            }
            expr_parts(otherwise, units, names);
        }
        ExprKind::Var(id) => names.push(id),
        ExprKind::Str(_) => {}
    }
}

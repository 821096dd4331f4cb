//! The canonical formatter behind `dem fmt`.
//!
//! Layout: four-space indentation; one declaration, entry or statement per line; a body of
//! plain fields that fits in [`WIDTH`] columns goes on one line (`{ a = 1, b = 2 }`); binary
//! operators are spaced except `^`; at most one blank line is kept where the source had one.
//! Comments are kept: own-line comments before the thing they precede, trailing comments on
//! its line. An element with a comment inside its own text (say, in the middle of an
//! expression) is kept verbatim rather than risk moving the comment. Formatting is idempotent.

use crate::ast::*;
use crate::diag::Diagnostic;
use crate::parse::parse;

/// Line width the formatter aims to stay within.
pub const WIDTH: usize = 100;

/// Formats a case file canonically.
pub fn format(source: &str) -> Result<String, Diagnostic> {
    let file = parse(source)?;
    Ok(format_file(source, &file))
}

/// Formats an already parsed file; `source` must be the text it was parsed from.
pub fn format_file(source: &str, file: &File) -> String {
    let mut p = Printer {
        src: source,
        comments: &file.comments,
        next: 0,
        out: String::new(),
    };
    let mut prev_end = 0;
    for (i, item) in file.items.iter().enumerate() {
        let span = item.span();
        p.leading(prev_end, span.start, 0, i > 0);
        if i > 0 && !p.out.ends_with("\n\n") && p.blank_between(prev_end, span.start) {
            p.out.push('\n');
        }
        p.item(item);
        // A bare `keyword` would take the next item's first word as its name: keep the `;`.
        if matches!(item, Item::Decl(d) if d.name.is_none() && d.partner.is_none() && d.value.is_none() && d.body.is_none())
            && i + 1 < file.items.len()
        {
            p.out.push(';');
        }
        p.trailing(span.end);
        p.out.push('\n');
        prev_end = span.end;
    }
    p.leading(prev_end, source.len() + 1, 0, !file.items.is_empty());
    let mut out = p.out;
    while out.ends_with("\n\n") {
        out.pop();
    }
    if out.is_empty() {
        return out;
    }
    if !out.ends_with('\n') {
        out.push('\n');
    }
    out
}

struct Printer<'a> {
    src: &'a str,
    comments: &'a [Comment],
    next: usize,
    out: String,
}

fn indent(n: usize) -> String {
    "    ".repeat(n)
}

impl<'a> Printer<'a> {
    fn blank_between(&self, a: usize, b: usize) -> bool {
        let a = a.min(self.src.len());
        let b = b.min(self.src.len()).max(a);
        let gap = &self.src[a..b];
        // A blank line is two newlines with only spaces between them.
        let mut newlines = 0;
        for c in gap.chars() {
            match c {
                '\n' => {
                    newlines += 1;
                    if newlines >= 2 {
                        return true;
                    }
                }
                ' ' | '\t' | '\r' => {}
                _ => newlines = 0,
            }
        }
        false
    }

    /// Emits own-line comments that start before `pos`.
    fn leading(&mut self, mut prev_end: usize, pos: usize, depth: usize, not_first: bool) {
        let mut first = true;
        while let Some(c) = self.comments.get(self.next) {
            if c.span.start >= pos {
                break;
            }
            if (not_first || !first)
                && self.blank_between(prev_end, c.span.start)
                && !self.out.ends_with("\n\n")
            {
                self.out.push('\n');
            }
            self.out.push_str(&indent(depth));
            self.out.push_str(&c.text);
            self.out.push('\n');
            prev_end = c.span.end;
            first = false;
            self.next += 1;
        }
    }

    /// Appends a comment that starts on the same line after `end`.
    fn trailing(&mut self, end: usize) {
        while let Some(c) = self.comments.get(self.next) {
            let gap = self
                .src
                .get(end.min(c.span.start)..c.span.start)
                .unwrap_or("\n");
            if c.span.start < end
                || gap.contains('\n')
                || !gap
                    .trim()
                    .trim_matches(|ch| ch == ',' || ch == ';')
                    .is_empty()
            {
                break;
            }
            self.out.push(' ');
            self.out.push_str(&c.text);
            self.next += 1;
            if c.text.starts_with("//") {
                break;
            }
        }
    }

    /// Whether an unconsumed comment starts inside `[a, b)`.
    fn comment_in(&self, a: usize, b: usize) -> bool {
        self.comments[self.next..]
            .iter()
            .any(|c| c.span.start >= a && c.span.start < b)
    }

    fn verbatim(&mut self, span: Span) {
        let text = self.src.get(span.start..span.end).unwrap_or("");
        self.out.push_str(text);
        while let Some(c) = self.comments.get(self.next) {
            if c.span.start < span.end {
                self.next += 1;
            } else {
                break;
            }
        }
    }

    fn col(&self) -> usize {
        self.out
            .rsplit('\n')
            .next()
            .map(|l| l.chars().count())
            .unwrap_or(0)
    }

    fn item(&mut self, item: &Item) {
        match item {
            Item::Decl(d) => self.decl(d, 0),
            Item::Law(l) => self.law(l),
            Item::Schedule(s) => self.schedule(s),
        }
    }

    fn decl(&mut self, d: &Decl, depth: usize) {
        let header_end = d
            .value
            .as_ref()
            .map(|v| v.span().start)
            .or(d.body.as_ref().map(|b| b.span.start))
            .unwrap_or(d.span.end);
        if self.comment_in(d.span.start, header_end) {
            return self.verbatim(d.span);
        }
        let mut head = d.keyword.name.clone();
        if let Some(n) = &d.name {
            head.push(' ');
            head.push_str(&n.name);
        }
        if let Some(p) = &d.partner {
            head.push_str(" ~ ");
            head.push_str(&p.name);
        }
        self.out.push_str(&head);
        if let Some(v) = &d.value {
            self.out.push_str(" = ");
            self.value(v, depth);
        }
        if let Some(b) = &d.body {
            self.out.push(' ');
            self.body(b, depth);
        }
    }

    fn value(&mut self, v: &Value, depth: usize) {
        match v {
            Value::Ctor(kind, body, span) => {
                if self.comment_in(span.start, body.span.start) {
                    return self.verbatim(*span);
                }
                self.out.push_str(&kind.name);
                self.out.push(' ');
                self.body(body, depth);
            }
            _ => {
                if self.comment_in(v.span().start, v.span().end) {
                    return self.verbatim(v.span());
                }
                let inline = value_inline(v);
                if self.col() + inline.len() <= WIDTH || !matches!(v, Value::List(..)) {
                    self.out.push_str(&inline);
                } else if let Value::List(items, _) = v {
                    self.out.push_str("[\n");
                    for it in items {
                        self.out.push_str(&indent(depth + 1));
                        self.value(it, depth + 1);
                        self.out.push_str(",\n");
                    }
                    self.out.push_str(&indent(depth));
                    self.out.push(']');
                }
            }
        }
    }

    /// Whether a body can go on one line: plain fields only, no comments, inline values.
    fn body_inline(&self, b: &Body) -> Option<String> {
        if b.entries.is_empty() {
            return Some("{}".into());
        }
        if self.comment_in(b.span.start, b.span.end) {
            return None;
        }
        let mut parts = Vec::new();
        for e in &b.entries {
            match e {
                Entry::Field(f) => match &f.value {
                    Value::Ctor(k, inner, _) => {
                        let s = self.body_inline(inner)?;
                        if inner.entries.iter().any(|e| matches!(e, Entry::Block(_))) {
                            return None;
                        }
                        parts.push(format!("{} = {} {}", f.key.name, k.name, s));
                    }
                    v => parts.push(format!("{} = {}", f.key.name, value_inline(v))),
                },
                Entry::Block(_) => return None,
            }
        }
        Some(format!("{{ {} }}", parts.join(", ")))
    }

    fn body(&mut self, b: &Body, depth: usize) {
        if let Some(s) = self.body_inline(b) {
            if self.col() + s.len() <= WIDTH {
                self.out.push_str(&s);
                return;
            }
        }
        self.out.push_str("{\n");
        let mut prev_end = b.span.start + 1;
        for (i, e) in b.entries.iter().enumerate() {
            let span = e.span();
            self.leading(prev_end, span.start, depth + 1, i > 0);
            if i > 0
                && !self.out.ends_with("{\n")
                && !self.out.ends_with("\n\n")
                && self.blank_between(prev_end, span.start)
            {
                self.out.push('\n');
            }
            self.out.push_str(&indent(depth + 1));
            self.entry(e, depth + 1);
            self.trailing(span.end);
            self.out.push('\n');
            prev_end = span.end;
        }
        self.leading(prev_end, b.span.end, depth + 1, !b.entries.is_empty());
        self.out.push_str(&indent(depth));
        self.out.push('}');
    }

    fn entry(&mut self, e: &Entry, depth: usize) {
        match e {
            Entry::Field(f) => {
                if self.comment_in(f.span.start, f.value.span().start) {
                    return self.verbatim(f.span);
                }
                self.out.push_str(&f.key.name);
                self.out.push_str(" = ");
                self.value(&f.value, depth);
            }
            Entry::Block(b) => {
                if self.comment_in(b.span.start, b.body.span.start) {
                    return self.verbatim(b.span);
                }
                self.out.push_str(&b.kind.name);
                if let Some(n) = &b.name {
                    self.out.push(' ');
                    self.out.push_str(&n.name);
                }
                self.out.push(' ');
                self.body(&b.body, depth);
            }
        }
    }

    fn law(&mut self, l: &Law) {
        if self.comment_in(l.span.start, l.body_span.start) {
            return self.verbatim(l.span);
        }
        self.out.push_str("law ");
        self.out.push_str(&l.name.name);
        if let Some(ps) = &l.params {
            let parts: Vec<String> = ps
                .iter()
                .map(|p| {
                    let mut s = p.name.name.clone();
                    if let Some(t) = &p.ty {
                        s.push_str(": ");
                        s.push_str(&type_str(t));
                    }
                    if let Some(d) = &p.default {
                        s.push_str(" = ");
                        s.push_str(&expr_str(d));
                    }
                    s
                })
                .collect();
            self.out.push('(');
            self.out.push_str(&parts.join(", "));
            self.out.push(')');
        }
        self.out.push_str(" for ");
        self.out.push_str(&l.kind.name);
        self.out.push(' ');
        self.stmts(&l.body, l.body_span, 0);
    }

    fn stmts(&mut self, stmts: &[Stmt], span: Span, depth: usize) {
        self.out.push_str("{\n");
        let mut prev_end = span.start + 1;
        for (i, s) in stmts.iter().enumerate() {
            let sp = s.span();
            self.leading(prev_end, sp.start, depth + 1, i > 0);
            if i > 0
                && !self.out.ends_with("{\n")
                && !self.out.ends_with("\n\n")
                && self.blank_between(prev_end, sp.start)
            {
                self.out.push('\n');
            }
            self.out.push_str(&indent(depth + 1));
            self.stmt(s, depth + 1);
            self.trailing(sp.end);
            self.out.push('\n');
            prev_end = sp.end;
        }
        self.leading(prev_end, span.end, depth + 1, !stmts.is_empty());
        self.out.push_str(&indent(depth));
        self.out.push('}');
    }

    fn stmt(&mut self, s: &Stmt, depth: usize) {
        match s {
            Stmt::Let {
                name,
                ty,
                value,
                span,
            } => {
                if self.comment_in(span.start, span.end) {
                    return self.verbatim(*span);
                }
                self.out.push_str("let ");
                self.out.push_str(&name.name);
                if let Some(t) = ty {
                    self.out.push_str(": ");
                    self.out.push_str(&type_str(t));
                }
                self.out.push_str(" = ");
                self.out.push_str(&expr_str(value));
            }
            Stmt::State {
                name,
                ty,
                init,
                span,
            } => {
                if self.comment_in(span.start, span.end) {
                    return self.verbatim(*span);
                }
                self.out.push_str(&format!(
                    "state {}: {} = {}",
                    name.name,
                    type_str(ty),
                    expr_str(init)
                ));
            }
            Stmt::Assign {
                target,
                value,
                span,
            } => {
                if self.comment_in(span.start, span.end) {
                    return self.verbatim(*span);
                }
                self.out
                    .push_str(&format!("{} = {}", target.name, expr_str(value)));
            }
            Stmt::If {
                branches,
                otherwise,
                span,
            } => {
                // Comments inside the conditions (not the bodies) keep the statement verbatim.
                let in_cond = branches
                    .iter()
                    .any(|(c, _)| self.comment_in(c.span.start, c.span.end));
                if in_cond {
                    return self.verbatim(*span);
                }
                for (i, (cond, body)) in branches.iter().enumerate() {
                    if i > 0 {
                        self.out.push_str(" else ");
                    }
                    self.out.push_str("if ");
                    self.out.push_str(&expr_str(cond));
                    self.out.push(' ');
                    let end = branches
                        .get(i + 1)
                        .map(|(c, _)| c.span.start)
                        .or(otherwise
                            .as_ref()
                            .and_then(|o| o.first().map(|s| s.span().start)))
                        .unwrap_or(span.end);
                    let bspan = block_span(self.src, cond.span.end, body, end);
                    self.stmts(body, bspan, depth);
                }
                if let Some(o) = otherwise {
                    self.out.push_str(" else ");
                    let start = branches
                        .last()
                        .map(|(_, b)| b.last().map(|s| s.span().end).unwrap_or(span.start))
                        .unwrap_or(span.start);
                    let bspan = block_span(self.src, start, o, span.end);
                    self.stmts(o, bspan, depth);
                }
            }
        }
    }

    fn schedule(&mut self, s: &Schedule) {
        self.out.push_str("schedule {\n");
        let mut prev_end = s.span.start + 1;
        for (i, st) in s.stmts.iter().enumerate() {
            let sp = st.span();
            self.leading(prev_end, sp.start, 1, i > 0);
            if i > 0
                && !self.out.ends_with("{\n")
                && !self.out.ends_with("\n\n")
                && self.blank_between(prev_end, sp.start)
            {
                self.out.push('\n');
            }
            self.out.push_str(&indent(1));
            if self.comment_in(sp.start, sp.end) {
                self.verbatim(sp);
            } else {
                match st {
                    SchedStmt::Dt { value, .. } => {
                        self.out.push_str(&format!("dt = {}", expr_str(value)))
                    }
                    SchedStmt::Run { duration, .. } => {
                        self.out.push_str(&format!("run {}", expr_str(duration)))
                    }
                    SchedStmt::Timed {
                        when,
                        time,
                        actions,
                        ..
                    } => {
                        let w = match when {
                            When::At => "at",
                            When::Every => "every",
                        };
                        let acts: Vec<String> = actions.iter().map(action_str).collect();
                        self.out
                            .push_str(&format!("{w} {}: {}", expr_str(time), acts.join(", ")));
                        // `every 1 ms: write` would take a following `run` or `dt` as its argument.
                        let open = actions
                            .last()
                            .is_some_and(|a| a.args.is_empty() && a.path.is_none());
                        if open && i + 1 < s.stmts.len() {
                            self.out.push(';');
                        }
                    }
                }
            }
            self.trailing(sp.end);
            self.out.push('\n');
            prev_end = sp.end;
        }
        self.leading(prev_end, s.span.end, 1, !s.stmts.is_empty());
        self.out.push('}');
    }
}

/// The span of the braces around a statement block that lies between `from` and `to`.
fn block_span(src: &str, from: usize, body: &[Stmt], to: usize) -> Span {
    let from = from.min(src.len());
    let open = body
        .first()
        .map(|s| s.span().start)
        .unwrap_or(to)
        .min(src.len())
        .max(from);
    let start = src[from..open].find('{').map(|i| from + i).unwrap_or(from);
    let last = body
        .last()
        .map(|s| s.span().end)
        .unwrap_or(start + 1)
        .min(src.len());
    let to = to.min(src.len()).max(last);
    let end = src[last..to].find('}').map(|i| last + i + 1).unwrap_or(to);
    Span::new(start, end)
}

fn action_str(a: &Action) -> String {
    let mut s = a.verb.name.clone();
    if !a.args.is_empty() {
        s.push(' ');
        s.push_str(
            &a.args
                .iter()
                .map(|i| i.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        );
    }
    if let Some((p, _)) = &a.path {
        s.push_str(if a.arrow { " -> " } else { " " });
        s.push_str(&string_lit(p));
    }
    s
}

fn value_inline(v: &Value) -> String {
    match v {
        Value::Expr(e) => expr_str(e),
        Value::List(items, _) => format!(
            "[{}]",
            items
                .iter()
                .map(value_inline)
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Value::Ctor(k, b, _) => {
            let parts: Vec<String> = b
                .entries
                .iter()
                .map(|e| match e {
                    Entry::Field(f) => format!("{} = {}", f.key.name, value_inline(&f.value)),
                    Entry::Block(b) => format!(
                        "{} {}",
                        b.kind.name,
                        value_inline(&Value::Ctor(b.kind.clone(), b.body.clone(), b.span))
                    ),
                })
                .collect();
            if parts.is_empty() {
                format!("{} {{}}", k.name)
            } else {
                format!("{} {{ {} }}", k.name, parts.join(", "))
            }
        }
    }
}

/// A unit as canonical text.
pub fn unit_str(u: &Unit) -> String {
    let mut s = String::new();
    if u.reciprocal {
        s.push('1');
    }
    for (i, f) in u.factors.iter().enumerate() {
        if f.divide {
            s.push('/');
        } else if i > 0 {
            s.push('*');
        }
        s.push_str(&f.symbol);
        if let Some(e) = &f.exponent {
            s.push('^');
            s.push_str(e);
        }
    }
    s
}

fn type_str(t: &TypeAnn) -> String {
    match (&t.vector, &t.unit) {
        (true, Some(u)) => format!("Vec3 {}", unit_str(u)),
        (true, None) => "Vec3".into(),
        (false, Some(u)) => unit_str(u),
        (false, None) => "1".into(),
    }
}

fn string_lit(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn with_unit(mut s: String, u: &Option<Unit>) -> String {
    if let Some(u) = u {
        // `10. s` would read back as a member access: a number ending in a point keeps its
        // unit attached, as written.
        if !s.ends_with('.') {
            s.push(' ');
        }
        s.push_str(&unit_str(u));
    }
    s
}

/// An expression as canonical one-line text.
pub fn expr_str(e: &Expr) -> String {
    match &e.kind {
        ExprKind::Number { text, unit, .. } => with_unit(text.clone(), unit),
        ExprKind::Tuple {
            items,
            unit,
            trailing_comma,
        } => {
            let mut s = format!(
                "({}",
                items.iter().map(expr_str).collect::<Vec<_>>().join(", ")
            );
            if *trailing_comma {
                s.push(',');
            }
            s.push(')');
            with_unit(s, unit)
        }
        ExprKind::Paren { inner, unit } => with_unit(format!("({})", expr_str(inner)), unit),
        ExprKind::Str(s) => string_lit(s),
        ExprKind::Var(i) => i.name.clone(),
        ExprKind::Call { func, args } => {
            let a: Vec<String> = args
                .iter()
                .map(|a| match &a.name {
                    Some(n) => format!("{} = {}", n.name, expr_str(&a.value)),
                    None => expr_str(&a.value),
                })
                .collect();
            format!("{}({})", func.name, a.join(", "))
        }
        ExprKind::Unary { op, expr } => {
            let o = match op {
                UnOp::Neg => "-",
                UnOp::Not => "!",
            };
            format!("{o}{}", expr_str(expr))
        }
        ExprKind::Binary { op, lhs, rhs } => {
            if *op == BinOp::Pow {
                // `(2 mm) ^ 2` written `2 mm ^ 2` must not become `2 mm^2` (a unit exponent).
                let unit_lhs = matches!(
                    &lhs.kind,
                    ExprKind::Number { unit: Some(_), .. }
                        | ExprKind::Tuple { unit: Some(_), .. }
                        | ExprKind::Paren { unit: Some(_), .. }
                );
                let sep = if unit_lhs { " ^ " } else { "^" };
                format!("{}{sep}{}", expr_str(lhs), expr_str(rhs))
            } else {
                format!("{} {} {}", expr_str(lhs), op.symbol(), expr_str(rhs))
            }
        }
        ExprKind::If {
            branches,
            otherwise,
        } => {
            let mut s = String::new();
            for (i, (c, v)) in branches.iter().enumerate() {
                if i > 0 {
                    s.push_str(" else ");
                }
                s.push_str(&format!("if {} {{ {} }}", expr_str(c), expr_str(v)));
            }
            s.push_str(&format!(" else {{ {} }}", expr_str(otherwise)));
            s
        }
        ExprKind::Member { expr, member } => format!("{}.{}", expr_str(expr), member.name),
    }
}

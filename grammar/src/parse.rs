//! The parser: source text (or raw bytes) to a [`File`] syntax tree.
//!
//! The pest grammar (`dem.pest`) recognises the text; this module builds the tree, resolves
//! operator precedence, and guards against inputs that would make a recursive parser blow up
//! (size, bracket nesting and expression depth are bounded before or while parsing).

use crate::ast::*;
use crate::diag::Diagnostic;
use pest::iterators::Pair;
use pest::Parser;

#[derive(pest_derive::Parser)]
#[grammar = "dem.pest"]
struct DemParser;

/// Largest case file accepted, in bytes. Case files are small; anything larger is almost
/// certainly not a case.
pub const MAX_SOURCE_BYTES: usize = 4 * 1024 * 1024;
/// Deepest bracket nesting accepted.
pub const MAX_NESTING: usize = 64;
/// Deepest expression tree accepted. The checker and formatter recurse over the tree; 128
/// levels keep a debug build within a 2 MB thread stack.
pub const MAX_EXPR_DEPTH: usize = 128;

/// Checks raw bytes (size, UTF-8, NUL bytes) and returns the text.
pub fn decode(bytes: &[u8]) -> Result<&str, Diagnostic> {
    if bytes.len() > MAX_SOURCE_BYTES {
        return Err(Diagnostic::error(
            "E0003",
            format!(
                "file too large: {} bytes (a case file may have at most {} bytes)",
                bytes.len(),
                MAX_SOURCE_BYTES
            ),
            Span::new(0, 0),
            "",
        )
        .with_help("is this a case file? Bring large data in through files named in the case (mesh = \"…\", file = \"…\")"));
    }
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let at = e.valid_up_to();
        Diagnostic::error(
            "E0002",
            "the file is not valid UTF-8 text",
            Span::new(at, at + 1),
            "invalid byte here",
        )
        .with_help("case files are UTF-8 text; is this a binary file?")
    })?;
    if let Some(at) = text.find('\0') {
        return Err(Diagnostic::error(
            "E0002",
            "the file contains a NUL byte",
            Span::new(at, at + 1),
            "NUL byte",
        )
        .with_help("case files are text; is this a binary file?"));
    }
    Ok(text)
}

/// Parses raw bytes: [`decode`] then [`parse`].
pub fn parse_bytes(bytes: &[u8]) -> Result<File, Diagnostic> {
    parse(decode(bytes)?)
}

/// Parses a case file.
pub fn parse(source: &str) -> Result<File, Diagnostic> {
    if source.len() > MAX_SOURCE_BYTES {
        return decode(source.as_bytes()).map(|_| File {
            items: vec![],
            comments: vec![],
        });
    }
    let scan = scan(source)?;
    let pairs = DemParser::parse(Rule::file, source).map_err(|e| syntax_error(source, e))?;
    let mut b = Builder {
        depth: 0,
        src: source,
        comments: scan.comments.iter().map(|c| c.span).collect(),
    };
    let mut items = Vec::new();
    for pair in pairs.take(1) {
        for p in inner(pair) {
            match p.as_rule() {
                Rule::decl => items.push(Item::Decl(b.decl(p)?)),
                Rule::law_decl => items.push(Item::Law(b.law(p)?)),
                Rule::schedule_decl => items.push(Item::Schedule(b.schedule(p)?)),
                _ => {}
            }
        }
    }
    Ok(File {
        items,
        comments: scan.comments,
    })
}

/// Parses a single expression (used for `--set NAME=VALUE`).
pub fn parse_expr(source: &str) -> Result<Expr, Diagnostic> {
    scan(source)?;
    let mut pairs = DemParser::parse(Rule::expr, source).map_err(|e| syntax_error(source, e))?;
    let pair = pairs
        .next()
        .ok_or_else(|| Diagnostic::error("E0001", "expected an expression", Span::new(0, 0), ""))?;
    let end = pair.as_span().end();
    if source[end..].trim().is_empty() {
        Builder {
            depth: 0,
            src: source,
            comments: vec![],
        }
        .expr(pair)
    } else {
        Err(Diagnostic::error(
            "E0001",
            "unexpected text after the value",
            Span::new(end, source.len()),
            "not part of the value",
        ))
    }
}

struct Scan {
    comments: Vec<Comment>,
}

/// One linear pass over the text: collects comments for the formatter and rejects nesting
/// deeper than [`MAX_NESTING`] before the recursive parser sees it.
fn scan(source: &str) -> Result<Scan, Diagnostic> {
    let bytes = source.as_bytes();
    let mut comments = Vec::new();
    let mut depth = 0usize;
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                let end = source[i..].find('\n').map(|n| i + n).unwrap_or(bytes.len());
                comments.push(Comment {
                    text: source[i..end].trim_end().to_string(),
                    span: Span::new(i, end),
                });
                i = end;
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                let Some(n) = source[i + 2..].find("*/") else {
                    return Err(Diagnostic::error(
                        "E0001",
                        "unterminated block comment",
                        Span::new(i, i + 2),
                        "this comment is never closed",
                    )
                    .with_help("close it with */"));
                };
                let end = i + 2 + n + 2;
                comments.push(Comment {
                    text: source[i..end].to_string(),
                    span: Span::new(i, end),
                });
                i = end;
            }
            b'"' => {
                let start = i;
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' && bytes[i] != b'\n' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
                if i >= bytes.len() || bytes[i] == b'\n' {
                    return Err(Diagnostic::error(
                        "E0001",
                        "unterminated string",
                        Span::new(start, start + 1),
                        "this string is never closed",
                    )
                    .with_help("strings end with \" on the same line"));
                }
                i += 1;
            }
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(Diagnostic::error(
                        "E0004",
                        format!("brackets nested too deeply (more than {MAX_NESTING} levels)"),
                        Span::new(i, i + 1),
                        "too deep",
                    )
                    .with_help("split the expression with `let` or simplify the case"));
                }
                i += 1;
            }
            b')' | b']' | b'}' => {
                depth = depth.saturating_sub(1);
                i += 1;
            }
            _ => i += 1,
        }
    }
    Ok(Scan { comments })
}

fn rule_name(r: Rule) -> Option<&'static str> {
    Some(match r {
        Rule::EOI => "end of file",
        Rule::ident | Rule::decl_name | Rule::block_name | Rule::arg_name => "a name",
        Rule::decl => "a declaration",
        Rule::law_decl => "a law",
        Rule::schedule_decl => "the schedule",
        Rule::body => "`{`",
        Rule::field => "a field (`name = value`)",
        Rule::block => "a block",
        Rule::ctor => "a constructor",
        Rule::list => "a list",
        Rule::expr => "an expression",
        Rule::quantity | Rule::number => "a number",
        Rule::group => "`(`",
        Rule::string => "a string",
        Rule::call => "a function call",
        Rule::var => "a name",
        Rule::if_expr | Rule::if_stmt => "`if`",
        Rule::else_if => "`else if`",
        Rule::unit | Rule::unit_factor | Rule::unit_symbol => "a unit",
        Rule::unit_exp => "an exponent",
        Rule::unit_op => "`*` or `/`",
        Rule::type_ann | Rule::type_unit | Rule::vec_type => "a type (a unit, `1`, or `Vec3 unit`)",
        Rule::law_params => "`(`",
        Rule::law_param => "a parameter",
        Rule::stmt_block => "`{`",
        Rule::let_stmt => "`let`",
        Rule::state_stmt => "`state`",
        Rule::assign => "an assignment",
        Rule::sched_dt => "`dt =`",
        Rule::sched_run => "`run`",
        Rule::sched_timed | Rule::when => "`at` or `every`",
        Rule::action => "an action",
        Rule::action_args => "a name",
        Rule::action_path | Rule::arrow => "a path",
        Rule::partner => "`~`",
        Rule::member => "`.`",
        Rule::neg | Rule::sub => "`-`",
        Rule::not => "`!`",
        Rule::or => "`||`",
        Rule::and => "`&&`",
        Rule::eq => "`==`",
        Rule::ne => "`!=`",
        Rule::le => "`<=`",
        Rule::ge => "`>=`",
        Rule::lt => "`<`",
        Rule::gt => "`>`",
        Rule::add => "`+`",
        Rule::mul => "`*`",
        Rule::div => "`/`",
        Rule::pow => "`^`",
        Rule::one_over => "`1/`",
        Rule::trailing_comma => "`,`",
        _ => return None,
    })
}

fn syntax_error(source: &str, e: pest::error::Error<Rule>) -> Diagnostic {
    let pos = match e.location {
        pest::error::InputLocation::Pos(p) => p,
        pest::error::InputLocation::Span((s, _)) => s,
    };
    let found = token_at(source, pos);
    let (message, expected) = match &e.variant {
        pest::error::ErrorVariant::ParsingError { positives, .. } => {
            let mut names: Vec<&str> = positives.iter().filter_map(|r| rule_name(*r)).collect();
            names.sort();
            names.dedup();
            // Operators are always possible after a value; listing them drowns the useful part.
            let ops = [
                "`||`", "`&&`", "`==`", "`!=`", "`<=`", "`>=`", "`<`", "`>`", "`+`", "`-`", "`*`",
                "`/`", "`^`", "`.`",
            ];
            let has_ops = names.iter().any(|n| ops.contains(n));
            names.retain(|n| !ops.contains(n));
            if has_ops {
                names.push("an operator");
            }
            let expected = match names.len() {
                0 => None,
                1 => Some(names[0].to_string()),
                _ => {
                    let last = names.pop().unwrap_or_default();
                    Some(format!("{} or {}", names.join(", "), last))
                }
            };
            let msg = match &found {
                Some(t) => format!("unexpected `{t}`"),
                None => "unexpected end of file".to_string(),
            };
            (msg, expected)
        }
        pest::error::ErrorVariant::CustomError { message } => (message.clone(), None),
    };
    let len = found.as_ref().map(|t| t.len()).unwrap_or(0);
    let label = match &expected {
        Some(x) => format!("expected {x}"),
        None => String::new(),
    };
    let mut d = Diagnostic::error("E0001", message, Span::new(pos, pos + len), label);
    if let Some(t) = &found {
        // `x == 1` where a field or an assignment was expected, or `if a = b` in a condition.
        let in_expr = expected
            .as_deref()
            .is_some_and(|x| x.contains("an operator"));
        if t == "="
            && (source[..pos].trim_end().ends_with('=')
                || source[pos + 1..].starts_with('=')
                || in_expr)
        {
            d = d.with_help("`==` compares; a single `=` assigns");
        } else if t.chars().all(|c| c.is_ascii_digit() || c == '.') {
            d = d.with_help(
                "a number cannot follow a value directly: did you forget an operator or a comma?",
            );
        }
    }
    d
}

fn token_at(source: &str, pos: usize) -> Option<String> {
    let rest = source.get(pos..)?;
    let c = rest.chars().next()?;
    let len = if c.is_alphanumeric() || c == '_' {
        rest.char_indices()
            .find(|(_, c)| !(c.is_alphanumeric() || *c == '_' || *c == '.'))
            .map(|(i, _)| i)
            .unwrap_or(rest.len())
    } else {
        c.len_utf8()
    };
    let t = &rest[..len.min(40)];
    let t = if t.is_char_boundary(t.len()) {
        t
    } else {
        &rest[..c.len_utf8()]
    };
    Some(t.to_string())
}

/// The inner pairs of `p` without keyword tokens.
fn inner(p: Pair<Rule>) -> impl Iterator<Item = Pair<Rule>> {
    p.into_inner().filter(|q| {
        !matches!(
            q.as_rule(),
            Rule::kw_law
                | Rule::kw_for
                | Rule::kw_schedule
                | Rule::kw_let
                | Rule::kw_state
                | Rule::kw_if
                | Rule::kw_else
                | Rule::kw_dt
                | Rule::kw_run
        )
    })
}

fn span_of(p: &Pair<Rule>) -> Span {
    let s = p.as_span();
    Span::new(s.start(), s.end())
}

fn ident(p: Pair<Rule>) -> Ident {
    // decl_name, block_name and arg_name wrap an ident.
    let span = span_of(&p);
    let name = p.as_str().trim().to_string();
    Ident { name, span }
}

fn inner_ident(p: Pair<Rule>) -> Ident {
    let span = span_of(&p);
    match inner(p).find(|q| q.as_rule() == Rule::ident) {
        Some(q) => ident(q),
        None => Ident {
            name: String::new(),
            span,
        },
    }
}

struct Builder<'s> {
    depth: usize,
    src: &'s str,
    comments: Vec<Span>,
}

type R<T> = Result<T, Diagnostic>;

impl Builder<'_> {
    /// The pair's span without the whitespace and comments pest may leave at its end.
    fn span(&self, p: &Pair<Rule>) -> Span {
        let s = span_of(p);
        let mut end = s.end;
        loop {
            let trimmed = self.src[s.start..end].trim_end();
            end = s.start + trimmed.len();
            match self
                .comments
                .iter()
                .find(|c| c.end == end && c.start >= s.start)
            {
                Some(c) => end = c.start,
                None => break,
            }
        }
        Span::new(s.start, end.max(s.start))
    }

    fn decl(&mut self, p: Pair<Rule>) -> R<Decl> {
        let span = self.span(&p);
        let mut it = inner(p);
        let keyword = it.next().map(ident).unwrap_or(Ident {
            name: String::new(),
            span,
        });
        let mut d = Decl {
            keyword,
            name: None,
            partner: None,
            value: None,
            body: None,
            span,
        };
        for q in it {
            match q.as_rule() {
                Rule::decl_name => d.name = Some(inner_ident(q)),
                Rule::partner => d.partner = Some(inner_ident(q)),
                Rule::body => d.body = Some(self.body(q)?),
                _ => d.value = Some(self.value(q)?),
            }
        }
        Ok(d)
    }

    fn body(&mut self, p: Pair<Rule>) -> R<Body> {
        let span = self.span(&p);
        let mut entries = Vec::new();
        for q in inner(p) {
            match q.as_rule() {
                Rule::field => {
                    let fspan = self.span(&q);
                    let mut it = inner(q);
                    let (Some(k), Some(v)) = (it.next(), it.next()) else {
                        continue;
                    };
                    entries.push(Entry::Field(Field {
                        key: ident(k),
                        value: self.value(v)?,
                        span: fspan,
                    }));
                }
                Rule::block => {
                    let bspan = self.span(&q);
                    let mut kind = None;
                    let mut name = None;
                    let mut body = None;
                    for r in inner(q) {
                        match r.as_rule() {
                            Rule::ident => kind = Some(ident(r)),
                            Rule::block_name => name = Some(inner_ident(r)),
                            Rule::body => body = Some(self.body(r)?),
                            _ => {}
                        }
                    }
                    if let (Some(kind), Some(body)) = (kind, body) {
                        entries.push(Entry::Block(Block {
                            kind,
                            name,
                            body,
                            span: bspan,
                        }));
                    }
                }
                _ => {}
            }
        }
        Ok(Body { entries, span })
    }

    fn value(&mut self, p: Pair<Rule>) -> R<Value> {
        let span = self.span(&p);
        match p.as_rule() {
            Rule::ctor => {
                let mut it = inner(p);
                let kind = it.next().map(ident).unwrap_or(Ident {
                    name: String::new(),
                    span,
                });
                let body = match it.next() {
                    Some(b) => self.body(b)?,
                    None => Body {
                        entries: vec![],
                        span,
                    },
                };
                Ok(Value::Ctor(kind, body, span))
            }
            Rule::list => {
                let items = inner(p).map(|q| self.value(q)).collect::<R<Vec<_>>>()?;
                Ok(Value::List(items, span))
            }
            _ => Ok(Value::Expr(self.expr(p)?)),
        }
    }

    fn enter(&mut self, span: Span) -> R<()> {
        self.depth += 1;
        if self.depth > MAX_EXPR_DEPTH {
            return Err(Diagnostic::error(
                "E0004",
                format!("expression nested too deeply (more than {MAX_EXPR_DEPTH} levels)"),
                span,
                "too deep",
            )
            .with_help("split the expression with `let`"));
        }
        Ok(())
    }

    /// Precedence climbing over the flat `prefix* primary postfix* (infix …)*` sequence.
    fn expr(&mut self, p: Pair<Rule>) -> R<Expr> {
        let span = self.span(&p);
        self.enter(span)?;
        let parts: Vec<Pair<Rule>> = inner(p).collect();
        let mut pos = 0;
        let e = self.climb(&parts, &mut pos, 0, span)?;
        self.depth -= 1;
        Ok(e)
    }

    fn climb(
        &mut self,
        parts: &[Pair<Rule>],
        pos: &mut usize,
        min_prec: u8,
        span: Span,
    ) -> R<Expr> {
        let mut lhs = self.unary(parts, pos, span)?;
        let mut chain = 0usize;
        while let Some(op_pair) = parts.get(*pos) {
            let Some(op) = binop(op_pair.as_rule()) else {
                break;
            };
            let prec = op.precedence();
            if prec < min_prec {
                break;
            }
            *pos += 1;
            let next_min = if op.right_assoc() { prec } else { prec + 1 };
            self.enter(span)?;
            let rhs = self.climb(parts, pos, next_min, span)?;
            self.depth -= 1;
            // A left-associative chain deepens the tree by one per operator.
            chain += 1;
            if self.depth + chain > MAX_EXPR_DEPTH {
                return Err(Diagnostic::error(
                    "E0004",
                    format!("expression nested too deeply (more than {MAX_EXPR_DEPTH} levels)"),
                    span,
                    "too deep",
                )
                .with_help("split the expression with `let`"));
            }
            let s = lhs.span.to(rhs.span);
            lhs = Expr {
                kind: ExprKind::Binary {
                    op,
                    lhs: Box::new(lhs),
                    rhs: Box::new(rhs),
                },
                span: s,
            };
        }
        Ok(lhs)
    }

    fn unary(&mut self, parts: &[Pair<Rule>], pos: &mut usize, span: Span) -> R<Expr> {
        let Some(p) = parts.get(*pos) else {
            return Err(Diagnostic::error(
                "E0001",
                "expected an expression",
                span,
                "",
            ));
        };
        let op = match p.as_rule() {
            Rule::neg => Some(UnOp::Neg),
            Rule::not => Some(UnOp::Not),
            _ => None,
        };
        if let Some(op) = op {
            let start = span_of(p).start;
            *pos += 1;
            self.enter(span)?;
            // A prefix binds looser than `^`: `-x^2` is `-(x^2)`.
            let operand = self.climb_prefix(parts, pos, span)?;
            self.depth -= 1;
            let s = Span::new(start, operand.span.end);
            return Ok(Expr {
                kind: ExprKind::Unary {
                    op,
                    expr: Box::new(operand),
                },
                span: s,
            });
        }
        *pos += 1;
        let mut e = self.primary(p.clone())?;
        // Each `.x` deepens the tree by one; the depth is given back once the chain is built.
        let mut members = 0;
        while let Some(q) = parts.get(*pos) {
            if q.as_rule() != Rule::member {
                break;
            }
            *pos += 1;
            self.enter(span)?;
            members += 1;
            let member = inner_ident(q.clone());
            let s = e.span.to(member.span);
            e = Expr {
                kind: ExprKind::Member {
                    expr: Box::new(e),
                    member,
                },
                span: s,
            };
        }
        self.depth -= members;
        Ok(e)
    }

    fn climb_prefix(&mut self, parts: &[Pair<Rule>], pos: &mut usize, span: Span) -> R<Expr> {
        let base = self.unary(parts, pos, span)?;
        if let Some(q) = parts.get(*pos) {
            if q.as_rule() == Rule::pow {
                *pos += 1;
                let rhs = self.climb(parts, pos, BinOp::Pow.precedence(), span)?;
                let s = base.span.to(rhs.span);
                return Ok(Expr {
                    kind: ExprKind::Binary {
                        op: BinOp::Pow,
                        lhs: Box::new(base),
                        rhs: Box::new(rhs),
                    },
                    span: s,
                });
            }
        }
        Ok(base)
    }

    fn primary(&mut self, p: Pair<Rule>) -> R<Expr> {
        let span = self.span(&p);
        let kind = match p.as_rule() {
            Rule::quantity => {
                let mut it = inner(p);
                let num = it.next();
                let text = num
                    .as_ref()
                    .map(|n| n.as_str().to_string())
                    .unwrap_or_default();
                let value: f64 = text.parse().unwrap_or(f64::NAN);
                if !value.is_finite() {
                    return Err(Diagnostic::error(
                        "E0005",
                        format!("number `{text}` is out of range"),
                        span,
                        "too large for a 64-bit float",
                    )
                    .with_help("the largest finite value is about 1.8e308"));
                }
                let unit = it.next().map(|u| unit(u, false)).transpose()?;
                ExprKind::Number { value, text, unit }
            }
            Rule::group => {
                let mut items = Vec::new();
                let mut trailing_comma = false;
                let mut unit_ = None;
                for q in inner(p) {
                    match q.as_rule() {
                        Rule::group_items => {
                            for r in inner(q) {
                                match r.as_rule() {
                                    Rule::trailing_comma => trailing_comma = true,
                                    _ => items.push(self.expr(r)?),
                                }
                            }
                        }
                        Rule::unit => unit_ = Some(unit(q, false)?),
                        _ => {}
                    }
                }
                if items.len() == 1 && !trailing_comma {
                    let inner = items
                        .pop()
                        .map(Box::new)
                        .ok_or_else(|| Diagnostic::error("E0001", "empty parentheses", span, ""))?;
                    ExprKind::Paren { inner, unit: unit_ }
                } else {
                    ExprKind::Tuple {
                        items,
                        unit: unit_,
                        trailing_comma,
                    }
                }
            }
            Rule::string => {
                let raw = inner(p).next().map(|q| q.as_str()).unwrap_or("");
                ExprKind::Str(unescape(raw))
            }
            Rule::var => ExprKind::Var(inner_ident(p)),
            Rule::call => {
                let mut it = inner(p);
                let func = it.next().map(ident).unwrap_or(Ident {
                    name: String::new(),
                    span,
                });
                let mut args = Vec::new();
                for a in it {
                    let mut name = None;
                    let mut value = None;
                    for q in inner(a) {
                        match q.as_rule() {
                            Rule::arg_name => name = Some(inner_ident(q)),
                            _ => value = Some(self.expr(q)?),
                        }
                    }
                    if let Some(value) = value {
                        args.push(Arg { name, value });
                    }
                }
                ExprKind::Call { func, args }
            }
            Rule::if_expr => {
                let parts: Vec<Pair<Rule>> =
                    inner(p).filter(|q| q.as_rule() != Rule::else_if).collect();
                let mut exprs = parts
                    .into_iter()
                    .map(|q| self.expr(q))
                    .collect::<R<Vec<_>>>()?;
                let otherwise = exprs
                    .pop()
                    .ok_or_else(|| Diagnostic::error("E0001", "incomplete if", span, ""))?;
                let mut branches = Vec::new();
                let mut it = exprs.into_iter();
                while let (Some(c), Some(v)) = (it.next(), it.next()) {
                    branches.push((c, v));
                }
                ExprKind::If {
                    branches,
                    otherwise: Box::new(otherwise),
                }
            }
            Rule::expr => return self.expr(p),
            r => {
                return Err(Diagnostic::error(
                    "E0001",
                    format!("unexpected {r:?} in an expression"),
                    span,
                    "",
                ));
            }
        };
        Ok(Expr { kind, span })
    }

    fn law(&mut self, p: Pair<Rule>) -> R<Law> {
        let span = self.span(&p);
        let mut it = inner(p);
        let name = it.next().map(ident).unwrap_or(Ident {
            name: String::new(),
            span,
        });
        let mut params = None;
        let mut kind = Ident {
            name: String::new(),
            span,
        };
        let mut body = Vec::new();
        let mut body_span = span;
        for q in it {
            match q.as_rule() {
                Rule::law_params => {
                    let mut ps = Vec::new();
                    for lp in inner(q) {
                        let lspan = self.span(&lp);
                        let mut pit = inner(lp);
                        let pname = pit.next().map(ident).unwrap_or(Ident {
                            name: String::new(),
                            span: lspan,
                        });
                        let mut ty = None;
                        let mut default = None;
                        for r in pit {
                            match r.as_rule() {
                                Rule::type_ann => ty = Some(type_ann(r)?),
                                _ => default = Some(self.expr(r)?),
                            }
                        }
                        ps.push(LawParam {
                            name: pname,
                            ty,
                            default,
                            span: lspan,
                        });
                    }
                    params = Some(ps);
                }
                Rule::ident => kind = ident(q),
                Rule::stmt_block => {
                    body_span = self.span(&q);
                    body = self.stmts(q)?;
                }
                _ => {}
            }
        }
        Ok(Law {
            name,
            params,
            kind,
            body,
            body_span,
            span,
        })
    }

    fn stmts(&mut self, p: Pair<Rule>) -> R<Vec<Stmt>> {
        self.enter(self.span(&p))?;
        let out = inner(p).map(|q| self.stmt(q)).collect::<R<Vec<_>>>();
        self.depth -= 1;
        out
    }

    fn stmt(&mut self, p: Pair<Rule>) -> R<Stmt> {
        let span = self.span(&p);
        match p.as_rule() {
            Rule::let_stmt => {
                let mut it = inner(p);
                let name = it.next().map(ident).unwrap_or(Ident {
                    name: String::new(),
                    span,
                });
                let mut ty = None;
                let mut value = None;
                for q in it {
                    match q.as_rule() {
                        Rule::type_ann => ty = Some(type_ann(q)?),
                        _ => value = Some(self.expr(q)?),
                    }
                }
                let value = value
                    .ok_or_else(|| Diagnostic::error("E0001", "expected a value", span, ""))?;
                Ok(Stmt::Let {
                    name,
                    ty,
                    value,
                    span,
                })
            }
            Rule::state_stmt => {
                let mut it = inner(p);
                let name = it.next().map(ident).unwrap_or(Ident {
                    name: String::new(),
                    span,
                });
                let ty = match it.next() {
                    Some(q) => type_ann(q)?,
                    None => return Err(Diagnostic::error("E0001", "expected a type", span, "")),
                };
                let init = match it.next() {
                    Some(q) => self.expr(q)?,
                    None => {
                        return Err(Diagnostic::error(
                            "E0001",
                            "expected an initial value",
                            span,
                            "",
                        ))
                    }
                };
                Ok(Stmt::State {
                    name,
                    ty,
                    init,
                    span,
                })
            }
            Rule::assign => {
                let mut it = inner(p);
                let target = it.next().map(ident).unwrap_or(Ident {
                    name: String::new(),
                    span,
                });
                let value = match it.next() {
                    Some(q) => self.expr(q)?,
                    None => return Err(Diagnostic::error("E0001", "expected a value", span, "")),
                };
                Ok(Stmt::Assign {
                    target,
                    value,
                    span,
                })
            }
            Rule::if_stmt => {
                let parts: Vec<Pair<Rule>> =
                    inner(p).filter(|q| q.as_rule() != Rule::else_if).collect();
                let mut branches = Vec::new();
                let mut otherwise = None;
                let mut it = parts.into_iter().peekable();
                while let Some(q) = it.next() {
                    if q.as_rule() == Rule::stmt_block {
                        otherwise = Some(self.stmts(q)?);
                        break;
                    }
                    let cond = self.expr(q)?;
                    let body = match it.next() {
                        Some(b) => self.stmts(b)?,
                        None => vec![],
                    };
                    branches.push((cond, body));
                }
                Ok(Stmt::If {
                    branches,
                    otherwise,
                    span,
                })
            }
            r => Err(Diagnostic::error(
                "E0001",
                format!("unexpected {r:?} in a law"),
                span,
                "",
            )),
        }
    }

    fn schedule(&mut self, p: Pair<Rule>) -> R<Schedule> {
        let span = self.span(&p);
        let mut stmts = Vec::new();
        for q in inner(p) {
            let sspan = self.span(&q);
            match q.as_rule() {
                Rule::sched_dt => {
                    if let Some(e) = inner(q).next() {
                        stmts.push(SchedStmt::Dt {
                            value: self.expr(e)?,
                            span: sspan,
                        });
                    }
                }
                Rule::sched_run => {
                    if let Some(e) = inner(q).next() {
                        stmts.push(SchedStmt::Run {
                            duration: self.expr(e)?,
                            span: sspan,
                        });
                    }
                }
                Rule::sched_timed => {
                    let mut it = inner(q);
                    let when = match it.next().map(|w| w.as_str().trim().starts_with("at")) {
                        Some(true) => When::At,
                        _ => When::Every,
                    };
                    let time = match it.next() {
                        Some(e) => self.expr(e)?,
                        None => {
                            return Err(Diagnostic::error("E0001", "expected a time", sspan, ""))
                        }
                    };
                    let mut actions = Vec::new();
                    for a in it {
                        let aspan = self.span(&a);
                        let mut ait = inner(a);
                        let verb = ait.next().map(ident).unwrap_or(Ident {
                            name: String::new(),
                            span: aspan,
                        });
                        let mut args = Vec::new();
                        let mut path = None;
                        let mut arrow = false;
                        for r in ait {
                            match r.as_rule() {
                                Rule::action_args => args = inner(r).map(ident).collect(),
                                Rule::action_path => {
                                    for s in inner(r) {
                                        match s.as_rule() {
                                            Rule::arrow => arrow = true,
                                            Rule::string => {
                                                let sp = self.span(&s);
                                                let raw = inner(s)
                                                    .next()
                                                    .map(|x| x.as_str())
                                                    .unwrap_or("");
                                                path = Some((unescape(raw), sp));
                                            }
                                            _ => {}
                                        }
                                    }
                                }
                                _ => {}
                            }
                        }
                        actions.push(Action {
                            verb,
                            args,
                            path,
                            arrow,
                            span: aspan,
                        });
                    }
                    stmts.push(SchedStmt::Timed {
                        when,
                        time,
                        actions,
                        span: sspan,
                    });
                }
                _ => {}
            }
        }
        Ok(Schedule { stmts, span })
    }
}

fn binop(r: Rule) -> Option<BinOp> {
    Some(match r {
        Rule::or => BinOp::Or,
        Rule::and => BinOp::And,
        Rule::eq => BinOp::Eq,
        Rule::ne => BinOp::Ne,
        Rule::lt => BinOp::Lt,
        Rule::le => BinOp::Le,
        Rule::gt => BinOp::Gt,
        Rule::ge => BinOp::Ge,
        Rule::add => BinOp::Add,
        Rule::sub => BinOp::Sub,
        Rule::mul => BinOp::Mul,
        Rule::div => BinOp::Div,
        Rule::pow => BinOp::Pow,
        _ => return None,
    })
}

fn unit(p: Pair<Rule>, reciprocal: bool) -> R<Unit> {
    let span = span_of(&p);
    let mut factors = Vec::new();
    let mut divide = reciprocal;
    for q in inner(p) {
        match q.as_rule() {
            Rule::unit_op => divide = q.as_str() == "/",
            Rule::unit_factor => {
                let fspan = span_of(&q);
                let mut it = inner(q);
                let symbol = it
                    .next()
                    .map(|s| s.as_str().to_string())
                    .unwrap_or_default();
                let exponent = it.next().map(|e| e.as_str().to_string());
                factors.push(UnitFactor {
                    divide,
                    symbol,
                    exponent,
                    span: fspan,
                });
                divide = false;
            }
            _ => {}
        }
    }
    Ok(Unit {
        reciprocal,
        factors,
        span,
    })
}

fn type_ann(p: Pair<Rule>) -> R<TypeAnn> {
    let span = span_of(&p);
    let mut vector = false;
    let mut u = None;
    let mut stack: Vec<Pair<Rule>> = inner(p).collect();
    while let Some(q) = stack.pop() {
        match q.as_rule() {
            Rule::vec_type => {
                vector = true;
                stack.extend(inner(q));
            }
            Rule::type_unit => {
                let mut recip = false;
                for r in inner(q) {
                    match r.as_rule() {
                        Rule::one_over => recip = true,
                        Rule::unit => u = Some(unit(r, recip)?),
                        _ => {}
                    }
                }
            }
            _ => {}
        }
    }
    Ok(TypeAnn {
        vector,
        unit: u,
        span,
    })
}

fn unescape(raw: &str) -> String {
    let mut out = String::with_capacity(raw.len());
    let mut chars = raw.chars();
    while let Some(c) = chars.next() {
        if c == '\\' {
            match chars.next() {
                Some('n') => out.push('\n'),
                Some('t') => out.push('\t'),
                Some(o) => out.push(o),
                None => {}
            }
        } else {
            out.push(c);
        }
    }
    out
}

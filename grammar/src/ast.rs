//! The syntax tree of a case file, with source spans on every node.
//!
//! The tree is generic where the language is regular (declarations, bodies, values) and
//! specific where it is not (laws, the schedule): the compiler, not the parser, knows which
//! fields a `material` has. Spans are byte offsets into the source.

use std::fmt;

/// A byte range in the source.
///
/// Spans never take part in comparisons: two trees compare equal when they have the same
/// structure, wherever they came from (this is what the formatter's round-trip test needs).
#[derive(Clone, Copy, Default)]
pub struct Span {
    /// First byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

impl Span {
    /// A span from `start` to `end`.
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }
    /// The smallest span covering both.
    pub fn to(self, other: Span) -> Span {
        Span::new(self.start.min(other.start), self.end.max(other.end))
    }
    /// Length in bytes.
    pub fn len(&self) -> usize {
        self.end.saturating_sub(self.start)
    }
    /// Whether the span is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl PartialEq for Span {
    fn eq(&self, _: &Span) -> bool {
        true
    }
}
impl Eq for Span {}

// Consistent with `PartialEq`: all spans are equal, so all hash alike.
impl std::hash::Hash for Span {
    fn hash<H: std::hash::Hasher>(&self, _: &mut H) {}
}

impl fmt::Debug for Span {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}..{}", self.start, self.end)
    }
}

impl From<Span> for miette::SourceSpan {
    fn from(s: Span) -> Self {
        (s.start, s.len()).into()
    }
}

/// A name with its span.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ident {
    /// The name.
    pub name: String,
    /// Where it is written.
    pub span: Span,
}

/// A comment and where it is (kept for the formatter).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Comment {
    /// The comment text including `//` or `/* */`.
    pub text: String,
    /// Where it is written.
    pub span: Span,
}

/// A whole case file.
#[derive(Debug, Clone, PartialEq)]
pub struct File {
    /// Top-level items in source order.
    pub items: Vec<Item>,
    /// Every comment, in source order.
    pub comments: Vec<Comment>,
}

/// A top-level item.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// A generic declaration (`case`, `param`, `material`, `pair`, `shape`, …).
    Decl(Decl),
    /// A `law NAME(params) for KIND { … }`.
    Law(Law),
    /// The `schedule { … }`.
    Schedule(Schedule),
}

impl Item {
    /// The item's span.
    pub fn span(&self) -> Span {
        match self {
            Item::Decl(d) => d.span,
            Item::Law(l) => l.span,
            Item::Schedule(s) => s.span,
        }
    }
}

/// `KEYWORD [NAME [~ PARTNER]] [= VALUE] [{ BODY }]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Decl {
    /// The declaration keyword (`material`, `shape`, …).
    pub keyword: Ident,
    /// The declared name.
    pub name: Option<Ident>,
    /// The second name of a `pair A ~ B`.
    pub partner: Option<Ident>,
    /// The value after `=`.
    pub value: Option<Value>,
    /// The body in braces.
    pub body: Option<Body>,
    /// Whole declaration.
    pub span: Span,
}

/// `{ entry, entry … }`.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Entries in source order.
    pub entries: Vec<Entry>,
    /// Including the braces.
    pub span: Span,
}

impl Body {
    /// The fields of the body, in order.
    pub fn fields(&self) -> impl Iterator<Item = &Field> {
        self.entries.iter().filter_map(|e| match e {
            Entry::Field(f) => Some(f),
            Entry::Block(_) => None,
        })
    }
    /// The nested blocks of the body, in order.
    pub fn blocks(&self) -> impl Iterator<Item = &Block> {
        self.entries.iter().filter_map(|e| match e {
            Entry::Block(b) => Some(b),
            Entry::Field(_) => None,
        })
    }
}

/// One entry of a body.
#[derive(Debug, Clone, PartialEq)]
pub enum Entry {
    /// `key = value`.
    Field(Field),
    /// `kind [name] { … }`.
    Block(Block),
}

impl Entry {
    /// The entry's span.
    pub fn span(&self) -> Span {
        match self {
            Entry::Field(f) => f.span,
            Entry::Block(b) => b.span,
        }
    }
}

/// `key = value`.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// The key.
    pub key: Ident,
    /// The value.
    pub value: Value,
    /// Whole field.
    pub span: Span,
}

/// `kind [name] { … }` inside a body.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// The block's kind (`lattice`, `inlet`, `sphere` …).
    pub kind: Ident,
    /// Optional name (`inlet z_min { … }`).
    pub name: Option<Ident>,
    /// Contents.
    pub body: Body,
    /// Whole block.
    pub span: Span,
}

/// A value in a declaration: an expression, a list, or a constructor `kind { … }`.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// An expression.
    Expr(Expr),
    /// `[v, v, …]`.
    List(Vec<Value>, Span),
    /// `kind { … }`.
    Ctor(Ident, Body, Span),
}

impl Value {
    /// The value's span.
    pub fn span(&self) -> Span {
        match self {
            Value::Expr(e) => e.span,
            Value::List(_, s) | Value::Ctor(_, _, s) => *s,
        }
    }
}

/// A unit as written: factors joined by `*` and `/`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    /// Whether the unit starts with `1/` (only in type annotations).
    pub reciprocal: bool,
    /// The factors.
    pub factors: Vec<UnitFactor>,
    /// Where it is written.
    pub span: Span,
}

/// One factor of a unit: `symbol[^exponent]`, multiplied or divided.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitFactor {
    /// Whether the factor divides (`/m`).
    pub divide: bool,
    /// The symbol with its prefix (`mm`, `kPa`).
    pub symbol: String,
    /// The exponent as written (`2`, `-1`, `0.5`, `(1/2)`).
    pub exponent: Option<String>,
    /// Where the factor is written.
    pub span: Span,
}

/// An expression.
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    /// What it is.
    pub kind: ExprKind,
    /// Where it is written.
    pub span: Span,
}

/// Unary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnOp {
    /// `-x`.
    Neg,
    /// `!x`.
    Not,
}

/// Binary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    /// `||`
    Or,
    /// `&&`
    And,
    /// `==`
    Eq,
    /// `!=`
    Ne,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
    /// `^`
    Pow,
}

impl BinOp {
    /// The operator's symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Or => "||",
            BinOp::And => "&&",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
        }
    }
    /// Binding power: higher binds tighter.
    pub fn precedence(self) -> u8 {
        match self {
            BinOp::Or => 1,
            BinOp::And => 2,
            BinOp::Eq | BinOp::Ne => 3,
            BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => 4,
            BinOp::Add | BinOp::Sub => 5,
            BinOp::Mul | BinOp::Div => 6,
            BinOp::Pow => 8,
        }
    }
    /// Whether the operator groups to the right (`a^b^c = a^(b^c)`).
    pub fn right_assoc(self) -> bool {
        matches!(self, BinOp::Pow)
    }
}

/// Precedence of prefix operators: below `^` (so `-x^2 = -(x^2)`), above `*`.
pub const PREFIX_PRECEDENCE: u8 = 7;

/// An argument of a call, optionally named (`clump_of(grain, spheres = 12)`).
#[derive(Debug, Clone, PartialEq)]
pub struct Arg {
    /// The name, for a named argument.
    pub name: Option<Ident>,
    /// The value.
    pub value: Expr,
}

/// Kinds of expression.
#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    /// A number with an optional unit; `text` is the literal as written.
    Number {
        /// The value of the literal (before the unit is applied).
        value: f64,
        /// The literal as written, kept by the formatter.
        text: String,
        /// The unit.
        unit: Option<Unit>,
    },
    /// `(a, b, c) unit` — a tuple (three for a vector).
    Tuple {
        /// Items.
        items: Vec<Expr>,
        /// Unit applying to every item.
        unit: Option<Unit>,
        /// Whether a trailing comma was written.
        trailing_comma: bool,
    },
    /// `(e) unit` — parentheses (kept so the formatter reproduces them).
    Paren {
        /// The inner expression.
        inner: Box<Expr>,
        /// Unit multiplying the inner value.
        unit: Option<Unit>,
    },
    /// A string literal (escapes resolved).
    Str(String),
    /// A name.
    Var(Ident),
    /// `f(args)`.
    Call {
        /// Function.
        func: Ident,
        /// Arguments.
        args: Vec<Arg>,
    },
    /// `-e`, `!e`.
    Unary {
        /// Operator.
        op: UnOp,
        /// Operand.
        expr: Box<Expr>,
    },
    /// `a op b`.
    Binary {
        /// Operator.
        op: BinOp,
        /// Left operand.
        lhs: Box<Expr>,
        /// Right operand.
        rhs: Box<Expr>,
    },
    /// `if c { a } else if d { b } else { c }`.
    If {
        /// Conditions with their values.
        branches: Vec<(Expr, Expr)>,
        /// The `else` value.
        otherwise: Box<Expr>,
    },
    /// `e.x` — a component of a vector.
    Member {
        /// The vector.
        expr: Box<Expr>,
        /// The component name.
        member: Ident,
    },
}

/// `law NAME(params) for KIND { statements }`.
#[derive(Debug, Clone, PartialEq)]
pub struct Law {
    /// Law name.
    pub name: Ident,
    /// Parameters, if the parentheses were written.
    pub params: Option<Vec<LawParam>>,
    /// The law kind (`contact`, `drag`, `lift`).
    pub kind: Ident,
    /// Body statements.
    pub body: Vec<Stmt>,
    /// Span of the braces of the body.
    pub body_span: Span,
    /// Whole law.
    pub span: Span,
}

/// A law parameter `name[: type][= default]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LawParam {
    /// Name.
    pub name: Ident,
    /// Declared type.
    pub ty: Option<TypeAnn>,
    /// Default value.
    pub default: Option<Expr>,
    /// Whole parameter.
    pub span: Span,
}

/// A type annotation: `N/m`, `1`, `Vec3 m/s`, `1/s`.
#[derive(Debug, Clone, PartialEq)]
pub struct TypeAnn {
    /// A `Vec3`.
    pub vector: bool,
    /// The unit giving the dimension (`None`: dimensionless).
    pub unit: Option<Unit>,
    /// Where it is written.
    pub span: Span,
}

/// A statement in a law body.
#[derive(Debug, Clone, PartialEq)]
pub enum Stmt {
    /// `let name[: type] = value`.
    Let {
        /// Name.
        name: Ident,
        /// Declared type.
        ty: Option<TypeAnn>,
        /// Value.
        value: Expr,
        /// Whole statement.
        span: Span,
    },
    /// `state name: type = initial` — per-contact state that persists between steps.
    State {
        /// Name.
        name: Ident,
        /// Declared type.
        ty: TypeAnn,
        /// Value for a new contact.
        init: Expr,
        /// Whole statement.
        span: Span,
    },
    /// `name = value` — reassign a let or state, or set an output.
    Assign {
        /// Target.
        target: Ident,
        /// Value.
        value: Expr,
        /// Whole statement.
        span: Span,
    },
    /// `if c { … } else if d { … } else { … }`.
    If {
        /// Conditions with their bodies.
        branches: Vec<(Expr, Vec<Stmt>)>,
        /// The `else` body.
        otherwise: Option<Vec<Stmt>>,
        /// Whole statement.
        span: Span,
    },
}

impl Stmt {
    /// The statement's span.
    pub fn span(&self) -> Span {
        match self {
            Stmt::Let { span, .. }
            | Stmt::State { span, .. }
            | Stmt::Assign { span, .. }
            | Stmt::If { span, .. } => *span,
        }
    }
}

/// `schedule { … }`.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Statements in order.
    pub stmts: Vec<SchedStmt>,
    /// Whole schedule.
    pub span: Span,
}

/// `at` or `every`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum When {
    /// Once, at a time.
    At,
    /// Repeatedly, at an interval.
    Every,
}

/// A statement of the schedule.
#[derive(Debug, Clone, PartialEq)]
pub enum SchedStmt {
    /// `dt = value` (or `auto`).
    Dt {
        /// The time step.
        value: Expr,
        /// Whole statement.
        span: Span,
    },
    /// `run duration`.
    Run {
        /// Duration.
        duration: Expr,
        /// Whole statement.
        span: Span,
    },
    /// `at t: actions` or `every dt: actions`.
    Timed {
        /// `at` or `every`.
        when: When,
        /// Time or interval.
        time: Expr,
        /// What happens.
        actions: Vec<Action>,
        /// Whole statement.
        span: Span,
    },
}

impl SchedStmt {
    /// The statement's span.
    pub fn span(&self) -> Span {
        match self {
            SchedStmt::Dt { span, .. }
            | SchedStmt::Run { span, .. }
            | SchedStmt::Timed { span, .. } => *span,
        }
    }
}

/// An action of the schedule: `verb [arg, …] [[->] "path"]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Action {
    /// `write`, `record`, `remove`, `start`, `stop`, `checkpoint`.
    pub verb: Ident,
    /// Names after the verb.
    pub args: Vec<Ident>,
    /// The path string, with its span.
    pub path: Option<(String, Span)>,
    /// Whether the path was introduced by `->`.
    pub arrow: bool,
    /// Whole action.
    pub span: Span,
}

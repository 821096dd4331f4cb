//! The law IR: a typed, branch-free expression graph over scalars, built from a checked law.
//!
//! Lowering turns a [`CheckedLaw`] into one graph per interaction. Vectors become three scalar
//! nodes; `if` statements and expressions become `select`s (laws are pure, so evaluating both
//! branches and choosing is exact; a NaN or infinity in the branch not taken is discarded).
//! Construction optimises as it goes:
//!
//! - **constant folding** — a node whose operands are constants is evaluated at once, with the
//!   same scalar semantics the interpreter and the JIT use ([`eval_node`]);
//! - **specialisation** — with [`Params::Fixed`] the pair's parameters (restitution, friction,
//!   the law's own) are constants, so everything that depends only on them folds away;
//! - **common-subexpression elimination** by hash-consing (commutative operands are ordered);
//! - **strength reduction of constant powers** — `x^2` → `x·x`, `x^1.5` → `x·√x`,
//!   `x^0.25` → `√√x`, integer powers by repeated squaring, negative ones by one division;
//! - **dead-code elimination** — only nodes that reach an output or a state update are kept
//!   ([`LawIr::live`]), and an output the law never writes is not computed.
//!
//! Dimensions were checked by the law checker; the IR keeps only the SI values.

use crate::laws::{inputs, outputs, CheckedLaw, LawKind, Ty, PAIR_PARAMS};
use crate::units::resolve;
use dem_grammar::ast::{BinOp, Expr, ExprKind, Stmt, UnOp};
use std::collections::HashMap;

/// Index of a node in a [`Graph`].
pub type Id = u32;

/// Mathematical functions that have no machine instruction; the JIT calls them on the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Func {
    /// `x^y`.
    Pow,
    /// `exp`.
    Exp,
    /// Natural logarithm.
    Ln,
    /// Decimal logarithm.
    Log10,
    /// `sin`.
    Sin,
    /// `cos`.
    Cos,
    /// `tan`.
    Tan,
    /// `tanh`.
    Tanh,
    /// The error function.
    Erf,
    /// `atan2(y, x)`.
    Atan2,
    /// Cube root.
    Cbrt,
}

impl Func {
    /// Every function, for registering host symbols.
    pub const ALL: [Func; 11] = [
        Func::Pow,
        Func::Exp,
        Func::Ln,
        Func::Log10,
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Tanh,
        Func::Erf,
        Func::Atan2,
        Func::Cbrt,
    ];

    /// Number of arguments.
    pub fn arity(self) -> usize {
        match self {
            Func::Pow | Func::Atan2 => 2,
            _ => 1,
        }
    }

    /// The host symbol the JIT links against.
    pub fn symbol(self) -> &'static str {
        match self {
            Func::Pow => "dem_pow",
            Func::Exp => "dem_exp",
            Func::Ln => "dem_ln",
            Func::Log10 => "dem_log10",
            Func::Sin => "dem_sin",
            Func::Cos => "dem_cos",
            Func::Tan => "dem_tan",
            Func::Tanh => "dem_tanh",
            Func::Erf => "dem_erf",
            Func::Atan2 => "dem_atan2",
            Func::Cbrt => "dem_cbrt",
        }
    }

    /// The host implementation as a C function pointer (all take two arguments; one-argument
    /// functions ignore the second), shared by the JIT, the interpreter and the folder so that
    /// all three give bit-identical results.
    pub fn host(self) -> extern "C" fn(f64, f64) -> f64 {
        match self {
            Func::Pow => host::pow,
            Func::Exp => host::exp,
            Func::Ln => host::ln,
            Func::Log10 => host::log10,
            Func::Sin => host::sin,
            Func::Cos => host::cos,
            Func::Tan => host::tan,
            Func::Tanh => host::tanh,
            Func::Erf => host::erf,
            Func::Atan2 => host::atan2,
            Func::Cbrt => host::cbrt,
        }
    }
}

/// Host implementations of [`Func`] with the C ABI (the second argument is unused by
/// one-argument functions).
pub mod host {
    /// `a^b`.
    pub extern "C" fn pow(a: f64, b: f64) -> f64 {
        a.powf(b)
    }
    /// `exp(a)`.
    pub extern "C" fn exp(a: f64, _: f64) -> f64 {
        a.exp()
    }
    /// `ln(a)`.
    pub extern "C" fn ln(a: f64, _: f64) -> f64 {
        a.ln()
    }
    /// `log10(a)`.
    pub extern "C" fn log10(a: f64, _: f64) -> f64 {
        a.log10()
    }
    /// `sin(a)`.
    pub extern "C" fn sin(a: f64, _: f64) -> f64 {
        a.sin()
    }
    /// `cos(a)`.
    pub extern "C" fn cos(a: f64, _: f64) -> f64 {
        a.cos()
    }
    /// `tan(a)`.
    pub extern "C" fn tan(a: f64, _: f64) -> f64 {
        a.tan()
    }
    /// `tanh(a)`.
    pub extern "C" fn tanh(a: f64, _: f64) -> f64 {
        a.tanh()
    }
    /// `erf(a)`.
    pub extern "C" fn erf(a: f64, _: f64) -> f64 {
        crate::eval::erf(a)
    }
    /// `atan2(a, b)`.
    pub extern "C" fn atan2(a: f64, b: f64) -> f64 {
        a.atan2(b)
    }
    /// `cbrt(a)`.
    pub extern "C" fn cbrt(a: f64, _: f64) -> f64 {
        a.cbrt()
    }
}

/// Comparison operators (IEEE: every comparison with NaN is false except `Ne`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CmpOp {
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
}

/// One node of the graph. Numbers are `f64`; truth values are kept apart ([`Graph::is_bool`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Node {
    /// A number (its bits, so that nodes hash).
    Const(u64),
    /// A truth value.
    Bool(bool),
    /// Input column.
    Input(u16),
    /// Slot of the parameter block.
    Param(u16),
    /// State column, as it was at the start of the step.
    State(u16),
    /// `a + b`.
    Add(Id, Id),
    /// `a − b`.
    Sub(Id, Id),
    /// `a · b`.
    Mul(Id, Id),
    /// `a / b`.
    Div(Id, Id),
    /// `−a`.
    Neg(Id),
    /// `√a`.
    Sqrt(Id),
    /// `|a|`.
    Abs(Id),
    /// Smaller of two; NaN if either is NaN; −0 below +0.
    Min(Id, Id),
    /// Larger of two; NaN if either is NaN; +0 above −0.
    Max(Id, Id),
    /// A host function of one argument.
    Call1(Func, Id),
    /// A host function of two arguments.
    Call2(Func, Id, Id),
    /// Comparison of two numbers (a truth value).
    Cmp(CmpOp, Id, Id),
    /// Equality of two truth values.
    BoolEq(Id, Id),
    /// Both.
    And(Id, Id),
    /// Either.
    Or(Id, Id),
    /// Not.
    Not(Id),
    /// `if c { a } else { b }`: a number if `a` and `b` are numbers, a truth value if truth values.
    Select(Id, Id, Id),
}

/// `min` with the semantics of Cranelift's `fmin`: NaN if either is NaN, −0 < +0.
pub fn fmin(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else if a < b {
        a
    } else if b < a {
        b
    } else if a.is_sign_negative() {
        a
    } else {
        b
    }
}

/// `max` with the semantics of Cranelift's `fmax`: NaN if either is NaN, +0 > −0.
pub fn fmax(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else if a > b {
        a
    } else if b > a {
        b
    } else if a.is_sign_positive() {
        a
    } else {
        b
    }
}

fn truth(x: f64) -> bool {
    x != 0.0
}

fn num(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// Evaluates a node given the value of any node (truth values as 0 or 1). The one definition
/// of the IR's semantics, used by the constant folder and the interpreter; the JIT emits the
/// same IEEE operations and calls the same host functions.
#[inline]
pub fn eval_node(n: &Node, v: impl Fn(Id) -> f64, inputs: impl Fn(u16) -> f64) -> f64 {
    match *n {
        Node::Const(bits) => f64::from_bits(bits),
        Node::Bool(b) => num(b),
        Node::Input(c) | Node::Param(c) | Node::State(c) => inputs(c),
        Node::Add(a, b) => v(a) + v(b),
        Node::Sub(a, b) => v(a) - v(b),
        Node::Mul(a, b) => v(a) * v(b),
        Node::Div(a, b) => v(a) / v(b),
        Node::Neg(a) => -v(a),
        Node::Sqrt(a) => v(a).sqrt(),
        Node::Abs(a) => v(a).abs(),
        Node::Min(a, b) => fmin(v(a), v(b)),
        Node::Max(a, b) => fmax(v(a), v(b)),
        Node::Call1(f, a) => (f.host())(v(a), 0.0),
        Node::Call2(f, a, b) => (f.host())(v(a), v(b)),
        Node::Cmp(op, a, b) => {
            let (x, y) = (v(a), v(b));
            num(match op {
                CmpOp::Eq => x == y,
                CmpOp::Ne => x != y,
                CmpOp::Lt => x < y,
                CmpOp::Le => x <= y,
                CmpOp::Gt => x > y,
                CmpOp::Ge => x >= y,
            })
        }
        Node::BoolEq(a, b) => num(truth(v(a)) == truth(v(b))),
        Node::And(a, b) => num(truth(v(a)) && truth(v(b))),
        Node::Or(a, b) => num(truth(v(a)) || truth(v(b))),
        Node::Not(a) => num(!truth(v(a))),
        Node::Select(c, a, b) => {
            if truth(v(c)) {
                v(a)
            } else {
                v(b)
            }
        }
    }
}

impl Node {
    /// The operands.
    pub fn operands(&self) -> Vec<Id> {
        match *self {
            Node::Const(_) | Node::Bool(_) | Node::Input(_) | Node::Param(_) | Node::State(_) => {
                vec![]
            }
            Node::Neg(a) | Node::Sqrt(a) | Node::Abs(a) | Node::Call1(_, a) | Node::Not(a) => {
                vec![a]
            }
            Node::Add(a, b)
            | Node::Sub(a, b)
            | Node::Mul(a, b)
            | Node::Div(a, b)
            | Node::Min(a, b)
            | Node::Max(a, b)
            | Node::Call2(_, a, b)
            | Node::Cmp(_, a, b)
            | Node::BoolEq(a, b)
            | Node::And(a, b)
            | Node::Or(a, b) => vec![a, b],
            Node::Select(c, a, b) => vec![c, a, b],
        }
    }
}

/// Counts of what the optimiser did, for `plan` and the docs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Nodes requested by lowering.
    pub requested: usize,
    /// Requests answered by folding to a constant.
    pub folded: usize,
    /// Requests answered by an existing identical node.
    pub shared: usize,
    /// Constant powers rewritten to multiplications and square roots.
    pub powers_reduced: usize,
}

/// A hash-consed expression graph; nodes are in topological order (operands first).
#[derive(Debug, Clone, Default)]
pub struct Graph {
    /// The nodes.
    pub nodes: Vec<Node>,
    /// Whether each node is a truth value.
    pub is_bool: Vec<bool>,
    memo: HashMap<Node, Id>,
    /// What the optimiser did.
    pub stats: Stats,
}

impl Graph {
    /// The node with index `id`.
    pub fn node(&self, id: Id) -> &Node {
        &self.nodes[id as usize]
    }

    fn konst(&self, id: Id) -> Option<f64> {
        match self.nodes[id as usize] {
            Node::Const(b) => Some(f64::from_bits(b)),
            _ => None,
        }
    }

    fn boolean(&self, id: Id) -> Option<bool> {
        match self.nodes[id as usize] {
            Node::Bool(b) => Some(b),
            _ => None,
        }
    }

    /// A numeric constant.
    pub fn c(&mut self, x: f64) -> Id {
        self.intern(Node::Const(x.to_bits()), false)
    }

    fn intern(&mut self, n: Node, is_bool: bool) -> Id {
        if let Some(&id) = self.memo.get(&n) {
            self.stats.shared += 1;
            return id;
        }
        let id = self.nodes.len() as Id;
        self.nodes.push(n);
        self.is_bool.push(is_bool);
        self.memo.insert(n, id);
        id
    }

    /// Adds a node, simplified: folded when its operands are constants, reduced when an
    /// algebraic identity that is exact in IEEE arithmetic applies, shared when it exists.
    pub fn add(&mut self, n: Node) -> Id {
        self.stats.requested += 1;
        let is_bool = matches!(
            n,
            Node::Bool(_)
                | Node::Cmp(..)
                | Node::BoolEq(..)
                | Node::And(..)
                | Node::Or(..)
                | Node::Not(_)
        ) || matches!(n, Node::Select(_, a, _) if self.is_bool[a as usize]);
        // Constant folding.
        let ops = n.operands();
        let foldable = !matches!(
            n,
            Node::Input(_) | Node::Param(_) | Node::State(_) | Node::Const(_) | Node::Bool(_)
        ) && ops
            .iter()
            .all(|&o| matches!(self.nodes[o as usize], Node::Const(_) | Node::Bool(_)));
        if foldable {
            let val = eval_node(
                &n,
                |id| match self.nodes[id as usize] {
                    Node::Const(b) => f64::from_bits(b),
                    Node::Bool(b) => num(b),
                    _ => f64::NAN,
                },
                |_| f64::NAN,
            );
            self.stats.folded += 1;
            return if is_bool {
                self.intern(Node::Bool(truth(val)), true)
            } else {
                self.intern(Node::Const(val.to_bits()), false)
            };
        }
        let one = |g: &Graph, id: Id| g.konst(id) == Some(1.0);
        let n = match n {
            // x·1 = x, x/1 = x and −(−x) = x are exact in IEEE arithmetic.
            Node::Mul(a, b) if one(self, b) => return a,
            Node::Mul(a, b) if one(self, a) => return b,
            Node::Div(a, b) if one(self, b) => return a,
            Node::Mul(a, b) if self.konst(b) == Some(-1.0) => Node::Neg(a),
            Node::Mul(a, b) if self.konst(a) == Some(-1.0) => Node::Neg(b),
            Node::Neg(a) => {
                if let Node::Neg(x) = self.nodes[a as usize] {
                    return x;
                }
                n
            }
            // Division by a power of two is an exact multiplication.
            Node::Div(a, b) => match self.konst(b) {
                Some(c) if c != 0.0 && c.is_finite() && exact_reciprocal(c) => {
                    let r = self.c(1.0 / c);
                    Node::Mul(a, r)
                }
                _ => n,
            },
            Node::Select(c, a, b) => {
                if a == b {
                    return a;
                }
                match self.boolean(c) {
                    Some(true) => return a,
                    Some(false) => return b,
                    None => {}
                }
                let (c, a, b) = match self.nodes[c as usize] {
                    Node::Not(x) => (x, b, a),
                    _ => (c, a, b),
                };
                // An arm that selects on the same condition again can take its own side
                // directly (nested `if`s on one condition).
                let a = match self.nodes[a as usize] {
                    Node::Select(ac, x, _) if ac == c => x,
                    _ => a,
                };
                let b = match self.nodes[b as usize] {
                    Node::Select(bc, _, y) if bc == c => y,
                    _ => b,
                };
                if a == b {
                    return a;
                }
                Node::Select(c, a, b)
            }
            Node::And(a, b) => match (self.boolean(a), self.boolean(b)) {
                (Some(false), _) | (_, Some(false)) => return self.intern(Node::Bool(false), true),
                (Some(true), _) => return b,
                (_, Some(true)) => return a,
                _ => n,
            },
            Node::Or(a, b) => match (self.boolean(a), self.boolean(b)) {
                (Some(true), _) | (_, Some(true)) => return self.intern(Node::Bool(true), true),
                (Some(false), _) => return b,
                (_, Some(false)) => return a,
                _ => n,
            },
            Node::Not(a) => {
                if let Node::Not(x) = self.nodes[a as usize] {
                    return x;
                }
                n
            }
            Node::Call2(Func::Pow, x, e) => match self.konst(e) {
                Some(p) => match self.reduce_pow(x, p) {
                    Some(id) => {
                        self.stats.powers_reduced += 1;
                        return id;
                    }
                    None => n,
                },
                None => n,
            },
            _ => n,
        };
        // Commutative operations share one canonical operand order.
        let n = match n {
            Node::Add(a, b) if a > b => Node::Add(b, a),
            Node::Mul(a, b) if a > b => Node::Mul(b, a),
            Node::Min(a, b) if a > b => Node::Min(b, a),
            Node::Max(a, b) if a > b => Node::Max(b, a),
            Node::And(a, b) if a > b => Node::And(b, a),
            Node::Or(a, b) if a > b => Node::Or(b, a),
            Node::BoolEq(a, b) if a > b => Node::BoolEq(b, a),
            n => n,
        };
        self.intern(n, is_bool)
    }

    /// `x^p` for a constant `p` without `pow`, where that is possible: integer `p` (|p| ≤ 64)
    /// by repeated squaring, quarter and half integers with one or two square roots.
    fn reduce_pow(&mut self, x: Id, p: f64) -> Option<Id> {
        if p == 0.0 {
            // pow(x, 0) is 1 for every x, NaN included (IEEE 754 pown/pow).
            return Some(self.c(1.0));
        }
        let q = p * 4.0;
        if q.fract() != 0.0 || q.abs() > 256.0 {
            return None;
        }
        let q = q as i64;
        let neg = q < 0;
        let q = q.unsigned_abs();
        let whole = q / 4;
        let rest = q % 4;
        // Fractional part: 0, 1/4, 1/2 or 3/4.
        let frac = match rest {
            0 => None,
            1 => {
                let s = self.add(Node::Sqrt(x));
                Some(self.add(Node::Sqrt(s)))
            }
            2 => Some(self.add(Node::Sqrt(x))),
            _ => {
                let s = self.add(Node::Sqrt(x));
                let ss = self.add(Node::Sqrt(s));
                Some(self.add(Node::Mul(s, ss)))
            }
        };
        let int = self.int_pow(x, whole);
        let mag = match (int, frac) {
            (Some(a), Some(b)) => self.add(Node::Mul(a, b)),
            (Some(a), None) => a,
            (None, Some(b)) => b,
            (None, None) => self.c(1.0),
        };
        Some(if neg {
            let one = self.c(1.0);
            self.add(Node::Div(one, mag))
        } else {
            mag
        })
    }

    fn int_pow(&mut self, x: Id, mut k: u64) -> Option<Id> {
        let mut result: Option<Id> = None;
        let mut base = x;
        while k > 0 {
            if k & 1 == 1 {
                result = Some(match result {
                    None => base,
                    Some(r) => self.add(Node::Mul(r, base)),
                });
            }
            k >>= 1;
            if k > 0 {
                base = self.add(Node::Mul(base, base));
            }
        }
        result
    }
}

fn exact_reciprocal(c: f64) -> bool {
    let r = 1.0 / c;
    r.is_finite() && r * c == 1.0 && (c.abs().log2().fract() == 0.0)
}

/// What the parameter block holds at compile time.
#[derive(Debug, Clone)]
pub enum Params<'a> {
    /// Values known now: folded into the code (one specialised kernel per interaction).
    Fixed(&'a [f64]),
    /// An interaction's values as with `Fixed`, and its effective moduli (E*, G*) folded in
    /// for the `young_eff` and `shear_eff` inputs: an interaction is one pair of materials,
    /// so those columns hold the same two values for every one of its contacts (the engine's
    /// `dem_runtime::contact::effective_moduli` of the same materials). *Why:* what depends
    /// on them alone (√(2 E*), say) is then computed once per call, not per contact.
    Pair {
        /// The parameter values, as for `Fixed`.
        params: &'a [f64],
        /// E* and G*, Pa.
        moduli: (f64, f64),
    },
    /// Read from the parameter block at run time (one kernel for every interaction).
    Block,
}

/// A lowered law, ready for the interpreter or the JIT.
#[derive(Debug, Clone)]
pub struct LawIr {
    /// Law name.
    pub name: String,
    /// Law kind.
    pub kind: LawKind,
    /// The expression graph.
    pub graph: Graph,
    /// Number of scalar input columns.
    pub input_columns: usize,
    /// Names of the parameter-block slots, in order.
    pub param_names: Vec<String>,
    /// Per state column: name (`shear.x` for vectors) and the value for a new contact.
    pub states: Vec<(String, f64)>,
    /// The node that gives each state column's value after the step.
    pub state_next: Vec<Id>,
    /// Per scalar output column: its name and the node computing it (`None`: never written).
    pub outputs: Vec<(String, Option<Id>)>,
    /// Nodes reachable from outputs and state updates, in topological order.
    pub live: Vec<Id>,
    /// Every `let` and assignment in source order: the name, the nodes of its value and the
    /// statement's span — what a run-time fault is traced back to ([`crate::interp::trace`]).
    pub bindings: Vec<Binding>,
}

/// A named value of a law's source, for tracing faults back to a statement.
#[derive(Debug, Clone, PartialEq)]
pub struct Binding {
    /// The name bound or assigned.
    pub name: String,
    /// Its value's nodes (three for a vector).
    pub ids: Vec<Id>,
    /// The statement.
    pub span: dem_grammar::ast::Span,
}

/// The scalar column names of a port list (`normal.x`, `normal.y`, `normal.z` for a vector).
pub fn columns(ports: &[crate::laws::Port]) -> Vec<String> {
    let mut v = vec![];
    for p in ports {
        match p.ty {
            Ty::Vec3(_) => {
                for c in ["x", "y", "z"] {
                    v.push(format!("{}.{c}", p.name));
                }
            }
            _ => v.push(p.name.to_string()),
        }
    }
    v
}

/// The ports of a law kind that are input columns (pair parameters go to the parameter block).
pub fn input_ports(kind: LawKind) -> Vec<crate::laws::Port> {
    inputs(kind)
        .into_iter()
        .filter(|p| !PAIR_PARAMS.iter().any(|q| q.name == p.name))
        .collect()
}

/// The parameter-block layout of a law: the pair parameters it reads (in the order of
/// [`PAIR_PARAMS`]), then its own parameters in declaration order.
pub fn param_layout(law: &CheckedLaw) -> Vec<String> {
    let mut v: Vec<String> = vec![];
    if law.kind == LawKind::Contact {
        for p in PAIR_PARAMS {
            if law.reads.contains(p.name) {
                v.push(p.name.to_string());
            }
        }
    }
    v.extend(law.params.iter().map(|p| p.name.clone()));
    v
}

#[derive(Debug, Clone, Copy)]
enum Val {
    S(Id),
    V([Id; 3]),
}

struct Lower {
    g: Graph,
    env: HashMap<String, Val>,
    bindings: Vec<Binding>,
}

/// A lowering failure: only possible for a law the checker did not pass (an internal error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot lower law `{law}`: {what}")]
pub struct LowerError {
    /// The law.
    pub law: String,
    /// What went wrong.
    pub what: String,
}

/// Lowers a checked law to IR. With [`Params::Fixed`] the values (in the order of
/// [`param_layout`]) are folded in.
pub fn lower(law: &CheckedLaw, params: Params<'_>) -> Result<LawIr, LowerError> {
    let mut l = Lower {
        g: Graph::default(),
        env: HashMap::new(),
        bindings: vec![],
    };
    let err = |what: String| LowerError {
        law: law.name.clone(),
        what,
    };
    // Inputs.
    let mut col: u16 = 0;
    let ports = input_ports(law.kind);
    for p in &ports {
        let v = match p.ty {
            Ty::Vec3(_) => {
                let ids = [0, 1, 2].map(|k| l.g.add(Node::Input(col + k)));
                col += 3;
                Val::V(ids)
            }
            _ => {
                let id = l.g.add(Node::Input(col));
                col += 1;
                Val::S(id)
            }
        };
        l.env.insert(p.name.to_string(), v);
    }
    if let Params::Pair {
        moduli: (ye, ge), ..
    } = params
    {
        for (name, value) in [("young_eff", ye), ("shear_eff", ge)] {
            if l.env.contains_key(name) {
                let id = l.g.c(value);
                l.env.insert(name.to_string(), Val::S(id));
            }
        }
    }
    let params = match params {
        Params::Pair { params, .. } => Params::Fixed(params),
        p => p,
    };
    // Parameters.
    let layout = param_layout(law);
    if let Params::Fixed(vals) = &params {
        if vals.len() != layout.len() {
            return Err(err(format!(
                "{} parameter values for {} slots ({})",
                vals.len(),
                layout.len(),
                layout.join(", ")
            )));
        }
    }
    for (slot, name) in layout.iter().enumerate() {
        let id = match &params {
            Params::Fixed(vals) | Params::Pair { params: vals, .. } => l.g.c(vals[slot]),
            Params::Block => l.g.add(Node::Param(slot as u16)),
        };
        l.env.insert(name.clone(), Val::S(id));
    }
    // Outputs start at zero (an optional output the law does not set stays zero).
    let outs = outputs(law.kind);
    let zero = l.g.c(0.0);
    for o in outs {
        let v = match o.ty {
            Ty::Vec3(_) => Val::V([zero; 3]),
            _ => Val::S(zero),
        };
        l.env.insert(o.name.to_string(), v);
    }
    // States.
    let mut states = vec![];
    let mut scol: u16 = 0;
    for st in &law.states {
        let init = state_init(law, &st.name).map_err(err)?;
        let v = match st.ty {
            Ty::Vec3(_) => {
                let ids = [0, 1, 2].map(|k| l.g.add(Node::State(scol + k)));
                for (k, c) in ["x", "y", "z"].iter().enumerate() {
                    states.push((format!("{}.{c}", st.name), init[k]));
                }
                scol += 3;
                Val::V(ids)
            }
            _ => {
                let id = l.g.add(Node::State(scol));
                states.push((st.name.clone(), init[0]));
                scol += 1;
                Val::S(id)
            }
        };
        l.env.insert(st.name.clone(), v);
    }
    l.block(&law.ast.body).map_err(err)?;
    // Results.
    let mut state_next = vec![];
    for st in &law.states {
        match l.env.get(&st.name) {
            Some(Val::V(ids)) => state_next.extend_from_slice(ids),
            Some(Val::S(id)) => state_next.push(*id),
            None => return Err(err(format!("state `{}` vanished", st.name))),
        }
    }
    let mut outputs_v = vec![];
    for o in outs {
        let written = law.writes.contains(o.name);
        match (l.env.get(o.name), o.ty) {
            (Some(Val::V(ids)), _) => {
                for (k, c) in ["x", "y", "z"].iter().enumerate() {
                    outputs_v.push((format!("{}.{c}", o.name), written.then_some(ids[k])));
                }
            }
            (Some(Val::S(id)), Ty::Vec3(_)) => {
                for c in ["x", "y", "z"] {
                    outputs_v.push((format!("{}.{c}", o.name), written.then_some(*id)));
                }
            }
            (Some(Val::S(id)), _) => outputs_v.push((o.name.to_string(), written.then_some(*id))),
            (None, _) => return Err(err(format!("output `{}` vanished", o.name))),
        }
    }
    let mut ir = LawIr {
        name: law.name.clone(),
        kind: law.kind,
        graph: l.g,
        input_columns: col as usize,
        param_names: layout,
        states,
        state_next,
        outputs: outputs_v,
        live: vec![],
        bindings: l.bindings,
    };
    ir.live = liveness(&ir);
    Ok(ir)
}

/// The nodes reachable from the outputs and the state updates, in topological order.
fn liveness(ir: &LawIr) -> Vec<Id> {
    let mut mark = vec![false; ir.graph.nodes.len()];
    let mut stack: Vec<Id> = ir
        .outputs
        .iter()
        .filter_map(|(_, o)| *o)
        .chain(ir.state_next.iter().copied())
        .collect();
    while let Some(id) = stack.pop() {
        if std::mem::replace(&mut mark[id as usize], true) {
            continue;
        }
        stack.extend(ir.graph.node(id).operands());
    }
    (0..ir.graph.nodes.len() as Id)
        .filter(|&i| mark[i as usize])
        .collect()
}

/// The constant initial value of a state, per component.
fn state_init(law: &CheckedLaw, name: &str) -> Result<[f64; 3], String> {
    for st in &law.ast.body {
        if let Stmt::State { name: n, init, .. } = st {
            if n.name == name {
                return match crate::eval::eval(init, &crate::eval::NoEnv) {
                    Ok(crate::eval::CVal::Num(x, _)) => Ok([x; 3]),
                    Ok(crate::eval::CVal::Tuple(v, _)) if v.len() == 3 => Ok([v[0], v[1], v[2]]),
                    _ => Err(format!("initial value of state `{name}` is not a constant")),
                };
            }
        }
    }
    Err(format!("state `{name}` not found"))
}

impl Lower {
    fn bind(&mut self, name: &str, v: Val, span: dem_grammar::ast::Span) {
        let ids = match v {
            Val::S(id) => vec![id],
            Val::V(ids) => ids.to_vec(),
        };
        self.bindings.push(Binding {
            name: name.to_string(),
            ids,
            span,
        });
    }

    fn block(&mut self, stmts: &[Stmt]) -> Result<(), String> {
        for st in stmts {
            match st {
                Stmt::Let {
                    name,
                    ty,
                    value,
                    span,
                } => {
                    let v = self.expr(value)?;
                    let v = match (ty.as_ref().map(|t| t.vector), v) {
                        (Some(true), Val::S(id)) => Val::V([id; 3]),
                        (_, v) => v,
                    };
                    self.bind(&name.name, v, *span);
                    self.env.insert(name.name.clone(), v);
                }
                // States were bound before the body; the initial value applies to new contacts.
                Stmt::State { .. } => {}
                Stmt::Assign {
                    target,
                    value,
                    span,
                } => {
                    let v = self.expr(value)?;
                    let v = match (self.env.get(&target.name), v) {
                        (Some(Val::V(_)), Val::S(id)) => Val::V([id; 3]),
                        (Some(Val::S(_)), Val::V(_)) => {
                            return Err(format!("a vector assigned to scalar `{}`", target.name))
                        }
                        (None, _) => return Err(format!("unknown target `{}`", target.name)),
                        (_, v) => v,
                    };
                    self.bind(&target.name, v, *span);
                    self.env.insert(target.name.clone(), v);
                }
                Stmt::If {
                    branches,
                    otherwise,
                    ..
                } => {
                    let before = self.env.clone();
                    let mut conds = vec![];
                    let mut results = vec![];
                    for (cond, body) in branches {
                        self.env = before.clone();
                        conds.push(self.cond(cond)?);
                        self.block(body)?;
                        results.push(std::mem::take(&mut self.env));
                    }
                    self.env = before.clone();
                    if let Some(o) = otherwise {
                        self.block(o)?;
                    }
                    let mut merged = std::mem::take(&mut self.env);
                    // Names declared inside the branches do not escape them.
                    merged.retain(|k, _| before.contains_key(k));
                    for (name, v) in merged.iter_mut() {
                        for (c, env) in conds.iter().zip(&results).rev() {
                            let t = env.get(name).copied().unwrap_or(*v);
                            *v = self.select(*c, t, *v)?;
                        }
                    }
                    self.env = merged;
                }
            }
        }
        Ok(())
    }

    fn select(&mut self, c: Id, a: Val, b: Val) -> Result<Val, String> {
        Ok(match (a, b) {
            (Val::S(x), Val::S(y)) => Val::S(self.g.add(Node::Select(c, x, y))),
            (a, b) => {
                let (x, y) = (self.vec(a), self.vec(b));
                Val::V([0, 1, 2].map(|k| self.g.add(Node::Select(c, x[k], y[k]))))
            }
        })
    }

    fn vec(&mut self, v: Val) -> [Id; 3] {
        match v {
            Val::V(ids) => ids,
            Val::S(id) => [id; 3],
        }
    }

    fn scalar(&mut self, e: &Expr) -> Result<Id, String> {
        match self.expr(e)? {
            Val::S(id) => Ok(id),
            Val::V(_) => Err("a vector where a scalar was expected".into()),
        }
    }

    fn cond(&mut self, e: &Expr) -> Result<Id, String> {
        let id = self.scalar(e)?;
        if self.g.is_bool[id as usize] {
            Ok(id)
        } else {
            Err("a condition that is not a truth value".into())
        }
    }

    fn unit_factor(&mut self, unit: &Option<dem_grammar::ast::Unit>) -> Result<f64, String> {
        match unit {
            Some(u) => resolve(u).map(|(f, _)| f).map_err(|d| d.message),
            None => Ok(1.0),
        }
    }

    fn scale(&mut self, v: Val, f: f64) -> Val {
        if f == 1.0 {
            return v;
        }
        let c = self.g.c(f);
        self.map(v, |g, x| g.add(Node::Mul(x, c)))
    }

    fn map(&mut self, v: Val, mut f: impl FnMut(&mut Graph, Id) -> Id) -> Val {
        match v {
            Val::S(x) => Val::S(f(&mut self.g, x)),
            Val::V(ids) => Val::V(ids.map(|x| f(&mut self.g, x))),
        }
    }

    fn zip(&mut self, a: Val, b: Val, f: impl Fn(Id, Id) -> Node) -> Val {
        match (a, b) {
            (Val::S(x), Val::S(y)) => Val::S(self.g.add(f(x, y))),
            (a, b) => {
                let (x, y) = (self.vec(a), self.vec(b));
                Val::V([0, 1, 2].map(|k| self.g.add(f(x[k], y[k]))))
            }
        }
    }

    fn dot(&mut self, a: [Id; 3], b: [Id; 3]) -> Id {
        let xx = self.g.add(Node::Mul(a[0], b[0]));
        let yy = self.g.add(Node::Mul(a[1], b[1]));
        let zz = self.g.add(Node::Mul(a[2], b[2]));
        let s = self.g.add(Node::Add(xx, yy));
        self.g.add(Node::Add(s, zz))
    }

    fn expr(&mut self, e: &Expr) -> Result<Val, String> {
        match &e.kind {
            ExprKind::Number { value, unit, .. } => {
                let f = self.unit_factor(unit)?;
                Ok(Val::S(self.g.c(value * f)))
            }
            ExprKind::Tuple { items, unit, .. } => {
                if items.len() != 3 {
                    return Err(format!("a tuple of {} items", items.len()));
                }
                let f = self.unit_factor(unit)?;
                let mut ids = [0; 3];
                for (k, it) in items.iter().enumerate() {
                    ids[k] = self.scalar(it)?;
                }
                Ok(self.scale(Val::V(ids), f))
            }
            ExprKind::Paren { inner, unit } => {
                let v = self.expr(inner)?;
                let f = self.unit_factor(unit)?;
                Ok(self.scale(v, f))
            }
            ExprKind::Str(_) => Err("a string in a law".into()),
            ExprKind::Var(id) => {
                if let Some(v) = self.env.get(&id.name) {
                    return Ok(*v);
                }
                if id.name == "pi" {
                    return Ok(Val::S(self.g.c(std::f64::consts::PI)));
                }
                Err(format!("unknown name `{}`", id.name))
            }
            ExprKind::Member { expr, member } => {
                let v = self.expr(expr)?;
                let Val::V(ids) = v else {
                    return Err("a component of a scalar".into());
                };
                match member.name.as_str() {
                    "x" => Ok(Val::S(ids[0])),
                    "y" => Ok(Val::S(ids[1])),
                    "z" => Ok(Val::S(ids[2])),
                    m => Err(format!("no component `{m}`")),
                }
            }
            ExprKind::Unary { op, expr } => {
                let v = self.expr(expr)?;
                Ok(match op {
                    UnOp::Neg => self.map(v, |g, x| g.add(Node::Neg(x))),
                    UnOp::Not => self.map(v, |g, x| g.add(Node::Not(x))),
                })
            }
            ExprKind::Binary { op, lhs, rhs } => {
                let a = self.expr(lhs)?;
                let b = self.expr(rhs)?;
                self.binary(*op, a, b)
            }
            ExprKind::If {
                branches,
                otherwise,
            } => {
                let mut v = self.expr(otherwise)?;
                let mut conds = vec![];
                for (c, val) in branches {
                    let c = self.cond(c)?;
                    let x = self.expr(val)?;
                    conds.push((c, x));
                }
                for (c, x) in conds.into_iter().rev() {
                    v = self.select(c, x, v)?;
                }
                Ok(v)
            }
            ExprKind::Call { func, args } => {
                let mut a = vec![];
                for arg in args {
                    a.push(self.expr(&arg.value)?);
                }
                self.call(&func.name, &a)
            }
        }
    }

    fn binary(&mut self, op: BinOp, a: Val, b: Val) -> Result<Val, String> {
        let s = |v: Val| match v {
            Val::S(x) => Ok(x),
            Val::V(_) => Err("a vector where a scalar was expected".to_string()),
        };
        Ok(match op {
            BinOp::Add => self.zip(a, b, Node::Add),
            BinOp::Sub => self.zip(a, b, Node::Sub),
            BinOp::Mul => self.zip(a, b, Node::Mul),
            BinOp::Div => self.zip(a, b, Node::Div),
            BinOp::Pow => Val::S(self.g.add(Node::Call2(Func::Pow, s(a)?, s(b)?))),
            BinOp::Lt => Val::S(self.g.add(Node::Cmp(CmpOp::Lt, s(a)?, s(b)?))),
            BinOp::Le => Val::S(self.g.add(Node::Cmp(CmpOp::Le, s(a)?, s(b)?))),
            BinOp::Gt => Val::S(self.g.add(Node::Cmp(CmpOp::Gt, s(a)?, s(b)?))),
            BinOp::Ge => Val::S(self.g.add(Node::Cmp(CmpOp::Ge, s(a)?, s(b)?))),
            BinOp::Eq | BinOp::Ne => {
                let (x, y) = (s(a)?, s(b)?);
                let eq = if self.g.is_bool[x as usize] {
                    self.g.add(Node::BoolEq(x, y))
                } else {
                    self.g.add(Node::Cmp(CmpOp::Eq, x, y))
                };
                if op == BinOp::Eq {
                    Val::S(eq)
                } else if self.g.is_bool[x as usize] {
                    Val::S(self.g.add(Node::Not(eq)))
                } else {
                    Val::S(self.g.add(Node::Cmp(CmpOp::Ne, x, y)))
                }
            }
            BinOp::And => Val::S(self.g.add(Node::And(s(a)?, s(b)?))),
            BinOp::Or => Val::S(self.g.add(Node::Or(s(a)?, s(b)?))),
        })
    }

    fn call(&mut self, name: &str, a: &[Val]) -> Result<Val, String> {
        let s = |k: usize| match a.get(k) {
            Some(Val::S(x)) => Ok(*x),
            _ => Err(format!("`{name}` argument {} is not a scalar", k + 1)),
        };
        let v = |k: usize| match a.get(k) {
            Some(Val::V(x)) => Ok(*x),
            _ => Err(format!("`{name}` argument {} is not a vector", k + 1)),
        };
        let f1 = |l: &mut Self, f: Func| -> Result<Val, String> {
            Ok(Val::S(l.g.add(Node::Call1(f, s(0)?))))
        };
        match name {
            "sqrt" => Ok(Val::S(self.g.add(Node::Sqrt(s(0)?)))),
            "abs" => Ok(Val::S(self.g.add(Node::Abs(s(0)?)))),
            "cbrt" => f1(self, Func::Cbrt),
            "exp" => f1(self, Func::Exp),
            "ln" => f1(self, Func::Ln),
            "log10" => f1(self, Func::Log10),
            "sin" => f1(self, Func::Sin),
            "cos" => f1(self, Func::Cos),
            "tan" => f1(self, Func::Tan),
            "tanh" => f1(self, Func::Tanh),
            "erf" => f1(self, Func::Erf),
            "pow" => Ok(Val::S(self.g.add(Node::Call2(Func::Pow, s(0)?, s(1)?)))),
            "atan2" => Ok(Val::S(self.g.add(Node::Call2(Func::Atan2, s(0)?, s(1)?)))),
            "min" | "max" => {
                let mut acc = s(0)?;
                for k in 1..a.len() {
                    let x = s(k)?;
                    acc = self.g.add(if name == "min" {
                        Node::Min(acc, x)
                    } else {
                        Node::Max(acc, x)
                    });
                }
                Ok(Val::S(acc))
            }
            "clamp" => {
                let lo = self.g.add(Node::Max(s(0)?, s(1)?));
                Ok(Val::S(self.g.add(Node::Min(lo, s(2)?))))
            }
            "sign" => {
                // 1 above zero, −1 below, the argument itself for ±0 and NaN.
                let x = s(0)?;
                let zero = self.g.c(0.0);
                let one = self.g.c(1.0);
                let m1 = self.g.c(-1.0);
                let pos = self.g.add(Node::Cmp(CmpOp::Gt, x, zero));
                let neg = self.g.add(Node::Cmp(CmpOp::Lt, x, zero));
                let inner = self.g.add(Node::Select(neg, m1, x));
                Ok(Val::S(self.g.add(Node::Select(pos, one, inner))))
            }
            "dot" => {
                let (x, y) = (v(0)?, v(1)?);
                Ok(Val::S(self.dot(x, y)))
            }
            "cross" => {
                let (x, y) = (v(0)?, v(1)?);
                let c = [0, 1, 2].map(|k| {
                    let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                    let p = self.g.add(Node::Mul(x[i], y[j]));
                    let q = self.g.add(Node::Mul(x[j], y[i]));
                    self.g.add(Node::Sub(p, q))
                });
                Ok(Val::V(c))
            }
            "norm" => {
                let x = v(0)?;
                let d = self.dot(x, x);
                Ok(Val::S(self.g.add(Node::Sqrt(d))))
            }
            "unit" => {
                // unit(0) = 0: a defined result where the direction is undefined.
                let x = v(0)?;
                let d = self.dot(x, x);
                let n = self.g.add(Node::Sqrt(d));
                let zero = self.g.c(0.0);
                let pos = self.g.add(Node::Cmp(CmpOp::Gt, n, zero));
                let mut u = [0; 3];
                for k in 0..3 {
                    let q = self.g.add(Node::Div(x[k], n));
                    u[k] = self.g.add(Node::Select(pos, q, zero));
                }
                Ok(Val::V(u))
            }
            "tangent_part" => {
                let (x, nrm) = (v(0)?, v(1)?);
                let d = self.dot(x, nrm);
                let mut t = [0; 3];
                for k in 0..3 {
                    let p = self.g.add(Node::Mul(d, nrm[k]));
                    t[k] = self.g.add(Node::Sub(x[k], p));
                }
                Ok(Val::V(t))
            }
            other => Err(format!("unknown function `{other}`")),
        }
    }
}

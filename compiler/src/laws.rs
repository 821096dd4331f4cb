//! Law kinds, their typed inputs and outputs, built-in functions, and the law type checker.
//!
//! A law is checked once, on its own: every expression gets a type (scalar or `Vec3`, with a
//! dimension), every output it writes must have the output's dimension, required outputs
//! must be set on every path, and names must be inputs, parameters, lets or states.

use crate::eval::{eval, CVal, NoEnv};
use crate::units::{did_you_mean, resolve, Dim, Ratio};
use dem_grammar::ast::{BinOp, Expr, ExprKind, Ident, Law, Span, Stmt, TypeAnn, UnOp};
use dem_grammar::Diagnostic;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

/// The type of a law expression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    /// A scalar with a dimension.
    Scalar(Dim),
    /// A 3-vector with a dimension.
    Vec3(Dim),
    /// A truth value.
    Bool,
    /// The literal 0, which fits any numeric type.
    Zero,
    /// The type of an expression that already produced an error (suppresses follow-on errors).
    Error,
}

impl fmt::Display for Ty {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Ty::Scalar(d) => write!(f, "{d}"),
            Ty::Vec3(d) if d.is_none() => write!(f, "dimensionless vector"),
            Ty::Vec3(d) => write!(f, "vector of {d}"),
            Ty::Bool => write!(f, "truth value"),
            Ty::Zero => write!(f, "zero"),
            Ty::Error => write!(f, "(error)"),
        }
    }
}

impl Ty {
    fn dim(self) -> Option<Dim> {
        match self {
            Ty::Scalar(d) | Ty::Vec3(d) => Some(d),
            _ => None,
        }
    }
    /// Whether a value of type `self` may be stored where `target` is expected.
    pub fn fits(self, target: Ty) -> bool {
        self == target
            || matches!(self, Ty::Zero | Ty::Error)
            || matches!(target, Ty::Error)
            || (matches!(target, Ty::Zero) && self.dim().is_some())
    }
}

/// The kinds of law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LawKind {
    /// Contact force between two bodies.
    Contact,
    /// Fluid drag on a particle.
    Drag,
    /// Fluid lift on a particle.
    Lift,
}

impl LawKind {
    /// Parses a kind name.
    pub fn from_name(s: &str) -> Option<LawKind> {
        match s {
            "contact" => Some(LawKind::Contact),
            "drag" => Some(LawKind::Drag),
            "lift" => Some(LawKind::Lift),
            _ => None,
        }
    }
    /// The kind's name.
    pub fn name(self) -> &'static str {
        match self {
            LawKind::Contact => "contact",
            LawKind::Drag => "drag",
            LawKind::Lift => "lift",
        }
    }
}

/// A named, typed input or output of a law kind.
#[derive(Debug, Clone, Copy)]
pub struct Port {
    /// Name as written in laws.
    pub name: &'static str,
    /// Type.
    pub ty: Ty,
    /// What it is.
    pub doc: &'static str,
}

const fn s(name: &'static str, d: Dim, doc: &'static str) -> Port {
    Port {
        name,
        ty: Ty::Scalar(d),
        doc,
    }
}
const fn v(name: &'static str, d: Dim, doc: &'static str) -> Port {
    Port {
        name,
        ty: Ty::Vec3(d),
        doc,
    }
}

const L: Dim = Dim::of(0, 1, 0, 0);
const ONE: Dim = Dim::NONE;
const VEL: Dim = Dim::of(0, 1, -1, 0);
const FREQ: Dim = Dim::of(0, 0, -1, 0);
const PA: Dim = Dim::of(1, -1, -2, 0);
const FORCE: Dim = Dim::of(1, 1, -2, 0);
const TORQUE: Dim = Dim::of(1, 2, -2, 0);
const RHO: Dim = Dim::of(1, -3, 0, 0);
const VISC: Dim = Dim::of(1, -1, -1, 0);

/// Inputs of contact laws that the engine computes per contact.
pub const CONTACT_INPUTS: &[Port] = &[
    s(
        "overlap",
        L,
        "overlap depth δ, > 0 while the bodies interpenetrate",
    ),
    s("overlap_rate", VEL, "dδ/dt, > 0 while the bodies approach"),
    v("normal", ONE, "unit contact normal, from body j to body i"),
    v(
        "tangential_velocity",
        VEL,
        "tangential relative velocity of i with respect to j at the contact point",
    ),
    v("relative_angular_velocity", FREQ, "ω_i − ω_j"),
    s(
        "reduced_radius",
        L,
        "R* = R_i R_j / (R_i + R_j) (R for a wall)",
    ),
    s(
        "reduced_mass",
        Dim::of(1, 0, 0, 0),
        "m* = m_i m_j / (m_i + m_j) (m for a wall)",
    ),
    s(
        "young_eff",
        PA,
        "E* = 1 / ((1 − ν_i²)/E_i + (1 − ν_j²)/E_j)",
    ),
    s(
        "shear_eff",
        PA,
        "G* = 1 / (2(2 − ν_i)(1 + ν_i)/E_i + 2(2 − ν_j)(1 + ν_j)/E_j)",
    ),
    s("dt", Dim::of(0, 0, 1, 0), "the time step"),
    s(
        "overlap_volume",
        Dim::of(0, 3, 0, 0),
        "volume V the bodies share (spheres, clumps, polyhedra, walls)",
    ),
    s(
        "contact_area",
        Dim::of(0, 2, 0, 0),
        "|S|, S the vector area of body i's surface inside j: F = W′(V) |S| conserves energy",
    ),
];

/// Parameters every interaction (`pair A ~ B`) can set; contact laws read them as inputs.
pub const PAIR_PARAMS: &[Port] = &[
    s("restitution", ONE, "coefficient of restitution, in (0, 1]"),
    s("friction", ONE, "sliding friction coefficient, ≥ 0"),
    s("rolling_friction", ONE, "rolling friction coefficient, ≥ 0"),
    s(
        "cohesion_energy_density",
        Dim::of(1, -1, -2, 0),
        "cohesion energy density k of F = k A (J/m³, LIGGGHTS `cohesionEnergyDensity`), ≥ 0",
    ),
];

/// Outputs of contact laws; `normal_force` is required.
pub const CONTACT_OUTPUTS: &[Port] = &[
    s(
        "normal_force",
        FORCE,
        "magnitude of the normal force on body i, along `normal`",
    ),
    v("tangential_force", FORCE, "tangential force on body i"),
    v(
        "rolling_torque",
        TORQUE,
        "rolling resistance torque on body i",
    ),
];

/// Inputs of drag laws.
pub const DRAG_INPUTS: &[Port] = &[
    s(
        "reynolds",
        ONE,
        "particle Reynolds number ε ρ d |u − v| / μ",
    ),
    s("porosity", ONE, "local fluid volume fraction ε"),
    v(
        "slip_velocity",
        VEL,
        "fluid velocity minus particle velocity, u − v",
    ),
    s("fluid_density", RHO, "fluid density"),
    s("fluid_viscosity", VISC, "dynamic viscosity"),
    s("diameter", L, "volume-equivalent diameter"),
    s("sphericity", ONE, "sphericity φ"),
    s(
        "crosswise_sphericity",
        ONE,
        "crosswise sphericity φ⊥ for the current flow direction",
    ),
    s(
        "lengthwise_sphericity",
        ONE,
        "lengthwise sphericity φ∥ for the current flow direction",
    ),
    s(
        "projected_area",
        Dim::of(0, 2, 0, 0),
        "area projected normal to the slip velocity",
    ),
    s("volume", Dim::of(0, 3, 0, 0), "particle volume"),
];

/// Outputs of drag laws: one of the two is required.
pub const DRAG_OUTPUTS: &[Port] = &[
    s(
        "drag_coefficient",
        ONE,
        "C_D; the force is ½ C_D ρ A |u − v| (u − v)",
    ),
    v("drag_force", FORCE, "the drag force itself"),
];

/// Inputs of lift laws.
pub const LIFT_INPUTS: &[Port] = &[
    s("reynolds", ONE, "particle Reynolds number"),
    s("porosity", ONE, "local fluid volume fraction"),
    v(
        "slip_velocity",
        VEL,
        "fluid velocity minus particle velocity",
    ),
    v("fluid_vorticity", FREQ, "curl of the fluid velocity"),
    v("angular_velocity", FREQ, "particle angular velocity"),
    s("fluid_density", RHO, "fluid density"),
    s("fluid_viscosity", VISC, "dynamic viscosity"),
    s("diameter", L, "volume-equivalent diameter"),
];

/// Outputs of lift laws.
pub const LIFT_OUTPUTS: &[Port] = &[v("lift_force", FORCE, "lift force on the particle")];

/// Inputs available to a law kind (pair parameters included for contact laws).
pub fn inputs(kind: LawKind) -> Vec<Port> {
    match kind {
        LawKind::Contact => CONTACT_INPUTS.iter().chain(PAIR_PARAMS).copied().collect(),
        LawKind::Drag => DRAG_INPUTS.to_vec(),
        LawKind::Lift => LIFT_INPUTS.to_vec(),
    }
}

/// Outputs of a law kind.
pub fn outputs(kind: LawKind) -> &'static [Port] {
    match kind {
        LawKind::Contact => CONTACT_OUTPUTS,
        LawKind::Drag => DRAG_OUTPUTS,
        LawKind::Lift => LIFT_OUTPUTS,
    }
}

/// A checked law parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamInfo {
    /// Name.
    pub name: String,
    /// Type.
    pub ty: Ty,
    /// Default value in SI (scalars only), if given.
    pub default: Option<f64>,
    /// Where declared.
    pub span: Span,
}

/// A checked per-contact state variable.
#[derive(Debug, Clone, PartialEq)]
pub struct StateInfo {
    /// Name.
    pub name: String,
    /// Type.
    pub ty: Ty,
    /// Where declared.
    pub span: Span,
}

/// A law that passed the checker.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedLaw {
    /// Name.
    pub name: String,
    /// Kind.
    pub kind: LawKind,
    /// Parameters in declaration order.
    pub params: Vec<ParamInfo>,
    /// Per-contact state in declaration order.
    pub states: Vec<StateInfo>,
    /// Inputs the law reads (pair parameters included).
    pub reads: BTreeSet<String>,
    /// Outputs the law sets on some path.
    pub writes: BTreeSet<String>,
    /// The syntax tree (lowered to IR by the JIT).
    pub ast: Law,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Input,
    Param,
    Let,
    State,
}

#[derive(Debug, Clone)]
struct Local {
    ty: Ty,
    role: Role,
    span: Span,
}

struct Checker<'a> {
    kind: LawKind,
    inputs: Vec<Port>,
    outputs: &'a [Port],
    scopes: Vec<BTreeMap<String, Local>>,
    reads: BTreeSet<String>,
    writes: BTreeSet<String>,
    diags: Vec<Diagnostic>,
}

/// Resolves a type annotation to a type.
pub fn type_of_ann(t: &TypeAnn) -> Result<Ty, Diagnostic> {
    let dim = match &t.unit {
        Some(u) => {
            let (factor, d) = resolve(u)?;
            if (factor - 1.0).abs() > 1e-12 {
                return Err(Diagnostic::error(
                    "E0118",
                    format!(
                        "a type names a dimension in SI units; `{}` is not an SI unit",
                        dem_grammar::fmt::unit_str(u)
                    ),
                    u.span,
                    "scaled unit",
                )
                .with_help(format!("write the SI form: {}", d.si())));
            }
            d
        }
        None => Dim::NONE,
    };
    Ok(if t.vector {
        Ty::Vec3(dim)
    } else {
        Ty::Scalar(dim)
    })
}

/// Type-checks a law. Returns the checked law, or every diagnostic found.
pub fn check_law(law: &Law) -> Result<CheckedLaw, Vec<Diagnostic>> {
    let Some(kind) = LawKind::from_name(&law.kind.name) else {
        let hint = did_you_mean(&law.kind.name, ["contact", "drag", "lift"]);
        return Err(vec![Diagnostic::error(
            "E0505",
            format!("unknown law kind `{}`", law.kind.name),
            law.kind.span,
            "not a law kind",
        )
        .with_help(match hint {
            Some(h) => {
                format!("did you mean `{h}`? Laws are `for contact`, `for drag` or `for lift`")
            }
            None => "laws are `for contact`, `for drag` or `for lift`".into(),
        })]);
    };
    let mut c = Checker {
        kind,
        inputs: inputs(kind),
        outputs: outputs(kind),
        scopes: vec![BTreeMap::new()],
        reads: BTreeSet::new(),
        writes: BTreeSet::new(),
        diags: vec![],
    };
    for p in c.inputs.clone() {
        c.scopes[0].insert(
            p.name.to_string(),
            Local {
                ty: p.ty,
                role: Role::Input,
                span: law.name.span,
            },
        );
    }
    let mut params = Vec::new();
    for p in law.params.iter().flatten() {
        if c.outputs.iter().any(|o| o.name == p.name.name) {
            c.diags.push(Diagnostic::error(
                "E0506",
                format!(
                    "`{}` is an output of {} laws and cannot be a parameter",
                    p.name.name,
                    kind.name()
                ),
                p.name.span,
                "",
            ));
            continue;
        }
        if let Some(prev) = c.scopes[0].get(&p.name.name) {
            let d = if prev.role == Role::Input {
                Diagnostic::error(
                    "E0506",
                    format!(
                        "`{}` is already an input of {} laws",
                        p.name.name,
                        kind.name()
                    ),
                    p.name.span,
                    "already defined",
                )
                .with_help("pick another name for the parameter")
            } else {
                Diagnostic::error(
                    "E0506",
                    format!("parameter `{}` is declared twice", p.name.name),
                    p.name.span,
                    "second declaration",
                )
                .with_label(prev.span, "first declaration")
            };
            c.diags.push(d);
            continue;
        }
        let declared = match p.ty.as_ref().map(type_of_ann) {
            Some(Ok(t)) => Some(t),
            Some(Err(d)) => {
                c.diags.push(d);
                Some(Ty::Error)
            }
            None => None,
        };
        let mut default = None;
        let mut dty = None;
        if let Some(d) = &p.default {
            match eval(d, &NoEnv) {
                Ok(CVal::Num(x, dim)) => {
                    default = Some(x);
                    dty = Some(if x == 0.0 && dim.is_none() {
                        Ty::Zero
                    } else {
                        Ty::Scalar(dim)
                    });
                }
                Ok(other) => c.diags.push(Diagnostic::error(
                    "E0508",
                    format!(
                        "a parameter default must be a number, not {}",
                        other.describe()
                    ),
                    d.span,
                    "",
                )),
                Err(e) => c.diags.push(e),
            }
        }
        let ty = match (declared, dty) {
            (Some(t), Some(dt)) => {
                if !dt.fits(t) {
                    c.diags.push(
                        Diagnostic::error(
                            "E0111",
                            format!(
                                "default of `{}` is a {dt}, but the parameter is declared as {t}",
                                p.name.name
                            ),
                            p.default.as_ref().map(|d| d.span).unwrap_or(p.span),
                            format!("{dt}"),
                        )
                        .with_label(
                            p.ty.as_ref().map(|t| t.span).unwrap_or(p.span),
                            format!("{t}"),
                        ),
                    );
                }
                t
            }
            (Some(t), None) => t,
            (None, Some(Ty::Zero)) => Ty::Scalar(Dim::NONE),
            (None, Some(dt)) => dt,
            (None, None) => {
                c.diags.push(
                    Diagnostic::error(
                        "E0508",
                        format!("parameter `{}` needs a type or a default", p.name.name),
                        p.span,
                        "",
                    )
                    .with_help(format!(
                        "write `{}: N/m` (a type) or `{} = 1e4 N/m` (a default)",
                        p.name.name, p.name.name
                    )),
                );
                Ty::Error
            }
        };
        if matches!(ty, Ty::Vec3(_)) {
            c.diags.push(Diagnostic::error(
                "E0508",
                "law parameters are scalars",
                p.span,
                "vector parameter",
            ));
        }
        c.scopes[0].insert(
            p.name.name.clone(),
            Local {
                ty,
                role: Role::Param,
                span: p.name.span,
            },
        );
        params.push(ParamInfo {
            name: p.name.name.clone(),
            ty,
            default,
            span: p.name.span,
        });
    }
    let mut states = Vec::new();
    let mut assigned = BTreeSet::new();
    c.block(&law.body, &mut assigned, true, &mut states);
    // Required outputs must be set on every path.
    let required: Vec<&Port> = match kind {
        LawKind::Contact | LawKind::Lift => vec![&c.outputs[0]],
        LawKind::Drag => vec![],
    };
    for o in required {
        if !assigned.contains(o.name) {
            let msg = if c.writes.contains(o.name) {
                format!("`{}` is not set on every path through the law", o.name)
            } else {
                format!(
                    "{} law `{}` never sets `{}`",
                    kind.name(),
                    law.name.name,
                    o.name
                )
            };
            c.diags.push(
                Diagnostic::error("E0502", msg, law.name.span, "in this law")
                    .with_help(format!("set `{} = …` ({}, {})", o.name, o.ty, o.doc)),
            );
        }
    }
    if kind == LawKind::Drag {
        let n = ["drag_coefficient", "drag_force"]
            .iter()
            .filter(|o| assigned.contains(**o))
            .count();
        // Mixing the two (one per branch) is reported as such, not as "not on every path".
        if c.writes.contains("drag_coefficient") && c.writes.contains("drag_force") {
            c.diags.push(Diagnostic::error(
                "E0502",
                "a drag law sets either `drag_coefficient` or `drag_force`, not both",
                law.name.span,
                "",
            ));
        } else if n == 0 {
            c.diags.push(Diagnostic::error(
                "E0502",
                format!(
                    "drag law `{}` must set `drag_coefficient` or `drag_force` on every path",
                    law.name.name
                ),
                law.name.span,
                "in this law",
            ));
        }
    }
    if c.diags.iter().any(|d| d.is_error()) {
        return Err(c.diags);
    }
    Ok(CheckedLaw {
        name: law.name.name.clone(),
        kind,
        params,
        states,
        reads: c.reads,
        writes: c.writes,
        ast: law.clone(),
    })
}

impl Checker<'_> {
    fn find(&self, name: &str) -> Option<&Local> {
        self.scopes.iter().rev().find_map(|s| s.get(name))
    }

    fn visible(&self) -> Vec<String> {
        let mut v: Vec<String> = self.scopes.iter().flat_map(|s| s.keys().cloned()).collect();
        v.extend(self.outputs.iter().map(|o| o.name.to_string()));
        v.extend(["pi".to_string()]);
        v
    }

    fn block(
        &mut self,
        stmts: &[Stmt],
        assigned: &mut BTreeSet<String>,
        top: bool,
        states: &mut Vec<StateInfo>,
    ) {
        for st in stmts {
            match st {
                Stmt::Let {
                    name, ty, value, ..
                } => {
                    let vt = self.expr(value, assigned);
                    let t = match ty.as_ref().map(type_of_ann) {
                        Some(Ok(t)) => {
                            if !vt.fits(t) {
                                self.diags.push(Diagnostic::error(
                                    "E0111",
                                    format!(
                                        "`{}` is declared as {t} but its value is a {vt}",
                                        name.name
                                    ),
                                    value.span,
                                    format!("{vt}"),
                                ));
                            }
                            t
                        }
                        Some(Err(d)) => {
                            self.diags.push(d);
                            Ty::Error
                        }
                        None => {
                            if vt == Ty::Zero {
                                Ty::Scalar(Dim::NONE)
                            } else {
                                vt
                            }
                        }
                    };
                    self.declare(name, t, Role::Let);
                }
                Stmt::State {
                    name,
                    ty,
                    init,
                    span,
                } => {
                    if !top {
                        self.diags.push(Diagnostic::error(
                            "E0510",
                            "`state` must be declared at the top level of the law body",
                            *span,
                            "inside a branch",
                        ));
                    }
                    if self.kind != LawKind::Contact {
                        self.diags.push(
                            Diagnostic::error(
                                "E0511",
                                format!("{} laws have no per-contact state", self.kind.name()),
                                *span,
                                "",
                            )
                            .with_help("only contact laws keep state between steps"),
                        );
                    }
                    let t = match type_of_ann(ty) {
                        Ok(t) => t,
                        Err(d) => {
                            self.diags.push(d);
                            Ty::Error
                        }
                    };
                    let it = self.expr(init, assigned);
                    if !it.fits(t) {
                        self.diags.push(
                            Diagnostic::error(
                                "E0111",
                                format!(
                                    "state `{}` is {t} but its initial value is a {it}",
                                    name.name
                                ),
                                init.span,
                                format!("{it}"),
                            )
                            .with_label(ty.span, format!("{t}")),
                        );
                    }
                    // A bare name evaluates to `CVal::Name` without error; it is not a constant either.
                    match eval(init, &NoEnv) {
                        Ok(CVal::Num(..) | CVal::Tuple(..)) => {}
                        _ => self.diags.push(Diagnostic::error(
                            "E0512",
                            "the initial value of a state must be a constant",
                            init.span,
                            "not constant",
                        )),
                    }
                    self.declare(name, t, Role::State);
                    states.push(StateInfo {
                        name: name.name.clone(),
                        ty: t,
                        span: name.span,
                    });
                }
                Stmt::Assign { target, value, .. } => {
                    let vt = self.expr(value, assigned);
                    if let Some(o) = self.outputs.iter().find(|o| o.name == target.name) {
                        if !vt.fits(o.ty) {
                            self.diags.push(
                                Diagnostic::error(
                                    "E0111",
                                    format!("`{}` must be a {}, but this is a {vt}", o.name, o.ty),
                                    value.span,
                                    format!("{vt}"),
                                )
                                .with_label(target.span, format!("{}", o.ty))
                                .with_help(o.doc),
                            );
                        }
                        assigned.insert(o.name.to_string());
                        self.writes.insert(o.name.to_string());
                        continue;
                    }
                    match self.find(&target.name).cloned() {
                        Some(l) if matches!(l.role, Role::Let | Role::State) => {
                            if !vt.fits(l.ty) {
                                self.diags.push(
                                    Diagnostic::error(
                                        "E0111",
                                        format!(
                                            "`{}` is a {}, but the new value is a {vt}",
                                            target.name, l.ty
                                        ),
                                        value.span,
                                        format!("{vt}"),
                                    )
                                    .with_label(l.span, format!("declared here as {}", l.ty)),
                                );
                            }
                        }
                        Some(l) => {
                            let what = if l.role == Role::Input {
                                "an input"
                            } else {
                                "a parameter"
                            };
                            self.diags.push(
                                Diagnostic::error(
                                    "E0503",
                                    format!("cannot assign to `{}`: it is {what}", target.name),
                                    target.span,
                                    "read-only",
                                )
                                .with_help(format!(
                                    "declare a new value: `let my_{} = …`",
                                    target.name
                                )),
                            );
                        }
                        None => {
                            let outs: Vec<&str> = self.outputs.iter().map(|o| o.name).collect();
                            let hint = did_you_mean(
                                &target.name,
                                outs.iter().copied().chain(
                                    self.visible()
                                        .iter()
                                        .map(|s| s.as_str())
                                        .collect::<Vec<_>>(),
                                ),
                            );
                            self.diags.push(
                                Diagnostic::error(
                                    "E0503",
                                    format!(
                                        "`{}` is not an output, a `let` or a `state`",
                                        target.name
                                    ),
                                    target.span,
                                    "unknown target",
                                )
                                .with_help(match hint {
                                    Some(h) => format!("did you mean `{h}`?"),
                                    None => format!(
                                        "outputs of {} laws: {}; declare a local with `let {} = …`",
                                        self.kind.name(),
                                        outs.join(", "),
                                        target.name
                                    ),
                                }),
                            );
                        }
                    }
                }
                Stmt::If {
                    branches,
                    otherwise,
                    ..
                } => {
                    let mut result: Option<BTreeSet<String>> = None;
                    for (cond, body) in branches {
                        let ct = self.expr(cond, assigned);
                        if !matches!(ct, Ty::Bool | Ty::Error) {
                            self.diags.push(Diagnostic::error(
                                "E0117",
                                format!(
                                    "a condition must be a comparison or truth value, not a {ct}"
                                ),
                                cond.span,
                                "",
                            ));
                        }
                        let mut a = assigned.clone();
                        self.scopes.push(BTreeMap::new());
                        self.block(body, &mut a, false, states);
                        self.scopes.pop();
                        result = Some(match result {
                            None => a,
                            Some(r) => r.intersection(&a).cloned().collect(),
                        });
                    }
                    let mut a = assigned.clone();
                    if let Some(o) = otherwise {
                        self.scopes.push(BTreeMap::new());
                        self.block(o, &mut a, false, states);
                        self.scopes.pop();
                    }
                    let r = match result {
                        None => a,
                        Some(r) => r.intersection(&a).cloned().collect(),
                    };
                    *assigned = r;
                }
            }
        }
    }

    fn declare(&mut self, name: &Ident, ty: Ty, role: Role) {
        if self.outputs.iter().any(|o| o.name == name.name) {
            self.diags.push(Diagnostic::error(
                "E0506",
                format!(
                    "`{}` is an output; set it with `{} = …`, without `let`",
                    name.name, name.name
                ),
                name.span,
                "",
            ));
            return;
        }
        if let Some(prev) = self.find(&name.name) {
            let d = match prev.role {
                Role::Input => Diagnostic::error(
                    "E0506",
                    format!("`{}` is an input of {} laws", name.name, self.kind.name()),
                    name.span,
                    "already defined",
                )
                .with_help("pick another name"),
                _ => Diagnostic::error(
                    "E0506",
                    format!("`{}` is already defined", name.name),
                    name.span,
                    "defined again",
                )
                .with_label(prev.span, "first defined here"),
            };
            self.diags.push(d);
            return;
        }
        if let Some(scope) = self.scopes.last_mut() {
            scope.insert(
                name.name.clone(),
                Local {
                    ty,
                    role,
                    span: name.span,
                },
            );
        }
    }

    fn err(&mut self, d: Diagnostic) -> Ty {
        self.diags.push(d);
        Ty::Error
    }

    fn expr(&mut self, e: &Expr, assigned: &BTreeSet<String>) -> Ty {
        let span = e.span;
        match &e.kind {
            ExprKind::Number { value, unit, .. } => match unit {
                None if *value == 0.0 => Ty::Zero,
                None => Ty::Scalar(Dim::NONE),
                Some(u) => match resolve(u) {
                    Ok((_, d)) => Ty::Scalar(d),
                    Err(d) => self.err(d),
                },
            },
            ExprKind::Tuple { items, unit, .. } => {
                if items.len() != 3 {
                    return self.err(Diagnostic::error(
                        "E0114",
                        format!("a vector has 3 components, not {}", items.len()),
                        span,
                        "",
                    ));
                }
                let mut dim: Option<Dim> = None;
                for it in items {
                    match self.expr(it, assigned) {
                        Ty::Scalar(d) => {
                            match dim {
                                None => dim = Some(d),
                                Some(d0) if d0 != d => {
                                    return self.err(Diagnostic::error("E0110", format!("vector components must share a dimension: {d0} and {d}"), it.span, format!("{d}")));
                                }
                                _ => {}
                            }
                        }
                        Ty::Zero | Ty::Error => {}
                        t => {
                            return self.err(Diagnostic::error(
                                "E0114",
                                format!("a vector component must be a scalar, not a {t}"),
                                it.span,
                                "",
                            ))
                        }
                    }
                }
                let ud = match unit.as_ref().map(resolve) {
                    Some(Ok((_, d))) => d,
                    Some(Err(d)) => return self.err(d),
                    None => Dim::NONE,
                };
                match dim.unwrap_or(Dim::NONE).mul(ud) {
                    Some(d) => Ty::Vec3(d),
                    None => self.err(Diagnostic::error(
                        "E0102",
                        "dimension exponent out of range",
                        span,
                        "",
                    )),
                }
            }
            ExprKind::Paren { inner, unit } => {
                let t = self.expr(inner, assigned);
                match unit.as_ref().map(resolve) {
                    None => t,
                    Some(Err(d)) => self.err(d),
                    Some(Ok((_, ud))) => match t {
                        Ty::Scalar(d) => d.mul(ud).map(Ty::Scalar).unwrap_or(Ty::Error),
                        Ty::Vec3(d) => d.mul(ud).map(Ty::Vec3).unwrap_or(Ty::Error),
                        Ty::Zero => Ty::Zero,
                        t => t,
                    },
                }
            }
            ExprKind::Str(_) => self.err(Diagnostic::error(
                "E0114",
                "strings cannot be used in laws",
                span,
                "",
            )),
            ExprKind::Var(id) => self.var(id, assigned),
            ExprKind::Unary { op, expr } => {
                let t = self.expr(expr, assigned);
                match (op, t) {
                    (UnOp::Neg, Ty::Scalar(_) | Ty::Vec3(_) | Ty::Zero | Ty::Error) => t,
                    (UnOp::Not, Ty::Bool | Ty::Error) => t,
                    (UnOp::Neg, t) => self.err(Diagnostic::error(
                        "E0117",
                        format!("cannot negate a {t}"),
                        span,
                        "",
                    )),
                    (UnOp::Not, t) => self.err(Diagnostic::error(
                        "E0117",
                        format!("`!` needs a truth value, not a {t}"),
                        span,
                        "",
                    )),
                }
            }
            ExprKind::Binary { op, lhs, rhs } => {
                let a = self.expr(lhs, assigned);
                let b = self.expr(rhs, assigned);
                self.binary(*op, a, lhs, b, rhs, span)
            }
            ExprKind::If {
                branches,
                otherwise,
            } => {
                let mut t: Option<(Ty, Span)> = None;
                for (c, v) in branches {
                    let ct = self.expr(c, assigned);
                    if !matches!(ct, Ty::Bool | Ty::Error) {
                        self.diags.push(Diagnostic::error(
                            "E0117",
                            format!("a condition must be a comparison or truth value, not a {ct}"),
                            c.span,
                            "",
                        ));
                    }
                    let vt = self.expr(v, assigned);
                    t = Some(self.unify_branch(t, vt, v.span));
                }
                let ot = self.expr(otherwise, assigned);
                self.unify_branch(t, ot, otherwise.span).0
            }
            ExprKind::Member { expr, member } => {
                let t = self.expr(expr, assigned);
                if !matches!(member.name.as_str(), "x" | "y" | "z") {
                    return self.err(
                        Diagnostic::error(
                            "E0114",
                            format!("unknown component `{}`", member.name),
                            member.span,
                            "",
                        )
                        .with_help("vector components are .x, .y and .z"),
                    );
                }
                match t {
                    Ty::Vec3(d) => Ty::Scalar(d),
                    Ty::Error | Ty::Zero => t,
                    t => self.err(Diagnostic::error(
                        "E0114",
                        format!("a {t} has no component `{}`", member.name),
                        span,
                        "",
                    )),
                }
            }
            ExprKind::Call { func, args } => {
                for a in args {
                    if let Some(n) = &a.name {
                        self.diags.push(Diagnostic::error(
                            "E0115",
                            format!("`{}` takes no named arguments", func.name),
                            n.span,
                            "",
                        ));
                    }
                }
                let tys: Vec<Ty> = args.iter().map(|a| self.expr(&a.value, assigned)).collect();
                let exprs: Vec<&Expr> = args.iter().map(|a| &a.value).collect();
                self.call(func, &tys, &exprs, span)
            }
        }
    }

    fn unify_branch(&mut self, prev: Option<(Ty, Span)>, t: Ty, span: Span) -> (Ty, Span) {
        match prev {
            None => (t, span),
            Some((p, ps)) => {
                if t.fits(p) {
                    (if p == Ty::Zero { t } else { p }, ps)
                } else if p.fits(t) {
                    (t, span)
                } else {
                    self.diags.push(
                        Diagnostic::error(
                            "E0110",
                            format!("the branches of this `if` differ: {p} and {t}"),
                            span,
                            format!("{t}"),
                        )
                        .with_label(ps, format!("{p}")),
                    );
                    (Ty::Error, span)
                }
            }
        }
    }

    fn var(&mut self, id: &Ident, assigned: &BTreeSet<String>) -> Ty {
        if let Some(l) = self.find(&id.name).cloned() {
            if l.role == Role::Input {
                self.reads.insert(id.name.clone());
            }
            return l.ty;
        }
        if let Some(o) = self.outputs.iter().find(|o| o.name == id.name) {
            if !assigned.contains(o.name) {
                self.diags.push(
                    Diagnostic::error(
                        "E0509",
                        format!("`{}` is read before it is set", id.name),
                        id.span,
                        "not set yet",
                    )
                    .with_help(format!("set `{} = …` earlier in the law", id.name)),
                );
                return Ty::Error;
            }
            return o.ty;
        }
        match id.name.as_str() {
            "pi" => return Ty::Scalar(Dim::NONE),
            "true" | "false" => return Ty::Bool,
            _ => {}
        }
        // A name that is an input of another kind deserves a precise message.
        let other: Vec<LawKind> = [LawKind::Contact, LawKind::Drag, LawKind::Lift]
            .into_iter()
            .filter(|k| *k != self.kind && inputs(*k).iter().any(|p| p.name == id.name))
            .collect();
        let visible = self.visible();
        let hint = did_you_mean(&id.name, visible.iter().map(|s| s.as_str()));
        let mut d = Diagnostic::error(
            "E0501",
            format!("unknown name `{}` in a {} law", id.name, self.kind.name()),
            id.span,
            "unknown",
        );
        d = if let Some(k) = other.first() {
            d.with_help(format!(
                "`{}` is an input of {} laws, not of {} laws",
                id.name,
                k.name(),
                self.kind.name()
            ))
        } else if let Some(h) = hint {
            d.with_help(format!("did you mean `{h}`?"))
        } else {
            let names: Vec<&str> = self.inputs.iter().map(|p| p.name).collect();
            d.with_help(format!(
                "inputs of {} laws: {}",
                self.kind.name(),
                names.join(", ")
            ))
        };
        self.err(d)
    }

    fn binary(&mut self, op: BinOp, a: Ty, le: &Expr, b: Ty, re: &Expr, span: Span) -> Ty {
        use Ty::*;
        if a == Error || b == Error {
            return match op {
                BinOp::Lt
                | BinOp::Le
                | BinOp::Gt
                | BinOp::Ge
                | BinOp::Eq
                | BinOp::Ne
                | BinOp::And
                | BinOp::Or => Bool,
                _ => Error,
            };
        }
        let verb = match op {
            BinOp::Add => "add",
            BinOp::Sub => "subtract",
            BinOp::Mul => "multiply",
            BinOp::Div => "divide",
            BinOp::Pow => "raise",
            _ => "compare",
        };
        match op {
            BinOp::Add | BinOp::Sub => match (a, b) {
                (Zero, t) | (t, Zero) => t,
                (Scalar(x), Scalar(y)) | (Vec3(x), Vec3(y)) if x == y => a,
                (Scalar(_), Scalar(_)) | (Vec3(_), Vec3(_)) => self.err(crate::eval::mismatch(
                    verb,
                    le.span,
                    &a.to_string(),
                    re.span,
                    &b.to_string(),
                )),
                _ => self.err(
                    Diagnostic::error("E0114", format!("cannot {verb} a {a} and a {b}"), span, "")
                        .with_label(le.span, format!("{a}"))
                        .with_label(re.span, format!("{b}")),
                ),
            },
            BinOp::Mul => match (a, b) {
                (Zero, Scalar(_) | Vec3(_) | Zero) | (Scalar(_) | Vec3(_), Zero) => Zero,
                (Scalar(x), Scalar(y)) => x.mul(y).map(Scalar).unwrap_or(Error),
                (Scalar(x), Vec3(y)) | (Vec3(x), Scalar(y)) => x.mul(y).map(Vec3).unwrap_or(Error),
                (Vec3(_), Vec3(_)) => self.err(
                    Diagnostic::error("E0114", "cannot multiply two vectors with `*`", span, "")
                        .with_help("use dot(a, b) or cross(a, b)"),
                ),
                _ => self.err(Diagnostic::error(
                    "E0114",
                    format!("cannot multiply a {a} and a {b}"),
                    span,
                    "",
                )),
            },
            BinOp::Div => match (a, b) {
                (Zero, Scalar(_)) => Zero,
                (Scalar(x), Scalar(y)) => x.div(y).map(Scalar).unwrap_or(Error),
                (Vec3(x), Scalar(y)) => x.div(y).map(Vec3).unwrap_or(Error),
                (_, Zero) => self.err(Diagnostic::error(
                    "E0119",
                    "division by the literal 0",
                    re.span,
                    "always zero",
                )),
                _ => self.err(Diagnostic::error(
                    "E0114",
                    format!("cannot divide a {a} by a {b}"),
                    span,
                    "",
                )),
            },
            BinOp::Pow => self.power(a, le, b, re),
            BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => match (a, b) {
                (Scalar(x), Scalar(y)) if x == y => Bool,
                (Zero, Scalar(_)) | (Scalar(_), Zero) | (Zero, Zero) => Bool,
                (Scalar(_), Scalar(_)) => {
                    self.diags.push(crate::eval::mismatch(
                        "compare",
                        le.span,
                        &a.to_string(),
                        re.span,
                        &b.to_string(),
                    ));
                    Bool
                }
                _ => {
                    self.diags.push(
                        Diagnostic::error(
                            "E0114",
                            format!("cannot compare a {a} and a {b}"),
                            span,
                            "",
                        )
                        .with_help("compare magnitudes: norm(v)"),
                    );
                    Bool
                }
            },
            BinOp::Eq | BinOp::Ne => {
                if !(a.fits(b) || b.fits(a)) || matches!(a, Vec3(_)) {
                    self.diags.push(Diagnostic::error(
                        "E0114",
                        format!("cannot compare a {a} and a {b}"),
                        span,
                        "",
                    ));
                }
                Bool
            }
            BinOp::And | BinOp::Or => {
                if a != Bool || b != Bool {
                    self.diags.push(Diagnostic::error(
                        "E0117",
                        format!("`{}` needs truth values, not a {a} and a {b}", op.symbol()),
                        span,
                        "",
                    ));
                }
                Bool
            }
        }
    }

    fn power(&mut self, a: Ty, le: &Expr, b: Ty, re: &Expr) -> Ty {
        let base = match a {
            Ty::Scalar(d) => d,
            Ty::Zero => return Ty::Zero,
            Ty::Error => return Ty::Error,
            t => {
                return self.err(
                    Diagnostic::error(
                        "E0114",
                        format!("cannot raise a {t} to a power"),
                        le.span,
                        "",
                    )
                    .with_help("use norm(v) for the magnitude"),
                )
            }
        };
        match b {
            Ty::Scalar(d) if d.is_none() => {}
            Ty::Zero | Ty::Error => {}
            t => {
                return self.err(Diagnostic::error(
                    "E0112",
                    format!("an exponent must be dimensionless, not a {t}"),
                    re.span,
                    format!("{t}"),
                ))
            }
        }
        if base.is_none() {
            return Ty::Scalar(Dim::NONE);
        }
        // A quantity with a dimension needs a constant exponent: its result's dimension
        // must be known when the law is compiled.
        let constant = match eval(re, &NoEnv) {
            Ok(CVal::Num(x, d)) if d.is_none() => Some(x),
            _ => None,
        };
        match constant {
            Some(x) => match Ratio::from_f64(x).and_then(|r| base.powr(r)) {
                Some(d) => Ty::Scalar(d),
                None => self.err(Diagnostic::error("E0113", format!("cannot raise a {base} to the power {x}"), re.span, "not a simple fraction")),
            },
            None => self.err(
                Diagnostic::error("E0113", format!("a {base} can only be raised to a constant power"), re.span, "not a constant")
                    .with_label(le.span, format!("{base}"))
                    .with_help("make the base dimensionless (divide it by a reference value) or use a constant exponent"),
            ),
        }
    }

    fn call(&mut self, func: &Ident, tys: &[Ty], exprs: &[&Expr], span: Span) -> Ty {
        use Ty::*;
        let name = func.name.as_str();
        if tys.contains(&Error) {
            return Error;
        }
        let arity = |s: &mut Self, n: usize| -> bool {
            if tys.len() != n {
                s.diags.push(Diagnostic::error(
                    "E0115",
                    format!(
                        "`{name}` takes {n} argument{}, not {}",
                        if n == 1 { "" } else { "s" },
                        tys.len()
                    ),
                    span,
                    "",
                ));
                false
            } else {
                true
            }
        };
        let scalar_dim = |t: Ty| -> Option<Dim> {
            match t {
                Scalar(d) => Some(d),
                Zero => Some(Dim::NONE),
                _ => None,
            }
        };
        match name {
            "sqrt" | "cbrt" => {
                if !arity(self, 1) {
                    return Error;
                }
                let k = if name == "sqrt" { 2 } else { 3 };
                match tys[0] {
                    Scalar(d) => d
                        .powr(Ratio::new(1, k).unwrap_or(Ratio::ONE))
                        .map(Scalar)
                        .unwrap_or(Error),
                    Zero => Zero,
                    t => self.err(Diagnostic::error(
                        "E0114",
                        format!("`{name}` needs a scalar, not a {t}"),
                        exprs[0].span,
                        "",
                    )),
                }
            }
            "exp" | "ln" | "log10" | "sin" | "cos" | "tan" | "tanh" | "erf" => {
                if !arity(self, 1) {
                    return Error;
                }
                match scalar_dim(tys[0]) {
                    Some(d) if d.is_none() => Scalar(Dim::NONE),
                    Some(d) => self.err(
                        Diagnostic::error(
                            "E0112",
                            format!("`{name}` needs a dimensionless argument, not a {d}"),
                            exprs[0].span,
                            format!("{d}"),
                        )
                        .with_help(
                            "divide by a reference value to make the argument dimensionless",
                        ),
                    ),
                    None => self.err(Diagnostic::error(
                        "E0114",
                        format!("`{name}` needs a scalar, not a {}", tys[0]),
                        exprs[0].span,
                        "",
                    )),
                }
            }
            "abs" | "sign" => {
                if !arity(self, 1) {
                    return Error;
                }
                match tys[0] {
                    Scalar(d) => Scalar(if name == "sign" { Dim::NONE } else { d }),
                    Zero => Zero,
                    t => self.err(
                        Diagnostic::error(
                            "E0114",
                            format!("`{name}` needs a scalar, not a {t}"),
                            exprs[0].span,
                            "",
                        )
                        .with_help("use norm(v) for the length of a vector"),
                    ),
                }
            }
            "min" | "max" | "clamp" => {
                if name == "clamp" && !arity(self, 3) {
                    return Error;
                }
                if tys.len() < 2 {
                    return self.err(Diagnostic::error(
                        "E0115",
                        format!("`{name}` needs at least two arguments"),
                        span,
                        "",
                    ));
                }
                let mut d: Option<(Dim, Span)> = None;
                for (t, e) in tys.iter().zip(exprs) {
                    match t {
                        Scalar(x) => match d {
                            None => d = Some((*x, e.span)),
                            Some((d0, s0)) if d0 != *x => {
                                return self.err(crate::eval::mismatch(
                                    &format!("take the `{name}` of"),
                                    s0,
                                    &d0.to_string(),
                                    e.span,
                                    &x.to_string(),
                                ));
                            }
                            _ => {}
                        },
                        Zero => {}
                        t => {
                            return self.err(Diagnostic::error(
                                "E0114",
                                format!("`{name}` needs scalars, not a {t}"),
                                e.span,
                                "",
                            ))
                        }
                    }
                }
                d.map(|(d, _)| Scalar(d)).unwrap_or(Zero)
            }
            "pow" => {
                if !arity(self, 2) {
                    return Error;
                }
                self.power(tys[0], exprs[0], tys[1], exprs[1])
            }
            "atan2" => {
                if !arity(self, 2) {
                    return Error;
                }
                match (scalar_dim(tys[0]), scalar_dim(tys[1])) {
                    (Some(a), Some(b)) if a == b || tys[0] == Zero || tys[1] == Zero => {
                        Scalar(Dim::NONE)
                    }
                    (Some(a), Some(b)) => self.err(crate::eval::mismatch(
                        "take `atan2` of",
                        exprs[0].span,
                        &a.to_string(),
                        exprs[1].span,
                        &b.to_string(),
                    )),
                    _ => self.err(Diagnostic::error(
                        "E0114",
                        "`atan2` needs two scalars",
                        span,
                        "",
                    )),
                }
            }
            "dot" | "cross" => {
                if !arity(self, 2) {
                    return Error;
                }
                match (tys[0], tys[1]) {
                    (Vec3(a), Vec3(b)) => match a.mul(b) {
                        Some(d) if name == "dot" => Scalar(d),
                        Some(d) => Vec3(d),
                        None => Error,
                    },
                    (Zero, _) | (_, Zero) => Zero,
                    (a, b) => self.err(Diagnostic::error(
                        "E0114",
                        format!("`{name}` needs two vectors, not a {a} and a {b}"),
                        span,
                        "",
                    )),
                }
            }
            "norm" => {
                if !arity(self, 1) {
                    return Error;
                }
                match tys[0] {
                    Vec3(d) => Scalar(d),
                    Zero => Zero,
                    t => self.err(
                        Diagnostic::error(
                            "E0114",
                            format!("`norm` needs a vector, not a {t}"),
                            exprs[0].span,
                            "",
                        )
                        .with_help("use abs(x) for a scalar"),
                    ),
                }
            }
            "unit" => {
                if !arity(self, 1) {
                    return Error;
                }
                match tys[0] {
                    Vec3(_) | Zero => Vec3(Dim::NONE),
                    t => self.err(Diagnostic::error(
                        "E0114",
                        format!("`unit` needs a vector, not a {t}"),
                        exprs[0].span,
                        "",
                    )),
                }
            }
            "tangent_part" => {
                if !arity(self, 2) {
                    return Error;
                }
                match (tys[0], tys[1]) {
                    (Vec3(d), Vec3(n)) if n.is_none() => Vec3(d),
                    (Zero, Vec3(_)) => Zero,
                    (Vec3(_), Vec3(n)) => self.err(Diagnostic::error("E0112", format!("the direction of `tangent_part` must be a dimensionless unit vector, not a vector of {n}"), exprs[1].span, "")),
                    (a, b) => self.err(Diagnostic::error("E0114", format!("`tangent_part(v, n)` needs two vectors, not a {a} and a {b}"), span, "")),
                }
            }
            _ => {
                let hint = did_you_mean(name, BUILTINS.iter().copied());
                self.err(
                    Diagnostic::error(
                        "E0116",
                        format!("unknown function `{name}`"),
                        func.span,
                        "not a built-in",
                    )
                    .with_help(match hint {
                        Some(h) => format!("did you mean `{h}`?"),
                        None => format!("built-in functions: {}", BUILTINS.join(", ")),
                    }),
                )
            }
        }
    }
}

/// Built-in functions available in laws.
pub const BUILTINS: &[&str] = &[
    "sqrt",
    "cbrt",
    "exp",
    "ln",
    "log10",
    "pow",
    "min",
    "max",
    "abs",
    "sign",
    "clamp",
    "dot",
    "cross",
    "norm",
    "unit",
    "tangent_part",
    "sin",
    "cos",
    "tan",
    "tanh",
    "erf",
    "atan2",
];

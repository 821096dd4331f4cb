//! The case checker: names, references, fields, units and physical ranges of a whole case,
//! and its lowering to the runtime's [`Scene`].
//!
//! All diagnostics are collected (not just the first). A case with errors produces no scene.

use crate::eval::{eval, CVal, Env};
use crate::fields::{check_range, fmt_num, to_int, to_tuple, wrong_dim, Bound, Fields};
use crate::laws::{check_law, CheckedLaw, LawKind, PAIR_PARAMS};
use crate::stdlib;
use crate::units::{did_you_mean, Dim};
use dem_grammar::ast::*;
use dem_grammar::Diagnostic;
use dem_runtime::scene::*;
use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// Most particles a case may ask for: beyond this no machine dem runs on could hold them.
pub const MAX_PARTICLES: u64 = 1_000_000_000;
/// Most fluid cells a case may ask for.
pub const MAX_CELLS: u64 = 1_000_000_000;
/// Most spheres in one clump.
pub const MAX_CLUMP_SPHERES: usize = 10_000;
/// Random sequential addition of equal spheres jams at a volume fraction of 0.384
/// (Torquato, Uche & Stillinger 2006); random placement beyond it cannot succeed.
pub const RSA_JAMMING: f64 = 0.384;

/// W0102 above this fill of a random placement's room: about what `run`'s random sequential
/// addition (200 attempts a particle, and 10 000 more) reaches in a large region (33.9 % of
/// a cube of 80 radii, docs/performance.md).
pub const RSA_REACHED: f64 = 0.33;

const DENSITY: Dim = Dim::of(1, -3, 0, 0);
const PRESSURE: Dim = Dim::of(1, -1, -2, 0);
const LENGTH: Dim = Dim::of(0, 1, 0, 0);
const TIME: Dim = Dim::of(0, 0, 1, 0);
const VELOCITY: Dim = Dim::of(0, 1, -1, 0);
const ACCEL: Dim = Dim::of(0, 1, -2, 0);
const FREQ: Dim = Dim::of(0, 0, -1, 0);
const VISCOSITY: Dim = Dim::of(1, -1, -1, 0);
const ONE: Dim = Dim::NONE;

/// Options of a check.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// `--set NAME=VALUE` overrides of parameters, as written.
    pub overrides: Vec<(String, String)>,
    /// Folder against which file names in the case are resolved (the case's folder).
    pub base_dir: Option<PathBuf>,
}

/// What a check produced.
#[derive(Debug, Clone, Default)]
pub struct Checked {
    /// The scene, when there are no errors.
    pub scene: Option<Scene>,
    /// The laws the scene uses (by name), checked.
    pub laws: Vec<CheckedLaw>,
    /// Errors and warnings about the case file, in source order.
    pub diagnostics: Vec<Diagnostic>,
    /// Errors about `--set` overrides: the override text and the diagnostic (spans into it).
    pub override_diagnostics: Vec<(String, Diagnostic)>,
    /// The names of the case's studies (checked; `dem run` does not execute them).
    pub studies: Vec<String>,
}

impl Checked {
    /// Whether anything is an error.
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(|d| d.is_error()) || !self.override_diagnostics.is_empty()
    }
}

/// Declaration keywords, for "did you mean".
pub const KEYWORDS: &[&str] = &[
    "case",
    "param",
    "gravity",
    "material",
    "pair",
    "shape",
    "domain",
    "wall",
    "particles",
    "fluid",
    "coupling",
    "law",
    "schedule",
    "study",
];

/// Summary figures a study can measure.
pub const MEASURES: &[&str] = &[
    "kinetic_energy_final_j",
    "contacts_final",
    "max_overlap_ratio",
    "particle_steps_per_s",
    "wall_time_s",
    "simulated_time_s",
    "steps",
    "max_height_final_m",
    "packing_fraction",
    "restitution_measured",
];

struct Param<'a> {
    name: &'a Ident,
    expr: Option<&'a Expr>,
    value: RefCell<Option<Result<CVal, ()>>>,
    busy: RefCell<bool>,
    override_: Option<(String, Expr)>,
}

struct ParamEnv<'a> {
    params: HashMap<&'a str, Param<'a>>,
    diags: RefCell<Vec<Diagnostic>>,
    override_diags: RefCell<Vec<(String, Diagnostic)>>,
    extra: RefCell<HashMap<String, CVal>>,
    /// How many parameter evaluations are in progress (each is a level of recursion).
    depth: std::cell::Cell<usize>,
    /// Whether the depth limit was already reported.
    too_deep: std::cell::Cell<bool>,
}

/// Longest chain of parameters referring to parameters (`p1 = p0 + 1`, `p2 = p1 + 1`, …) that
/// is evaluated; each link is a level of recursion, and a case file could hold 10^5 of them.
pub const MAX_PARAM_DEPTH: usize = 16;

/// The kinds of unit E0120 refuses where they would be off by 2π.
#[derive(Debug, Clone, Copy)]
enum Refused {
    /// `Hz` in an angular speed.
    HertzForTurns,
    /// `rpm`, `rad` or `deg` in a rate of particles.
    TurnsForCounts,
}

impl Env for ParamEnv<'_> {
    fn param_expr(&self, name: &str) -> Option<(&Expr, bool)> {
        let p = self.params.get(name)?;
        match &p.override_ {
            Some((_, e)) => Some((e, true)),
            None => p.expr.map(|e| (e, false)),
        }
    }

    fn lookup(&self, id: &Ident) -> Option<Result<CVal, Diagnostic>> {
        if let Some(v) = self.extra.borrow().get(&id.name) {
            return Some(Ok(v.clone()));
        }
        let p = self.params.get(id.name.as_str())?;
        if let Some(v) = p.value.borrow().as_ref() {
            return Some(v.clone().map_err(|_| silent(id.span)));
        }
        if *p.busy.borrow() {
            return Some(Err(Diagnostic::error(
                "E0210",
                format!("parameter `{}` depends on itself", id.name),
                id.span,
                "used here",
            )
            .with_label(p.name.span, "declared here")));
        }
        if self.depth.get() >= MAX_PARAM_DEPTH {
            if self.too_deep.replace(true) {
                return Some(Err(silent(id.span)));
            }
            return Some(Err(Diagnostic::error("E0004", format!("parameters refer to parameters too deeply (more than {MAX_PARAM_DEPTH} levels)"), id.span, "too deep")
                .with_help("give some parameters their values directly instead of through a long chain of parameters")));
        }
        self.depth.set(self.depth.get() + 1);
        *p.busy.borrow_mut() = true;
        let result = match &p.override_ {
            Some((text, e)) => {
                let r = eval(e, self);
                // The override must have the declared value's dimension.
                let declared = p.expr.map(|d| eval(d, self));
                match (r, declared) {
                    (Ok(v), Some(Ok(dv))) => {
                        if same_kind(&v, &dv) {
                            Ok(v)
                        } else {
                            self.override_diags.borrow_mut().push((
                                text.clone(),
                                Diagnostic::error(
                                    "E0702",
                                    format!(
                                        "`--set {}` gives {}, but the parameter is {}",
                                        id.name,
                                        v.describe(),
                                        dv.describe()
                                    ),
                                    e.span,
                                    v.describe(),
                                )
                                .with_help("give the override the same unit as the declaration"),
                            ));
                            Err(())
                        }
                    }
                    (Ok(v), _) => Ok(v),
                    (Err(d), _) => {
                        self.override_diags.borrow_mut().push((text.clone(), d));
                        Err(())
                    }
                }
            }
            None => match p.expr.map(|e| eval(e, self)) {
                Some(Ok(v)) => Ok(v),
                Some(Err(d)) => {
                    if !d.message.is_empty() {
                        self.diags.borrow_mut().push(d);
                    }
                    Err(())
                }
                None => Err(()),
            },
        };
        *p.busy.borrow_mut() = false;
        self.depth.set(self.depth.get() - 1);
        *p.value.borrow_mut() = Some(result.clone());
        Some(result.map_err(|_| silent(id.span)))
    }
    fn names(&self) -> Vec<String> {
        self.params.keys().map(|s| s.to_string()).collect()
    }
}

/// An error already reported elsewhere (an empty message is never shown).
fn silent(span: Span) -> Diagnostic {
    Diagnostic::error("E0000", "", span, "")
}

fn same_kind(a: &CVal, b: &CVal) -> bool {
    match (a, b) {
        // An unadorned 0 fits any dimension (language.md, "Values"), here as in a field.
        (CVal::Num(v, x), CVal::Num(..)) if *v == 0.0 && x.is_none() => true,
        (CVal::Tuple(t, x), CVal::Tuple(u, _))
            if x.is_none() && t.len() == u.len() && t.iter().all(|v| *v == 0.0) =>
        {
            true
        }
        (CVal::Num(_, x), CVal::Num(_, y)) => x == y,
        (CVal::Tuple(t, x), CVal::Tuple(u, y)) => x == y && t.len() == u.len(),
        (CVal::Str(_), CVal::Str(_))
        | (CVal::Bool(_), CVal::Bool(_))
        | (CVal::Name(_), CVal::Name(_)) => true,
        _ => false,
    }
}

struct Named<'a, T> {
    name: &'a Ident,
    item: T,
}

/// Checks a parsed case and lowers it to a scene.
pub fn check(file: &File, opts: &Options) -> Checked {
    let mut c = Ctx {
        diags: vec![],
        base: opts.base_dir.clone(),
        output_files: vec![],
        study_value: None,
    };
    let mut checked = c.run(file, opts);
    if checked.scene.is_some() {
        check_study_values(file, opts, &mut checked);
    }
    checked
}

/// Checks the case once more for each value a study gives a parameter, as `--set` would,
/// so that a value the case cannot take (a restitution of 1.5) is an error where the study
/// writes it, not a failure when the study runs.
fn check_study_values(file: &File, opts: &Options, checked: &mut Checked) {
    for item in &file.items {
        let Item::Decl(d) = item else { continue };
        let (Some(study), Some(body)) = (&d.name, &d.body) else {
            continue;
        };
        if d.keyword.name != "study" {
            continue;
        }
        for vary in body.blocks().filter(|b| b.kind.name == "vary") {
            for fl in vary.body.fields() {
                let Value::List(items, _) = &fl.value else {
                    continue;
                };
                for it in items {
                    let Value::Expr(e) = it else { continue };
                    let mut c = Ctx {
                        diags: vec![],
                        base: opts.base_dir.clone(),
                        output_files: vec![],
                        study_value: Some((fl.key.name.clone(), e.clone())),
                    };
                    let r = c.run(file, opts);
                    let Some(inner) = r.diagnostics.iter().find(|d| d.is_error()) else {
                        continue;
                    };
                    checked.diagnostics.push(
                        Diagnostic::error(
                            inner.code,
                            format!(
                                "study `{}` sets `{}` = {}: {}",
                                study.name,
                                fl.key.name,
                                dem_grammar::fmt::expr_str(e),
                                inner.message
                            ),
                            e.span,
                            "this value",
                        )
                        .with_label(inner.span(), "where the case cannot take it"),
                    );
                    checked.scene = None;
                }
            }
        }
    }
}

struct Ctx {
    diags: Vec<Diagnostic>,
    base: Option<PathBuf>,
    /// The files the schedule's outputs write so far (normalised paths under the output
    /// folder) and where each was asked for: two outputs must not write one file.
    output_files: Vec<(String, Span)>,
    /// A study's value for one parameter, checked as an override (`check_study_values`).
    study_value: Option<(String, Expr)>,
}

fn decl_span(d: &Decl) -> Span {
    match &d.name {
        Some(n) => d.keyword.span.to(n.span),
        None => d.keyword.span,
    }
}

impl Ctx {
    fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    /// Notes that an output asked for at `span` writes `file` (relative to the output
    /// folder): E0606 if another output writes it too, or if it is the run's summary.
    fn claim_output(&mut self, file: &str, span: Span) {
        let norm = file
            .split('/')
            .filter(|part| !part.is_empty() && *part != ".")
            .collect::<Vec<_>>()
            .join("/");
        if norm == "summary.json" {
            self.err(
                Diagnostic::error(
                    "E0606",
                    "`summary.json` is the run's summary: an output cannot write it",
                    span,
                    "the run writes this file",
                )
                .with_help("choose another name"),
            );
            return;
        }
        if let Some(&(_, first)) = self.output_files.iter().find(|(f, _)| *f == norm) {
            self.err(
                Diagnostic::error(
                    "E0606",
                    format!("two outputs write `{norm}`"),
                    span,
                    "second",
                )
                .with_label(first, "first")
                .with_help("one of them would overwrite the other: give each its own path, or list all the quantities in one `record`"),
            );
            return;
        }
        self.output_files.push((norm, span));
    }

    fn unknown_ref(&mut self, what: &str, id: &Ident, known: &[String], decl: &str) {
        let hint = did_you_mean(&id.name, known.iter().map(|s| s.as_str()));
        let help = match hint {
            Some(h) => format!("did you mean `{h}`?"),
            None if known.is_empty() => format!("declare it: `{decl}`"),
            None => format!("known {what}s: {}", known.join(", ")),
        };
        self.err(
            Diagnostic::error(
                "E0203",
                format!("unknown {what} `{}`", id.name),
                id.span,
                format!("no {what} of this name"),
            )
            .with_help(help),
        );
    }

    fn resolve_path(&self, p: &str) -> PathBuf {
        let path = Path::new(p);
        match &self.base {
            Some(b) if path.is_relative() => b.join(path),
            _ => path.to_path_buf(),
        }
    }

    /// E0311 for a lattice or a particle file that puts a particle on the wrong side of a
    /// plane or cylinder wall (behind a plane's normal, outside a drum, inside a pillar),
    /// found with the engine's own lattice, file reader and test (`placement::lattice`,
    /// `placement::read_particle_file`, `WallState::behind`), so that `check` refuses what
    /// `run` would. Walls removed at t = 0 do not count.
    fn placed_behind_walls(
        &mut self,
        g: &Named<&Decl>,
        placement: &Placement,
        decls: &[Named<&Decl>],
        walls: &[Wall],
    ) {
        let what = match placement {
            Placement::Lattice { .. } => "the lattice",
            Placement::File { .. } => "the particle file",
            _ => return,
        };
        let states: Vec<(usize, dem_runtime::walls::WallState)> = walls
            .iter()
            .enumerate()
            .filter(|(_, w)| !matches!(w.kind, WallKind::Mesh { .. }))
            .filter(|(_, w)| w.remove_at.is_none_or(|t| t > 0.0))
            .filter_map(|(i, w)| {
                dem_runtime::walls::WallState::from_scene(w, Path::new(""))
                    .ok()
                    .map(|s| (i, s))
            })
            .collect();
        if states.is_empty() {
            return;
        }
        let centres: Vec<dem_runtime::math::Vec3> = match placement {
            // The engine's lattice is a list of centres: above a million, left to `run`
            // rather than have `check` hold it (24 bytes a centre).
            Placement::Lattice {
                region,
                spacing,
                margin,
                count,
            } if *count <= 1_000_000 => {
                dem_runtime::placement::lattice(&g.name.name, region, *spacing, *margin, *count)
                    .unwrap_or_default()
            }
            // Read (and its errors told) by `placement` already.
            Placement::File { path } => dem_runtime::placement::read_particle_file(Path::new(path))
                .map(|v| v.into_iter().map(|p| p.pos).collect())
                .unwrap_or_default(),
            _ => return,
        };
        for x in &centres {
            if let Some((i, _)) = states.iter().find(|(_, s)| s.behind(*x)) {
                let name = &walls[*i].name;
                let mut d = Diagnostic::error(
                    "E0311",
                    format!(
                        "{what} of group `{}` puts a particle on the wrong side of wall `{name}`, at ({}, {}, {}) m",
                        g.name.name,
                        fmt_num(x.x),
                        fmt_num(x.y),
                        fmt_num(x.z)
                    ),
                    g.name.span,
                    "starts behind a wall",
                )
                .with_help("a plane wall keeps particles on the side its normal points to, a cylinder inside (`inside = true`, the default) or outside as declared: move the region, or turn the wall's normal");
                if let Some(w) = decls.get(*i) {
                    d = d.with_label(w.name.span, "this wall");
                }
                self.err(d);
                return;
            }
        }
    }

    /// E0310 for a mesh wall none of whose triangles meets the domain once scaled: most often an
    /// STL in millimetres without `scale = 0.001` (as E0305 is for a particle file). A file
    /// that cannot be read is left to `run`, which names the line.
    fn mesh_in_domain(&mut self, w: &Named<&Decl>, path: &Path, scale: f64, dom: &Domain) {
        let Some(tris) = std::fs::read(path)
            .ok()
            .and_then(|b| dem_runtime::mesh::parse_stl(&b, path).ok())
        else {
            return;
        };
        if tris.is_empty() || (0..3).any(|i| dom.max[i] <= dom.min[i]) {
            return;
        }
        let bounds = |k: f64| {
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for v in tris.iter().flatten() {
                for i in 0..3 {
                    lo[i] = lo[i].min(v[i] * k);
                    hi[i] = hi[i].max(v[i] * k);
                }
            }
            (lo, hi)
        };
        // Exact: a triangle of the scaled mesh meets the domain's box.
        let within = |k: f64| {
            let (lo, hi) = (
                dem_runtime::math::Vec3::from_array(dom.min),
                dem_runtime::math::Vec3::from_array(dom.max),
            );
            tris.iter().any(|t| {
                let p = |x: [f64; 3]| dem_runtime::math::Vec3::new(x[0] * k, x[1] * k, x[2] * k);
                dem_runtime::mesh::triangle_meets_box([p(t[0]), p(t[1]), p(t[2])], lo, hi)
            })
        };
        let (lo, hi) = bounds(scale);
        if within(scale) {
            return;
        }
        let v = |a: [f64; 3]| {
            format!(
                "({}, {}, {}) m",
                fmt_num(a[0]),
                fmt_num(a[1]),
                fmt_num(a[2])
            )
        };
        let help = if within(scale * 1e-3) {
            format!(
                "the file's coordinates look like millimetres: give the wall `scale = {}`",
                fmt_num(scale * 1e-3)
            )
        } else {
            "check the file's units and the wall's `scale` (the file's coordinates times `scale` are metres)".to_string()
        };
        self.err(
            Diagnostic::error(
                "E0310",
                format!(
                    "mesh wall `{}` does not reach into the domain: its triangles span {} to {}, the domain {} to {}",
                    w.name.name,
                    v(lo),
                    v(hi),
                    v(dom.min),
                    v(dom.max)
                ),
                w.name.span,
                "outside the domain",
            )
            .with_help(help),
        );
    }

    fn file_exists(&mut self, p: &str, span: Span, what: &str) {
        let full = self.resolve_path(p);
        if !full.is_file() {
            self.err(
                Diagnostic::error(
                    "E0304",
                    format!("{what} `{p}` not found"),
                    span,
                    "no such file",
                )
                .with_help(format!(
                    "looked for {}; paths are relative to the case file's folder",
                    full.display()
                )),
            );
        }
    }

    fn run(&mut self, file: &File, opts: &Options) -> Checked {
        // ---- collect declarations by keyword
        let mut case_name: Option<&Ident> = None;
        let mut params: Vec<&Decl> = vec![];
        let mut gravity: Option<&Decl> = None;
        let mut materials: Vec<Named<&Decl>> = vec![];
        let mut pairs: Vec<&Decl> = vec![];
        let mut shapes: Vec<Named<&Decl>> = vec![];
        let mut domain: Option<&Decl> = None;
        let mut walls: Vec<Named<&Decl>> = vec![];
        let mut groups: Vec<Named<&Decl>> = vec![];
        let mut fluids: Vec<Named<&Decl>> = vec![];
        let mut coupling: Option<&Decl> = None;
        let mut studies: Vec<Named<&Decl>> = vec![];
        let mut user_laws: Vec<&Law> = vec![];
        let mut schedule: Option<&dem_grammar::ast::Schedule> = None;
        let mut seen: HashMap<(&str, &str), Span> = HashMap::new();
        let mut singles: HashMap<&str, Span> = HashMap::new();

        for item in &file.items {
            match item {
                Item::Law(l) => {
                    if let Some(prev) = seen.insert(("law", &l.name.name), l.name.span) {
                        self.err(
                            Diagnostic::error(
                                "E0202",
                                format!("law `{}` is declared twice", l.name.name),
                                l.name.span,
                                "second declaration",
                            )
                            .with_label(prev, "first declaration"),
                        );
                    } else {
                        user_laws.push(l);
                    }
                }
                Item::Schedule(s) => {
                    if schedule.is_some() {
                        self.err(Diagnostic::error(
                            "E0209",
                            "a case has one `schedule`",
                            s.span,
                            "second schedule",
                        ));
                    } else {
                        schedule = Some(s);
                    }
                }
                Item::Decl(d) => {
                    let kw = d.keyword.name.as_str();
                    let needs_name = matches!(
                        kw,
                        "case"
                            | "param"
                            | "material"
                            | "pair"
                            | "shape"
                            | "wall"
                            | "particles"
                            | "fluid"
                            | "study"
                            | "domain"
                            | "coupling"
                    );
                    if !KEYWORDS.contains(&kw) {
                        let hint = did_you_mean(kw, KEYWORDS.iter().copied());
                        self.err(
                            Diagnostic::error(
                                "E0201",
                                format!("unknown declaration `{kw}`"),
                                d.keyword.span,
                                "not a declaration",
                            )
                            .with_help(match hint {
                                Some(h) => format!("did you mean `{h}`?"),
                                None => format!("declarations: {}", KEYWORDS.join(", ")),
                            }),
                        );
                        continue;
                    }
                    if needs_name && d.name.is_none() {
                        let ex = match kw {
                            "domain" => "domain box { … }",
                            "coupling" => "coupling unresolved { … }",
                            "pair" => "pair glass ~ steel { … }",
                            _ => "NAME",
                        };
                        self.err(
                            Diagnostic::error(
                                "E0205",
                                format!("`{kw}` needs a name"),
                                d.keyword.span,
                                "no name",
                            )
                            .with_help(format!("write `{ex}`")),
                        );
                        continue;
                    }
                    // Shape of the declaration: which of `= value`, `~ partner` and `{ body }` it takes.
                    let (want_value, want_body, want_partner) = match kw {
                        "case" => (false, false, false),
                        "param" | "gravity" | "shape" | "wall" => (true, false, false),
                        "pair" => (false, true, true),
                        _ => (false, true, false),
                    };
                    if want_value && d.value.is_none() {
                        let ex = match kw {
                            "param" => "param NAME = 1 mm",
                            "gravity" => "gravity = (0, 0, -9.81) m/s^2",
                            "shape" => "shape NAME = sphere { radius = 1 mm }",
                            _ => "wall NAME = plane { point = (0, 0, 0) m, normal = (0, 0, 1), material = steel }",
                        };
                        self.err(
                            Diagnostic::error(
                                "E0205",
                                format!("`{kw}` needs `= …`"),
                                decl_span(d),
                                "no value",
                            )
                            .with_help(format!("write `{ex}`")),
                        );
                        continue;
                    }
                    if !want_value {
                        if let Some(v) = &d.value {
                            self.err(Diagnostic::error(
                                "E0207",
                                format!("`{kw}` takes no `= …`"),
                                v.span(),
                                "unexpected value",
                            ));
                        }
                    }
                    if want_body && d.body.is_none() {
                        self.err(Diagnostic::error(
                            "E0205",
                            format!("`{kw}` needs a body `{{ … }}`"),
                            decl_span(d),
                            "no body",
                        ));
                        continue;
                    }
                    if !want_body {
                        if let Some(b) = &d.body {
                            self.err(Diagnostic::error(
                                "E0207",
                                format!("`{kw}` takes no body here"),
                                b.span,
                                "unexpected body",
                            ));
                        }
                    }
                    if want_partner != d.partner.is_some() {
                        let span = d.partner.as_ref().map(|p| p.span).unwrap_or(decl_span(d));
                        if want_partner {
                            self.err(
                                Diagnostic::error(
                                    "E0205",
                                    "`pair` names two materials",
                                    span,
                                    "second material missing",
                                )
                                .with_help("write `pair glass ~ steel { … }`"),
                            );
                        } else {
                            self.err(Diagnostic::error(
                                "E0207",
                                format!("`~` is only for `pair`, not `{kw}`"),
                                span,
                                "",
                            ));
                        }
                        continue;
                    }
                    if !needs_name && kw != "gravity" {
                        // (no unnamed declarations other than gravity)
                    }
                    if kw == "gravity" {
                        if let Some(n) = &d.name {
                            self.err(
                                Diagnostic::error("E0207", "`gravity` takes no name", n.span, "")
                                    .with_help("write `gravity = (0, 0, -9.81) m/s^2`"),
                            );
                        }
                    }
                    // Names are unique within their kind; the singleton declarations are unique.
                    if matches!(kw, "case" | "gravity" | "domain" | "coupling") {
                        if let Some(prev) = singles.insert(kw, d.keyword.span) {
                            self.err(
                                Diagnostic::error(
                                    "E0209",
                                    format!("a case has one `{kw}`"),
                                    decl_span(d),
                                    "second one",
                                )
                                .with_label(prev, "first one"),
                            );
                            continue;
                        }
                    } else if let Some(n) = &d.name {
                        let ns = if kw == "pair" { "pair" } else { kw };
                        if kw != "pair" {
                            if let Some(prev) = seen.insert((ns, &n.name), n.span) {
                                self.err(
                                    Diagnostic::error(
                                        "E0202",
                                        format!("{kw} `{}` is declared twice", n.name),
                                        n.span,
                                        "second declaration",
                                    )
                                    .with_label(prev, "first declaration"),
                                );
                                continue;
                            }
                        }
                    }
                    let name = d.name.as_ref();
                    match (kw, name) {
                        ("case", Some(n)) => case_name = Some(n),
                        ("param", _) => params.push(d),
                        ("gravity", _) => gravity = Some(d),
                        ("material", Some(n)) => materials.push(Named { name: n, item: d }),
                        ("pair", _) => pairs.push(d),
                        ("shape", Some(n)) => shapes.push(Named { name: n, item: d }),
                        ("domain", _) => domain = Some(d),
                        ("wall", Some(n)) => walls.push(Named { name: n, item: d }),
                        ("particles", Some(n)) => groups.push(Named { name: n, item: d }),
                        ("fluid", Some(n)) => fluids.push(Named { name: n, item: d }),
                        ("coupling", _) => coupling = Some(d),
                        ("study", Some(n)) => studies.push(Named { name: n, item: d }),
                        _ => {}
                    }
                }
            }
        }

        // ---- parameters, with overrides
        let mut penv = ParamEnv {
            params: HashMap::new(),
            diags: RefCell::new(vec![]),
            override_diags: RefCell::new(vec![]),
            extra: RefCell::new(HashMap::new()),
            depth: Default::default(),
            too_deep: Default::default(),
        };
        for d in &params {
            if let Some(n) = &d.name {
                let expr = match &d.value {
                    Some(Value::Expr(e)) => Some(e),
                    Some(v) => {
                        self.err(Diagnostic::error(
                            "E0207",
                            "a parameter is a single value (a number, a tuple, a string or a name)",
                            v.span(),
                            "",
                        ));
                        None
                    }
                    None => None,
                };
                penv.params.insert(
                    &n.name,
                    Param {
                        name: n,
                        expr,
                        value: RefCell::new(None),
                        busy: RefCell::new(false),
                        override_: None,
                    },
                );
            }
        }
        let mut override_diags = vec![];
        for (name, text) in &opts.overrides {
            let Some(p) = penv.params.get_mut(name.as_str()) else {
                let known: Vec<String> = params
                    .iter()
                    .filter_map(|d| d.name.as_ref().map(|n| n.name.clone()))
                    .collect();
                let hint = did_you_mean(name, known.iter().map(|s| s.as_str()));
                let full = format!("{name}={text}");
                override_diags.push((
                    full.clone(),
                    Diagnostic::error(
                        "E0701",
                        format!("`--set {name}`: the case has no parameter `{name}`"),
                        Span::new(0, name.len()),
                        "unknown parameter",
                    )
                    .with_help(match hint {
                        Some(h) => format!("did you mean `{h}`?"),
                        None if known.is_empty() => "the case declares no parameters".to_string(),
                        None => format!("parameters: {}", known.join(", ")),
                    }),
                ));
                continue;
            };
            match dem_grammar::parse_expr(text) {
                Ok(e) => p.override_ = Some((text.clone(), e)),
                Err(d) => override_diags.push((text.clone(), d)),
            }
        }
        if let Some((name, e)) = &self.study_value {
            if let Some(p) = penv.params.get_mut(name.as_str()) {
                p.override_ = Some((dem_grammar::fmt::expr_str(e), e.clone()));
            }
        }
        // Evaluate every parameter now so that errors in unused ones are reported too.
        let pnames: Vec<&Ident> = params.iter().filter_map(|d| d.name.as_ref()).collect();
        for n in &pnames {
            let _ = penv.lookup(n);
        }

        // ---- laws: user laws override stdlib ones of the same name
        let mut laws: BTreeMap<String, (CheckedLaw, Option<Span>)> = BTreeMap::new();
        for l in &user_laws {
            match check_law(l) {
                Ok(cl) => {
                    laws.insert(cl.name.clone(), (cl, Some(l.name.span)));
                }
                Err(ds) => {
                    self.diags.extend(ds);
                    laws.insert(l.name.name.clone(), (placeholder(l), None));
                }
            }
        }
        let failed_laws: BTreeSet<String> = laws
            .iter()
            .filter(|(_, (_, s))| s.is_none())
            .map(|(n, _)| n.clone())
            .collect();
        let find_law = |name: &str| -> Option<CheckedLaw> {
            laws.get(name)
                .map(|(l, _)| l.clone())
                .or_else(|| stdlib::find(name).map(|s| s.law.clone()))
        };
        let all_law_names = |kind: LawKind| -> Vec<String> {
            let mut v: Vec<String> = laws
                .values()
                .filter(|(l, _)| l.kind == kind)
                .map(|(l, _)| l.name.clone())
                .collect();
            v.extend(
                stdlib::laws()
                    .iter()
                    .filter(|s| s.law.kind == kind)
                    .map(|s| s.law.name.clone()),
            );
            v.sort();
            v.dedup();
            v
        };
        let mut used_laws: BTreeSet<String> = BTreeSet::new();

        // ---- case, gravity
        if case_name.is_none() {
            self.err(
                Diagnostic::error("E0208", "the case has no name", Span::new(0, 0), "")
                    .with_help("start the file with `case NAME`"),
            );
        }
        let mut g = [0.0; 3];
        if let Some(d) = gravity {
            if let Some(Value::Expr(e)) = &d.value {
                match eval(e, &penv) {
                    Ok(v) => {
                        if let Some(t) =
                            to_tuple("gravity", "the case", &v, e.span, 3, ACCEL, &mut self.diags)
                        {
                            g = [t[0], t[1], t[2]];
                        }
                    }
                    Err(d) => self.err(d),
                }
            }
        }

        // ---- materials
        let mut mats: Vec<Material> = vec![];
        let mut mat_index: HashMap<String, usize> = HashMap::new();
        for m in &materials {
            let Some(body) = &m.item.body else { continue };
            let what = format!("material `{}`", m.name.name);
            let f = Fields::new(
                body,
                &what,
                decl_span(m.item),
                &["density", "young", "poisson", "yield_stress"],
                &[],
                &mut self.diags,
            );
            let density = f.positive(
                "density",
                DENSITY,
                Some("2500 kg/m^3"),
                &penv,
                &mut self.diags,
            );
            let young = f.positive("young", PRESSURE, Some("5 MPa"), &penv, &mut self.diags);
            let poisson = f.num(
                "poisson",
                ONE,
                Bound::Incl(0.0),
                Bound::Excl(0.5),
                Some("0.3"),
                &penv,
                &mut self.diags,
            );
            let yield_stress = f.positive("yield_stress", PRESSURE, None, &penv, &mut self.diags);
            mat_index.insert(m.name.name.clone(), mats.len());
            mats.push(Material {
                name: m.name.name.clone(),
                density: density.unwrap_or(1.0),
                young: young.unwrap_or(1.0),
                poisson: poisson.unwrap_or(0.0),
                yield_stress,
            });
        }
        let mat_names: Vec<String> = materials.iter().map(|m| m.name.name.clone()).collect();
        let mut used_mats: BTreeSet<usize> = BTreeSet::new();
        let mut lookup_mat = |c: &mut Ctx, id: &Ident| -> Option<usize> {
            match mat_index.get(&id.name) {
                Some(i) => Some(*i),
                None => {
                    c.unknown_ref(
                        "material",
                        id,
                        &mat_names,
                        &format!(
                            "material {} {{ density = …, young = …, poisson = … }}",
                            id.name
                        ),
                    );
                    None
                }
            }
        };

        // ---- shapes
        let shape_index: HashMap<String, usize> = shapes
            .iter()
            .enumerate()
            .map(|(i, s)| (s.name.name.clone(), i))
            .collect();
        let shape_names: Vec<String> = shapes.iter().map(|s| s.name.name.clone()).collect();
        let mut out_shapes: Vec<Shape> = vec![];
        let mut shape_radius: Vec<f64> = vec![];
        let mut shape_volume: Vec<f64> = vec![];
        for s in &shapes {
            let (kind, r, vol) = self
                .shape(s, &shape_index, &shape_names, &shapes, &penv)
                .unwrap_or((ShapeKind::Sphere { radius: 1.0 }, 0.0, 0.0)); // zero size: no follow-on placement errors;
            out_shapes.push(Shape {
                name: s.name.name.clone(),
                kind,
            });
            shape_radius.push(r);
            shape_volume.push(vol);
        }
        // clump_of takes its size from its base.
        for i in 0..out_shapes.len() {
            if let ShapeKind::ClumpOf { base, .. } = out_shapes[i].kind {
                if base < shape_radius.len() {
                    shape_radius[i] = shape_radius[base];
                    shape_volume[i] = shape_volume[base];
                }
            }
        }
        let mut used_shapes: BTreeSet<usize> = BTreeSet::new();

        // ---- domain
        let mut dom = Domain {
            min: [0.0; 3],
            max: [1.0; 3],
            periodic: [false; 3],
            walls: None,
        };
        match domain {
            None => self.err(Diagnostic::error("E0205", "the case has no domain", Span::new(0, 0), "").with_help("add `domain box { min = (0, 0, 0) mm, max = (60, 60, 300) mm, walls = glass }`")),
            Some(d) => {
                if let Some(n) = &d.name {
                    if n.name != "box" {
                        self.err(Diagnostic::error("E0207", format!("unknown domain kind `{}`", n.name), n.span, "").with_help("the domain is a box: `domain box { min = …, max = … }`"));
                    }
                }
                if let Some(body) = &d.body {
                    let f = Fields::new(body, "the domain", decl_span(d), &["min", "max", "walls", "periodic"], &[], &mut self.diags);
                    let min = f.vec3("min", LENGTH, Some("(0, 0, 0) mm"), &penv, &mut self.diags);
                    let max = f.vec3("max", LENGTH, Some("(60, 60, 300) mm"), &penv, &mut self.diags);
                    if let (Some(a), Some(b)) = (min, max) {
                        if (0..3).any(|i| b[i] <= a[i]) {
                            let span = f.get("max").map(|f| f.value.span()).unwrap_or(d.span);
                            self.err(Diagnostic::error("E0301", "the domain's `max` must exceed its `min` along every axis", span, "not above min"));
                        }
                        dom.min = a;
                        dom.max = b;
                    }
                    if let Some(w) = f.name("walls", None, &mut self.diags) {
                        if let Some(m) = lookup_mat(self, &w) {
                            dom.walls = Some(m);
                            used_mats.insert(m);
                        }
                    }
                    if let Some(p) = f.get("periodic") {
                        let items: Vec<&Value> = match &p.value {
                            Value::List(items, _) => items.iter().collect(),
                            v => vec![v],
                        };
                        for it in items {
                            let axis = match it {
                                Value::Expr(Expr { kind: ExprKind::Var(id), .. }) => match id.name.as_str() {
                                    "x" => Some(0),
                                    "y" => Some(1),
                                    "z" => Some(2),
                                    _ => None,
                                },
                                _ => None,
                            };
                            match axis {
                                Some(a) if dom.periodic[a] => self.err(Diagnostic::error("E0206", format!("periodic axis `{}` is given twice", ["x", "y", "z"][a]), it.span(), "again")),
                                Some(a) => dom.periodic[a] = true,
                                None => self.err(Diagnostic::error("E0207", "periodic axes are `x`, `y` and `z`", it.span(), "not an axis").with_help("write `periodic = [x, y]`")),
                            }
                        }
                    }
                }
            }
        }

        // ---- walls
        let wall_index: HashMap<String, usize> = walls
            .iter()
            .enumerate()
            .map(|(i, w)| (w.name.name.clone(), i))
            .collect();
        let wall_names: Vec<String> = walls.iter().map(|w| w.name.name.clone()).collect();
        let mut out_walls: Vec<Wall> = vec![];
        let mut wall_mats: Vec<(usize, Span)> = vec![];
        for w in &walls {
            let wall = self.wall(w, &penv, &mut lookup_mat);
            if let Some((
                Wall {
                    kind: WallKind::Mesh { path, scale },
                    ..
                },
                _,
            )) = &wall
            {
                self.mesh_in_domain(w, Path::new(path), *scale, &dom);
            }
            if let Some((wall, span)) = wall {
                used_mats.insert(wall.material);
                wall_mats.push((wall.material, span));
                out_walls.push(wall);
            } else {
                out_walls.push(Wall {
                    name: w.name.name.clone(),
                    kind: WallKind::Plane {
                        point: [0.0; 3],
                        normal: [0.0, 0.0, 1.0],
                    },
                    material: 0,
                    motion: None,
                    moving_from_start: false,
                    remove_at: None,
                });
            }
        }
        if let (Some(m), Some(d)) = (dom.walls, domain) {
            wall_mats.push((m, decl_span(d)));
        }

        // ---- particle groups
        let mut out_groups: Vec<Group> = vec![];
        let mut group_mats: Vec<(usize, Span)> = vec![];
        // (material, shape, declaration) of each group: which shape kinds a law meets.
        let mut group_kinds: Vec<(usize, usize, Span)> = vec![];
        let mut total: u64 = 0;
        for gdecl in &groups {
            let Some(body) = &gdecl.item.body else {
                continue;
            };
            let what = format!("particles `{}`", gdecl.name.name);
            let f = Fields::new(
                body,
                &what,
                decl_span(gdecl.item),
                &[
                    "shape",
                    "material",
                    "velocity",
                    "angular_velocity",
                    "orientation",
                ],
                &["lattice", "random", "pour", "file"],
                &mut self.diags,
            );
            let shape = f
                .name("shape", Some("bead"), &mut self.diags)
                .and_then(|id| match shape_index.get(&id.name) {
                    Some(i) => Some(*i),
                    None => {
                        self.unknown_ref(
                            "shape",
                            &id,
                            &shape_names,
                            &format!("shape {} = sphere {{ radius = 1 mm }}", id.name),
                        );
                        None
                    }
                });
            let material = f
                .name("material", Some("glass"), &mut self.diags)
                .and_then(|id| lookup_mat(self, &id));
            if let Some(s) = shape {
                used_shapes.insert(s);
                if let ShapeKind::ClumpOf { base, .. } = out_shapes[s].kind {
                    used_shapes.insert(base);
                }
            }
            if let Some(m) = material {
                used_mats.insert(m);
                group_mats.push((m, decl_span(gdecl.item)));
                if let Some(sh) = shape {
                    group_kinds.push((m, sh, decl_span(gdecl.item)));
                }
            }
            let radius = shape.map(|s| shape_radius[s]).unwrap_or(0.0);
            let volume = shape.map(|s| shape_volume[s]).unwrap_or(0.0);
            // Whether `radius` is the engine's bounding radius exactly (a clump's is taken
            // about its frame's origin here, the engine's about its centre of mass; a
            // polyhedron's about its vertices' centroid, the engine's about its volume's).
            let exact_bound = shape.is_some_and(|s| {
                matches!(
                    out_shapes[s].kind,
                    ShapeKind::Sphere { .. }
                        | ShapeKind::Ellipsoid { .. }
                        | ShapeKind::Superquadric { .. }
                )
            });
            let placement =
                self.placement(&f, &dom, (radius, exact_bound), volume, &penv, &mut total);
            let velocity = self.vector_init(&f, "velocity", VELOCITY, &penv);
            self.no_hertz_for_turns(&f, "angular_velocity", &penv);
            let angular_velocity = self.vector_init(&f, "angular_velocity", FREQ, &penv);
            let orientation = self.orientation(&f, &penv);
            if let Some(p) = &placement {
                self.placed_behind_walls(gdecl, p, &walls, &out_walls);
            }
            if let (Some(shape), Some(material), Some(placement)) = (shape, material, placement) {
                out_groups.push(Group {
                    name: gdecl.name.name.clone(),
                    shape,
                    material,
                    placement,
                    velocity,
                    angular_velocity,
                    orientation,
                });
            }
        }
        if total > MAX_PARTICLES {
            let span = groups
                .first()
                .map(|g| decl_span(g.item))
                .unwrap_or_default();
            self.err(
                Diagnostic::error(
                    "E0302",
                    format!(
                        "the case asks for {} particles, more than the limit of {}",
                        fmt_num(total as f64),
                        fmt_num(MAX_PARTICLES as f64)
                    ),
                    span,
                    "too many",
                )
                .with_help(
                    "at ~200 bytes a particle this would not fit in memory; reduce the counts",
                ),
            );
        }
        if groups.is_empty() {
            self.err(
                Diagnostic::warning(
                    "W0004",
                    "the case declares no particles",
                    Span::new(0, 0),
                    "",
                )
                .with_help("add `particles NAME { shape = …, material = …, lattice { … } }`"),
            );
        }

        // ---- interactions
        let mut inter: Vec<Interaction> = vec![];
        // Interactions whose law reads the overlap volume: materials and the law's name span.
        let mut volume_laws: Vec<([usize; 2], String, Span)> = vec![];
        let mut pair_seen: HashMap<(usize, usize), Span> = HashMap::new();
        for d in &pairs {
            let (Some(a), Some(b), Some(body)) = (&d.name, &d.partner, &d.body) else {
                continue;
            };
            let ma = lookup_mat(self, a);
            let mb = lookup_mat(self, b);
            let what = format!("pair `{} ~ {}`", a.name, b.name);
            let pspan = d.keyword.span.to(b.span);
            // Which law, to know which fields it takes.
            let law_id = body
                .fields()
                .find(|f| f.key.name == "law")
                .and_then(|f| match &f.value {
                    Value::Expr(Expr {
                        kind: ExprKind::Var(id),
                        ..
                    }) => Some(id.clone()),
                    _ => None,
                });
            let law = law_id.as_ref().and_then(|id| {
                if failed_laws.contains(&id.name) {
                    return None;
                }
                match find_law(&id.name) {
                    Some(l) if l.kind == LawKind::Contact => Some(l),
                    Some(l) => {
                        self.err(
                            Diagnostic::error(
                                "E0403",
                                format!(
                                    "`{}` is a {} law; a pair needs a contact law",
                                    id.name,
                                    l.kind.name()
                                ),
                                id.span,
                                format!("{} law", l.kind.name()),
                            )
                            .with_help(format!(
                                "contact laws: {}",
                                all_law_names(LawKind::Contact).join(", ")
                            )),
                        );
                        None
                    }
                    None => {
                        let known = all_law_names(LawKind::Contact);
                        let hint = did_you_mean(&id.name, known.iter().map(|s| s.as_str()));
                        self.err(
                            Diagnostic::error(
                                "E0203",
                                format!("unknown contact law `{}`", id.name),
                                id.span,
                                "no law of this name",
                            )
                            .with_help(match hint {
                                Some(h) => format!("did you mean `{h}`?"),
                                None => format!(
                                    "contact laws: {}; or declare `law {} for contact {{ … }}`",
                                    known.join(", "),
                                    id.name
                                ),
                            }),
                        );
                        None
                    }
                }
            });
            let mut allowed: Vec<&str> = vec!["law"];
            allowed.extend(PAIR_PARAMS.iter().map(|p| p.name));
            let law_params: Vec<String> = law
                .as_ref()
                .map(|l| l.params.iter().map(|p| p.name.clone()).collect())
                .unwrap_or_default();
            allowed.extend(law_params.iter().map(|s| s.as_str()));
            // Without a known law we cannot tell its own parameters from typos.
            let f = if law.is_some() {
                Fields::new(body, &what, pspan, &allowed, &[], &mut self.diags)
            } else {
                Fields {
                    body,
                    what: what.clone(),
                    owner: pspan,
                }
            };
            if law_id.is_none() {
                if body.fields().any(|f| f.key.name == "law") {
                    self.err(Diagnostic::error(
                        "E0207",
                        format!("`law` of {what} must be a law name"),
                        f.get("law").map(|f| f.value.span()).unwrap_or(pspan),
                        "",
                    ));
                } else {
                    f.missing("law", "hertz_mindlin", &mut self.diags);
                }
            }
            let mut ps: Vec<(String, f64)> = vec![];
            if let Some(l) = &law {
                used_laws.insert(l.name.clone());
                for p in PAIR_PARAMS {
                    let (lo, hi) = match p.name {
                        "restitution" => (Bound::Excl(0.0), Bound::Incl(1.0)),
                        _ => (Bound::Incl(0.0), Bound::None),
                    };
                    let dim = match p.ty {
                        crate::laws::Ty::Scalar(d) => d,
                        _ => ONE,
                    };
                    let needed = l.reads.contains(p.name);
                    let example = match p.name {
                        "restitution" => "0.5",
                        "friction" => "0.5",
                        "rolling_friction" => "0.01",
                        _ => "300 kJ/m^3",
                    };
                    let v = f.num(
                        p.name,
                        dim,
                        lo,
                        hi,
                        if needed { Some(example) } else { None },
                        &penv,
                        &mut self.diags,
                    );
                    if let Some(v) = v {
                        if !needed {
                            if let Some(fl) = f.get(p.name) {
                                self.err(Diagnostic::warning(
                                    "W0003",
                                    format!("law `{}` does not use `{}`", l.name, p.name),
                                    fl.key.span,
                                    "ignored",
                                ));
                            }
                        }
                        ps.push((p.name.to_string(), v));
                    }
                }
                for p in &l.params {
                    let dim = match p.ty {
                        crate::laws::Ty::Scalar(d) => d,
                        _ => ONE,
                    };
                    let v = f.num(
                        &p.name,
                        dim,
                        Bound::None,
                        Bound::None,
                        if p.default.is_none() {
                            Some("…")
                        } else {
                            None
                        },
                        &penv,
                        &mut self.diags,
                    );
                    if let Some(v) = v.or(p.default) {
                        ps.push((p.name.clone(), v));
                    }
                }
            }
            if let (Some(ma), Some(mb)) = (ma, mb) {
                let key = (ma.min(mb), ma.max(mb));
                if let Some(prev) = pair_seen.insert(key, pspan) {
                    self.err(
                        Diagnostic::error(
                            "E0202",
                            format!(
                                "the interaction of `{}` and `{}` is declared twice",
                                a.name, b.name
                            ),
                            pspan,
                            "second declaration",
                        )
                        .with_label(prev, "first declaration"),
                    );
                    continue;
                }
                if let Some(l) = &law {
                    if crate::kernels::reads_volume(l) {
                        if let Some(id) = &law_id {
                            volume_laws.push(([ma, mb], l.name.clone(), id.span));
                        }
                    }
                    inter.push(Interaction {
                        materials: [ma, mb],
                        law: l.name.clone(),
                        params: ps,
                    });
                }
            }
        }
        // Every pair of materials that can touch needs an interaction.
        if !failed_laws.is_empty() || self.diags.iter().any(|d| d.code == "E0203") {
            // Missing pairs would only repeat an earlier error.
        } else {
            let mut needed: BTreeMap<(usize, usize), (Span, Span)> = BTreeMap::new();
            for (i, (a, sa)) in group_mats.iter().enumerate() {
                for (b, sb) in group_mats.iter().skip(i) {
                    needed
                        .entry(((*a).min(*b), (*a).max(*b)))
                        .or_insert((*sa, *sb));
                }
                for (b, sb) in &wall_mats {
                    needed
                        .entry(((*a).min(*b), (*a).max(*b)))
                        .or_insert((*sa, *sb));
                }
            }
            for ((a, b), (sa, sb)) in needed {
                if !pair_seen.contains_key(&(a, b)) {
                    let (na, nb) = (&mats[a].name, &mats[b].name);
                    let mut d = Diagnostic::error("E0401", format!("no interaction for `{na}` ~ `{nb}`"), sa, format!("{na} particles here"))
                        .with_help(format!("these can touch; add `pair {na} ~ {nb} {{ law = hertz_mindlin, restitution = 0.5, friction = 0.5 }}`"));
                    if sb.start != sa.start {
                        d = d.with_label(sb, format!("{nb} here"));
                    }
                    self.err(d);
                }
            }
        }

        // A law on the overlap volume needs pairs whose volume is computed: spheres (and
        // clumps) with spheres, polyhedra with polyhedra, either with walls.
        for ([ma, mb], law, span) in &volume_laws {
            let kind = |sh: usize| match &out_shapes[sh].kind {
                ShapeKind::Sphere { .. } | ShapeKind::Clump { .. } | ShapeKind::ClumpOf { .. } => {
                    Some("round")
                }
                ShapeKind::Polyhedron { .. } => Some("poly"),
                _ => None,
            };
            let of = |m: usize| group_kinds.iter().filter(move |g| g.0 == m);
            let mut bad: Option<(Span, String, Option<Span>)> = None;
            for &(_, sh, gspan) in of(*ma).chain(of(*mb)) {
                if kind(sh).is_none() {
                    bad = Some((gspan, format!("{} particles", out_shapes[sh].name), None));
                    break;
                }
            }
            if bad.is_none() {
                'pairs: for &(_, s1, g1) in of(*ma) {
                    for &(_, s2, g2) in of(*mb) {
                        if kind(s1) != kind(s2) {
                            bad = Some((
                                g1,
                                format!(
                                    "`{}` particles meet `{}` particles",
                                    out_shapes[s1].name, out_shapes[s2].name
                                ),
                                Some(g2),
                            ));
                            break 'pairs;
                        }
                    }
                }
            }
            if let Some((gspan, what, other)) = bad {
                let mut d = Diagnostic::error(
                    "E0404",
                    format!(
                        "law `{law}` reads the overlap volume, which dem computes only for sphere–sphere and polyhedron–polyhedron pairs and their walls"
                    ),
                    *span,
                    "reads `overlap_volume` or `contact_area`",
                )
                .with_label(gspan, what)
                .with_help("use a law on the overlap depth (e.g. `hertz_mindlin`) for these materials, or give the other shapes a material of their own");
                if let Some(o) = other {
                    d = d.with_label(o, "here");
                }
                self.err(d);
            }
        }

        // ---- fluid and coupling
        let mut out_fluid = None;
        let fluid_names: Vec<String> = fluids.iter().map(|f| f.name.name.clone()).collect();
        for (i, fl) in fluids.iter().enumerate() {
            if i > 0 {
                self.err(Diagnostic::error(
                    "E0209",
                    "a case has one fluid",
                    fl.name.span,
                    "second fluid",
                ));
                continue;
            }
            out_fluid = self.fluid(fl, &penv);
        }
        let mut out_coupling = None;
        if let Some(d) = coupling {
            if let Some(n) = &d.name {
                if n.name != "unresolved" {
                    self.err(Diagnostic::error("E0207", format!("unknown coupling `{}`", n.name), n.span, "").with_help("coupling is `unresolved` (volume-averaged CFD–DEM); resolved coupling is not available yet"));
                }
            }
            if let Some(body) = &d.body {
                let f = Fields::new(
                    body,
                    "the coupling",
                    decl_span(d),
                    &["fluid", "form", "porosity", "drag", "lift", "fluid_dt"],
                    &[],
                    &mut self.diags,
                );
                if let Some(id) = f.name(
                    "fluid",
                    Some(fluid_names.first().map(|s| s.as_str()).unwrap_or("air")),
                    &mut self.diags,
                ) {
                    if !fluid_names.contains(&id.name) {
                        self.unknown_ref(
                            "fluid",
                            &id,
                            &fluid_names,
                            &format!("fluid {} {{ … }}", id.name),
                        );
                    }
                }
                let form = match f.name("form", None, &mut self.diags) {
                    None => Some(CouplingForm::ModelB),
                    Some(id) => match id.name.as_str() {
                        "model_a" => Some(CouplingForm::ModelA),
                        "model_b" => Some(CouplingForm::ModelB),
                        _ => {
                            self.err(
                                Diagnostic::error(
                                    "E0207",
                                    format!("unknown coupling form `{}`", id.name),
                                    id.span,
                                    "",
                                )
                                .with_help(
                                    "`form = model_a` or `form = model_b` (Zhou et al. 2010)",
                                ),
                            );
                            None
                        }
                    },
                };
                let porosity = match f.name("porosity", None, &mut self.diags) {
                    None => Some(PorosityMethod::Divided),
                    Some(id) => match id.name.as_str() {
                        "centre" | "center" => Some(PorosityMethod::Centre),
                        "divided" => Some(PorosityMethod::Divided),
                        "smoothed" => Some(PorosityMethod::Smoothed),
                        _ => {
                            self.err(
                                Diagnostic::error(
                                    "E0207",
                                    format!("unknown porosity method `{}`", id.name),
                                    id.span,
                                    "",
                                )
                                .with_help("`centre`, `divided` or `smoothed`"),
                            );
                            None
                        }
                    },
                };
                let mut law_of =
                    |c: &mut Ctx, key: &str, kind: LawKind, req: Option<&str>| -> Option<String> {
                        let id = f.name(key, req, &mut c.diags)?;
                        if failed_laws.contains(&id.name) {
                            return None;
                        }
                        match find_law(&id.name) {
                            Some(l) if l.kind == kind => {
                                used_laws.insert(l.name.clone());
                                Some(l.name)
                            }
                            Some(l) => {
                                c.err(Diagnostic::error(
                                    "E0403",
                                    format!(
                                        "`{}` is a {} law; `{key}` needs a {} law",
                                        id.name,
                                        l.kind.name(),
                                        kind.name()
                                    ),
                                    id.span,
                                    "",
                                ));
                                None
                            }
                            None => {
                                let known = all_law_names(kind);
                                let hint = did_you_mean(&id.name, known.iter().map(|s| s.as_str()));
                                c.err(
                                    Diagnostic::error(
                                        "E0203",
                                        format!("unknown {} law `{}`", kind.name(), id.name),
                                        id.span,
                                        "no law of this name",
                                    )
                                    .with_help(match hint {
                                        Some(h) => format!("did you mean `{h}`?"),
                                        None => {
                                            format!("{} laws: {}", kind.name(), known.join(", "))
                                        }
                                    }),
                                );
                                None
                            }
                        }
                    };
                let drag = law_of(self, "drag", LawKind::Drag, Some("di_felice"));
                let lift = law_of(self, "lift", LawKind::Lift, None);
                // `dt` in `fluid_dt = 50 * dt` is the particle time step.
                let sched_dt = schedule.and_then(|s| {
                    s.stmts.iter().find_map(|st| match st {
                        SchedStmt::Dt { value, .. } => Some(value),
                        _ => None,
                    })
                });
                let dt_val = sched_dt.and_then(|e| match eval(e, &penv) {
                    Ok(CVal::Num(x, d)) if d == TIME => Some(x),
                    _ => None,
                });
                let had_dt = penv.params.contains_key("dt");
                if !had_dt {
                    penv.extra
                        .borrow_mut()
                        .insert("dt".into(), CVal::Num(dt_val.unwrap_or(1.0), TIME));
                }
                let unit_dt = dt_val.unwrap_or(1.0);
                let fluid_steps = f.positive("fluid_dt", TIME, Some("50 * dt"), &penv, &mut self.diags).and_then(|x| {
                    let n = x / unit_dt;
                    let span = f.get("fluid_dt").map(|f| f.value.span()).unwrap_or(d.span);
                    if (n - n.round()).abs() > 1e-6 * n.max(1.0) || n.round() < 1.0 {
                        self.err(Diagnostic::error("E0301", format!("`fluid_dt` must be a whole multiple of the time step; it is {} dt", fmt_num(n)), span, "not a multiple of dt").with_help("write `fluid_dt = N * dt`"));
                        None
                    } else if n.round() > 1e6 {
                        self.err(Diagnostic::error("E0301", "`fluid_dt` is more than 10^6 particle steps", span, ""));
                        None
                    } else {
                        Some(n.round() as u32)
                    }
                });
                penv.extra.borrow_mut().remove("dt");
                if let (Some(form), Some(porosity), Some(drag), Some(fluid_steps)) =
                    (form, porosity, drag, fluid_steps)
                {
                    out_coupling = Some(Coupling {
                        form,
                        porosity,
                        drag,
                        lift,
                        fluid_steps,
                    });
                }
            }
            if fluids.is_empty() {
                self.err(
                    Diagnostic::error(
                        "E0205",
                        "a coupling needs a fluid",
                        decl_span(d),
                        "no fluid declared",
                    )
                    .with_help("declare `fluid air { density = …, viscosity = …, cells = (…) }`"),
                );
            }
        }

        // ---- schedule
        let sched = self.schedule(schedule, &penv, &wall_index, &wall_names, &mut out_walls);

        // ---- studies
        for s in &studies {
            self.study(s, &params, &penv);
        }

        // ---- unused things
        for (i, m) in materials.iter().enumerate() {
            if !used_mats.contains(&i) {
                self.err(Diagnostic::warning(
                    "W0001",
                    format!("material `{}` is never used", m.name.name),
                    m.name.span,
                    "unused",
                ));
            }
        }
        for (i, s) in shapes.iter().enumerate() {
            if !used_shapes.contains(&i) {
                self.err(Diagnostic::warning(
                    "W0001",
                    format!("shape `{}` is never used", s.name.name),
                    s.name.span,
                    "unused",
                ));
            }
        }
        for l in &user_laws {
            if !used_laws.contains(&l.name.name) && !failed_laws.contains(&l.name.name) {
                self.err(
                    Diagnostic::warning(
                        "W0001",
                        format!("law `{}` is never used", l.name.name),
                        l.name.span,
                        "unused",
                    )
                    .with_help("name it in a pair (`law = …`) or the coupling"),
                );
            }
        }

        self.diags.extend(penv.diags.into_inner());
        override_diags.extend(penv.override_diags.into_inner());
        self.diags.retain(|d| !d.message.is_empty());
        self.diags.sort_by_key(|d| (d.span().start, d.code));
        self.diags.dedup();

        let mut laws_used: Vec<CheckedLaw> = used_laws.iter().filter_map(|n| find_law(n)).collect();
        laws_used.sort_by(|a, b| a.name.cmp(&b.name));
        let ok = !self.diags.iter().any(|d| d.is_error()) && override_diags.is_empty();
        let scene = if ok {
            sched.map(|schedule| Scene {
                name: case_name.map(|n| n.name.clone()).unwrap_or_default(),
                gravity: g,
                materials: mats,
                shapes: out_shapes,
                domain: dom,
                walls: out_walls,
                groups: out_groups,
                interactions: inter,
                fluid: out_fluid,
                coupling: out_coupling,
                schedule,
            })
        } else {
            None
        };
        Checked {
            scene,
            laws: laws_used,
            diagnostics: std::mem::take(&mut self.diags),
            override_diagnostics: override_diags,
            studies: studies.iter().map(|s| s.name.name.clone()).collect(),
        }
    }

    /// Lowers a shape: its kind, bounding radius and volume.
    fn shape(
        &mut self,
        s: &Named<&Decl>,
        index: &HashMap<String, usize>,
        names: &[String],
        all: &[Named<&Decl>],
        env: &dyn Env,
    ) -> Option<(ShapeKind, f64, f64)> {
        let what = format!("shape `{}`", s.name.name);
        let owner = decl_span(s.item);
        match s.item.value.as_ref()? {
            Value::Ctor(kind, body, _) => match kind.name.as_str() {
                "sphere" => {
                    let f = Fields::new(body, &what, owner, &["radius"], &[], &mut self.diags);
                    let r = f.positive("radius", LENGTH, Some("1 mm"), env, &mut self.diags)?;
                    Some((
                        ShapeKind::Sphere { radius: r },
                        r,
                        4.0 / 3.0 * std::f64::consts::PI * r.powi(3),
                    ))
                }
                "clump" => {
                    let f = Fields::new(body, &what, owner, &[], &["sphere"], &mut self.diags);
                    let mut spheres = vec![];
                    for b in f.blocks("sphere") {
                        let sf = Fields::new(
                            &b.body,
                            format!("a sphere of {what}"),
                            b.kind.span,
                            &["center", "radius"],
                            &[],
                            &mut self.diags,
                        );
                        let c = sf
                            .vec3("center", LENGTH, None, env, &mut self.diags)
                            .unwrap_or([0.0; 3]);
                        if let Some(r) =
                            sf.positive("radius", LENGTH, Some("0.5 mm"), env, &mut self.diags)
                        {
                            spheres.push(ClumpSphere {
                                center: c,
                                radius: r,
                            });
                        }
                    }
                    if spheres.is_empty() {
                        self.err(
                            Diagnostic::error(
                                "E0205",
                                format!("{what} has no spheres"),
                                kind.span,
                                "empty clump",
                            )
                            .with_help("add `sphere { center = (0, 0, 0) mm, radius = 0.5 mm }`"),
                        );
                        return None;
                    }
                    if spheres.len() > MAX_CLUMP_SPHERES {
                        self.err(Diagnostic::error(
                            "E0302",
                            format!(
                                "{what} has {} spheres, more than {MAX_CLUMP_SPHERES}",
                                spheres.len()
                            ),
                            kind.span,
                            "",
                        ));
                        return None;
                    }
                    let r = spheres
                        .iter()
                        .map(|s| norm(s.center) + s.radius)
                        .fold(0.0, f64::max);
                    let v = spheres
                        .iter()
                        .map(|s| 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3))
                        .sum();
                    Some((ShapeKind::Clump { spheres }, r, v))
                }
                "ellipsoid" => {
                    let f = Fields::new(body, &what, owner, &["semi_axes"], &[], &mut self.diags);
                    let a = f.vec3(
                        "semi_axes",
                        LENGTH,
                        Some("(2, 1, 1) mm"),
                        env,
                        &mut self.diags,
                    )?;
                    self.positive3("semi_axes", &a, &f)?;
                    Some((
                        ShapeKind::Ellipsoid { semi_axes: a },
                        a[0].max(a[1]).max(a[2]),
                        4.0 / 3.0 * std::f64::consts::PI * a[0] * a[1] * a[2],
                    ))
                }
                "superquadric" => {
                    let f = Fields::new(
                        body,
                        &what,
                        owner,
                        &["semi_axes", "blockiness"],
                        &[],
                        &mut self.diags,
                    );
                    let a = f.vec3(
                        "semi_axes",
                        LENGTH,
                        Some("(2, 1.5, 1) mm"),
                        env,
                        &mut self.diags,
                    );
                    let n = f.tuple("blockiness", 2, ONE, Some("(4, 4)"), env, &mut self.diags);
                    let (a, n) = (a?, n?);
                    self.positive3("semi_axes", &a, &f)?;
                    if n.iter().any(|x| !(2.0..=100.0).contains(x)) {
                        let span = f.get("blockiness").map(|f| f.value.span()).unwrap_or(owner);
                        self.err(Diagnostic::error("E0301", "blockiness exponents must be in [2, 100]", span, "out of range").with_help("2 gives an ellipsoid; larger values make the shape boxier (review eq. 2)"));
                        return None;
                    }
                    // The exact bounding radius and volume (the box half-diagonal and the
                    // ellipsoid's volume are only bounds).
                    let sq = dem_runtime::geometry::superquadric::Superquadric::new(
                        dem_runtime::math::Vec3::from_array(a),
                        [n[0], n[1]],
                    );
                    let (r, v) = match sq {
                        Ok(sq) => (sq.bounding_radius(), sq.volume()),
                        Err(_) => (
                            (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt(),
                            8.0 * a[0] * a[1] * a[2],
                        ),
                    };
                    Some((
                        ShapeKind::Superquadric {
                            semi_axes: a,
                            blockiness: [n[0], n[1]],
                        },
                        r,
                        v,
                    ))
                }
                "polyhedron" => {
                    let f = Fields::new(
                        body,
                        &what,
                        owner,
                        &["vertices", "mesh", "scale"],
                        &[],
                        &mut self.diags,
                    );
                    let mut verts: Vec<[f64; 3]> = vec![];
                    if let Some(fv) = f.get("vertices") {
                        match &fv.value {
                            Value::List(items, _) => {
                                for it in items {
                                    let Value::Expr(e) = it else {
                                        self.err(Diagnostic::error(
                                            "E0207",
                                            "a vertex is a point `(x, y, z) mm`",
                                            it.span(),
                                            "",
                                        ));
                                        continue;
                                    };
                                    match eval(e, env) {
                                        Ok(v) => {
                                            if let Some(t) = to_tuple(
                                                "vertices",
                                                &what,
                                                &v,
                                                e.span,
                                                3,
                                                LENGTH,
                                                &mut self.diags,
                                            ) {
                                                verts.push([t[0], t[1], t[2]]);
                                            }
                                        }
                                        Err(d) => self.err(d),
                                    }
                                }
                                if verts.len() < 4 {
                                    self.err(Diagnostic::error(
                                        "E0301",
                                        format!(
                                            "a polyhedron needs at least 4 vertices, not {}",
                                            verts.len()
                                        ),
                                        fv.value.span(),
                                        "",
                                    ));
                                    return None;
                                }
                            }
                            v => {
                                self.err(
                                    Diagnostic::error(
                                        "E0207",
                                        "`vertices` is a list of points",
                                        v.span(),
                                        "",
                                    )
                                    .with_help(
                                        "write `vertices = [(0, 0, 0) mm, (1, 0, 0) mm, …]`",
                                    ),
                                );
                                return None;
                            }
                        }
                    }
                    let mesh = f.string("mesh", None, env, &mut self.diags);
                    let scale = f
                        .num(
                            "scale",
                            ONE,
                            Bound::Excl(0.0),
                            Bound::None,
                            None,
                            env,
                            &mut self.diags,
                        )
                        .unwrap_or(1.0);
                    match (&mesh, verts.is_empty()) {
                        (Some((p, span)), true) => {
                            self.file_exists(p, *span, "mesh file");
                            match read_stl_vertices(&self.resolve_path(p)) {
                                Ok(v) if v.len() >= 4 => {
                                    verts = v
                                        .into_iter()
                                        .map(|x| [x[0] * scale, x[1] * scale, x[2] * scale])
                                        .collect()
                                }
                                Ok(_) => {
                                    self.err(Diagnostic::error(
                                        "E0306",
                                        format!("mesh `{p}` has fewer than 4 vertices"),
                                        *span,
                                        "",
                                    ));
                                    return None;
                                }
                                Err(e) => {
                                    if self.resolve_path(p).is_file() {
                                        self.err(Diagnostic::error(
                                            "E0306",
                                            format!("cannot read mesh `{p}`: {e}"),
                                            *span,
                                            "unreadable STL",
                                        ));
                                    }
                                    return None;
                                }
                            }
                        }
                        (Some((_, span)), false) => {
                            self.err(Diagnostic::error(
                                "E0207",
                                "give a polyhedron either `vertices` or `mesh`, not both",
                                *span,
                                "",
                            ));
                            return None;
                        }
                        (None, true) => {
                            f.missing(
                                "vertices",
                                "[(0, 0, 0) mm, (1, 0, 0) mm, (0, 1, 0) mm, (0, 0, 1) mm]",
                                &mut self.diags,
                            );
                            return None;
                        }
                        (None, false) => {}
                    }
                    // The hull the engine builds: points that span no volume (coincident,
                    // collinear or coplanar) are refused here, where the vertices are written.
                    let pts: Vec<dem_runtime::math::Vec3> = verts
                        .iter()
                        .map(|&v| dem_runtime::math::Vec3::from_array(v))
                        .collect();
                    if let Err(e) =
                        dem_runtime::geometry::polyhedron::ConvexPolyhedron::from_points(&pts)
                    {
                        let at = match (&mesh, f.get("vertices")) {
                            (Some((_, span)), _) => *span,
                            (None, Some(fv)) => fv.value.span(),
                            (None, None) => owner,
                        };
                        self.err(
                            Diagnostic::error(
                                "E0308",
                                match e {
                                    dem_runtime::geometry::GeometryError::Degenerate(m) => {
                                        format!("{what} is not a solid: {m}")
                                    }
                                    other => format!("{what} cannot be built: {other}"),
                                },
                                at,
                                "these vertices",
                            )
                            .with_help("a polyhedron needs at least four vertices that do not all lie in one plane"),
                        );
                        return None;
                    }
                    // Centre the bounding radius on the vertex centroid.
                    let n = verts.len() as f64;
                    let c = [0, 1, 2].map(|i| verts.iter().map(|v| v[i]).sum::<f64>() / n);
                    let r = verts
                        .iter()
                        .map(|v| norm([v[0] - c[0], v[1] - c[1], v[2] - c[2]]))
                        .fold(0.0, f64::max);
                    Some((
                        ShapeKind::Polyhedron { vertices: verts },
                        r,
                        4.0 / 3.0 * std::f64::consts::PI * r.powi(3) * 0.5,
                    ))
                }
                other => {
                    let kinds = ["sphere", "clump", "ellipsoid", "superquadric", "polyhedron"];
                    let hint = did_you_mean(other, kinds.iter().copied());
                    self.err(Diagnostic::error("E0207", format!("unknown shape kind `{other}`"), kind.span, "not a shape").with_help(match hint {
                        Some(h) => format!("did you mean `{h}`?"),
                        None => "shapes: sphere, clump, clump_of(…), ellipsoid, superquadric, polyhedron".into(),
                    }));
                    None
                }
            },
            Value::Expr(Expr {
                kind: ExprKind::Call { func, args },
                span,
            }) if func.name == "clump_of" => {
                let base = match args.first() {
                    Some(Arg {
                        name: None,
                        value:
                            Expr {
                                kind: ExprKind::Var(id),
                                ..
                            },
                    }) => Some(id),
                    _ => None,
                };
                let Some(base) = base else {
                    self.err(
                        Diagnostic::error(
                            "E0207",
                            "`clump_of` takes a shape and a sphere count",
                            *span,
                            "",
                        )
                        .with_help("write `clump_of(grain, spheres = 12)`"),
                    );
                    return None;
                };
                let Some(&bi) = index.get(&base.name) else {
                    self.unknown_ref(
                        "shape",
                        base,
                        names,
                        &format!(
                            "shape {} = ellipsoid {{ semi_axes = (2, 1, 1) mm }}",
                            base.name
                        ),
                    );
                    return None;
                };
                if let Some(
                    Value::Ctor(k, _, _)
                    | Value::Expr(Expr {
                        kind: ExprKind::Call { func: k, .. },
                        ..
                    }),
                ) = all.get(bi).and_then(|b| b.item.value.as_ref())
                {
                    if matches!(k.name.as_str(), "sphere" | "clump" | "clump_of") {
                        self.err(Diagnostic::error(
                            "E0207",
                            format!(
                                "`clump_of` approximates a non-spherical shape; `{}` is a {}",
                                base.name, k.name
                            ),
                            base.span,
                            "",
                        ));
                        return None;
                    }
                }
                let mut n = None;
                for a in args.iter().skip(1) {
                    match &a.name {
                        Some(id) if id.name == "spheres" => match eval(&a.value, env) {
                            Ok(v) => {
                                n = to_int("spheres", &v, a.value.span, 1, 1000, &mut self.diags)
                            }
                            Err(d) => self.err(d),
                        },
                        Some(id) => self.err(
                            Diagnostic::error(
                                "E0204",
                                format!("`clump_of` has no argument `{}`", id.name),
                                id.span,
                                "",
                            )
                            .with_help("`clump_of(shape, spheres = N)`"),
                        ),
                        None => self.err(Diagnostic::error(
                            "E0207",
                            "name the sphere count: `spheres = N`",
                            a.value.span,
                            "",
                        )),
                    }
                }
                let Some(n) = n else {
                    if !args
                        .iter()
                        .any(|a| a.name.as_ref().is_some_and(|n| n.name == "spheres"))
                    {
                        self.err(Diagnostic::error(
                            "E0205",
                            "`clump_of` needs `spheres = N`",
                            *span,
                            "",
                        ));
                    }
                    return None;
                };
                Some((
                    ShapeKind::ClumpOf {
                        base: bi,
                        spheres: n as u32,
                    },
                    0.0,
                    0.0,
                ))
            }
            other => {
                self.err(Diagnostic::error(
                    "E0207",
                    format!("{what} must be a shape such as `sphere {{ radius = 1 mm }}`"),
                    other.span(),
                    "not a shape",
                ));
                None
            }
        }
    }

    fn positive3(&mut self, key: &str, a: &[f64; 3], f: &Fields) -> Option<()> {
        if a.iter().all(|x| *x > 0.0) {
            return Some(());
        }
        let span = f.get(key).map(|f| f.value.span()).unwrap_or(f.owner);
        self.err(Diagnostic::error(
            "E0301",
            format!("`{key}` must be positive"),
            span,
            "not positive",
        ));
        None
    }

    fn wall(
        &mut self,
        w: &Named<&Decl>,
        env: &dyn Env,
        lookup_mat: &mut impl FnMut(&mut Ctx, &Ident) -> Option<usize>,
    ) -> Option<(Wall, Span)> {
        let what = format!("wall `{}`", w.name.name);
        let owner = decl_span(w.item);
        let Some(Value::Ctor(kind, body, _)) = w.item.value.as_ref() else {
            let span = w.item.value.as_ref().map(|v| v.span()).unwrap_or(owner);
            self.err(Diagnostic::error(
                "E0207",
                format!("{what} must be `plane {{ … }}`, `cylinder {{ … }}` or `mesh {{ … }}`"),
                span,
                "",
            ));
            return None;
        };
        let common = ["material", "motion", "remove_at"];
        let fields: Vec<&str> = match kind.name.as_str() {
            "plane" => vec!["point", "normal"],
            "cylinder" => vec!["center", "axis", "radius", "length", "inside"],
            "mesh" => vec!["file", "scale"],
            other => {
                let hint = did_you_mean(other, ["plane", "cylinder", "mesh"]);
                self.err(Diagnostic::error("E0207", format!("unknown wall kind `{other}`"), kind.span, "").with_help(match hint {
                    Some(h) => format!("did you mean `{h}`?"),
                    None => "walls: plane, cylinder, mesh (box faces come from `domain box { walls = … }`)".into(),
                }));
                return None;
            }
        };
        let all: Vec<&str> = fields.iter().chain(common.iter()).copied().collect();
        let f = Fields::new(body, &what, owner, &all, &[], &mut self.diags);
        let material = f
            .name("material", Some("steel"), &mut self.diags)
            .and_then(|id| lookup_mat(self, &id));
        let geom = match kind.name.as_str() {
            "plane" => {
                let point = f.vec3("point", LENGTH, Some("(0, 0, 0) mm"), env, &mut self.diags);
                let normal = f
                    .vec3("normal", ONE, Some("(0, 0, 1)"), env, &mut self.diags)
                    .and_then(|n| self.unit_vec("normal", n, &f));
                Some(WallKind::Plane {
                    point: point?,
                    normal: normal?,
                })
            }
            "cylinder" => {
                let center = f.vec3("center", LENGTH, Some("(0, 0, 0) mm"), env, &mut self.diags);
                let axis = self.axis(&f, env);
                let radius = f.positive("radius", LENGTH, Some("50 mm"), env, &mut self.diags);
                let length = f.positive("length", LENGTH, None, env, &mut self.diags);
                let inside = f.boolean("inside", env, &mut self.diags).unwrap_or(true);
                Some(WallKind::Cylinder {
                    center: center?,
                    axis: axis?,
                    radius: radius?,
                    length,
                    inside,
                })
            }
            _ => {
                let file = f.string("file", Some("\"wall.stl\""), env, &mut self.diags);
                let scale = f
                    .num(
                        "scale",
                        ONE,
                        Bound::Excl(0.0),
                        Bound::None,
                        None,
                        env,
                        &mut self.diags,
                    )
                    .unwrap_or(1.0);
                let (p, span) = file?;
                self.file_exists(&p, span, "mesh file");
                Some(WallKind::Mesh {
                    path: self.resolve_path(&p).to_string_lossy().into_owned(),
                    scale,
                })
            }
        };
        let motion = match f.get("motion").map(|m| &m.value) {
            None => None,
            Some(Value::Ctor(k, b, _)) => match k.name.as_str() {
                "translate" => {
                    let mf = Fields::new(
                        b,
                        format!("the motion of {what}"),
                        k.span,
                        &["velocity"],
                        &[],
                        &mut self.diags,
                    );
                    mf.vec3(
                        "velocity",
                        VELOCITY,
                        Some("(0, 0, -0.1) m/s"),
                        env,
                        &mut self.diags,
                    )
                    .map(|v| Motion::Translate { velocity: v })
                }
                "rotate" => {
                    let mf = Fields::new(
                        b,
                        format!("the motion of {what}"),
                        k.span,
                        &["origin", "axis", "speed"],
                        &[],
                        &mut self.diags,
                    );
                    // A cylinder turns about its own axis unless told otherwise (a drum
                    // away from the world origin would orbit it); other walls about the
                    // world origin.
                    let own_axis = match &geom {
                        Some(WallKind::Cylinder { center, .. }) => *center,
                        _ => [0.0; 3],
                    };
                    let origin = mf
                        .vec3("origin", LENGTH, None, env, &mut self.diags)
                        .unwrap_or(own_axis);
                    let axis = self.axis(&mf, env);
                    self.no_hertz_for_turns(&mf, "speed", env);
                    let speed = mf.num(
                        "speed",
                        FREQ,
                        Bound::None,
                        Bound::None,
                        Some("30 rpm"),
                        env,
                        &mut self.diags,
                    );
                    match (axis, speed) {
                        (Some(axis), Some(omega)) => Some(Motion::Rotate {
                            origin,
                            axis,
                            omega,
                        }),
                        _ => None,
                    }
                }
                other => {
                    self.err(Diagnostic::error("E0207", format!("unknown motion `{other}`"), k.span, "").with_help("motions: `translate { velocity = … }`, `rotate { axis = z, speed = 30 rpm }`"));
                    None
                }
            },
            Some(v) => {
                self.err(Diagnostic::error(
                    "E0207",
                    "`motion` is `translate { … }` or `rotate { … }`",
                    v.span(),
                    "",
                ));
                None
            }
        };
        let remove_at = f.num(
            "remove_at",
            TIME,
            Bound::Incl(0.0),
            Bound::None,
            None,
            env,
            &mut self.diags,
        );
        let has_motion = motion.is_some();
        Some((
            Wall {
                name: w.name.name.clone(),
                kind: geom?,
                material: material?,
                motion,
                moving_from_start: has_motion,
                remove_at,
            },
            owner,
        ))
    }

    fn unit_vec(&mut self, key: &str, v: [f64; 3], f: &Fields) -> Option<[f64; 3]> {
        let n = norm(v);
        if n == 0.0 || !n.is_finite() {
            let span = f.get(key).map(|f| f.value.span()).unwrap_or(f.owner);
            self.err(Diagnostic::error(
                "E0301",
                format!("`{key}` must not be the zero vector"),
                span,
                "",
            ));
            return None;
        }
        Some([v[0] / n, v[1] / n, v[2] / n])
    }

    /// `axis = z` or `axis = (0, 0, 1)`.
    fn axis(&mut self, f: &Fields, env: &dyn Env) -> Option<[f64; 3]> {
        let Some(fl) = f.get("axis") else {
            f.missing("axis", "z", &mut self.diags);
            return None;
        };
        if let Value::Expr(Expr {
            kind: ExprKind::Var(id),
            ..
        }) = &fl.value
        {
            return match id.name.as_str() {
                "x" => Some([1.0, 0.0, 0.0]),
                "y" => Some([0.0, 1.0, 0.0]),
                "z" => Some([0.0, 0.0, 1.0]),
                _ => {
                    self.err(Diagnostic::error(
                        "E0207",
                        "an axis is `x`, `y`, `z` or a direction `(x, y, z)`",
                        id.span,
                        "",
                    ));
                    None
                }
            };
        }
        let v = f.vec3("axis", ONE, None, env, &mut self.diags)?;
        self.unit_vec("axis", v, f)
    }

    fn region(&mut self, f: &Fields, dom: &Domain, env: &dyn Env) -> Option<Aabb> {
        let Some(fl) = f.get("region") else {
            return Some(Aabb {
                min: dom.min,
                max: dom.max,
            });
        };
        match &fl.value {
            Value::Ctor(k, b, _) if k.name == "box" => {
                let rf = Fields::new(
                    b,
                    "the region",
                    k.span,
                    &["min", "max"],
                    &[],
                    &mut self.diags,
                );
                let min = rf.vec3("min", LENGTH, Some("(0, 0, 0) mm"), env, &mut self.diags)?;
                let max = rf.vec3("max", LENGTH, Some("(10, 10, 10) mm"), env, &mut self.diags)?;
                if (0..3).any(|i| max[i] <= min[i]) {
                    self.err(Diagnostic::error(
                        "E0301",
                        "the region's `max` must exceed its `min` along every axis",
                        b.span,
                        "",
                    ));
                    return None;
                }
                if (0..3).any(|i| min[i] < dom.min[i] - 1e-12 || max[i] > dom.max[i] + 1e-12) {
                    self.err(Diagnostic::error("E0305", "the region reaches outside the domain", b.span, "outside the domain").with_help("particles outside the domain are lost at once; keep the region inside `domain box`"));
                    return None;
                }
                Some(Aabb { min, max })
            }
            v => {
                self.err(Diagnostic::error(
                    "E0207",
                    "a region is `box { min = …, max = … }`",
                    v.span(),
                    "",
                ));
                None
            }
        }
    }

    fn placement(
        &mut self,
        f: &Fields,
        dom: &Domain,
        (radius, exact_bound): (f64, bool),
        volume: f64,
        env: &dyn Env,
        total: &mut u64,
    ) -> Option<Placement> {
        let blocks: Vec<&Block> = f.body.blocks().collect();
        if blocks.len() != 1 {
            let span = blocks.get(1).map(|b| b.kind.span).unwrap_or(f.owner);
            let msg = if blocks.is_empty() {
                format!("{} needs a placement", f.what)
            } else {
                format!("{} has more than one placement", f.what)
            };
            self.err(Diagnostic::error("E0205", msg, span, "").with_help("give exactly one of `lattice { … }`, `random { … }`, `pour { … }` or `file { path = \"…\" }`"));
            return None;
        }
        let b = blocks[0];
        let what = format!("the {} placement of {}", b.kind.name, f.what);
        let count_of = |c: &mut Ctx, pf: &Fields, total: &mut u64| -> Option<u64> {
            let n = pf.int("count", 0, MAX_PARTICLES, Some("1000"), env, &mut c.diags)?;
            *total = total.saturating_add(n);
            Some(n)
        };
        match b.kind.name.as_str() {
            "lattice" => {
                let pf = Fields::new(
                    &b.body,
                    &what,
                    b.kind.span,
                    &["spacing", "margin", "count", "region"],
                    &[],
                    &mut self.diags,
                );
                let spacing = pf.positive("spacing", LENGTH, Some("2.2 mm"), env, &mut self.diags);
                let margin = pf
                    .num(
                        "margin",
                        LENGTH,
                        Bound::Incl(0.0),
                        Bound::None,
                        None,
                        env,
                        &mut self.diags,
                    )
                    .unwrap_or(radius);
                let count = count_of(self, &pf, total);
                let region = self.region(&pf, dom, env);
                let (spacing, count, region) = (spacing?, count?, region?);
                let per_axis: Vec<u64> = (0..3)
                    .map(|i| {
                        let len = region.max[i] - region.min[i] - 2.0 * margin;
                        if len < 0.0 {
                            0
                        } else {
                            ((len / spacing + 1e-9).floor() as u64).saturating_add(1)
                        }
                    })
                    .collect();
                let capacity = per_axis.iter().fold(1u64, |a, b| a.saturating_mul(*b));
                if count > capacity {
                    let span = pf
                        .get("count")
                        .map(|f| f.value.span())
                        .unwrap_or(b.kind.span);
                    self.err(Diagnostic::error("E0303", format!("the lattice holds {capacity} particles ({} × {} × {}), fewer than the {count} asked for", per_axis[0], per_axis[1], per_axis[2]), span, "too many for the region")
                        .with_help("reduce `count` or `spacing`, or enlarge the region or the domain"));
                    return None;
                }
                // The engine refuses this (`Simulation::place_initial`): a site holds any
                // orientation only when the bounding spheres clear each other. Where the
                // radius here is the engine's exactly, so is the refusal; else a warning.
                if spacing < 2.0 * radius * (1.0 - 1e-12) && count > 1 {
                    let span = pf
                        .get("spacing")
                        .map(|f| f.value.span())
                        .unwrap_or(b.kind.span);
                    let help = format!(
                        "use a spacing of at least {} mm (and a margin of at least half that)",
                        fmt_num(2.0 * radius * 1e3)
                    );
                    if exact_bound {
                        self.err(Diagnostic::error("E0303", format!("lattice spacing {} mm is less than the particle's bounding diameter {} mm: particles would start overlapping", fmt_num(spacing * 1e3), fmt_num(2.0 * radius * 1e3)), span, "overlapping start")
                            .with_help(help));
                        return None;
                    }
                    self.err(Diagnostic::warning("W0101", format!("lattice spacing {} mm is less than the particle size {} mm: particles may start overlapping, and `run` refuses a spacing below the bounding diameter about the centre of mass", fmt_num(spacing * 1e3), fmt_num(2.0 * radius * 1e3)), span, "overlapping start")
                        .with_help(help));
                }
                Some(Placement::Lattice {
                    region,
                    spacing,
                    margin,
                    count,
                })
            }
            "random" | "pour" => {
                let mut keys = vec!["count", "region", "seed"];
                if b.kind.name == "pour" {
                    keys.extend(["rate", "start", "velocity"]);
                }
                let pf = Fields::new(&b.body, &what, b.kind.span, &keys, &[], &mut self.diags);
                let count = count_of(self, &pf, total);
                let region = self.region(&pf, dom, env);
                let seed = pf
                    .int("seed", 0, u64::MAX >> 11, None, env, &mut self.diags)
                    .unwrap_or(1);
                let (count, region) = (count?, region?);
                if b.kind.name == "random" {
                    // The engine places non-overlapping bounding spheres (any orientation
                    // then fits), so the jamming limit is on their volume, not the shape's
                    // (where the radius here is the engine's; else on the shape's volume).
                    // The engine keeps each bounding sphere wholly inside the region, and next
                    // to a face the packing thins: the room is the region less one radius
                    // along each axis (what `run` reaches then matches the random sequential
                    // addition figures below: in cubes of 10 to 80 radii, 38 % to 34 % of it,
                    // docs/performance.md).
                    let rv: f64 = (0..3)
                        .map(|i| (region.max[i] - region.min[i] - radius).max(0.0))
                        .product();
                    let bounding = if exact_bound {
                        4.0 / 3.0 * std::f64::consts::PI * radius.powi(3)
                    } else {
                        volume
                    };
                    let frac = if rv > 0.0 {
                        count as f64 * bounding / rv
                    } else {
                        f64::INFINITY
                    };
                    if frac > RSA_JAMMING {
                        let span = pf
                            .get("count")
                            .map(|f| f.value.span())
                            .unwrap_or(b.kind.span);
                        let what = if bounding > volume * (1.0 + 1e-9) {
                            "particles' bounding spheres"
                        } else {
                            "particles"
                        };
                        self.err(Diagnostic::error("E0303", format!("{count} {what} would fill {:.0} % of the region (less one radius along each axis); random placement jams at 38 %", (frac * 100.0).min(1e6)), span, "cannot be placed")
                            .with_help("random sequential addition stops near a volume fraction of 0.384 (Torquato et al. 2006), and places each particle's bounding sphere clear of the others and inside the region: use `pour`, a lattice, or a larger region"));
                        return None;
                    }
                    if frac > RSA_REACHED {
                        let span = pf
                            .get("count")
                            .map(|f| f.value.span())
                            .unwrap_or(b.kind.span);
                        self.err(Diagnostic::warning("W0102", format!("{count} particles would fill {:.0} % of the region (less one radius along each axis): `run` may not place them all", frac * 100.0), span, "near the random-placement limit")
                            .with_help("within its 200 attempts a particle, random sequential addition reaches about 34 % of a large region (38 % of a small one, where its 10 000 attempts more count for more): use `pour`, a lattice, or a larger region"));
                    }
                    Some(Placement::Random {
                        region,
                        count,
                        seed,
                    })
                } else {
                    self.no_turns_for_counts(&pf, "rate", env);
                    let rate = pf.positive("rate", FREQ, Some("1000 Hz"), env, &mut self.diags)?;
                    let start = pf
                        .num(
                            "start",
                            TIME,
                            Bound::Incl(0.0),
                            Bound::None,
                            None,
                            env,
                            &mut self.diags,
                        )
                        .unwrap_or(0.0);
                    let velocity = pf
                        .vec3("velocity", VELOCITY, None, env, &mut self.diags)
                        .unwrap_or([0.0; 3]);
                    Some(Placement::Pour {
                        region,
                        rate,
                        count,
                        start,
                        seed,
                        velocity,
                    })
                }
            }
            "file" => {
                let pf = Fields::new(&b.body, &what, b.kind.span, &["path"], &[], &mut self.diags);
                let (p, span) = pf.string("path", Some("\"state.txt\""), env, &mut self.diags)?;
                self.file_exists(&p, span, "particle file");
                // The file is read here as the run will read it, so that a malformed line or a
                // particle outside the domain is reported against the case, not at run time.
                let resolved = self.resolve_path(&p);
                if resolved.is_file() {
                    match dem_runtime::placement::read_particle_file(&resolved) {
                        Err(e) => {
                            let detail = match e {
                                dem_runtime::RuntimeError::Parse { line, message, .. } => {
                                    format!("line {line}: {message}")
                                }
                                other => other.to_string(),
                            };
                            self.err(
                                Diagnostic::error(
                                    "E0309",
                                    format!("cannot read particle file `{p}`: {detail}"),
                                    span,
                                    "malformed particle file",
                                )
                                .with_help("one particle per line: `x y z vx vy vz` or `x y z vx vy vz wx wy wz`, in SI units; `#` starts a comment"),
                            );
                            return None;
                        }
                        Ok(parts) => {
                            let outside = |x: [f64; 3]| {
                                (0..3).any(|a| {
                                    !dom.periodic[a] && (x[a] < dom.min[a] || x[a] > dom.max[a])
                                })
                            };
                            if let Some((k, q)) = parts
                                .iter()
                                .enumerate()
                                .find(|(_, q)| outside(q.pos.to_array()))
                            {
                                let x = q.pos.to_array();
                                self.err(
                                    Diagnostic::error(
                                        "E0305",
                                        format!(
                                            "particle {} of `{p}` ({} in all) lies outside the domain, at ({}, {}, {}) m",
                                            k + 1,
                                            parts.len(),
                                            fmt_num(x[0]),
                                            fmt_num(x[1]),
                                            fmt_num(x[2])
                                        ),
                                        span,
                                        "outside the domain",
                                    )
                                    .with_help("positions are read in metres; keep every centre inside `domain box`"),
                                );
                                return None;
                            }
                        }
                    }
                }
                Some(Placement::File {
                    path: self.resolve_path(&p).to_string_lossy().into_owned(),
                })
            }
            _ => None,
        }
    }

    /// Refuses `Hz` (and `kHz`, …) in the angular speed `key` of `f`. *Why:* a value in `Hz`
    /// is one per second, so `1 Hz` here would be 1 rad/s, where whoever writes it almost
    /// always means one turn a second (2π rad/s); the SI brochure keeps the hertz for
    /// periodic phenomena and rad/s for angular velocity (BIPM, SI Brochure, 9th ed., 2019,
    /// Table 4 and its notes).
    fn no_hertz_for_turns(&mut self, f: &Fields, key: &str, env: &dyn Env) {
        self.refuse_units(f, key, env, Refused::HertzForTurns);
    }

    /// Refuses the angle units (`rpm`, `rad`, `deg`) in the particle rate `key` of `f`: the
    /// mistake opposite to [`Checker::no_hertz_for_turns`]'s. `600 rpm` has the dimension of
    /// a rate, but it is 62.8 per second (2π rad a turn), not the 10 a second meant.
    fn no_turns_for_counts(&mut self, f: &Fields, key: &str, env: &dyn Env) {
        self.refuse_units(f, key, env, Refused::TurnsForCounts);
    }

    /// E0120 for a unit of the wrong kind in `key` of `f`, written directly or in the
    /// parameters it names (and their `--set` or study values).
    fn refuse_units(&mut self, f: &Fields, key: &str, env: &dyn Env, kind: Refused) {
        let bad = |u: &UnitFactor| match kind {
            Refused::HertzForTurns => u.symbol.ends_with("Hz"),
            Refused::TurnsForCounts => matches!(u.symbol.as_str(), "rpm" | "rad" | "deg"),
        };
        let (what, reads, help) = match kind {
            Refused::HertzForTurns => (
                "an angular speed",
                "would read as radians, not turns, per second",
                "write `rpm` or `rad/s`: one turn a second is `60 rpm` or `6.2832 rad/s`",
            ),
            Refused::TurnsForCounts => (
                "a rate of particles",
                "would count radians, 2π a turn, not particles",
                "write it in `Hz`: 600 a minute is `10 Hz`",
            ),
        };
        let label = match kind {
            Refused::HertzForTurns => "a frequency unit",
            Refused::TurnsForCounts => "an angle unit",
        };
        for u in f.unit_factors(key).into_iter().filter(|u| bad(u)) {
            self.err(
                Diagnostic::error(
                    "E0120",
                    format!("`{key}` is {what}: `{}` {reads}", u.symbol),
                    u.span,
                    label,
                )
                .with_help(help),
            );
        }
        // Through parameters (and their `--set` or study values), a chain of at most
        // MAX_PARAM_DEPTH names, each looked at once.
        let Some(value_span) = f.get(key).map(|fl| fl.value.span()) else {
            return;
        };
        let mut todo: Vec<(String, usize)> = f.names_in(key).into_iter().map(|n| (n, 0)).collect();
        let mut seen: Vec<String> = vec![];
        while let Some((name, depth)) = todo.pop() {
            if depth >= MAX_PARAM_DEPTH || seen.contains(&name) {
                continue;
            }
            seen.push(name.clone());
            let Some((e, overridden)) = env.param_expr(&name) else {
                continue;
            };
            let (mut units, mut names) = (vec![], vec![]);
            crate::fields::expr_parts(e, &mut units, &mut names);
            if let Some(u) = units.into_iter().find(|u| bad(u)) {
                let d = if overridden {
                    Diagnostic::error(
                        "E0120",
                        format!("`{key}` is {what}, and the value given to parameter `{name}` is in `{}`, which {reads}", u.symbol),
                        value_span,
                        format!("`{name}` is set in `{}`", u.symbol),
                    )
                } else {
                    Diagnostic::error(
                        "E0120",
                        format!("`{key}` is {what}, and parameter `{name}` is written in `{}`, which {reads}", u.symbol),
                        u.span,
                        label,
                    )
                    .with_label(value_span, format!("`{name}` used as {what}"))
                };
                self.err(d.with_help(help));
                return;
            }
            todo.extend(names.into_iter().map(|n| (n.name.clone(), depth + 1)));
        }
    }

    fn vector_init(&mut self, f: &Fields, key: &str, dim: Dim, env: &dyn Env) -> VectorInit {
        match f.get(key).map(|x| &x.value) {
            None => VectorInit::Fixed([0.0; 3]),
            Some(Value::Ctor(k, b, _)) if k.name == "random" => {
                let rf = Fields::new(
                    b,
                    format!("random `{key}`"),
                    k.span,
                    &["amplitude", "seed"],
                    &[],
                    &mut self.diags,
                );
                if dim == FREQ {
                    self.no_hertz_for_turns(&rf, "amplitude", env);
                }
                let unit = if dim == FREQ {
                    "rad/s".into()
                } else {
                    dim.si()
                };
                let amplitude = rf
                    .num(
                        "amplitude",
                        dim,
                        Bound::Incl(0.0),
                        Bound::None,
                        Some(&format!("0.05 {unit}")),
                        env,
                        &mut self.diags,
                    )
                    .unwrap_or(0.0);
                let seed = rf
                    .int("seed", 0, u64::MAX >> 11, None, env, &mut self.diags)
                    .unwrap_or(1);
                VectorInit::Random { amplitude, seed }
            }
            Some(Value::Ctor(k, _, _)) => {
                self.err(Diagnostic::error(
                    "E0207",
                    format!("`{key}` is a vector or `random {{ amplitude = …, seed = … }}`"),
                    k.span,
                    "",
                ));
                VectorInit::Fixed([0.0; 3])
            }
            Some(_) => VectorInit::Fixed(
                f.vec3(key, dim, None, env, &mut self.diags)
                    .unwrap_or([0.0; 3]),
            ),
        }
    }

    fn orientation(&mut self, f: &Fields, env: &dyn Env) -> OrientationInit {
        match f.get("orientation").map(|x| &x.value) {
            None => OrientationInit::Fixed([1.0, 0.0, 0.0, 0.0]),
            Some(Value::Ctor(k, b, _)) if k.name == "random" => {
                let rf = Fields::new(
                    b,
                    "random `orientation`",
                    k.span,
                    &["seed"],
                    &[],
                    &mut self.diags,
                );
                let seed = rf
                    .int("seed", 0, u64::MAX >> 11, None, env, &mut self.diags)
                    .unwrap_or(1);
                OrientationInit::Random { seed }
            }
            Some(_) => match f.tuple("orientation", 4, ONE, None, env, &mut self.diags) {
                Some(q) => {
                    let n = (q.iter().map(|x| x * x).sum::<f64>()).sqrt();
                    if n == 0.0 {
                        let span = f
                            .get("orientation")
                            .map(|x| x.value.span())
                            .unwrap_or(f.owner);
                        self.err(Diagnostic::error(
                            "E0301",
                            "an orientation quaternion must not be zero",
                            span,
                            "",
                        ));
                        OrientationInit::Fixed([1.0, 0.0, 0.0, 0.0])
                    } else {
                        OrientationInit::Fixed([q[0] / n, q[1] / n, q[2] / n, q[3] / n])
                    }
                }
                None => OrientationInit::Fixed([1.0, 0.0, 0.0, 0.0]),
            },
        }
    }

    fn fluid(&mut self, fl: &Named<&Decl>, env: &dyn Env) -> Option<Fluid> {
        let body = fl.item.body.as_ref()?;
        let what = format!("fluid `{}`", fl.name.name);
        let f = Fields::new(
            body,
            &what,
            decl_span(fl.item),
            &["density", "viscosity", "cells"],
            &["inlet", "outlet", "wall", "slip"],
            &mut self.diags,
        );
        let density = f.positive("density", DENSITY, Some("1.2 kg/m^3"), env, &mut self.diags);
        let viscosity = f.positive(
            "viscosity",
            VISCOSITY,
            Some("1.8e-5 Pa*s"),
            env,
            &mut self.diags,
        );
        let cells = match f.value("cells", env, &mut self.diags) {
            None => {
                if f.get("cells").is_none() {
                    f.missing("cells", "(12, 12, 60)", &mut self.diags);
                }
                None
            }
            Some((v, span)) => {
                let t = to_tuple("cells", &what, &v, span, 3, ONE, &mut self.diags);
                t.and_then(|t| {
                    let mut c = [0u32; 3];
                    for i in 0..3 {
                        if t[i].fract() != 0.0 || t[i] < 1.0 || t[i] > u32::MAX as f64 {
                            self.err(Diagnostic::error(
                                "E0301",
                                "grid cells are whole numbers ≥ 1",
                                span,
                                "",
                            ));
                            return None;
                        }
                        c[i] = t[i] as u32;
                    }
                    let total = c.iter().fold(1u64, |a, b| a.saturating_mul(*b as u64));
                    if total > MAX_CELLS {
                        self.err(Diagnostic::error(
                            "E0302",
                            format!(
                                "the grid has {} cells, more than the limit of {}",
                                fmt_num(total as f64),
                                fmt_num(MAX_CELLS as f64)
                            ),
                            span,
                            "too many",
                        ));
                        return None;
                    }
                    Some(c)
                })
            }
        };
        let mut boundaries = vec![];
        let mut faces_seen: HashMap<&str, Span> = HashMap::new();
        for b in body.blocks() {
            let face_name = b.name.as_ref().map(|n| n.name.as_str()).unwrap_or("");
            let face = match face_name {
                "x_min" => Face::XMin,
                "x_max" => Face::XMax,
                "y_min" => Face::YMin,
                "y_max" => Face::YMax,
                "z_min" => Face::ZMin,
                "z_max" => Face::ZMax,
                _ => {
                    let span = b.name.as_ref().map(|n| n.span).unwrap_or(b.kind.span);
                    let hint = did_you_mean(
                        face_name,
                        ["x_min", "x_max", "y_min", "y_max", "z_min", "z_max"],
                    );
                    self.err(Diagnostic::error("E0207", format!("`{}` needs a box face", b.kind.name), span, "not a face").with_help(match hint {
                        Some(h) => format!("did you mean `{h}`?"),
                        None => format!("faces: x_min, x_max, y_min, y_max, z_min, z_max (`{} z_min {{ … }}`)", b.kind.name),
                    }));
                    continue;
                }
            };
            if let Some(prev) = faces_seen.insert(face_name, b.span) {
                self.err(
                    Diagnostic::error(
                        "E0206",
                        format!("face `{face_name}` has two boundary conditions"),
                        b.span,
                        "second",
                    )
                    .with_label(prev, "first"),
                );
                continue;
            }
            let bwhat = format!("the {} at {face_name}", b.kind.name);
            let kind = match b.kind.name.as_str() {
                "inlet" => {
                    let bf = Fields::new(
                        &b.body,
                        &bwhat,
                        b.kind.span,
                        &["velocity"],
                        &[],
                        &mut self.diags,
                    );
                    bf.vec3(
                        "velocity",
                        VELOCITY,
                        Some("(0, 0, 1.5) m/s"),
                        env,
                        &mut self.diags,
                    )
                    .map(|v| FluidBoundaryKind::Inlet { velocity: v })
                }
                "outlet" => {
                    let bf = Fields::new(
                        &b.body,
                        &bwhat,
                        b.kind.span,
                        &["pressure"],
                        &[],
                        &mut self.diags,
                    );
                    Some(FluidBoundaryKind::Outlet {
                        pressure: bf
                            .num(
                                "pressure",
                                PRESSURE,
                                Bound::None,
                                Bound::None,
                                None,
                                env,
                                &mut self.diags,
                            )
                            .unwrap_or(0.0),
                    })
                }
                "wall" => {
                    Fields::new(&b.body, &bwhat, b.kind.span, &[], &[], &mut self.diags);
                    Some(FluidBoundaryKind::Wall)
                }
                _ => {
                    Fields::new(&b.body, &bwhat, b.kind.span, &[], &[], &mut self.diags);
                    Some(FluidBoundaryKind::Slip)
                }
            };
            if let Some(kind) = kind {
                boundaries.push(FluidBoundary { face, kind });
            }
        }
        Some(Fluid {
            name: fl.name.name.clone(),
            density: density?,
            viscosity: viscosity?,
            cells: cells?,
            boundaries,
        })
    }

    fn schedule(
        &mut self,
        s: Option<&dem_grammar::ast::Schedule>,
        env: &dyn Env,
        wall_index: &HashMap<String, usize>,
        wall_names: &[String],
        walls: &mut [Wall],
    ) -> Option<dem_runtime::scene::Schedule> {
        let Some(s) = s else {
            self.err(
                Diagnostic::error("E0601", "the case has no schedule", Span::new(0, 0), "")
                    .with_help("add `schedule { dt = 10 us; run 0.1 s }`"),
            );
            return None;
        };
        let time = |c: &mut Ctx, e: &Expr, what: &str, lo: Bound| -> Option<f64> {
            match eval(e, env) {
                Ok(CVal::Num(x, d)) if d == TIME || (x == 0.0 && d.is_none()) => {
                    check_range(what, (x, TIME), lo, Bound::None, e.span, &mut c.diags)?;
                    Some(x)
                }
                Ok(CVal::Num(_, d)) => {
                    c.err(wrong_dim(what, "the schedule", TIME, d, e.span));
                    None
                }
                Ok(v) => {
                    c.err(Diagnostic::error(
                        "E0207",
                        format!("`{what}` must be a time, not {}", v.describe()),
                        e.span,
                        "",
                    ));
                    None
                }
                Err(d) => {
                    c.err(d);
                    None
                }
            }
        };
        let mut dt = None;
        let mut dt_span = None;
        let mut end = 0.0;
        let mut runs = 0;
        let mut last_run = None;
        // Each `at` statement's time and span (for W0201).
        let mut at_spans: Vec<(f64, Span)> = vec![];
        let mut events = vec![];
        let mut outputs = vec![];
        for st in &s.stmts {
            match st {
                SchedStmt::Dt { value, span } => {
                    if let Some(prev) = dt_span {
                        self.err(
                            Diagnostic::error(
                                "E0206",
                                "the schedule sets `dt` twice",
                                *span,
                                "second",
                            )
                            .with_label(prev, "first"),
                        );
                        continue;
                    }
                    dt_span = Some(*span);
                    if matches!(&value.kind, ExprKind::Var(id) if id.name == "auto")
                        && env
                            .lookup(&Ident {
                                name: "auto".into(),
                                span: value.span,
                            })
                            .is_none()
                    {
                        dt = Some(TimeStep::Auto);
                    } else if let Some(x) = time(self, value, "dt", Bound::Excl(0.0)) {
                        dt = Some(TimeStep::Fixed(x));
                    }
                }
                SchedStmt::Run { duration, span } => {
                    runs += 1;
                    last_run = Some(*span);
                    if let Some(x) = time(self, duration, "run", Bound::Excl(0.0)) {
                        end += x;
                    }
                }
                SchedStmt::Timed {
                    when,
                    time: te,
                    actions,
                    span,
                } => {
                    let lo = if *when == When::Every {
                        Bound::Excl(0.0)
                    } else {
                        Bound::Incl(0.0)
                    };
                    let Some(t) = time(
                        self,
                        te,
                        if *when == When::Every { "every" } else { "at" },
                        lo,
                    ) else {
                        continue;
                    };
                    if *when == When::At {
                        at_spans.push((t, *span));
                    }
                    for a in actions {
                        self.action(
                            a,
                            *when,
                            t,
                            &mut events,
                            &mut outputs,
                            wall_index,
                            wall_names,
                            walls,
                        );
                    }
                }
            }
        }
        if runs == 0 {
            self.err(
                Diagnostic::error("E0601", "the schedule never runs", s.span, "no `run`")
                    .with_help("add `run 0.1 s`"),
            );
        }
        if dt_span.is_none() {
            self.err(
                Diagnostic::error("E0605", "the schedule has no time step", s.span, "no `dt`")
                    .with_help("add `dt = 10 us` or `dt = auto`"),
            );
        }
        if let Some(TimeStep::Fixed(x)) = dt {
            if end > 0.0 && end / x > 1e12 {
                self.err(Diagnostic::error(
                    "E0302",
                    format!("the schedule needs {} steps", fmt_num(end / x)),
                    s.span,
                    "too many steps",
                ));
            } else if end > 0.0 {
                // The engine takes ⌈end/dt − 10⁻⁶⌉ steps (`Simulation::run_schedule`); said
                // when that runs more than 1 % past the end (a run of under a hundred steps:
                // longer ones end within a step, which no result notices).
                let steps = (end / x - 1e-6).ceil().max(0.0);
                if steps * x - end > 0.01 * end {
                    let d = Diagnostic::warning(
                        "W0202",
                        format!(
                            "the run ({} s) is not a whole number of steps of dt = {} s: it runs {} step{}, to {} s",
                            fmt_num(end),
                            fmt_num(x),
                            fmt_num(steps),
                            if steps == 1.0 { "" } else { "s" },
                            fmt_num(steps * x)
                        ),
                        last_run.unwrap_or(s.span),
                        "rounded up to whole steps",
                    );
                    let d = match dt_span {
                        Some(sp) => d.with_label(sp, "the time step"),
                        None => d,
                    };
                    self.err(d.with_help("make the run a multiple of dt, or dt a divisor of it"));
                }
            }
        }
        for (t, span) in &at_spans {
            if *t > end && runs > 0 {
                self.err(Diagnostic::warning(
                    "W0201",
                    format!(
                        "an event at {} s is after the end of the run ({} s)",
                        fmt_num(*t),
                        fmt_num(end)
                    ),
                    *span,
                    "never happens",
                ));
            }
        }
        // Events that start motions mean the wall waits until then.
        for e in &events {
            if let EventAction::StartMotion(w) = e.action {
                if let Some(wall) = walls.get_mut(w) {
                    wall.moving_from_start = false;
                }
            }
            if let EventAction::RemoveWall(w) = e.action {
                if let Some(wall) = walls.get_mut(w) {
                    wall.remove_at = Some(wall.remove_at.map_or(e.time, |t: f64| t.min(e.time)));
                }
            }
        }
        events.sort_by(|a, b| a.time.total_cmp(&b.time));
        Some(dem_runtime::scene::Schedule {
            dt: dt?,
            end_time: end,
            events,
            outputs,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn action(
        &mut self,
        a: &Action,
        when: When,
        t: f64,
        events: &mut Vec<Event>,
        outputs: &mut Vec<Output>,
        wall_index: &HashMap<String, usize>,
        wall_names: &[String],
        walls: &[Wall],
    ) {
        let verbs = ["write", "record", "checkpoint", "remove", "start", "stop"];
        let verb = a.verb.name.as_str();
        let timed_only = matches!(verb, "remove" | "start" | "stop");
        let periodic_only = matches!(verb, "write" | "record" | "checkpoint");
        if !verbs.contains(&verb) {
            let hint = did_you_mean(verb, verbs.iter().copied());
            self.err(Diagnostic::error("E0602", format!("unknown action `{verb}`"), a.verb.span, "not an action").with_help(match hint {
                Some(h) => format!("did you mean `{h}`?"),
                None => "actions: write vtk \"…\", record q, … -> \"….csv\", checkpoint \"…\", remove WALL, start WALL, stop WALL".into(),
            }));
            return;
        }
        if timed_only && when == When::Every {
            self.err(Diagnostic::error(
                "E0602",
                format!("`{verb}` happens once: use `at`, not `every`"),
                a.verb.span,
                "",
            ));
            return;
        }
        if periodic_only && when == When::At {
            self.err(Diagnostic::error(
                "E0602",
                format!("`{verb}` is an output: use `every INTERVAL: {verb} …`"),
                a.verb.span,
                "",
            ));
            return;
        }
        let need_path = |c: &mut Ctx, ex: &str| -> Option<String> {
            match &a.path {
                Some((p, span)) => {
                    if p.is_empty() || p.contains('\0') {
                        c.err(Diagnostic::error(
                            "E0207",
                            "an output path must not be empty",
                            *span,
                            "",
                        ));
                        return None;
                    }
                    if p.starts_with('/') || p.split(['/', '\\']).any(|part| part == "..") {
                        c.err(
                            Diagnostic::error(
                                "E0207",
                                "an output path must stay inside the output folder",
                                *span,
                                "leaves the output folder",
                            )
                            .with_help("write a path relative to the output folder, without `..`; choose the folder with `dem run --out DIR`"),
                        );
                        return None;
                    }
                    let file = match verb {
                        "write" => format!("{p}.pvd"),
                        "checkpoint" => format!("{p}.ckpt"),
                        _ => p.clone(),
                    };
                    c.claim_output(&file, *span);
                    Some(p.clone())
                }
                None => {
                    c.err(
                        Diagnostic::error(
                            "E0205",
                            format!("`{verb}` needs a path"),
                            a.span,
                            "no path",
                        )
                        .with_help(format!("write `{ex}`")),
                    );
                    None
                }
            }
        };
        match verb {
            "write" => {
                match a.args.as_slice() {
                    [f] if f.name == "vtk" => {}
                    [f] => {
                        self.err(Diagnostic::error("E0602", format!("unknown output format `{}`", f.name), f.span, "").with_help("`write vtk \"prefix\"` writes VTK XML frames for ParaView; use `record` for CSV"));
                        return;
                    }
                    _ => {
                        self.err(
                            Diagnostic::error("E0602", "`write` takes one format", a.span, "")
                                .with_help("write `write vtk \"out/frames\"`"),
                        );
                        return;
                    }
                }
                if let Some(path) = need_path(self, "write vtk \"frames\"") {
                    outputs.push(Output {
                        every: t,
                        kind: OutputKind::Vtk { path },
                    });
                }
            }
            "record" => {
                if a.args.is_empty() {
                    self.err(
                        Diagnostic::error("E0205", "`record` needs quantities", a.span, "")
                            .with_help("write `record kinetic_energy, contacts -> \"series.csv\"`"),
                    );
                    return;
                }
                let mut q = vec![];
                for arg in &a.args {
                    if RECORD_QUANTITIES.iter().any(|(n, _)| *n == arg.name) {
                        q.push(arg.name.clone());
                    } else {
                        let hint =
                            did_you_mean(&arg.name, RECORD_QUANTITIES.iter().map(|(n, _)| *n));
                        self.err(
                            Diagnostic::error(
                                "E0603",
                                format!("unknown quantity `{}`", arg.name),
                                arg.span,
                                "cannot be recorded",
                            )
                            .with_help(match hint {
                                Some(h) => format!("did you mean `{h}`?"),
                                None => format!(
                                    "quantities: {}",
                                    RECORD_QUANTITIES
                                        .iter()
                                        .map(|(n, _)| *n)
                                        .collect::<Vec<_>>()
                                        .join(", ")
                                ),
                            }),
                        );
                    }
                }
                if let Some(path) = need_path(self, "record kinetic_energy -> \"series.csv\"") {
                    if q.len() == a.args.len() {
                        outputs.push(Output {
                            every: t,
                            kind: OutputKind::Record {
                                quantities: q,
                                path,
                            },
                        });
                    }
                }
            }
            "checkpoint" => {
                if let Some(path) = need_path(self, "checkpoint \"restart\"") {
                    outputs.push(Output {
                        every: t,
                        kind: OutputKind::Checkpoint { path },
                    });
                }
            }
            _ => {
                let [w] = a.args.as_slice() else {
                    self.err(
                        Diagnostic::error("E0602", format!("`{verb}` takes one wall"), a.span, "")
                            .with_help(format!("write `at 0.5 s: {verb} gate`")),
                    );
                    return;
                };
                let Some(&wi) = wall_index.get(&w.name) else {
                    self.unknown_ref(
                        "wall",
                        w,
                        wall_names,
                        &format!("wall {} = plane {{ … }}", w.name),
                    );
                    return;
                };
                if verb != "remove" && walls.get(wi).is_some_and(|x| x.motion.is_none()) {
                    self.err(
                        Diagnostic::error(
                            "E0602",
                            format!("wall `{}` has no motion to {verb}", w.name),
                            w.span,
                            "",
                        )
                        .with_help("give the wall `motion = rotate { … }` or `translate { … }`"),
                    );
                    return;
                }
                let action = match verb {
                    "remove" => EventAction::RemoveWall(wi),
                    "start" => EventAction::StartMotion(wi),
                    _ => EventAction::StopMotion(wi),
                };
                if verb == "remove" {
                    // Removed already: by an earlier `remove`, or by the wall's `remove_at`.
                    let earlier = events
                        .iter()
                        .find(|e| e.action == action)
                        .map(|e| e.time)
                        .or_else(|| walls.get(wi).and_then(|x| x.remove_at));
                    if let Some(t0) = earlier {
                        self.err(
                            Diagnostic::warning(
                                "W0203",
                                format!(
                                    "wall `{}` is removed twice (at {} s and at {} s); it is gone after the first",
                                    w.name,
                                    fmt_num(t0.min(t)),
                                    fmt_num(t0.max(t))
                                ),
                                w.span,
                                "removed again",
                            )
                            .with_help("remove it once: a removed wall does not come back"),
                        );
                    }
                }
                events.push(Event { time: t, action });
            }
        }
    }

    fn study(&mut self, s: &Named<&Decl>, params: &[&Decl], env: &dyn Env) {
        let Some(body) = &s.item.body else { return };
        let what = format!("study `{}`", s.name.name);
        let f = Fields::new(
            body,
            &what,
            decl_span(s.item),
            &["measure"],
            &["vary", "chart"],
            &mut self.diags,
        );
        let pnames: Vec<String> = params
            .iter()
            .filter_map(|d| d.name.as_ref().map(|n| n.name.clone()))
            .collect();
        let mut varied: Vec<String> = vec![];
        for v in f.blocks("vary") {
            for fl in v.body.fields() {
                if !pnames.contains(&fl.key.name) {
                    self.unknown_ref(
                        "parameter",
                        &fl.key,
                        &pnames,
                        &format!("param {} = …", fl.key.name),
                    );
                    continue;
                }
                let declared = env.lookup(&fl.key).and_then(|r| r.ok());
                match &fl.value {
                    Value::List(items, _) if !items.is_empty() => {
                        for it in items {
                            if let Value::Expr(e) = it {
                                match (eval(e, env), &declared) {
                                    (Ok(val), Some(dv)) if !same_kind(&val, dv) => {
                                        self.err(Diagnostic::error(
                                            "E0111",
                                            format!(
                                                "`{}` is {}, but this value is {}",
                                                fl.key.name,
                                                dv.describe(),
                                                val.describe()
                                            ),
                                            e.span,
                                            "",
                                        ));
                                    }
                                    (Err(d), _) => self.err(d),
                                    _ => {}
                                }
                            }
                        }
                        varied.push(fl.key.name.clone());
                    }
                    v => self.err(
                        Diagnostic::error(
                            "E0207",
                            "a varied parameter takes a list of values",
                            v.span(),
                            "",
                        )
                        .with_help(format!("write `{} = [a, b, c]`", fl.key.name)),
                    ),
                }
            }
            for b in v.body.blocks() {
                self.err(Diagnostic::error(
                    "E0207",
                    "`vary` holds `param = [values]` fields",
                    b.span,
                    "",
                ));
            }
        }
        if varied.is_empty() {
            self.err(
                Diagnostic::error(
                    "E0205",
                    format!("{what} varies nothing"),
                    decl_span(s.item),
                    "",
                )
                .with_help("add `vary { restitution = [0.2, 0.5, 0.8] }`"),
            );
        }
        let mut measures: Vec<String> = vec![];
        if let Some(m) = f.get("measure") {
            let items: Vec<&Value> = match &m.value {
                Value::List(items, _) => items.iter().collect(),
                v => vec![v],
            };
            for it in items {
                match it {
                    Value::Expr(Expr {
                        kind: ExprKind::Var(id),
                        ..
                    }) => {
                        if MEASURES.contains(&id.name.as_str()) {
                            measures.push(id.name.clone());
                        } else {
                            let hint = did_you_mean(&id.name, MEASURES.iter().copied());
                            self.err(
                                Diagnostic::error(
                                    "E0603",
                                    format!("unknown measure `{}`", id.name),
                                    id.span,
                                    "",
                                )
                                .with_help(match hint {
                                    Some(h) => format!("did you mean `{h}`?"),
                                    None => format!("measures: {}", MEASURES.join(", ")),
                                }),
                            );
                        }
                    }
                    v => self.err(Diagnostic::error(
                        "E0207",
                        "a measure is a name",
                        v.span(),
                        "",
                    )),
                }
            }
        } else {
            f.missing("measure", "[kinetic_energy_final_j]", &mut self.diags);
        }
        for ch in f.blocks("chart") {
            let cf = Fields::new(
                &ch.body,
                format!("chart of {what}"),
                ch.kind.span,
                &["x", "y", "file", "log_x", "log_y"],
                &[],
                &mut self.diags,
            );
            if let Some(x) = cf.name("x", Some("restitution"), &mut self.diags) {
                if !varied.contains(&x.name) {
                    self.err(
                        Diagnostic::error(
                            "E0203",
                            format!(
                                "the chart's `x` must be a varied parameter; `{}` is not varied",
                                x.name
                            ),
                            x.span,
                            "",
                        )
                        .with_help(format!("varied: {}", varied.join(", "))),
                    );
                }
            }
            if let Some(y) = cf.name("y", Some("kinetic_energy_final_j"), &mut self.diags) {
                if !measures.contains(&y.name) {
                    self.err(Diagnostic::error(
                        "E0203",
                        format!(
                            "the chart's `y` must be a measure of the study; `{}` is not measured",
                            y.name
                        ),
                        y.span,
                        "",
                    ));
                }
            }
            cf.string("file", Some("\"chart.svg\""), env, &mut self.diags);
            cf.boolean("log_x", env, &mut self.diags);
            cf.boolean("log_y", env, &mut self.diags);
        }
    }
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn placeholder(l: &Law) -> CheckedLaw {
    CheckedLaw {
        name: l.name.name.clone(),
        kind: LawKind::from_name(&l.kind.name).unwrap_or(LawKind::Contact),
        params: vec![],
        states: vec![],
        reads: BTreeSet::new(),
        writes: BTreeSet::new(),
        ast: l.clone(),
    }
}

/// Reads the vertices of an STL file (binary or ASCII), deduplicated.
pub fn read_stl_vertices(path: &Path) -> Result<Vec<[f64; 3]>, String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let mut out: Vec<[f64; 3]> = vec![];
    let is_ascii = bytes.starts_with(b"solid")
        && std::str::from_utf8(&bytes)
            .map(|s| s.contains("facet"))
            .unwrap_or(false);
    if is_ascii {
        let text = std::str::from_utf8(&bytes).map_err(|e| e.to_string())?;
        for (ln, line) in text.lines().enumerate() {
            let mut it = line.split_whitespace();
            if it.next() == Some("vertex") {
                let v: Vec<f64> = it
                    .map(|t| t.parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| format!("line {}: bad vertex", ln + 1))?;
                if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                    return Err(format!(
                        "line {}: a vertex has three finite coordinates",
                        ln + 1
                    ));
                }
                out.push([v[0], v[1], v[2]]);
            }
        }
    } else {
        if bytes.len() < 84 {
            return Err("too short for a binary STL".into());
        }
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if bytes.len() < 84 + n.saturating_mul(50) {
            return Err(format!(
                "binary STL announces {n} triangles but holds fewer"
            ));
        }
        for t in 0..n {
            let base = 84 + t * 50 + 12;
            for k in 0..3 {
                let mut v = [0.0; 3];
                for (j, x) in v.iter_mut().enumerate() {
                    let o = base + k * 12 + j * 4;
                    *x = f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]])
                        as f64;
                }
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(format!("triangle {t} has a non-finite coordinate"));
                }
                out.push(v);
            }
        }
    }
    out.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    out.dedup();
    Ok(out)
}

//! Planning: the reductions the compiler applies to a scene (model no more than it needs), the
//! pipeline it chose, and the static stability checks of `dem plan` — the time step against the
//! Rayleigh and Hertz times of every particle group, the overlap the materials allow at the
//! expected impact speed, and clumps whose spheres overlap so much they are over-stiff.
//!
//! The measured half of `dem plan` (a probe run: step cost, neighbour-list rebuilds, memory)
//! is done by the program with the runtime; this module has no dependency on running.

use crate::kernels::LawInfo;
use crate::timestep::{rayleigh_time, smallest_radius, AUTO_FRACTION};
use dem_grammar::ast::{File, Item, SchedStmt, Span};
use dem_grammar::Diagnostic;
use dem_runtime::scene::{Placement, Scene, ShapeKind, TimeStep, VectorInit};
use serde::Serialize;

/// Above this fraction of the Rayleigh time a step warns (LIGGGHTS `check/timestep/gran`
/// uses 20 %; issue 6).
pub const RAYLEIGH_WARN: f64 = 0.2;
/// Above this fraction of the Hertz contact time a step warns: a collision resolved in fewer
/// than ten steps loses its force peak (Chung & Ooi 2011 resolve tests 1–3 with ≥ 50).
pub const HERTZ_WARN: f64 = 0.1;
/// `dt = auto` takes at most this fraction of the Hertz contact time (≥ 20 steps a collision),
/// besides [`AUTO_FRACTION`] of the Rayleigh time.
pub const AUTO_HERTZ_FRACTION: f64 = 0.05;
/// Above this overlap (fraction of the radius) at the expected impact speed, the material is
/// too soft for the scene: Hertz theory and the contact geometry assume small overlaps.
pub const OVERLAP_WARN: f64 = 0.05;
/// Two spheres of a clump closer than this fraction of their radius sum overlap so much that
/// a contact through both stiffens the clump (Kruggel-Emden et al. 2008).
pub const CLUMP_OVERLAP_WARN: f64 = 0.5;

/// Largest aspect ratio (longest over shortest semi-axis) of an ellipsoid or superquadric
/// for which the contact is tested (runtime `geometry::contact_sq`); W0308 beyond.
pub const EXACT_ASPECT_LIMIT: f64 = 5.0;

/// Largest blockiness for which the superquadric contact is tested; W0308 beyond.
pub const EXACT_BLOCKINESS_LIMIT: f64 = 8.0;

/// W0310 above this many polyhedron vertices: the cost of its contacts grows with the vertex
/// and face counts (`examples/poly_sat.rs -- round`, docs/performance.md).
pub const POLY_VERTS_WARN: usize = 64;

/// One simplification the compiler made, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reduction {
    /// What was reduced.
    pub what: String,
    /// Why it is exact.
    pub why: String,
}

/// Applies the exact reductions to a scene: a clump of one sphere at its origin is a sphere;
/// a superquadric of blockiness (2, 2) is an ellipsoid; an ellipsoid with three equal
/// semi-axes is a sphere. Returns what was done.
pub fn reduce(scene: &mut Scene) -> Vec<Reduction> {
    let mut out = vec![];
    // `clump_of(base, N)` becomes the explicit clump of its N fitted spheres.
    let bases: Vec<ShapeKind> = scene.shapes.iter().map(|s| s.kind.clone()).collect();
    for sh in &mut scene.shapes {
        if let ShapeKind::ClumpOf { base, spheres } = sh.kind {
            let Some(Ok(exact)) = bases
                .get(base)
                .and_then(dem_runtime::geometry::ConvexShape::from_kind)
            else {
                continue;
            };
            if let Ok(fit) = dem_runtime::geometry::multisphere::clump_of(&exact, spheres as usize)
            {
                out.push(Reduction {
                    what: format!("shape {}", sh.name),
                    why: format!(
                        "clump_of: {spheres} spheres on the longest axis, each the largest inscribed at its centre (Favier et al. 1999); volume {:+.2} %, moments of inertia {:.2} % off the exact shape",
                        fit.volume_error * 100.0,
                        fit.inertia_error * 100.0
                    ),
                });
                sh.kind = ShapeKind::Clump {
                    spheres: fit
                        .spheres
                        .iter()
                        .map(|(c, r)| dem_runtime::scene::ClumpSphere {
                            center: c.to_array(),
                            radius: *r,
                        })
                        .collect(),
                };
            }
        }
    }
    for sh in &mut scene.shapes {
        let new = match &sh.kind {
            ShapeKind::Clump { spheres } if spheres.len() == 1 && spheres[0].center == [0.0; 3] => {
                Some((
                    ShapeKind::Sphere {
                        radius: spheres[0].radius,
                    },
                    "a clump of one sphere at its origin is that sphere",
                ))
            }
            ShapeKind::Superquadric {
                semi_axes,
                blockiness,
            } if *blockiness == [2.0, 2.0] => Some((
                ShapeKind::Ellipsoid {
                    semi_axes: *semi_axes,
                },
                "a superquadric of blockiness (2, 2) is exactly an ellipsoid (review eq. 2)",
            )),
            _ => None,
        };
        if let Some((k, why)) = new {
            out.push(Reduction {
                what: format!("shape {}", sh.name),
                why: why.into(),
            });
            sh.kind = k;
        }
        if let ShapeKind::Ellipsoid { semi_axes } = sh.kind {
            if semi_axes[0] == semi_axes[1] && semi_axes[1] == semi_axes[2] {
                sh.kind = ShapeKind::Sphere {
                    radius: semi_axes[0],
                };
                out.push(Reduction {
                    what: format!("shape {}", sh.name),
                    why: "an ellipsoid with three equal semi-axes is a sphere".into(),
                });
            }
        }
    }
    out
}

/// The critical times of one particle group.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimeRow {
    /// Group name.
    pub group: String,
    /// Material name.
    pub material: String,
    /// Shape name.
    pub shape: String,
    /// Smallest contact radius of the shape, m.
    pub radius_m: f64,
    /// Rayleigh time of that radius, s.
    pub rayleigh_s: f64,
    /// Expected largest impact speed, m/s.
    pub impact_speed_m_s: f64,
    /// Hertz contact time of two such spheres at that speed, s.
    pub hertz_s: f64,
    /// dt / Rayleigh time.
    pub dt_over_rayleigh: f64,
    /// dt / Hertz time.
    pub dt_over_hertz: f64,
    /// Largest Hertz overlap at the impact speed, over the radius.
    pub impact_overlap_ratio: f64,
}

/// The time-step report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimeStepReport {
    /// The step, s.
    pub dt_s: f64,
    /// Whether it was chosen by `dt = auto`.
    pub auto: bool,
    /// How `auto` chose (or would choose) it.
    pub rule: String,
    /// One row per particle group.
    pub groups: Vec<TimeRow>,
}

/// The Hertz contact time of two identical spheres (radius `r`, density `rho`, Young's modulus
/// `e`, Poisson ratio `nu`) colliding head-on at `v` (Johnson 1985; LIGGGHTS
/// `check/timestep/gran`): t = 2.87 (m*² / (R* E*² v))^(1/5), m* = m/2, R* = r/2,
/// E* = E / (2(1 − ν²)).
pub fn hertz_time(r: f64, rho: f64, e: f64, nu: f64, v: f64) -> f64 {
    let (m, rs, es) = reduced(r, rho, e, nu);
    2.87 * (m * m / (rs * es * es * v)).powf(0.2)
}

/// The largest overlap of that collision (Johnson 1985, eq. 11.24):
/// δ = (15 m* v² / (16 E* √R*))^(2/5).
pub fn hertz_overlap(r: f64, rho: f64, e: f64, nu: f64, v: f64) -> f64 {
    let (m, rs, es) = reduced(r, rho, e, nu);
    (15.0 * m * v * v / (16.0 * es * rs.sqrt())).powf(0.4)
}

fn reduced(r: f64, rho: f64, e: f64, nu: f64) -> (f64, f64, f64) {
    let m = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) * rho;
    (m / 2.0, r / 2.0, e / (2.0 * (1.0 - nu * nu)))
}

/// The largest speed at which particles of a group can be expected to collide: their initial
/// or insertion speed, plus what gravity adds over the fall from the top of their starting
/// region to the bottom of the domain (an upper bound, so the Hertz check errs on the safe
/// side); at least 0.1 m/s.
pub fn impact_speed(scene: &Scene, group: usize) -> f64 {
    let Some(g) = scene.groups.get(group) else {
        return 0.1;
    };
    let v0 = match g.velocity {
        VectorInit::Fixed(v) => (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt(),
        VectorInit::Random { amplitude, .. } => amplitude * 3f64.sqrt(),
    };
    let d = &scene.domain;
    let (lo, mut hi) = match &g.placement {
        Placement::Lattice { region, .. }
        | Placement::Random { region, .. }
        | Placement::Pour { region, .. } => (region.min, region.max),
        Placement::File { .. } => (d.min, d.max),
    };
    // A lattice fills x, then y, then z from the bottom: its top is where `count` ends.
    if let Placement::Lattice {
        spacing,
        margin,
        count,
        ..
    } = &g.placement
    {
        let across = |i: usize| (((hi[i] - lo[i] - 2.0 * margin) / spacing).floor() + 1.0).max(1.0);
        let layers = (*count as f64 / (across(0) * across(1))).ceil();
        hi[2] = hi[2].min(lo[2] + margin + spacing * layers);
    }
    let v0 = match &g.placement {
        Placement::Pour { velocity, .. } => {
            v0.max((velocity[0].powi(2) + velocity[1].powi(2) + velocity[2].powi(2)).sqrt())
        }
        _ => v0,
    };
    let gv = scene.gravity;
    let gm = (gv[0] * gv[0] + gv[1] * gv[1] + gv[2] * gv[2]).sqrt();
    let h = if gm > 0.0 {
        // Height along −g: from the domain's lowest corner to the region's highest.
        let up = |p: [f64; 3]| -(p[0] * gv[0] + p[1] * gv[1] + p[2] * gv[2]) / gm;
        let corners = |a: [f64; 3], b: [f64; 3]| {
            (0..8).map(move |k| {
                [
                    if k & 1 == 0 { a[0] } else { b[0] },
                    if k & 2 == 0 { a[1] } else { b[1] },
                    if k & 4 == 0 { a[2] } else { b[2] },
                ]
            })
        };
        let top = corners(lo, hi).map(up).fold(f64::NEG_INFINITY, f64::max);
        let floor = corners(d.min, d.max).map(up).fold(f64::INFINITY, f64::min);
        (top - floor).max(0.0)
    } else {
        0.0
    };
    (v0 * v0 + 2.0 * gm * h).sqrt().max(0.1)
}

/// The time step `dt = auto` chooses: the smaller of [`AUTO_FRACTION`] of the smallest
/// Rayleigh time and [`AUTO_HERTZ_FRACTION`] of the smallest Hertz time at the expected impact
/// speed, over all groups. `None` without particles.
pub fn auto_dt(scene: &Scene) -> Option<f64> {
    let rows = rows(scene, 1.0);
    rows.iter()
        .map(|r| (AUTO_FRACTION * r.rayleigh_s).min(AUTO_HERTZ_FRACTION * r.hertz_s))
        .min_by(|a, b| a.total_cmp(b))
}

fn rows(scene: &Scene, dt: f64) -> Vec<TimeRow> {
    scene
        .groups
        .iter()
        .enumerate()
        .filter_map(|(gi, g)| {
            let m = scene.materials.get(g.material)?;
            let r = smallest_radius(scene, g.shape);
            if !r.is_finite() {
                return None;
            }
            let v = impact_speed(scene, gi);
            let tr = rayleigh_time(r, m.density, m.young, m.poisson);
            let th = hertz_time(r, m.density, m.young, m.poisson, v);
            Some(TimeRow {
                group: g.name.clone(),
                material: m.name.clone(),
                shape: scene
                    .shapes
                    .get(g.shape)
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                radius_m: r,
                rayleigh_s: tr,
                impact_speed_m_s: v,
                hertz_s: th,
                dt_over_rayleigh: dt / tr,
                dt_over_hertz: dt / th,
                impact_overlap_ratio: hertz_overlap(r, m.density, m.young, m.poisson, v) / r,
            })
        })
        .collect()
}

/// The narrow-phase kernel the engine uses for each pair of shape kinds present.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapePair {
    /// First shape (or wall kind).
    pub a: String,
    /// Second.
    pub b: String,
    /// The kernel.
    pub kernel: String,
}

/// Everything `dem plan` reports that needs no run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StaticPlan {
    /// Reductions applied to the scene.
    pub reductions: Vec<Reduction>,
    /// Narrow-phase kernels.
    pub shape_pairs: Vec<ShapePair>,
    /// The contact law of every material pair.
    pub laws: Vec<LawChoice>,
    /// Stages of a step, in order.
    pub stages: Vec<String>,
    /// The time step.
    pub timestep: TimeStepReport,
}

/// The law chosen for a material pair.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LawChoice {
    /// The two materials.
    pub materials: [String; 2],
    /// The law.
    pub law: String,
    /// Whether it keeps per-contact history (state columns > 0).
    pub history: bool,
    /// State columns per contact.
    pub state_columns: usize,
    /// Whether it computes a rolling torque.
    pub rolling_torque: bool,
    /// Whether it reads `young_eff` (a Hertz-type stiffness from the materials).
    pub reads_young: bool,
    /// Live IR nodes after optimisation (what one contact costs).
    pub live_nodes: usize,
    /// Constant powers rewritten.
    pub powers_reduced: usize,
}

fn kind_name(k: &ShapeKind) -> &'static str {
    match k {
        ShapeKind::Sphere { .. } => "sphere",
        ShapeKind::Clump { .. } => "clump",
        ShapeKind::Ellipsoid { .. } => "ellipsoid",
        ShapeKind::Superquadric { .. } => "superquadric",
        ShapeKind::Polyhedron { .. } => "polyhedron",
        ShapeKind::ClumpOf { .. } => "clump_of",
    }
}

/// The narrow-phase kernel of a pair of shape kinds (what `dem run` executes).
pub fn pair_kernel(a: &str, b: &str) -> String {
    let sphere_like = |k: &str| matches!(k, "sphere" | "clump" | "clump_of");
    let exact = |k: &str| matches!(k, "ellipsoid" | "superquadric");
    match (a, b) {
        ("sphere", "sphere") => "sphere–sphere, analytic".into(),
        (x, y) if sphere_like(x) && sphere_like(y) => {
            "through the member spheres: sphere–sphere, analytic".into()
        }
        (x, y) if (exact(x) || sphere_like(x)) && (exact(y) || sphere_like(y)) => {
            let how = if x == "ellipsoid" && (y == "ellipsoid" || sphere_like(y))
                || y == "ellipsoid" && sphere_like(x)
            {
                "closed-form ellipsoid support maps and curvatures"
            } else {
                "closed-form superquadric support maps, implicit-surface curvatures"
            };
            let spheres = if sphere_like(x) || sphere_like(y) {
                " (a sphere as an ellipsoid of equal semi-axes; a clump through its spheres)"
            } else {
                ""
            };
            format!(
                "{x}–{y}: separating-axis Newton ascent on the support functions, warm-started \
                 from the last step's normal, bounding-sphere broad phase; {how}; Hertz radius \
                 from the Gaussian curvatures (capped at the bounding radius){spheres}"
            )
        }
        ("polyhedron", "polyhedron") => "polyhedron–polyhedron: separating-axis test on the \
             face normals and the edge pairs that form Minkowski faces (Gauss-map pruning), \
             warm-started from the last step's axis; one contact point from clipping the \
             incident face; penetration-depth normal law (review eq. 14), Hertz radius the \
             volume-equivalent radius"
            .into(),
        ("polyhedron", y) | (y, "polyhedron") if sphere_like(y) => format!(
            "polyhedron–{y}: closest point of the polyhedron's faces to the sphere centre \
             (exact){}",
            if y == "sphere" {
                ""
            } else {
                "; a clump through its spheres"
            }
        ),
        ("polyhedron", y) | (y, "polyhedron") if exact(y) => format!(
            "polyhedron–{y}: separating-axis gap maximised over the polyhedron's faces (closed \
             form), vertices (Newton ascent of the {y} against the point) and edges (a one-angle \
             Newton search), features pruned by distance bounds, warm-started from the last \
             step's normal; {}; penetration-depth normal law, Hertz radius from the {y}'s \
             Gaussian curvature (capped at its bounding radius) and the polyhedron's \
             volume-equivalent radius",
            if y == "ellipsoid" {
                "closed-form ellipsoid support maps and curvatures"
            } else {
                "closed-form superquadric support maps, implicit-surface curvatures"
            }
        ),
        (x, y) => format!("none in this build: {x}–{y} contact detection is not implemented"),
    }
}

/// The narrow-phase kernel of a shape kind against a wall kind.
pub fn wall_kernel(shape: &str, wall: &str) -> String {
    match (shape, wall) {
        ("sphere" | "clump" | "clump_of", "plane" | "box") => "sphere–plane, analytic".into(),
        ("sphere" | "clump" | "clump_of", "cylinder") => "sphere–cylinder, analytic".into(),
        ("sphere" | "clump" | "clump_of", "mesh") => {
            "sphere–triangle (face, edge, vertex), one contact per touching surface".into()
        }
        ("ellipsoid" | "superquadric", "plane" | "box") => {
            format!("{shape}–plane: exact, the support point against the normal (closed form)")
        }
        ("ellipsoid" | "superquadric", "cylinder") => format!(
            "{shape}–cylinder: exact, the body's radial reach maximised over the directions \
             across the axis (one-angle Newton search on the support map)"
        ),
        ("polyhedron", "plane" | "box") => "polyhedron–plane: exact, the vertices below the \
             plane, contact point their depth-weighted mean"
            .into(),
        ("polyhedron", "cylinder") => "polyhedron–cylinder: exact, inside a drum the deepest \
             vertex's radial excess, outside a pillar the distance of the projected hull from \
             the axis; under a law on the overlap volume, the part past the surface by exact \
             slices across the axis (Gauss–Legendre and tanh-sinh quadrature along it)"
            .into(),
        ("ellipsoid" | "superquadric" | "polyhedron", "mesh") => format!(
            "{shape}–triangle mesh: exact at faces, edges and vertices (the gap maximised over \
             each feature's cone of the whole mesh), one contact per touching surface"
        ),
        (s, w) => format!("none in this build: {s}–{w} contact detection is not implemented"),
    }
}

/// The static plan of a (reduced) scene: pipeline, laws and time steps.
pub fn static_plan(
    scene: &Scene,
    reductions: Vec<Reduction>,
    laws: &[LawInfo],
    dt: f64,
    auto: bool,
) -> StaticPlan {
    let mut kinds: Vec<(String, &'static str)> = vec![];
    for g in &scene.groups {
        if let Some(s) = scene.shapes.get(g.shape) {
            if !kinds.iter().any(|(n, _)| *n == s.name) {
                kinds.push((s.name.clone(), kind_name(&s.kind)));
            }
        }
    }
    let mut shape_pairs = vec![];
    for (i, (na, ka)) in kinds.iter().enumerate() {
        for (nb, kb) in kinds.iter().skip(i) {
            shape_pairs.push(ShapePair {
                a: na.clone(),
                b: nb.clone(),
                kernel: pair_kernel(ka, kb),
            });
        }
    }
    let mut walls: Vec<&'static str> = vec![];
    if scene.domain.walls.is_some() {
        walls.push("box");
    }
    for w in &scene.walls {
        let k = match w.kind {
            dem_runtime::scene::WallKind::Plane { .. } => "plane",
            dem_runtime::scene::WallKind::Cylinder { .. } => "cylinder",
            dem_runtime::scene::WallKind::Mesh { .. } => "mesh",
        };
        if !walls.contains(&k) {
            walls.push(k);
        }
    }
    for (n, k) in &kinds {
        for w in &walls {
            shape_pairs.push(ShapePair {
                a: n.clone(),
                b: format!("{w} wall"),
                kernel: wall_kernel(k, w),
            });
        }
    }
    // A law on the overlap volume adds the intersection to the kernels that compute it.
    if laws.iter().any(|l| l.reads_volume) {
        let poly = |k: &str| k.starts_with("polyhedron–");
        for sp in &mut shape_pairs {
            let add = if sp.kernel.starts_with("polyhedron–polyhedron") {
                "; for a law on the overlap volume: the intersection polyhedron (each body's \
                 faces clipped by the other's planes), normal along its area vector S, contact \
                 on the line of action (Feng's energy-conserving model)"
            } else if poly(&sp.kernel) && sp.b.ends_with(" wall") {
                "; for a law on the overlap volume: the faces clipped by the plane, normal the \
                 plane's, contact on the line of action"
            } else if sp.kernel.contains("sphere–sphere") || sp.kernel.starts_with("sphere–") {
                "; for a law on the overlap volume: the lens (pairs) or cap (walls), closed form"
            } else {
                ""
            };
            sp.kernel.push_str(add);
        }
    }
    let laws_out: Vec<LawChoice> = laws
        .iter()
        .map(|l| LawChoice {
            materials: l.materials.clone(),
            law: l.law.clone(),
            history: l.state_columns > 0,
            state_columns: l.state_columns,
            rolling_torque: l.rolling_torque,
            reads_young: l.reads_young,
            live_nodes: l.live,
            powers_reduced: l.stats.powers_reduced,
        })
        .collect();
    let mut reductions = reductions;
    if kinds.iter().all(|(_, k)| *k == "sphere") && !kinds.is_empty() {
        reductions.push(Reduction {
            what: "narrow phase".into(),
            why: "only spheres: only the sphere–sphere and sphere–wall kernels are used".into(),
        });
        let radii: Vec<f64> = scene
            .groups
            .iter()
            .filter_map(|g| match scene.shapes.get(g.shape).map(|s| &s.kind) {
                Some(ShapeKind::Sphere { radius }) => Some(*radius),
                _ => None,
            })
            .collect();
        if radii.windows(2).all(|w| w[0] == w[1]) {
            if let Some(r) = radii.first() {
                reductions.push(Reduction {
                    what: "spheres".into(),
                    why: format!(
                        "every particle is a sphere of radius {r:.4e} m: the single-radius fast path (no radius read per neighbour pair or contact)"
                    ),
                });
            }
        }
    }
    for l in &laws_out {
        if !l.history {
            reductions.push(Reduction {
                what: format!("{} ~ {}", l.materials[0], l.materials[1]),
                why: format!(
                    "law `{}` keeps no state: no contact history is stored",
                    l.law
                ),
            });
        }
        if !l.rolling_torque {
            reductions.push(Reduction {
                what: format!("{} ~ {}", l.materials[0], l.materials[1]),
                why: format!(
                    "law `{}` sets no rolling torque: none is computed or applied",
                    l.law
                ),
            });
        }
    }
    reductions.push(Reduction {
        what: "laws".into(),
        why: "each pair's law is compiled with its parameters as constants; laws no pair uses are not compiled".into(),
    });
    let mut stages = vec![
        "neighbour list: cell grid with a Verlet skin, rebuilt when a particle has moved half the skin".to_string(),
        "narrow phase per shape pair (listed below)".to_string(),
        "contact laws: JIT-compiled batch kernels, one per material pair".to_string(),
        "force and torque sums in a fixed order (the same for any thread count)".to_string(),
        "velocity Verlet for translation; body-frame Euler equations for rotation".to_string(),
    ];
    if scene.fluid.is_none() {
        reductions.push(Reduction {
            what: "fluid".into(),
            why: "no fluid: no porosity, drag or coupling stage".into(),
        });
    } else {
        stages.push("fluid and coupling: declared, not executed by this build".into());
    }
    StaticPlan {
        reductions,
        shape_pairs,
        laws: laws_out,
        stages,
        timestep: TimeStepReport {
            dt_s: dt,
            auto,
            rule: format!(
                "auto = min({:.0} % of the smallest Rayleigh time, {:.0} % of the smallest Hertz time at the expected impact speed)",
                AUTO_FRACTION * 100.0,
                AUTO_HERTZ_FRACTION * 100.0
            ),
            groups: rows(scene, dt),
        },
    }
}

fn decl_span(file: &File, keyword: &str, name: &str) -> Option<Span> {
    file.items.iter().find_map(|it| match it {
        Item::Decl(d)
            if d.keyword.name == keyword && d.name.as_ref().is_some_and(|n| n.name == name) =>
        {
            Some(d.name.as_ref().map(|n| n.span).unwrap_or(d.span))
        }
        _ => None,
    })
}

/// The span of the `pair A ~ B` declaration of these materials (either order).
fn pair_span(file: &File, mats: &[String; 2]) -> Option<Span> {
    file.items.iter().find_map(|it| match it {
        Item::Decl(d) if d.keyword.name == "pair" => {
            let (a, b) = (d.name.as_ref()?, d.partner.as_ref()?);
            let same = (a.name == mats[0] && b.name == mats[1])
                || (a.name == mats[1] && b.name == mats[0]);
            same.then(|| d.keyword.span.to(b.span))
        }
        _ => None,
    })
}

/// The span of the schedule's `dt = …` statement (or the schedule, or the file start).
pub fn dt_span(file: &File) -> Span {
    for it in &file.items {
        if let Item::Schedule(s) = it {
            for st in &s.stmts {
                if let SchedStmt::Dt { span, .. } = st {
                    return *span;
                }
            }
            return s.span;
        }
    }
    Span::new(0, 0)
}

/// The warnings of the static plan, with spans into the case.
pub fn static_warnings(file: &File, scene: &Scene, plan: &StaticPlan) -> Vec<Diagnostic> {
    let mut out = vec![];
    let dts = dt_span(file);
    // `dt = auto` sizes the step from Hertz contacts of the materials' moduli: a law that
    // never reads them (a spring of its own stiffness, the contact-volume law) may need
    // another step.
    if scene.schedule.dt == TimeStep::Auto {
        for l in plan.laws.iter().filter(|l| !l.reads_young) {
            let span = pair_span(file, &l.materials).unwrap_or(dts);
            out.push(
                Diagnostic::warning(
                    "W0311",
                    format!(
                        "`dt = auto` estimates the time step from Hertz contacts of the materials' Young's moduli, but law `{}` of {} ~ {} does not read `young_eff`",
                        l.law, l.materials[0], l.materials[1]
                    ),
                    dts,
                    "Hertz-based estimate",
                )
                .with_label(span, "this pair's law")
                .with_help("give `dt` from the law's own stiffness: a twentieth or less of its contact time (π √(m*/k) for a linear spring)"),
            );
        }
    }
    for r in &plan.timestep.groups {
        let mspan = decl_span(file, "material", &r.material).unwrap_or(dts);
        if r.dt_over_rayleigh > RAYLEIGH_WARN {
            out.push(
                Diagnostic::warning(
                    "W0301",
                    format!(
                        "dt is {:.2}× the Rayleigh time of material {} (group {}, radius {:.3e} m): explicit integration may be unstable",
                        r.dt_over_rayleigh, r.material, r.group, r.radius_m
                    ),
                    dts,
                    format!("{:.0} % of T_R = {:.3e} s", r.dt_over_rayleigh * 100.0, r.rayleigh_s),
                )
                .with_label(mspan, "this material")
                .with_help(format!(
                    "use dt ≤ {:.3e} s ({:.0} % of the Rayleigh time), or `dt = auto`",
                    RAYLEIGH_WARN * r.rayleigh_s,
                    RAYLEIGH_WARN * 100.0
                )),
            );
        }
        if r.dt_over_hertz > HERTZ_WARN {
            out.push(
                Diagnostic::warning(
                    "W0302",
                    format!(
                        "a collision of group {} at {:.2} m/s lasts {:.3e} s, only {:.1} steps",
                        r.group,
                        r.impact_speed_m_s,
                        r.hertz_s,
                        1.0 / r.dt_over_hertz
                    ),
                    dts,
                    format!("{:.0} % of the Hertz time", r.dt_over_hertz * 100.0),
                )
                .with_help(format!(
                    "use dt ≤ {:.3e} s to resolve a collision in ≥ {:.0} steps",
                    HERTZ_WARN * r.hertz_s,
                    1.0 / HERTZ_WARN
                )),
            );
        }
        // The estimate and its remedy are Hertz's: said only where a law of the material
        // reads the materials' moduli (a spring of its own stiffness does not).
        let hertz = plan
            .laws
            .iter()
            .any(|l| l.reads_young && l.materials.contains(&r.material));
        if r.impact_overlap_ratio > OVERLAP_WARN && hertz {
            let need = {
                // δ/R ∝ E^(−2/5): the modulus that brings the overlap to the threshold.
                let m = scene.materials.iter().find(|m| m.name == r.material);
                m.map(|m| m.young * (r.impact_overlap_ratio / OVERLAP_WARN).powf(2.5))
            };
            out.push(
                Diagnostic::warning(
                    "W0303",
                    format!(
                        "material {} is so soft that group {} overlaps by {:.1} % of its radius at {:.2} m/s",
                        r.material,
                        r.group,
                        r.impact_overlap_ratio * 100.0,
                        r.impact_speed_m_s
                    ),
                    mspan,
                    "Young's modulus too low",
                )
                .with_help(match need {
                    Some(e) => format!(
                        "overlaps above {:.0} % leave Hertz theory; use young ≥ {:.3e} Pa",
                        OVERLAP_WARN * 100.0,
                        e
                    ),
                    None => "raise the Young's modulus".into(),
                }),
            );
        }
    }
    let used = |name: &str| {
        scene
            .groups
            .iter()
            .any(|g| scene.shapes.get(g.shape).is_some_and(|s| s.name == name))
    };
    for sh in &scene.shapes {
        // The superquadric's aspect ratio and blockiness, what the range check needs.
        let range = match &sh.kind {
            ShapeKind::Ellipsoid { semi_axes } => Some((*semi_axes, [2.0, 2.0])),
            ShapeKind::Superquadric {
                semi_axes,
                blockiness,
            } => Some((*semi_axes, *blockiness)),
            _ => None,
        }
        .map(|(ax, n)| {
            let lo = ax.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = ax.iter().copied().fold(0.0, f64::max);
            (hi / lo, n[0].max(n[1]))
        });
        if let (ShapeKind::Polyhedron { vertices }, true) = (&sh.kind, used(&sh.name)) {
            let poly = dem_runtime::shapes::ShapeInfo::polyhedron(&sh.name, vertices)
                .ok()
                .and_then(|info| info.poly);
            if let Some(p) = poly.filter(|p| p.vertices.len() > POLY_VERTS_WARN) {
                let span = decl_span(file, "shape", &sh.name).unwrap_or(dts);
                out.push(
                    Diagnostic::warning(
                        "W0310",
                        format!(
                            "polyhedron {} has {} vertices and {} faces: the cost of its contacts grows with both (support functions over every vertex, bounds over every face; a 120-vertex hull measured 5× an icosahedron's)",
                            sh.name,
                            p.vertices.len(),
                            p.faces.len(),
                        ),
                        span,
                        "many faces",
                    )
                    .with_help("simplify the hull (fewer points in `vertices` or a decimated mesh), or run it as clump_of(shape, spheres = N)"),
                );
            }
        }
        if let (Some(range), true) = (range, used(&sh.name)) {
            let span = decl_span(file, "shape", &sh.name).unwrap_or(dts);
            if let Some((aspect, block)) =
                Some(range).filter(|&(a, b)| a > EXACT_ASPECT_LIMIT || b > EXACT_BLOCKINESS_LIMIT)
            {
                out.push(
                    Diagnostic::warning(
                        "W0308",
                        format!(
                            "shape {} (aspect ratio {:.2}, blockiness {:.3}) is beyond the range in which the superquadric contact is tested (aspect ≤ {EXACT_ASPECT_LIMIT}, blockiness ≤ {EXACT_BLOCKINESS_LIMIT})",
                            sh.name, aspect, block
                        ),
                        span,
                        "outside the tested range",
                    )
                    .with_help("near-flat faces and thin needles make the normal ill-conditioned; check overlaps and energy, or use clump_of(shape, spheres = N)"),
                );
            }
        }
        if let ShapeKind::Clump { spheres } = &sh.kind {
            let mut worst = f64::INFINITY;
            for (i, a) in spheres.iter().enumerate() {
                for b in &spheres[i + 1..] {
                    let d = ((a.center[0] - b.center[0]).powi(2)
                        + (a.center[1] - b.center[1]).powi(2)
                        + (a.center[2] - b.center[2]).powi(2))
                    .sqrt();
                    worst = worst.min(d / (a.radius + b.radius));
                }
            }
            if used(&sh.name) && worst < CLUMP_OVERLAP_WARN {
                let span = decl_span(file, "shape", &sh.name).unwrap_or(dts);
                out.push(
                    Diagnostic::warning(
                        "W0304",
                        format!(
                            "two spheres of clump {} are {:.0} % of their radius sum apart: a wall or particle touching both feels a stiffer clump",
                            sh.name,
                            worst * 100.0
                        ),
                        span,
                        "heavily overlapping spheres",
                    )
                    .with_help("multi-sphere contacts add up (Kruggel-Emden et al. 2008); use fewer, less overlapping spheres or scale the stiffness"),
                );
            }
        }
    }
    out
}

/// The effective time step of a scene: the fixed one, or the `dt = auto` choice.
pub fn time_step(scene: &Scene) -> Option<(f64, bool)> {
    match scene.schedule.dt {
        TimeStep::Fixed(dt) => Some((dt, false)),
        TimeStep::Auto => auto_dt(scene).map(|dt| (dt, true)),
    }
}

/// The interactions of material `material` whose laws do not read `young_eff` (set a
/// stiffness of their own), as `` a ~ b (`law`) ``; empty when every law of it is Hertz-type.
fn own_stiffness_laws(
    scene: &Scene,
    laws: &[crate::laws::CheckedLaw],
    material: &str,
) -> Vec<String> {
    let name = |m: usize| scene.materials.get(m).map_or("?", |m| m.name.as_str());
    scene
        .interactions
        .iter()
        .filter(|it| {
            let [a, b] = it.materials;
            let own = laws
                .iter()
                .find(|l| l.name == it.law)
                .is_some_and(|l| !l.reads.contains("young_eff"));
            own && (name(a) == material || name(b) == material)
        })
        .map(|it| {
            let [a, b] = it.materials;
            format!("{} ~ {} (`{}`)", name(a), name(b), it.law)
        })
        .collect()
}

/// The likely cause of an instability and its fix, from the critical times of the scene: the
/// sentence `dem run` prints when a monitor stops a run. The Hertz estimates (collision time,
/// impact overlap) and their remedies (a stiffer Young's modulus, a shorter step) are used only
/// for materials whose laws all read the moduli (`laws`: the case's checked laws).
pub fn diagnose(
    scene: &Scene,
    laws: &[crate::laws::CheckedLaw],
    dt: f64,
    failure: &dem_runtime::monitor::Failure,
) -> String {
    use dem_runtime::monitor::Instability;
    let rows = rows(scene, dt);
    let worst_rayleigh = rows
        .iter()
        .max_by(|a, b| a.dt_over_rayleigh.total_cmp(&b.dt_over_rayleigh));
    let own_laws = rows
        .iter()
        .map(|r| own_stiffness_laws(scene, laws, &r.material))
        .find(|l| !l.is_empty())
        .unwrap_or_default();
    let hertz: Vec<&TimeRow> = rows
        .iter()
        .filter(|r| own_stiffness_laws(scene, laws, &r.material).is_empty())
        .collect();
    let worst_hertz = hertz
        .iter()
        .copied()
        .max_by(|a, b| a.dt_over_hertz.total_cmp(&b.dt_over_hertz));
    let softest = hertz
        .iter()
        .copied()
        .max_by(|a, b| a.impact_overlap_ratio.total_cmp(&b.impact_overlap_ratio));
    // Where no Hertz estimate explains it, a law with a stiffness of its own is the suspect.
    let own = |remedy: &str, fallback: String| {
        match own_laws.len() {
        0 => fallback,
        1 => format!(
            "the contact law of {} sets its own stiffness, so the Hertz estimates of the materials do not apply: {remedy}",
            own_laws[0]
        ),
        _ => format!(
            "the contact laws of {} set their own stiffness, so the Hertz estimates of the materials do not apply: {remedy}",
            own_laws.join(" and ")
        ),
    }
    };
    let at_start = failure.step <= 2 * dem_runtime::monitor::CHECK_EVERY;
    if let Some(r) = worst_rayleigh.filter(|r| r.dt_over_rayleigh > RAYLEIGH_WARN) {
        return format!(
            "dt is {:.2}× the Rayleigh time of material {} ({:.3e} s for radius {:.3e} m): the explicit step is unstable; use dt ≤ {:.3e} s ({:.0} % of it) or `dt = auto`",
            r.dt_over_rayleigh,
            r.material,
            r.rayleigh_s,
            r.radius_m,
            RAYLEIGH_WARN * r.rayleigh_s,
            RAYLEIGH_WARN * 100.0
        );
    }
    match &failure.what {
        Instability::EnergyGrowth { .. }
            if at_start && failure.start_overlap_ratio > OVERLAP_WARN =>
        {
            format!(
                "particles start overlapping (each other or a wall) by up to {:.0} % of a radius: the elastic energy of that overlap is released in the first steps, and the energy monitor counts only kinetic and potential energy; place them apart (spacings, margins from the walls, and a state file's units, which are metres)",
                failure.start_overlap_ratio * 100.0
            )
        }
        Instability::Overlap { .. } if at_start => {
            "particles overlap from the start: the placement or the state file puts them inside each other (check spacings, radii and the file's units, which are metres)".into()
        }
        Instability::Overlap { .. } | Instability::Leak { .. } => match softest {
            Some(r) if r.impact_overlap_ratio > OVERLAP_WARN => {
                let e = scene
                    .materials
                    .iter()
                    .find(|m| m.name == r.material)
                    .map(|m| m.young * (r.impact_overlap_ratio / OVERLAP_WARN).powf(2.5));
                format!(
                    "material {} is too soft for impacts at {:.2} m/s (Hertz overlap {:.0} % of the radius): particles sink into each other or through walls; use young ≥ {:.3e} Pa",
                    r.material,
                    r.impact_speed_m_s,
                    r.impact_overlap_ratio * 100.0,
                    e.unwrap_or(f64::NAN)
                )
            }
            _ => match worst_hertz.filter(|r| r.dt_over_hertz > HERTZ_WARN) {
                Some(r) => format!(
                    "dt resolves a collision of group {} in only {:.1} steps, so contacts are detected too deep; use dt ≤ {:.3e} s",
                    r.group,
                    1.0 / r.dt_over_hertz,
                    HERTZ_WARN * r.hertz_s
                ),
                None => own("stiffen the spring (an impact at speed v overlaps by v√(m*/k) on a linear spring of stiffness k, m* the reduced mass)", "the walls or the contact law let particles through: check the wall stiffness (its material's Young's modulus) and the law".into()),
            },
        },
        Instability::NonFiniteForce { .. } => {
            "a contact law returned NaN or infinity: look for a division by a vanishing quantity, the square root or logarithm of a negative one, or a parameter outside the law's range (`dem run --laws interp` gives the same values, for inspection)".into()
        }
        Instability::EnergyGrowth { .. } | Instability::NonFinite { .. } => {
            match worst_hertz.filter(|r| r.dt_over_hertz > HERTZ_WARN) {
                Some(r) => format!(
                    "dt resolves a collision of group {} in only {:.1} steps; use dt ≤ {:.3e} s",
                    r.group,
                    1.0 / r.dt_over_hertz,
                    HERTZ_WARN * r.hertz_s
                ),
                None => own(&format!("shorten dt so that a collision (π√(m*/k) on a linear spring of stiffness k, m* the reduced mass) takes at least {:.0} steps, or look at the law for a force that grows with the overlap rate", 1.0 / HERTZ_WARN), "the time step is within the Rayleigh and Hertz bounds, so look at the contact law (a division by a vanishing quantity, a force that grows with overlap rate) and at clumps of heavily overlapping spheres (`dem plan` warns W0304)".into()),
            }
        }
    }
}

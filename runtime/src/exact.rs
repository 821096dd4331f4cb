//! Narrow phase of particles with an exact surface (ellipsoids and superquadrics, issue 5),
//! against each other, against spheres (of sphere particles or of clumps) and against plane
//! and cylinder walls.
//!
//! Such a particle has one collision sphere, its bounding sphere, so the broad phase (cell
//! grid, Verlet skin, the candidate lists of plane walls) works unchanged: the bounding
//! sphere is centred at the centre of mass and does not change as the particle turns. A
//! candidate pair in which either body is exact comes here instead of the sphere kernel.
//!
//! **Pairs** use the separating-axis maximisation of [`crate::geometry::contact_sq`]
//! (Newton's method on the sphere of directions, on the closed-form support maps and
//! curvatures), warm-started from the last step's normal of the same neighbour-list pair:
//! bodies move little in a step, so one or two Newton iterations suffice, and a pair whose
//! last separating direction still separates it is rejected with two support-map
//! evaluations (any direction with a positive gap proves separation). A sphere in a mixed
//! pair is an ellipsoid with equal semi-axes, so every pair of kinds (sphere, clump,
//! ellipsoid, superquadric) has its kernel. A pair apart by a known gap is skipped while the
//! two bodies have moved less than that gap ([`Travel`]); the Newton ascents of ellipsoid
//! pairs are queued by [`prepare`] and run many at a time in lanes
//! ([`crate::geometry::ellipsoid_lanes`]), then recorded by [`finish`].
//!
//! **Polyhedra** meet polyhedra through the separating-axis test of
//! [`crate::geometry::polytope`], spheres through the closest point of their surface, and
//! ellipsoids and superquadrics through [`crate::geometry::sq_poly`]: the same gap maximised
//! over the polyhedron's faces (closed form), vertices (the smooth body against a point, by
//! the Newton ascent above) and edges (a one-angle search), warm-started like the smooth
//! pairs. The normal law acts on the penetration depth in all three.
//!
//! **Walls.** A plane is exact in closed form (the body's support point against the normal).
//! An ellipsoid or superquadric meets a cylinder exactly: its radial reach (inside a drum)
//! or its nearest radial extent (outside a pillar) maximised over the directions across the
//! axis, a one-angle search ([`contact_sq::cylinder_overlap`]). A polyhedron too, in closed
//! form ([`polytope::poly_cylinder`]: the deepest vertex inside, the distance of its projected
//! hull from the axis outside); under a law on the overlap volume, the part of it past the
//! surface comes from slices across the axis ([`cylinder_volume`]), its force along that
//! part's area vector. A mesh meets every exact body exactly at its faces,
//! edges and vertices ([`crate::geometry::mesh_convex`], one contact per touching surface,
//! keyed by patch as for spheres); a polyhedron under a law on the overlap volume shares with
//! each patch the part of the solid behind it, split among the mesh's triangles by the
//! wedges of their edges' bisecting planes (exact, one contact per patch).
//!
//! **The Hertz radius.** A Hertz-type law takes the reduced radius 1/(1/R_a + 1/R_b) of the
//! Gaussian radii of curvature √(r₁ r₂) at the witness points (Podlozhnyuk, Pirker & Kloss
//! 2017, Comp. Part. Mech. 4, §2.4). A flat face of a blocky superquadric has an unbounded
//! radius, which would make the contact arbitrarily stiff; each radius is therefore capped
//! at the body's bounding radius (an engineering limit, as LIGGGHTS-superquadric also limits
//! the curvature it uses). A polyhedron has no curvature of its own: its radius is that of
//! the sphere of its volume, against every other kind (the smooth body of a mixed pair keeps
//! its Gaussian radius at the witness point, capped as above).

use crate::contact::{Bodies, ContactGeom, PairProps};
use crate::geometry::contact_sq::{self, ContactGeometry, Convex, Placed, WorldEllipsoid};
use crate::geometry::ellipsoid_lanes::{LaneQueue, Placement, Warm, WarmPair};
use crate::geometry::polytope::{self, EdgePairs, PolyContact, Polytope};
use crate::geometry::sq_poly::{sq_poly, PlacedPolytope, Radii, Search};
use crate::geometry::superquadric::Superquadric;
use crate::geometry::{cylinder_volume, mesh_convex, overlap_volume};
use crate::grid::PeriodicBox;
use crate::math::{Quat, Vec3};
use crate::particles::Spheres;
use crate::shapes::ShapeInfo;
use crate::walls::{WallGeom, WallHit, WallState};
use rayon::prelude::*;

/// Bit set in the history key of a pair contact involving an exact body: such keys sort after
/// the sphere pairs' (`i << 32 | j`, i < 2³⁰) and before the walls'.
pub const EXACT_KEY_BIT: u64 = 1 << 62;

/// The history key of the pair of spheres `i` < `j` with an exact body.
#[inline]
pub fn pair_key(i: u32, j: u32) -> u64 {
    EXACT_KEY_BIT | (i as u64) << 32 | j as u64
}

/// Tangent-gradient tolerance of the warm-started Newton ascent, relative to the size (see
/// [`contact_sq::newton_from`]: the gap is then exact to about 1e-16 of the size).
pub const NEWTON_TOL: f64 = 1e-8;

/// The exact surfaces of a scene, as the force evaluation sees them.
#[derive(Debug, Clone, Copy)]
pub struct Exact<'a> {
    /// The prepared shapes; those with [`ShapeInfo::exact`] have an exact surface (their
    /// bounding radius, a search for a superquadric, is kept there).
    pub shapes: &'a [ShapeInfo],
    /// Shape index per particle.
    pub shape: &'a [u32],
    /// Orientation per particle (body → space).
    pub quat: &'a [Quat],
}

/// The surface of one body of a contact.
#[derive(Debug, Clone, Copy)]
enum Surface<'s> {
    /// A sphere (of a sphere particle or a clump) or an ellipsoid or superquadric.
    Smooth(Superquadric),
    /// A convex polyhedron.
    Poly(&'s Polytope),
}

/// One body of a contact: its surface, centre and orientation in space.
#[derive(Debug, Clone, Copy)]
struct Body<'s> {
    surf: Surface<'s>,
    center: Vec3,
    orientation: Quat,
    /// Largest radius of curvature used for the Hertz radius (for a polyhedron, the radius
    /// of the sphere of its volume), m.
    cap: f64,
    /// Size the overlap ratio is taken against (smallest semi-axis, inradius or radius), m.
    size: f64,
    /// Whether the body is a plain sphere (radius `size`).
    sphere: bool,
}

/// What the ellipsoid path of [`prepare`] reads of one sphere, gathered once per
/// neighbour-list build ([`Exact::lookups`]). *Why:* through `Exact::body` each candidate
/// followed owner → shape index → shape record → semi-axes, a chain of dependent loads per
/// body that the dense beds of ellipsoids waited on; one record per sphere is one load.
#[derive(Debug, Clone, Copy)]
pub struct Lookup {
    /// The particle (its orientation is `quat[owner]`).
    owner: u32,
    /// [`LOOK_ELLIPSOID`], [`LOOK_SPHERE`] or [`LOOK_OTHER`].
    kind: u8,
    /// Semi-axes (a sphere: its radius thrice), m.
    semi_axes: Vec3,
    /// As [`Body::cap`].
    cap: f64,
    /// As [`Body::size`].
    size: f64,
}

/// An ellipsoid (exact surface, blockiness (2, 2)): turns with its particle.
const LOOK_ELLIPSOID: u8 = 1;
/// A sphere of a sphere particle or a clump: an ellipsoid of equal semi-axes that does not
/// turn.
const LOOK_SPHERE: u8 = 2;
/// A superquadric or a polyhedron: the general path.
const LOOK_OTHER: u8 = 0;

impl<'a> Exact<'a> {
    /// Per sphere, its [`Lookup`] (the same values `Exact::body` gives), into `out`.
    pub fn lookups(&self, sph: &Spheres, out: &mut Vec<Lookup>) {
        (0..sph.len())
            .into_par_iter()
            .with_min_len(4096)
            .map(|s| {
                let b = self.body(sph, s, Vec3::ZERO);
                let kind = match b.surf {
                    Surface::Smooth(sq) if sq.is_ellipsoid() && b.sphere => LOOK_SPHERE,
                    Surface::Smooth(sq) if sq.is_ellipsoid() => LOOK_ELLIPSOID,
                    _ => LOOK_OTHER,
                };
                let semi_axes = match b.surf {
                    Surface::Smooth(sq) => sq.semi_axes,
                    Surface::Poly(_) => Vec3::ZERO,
                };
                Lookup {
                    owner: sph.owner[s],
                    kind,
                    semi_axes,
                    cap: b.cap,
                    size: b.size,
                }
            })
            .collect_into_vec(out);
    }

    /// The view of `shapes` for particles of the given shapes and orientations; `None` when
    /// no shape has a surface of its own (the force evaluation then takes no exact branch).
    pub fn new(shapes: &'a [ShapeInfo], shape: &'a [u32], quat: &'a [Quat]) -> Option<Exact<'a>> {
        shapes.iter().any(|s| s.has_surface()).then_some(Exact {
            shapes,
            shape,
            quat,
        })
    }

    /// The shape of sphere `s`'s particle, if it has a surface of its own.
    #[inline]
    pub fn surface_of(&self, sph: &Spheres, s: usize) -> Option<&ShapeInfo> {
        let p = sph.owner[s] as usize;
        self.shapes
            .get(*self.shape.get(p)? as usize)
            .filter(|sh| sh.has_surface())
    }

    /// Whether sphere `s` stands for a surface of its own (exact or polyhedral).
    #[inline]
    pub fn is_exact(&self, sph: &Spheres, s: usize) -> bool {
        self.surface_of(sph, s).is_some()
    }

    /// Sphere `s` as a body centred at `center`. *Why inlined, with one lookup:* it runs
    /// twice per candidate pair, and as a call it returned its 130 bytes through memory.
    #[inline(always)]
    fn body(&self, sph: &Spheres, s: usize, center: Vec3) -> Body<'a> {
        let p = sph.owner[s] as usize;
        let shapes = self.shapes;
        if let Some(sh) = self.shape.get(p).and_then(|&k| shapes.get(k as usize)) {
            if let Some(sq) = sh.exact {
                return Body {
                    surf: Surface::Smooth(sq),
                    center,
                    orientation: self.quat[p],
                    cap: sh.bounding_radius,
                    size: sq.semi_axes.min_elem(),
                    sphere: false,
                };
            }
            if let Some(poly) = &sh.poly {
                return Body {
                    surf: Surface::Poly(poly),
                    center,
                    orientation: self.quat[p],
                    cap: poly.volume_radius,
                    size: poly.inradius,
                    sphere: false,
                };
            }
        }
        let r = sph.radius[s];
        Body {
            surf: Surface::Smooth(Superquadric {
                semi_axes: Vec3::new(r, r, r),
                n1: 2.0,
                n2: 2.0,
            }),
            center,
            orientation: Quat::IDENTITY,
            cap: r,
            size: r,
            sphere: true,
        }
    }
}

impl Body<'_> {
    fn placed<'q>(&self, sq: &'q Superquadric) -> Placed<'q> {
        Placed {
            shape: sq,
            position: self.center,
            orientation: self.orientation,
        }
    }

    fn world(&self, sq: &Superquadric) -> WorldEllipsoid {
        WorldEllipsoid::new(sq.semi_axes, self.center, self.orientation)
    }
}

/// A pair found apart: the direction to start from next time and, where it was evaluated,
/// the gap along it.
#[derive(Debug, Clone, Copy)]
struct Apart {
    dir: Vec3,
    /// The gap of the two bodies' support functions along `dir` (positive), or 0 where the
    /// search ended apart without it.
    gap: f64,
}

impl Apart {
    fn direction(dir: Vec3) -> Apart {
        Apart { dir, gap: 0.0 }
    }

    /// The pair result of a pair found apart.
    fn result(self) -> PairResult {
        PairResult {
            contact: None,
            dir: self.dir,
            gap: self.gap,
        }
    }
}

/// What the warm-started ascent from `u0` found, as a contact or the pair apart. A NaN
/// distance goes on as a contact: its force is then non-finite and the monitor stops the run
/// with the cause, instead of the pair silently passing through. The distance of an apart
/// pair is its gap along the normal (the support functions there), so it is a budget like
/// the warm test's.
fn settle(w: Warm, u0: Vec3) -> Result<ContactGeometry, Apart> {
    match w {
        Warm::Apart(gap) => Err(Apart { dir: u0, gap }),
        Warm::Found(c) if c.distance >= 0.0 => Err(Apart {
            dir: c.normal,
            gap: c.distance,
        }),
        Warm::Found(c) => Ok(c),
    }
}

/// The contact of two smooth bodies (spheres, ellipsoids, superquadrics): ellipsoids (spheres
/// included) through their world shape matrices, the rest through the superquadric formulas
/// in the body frame.
fn smooth_pair(
    ba: &Body,
    sa: &Superquadric,
    bb: &Body,
    sb: &Superquadric,
    u0: Vec3,
    warm: bool,
) -> Result<ContactGeometry, Apart> {
    let scale = ba.cap + bb.cap;
    match (sa.is_ellipsoid(), sb.is_ellipsoid()) {
        (true, true) => solve(&ba.world(sa), &bb.world(sb), u0, warm, scale),
        (true, false) => solve(&ba.world(sa), &bb.placed(sb), u0, warm, scale),
        (false, true) => solve(&ba.placed(sa), &bb.world(sb), u0, warm, scale),
        (false, false) => solve(&ba.placed(sa), &bb.placed(sb), u0, warm, scale),
    }
}

/// A polyhedral contact as the smooth methods report one (radii of curvature: the caps).
fn as_geometry(c: PolyContact, ra: f64, rb: f64) -> ContactGeometry {
    ContactGeometry {
        distance: -c.depth,
        normal: c.normal,
        point: c.point,
        witness_a: c.point,
        witness_b: c.point,
        radius_a: ra,
        radius_b: rb,
        iterations: 0,
        converged: true,
    }
}

/// The contact of a pair with at least one polyhedron; the other body is a polyhedron, a
/// plain sphere, or an ellipsoid or superquadric (through [`sq_poly`]).
fn poly_pair(ba: &Body, bb: &Body, warm: Option<Vec3>, u0: Vec3) -> Result<ContactGeometry, Apart> {
    match (ba.surf, bb.surf) {
        (Surface::Poly(pa), Surface::Poly(pb)) => polytope::poly_poly_gap(
            pa,
            ba.center,
            ba.orientation,
            pb,
            bb.center,
            bb.orientation,
            warm,
            EdgePairs::Pruned,
        )
        .map(|c| as_geometry(c, ba.cap, bb.cap))
        .map_err(|(dir, gap)| Apart { dir, gap }),
        (Surface::Poly(pa), Surface::Smooth(_)) if bb.sphere => {
            polytope::poly_sphere(pa, ba.center, ba.orientation, bb.center, bb.size)
                .map(|c| as_geometry(c, ba.cap, bb.cap))
                .ok_or(Apart::direction(u0))
        }
        (Surface::Smooth(_), Surface::Poly(pb)) if ba.sphere => {
            polytope::poly_sphere(pb, bb.center, bb.orientation, ba.center, ba.size)
                .map(|c| {
                    as_geometry(
                        PolyContact {
                            normal: -c.normal,
                            ..c
                        },
                        ba.cap,
                        bb.cap,
                    )
                })
                .ok_or(Apart::direction(u0))
        }
        (Surface::Smooth(sa), Surface::Poly(pb)) => {
            smooth_poly(ba, &sa, bb, pb, warm).map_err(Apart::direction)
        }
        (Surface::Poly(pa), Surface::Smooth(sb)) => {
            // The kernel's normal runs from the smooth body: turn the pair around.
            smooth_poly(bb, &sb, ba, pa, warm.map(|w| -w))
                .map(|c| ContactGeometry {
                    normal: -c.normal,
                    witness_a: c.witness_b,
                    witness_b: c.witness_a,
                    radius_a: c.radius_b,
                    radius_b: c.radius_a,
                    ..c
                })
                .map_err(|u| Apart::direction(-u))
        }
        (Surface::Smooth(_), Surface::Smooth(_)) => Err(Apart::direction(u0)),
    }
}

/// The contact of the ellipsoid or superquadric `bs` (shape `sq`) with the polyhedron `bp`,
/// normal from `bs` to `bp`: `Err(u)` when apart, with the direction to start from next time.
fn smooth_poly(
    bs: &Body,
    sq: &Superquadric,
    bp: &Body,
    poly: &Polytope,
    warm: Option<Vec3>,
) -> Result<ContactGeometry, Vec3> {
    let radii = Radii {
        outer: bs.cap,
        inner: bs.size,
    };
    let placed = PlacedPolytope {
        poly,
        center: bp.center,
        orientation: bp.orientation,
    };
    let found = if sq.is_ellipsoid() {
        sq_poly(&bs.world(sq), radii, &placed, warm, Search::UntilApart)
    } else {
        sq_poly(&bs.placed(sq), radii, &placed, warm, Search::UntilApart)
    };
    match found {
        // As in `solve`, a NaN distance goes on as a contact (the monitor stops the run).
        Ok(c) if c.distance >= 0.0 => Err(c.normal),
        other => other,
    }
}

/// The signed distance of `a` and `b` from the direction `u0`: `Err` when `u0` (or, for a
/// cold start, the search) shows them apart, with the direction to start from next time.
fn solve<A: Convex, B: Convex>(
    a: &A,
    b: &B,
    u0: Vec3,
    warm: bool,
    scale: f64,
) -> Result<ContactGeometry, Apart> {
    let (g0, wa, wb) = contact_sq::gap(a, b, u0);
    if g0 > 0.0 {
        return settle(Warm::Apart(g0), u0);
    }
    let c = if warm {
        contact_sq::newton_from(a, b, (u0, g0, wa, wb), scale, NEWTON_TOL)
    } else {
        contact_sq::pair_contact_scaled(a, b, scale)
    };
    settle(Warm::Found(c), u0)
}

/// What the narrow phase found for a candidate pair.
#[derive(Debug, Clone)]
pub struct PairResult {
    /// The contact, if the bodies overlap.
    pub contact: Option<XContact>,
    /// The direction to start from next step (from i's body towards j's).
    pub dir: Vec3,
    /// When apart: the positive gap along `dir` (the bodies are separated along it until
    /// they have moved that far between them), else 0.
    pub gap: f64,
}

/// A pair of ellipsoids (spheres included) whose warm start did not separate it: its Newton
/// ascent is left to [`crate::geometry::ellipsoid_lanes`], which takes many pairs at once.
/// This is the pair's record in the [`LaneQueue`], which holds the ascent's input.
#[derive(Debug, Clone, Copy)]
pub struct Pending {
    i: u32,
    j: u32,
    /// The caller's index for the pair.
    pub slot: u32,
    caps: (f64, f64),
    /// The smaller body's size (for the overlap ratio).
    size: f64,
    props: PairProps,
}

impl Pending {
    /// The pair's spheres (i, j).
    pub fn pair(&self) -> (usize, usize) {
        (self.i as usize, self.j as usize)
    }
}

/// The contact of the candidate pair of spheres `i` < `j` (at least one exact), warm-started
/// from the direction `warm` (from i's body towards j's; zero for none), up to the Newton
/// ascent of two ellipsoids: such a pair goes to `queue` (with `slot`, the caller's index for
/// it) and gives `None`, and [`finish`] records it once the queue is solved. `was_apart`:
/// the pair was found apart along `warm` last step; only then is the quick separation test
/// along it worth making here (a pair in contact goes to the queue at once, whose ascent
/// starts from the same gap and tells an apart pair too).
#[allow(clippy::too_many_arguments)]
pub fn prepare(
    i: usize,
    j: usize,
    sph: &Spheres,
    ex: &Exact,
    pbox: &PeriodicBox,
    props: PairProps,
    warm: Vec3,
    was_apart: bool,
    slot: usize,
    queue: &mut LaneQueue<Pending>,
    look: &[Lookup],
) -> Option<PairResult> {
    let (la, lb) = (look[i], look[j]);
    if la.kind != LOOK_OTHER && lb.kind != LOOK_OTHER && warm.norm2() > 0.5 {
        // Two ellipsoids (spheres included) with a warm start. Most candidates are apart and
        // stay apart along last step's direction; for two ellipsoids that test needs no shape
        // matrices: the support function is h(u) = c·u + |A Rᵀ u|. The others go to the
        // lanes' Newton ascent.
        let d = pbox.min_image(sph.pos[i] - sph.pos[j]);
        let ca = sph.pos[i];
        let cb = ca - d;
        let turn = |l: Lookup| {
            if l.kind == LOOK_ELLIPSOID {
                ex.quat[l.owner as usize]
            } else {
                Quat::IDENTITY
            }
        };
        let (qa, qb) = (turn(la), turn(lb));
        let u = warm;
        if was_apart {
            let ha = qa.rotate_inv(u).mul_elem(la.semi_axes).norm();
            let hb = qb.rotate_inv(u).mul_elem(lb.semi_axes).norm();
            let gap = -u.dot(d) - ha - hb;
            if gap > 0.0 {
                return Some(Apart { dir: u, gap }.result());
            }
        }
        let warm = WarmPair {
            a: Placement {
                center: ca,
                orientation: qa,
                semi_axes: la.semi_axes,
            },
            b: Placement {
                center: cb,
                orientation: qb,
                semi_axes: lb.semi_axes,
            },
            u0: u,
            scale: la.cap + lb.cap,
        };
        queue.push(
            &warm,
            Pending {
                i: i as u32,
                j: j as u32,
                slot: slot as u32,
                caps: (la.cap, lb.cap),
                size: la.size.min(lb.size),
                props,
            },
        );
        return None;
    }
    let d = pbox.min_image(sph.pos[i] - sph.pos[j]);
    let ca = sph.pos[i];
    let cb = ca - d;
    let ba = ex.body(sph, i, ca);
    let bb = ex.body(sph, j, cb);
    let warm = (warm.norm2() > 0.5).then_some(warm);
    // Without a warm start, the line of centres.
    let u0 = warm.unwrap_or_else(|| {
        if d.norm2() > 0.0 {
            -d / d.norm()
        } else {
            Vec3::new(0.0, 0.0, 1.0)
        }
    });
    let found = match (ba.surf, bb.surf) {
        (Surface::Smooth(sa), Surface::Smooth(sb)) => {
            smooth_pair(&ba, &sa, &bb, &sb, u0, warm.is_some())
        }
        _ => poly_pair(&ba, &bb, warm, u0),
    };
    match found {
        Ok(c) => {
            let (c, volume) = if props.volume {
                volume_contact(&ba, &bb, c)
            } else {
                (c, None)
            };
            let mut r = contact_record(
                i,
                j,
                (ca, cb),
                &c,
                (ba.cap, bb.cap),
                ba.size.min(bb.size),
                props,
                sph,
            );
            if let Some((v, area, dir)) = volume {
                r.dir = dir;
                if let Some(g) = &mut r.contact {
                    g.overlap_volume = v;
                    g.contact_area = area;
                }
            }
            Some(r)
        }
        Err(a) => Some(a.result()),
    }
}

/// For a law on the overlap volume: a polyhedron pair's contact along the intersection's
/// area vector, through its line of action (see [`overlap_volume`]), with the volume, the
/// contact area and the penetration normal (the warm start of the next step). Other kinds of
/// pairs keep their contact, with no volume (the compiler refuses such laws for them).
fn volume_contact(
    ba: &Body,
    bb: &Body,
    c: ContactGeometry,
) -> (ContactGeometry, Option<(f64, f64, Vec3)>) {
    let (Surface::Poly(pa), Surface::Poly(pb)) = (ba.surf, bb.surf) else {
        return (c, Some((0.0, 0.0, c.normal)));
    };
    let found = overlap_volume::poly_poly_volume(
        pa,
        ba.center,
        ba.orientation,
        pb,
        bb.center,
        bb.orientation,
        c.normal,
    );
    match found {
        Some(v) => {
            let area = v.area.norm();
            let moved = ContactGeometry {
                normal: v.area / area,
                point: v.point,
                witness_a: v.point,
                witness_b: v.point,
                ..c
            };
            (moved, Some((v.volume, area, c.normal)))
        }
        // The separating-axis test saw an overlap too thin to hold a volume.
        None => (c, Some((0.0, 0.0, c.normal))),
    }
}

/// Where the search of a pair leaves off for the next step.
#[derive(Debug, Clone, Copy)]
pub struct Next {
    /// The direction to start from (from i's body towards j's).
    pub dir: Vec3,
    /// When apart: the positive gap along `dir`, else 0 (as [`PairResult::gap`]).
    pub gap: f64,
}

/// Pair `e` of `queue` from its ascent's result `w` (what `solve` makes of it for other
/// kinds): its contact record, if it overlaps, goes to `out`. *Why there:* the record is
/// about 200 bytes, and returning it through the callers copied it twice more (a tenth of
/// the narrow phase in `memcpy`).
#[inline]
pub fn finish(
    queue: &LaneQueue<Pending>,
    e: usize,
    w: &Warm,
    sph: &Spheres,
    out: &mut Vec<XContact>,
) -> Next {
    let p = &queue.tags()[e];
    let (dir, gap) = match *w {
        Warm::Apart(gap) => (queue.u0(e), gap),
        Warm::Found(ref c) if c.distance >= 0.0 => (c.normal, c.distance),
        Warm::Found(ref c) => {
            out.push(pair_record(
                p.i as usize,
                p.j as usize,
                queue.centres(e),
                c,
                p.caps,
                p.size,
                p.props,
                sph,
            ));
            (c.normal, 0.0)
        }
    };
    Next { dir, gap }
}

/// The pair result of the overlapping pair `i`, `j` (see [`pair_record`]).
#[allow(clippy::too_many_arguments)]
#[inline]
fn contact_record(
    i: usize,
    j: usize,
    centres: (Vec3, Vec3),
    c: &ContactGeometry,
    caps: (f64, f64),
    size: f64,
    props: PairProps,
    sph: &Spheres,
) -> PairResult {
    PairResult {
        contact: Some(pair_record(i, j, centres, c, caps, size, props, sph)),
        dir: c.normal,
        gap: 0.0,
    }
}

/// The record of the overlapping pair `i`, `j` centred at `centres` with geometry `c`,
/// radii of curvature capped at `caps`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pair_record(
    i: usize,
    j: usize,
    centres: (Vec3, Vec3),
    c: &ContactGeometry,
    caps: (f64, f64),
    size: f64,
    props: PairProps,
    sph: &Spheres,
) -> XContact {
    let (ca, cb) = centres;
    let overlap = -c.distance;
    let ra = c.radius_a.min(caps.0);
    let rb = c.radius_b.min(caps.1);
    XContact {
        a: i as u32,
        b: j as u32,
        interaction: props.interaction,
        overlap,
        normal: -c.normal,
        lever_a: c.point - (ca - sph.offset[i]),
        lever_b: c.point - (cb - sph.offset[j]),
        reduced_radius: ra * rb / (ra + rb),
        ratio: overlap / size,
        overlap_volume: 0.0,
        contact_area: 0.0,
    }
}

/// A pair contact with an exact body as the narrow phase leaves it for the laws: its
/// geometry (128 bytes). The kinematics follow from the bodies' velocities where the record
/// is read ([`XContact::kinematics`]). *Why not the whole [`ContactGeom`]:* a dense bed of
/// ellipsoids writes and reads back one record per contact and step, more than the cache
/// holds; at 232 bytes each that traffic was a tenth of the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct XContact {
    /// Sphere index of body i.
    pub a: u32,
    /// Sphere index of body j.
    pub b: u32,
    /// The interaction (and law) index.
    pub interaction: u32,
    /// Overlap depth, m.
    pub overlap: f64,
    /// Unit normal from j towards i.
    pub normal: Vec3,
    /// Contact point relative to i's particle centre, m.
    pub lever_a: Vec3,
    /// Contact point relative to j's particle centre, m.
    pub lever_b: Vec3,
    /// Hertz radius from the local curvatures, m.
    pub reduced_radius: f64,
    /// Overlap over the smaller body's size.
    pub ratio: f64,
    /// Overlap volume, m³ (polyhedra under a volume law; else 0).
    pub overlap_volume: f64,
    /// Contact area, m² (as the volume).
    pub contact_area: f64,
}

/// The kinematic inputs of a pair contact: −δ̇, tangential relative velocity, relative
/// angular velocity and reduced mass.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    /// Rate of overlap, m/s.
    pub overlap_rate: f64,
    /// Tangential relative velocity at the contact point, m/s.
    pub tangential_velocity: Vec3,
    /// ω_i − ω_j, rad/s.
    pub relative_angular_velocity: Vec3,
    /// m_i m_j / (m_i + m_j), kg.
    pub reduced_mass: f64,
}

impl XContact {
    /// History key (see [`pair_key`]).
    #[inline]
    pub fn key(&self) -> u64 {
        pair_key(self.a, self.b)
    }

    /// The kinematics of the contact for the bodies' velocities `b`.
    #[inline(always)]
    pub fn kinematics(&self, sph: &Spheres, b: &Bodies) -> Kinematics {
        let (pi, pj) = (
            sph.owner[self.a as usize] as usize,
            sph.owner[self.b as usize] as usize,
        );
        let (vel, omega) = (b.vel, b.omega);
        let n = self.normal;
        let v_rel =
            vel[pi] + omega[pi].cross(self.lever_a) - vel[pj] - omega[pj].cross(self.lever_b);
        let vn = v_rel.dot(n);
        let (mi, mj) = (b.mass[pi], b.mass[pj]);
        Kinematics {
            overlap_rate: -vn,
            tangential_velocity: v_rel - n * vn,
            relative_angular_velocity: omega[pi] - omega[pj],
            reduced_mass: mi * mj / (mi + mj),
        }
    }

    /// The whole record, with the kinematics of `b` and the pair's material data `props`.
    #[inline]
    pub fn expand(&self, sph: &Spheres, b: &Bodies, props: PairProps) -> ContactGeom {
        let k = self.kinematics(sph, b);
        ContactGeom {
            key: self.key(),
            a: self.a,
            b: self.b,
            wall: false,
            interaction: self.interaction,
            overlap: self.overlap,
            overlap_rate: k.overlap_rate,
            normal: self.normal,
            tangential_velocity: k.tangential_velocity,
            relative_angular_velocity: k.relative_angular_velocity,
            reduced_radius: self.reduced_radius,
            reduced_mass: k.reduced_mass,
            young_eff: props.young_eff,
            shear_eff: props.shear_eff,
            lever_a: self.lever_a,
            lever_b: self.lever_b,
            ratio: self.ratio,
            overlap_volume: self.overlap_volume,
            contact_area: self.contact_area,
        }
    }
}

/// The plane of a plane wall: a point on it and the unit normal into the particle side
/// (`None` for a cylinder or a mesh, which [`wall`] and [`mesh_contacts`] meet exactly).
fn wall_plane(geom: &WallGeom) -> Option<(Vec3, Vec3)> {
    match *geom {
        WallGeom::Plane { point, normal } => Some((point, normal)),
        WallGeom::Cylinder { .. } | WallGeom::Mesh { .. } => None,
    }
}

/// The contact of the exact body of sphere `s` with wall `w`, if they overlap.
pub fn wall(
    w: usize,
    wall: &WallState,
    s: usize,
    sph: &Spheres,
    b: &Bodies,
    ex: &Exact,
    props: PairProps,
) -> Option<ContactGeom> {
    let x = sph.pos[s];
    if let WallGeom::Cylinder {
        center,
        axis,
        radius,
        half_length,
        inside,
    } = wall.geom
    {
        let body = ex.body(sph, s, x);
        let h = (x - center).dot(axis);
        if half_length.is_some_and(|hl| h.abs() > hl) {
            return None;
        }
        if let Surface::Poly(p) = body.surf {
            let cyl = (center, axis, radius);
            let c = polytope::poly_cylinder(p, x, body.orientation, cyl, inside)?;
            // A law on the overlap volume: the part of the body past the surface, through
            // its line of action, the normal along its area vector.
            let (point, normal, volume) = match props.volume {
                true => {
                    match cylinder_volume::poly_cylinder_volume(p, x, body.orientation, cyl, inside)
                    {
                        Some(v) if v.area.norm() > 0.0 => {
                            (v.point, -v.area / v.area.norm(), (v.volume, v.area.norm()))
                        }
                        _ => (c.point, -c.normal, (0.0, 0.0)),
                    }
                }
                false => (c.point, -c.normal, (0.0, 0.0)),
            };
            return Some(wall_record(
                (w, 0),
                wall,
                (s, x),
                (c.depth, point, normal, body.cap),
                volume,
                body.size,
                sph,
                b,
                props,
            ));
        }
        if let Surface::Smooth(sq) = body.surf {
            let c = contact_sq::cylinder_overlap(
                &body.placed(&sq),
                body.cap,
                (center, axis, radius),
                inside,
            )?;
            return Some(wall_record(
                (w, 0),
                wall,
                (s, x),
                (-c.distance, c.point, c.normal, c.radius_b.min(body.cap)),
                (0.0, 0.0),
                body.size,
                sph,
                b,
                props,
            ));
        }
    }
    let (point, normal) = wall_plane(&wall.geom)?;
    plane_contact(w, 0, wall, point, normal, x, s, sph, b, ex, props)
}

/// [`wall`] for sphere `s` with its [`Lookup`] `look`: an ellipsoid meets a plane by the
/// closed form straight from the lookup, the arithmetic of
/// [`contact_sq::plane_overlap`] and the Gaussian radius of `Placed` operation for operation
/// (so the same bits) without following particle → shape → shape record; anything else goes
/// through [`wall`]. *Why:* a settled bed of ellipsoids has a wall contact for about one
/// grain in six, tested every step one after the other.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn wall_looked(
    w: usize,
    wall: &WallState,
    s: usize,
    sph: &Spheres,
    b: &Bodies,
    ex: &Exact,
    look: &Lookup,
    props: PairProps,
) -> Option<ContactGeom> {
    if look.kind != LOOK_ELLIPSOID || props.volume || !matches!(wall.geom, WallGeom::Plane { .. }) {
        return self::wall(w, wall, s, sph, b, ex, props);
    }
    let x = sph.pos[s];
    let (point, normal) = wall_plane(&wall.geom)?;
    let q = *ex.quat.get(look.owner as usize)?;
    let ax = look.semi_axes;
    // `Placed::support(−n)` of the ellipsoid: A²d/|Ad| in the body frame.
    let n = normal / normal.norm();
    let e = q.rotate_inv(-n).mul_elem(ax);
    let h = e.norm();
    let local = if h > 0.0 {
        e.mul_elem(ax) / h
    } else {
        Vec3::ZERO
    };
    let deep = x + q.rotate(local);
    let distance = n.dot(deep - point);
    if !(distance < 0.0 || distance.is_nan()) {
        return None;
    }
    // `plane_geometry` and `Placed::gaussian_radius` at the deepest point.
    let on_plane = deep - n * distance;
    let c_point = (deep + on_plane) * 0.5;
    let l = q.rotate_inv(deep - x);
    let k = l.x * l.x / ax.x.powi(4) + l.y * l.y / ax.y.powi(4) + l.z * l.z / ax.z.powi(4);
    let radius = (ax.x * ax.y * ax.z * k).min(look.cap);
    Some(wall_record(
        (w, 0),
        wall,
        (s, x),
        (-distance, c_point, normal, radius),
        (0.0, 0.0),
        look.size,
        sph,
        b,
        props,
    ))
}

/// The contacts of the exact body of sphere `s` (centred at `x`, the centre as the mesh
/// query saw it) with mesh wall `w`, whose bounding sphere touches the patches `hits`, into
/// `out`: through [`mesh_convex`], exact at faces, edges and vertices, one contact per
/// touching surface keyed by patch as for spheres (ellipsoids and superquadrics by their
/// support maps, polyhedra by their vertices and edges). A polyhedron under a law on the
/// overlap volume goes through `mesh_volume_contacts` instead.
#[allow(clippy::too_many_arguments)]
pub fn mesh_contacts(
    w: usize,
    wall: &WallState,
    hits: &[WallHit],
    x: Vec3,
    s: usize,
    sph: &Spheres,
    b: &Bodies,
    ex: &Exact,
    pbox: &PeriodicBox,
    props: PairProps,
    out: &mut Vec<(WallHit, ContactGeom)>,
) {
    out.clear();
    if hits.is_empty() {
        return;
    }
    let body = ex.body(sph, s, x);
    let WallGeom::Mesh {
        mesh,
        rotation,
        origin,
    } = &wall.geom
    else {
        return;
    };
    // The body in the mesh frame, and its periodic images where its bounding sphere crosses
    // a periodic face of the box: a mesh that spans a periodic axis continues there, so a
    // long body reaching across the face meets the mesh's other end. Edges and vertices on a
    // periodic face are the cut, not the surface's, and do not count.
    let r = sph.radius[s];
    let shifts = periodic_shifts(pbox, x, r);
    if let (Surface::Poly(p), true) = (body.surf, props.volume) {
        mesh_volume_contacts(
            w,
            wall,
            (p, &body),
            (x, s),
            (hits, &shifts),
            &mesh.0,
            (*rotation, *origin),
            sph,
            b,
            props,
            out,
        );
        return;
    }
    let on_cut = |p: Vec3| {
        (0..3).any(|ax| {
            pbox.periodic[ax] && {
                let tol = 1e-9 * pbox.len.get(ax);
                (p.get(ax) - pbox.min.get(ax)).abs() < tol
                    || (p.get(ax) - pbox.max.get(ax)).abs() < tol
            }
        })
    };
    let orientation = rotation.conj().compose(body.orientation);
    let mut all = Vec::new();
    for &o in &shifts {
        let centre = rotation.rotate_inv(x + o - *origin);
        let from = all.len();
        match body.surf {
            Surface::Smooth(sq) => {
                let local = Placed {
                    shape: &sq,
                    position: centre,
                    orientation,
                };
                mesh_convex::feature_contacts(&mesh.0, &mesh_convex::Smooth(&local), r, &mut all);
            }
            Surface::Poly(p) => {
                let local = mesh_convex::PolyBody::new(p, centre, orientation);
                mesh_convex::feature_contacts(&mesh.0, &local, r, &mut all);
            }
        }
        let mut k = from;
        while k < all.len() {
            let c = &mut all[k];
            if c.feature != mesh_convex::MeshFeature::Face
                && on_cut(rotation.rotate(c.surface_point) + *origin)
            {
                all.swap_remove(k);
                continue;
            }
            // Back to the body's own place, in the mesh frame.
            let back = rotation.rotate_inv(-o);
            c.point += back;
            c.witness += back;
            c.surface_point += back;
            k += 1;
        }
    }
    let mut found = Vec::new();
    mesh_convex::one_per_surface(&mut all, r, &mut found);
    for c in &found {
        let normal = rotation.rotate(c.normal);
        let point = rotation.rotate(c.point) + *origin;
        let radius = match body.surf {
            Surface::Smooth(sq) => Placed {
                shape: &sq,
                position: rotation.rotate_inv(x - *origin),
                orientation,
            }
            .gaussian_radius(c.witness)
            .min(body.cap),
            Surface::Poly(_) => body.cap,
        };
        let g = wall_record(
            (w, c.patch),
            wall,
            (s, x),
            (-c.distance, point, normal, radius),
            (0.0, 0.0),
            body.size,
            sph,
            b,
            props,
        );
        let hit = WallHit {
            overlap: -c.distance,
            normal,
            sub: c.patch,
        };
        out.push((hit, g));
    }
}

/// The shifts that carry a body centred at `x`, of bounding radius `r`, to its periodic
/// images across the faces of `pbox` its bounding sphere crosses (the zero shift, the body
/// itself, first): up to eight, for a body at a corner of three periodic axes.
fn periodic_shifts(pbox: &PeriodicBox, x: Vec3, r: f64) -> Vec<Vec3> {
    let mut shifts = vec![Vec3::ZERO];
    for ax in 0..3 {
        if !pbox.periodic[ax] {
            continue;
        }
        let (lo, hi, l) = (pbox.min.get(ax), pbox.max.get(ax), pbox.len.get(ax));
        let mut step = Vec3::ZERO;
        if x.get(ax) - r < lo {
            step.set(ax, l);
        } else if x.get(ax) + r > hi {
            step.set(ax, -l);
        } else {
            continue;
        }
        let more: Vec<Vec3> = shifts.iter().map(|&o| o + step).collect();
        shifts.extend(more);
    }
    shifts
}

/// A polyhedron under a law on the overlap volume against a mesh: one contact per flat
/// patch, the volume it shares with the solid behind the patch's triangles. The solid behind
/// the mesh is split among its triangles by wedges: behind a triangle's plane and, across
/// each edge, on its side of the plane through the edge that bisects the two triangles'
/// normals (through the edge along the normal where the mesh ends), so that where the mesh
/// bends, each part of the body behind it is counted once, behind the face it is nearest in
/// angle, for a ridge and a valley alike. Each wedge's share is exact
/// ([`overlap_volume::poly_region_volume`]); a patch's contact sums its triangles' volumes
/// and area vectors, its force along the sum through the line of the summed moments; its
/// overlap is the deepest point of the shared parts behind their triangles. *Why
/// not the tangent plane of each touched patch:* where a body straddles an edge between two
/// patches, each patch's infinite plane cut the whole body, and a tessellated curve gave
/// nearly twice the force there.
///
/// A mesh that spans a periodic axis continues across the face: the body's images
/// (`shifts`, from [`periodic_shifts`]) meet the mesh's other end, and what they share is
/// moved back to the body's own place and added to the patch it lies behind. At the mesh's
/// ends on a periodic face the wedge planes are those of an open edge (along the normal):
/// exact where the mesh continues flat across the face.
#[allow(clippy::too_many_arguments)]
fn mesh_volume_contacts(
    w: usize,
    wall: &WallState,
    (p, body): (&Polytope, &Body),
    (x, s): (Vec3, usize),
    (hits, shifts): (&[WallHit], &[Vec3]),
    mesh: &crate::mesh::TriMesh,
    (rotation, origin): (Quat, Vec3),
    sph: &Spheres,
    b: &Bodies,
    props: PairProps,
    out: &mut Vec<(WallHit, ContactGeom)>,
) {
    let q = rotation.conj().compose(body.orientation);
    let mut tris = Vec::new();
    // Per patch: volume, area vector, its moment, volume-weighted point, depth.
    let mut patches: Vec<(u32, f64, Vec3, Vec3, Vec3, f64)> = Vec::new();
    let mut region: Vec<(Vec3, f64)> = Vec::with_capacity(4);
    for &o in shifts {
        let centre = rotation.rotate_inv(x + o - origin);
        // From the image's place back to the body's, in the mesh frame.
        let back = rotation.rotate_inv(-o);
        mesh.candidates(centre, p.bounding_radius, &mut tris);
        image_volumes(
            (p, q, centre, back),
            hits,
            mesh,
            rotation,
            &tris,
            &mut region,
            &mut patches,
        );
    }
    patches.sort_by_key(|e| e.0);
    for (patch, volume, area, moment, weighted, depth) in patches {
        let s2 = area.norm2();
        if !(volume > 0.0 && s2 > 0.0) {
            continue;
        }
        // The line of action of the summed area and moment, at its point nearest the
        // volume-weighted mean of the triangles' points.
        let g = weighted / volume;
        let x0 = area.cross(moment) / s2;
        let point = x0 + area * ((g - x0).dot(area) / s2);
        let point_w = origin + rotation.rotate(point);
        let normal = -rotation.rotate(area) / s2.sqrt();
        let hit = WallHit {
            overlap: depth,
            normal,
            sub: patch,
        };
        let g = wall_record(
            (w, patch),
            wall,
            (s, x),
            (depth, point_w, normal, body.cap),
            (volume, s2.sqrt()),
            body.size,
            sph,
            b,
            props,
        );
        out.push((hit, g));
    }
}

/// The shares of one image of a volume-law polyhedron (`p` turned by `q` into the mesh
/// frame, centred at `centre` there, `back` the shift to the body's own place) in the
/// wedges of the candidate triangles `tris`, added to `patches` (see
/// [`mesh_volume_contacts`]).
fn image_volumes(
    (p, q, centre, back): (&Polytope, Quat, Vec3, Vec3),
    hits: &[WallHit],
    mesh: &crate::mesh::TriMesh,
    rotation: Quat,
    tris: &[u32],
    region: &mut Vec<(Vec3, f64)>,
    patches: &mut Vec<(u32, f64, Vec3, Vec3, Vec3, f64)>,
) {
    for &t in tris {
        let t = t as usize;
        let tri = mesh.triangles[t];
        let [va, vb, vc] = mesh.corners(t);
        let nt = mesh.normal(t);
        // The body's side of the triangle: that of its bounding sphere's contact with the
        // patch (from the nearest point of the mesh to the centre), else its centre's. *Why
        // not always the centre's side:* a centre past the plane of a triangle at the mesh's
        // rim (a hopper's outlet) put the body behind it.
        let patch = mesh.patch[t];
        let toward = hits
            .iter()
            .find(|h| h.sub == patch)
            .map_or(centre - va, |h| rotation.rotate_inv(h.normal));
        let side = if nt.dot(toward) >= 0.0 { 1.0 } else { -1.0 };
        let n = nt * side;
        // The body's lowest point along n: behind the plane or not at all.
        let below = p.support_value(q.rotate_inv(-n)) - n.dot(centre - va);
        if below.is_nan() || below <= 0.0 {
            continue;
        }
        region.clear();
        region.push((n, n.dot(va)));
        let interior = (va + vb + vc) / 3.0;
        for e in 0..3 {
            let (i, j) = (tri[e], tri[(e + 1) % 3]);
            let (pi, pj) = (mesh.vertices[i as usize], mesh.vertices[j as usize]);
            let across = tris.iter().map(|&o| o as usize).find(|&o| {
                let ot = mesh.triangles[o];
                o != t && ot.contains(&i) && ot.contains(&j)
            });
            // The neighbour's normal on the body's side: a consistent winding runs the shared
            // edge the other way.
            let m = match across {
                Some(o) => {
                    let ot = mesh.triangles[o];
                    let same = (0..3).any(|k| ot[k] == i && ot[(k + 1) % 3] == j);
                    let n2 = mesh.normal(o) * if same { -side } else { side };
                    let m = n + n2;
                    if m.norm2() > 1e-12 {
                        m
                    } else {
                        n
                    }
                }
                None => n,
            };
            let mut bn = (pj - pi).cross(m);
            if bn.dot(interior - pi) < 0.0 {
                bn = -bn;
            }
            let len = bn.norm();
            if len > 0.0 {
                let bn = bn / len;
                region.push((-bn, -bn.dot(pi)));
            }
        }
        let Some((v, depth)) = overlap_volume::poly_region_volume(p, centre, q, region) else {
            continue;
        };
        let entry = match patches.iter().position(|e| e.0 == patch) {
            Some(k) => &mut patches[k],
            None => {
                patches.push((patch, 0.0, Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, 0.0));
                let k = patches.len() - 1;
                &mut patches[k]
            }
        };
        entry.1 += v.volume;
        entry.2 += v.area;
        // The full moment of the share's area (its couple too): the shares' area vectors
        // are not parallel, so their twists do not drop out of the sum.
        let point = v.point + back;
        entry.3 += point.cross(v.area) + v.couple;
        entry.4 += point * v.volume;
        entry.5 = entry.5.max(depth);
    }
}

/// The exact body of sphere `s` centred at `x` against the plane through `point` with unit
/// `normal` (into the particle's side), as contact `sub` of wall `w`.
#[allow(clippy::too_many_arguments)]
fn plane_contact(
    w: usize,
    sub: u32,
    wall: &WallState,
    point: Vec3,
    normal: Vec3,
    x: Vec3,
    s: usize,
    sph: &Spheres,
    b: &Bodies,
    ex: &Exact,
    props: PairProps,
) -> Option<ContactGeom> {
    let body = ex.body(sph, s, x);
    let (overlap, c_point, radius) = match body.surf {
        Surface::Smooth(sq) => {
            let c = contact_sq::plane_overlap(&body.placed(&sq), point, normal)?;
            (-c.distance, c.point, c.radius_b.min(body.cap))
        }
        Surface::Poly(p) => {
            let c = polytope::poly_plane(p, x, body.orientation, point, normal)?;
            (c.depth, c.point, body.cap)
        }
    };
    // A law on the overlap volume: a polyhedron's cut by the plane, through its line of
    // action (the normal is the plane's, exactly the cut's area vector).
    let (c_point, overlap_volume, contact_area) = match body.surf {
        Surface::Poly(p) if props.volume => {
            match overlap_volume::poly_plane_volume(p, x, body.orientation, point, normal) {
                Some(v) => (v.point, v.volume, v.area.norm()),
                None => (c_point, 0.0, 0.0),
            }
        }
        _ => (c_point, 0.0, 0.0),
    };

    Some(wall_record(
        (w, sub),
        wall,
        (s, x),
        (overlap, c_point, normal, radius),
        (overlap_volume, contact_area),
        body.size,
        sph,
        b,
        props,
    ))
}

/// The contact record of the exact body of sphere `s` (centred at `x`) with wall `w` as its
/// contact `sub`: `overlap`, contact point, unit normal into the particle and Hertz radius
/// (`geom`), overlap volume and contact area (`volume`), the body's `size` for the overlap
/// ratio.
#[allow(clippy::too_many_arguments)]
fn wall_record(
    (w, sub): (usize, u32),
    wall: &WallState,
    (s, x): (usize, Vec3),
    (overlap, c_point, normal, radius): (f64, Vec3, Vec3, f64),
    (overlap_volume, contact_area): (f64, f64),
    size: f64,
    sph: &Spheres,
    b: &Bodies,
    props: PairProps,
) -> ContactGeom {
    let pi = sph.owner[s] as usize;
    let lever_a = c_point - (x - sph.offset[s]);
    let (vel, omega) = (b.vel, b.omega);
    let v_rel = vel[pi] + omega[pi].cross(lever_a) - wall.velocity_at(c_point);
    let vn = v_rel.dot(normal);
    ContactGeom {
        key: crate::contact::wall_key(w, s as u32, sub),
        a: s as u32,
        b: w as u32,
        wall: true,
        interaction: props.interaction,
        overlap,
        overlap_rate: -vn,
        normal,
        tangential_velocity: v_rel - normal * vn,
        relative_angular_velocity: omega[pi] - wall.angular_velocity(),
        reduced_radius: radius,
        reduced_mass: b.mass[pi],
        young_eff: props.young_eff,
        shear_eff: props.shear_eff,
        lever_a,
        lever_b: Vec3::ZERO,
        ratio: overlap / size,
        overlap_volume,
        contact_area,
    }
}

/// A bound, per sphere, on how far any point of its body has moved since the run began: the
/// sum over evaluations of the centre's displacement plus, for a body of its own surface,
/// the chord 2 sin(θ/2)·r swept at the bounding radius r by its turn θ.
///
/// It lets the narrow phase skip a pair that was apart: if the gap along a direction u was
/// g > 0, every support function along u has since moved by at most its body's travel, so
/// the gap along u is still positive while the two travels grew by less than g, and the
/// warm test would reject the pair with the same u (the skip changes no result). The
/// conservative advancement of collision detection, applied to a neighbour-list pair.
#[derive(Debug, Default, Clone)]
pub struct Travel {
    /// Per sphere, the travel bound, m (grows by at least the true travel: see
    /// [`Travel::update`]).
    pub travel: Vec<f64>,
    pos: Vec<Vec3>,
    quat: Vec<Quat>,
    /// Counts restarts (spheres removed, or an explicit [`Travel::restart`]): budgets
    /// recorded under another epoch are void. Appended spheres start from zero without a
    /// restart (their pairs have no budgets yet).
    pub epoch: u64,
}

impl Travel {
    /// Forgets the bounds (budgets recorded before are then void).
    pub fn restart(&mut self) {
        self.travel.clear();
        self.pos.clear();
        self.quat.clear();
    }

    /// Adds the motion since the last update; `quat` holds the particles' orientations,
    /// `exact` tells per sphere whether it stands for a surface of its own.
    pub fn update(&mut self, sph: &Spheres, quat: &[Quat], exact: &[bool]) {
        let n = sph.len();
        let quat_of = |s: usize| -> Quat {
            if exact[s] {
                quat[sph.owner[s] as usize]
            } else {
                // A plain sphere is the same whatever its turn: only its centre counts.
                Quat::IDENTITY
            }
        };
        if self.travel.len() > n {
            // Spheres removed (indices renamed): start again, voiding the budgets.
            self.restart();
        }
        if self.travel.is_empty() && n > 0 {
            self.epoch += 1;
        }
        // Spheres appended (a pour, an insertion): theirs start here; the others' bounds
        // and budgets go on.
        let old = self.travel.len();
        self.travel.resize(n, 0.0);
        self.pos.extend_from_slice(&sph.pos[old..n]);
        self.quat.extend((old..n).map(quat_of));
        // Parallel: a scene of many spheres and few exact bodies pays this per sphere, and
        // it runs every step (blocks of 1 024, as the integrator's: 5 000 ellipsoids are
        // five blocks, not one).
        self.travel
            .par_iter_mut()
            .zip(self.pos.par_iter_mut().zip(self.quat.par_iter_mut()))
            .enumerate()
            .with_min_len(1024)
            .for_each(|(s, (travel, (pos, quat)))| {
                let (p, q) = (sph.pos[s], quat_of(s));
                // |vec(q q̄₀)| = sin(θ/2) for unit quaternions.
                let q0 = *quat;
                let turn = Vec3::new(q.x, q.y, q.z) * q0.w
                    - Vec3::new(q0.x, q0.y, q0.z) * q.w
                    - Vec3::new(q.x, q.y, q.z).cross(Vec3::new(q0.x, q0.y, q0.z));
                let step = (p - *pos).norm() + 2.0 * turn.norm() * sph.radius[s];
                // Rounding: the step is widened by far more than its relative error, and the
                // sum grows by more than the rounding of its two additions each time, so that
                // it never falls short of the true travel.
                let t = *travel;
                *travel = t + step * (1.0 + 1e-12) + 4e-16 * t;
                *pos = p;
                *quat = q;
            });
    }

    /// The budget a pair of spheres `i`, `j` apart by `gap` along some direction gets: it
    /// may be skipped while their travels sum to less.
    #[inline]
    pub fn budget(&self, sph: &Spheres, i: usize, j: usize, gap: f64) -> f64 {
        let t = self.travel[i] + self.travel[j];
        let size = sph.radius[i] + sph.radius[j];
        let far = |v: Vec3| v.x.abs().max(v.y.abs()).max(v.z.abs());
        let reach = far(sph.pos[i]) + far(sph.pos[j]);
        // A margin over the rounding of the gap, then and when it would be evaluated again
        // (a few ulps of the coordinates and of the sizes), and of the sum of travels.
        t + gap - 1e-10 * size - 1e-14 * reach - 1e-15 * t
    }

    /// Whether a pair with `budget` is still surely apart along its direction.
    #[inline]
    pub fn still_apart(&self, i: usize, j: usize, budget: f64) -> bool {
        self.travel[i] + self.travel[j] < budget
    }
}

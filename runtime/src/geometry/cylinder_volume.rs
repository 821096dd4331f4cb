//! The overlap volume of a convex polyhedron with a cylinder wall: Feng's contact-volume
//! quantities (see [`overlap_volume`](super::overlap_volume)) of a polyhedron inside a drum
//! (the part of the body beyond the radius) or outside a pillar (the part within it).
//!
//! **Method: slices across the axis.** The cylinder is the same at every height h along its
//! axis, so the overlap is a stack of plane regions: the body's cross-section at h (a convex
//! polygon, whose corners are where the body's edges cross the height) less the disc of
//! radius R (a drum) or within it (a pillar). Each slice is exact in closed form: the polygon
//! ∩ disc is the sum over the polygon's edges of the signed triangles from the axis, each
//! clipped by the circle into straight parts (triangles) and sectors (Green's theorem, as in
//! the polygon–circle area of computational geometry). Integrals over h then give:
//! - the volume V = ∫ A(h) dh and its first moment ∫ (centroid(h) A(h)) dh;
//! - the area vector S_A of the body's boundary inside the wall's solid and its moment, by
//!   closure from the part of the cylinder inside the body: ∫ over ∂(overlap) of n dA = 0 and
//!   of x × n dA = 0, and the cylinder's part is ∫ dh of the arcs' ∫ r̂ R dθ = R J(ê − ŝ)
//!   (J turning a vector by −90°), with x × r̂ = (h â) × r̂ on it.
//!
//! Between consecutive vertex heights the polygon's corners move linearly with h, and the
//! slice's quantities are analytic but where a corner crosses the circle (a root of a
//! quadratic in h) or a face's line through the slice touches it at a point of the face
//! (linear in h). Split there, a piece's integrand is analytic inside; at a tangency it
//! grows as depth^(3/2) (a chord's segment), which tanh-sinh quadrature integrates to near
//! rounding (Takahasi & Mori 1974; step 1/5, 31 nodes). The other pieces take 8-point
//! Gauss–Legendre, unless a face's line touches the circle off the face within a piece's
//! length of it: the crossing point of that line has its branch point there, which would
//! slow Gauss–Legendre down as an end-point singularity does. Pieces on which the slice
//! misses the overlap (tested at their middles: nothing changes inside one) are skipped,
//! and in a drum so are the intervals whose corners all stay inside.
//!
//! *Cost:* a cube's corner in a drum is some 6 pieces, about 54 slices. Each excursion of
//! a slice beyond the circle takes one sector (see [`slice`]), a drum skips the intervals
//! that no edge with an end beyond its radius spans, and a pillar tests its pieces for the
//! disc without a slice; the buffers are the thread's own. `examples/cylinder_volume_bench`
//! and `docs/performance.md` (twenty-fifth session) give the figures: 4–7 µs a cube in a drum,
//! 8–13 µs outside a pillar, 12–28 µs and 24–39 µs an icosahedron. The drum of 80 cubes spends
//! about 4 times as long in its walls phase as with the tangent plane the engine used before (which gave a flat face its whole
//! area at first touch).

use super::numerics::{tanh_sinh_nodes, Node};
use super::overlap_volume::{Sums, VolumeContact};
use super::polytope::Polytope;
use crate::math::{Quat, Vec3};

/// Tanh-sinh nodes of step 1/5 on [0, 1] with weight above 1e-14 (31 nodes): the rule
/// [`poly_cylinder_volume`] integrates each piece with. On [0, 1] it integrates polynomials
/// up to degree 6 to 3e-12 and x^(3/2) (1 − x)^(1/2) to 1e-16; step 1/8 (55 nodes) reached
/// rounding on polynomials too, at 1.8 times the cost.
fn nodes() -> &'static [Node] {
    static NODES: std::sync::OnceLock<Vec<Node>> = std::sync::OnceLock::new();
    NODES.get_or_init(|| {
        let mut n = tanh_sinh_nodes(1.0 / 5.0);
        n.retain(|k| k.w > 1e-14);
        n
    })
}

/// The 8-point Gauss–Legendre rule on [−1, 1] (abscissae and weights; Abramowitz & Stegun
/// Table 25.4), exact for polynomials up to degree 15: the rule of a piece whose slices are
/// analytic up to its ends.
const GAUSS8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];

/// A corner of the cross-section, moving with the height: at h it is `p0 + dp · h`
/// (coordinates across the axis).
#[derive(Debug, Clone, Copy)]
struct Track {
    p0: [f64; 2],
    dp: [f64; 2],
    /// The body's two faces along the edge (bits of a mask, all for more than 64 faces).
    faces: u64,
}

impl Track {
    fn at(&self, h: f64) -> [f64; 2] {
        [self.p0[0] + self.dp[0] * h, self.p0[1] + self.dp[1] * h]
    }
}

/// What one slice adds, per unit height: area, its first moment across the axis, and the
/// arcs' ∫ r̂ R dθ (the cylinder's part of the overlap's boundary, oriented as for a pillar).
#[derive(Debug, Clone, Copy, Default)]
struct Slice {
    area: f64,
    moment: [f64; 2],
    arc: [f64; 2],
}

/// The bit of face `f` in a mask of faces: all bits past the 64th face, so that a mask
/// then only over-counts.
fn face_bit(f: u32) -> u64 {
    if f < 64 {
        1 << f
    } else {
        u64::MAX
    }
}

/// A number in [0, 4) that grows with the angle of (x, y) from the x axis as `atan2` does
/// (counter-clockwise), without its cost: the polygon's corners are sorted by it.
fn pseudo_angle(x: f64, y: f64) -> f64 {
    if x == 0.0 && y == 0.0 {
        // As atan2(0, 0); no NaN into the sort.
        return 0.0;
    }
    let p = y / (x.abs() + y.abs());
    if x < 0.0 {
        2.0 - p
    } else if y < 0.0 {
        4.0 + p
    } else {
        p
    }
}

/// Whether the convex polygon `p` (counter-clockwise) and the open disc of squared radius
/// `r2` about the origin are apart: the origin outside the polygon and every edge at least
/// the radius from it. The test a pillar's piece takes at its middle (no square roots).
fn misses_disc(p: &[[f64; 2]], r2: f64) -> bool {
    let Some(&last) = p.last() else {
        return true;
    };
    let mut a = last;
    let mut holds = true;
    for &b in p {
        holds &= cross(a, b) >= 0.0;
        let d = [b[0] - a[0], b[1] - a[1]];
        let dd = d[0] * d[0] + d[1] * d[1];
        // The edge's point nearest the origin.
        let t = if dd > 0.0 {
            (-(a[0] * d[0] + a[1] * d[1]) / dd).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = [a[0] + d[0] * t, a[1] + d[1] * t];
        if q[0] * q[0] + q[1] * q[1] < r2 {
            return false;
        }
        a = b;
    }
    !holds
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// The convex polygon `p` (counter-clockwise) within the disc of radius `r` about the origin
/// (`within`), or outside it: its area, first moment and the circle's arcs inside `p`.
///
/// Over each edge, the signed triangle from the origin splits at the circle into parts
/// within the disc (triangles) and beyond it (sectors, and the triangle less the sector
/// outside the disc). The part within sums the triangles and sectors; the part outside only
/// the triangles less sectors beyond the circle, so an edge inside the disc (both ends
/// inside: the disc is convex) adds nothing and costs two products.
///
/// The sectors of consecutive parts beyond the circle (an excursion: from where the boundary
/// leaves the disc, by the corners outside, to where it comes back) add up to the one sector
/// between the excursion's ends, so each excursion takes one sector (one `atan2`, two square
/// roots) instead of one per edge. *Why it holds:* a convex polygon that does not hold the
/// origin lies within an angle below π seen from it, so the angle from one end to the other
/// is the one `atan2` gives. A polygon that holds the origin (or has it on an edge) takes a
/// sector per part, as each part's angle is below π.
fn slice(p: &[[f64; 2]], r: f64, within: bool) -> Slice {
    let mut s = Slice::default();
    let n = p.len();
    if n < 3 {
        return s;
    }
    let r2 = r * r;
    let mut prev = p[n - 1];
    let holds_origin = p.iter().all(|&b| {
        let c = cross(prev, b) >= 0.0;
        prev = b;
        c
    });
    // The signed triangle (origin, a, b), added with the sign `k`.
    let tri = |s: &mut Slice, a: [f64; 2], b: [f64; 2], k: f64| {
        let t = 0.5 * cross(a, b) * k;
        s.area += t;
        s.moment[0] += (a[0] + b[0]) / 3.0 * t;
        s.moment[1] += (a[1] + b[1]) / 3.0 * t;
    };
    // The signed sector of the circle from the direction of `a` to that of `b` (their angle
    // below π: the boundary between them lies outside the disc), added with the sign `k`,
    // and its arc ∫ (cos θ, sin θ) R dθ = R J(ub − ua), J(x, y) = (y, −x).
    let sector = |s: &mut Slice, a: [f64; 2], b: [f64; 2], k: f64| {
        let (la, lb) = (
            (a[0] * a[0] + a[1] * a[1]).sqrt(),
            (b[0] * b[0] + b[1] * b[1]).sqrt(),
        );
        if la == 0.0 || lb == 0.0 {
            return;
        }
        let (ua, ub) = ([a[0] / la, a[1] / la], [b[0] / lb, b[1] / lb]);
        // atan2 does not need unit vectors: the angle of b seen from a.
        let th = cross(a, b).atan2(a[0] * b[0] + a[1] * b[1]);
        let arc = [r * (ub[1] - ua[1]), -r * (ub[0] - ua[0])];
        s.area += 0.5 * r2 * th * k;
        s.moment[0] += r2 / 3.0 * arc[0] * k;
        s.moment[1] += r2 / 3.0 * arc[1] * k;
        s.arc[0] += arc[0];
        s.arc[1] += arc[1];
    };
    let k_sector = if within { 1.0 } else { -1.0 };
    // The excursion under way: where it left the disc (or the walk's first corner).
    let mut open: Option<[f64; 2]> = None;
    // A part of an edge beyond the circle, from `a` to `b`; `ends` if the boundary comes
    // back into the disc at `b`.
    let beyond = |s: &mut Slice, open: &mut Option<[f64; 2]>, a: [f64; 2], b: [f64; 2], ends| {
        if !within {
            tri(s, a, b, 1.0);
        }
        if holds_origin {
            sector(s, a, b, k_sector);
            return;
        }
        let from = *open.get_or_insert(a);
        if ends {
            sector(s, from, b, k_sector);
            *open = None;
        }
    };
    // An excursion that ended exactly at a corner on the circle (only through rounding: a
    // part beyond ends inside the disc at a crossing).
    let close_at = |s: &mut Slice, open: &mut Option<[f64; 2]>, a: [f64; 2]| {
        if let Some(from) = open.take() {
            if !holds_origin {
                sector(s, from, a, k_sector);
            }
        }
    };
    let mut a = p[n - 1];
    for &b in p {
        let c = a[0] * a[0] + a[1] * a[1] - r2;
        let cb = b[0] * b[0] + b[1] * b[1] - r2;
        if !within && c <= 0.0 && cb <= 0.0 {
            close_at(&mut s, &mut open, a);
            a = b;
            continue;
        }
        let d = [b[0] - a[0], b[1] - a[1]];
        let dd = d[0] * d[0] + d[1] * d[1];
        let ad = a[0] * d[0] + a[1] * d[1];
        let disc = ad * ad - dd * c;
        if dd <= 0.0 || disc <= 0.0 {
            // The edge's line misses the open disc: all of it beyond.
            beyond(&mut s, &mut open, a, b, false);
            a = b;
            continue;
        }
        let q = disc.sqrt();
        let (lo, hi) = (((-ad - q) / dd).max(0.0), ((-ad + q) / dd).min(1.0));
        if lo >= hi {
            beyond(&mut s, &mut open, a, b, false);
            a = b;
            continue;
        }
        let at = |t: f64| [a[0] + d[0] * t, a[1] + d[1] * t];
        let (pl, ph) = (
            if lo > 0.0 { at(lo) } else { a },
            if hi < 1.0 { at(hi) } else { b },
        );
        if lo > 0.0 {
            beyond(&mut s, &mut open, a, pl, true);
        } else {
            close_at(&mut s, &mut open, a);
        }
        if within {
            tri(&mut s, pl, ph, 1.0);
        }
        if hi < 1.0 {
            beyond(&mut s, &mut open, ph, b, false);
        }
        a = b;
    }
    // The walk began inside an excursion: its first part, to where the walk closed.
    if let Some(from) = open {
        sector(&mut s, from, p[n - 1], k_sector);
    }
    s
}

/// The contact-volume quantities of polyhedron `a` (centre `ca`, orientation `qa`) with the
/// wall of the infinite cylinder of unit `axis` through `center` and radius `radius`: with
/// the body `inside` (a drum) the part of it beyond the radius, else (a pillar) the part
/// within it. `None` when they share no volume. The area vector points from the body into the
/// wall, as [`VolumeContact::area`] does.
pub fn poly_cylinder_volume(
    a: &Polytope,
    ca: Vec3,
    qa: Quat,
    cylinder: (Vec3, Vec3, f64),
    inside: bool,
) -> Option<VolumeContact> {
    by_slices(a, ca, qa, cylinder, inside, false)
}

/// Reused buffers of one thread's [`by_slices`] (no allocation per contact).
#[derive(Default)]
struct Scratch {
    /// The body's vertices: height along the axis and coordinates across it.
    local: Vec<(f64, [f64; 2])>,
    heights: Vec<f64>,
    /// The body's face planes, turned into the world frame.
    planes: Vec<(Vec3, f64)>,
    tangents: Vec<f64>,
    /// Heights of face lines' tangencies with the circle, with the face's bit.
    branch: Vec<(f64, u64)>,
    tracks: Vec<Track>,
    order: Vec<(f64, Track)>,
    cuts: Vec<(f64, bool)>,
    poly: Vec<[f64; 2]>,
    pts: Vec<[f64; 2]>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// [`poly_cylinder_volume`], with tanh-sinh on every piece when `reference` (the tests'
/// check of the Gauss–Legendre pieces).
fn by_slices(
    a: &Polytope,
    ca: Vec3,
    qa: Quat,
    cylinder: (Vec3, Vec3, f64),
    inside: bool,
    reference: bool,
) -> Option<VolumeContact> {
    SCRATCH.with_borrow_mut(|sc| by_slices_in(sc, a, (ca, qa), cylinder, inside, reference))
}

/// [`by_slices`] with the buffers of `sc`.
fn by_slices_in(
    sc: &mut Scratch,
    a: &Polytope,
    (ca, qa): (Vec3, Quat),
    (center, axis, radius): (Vec3, Vec3, f64),
    inside: bool,
    reference: bool,
) -> Option<VolumeContact> {
    let Scratch {
        local,
        heights,
        planes,
        tangents,
        branch,
        tracks,
        order,
        cuts,
        poly,
        pts,
    } = sc;
    let ax = axis / axis.norm();
    let t = if ax.x.abs() < 0.9 {
        Vec3::new(1.0, 0.0, 0.0)
    } else {
        Vec3::new(0.0, 1.0, 0.0)
    };
    let e1 = {
        let p = t - ax * t.dot(ax);
        p / p.norm()
    };
    let e2 = ax.cross(e1);
    // Heights from the point of the axis level with the body's centre (so that they are of
    // the body's size), coordinates across the axis from the axis.
    let o = center + ax * (ca - center).dot(ax);
    local.clear();
    local.extend(a.vertices.iter().map(|v| {
        let w = ca + qa.rotate(*v) - o;
        (w.dot(ax), [w.dot(e1), w.dot(e2)])
    }));
    let r2 = radius * radius;
    let beyond = |p: [f64; 2]| p[0] * p[0] + p[1] * p[1] > r2;
    // In a drum, a body with every vertex inside the radius is inside (the disc is convex).
    if inside && !local.iter().any(|l| beyond(l.1)) {
        return None;
    }
    heights.clear();
    heights.extend(local.iter().map(|l| l.0));
    heights.sort_by(f64::total_cmp);
    heights.dedup();
    // Each face's line through a slice is n_u u + n_v v = off − n_h h, at distance
    // |off − n_h h| / |(n_u, n_v)| from the axis: it touches the circle at two heights, an
    // event of the slices only where the point of contact lies on the face (within the
    // body's other face planes).
    planes.clear();
    planes.extend(a.faces.iter().map(|f| (qa.rotate(f.normal), f.offset)));
    let tol = 1e-9 * a.bounding_radius;
    tangents.clear();
    branch.clear();
    for (f, &(n, offset)) in planes.iter().enumerate() {
        let off = offset + n.dot(ca - o);
        let (nu, nv, nh) = (n.dot(e1), n.dot(e2), n.dot(ax));
        let across = nu.hypot(nv);
        if nh.abs() > 1e-12 && across > 0.0 {
            for side in [-1.0, 1.0] {
                let h = (off + side * radius * across) / nh;
                // The line's point nearest the axis: (off − n_h h) (n_u, n_v) / across².
                let k = (off - nh * h) / (across * across);
                let x = o + ax * h + e1 * (k * nu) + e2 * (k * nv);
                branch.push((h, face_bit(f as u32)));
                // A tangency beyond the body's heights is on no face (and cuts no piece).
                let within = h >= heights[0] && h <= heights[heights.len() - 1];
                if within && planes.iter().all(|&(m, d)| m.dot(x - ca) <= d + tol) {
                    tangents.push(h);
                }
            }
        }
    }
    let nodes = nodes();
    // (tracks, order, cuts: the corners of an interval, in their order around the polygon,
    // and the heights where its slices stop being analytic, with whether a face's line
    // touches the circle there; poly, pts: one slice's polygon.)
    // ∫ dh of: area, moment across (2), area × h, arcs (2), arcs × h (2).
    let mut sum = [0.0f64; 8];
    for win in heights.windows(2) {
        let (h0, h1) = (win[0], win[1]);
        if h1 - h0 <= 0.0 {
            continue;
        }
        // The edges that span the interval are the polygon's corners, in their order around
        // it at the middle (the order holds inside: the polygon stays convex, its corners
        // the same edges).
        tracks.clear();
        // In a drum, only an edge with an end beyond the radius reaches beyond it.
        let mut reaches = !inside;
        for e in &a.edges {
            let (pa, pb) = (local[e.a as usize], local[e.b as usize]);
            let (lo, hi) = if pa.0 <= pb.0 { (pa, pb) } else { (pb, pa) };
            if lo.0 <= h0 && hi.0 >= h1 {
                reaches |= beyond(pa.1) || beyond(pb.1);
                let s = hi.0 - lo.0;
                let dp = [(hi.1[0] - lo.1[0]) / s, (hi.1[1] - lo.1[1]) / s];
                tracks.push(Track {
                    p0: [lo.1[0] - dp[0] * lo.0, lo.1[1] - dp[1] * lo.0],
                    dp,
                    faces: face_bit(e.left) | face_bit(e.right),
                });
            }
        }
        if tracks.len() < 3 || !reaches {
            continue;
        }
        // In a drum, an interval whose corners are all inside at both ends is inside
        // throughout (each corner's squared distance from the axis is convex in h).
        if inside {
            let within = |h: f64| tracks.iter().all(|t| !beyond(t.at(h)));
            if within(h0) && within(h1) {
                continue;
            }
        }
        let mid = 0.5 * (h0 + h1);
        pts.clear();
        pts.extend(tracks.iter().map(|t| t.at(mid)));
        let c = pts
            .iter()
            .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
        let c = [c[0] / pts.len() as f64, c[1] / pts.len() as f64];
        order.clear();
        order.extend(
            tracks
                .iter()
                .zip(pts.iter())
                .map(|(t, p)| (pseudo_angle(p[0] - c[0], p[1] - c[1]), *t)),
        );
        order.sort_by(|x, y| x.0.total_cmp(&y.0));
        // Where the slice's quantities are not analytic: a corner on the circle, a face's
        // line touching it.
        cuts.clear();
        cuts.push((h0, false));
        cuts.push((h1, false));
        for (_, t) in order.iter() {
            let (qa2, qb, qc) = (
                t.dp[0] * t.dp[0] + t.dp[1] * t.dp[1],
                t.p0[0] * t.dp[0] + t.p0[1] * t.dp[1],
                t.p0[0] * t.p0[0] + t.p0[1] * t.p0[1] - radius * radius,
            );
            let disc = qb * qb - qa2 * qc;
            if qa2 > 0.0 && disc > 0.0 {
                let q = disc.sqrt();
                cuts.push(((-qb - q) / qa2, false));
                cuts.push(((-qb + q) / qa2, false));
            }
        }
        cuts.extend(tangents.iter().map(|&h| (h, true)));
        cuts.retain(|&(h, _)| h >= h0 && h <= h1);
        cuts.sort_by(|x, y| x.0.total_cmp(&y.0));
        cuts.dedup_by(|b, a| {
            // A repeated height is a tangency if either is.
            let same = a.0 == b.0;
            if same {
                a.1 |= b.1;
            }
            same
        });
        let at = |h: f64, poly: &mut Vec<[f64; 2]>| {
            poly.clear();
            poly.extend(order.iter().map(|(_, t)| t.at(h)));
            slice(poly, radius, !inside)
        };
        for piece in cuts.windows(2) {
            let ((l, tl), (u, tu)) = (piece[0], piece[1]);
            let w = u - l;
            if w <= 0.0 {
                continue;
            }
            // Nothing changes inside a piece: where its middle has no overlap, none of it has
            // (beyond a drum's radius only a corner can reach).
            let hm = l + 0.5 * w;
            let empty = if inside {
                order.iter().all(|(_, t)| !beyond(t.at(hm)))
            } else {
                poly.clear();
                poly.extend(order.iter().map(|(_, t)| t.at(hm)));
                misses_disc(poly, radius * radius)
            };
            if empty {
                continue;
            }
            let mut add = |h: f64, k: f64| {
                let s = at(h, poly);
                sum[0] += k * s.area;
                sum[1] += k * s.moment[0];
                sum[2] += k * s.moment[1];
                sum[3] += k * s.area * h;
                sum[4] += k * s.arc[0];
                sum[5] += k * s.arc[1];
                sum[6] += k * s.arc[0] * h;
                sum[7] += k * s.arc[1] * h;
            };
            // A tangency off the face is no event, but the crossing of the face's line with
            // the circle has its branch point there: near a piece (within its length) it
            // slows Gauss–Legendre down as an end-point singularity would.
            // Only a face whose side of the polygon crosses the circle in the piece has its
            // crossing in the slices, and in a drum such a side has a corner beyond the
            // radius at an end of the piece (a corner's squared distance from the axis is
            // convex in h).
            let crossing = if inside {
                order
                    .iter()
                    .filter(|(_, t)| beyond(t.at(l)) || beyond(t.at(u)))
                    .fold(0, |m, (_, t)| m | t.faces)
            } else {
                u64::MAX
            };
            let near = branch
                .iter()
                .any(|&(t, f)| f & crossing != 0 && t >= l - w && t <= u + w);
            if tl || tu || near || reference {
                // A chord's segment at a tangency grows as depth^(3/2): tanh-sinh.
                for nd in nodes {
                    // The node's height, from the nearer end (its distance to it exact).
                    let h = if nd.x <= 0.5 {
                        l + w * nd.x
                    } else {
                        u - w * nd.xc
                    };
                    add(h, w * nd.w);
                }
            } else {
                // Analytic up to both ends: Gauss–Legendre.
                for (x, wt) in GAUSS8 {
                    add(hm + 0.5 * w * x, 0.5 * w * wt);
                }
            }
        }
    }
    // The cylinder's part of the overlap's boundary has outward normal r̂ for a pillar (the
    // overlap within it) and −r̂ for a drum; S_A is minus its area vector.
    let sign = if inside { 1.0 } else { -1.0 };
    let arc = e1 * sum[4] + e2 * sum[5];
    let harc = e1 * sum[6] + e2 * sum[7];
    // Below rounding of the body's size: a grazing touch, no overlap to speak of (its
    // sliver's line of action would be noise).
    if sum[0] <= 1e-13 * a.bounding_radius.powi(3) {
        return None;
    }
    let sums = Sums {
        volume: sum[0],
        moment1: e1 * sum[1] + e2 * sum[2] + ax * sum[3],
        area: arc * sign,
        // ∫ (h â) × (arcs) dh, with the same sign.
        torque: ax.cross(harc) * sign,
    };
    sums.contact(o)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ polynomials on [0, 1] (to 5e-12) and an end-point singularity (to 1e-14); the
    /// Gauss rule's polynomials to rounding.
    #[test]
    fn the_rule_integrates_polynomials() {
        assert_eq!(nodes().len(), 31);
        for k in 0..7 {
            let s: f64 = nodes().iter().map(|n| n.w * n.x.powi(k)).sum();
            assert!((s - 1.0 / (k + 1) as f64).abs() < 5e-12, "x^{k}: {s}");
        }
        // An end-point singularity like a chord's segment's, ∫ x^(3/2) = 2/5.
        let s: f64 = nodes().iter().map(|n| n.w * n.x.powf(1.5)).sum();
        assert!((s - 0.4).abs() < 1e-14, "{s}");
        // Gauss–Legendre: ∫ x^k over [−1, 1] = 2/(k + 1) for even k, 0 for odd, k ≤ 15.
        for k in 0..16 {
            let s: f64 = GAUSS8.iter().map(|(x, w)| w * x.powi(k)).sum();
            let want = if k % 2 == 0 {
                2.0 / (k + 1) as f64
            } else {
                0.0
            };
            assert!((s - want).abs() < 1e-15, "x^{k}: {s}");
        }
    }

    /// Random bodies (a cube, an icosahedron, a random 14-point hull) against drums and
    /// pillars, shallow and deep: the pieces that take Gauss–Legendre (analytic, no
    /// branch point within their length) agree with tanh-sinh on every piece to 1e-10 of
    /// the volume and of the area vector, and the lines of action to 1e-9 of the size.
    #[test]
    fn gauss_pieces_agree_with_tanh_sinh_everywhere() {
        use crate::geometry::polyhedron::ConvexPolyhedron;
        use crate::rng::Rng;
        let hull = |pts: &[Vec3]| {
            let h = ConvexPolyhedron::from_points(pts).expect("hull");
            Polytope::from_hull(&h, h.centroid(), Quat::IDENTITY).expect("faces")
        };
        let cube: Vec<Vec3> = (0..8)
            .map(|k| {
                let s = |b: usize| if k >> b & 1 == 1 { 1.0 } else { -1.0 };
                Vec3::new(s(0), s(1), s(2))
            })
            .collect();
        let g = 0.5 * (1.0 + 5f64.sqrt());
        let mut ico = Vec::new();
        for (a, b) in [(1.0, g), (-1.0, g), (1.0, -g), (-1.0, -g)] {
            ico.push(Vec3::new(0.0, a, b));
            ico.push(Vec3::new(a, b, 0.0));
            ico.push(Vec3::new(b, 0.0, a));
        }
        let mut rng = Rng::new(17);
        let cloud: Vec<Vec3> = (0..14)
            .map(|_| {
                Vec3::new(
                    rng.uniform(-1.5, 1.5),
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-0.7, 0.7),
                )
            })
            .collect();
        let bodies = [hull(&cube), hull(&ico), hull(&cloud)];
        let axis = Vec3::new(0.3, -0.2, 1.0) / Vec3::new(0.3, -0.2, 1.0).norm();
        let e1 = {
            let t = Vec3::new(1.0, 0.0, 0.0);
            let p = t - axis * t.dot(axis);
            p / p.norm()
        };
        let e2 = axis.cross(e1);
        let center = Vec3::new(0.4, 0.1, -0.3);
        let mut compared = 0;
        for body in &bodies {
            let r = 8.0;
            for inside in [true, false] {
                for _ in 0..150 {
                    let q = Quat::from_axis_angle(
                        Vec3::new(
                            rng.uniform(-1.0, 1.0),
                            rng.uniform(-1.0, 1.0),
                            rng.uniform(-1.0, 1.0),
                        ),
                        rng.uniform(0.0, 6.3),
                    )
                    .normalized();
                    let phi = rng.uniform(0.0, 6.3);
                    let gap = rng.uniform(0.0, 1.8) * body.bounding_radius;
                    let rho = if inside { r - gap } else { r + gap };
                    let x = center
                        + (e1 * phi.cos() + e2 * phi.sin()) * rho
                        + axis * rng.uniform(-2.0, 2.0);
                    let cyl = (center, axis, r);
                    let fast = by_slices(body, x, q, cyl, inside, false);
                    let slow = by_slices(body, x, q, cyl, inside, true);
                    match (fast, slow) {
                        (Some(f), Some(s)) => {
                            compared += 1;
                            assert!(
                                (f.volume - s.volume).abs() <= 1e-10 * s.volume,
                                "{f:?} {s:?}"
                            );
                            assert!(
                                (f.area - s.area).norm() <= 1e-10 * s.area.norm(),
                                "{f:?} {s:?}"
                            );
                            assert!((f.point - s.point).norm() <= 1e-9, "{f:?} {s:?}");
                        }
                        (None, None) => {}
                        // A grazing contact: rounding decides whether its sliver counts.
                        (f, s) => {
                            let v = f.or(s).map_or(0.0, |c| c.volume);
                            assert!(v < 1e-11 * body.bounding_radius.powi(3), "{f:?} {s:?}");
                        }
                    }
                }
            }
        }
        assert!(compared > 300, "{compared}");
    }

    /// A square across the circle's edge: the part outside the disc is the square less a
    /// circular segment, closed form (a = ∫ √(r² − y²) dy).
    #[test]
    fn a_slice_is_exact() {
        let r = 1.0;
        let (x0, x1, w) = (0.5, 1.3, 0.4);
        let p = [[x0, -w], [x1, -w], [x1, w], [x0, w]];
        let prim = |y: f64| 0.5 * (y * (r * r - y * y).sqrt() + r * r * (y / r).asin());
        let inner = prim(w) - prim(-w) - 2.0 * w * x0;
        let out = slice(&p, r, false);
        let total = 2.0 * w * (x1 - x0);
        assert!((out.area - (total - inner)).abs() < 1e-15, "{out:?}");
        let within = slice(&p, r, true);
        assert!((within.area - inner).abs() < 1e-15, "{within:?}");
        // The arc inside the square runs from −asin(w) to asin(w): ∫ r̂ dθ = (2w, 0).
        assert!((within.arc[0] - 2.0 * w).abs() < 1e-15 && within.arc[1].abs() < 1e-15);
        // Its first moment about y = 0 vanishes by symmetry; about x: ∫∫ x over the part
        // within = ∫ (r² − y² − x0²)/2 dy.
        let mx = 0.5 * (2.0 * w * (r * r - x0 * x0) - 2.0 * w * w * w / 3.0);
        assert!((within.moment[0] - mx).abs() < 1e-15, "{within:?}");
        assert!(within.moment[1].abs() < 1e-15);
    }

    /// The convex polygon `p` clipped to the half-plane n · x ≤ off (Sutherland–Hodgman).
    fn clip_half(p: &[[f64; 2]], n: [f64; 2], off: f64) -> Vec<[f64; 2]> {
        let mut out = Vec::new();
        for k in 0..p.len() {
            let (a, b) = (p[k], p[(k + 1) % p.len()]);
            let (da, db) = (
                n[0] * a[0] + n[1] * a[1] - off,
                n[0] * b[0] + n[1] * b[1] - off,
            );
            if da <= 0.0 {
                out.push(a);
            }
            if (da < 0.0) != (db < 0.0) && da != db {
                let t = da / (da - db);
                out.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
            }
        }
        out
    }

    /// Random convex polygons against the unit circle, among them polygons inside it,
    /// outside it, across it, holding its centre, and a corner on it: [`slice`]'s area and
    /// moment within the disc against the polygon clipped by a circumscribed regular
    /// 2¹³-gon (the same in the limit; its excess area over the disc, N tan(π/N) − π ≈
    /// π³/(3N²), is 1.5e-7, so 4e-7), the circle's arcs inside the polygon against the
    /// clipped polygon's edges on the 2¹³-gon (2e-6: where the polygon crosses the circle, the
    /// partial edge's normal is off by up to π/N over a length up to 2π/N, 3e-7 an end), and the part outside as the polygon less the part within (1e-13).
    #[test]
    fn slices_agree_with_a_fine_polygon_of_the_circle() {
        let mut rng = crate::rng::Rng::new(23);
        let n_gon = 1 << 13;
        // Circumscribed: its edges' lines at distance 1 from the centre.
        let planes: Vec<[f64; 2]> = (0..n_gon)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / n_gon as f64;
                [t.cos(), t.sin()]
            })
            .collect();
        for case in 0..240 {
            // A convex polygon: points on an ellipse of random size, centre and tilt.
            let m = 3 + case % 6;
            let (ax, by) = (rng.uniform(0.1, 1.5), rng.uniform(0.1, 1.5));
            let c = match case % 4 {
                0 => [rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)],
                _ => {
                    let (t, d) = (rng.uniform(0.0, 6.3), rng.uniform(0.5, 2.5));
                    [d * t.cos(), d * t.sin()]
                }
            };
            let tilt = rng.uniform(0.0, 3.2);
            let mut angles: Vec<f64> = (0..m)
                .map(|_| rng.uniform(0.0, std::f64::consts::TAU))
                .collect();
            angles.sort_by(f64::total_cmp);
            let mut p: Vec<[f64; 2]> = angles
                .iter()
                .map(|&t| {
                    let (x, y) = (ax * t.cos(), by * t.sin());
                    let (ct, st) = (tilt.cos(), tilt.sin());
                    [c[0] + ct * x - st * y, c[1] + st * x + ct * y]
                })
                .collect();
            if case % 7 == 3 {
                // A corner on the circle.
                let l = (p[0][0] * p[0][0] + p[0][1] * p[0][1]).sqrt();
                p[0] = [p[0][0] / l, p[0][1] / l];
                let mut prev = p[m - 1];
                let convex = (0..m).all(|k| {
                    let (a, b) = (prev, p[k]);
                    let nb = p[(k + 1) % m];
                    prev = b;
                    cross([b[0] - a[0], b[1] - a[1]], [nb[0] - b[0], nb[1] - b[1]]) > 0.0
                });
                if !convex {
                    continue;
                }
            }
            let mut clipped = p.clone();
            for &nk in &planes {
                clipped = clip_half(&clipped, nk, 1.0);
                if clipped.len() < 3 {
                    clipped.clear();
                    break;
                }
            }
            let (mut area, mut mom, mut arc) = (0.0, [0.0; 2], [0.0; 2]);
            for k in 0..clipped.len() {
                let (a, b) = (clipped[k], clipped[(k + 1) % clipped.len()]);
                let t = 0.5 * cross(a, b);
                area += t;
                mom[0] += (a[0] + b[0]) / 3.0 * t;
                mom[1] += (a[1] + b[1]) / 3.0 * t;
                // An edge on the 2¹³-gon: its outward normal times its length.
                let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
                if (mid[0] * mid[0] + mid[1] * mid[1]).sqrt() > 1.0 - 1e-6 {
                    arc[0] += b[1] - a[1];
                    arc[1] += -(b[0] - a[0]);
                }
            }
            let within = slice(&p, 1.0, true);
            let outside = slice(&p, 1.0, false);
            let tol = 4e-7;
            assert!(
                (within.area - area).abs() < tol,
                "{case}: {within:?} {area}"
            );
            assert!(
                (within.moment[0] - mom[0]).abs() < tol && (within.moment[1] - mom[1]).abs() < tol,
                "{case}: {within:?} {mom:?}"
            );
            assert!(
                (within.arc[0] - arc[0]).abs() < 2e-6 && (within.arc[1] - arc[1]).abs() < 2e-6,
                "{case}: {within:?} {arc:?}"
            );
            let (mut total, mut tm) = (0.0, [0.0; 2]);
            for k in 0..m {
                let (a, b) = (p[k], p[(k + 1) % m]);
                let t = 0.5 * cross(a, b);
                total += t;
                tm[0] += (a[0] + b[0]) / 3.0 * t;
                tm[1] += (a[1] + b[1]) / 3.0 * t;
            }
            assert!(
                (outside.area - (total - within.area)).abs() < 1e-13,
                "{case}"
            );
            assert!((outside.moment[0] - (tm[0] - within.moment[0])).abs() < 1e-13);
            assert!((outside.moment[1] - (tm[1] - within.moment[1])).abs() < 1e-13);
            assert!((outside.arc[0] - within.arc[0]).abs() < 1e-13, "{case}");
            assert!((outside.arc[1] - within.arc[1]).abs() < 1e-13, "{case}");
        }
    }
}

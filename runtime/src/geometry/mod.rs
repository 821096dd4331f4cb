//! Geometry of non-spherical particle shapes (issue 5): pure functions, no engine state.
//!
//! - [`superquadric`] — superquadrics (ellipsoids at blockiness (2, 2)): inside–outside
//!   function, closed-form volume and inertia (Beta functions), support map, normals,
//!   principal curvatures, bounding sphere and box, surface area by quadrature.
//! - [`polyhedron`] — convex polyhedra from a point cloud (own incremental convex hull), mass
//!   properties by signed tetrahedra, support map, projected area.
//! - [`descriptors`] — shape descriptors of the review's Table 5 (sphericities, projected
//!   area, Corey shape factor, aspect ratio).
//! - [`multisphere`] — `clump_of`: an N-sphere stand-in for a convex shape, with its errors.
//! - [`contact_sq`] — signed distance, normal and contact point of superquadric pairs and of an
//!   ellipsoid or superquadric against a plane.
//! - [`polytope`] — convex polyhedra as contact bodies: faces, edges, the separating-axis test
//!   of polyhedron pairs, polyhedra against spheres and planes.
//! - [`sq_poly`] — signed distance, normal and contact point of an ellipsoid or superquadric
//!   against a convex polyhedron: the separating-axis gap maximised over the polyhedron's
//!   faces, vertices and edges.
//! - [`cylinder_volume`] — the overlap volume of a convex polyhedron with a drum or a pillar
//!   (slices across the axis, each exact, integrated by tanh-sinh quadrature).
//! - [`numerics`] — Gamma/Beta functions, tanh-sinh quadrature, small linear algebra.
//!
//! All lengths are in the shape's own units (SI in the engine); mass properties are per unit
//! density. The engine reaches them through `shapes::ShapeInfo` (mass properties, the
//! prepared surfaces) and `exact` (the narrow phase of every exact and polyhedral pair).

pub mod contact_sq;
pub mod cylinder_volume;
pub mod descriptors;
pub mod ellipsoid_lanes;
pub mod mesh_convex;
pub mod multisphere;
pub mod numerics;
pub mod overlap_volume;
pub mod polyhedron;
pub mod polytope;
pub mod sq_poly;
pub mod superquadric;

use crate::math::{Quat, Vec3};

/// Why a geometric construction failed (degenerate or out-of-range input).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A parameter outside its valid range (non-finite, non-positive …).
    #[error("invalid shape parameter: {0}")]
    InvalidParameter(String),
    /// Input that defines no solid (too few points, coincident, collinear or coplanar points).
    #[error("degenerate shape: {0}")]
    Degenerate(String),
    /// A numerical procedure that did not reach its tolerance.
    #[error("no convergence: {0}")]
    NoConvergence(String),
}

/// Mass properties per unit density: volume, centre of mass and principal frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// Volume, m³ (mass = density × volume).
    pub volume: f64,
    /// Centre of mass in the shape frame, m.
    pub centroid: Vec3,
    /// Principal moments of inertia per unit density (ascending), m⁵.
    pub principal_inertia: Vec3,
    /// Rotation from the principal (body) frame to the shape frame.
    pub body_to_shape: Quat,
}

/// An oriented bounding box: centre, half extents along its own axes, and the rotation from
/// the box axes to the frame it is expressed in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    /// Centre, m.
    pub center: Vec3,
    /// Half extents along the box axes, m.
    pub half_extents: Vec3,
    /// Rotation from the box axes to the containing frame.
    pub rotation: Quat,
}

/// A convex shape given by its support map in its own frame (the origin inside the shape).
///
/// `support(d)` returns the point of the shape farthest along `d` (any non-zero length); the
/// support function is `h(d) = d · support(d)`.
pub trait SupportMap {
    /// The farthest point of the shape along `d`.
    fn support(&self, d: Vec3) -> Vec3;
}

/// An orthonormal pair (t1, t2) perpendicular to the unit vector `n`, right-handed with `n`
/// (Duff et al. 2017, "Building an orthonormal basis, revisited": branch on the sign of n.z).
pub fn tangent_basis(n: Vec3) -> (Vec3, Vec3) {
    let s = if n.z >= 0.0 { 1.0 } else { -1.0 };
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + s * n.x * n.x * a, s * b, -s * n.x),
        Vec3::new(b, s + n.y * n.y * a, -n.y),
    )
}

/// A convex particle shape with exact geometry: the input of descriptors and `clump_of`.
#[derive(Debug, Clone, PartialEq)]
pub enum ConvexShape {
    /// A superquadric or ellipsoid (centred at the shape-frame origin).
    Superquadric(superquadric::Superquadric),
    /// A convex polyhedron (vertices in the shape frame).
    Polyhedron(polyhedron::ConvexPolyhedron),
}

impl ConvexShape {
    /// The exact shape of a scene shape, for the kinds that have one (ellipsoid, superquadric,
    /// polyhedron); `None` for spheres, clumps and `clump_of`.
    pub fn from_kind(kind: &crate::scene::ShapeKind) -> Option<Result<ConvexShape, GeometryError>> {
        use crate::scene::ShapeKind;
        Some(match kind {
            ShapeKind::Ellipsoid { semi_axes } => {
                superquadric::Superquadric::ellipsoid(Vec3::from_array(*semi_axes))
                    .map(ConvexShape::Superquadric)
            }
            ShapeKind::Superquadric {
                semi_axes,
                blockiness,
            } => superquadric::Superquadric::new(Vec3::from_array(*semi_axes), *blockiness)
                .map(ConvexShape::Superquadric),
            ShapeKind::Polyhedron { vertices } => {
                let pts: Vec<Vec3> = vertices.iter().map(|v| Vec3::from_array(*v)).collect();
                polyhedron::ConvexPolyhedron::from_points(&pts).map(ConvexShape::Polyhedron)
            }
            _ => return None,
        })
    }

    /// Mass properties per unit density.
    pub fn mass_properties(&self) -> MassProperties {
        match self {
            ConvexShape::Superquadric(s) => s.mass_properties(),
            ConvexShape::Polyhedron(p) => p.mass_properties(),
        }
    }

    /// Volume and moments about the shape-frame origin (unit density).
    pub fn moments(&self) -> crate::shapes::Moments {
        match self {
            ConvexShape::Superquadric(s) => s.moments(),
            ConvexShape::Polyhedron(p) => p.moments(),
        }
    }

    /// Surface area, m².
    pub fn surface_area(&self) -> f64 {
        match self {
            ConvexShape::Superquadric(s) => s.surface_area(),
            ConvexShape::Polyhedron(p) => p.surface_area(),
        }
    }

    /// Shadow area on the plane normal to `d` (shape frame), m².
    pub fn projected_area(&self, d: Vec3) -> f64 {
        match self {
            ConvexShape::Superquadric(s) => s.projected_area(d),
            ConvexShape::Polyhedron(p) => p.projected_area(d),
        }
    }

    /// Radius of the largest ball centred at the interior point `p` (shape frame) that fits
    /// inside: min over unit v of h(v) − v·p (a convex body is the intersection of its
    /// supporting half-spaces). Exact over the face planes for a polyhedron; for a
    /// superquadric a search over 800 Fibonacci directions refined by a pattern search on
    /// the sphere. Negative outside.
    pub fn inscribed_radius(&self, p: Vec3) -> f64 {
        match self {
            ConvexShape::Polyhedron(poly) => (0..poly.triangles().len())
                .map(|t| {
                    let [a, b, c] = poly.triangle(t);
                    let n = (b - a).cross(c - a);
                    let n = n / n.norm();
                    n.dot(a - p)
                })
                .fold(f64::INFINITY, f64::min),
            ConvexShape::Superquadric(s) => {
                let g = |v: Vec3| s.support(v).dot(v) - v.dot(p);
                minimise_on_sphere(&g, 800)
            }
        }
    }
}

/// Minimum of `g` over unit vectors: the best of `n` Fibonacci-lattice directions refined by
/// a pattern search in the tangent plane (step halved down to 1e-12 rad).
pub fn minimise_on_sphere(g: &dyn Fn(Vec3) -> f64, n: usize) -> f64 {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut best = (Vec3::new(0.0, 0.0, 1.0), f64::INFINITY);
    for i in 0..n {
        let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
        let r = (1.0 - z * z).max(0.0).sqrt();
        let (s, c) = (golden * i as f64).sin_cos();
        let v = Vec3::new(r * c, r * s, z);
        let val = g(v);
        if val < best.1 {
            best = (v, val);
        }
    }
    let (mut v, mut val) = best;
    let start = 2.0 / (n as f64).sqrt();
    let mut step = start;
    // Eight directions (axes and diagonals of the tangent plane); the step grows after a
    // success so that the search does not crawl along a narrow ridge.
    let mut evals = 0;
    while step > 1e-12 && evals < 200_000 {
        let (t1, t2) = tangent_basis(v);
        let d = std::f64::consts::FRAC_1_SQRT_2;
        let mut moved = false;
        for dir in [
            t1,
            -t1,
            t2,
            -t2,
            (t1 + t2) * d,
            (t1 - t2) * d,
            (t2 - t1) * d,
            -(t1 + t2) * d,
        ] {
            let w = v + dir * step;
            let w = w / w.norm();
            let wv = g(w);
            evals += 1;
            if wv < val {
                (v, val, moved) = (w, wv, true);
                break;
            }
        }
        if moved {
            step = (step * 2.0).min(start);
        } else {
            step *= 0.5;
        }
    }
    val
}

impl SupportMap for ConvexShape {
    fn support(&self, d: Vec3) -> Vec3 {
        match self {
            ConvexShape::Superquadric(s) => s.support(d),
            ConvexShape::Polyhedron(p) => p.support(d),
        }
    }
}

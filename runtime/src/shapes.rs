//! Shapes as the engine sees them: mass properties and the spheres that collide.
//!
//! A sphere is one collision sphere. A multi-sphere clump collides through its member spheres,
//! and its mass, centre of mass and inertia come from the *union* of the spheres (overlaps
//! counted once): exactly for disjoint spheres and for pairwise overlaps (lens = two spherical
//! caps, in closed form, by inclusion–exclusion when no three spheres meet), and otherwise by
//! a fixed midpoint-grid integration of the overcount. The body frame of every particle is the
//! principal frame of its shape (found with nalgebra's symmetric eigen-decomposition).

use crate::error::RuntimeError;
use crate::geometry::polytope::Polytope;
use crate::geometry::superquadric::Superquadric;
use crate::math::{Quat, Vec3};
use crate::scene::{Shape, ShapeKind};
use std::sync::Arc;

/// Volume moments of a body (unit density) about the origin of the shape frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Moments {
    /// Volume, m³.
    pub volume: f64,
    /// First moment ∫x dV, m⁴.
    pub first: Vec3,
    /// Second moment tensor ∫x xᵀ dV, m⁵ (row-major).
    pub second: [[f64; 3]; 3],
}

impl Moments {
    /// Adds `scale` times `o` (scale −1 subtracts).
    pub fn add_scaled(&mut self, o: &Moments, scale: f64) {
        self.volume += scale * o.volume;
        self.first += o.first * scale;
        for r in 0..3 {
            for c in 0..3 {
                self.second[r][c] += scale * o.second[r][c];
            }
        }
    }

    /// Centre of mass.
    pub fn centroid(&self) -> Vec3 {
        self.first / self.volume
    }

    /// Inertia tensor per unit density about the centroid (row-major), kg·m² per kg/m³.
    pub fn inertia_about_centroid(&self) -> [[f64; 3]; 3] {
        let c = self.centroid().to_array();
        let mut s = self.second;
        for (r, row) in s.iter_mut().enumerate() {
            for (k, v) in row.iter_mut().enumerate() {
                *v -= self.volume * c[r] * c[k];
            }
        }
        let tr = s[0][0] + s[1][1] + s[2][2];
        let mut i = [[0.0; 3]; 3];
        for r in 0..3 {
            for k in 0..3 {
                i[r][k] = if r == k { tr } else { 0.0 } - s[r][k];
            }
        }
        i
    }
}

/// Moments of a body of revolution about the axis through `c` along the unit `u`, given its
/// axial moments in local coordinates: volume `v`, `mz = ∫z dV`, `szz = ∫z² dV`, and
/// `sxx = ∫x² dV` (= ∫y² dV).
fn axisymmetric(c: Vec3, u: Vec3, v: f64, mz: f64, szz: f64, sxx: f64) -> Moments {
    let ca = c.to_array();
    let ua = u.to_array();
    let mut second = [[0.0; 3]; 3];
    for r in 0..3 {
        for k in 0..3 {
            let delta = if r == k { 1.0 } else { 0.0 };
            second[r][k] = v * ca[r] * ca[k]
                + mz * (ca[r] * ua[k] + ua[r] * ca[k])
                + szz * ua[r] * ua[k]
                + sxx * (delta - ua[r] * ua[k]);
        }
    }
    Moments {
        volume: v,
        first: c * v + u * mz,
        second,
    }
}

/// Moments of a full sphere.
pub fn sphere_moments(c: Vec3, r: f64) -> Moments {
    let v = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let s = 4.0 / 15.0 * std::f64::consts::PI * r.powi(5);
    axisymmetric(c, Vec3::new(0.0, 0.0, 1.0), v, 0.0, s, s)
}

/// Moments of the slab `a ≤ z ≤ b` (z along the unit `u` from the centre `c`) of a sphere of
/// radius `r`; a spherical cap when `b = r`.
pub fn sphere_slab_moments(c: Vec3, u: Vec3, r: f64, a: f64, b: f64) -> Moments {
    use std::f64::consts::PI;
    let r2 = r * r;
    let f_v = |z: f64| PI * (r2 * z - z.powi(3) / 3.0);
    let f_mz = |z: f64| PI * (r2 * z * z / 2.0 - z.powi(4) / 4.0);
    let f_szz = |z: f64| PI * (r2 * z.powi(3) / 3.0 - z.powi(5) / 5.0);
    // ∫ (π/4)(r² − z²)² dz: the in-plane second moment of each disc slice.
    let f_sxx = |z: f64| PI / 4.0 * (r2 * r2 * z - 2.0 * r2 * z.powi(3) / 3.0 + z.powi(5) / 5.0);
    axisymmetric(
        c,
        u,
        f_v(b) - f_v(a),
        f_mz(b) - f_mz(a),
        f_szz(b) - f_szz(a),
        f_sxx(b) - f_sxx(a),
    )
}

/// Moments of the lens (intersection) of two spheres; zero moments if they do not overlap.
/// If one sphere contains the other, the lens is the smaller sphere.
pub fn lens_moments(c1: Vec3, r1: f64, c2: Vec3, r2: f64) -> Moments {
    let d_vec = c2 - c1;
    let d = d_vec.norm();
    if d >= r1 + r2 {
        return Moments::default();
    }
    if d <= (r1 - r2).abs() {
        return if r1 <= r2 {
            sphere_moments(c1, r1)
        } else {
            sphere_moments(c2, r2)
        };
    }
    let u = d_vec / d;
    // The plane of the intersection circle, at x1 from c1 along u.
    let x1 = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
    let mut m = sphere_slab_moments(c1, u, r1, x1, r1);
    m.add_scaled(&sphere_slab_moments(c2, -u, r2, d - x1, r2), 1.0);
    m
}

fn spheres_overlap(a: &(Vec3, f64), b: &(Vec3, f64)) -> bool {
    (a.0 - b.0).norm() < a.1 + b.1
}

/// Moments of the union of spheres `(centre, radius)`, overlaps counted once.
///
/// Exact (closed form) when no three spheres mutually overlap; otherwise the sum of the
/// spheres minus the overcount ∫(k − 1)⁺ dV (k = number of spheres covering a point), integrated
/// by the midpoint rule on a fixed grid of `grid` cells along the longest side of the overlap
/// region's bounding box.
pub fn sphere_union_moments(spheres: &[(Vec3, f64)], grid: usize) -> Moments {
    // Spheres inside another add nothing to the union.
    let mut kept: Vec<(Vec3, f64)> = Vec::with_capacity(spheres.len());
    for (i, s) in spheres.iter().enumerate() {
        let inside_other = spheres.iter().enumerate().any(|(j, o)| {
            j != i && (s.0 - o.0).norm() + s.1 <= o.1 && (s.1 < o.1 || (s.1 == o.1 && j < i))
        });
        if !inside_other {
            kept.push(*s);
        }
    }
    let n = kept.len();
    let mut total = Moments::default();
    for s in &kept {
        total.add_scaled(&sphere_moments(s.0, s.1), 1.0);
    }
    let mut pairs = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if spheres_overlap(&kept[i], &kept[j]) {
                pairs.push((i, j));
            }
        }
    }
    if pairs.is_empty() {
        return total;
    }
    let overlaps = |i: usize, j: usize| pairs.contains(&(i.min(j), i.max(j)));
    let triple = (0..n).any(|i| {
        (i + 1..n).any(|j| overlaps(i, j) && (j + 1..n).any(|k| overlaps(i, k) && overlaps(j, k)))
    });
    if !triple {
        // No point lies in three spheres: inclusion–exclusion with pairwise lenses is exact.
        for &(i, j) in &pairs {
            let l = lens_moments(kept[i].0, kept[i].1, kept[j].0, kept[j].1);
            total.add_scaled(&l, -1.0);
        }
        return total;
    }
    total.add_scaled(&overcount_numerical(&kept, &pairs, grid), -1.0);
    total
}

/// ∫(k − 1)⁺ over the bounding box of the pairwise overlaps, midpoint rule.
fn overcount_numerical(spheres: &[(Vec3, f64)], pairs: &[(usize, usize)], grid: usize) -> Moments {
    let mut lo = Vec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for &(i, j) in pairs {
        let (a, b) = (spheres[i], spheres[j]);
        for ax in 0..3 {
            let l = (a.0.get(ax) - a.1).max(b.0.get(ax) - b.1);
            let h = (a.0.get(ax) + a.1).min(b.0.get(ax) + b.1);
            lo.set(ax, lo.get(ax).min(l));
            hi.set(ax, hi.get(ax).max(h));
        }
    }
    let ext = hi - lo;
    let h = ext.max_elem() / grid.max(8) as f64;
    let counts = [
        ((ext.x / h).ceil() as usize).max(1),
        ((ext.y / h).ceil() as usize).max(1),
        ((ext.z / h).ceil() as usize).max(1),
    ];
    let dv = h * h * h;
    let mut m = Moments::default();
    for ix in 0..counts[0] {
        let x = lo.x + (ix as f64 + 0.5) * h;
        for iy in 0..counts[1] {
            let y = lo.y + (iy as f64 + 0.5) * h;
            for iz in 0..counts[2] {
                let z = lo.z + (iz as f64 + 0.5) * h;
                let p = Vec3::new(x, y, z);
                let k = spheres
                    .iter()
                    .filter(|s| (p - s.0).norm2() < s.1 * s.1)
                    .count();
                if k > 1 {
                    let w = (k - 1) as f64 * dv;
                    m.volume += w;
                    m.first += p * w;
                    let pa = p.to_array();
                    for r in 0..3 {
                        for c in 0..3 {
                            m.second[r][c] += w * pa[r] * pa[c];
                        }
                    }
                }
            }
        }
    }
    m
}

/// Moments of the union by brute-force midpoint integration over the whole bounding box (for
/// testing the closed forms; `grid` cells along the longest side).
pub fn sphere_union_moments_brute(spheres: &[(Vec3, f64)], grid: usize) -> Moments {
    let mut lo = Vec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for s in spheres {
        for ax in 0..3 {
            lo.set(ax, lo.get(ax).min(s.0.get(ax) - s.1));
            hi.set(ax, hi.get(ax).max(s.0.get(ax) + s.1));
        }
    }
    let ext = hi - lo;
    let h = ext.max_elem() / grid.max(8) as f64;
    let n = [
        ((ext.x / h).ceil() as usize).max(1),
        ((ext.y / h).ceil() as usize).max(1),
        ((ext.z / h).ceil() as usize).max(1),
    ];
    let dv = h * h * h;
    let mut m = Moments::default();
    for ix in 0..n[0] {
        for iy in 0..n[1] {
            for iz in 0..n[2] {
                let p = lo
                    + Vec3::new(
                        (ix as f64 + 0.5) * h,
                        (iy as f64 + 0.5) * h,
                        (iz as f64 + 0.5) * h,
                    );
                if spheres.iter().any(|s| (p - s.0).norm2() < s.1 * s.1) {
                    m.volume += dv;
                    m.first += p * dv;
                    let pa = p.to_array();
                    for r in 0..3 {
                        for c in 0..3 {
                            m.second[r][c] += dv * pa[r] * pa[c];
                        }
                    }
                }
            }
        }
    }
    m
}

/// A shape prepared for the engine: mass properties per unit density in the principal (body)
/// frame and the collision spheres in that frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeInfo {
    /// Name in the case.
    pub name: String,
    /// Volume, m³ (mass = density × volume).
    pub volume: f64,
    /// Centre of mass in the shape's own frame, m.
    pub com: Vec3,
    /// Principal moments of inertia per unit density, m⁵.
    pub principal_inertia: Vec3,
    /// Rotation from the body (principal) frame to the shape frame.
    pub body_to_shape: Quat,
    /// Collision spheres: centre in the body frame (relative to the centre of mass) and radius.
    pub spheres: Vec<(Vec3, f64)>,
    /// Radius of the sphere about the centre of mass that encloses the shape, m.
    pub bounding_radius: f64,
    /// Whether the inertia is isotropic (a sphere or a symmetric clump): rotation then needs no
    /// Euler-equation coupling.
    pub isotropic: bool,
    /// The exact surface of an ellipsoid or superquadric, in the body frame (which is then the
    /// shape frame: its axes are principal). Such a particle has one collision sphere, its
    /// bounding sphere, which only the broad phase sees; contacts use this surface.
    pub exact: Option<Superquadric>,
    /// The faces and edges of a convex polyhedron, in the body frame (centroid at the origin,
    /// principal axes). Like an exact surface, its one collision sphere is the bounding sphere.
    pub poly: Option<Arc<Polytope>>,
}

/// Grid resolution of the numerical union integration (cells along the longest side).
pub const UNION_GRID: usize = 160;

impl ShapeInfo {
    /// Prepares `shape`, or explains why the engine cannot run it.
    pub fn new(shape: &Shape) -> Result<ShapeInfo, RuntimeError> {
        let exact = match &shape.kind {
            ShapeKind::Ellipsoid { semi_axes } => {
                Some(Superquadric::ellipsoid(Vec3::from_array(*semi_axes)))
            }
            ShapeKind::Superquadric {
                semi_axes,
                blockiness,
            } => Some(Superquadric::new(Vec3::from_array(*semi_axes), *blockiness)),
            _ => None,
        };
        if let Some(sq) = exact {
            let sq =
                sq.map_err(|e| RuntimeError::InvalidScene(format!("shape `{}`: {e}", shape.name)))?;
            return Ok(ShapeInfo::superquadric(&shape.name, sq));
        }
        if let ShapeKind::Polyhedron { vertices } = &shape.kind {
            return ShapeInfo::polyhedron(&shape.name, vertices);
        }
        let spheres: Vec<(Vec3, f64)> = match &shape.kind {
            ShapeKind::Sphere { radius } => vec![(Vec3::ZERO, *radius)],
            ShapeKind::Clump { spheres } => spheres
                .iter()
                .map(|s| (Vec3::from_array(s.center), s.radius))
                .collect(),
            _ => {
                return Err(RuntimeError::Unsupported(format!(
                    "shape `{}`: shape kind clump_of is expanded by the compiler before the \
                     engine sees it",
                    shape.name
                )));
            }
        };
        if spheres.is_empty() {
            return Err(RuntimeError::InvalidScene(format!(
                "shape `{}` has no spheres",
                shape.name
            )));
        }
        for (c, r) in &spheres {
            if !(r.is_finite() && *r > 0.0 && c.is_finite()) {
                return Err(RuntimeError::InvalidScene(format!(
                    "shape `{}`: sphere radius must be positive and finite, centres finite",
                    shape.name
                )));
            }
        }
        let m = sphere_union_moments(&spheres, UNION_GRID);
        let com = m.centroid();
        let inertia = m.inertia_about_centroid();
        let (principal, rot) = principal_axes(inertia);
        let isotropic =
            (principal.max_elem() - principal.min_elem()) <= 1e-9 * principal.max_elem();
        let body_to_shape = if isotropic { Quat::IDENTITY } else { rot };
        let body_spheres: Vec<(Vec3, f64)> = spheres
            .iter()
            .map(|(c, r)| (body_to_shape.rotate_inv(*c - com), *r))
            .collect();
        let bounding_radius = body_spheres
            .iter()
            .map(|(c, r)| c.norm() + r)
            .fold(0.0, f64::max);
        Ok(ShapeInfo {
            name: shape.name.clone(),
            volume: m.volume,
            com,
            principal_inertia: if isotropic {
                let mean = (principal.x + principal.y + principal.z) / 3.0;
                Vec3::new(mean, mean, mean)
            } else {
                principal
            },
            body_to_shape,
            spheres: body_spheres,
            bounding_radius,
            isotropic,
            exact: None,
            poly: None,
        })
    }

    /// An ellipsoid or superquadric: closed-form mass properties, the body frame its own axes
    /// (principal by symmetry), one collision sphere (the bounding sphere) for the broad phase.
    pub fn superquadric(name: &str, sq: Superquadric) -> ShapeInfo {
        let inertia = sq.inertia_diagonal();
        let bounding_radius = sq.bounding_radius();
        let isotropic = (inertia.max_elem() - inertia.min_elem()) <= 1e-12 * inertia.max_elem();
        ShapeInfo {
            name: name.to_string(),
            volume: sq.volume(),
            com: Vec3::ZERO,
            principal_inertia: inertia,
            body_to_shape: Quat::IDENTITY,
            spheres: vec![(Vec3::ZERO, bounding_radius)],
            bounding_radius,
            isotropic,
            exact: Some(sq),
            poly: None,
        }
    }

    /// A convex polyhedron: the hull of `vertices`, its mass properties from the triangulated
    /// surface, the body frame at the centroid along the principal axes, one collision sphere
    /// (the bounding sphere) for the broad phase.
    pub fn polyhedron(name: &str, vertices: &[[f64; 3]]) -> Result<ShapeInfo, RuntimeError> {
        use crate::geometry::polyhedron::ConvexPolyhedron;
        let bad = |e: String| RuntimeError::InvalidScene(format!("shape `{name}`: {e}"));
        let pts: Vec<Vec3> = vertices.iter().map(|v| Vec3::from_array(*v)).collect();
        let hull = ConvexPolyhedron::from_points(&pts).map_err(|e| bad(e.to_string()))?;
        let mp = hull.mass_properties();
        let inertia = mp.principal_inertia;
        let isotropic = (inertia.max_elem() - inertia.min_elem()) <= 1e-9 * inertia.max_elem();
        // Every frame is principal for an isotropic body (a cube, a regular solid): keep the
        // shape's own axes rather than the eigen-solver's arbitrary ones.
        let body_to_shape = if isotropic {
            Quat::IDENTITY
        } else {
            mp.body_to_shape
        };
        let poly = Polytope::from_hull(&hull, mp.centroid, body_to_shape)
            .map_err(|e| bad(e.to_string()))?;
        let bounding_radius = poly.bounding_radius;
        Ok(ShapeInfo {
            name: name.to_string(),
            volume: mp.volume,
            com: mp.centroid,
            principal_inertia: if isotropic {
                Vec3::new(1.0, 1.0, 1.0) * ((inertia.x + inertia.y + inertia.z) / 3.0)
            } else {
                inertia
            },
            body_to_shape,
            spheres: vec![(Vec3::ZERO, bounding_radius)],
            bounding_radius,
            isotropic,
            exact: None,
            poly: Some(Arc::new(poly)),
        })
    }

    /// Whether the particle collides through a surface of its own (ellipsoid, superquadric,
    /// polyhedron) rather than through its spheres.
    pub fn has_surface(&self) -> bool {
        self.exact.is_some() || self.poly.is_some()
    }

    /// A shape no particle group uses: kept so that shape indices stay valid, never
    /// instantiated.
    pub fn unused(shape: &Shape) -> ShapeInfo {
        ShapeInfo {
            name: shape.name.clone(),
            volume: 0.0,
            com: Vec3::ZERO,
            principal_inertia: Vec3::ZERO,
            body_to_shape: Quat::IDENTITY,
            spheres: Vec::new(),
            bounding_radius: 0.0,
            isotropic: true,
            exact: None,
            poly: None,
        }
    }

    /// Smallest collision-sphere radius; for an exact surface its smallest semi-axis (the
    /// collision sphere is only its bounding sphere).
    pub fn min_radius(&self) -> f64 {
        if let Some(sq) = &self.exact {
            return sq.semi_axes.min_elem();
        }
        if let Some(p) = &self.poly {
            return p.inradius;
        }
        self.spheres
            .iter()
            .map(|s| s.1)
            .fold(f64::INFINITY, f64::min)
    }

    /// Largest collision-sphere radius.
    pub fn max_radius(&self) -> f64 {
        self.spheres.iter().map(|s| s.1).fold(0.0, f64::max)
    }
}

/// Principal moments (ascending) and the rotation whose columns are the principal axes.
pub fn principal_axes(inertia: [[f64; 3]; 3]) -> (Vec3, Quat) {
    let m = nalgebra::Matrix3::from_fn(|r, c| inertia[r][c]);
    let eig = nalgebra::SymmetricEigen::new(m);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let mut cols = [[0.0; 3]; 3];
    for (k, &i) in idx.iter().enumerate() {
        for (r, col) in cols[k].iter_mut().enumerate() {
            *col = eig.eigenvectors[(r, i)];
        }
    }
    let a = Vec3::from_array(cols[0]);
    let b = Vec3::from_array(cols[1]);
    // Right-handed frame: the third axis is the cross product of the first two.
    let c = a.cross(b);
    let rot = [[a.x, b.x, c.x], [a.y, b.y, c.y], [a.z, b.z, c.z]];
    (
        Vec3::new(
            eig.eigenvalues[idx[0]],
            eig.eigenvalues[idx[1]],
            eig.eigenvalues[idx[2]],
        ),
        Quat::from_matrix(rot),
    )
}

//! Geometry of non-spherical shapes (issue 5) against analytic and published values. Every
//! test names its reference value and the source of its tolerance.

use dem_runtime::geometry::contact_sq::{
    cylinder_overlap, ellipsoid_plane_distance, pair_contact, plane_contact, Placed,
};
use dem_runtime::geometry::descriptors::{crosswise_sphericity, lengthwise_sphericity};
use dem_runtime::geometry::multisphere::{clump_of, collinear_union_moments};
use dem_runtime::geometry::numerics::{beta, gamma, tanh_sinh_nodes};
use dem_runtime::geometry::polyhedron::ConvexPolyhedron;
use dem_runtime::geometry::superquadric::Superquadric;
use dem_runtime::geometry::{minimise_on_sphere, ConvexShape, GeometryError, SupportMap};
use dem_runtime::math::{Quat, Vec3};
use dem_runtime::shapes::{sphere_union_moments, sphere_union_moments_brute};
use std::f64::consts::PI;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn v(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

/// A deterministic pseudo-random stream in [0, 1) (xorshift64*).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn unit(&mut self) -> Vec3 {
        loop {
            let p = v(
                2.0 * self.next() - 1.0,
                2.0 * self.next() - 1.0,
                2.0 * self.next() - 1.0,
            );
            let n = p.norm();
            if n > 0.1 && n <= 1.0 {
                return p / n;
            }
        }
    }
    fn quat(&mut self) -> Quat {
        Quat::from_axis_angle(self.unit(), 2.0 * PI * self.next())
    }
}

// ---------------------------------------------------------------- numerics

#[test]
fn gamma_and_beta_match_tabulated_values() {
    // Abramowitz & Stegun 6.1.8, 6.1.17 and Table 6.1; Lanczos g = 7 is accurate to ~1e-15,
    // 1e-13 leaves room for the exp/ln round trip.
    assert!(rel(gamma(0.5), PI.sqrt()) < 1e-13);
    assert!(rel(gamma(5.0), 24.0) < 1e-13);
    assert!(rel(gamma(1.0 / 3.0), 2.678_938_534_707_748) < 1e-13);
    assert!(rel(gamma(0.25), 3.625_609_908_221_908) < 1e-13);
    // Γ(10.5) = (19!!/2¹⁰)√π.
    assert!(rel(gamma(10.5), 654_729_075.0 / 1024.0 * PI.sqrt()) < 1e-13);
    assert!(rel(beta(2.0, 3.0), 1.0 / 12.0) < 1e-13);
    assert!(rel(beta(0.5, 0.5), PI) < 1e-13);
}

#[test]
fn tanh_sinh_handles_end_point_singularities() {
    // ∫₀¹ x^(−3/4) dx = 4, ∫₀¹ √(x(1 − x)) dx = π/8, ∫₀¹ (1−x)^(−1/2) dx = 2 (elementary).
    let nodes = tanh_sinh_nodes(1.0 / 16.0);
    let q = |f: &dyn Fn(f64, f64) -> f64| nodes.iter().map(|n| n.w * f(n.x, n.xc)).sum::<f64>();
    assert!(rel(q(&|x, _| x.powf(-0.75)), 4.0) < 1e-12);
    assert!(rel(q(&|x, xc| (x * xc).sqrt()), PI / 8.0) < 1e-13);
    assert!(rel(q(&|_, xc| xc.powf(-0.5)), 2.0) < 1e-12);
}

// ---------------------------------------------------------------- superquadric

#[test]
fn ellipsoid_volume_and_inertia_are_the_closed_forms() {
    // V = 4/3 π abc, I_xx = m (b² + c²)/5 … (any mechanics text); 1e-13: the Beta functions'
    // round-off.
    let (a, b, c) = (3.0, 2.0, 0.7);
    let e = Superquadric::ellipsoid(v(a, b, c)).unwrap();
    let vol = 4.0 / 3.0 * PI * a * b * c;
    assert!(rel(e.volume(), vol) < 1e-13);
    let i = e.inertia_diagonal();
    assert!(rel(i.x, vol * (b * b + c * c) / 5.0) < 1e-13);
    assert!(rel(i.y, vol * (a * a + c * c) / 5.0) < 1e-13);
    assert!(rel(i.z, vol * (a * a + b * b) / 5.0) < 1e-13);
    let mp = e.mass_properties();
    // Ascending principal moments: the long axis a has the smallest.
    assert!(rel(mp.principal_inertia.x, vol * (b * b + c * c) / 5.0) < 1e-12);
    assert!(rel(mp.principal_inertia.z, vol * (a * a + b * b) / 5.0) < 1e-12);
}

/// Jaklič, Leonardis & Solina 2000, §2.3, eqs. (2.40)–(2.47) in ε form (ε = 2/n).
fn jaklic(a: [f64; 3], n1: f64, n2: f64) -> (f64, [f64; 3]) {
    let (e1, e2) = (2.0 / n1, 2.0 / n2);
    let p = a[0] * a[1] * a[2];
    let vol = 2.0 * p * e1 * e2 * beta(e1 / 2.0 + 1.0, e1) * beta(e2 / 2.0, e2 / 2.0);
    let k = 0.5 * p * e1 * e2;
    let b1 = beta(1.5 * e2, 0.5 * e2) * beta(0.5 * e1, 2.0 * e1 + 1.0);
    let b2 = 4.0 * beta(0.5 * e2, 0.5 * e2 + 1.0) * beta(1.5 * e1, e1 + 1.0);
    let ixx = k * (a[1] * a[1] * b1 + a[2] * a[2] * b2);
    let iyy = k * (a[0] * a[0] * b1 + a[2] * a[2] * b2);
    let izz = k * (a[0] * a[0] + a[1] * a[1]) * b1;
    (vol, [ixx, iyy, izz])
}

#[test]
fn superquadric_moments_match_jaklic_closed_forms() {
    // Jaklič et al. 2000 eqs. 2.40–2.47 vs our Dirichlet-integral derivation: the same
    // quantity through different Beta identities, so only round-off (1e-12) may differ.
    for (n1, n2) in [(2.0, 2.0), (4.0, 4.0), (3.0, 6.0), (8.0, 2.5), (2.0, 10.0)] {
        let sq = Superquadric::new(v(2.0, 1.5, 1.0), [n1, n2]).unwrap();
        let (vol, i) = jaklic([2.0, 1.5, 1.0], n1, n2);
        assert!(rel(sq.volume(), vol) < 1e-12, "volume at ({n1}, {n2})");
        let d = sq.inertia_diagonal();
        assert!(rel(d.x, i[0]) < 1e-12, "Ixx at ({n1}, {n2})");
        assert!(rel(d.y, i[1]) < 1e-12, "Iyy at ({n1}, {n2})");
        assert!(rel(d.z, i[2]) < 1e-12, "Izz at ({n1}, {n2})");
    }
}

#[test]
fn superquadric_moments_match_a_grid_integration_at_blockiness_4() {
    // Independent check: a 1200 × 1200 midpoint grid over (x, y) with the z integral done
    // exactly per column (z_max = c (1 − s^(n1/n2))^(1/n1)). The only error is the midpoint
    // rule at the edge of the shadow, which falls about 3.6× per halving of h (measured
    // 3.6e-5 for ∫x² dV at 1200²); tolerance 1e-4.
    for (n1, n2) in [(4.0, 4.0), (4.0, 8.0)] {
        let (a, b, c) = (2.0, 1.5, 1.0);
        let sq = Superquadric::new(v(a, b, c), [n1, n2]).unwrap();
        let m = 1200;
        let (hx, hy) = (2.0 * a / m as f64, 2.0 * b / m as f64);
        let (mut vol, mut sxx, mut syy, mut szz) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..m {
            let x = -a + (i as f64 + 0.5) * hx;
            for j in 0..m {
                let y = -b + (j as f64 + 0.5) * hy;
                let s = (x / a).abs().powf(n2) + (y / b).abs().powf(n2);
                let w = 1.0 - s.powf(n1 / n2);
                if w <= 0.0 {
                    continue;
                }
                let zm = c * w.powf(1.0 / n1);
                let da = hx * hy;
                vol += 2.0 * zm * da;
                sxx += 2.0 * zm * x * x * da;
                syy += 2.0 * zm * y * y * da;
                szz += 2.0 / 3.0 * zm.powi(3) * da;
            }
        }
        let mo = sq.moments();
        assert!(rel(mo.volume, vol) < 1e-4, "V {} vs {vol}", mo.volume);
        assert!(rel(mo.second[0][0], sxx) < 1e-4);
        assert!(rel(mo.second[1][1], syy) < 1e-4);
        assert!(rel(mo.second[2][2], szz) < 1e-4);
    }
}

#[test]
fn blockiness_2_2_is_exactly_the_ellipsoid() {
    // The inside–outside function at n1 = n2 = 2 is x²/a² + y²/b² + z²/c² − 1, so support
    // point A²d/√(dᵀA²d), normal ∝ (x/a², y/b², z/c²) and Gaussian curvature
    // 1/(a²b²c² (x²/a⁴ + y²/b⁴ + z²/c⁴)²) (Gray, "Modern Differential Geometry", §13.2)
    // hold to round-off (1e-12).
    let (a, b, c) = (2.0, 1.2, 0.8);
    let sq = Superquadric::new(v(a, b, c), [2.0, 2.0]).unwrap();
    let mut rng = Rng(7);
    for _ in 0..200 {
        let d = rng.unit();
        let s = sq.support(d);
        let a2d = v(a * a * d.x, b * b * d.y, c * c * d.z);
        let exact = a2d / (d.dot(a2d)).sqrt();
        assert!((s - exact).norm() < 1e-12);
        assert!(sq.inside_outside(s).abs() < 1e-13);
        let n = sq.normal(s);
        let ne = v(s.x / (a * a), s.y / (b * b), s.z / (c * c));
        assert!((n - ne / ne.norm()).norm() < 1e-12);
        assert!((n - d).norm() < 1e-12, "the support point's normal is d");
        let k = sq.principal_curvatures(s);
        let q = s.x * s.x / a.powi(4) + s.y * s.y / b.powi(4) + s.z * s.z / c.powi(4);
        let gauss = 1.0 / (a * a * b * b * c * c * q * q);
        assert!(rel(k.k1 * k.k2, gauss) < 1e-11);
    }
    // At the tip (a, 0, 0) the principal curvatures are a/b² and a/c².
    let k = sq.principal_curvatures(v(a, 0.0, 0.0));
    assert!(rel(k.k1, a / (b * b)) < 1e-12 && rel(k.k2, a / (c * c)) < 1e-12);
    // Projected area: the numerical support-polygon method against the closed form.
    for _ in 0..5 {
        let d = rng.unit();
        assert!(rel(sq.projected_area_numerical(d), sq.projected_area(d)) < 1e-10);
    }
}

/// Normal curvature of `sq` at surface point `p` along tangent `t`, from the surface's
/// height below the tangent plane at offset ε: κ ≈ 2δ/ε² (error O(ε)).
fn fd_curvature(sq: &Superquadric, p: Vec3, t: Vec3, eps: f64) -> f64 {
    let n = sq.normal(p);
    let q = p + t * eps;
    let (mut lo, mut hi) = (-eps, eps);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if sq.inside_outside(q - n * mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    2.0 * 0.5 * (lo + hi) / (eps * eps)
}

#[test]
fn superquadric_support_normals_and_curvatures_are_consistent() {
    // Support points lie on the surface with normal d (the support map is Hölder's equality
    // case); principal curvatures agree with a finite-difference normal curvature to 1e-4
    // relative (ε = 1e-5 of the size, error O(ε·κ'/κ)).
    let mut rng = Rng(11);
    for (n1, n2) in [(4.0, 4.0), (3.0, 8.0), (8.0, 8.0), (6.0, 2.0)] {
        let sq = Superquadric::new(v(1.5, 1.0, 0.6), [n1, n2]).unwrap();
        for _ in 0..50 {
            let d = rng.unit();
            let s = sq.support(d);
            assert!(sq.inside_outside(s).abs() < 1e-12, "on surface");
            assert!(
                (sq.normal(s) - d).norm() < 1e-9,
                "normal = d at ({n1}, {n2})"
            );
            let k = sq.principal_curvatures(s);
            for (kk, dir) in [(k.k1, k.d1), (k.k2, k.d2)] {
                let fd = fd_curvature(&sq, s, dir, 1e-5);
                assert!(
                    (fd - kk).abs() < 1e-4 * k.k2.max(1.0),
                    "κ {kk} vs fd {fd} at ({n1}, {n2})"
                );
            }
        }
    }
    // A sphere's curvatures are 1/r.
    let s = Superquadric::ellipsoid(v(0.5, 0.5, 0.5)).unwrap();
    let k = s.principal_curvatures(v(0.3, 0.4, 0.0));
    assert!(rel(k.k1, 2.0) < 1e-12 && rel(k.k2, 2.0) < 1e-12);
    assert!(rel(k.gaussian_radius(), 0.5) < 1e-12);
}

#[test]
fn cube_limit_approaches_the_box() {
    // As n → ∞ the shape tends to the box. Edges and corners are rounded over a width ∝ 1/n,
    // so the volume deficit is O(n⁻²) (the unit superellipse has area 4(1 − π²/(6n²) + …)):
    // below 1e-3 at n = 200, shrinking monotonically. The area deficit is O(n⁻¹) (measured
    // 2.1e-2 at n = 50, 5.2e-3 at n = 200): below 1e-2 at n = 200. The bounding radius tends
    // to the half-diagonal.
    let (a, b, c) = (1.0, 0.7, 0.4);
    let mut last = 0.0;
    for n in [4.0, 10.0, 50.0, 200.0] {
        let sq = Superquadric::new(v(a, b, c), [n, n]).unwrap();
        let vol = sq.volume();
        assert!(vol > last && vol < 8.0 * a * b * c);
        last = vol;
    }
    let sq = Superquadric::new(v(a, b, c), [200.0, 200.0]).unwrap();
    assert!(rel(sq.volume(), 8.0 * a * b * c) < 1e-3);
    let area = sq.surface_area();
    let box_area = 8.0 * (a * b + b * c + c * a);
    println!(
        "n = 200: V/8abc = {}, A/A_box = {}",
        sq.volume() / (8.0 * a * b * c),
        area / box_area
    );
    assert!(rel(area, box_area) < 1e-2 && area < box_area);
    let diag = (a * a + b * b + c * c).sqrt();
    assert!(rel(sq.bounding_radius(), diag) < 1e-2);
}

/// Carlson's symmetric elliptic integrals R_F and R_D (Carlson 1995, Numer. Algorithms 10,
/// duplication algorithm), for the triaxial ellipsoid's area.
fn carlson_rf(mut x: f64, mut y: f64, mut z: f64) -> f64 {
    for _ in 0..60 {
        let l = (x * y).sqrt() + (y * z).sqrt() + (z * x).sqrt();
        x = 0.25 * (x + l);
        y = 0.25 * (y + l);
        z = 0.25 * (z + l);
    }
    1.0 / ((x + y + z) / 3.0).sqrt()
}

fn carlson_rd(mut x: f64, mut y: f64, mut z: f64) -> f64 {
    let (mut sum, mut fac) = (0.0, 1.0);
    for _ in 0..60 {
        let l = (x * y).sqrt() + (y * z).sqrt() + (z * x).sqrt();
        sum += fac / (z.sqrt() * (z + l));
        fac *= 0.25;
        x = 0.25 * (x + l);
        y = 0.25 * (y + l);
        z = 0.25 * (z + l);
    }
    3.0 * sum + fac / ((x + y + z) / 3.0).powf(1.5)
}

/// Triaxial ellipsoid area (a ≥ b ≥ c): 2πc² + 2πab/sin φ (E sin²φ + F cos²φ), cos φ = c/a,
/// k² = a²(b² − c²)/(b²(a² − c²)) (DLMF §19.33.2).
fn ellipsoid_area(a: f64, b: f64, c: f64) -> f64 {
    let cphi = c / a;
    let sphi = (1.0 - cphi * cphi).sqrt();
    let k2 = a * a * (b * b - c * c) / (b * b * (a * a - c * c));
    let (x, y) = (cphi * cphi, 1.0 - k2 * sphi * sphi);
    let f = sphi * carlson_rf(x, y, 1.0);
    let e = f - k2 * sphi.powi(3) / 3.0 * carlson_rd(x, y, 1.0);
    2.0 * PI * c * c + 2.0 * PI * a * b / sphi * (e * sphi * sphi + f * cphi * cphi)
}

#[test]
fn superquadric_surface_area_matches_closed_forms() {
    // Sphere 4πr²; prolate spheroid 2πb²(1 + a/(b e) asin e); oblate 2πa²(1 + (1−e²)/e atanh e);
    // triaxial by Carlson's integrals (DLMF 19.33.2). Tanh-sinh on the smooth radial
    // parametrisation converges exponentially: 1e-10.
    let s = Superquadric::ellipsoid(v(0.5, 0.5, 0.5)).unwrap();
    assert!(rel(s.surface_area(), PI) < 1e-12);
    let (a, b) = (2.0f64, 1.0f64);
    let e = (1.0 - b * b / (a * a)).sqrt();
    let prolate = 2.0 * PI * b * b * (1.0 + a / (b * e) * e.asin());
    let sq = Superquadric::ellipsoid(v(b, b, a)).unwrap();
    assert!(rel(sq.surface_area(), prolate) < 1e-10);
    let oblate = 2.0 * PI * a * a * (1.0 + (1.0 - e * e) / e * e.atanh());
    let sq = Superquadric::ellipsoid(v(a, a, b)).unwrap();
    assert!(rel(sq.surface_area(), oblate) < 1e-10);
    let sq = Superquadric::ellipsoid(v(3.0, 2.0, 1.0)).unwrap();
    assert!(rel(sq.surface_area(), ellipsoid_area(3.0, 2.0, 1.0)) < 1e-10);
    // Blocky shapes: halving the step changes the area by less than 1e-9 up to n = 8.
    for (n1, n2) in [(4.0, 4.0), (8.0, 8.0), (3.0, 6.0)] {
        let sq = Superquadric::new(v(2.0, 1.5, 1.0), [n1, n2]).unwrap();
        let (h1, h2) = (sq.surface_area(), sq.surface_area_with_step(1.0 / 32.0));
        assert!(rel(h1, h2) < 1e-9, "({n1}, {n2}): {h1} vs {h2}");
    }
}

#[test]
fn superquadric_area_agrees_with_a_fine_triangulation() {
    // Independent of the quadrature: a 300 × 300 triangulation per patch of the radial
    // parametrisation underestimates the area by O(h²); 1e-4 covers it at this size.
    let sq = Superquadric::new(v(2.0, 1.5, 1.0), [4.0, 4.0]).unwrap();
    let m = 300;
    let mut area = 0.0;
    let point = |patch: usize, s: f64, t: f64| {
        let (a, b, c) = (2.0, 1.5, 1.0);
        let w = match patch {
            0 => v(a, b * s, c * t),
            1 => v(a * s, b, c * t),
            _ => v(a * s, b * t, c),
        };
        w * (sq.inside_outside(w) + 1.0).powf(-0.25)
    };
    for patch in 0..3 {
        for i in 0..m {
            for j in 0..m {
                let (s0, s1) = (i as f64 / m as f64, (i + 1) as f64 / m as f64);
                let (t0, t1) = (j as f64 / m as f64, (j + 1) as f64 / m as f64);
                let (p00, p10, p01, p11) = (
                    point(patch, s0, t0),
                    point(patch, s1, t0),
                    point(patch, s0, t1),
                    point(patch, s1, t1),
                );
                area += 0.5 * (p10 - p00).cross(p11 - p00).norm();
                area += 0.5 * (p11 - p00).cross(p01 - p00).norm();
            }
        }
    }
    area *= 8.0;
    let quad = sq.surface_area();
    println!("n = 4 area: quadrature {quad}, triangulation {area}");
    assert!(area < quad && rel(area, quad) < 1e-4);
}

#[test]
fn bounding_radius_and_box_enclose_the_surface() {
    // The bounding radius is the largest |x| on the surface: a 400 × 400 sampling of Barr's
    // angles never exceeds it and comes within 1e-4 of it.
    for (n1, n2) in [(2.0, 2.0), (4.0, 4.0), (8.0, 3.0)] {
        let sq = Superquadric::new(v(2.0, 1.5, 1.0), [n1, n2]).unwrap();
        let r = sq.bounding_radius();
        let mut best = 0.0f64;
        for i in 0..=400 {
            for j in 0..=400 {
                let p = sq.surface_point(PI / 2.0 * i as f64 / 400.0, PI / 2.0 * j as f64 / 400.0);
                best = best.max(p.norm());
                assert!(p.x.abs() <= 2.0 && p.y.abs() <= 1.5 && p.z.abs() <= 1.0 + 1e-15);
            }
        }
        assert!(
            best <= r * (1.0 + 1e-12) && rel(best, r) < 1e-4,
            "({n1}, {n2})"
        );
    }
}

#[test]
fn superquadric_rejects_bad_parameters() {
    assert!(matches!(
        Superquadric::new(v(1.0, -1.0, 1.0), [2.0, 2.0]),
        Err(GeometryError::InvalidParameter(_))
    ));
    assert!(Superquadric::new(v(1.0, 1.0, 1.0), [1.5, 2.0]).is_err());
    assert!(Superquadric::new(v(1.0, 1.0, f64::NAN), [2.0, 2.0]).is_err());
    assert!(Superquadric::new(v(1.0, 1.0, 1.0), [2.0, f64::INFINITY]).is_err());
}

// ---------------------------------------------------------------- polyhedron

fn box_points(a: f64, b: f64, c: f64) -> Vec<Vec3> {
    let mut p = Vec::new();
    for x in [0.0, a] {
        for y in [0.0, b] {
            for z in [0.0, c] {
                p.push(v(x, y, z));
            }
        }
    }
    p
}

#[test]
fn unit_cube_mass_properties() {
    // V = 1, centroid (½, ½, ½), I = m/6 about every axis; exact up to round-off (1e-13).
    // Interior points, duplicates and points on faces and edges must not change the hull.
    let mut pts = box_points(1.0, 1.0, 1.0);
    pts.push(v(0.5, 0.5, 0.5));
    pts.push(v(0.5, 0.5, 1.0));
    pts.push(v(1.0, 0.5, 0.5));
    pts.push(v(1.0, 1.0, 0.5));
    pts.push(v(0.0, 0.0, 0.0));
    let mut rng = Rng(3);
    for _ in 0..200 {
        pts.push(v(rng.next(), rng.next(), rng.next()));
    }
    let p = ConvexPolyhedron::from_points(&pts).unwrap();
    let mp = p.mass_properties();
    assert!(rel(mp.volume, 1.0) < 1e-13);
    assert!((mp.centroid - v(0.5, 0.5, 0.5)).norm() < 1e-13);
    for k in 0..3 {
        assert!(rel(mp.principal_inertia.get(k), 1.0 / 6.0) < 1e-13);
    }
    assert!(rel(p.surface_area(), 6.0) < 1e-13);
    assert_eq!(p.face_count(), 6);
}

#[test]
fn box_and_rotated_box_mass_properties() {
    // Box a×b×c: I_x = m(b² + c²)/12 …; rotating and translating the input rotates the
    // principal frame and leaves the principal moments (1e-12).
    let (a, b, c) = (3.0, 2.0, 0.5);
    let m = a * b * c;
    let want = [
        m * (b * b + c * c) / 12.0,
        m * (a * a + c * c) / 12.0,
        m * (a * a + b * b) / 12.0,
    ];
    let q = Quat::from_axis_angle(v(1.0, 2.0, 3.0) / 14f64.sqrt(), 0.7);
    let t = v(5.0, -2.0, 1.0);
    let pts: Vec<Vec3> = box_points(a, b, c)
        .iter()
        .map(|p| q.rotate(*p) + t)
        .collect();
    let p = ConvexPolyhedron::from_points(&pts).unwrap();
    let mp = p.mass_properties();
    assert!(rel(mp.volume, m) < 1e-12);
    assert!((mp.centroid - (q.rotate(v(a / 2.0, b / 2.0, c / 2.0)) + t)).norm() < 1e-12);
    for (k, w) in want.iter().enumerate() {
        assert!(rel(mp.principal_inertia.get(k), *w) < 1e-12);
    }
    // The smallest moment's axis is the box's long side.
    let long = mp.body_to_shape.rotate(v(1.0, 0.0, 0.0));
    assert!((long.dot(q.rotate(v(1.0, 0.0, 0.0))).abs() - 1.0).abs() < 1e-10);
    let obb = p.obb();
    let mut he = [obb.half_extents.x, obb.half_extents.y, obb.half_extents.z];
    he.sort_by(|x, y| y.total_cmp(x));
    assert!(
        rel(he[0], a / 2.0) < 1e-10 && rel(he[1], b / 2.0) < 1e-10 && rel(he[2], c / 2.0) < 1e-10
    );
}

#[test]
fn regular_tetrahedron_mass_properties() {
    // Edge s: V = s³/(6√2), isotropic inertia I = m s²/20 about the centroid (e.g. Tonon 2005).
    let s = 2.0;
    let pts = [
        v(1.0, 1.0, 1.0),
        v(1.0, -1.0, -1.0),
        v(-1.0, 1.0, -1.0),
        v(-1.0, -1.0, 1.0),
    ]
    .map(|p| p * (s / 8f64.sqrt()));
    let p = ConvexPolyhedron::from_points(&pts).unwrap();
    let mp = p.mass_properties();
    let vol = s.powi(3) / (6.0 * 2f64.sqrt());
    assert!(rel(mp.volume, vol) < 1e-13);
    for k in 0..3 {
        assert!(rel(mp.principal_inertia.get(k), vol * s * s / 20.0) < 1e-12);
    }
    assert!(mp.centroid.norm() < 1e-14);
}

fn prism(n: usize, r: f64, h: f64) -> Vec<Vec3> {
    let mut p = Vec::new();
    for k in 0..n {
        let th = 2.0 * PI * k as f64 / n as f64;
        p.push(v(r * th.cos(), r * th.sin(), -h / 2.0));
        p.push(v(r * th.cos(), r * th.sin(), h / 2.0));
    }
    p
}

#[test]
fn polygonal_prism_approximates_the_cylinder() {
    // Regular n-gon of circumradius R: area (n/2)R² sin θ, polar moment n R⁴ sin θ (2 + cos θ)/12
    // (θ = 2π/n; sum of n isosceles triangles, ∫|x|² = A(|p1|² + |p2|² + p1·p2)/6 each).
    // The prism matches these to 1e-12, and the cylinder (V = πR²h, I_z = mR²/2,
    // I_x = m(3R² + h²)/12) within the polygon error: V and I_z ratios 1 − θ²/6 + O(θ⁴) and
    // 1 − θ²/3 + O(θ⁴) (series of sin θ/θ and sin θ(2 + cos θ)/(3θ)).
    let (n, r, h) = (32usize, 0.8, 2.0);
    let p = ConvexPolyhedron::from_points(&prism(n, r, h)).unwrap();
    let th = 2.0 * PI / n as f64;
    let area = n as f64 / 2.0 * r * r * th.sin();
    let polar = n as f64 * r.powi(4) * th.sin() * (2.0 + th.cos()) / 12.0;
    let mp = p.mass_properties();
    assert!(rel(mp.volume, area * h) < 1e-12);
    let iz = polar * h;
    let ix = polar / 2.0 * h + area * h.powi(3) / 12.0;
    let i = p.inertia_tensor();
    assert!(rel(i[2][2], iz) < 1e-12 && rel(i[0][0], ix) < 1e-12 && rel(i[1][1], ix) < 1e-12);
    let vc = PI * r * r * h;
    let (izc, ixc) = (vc * r * r / 2.0, vc * (3.0 * r * r + h * h) / 12.0);
    println!(
        "32-gon prism vs cylinder: V {:.3e}, Iz {:.3e}, Ix {:.3e}",
        mp.volume / vc - 1.0,
        iz / izc - 1.0,
        ix / ixc - 1.0
    );
    assert!((mp.volume / vc - (1.0 - th * th / 6.0)).abs() < th.powi(4) / 100.0);
    assert!((iz / izc - (1.0 - th * th / 3.0)).abs() < th.powi(4) / 10.0);
    assert!(rel(ix, ixc) < th * th / 3.0);
    assert_eq!(p.face_count(), n + 2);
}

#[test]
fn random_hull_is_convex_and_closed() {
    // 2000 random points in a ball: every point inside every face plane, Euler's formula
    // V − E + F = 2 for the triangulation, volume below the ball's.
    let mut rng = Rng(5);
    let pts: Vec<Vec3> = (0..2000).map(|_| rng.unit() * rng.next().cbrt()).collect();
    let p = ConvexPolyhedron::from_points(&pts).unwrap();
    let nf = p.triangles().len();
    assert_eq!(
        p.vertices().len() as i64 - (3 * nf / 2) as i64 + nf as i64,
        2
    );
    for t in 0..nf {
        let [a, b, c] = p.triangle(t);
        let n = (b - a).cross(c - a);
        for q in &pts {
            assert!(n.dot(*q - a) <= 1e-9 * n.norm());
        }
    }
    assert!(p.volume() < 4.0 / 3.0 * PI && p.volume() > 3.0);
}

#[test]
fn degenerate_polyhedra_are_errors() {
    let deg = |pts: &[Vec3]| {
        matches!(
            ConvexPolyhedron::from_points(pts),
            Err(GeometryError::Degenerate(_))
        )
    };
    assert!(deg(&[v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)]));
    assert!(deg(&[v(1.0, 1.0, 1.0); 5]));
    assert!(deg(&(0..10)
        .map(|k| v(k as f64, 2.0 * k as f64, 0.0))
        .collect::<Vec<_>>()));
    let mut rng = Rng(9);
    let plane: Vec<Vec3> = (0..50).map(|_| v(rng.next(), rng.next(), 0.3)).collect();
    assert!(deg(&plane));
    let q = Quat::from_axis_angle(v(0.0, 0.6, 0.8), 1.1);
    let tilted: Vec<Vec3> = plane.iter().map(|p| q.rotate(*p)).collect();
    assert!(deg(&tilted));
    let mut nan = box_points(1.0, 1.0, 1.0);
    nan.push(v(f64::NAN, 0.0, 0.0));
    assert!(matches!(
        ConvexPolyhedron::from_points(&nan),
        Err(GeometryError::InvalidParameter(_))
    ));
}

#[test]
fn polyhedron_from_an_stl_file() {
    // The 12 triangles of a unit cube, ASCII STL, scaled by 1e-3 (mm → m): V = 1e-9 m³.
    let dir = std::env::temp_dir().join(format!("dem_geo_stl_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cube.stl");
    let c = box_points(1.0, 1.0, 1.0);
    let tris = [
        [0, 1, 3],
        [0, 3, 2],
        [4, 6, 7],
        [4, 7, 5],
        [0, 4, 5],
        [0, 5, 1],
        [2, 3, 7],
        [2, 7, 6],
        [0, 2, 6],
        [0, 6, 4],
        [1, 5, 7],
        [1, 7, 3],
    ];
    let mut s = String::from("solid cube\n");
    for t in tris {
        s.push_str("facet normal 0 0 0\nouter loop\n");
        for i in t {
            s.push_str(&format!("vertex {} {} {}\n", c[i].x, c[i].y, c[i].z));
        }
        s.push_str("endloop\nendfacet\n");
    }
    s.push_str("endsolid cube\n");
    std::fs::write(&path, s).unwrap();
    let p = ConvexPolyhedron::from_stl(&path, 1e-3).unwrap();
    assert!(rel(p.volume(), 1e-9) < 1e-12);
    assert!(ConvexPolyhedron::from_stl(&dir.join("missing.stl"), 1.0).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn polyhedron_projected_area() {
    // Unit cube: 1 along a face normal, √3 along the body diagonal (a regular hexagon of side
    // √(2/3)); for any direction, Cauchy's formula ½ Σ |n·d| A_f (1e-12).
    let p = ConvexPolyhedron::from_points(&box_points(1.0, 1.0, 1.0)).unwrap();
    assert!(rel(p.projected_area(v(0.0, 0.0, 1.0)), 1.0) < 1e-12);
    assert!(rel(p.projected_area(v(1.0, 1.0, 1.0)), 3f64.sqrt()) < 1e-12);
    let q = ConvexPolyhedron::from_points(&prism(12, 1.0, 3.0)).unwrap();
    let mut rng = Rng(13);
    for _ in 0..20 {
        let d = rng.unit();
        let cauchy: f64 = (0..q.triangles().len())
            .map(|t| {
                let [a, b, c] = q.triangle(t);
                0.5 * (b - a).cross(c - a).dot(d).abs()
            })
            .sum::<f64>()
            * 0.5;
        assert!(rel(q.projected_area(d), cauchy) < 1e-12);
    }
}

// ---------------------------------------------------------------- descriptors

#[test]
fn sphericity_of_cube_and_cylinder() {
    // Cube: φ = (π/6)^(1/3) = 0.806 (Wadell 1935). Cylinder h = d: φ = 12^(2/3)/6 = 0.874;
    // the 64-gon prism stands in for it with φ_prism/φ_cyl = 1 − θ²/36 + O(θ⁴), θ = 2π/64
    // (from V ratio 1 − θ²/6 and A ratio 1 − θ²/12), i.e. 2.7e-4 low.
    let cube =
        ConvexShape::Polyhedron(ConvexPolyhedron::from_points(&box_points(2.0, 2.0, 2.0)).unwrap());
    let d = cube.descriptors();
    assert!(rel(d.sphericity, (PI / 6.0).cbrt()) < 1e-13);
    assert!((d.sphericity - 0.806).abs() < 5e-4);
    let cyl = ConvexShape::Polyhedron(ConvexPolyhedron::from_points(&prism(64, 1.0, 2.0)).unwrap());
    let phi = cyl.descriptors().sphericity;
    let exact = 12f64.powf(2.0 / 3.0) / 6.0;
    let th = 2.0 * PI / 64.0;
    println!(
        "sphericity: cube {:.6}, 64-gon prism {phi:.6}, cylinder {exact:.6}",
        d.sphericity
    );
    assert!((exact - 0.874).abs() < 5e-4);
    assert!((phi / exact - (1.0 - th * th / 36.0)).abs() < th.powi(4) / 10.0);
    // Ellipsoid sphericity from the quadrature area: prolate 2:1:1 closed form.
    let e = (1.0 - 0.25f64).sqrt();
    let area = 2.0 * PI * (1.0 + 2.0 / e * e.asin());
    let pro = ConvexShape::Superquadric(Superquadric::ellipsoid(v(1.0, 1.0, 2.0)).unwrap());
    let phi_e = PI.cbrt() * (6.0 * 4.0 / 3.0 * PI * 2.0f64).powf(2.0 / 3.0) / area;
    assert!(rel(pro.descriptors().sphericity, phi_e) < 1e-10);
}

#[test]
fn projected_areas_of_a_prolate_spheroid() {
    // Semi-axes (b, b, a), a = 2b: along its axis π b², across it π a b (closed form), and the
    // numerical support-polygon method agrees to 1e-10 (Richardson-extrapolated O(M⁻²)).
    let (a, b) = (2.0, 1.0);
    let s = Superquadric::ellipsoid(v(b, b, a)).unwrap();
    assert!(rel(s.projected_area(v(0.0, 0.0, 1.0)), PI * b * b) < 1e-13);
    assert!(rel(s.projected_area(v(1.0, 0.0, 0.0)), PI * a * b) < 1e-13);
    assert!(rel(s.projected_area_numerical(v(0.0, 0.0, 1.0)), PI * b * b) < 1e-10);
    assert!(rel(s.projected_area_numerical(v(0.0, 1.0, 0.0)), PI * a * b) < 1e-10);
    // A blocky superquadric at n = 200 casts nearly the box's shadow along z: 4ab (1e-3).
    let sq = Superquadric::new(v(1.0, 0.7, 0.4), [200.0, 200.0]).unwrap();
    assert!(rel(sq.projected_area(v(0.0, 0.0, 1.0)), 4.0 * 0.7) < 1e-3);
}

#[test]
fn crosswise_lengthwise_sphericity_corey_and_aspect_ratio() {
    // Sphere: φ⊥ = φ∥ = 1 (Hölzer & Sommerfeld 2008 definitions). Unit cube with flow along a
    // face normal: φ⊥ = (π/4) d_v² = (π/4)(6/π)^(2/3) = 1.209 and φ∥ = 1.209/(3 − 1).
    // Ellipsoid (3, 2, 1): Corey S/√(LI) = 2/√24, aspect ratio 3.
    let s = ConvexShape::Superquadric(Superquadric::ellipsoid(v(0.5, 0.5, 0.5)).unwrap());
    assert!(rel(s.crosswise_sphericity(v(0.3, 0.1, 1.0)), 1.0) < 1e-12);
    assert!(rel(s.lengthwise_sphericity(v(1.0, 0.0, 0.0)), 1.0) < 1e-12);
    let cube =
        ConvexShape::Polyhedron(ConvexPolyhedron::from_points(&box_points(1.0, 1.0, 1.0)).unwrap());
    let perp = PI / 4.0 * (6.0 / PI).powf(2.0 / 3.0);
    assert!(rel(cube.crosswise_sphericity(v(0.0, 0.0, 1.0)), perp) < 1e-12);
    assert!(rel(cube.lengthwise_sphericity(v(0.0, 0.0, 1.0)), perp / 2.0) < 1e-12);
    assert!(rel(crosswise_sphericity(1.0, 1.0), perp) < 1e-12);
    assert!(rel(lengthwise_sphericity(1.0, 6.0, 1.0), perp / 2.0) < 1e-12);
    let e = ConvexShape::Superquadric(Superquadric::ellipsoid(v(3.0, 2.0, 1.0)).unwrap());
    let d = e.descriptors();
    assert_eq!(d.extents, [6.0, 4.0, 2.0]);
    assert!(rel(d.corey_shape_factor, 2.0 / 24f64.sqrt()) < 1e-14);
    assert!(rel(d.aspect_ratio, 3.0) < 1e-14);
    assert!(rel(d.volume_equivalent_diameter, 2.0 * 6f64.cbrt()) < 1e-13);
}

// ---------------------------------------------------------------- multisphere

#[test]
fn collinear_union_moments_match_the_clump_union() {
    // Pairwise-only overlaps: shapes::sphere_union_moments is exact (lens formula), so the
    // two agree to 1e-12. With triple overlaps its grid integration is the reference (1e-3).
    let c = v(0.1, -0.2, 0.3);
    let u = v(1.0, 2.0, 2.0) / 3.0;
    let cases: [Vec<(f64, f64)>; 2] = [
        vec![(-1.0, 0.6), (0.0, 0.5), (1.1, 0.7)],
        vec![(-1.0, 0.8), (-0.5, 0.9), (0.0, 1.0), (0.5, 0.9), (1.0, 0.8)],
    ];
    for (k, s) in cases.iter().enumerate() {
        let m = collinear_union_moments(c, u, s);
        let sp: Vec<(Vec3, f64)> = s.iter().map(|&(t, r)| (c + u * t, r)).collect();
        let (r, tol) = if k == 0 {
            (sphere_union_moments(&sp, 160), 1e-12)
        } else {
            (sphere_union_moments_brute(&sp, 240), 1e-3)
        };
        assert!(
            rel(m.volume, r.volume) < tol,
            "case {k}: {} vs {}",
            m.volume,
            r.volume
        );
        let (a, b) = (m.inertia_about_centroid(), r.inertia_about_centroid());
        for i in 0..3 {
            assert!(rel(a[i][i], b[i][i]) < 3.0 * tol, "case {k} I{i}");
        }
    }
}

#[test]
fn clump_of_a_prolate_ellipsoid_converges() {
    // 2:1:1 ellipsoid: the union of inscribed spheres on the axis tends to the spheroid, so
    // volume and inertia errors fall with N. Bounds at N = 10 from the measured table
    // (volume −2.2 %, inertia −2.9 % at equal density, reported in docs/architecture.md)
    // with margin: 3 % and 4 %.
    let shape = ConvexShape::Superquadric(Superquadric::ellipsoid(v(2.0, 1.0, 1.0)).unwrap());
    let mut last = (f64::INFINITY, f64::INFINITY);
    println!("N  volume_error  inertia_error  inertia_error_per_mass");
    for n in [1, 2, 3, 5, 10, 20, 40] {
        let c = clump_of(&shape, n).unwrap();
        println!(
            "{n:3} {:+.4e} {:.4e} {:.4e}",
            c.volume_error, c.inertia_error, c.inertia_error_per_mass
        );
        assert_eq!(c.spheres.len(), n);
        assert!(c.volume_error <= 0.0);
        for (p, r) in &c.spheres {
            assert!(
                shape.inscribed_radius(*p) >= r - 1e-9,
                "sphere inside the shape"
            );
        }
        assert!(
            c.volume_error.abs() < last.0 && c.inertia_error < last.1,
            "decreases at N = {n}"
        );
        last = (c.volume_error.abs(), c.inertia_error);
        if n == 10 {
            assert!(c.volume_error.abs() < 0.03 && c.inertia_error < 0.04);
        }
    }
}

#[test]
fn clump_of_other_shapes_and_bad_n() {
    // A superquadric and a box: spheres inside, errors reported; N = 0 is an error.
    let sq = ConvexShape::Superquadric(Superquadric::new(v(2.0, 1.0, 0.8), [4.0, 4.0]).unwrap());
    let bx =
        ConvexShape::Polyhedron(ConvexPolyhedron::from_points(&box_points(4.0, 1.0, 1.0)).unwrap());
    for s in [&sq, &bx] {
        let c = clump_of(s, 8).unwrap();
        println!(
            "clump_of 8: volume {:+.3e}, inertia {:.3e}",
            c.volume_error, c.inertia_error
        );
        assert!(c.volume_error < 0.0 && c.volume_error > -0.5);
        for (p, r) in &c.spheres {
            assert!(s.inscribed_radius(*p) >= r - 1e-9);
        }
    }
    assert!(matches!(
        clump_of(&sq, 0),
        Err(GeometryError::InvalidParameter(_))
    ));
}

// ---------------------------------------------------------------- contact

#[test]
fn ellipsoid_plane_signed_distance_is_the_closed_form() {
    // n·(x − q) − √(nᵀ R A² Rᵀ n) (support function of the ellipsoid), 1e-12.
    let e = Superquadric::ellipsoid(v(2.0, 1.0, 0.5)).unwrap();
    let mut rng = Rng(17);
    for _ in 0..100 {
        let q = rng.quat();
        let x = v(rng.next(), rng.next(), 1.0 + 2.0 * rng.next());
        let n = rng.unit();
        let body = Placed {
            shape: &e,
            position: x,
            orientation: q,
        };
        let c = plane_contact(&body, v(0.0, 0.0, 0.5), n);
        let exact = ellipsoid_plane_distance(e.semi_axes, x, q, v(0.0, 0.0, 0.5), n);
        assert!((c.distance - exact).abs() < 1e-12);
        assert!(e.inside_outside(q.rotate_inv(c.witness_b - x)).abs() < 1e-12);
    }
    // Lying flat: distance = height − c.
    let body = Placed {
        shape: &e,
        position: v(0.0, 0.0, 0.4),
        orientation: Quat::IDENTITY,
    };
    let c = plane_contact(&body, Vec3::ZERO, v(0.0, 0.0, 1.0));
    // Gaussian radius at the pole of the c axis: 1/√(κ1κ2) with κ = c/a², c/b², i.e. ab/c.
    assert!((c.distance + 0.1).abs() < 1e-15 && rel(c.radius_b, 2.0 * 1.0 / 0.5) < 1e-12);
}

/// The signed distance of `body` from the cylinder surface (axis `a` through `c`, radius
/// `r`) by brute force: the body's radial reach u·(s(±u) − c) over 3 600 directions u across
/// the axis, the best refined four times on a grid 50 times finer (the angle to about 1e-9
/// rad, the reach to round-off), then R − max (inside) or max − R (outside).
fn cylinder_distance_scan(body: &Placed, c: Vec3, a: Vec3, r: f64, inside: bool) -> f64 {
    let e1 = {
        let t = if a.x.abs() < 0.9 {
            v(1.0, 0.0, 0.0)
        } else {
            v(0.0, 1.0, 0.0)
        };
        let p = t - a * t.dot(a);
        p / p.norm()
    };
    let e2 = a.cross(e1);
    let sign = if inside { 1.0 } else { -1.0 };
    let reach = |th: f64| {
        let u = e1 * th.cos() + e2 * th.sin();
        u.dot(body.support(u * sign) - c)
    };
    let (mut lo, mut hi, mut n) = (0.0, 2.0 * PI, 3600);
    let mut best = (0.0, f64::NEG_INFINITY);
    for _ in 0..5 {
        let h = (hi - lo) / n as f64;
        for k in 0..=n {
            let th = lo + h * k as f64;
            let f = reach(th);
            if f > best.1 {
                best = (th, f);
            }
        }
        (lo, hi, n) = (best.0 - 2.0 * h, best.0 + 2.0 * h, 200);
    }
    if inside {
        r - best.1
    } else {
        best.1 - r
    }
}

#[test]
fn ellipsoids_and_superquadrics_meet_a_cylinder_exactly() {
    // A spheroid 2:1:1, an ellipsoid 2:1:0.5 and a superquadric of blockiness 4, 400 random
    // orientations each, inside a drum of radius 10 (the body's length 4: the tangent plane
    // at the centre's radial direction errs by up to L²/(2R) = 0.8) and outside a pillar of
    // radius 10, near the surface. `cylinder_overlap` gives the brute-force distance of
    // `cylinder_distance_scan` to 1e-10 of the size wherever they overlap, and no contact
    // where they are apart; its contact point lies on the body and its normal across the axis.
    let shapes = [
        Superquadric::ellipsoid(v(2.0, 1.0, 1.0)).unwrap(),
        Superquadric::ellipsoid(v(2.0, 1.0, 0.5)).unwrap(),
        Superquadric::new(v(2.0, 1.0, 1.0), [4.0, 4.0]).unwrap(),
    ];
    let axis = v(0.3, 1.0, 0.2) / v(0.3, 1.0, 0.2).norm();
    let c = v(0.1, -0.2, 0.3);
    let radius = 10.0;
    let mut rng = Rng(29);
    let (mut touching, mut apart, mut worst_plane) = (0, 0, 0.0f64);
    for sq in &shapes {
        for inside in [true, false] {
            for _ in 0..400 {
                let q = rng.quat();
                let across = {
                    let d = rng.unit();
                    let p = d - axis * d.dot(axis);
                    p / p.norm()
                };
                // Centre 0.3 to 2.3 from the surface on the body's side: some overlap.
                let gap = 0.3 + 2.0 * rng.next();
                let rho = if inside { radius - gap } else { radius + gap };
                let x = c + axis * (4.0 * rng.next() - 2.0) + across * rho;
                let body = Placed {
                    shape: sq,
                    position: x,
                    orientation: q,
                };
                let want = cylinder_distance_scan(&body, c, axis, radius, inside);
                match cylinder_overlap(&body, sq.bounding_radius(), (c, axis, radius), inside) {
                    Some(g) => {
                        assert!(
                            (g.distance - want).abs() < 1e-10,
                            "{} against {want} (inside {inside}, shape {:?}, q {q:?}, x {x:?})",
                            g.distance,
                            sq.semi_axes
                        );
                        assert!(g.distance < 0.0);
                        touching += 1;
                        // The deepest point is on the surface, at the radial distance R − d
                        // (inside) or R + d (outside), the normal across the axis.
                        let local = q.rotate_inv(g.witness_b - x);
                        assert!(sq.inside_outside(local).abs() < 1e-9);
                        let w = g.witness_b - c;
                        let radial = (w - axis * w.dot(axis)).norm();
                        let expect = if inside {
                            radius - g.distance
                        } else {
                            radius + g.distance
                        };
                        assert!((radial - expect).abs() < 1e-10);
                        assert!(g.normal.dot(axis).abs() < 1e-12);
                        assert!((g.normal.norm() - 1.0).abs() < 1e-12);
                        // How far off the tangent plane at the centre's radial direction was.
                        let rhat = (x - c - axis * (x - c).dot(axis)) / rho;
                        let n = if inside { -rhat } else { rhat };
                        let plane =
                            plane_contact(&body, c + axis * (x - c).dot(axis) + rhat * radius, n);
                        worst_plane = worst_plane.max((plane.distance - g.distance).abs());
                    }
                    None => {
                        assert!(
                            want > -1e-10,
                            "missed an overlap of {want} (inside {inside})"
                        );
                        apart += 1;
                    }
                }
            }
        }
    }
    assert!(
        touching > 600 && apart > 600,
        "{touching} touching, {apart} apart"
    );
    // The tangent plane's error is of the order L²/(2R) here: the exact method matters.
    assert!(worst_plane > 0.05, "{worst_plane}");
}

#[test]
fn spheroid_pairs_at_known_orientations() {
    // Prolate spheroids, semi-axes (a, b, b) with a = 2, b = 1 along the body x axis.
    // Tip to tip along the line of centres: d − 2a; side by side: d − 2b; crossed at 90°
    // (B rotated about z, centre offset along x): d − a − b. Each also slightly overlapping
    // (depth 0.01). Exact up to round-off (1e-10 of the size).
    let s = Superquadric::ellipsoid(v(2.0, 1.0, 1.0)).unwrap();
    let rz = Quat::from_axis_angle(v(0.0, 0.0, 1.0), PI / 2.0);
    let cases = [
        (v(1.0, 0.0, 0.0), Quat::IDENTITY, 4.0),
        (v(0.0, 1.0, 0.0), Quat::IDENTITY, 2.0),
        (v(0.0, 0.0, 1.0), rz, 2.0),
        (v(1.0, 0.0, 0.0), rz, 3.0),
    ];
    for (dir, qb, contact) in cases {
        for gap in [0.3, -0.01] {
            let a = Placed {
                shape: &s,
                position: Vec3::ZERO,
                orientation: Quat::IDENTITY,
            };
            let b = Placed {
                shape: &s,
                position: dir * (contact + gap),
                orientation: qb,
            };
            let c = pair_contact(&a, &b);
            assert!(
                (c.distance - gap).abs() < 1e-10 * 4.0,
                "{dir:?} {gap}: {}",
                c.distance
            );
            assert!((c.normal - dir).norm() < 1e-6);
            assert!(c.converged);
        }
    }
    // Reduced radius of two spheres r1, r2 is r1 r2/(r1 + r2).
    let (s1, s2) = (
        Superquadric::ellipsoid(v(1.0, 1.0, 1.0)).unwrap(),
        Superquadric::ellipsoid(v(0.5, 0.5, 0.5)).unwrap(),
    );
    let a = Placed {
        shape: &s1,
        position: Vec3::ZERO,
        orientation: Quat::IDENTITY,
    };
    let b = Placed {
        shape: &s2,
        position: v(1.0, 1.0, 0.5),
        orientation: Quat::IDENTITY,
    };
    let c = pair_contact(&a, &b);
    assert!((c.distance - (1.5 - 1.5)).abs() < 1e-12);
    assert!(rel(c.reduced_radius(), 1.0 / 3.0) < 1e-10);
}

/// Distance from an outside point to an ellipsoid (Eberly, "Distance from a point to an
/// ellipse, an ellipsoid, or a hyperellipsoid", 2013): root t of Σ (eᵢpᵢ/(t + eᵢ²))² = 1.
fn point_ellipsoid_distance(e: Vec3, p: Vec3) -> f64 {
    let f = |t: f64| {
        (e.x * p.x / (t + e.x * e.x)).powi(2)
            + (e.y * p.y / (t + e.y * e.y)).powi(2)
            + (e.z * p.z / (t + e.z * e.z)).powi(2)
            - 1.0
    };
    let (mut lo, mut hi) = (0.0, p.norm() * e.max_elem());
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t = 0.5 * (lo + hi);
    let x = v(
        e.x * e.x * p.x / (t + e.x * e.x),
        e.y * e.y * p.y / (t + e.y * e.y),
        e.z * e.z * p.z / (t + e.z * e.z),
    );
    (p - x).norm()
}

#[test]
fn sphere_ellipsoid_distance_matches_the_point_distance() {
    // A sphere's distance to an ellipsoid is the centre's distance minus r: an independent
    // one-dimensional root (Eberly 2013). Random orientations, aspect ratio 5; 1e-9 of size.
    let e = Superquadric::ellipsoid(v(2.5, 1.0, 0.5)).unwrap();
    let ball = Superquadric::ellipsoid(v(0.3, 0.3, 0.3)).unwrap();
    let mut rng = Rng(23);
    for _ in 0..200 {
        let q = rng.quat();
        let p = rng.unit() * (2.6 + 1.5 * rng.next());
        let a = Placed {
            shape: &e,
            position: Vec3::ZERO,
            orientation: q,
        };
        let b = Placed {
            shape: &ball,
            position: p,
            orientation: Quat::IDENTITY,
        };
        let want = point_ellipsoid_distance(e.semi_axes, q.rotate_inv(p)) - 0.3;
        let c = pair_contact(&a, &b);
        assert!(
            (c.distance - want).abs() < 1e-9 * 2.5,
            "{} vs {want}",
            c.distance
        );
    }
}

/// The best gap over 20 000 Fibonacci directions refined by a pattern search: the same
/// objective as `pair_contact`, but an optimiser that does not depend on derivatives.
fn brute_distance(a: &Placed, b: &Placed) -> f64 {
    let g = |u: Vec3| -(u.dot(b.support(-u) - a.support(u)));
    -minimise_on_sphere(&g, 20_000)
}

#[test]
fn superquadric_pairs_up_to_blockiness_8_and_aspect_5() {
    // Random orientations and offsets (separated and overlapping up to ~20 % of the size);
    // shapes with blockiness 2…8 and aspect ratio up to 5. Every distance is at least the
    // brute-force direction search's (to 1e-6 of the size, its resolution): gap(u) is a lower
    // bound of the separation, so larger is better. Separated pairs with well-conditioned
    // witness points are certified: |b − a| − gap(u) ≤ 1e-6 of the size (|b − a| is an upper
    // bound; measured worst about 2e-8, when a witness lies near a flat spot). Where a witness sits on a flat face (Gaussian radius > 1e3 × size), the
    // distance and normal converge but the witness points are not unique and may not.
    let shapes = [
        Superquadric::new(v(2.5, 1.0, 0.5), [2.0, 2.0]).unwrap(),
        Superquadric::new(v(2.5, 0.5, 0.5), [8.0, 8.0]).unwrap(),
        Superquadric::new(v(1.0, 1.0, 0.2), [4.0, 8.0]).unwrap(),
        Superquadric::new(v(1.5, 1.0, 0.6), [8.0, 3.0]).unwrap(),
    ];
    let mut rng = Rng(29);
    let (mut max_it, mut worst, mut flat, mut unconverged) = (0, 0.0f64, 0, 0);
    for k in 0..120 {
        let (sa, sb) = (&shapes[k % 4], &shapes[(k / 4) % 4]);
        let a = Placed {
            shape: sa,
            position: Vec3::ZERO,
            orientation: rng.quat(),
        };
        let dist = (sa.bounding_radius() + sb.bounding_radius()) * (0.3 + 0.9 * rng.next());
        let b = Placed {
            shape: sb,
            position: rng.unit() * dist,
            orientation: rng.quat(),
        };
        let c = pair_contact(&a, &b);
        let scale = sa.bounding_radius() + sb.bounding_radius();
        let ill = c.radius_a.max(c.radius_b) > 1e3 * scale;
        flat += ill as u32;
        max_it = max_it.max(c.iterations);
        if !c.converged {
            unconverged += 1;
            assert!(ill, "case {k} did not converge");
        }
        if c.distance > 1e-6 * scale && !ill {
            let gap_cert = (c.witness_b - c.witness_a).norm() - c.distance;
            worst = worst.max(gap_cert / scale);
            assert!(gap_cert <= 1e-6 * scale, "case {k}: certificate {gap_cert}");
        }
        let brute = brute_distance(&a, &b);
        assert!(
            c.distance >= brute - 1e-6 * scale,
            "case {k}: {} vs brute {brute}",
            c.distance
        );
    }
    println!(
        "superquadric pairs: max Newton iterations {max_it}, worst certificate {worst:.2e}, \
         flat-face witnesses {flat}, unconverged witnesses {unconverged}"
    );
}

/// The Gaussian radius a placed ellipsoid gives its contacts (`WorldEllipsoid`, the closed
/// form a b c / (dᵀ M d)) against two independent values: the analytic radii of a spheroid
/// at its tip (b²/a: do Carmo, *Differential Geometry of Curves and Surfaces*, §3-3, the
/// meridian ellipse's curvature at its vertex) and at its equator (√(ρ₁ρ₂) = √((a²/b)·b) = a),
/// and, for a triaxial ellipsoid turned at random, the principal curvatures of the
/// superquadric surface at the same support point (`Superquadric::principal_curvatures`,
/// from the implicit function's derivatives). Tolerance 1e-10: rounding of both forms.
#[test]
fn ellipsoid_gaussian_radius_is_its_closed_form() {
    use dem_runtime::geometry::contact_sq::{Convex, WorldEllipsoid};
    let (a, b) = (2.0e-3, 1.0e-3);
    let spheroid = WorldEllipsoid::new(v(a, b, b), v(0.1, -0.2, 0.3), Quat::IDENTITY);
    let tip = spheroid.gaussian_radius_at(v(1.0, 0.0, 0.0), Vec3::ZERO);
    assert!(rel(tip, b * b / a) < 1e-12, "tip {tip}");
    let equator = spheroid.gaussian_radius_at(v(0.0, 0.6, 0.8), Vec3::ZERO);
    assert!(rel(equator, a) < 1e-12, "equator {equator}");
    let semi = v(3.0e-3, 1.5e-3, 1.0e-3);
    let sq = Superquadric::ellipsoid(semi).unwrap();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for _ in 0..200 {
        let q = Quat::new(
            rng.next() - 0.5,
            rng.next() - 0.5,
            rng.next() - 0.5,
            rng.next() - 0.5,
        )
        .renormalized();
        let d = v(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5);
        let d = d / d.norm();
        let world = WorldEllipsoid::new(semi, Vec3::ZERO, q);
        let p = world.support(d);
        let got = world.gaussian_radius_at(d, p);
        let want = sq.principal_curvatures(q.rotate_inv(p)).gaussian_radius();
        assert!(rel(got, want) < 1e-10, "{got} vs {want}");
    }
}

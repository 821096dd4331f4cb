//! The contact of a smooth body (ellipsoid, superquadric) with a convex polyhedron
//! (`geometry::sq_poly`): against a dense search of the separating-axis gap on random pairs,
//! and against configurations whose depth, normal and contact point follow from elementary
//! geometry (derived in each test).

mod common;

use common::{cube_polytope, hull_polytope, icosahedron_polytope, quat, unit};
use dem_runtime::geometry::contact_sq::{Convex, Placed, WorldEllipsoid};
use dem_runtime::geometry::minimise_on_sphere;
use dem_runtime::geometry::polytope::poly_sphere;
use dem_runtime::geometry::sq_poly::{sq_poly, PlacedPolytope, Radii, Search};
use dem_runtime::geometry::superquadric::Superquadric;
use dem_runtime::math::{Quat, Vec3};
use dem_runtime::rng::Rng;

fn radii(sq: &Superquadric) -> Radii {
    Radii {
        outer: sq.bounding_radius(),
        inner: sq.semi_axes.min_elem(),
    }
}

/// gap(u) of A against the polytope, exactly: A's support map, the polytope's support value
/// the largest over its vertices.
fn gap<A: Convex>(a: &A, p: &PlacedPolytope, u: Vec3) -> f64 {
    let lo = p
        .poly
        .vertices
        .iter()
        .map(|v| u.dot(p.center + p.orientation.rotate(*v)))
        .fold(f64::INFINITY, f64::min);
    lo - u.dot(a.support(u))
}

/// The kernel through the engine's smooth body for the shape: the world shape matrix for an
/// ellipsoid, the body-frame formulas otherwise.
fn kernel(
    sq: &Superquadric,
    pos: Vec3,
    q: Quat,
    p: &PlacedPolytope,
    warm: Option<Vec3>,
) -> dem_runtime::geometry::contact_sq::ContactGeometry {
    let r = radii(sq);
    let found = if sq.is_ellipsoid() {
        let a = WorldEllipsoid::new(sq.semi_axes, pos, q);
        sq_poly(&a, r, p, warm, Search::Distance)
    } else {
        let a = Placed {
            shape: sq,
            position: pos,
            orientation: q,
        };
        sq_poly(&a, r, p, warm, Search::Distance)
    };
    found.expect("the distance search always answers")
}

/// Random pairs against the best of a dense search: gap(u) at 20 000 Fibonacci directions,
/// refined by a pattern search (`minimise_on_sphere`). Every value the search sees is an exact
/// gap evaluation, hence at most the signed distance, so the kernel (which is also an exact
/// evaluation, re-checked here) must be at least the search's best. Tolerance 1e-11 of the
/// size: the searches stop at a tangent gradient of 1e-8 of the size, or (the vertex search
/// of `contact_sq::newton_from`, where no step gains within rounding) up to 1e-7, where the
/// gap is within (1e-7)²/(2·1e-3) = 5e-12 of its maximum (Hessian floored at 1e-3 of the
/// size). The placements draw signed distances from −0.45 to +0.35 of the smaller body's
/// inscribed radius; a pair found deeper than half of it (the engine's overlap monitor
/// stops a run there) would only be counted: the method is exact where gap is concave about
/// its maximum (see `sq_poly`), which such depths can leave. Measured with 4000 pairs of this
/// test: worst shortfall 4.7e-13 of the size. With 3000 pairs placed at random up to full
/// interpenetration: exact to depths of 0.9 of the size; 41 pairs, all deeper, short by up to
/// 3 % of the size.
///
/// The same pairs also check the warm start (the found normal turned by 0.05 rad gives the same
/// distance), the engine's mode (a separating direction when apart, the same contact when
/// overlapping) and, for ellipsoids, the world shape-matrix body against the body-frame one.
#[test]
fn the_kernel_is_never_below_a_dense_search() {
    let mut rng = Rng::new(41);
    let smooth = [
        Superquadric::ellipsoid(Vec3::new(1.0, 1.0, 1.0)).unwrap(),
        Superquadric::ellipsoid(Vec3::new(2.0, 1.0, 1.0)).unwrap(),
        Superquadric::ellipsoid(Vec3::new(2.5, 1.5, 0.5)).unwrap(),
        Superquadric::ellipsoid(Vec3::new(2.5, 0.5, 0.5)).unwrap(),
        Superquadric::new(Vec3::new(1.5, 1.0, 0.6), [4.0, 4.0]).unwrap(),
        Superquadric::new(Vec3::new(2.5, 0.5, 0.5), [8.0, 8.0]).unwrap(),
        Superquadric::new(Vec3::new(1.0, 1.0, 0.5), [3.0, 8.0]).unwrap(),
        Superquadric::new(Vec3::new(1.2, 1.0, 0.8), [8.0, 2.0]).unwrap(),
    ];
    let mut polys = vec![cube_polytope(0.6), icosahedron_polytope(0.9)];
    for _ in 0..3 {
        let pts: Vec<Vec3> = (0..14)
            .map(|_| {
                Vec3::new(
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-0.6, 0.6),
                    rng.uniform(-0.4, 0.4),
                )
            })
            .collect();
        polys.push(hull_polytope(&pts));
    }
    let (mut over, mut apart, mut deep, mut worst) = (0, 0, 0, f64::NEG_INFINITY);
    for k in 0..400 {
        let sq = &smooth[k % smooth.len()];
        let poly = &polys[(k / smooth.len()) % polys.len()];
        let q = quat(&mut rng);
        let r = radii(sq);
        let reach = r.outer + poly.bounding_radius;
        let size = r.inner.min(poly.inradius);
        // Along a random direction, the centre distance that gives a signed distance drawn
        // from [−0.45, 0.35] of the size (by bisection; the placement only).
        let (dir, qp) = (unit(&mut rng), quat(&mut rng));
        let want = size * rng.uniform(-0.45, 0.35);
        let place = |t: f64| PlacedPolytope {
            poly,
            center: dir * t,
            orientation: qp,
        };
        let (mut lo, mut hi) = (0.0, 1.2 * reach);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if kernel(sq, Vec3::ZERO, q, &place(mid), None).distance < want {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let p = place(0.5 * (lo + hi));
        let c = kernel(sq, Vec3::ZERO, q, &p, None);
        let a = Placed {
            shape: sq,
            position: Vec3::ZERO,
            orientation: q,
        };
        let again = gap(&a, &p, c.normal);
        assert!(
            (again - c.distance).abs() <= 1e-12 * reach,
            "case {k}: {} is not gap(normal) = {again}",
            c.distance
        );
        let dense = -minimise_on_sphere(&|u: Vec3| -gap(&a, &p, u), 20_000);
        if dense < -0.5 * size {
            deep += 1;
            continue;
        }
        let short = (dense - c.distance) / reach;
        worst = worst.max(short);
        assert!(
            short <= 1e-11,
            "case {k}: kernel {} below the dense search {dense}",
            c.distance
        );
        // Warm-started from a nearby direction: the same maximum.
        let (t1, _) = dem_runtime::geometry::tangent_basis(c.normal);
        let w = c.normal + t1 * 0.05;
        let cw = kernel(sq, Vec3::ZERO, q, &p, Some(w));
        assert!(
            (cw.distance - c.distance).abs() <= 1e-12 * reach,
            "case {k}: warm {} vs cold {}",
            cw.distance,
            c.distance
        );
        if sq.is_ellipsoid() {
            let cb = sq_poly(&a, r, &p, None, Search::Distance).expect("distance");
            assert!(
                (cb.distance - c.distance).abs() <= 1e-12 * reach,
                "case {k}: body frame {} vs world {}",
                cb.distance,
                c.distance
            );
        }
        // The engine's mode stops at a separating direction.
        match sq_poly(&a, r, &p, None, Search::UntilApart) {
            Ok(e) => {
                assert!(
                    c.distance <= 0.0,
                    "case {k}: apart by {} yet Ok",
                    c.distance
                );
                assert!((e.distance - c.distance).abs() <= 1e-12 * reach, "case {k}");
            }
            Err(u) => {
                assert!(c.distance > 0.0, "case {k}: overlapping yet Err");
                assert!(
                    gap(&a, &p, u / u.norm()) > 0.0,
                    "case {k}: {u:?} does not separate"
                );
            }
        }
        if c.distance < 0.0 {
            over += 1;
        } else {
            apart += 1;
        }
    }
    println!(
        "sq–poly pairs: {over} overlapping, {apart} apart (worst shortfall {worst:.1e} of the \
         size), {deep} deeper than half the size"
    );
    assert!(
        over >= 100 && apart >= 100,
        "{over} overlapping, {apart} apart"
    );
}

/// An ellipsoid (a, b, c) whose c-axis is along the normal of a cube's top face (half side h),
/// centre at height d above the cube's centre and inside the face's outline: the deepest
/// point is the pole, so depth = c + h − d exactly, the normal the face normal, the witnesses
/// the pole and its projection on the face, the contact point on the axis half way between
/// them; the Gaussian radius at the pole is ab/c (radii of curvature a²/c and b²/c). A
/// superquadric's pole is flat, and the depth the same.
#[test]
fn an_ellipsoid_on_a_cube_face() {
    let h = 1.0;
    let poly = cube_polytope(h);
    let (a, b, c, delta) = (1.4, 0.9, 0.6, 0.02);
    let d = c + h - delta;
    let spin = Quat::from_axis_angle(Vec3::new(0.0, 0.0, 1.0), 0.7);
    let pos = Vec3::new(0.3, -0.2, d);
    for (sq, exact_radius) in [
        (Superquadric::ellipsoid(Vec3::new(a, b, c)).unwrap(), true),
        (
            Superquadric::new(Vec3::new(a, b, c), [4.0, 4.0]).unwrap(),
            false,
        ),
    ] {
        for cube_spin in [0.0, 0.3] {
            let p = PlacedPolytope {
                poly: &poly,
                center: Vec3::ZERO,
                orientation: Quat::from_axis_angle(Vec3::new(0.0, 0.0, 1.0), cube_spin),
            };
            for warm in [None, Some(Vec3::new(0.1, 0.0, -1.0))] {
                let k = kernel(&sq, pos, spin, &p, warm);
                assert!((k.distance + delta).abs() < 1e-12, "{k:?}");
                assert!(
                    (k.normal - Vec3::new(0.0, 0.0, -1.0)).norm() < 1e-12,
                    "{k:?}"
                );
                let pole = Vec3::new(pos.x, pos.y, d - c);
                assert!((k.witness_a - pole).norm() < 1e-9, "{k:?}");
                assert!(
                    (k.witness_b - Vec3::new(pos.x, pos.y, h)).norm() < 1e-9,
                    "{k:?}"
                );
                let mid = Vec3::new(pos.x, pos.y, 0.5 * (d - c + h));
                assert!((k.point - mid).norm() < 1e-9, "{k:?}");
                if exact_radius {
                    assert!((k.radius_a - a * b / c).abs() < 1e-9, "{}", k.radius_a);
                } else {
                    assert!(k.radius_a > 1e3, "a flat pole: {}", k.radius_a);
                }
                assert_eq!(k.radius_b, poly.volume_radius);
            }
        }
    }
}

/// An ellipsoid of equal semi-axes is a sphere: against a cube and an icosahedron in random
/// placements (face, edge and vertex regions, overlapping), the same depth, normal and
/// contact point as `polytope::poly_sphere` (its normal points the other way), to depths of
/// half the radius (the overlap monitor's limit). Tolerances: depth 1e-12 (both exact),
/// normal and point 1e-7 (the searches stop at a tangent gradient of 1e-8 of the size s; the
/// normal's error is the gradient over the Hessian r − depth ≥ r/2: 1e-8·s/(r/2) = 6e-8).
#[test]
fn a_round_ellipsoid_is_the_sphere_kernel() {
    let mut rng = Rng::new(5);
    let r = 0.4;
    let sphere = Superquadric::ellipsoid(Vec3::new(r, r, r)).unwrap();
    let shapes = [cube_polytope(0.5), icosahedron_polytope(0.7)];
    let mut seen = 0;
    for k in 0..400 {
        let poly = &shapes[k % 2];
        let qp = quat(&mut rng);
        let x = unit(&mut rng) * rng.uniform(0.4, 1.1);
        let Some(want) = poly_sphere(poly, Vec3::ZERO, qp, x, r) else {
            continue;
        };
        seen += 1;
        let p = PlacedPolytope {
            poly,
            center: Vec3::ZERO,
            orientation: qp,
        };
        if want.depth > 0.5 * r {
            // Deeper, the Hessian of the vertex and edge searches, r − depth, tends to zero
            // and the normal's error bound grows with 1/(r − depth).
            continue;
        }
        let got = kernel(&sphere, x, quat(&mut rng), &p, None);
        assert!(
            (got.distance + want.depth).abs() < 1e-12,
            "{k}: {got:?} {want:?}"
        );
        assert!(
            (got.normal + want.normal).norm() < 1e-7,
            "{k}: {got:?} {want:?}"
        );
        assert!(
            (got.point - want.point).norm() < 1e-7,
            "{k}: {got:?} {want:?}"
        );
        assert!((got.radius_a - r).abs() < 1e-9);
    }
    assert!(seen > 100, "{seen}");
}

/// The rotation that takes the unit `from` to the unit `to`.
fn turning(from: Vec3, to: Vec3) -> Quat {
    let axis = from.cross(to);
    Quat::from_axis_angle(axis / axis.norm(), from.dot(to).clamp(-1.0, 1.0).acos())
}

/// A cube vertex pointing up the c-axis into an ellipsoid from below, δ past its lower pole:
/// the faces at the vertex fall away at 54.7° from the axis, faster than the ellipsoid's
/// surface rises (radii of curvature a²/c, b²/c ≫ δ at the pole), so only the tip is inside
/// and the depth is δ along the axis, with the pole and the vertex as witnesses.
#[test]
fn a_cube_vertex_into_an_ellipsoid_along_its_axis() {
    let h = 0.5;
    let poly = cube_polytope(h);
    let sq = Superquadric::ellipsoid(Vec3::new(1.5, 1.2, 0.8)).unwrap();
    let c = 0.8;
    let z = Vec3::new(0.0, 0.0, 1.0);
    for (delta, spin) in [(0.01, 0.0), (0.05, 0.4), (0.001, 1.3)] {
        let q = Quat::from_axis_angle(z, spin)
            .compose(turning(Vec3::new(1.0, 1.0, 1.0) / 3f64.sqrt(), z));
        let p = PlacedPolytope {
            poly: &poly,
            center: Vec3::new(0.0, 0.0, -c + delta - h * 3f64.sqrt()),
            orientation: q,
        };
        let k = kernel(&sq, Vec3::ZERO, Quat::IDENTITY, &p, None);
        assert!((k.distance + delta).abs() < 1e-12, "{delta}: {k:?}");
        assert!((k.normal + z).norm() < 1e-7, "{k:?}");
        assert!(
            (k.witness_a - Vec3::new(0.0, 0.0, -c)).norm() < 1e-7,
            "{k:?}"
        );
        assert!(
            (k.witness_b - Vec3::new(0.0, 0.0, -c + delta)).norm() < 1e-7,
            "{k:?}"
        );
    }
}

/// A cube turned 45° about x presses its lower edge (along x) down onto the top of a sphere of
/// radius r, or of an ellipsoid (a, b, c) with the c-axis up: the edge line is δ below the
/// pole, the deepest point of the line is the pole (the section across the edge has radius of
/// curvature b²/c ≫ δ there), so depth δ, normal up, witnesses the pole and the point of the
/// edge below it. The sphere also agrees with `poly_sphere`.
#[test]
fn a_cube_edge_pressed_against_a_round_body() {
    let h = 0.5;
    let poly = cube_polytope(h);
    let q = Quat::from_axis_angle(Vec3::new(1.0, 0.0, 0.0), std::f64::consts::FRAC_PI_4);
    let z = Vec3::new(0.0, 0.0, 1.0);
    for (axes, delta) in [
        (Vec3::new(0.7, 0.7, 0.7), 0.01),
        (Vec3::new(1.5, 1.2, 0.8), 0.02),
    ] {
        let sq = Superquadric::ellipsoid(axes).unwrap();
        let c = axes.z;
        let p = PlacedPolytope {
            poly: &poly,
            center: Vec3::new(0.3, 0.0, c - delta + h * 2f64.sqrt()),
            orientation: q,
        };
        let k = kernel(&sq, Vec3::ZERO, Quat::IDENTITY, &p, None);
        assert!((k.distance + delta).abs() < 1e-12, "{k:?}");
        assert!((k.normal - z).norm() < 1e-7, "{k:?}");
        assert!((k.witness_a - z * c).norm() < 1e-7, "{k:?}");
        assert!((k.witness_b - z * (c - delta)).norm() < 1e-7, "{k:?}");
        if axes.x == axes.z {
            let s = poly_sphere(&poly, p.center, q, Vec3::ZERO, c).expect("touch");
            assert!((s.depth - delta).abs() < 1e-12 && (s.normal + z).norm() < 1e-7);
            assert!((s.point - k.point).norm() < 1e-7);
        }
    }
}

/// Non-finite input gives a NaN distance, at once (no search, no hang); a far pair is
/// rejected by the first face in the engine's mode.
#[test]
fn non_finite_input_gives_nan_and_far_pairs_stop_early() {
    let poly = icosahedron_polytope(1.0);
    let sq = Superquadric::ellipsoid(Vec3::new(2.0, 1.0, 1.0)).unwrap();
    let nan = Vec3::new(f64::NAN, 0.0, 0.0);
    let (one, bad) = (Quat::IDENTITY, Quat::from_axis_angle(nan, 1.0));
    let o = Vec3::new(0.5, 0.0, 0.0);
    for (pos, q, center, qp) in [
        (nan, one, o, one),
        (Vec3::ZERO, one, nan, one),
        (Vec3::ZERO, bad, o, one),
        (Vec3::ZERO, one, o, bad),
    ] {
        let p = PlacedPolytope {
            poly: &poly,
            center,
            orientation: qp,
        };
        for warm in [None, Some(Vec3::new(1.0, 0.0, 0.0))] {
            let k = kernel(&sq, pos, q, &p, warm);
            assert!(k.distance.is_nan(), "{k:?}");
            for s in [sq, Superquadric::new(sq.semi_axes, [4.0, 4.0]).unwrap()] {
                let a = Placed {
                    shape: &s,
                    position: pos,
                    orientation: q,
                };
                // The engine's mode: a NaN contact, never a separating direction.
                let e = sq_poly(&a, radii(&s), &p, warm, Search::UntilApart).expect("NaN");
                assert!(e.distance.is_nan(), "{e:?}");
            }
        }
    }
    let a = WorldEllipsoid::new(sq.semi_axes, Vec3::ZERO, Quat::IDENTITY);
    let p = PlacedPolytope {
        poly: &poly,
        center: Vec3::new(10.0, 0.0, 0.0),
        orientation: Quat::IDENTITY,
    };
    let u = sq_poly(&a, radii(&sq), &p, None, Search::UntilApart).expect_err("apart");
    assert!(gap(&a, &p, u) > 0.0);
    let k = sq_poly(&a, radii(&sq), &p, None, Search::Distance).expect("distance");
    // Along x the ellipsoid reaches 2, the icosahedron's nearest vertex lies on the x axis?
    // Not necessarily: compare with the dense search instead.
    let dense = -minimise_on_sphere(&|u: Vec3| -gap(&a, &p, u), 20_000);
    assert!(
        k.distance >= dense - 1e-12 * 13.0 && k.distance > 0.0,
        "{k:?} {dense}"
    );
}

//! Convex polyhedra as contact bodies (issue 5): faces and edges from the hull, and the
//! separating-axis contact against configurations whose depth, normal and contact point follow
//! from elementary geometry (derived in each test).

mod common;

use common::{cube_polytope, hull_polytope, icosahedron_polytope};
use dem_runtime::geometry::cylinder_volume::poly_cylinder_volume;
use dem_runtime::geometry::overlap_volume::poly_poly_volume;
use dem_runtime::geometry::polyhedron::ConvexPolyhedron;
use dem_runtime::geometry::polytope::{
    poly_cylinder, poly_plane, poly_poly, poly_sphere, EdgePairs, PolyContact, Polytope,
};
use dem_runtime::math::{Quat, Vec3};
use dem_runtime::rng::Rng;
use std::f64::consts::{FRAC_PI_4, SQRT_2};

/// A random orientation (unit quaternion about a random axis).
fn random_turn(rng: &mut Rng) -> Quat {
    let axis = Vec3::new(
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
    );
    Quat::from_axis_angle(axis, rng.uniform(0.0, 6.0)).normalized()
}

fn close(a: Vec3, b: Vec3, tol: f64) -> bool {
    (a - b).norm() <= tol
}

#[test]
fn cube_and_icosahedron_have_their_faces_and_edges() {
    let c = cube_polytope(0.5);
    assert_eq!((c.vertices.len(), c.faces.len(), c.edges.len()), (8, 6, 12));
    assert!((c.inradius - 0.5).abs() < 1e-14);
    assert!((c.bounding_radius - 0.75f64.sqrt()).abs() < 1e-14);
    // Unit cube: the sphere of volume 1 has radius (3/4π)^⅓.
    assert!((c.volume_radius - (0.75 / std::f64::consts::PI).cbrt()).abs() < 1e-14);
    for f in &c.faces {
        assert_eq!(f.vertices.len(), 4);
    }
    let i = icosahedron_polytope(1.0);
    assert_eq!(
        (i.vertices.len(), i.faces.len(), i.edges.len()),
        (12, 20, 30)
    );
    // Inradius of the regular icosahedron: r_in / r_circ = √((5 + 2√5)/15) / ... = 0.7946544723.
    assert!(
        (i.inradius - 0.794_654_472_291_766).abs() < 1e-12,
        "{}",
        i.inradius
    );
}

#[test]
fn face_to_face_cubes_touch_over_the_shared_square() {
    // Cubes of half side h, the second shifted by 2h − δ along x: depth δ along +x, the touching
    // square's centre (h − δ/2, 0, 0) half way into the overlap.
    let (h, delta) = (0.5, 1e-3);
    let a = cube_polytope(h);
    let cb = Vec3::new(2.0 * h - delta, 0.2 * h, -0.1 * h);
    let c = poly_poly(
        &a,
        Vec3::ZERO,
        Quat::IDENTITY,
        &a,
        cb,
        Quat::IDENTITY,
        None,
        EdgePairs::Pruned,
    )
    .expect("overlap");
    assert!((c.depth - delta).abs() < 1e-14, "{}", c.depth);
    assert!(close(c.normal, Vec3::new(1.0, 0.0, 0.0), 1e-14));
    // The overlap square spans y ∈ [−0.8h, h] (the offset 0.2h), z ∈ [−h, 0.9h].
    let want = Vec3::new(h - delta / 2.0, 0.1 * h, -0.05 * h);
    assert!(close(c.point, want, 1e-12), "{:?}", c.point);
}

#[test]
fn a_cube_edge_against_a_face() {
    // The second cube turned 45° about z presents a vertical edge at h√2 from its centre.
    let h = 0.5;
    let a = cube_polytope(h);
    let dx = h + h * SQRT_2 - 2e-3;
    let q = Quat::from_axis_angle(Vec3::new(0.0, 0.0, 1.0), FRAC_PI_4);
    let c = poly_poly(
        &a,
        Vec3::ZERO,
        Quat::IDENTITY,
        &a,
        Vec3::new(dx, 0.0, 0.0),
        q,
        None,
        EdgePairs::Pruned,
    )
    .expect("overlap");
    assert!((c.depth - 2e-3).abs() < 1e-13, "{}", c.depth);
    assert!(close(c.normal, Vec3::new(1.0, 0.0, 0.0), 1e-12));
    // The edge is the line x = h + 1e-3 ... at y = 0 for all z: its middle, half way in.
    assert!(
        close(c.point, Vec3::new(h - 1e-3, 0.0, 0.0), 1e-12),
        "{:?}",
        c.point
    );
}

#[test]
fn crossed_edges_meet_edge_to_edge() {
    // First cube turned 45° about z (an edge along z at x = h√2), second 45° about y (an edge
    // along y at x = −h√2 from its centre): along x they overlap by 2h√2 − dx, and the
    // contact normal is the cross product of the edges, ±x.
    let h = 0.5;
    let a = cube_polytope(h);
    let qa = Quat::from_axis_angle(Vec3::new(0.0, 0.0, 1.0), FRAC_PI_4);
    let qb = Quat::from_axis_angle(Vec3::new(0.0, 1.0, 0.0), FRAC_PI_4);
    let dx = 2.0 * h * SQRT_2 - 1e-3;
    let c = poly_poly(
        &a,
        Vec3::ZERO,
        qa,
        &a,
        Vec3::new(dx, 0.0, 0.0),
        qb,
        None,
        EdgePairs::Pruned,
    )
    .expect("overlap");
    assert!((c.depth - 1e-3).abs() < 1e-12, "{}", c.depth);
    assert!(
        close(c.normal, Vec3::new(1.0, 0.0, 0.0), 1e-12),
        "{:?}",
        c.normal
    );
    let want = Vec3::new(h * SQRT_2 - 0.5e-3, 0.0, 0.0);
    assert!(close(c.point, want, 1e-12), "{:?}", c.point);
    // Apart by 1e-3: a separating direction comes back, and it does separate.
    let far = Vec3::new(2.0 * h * SQRT_2 + 1e-3, 0.0, 0.0);
    let u = poly_poly(&a, Vec3::ZERO, qa, &a, far, qb, None, EdgePairs::Pruned).expect_err("apart");
    assert!(u.x > 0.99, "{u:?}");
}

/// Random orientations and offsets of random hulls: the pruned edge test gives the same depth
/// and normal as testing every edge pair on the bodies' support functions.
#[test]
fn gauss_map_pruning_loses_no_axis() {
    let mut rng = Rng::new(7);
    let mut shapes = vec![cube_polytope(0.5), icosahedron_polytope(0.6)];
    for _ in 0..4 {
        let pts: Vec<Vec3> = (0..14)
            .map(|_| {
                Vec3::new(
                    rng.uniform(-0.6, 0.6),
                    rng.uniform(-0.4, 0.4),
                    rng.uniform(-0.3, 0.3),
                )
            })
            .collect();
        shapes.push(hull_polytope(&pts));
    }
    // A rounded hull of 100 points on an ellipsoid: more than 64 faces and vertices, so the
    // edge marks are off and only the Gauss-map test prunes.
    let pts: Vec<Vec3> = (0..100)
        .map(|_| {
            let v = Vec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            let v = v / v.norm();
            Vec3::new(0.5 * v.x, 0.4 * v.y, 0.3 * v.z)
        })
        .collect();
    let round = hull_polytope(&pts);
    assert!(
        round.faces.len() > 64 && round.vertices.len() > 64,
        "{} faces",
        round.faces.len()
    );
    shapes.push(round);
    let quat = |rng: &mut Rng| {
        let v = Vec3::new(
            rng.uniform(-3.0, 3.0),
            rng.uniform(-3.0, 3.0),
            rng.uniform(-3.0, 3.0),
        );
        Quat::from_rotation_vector(v)
    };
    let (mut overlaps, mut apart) = (0, 0);
    for k in 0..3000 {
        let a = &shapes[k % shapes.len()];
        let b = &shapes[(k / shapes.len()) % shapes.len()];
        let qa = quat(&mut rng);
        let qb = quat(&mut rng);
        let dir = Vec3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        );
        let cb = dir / dir.norm() * rng.uniform(0.3, 1.2);
        let p = poly_poly(a, Vec3::ZERO, qa, b, cb, qb, None, EdgePairs::Pruned);
        let f = poly_poly(a, Vec3::ZERO, qa, b, cb, qb, None, EdgePairs::All);
        match (p, f) {
            (Ok(x), Ok(y)) => {
                overlaps += 1;
                // Within the axis preference (2 %), the depths agree; exactly when the same
                // kind of axis wins.
                assert!(
                    x.depth <= y.depth * 1.02 + 1e-12 && x.depth >= y.depth - 1e-12,
                    "{k}: {x:?} {y:?}"
                );
            }
            (Err(_), Err(_)) => apart += 1,
            (x, y) => panic!("case {k}: pruned {x:?}, all pairs {y:?}"),
        }
    }
    assert!(overlaps > 100 && apart > 100, "{overlaps} {apart}");
}

#[test]
fn a_warm_direction_that_separates_ends_the_test() {
    let a = cube_polytope(0.5);
    let u = Vec3::new(1.0, 0.0, 0.0);
    let r = poly_poly(
        &a,
        Vec3::ZERO,
        Quat::IDENTITY,
        &a,
        Vec3::new(1.1, 0.0, 0.0),
        Quat::IDENTITY,
        Some(u),
        EdgePairs::Pruned,
    );
    assert_eq!(r, Err(u));
}

#[test]
fn spheres_against_a_cube_face_edge_vertex_and_inside() {
    let h = 0.5;
    let a = cube_polytope(h);
    let r = 0.1;
    let hit = |x: Vec3| poly_sphere(&a, Vec3::ZERO, Quat::IDENTITY, x, r);
    // Face: centre at x = h + r − δ.
    let c = hit(Vec3::new(h + r - 1e-3, 0.1, 0.2)).expect("face");
    assert!((c.depth - 1e-3).abs() < 1e-14 && close(c.normal, Vec3::new(1.0, 0.0, 0.0), 1e-14));
    assert!(
        close(c.point, Vec3::new(h - 0.5e-3, 0.1, 0.2), 1e-14),
        "{:?}",
        c.point
    );
    // Edge (x = y = h): centre along the diagonal at distance r − δ from it.
    let d = (r - 1e-3) / SQRT_2;
    let c = hit(Vec3::new(h + d, h + d, 0.0)).expect("edge");
    assert!((c.depth - 1e-3).abs() < 1e-13);
    assert!(close(c.normal, Vec3::new(1.0, 1.0, 0.0) / SQRT_2, 1e-12));
    // Vertex: along the body diagonal.
    let d = (r - 1e-3) / 3f64.sqrt();
    let c = hit(Vec3::new(h + d, h + d, h + d)).expect("vertex");
    assert!((c.depth - 1e-3).abs() < 1e-13);
    // Just out of reach of the vertex: the face planes alone would say contact.
    assert!(hit(Vec3::new(h + 0.06, h + 0.06, h + 0.06)).is_none());
    // Centre inside, 0.02 below the +z face: depth r + 0.02 through that face.
    let c = hit(Vec3::new(0.0, 0.1, h - 0.02)).expect("inside");
    assert!(
        (c.depth - (r + 0.02)).abs() < 1e-14 && close(c.normal, Vec3::new(0.0, 0.0, 1.0), 1e-14)
    );
}

#[test]
fn a_cube_on_a_plane_rests_on_its_face_centre() {
    let h = 0.5;
    let a = cube_polytope(h);
    let floor = (Vec3::ZERO, Vec3::new(0.0, 0.0, 1.0));
    let c = poly_plane(
        &a,
        Vec3::new(0.3, -0.2, h - 1e-3),
        Quat::IDENTITY,
        floor.0,
        floor.1,
    )
    .expect("contact");
    assert!((c.depth - 1e-3).abs() < 1e-14);
    assert!(close(c.normal, Vec3::new(0.0, 0.0, -1.0), 1e-15));
    assert!(
        close(c.point, Vec3::new(0.3, -0.2, -0.5e-3), 1e-14),
        "{:?}",
        c.point
    );
    // Tilted about x by a small angle: the edge at y = −h turns down (z = −h sin θ − h cos θ),
    // only its two vertices press in, so the point moves to that side.
    let q = Quat::from_axis_angle(Vec3::new(1.0, 0.0, 0.0), 0.01);
    let c = poly_plane(&a, Vec3::new(0.0, 0.0, h), q, floor.0, floor.1).expect("tilted");
    let low = h * 0.01f64.sin() + h * 0.01f64.cos() - h;
    assert!((c.depth - low).abs() < 1e-14, "{} {low}", c.depth);
    assert!(c.point.y < -0.9 * h, "{:?}", c.point);
    assert!(poly_plane(
        &a,
        Vec3::new(0.0, 0.0, h + 1e-9),
        Quat::IDENTITY,
        floor.0,
        floor.1
    )
    .is_none());
}

#[test]
fn contacts_are_symmetric_in_the_order_of_the_bodies() {
    let a = icosahedron_polytope(0.5);
    let b = cube_polytope(0.4);
    let qa = Quat::from_rotation_vector(Vec3::new(0.3, -0.7, 0.2));
    let qb = Quat::from_rotation_vector(Vec3::new(-1.1, 0.4, 0.9));
    let cb = Vec3::new(0.55, 0.31, -0.2);
    let x: PolyContact =
        poly_poly(&a, Vec3::ZERO, qa, &b, cb, qb, None, EdgePairs::Pruned).expect("overlap");
    let y = poly_poly(&b, cb, qb, &a, Vec3::ZERO, qa, None, EdgePairs::Pruned).expect("overlap");
    assert!((x.depth - y.depth).abs() <= 0.02 * x.depth, "{x:?} {y:?}");
    assert!(x.normal.dot(y.normal) < -0.99, "{x:?} {y:?}");
}

/// Random point clouds, some nearly flat or with repeated points: the hull and its faces are
/// built or refused with an error, never a panic; a built one is a closed convex polyhedron
/// (Euler's V − E + F = 2 over merged faces, every face a loop of at least three vertices, all
/// vertices inside every face plane to 1e-8 of the size: faces merge triangles whose normals
/// agree to 1e-9, which nearly flat slivers test). Found by this test: a hull point inside a
/// merged face stayed a vertex (V − E + F = 3); such points are now dropped.
#[test]
fn random_clouds_make_valid_polytopes_or_errors() {
    let mut rng = Rng::new(99);
    let mut built = 0;
    for k in 0..300 {
        let n = 4 + (rng.next_u64() % 27) as usize;
        let flat = if k % 5 == 0 { 1e-9 } else { 1.0 };
        let mut pts: Vec<Vec3> = (0..n)
            .map(|_| {
                Vec3::new(
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                    flat * rng.uniform(-1.0, 1.0),
                )
            })
            .collect();
        if k % 7 == 0 {
            let p = pts[0];
            pts.push(p);
        }
        let Ok(hull) = ConvexPolyhedron::from_points(&pts) else {
            continue;
        };
        let Ok(p) = Polytope::from_hull(&hull, hull.centroid(), Quat::IDENTITY) else {
            continue;
        };
        built += 1;
        let (v, e, f) = (
            p.vertices.len() as i64,
            p.edges.len() as i64,
            p.faces.len() as i64,
        );
        let used: std::collections::BTreeSet<usize> =
            hull.triangles().iter().flatten().copied().collect();
        assert_eq!(
            v - e + f,
            2,
            "case {k}: V {v} E {e} F {f}, used {} tris {} loops {:?}",
            used.len(),
            hull.triangles().len(),
            p.faces.iter().map(|f| f.vertices.len()).collect::<Vec<_>>()
        );
        for face in &p.faces {
            assert!(face.vertices.len() >= 3, "case {k}");
            for x in &p.vertices {
                assert!(
                    face.normal.dot(*x) <= face.offset + 1e-8 * p.bounding_radius,
                    "case {k}: {:e} outside",
                    (face.normal.dot(*x) - face.offset) / p.bounding_radius
                );
            }
        }
    }
    assert!(built > 200, "{built}");
}

/// A cube (half-size h = 1) against a cylinder of radius R = 10 about the z axis, in closed
/// form (exact up to round-off, 1e-12):
/// - inside a drum, a face toward the wall at centre distance ρ: its outer corners reach
///   √((ρ + h)² + h²), so the depth is that less R (the tangent plane at the centre's radial
///   direction said ρ + h − R, short by about h²/(2R));
/// - turned 45° about z: the corner at ρ + h√2 on the radial line;
/// - outside a pillar, a face toward it at ρ: the face's middle is nearest, depth R − (ρ − h);
///   turned 45°, a corner at ρ − h√2;
/// - apart on both sides: no contact. The normals lie across the axis, and the contact point
///   between the deepest vertices and the surface.
#[test]
fn a_cube_meets_a_cylinder_exactly() {
    let cube = cube_polytope(1.0);
    let (c, ax, r) = (Vec3::ZERO, Vec3::new(0.0, 0.0, 1.0), 10.0);
    let q45 = Quat::from_axis_angle(ax, FRAC_PI_4);
    let at = |rho: f64| Vec3::new(rho, 0.0, 0.3);
    // Inside.
    let k = poly_cylinder(&cube, at(9.5), Quat::IDENTITY, (c, ax, r), true).expect("touches");
    let want = ((9.5f64 + 1.0).powi(2) + 1.0).sqrt() - 10.0;
    assert!((k.depth - want).abs() < 1e-12, "{} vs {want}", k.depth);
    assert!(k.normal.z.abs() < 1e-15 && (k.normal.norm() - 1.0).abs() < 1e-12);
    assert!(k.normal.x > 0.99, "{:?}", k.normal);
    let k = poly_cylinder(&cube, at(8.9), q45, (c, ax, r), true).expect("touches");
    assert!(
        (k.depth - (8.9 + SQRT_2 - 10.0)).abs() < 1e-12,
        "{}",
        k.depth
    );
    assert!(
        close(k.normal, Vec3::new(1.0, 0.0, 0.0), 1e-12),
        "{:?}",
        k.normal
    );
    assert!(
        (k.point.x - (10.0 + 0.5 * k.depth)).abs() < 1e-9,
        "{:?}",
        k.point
    );
    assert!(poly_cylinder(&cube, at(8.0), Quat::IDENTITY, (c, ax, r), true).is_none());
    // Outside.
    let k = poly_cylinder(&cube, at(10.6), Quat::IDENTITY, (c, ax, r), false).expect("touches");
    assert!((k.depth - (10.0 - 9.6)).abs() < 1e-12, "{}", k.depth);
    assert!(
        close(k.normal, Vec3::new(-1.0, 0.0, 0.0), 1e-12),
        "{:?}",
        k.normal
    );
    let k = poly_cylinder(&cube, at(11.2), q45, (c, ax, r), false).expect("touches");
    assert!(
        (k.depth - (10.0 - (11.2 - SQRT_2))).abs() < 1e-12,
        "{}",
        k.depth
    );
    assert!(poly_cylinder(&cube, at(11.5), Quat::IDENTITY, (c, ax, r), false).is_none());
}

/// Random orientations of an icosahedron near a drum's wall and a pillar's (radius 10,
/// axis tilted): the depth equals a brute-force value, inside the largest radial distance
/// of the 12 vertices less R, outside R less the distance of the projected hull from the axis,
/// the maximum over the directions u across the axis of the vertices' least u-coordinate (a
/// scan of 2 000 directions, then a ternary search where it is concave): 1e-12 of R both.
#[test]
fn an_icosahedron_meets_a_cylinder_as_brute_force_says() {
    let ico = icosahedron_polytope(1.0);
    let ax = Vec3::new(0.2, 0.1, 1.0) / Vec3::new(0.2, 0.1, 1.0).norm();
    let c = Vec3::new(0.3, -0.1, 0.0);
    let mut rng = Rng::new(5);
    let across = |w: Vec3| {
        let r = w - c;
        r - ax * r.dot(ax)
    };
    let (e1, e2) = {
        let t = Vec3::new(1.0, 0.0, 0.0);
        let p = t - ax * t.dot(ax);
        let e1 = p / p.norm();
        (e1, ax.cross(e1))
    };
    let mut touching = 0;
    for inside in [true, false] {
        for _ in 0..200 {
            let q = random_turn(&mut rng);
            let phi = rng.uniform(0.0, std::f64::consts::TAU);
            let gap = rng.uniform(0.3, 1.2);
            let rho = if inside { 10.0 - gap } else { 10.0 + gap };
            let x = c + (e1 * phi.cos() + e2 * phi.sin()) * rho + ax * rng.uniform(-1.0, 1.0);
            let world: Vec<Vec3> = ico.vertices.iter().map(|v| x + q.rotate(*v)).collect();
            let want = if inside {
                world.iter().map(|w| across(*w).norm()).fold(0.0, f64::max) - 10.0
            } else {
                let f = |th: f64| {
                    let u = e1 * th.cos() + e2 * th.sin();
                    world
                        .iter()
                        .map(|w| u.dot(across(*w)))
                        .fold(f64::INFINITY, f64::min)
                };
                let h = std::f64::consts::TAU / 2_000.0;
                let mut best = (f64::NEG_INFINITY, 0.0);
                for k in 0..2_000 {
                    let th = k as f64 * h;
                    if f(th) > best.0 {
                        best = (f(th), th);
                    }
                }
                // Concave near its maximum (a minimum of cosines): a ternary search there.
                let (mut lo, mut hi) = (best.1 - 2.0 * h, best.1 + 2.0 * h);
                for _ in 0..200 {
                    let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
                    if f(m1) < f(m2) {
                        lo = m1;
                    } else {
                        hi = m2;
                    }
                }
                10.0 - f(0.5 * (lo + hi))
            };
            match poly_cylinder(&ico, x, q, (c, ax, 10.0), inside) {
                Some(k) => {
                    touching += 1;
                    assert!(
                        (k.depth - want).abs() < 1e-11,
                        "{} vs {want} (inside {inside})",
                        k.depth
                    );
                    assert!(k.normal.dot(ax).abs() < 1e-12);
                }
                None => assert!(want < 1e-11, "missed {want} (inside {inside})"),
            }
        }
    }
    assert!(touching > 100, "{touching}");
}

/// A box of half sides (hx, w, l) about the z axis's cylinder of radius R = 1, its faces along
/// the axes, in closed form (elementary integrals, exact up to round-off; 1e-12):
/// - inside a drum, the box x ∈ [x0, x1] with x1 > R and √(R² − w²) > x0: the slice beyond
///   the circle has area 2w x1 − ∫ √(R² − y²) dy over |y| < w, the volume 2l times it; the
///   body's boundary outside is its outer face (area 4wl along +x) and two strips of its
///   sides, which cancel; the line of action is the x axis through the region's centroid;
/// - outside a pillar, x0 < R < x1 and w > √(R² − x0²): the slice within is the circular
///   segment R² acos(x0/R) − x0 √(R² − x0²), its boundary inside the pillar the face's chord
///   of length 2√(R² − x0²), along −x.
///   Turned about the axis and moved along it, nothing changes but by the same turn.
#[test]
fn a_box_meets_a_cylinder_by_volume_in_closed_form() {
    let r: f64 = 1.0;
    let (w, l) = (0.4, 0.7);
    let boxed = |x0: f64, x1: f64| {
        let hx = 0.5 * (x1 - x0);
        let pts: Vec<Vec3> = (0..8)
            .map(|k| {
                let s = |b: usize, h: f64| if k >> b & 1 == 1 { h } else { -h };
                Vec3::new(s(0, hx), s(1, w), s(2, l))
            })
            .collect();
        (hull_polytope(&pts), Vec3::new(0.5 * (x0 + x1), 0.0, 0.0))
    };
    let prim = |y: f64| 0.5 * (y * (r * r - y * y).sqrt() + r * r * (y / r).asin());
    let z = Vec3::new(0.0, 0.0, 1.0);
    for turn in [0.0, 0.7, 2.9] {
        let q = Quat::from_axis_angle(z, turn);
        let shift = z * 0.37;
        // A drum.
        let (x0, x1) = (0.5, 1.08);
        let (b, c) = boxed(x0, x1);
        let v = poly_cylinder_volume(&b, q.rotate(c) + shift, q, (Vec3::ZERO, z, r), true)
            .expect("overlap");
        let slice = 2.0 * w * x1 - (prim(w) - prim(-w));
        assert!((v.volume - 2.0 * l * slice).abs() < 1e-12, "{v:?}");
        let s = q.rotate(Vec3::new(4.0 * w * l, 0.0, 0.0));
        assert!(close(v.area, s, 1e-12), "{v:?}");
        // ∫∫ x over the slice beyond the circle: ∫ (x1² − (R² − y²))/2 dy.
        let mx = 0.5 * (2.0 * w * (x1 * x1 - r * r) + 2.0 * w * w * w / 3.0);
        let point = q.rotate(Vec3::new(mx / slice, 0.0, 0.0)) + shift;
        assert!(close(v.point, point, 1e-12), "{v:?} {point:?}");
        // A pillar.
        let (x0, x1) = (0.95, 1.6);
        let (b, c) = boxed(x0, x1);
        let v = poly_cylinder_volume(&b, q.rotate(c) + shift, q, (Vec3::ZERO, z, r), false)
            .expect("overlap");
        let chord = (r * r - x0 * x0).sqrt();
        let seg = r * r * (x0 / r).acos() - x0 * chord;
        assert!((v.volume - 2.0 * l * seg).abs() < 1e-12, "{v:?}");
        let s = q.rotate(Vec3::new(-2.0 * chord * 2.0 * l, 0.0, 0.0));
        assert!(close(v.area, s, 1e-12), "{v:?}");
        // The segment's centroid: (2/3) chord³ / seg from the centre.
        let point = q.rotate(Vec3::new(2.0 / 3.0 * chord.powi(3) / seg, 0.0, 0.0)) + shift;
        assert!(close(v.point, point, 1e-12), "{v:?} {point:?}");
        // Apart: nothing.
        let (b, c) = boxed(0.2, 0.9);
        assert!(
            poly_cylinder_volume(&b, q.rotate(c) + shift, q, (Vec3::ZERO, z, r), true).is_none()
        );
        let (b, c) = boxed(1.05, 1.6);
        assert!(
            poly_cylinder_volume(&b, q.rotate(c) + shift, q, (Vec3::ZERO, z, r), false).is_none()
        );
    }
}

/// The prism from z = −l to l over the polygon of `ring` (angles ascending over one turn,
/// with their radii) about the z axis.
fn prism(ring: &[(f64, f64)], l: f64) -> Polytope {
    let n = ring.len();
    let at = |(th, r): (f64, f64), z: f64| Vec3::new(r * th.cos(), r * th.sin(), z);
    let mut v: Vec<Vec3> = ring.iter().map(|&p| at(p, -l)).collect();
    v.extend(ring.iter().map(|&p| at(p, l)));
    let mut t = Vec::new();
    for k in 0..n {
        let k1 = (k + 1) % n;
        t.push([k, k1, n + k1]);
        t.push([k, n + k1, n + k]);
    }
    for k in 1..n - 1 {
        t.push([0, k + 1, k]);
        t.push([n, n + k, n + k + 1]);
    }
    Polytope::new(v, &t).expect("prism")
}

/// Random icosahedra (circumradius 1) against a cylinder of radius 10 about z: the volume
/// beyond a drum's radius, or within a pillar's, lies between what the same body shares with
/// the prisms inscribed in the cylinder and circumscribed about it (the polyhedral overlap,
/// an independent kernel), polygons of spacing 3.75e-5 rad where the body is (their
/// sagitta 1.8e-9); the area vectors and lines of action agree with theirs to 1e-7. The same
/// configuration turned as a whole gives the same quantities turned (1e-11).
#[test]
fn icosahedra_share_with_a_cylinder_what_fine_prisms_bracket() {
    let ico = icosahedron_polytope(1.0);
    let r = 10.0;
    let z = Vec3::new(0.0, 0.0, 1.0);
    let mut rng = Rng::new(11);
    let mut checked = 0;
    for inside in [true, false] {
        for _ in 0..6 {
            let q = random_turn(&mut rng);
            let phi = rng.uniform(-3.0, 3.0);
            let gap = rng.uniform(0.4, 0.9);
            let rho = if inside { r - gap } else { r + gap };
            let x = Vec3::new(phi.cos(), phi.sin(), 0.0) * rho + z * rng.uniform(-1.0, 1.0);
            let Some(v) = poly_cylinder_volume(&ico, x, q, (Vec3::ZERO, z, r), inside) else {
                continue;
            };
            checked += 1;
            // Fine within ±0.15 rad of the body's direction, coarse elsewhere.
            let mut angles: Vec<f64> = (0..8_000)
                .map(|k| phi - 0.15 + 0.3 * k as f64 / 8_000.0)
                .collect();
            angles.extend(
                (1..60).map(|k| phi + 0.15 + (std::f64::consts::TAU - 0.3) * k as f64 / 60.0),
            );
            let ins: Vec<(f64, f64)> = angles.iter().map(|&a| (a, r)).collect();
            let circ: Vec<(f64, f64)> = (0..angles.len())
                .map(|k| {
                    let (a, b) = (
                        angles[k],
                        angles
                            .get(k + 1)
                            .copied()
                            .unwrap_or(angles[0] + std::f64::consts::TAU),
                    );
                    (0.5 * (a + b), r / (0.5 * (b - a)).cos())
                })
                .collect();
            let id = Quat::IDENTITY;
            // The slab of the polyhedral overlap along the radial direction, towards the
            // prism (a pillar) or through all of the body (a drum).
            let radial = Vec3::new(phi.cos(), phi.sin(), 0.0);
            let toward = if inside { radial } else { -radial };
            let share = |ring: &[(f64, f64)]| {
                let p = prism(ring, 30.0);
                poly_poly_volume(&ico, x, q, &p, Vec3::ZERO, id, toward)
            };
            let (vi, vc) = (share(&ins), share(&circ));
            if inside {
                // Beyond the radius: the body less what it shares with the prism.
                let whole = 4.0 / 3.0 * std::f64::consts::PI * ico.volume_radius.powi(3);
                let lo = whole - vc.map_or(0.0, |c| c.volume);
                let hi = whole - vi.map_or(0.0, |c| c.volume);
                assert!(
                    v.volume >= lo - 1e-12 && v.volume <= hi + 1e-12,
                    "{} not in [{lo}, {hi}]",
                    v.volume
                );
                let c = vi.expect("shared");
                assert!(close(v.area, -c.area, 1e-7), "{v:?} {c:?}");
                // The same line of action (the complement's area and moment are minus the
                // shared part's), though not the same point on it.
                let off = (v.point - c.point).cross(c.area).norm() / c.area.norm();
                assert!(off < 1e-6, "{off} {v:?} {c:?}");
            } else {
                let (lo, hi) = (vi.map_or(0.0, |c| c.volume), vc.expect("shared").volume);
                assert!(
                    v.volume >= lo - 1e-12 && v.volume <= hi + 1e-12,
                    "{} not in [{lo}, {hi}]",
                    v.volume
                );
                let c = vc.expect("shared");
                assert!(close(v.area, c.area, 1e-7), "{v:?} {c:?}");
                // The lines of action: the same line, so the same point nearest the centroid.
                assert!(close(v.point, c.point, 1e-6), "{v:?} {c:?}");
            }
            // Turned as a whole.
            let t = Quat::from_axis_angle(Vec3::new(0.3, -0.5, 0.8), 1.1).normalized();
            let u = poly_cylinder_volume(
                &ico,
                t.rotate(x),
                t.compose(q),
                (Vec3::ZERO, t.rotate(z), r),
                inside,
            )
            .expect("turned");
            assert!(
                (u.volume - v.volume).abs() < 1e-11 * v.volume.max(1e-3),
                "{u:?} {v:?}"
            );
            assert!(close(u.area, t.rotate(v.area), 1e-11));
            assert!(close(u.point, t.rotate(v.point), 1e-10));
        }
    }
    assert!(checked >= 8, "{checked}");
}

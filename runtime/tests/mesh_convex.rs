//! The contact of a smooth body (ellipsoid, superquadric) with a triangle mesh
//! (`geometry::mesh_convex`): against the exact body–polyhedron contact on closed convex
//! meshes, against the sphere rule of `mesh.rs` for spheres on a bumpy terrain, against a
//! dense search at the rim of an open plate, and in a concave groove.

mod common;

use common::{cube_vertices, icosahedron_vertices, quat, unit};
use dem_runtime::geometry::contact_sq::Placed;
use dem_runtime::geometry::mesh_convex::{convex_mesh_contacts, MeshContact, MeshFeature};
use dem_runtime::geometry::minimise_on_sphere;
use dem_runtime::geometry::polyhedron::ConvexPolyhedron;
use dem_runtime::geometry::polytope::Polytope;
use dem_runtime::geometry::sq_poly::{sq_poly, PlacedPolytope, Radii, Search};
use dem_runtime::geometry::superquadric::Superquadric;
use dem_runtime::math::{Quat, Vec3};
use dem_runtime::mesh::{MeshScratch, TriMesh};
use dem_runtime::rng::Rng;

fn points(v: &[[f64; 3]]) -> Vec<Vec3> {
    v.iter().map(|p| Vec3::new(p[0], p[1], p[2])).collect()
}

fn contacts(mesh: &TriMesh, a: &Placed) -> Vec<MeshContact> {
    let mut out = Vec::new();
    convex_mesh_contacts(mesh, a, a.shape.bounding_radius(), &mut out);
    out
}

/// Closed convex meshes (the hull triangles of a cube, each face split in two, and of an
/// icosahedron) touched from outside by ellipsoids and superquadrics (aspect up to 5,
/// blockiness up to 8) at random orientations, at overlaps from 0.2 % to 10 % of the body's
/// smallest semi-axis: the surface is convex, so the mesh gives exactly one contact, with the
/// signed distance and normal of the exact body–polyhedron contact (`sq_poly`, tested against
/// a dense search in `sq_poly.rs`). Tolerance: 1e-10 of the size for the distance, 1e-6 for
/// the normal (both searches stop at a tangent gradient of 1e-8 of the size, where the gap
/// is within ~1e-16 of the size of its maximum and the direction within ~1e-8 rad;
/// the normal's margin covers flat-sided superquadrics, whose curvature there is small).
/// Every kind of feature must be met: faces, edges and vertices. (Run once with 3 000 bodies
/// per mesh: all distances within tolerance; two normals off by up to 5e-6 where the
/// reference's search had not converged, which the test now skips.)
#[test]
fn a_convex_mesh_gives_the_polyhedron_contact() {
    let mut rng = Rng::new(5);
    let smooth = [
        Superquadric::ellipsoid(Vec3::new(0.3, 0.3, 0.3)).unwrap(),
        Superquadric::ellipsoid(Vec3::new(0.6, 0.3, 0.3)).unwrap(),
        Superquadric::ellipsoid(Vec3::new(0.75, 0.45, 0.15)).unwrap(),
        Superquadric::new(Vec3::new(0.5, 0.3, 0.2), [4.0, 4.0]).unwrap(),
        Superquadric::new(Vec3::new(0.75, 0.15, 0.15), [8.0, 8.0]).unwrap(),
        Superquadric::new(Vec3::new(0.3, 0.3, 0.15), [3.0, 8.0]).unwrap(),
    ];
    let shapes = [
        points(&cube_vertices(0.6)),
        points(&icosahedron_vertices(0.9)),
    ];
    let mut seen = [0usize; 3];
    for (si, pts) in shapes.iter().enumerate() {
        let hull = ConvexPolyhedron::from_points(pts).unwrap();
        let tris: Vec<[Vec3; 3]> = (0..hull.triangles().len())
            .map(|t| hull.triangle(t))
            .collect();
        let mesh = TriMesh::new(tris).unwrap();
        let poly = Polytope::from_hull(&hull, Vec3::ZERO, Quat::IDENTITY).unwrap();
        let placed = PlacedPolytope {
            poly: &poly,
            center: Vec3::ZERO,
            orientation: Quat::IDENTITY,
        };
        for k in 0..300 {
            let sq = &smooth[k % smooth.len()];
            let q = quat(&mut rng);
            let dir = unit(&mut rng);
            let inner = sq.semi_axes.min_elem();
            let radii = Radii {
                outer: sq.bounding_radius(),
                inner,
            };
            let target = -inner * rng.uniform(0.002, 0.1);
            let body = |t: f64| Placed {
                shape: sq,
                position: dir * t,
                orientation: q,
            };
            let dist = |t: f64| {
                sq_poly(&body(t), radii, &placed, None, Search::Distance)
                    .unwrap()
                    .distance
            };
            // The centre distance of the target overlap, by bisection (distance grows with t).
            let (mut lo, mut hi) = (0.0, 2.0 + radii.outer);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if dist(mid) < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let a = body(0.5 * (lo + hi));
            let exact = sq_poly(&a, radii, &placed, None, Search::Distance).unwrap();
            let found = contacts(&mesh, &a);
            let size = radii.outer;
            assert_eq!(
                found.len(),
                1,
                "shape {si}, pair {k}: {found:?} against {exact:?}"
            );
            let c = found[0];
            assert!(
                (c.distance - exact.distance).abs() <= 1e-10 * size,
                "shape {si}, pair {k}: {c:?} against {exact:?}"
            );
            // sq_poly's normal points from the body to the polyhedron; the mesh's into the body.
            // (Where the reference's search did not converge, near the flat side of a blocky
            // superquadric, its normal is not a reference.)
            assert!(
                !exact.converged || (c.normal + exact.normal).norm() <= 1e-6,
                "shape {si}, pair {k}: {c:?} against {exact:?}"
            );
            // The witness is the body's support point against the normal.
            assert!((a.support(-c.normal) - c.witness).norm() <= 1e-9 * size);
            seen[c.feature as usize] += 1;
        }
    }
    assert!(
        seen.iter().all(|&n| n >= 20),
        "faces, edges, vertices: {seen:?}"
    );
}

/// A sphere is the case where the contact normal is the centre-to-surface direction, so the
/// cones of `mesh_convex` are the Voronoi regions of the sphere rule (`TriMesh::
/// sphere_contacts`): on a bumpy terrain of random heights (convex and concave edges and
/// vertices, flat patches where neighbours are level) the two give the same contacts: the same
/// patches, overlaps to 1e-12 of the radius and normals to 1e-6 (the vertex and edge normals
/// come from a Newton ascent stopped at a gradient of 1e-8 of the size).
#[test]
fn spheres_see_the_sphere_rule() {
    let mut rng = Rng::new(8);
    let n = 6;
    let h = 0.2;
    let heights: Vec<Vec<f64>> = (0..=n)
        .map(|_| {
            (0..=n)
                .map(|_| {
                    // Level runs make flat patches of several triangles.
                    if rng.uniform(0.0, 1.0) < 0.3 {
                        0.0
                    } else {
                        rng.uniform(-1.0, 1.0)
                    }
                })
                .collect()
        })
        .collect();
    let p = |i: usize, j: usize| Vec3::new(i as f64 * h, j as f64 * h, heights[i][j] * h);
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            tris.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
            tris.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
        }
    }
    let mesh = TriMesh::new(tris).unwrap();
    let mut scratch = MeshScratch::default();
    let (mut compared, mut kinds) = (0, [0usize; 3]);
    for k in 0..12000 {
        let r = rng.uniform(0.05, 0.15);
        let sq = Superquadric::ellipsoid(Vec3::new(r, r, r)).unwrap();
        // Aimed at a vertex, an edge or a face of the middle of the terrain, from above.
        let (i, j) = (
            1 + (rng.next_u64() % 4) as usize,
            1 + (rng.next_u64() % 4) as usize,
        );
        let (s1, s2) = (rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0));
        let target = match k % 3 {
            0 => p(i, j),
            1 => p(i, j) + (p(i + 1, j + 1) - p(i, j)) * s1,
            _ => {
                p(i, j)
                    + (p(i + 1, j) - p(i, j)) * s1.max(s2)
                    + (p(i + 1, j + 1) - p(i + 1, j)) * s1.min(s2)
            }
        };
        let dir = loop {
            let d = unit(&mut rng);
            if d.z > 0.2 {
                break d;
            }
        };
        let c = target + dir * r * (1.0 - rng.uniform(0.001, 0.1));
        let mut spheres = Vec::new();
        mesh.sphere_contacts(c, r, &mut scratch, &mut spheres);
        // Only shallow contacts: the sphere rule is a rule of closest points, the mesh_convex
        // one of overlaps; they agree while the overlap is below the local feature size.
        if spheres.is_empty() || spheres.iter().any(|s| s.overlap > 0.1 * r) {
            continue;
        }
        let a = Placed {
            shape: &sq,
            position: c,
            orientation: quat(&mut rng),
        };
        let found = contacts(&mesh, &a);
        assert_eq!(
            found.iter().map(|f| f.patch).collect::<Vec<_>>(),
            spheres.iter().map(|s| s.patch).collect::<Vec<_>>(),
            "{found:?} against {spheres:?}"
        );
        for (f, s) in found.iter().zip(&spheres) {
            assert!(
                (f.distance + s.overlap).abs() <= 1e-12 * r,
                "{f:?} against {s:?}"
            );
            assert!((f.normal - s.normal).norm() <= 1e-6, "{f:?} against {s:?}");
            kinds[f.feature as usize] += 1;
        }
        compared += 1;
    }
    assert!(compared > 600, "{compared} placements compared: {kinds:?}");
    assert!(
        kinds[0] >= 100 && kinds[1] >= 100 && kinds[2] >= 50,
        "faces, edges, vertices: {kinds:?}"
    );
}

/// At the rim of an open square plate (two triangles, no other surface) the plate is a convex
/// set, so the signed distance is the maximum over all directions of gap(u) = min over the
/// plate of u·x − h_A(u). Spheroids and a blocky superquadric leaning over the rim at random
/// orientations: the mesh gives one contact, never below the best of a dense search of gap
/// (40 000 Fibonacci directions refined by a pattern search; every value it sees is an exact
/// gap, so at most the signed distance) and above it by at most 1e-9 of the size (the
/// search's own resolution after refinement).
#[test]
fn the_rim_of_an_open_plate() {
    let mut rng = Rng::new(21);
    let corners = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    let mesh = TriMesh::new(vec![
        [corners[0], corners[1], corners[2]],
        [corners[0], corners[2], corners[3]],
    ])
    .unwrap();
    let smooth = [
        Superquadric::ellipsoid(Vec3::new(0.2, 0.1, 0.1)).unwrap(),
        Superquadric::ellipsoid(Vec3::new(0.25, 0.1, 0.05)).unwrap(),
        Superquadric::new(Vec3::new(0.2, 0.1, 0.08), [4.0, 4.0]).unwrap(),
    ];
    let mut kinds = [0usize; 3];
    let mut tested = 0;
    for k in 0..800 {
        let sq = &smooth[k % smooth.len()];
        // Centres beyond the edge x = 1 or the corner (1, 1), above or beside the plate.
        let c = Vec3::new(
            rng.uniform(0.95, 1.12),
            if k % 4 == 0 {
                rng.uniform(0.95, 1.12)
            } else {
                rng.uniform(0.3, 0.7)
            },
            rng.uniform(-0.05, 0.12),
        );
        let a = Placed {
            shape: sq,
            position: c,
            orientation: quat(&mut rng),
        };
        let gap = |u: Vec3| {
            let lo = corners
                .iter()
                .map(|v| u.dot(*v))
                .fold(f64::INFINITY, f64::min);
            lo - u.dot(a.support(u))
        };
        let best = -minimise_on_sphere(&|u| -gap(u), 40_000);
        let found = contacts(&mesh, &a);
        let size = sq.bounding_radius();
        if best >= 0.0 {
            assert!(found.is_empty(), "apart by {best}: {found:?}");
            continue;
        }
        if best < -0.2 * sq.semi_axes.min_elem() {
            continue;
        }
        assert_eq!(found.len(), 1, "signed distance {best}: {found:?}");
        let f = found[0];
        assert!(
            f.distance >= best - 1e-12 * size && f.distance <= best + 1e-9 * size,
            "{f:?} against the search's {best}"
        );
        kinds[f.feature as usize] += 1;
        tested += 1;
    }
    assert!(tested >= 60, "{tested} overlapping placements");
    assert!(
        kinds[1] >= 10 && kinds[2] >= 3,
        "faces, edges, vertices: {kinds:?}"
    );
}

/// A spheroid lying along a 90° V-groove (two planes at ±45°), turned about the groove's
/// axis: the groove is concave, so it touches both sides, each contact its face's plane
/// contact (the support point against the face normal, closed form for an ellipsoid:
/// n·(c − x₀) − √(nᵀ R A² Rᵀ n)), to 1e-12 of the size.
#[test]
fn a_concave_groove_gives_two_face_contacts() {
    let l = 2.0;
    let a0 = Vec3::new(-l, 0.0, 0.0);
    let a1 = Vec3::new(l, 0.0, 0.0);
    let left = [Vec3::new(-l, -1.0, 1.0), Vec3::new(l, -1.0, 1.0)];
    let right = [Vec3::new(-l, 1.0, 1.0), Vec3::new(l, 1.0, 1.0)];
    let mesh = TriMesh::new(vec![
        [a0, a1, left[1]],
        [a0, left[1], left[0]],
        [a0, right[1], a1],
        [a0, right[0], right[1]],
    ])
    .unwrap();
    let sq = Superquadric::ellipsoid(Vec3::new(0.6, 0.2, 0.3)).unwrap();
    for turn in [0.0, 0.4, 1.1] {
        let q = Quat::from_axis_angle(Vec3::new(1.0, 0.0, 0.0), turn);
        let a = Placed {
            shape: &sq,
            position: Vec3::new(0.1, 0.0, 0.25),
            orientation: q,
        };
        let found = contacts(&mesh, &a);
        assert_eq!(found.len(), 2, "{found:?}");
        for f in &found {
            assert_eq!(f.feature, MeshFeature::Face);
            let n = f.normal;
            let expected = dem_runtime::geometry::contact_sq::ellipsoid_plane_distance(
                sq.semi_axes,
                a.position,
                q,
                Vec3::ZERO,
                n,
            );
            assert!((f.distance - expected).abs() <= 1e-12, "{f:?}: {expected}");
            assert!(
                (n.x).abs() < 1e-15 && (n.y.abs() - n.z).abs() < 1e-12,
                "{n:?}"
            );
        }
    }
}

/// No placement makes the search panic or answer nonsense: random ellipsoids and
/// superquadrics (aspect up to 5, blockiness up to 8) anywhere around and deep inside a bumpy
/// terrain and a closed icosahedron, at any depth, give contacts with a negative distance, a
/// unit normal and a patch of the mesh; a body with a non-finite orientation gives one contact
/// with a NaN distance (the engine's monitor stops the run on it), one with a non-finite
/// centre none (it is near no triangle), never a panic or a hang.
#[test]
fn any_placement_gives_sane_contacts() {
    let mut rng = Rng::new(99);
    let h = 0.2;
    let heights: Vec<Vec<f64>> = (0..=6)
        .map(|_| (0..=6).map(|_| rng.uniform(-0.2, 0.2)).collect())
        .collect();
    let p = |i: usize, j: usize| Vec3::new(i as f64 * h, j as f64 * h, heights[i][j]);
    let mut terrain = Vec::new();
    for i in 0..6 {
        for j in 0..6 {
            terrain.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
            terrain.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
        }
    }
    let ico = ConvexPolyhedron::from_points(&points(&icosahedron_vertices(0.3))).unwrap();
    let ico_tris: Vec<[Vec3; 3]> = (0..ico.triangles().len())
        .map(|t| {
            let [a, b, c] = ico.triangle(t);
            [
                a + Vec3::new(0.6, 0.6, 0.4),
                b + Vec3::new(0.6, 0.6, 0.4),
                c + Vec3::new(0.6, 0.6, 0.4),
            ]
        })
        .collect();
    let meshes = [
        TriMesh::new(terrain).unwrap(),
        TriMesh::new(ico_tris).unwrap(),
    ];
    let mut seen = 0;
    for k in 0..4000 {
        let mesh = &meshes[k % 2];
        let a = rng.uniform(0.02, 0.2);
        let sq = if k % 3 == 0 {
            Superquadric::new(
                Vec3::new(a, a * rng.uniform(0.2, 1.0), a * rng.uniform(0.2, 1.0)),
                [rng.uniform(2.0, 8.0), rng.uniform(2.0, 8.0)],
            )
            .unwrap()
        } else {
            Superquadric::ellipsoid(Vec3::new(
                a,
                a * rng.uniform(0.2, 1.0),
                a * rng.uniform(0.2, 1.0),
            ))
            .unwrap()
        };
        let body = Placed {
            shape: &sq,
            position: Vec3::new(
                rng.uniform(0.0, 1.2),
                rng.uniform(0.0, 1.2),
                rng.uniform(-0.3, 0.7),
            ),
            orientation: quat(&mut rng),
        };
        let found = contacts(mesh, &body);
        for c in &found {
            assert!(c.distance < 0.0, "{c:?}");
            assert!((c.normal.norm() - 1.0).abs() < 1e-9, "{c:?}");
            assert!((c.patch as usize) < mesh.patches, "{c:?}");
            seen += 1;
        }
    }
    assert!(seen > 500, "{seen} contacts");
    // A NaN centre is near no triangle; a NaN orientation near the terrain is a NaN contact.
    let sq = Superquadric::ellipsoid(Vec3::new(0.2, 0.1, 0.1)).unwrap();
    let at = |position: Vec3, orientation: Quat| Placed {
        shape: &sq,
        position,
        orientation,
    };
    assert!(contacts(
        &meshes[0],
        &at(Vec3::new(f64::NAN, 0.5, 0.0), Quat::IDENTITY)
    )
    .is_empty());
    let found = contacts(
        &meshes[0],
        &at(Vec3::new(0.5, 0.5, 0.0), Quat::new(f64::NAN, 0.0, 0.0, 0.0)),
    );
    assert!(found.len() == 1 && found[0].distance.is_nan(), "{found:?}");
}

/// The signed distance of two convex polyhedra (vertices, outward face normals, edges), by
/// the separating-axis theorem: the largest gap over the face normals of both and the cross
/// products of their edges (exact for convex polytopes), with its axis (from `a` to `b`).
fn sat(
    a: (&[Vec3], &[Vec3], &[(Vec3, Vec3)]),
    b: (&[Vec3], &[Vec3], &[(Vec3, Vec3)]),
) -> (f64, Vec3) {
    let gap = |u: Vec3| {
        let lo_b = b.0.iter().map(|v| u.dot(*v)).fold(f64::INFINITY, f64::min);
        let hi_a =
            a.0.iter()
                .map(|v| u.dot(*v))
                .fold(f64::NEG_INFINITY, f64::max);
        lo_b - hi_a
    };
    let mut axes: Vec<Vec3> = a.1.iter().chain(b.1).copied().collect();
    for (p0, p1) in a.2 {
        for (q0, q1) in b.2 {
            let c = (*p1 - *p0).cross(*q1 - *q0);
            if c.norm() > 1e-12 {
                axes.push(c / c.norm());
            }
        }
    }
    let mut best = (f64::NEG_INFINITY, Vec3::ZERO);
    for u in axes {
        for u in [u, -u] {
            let g = gap(u);
            if g > best.0 {
                best = (g, u);
            }
        }
    }
    best
}

/// Polyhedra (cube, icosahedron, a random 14-point hull) at random orientations touching
/// closed convex meshes (cube, icosahedron) from outside at overlaps from 0.2 % to 10 % of
/// their inradius: one contact, with the signed distance and normal of the separating-axis
/// test between the polyhedron and the mesh's own polyhedron (to 1e-12 of the size and
/// 1e-9: both are exact, nothing iterates), at faces, edges and vertices of the mesh. (Run
/// once with 4 000 bodies per mesh: all passed.)
#[test]
fn polyhedra_meet_a_convex_mesh_as_the_separating_axis_test() {
    use dem_runtime::geometry::mesh_convex::{feature_contacts, one_per_surface, PolyBody};
    let mut rng = Rng::new(17);
    let mut bodies = vec![
        points(&cube_vertices(0.3)),
        points(&icosahedron_vertices(0.4)),
    ];
    bodies.push(
        (0..14)
            .map(|_| {
                Vec3::new(
                    rng.uniform(-0.4, 0.4),
                    rng.uniform(-0.25, 0.25),
                    rng.uniform(-0.2, 0.2),
                )
            })
            .collect(),
    );
    let meshes = [
        points(&cube_vertices(0.6)),
        points(&icosahedron_vertices(0.9)),
    ];
    let parts = |p: &Polytope, centre: Vec3, q: Quat| {
        let verts: Vec<Vec3> = p.vertices.iter().map(|v| centre + q.rotate(*v)).collect();
        let normals: Vec<Vec3> = p.faces.iter().map(|f| q.rotate(f.normal)).collect();
        let edges: Vec<(Vec3, Vec3)> = p
            .edges
            .iter()
            .map(|e| (verts[e.a as usize], verts[e.b as usize]))
            .collect();
        (verts, normals, edges)
    };
    let mut seen = [0usize; 3];
    for (mi, mpts) in meshes.iter().enumerate() {
        let hull = ConvexPolyhedron::from_points(mpts).unwrap();
        let tris: Vec<[Vec3; 3]> = (0..hull.triangles().len())
            .map(|t| hull.triangle(t))
            .collect();
        let mesh = TriMesh::new(tris).unwrap();
        let mp = Polytope::from_hull(&hull, Vec3::ZERO, Quat::IDENTITY).unwrap();
        let m = parts(&mp, Vec3::ZERO, Quat::IDENTITY);
        for k in 0..300 {
            let bh = ConvexPolyhedron::from_points(&bodies[k % bodies.len()]).unwrap();
            let bp = Polytope::from_hull(&bh, bh.centroid(), Quat::IDENTITY).unwrap();
            let q = quat(&mut rng);
            let dir = unit(&mut rng);
            let dist = |t: f64| {
                let b = parts(&bp, dir * t, q);
                sat((&b.0, &b.1, &b.2), (&m.0, &m.1, &m.2))
            };
            let target = -bp.inradius * rng.uniform(0.002, 0.1);
            let (mut lo, mut hi) = (0.0, 2.0 + bp.bounding_radius);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if dist(mid).0 < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let t = 0.5 * (lo + hi);
            let (exact, normal) = dist(t);
            let body = PolyBody::new(&bp, dir * t, q);
            let size = bp.bounding_radius;
            let mut all = Vec::new();
            feature_contacts(&mesh, &body, size, &mut all);
            let mut found = Vec::new();
            one_per_surface(&mut all, size, &mut found);
            assert_eq!(
                found.len(),
                1,
                "mesh {mi}, body {k}: {found:?}, SAT {exact} along {normal:?}"
            );
            let c = found[0];
            assert!(
                (c.distance - exact).abs() <= 1e-12 * size,
                "mesh {mi}, body {k}: {c:?} against {exact} along {normal:?}"
            );
            assert!(
                (c.normal + normal).norm() <= 1e-9,
                "mesh {mi}, body {k}: {c:?} against {normal:?}"
            );
            seen[c.feature as usize] += 1;
        }
    }
    assert!(
        seen.iter().all(|&n| n >= 20),
        "faces, edges, vertices: {seen:?}"
    );
}

/// A cube resting flat on an open plate with its centre past the plate's edge: the face
/// contact's point lies over the plate (the mean of the cube's vertices that are both below
/// the plane and over the patch), so that the weight tips the cube about the edge. Before,
/// the point was the mean of all four bottom vertices, under the cube's centre, and a cube
/// hanging mostly over the edge never tipped. Flat on the middle of the plate, the point is
/// still under the centre.
#[test]
fn a_cube_over_the_rim_of_a_plate_is_held_only_over_the_plate() {
    use dem_runtime::geometry::mesh_convex::{feature_contacts, one_per_surface, PolyBody};
    let corners = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    let mesh = TriMesh::new(vec![
        [corners[0], corners[1], corners[2]],
        [corners[0], corners[2], corners[3]],
    ])
    .unwrap();
    let hull = ConvexPolyhedron::from_points(&points(&cube_vertices(0.1))).unwrap();
    let cube = Polytope::from_hull(&hull, hull.centroid(), Quat::IDENTITY).unwrap();
    let half = cube.vertices.iter().fold(0.0f64, |m, v| m.max(v.x.abs()));
    let depth = 1e-3 * half;
    let contact_at = |x: f64| {
        let body = PolyBody::new(&cube, Vec3::new(x, 0.5, half - depth), Quat::IDENTITY);
        let mut all = Vec::new();
        feature_contacts(&mesh, &body, cube.bounding_radius, &mut all);
        let mut found = Vec::new();
        one_per_surface(&mut all, cube.bounding_radius, &mut found);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].feature, MeshFeature::Face);
        assert!((found[0].distance + depth).abs() < 1e-12, "{found:?}");
        found[0].point
    };
    // Centre 0.3 of the half width past the edge x = 1: only the two vertices at
    // x = 1.3 h − h lie over the plate.
    let x = 1.0 + 0.3 * half;
    let p = contact_at(x);
    assert!(p.x <= 1.0 + 1e-12, "{p:?}");
    assert!((p.x - (x - half)).abs() < 1e-12, "{p:?}");
    // Over the middle: under the centre.
    let p = contact_at(0.5);
    assert!(
        (p.x - 0.5).abs() < 1e-12 && (p.y - 0.5).abs() < 1e-12,
        "{p:?}"
    );
}

//! Torque-free rotation of an ellipsoid with the engine's rotation integrator
//! (`integrate::free_rotation`, a symmetric splitting into rotations about the body axes —
//! Dullweber, Leimkuhler & McLachlan 1997) and the ellipsoid's exact principal moments
//! (`geometry::superquadric`).

use dem_runtime::geometry::superquadric::Superquadric;
use dem_runtime::integrate::free_rotation;
use dem_runtime::math::{Quat, Vec3};

fn inertia(a: f64, b: f64, c: f64) -> Vec3 {
    let e = Superquadric::ellipsoid(Vec3::new(a, b, c)).expect("valid ellipsoid");
    let mp = e.mass_properties();
    // The exact moments of a unit-density ellipsoid, m(b² + c²)/5 …, in ascending order.
    let m = 4.0 / 3.0 * std::f64::consts::PI * a * b * c;
    let want = [
        m * (b * b + c * c) / 5.0,
        m * (a * a + c * c) / 5.0,
        m * (a * a + b * b) / 5.0,
    ];
    let mut got = [
        mp.principal_inertia.x,
        mp.principal_inertia.y,
        mp.principal_inertia.z,
    ];
    got.sort_by(f64::total_cmp);
    let mut w = want;
    w.sort_by(f64::total_cmp);
    for k in 0..3 {
        assert!((got[k] - w[k]).abs() <= 1e-12 * w[k], "{got:?} vs {w:?}");
    }
    // Body axes along x, y, z: moments for semi-axes (a, b, c).
    Vec3::new(want[0], want[1], want[2])
}

fn energy(q: Quat, i: Vec3, l: Vec3) -> f64 {
    let lb = q.rotate_inv(l);
    0.5 * (lb.x * lb.x / i.x + lb.y * lb.y / i.y + lb.z * lb.z / i.z)
}

/// A 3:2:1 ellipsoid spinning about a general axis for 10⁴ steps of ω·dt = 0.01: the angular
/// momentum in space is conserved to round-off by construction, the body-frame |L| to 1e-12,
/// and the kinetic energy has a bounded error below 1e-4 relative with no drift (a splitting
/// method's energy error is O(dt²) and oscillates — Hairer, Lubich & Wanner 2006, ch. VII).
#[test]
fn torque_free_ellipsoid_conserves_energy_and_momentum() {
    let i = inertia(3e-3, 2e-3, 1e-3);
    let l = Vec3::new(0.3, 0.5, 0.8) * 1e-9;
    let mut q = Quat::IDENTITY;
    let omega = (l.x / i.x).abs().max((l.z / i.z).abs());
    let dt = 0.01 / omega;
    let e0 = energy(q, i, l);
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        q = free_rotation(q, i, l, dt);
        let e = energy(q, i, l);
        worst = worst.max((e - e0).abs() / e0);
        assert!((q.rotate_inv(l).norm() - l.norm()).abs() <= 1e-12 * l.norm());
    }
    assert!(worst < 1e-4, "energy error {worst}");
    let end = (energy(q, i, l) - e0).abs() / e0;
    assert!(end < 1e-4, "final energy error {end}");
}

/// Spin about the intermediate axis (b) with a 1e-3 perturbation is unstable (the tennis
/// racket theorem): the body-frame angular momentum along b reverses sign — the Dzhanibekov
/// flip — and comes back, periodically, while rotations about the largest and smallest axes
/// stay put.
#[test]
fn intermediate_axis_flips_and_the_others_do_not() {
    let i = inertia(3e-3, 2e-3, 1e-3);
    let run = |axis: usize| -> (bool, f64) {
        let mut lb = [1e-3 * 1e-9; 3];
        lb[axis] = 1e-9;
        let l = Vec3::new(lb[0], lb[1], lb[2]);
        let w = 1e-9 / i.get(axis);
        let dt = 0.01 / w;
        let mut q = Quat::IDENTITY;
        let mut flipped = false;
        let mut min_along: f64 = 1.0;
        for _ in 0..20_000 {
            q = free_rotation(q, i, l, dt);
            let along = q.rotate_inv(l).get(axis) / l.norm();
            flipped |= along < -0.9;
            min_along = min_along.min(along);
        }
        (flipped, min_along)
    };
    let (flip_b, _) = run(1);
    assert!(flip_b, "no flip about the intermediate axis");
    for axis in [0, 2] {
        let (flip, min_along) = run(axis);
        assert!(!flip && min_along > 0.99, "axis {axis} moved: {min_along}");
    }
}

/// A torque-free prolate spheroid (2:1:1, a symmetric top: I₁ < I₂ = I₃ = I⊥) against the
/// closed-form motion (Goldstein, Classical Mechanics, §5.6): its symmetry axis keeps its
/// angle to L and precesses about L at |L|/I⊥, and in the body frame L turns about the
/// symmetry axis at L₁(1/I₁ − 1/I⊥) (the body cone). `free_rotation` takes the exact flow
/// for equal moments, so with a coarse step (ω·dt = 0.05, 4 000 steps, about 30 turns) the
/// phases match to 1e-9 rad and the energy to 1e-13, where a second-order splitting would be
/// off by about (ω dt)² per radian of phase.
#[test]
fn symmetric_top_precesses_at_the_analytic_rates() {
    let i = inertia(2e-3, 1e-3, 1e-3);
    assert_eq!(
        i.y, i.z,
        "the spheroid's transverse moments are not equal bit for bit"
    );
    let l = Vec3::new(0.6, 0.3, -0.5) * 1e-9;
    let q0 = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 0.5) / 2.29128784747792, 0.7);
    let lhat = l / l.norm();
    let lb0 = q0.rotate_inv(l);
    let perp = i.y;
    let omega = l.norm() / i.x;
    let dt = 0.05 / omega;
    let e0 = energy(q0, i, l);
    // The symmetry axis in space, and its part across L.
    let axis = |q: Quat| q.rotate(Vec3::new(1.0, 0.0, 0.0));
    let across = |a: Vec3| a - lhat * a.dot(lhat);
    let (a0, p0) = (axis(q0), across(axis(q0)));
    let wrap = |x: f64| {
        (x + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
    };
    let mut q = q0;
    let steps = 4000;
    for n in 1..=steps {
        q = free_rotation(q, i, l, dt);
        let t = n as f64 * dt;
        let (a, p) = (axis(q), across(axis(q)));
        assert!(
            (a.dot(lhat) - a0.dot(lhat)).abs() < 1e-12,
            "nutation at step {n}"
        );
        // Precession of the symmetry axis about L.
        let turned = p0.cross(p).dot(lhat).atan2(p0.dot(p));
        let want = wrap(l.norm() / perp * t);
        assert!(
            wrap(turned - want).abs() < 1e-9,
            "precession at step {n}: {turned} vs {want}"
        );
        // The body cone: L in the body frame turns about the symmetry axis.
        let lb = q.rotate_inv(l);
        assert!((lb.x - lb0.x).abs() < 1e-12 * l.norm(), "L₁ at step {n}");
        let body = (lb0.y * lb.z - lb0.z * lb.y).atan2(lb0.y * lb.y + lb0.z * lb.z);
        let want = wrap(-lb0.x * (1.0 / i.x - 1.0 / perp) * t);
        assert!(
            wrap(body - want).abs() < 1e-9,
            "body cone at step {n}: {body} vs {want}"
        );
    }
    let e = energy(q, i, l);
    assert!((e - e0).abs() <= 1e-13 * e0, "energy {e0} → {e}");
}

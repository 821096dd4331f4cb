//! The integrator's passes against the particle-by-particle code they replaced (docs/
//! performance.md, "Round 4"): the fused plain-sphere kick and drift (`kick_drift_plain`,
//! eight lanes), the second half kick (`kick_keep`) and the kick, drift and free rotation of
//! anisotropic bodies (`kick_drift`, sixteen lanes), each timed against a plain loop of the scalar
//! formulas on a copy of the same particles, on one thread, best of 200 repetitions of 10
//! passes. Checks that both give the same bits and prints nanoseconds per particle.
//!
//! `cargo run --release --example integrator_bench [-- SPHERES BODIES]` (defaults 20 000 and
//! 5 000)

use dem_runtime::integrate::{
    free_rotation, kick_drift, kick_drift_centred, kick_drift_plain, kick_keep, omega_from_angmom,
    PlainSpheres,
};
use dem_runtime::math::{Quat, Vec3};
use dem_runtime::particles::Particles;
use dem_runtime::rng::Rng;
use std::time::Instant;

const REPEAT: usize = 200;
const PASSES: usize = 10;

/// `n` bodies with random state; spheres (isotropic) or bodies of principal moments
/// `moments`.
fn bodies(n: usize, spheres: bool, moments: Vec3) -> Particles {
    let mut rng = Rng::new(7);
    let mut p = Particles::default();
    for k in 0..n {
        let mut v = |s: f64| Vec3::new(rng.uniform(-s, s), rng.uniform(-s, s), rng.uniform(-s, s));
        p.pos.push(v(0.05));
        p.vel.push(v(0.01));
        p.force.push(v(1e-5));
        p.torque.push(v(1e-10));
        p.angmom.push(v(1e-11));
        p.omega.push(Vec3::ZERO);
        p.quat
            .push(Quat::new(1.0, 0.01 * (k % 13) as f64, 0.2, -0.1).normalized());
        p.mass.push(1e-5);
        p.inertia.push(if spheres {
            Vec3::new(4e-12, 4e-12, 4e-12)
        } else {
            moments
        });
        p.isotropic.push(spheres);
    }
    p
}

/// The best time of `f` over the repetitions, ns per particle and pass.
fn best(n: usize, mut f: impl FnMut()) -> f64 {
    (0..REPEAT)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..PASSES {
                f();
            }
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
        / (PASSES * n) as f64
        * 1e9
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let spheres = args.first().copied().unwrap_or(20_000);
    let aniso = args.get(1).copied().unwrap_or(5_000);
    let (g, h, dt) = (Vec3::new(0.0, 0.0, -9.81), 5e-6, 1e-5);
    let (lo, hi) = (Vec3::new(-1.0, -1.0, -1.0), Vec3::new(1.0, 1.0, 1.0));
    let limit2 = 1e-6;
    let threads = std::env::var("THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| {
        // Plain spheres: the fused drift against the scalar loop.
        let (mut a, mut b) = (bodies(spheres, true, Vec3::ZERO), bodies(spheres, true, Vec3::ZERO));
        let reference = a.pos.clone();
        let (mut sa, mut sb) = (reference.clone(), reference.clone());
        let drift = |p: &mut Particles, pos: &mut Vec<Vec3>, uniform: Option<(f64, Vec3)>| {
            kick_drift_plain(
                p,
                g,
                (h, dt, false),
                PlainSpheres {
                    pos,
                    reference: &reference,
                    limit2,
                    lo,
                    hi,
                    uniform,
                    clear: false,
                },
            )
        };
        let lanes = best(spheres, || {
            drift(&mut a, &mut sa, None);
        });
        // The same spheres declared identical (one mass, one moment of inertia).
        let mut u = bodies(spheres, true, Vec3::ZERO);
        let mut su = reference.clone();
        let (m0, i0) = (u.mass[0], u.inertia[0]);
        let flat = best(spheres, || {
            drift(&mut u, &mut su, Some((m0, i0)));
        });
        let scalar = best(spheres, || {
            let (mut moved, mut out) = (false, false);
            for k in 0..b.len() {
                b.vel[k] += (b.force[k] / b.mass[k] + g) * h;
                b.pos[k] += b.vel[k] * dt;
                b.omega[k] += b.torque[k] * (h / b.inertia[k].x);
                b.quat[k] = Quat::from_small_rotation_vector(b.omega[k] * dt)
                    .compose(b.quat[k])
                    .renormalized();
                let c = b.pos[k] + Vec3::ZERO;
                sb[k] = c;
                moved |= (c - reference[k]).norm2() > limit2;
                let y = b.pos[k];
                out |= (y.x < lo.x)
                    | (y.x > hi.x)
                    | (y.y < lo.y)
                    | (y.y > hi.y)
                    | (y.z < lo.z)
                    | (y.z > hi.z);
            }
            std::hint::black_box((moved, out));
        });
        let same = a.pos == b.pos && a.quat == b.quat && a.vel == b.vel && sa == sb;
        let same_u = u.pos == b.pos
            && u.quat == b.quat
            && u.vel == b.vel
            && u.omega == a.omega
            && u.omega == b.omega
            && su == sb;
        println!(
            "plain-sphere kick and drift, {spheres} spheres: {scalar:.1} ns per particle one by one, {lanes:.1} in lanes, {flat:.1} identical spheres; same results: {same}, {same_u}"
        );
        // The second half kick.
        let (mut vk, mut wk) = (Vec::new(), Vec::new());
        let keep = best(spheres, || kick_keep(&mut a, g, h, &mut vk, &mut wk));
        let (mut vb, mut wb) = (vec![Vec3::ZERO; spheres], vec![Vec3::ZERO; spheres]);
        let scalar = best(spheres, || {
            for k in 0..b.len() {
                vb[k] = b.vel[k] + (b.force[k] / b.mass[k] + g) * h;
                wb[k] = b.omega[k] + b.torque[k] * (h / b.inertia[k].x);
            }
            std::mem::swap(&mut b.vel, &mut vb);
            std::mem::swap(&mut b.omega, &mut wb);
        });
        let same = a.vel == b.vel && a.omega == b.omega;
        println!(
            "second half kick, {spheres} spheres: {scalar:.1} ns per particle in a plain loop, {keep:.1} in kick_keep; same results: {same}"
        );
        // Anisotropic bodies: kick, drift and free rotation; three different moments (the
        // splitting), then symmetric tops (the exact flow).
        for (kind, moments) in [
            ("2:5:4 bodies", Vec3::new(2e-12, 5e-12, 4e-12)),
            ("symmetric tops", Vec3::new(2e-12, 5e-12, 5e-12)),
        ] {
        let (mut a, mut b) = (bodies(aniso, false, moments), bodies(aniso, false, moments));
        let lanes = best(aniso, || kick_drift(&mut a, g, h, dt, false));
        let scalar = best(aniso, || {
            for k in 0..b.len() {
                b.vel[k] += (b.force[k] / b.mass[k] + g) * h;
                b.pos[k] += b.vel[k] * dt;
                b.angmom[k] += b.torque[k] * h;
                b.quat[k] = free_rotation(b.quat[k], b.inertia[k], b.angmom[k], dt);
                b.omega[k] = omega_from_angmom(b.quat[k], b.inertia[k], b.angmom[k]);
            }
        });
        let same = a.pos == b.pos && a.quat == b.quat && a.omega == b.omega;
        // The same bodies declared identical, through the pass of centred bodies (what a
        // bed of one grain shape takes), against the lanes above.
        let mut u = bodies(aniso, false, moments);
        let reference = u.pos.clone();
        let mut su = reference.clone();
        let (m0, i0) = (u.mass[0], u.inertia[0]);
        let identical = best(aniso, || {
            kick_drift_centred(
                &mut u,
                g,
                (h, dt, false),
                PlainSpheres {
                    pos: &mut su,
                    reference: &reference,
                    limit2,
                    lo,
                    hi,
                    uniform: Some((m0, i0)),
                    clear: false,
                },
            );
        });
        let same_u = u.pos == a.pos && u.quat == a.quat && u.omega == a.omega;
        println!(
            "anisotropic kick, drift and free rotation, {aniso} {kind}: {scalar:.1} ns per body one by one, {lanes:.1} in lanes, {identical:.1} identical bodies (with their centres); same results: {same}, {same_u}"
        );
        }
    });
    Ok(())
}

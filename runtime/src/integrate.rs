//! Time integration: velocity Verlet for translation, and for rotation a symplectic splitting
//! of the rigid body's Euler equations in the body frame.
//!
//! Rotation works with the space-frame angular momentum L: the torque half-kicks change L
//! (exactly, L̇ = T in space), and the free rotation in between is the splitting of
//! Dullweber, Leimkuhler & McLachlan (J. Chem. Phys. 107, 1997): with body-frame momentum
//! Lb = Rᵀ L and H = Σ Lb_k²/(2 I_k), the flows of the three terms are exact rotations about
//! the body axes, composed as 1(dt/2) 2(dt/2) 3(dt) 2(dt/2) 1(dt/2). The scheme is
//! time-reversible, keeps |L| and the quaternion's norm (renormalised against round-off), and
//! for isotropic bodies (spheres) reduces to the exact rotation by ω dt (evaluated without
//! sin/cos for the small angle of a step, see [`Quat::from_small_rotation_vector`]). A
//! symmetric top (two equal moments: spheroids, bodies of revolution) takes its exact flow
//! instead ([`symmetric_top`]), two commuting rotations: no time-step error at all.

use rayon::prelude::*;

use crate::math::{Quat, Vec3};
use crate::particles::Particles;

const MIN_LEN: usize = 1024;

/// ω = R I⁻¹ Rᵀ L.
#[inline]
pub fn omega_from_angmom(q: Quat, inertia: Vec3, l: Vec3) -> Vec3 {
    // A body at rest in rotation (a grain falling before its first contact): nothing to
    // turn.
    if l == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let lb = q.rotate_inv(l);
    // Times the reciprocal moments: the lanes of `kick_drift` form them once per body and
    // share them with the free rotation (the divider is their slowest unit).
    q.rotate(Vec3::new(
        lb.x * (1.0 / inertia.x),
        lb.y * (1.0 / inertia.y),
        lb.z * (1.0 / inertia.z),
    ))
}

/// The change of an isotropic body's ω in a half kick of `h` from torque `t` (moment
/// `moment`): ΔL / I with ΔL = T h. *Why:* for an isotropic body L = I ω exactly, so ω itself
/// is integrated and L is not kept (see [`Particles::angular_momentum`]); a sphere's pass then
/// streams 48 bytes less (the momentum's read and write).
#[inline(always)]
pub fn iso_spin(t: Vec3, h: f64, moment: f64) -> Vec3 {
    t * (h / moment)
}

/// L = R I Rᵀ ω.
#[inline]
pub fn angmom_from_omega(q: Quat, inertia: Vec3, w: Vec3) -> Vec3 {
    q.rotate(q.rotate_inv(w).mul_elem(inertia))
}

/// Half kick: v += (F/m + g)·h, L += T·h, ω from L. `h` is half the time step.
pub fn kick(p: &mut Particles, gravity: Vec3, h: f64) {
    p.vel
        .par_iter_mut()
        .zip(p.force.par_iter())
        .zip(p.mass.par_iter())
        .with_min_len(MIN_LEN)
        .for_each(|((v, f), m)| {
            *v += (*f / *m + gravity) * h;
        });
    p.omega
        .par_iter_mut()
        .zip(p.angmom.par_iter_mut())
        .zip(p.torque.par_iter())
        .zip(p.quat.par_iter())
        .zip(p.inertia.par_iter().zip(p.isotropic.par_iter()))
        .with_min_len(MIN_LEN)
        .for_each(|((((w, l), t), q), (inertia, iso))| {
            if *iso {
                *w += iso_spin(*t, h, inertia.x);
            } else {
                *l += *t * h;
                *w = omega_from_angmom(*q, *inertia, *l);
            }
        });
}

/// The half kick of [`kick`], bit for bit, writing the new velocities and angular velocities
/// into `vel_keep` / `omega_keep` and swapping them in: afterwards `vel_keep` and
/// `omega_keep` hold the values from before the kick (at no cost beyond the kick's own).
pub fn kick_keep(
    p: &mut Particles,
    gravity: Vec3,
    h: f64,
    vel_keep: &mut Vec<Vec3>,
    omega_keep: &mut Vec<Vec3>,
) {
    let n = p.len();
    vel_keep.resize(n, Vec3::ZERO);
    omega_keep.resize(n, Vec3::ZERO);
    // Blocks of particles as plain loops (see `kick_drift`).
    let kin = vel_keep
        .par_chunks_mut(MIN_LEN)
        .zip(p.vel.par_chunks(MIN_LEN))
        .zip(p.force.par_chunks(MIN_LEN).zip(p.mass.par_chunks(MIN_LEN)));
    let rot = omega_keep
        .par_chunks_mut(MIN_LEN)
        .zip(p.angmom.par_chunks_mut(MIN_LEN))
        .zip(
            p.torque
                .par_chunks(MIN_LEN)
                .zip(p.omega.par_chunks(MIN_LEN)),
        )
        .zip(p.quat.par_chunks(MIN_LEN))
        .zip(
            p.inertia
                .par_chunks(MIN_LEN)
                .zip(p.isotropic.par_chunks(MIN_LEN)),
        );
    kin.zip(rot).for_each(
        |(((out, v), (f, m)), ((((w, l), (t, w0)), q), (inertia, iso)))| {
            let n = out.len();
            let (v, f, m) = (&v[..n], &f[..n], &m[..n]);
            let (w, l, t, q) = (&mut w[..n], &mut l[..n], &t[..n], &q[..n]);
            let (w0, inertia, iso) = (&w0[..n], &inertia[..n], &iso[..n]);
            // A block of isotropic bodies (spheres) without the branch, so that it vectorises.
            if iso.iter().all(|&i| i) {
                for k in 0..n {
                    out[k] = v[k] + (f[k] / m[k] + gravity) * h;
                    w[k] = w0[k] + iso_spin(t[k], h, inertia[k].x);
                }
                return;
            }
            for k in 0..n {
                out[k] = v[k] + (f[k] / m[k] + gravity) * h;
                if iso[k] {
                    w[k] = w0[k] + iso_spin(t[k], h, inertia[k].x);
                } else {
                    l[k] += t[k] * h;
                    w[k] = omega_from_angmom(q[k], inertia[k], l[k]);
                }
            }
        },
    );
    std::mem::swap(&mut p.vel, vel_keep);
    std::mem::swap(&mut p.omega, omega_keep);
}

/// The free rotation of a rigid body with body-frame principal moments `inertia` and
/// space-frame angular momentum `l` over `dt`, starting from orientation `q`: exact for a
/// symmetric top (two equal moments, see [`symmetric_top`]), else the splitting of the
/// module comment.
#[inline]
pub fn free_rotation(q: Quat, inertia: Vec3, l: Vec3, dt: f64) -> Quat {
    // No momentum, no turn (and the orientation is left as it is, not renormalised).
    if l == Vec3::ZERO {
        return q;
    }
    if let Some(k) = symmetry_axis(inertia) {
        return symmetric_top(q, inertia, l, dt, k);
    }
    let mut q = q;
    let mut lb = q.rotate_inv(l).to_array();
    let inertia = inertia.to_array();
    for (k, tau) in [(0, 0.5), (1, 0.5), (2, 1.0), (1, 0.5), (0, 0.5)] {
        let phi = lb[k] / inertia[k] * tau * dt;
        let (c, s) = half_angle(phi);
        turn(&mut q, &mut lb, k, c, s);
    }
    q.renormalized()
}

/// The body axis of a symmetric top: the one whose moment differs from the two others, which
/// are equal (bit for bit, as the closed-form moments of a body of revolution are); axis 0
/// when all three are equal; `None` for three different moments.
#[inline]
pub fn symmetry_axis(inertia: Vec3) -> Option<usize> {
    if inertia.y == inertia.z {
        Some(0)
    } else if inertia.x == inertia.z {
        Some(1)
    } else if inertia.x == inertia.y {
        Some(2)
    } else {
        None
    }
}

/// The exact free rotation of a symmetric top about body axis `k` (moment I∥ = `inertia[k]`,
/// the other two I⊥): H = |L|²/(2I⊥) + (1/I∥ − 1/I⊥)·L_k²/2, and the two terms' flows
/// commute (|L|² is conserved by any rotation, L_k by the rotation about L), so their
/// composition is the exact motion: the turn about the symmetry axis by
/// L_k (1/I∥ − 1/I⊥) dt, then about the body-frame momentum by |L| dt/I⊥ (Goldstein,
/// Classical Mechanics, §5.6: the body cone and the space cone). Energy and |L| are kept to
/// round-off at any step, and the precession has no time-step error.
#[inline]
pub fn symmetric_top(q: Quat, inertia: Vec3, l: Vec3, dt: f64, k: usize) -> Quat {
    let mut q = q;
    let mut lb = q.rotate_inv(l).to_array();
    let inertia = inertia.to_array();
    let inv_perp = 1.0 / inertia[(k + 1) % 3];
    let phi = lb[k] * (1.0 / inertia[k] - inv_perp) * dt;
    let (c, s) = half_angle(phi);
    turn(&mut q, &mut lb, k, c, s);
    let lbv = Vec3::new(lb[0], lb[1], lb[2]);
    let n = lbv.norm();
    let (c, s) = half_angle(n * inv_perp * dt);
    let axis = if n > 0.0 { lbv * (1.0 / n) } else { Vec3::ZERO };
    q.compose(Quat::new(c, axis.x * s, axis.y * s, axis.z * s))
        .renormalized()
}

/// One flow of [`free_rotation`]: the exact rotation about body axis `k` by φ (cos and sin of
/// φ/2 given), applied to the orientation (q ← q ∘ r) and, turned by −φ about the same axis,
/// to the body-frame momentum.
#[inline(always)]
fn turn(q: &mut Quat, lb: &mut [f64; 3], k: usize, c: f64, s: f64) {
    // A rotation built by storing one element of an array and reading it back whole stalled
    // the store-to-load forwarding.
    let r = match k {
        0 => Quat::new(c, s, 0.0, 0.0),
        1 => Quat::new(c, 0.0, s, 0.0),
        _ => Quat::new(c, 0.0, 0.0, s),
    };
    *q = q.compose(r);
    let (cp, sp) = (c * c - s * s, 2.0 * s * c);
    let (i, j) = ((k + 1) % 3, (k + 2) % 3);
    let (li, lj) = (lb[i], lb[j]);
    lb[i] = cp * li + sp * lj;
    lb[j] = -sp * li + cp * lj;
}

/// (cos φ/2, sin φ/2): Taylor series for |φ| < 0.02 (terms beyond (φ/2)⁹/9! are below 10⁻²¹),
/// else `sin_cos`.
#[inline]
fn half_angle(phi: f64) -> (f64, f64) {
    let x = 0.5 * phi;
    let x2 = x * x;
    if x2 >= 1e-4 {
        let (s, c) = x.sin_cos();
        return (c, s);
    }
    let c =
        1.0 + x2 * (-1.0 / 2.0 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0))));
    let s = x
        * (1.0
            + x2 * (-1.0 / 6.0
                + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362880.0)))));
    (c, s)
}

/// The half kick of [`kick`] followed by the [`drift`], in one pass over the particles, bit
/// for bit the same as the two calls: each particle's kick and drift read only its own
/// fields, so fusing them only reorders independent work. *Why:* the two passes each
/// streamed about 200 bytes per particle through memory; now it is read and written once.
///
/// Groups of `ALANES` anisotropic bodies go through `aniso_lanes` (vectorised), the rest
/// body by body; both give the same bits.
///
/// With `pre`, the closing half kick of the step before (the one [`kick_keep`] does) comes
/// first, from the same forces: v + a h + a h and L + T h + T h as two additions each, so the
/// same bits as the two passes. *Why:* a run defers that half kick to the next step's pass
/// (see `Simulation::settle_kick`) and streams the particles once per step instead of twice.
pub fn kick_drift(p: &mut Particles, gravity: Vec3, h: f64, dt: f64, pre: bool) {
    blocks(p).for_each(|b| {
        kick_drift_block(b, gravity, (h, dt, pre), None);
    });
}

/// [`kick_drift`] for particles that each have one collision sphere at their centre (plain
/// spheres, or exact bodies with their bounding sphere), also writing those centres and
/// telling whether one moved farther than the neighbour list allows and whether one left the
/// box, as [`kick_drift_plain`] does: each block's centres and checks right after its kick
/// and drift, while the block is in cache, with the arithmetic of the separate passes
/// (`Simulation::update_spheres`, `NeighborList::needs_rebuild`, the lost-particle test), so
/// the same bits. *Why:* for ellipsoids those were three more passes over the spheres every
/// step.
pub fn kick_drift_centred(
    p: &mut Particles,
    gravity: Vec3,
    (h, dt, pre): (f64, f64, bool),
    s: PlainSpheres,
) -> (bool, bool) {
    let sph = s
        .pos
        .par_chunks_mut(CENTRED_LEN)
        .zip(s.reference.par_chunks(CENTRED_LEN));
    let (limit2, lo, hi) = (s.limit2, s.lo, s.hi);
    let uniform = s
        .uniform
        .map(|(m, i)| (m, i, symmetry_axis(i).map_or(Top::General, Top::Symmetric)));
    blocks_of(p, CENTRED_LEN)
        .zip(sph)
        .map(|(b, (sp, r))| {
            let x = kick_drift_block(b, gravity, (h, dt, pre), uniform);
            let (mut moved, mut out) = (false, false);
            for ((c, y), r) in sp.iter_mut().zip(x.iter()).zip(r) {
                *c = *y + Vec3::ZERO;
                moved |= (*c - *r).norm2() > limit2;
                out |= outside(*y, lo, hi);
            }
            (moved, out)
        })
        .reduce(|| (false, false), |a, b| (a.0 | b.0, a.1 | b.1))
}

/// Whether `y` lies outside the box [`lo`, `hi`] (the lost-particle test; branch-free, so
/// that the loops that call it vectorise).
#[inline(always)]
pub fn outside(y: Vec3, lo: Vec3, hi: Vec3) -> bool {
    (y.x < lo.x) | (y.x > hi.x) | (y.y < lo.y) | (y.y > hi.y) | (y.z < lo.z) | (y.z > hi.z)
}

/// One block of [`kick_drift`]; returns the block's new positions. `uniform`: every body's
/// mass, principal moments and kind of rotation, when all are the same.
fn kick_drift_block(
    b: Block<'_>,
    gravity: Vec3,
    (h, dt, pre): (f64, f64, bool),
    uniform: Option<(f64, Vec3, Top)>,
) -> &[Vec3] {
    let (((x, v), (f, m)), ((((q, w), l), t), (inertia, iso))) = b;
    let n = x.len();
    let mut k = 0;
    while k < n {
        let end = (k + ALANES).min(n);
        let top = (end - k == ALANES && iso[k..end].iter().all(|&i| !i))
            .then(|| match uniform {
                Some((_, _, top)) => Some(top),
                None => Top::of(&inertia[k..end]),
            })
            .flatten();
        if let Some(top) = top {
            let r = k..end;
            aniso_lanes(
                pre,
                AnisoBlock {
                    x: &mut x[r.clone()],
                    v: &mut v[r.clone()],
                    f: &f[r.clone()],
                    m: &m[r.clone()],
                    q: &mut q[r.clone()],
                    w: &mut w[r.clone()],
                    l: &mut l[r.clone()],
                    t: &t[r.clone()],
                    inertia: &inertia[r],
                    uniform: uniform.map(|(m, i, _)| (m, i)),
                },
                top,
                gravity,
                h,
                dt,
            );
        } else {
            for e in k..end {
                kick_drift_one(
                    (&mut x[e], &mut v[e], f[e], m[e]),
                    (&mut q[e], &mut w[e], &mut l[e], t[e], inertia[e], iso[e]),
                    gravity,
                    (h, dt, pre),
                );
            }
        }
        k = end;
    }
    x
}

/// The kind of free rotation every body of a group of lanes takes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Top {
    /// Three different moments: the splitting.
    General,
    /// Symmetric tops about body axis `k`: the exact flow.
    Symmetric(usize),
}

impl Top {
    /// The kind shared by all of `inertia`, or `None` if they differ (the group then goes body
    /// by body, so that each body takes its own scalar formula).
    fn of(inertia: &[Vec3]) -> Option<Top> {
        let kind = |i: &Vec3| symmetry_axis(*i).map_or(Top::General, Top::Symmetric);
        let first = kind(inertia.first()?);
        inertia.iter().all(|i| kind(i) == first).then_some(first)
    }
}

/// [`ALANES`] anisotropic bodies of a block of [`kick_drift`]: position, velocity, force,
/// mass; orientation, angular velocity, angular momentum, torque, inertia.
struct AnisoBlock<'a> {
    x: &'a mut [Vec3],
    v: &'a mut [Vec3],
    f: &'a [Vec3],
    m: &'a [f64],
    q: &'a mut [Quat],
    w: &'a mut [Vec3],
    l: &'a mut [Vec3],
    t: &'a [Vec3],
    inertia: &'a [Vec3],
    /// Every body's mass and moments, when all are the same (then neither is read per body).
    uniform: Option<(f64, Vec3)>,
}

/// [`kick_drift_one`] for [`ALANES`] anisotropic bodies as one loop over the lanes with no
/// branch (the free rotation's series form), which vectorises (AVX-512 or AVX where the CPU
/// has it). *Why:* the free rotation is a long chain of dependent operations (five turns,
/// each waiting for the last); one body at a time it took about 100 ns, a fifth of an
/// ellipsoid run. A lane whose rotation needs `sin_cos` or a full normalisation redoes it
/// with [`free_rotation`] (what the scalar path does then), so the bits are the same.
fn aniso_lanes(pre: bool, b: AnisoBlock, top: Top, gravity: Vec3, h: f64, dt: f64) {
    // One compiled body per kind of rotation (K = 3: the splitting; 0, 1, 2: the symmetric
    // top about that axis), so that neither carries the other's code.
    if pre {
        aniso_lanes_top::<true>(b, top, gravity, h, dt)
    } else {
        aniso_lanes_top::<false>(b, top, gravity, h, dt)
    }
}

/// [`aniso_lanes`] with the deferred half kick first (`PRE`) or not.
#[inline(always)]
fn aniso_lanes_top<const PRE: bool>(b: AnisoBlock, top: Top, gravity: Vec3, h: f64, dt: f64) {
    match top {
        Top::General => aniso_lanes_k::<3, PRE>(b, gravity, h, dt),
        Top::Symmetric(0) => aniso_lanes_k::<0, PRE>(b, gravity, h, dt),
        Top::Symmetric(1) => aniso_lanes_k::<1, PRE>(b, gravity, h, dt),
        Top::Symmetric(_) => aniso_lanes_k::<2, PRE>(b, gravity, h, dt),
    }
}

/// [`aniso_lanes`] for one kind of rotation `K`, with the instruction set of `lanes::simd`.
#[inline(always)]
fn aniso_lanes_k<const K: usize, const PRE: bool>(b: AnisoBlock, gravity: Vec3, h: f64, dt: f64) {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::lanes::simd() == crate::lanes::Simd::Avx512 {
            // SAFETY: the CPU supports AVX-512F (`simd` checked).
            return unsafe { aniso_lanes_avx512::<K, PRE>(b, gravity, h, dt) };
        }
        if crate::lanes::simd() != crate::lanes::Simd::Baseline {
            // SAFETY: the CPU supports AVX (`simd` checked).
            return unsafe { aniso_lanes_avx::<K, PRE>(b, gravity, h, dt) };
        }
    }
    aniso_lanes_body::<K, PRE>(b, gravity, h, dt)
}

/// [`aniso_lanes_body`] compiled for AVX-512F.
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn aniso_lanes_avx512<const K: usize, const PRE: bool>(
    b: AnisoBlock,
    gravity: Vec3,
    h: f64,
    dt: f64,
) {
    aniso_lanes_body::<K, PRE>(b, gravity, h, dt)
}

/// [`aniso_lanes_body`] compiled for AVX.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn aniso_lanes_avx<const K: usize, const PRE: bool>(
    b: AnisoBlock,
    gravity: Vec3,
    h: f64,
    dt: f64,
) {
    aniso_lanes_body::<K, PRE>(b, gravity, h, dt)
}

/// The portable body of [`aniso_lanes`]: the bodies' fields transposed into lanes
/// ([`lane`]), the same operations as [`kick_drift_one`] in the same order, and back.
#[inline(always)]
fn aniso_lanes_body<const K: usize, const PRE: bool>(
    b: AnisoBlock,
    gravity: Vec3,
    h: f64,
    dt: f64,
) {
    use lane::{Q, V};
    let (x, v, f, m) = (
        &mut b.x[..ALANES],
        &mut b.v[..ALANES],
        &b.f[..ALANES],
        &b.m[..ALANES],
    );
    let (q, w, l) = (&mut b.q[..ALANES], &mut b.w[..ALANES], &mut b.l[..ALANES]);
    let (t, inertia) = (&b.t[..ALANES], &b.inertia[..ALANES]);
    let g = V::splat(gravity);
    let mass = match b.uniform {
        Some((m, _)) => lane::L::splat(m),
        None => lane::L::load(|e| m[e]),
    };
    let acc = V::load(f).div_l(mass).add(g).mul_s(h);
    let th = V::load(t).mul_s(h);
    let (v0, l0) = if PRE {
        (V::load(v).add(acc), V::load(l).add(th))
    } else {
        (V::load(v), V::load(l))
    };
    let vel = v0.add(acc);
    let pos = V::load(x).add(vel.mul_s(dt));
    let mom = l0.add(th);
    let rest = lane::at_rest(mom);
    if rest.0.iter().all(|&r| r) {
        // Every body of the group at rest in rotation (falling grains before their first
        // contact): what `free_rotation` and `omega_from_angmom` give then.
        vel.store(v);
        pos.store(x);
        mom.store(l);
        w.fill(Vec3::ZERO);
        return;
    }
    let inert = match b.uniform {
        Some((_, i)) => V::splat(i),
        None => V::load(inertia),
    };
    // The reciprocal moments, once (the free rotation and ω share them); once for all the
    // lanes when every body has the same (the same division, so the same bits).
    let inv = match b.uniform {
        Some((_, i)) => V::splat(Vec3::new(1.0 / i.x, 1.0 / i.y, 1.0 / i.z)),
        None => {
            let one = lane::L::splat(1.0);
            V {
                x: one.div(inert.x),
                y: one.div(inert.y),
                z: one.div(inert.z),
            }
        }
    };
    let q_old: [Quat; ALANES] = std::array::from_fn(|e| q[e]);
    let (qn, ok) = if K == 3 {
        lane::free_rotation_series(Q::load(q), inert, mom, dt)
    } else {
        lane::symmetric_top_series(Q::load(q), inv, mom, dt, K)
    };
    let wn = lane::omega_from_angmom(qn, inv, mom);
    // A body at rest among turning ones takes the scalar path's shortcut (orientation as it
    // was, no spin) in its lane: a call of the scalar code per such body cost a quarter of
    // the pass while grains were falling.
    let ok = ok.or(rest);
    let qn = rest.select_q(Q::load(q), qn);
    let wn = rest.select_v(V::splat(Vec3::ZERO), wn);
    vel.store(v);
    pos.store(x);
    mom.store(l);
    qn.store(q);
    wn.store(w);
    for e in 0..ALANES {
        if !ok.0[e] {
            q[e] = free_rotation(q_old[e], inertia[e], l[e], dt);
            w[e] = omega_from_angmom(q[e], inertia[e], l[e]);
        }
    }
}

/// The free rotation in [`ALANES`] lanes ([`crate::lanes`]: the same bits as the scalar
/// code, lane by lane).
mod lane {
    use super::ALANES;
    use crate::lanes;
    use crate::math::Vec3;

    pub type L = lanes::L<ALANES>;
    pub type B = lanes::B<ALANES>;
    pub type V = lanes::V<ALANES>;
    pub type Q = lanes::Q<ALANES>;

    /// `half_angle`, its series, and whether that applies (|φ| < 0.02).
    #[inline(always)]
    fn half_angle_series(phi: L) -> (L, L, B) {
        let k = L::splat;
        let x = k(0.5).mul(phi);
        let x2 = x.mul(x);
        let c = k(1.0).add(x2.mul(k(-1.0 / 2.0).add(
            x2.mul(k(1.0 / 24.0).add(x2.mul(k(-1.0 / 720.0).add(x2.mul(k(1.0 / 40320.0)))))),
        )));
        let s = x.mul(k(1.0).add(x2.mul(k(-1.0 / 6.0).add(
            x2.mul(k(1.0 / 120.0).add(x2.mul(k(-1.0 / 5040.0).add(x2.mul(k(1.0 / 362880.0)))))),
        ))));
        (c, s, x2.lt(1e-4))
    }

    /// `turn`: the rotation about body axis `k` applied to `q` and, by −φ, to `lb`.
    #[inline(always)]
    fn turn(q: Q, lb: &mut [L; 3], k: usize, c: L, s: L) -> Q {
        let zero = L::splat(0.0);
        let r = match k {
            0 => Q {
                w: c,
                x: s,
                y: zero,
                z: zero,
            },
            1 => Q {
                w: c,
                x: zero,
                y: s,
                z: zero,
            },
            _ => Q {
                w: c,
                x: zero,
                y: zero,
                z: s,
            },
        };
        let q = q.compose(r);
        let cp = c.mul(c).sub(s.mul(s));
        let sp = L::splat(2.0).mul(s).mul(c);
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        let (li, lj) = (lb[i], lb[j]);
        lb[i] = cp.mul(li).add(sp.mul(lj));
        lb[j] = sp.neg().mul(li).add(cp.mul(lj));
        q
    }

    /// `free_rotation` when every half angle takes the series and the product the one-step
    /// renormalisation, and whether they all did.
    #[inline(always)]
    pub fn free_rotation_series(q: Q, inertia: V, l: V, dt: f64) -> (Q, B) {
        let mut q = q;
        let lb = q.rotate_inv(l);
        let mut lb = [lb.x, lb.y, lb.z];
        let inertia = [inertia.x, inertia.y, inertia.z];
        let mut ok = B::splat(true);
        for (k, tau) in [(0, 0.5), (1, 0.5), (2, 1.0), (1, 0.5), (0, 0.5)] {
            let phi = lb[k].div(inertia[k]).mul(L::splat(tau)).mul(L::splat(dt));
            let (c, s, small) = half_angle_series(phi);
            ok = ok.and(small);
            q = turn(q, &mut lb, k, c, s);
        }
        let (r, unit) = q.renormalized_step();
        (r, ok.and(unit))
    }

    /// `symmetric_top` (from the reciprocal moments `inv`) when both half angles take the
    /// series and the product the one-step renormalisation, and whether they did.
    #[inline(always)]
    pub fn symmetric_top_series(q: Q, inv: V, l: V, dt: f64, k: usize) -> (Q, B) {
        let lb = q.rotate_inv(l);
        let mut lb = [lb.x, lb.y, lb.z];
        let inv = [inv.x, inv.y, inv.z];
        let inv_perp = inv[(k + 1) % 3];
        let phi = lb[k].mul(inv[k].sub(inv_perp)).mul(L::splat(dt));
        let (c, s, small) = half_angle_series(phi);
        let q = turn(q, &mut lb, k, c, s);
        let lbv = V {
            x: lb[0],
            y: lb[1],
            z: lb[2],
        };
        let n = lbv.norm();
        let (c, s, small2) = half_angle_series(n.mul(inv_perp).mul(L::splat(dt)));
        let axis = n
            .gt(L::splat(0.0))
            .select_v(lbv.mul_l(L::splat(1.0).div(n)), V::splat(Vec3::ZERO));
        let q = q.compose(Q {
            w: c,
            x: axis.x.mul(s),
            y: axis.y.mul(s),
            z: axis.z.mul(s),
        });
        let (r, unit) = q.renormalized_step();
        (r, small.and(small2).and(unit))
    }

    /// Whether each lane's momentum is exactly zero (`l == Vec3::ZERO`).
    #[inline(always)]
    pub fn at_rest(l: V) -> B {
        let z = L::splat(0.0);
        let zero = |x: L| x.le(z).and(x.ge(z));
        zero(l.x).and(zero(l.y)).and(zero(l.z))
    }

    /// `omega_from_angmom`, from the reciprocal moments `inv` (without its shortcut for a
    /// body at rest: such a lane goes to the scalar code).
    #[inline(always)]
    pub fn omega_from_angmom(q: Q, inv: V, l: V) -> V {
        let lb = q.rotate_inv(l);
        q.rotate(V {
            x: lb.x.mul(inv.x),
            y: lb.y.mul(inv.y),
            z: lb.z.mul(inv.z),
        })
    }
}

/// One block of [`blocks`]: position, velocity, force, mass; orientation, angular
/// velocity, angular momentum, torque, inertia, isotropy.
type Block<'a> = (
    (
        (&'a mut [Vec3], &'a mut [Vec3]),
        (&'a mut [Vec3], &'a [f64]),
    ),
    (
        (
            ((&'a mut [Quat], &'a mut [Vec3]), &'a mut [Vec3]),
            &'a mut [Vec3],
        ),
        (&'a [Vec3], &'a [bool]),
    ),
);

/// The particles in blocks of [`MIN_LEN`], each a plain loop over equal-length slices for
/// the caller (a zip of ten per-element iterators does not optimise as well). Forces and
/// torques are writable, for [`kick_drift_plain`] to clear them.
fn blocks(p: &mut Particles) -> impl IndexedParallelIterator<Item = Block<'_>> {
    blocks_of(p, MIN_LEN)
}

/// [`blocks`] of `len` particles.
fn blocks_of(p: &mut Particles, len: usize) -> impl IndexedParallelIterator<Item = Block<'_>> {
    let kin = p
        .pos
        .par_chunks_mut(len)
        .zip(p.vel.par_chunks_mut(len))
        .zip(p.force.par_chunks_mut(len).zip(p.mass.par_chunks(len)));
    let rot = p
        .quat
        .par_chunks_mut(len)
        .zip(p.omega.par_chunks_mut(len))
        .zip(p.angmom.par_chunks_mut(len))
        .zip(p.torque.par_chunks_mut(len))
        .zip(p.inertia.par_chunks(len).zip(p.isotropic.par_chunks(len)));
    kin.zip(rot)
}

/// Particles per parallel block of [`kick_drift_centred`]: an anisotropic body costs about
/// 36 ns here, so a block is some 9 µs of work, and 5 000 bodies are twenty blocks (in
/// blocks of [`MIN_LEN`] they were five, three on one thread and two on the other).
const CENTRED_LEN: usize = 256;

/// The collision spheres of plain sphere particles (sphere k is particle k, centred on it),
/// kept up to date by [`kick_drift_plain`], and what it checks on the way.
pub struct PlainSpheres<'a> {
    /// Sphere centres (written: the particle's centre).
    pub pos: &'a mut [Vec3],
    /// Sphere centres of the last neighbour-list build (one per sphere).
    pub reference: &'a [Vec3],
    /// Squared displacement beyond which the neighbour list must be rebuilt, m².
    pub limit2: f64,
    /// Box bounds outside which a particle is lost.
    pub lo: Vec3,
    /// See `lo`.
    pub hi: Vec3,
    /// The mass and principal moments of inertia of every particle, when all are the same (a
    /// scene of identical spheres or bodies): the lanes then read neither per particle (the
    /// same values, so the same bits). *Why:* the pass is bound by memory traffic, and for
    /// spheres the two arrays were 32 of its 380 bytes per particle.
    pub uniform: Option<(f64, Vec3)>,
    /// Whether each particle's force and torque are set to zero once read, for the force
    /// evaluation that follows to add into (`forces::Sums::cleared`). *Why:* clearing them
    /// there was a pass of its own over 48 bytes per particle, on one thread.
    pub clear: bool,
}

/// [`kick_drift`] for plain spheres, also writing the sphere centres and telling whether a
/// sphere moved farther than the neighbour list allows and whether one left the box: one
/// pass instead of four (kick and drift, sphere update, rebuild check, lost-particle check),
/// with the same arithmetic, so the same bits. `s.pos` and `s.reference` have one entry per
/// particle.
///
/// `pre` as for [`kick_drift`]: the deferred half kick of the step before comes first.
pub fn kick_drift_plain(
    p: &mut Particles,
    gravity: Vec3,
    (h, dt, pre): (f64, f64, bool),
    s: PlainSpheres,
) -> (bool, bool) {
    let c = PlainConsts {
        gravity,
        h,
        dt,
        limit2: s.limit2,
        lo: s.lo,
        hi: s.hi,
        uniform: s
            .uniform
            .filter(|(_, i)| i.x == i.y && i.x == i.z)
            .map(|(m, i)| (m, i.x)),
        gpat: std::array::from_fn(|e| gravity.to_array()[e % 3]),
        lopat: std::array::from_fn(|e| s.lo.to_array()[e % 3]),
        hipat: std::array::from_fn(|e| s.hi.to_array()[e % 3]),
    };
    let sph = s
        .pos
        .par_chunks_mut(MIN_LEN)
        .zip(s.reference.par_chunks(MIN_LEN));
    let clear = s.clear;
    blocks(p)
        .zip(sph)
        .map(
            |((((x, v), (f, m)), ((((q, w), l), t), (inertia, iso))), (sp, r))| {
                let found = plain_block(
                    pre,
                    PlainBlock {
                        x,
                        v,
                        f: &mut *f,
                        m,
                        q,
                        w,
                        l,
                        t: &mut *t,
                        inertia,
                        iso,
                        sp,
                        r,
                    },
                    &c,
                );
                if clear {
                    // The block's forces and torques were read just above (in cache).
                    f.fill(Vec3::ZERO);
                    t.fill(Vec3::ZERO);
                }
                found
            },
        )
        .reduce(|| (false, false), |a, b| (a.0 | b.0, a.1 | b.1))
}

/// Particles per group of the vectorised loops: eight lanes fill an AVX-512 register and
/// two AVX ones.
const LANES: usize = 8;

/// Lanes of the anisotropic bodies' pass: two AVX-512 vectors, so that the free rotation's
/// long chain of dependent operations (five turns, each waiting for the last) runs as two
/// independent chains that the CPU overlaps. Kick, drift and free rotation of 5 000 bodies
/// (`examples/integrator_bench`): 58.6 ns per body with 8 lanes, 36.3 with 16, 35.5 with 32.
const ALANES: usize = 16;

/// The constants of [`kick_drift_plain`].
struct PlainConsts {
    gravity: Vec3,
    h: f64,
    dt: f64,
    limit2: f64,
    lo: Vec3,
    hi: Vec3,
    uniform: Option<(f64, f64)>,
    /// `gravity`, `lo` and `hi` repeated for [`LANES`] particles' components in memory order.
    gpat: [f64; 3 * LANES],
    /// See `gpat`.
    lopat: [f64; 3 * LANES],
    /// See `gpat`.
    hipat: [f64; 3 * LANES],
}

/// One block of [`kick_drift_plain`]: the particle fields of [`Block`] and the spheres'
/// centres and reference centres, all of one length.
struct PlainBlock<'a> {
    x: &'a mut [Vec3],
    v: &'a mut [Vec3],
    f: &'a mut [Vec3],
    m: &'a [f64],
    q: &'a mut [Quat],
    w: &'a mut [Vec3],
    l: &'a mut [Vec3],
    t: &'a mut [Vec3],
    inertia: &'a [Vec3],
    iso: &'a [bool],
    sp: &'a mut [Vec3],
    r: &'a [Vec3],
}

/// A block of [`kick_drift_plain`]: (a sphere moved too far, a particle left the box).
/// Groups of [`LANES`] spheres go through [`plain_flat`] (AVX-512 or AVX where the CPU has
/// it), the rest and non-isotropic bodies particle by particle; both give the same bits.
fn plain_block(pre: bool, b: PlainBlock, c: &PlainConsts) -> (bool, bool) {
    if pre {
        plain_block_simd::<true>(b, c)
    } else {
        plain_block_simd::<false>(b, c)
    }
}

/// [`plain_block`] with the deferred half kick first (`PRE`) or not, with the instruction
/// set of `lanes::simd`.
#[inline(always)]
fn plain_block_simd<const PRE: bool>(b: PlainBlock, c: &PlainConsts) -> (bool, bool) {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::lanes::simd() == crate::lanes::Simd::Avx512 {
            // SAFETY: the CPU supports AVX-512F (`simd` checked).
            return unsafe { plain_block_avx512::<PRE>(b, c) };
        }
        if crate::lanes::simd() != crate::lanes::Simd::Baseline {
            // SAFETY: the CPU supports AVX (`simd` checked).
            return unsafe { plain_block_avx::<PRE>(b, c) };
        }
    }
    plain_block_body::<PRE>(b, c)
}

/// [`plain_block_body`] compiled for AVX-512F.
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn plain_block_avx512<const PRE: bool>(b: PlainBlock, c: &PlainConsts) -> (bool, bool) {
    plain_block_body::<PRE>(b, c)
}

/// [`plain_block_body`] compiled for AVX.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn plain_block_avx<const PRE: bool>(b: PlainBlock, c: &PlainConsts) -> (bool, bool) {
    plain_block_body::<PRE>(b, c)
}

/// The portable body of [`plain_block`].
#[inline(always)]
fn plain_block_body<const PRE: bool>(mut b: PlainBlock, c: &PlainConsts) -> (bool, bool) {
    let n = b.x.len();
    let (mut moved, mut out) = (false, false);
    let mut k = 0;
    while k < n {
        let lanes = k + LANES <= n && b.iso[k..k + LANES].iter().all(|&i| i);
        let (mv, ot) = if lanes {
            plain_flat::<PRE>(&mut b, k, c)
        } else {
            let end = (k + LANES).min(n);
            let (mut mv, mut ot) = (false, false);
            for e in k..end {
                let (a, o) = plain_one(&mut b, e, c, PRE);
                mv |= a;
                ot |= o;
            }
            (mv, ot)
        };
        moved |= mv;
        out |= ot;
        k += LANES;
    }
    // The orientations of the groups, from the ω just written (in a pass of their own: fewer
    // values live at once than in one loop with the translation).
    let mut k = 0;
    while k + LANES <= n {
        if b.iso[k..k + LANES].iter().all(|&i| i) {
            // SAFETY: `Vec3` is `repr(C)`; k + LANES ≤ n.
            let w = unsafe { &*(b.w.as_ptr().add(k) as *const [f64; 3 * LANES]) };
            turn_flat(w, &mut b.q[k..k + LANES], c.dt);
        }
        k += LANES;
    }
    (moved, out)
}

/// Particle `k` of a block: [`kick_drift_one`], then the sphere update and the checks as
/// `Simulation::update_spheres`, `NeighborList::needs_rebuild` and the lost-particle test do
/// them.
#[inline(always)]
fn plain_one(b: &mut PlainBlock, k: usize, c: &PlainConsts, pre: bool) -> (bool, bool) {
    kick_drift_one(
        (&mut b.x[k], &mut b.v[k], b.f[k], b.m[k]),
        (
            &mut b.q[k],
            &mut b.w[k],
            &mut b.l[k],
            b.t[k],
            b.inertia[k],
            b.iso[k],
        ),
        c.gravity,
        (c.h, c.dt, pre),
    );
    let s = b.x[k] + Vec3::ZERO;
    b.sp[k] = s;
    let moved = (s - b.r[k]).norm2() > c.limit2;
    (moved, outside(b.x[k], c.lo, c.hi))
}

/// [`plain_one`] for the [`LANES`] isotropic particles from `k`: the translation, ω
/// ([`iso_spin`]), the sphere centres and the checks as one loop over the particles'
/// components as they lie in memory (x, y, z, x, …: the same operation on each, so it
/// vectorises with no regrouping by component); the block's orientations follow in a pass
/// of their own ([`turn_flat`]). The same operations in the same order as [`plain_one`], so
/// the same bits. *Why:* the lanes form before (components gathered into x, y and z lanes,
/// then scattered back) spent most of its time on those moves: 26.5 against 15.0 ns per
/// particle here, 12.5 for identical spheres (`examples/integrator_bench`, 20 000 spheres;
/// the orientation inside this loop instead of its own pass: 16.5 and 12.8).
#[inline(always)]
fn plain_flat<const PRE: bool>(b: &mut PlainBlock, k: usize, c: &PlainConsts) -> (bool, bool) {
    const F: usize = 3 * LANES;
    // Each particle's mass and moment, repeated for its three components.
    let (m, ix): ([f64; F], [f64; F]) = match c.uniform {
        Some((m, i)) => ([m; F], [i; F]),
        None => (
            std::array::from_fn(|e| b.m[k + e / 3]),
            std::array::from_fn(|e| b.inertia[k + e / 3].x),
        ),
    };
    // SAFETY: `Vec3` is `repr(C)` (three f64); k + LANES ≤ the block's length.
    let fl = |s: &[Vec3]| -> [f64; F] { unsafe { *(s.as_ptr().add(k) as *const [f64; F]) } };
    let (f, t, r) = (fl(b.f), fl(b.t), fl(b.r));
    let (mut v, mut x, mut w) = (fl(b.v), fl(b.x), fl(b.w));
    let (h, dt) = (c.h, c.dt);
    let [mut sp, mut d2] = [[0.0; F]; 2];
    let mut out = false;
    for e in 0..F {
        let a = (f[e] / m[e] + c.gpat[e]) * h;
        let spin = t[e] * (h / ix[e]);
        if PRE {
            v[e] += a;
            w[e] += spin;
        }
        v[e] += a;
        x[e] += v[e] * dt;
        w[e] += spin;
        sp[e] = x[e] + 0.0;
        let d = sp[e] - r[e];
        d2[e] = d * d;
        out |= (x[e] < c.lopat[e]) | (x[e] > c.hipat[e]);
    }
    let mut moved = false;
    for e in 0..LANES {
        moved |= d2[3 * e] + d2[3 * e + 1] + d2[3 * e + 2] > c.limit2;
    }
    // SAFETY: as for `fl`, each slice a distinct field of the block.
    let st =
        |s: &mut [Vec3], a: &[f64; F]| unsafe { *(s.as_mut_ptr().add(k) as *mut [f64; F]) = *a };
    st(b.v, &v);
    st(b.x, &x);
    st(b.w, &w);
    st(b.sp, &sp);
    (moved, out)
}

/// The orientation update of [`LANES`] spheres, `w` their angular velocities' components in
/// memory order: `Quat::from_small_rotation_vector(ω dt).compose(q).renormalized()`, the
/// series and one-step branches for every sphere (the series across spheres, the product and
/// the norm on each sphere's four components side by side, as they lie in memory), then the
/// exact scalar code for a sphere outside them. The same operations in the same order as the
/// scalar code, so the same bits.
#[inline(always)]
fn turn_flat(w: &[f64; 3 * LANES], q: &mut [Quat], dt: f64) {
    // The rotation vector ω dt and its squared length.
    let a: [f64; 3 * LANES] = std::array::from_fn(|e| w[e] * dt);
    let t2: [f64; LANES] = std::array::from_fn(|p| {
        a[3 * p] * a[3 * p] + a[3 * p + 1] * a[3 * p + 1] + a[3 * p + 2] * a[3 * p + 2]
    });
    // `Quat::from_small_rotation_vector`, its series branch.
    let (mut cw, mut sc) = ([0.0; LANES], [0.0; LANES]);
    for p in 0..LANES {
        let x2 = 0.25 * t2[p];
        cw[p] = 1.0
            + x2 * (-1.0 / 2.0 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0))));
        sc[p] = 0.5 * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0))));
    }
    let mut scalar = [false; LANES];
    let q = &mut q[..LANES];
    let old: [Quat; LANES] = std::array::from_fn(|p| q[p]);
    for p in 0..LANES {
        let o = old[p];
        let o = [o.w, o.x, o.y, o.z];
        let (c, x, y, z) = (
            cw[p],
            a[3 * p] * sc[p],
            a[3 * p + 1] * sc[p],
            a[3 * p + 2] * sc[p],
        );
        // `compose`: each component is c·q plus three terms of the other components, with
        // signs (a − b is a + (−b), exactly).
        let px = [-o[1], o[0], -o[3], o[2]];
        let py = [-o[2], o[3], o[0], -o[1]];
        let pz = [-o[3], -o[2], o[1], o[0]];
        let n: [f64; 4] = std::array::from_fn(|i| c * o[i] + x * px[i] + y * py[i] + z * pz[i]);
        // `renormalized`, its one-step branch.
        let n2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2] + n[3] * n[3];
        let err = n2 - 1.0;
        scalar[p] = (t2[p] >= 4e-4) | err.is_nan() | (err.abs() >= 1e-8);
        let r = 1.0 - 0.5 * err;
        q[p] = Quat::new(n[0] * r, n[1] * r, n[2] * r, n[3] * r);
    }
    if scalar.iter().any(|&s| s) {
        for p in 0..LANES {
            if scalar[p] {
                q[p] = Quat::from_small_rotation_vector(
                    Vec3::new(w[3 * p], w[3 * p + 1], w[3 * p + 2]) * dt,
                )
                .compose(old[p])
                .renormalized();
            }
        }
    }
}

/// One particle's half kick and drift (see [`kick_drift`]).
#[inline(always)]
fn kick_drift_one(
    (x, v, f, m): (&mut Vec3, &mut Vec3, Vec3, f64),
    (q, w, l, t, inertia, iso): (&mut Quat, &mut Vec3, &mut Vec3, Vec3, Vec3, bool),
    gravity: Vec3,
    (h, dt, pre): (f64, f64, bool),
) {
    let acc = (f / m + gravity) * h;
    if iso {
        let spin = iso_spin(t, h, inertia.x);
        if pre {
            // The deferred half kick of the step before (`kick_keep`'s arithmetic).
            *v += acc;
            *w += spin;
        }
        *v += acc;
        *x += *v * dt;
        *w += spin;
        // No sin/cos, square root or division for the small rotation of a step.
        *q = Quat::from_small_rotation_vector(*w * dt)
            .compose(*q)
            .renormalized();
    } else {
        if pre {
            *v += acc;
            *l += t * h;
        }
        *v += acc;
        *x += *v * dt;
        *l += t * h;
        // The kick's ω = R I⁻¹ Rᵀ L would be overwritten unread: the free rotation works
        // from L.
        *q = free_rotation(*q, inertia, *l, dt);
        *w = omega_from_angmom(*q, inertia, *l);
    }
}

/// Drift: x += v dt; orientation advanced by the free rotation with the half-step momentum.
pub fn drift(p: &mut Particles, dt: f64) {
    p.pos
        .par_iter_mut()
        .zip(p.vel.par_iter())
        .with_min_len(MIN_LEN)
        .for_each(|(x, v)| *x += *v * dt);
    p.quat
        .par_iter_mut()
        .zip(p.omega.par_iter_mut())
        .zip(p.angmom.par_iter())
        .zip(p.inertia.par_iter().zip(p.isotropic.par_iter()))
        .with_min_len(MIN_LEN)
        .for_each(|(((q, w), l), (inertia, iso))| {
            if *iso {
                *q = Quat::from_small_rotation_vector(*w * dt)
                    .compose(*q)
                    .renormalized();
            } else {
                *q = free_rotation(*q, *inertia, *l, dt);
                *w = omega_from_angmom(*q, *inertia, *l);
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// The bits of `v`, for comparisons that must be exact.
    fn bits(v: &[Vec3]) -> Vec<u64> {
        v.iter()
            .flat_map(|x| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()])
            .collect()
    }

    /// `PlainSpheres::clear` zeroes every force and torque after the drift has read them,
    /// and changes nothing else: the same bits as without it.
    #[test]
    fn plain_drift_clears_forces_once_read() {
        let (g, h, dt) = (Vec3::new(0.0, 0.0, -9.81), 5e-6, 1e-5);
        for n in [1030, 9] {
            let mut a = scene(n, 90 + n as u64);
            a.isotropic.iter_mut().for_each(|i| *i = true);
            a.inertia
                .iter_mut()
                .for_each(|i| *i = Vec3::new(4e-12, 4e-12, 4e-12));
            assert!(a.force.iter().any(|f| *f != Vec3::ZERO));
            let mut b = a.clone();
            let reference = a.pos.clone();
            let (mut sa, mut sb) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
            let run = |p: &mut Particles, sp: &mut [Vec3], clear: bool| {
                let spheres = PlainSpheres {
                    pos: sp,
                    reference: &reference,
                    limit2: 1e-6,
                    lo: Vec3::new(-1.0, -1.0, -1.0),
                    hi: Vec3::new(1.0, 1.0, 1.0),
                    uniform: None,
                    clear,
                };
                kick_drift_plain(p, g, (h, dt, true), spheres)
            };
            assert_eq!(run(&mut a, &mut sa, true), run(&mut b, &mut sb, false));
            assert!(a.force.iter().chain(&a.torque).all(|f| *f == Vec3::ZERO));
            assert_eq!(bits(&a.pos), bits(&b.pos), "n = {n}");
            assert_eq!(bits(&a.vel), bits(&b.vel), "n = {n}");
            assert_eq!(bits(&a.angmom), bits(&b.angmom), "n = {n}");
            assert_eq!(bits(&a.omega), bits(&b.omega), "n = {n}");
            assert_eq!(qbits(&a.quat), qbits(&b.quat), "n = {n}");
            assert_eq!(bits(&sa), bits(&sb), "n = {n}");
        }
    }

    /// The bits of the orientations `v`.
    fn qbits(v: &[Quat]) -> Vec<u64> {
        v.iter()
            .flat_map(|q| [q.w.to_bits(), q.x.to_bits(), q.y.to_bits(), q.z.to_bits()])
            .collect()
    }

    /// `n` spheres (every 13th a non-isotropic body, every 29th spinning fast enough for the
    /// sin/cos branch of the small rotation), with random state.
    fn scene(n: usize, seed: u64) -> Particles {
        let mut rng = Rng::new(seed);
        let mut p = Particles::default();
        let mut v = |s: f64| Vec3::new(rng.uniform(-s, s), rng.uniform(-s, s), rng.uniform(-s, s));
        for k in 0..n {
            let iso = k % 13 != 5;
            let inertia = if iso {
                Vec3::new(4e-12, 4e-12, 4e-12)
            } else {
                Vec3::new(3e-12, 4e-12, 5e-12)
            };
            let spin = if k % 29 == 3 { 1e-6 } else { 1e-12 };
            let q = Quat::new(1.0, 0.1 * k as f64 % 0.7, 0.2, -0.3).normalized();
            p.pos.push(v(0.05));
            p.vel.push(v(0.01));
            p.force.push(v(1e-5));
            p.torque.push(v(1e-10));
            p.angmom.push(v(spin));
            p.omega.push(Vec3::ZERO);
            p.quat.push(q);
            p.mass.push(1e-5 * (1.0 + 0.01 * (k % 7) as f64));
            p.inertia.push(inertia);
            p.isotropic.push(iso);
        }
        p
    }

    /// What the separate passes give after a drift to `pos`: the sphere centres (as
    /// `Simulation::update_spheres` writes them), whether one moved farther than `limit2`
    /// (squared) from `reference` (`NeighborList::needs_rebuild`) and whether one left the
    /// box (the lost-particle test), each written out here.
    fn separate_checks(
        pos: &[Vec3],
        reference: &[Vec3],
        limit2: f64,
        (lo, hi): (Vec3, Vec3),
    ) -> (Vec<Vec3>, bool, bool) {
        let centres: Vec<Vec3> = pos.iter().map(|x| *x + Vec3::ZERO).collect();
        let moved = centres
            .iter()
            .zip(reference)
            .any(|(c, r)| (*c - *r).norm2() > limit2);
        let out = pos.iter().any(|y| {
            (y.x < lo.x) | (y.x > hi.x) | (y.y < lo.y) | (y.y > hi.y) | (y.z < lo.z) | (y.z > hi.z)
        });
        (centres, moved, out)
    }

    /// The fused plain-sphere drift (groups of lanes, vectorised) gives the bits of the
    /// particle-by-particle kick and drift and the separate sphere update and checks, for
    /// every remainder length and with bodies in a group that need the scalar path.
    #[test]
    fn lanes_match_the_particle_by_particle_drift() {
        let (g, h, dt) = (Vec3::new(0.0, 0.0, -9.81), 5e-6, 1e-5);
        for (n, uniform) in [0, 1, 7, 8, 9, 31, 64, 1030, 2500]
            .into_iter()
            .flat_map(|n| [(n, false), (n, true)])
        {
            let mut a = scene(n, 11 + n as u64);
            if uniform {
                // Identical spheres: the lanes take mass and moment as constants.
                a.mass.fill(1e-5);
                a.inertia.fill(Vec3::new(4e-12, 4e-12, 4e-12));
                a.isotropic.fill(true);
            }
            let mut b = a.clone();
            let reference: Vec<Vec3> = a
                .pos
                .iter()
                .enumerate()
                .map(|(k, x)| *x + Vec3::new(0.0, 0.0, if k % 17 == 0 { 2e-3 } else { 0.0 }))
                .collect();
            let (lo, hi) = (Vec3::new(-0.02, -1.0, -1.0), Vec3::new(1.0, 1.0, 1.0));
            let limit2 = 1e-6;
            let mut sp = vec![Vec3::ZERO; n];
            let (moved, out) = kick_drift_plain(
                &mut a,
                g,
                (h, dt, false),
                PlainSpheres {
                    pos: &mut sp,
                    reference: &reference,
                    limit2,
                    lo,
                    hi,
                    uniform: uniform.then_some((1e-5, Vec3::new(4e-12, 4e-12, 4e-12))),
                    clear: false,
                },
            );
            kick_drift(&mut b, g, h, dt, false);
            assert_eq!(bits(&a.pos), bits(&b.pos), "n = {n}");
            assert_eq!(bits(&a.vel), bits(&b.vel), "n = {n}");
            assert_eq!(bits(&a.omega), bits(&b.omega), "n = {n}");
            assert_eq!(bits(&a.angmom), bits(&b.angmom), "n = {n}");
            assert_eq!(qbits(&a.quat), qbits(&b.quat), "n = {n}");
            let (centres, want_moved, want_out) =
                separate_checks(&b.pos, &reference, limit2, (lo, hi));
            assert_eq!(bits(&sp), bits(&centres), "n = {n}");
            assert_eq!((moved, out), (want_moved, want_out), "n = {n}");
            if n >= 31 {
                assert!(moved && out, "n = {n}: the checks are exercised");
            }
        }
    }

    /// The second half kick that keeps the old velocities gives the bits of [`kick`], with
    /// blocks of spheres only (the branch-free loop) and blocks with other bodies.
    #[test]
    fn kick_keep_matches_kick() {
        let (g, h) = (Vec3::new(0.0, 0.0, -9.81), 5e-6);
        for (n, spheres_only) in [(3000, true), (3000, false), (17, false)] {
            let mut a = scene(n, 3 + n as u64);
            if spheres_only {
                a.isotropic.iter_mut().for_each(|i| *i = true);
                a.inertia
                    .iter_mut()
                    .for_each(|i| *i = Vec3::new(4e-12, 4e-12, 4e-12));
            }
            let mut b = a.clone();
            let (v0, w0) = (a.vel.clone(), a.omega.clone());
            let (mut vk, mut wk) = (Vec::new(), Vec::new());
            kick_keep(&mut a, g, h, &mut vk, &mut wk);
            kick(&mut b, g, h);
            assert!(a.vel == b.vel && a.omega == b.omega && a.angmom == b.angmom);
            assert!(vk == v0 && wk == w0, "the old velocities are kept");
            assert_eq!(bits(&a.vel), bits(&b.vel));
            assert_eq!(bits(&a.omega), bits(&b.omega));
        }
    }

    /// The fused kick and drift (anisotropic bodies in groups of lanes, vectorised) gives the
    /// bits of [`kick_drift_one`] body by body: all-anisotropic groups of three different
    /// moments and of symmetric tops (about body axes 0 and 2), groups that mix them, groups
    /// with isotropic bodies, remainders, and lanes that need `sin_cos` (fast spin) or a full
    /// normalisation.
    #[test]
    fn aniso_lanes_match_kick_drift_one() {
        let (g, h, dt) = (Vec3::new(0.0, 0.0, -9.81), 5e-6, 1e-5);
        for (n, all_aniso) in [(16, true), (1029, true), (2500, false), (21, true)] {
            let mut a = scene(n, 40 + n as u64);
            if all_aniso {
                a.isotropic.iter_mut().for_each(|i| *i = false);
                for (k, i) in a.inertia.iter_mut().enumerate() {
                    *i = match k {
                        0..400 => Vec3::new(2e-12, 5e-12 + 1e-13 * (1 + k % 5) as f64, 5e-12),
                        400..800 => Vec3::new(2e-12, 5e-12, 5e-12),
                        800..900 => Vec3::new(3e-12, 3e-12, 5e-12),
                        _ if k % 2 == 0 => Vec3::new(2e-12, 4e-12, 5e-12),
                        _ => Vec3::new(2e-12, 5e-12, 5e-12),
                    };
                }
            }
            // A quaternion off unit norm (the full normalisation).
            if n > 20 {
                a.quat[19] = Quat::new(1.001, 0.0, 0.0, 0.0);
            }
            // Bodies at rest in rotation (no momentum and no torque): a whole group of
            // lanes (bodies 32..48, one quaternion off unit norm, which stays as it is) and
            // single ones among turning bodies.
            if n > 1000 {
                for k in (32..48).chain([5, 70, 71, 900]) {
                    a.angmom[k] = Vec3::ZERO;
                    a.torque[k] = Vec3::ZERO;
                }
                a.quat[40] = Quat::new(0.0, 0.999, 0.0, 0.0);
            }
            let mut b = a.clone();
            kick_drift(&mut a, g, h, dt, false);
            for k in 0..n {
                kick_drift_one(
                    (&mut b.pos[k], &mut b.vel[k], b.force[k], b.mass[k]),
                    (
                        &mut b.quat[k],
                        &mut b.omega[k],
                        &mut b.angmom[k],
                        b.torque[k],
                        b.inertia[k],
                        b.isotropic[k],
                    ),
                    g,
                    (h, dt, false),
                );
            }
            assert_eq!(bits(&a.pos), bits(&b.pos), "n = {n}");
            assert_eq!(bits(&a.vel), bits(&b.vel), "n = {n}");
            assert_eq!(bits(&a.angmom), bits(&b.angmom), "n = {n}");
            assert_eq!(bits(&a.omega), bits(&b.omega), "n = {n}");
            assert_eq!(qbits(&a.quat), qbits(&b.quat), "n = {n}");
            if n > 1000 && all_aniso {
                assert_eq!(a.quat[40], Quat::new(0.0, 0.999, 0.0, 0.0));
                assert!([5, 32, 47, 71].iter().all(|&k| a.omega[k] == Vec3::ZERO));
            }
        }
    }

    /// The deferred half kick: [`kick_drift`] and [`kick_drift_plain`] with `pre` give the
    /// bits of [`kick_keep`] followed by the pass without it, for spheres (the plain lanes
    /// and remainders), anisotropic bodies (their lanes) and mixed blocks (body by body).
    #[test]
    fn deferred_half_kick_matches_kick_keep_then_drift() {
        let (g, h, dt) = (Vec3::new(0.0, 0.0, -9.81), 5e-6, 1e-5);
        let same = |a: &Particles, b: &Particles, what: &str| {
            assert_eq!(bits(&a.pos), bits(&b.pos), "{what}: positions");
            assert_eq!(bits(&a.vel), bits(&b.vel), "{what}: velocities");
            assert_eq!(bits(&a.angmom), bits(&b.angmom), "{what}: angular momenta");
            assert_eq!(bits(&a.omega), bits(&b.omega), "{what}: angular velocities");
            assert_eq!(qbits(&a.quat), qbits(&b.quat), "{what}: orientations");
        };
        for (n, kind) in [(1030, 0), (1029, 1), (2500, 2), (9, 0)] {
            let mut a = scene(n, 70 + n as u64);
            match kind {
                0 => {
                    a.isotropic.iter_mut().for_each(|i| *i = true);
                    a.inertia
                        .iter_mut()
                        .for_each(|i| *i = Vec3::new(4e-12, 4e-12, 4e-12));
                }
                1 => {
                    a.isotropic.iter_mut().for_each(|i| *i = false);
                    a.inertia
                        .iter_mut()
                        .for_each(|i| *i = Vec3::new(2e-12, 5e-12, 4e-12));
                }
                _ => {}
            }
            let mut b = a.clone();
            let (mut vk, mut wk) = (Vec::new(), Vec::new());
            kick_keep(&mut b, g, h, &mut vk, &mut wk);
            let mut a2 = a.clone();
            let mut b2 = b.clone();
            kick_drift(&mut a, g, h, dt, true);
            kick_drift(&mut b, g, h, dt, false);
            same(&a, &b, &format!("kick_drift, n = {n}"));
            if kind == 0 {
                let reference = a2.pos.clone();
                let (mut sa, mut sb) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
                fn spheres<'s>(sp: &'s mut [Vec3], reference: &'s [Vec3]) -> PlainSpheres<'s> {
                    PlainSpheres {
                        pos: sp,
                        reference,
                        limit2: 1e-6,
                        lo: Vec3::new(-1.0, -1.0, -1.0),
                        hi: Vec3::new(1.0, 1.0, 1.0),
                        uniform: None,
                        clear: false,
                    }
                }
                let ra = kick_drift_plain(&mut a2, g, (h, dt, true), spheres(&mut sa, &reference));
                let rb = kick_drift_plain(&mut b2, g, (h, dt, false), spheres(&mut sb, &reference));
                same(&a2, &b2, &format!("kick_drift_plain, n = {n}"));
                assert_eq!(bits(&sa), bits(&sb), "n = {n}: sphere centres");
                assert_eq!(ra, rb, "n = {n}: the checks");
            }
        }
    }

    /// The centred drift (exact bodies with one bounding sphere each: anisotropic lanes and
    /// body by body) gives the bits of [`kick_drift`] followed by the separate sphere update
    /// and checks, with and without the deferred half kick.
    #[test]
    fn centred_drift_matches_the_separate_passes() {
        let (g, h, dt) = (Vec3::new(0.0, 0.0, -9.81), 5e-6, 1e-5);
        for (n, all_aniso, pre, uniform) in [
            (1029, true, false, false),
            (2500, false, true, false),
            (33, true, true, false),
            (1029, true, false, true),
            (40, true, true, true),
        ] {
            let mut a = scene(n, 90 + n as u64);
            if all_aniso {
                a.isotropic.iter_mut().for_each(|i| *i = false);
                a.inertia
                    .iter_mut()
                    .for_each(|i| *i = Vec3::new(2e-12, 5e-12, 5e-12));
            }
            if uniform {
                // Identical bodies: the lanes take mass and moments as constants.
                a.mass.fill(1e-5);
            }
            let mut b = a.clone();
            let reference: Vec<Vec3> = a
                .pos
                .iter()
                .enumerate()
                .map(|(k, x)| *x + Vec3::new(0.0, if k % 19 == 0 { 2e-3 } else { 0.0 }, 0.0))
                .collect();
            let (lo, hi) = (Vec3::new(-0.02, -1.0, -1.0), Vec3::new(1.0, 1.0, 1.0));
            let limit2 = 1e-6;
            let mut sp = vec![Vec3::ZERO; n];
            let got = kick_drift_centred(
                &mut a,
                g,
                (h, dt, pre),
                PlainSpheres {
                    pos: &mut sp,
                    reference: &reference,
                    limit2,
                    lo,
                    hi,
                    uniform: uniform.then_some((1e-5, Vec3::new(2e-12, 5e-12, 5e-12))),
                    clear: false,
                },
            );
            kick_drift(&mut b, g, h, dt, pre);
            let (centres, moved, out) = separate_checks(&b.pos, &reference, limit2, (lo, hi));
            assert_eq!(bits(&a.pos), bits(&b.pos), "n = {n}");
            assert_eq!(bits(&a.vel), bits(&b.vel), "n = {n}");
            assert_eq!(bits(&a.angmom), bits(&b.angmom), "n = {n}");
            assert_eq!(bits(&a.omega), bits(&b.omega), "n = {n}");
            assert_eq!(a.quat, b.quat, "n = {n}");
            assert_eq!(bits(&sp), bits(&centres), "n = {n}");
            assert_eq!(got, (moved, out), "n = {n}");
            if n > 1000 {
                assert!(moved && out, "n = {n}: the checks are exercised");
            }
        }
    }
}

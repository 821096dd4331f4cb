//! Hand-written reference contact laws with the batch C ABI of [`crate::law`].
//!
//! These are the yardsticks the compiler's JIT-compiled laws are tested against, and they let
//! the engine run without a compiler (tests, benchmarks):
//!
//! - [`hertz_mindlin_kernel`]: exactly LIGGGHTS 3.8 `pair_style gran model hertz tangential
//!   history` (no rolling friction, no cohesion, `limitForce off`);
//! - [`linear_spring_dashpot_kernel`]: a linear spring–dashpot without tangential history.

use crate::law::{
    ContactKernel, ContactLaw, Kernel, CONTACT_INPUT_COLUMNS, CONTACT_OUTPUT_COLUMNS,
};

/// Column indices of the contact inputs (see [`crate::law::CONTACT_INPUTS`]).
pub mod col {
    /// overlap
    pub const OVERLAP: usize = 0;
    /// overlap_rate
    pub const OVERLAP_RATE: usize = 1;
    /// normal.x (y, z follow)
    pub const NORMAL: usize = 2;
    /// tangential_velocity.x (y, z follow)
    pub const TANGENTIAL_VELOCITY: usize = 5;
    /// relative_angular_velocity.x (y, z follow)
    pub const RELATIVE_ANGULAR_VELOCITY: usize = 8;
    /// reduced_radius
    pub const REDUCED_RADIUS: usize = 11;
    /// reduced_mass
    pub const REDUCED_MASS: usize = 12;
    /// young_eff
    pub const YOUNG_EFF: usize = 13;
    /// shear_eff
    pub const SHEAR_EFF: usize = 14;
    /// dt
    pub const DT: usize = 15;
    /// overlap_volume
    pub const OVERLAP_VOLUME: usize = 16;
    /// contact_area
    pub const CONTACT_AREA: usize = 17;
    /// Output: normal_force
    pub const OUT_NORMAL_FORCE: usize = 0;
    /// Output: tangential_force.x (y, z follow)
    pub const OUT_TANGENTIAL_FORCE: usize = 1;
    /// Output: rolling_torque.x (y, z follow)
    pub const OUT_ROLLING_TORQUE: usize = 4;
}

/// β = ln e / √(ln² e + π²) of LIGGGHTS' damping; −1 for e ≤ 0 (the limit), 0 for e ≥ 1.
pub fn damping_beta(restitution: f64) -> f64 {
    if restitution >= 1.0 {
        return 0.0;
    }
    if restitution <= 0.0 {
        return -1.0;
    }
    let l = restitution.ln();
    l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
}

/// Hertz–Mindlin with tangential history, exactly as LIGGGHTS `model hertz tangential history`.
///
/// Parameter block: `[restitution, friction]`. State: the tangential spring (3 columns, m).
/// Per contact, with a = √(R* δ): Sn = 2E*a, St = 8G*a, kn = (4/3)E*a = (2/3)Sn,
/// β = ln e/√(ln²e + π²), γn = −2√(5/6)β√(Sn m*), γt = −2√(5/6)β√(St m*);
/// Fn = kn δ + γn δ̇ (δ̇ > 0 approaching; not clipped at zero, as LIGGGHTS with `limitForce off`);
/// the spring s is incremented by v_t·dt and projected onto the current tangent plane; if the
/// spring force St|s| exceeds μ|Fn| the contact slides: Ft = −St s·μ|Fn|/(St|s|) and the spring is
/// reset to s = −Ft/St; otherwise Ft = −St s − γt v_t (LIGGGHTS `tangential_model_history.h`:
/// the damping term is not part of the Coulomb test).
///
/// # Safety
/// As [`ContactKernel`]: 18 input columns, 3 state columns and 7 output columns of `n` values
/// each, and a parameter block of at least 2 values.
pub unsafe extern "C" fn hertz_mindlin_kernel(
    n: usize,
    inputs: *const *const f64,
    params: *const f64,
    state: *const *mut f64,
    outputs: *const *mut f64,
) {
    // SAFETY: the caller guarantees the column layout documented above.
    let inp = unsafe { std::slice::from_raw_parts(inputs, CONTACT_INPUT_COLUMNS) };
    let out = unsafe { std::slice::from_raw_parts(outputs, CONTACT_OUTPUT_COLUMNS) };
    let st = unsafe { std::slice::from_raw_parts(state, 3) };
    let (restitution, friction) = unsafe { (*params, *params.add(1)) };
    let beta = damping_beta(restitution);
    let c_damp = -2.0 * (5.0f64 / 6.0).sqrt() * beta;
    for k in 0..n {
        // SAFETY: every column holds n values.
        let g = |c: usize| unsafe { *inp[c].add(k) };
        let delta = g(col::OVERLAP);
        let ddelta = g(col::OVERLAP_RATE);
        let nrm = [g(col::NORMAL), g(col::NORMAL + 1), g(col::NORMAL + 2)];
        let vt = [
            g(col::TANGENTIAL_VELOCITY),
            g(col::TANGENTIAL_VELOCITY + 1),
            g(col::TANGENTIAL_VELOCITY + 2),
        ];
        let r = g(col::REDUCED_RADIUS);
        let m = g(col::REDUCED_MASS);
        let ye = g(col::YOUNG_EFF);
        let ge = g(col::SHEAR_EFF);
        let dt = g(col::DT);

        let a = (r * delta).max(0.0).sqrt();
        let sn = 2.0 * ye * a;
        let stiff_t = 8.0 * ge * a;
        let kn = 2.0 / 3.0 * sn;
        let gn = c_damp * (sn * m).sqrt();
        let gt = c_damp * (stiff_t * m).sqrt();
        let fnorm = kn * delta + gn * ddelta;

        // SAFETY: state columns hold n values, read and written in place.
        let mut s = unsafe { [*st[0].add(k), *st[1].add(k), *st[2].add(k)] };
        for i in 0..3 {
            s[i] += vt[i] * dt;
        }
        let sn_dot = s[0] * nrm[0] + s[1] * nrm[1] + s[2] * nrm[2];
        for i in 0..3 {
            s[i] -= sn_dot * nrm[i];
        }
        // LIGGGHTS compares the *spring* force with the Coulomb limit; when sliding, the force is
        // the rescaled spring force (no damping) and the spring is reset to match it.
        let shrmag = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
        let ft_shear = stiff_t * shrmag;
        let cap = friction * fnorm.abs();
        let mut ft = [0.0; 3];
        if ft_shear > cap {
            if shrmag != 0.0 {
                let ratio = cap / ft_shear;
                for i in 0..3 {
                    ft[i] = -stiff_t * s[i] * ratio;
                    s[i] = -ft[i] / stiff_t;
                }
            }
        } else {
            for i in 0..3 {
                ft[i] = -stiff_t * s[i] - gt * vt[i];
            }
        }
        unsafe {
            for i in 0..3 {
                *st[i].add(k) = s[i];
            }
            *out[col::OUT_NORMAL_FORCE].add(k) = fnorm;
            for i in 0..3 {
                *out[col::OUT_TANGENTIAL_FORCE + i].add(k) = ft[i];
                *out[col::OUT_ROLLING_TORQUE + i].add(k) = 0.0;
            }
        }
    }
}

/// The reference Hertz–Mindlin law ([`hertz_mindlin_kernel`]) for one interaction.
pub fn hertz_mindlin(restitution: f64, friction: f64) -> ContactLaw {
    ContactLaw {
        name: "hertz_mindlin (reference)".to_string(),
        kernel: Kernel::Compiled(hertz_mindlin_kernel as ContactKernel),
        params: vec![restitution, friction],
        state_init: vec![0.0; 3],
        has_rolling_torque: false,
        writes_forces: true,
        reads_volume: false,
        keep_alive: None,
    }
}

/// Linear spring–dashpot without tangential history, as the stdlib `linear_spring_dashpot`.
///
/// Parameter block: `[restitution, friction, kn (N/m), ct (kg/s)]` (the compiler's layout:
/// pair parameters, then the law's own). With ζ = −ln e/√(π² + ln² e) and cn = 2ζ√(kn m*):
/// Fn = max(0, kn δ + cn δ̇) (never attractive); Ft = −ct v_t, capped at μ Fn. No state.
///
/// # Safety
/// As [`ContactKernel`]: 18 input and 7 output columns of `n` values, a parameter block of at
/// least 4 values; no state columns are read.
pub unsafe extern "C" fn linear_spring_dashpot_kernel(
    n: usize,
    inputs: *const *const f64,
    params: *const f64,
    _state: *const *mut f64,
    outputs: *const *mut f64,
) {
    // SAFETY: the caller guarantees the column layout documented above.
    let inp = unsafe { std::slice::from_raw_parts(inputs, CONTACT_INPUT_COLUMNS) };
    let out = unsafe { std::slice::from_raw_parts(outputs, CONTACT_OUTPUT_COLUMNS) };
    let (restitution, friction, k_n, c_t) =
        unsafe { (*params, *params.add(1), *params.add(2), *params.add(3)) };
    let zeta = -damping_beta(restitution);
    for k in 0..n {
        let g = |c: usize| unsafe { *inp[c].add(k) };
        let m = g(col::REDUCED_MASS);
        let c_n = 2.0 * zeta * (k_n * m).sqrt();
        let fnorm = (k_n * g(col::OVERLAP) + c_n * g(col::OVERLAP_RATE)).max(0.0);
        let mut ft = [
            -c_t * g(col::TANGENTIAL_VELOCITY),
            -c_t * g(col::TANGENTIAL_VELOCITY + 1),
            -c_t * g(col::TANGENTIAL_VELOCITY + 2),
        ];
        let ftm = (ft[0] * ft[0] + ft[1] * ft[1] + ft[2] * ft[2]).sqrt();
        let cap = friction * fnorm;
        if ftm > cap && ftm > 0.0 {
            for v in &mut ft {
                *v = cap * (*v / ftm);
            }
        }
        unsafe {
            *out[col::OUT_NORMAL_FORCE].add(k) = fnorm;
            for i in 0..3 {
                *out[col::OUT_TANGENTIAL_FORCE + i].add(k) = ft[i];
                *out[col::OUT_ROLLING_TORQUE + i].add(k) = 0.0;
            }
        }
    }
}

/// The reference linear spring–dashpot law ([`linear_spring_dashpot_kernel`]).
pub fn linear_spring_dashpot(
    restitution: f64,
    friction: f64,
    stiffness: f64,
    tangential_damping: f64,
) -> ContactLaw {
    ContactLaw {
        name: "linear_spring_dashpot (reference)".to_string(),
        kernel: Kernel::Compiled(linear_spring_dashpot_kernel as ContactKernel),
        params: vec![restitution, friction, stiffness, tangential_damping],
        state_init: Vec::new(),
        has_rolling_torque: false,
        writes_forces: true,
        reads_volume: false,
        keep_alive: None,
    }
}

/// Feng's linear contact-volume law, frictionless: the normal part of the stdlib
/// `feng_volume` (W = kv V, so Fn = kv |S|, the contact area, plus a dashpot cn δ̇).
///
/// Parameter block: `[kv (Pa), cn (kg/s)]`. No state, no tangential force.
///
/// # Safety
/// As [`ContactKernel`]: 18 input and 7 output columns of `n` values, a parameter block of at
/// least 2 values; no state columns are read.
pub unsafe extern "C" fn feng_volume_kernel(
    n: usize,
    inputs: *const *const f64,
    params: *const f64,
    _state: *const *mut f64,
    outputs: *const *mut f64,
) {
    // SAFETY: the caller guarantees the column layout documented above.
    let inp = unsafe { std::slice::from_raw_parts(inputs, CONTACT_INPUT_COLUMNS) };
    let out = unsafe { std::slice::from_raw_parts(outputs, CONTACT_OUTPUT_COLUMNS) };
    let (k_v, c_n) = unsafe { (*params, *params.add(1)) };
    for k in 0..n {
        let g = |c: usize| unsafe { *inp[c].add(k) };
        let fnorm = (k_v * g(col::CONTACT_AREA) + c_n * g(col::OVERLAP_RATE)).max(0.0);
        unsafe {
            *out[col::OUT_NORMAL_FORCE].add(k) = fnorm;
            for i in 0..3 {
                *out[col::OUT_TANGENTIAL_FORCE + i].add(k) = 0.0;
                *out[col::OUT_ROLLING_TORQUE + i].add(k) = 0.0;
            }
        }
    }
}

/// The reference contact-volume law ([`feng_volume_kernel`]): stiffness `kv` (Pa), normal
/// damping `cn` (kg/s).
pub fn feng_volume(kv: f64, cn: f64) -> ContactLaw {
    ContactLaw {
        name: "feng_volume (reference)".to_string(),
        kernel: Kernel::Compiled(feng_volume_kernel as ContactKernel),
        params: vec![kv, cn],
        state_init: Vec::new(),
        has_rolling_torque: false,
        writes_forces: true,
        reads_volume: true,
        keep_alive: None,
    }
}

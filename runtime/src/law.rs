//! The stable C ABI through which the engine calls contact laws.
//!
//! A law is compiled (by the JIT of `dem-compiler`, or written by hand for tests and reference
//! runs) as a *batch kernel*: one call evaluates `n` contacts held as structure of arrays.
//! Input columns come in the order of [`CONTACT_INPUTS`], output columns in the order of
//! [`CONTACT_OUTPUTS`]; the pair's parameter block and the per-contact state columns are the
//! law's own (their layout is given by [`ContactLaw`]).

/// Names of the input columns of a contact law, in ABI order; vectors take three columns
/// (`normal.x`, `normal.y`, `normal.z`).
///
/// Sign conventions: `overlap` > 0 when the bodies interpenetrate; `overlap_rate` > 0 while
/// they approach; `normal` points from body j to body i (the force on i is
/// `normal_force * normal + tangential_force`); `tangential_velocity` is the tangential part of
/// the velocity of i relative to j at the contact point. `overlap_volume` and `contact_area`
/// (the volume the bodies share and the area of the intersection's boundary projected on the
/// normal, see [`crate::geometry::overlap_volume`]) are computed only for a law that reads
/// them ([`ContactLaw::reads_volume`]); for such a law the normal of a polyhedron pair is the
/// direction of that area vector (Feng's energy-conserving model), not the penetration axis.
pub const CONTACT_INPUTS: &[(&str, usize)] = &[
    ("overlap", 1),
    ("overlap_rate", 1),
    ("normal", 3),
    ("tangential_velocity", 3),
    ("relative_angular_velocity", 3),
    ("reduced_radius", 1),
    ("reduced_mass", 1),
    ("young_eff", 1),
    ("shear_eff", 1),
    ("dt", 1),
    ("overlap_volume", 1),
    ("contact_area", 1),
];

/// Total number of scalar input columns.
pub const CONTACT_INPUT_COLUMNS: usize = 18;

/// Names of the output columns of a contact law, in ABI order.
pub const CONTACT_OUTPUTS: &[(&str, usize)] = &[
    ("normal_force", 1),
    ("tangential_force", 3),
    ("rolling_torque", 3),
];

/// Total number of scalar output columns.
pub const CONTACT_OUTPUT_COLUMNS: usize = 7;

/// A batch contact kernel.
///
/// # Safety
/// `inputs` points to [`CONTACT_INPUT_COLUMNS`] column pointers, `outputs` to
/// [`CONTACT_OUTPUT_COLUMNS`], `state` to the law's `state_columns`, each column valid for `n`
/// `f64`s; `params` points to the law's parameter block. State columns are read and written in
/// place. Output columns a law never sets (a law without rolling resistance and its
/// `rolling_torque`) may be left untouched: the caller passes them zeroed.
pub type ContactKernel = unsafe extern "C" fn(
    n: usize,
    inputs: *const *const f64,
    params: *const f64,
    state: *const *mut f64,
    outputs: *const *mut f64,
);

/// A law evaluated by a Rust object rather than machine code — the interpreter of
/// `dem run --laws interp`, which the JIT is tested against.
pub trait BatchLaw: Send + Sync {
    /// Evaluates `n` contacts.
    ///
    /// # Safety
    /// The same layout contract as [`ContactKernel`].
    unsafe fn eval(
        &self,
        n: usize,
        inputs: *const *const f64,
        params: *const f64,
        state: *const *mut f64,
        outputs: *const *mut f64,
    );
}

/// How a contact law is evaluated.
#[derive(Clone)]
pub enum Kernel {
    /// Machine code behind the C ABI: JIT-compiled, or a hand-written reference.
    Compiled(ContactKernel),
    /// An interpreter object behind the same column layout.
    Interpreted(std::sync::Arc<dyn BatchLaw>),
}

/// A contact law ready to run: its kernel, the parameter block of one interaction, and the
/// layout of its per-contact state.
#[derive(Clone)]
pub struct ContactLaw {
    /// Name, for messages and `plan`.
    pub name: String,
    /// The kernel.
    pub kernel: Kernel,
    /// Parameter block passed to every call.
    pub params: Vec<f64>,
    /// Initial values of the state columns for a new contact.
    pub state_init: Vec<f64>,
    /// Whether the law writes a rolling torque (otherwise the engine skips it).
    pub has_rolling_torque: bool,
    /// Whether the kernel writes `normal_force` and every component of `tangential_force`
    /// for every contact (otherwise the engine sets those columns to zero before the call).
    pub writes_forces: bool,
    /// Whether the law reads `overlap_volume` or `contact_area` (otherwise the engine leaves
    /// those columns unset and keeps the penetration normal of polyhedra).
    pub reads_volume: bool,
    /// Keeps JIT-compiled code alive as long as the kernel may be called.
    pub keep_alive: Option<std::sync::Arc<dyn Send + Sync>>,
}

impl std::fmt::Debug for ContactLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ContactLaw")
            .field("name", &self.name)
            .field("params", &self.params)
            .field("state_columns", &self.state_init.len())
            .finish()
    }
}

impl ContactLaw {
    /// Evaluates `n` contacts with this law's kernel.
    ///
    /// # Safety
    /// The layout contract of [`ContactKernel`], with `params` this law's parameter block.
    pub unsafe fn call(
        &self,
        n: usize,
        inputs: *const *const f64,
        params: *const f64,
        state: *const *mut f64,
        outputs: *const *mut f64,
    ) {
        match &self.kernel {
            // SAFETY: forwarded from the caller.
            Kernel::Compiled(k) => unsafe { k(n, inputs, params, state, outputs) },
            Kernel::Interpreted(i) => unsafe { i.eval(n, inputs, params, state, outputs) },
        }
    }

    /// Number of per-contact state columns.
    pub fn state_columns(&self) -> usize {
        self.state_init.len()
    }
}

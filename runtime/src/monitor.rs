//! Stability monitors of a run: a non-finite value anywhere, mechanical energy growing without
//! a source, overlaps beyond a fraction of the radius, particles escaping through the walls of
//! a closed domain. A monitor that trips stops the run with a named cause; the program turns the
//! cause into a diagnosis (which material, which bound, which fix).
//!
//! The checks read what the engine has anyway (positions, velocities, the largest overlap of
//! the last force evaluation, lost-particle counts) every [`CHECK_EVERY`] steps and before
//! every output, so that no NaN reaches a file; one check is an O(N) pass, about a tenth of a
//! step's cost at that interval.

use serde::Serialize;

/// Steps between two checks.
pub const CHECK_EVERY: u64 = 10;

/// The largest overlap, as a fraction of the radius, a run may reach. Hertz theory assumes
/// overlaps of a few per cent (`dem plan` warns above 5 %), but soft materials hit fast reach
/// 20–30 % and still behave; at half the radius spheres are passing through each other, or
/// through a wall, and the results mean nothing.
pub const OVERLAP_LIMIT: f64 = 0.5;

/// The factor by which the mechanical energy (kinetic, rotational, and potential above the
/// lowest point of the domain) may exceed its largest value at a source (start, insertion)
/// before the run counts as unstable. Contacts only dissipate or conserve energy, so any real
/// growth is numerical; an explicit instability grows exponentially and crosses any factor
/// within a few periods, while velocity Verlet's bounded energy error is far below it.
pub const ENERGY_GROWTH_LIMIT: f64 = 2.0;

/// Why a run was stopped.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "cause", rename_all = "snake_case")]
pub enum Instability {
    /// A position, velocity or angular velocity is NaN or infinite.
    NonFinite {
        /// Particle id.
        particle: u64,
    },
    /// A contact force is NaN or infinite (a law fed values it cannot handle).
    NonFiniteForce {
        /// Particle id.
        particle: u64,
    },
    /// The mechanical energy grew without a source.
    EnergyGrowth {
        /// Energy at the last source, J.
        reference_j: f64,
        /// Energy now, J.
        now_j: f64,
    },
    /// An overlap beyond [`OVERLAP_LIMIT`].
    Overlap {
        /// Overlap over radius.
        ratio: f64,
    },
    /// Particles left a domain whose faces are walls: they went through a wall.
    Leak {
        /// How many.
        count: u64,
        /// Id of the first.
        particle: u64,
        /// Where it was, m.
        position: [f64; 3],
    },
}

impl Instability {
    /// A short name, for `status: unstable: <cause>`.
    pub fn cause(&self) -> &'static str {
        match self {
            Instability::NonFinite { .. } => "non-finite values",
            Instability::NonFiniteForce { .. } => "non-finite contact force",
            Instability::EnergyGrowth { .. } => "energy growth without a source",
            Instability::Overlap { .. } => "overlap beyond half a radius",
            Instability::Leak { .. } => "particles leaked through the walls",
        }
    }

    /// A sentence with the figures.
    pub fn describe(&self) -> String {
        match self {
            Instability::NonFinite { particle } => {
                format!("particle {particle} has a non-finite position or velocity")
            }
            Instability::NonFiniteForce { particle } => format!(
                "the contact force on particle {particle} is NaN or infinite: check the contact law and its parameters"
            ),
            Instability::EnergyGrowth { reference_j, now_j } => format!(
                "the mechanical energy grew from {reference_j:.3e} J to {now_j:.3e} J with no source of energy"
            ),
            Instability::Overlap { ratio } => format!(
                "an overlap reached {:.0} % of a particle radius (limit {:.0} %)",
                ratio * 100.0,
                OVERLAP_LIMIT * 100.0
            ),
            Instability::Leak {
                count,
                particle,
                position,
            } => format!(
                "{count} particle(s) left the walled domain, the first (id {particle}) at ({:.4}, {:.4}, {:.4}) m",
                position[0], position[1], position[2]
            ),
        }
    }
}

/// A stopped run: the cause, where and when.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Failure {
    /// What tripped.
    #[serde(flatten)]
    pub what: Instability,
    /// Step at which it was detected.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// A sentence with the figures.
    pub message: String,
    /// The largest overlap over radius at the run's first force evaluation (0 when unknown):
    /// the elastic energy of a start that overlaps is released at once, which the energy
    /// monitor sees as growth.
    pub start_overlap_ratio: f64,
}

impl Failure {
    /// The failure of `what`, detected at `step` and `time`.
    pub fn new(what: Instability, step: u64, time: f64) -> Failure {
        Failure {
            message: what.describe(),
            what,
            step,
            time,
            start_overlap_ratio: 0.0,
        }
    }

    /// With the largest overlap over radius of the run's start.
    pub fn with_start_overlap(self, ratio: f64) -> Failure {
        Failure {
            start_overlap_ratio: ratio,
            ..self
        }
    }
}

/// The state of the energy monitor between checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyWatch {
    /// Largest mechanical energy at a source so far, J.
    pub reference: f64,
    /// Particle count at the last check (an insertion is a source).
    pub particles: usize,
    /// Whether the scene has an energy source the monitor cannot account for (moving walls).
    pub disabled: bool,
}

impl EnergyWatch {
    /// A watch starting from energy `e` with `n` particles.
    pub fn new(e: f64, n: usize, disabled: bool) -> EnergyWatch {
        EnergyWatch {
            reference: e,
            particles: n,
            disabled,
        }
    }

    /// Checks energy `e` of `n` particles; an insertion raises the reference.
    pub fn check(&mut self, e: f64, n: usize) -> Option<Instability> {
        if n != self.particles {
            self.particles = n;
            self.reference = self.reference.max(e);
            return None;
        }
        if self.disabled {
            return None;
        }
        // A floor of 1e-12 J keeps a scene at rest from tripping on round-off.
        if e > ENERGY_GROWTH_LIMIT * self.reference + 1e-12 {
            return Some(Instability::EnergyGrowth {
                reference_j: self.reference,
                now_j: e,
            });
        }
        None
    }
}

//! The simulation: builds the particle system from a [`Scene`], advances it step by step, and
//! runs a scene's schedule with its events and outputs.
//!
//! One step (velocity Verlet): events due; pouring; half kick with the last forces; drift of
//! positions, orientations and walls; neighbour list rebuilt if needed; narrow phase; contact
//! laws; forces summed in contact order; half kick; particles that left the domain removed;
//! monitors.
//!
//! [`Simulation::run_schedule`] writes the schedule's outputs and checkpoints, and stops
//! early (with a final frame and a checkpoint) when its stop flag is raised; a checkpoint
//! holds every bit of state the next step reads, so [`Simulation::resume`] continues bit for
//! bit.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::checkpoint::{self, Reader, Writer};
use crate::contact::{self, ContactGeom, ContactSet, PairProps};
use crate::error::RuntimeError;
use crate::grid::{NeighborList, PeriodicBox};
use crate::integrate;
use crate::law::ContactLaw;
use crate::math::{Quat, Vec3};
use crate::output::{CsvRecord, VtkSeries, WallsView};
use crate::particles::{NewParticle, Particles, Spheres};
use crate::placement::{self, Occupancy, OrientationSource, VectorSource};
use crate::rng::Rng;
use crate::scene::{EventAction, OutputKind, Placement, Scene, Schedule};
use crate::shapes::ShapeInfo;
use crate::timers::{Lap, PhaseTimes};
use crate::walls::{WallGeom, WallState};

/// Instantaneous quantities of the system (the names of [`crate::scene::RECORD_QUANTITIES`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Stats {
    /// Simulated time, s.
    pub time: f64,
    /// Steps done.
    pub step: u64,
    /// Translational kinetic energy Σ ½ m v², J.
    pub kinetic_energy: f64,
    /// Rotational kinetic energy Σ ½ ω·L, J.
    pub rotational_energy: f64,
    /// Gravitational potential energy −Σ m g·x, J.
    pub potential_energy: f64,
    /// Sphere–sphere contacts between particles.
    pub contacts: usize,
    /// Sphere–wall contacts.
    pub wall_contacts: usize,
    /// Number of particles.
    pub particles: usize,
    /// Largest overlap over the smaller radius among current contacts.
    pub max_overlap_ratio: f64,
    /// Largest particle speed, m/s.
    pub max_velocity: f64,
    /// Highest centre of mass (z), m.
    pub max_height: f64,
    /// Mean centre-of-mass height (z), m.
    pub mean_height: f64,
    /// Mean number of particle contacts per particle (2 × contacts / particles).
    pub mean_coordination: f64,
    /// z component of the total force the particles exert on the walls, N.
    pub wall_force_z: f64,
}

impl Stats {
    /// The value of a record quantity by name, if known.
    pub fn quantity(&self, name: &str) -> Option<f64> {
        Some(match name {
            "time" => self.time,
            "step" => self.step as f64,
            "kinetic_energy" => self.kinetic_energy,
            "rotational_energy" => self.rotational_energy,
            "potential_energy" => self.potential_energy,
            "contacts" => self.contacts as f64,
            "particles" => self.particles as f64,
            "max_overlap_ratio" => self.max_overlap_ratio,
            "max_velocity" => self.max_velocity,
            "max_height" => self.max_height,
            "mean_height" => self.mean_height,
            "mean_coordination" => self.mean_coordination,
            "wall_force_z" => self.wall_force_z,
            _ => return None,
        })
    }
}

/// Bytes the engine keeps per item (the element sizes of its arrays), for memory estimates:
/// total ≈ fixed + per_particle·N + per_sphere·S + per_pair·P + per_contact·C. Growth slack of
/// the vectors (up to 2× just after a doubling) is not included.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct MemoryModel {
    /// Bytes per particle.
    pub per_particle: u64,
    /// Bytes per collision sphere.
    pub per_sphere: u64,
    /// Bytes per neighbour-list pair.
    pub per_pair: u64,
    /// Bytes per contact.
    pub per_contact: u64,
}

impl MemoryModel {
    /// The bytes of `particles` particles with `spheres` collision spheres, `pairs`
    /// neighbour-list pairs and `contacts` contacts.
    pub fn bytes(&self, particles: u64, spheres: u64, pairs: u64, contacts: u64) -> u64 {
        self.per_particle * particles
            + self.per_sphere * spheres
            + self.per_pair * pairs
            + self.per_contact * contacts
    }
}

/// How [`Simulation::run_schedule`] runs.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Folder that output paths are relative to.
    pub out_dir: PathBuf,
    /// Stop after this many steps even if the schedule is longer (`dem plan`).
    pub max_steps: Option<u64>,
    /// Worker threads; 0 uses rayon's default (the number of cores).
    pub threads: usize,
    /// When raised (by a Ctrl-C handler, say), the run stops before its next step, writes a
    /// final frame and a checkpoint, and reports `status: "interrupted"`.
    pub stop: Option<Arc<AtomicBool>>,
    /// Also write a checkpoint when the run ends at `max_steps` before the schedule's end,
    /// so that it can be continued.
    pub checkpoint_at_steps_limit: bool,
}

/// A particle that left the domain (its centre crossed a face of the box along an axis that
/// is not periodic) and was removed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LostParticle {
    /// The particle's id (the VTK `id` field).
    pub id: u64,
    /// Step after which it was removed.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Centre of mass when removed, m.
    pub position: [f64; 3],
}

/// Lost particles whose details are kept (all are counted).
pub const MAX_LOST_RECORDS: usize = 1000;

/// Particles per block of the state scan ([`Simulation::mechanical_energy`]): fixed, so that
/// the energy's sum has one order whatever the number of threads.
pub const SCAN_BLOCK: usize = 4096;

/// An output of the schedule during a run, with where it stands.
#[derive(Debug, Clone)]
struct OutputSlot {
    every: f64,
    next: f64,
    kind: SlotKind,
}

#[derive(Debug, Clone)]
enum SlotKind {
    Vtk(VtkSeries),
    Csv(CsvRecord),
    Checkpoint { path: String, written: bool },
}

/// Where a run stands, passed to the progress callback.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Progress {
    /// Steps done in this run.
    pub step: u64,
    /// Steps this run will do.
    pub total_steps: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Scheduled end time, s.
    pub end_time: f64,
    /// Particles now.
    pub particles: usize,
    /// Particle contacts now.
    pub contacts: usize,
    /// Translational kinetic energy, J.
    pub kinetic_energy: f64,
    /// Particles lost (left the domain) so far.
    pub lost: u64,
}

/// The result of [`Simulation::run_schedule`], machine-readable.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Case name.
    pub case: String,
    /// "ok", or "interrupted" when the stop flag ended the run.
    pub status: String,
    /// Particles at the end.
    pub particles: usize,
    /// Steps done in this run.
    pub steps: u64,
    /// Simulated time at the end, s.
    pub simulated_time_s: f64,
    /// Wall-clock time of the stepping loop (outputs included), s.
    pub wall_time_s: f64,
    /// Worker threads used.
    pub threads: usize,
    /// particles × steps / wall time.
    pub particle_steps_per_s: f64,
    /// Particle contacts at the end.
    pub contacts_final: usize,
    /// Wall contacts at the end.
    pub wall_contacts_final: usize,
    /// Translational kinetic energy at the end, J.
    pub kinetic_energy_final_j: f64,
    /// Largest overlap ratio seen during the run.
    pub max_overlap_ratio: f64,
    /// Highest centre of mass at the end, m.
    pub max_height_final_m: f64,
    /// Solid fraction of the bed's core at the end ([`Simulation::packing_fraction`]); null
    /// when the bed is too thin or narrow to have a core.
    pub packing_fraction: Option<f64>,
    /// Neighbour-list builds during the run.
    pub neighbor_rebuilds: u64,
    /// Files written (frames, series, records, checkpoints).
    pub files_written: usize,
    /// Step at which this run started (non-zero when resumed from a checkpoint).
    pub start_step: u64,
    /// Particles that left the domain and were removed, over the whole simulation.
    pub lost_particles: u64,
    /// The first of them ([`MAX_LOST_RECORDS`] at most).
    pub lost: Vec<LostParticle>,
    /// The checkpoint written when the run ended early, if any.
    pub checkpoint: Option<String>,
    /// Why the run was stopped, when a stability monitor tripped (`status` is then
    /// `unstable: <cause>`).
    pub instability: Option<crate::monitor::Failure>,
    /// Where `wall_time_s` went, by phase of the step (they add up to it).
    pub time_by_phase: PhaseTimes,
}

/// Pouring in progress for one group.
#[derive(Debug, Clone)]
struct Pour {
    group: usize,
    region: crate::scene::Aabb,
    rate: f64,
    count: u64,
    start: f64,
    rng: Rng,
    velocity: Vec3,
    inserted: u64,
}

/// Per-group generators for velocities and orientations.
#[derive(Debug, Clone)]
struct GroupSources {
    vel: VectorSource,
    omega: VectorSource,
    orientation: OrientationSource,
}

/// Largest overlap ratio that is still a contact rather than a failed run.
pub const MAX_OVERLAP_RATIO: f64 = 1.0;

/// A running DEM simulation.
pub struct Simulation {
    name: String,
    dt: f64,
    time: f64,
    steps: u64,
    gravity: Vec3,
    shapes: Vec<ShapeInfo>,
    laws: Vec<ContactLaw>,
    nmat: usize,
    table: Vec<Option<PairProps>>,
    particles: Particles,
    spheres: Spheres,
    walls: Vec<WallState>,
    box_walls: usize,
    pbox: PeriodicBox,
    nlist: NeighborList,
    sets: Vec<ContactSet>,
    /// The contacts of the last force evaluation as records, when they cannot be rebuilt
    /// from the state (after a checkpoint was loaded or particles were removed); see
    /// `contacts_live`.
    contacts: Vec<ContactGeom>,
    /// Whether the last force evaluation's contacts follow from the current positions, the
    /// neighbour list and `snap` (so `contacts` is not used).
    contacts_live: bool,
    /// Counts and largest overlap ratio of the last force evaluation.
    last: crate::forces::Outcome,
    /// The step's force evaluation and its reused buffers.
    forces: crate::forces::Forces,
    /// Velocities and angular velocities at the last force evaluation, when the final half
    /// kick has changed them since (`snap_valid`); kept by swapping buffers, not copying.
    snap_vel: Vec<Vec3>,
    snap_omega: Vec<Vec3>,
    snap_valid: bool,
    /// Whether the closing half kick of the last step is still to be applied (see
    /// [`Simulation::settle_kick`]): a run defers it into the next step's kick and drift.
    kick_pending: bool,
    wall_force: Vec<Vec3>,
    max_ratio_seen: f64,
    pours: Vec<Pour>,
    sources: Vec<GroupSources>,
    group_names: Vec<String>,
    schedule: Schedule,
    next_event: usize,
    forces_stale: bool,
    /// The plain-sphere drift of this step cleared the forces and torques (for the
    /// evaluation that follows; taken by it).
    forces_cleared: bool,
    max_bounding_radius: f64,
    densities: Vec<f64>,
    group_shapes: Vec<(usize, usize)>,
    fingerprint: Fingerprint,
    next_id: u64,
    lost: Vec<LostParticle>,
    lost_count: u64,
    outputs: Option<Vec<OutputSlot>>,
    walls_version: u64,
    /// The uniform-scene fast paths (see [`crate::forces::World`]), valid for the
    /// neighbour-list build and sphere count `single_radius_build` (radii, owners and masses
    /// change only when particles are added or removed).
    single_radius: Option<f64>,
    /// The one radius of the collision spheres when every one stands for an exact surface.
    exact_radius: Option<f64>,
    plain_spheres: bool,
    /// Every collision sphere its own particle, centred on it (plain spheres, or exact
    /// bodies with their one bounding sphere): the spheres follow the centres only.
    centred_spheres: bool,
    reduced_mass: Option<f64>,
    /// Centred bodies (plain spheres or exact ones) all of one mass and one set of principal
    /// moments: those.
    uniform_body: Option<(f64, Vec3)>,
    single_radius_build: Option<(u64, usize)>,
    /// Whether a sphere moved more than half the skin, as the fused drift of plain spheres
    /// found out (consumed by the force evaluation of the same step).
    moved_hint: Option<bool>,
    /// Whether a particle left the box, as the fused drift found out (consumed by the
    /// lost-particle check of the same step).
    outside_hint: Option<bool>,
    single_radius_allowed: bool,
    /// Seconds spent so far in the phases the engine times itself (integration, neighbour
    /// lists, outputs); the force evaluation's are in `forces.times`.
    times: PhaseTimes,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("name", &self.name)
            .field("particles", &self.particles.len())
            .field("time", &self.time)
            .field("steps", &self.steps)
            .finish()
    }
}

fn invalid(msg: String) -> RuntimeError {
    RuntimeError::InvalidScene(msg)
}

impl Simulation {
    /// Builds the simulation of `scene` with `laws[i]` the compiled law of
    /// `scene.interactions[i]`, time step `dt` (s), and relative input paths resolved against
    /// `base_dir`. Places the initial particles and evaluates the initial forces.
    pub fn new(
        scene: &Scene,
        laws: Vec<ContactLaw>,
        dt: f64,
        base_dir: &Path,
    ) -> Result<Simulation, RuntimeError> {
        if scene.fluid.is_some() || scene.coupling.is_some() {
            return Err(RuntimeError::Unsupported(
                "fluid phase and CFD-DEM coupling are not supported by the engine yet".into(),
            ));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(invalid(format!("time step must be positive, got {dt} s")));
        }
        if laws.len() != scene.interactions.len() {
            return Err(invalid(format!(
                "{} contact laws given for {} interactions",
                laws.len(),
                scene.interactions.len()
            )));
        }
        let dmin = Vec3::from_array(scene.domain.min);
        let dmax = Vec3::from_array(scene.domain.max);
        if !(dmin.is_finite() && dmax.is_finite()) || (0..3).any(|a| dmax.get(a) <= dmin.get(a)) {
            return Err(invalid(
                "the domain's max must exceed its min on every axis".into(),
            ));
        }
        let nmat = scene.materials.len();
        for m in &scene.materials {
            let ok = m.density > 0.0
                && m.young > 0.0
                && m.poisson > -1.0
                && m.poisson < 0.5
                && m.density.is_finite()
                && m.young.is_finite();
            if !ok {
                return Err(invalid(format!(
                    "material `{}`: density and Young's modulus must be positive, Poisson ratio in (-1, 0.5)",
                    m.name
                )));
            }
        }
        let mat_name = |i: usize| scene.materials[i].name.clone();
        let mut table: Vec<Option<PairProps>> = vec![None; nmat * nmat];
        for (k, it) in scene.interactions.iter().enumerate() {
            let [a, b] = it.materials;
            if a >= nmat || b >= nmat {
                return Err(invalid(format!(
                    "interaction {k} names an unknown material"
                )));
            }
            if table[a * nmat + b].is_some() {
                return Err(invalid(format!(
                    "two interactions for materials `{}` and `{}`",
                    mat_name(a),
                    mat_name(b)
                )));
            }
            let (ma, mb) = (&scene.materials[a], &scene.materials[b]);
            let (ye, ge) = contact::effective_moduli(ma.young, ma.poisson, mb.young, mb.poisson);
            let props = Some(PairProps {
                interaction: k as u32,
                young_eff: ye,
                shear_eff: ge,
                volume: laws.get(k).is_some_and(|l| l.reads_volume),
            });
            table[a * nmat + b] = props;
            table[b * nmat + a] = props;
        }
        // Only shapes a group uses are prepared: an unused one (the base of a `clump_of` the
        // compiler has already expanded, say) may be of a kind the engine cannot run.
        let shapes: Vec<ShapeInfo> = scene
            .shapes
            .iter()
            .enumerate()
            .map(|(i, sh)| {
                if scene.groups.iter().any(|g| g.shape == i) {
                    ShapeInfo::new(sh)
                } else {
                    Ok(ShapeInfo::unused(sh))
                }
            })
            .collect::<Result<_, _>>()?;

        let mut walls = WallState::box_faces(&scene.domain);
        let box_walls = walls.len();
        for w in &scene.walls {
            walls.push(WallState::from_scene(w, base_dir)?);
        }
        if walls.len() > contact::MAX_WALLS {
            return Err(RuntimeError::Unsupported(format!(
                "{} walls (box faces included); at most {} are supported",
                walls.len(),
                contact::MAX_WALLS
            )));
        }
        for w in &walls {
            if w.material >= nmat {
                return Err(invalid(format!(
                    "wall `{}` names an unknown material",
                    w.name
                )));
            }
        }
        // Every material pair that can touch needs an interaction.
        let mut group_mats: Vec<usize> = Vec::new();
        for g in &scene.groups {
            if g.shape >= shapes.len() || g.material >= nmat {
                return Err(invalid(format!(
                    "group `{}` names an unknown shape or material",
                    g.name
                )));
            }
            if !group_mats.contains(&g.material) {
                group_mats.push(g.material);
            }
        }
        let mut wall_mats: Vec<usize> = walls.iter().map(|w| w.material).collect();
        wall_mats.dedup();
        for &a in &group_mats {
            for &b in group_mats.iter().chain(wall_mats.iter()) {
                if table[a * nmat + b].is_none() {
                    return Err(invalid(format!(
                        "no interaction between materials `{}` and `{}`, which can touch; declare a pair for them",
                        mat_name(a),
                        mat_name(b)
                    )));
                }
            }
        }
        for o in &scene.schedule.outputs {
            if !(o.every.is_finite() && o.every > 0.0) {
                return Err(invalid("output intervals must be positive".into()));
            }
        }

        let used_shapes: Vec<usize> = scene.groups.iter().map(|g| g.shape).collect();
        let min_radius = used_shapes
            .iter()
            .map(|&s| shapes[s].min_radius())
            .fold(f64::INFINITY, f64::min);
        let max_radius = used_shapes
            .iter()
            .map(|&s| shapes[s].max_radius())
            .fold(0.0, f64::max);
        let max_bounding_radius = used_shapes
            .iter()
            .map(|&s| shapes[s].bounding_radius)
            .fold(0.0, f64::max);
        let skin = if min_radius.is_finite() {
            0.5 * min_radius
        } else {
            0.0
        };
        let mut sim = Simulation {
            name: scene.name.clone(),
            dt,
            time: 0.0,
            steps: 0,
            gravity: Vec3::from_array(scene.gravity),
            shapes,
            laws,
            nmat,
            table,
            particles: Particles::default(),
            spheres: Spheres::default(),
            wall_force: vec![Vec3::ZERO; walls.len()],
            walls,
            box_walls,
            pbox: PeriodicBox::new(dmin, dmax, scene.domain.periodic),
            nlist: NeighborList::new(skin),
            sets: vec![ContactSet::default(); scene.interactions.len()],
            contacts: Vec::new(),
            contacts_live: false,
            last: crate::forces::Outcome::default(),
            forces: crate::forces::Forces::default(),
            snap_vel: Vec::new(),
            snap_omega: Vec::new(),
            snap_valid: false,
            kick_pending: false,
            max_ratio_seen: 0.0,
            pours: Vec::new(),
            sources: Vec::new(),
            group_names: scene.groups.iter().map(|g| g.name.clone()).collect(),
            schedule: scene.schedule.clone(),
            next_event: 0,
            forces_stale: true,
            forces_cleared: false,
            times: PhaseTimes::default(),
            max_bounding_radius,
            densities: scene.materials.iter().map(|m| m.density).collect(),
            group_shapes: scene.groups.iter().map(|g| (g.shape, g.material)).collect(),
            fingerprint: Fingerprint::of(scene, dt),
            next_id: 0,
            lost: Vec::new(),
            lost_count: 0,
            outputs: None,
            walls_version: 0,
            single_radius: None,
            exact_radius: None,
            plain_spheres: false,
            centred_spheres: false,
            reduced_mass: None,
            uniform_body: None,
            single_radius_build: None,
            moved_hint: None,
            outside_hint: None,
            single_radius_allowed: true,
        };
        sim.schedule
            .events
            .sort_by(|a, b| a.time.total_cmp(&b.time));
        for ev in &sim.schedule.events {
            let (EventAction::RemoveWall(w)
            | EventAction::StartMotion(w)
            | EventAction::StopMotion(w)) = ev.action;
            if w >= scene.walls.len() {
                return Err(invalid(format!(
                    "an event names wall {w}, which does not exist"
                )));
            }
        }
        sim.check_periodic(max_radius, skin)?;
        sim.place_initial(scene, base_dir)?;
        Ok(sim)
    }

    fn check_periodic(&self, max_radius: f64, skin: f64) -> Result<(), RuntimeError> {
        for ax in 0..3 {
            let need = 2.0 * (2.0 * max_radius + skin);
            if self.pbox.periodic[ax] && self.pbox.len.get(ax) <= need {
                return Err(invalid(format!(
                    "the periodic box is {} m long along {}, it must exceed {} m: twice the largest collision sphere's diameter plus the neighbour skin (half the smallest radius), so that no pair meets two images of each other",
                    crate::output::time_text(self.pbox.len.get(ax)),
                    ["x", "y", "z"][ax],
                    crate::output::time_text(need)
                )));
            }
        }
        Ok(())
    }

    fn wall_blocks(&self, p: Vec3, r: f64) -> bool {
        self.walls
            .iter()
            .any(|w| w.active && w.touches(self.pbox.wrap(p), r))
    }

    fn place_initial(&mut self, scene: &Scene, base_dir: &Path) -> Result<(), RuntimeError> {
        let mut occ = Occupancy::new(self.max_bounding_radius.max(1e-12));
        for (gi, g) in scene.groups.iter().enumerate() {
            self.sources.push(GroupSources {
                vel: VectorSource::new(&g.velocity),
                omega: VectorSource::new(&g.angular_velocity),
                orientation: OrientationSource::new(&g.orientation),
            });
            let rb = self.shapes[g.shape].bounding_radius;
            let perr = |message: String| RuntimeError::Placement {
                group: g.name.clone(),
                message,
            };
            let mut states: Vec<(Vec3, Vec3, Vec3)> = Vec::new();
            match &g.placement {
                Placement::Lattice {
                    region,
                    spacing,
                    margin,
                    count,
                } => {
                    if *spacing < 2.0 * rb * (1.0 - 1e-12) && *count > 1 {
                        return Err(perr(format!(
                            "lattice spacing {spacing} m is smaller than the particle's bounding diameter {} m; particles would overlap",
                            2.0 * rb
                        )));
                    }
                    for pos in placement::lattice(&g.name, region, *spacing, *margin, *count)? {
                        states.push((pos, Vec3::ZERO, Vec3::ZERO));
                    }
                }
                Placement::Random {
                    region,
                    count,
                    seed,
                } => {
                    let blocked = |p: Vec3, r: f64| self.wall_blocks(p, r);
                    for pos in placement::random_positions(
                        &g.name, region, *count, rb, &mut occ, *seed, &blocked,
                    )? {
                        states.push((pos, Vec3::ZERO, Vec3::ZERO));
                    }
                }
                Placement::Pour {
                    region,
                    rate,
                    count,
                    start,
                    seed,
                    velocity,
                } => {
                    if !(rate.is_finite() && *rate > 0.0) || *count > placement::MAX_PARTICLES {
                        return Err(perr(format!(
                            "pour rate must be positive and count at most {}",
                            placement::MAX_PARTICLES
                        )));
                    }
                    self.pours.push(Pour {
                        group: gi,
                        region: *region,
                        rate: *rate,
                        count: *count,
                        start: *start,
                        rng: Rng::new(*seed),
                        velocity: Vec3::from_array(*velocity),
                        inserted: 0,
                    });
                }
                Placement::File { path } => {
                    let full = base_dir.join(path);
                    for fp in placement::read_particle_file(&full)? {
                        states.push((fp.pos, fp.vel, fp.omega.unwrap_or(Vec3::ZERO)));
                    }
                }
            }
            // A lattice or a file can put particles where no wall lets them be (random
            // placement avoids the walls); they would be thrown back through the wall at the
            // first step, which reads as an overlap of many radii, not as the set-up mistake.
            if !matches!(g.placement, Placement::Random { .. }) {
                for (pos, _, _) in &states {
                    if let Some(w) = self.walls.iter().find(|w| w.active && w.behind(*pos)) {
                        return Err(perr(format!(
                            "a particle starts on the wrong side of wall `{}`, at ({:.6}, {:.6}, {:.6}) m: a plane wall keeps particles on the side its normal points to, a cylinder inside or outside as declared",
                            w.name, pos.x, pos.y, pos.z
                        )));
                    }
                }
            }
            for (pos, vel, omega) in states {
                if !matches!(g.placement, Placement::Random { .. }) {
                    occ.insert(pos, rb);
                }
                let src = &mut self.sources[gi];
                let np = NewParticle {
                    pos,
                    vel: vel + src.vel.draw(),
                    omega: omega + src.omega.draw(),
                    orientation: src.orientation.draw(),
                };
                self.push_particle(gi, g.shape, g.material, np);
            }
        }
        Ok(())
    }

    /// Appends a particle of `shape` and `material` to group `group`.
    fn push_particle(&mut self, group: usize, shape: usize, material: usize, np: NewParticle) {
        // A new particle takes no part in the last step's closing half kick.
        self.settle_kick();
        let info = &self.shapes[shape];
        let density = self.densities[material];
        let p = &mut self.particles;
        let idx = p.len() as u32;
        p.id.push(self.next_id);
        self.next_id += 1;
        // Body (principal) frame → space = (shape frame → space) ∘ (body → shape frame).
        let q = np.orientation.compose(info.body_to_shape).normalized();
        let pos = self.pbox.wrap(np.pos);
        let inertia = info.principal_inertia * density;
        p.pos.push(pos);
        p.vel.push(np.vel);
        p.quat.push(q);
        p.omega.push(np.omega);
        p.angmom
            .push(integrate::angmom_from_omega(q, inertia, np.omega));
        p.force.push(Vec3::ZERO);
        p.torque.push(Vec3::ZERO);
        p.mass.push(info.volume * density);
        p.inertia.push(inertia);
        p.isotropic.push(info.isotropic);
        p.shape.push(shape as u32);
        p.material.push(material as u32);
        p.group.push(group as u32);
        p.first_sphere.push(self.spheres.len() as u32);
        p.sphere_count.push(info.spheres.len() as u32);
        let s = &mut self.spheres;
        for (off, r) in &info.spheres {
            let o = q.rotate(*off);
            s.owner.push(idx);
            s.body_offset.push(*off);
            s.offset.push(o);
            s.pos.push(pos + o);
            s.radius.push(*r);
        }
        self.forces_stale = true;
    }
}

impl Simulation {
    /// Case name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps done.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The time step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Group names, by group index.
    pub fn group_names(&self) -> &[String] {
        &self.group_names
    }

    /// The particles (structure of arrays).
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// The collision spheres.
    pub fn spheres(&self) -> &Spheres {
        &self.spheres
    }

    /// The prepared shapes.
    pub fn shapes(&self) -> &[ShapeInfo] {
        &self.shapes
    }

    /// The walls: the domain's box faces first, then the scene's walls in order.
    pub fn walls(&self) -> &[WallState] {
        &self.walls
    }

    /// Number of box-face walls at the start of [`Simulation::walls`].
    pub fn box_wall_count(&self) -> usize {
        self.box_walls
    }

    /// The contacts of the last force evaluation, in evaluation order.
    ///
    /// The step does not build these records (it writes the laws' columns directly); they
    /// are rebuilt here from the same geometry functions, bit for bit what the laws saw.
    pub fn contacts(&self) -> Vec<ContactGeom> {
        if !self.contacts_live {
            return self.contacts.clone();
        }
        let p = &self.particles;
        let mut bodies = contact::Bodies::of(p);
        if self.snap_valid {
            bodies.vel = &self.snap_vel;
            bodies.omega = &self.snap_omega;
        }
        let mut out = contact::pair_contacts(
            &self.nlist,
            &self.spheres,
            &bodies,
            &self.pbox,
            &self.table,
            self.nmat,
        );
        let mut walls = contact::wall_contacts(
            &self.walls,
            &self.spheres,
            &bodies,
            &self.pbox,
            &self.table,
            self.nmat,
        );
        if let Some(ex) = crate::exact::Exact::new(&self.shapes, &p.shape, &p.quat) {
            // The sphere functions saw bounding spheres; the exact contacts are the ones the
            // last evaluation computed (with its velocities).
            let sph = &self.spheres;
            let exact = |s: u32| ex.is_exact(sph, s as usize);
            out.retain(|c| !(exact(c.a) || exact(c.b)));
            walls.retain(|c| !exact(c.a));
            let (xp, xw) = self.forces.exact_contacts();
            let (table, nmat) = (&self.table, self.nmat);
            out.extend(xp.map(|c| {
                let (i, j) = (c.a as usize, c.b as usize);
                let props = contact::pair_props(i, j, sph, &bodies, table, nmat).unwrap_or(
                    contact::PairProps {
                        interaction: c.interaction,
                        young_eff: 0.0,
                        shear_eff: 0.0,
                        volume: false,
                    },
                );
                c.expand(sph, &bodies, props)
            }));
            walls.extend_from_slice(xw);
            walls.sort_by_key(|c| c.key);
        }
        out.extend(walls);
        out
    }

    /// Turns the live contacts into stored records, before the state they follow from
    /// changes other than by a step.
    fn freeze_contacts(&mut self) {
        if self.contacts_live {
            self.contacts = self.contacts();
            self.contacts_live = false;
        }
    }

    /// Turns the skip of candidate pairs known to be apart on or off (on by default; see
    /// [`crate::exact::Travel`]). The skip changes no result; off, every candidate pair with
    /// an exact body is tested every step (to show that, and to measure what it saves).
    pub fn set_separation_skip(&mut self, on: bool) {
        self.forces.no_skip = !on;
    }

    /// Candidate pairs with an exact body skipped so far as surely apart.
    pub fn skipped_pairs(&self) -> u64 {
        self.forces.skipped
    }

    /// The law state of the contact with `key` (see [`ContactGeom::key`]), if it is in contact.
    pub fn contact_state(&self, key: u64) -> Option<Vec<f64>> {
        for (k, set) in self.sets.iter().enumerate() {
            if let Some(t) = set.find(key) {
                return Some(
                    (0..self.laws[k].state_columns())
                        .map(|c| set.state(t, c))
                        .collect(),
                );
            }
        }
        None
    }

    /// The neighbour-list skin, m.
    pub fn skin(&self) -> f64 {
        self.nlist.skin
    }

    /// Sets the neighbour-list skin (default: half the smallest sphere radius) and forces a
    /// rebuild.
    pub fn set_skin(&mut self, skin: f64) -> Result<(), RuntimeError> {
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(invalid(format!("skin must be non-negative, got {skin} m")));
        }
        let max_radius = self.spheres.radius.iter().copied().fold(0.0, f64::max);
        self.check_periodic(max_radius, skin)?;
        self.freeze_contacts();
        let builds = self.nlist.builds;
        self.nlist = NeighborList::new(skin);
        self.nlist.builds = builds;
        self.forces_stale = true;
        Ok(())
    }

    /// Number of neighbour-list builds so far.
    pub fn neighbor_rebuilds(&self) -> u64 {
        self.nlist.builds
    }

    /// Refreshes the uniform-scene fast paths: the single radius (every collision sphere has
    /// the same and no particle an exact surface), plain spheres (every collision sphere its
    /// own particle, centred on it) and the one reduced mass; checked once per neighbour-list
    /// build or change of the sphere count.
    fn uniform_paths(&mut self) {
        let now = (self.nlist.builds, self.spheres.len());
        if self.single_radius_build == Some(now) {
            return;
        }
        let on = self.single_radius_allowed;
        let s = &self.spheres;
        let r = s.radius.first().copied();
        let same = r.is_some_and(|r| s.radius.iter().all(|&x| x == r));
        let exact = self.shapes.iter().any(|sh| sh.has_surface());
        self.single_radius = r.filter(|_| same && !exact && on);
        let p = &self.particles;
        let all_exact = crate::exact::Exact::new(&self.shapes, &p.shape, &p.quat)
            .is_some_and(|e| (0..s.len()).all(|k| e.is_exact(s, k)));
        self.exact_radius = r.filter(|_| same && all_exact && on);
        self.centred_spheres = on
            && s.len() == self.particles.len()
            && s.owner.iter().enumerate().all(|(k, &o)| o as usize == k)
            && s.body_offset.iter().all(|b| *b == Vec3::ZERO);
        self.plain_spheres = on && !exact && self.centred_spheres;
        let m = self.particles.mass.first().copied();
        // The same arithmetic as `contact::pair_geom` on the same values, so the same bits.
        self.reduced_mass = m
            .filter(|&m| on && self.particles.mass.iter().all(|&x| x == m))
            .map(|m| m * m / (m + m));
        let inertia = self.particles.inertia.first().copied();
        self.uniform_body = match (m, inertia) {
            (Some(m), Some(i))
                if self.centred_spheres
                    && self.reduced_mass.is_some()
                    && self.particles.inertia.iter().all(|&x| x == i) =>
            {
                Some((m, i))
            }
            _ => None,
        };
        self.single_radius_build = Some(now);
    }

    /// Turns the uniform-scene fast paths (single radius, single exact radius, plain spheres,
    /// one reduced mass) off (or on again), to measure them against the general path or to
    /// check that both give the same bits.
    pub fn set_uniform_paths(&mut self, on: bool) {
        self.single_radius_allowed = on;
        self.single_radius_build = None;
    }

    /// Candidate pairs in the neighbour list now.
    pub fn neighbor_pairs(&self) -> usize {
        self.nlist.pairs.len()
    }

    /// What the engine's arrays take per particle, collision sphere, neighbour-list pair and
    /// contact, from the sizes of the element types it stores (see [`MemoryModel`]).
    pub fn memory_model(&self) -> MemoryModel {
        use std::mem::size_of;
        let v3 = size_of::<Vec3>() as u64;
        // Particles: id, pos, vel, quat, omega, angmom, force, torque, mass, inertia,
        // isotropic, shape, material, group, first_sphere, sphere_count; the velocity and
        // angular-velocity snapshots of the force evaluation.
        let per_particle = 8 + 7 * v3 + size_of::<Quat>() as u64 + 8 + 1 + 5 * 4 + 2 * v3;
        // Spheres: owner, body_offset, offset, pos, radius; the list's reference position;
        // the cell grid's entry during a build (cell index and sphere index).
        let per_sphere = 4 + 3 * v3 + 8 + v3 + 8;
        // A (u32, u32) pair, and its index in the overlap pass's block when it touches.
        let per_pair = 8 + 4;
        // History in two buffers (key and state columns), the force record, the touching
        // index; for exact surfaces the contact record (built in a reused buffer).
        let ns = self
            .laws
            .iter()
            .map(|l| l.state_columns())
            .max()
            .unwrap_or(0) as u64;
        let exact = if self.shapes.iter().any(|s| s.has_surface()) {
            2 * size_of::<ContactGeom>() as u64
        } else {
            0
        };
        let per_contact = 2 * (8 + 8 * ns) + 80 + 4 + exact;
        MemoryModel {
            per_particle,
            per_sphere,
            per_pair,
            per_contact,
        }
    }

    /// Overwrites the state of particle `i` (for tests and tools); the forces are re-evaluated
    /// before the next step.
    pub fn set_particle_state(
        &mut self,
        i: usize,
        pos: Vec3,
        vel: Vec3,
        omega: Vec3,
    ) -> Result<(), RuntimeError> {
        if i >= self.particles.len() {
            return Err(invalid(format!("no particle {i}")));
        }
        self.freeze_contacts();
        let p = &mut self.particles;
        p.pos[i] = self.pbox.wrap(pos);
        p.vel[i] = vel;
        p.omega[i] = omega;
        p.angmom[i] = integrate::angmom_from_omega(p.quat[i], p.inertia[i], omega);
        self.update_spheres();
        self.forces_stale = true;
        Ok(())
    }

    /// Sets the orientation (body frame → space) of particle `i`.
    pub fn set_particle_orientation(&mut self, i: usize, q: Quat) -> Result<(), RuntimeError> {
        if i >= self.particles.len() {
            return Err(invalid(format!("no particle {i}")));
        }
        self.freeze_contacts();
        let p = &mut self.particles;
        p.quat[i] = q.normalized();
        p.angmom[i] = integrate::angmom_from_omega(p.quat[i], p.inertia[i], p.omega[i]);
        self.update_spheres();
        self.forces_stale = true;
        Ok(())
    }

    fn update_spheres(&mut self) {
        let p = &self.particles;
        let s = &mut self.spheres;
        if self.centred_spheres && self.single_radius_build.is_some_and(|(_, n)| n == s.len()) {
            // Spheres centred on their particles: the offset stays the zero vector that
            // rotating it would give (exactly +0), so only the centres are copied, with the
            // same addition.
            s.pos
                .par_iter_mut()
                .zip(p.pos.par_iter())
                .with_min_len(4096)
                .for_each(|(pos, x)| *pos = *x + Vec3::ZERO);
            return;
        }
        s.offset
            .par_iter_mut()
            .zip(s.pos.par_iter_mut())
            .zip(s.owner.par_iter().zip(s.body_offset.par_iter()))
            .with_min_len(2048)
            .for_each(|((off, pos), (o, b))| {
                let o = *o as usize;
                *off = p.quat[o].rotate(*b);
                *pos = p.pos[o] + *off;
            });
    }

    /// Narrow phase, laws, force sums. With `commit`, the contact history advances (as in a
    /// step); without, the forces are evaluated and the history left as it was (LIGGGHTS does
    /// the same in its setup force evaluation).
    fn compute_forces(&mut self, commit: bool) -> Result<(), RuntimeError> {
        let rebuild = match self.moved_hint.take() {
            Some(moved) => self.nlist.needs_rebuild_moved(self.spheres.len(), moved),
            None => self.nlist.needs_rebuild(&self.spheres, &self.pbox),
        };
        if rebuild {
            let mut lap = Lap::start();
            self.nlist.build(&self.spheres, &self.pbox);
            lap.charge(&mut self.times.neighbor_s);
        }
        self.uniform_paths();
        let p = &mut self.particles;
        let world = crate::forces::World {
            spheres: &self.spheres,
            bodies: contact::Bodies {
                vel: &p.vel,
                omega: &p.omega,
                mass: &p.mass,
                material: &p.material,
            },
            pbox: &self.pbox,
            table: &self.table,
            nmat: self.nmat,
            walls: &self.walls,
            nlist: &self.nlist,
            laws: &self.laws,
            dt: self.dt,
            exact: crate::exact::Exact::new(&self.shapes, &p.shape, &p.quat),
            single_radius: self.single_radius,
            plain: self.plain_spheres,
            reduced_mass: self.reduced_mass,
            exact_radius: self.exact_radius,
        };
        let sums = crate::forces::Sums {
            force: &mut p.force,
            torque: &mut p.torque,
            wall_force: &mut self.wall_force,
            cleared: std::mem::take(&mut self.forces_cleared),
        };
        let out = self.forces.evaluate(&world, &mut self.sets, sums, commit);
        let max_ratio = out.max_ratio;
        let bad = out.non_finite;
        self.last = out;
        self.contacts.clear();
        self.contacts_live = true;
        self.snap_valid = false;
        self.forces_stale = false;
        self.max_ratio_seen = self.max_ratio_seen.max(max_ratio);
        if let Some(i) = bad {
            return Err(RuntimeError::Unstable {
                step: self.steps,
                time: self.time,
                what: crate::monitor::Instability::NonFiniteForce {
                    particle: self.particles.id[i],
                },
            });
        }
        if max_ratio > MAX_OVERLAP_RATIO {
            return Err(RuntimeError::Unstable {
                step: self.steps,
                time: self.time,
                what: crate::monitor::Instability::Overlap { ratio: max_ratio },
            });
        }
        Ok(())
    }

    fn apply_events(&mut self) {
        let horizon = self.time + 0.5 * self.dt;
        while self.next_event < self.schedule.events.len()
            && self.schedule.events[self.next_event].time <= horizon
        {
            let ev = &self.schedule.events[self.next_event];
            self.walls_version += 1;
            match ev.action {
                EventAction::RemoveWall(w) => self.walls[self.box_walls + w].active = false,
                EventAction::StartMotion(w) => {
                    let wall = &mut self.walls[self.box_walls + w];
                    wall.moving = wall.motion.is_some();
                }
                EventAction::StopMotion(w) => self.walls[self.box_walls + w].moving = false,
            }
            self.next_event += 1;
        }
        for w in &mut self.walls {
            if let Some(t) = w.remove_at {
                if w.active && t <= horizon {
                    w.active = false;
                    self.walls_version += 1;
                }
            }
        }
    }

    fn pour(&mut self) {
        for k in 0..self.pours.len() {
            let due = {
                let pr = &self.pours[k];
                if self.time + 0.5 * self.dt < pr.start || pr.inserted >= pr.count {
                    continue;
                }
                let n = ((self.time - pr.start).max(0.0) * pr.rate).floor() as u64 + 1;
                n.min(pr.count) - pr.inserted
            };
            if due == 0 {
                continue;
            }
            let g = self.pours[k].group;
            let region = self.pours[k].region;
            let shape = self.particles_shape_of_group(g);
            let Some((shape, material)) = shape else {
                continue;
            };
            let rb = self.shapes[shape].bounding_radius;
            // Occupancy of the particles near the region only.
            let mut occ = Occupancy::new(self.max_bounding_radius.max(rb));
            let reach = 2.0 * self.max_bounding_radius.max(rb);
            for (i, x) in self.particles.pos.iter().enumerate() {
                let inside = (0..3)
                    .all(|a| x.get(a) > region.min[a] - reach && x.get(a) < region.max[a] + reach);
                if inside {
                    let r = self.shapes[self.particles.shape[i] as usize].bounding_radius;
                    occ.insert(*x, r);
                }
            }
            for _ in 0..due {
                let mut rng = self.pours[k].rng.clone();
                let found = {
                    let blocked = |p: Vec3, r: f64| self.wall_blocks(p, r);
                    placement::random_free_position(&region, rb, &occ, &mut rng, 1000, &blocked)
                };
                self.pours[k].rng = rng;
                let Some(pos) = found else {
                    // The region is full now; try again at the next step.
                    break;
                };
                occ.insert(pos, rb);
                let src = &mut self.sources[g];
                let np = NewParticle {
                    pos,
                    vel: self.pours[k].velocity + src.vel.draw(),
                    omega: src.omega.draw(),
                    orientation: src.orientation.draw(),
                };
                self.push_particle(g, shape, material, np);
                self.pours[k].inserted += 1;
            }
        }
    }

    fn particles_shape_of_group(&self, g: usize) -> Option<(usize, usize)> {
        self.group_shapes.get(g).copied()
    }

    /// Advances the system by one time step.
    pub fn step(&mut self) -> Result<(), RuntimeError> {
        self.step_n(1)
    }

    /// `n` steps as a run takes them: each step's closing half kick folded into the next
    /// one's kick and drift (`Simulation::advance`), the last one's applied at the end.
    /// The bits of `n` calls of [`Simulation::step`], with one pass over the particles per
    /// step less: what `dem bench` times, so that it measures the stepping of `dem run`.
    pub fn step_n(&mut self, n: u64) -> Result<(), RuntimeError> {
        for _ in 0..n {
            self.advance()?;
        }
        let mut lap = Lap::start();
        self.settle_kick();
        lap.charge(&mut self.times.integrate_s);
        Ok(())
    }

    /// Applies the closing half kick of the last step if [`Simulation::advance`] left it
    /// pending: afterwards velocities and angular velocities are those at the step's end.
    fn settle_kick(&mut self) {
        if !std::mem::take(&mut self.kick_pending) {
            return;
        }
        // The velocities the forces were evaluated with stay available for `contacts()`.
        integrate::kick_keep(
            &mut self.particles,
            self.gravity,
            0.5 * self.dt,
            &mut self.snap_vel,
            &mut self.snap_omega,
        );
        self.snap_valid = true;
    }

    /// [`Simulation::step`] without its closing half kick, which stays pending: the next
    /// step's kick and drift apply it first (the same additions from the same forces, so the
    /// same bits), unless something that reads or changes the state settles it before. *Why:*
    /// the half kick on its own was a pass over every particle's velocities, momenta, forces
    /// and torques (3–4 % of a sphere run); folded into the next pass, the particles stream
    /// through memory once per step. Only a run (`run_inner`) steps this way: it knows which
    /// steps output, record or check the state, and settles the kick there.
    fn advance(&mut self) -> Result<(), RuntimeError> {
        // Hints of an earlier step that ended in an error are stale.
        self.moved_hint = None;
        self.outside_hint = None;
        self.apply_events();
        self.pour();
        // Events and pouring go to no phase (`other`); the force evaluations time themselves.
        let mut lap = Lap::start();
        if self.forces_stale {
            // The forces change: the pending half kick takes the old ones.
            self.settle_kick();
            lap.charge(&mut self.times.integrate_s);
            self.compute_forces(false)?;
            lap.restart();
        }
        let pre = std::mem::take(&mut self.kick_pending);
        let h = 0.5 * self.dt;
        let periodic = self.pbox.periodic.iter().any(|&b| b);
        let n = self.spheres.len();
        // Particles each with one collision sphere at its centre in a closed box (plain
        // spheres, or exact bodies): the kick, the drift, the sphere update and the rebuild
        // and lost-particle checks in one pass (the checks' answers kept for later in this
        // step); plain spheres through their own lanes.
        let fused = self.centred_spheres
            && !periodic
            && self.single_radius_build.is_some_and(|(_, m)| m == n)
            && n == self.particles.len()
            && self.nlist.reference().len() == n;
        if fused {
            let (lo, hi) = self.lost_bounds();
            let skin = self.nlist.skin;
            let spheres = integrate::PlainSpheres {
                pos: &mut self.spheres.pos,
                reference: self.nlist.reference(),
                limit2: 0.25 * skin * skin,
                lo,
                hi,
                uniform: self.uniform_body,
                clear: self.plain_spheres,
            };
            let (p, g, steps) = (&mut self.particles, self.gravity, (h, self.dt, pre));
            self.forces_cleared = self.plain_spheres;
            let (moved, out) = if self.plain_spheres {
                integrate::kick_drift_plain(p, g, steps, spheres)
            } else {
                integrate::kick_drift_centred(p, g, steps, spheres)
            };
            self.moved_hint = Some(moved);
            self.outside_hint = Some(out);
        } else {
            integrate::kick_drift(&mut self.particles, self.gravity, h, self.dt, pre);
        }
        lap.charge(&mut self.times.integrate_s);
        for w in &mut self.walls {
            if w.moving && w.motion.is_some() {
                w.advance(self.dt);
                self.walls_version += 1;
            }
        }
        lap.restart();
        if periodic {
            let pbox = self.pbox;
            self.particles
                .pos
                .par_iter_mut()
                .with_min_len(4096)
                .for_each(|x| *x = pbox.wrap(*x));
        }
        if !fused {
            self.update_spheres();
        }
        self.steps += 1;
        self.time = self.steps as f64 * self.dt;
        lap.charge(&mut self.times.integrate_s);
        self.compute_forces(true)?;
        // Until settled, the velocities are the ones the forces were evaluated with (what
        // `contacts()` reads then); the removal of lost particles keeps each particle's force
        // with it.
        self.kick_pending = true;
        let mut lap = Lap::start();
        self.remove_lost();
        lap.charge(&mut self.times.integrate_s);
        Ok(())
    }

    /// The bounds outside which a particle is lost: the box, infinite along periodic axes
    /// (so that the test is branch-free).
    fn lost_bounds(&self) -> (Vec3, Vec3) {
        let pb = self.pbox;
        let bound = |a: usize, v: f64, open: f64| if pb.periodic[a] { open } else { v };
        let lo = Vec3::new(
            bound(0, pb.min.x, f64::NEG_INFINITY),
            bound(1, pb.min.y, f64::NEG_INFINITY),
            bound(2, pb.min.z, f64::NEG_INFINITY),
        );
        let hi = Vec3::new(
            bound(0, pb.max.x, f64::INFINITY),
            bound(1, pb.max.y, f64::INFINITY),
            bound(2, pb.max.z, f64::INFINITY),
        );
        (lo, hi)
    }

    /// Removes the particles whose centre left the box along a non-periodic axis, records
    /// them, and compacts every per-particle and per-sphere array (in order, so contact keys
    /// map monotonically and keep their history).
    fn remove_lost(&mut self) {
        // The drift of plain spheres has looked already.
        if self.outside_hint.take() == Some(false) {
            return;
        }
        let (lo, hi) = self.lost_bounds();
        let outside = |x: &Vec3| integrate::outside(*x, lo, hi);
        let any_out = self
            .particles
            .pos
            .par_chunks(4096)
            .any(|c| c.iter().fold(false, |acc, x| acc | outside(x)));
        if !any_out {
            return;
        }
        self.freeze_contacts();
        let p = &self.particles;
        let keep: Vec<bool> = p.pos.iter().map(|x| !outside(x)).collect();
        for (i, k) in keep.iter().enumerate() {
            if !k {
                self.lost_count += 1;
                if self.lost.len() < MAX_LOST_RECORDS {
                    self.lost.push(LostParticle {
                        id: p.id[i],
                        step: self.steps,
                        time: self.time,
                        position: p.pos[i].to_array(),
                    });
                }
            }
        }
        let keep_sphere: Vec<bool> = self
            .spheres
            .owner
            .iter()
            .map(|&o| keep[o as usize])
            .collect();
        let index_map = |keep: &[bool]| -> Vec<u32> {
            let mut next = 0u32;
            keep.iter()
                .map(|&k| {
                    if k {
                        next += 1;
                        next - 1
                    } else {
                        u32::MAX
                    }
                })
                .collect()
        };
        let pmap = index_map(&keep);
        let smap = index_map(&keep_sphere);
        let p = &mut self.particles;
        compact(&mut p.id, &keep);
        compact(&mut p.pos, &keep);
        compact(&mut p.vel, &keep);
        compact(&mut p.quat, &keep);
        compact(&mut p.omega, &keep);
        compact(&mut p.angmom, &keep);
        compact(&mut p.force, &keep);
        compact(&mut p.torque, &keep);
        compact(&mut p.mass, &keep);
        compact(&mut p.inertia, &keep);
        compact(&mut p.isotropic, &keep);
        compact(&mut p.shape, &keep);
        compact(&mut p.material, &keep);
        compact(&mut p.group, &keep);
        compact(&mut p.sphere_count, &keep);
        p.first_sphere.clear();
        let mut first = 0u32;
        for c in &p.sphere_count {
            p.first_sphere.push(first);
            first += c;
        }
        let s = &mut self.spheres;
        compact(&mut s.owner, &keep_sphere);
        compact(&mut s.body_offset, &keep_sphere);
        compact(&mut s.offset, &keep_sphere);
        compact(&mut s.pos, &keep_sphere);
        compact(&mut s.radius, &keep_sphere);
        for o in s.owner.iter_mut() {
            *o = pmap[*o as usize];
        }
        let sm = |i: u64| -> Option<u64> {
            match smap.get(i as usize) {
                Some(&m) if m != u32::MAX => Some(m as u64),
                _ => None,
            }
        };
        let remap = |key: u64| -> Option<u64> {
            if key & contact::WALL_KEY_BIT == 0 {
                // A pair with an exact body keeps its marker bit (see `exact::pair_key`).
                let exact = key & crate::exact::EXACT_KEY_BIT;
                let k = key & !crate::exact::EXACT_KEY_BIT;
                Some(exact | sm(k >> 32)? << 32 | sm(k & 0xFFFF_FFFF)?)
            } else {
                let wall = ((key >> 52) & 0x7FF) as usize;
                let s = sm((key >> 20) & 0xFFFF_FFFF)? as u32;
                Some(contact::wall_key(wall, s, (key & 0xF_FFFF) as u32))
            }
        };
        self.sets = self.sets.iter().map(|set| set.remap(remap)).collect();
        self.forces.remap_warm_starts(remap);
        self.contacts.retain_mut(|c| match remap(c.key) {
            Some(k) => {
                c.key = k;
                c.a = smap[c.a as usize];
                if !c.wall {
                    c.b = smap[c.b as usize];
                }
                true
            }
            None => false,
        });
        self.nlist.invalidate();
    }

    /// Solid fraction of the bed's core, the usual measure of a packing away from its walls
    /// and free surface: the particles' volume inside the core (each clipped to it, see
    /// [`crate::packing`]: counting whole particles by their centres is biased where they
    /// form layers at the walls and floor), over the core's volume. The core is the domain's
    /// footprint less one largest particle diameter D at each side, from D above the floor
    /// (the domain's lowest z) to D below the bed's top, taken as twice the mean centre height
    /// above the floor (exact for a uniform bed). `None` when the core is empty.
    pub fn packing_fraction(&self) -> Option<f64> {
        use crate::packing::{fraction_inside, Solid};
        let p = &self.particles;
        if p.is_empty() {
            return None;
        }
        let d = 2.0 * self.max_bounding_radius;
        let (lo, hi) = (self.pbox.min, self.pbox.max);
        let mean_z = p.pos.iter().map(|x| x.z).sum::<f64>() / p.len() as f64;
        let top = lo.z + 2.0 * (mean_z - lo.z);
        let (a, b) = (
            Vec3::new(lo.x + d, lo.y + d, lo.z + d),
            Vec3::new(hi.x - d, hi.y - d, top - d),
        );
        if a.x >= b.x || a.y >= b.y || a.z >= b.z {
            return None;
        }
        // Each body's share in parallel, summed in particle order: a parallel sum's order
        // depends on how the work was split, and its last bits with it.
        let shares: Vec<f64> = (0..p.len())
            .into_par_iter()
            .map(|i| {
                let sh = self.shapes.get(p.shape[i] as usize);
                let body = match sh {
                    Some(ShapeInfo {
                        exact: Some(sq), ..
                    }) => Solid::Superquadric(sq),
                    Some(ShapeInfo { poly: Some(pt), .. }) => Solid::Poly(pt),
                    Some(sh) if sh.spheres.len() == 1 && sh.spheres[0].0 == Vec3::ZERO => {
                        Solid::Sphere(sh.spheres[0].1)
                    }
                    Some(sh) => Solid::Spheres(&sh.spheres),
                    // Not reached (every particle has a shape): counted by its centre.
                    None => Solid::Sphere(0.0),
                };
                let f = fraction_inside(body, p.pos[i], p.quat[i], a, b);
                f * p.mass[i] / self.densities[p.material[i] as usize]
            })
            .collect();
        let solid: f64 = shares.iter().sum();
        Some(solid / ((b.x - a.x) * (b.y - a.y) * (b.z - a.z)))
    }

    /// Instantaneous quantities (energies, contacts, heights …).
    pub fn stats(&self) -> Stats {
        let p = &self.particles;
        let n = p.len();
        let mut s = Stats {
            time: self.time,
            step: self.steps,
            particles: n,
            max_height: if n == 0 { 0.0 } else { f64::NEG_INFINITY },
            ..Stats::default()
        };
        let mut vmax2: f64 = 0.0;
        let mut zsum = 0.0;
        // Over slices of one length, with no call per particle (as in `scan_state`); the
        // sums in particle order.
        let (inertia, iso, angmom) = (&p.inertia[..n], &p.isotropic[..n], &p.angmom[..n]);
        let (pos, vel, omega, mass) = (&p.pos[..n], &p.vel[..n], &p.omega[..n], &p.mass[..n]);
        for i in 0..n {
            let (m, x, w) = (mass[i], pos[i], omega[i]);
            let v2 = vel[i].norm2();
            let l = crate::particles::momentum_of(iso[i], w, inertia[i], angmom[i]);
            s.kinetic_energy += 0.5 * m * v2;
            s.rotational_energy += 0.5 * w.dot(l);
            s.potential_energy -= m * self.gravity.dot(x);
            vmax2 = vmax2.max(v2);
            s.max_height = s.max_height.max(x.z);
            zsum += x.z;
        }
        s.max_velocity = vmax2.sqrt();
        s.mean_height = if n == 0 { 0.0 } else { zsum / n as f64 };
        if self.contacts_live {
            s.contacts = self.last.pair_contacts;
            s.wall_contacts = self.last.wall_contacts;
            s.max_overlap_ratio = self.last.max_ratio;
        } else {
            for c in &self.contacts {
                if c.wall {
                    s.wall_contacts += 1;
                } else {
                    s.contacts += 1;
                }
                s.max_overlap_ratio = s.max_overlap_ratio.max(c.ratio);
            }
        }
        s.mean_coordination = if n == 0 {
            0.0
        } else {
            2.0 * s.contacts as f64 / n as f64
        };
        s.wall_force_z = self.wall_force.iter().map(|f| f.z).sum();
        s
    }

    /// Runs the scene's schedule from the current time to its end (or `max_steps`), with its
    /// events and outputs, on `opts.threads` threads. `progress` is called about a hundred
    /// times over the run and at the end.
    pub fn run_schedule(
        &mut self,
        opts: &RunOptions,
        progress: &mut (dyn FnMut(&Progress) + Send),
    ) -> Result<RunSummary, RuntimeError> {
        let mut builder = rayon::ThreadPoolBuilder::new();
        if opts.threads > 0 {
            builder = builder.num_threads(opts.threads);
        }
        let pool = builder
            .build()
            .map_err(|e| RuntimeError::Options(format!("cannot start worker threads: {e}")))?;
        let threads = pool.current_num_threads();
        pool.install(|| {
            let out = self.run_inner(opts, threads, progress);
            // A run that ends in an error leaves no half kick pending either.
            self.settle_kick();
            out
        })
    }

    fn walls_view(&self) -> WallsView<'_> {
        WallsView {
            walls: &self.walls,
            box_walls: self.box_walls,
            min: self.pbox.min,
            max: self.pbox.max,
            version: self.walls_version,
        }
    }

    fn make_slots(&self) -> Result<Vec<OutputSlot>, RuntimeError> {
        self.schedule
            .outputs
            .iter()
            .map(|o| {
                let kind = match &o.kind {
                    OutputKind::Vtk { path } => SlotKind::Vtk(VtkSeries::new(path)),
                    OutputKind::Record { quantities, path } => {
                        SlotKind::Csv(CsvRecord::create(path, quantities)?)
                    }
                    OutputKind::Checkpoint { path } => SlotKind::Checkpoint {
                        path: path.clone(),
                        written: false,
                    },
                };
                Ok(OutputSlot {
                    every: o.every,
                    next: self.time,
                    kind,
                })
            })
            .collect()
    }

    /// Where a checkpoint goes when a run stops early: the path of the schedule's first
    /// `checkpoint` output (with `.ckpt`), else `restart.ckpt`, under `out_dir`.
    pub fn default_checkpoint_path(&self, out_dir: &Path) -> PathBuf {
        let prefix = self
            .schedule
            .outputs
            .iter()
            .find_map(|o| match &o.kind {
                OutputKind::Checkpoint { path } => Some(path.as_str()),
                _ => None,
            })
            .unwrap_or("restart");
        out_dir.join(format!("{prefix}.ckpt"))
    }

    /// Writes the outputs that are due now (checkpoints last, so that they record the other
    /// outputs as done); `force_frames` also writes a VTK frame for every series that has
    /// none at this time (the final frame of an interrupted run).
    fn write_outputs(
        &mut self,
        dir: &Path,
        force_frames: bool,
        files: &mut usize,
    ) -> Result<(), RuntimeError> {
        if force_frames || self.outputs_due() {
            self.settle_kick();
        }
        let horizon = self.time + 0.5 * self.dt;
        let mut slots = self.outputs.take().unwrap_or_default();
        let mut checkpoints: Vec<PathBuf> = Vec::new();
        let mut stats: Option<Stats> = None;
        let result = (|| -> Result<(), RuntimeError> {
            for slot in slots.iter_mut() {
                let due = slot.next <= horizon;
                match &mut slot.kind {
                    SlotKind::Vtk(v) => {
                        let fresh = v.last_time() == Some(self.time);
                        if due || (force_frames && !fresh) {
                            *files += v.write_frame(
                                dir,
                                self.time,
                                &self.particles,
                                &self.spheres,
                                &self.shapes,
                                &self.walls_view(),
                            )?;
                        }
                    }
                    SlotKind::Csv(c) if due => {
                        let st = *stats.get_or_insert_with(|| self.stats());
                        if c.write(dir, &st)? {
                            *files += 1;
                        }
                    }
                    SlotKind::Checkpoint { path, written } if due => {
                        checkpoints.push(dir.join(format!("{path}.ckpt")));
                        if !*written {
                            *written = true;
                            *files += 1;
                        }
                    }
                    _ => {}
                }
                while slot.next <= horizon {
                    slot.next += slot.every;
                }
            }
            Ok(())
        })();
        self.outputs = Some(slots);
        result?;
        for path in checkpoints {
            self.write_checkpoint_to(dir, &path)?;
        }
        Ok(())
    }

    /// Rewrites every CSV record whose file lags behind.
    fn flush_records(&mut self, dir: &Path) -> Result<(), RuntimeError> {
        for slot in self.outputs.iter_mut().flatten() {
            if let SlotKind::Csv(c) = &mut slot.kind {
                c.flush(dir)?;
            }
        }
        Ok(())
    }

    fn write_checkpoint_to(&mut self, dir: &Path, path: &Path) -> Result<(), RuntimeError> {
        self.flush_records(dir)?;
        self.write_checkpoint(path)
    }

    fn run_inner(
        &mut self,
        opts: &RunOptions,
        threads: usize,
        progress: &mut (dyn FnMut(&Progress) + Send),
    ) -> Result<RunSummary, RuntimeError> {
        std::fs::create_dir_all(&opts.out_dir)
            .map_err(|e| RuntimeError::io("cannot create output folder", &opts.out_dir, e))?;
        if self.outputs.is_none() {
            self.outputs = Some(self.make_slots()?);
        }
        let end = self.schedule.end_time;
        let remaining =
            |sim: &Simulation| ((end - sim.time) / sim.dt - 1e-6).ceil().max(0.0) as u64;
        let mut total = remaining(self);
        if let Some(m) = opts.max_steps {
            total = total.min(m);
        }
        let report_every = (total / 100).max(1);
        let builds0 = self.nlist.builds;
        let start_step = self.steps;
        self.max_ratio_seen = 0.0;
        let mut failure: Option<crate::monitor::Failure> = None;
        if self.forces_stale {
            if let Err(e) = self.compute_forces(false) {
                failure = Some(unstable(e)?);
            }
        }
        let start_ratio = self.max_ratio_seen;
        let stop_requested = || opts.stop.as_ref().is_some_and(|f| f.load(Ordering::SeqCst));
        let times0 = self.phase_times();
        let t0 = Instant::now();
        let mut lap = Lap::start();
        let mut files = 0usize;
        let mut done = 0u64;
        let mut interrupted = false;
        let mut watch = crate::monitor::EnergyWatch::new(
            self.mechanical_energy(),
            self.particles.len(),
            !self.energy_is_bounded(),
        );
        let mut lost_seen = self.lost_count;
        while failure.is_none() {
            // Checked before outputs, so that a runaway or non-finite state never reaches a file;
            // the overlap every step (the force evaluation tracks it), the rest at intervals.
            let full = done.is_multiple_of(crate::monitor::CHECK_EVERY) || self.outputs_due();
            if full {
                self.settle_kick();
                lap.charge(&mut self.times.integrate_s);
            }
            if let Some(what) = self.monitor(full, &mut watch, &mut lost_seen) {
                failure = Some(
                    crate::monitor::Failure::new(what, self.steps, self.time)
                        .with_start_overlap(start_ratio),
                );
                break;
            }
            self.write_outputs(&opts.out_dir, false, &mut files)?;
            lap.charge(&mut self.times.output_s);
            if done == total {
                break;
            }
            if stop_requested() {
                interrupted = true;
                break;
            }
            if let Err(e) = self.advance() {
                failure = Some(unstable(e)?);
                break;
            }
            lap.restart();
            done += 1;
            if done.is_multiple_of(report_every) || done == total {
                self.settle_kick();
                lap.charge(&mut self.times.integrate_s);
                let st = self.stats();
                progress(&Progress {
                    step: done,
                    total_steps: total,
                    time: self.time,
                    end_time: end,
                    particles: st.particles,
                    contacts: st.contacts,
                    kinetic_energy: st.kinetic_energy,
                    lost: self.lost_count,
                });
                lap.charge(&mut self.times.output_s);
            }
        }
        lap.restart();
        self.settle_kick();
        lap.charge(&mut self.times.integrate_s);
        if failure.is_none() {
            if let Some(what) = self.monitor(true, &mut watch, &mut lost_seen) {
                failure = Some(
                    crate::monitor::Failure::new(what, self.steps, self.time)
                        .with_start_overlap(start_ratio),
                );
            }
        }
        // After a non-finite value (a position, or a force a frame would show) the frame at
        // the last output time is the last good one: no frame with NaN is written.
        let finite = !matches!(
            failure.as_ref().map(|f| &f.what),
            Some(
                crate::monitor::Instability::NonFinite { .. }
                    | crate::monitor::Instability::NonFiniteForce { .. }
            )
        );
        // The last frame of an interrupted or unstable run (never one holding NaN).
        if interrupted || (failure.is_some() && finite) {
            self.write_outputs(&opts.out_dir, true, &mut files)?;
        }
        self.flush_records(&opts.out_dir)?;
        let early = remaining(self) > 0;
        let checkpoint =
            if failure.is_none() && (interrupted || (early && opts.checkpoint_at_steps_limit)) {
                let path = self.default_checkpoint_path(&opts.out_dir);
                self.write_checkpoint(&path)?;
                files += 1;
                Some(path.to_string_lossy().into_owned())
            } else {
                None
            };
        // Charged before the wall time is read: every timed interval lies within it.
        lap.charge(&mut self.times.output_s);
        let wall = t0.elapsed().as_secs_f64();
        let time_by_phase = self.phase_times().since(&times0, wall);
        let st = self.stats();
        Ok(RunSummary {
            case: self.name.clone(),
            status: match &failure {
                Some(f) => format!("unstable: {}", f.what.cause()),
                None if interrupted => "interrupted".into(),
                None => "ok".into(),
            },
            particles: st.particles,
            steps: done,
            simulated_time_s: self.time,
            wall_time_s: wall,
            threads,
            particle_steps_per_s: if wall > 0.0 {
                st.particles as f64 * done as f64 / wall
            } else {
                0.0
            },
            contacts_final: st.contacts,
            wall_contacts_final: st.wall_contacts,
            kinetic_energy_final_j: st.kinetic_energy,
            max_overlap_ratio: self.max_ratio_seen,
            max_height_final_m: st.max_height,
            packing_fraction: self.packing_fraction(),
            neighbor_rebuilds: self.nlist.builds - builds0,
            files_written: files,
            start_step,
            lost_particles: self.lost_count,
            lost: self.lost.clone(),
            checkpoint,
            instability: failure,
            time_by_phase,
        })
    }

    /// Seconds spent so far in each timed phase, over every run and step of this simulation
    /// (`other_s` is left at zero: only a run's wall time defines it).
    pub fn phase_times(&self) -> PhaseTimes {
        let (e, f) = (&self.times, &self.forces.times);
        PhaseTimes {
            integrate_s: e.integrate_s,
            neighbor_s: e.neighbor_s,
            pairs_s: f.pairs_s,
            exact_s: f.exact_s,
            walls_s: f.walls_s,
            laws_s: f.laws_s,
            sums_s: f.sums_s,
            output_s: e.output_s,
            other_s: 0.0,
        }
    }

    /// Kinetic, rotational and potential energy, the last above the domain's lowest corner
    /// along gravity (so it is never negative in a closed domain), J. Summed in blocks of
    /// [`SCAN_BLOCK`] particles, the blocks in order: the same value on any number of threads.
    pub fn mechanical_energy(&self) -> f64 {
        self.scan_state().1
    }

    /// The first particle with a non-finite position, velocity or angular velocity, and the
    /// mechanical energy ([`Simulation::mechanical_energy`]): one parallel pass for both.
    /// *Why one pass:* the monitors' full check runs every [`crate::monitor::CHECK_EVERY`]
    /// steps, and its two serial passes were about 1 % of S1 on two threads.
    fn scan_state(&self) -> (Option<usize>, f64) {
        let g = self.gravity;
        let (lo, hi) = (self.pbox.min, self.pbox.max);
        let mut floor = f64::INFINITY;
        for k in 0..8 {
            let c = Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            floor = floor.min(-g.dot(c));
        }
        let p = &self.particles;
        let n = p.len();
        let blocks: Vec<(Option<usize>, f64)> = (0..n.div_ceil(SCAN_BLOCK))
            .into_par_iter()
            .map(|b| {
                let r = b * SCAN_BLOCK..((b + 1) * SCAN_BLOCK).min(n);
                let (pos, vel, omega) = (&p.pos[r.clone()], &p.vel[r.clone()], &p.omega[r.clone()]);
                let (mass, inertia) = (&p.mass[r.clone()], &p.inertia[r.clone()]);
                let (iso, angmom) = (&p.isotropic[r.clone()], &p.angmom[r.clone()]);
                // Over slices of one length, the finiteness as one flag (`&`, no branch), and
                // the first non-finite particle looked up only when there is one. *Why:*
                // indexed, with a call per particle for its momentum, the pass took 20 ns a
                // particle (`examples/monitor_cost`), 1.5 % of an S1d step.
                let (mut finite, mut e) = (true, 0.0);
                for k in 0..pos.len() {
                    let (x, v, w, m) = (pos[k], vel[k], omega[k], mass[k]);
                    finite &= x.is_finite() & v.is_finite() & w.is_finite();
                    let l = crate::particles::momentum_of(iso[k], w, inertia[k], angmom[k]);
                    e += 0.5 * m * v.norm2() + 0.5 * w.dot(l) + m * (-g.dot(x) - floor);
                }
                let bad = (!finite).then(|| {
                    (0..pos.len())
                        .position(|k| {
                            !(pos[k].is_finite() && vel[k].is_finite() && omega[k].is_finite())
                        })
                        .map_or(r.start, |k| r.start + k)
                });
                (bad, e)
            })
            .collect();
        blocks
            .iter()
            .fold((None, 0.0), |(bad, e), &(b, eb)| (bad.or(b), e + eb))
    }

    /// Whether the mechanical energy can only fall: no wall moves (a moving wall does work),
    /// and gravity has no component along a periodic axis (the potential would be unbounded).
    pub fn energy_is_bounded(&self) -> bool {
        let g = self.gravity;
        let along_periodic = (0..3).any(|a| self.pbox.periodic[a] && g.get(a) != 0.0);
        !along_periodic && !self.walls.iter().any(|w| w.motion.is_some())
    }

    fn outputs_due(&self) -> bool {
        let horizon = self.time + 0.5 * self.dt;
        self.outputs.iter().flatten().any(|s| s.next <= horizon)
    }

    /// Runs the stability monitors once (see [`crate::monitor`]).
    /// With `full` false only the overlap, which costs nothing.
    fn monitor(
        &self,
        full: bool,
        watch: &mut crate::monitor::EnergyWatch,
        lost_seen: &mut u64,
    ) -> Option<crate::monitor::Instability> {
        use crate::monitor::{Instability, OVERLAP_LIMIT};
        let p = &self.particles;
        let (bad, energy) = if full { self.scan_state() } else { (None, 0.0) };
        if let Some(i) = bad {
            return Some(Instability::NonFinite { particle: p.id[i] });
        }
        if self.max_ratio_seen > OVERLAP_LIMIT {
            return Some(Instability::Overlap {
                ratio: self.max_ratio_seen,
            });
        }
        if !full {
            return None;
        }
        if self.lost_count > *lost_seen {
            let new = self.lost_count - *lost_seen;
            let first = (*lost_seen as usize).min(self.lost.len().saturating_sub(1));
            *lost_seen = self.lost_count;
            if self.box_walls > 0 {
                if let Some(l) = self.lost.get(first) {
                    return Some(Instability::Leak {
                        count: new,
                        particle: l.id,
                        position: l.position,
                    });
                }
            }
        }
        watch.check(energy, p.len())
    }

    /// The largest overlap over radius of any force evaluation since the run began (or
    /// since the simulation was built, outside `run_schedule`), the start included.
    pub fn max_overlap_seen(&self) -> f64 {
        self.max_ratio_seen
    }

    /// Particles lost so far (left the domain and removed).
    pub fn lost_particles(&self) -> (u64, &[LostParticle]) {
        (self.lost_count, &self.lost)
    }

    /// Builds the simulation of `scene` as [`Simulation::new`] does, then continues from the
    /// checkpoint at `path`, which must have been written for the same scene and time step.
    pub fn resume(
        scene: &Scene,
        laws: Vec<ContactLaw>,
        dt: f64,
        base_dir: &Path,
        path: &Path,
    ) -> Result<Simulation, RuntimeError> {
        let mut sim = Simulation::new(scene, laws, dt, base_dir)?;
        sim.load_checkpoint(path)?;
        Ok(sim)
    }

    /// Writes a checkpoint of the whole state to `path` (atomically: a temporary file and a
    /// rename).
    pub fn write_checkpoint(&self, path: &Path) -> Result<(), RuntimeError> {
        debug_assert!(!self.kick_pending, "a checkpoint of a half-kicked state");
        let mut w = Writer::new();
        w.u64(self.fingerprint.hash);
        w.str(&self.fingerprint.text);
        w.f64(self.dt);
        w.f64(self.time);
        w.u64(self.steps);
        w.u64(self.next_event as u64);
        w.bool(self.forces_stale);
        w.f64(self.max_ratio_seen);
        w.f64(self.nlist.skin);
        w.u64(self.next_id);
        w.u64(self.walls_version);
        w.u64(self.lost_count);
        w.seq(&self.lost, |w, l| {
            w.u64(l.id);
            w.u64(l.step);
            w.f64(l.time);
            w.vec3(Vec3::from_array(l.position));
        });
        w.seq(&self.walls, |w, wall| {
            match &wall.geom {
                WallGeom::Plane { point, normal } => {
                    w.u8(0);
                    w.vec3(*point);
                    w.vec3(*normal);
                }
                WallGeom::Cylinder { center, axis, .. } => {
                    w.u8(1);
                    w.vec3(*center);
                    w.vec3(*axis);
                }
                WallGeom::Mesh {
                    rotation, origin, ..
                } => {
                    w.u8(2);
                    w.quat(*rotation);
                    w.vec3(*origin);
                }
            }
            w.bool(wall.moving);
            w.bool(wall.active);
        });
        w.seq(&self.wall_force, |w, f| w.vec3(*f));
        w.seq(&self.pours, |w, pr| {
            for x in pr.rng.state() {
                w.u64(x);
            }
            w.u64(pr.inserted);
        });
        w.seq(&self.sources, |w, src| {
            for st in [
                src.vel.rng_state(),
                src.omega.rng_state(),
                src.orientation.rng_state(),
            ] {
                for x in st {
                    w.u64(x);
                }
            }
        });
        let p = &self.particles;
        w.seq(&p.id, |w, v| w.u64(*v));
        // The momenta as they are, isotropic bodies' included (not kept while integrating).
        let angmom: Vec<Vec3> = (0..p.len()).map(|i| p.angular_momentum(i)).collect();
        for col in [
            &p.pos, &p.vel, &p.omega, &angmom, &p.force, &p.torque, &p.inertia,
        ] {
            w.seq(col, |w, v| w.vec3(*v));
        }
        w.seq(&p.quat, |w, q| w.quat(*q));
        w.seq(&p.mass, |w, v| w.f64(*v));
        w.seq(&p.isotropic, |w, v| w.bool(*v));
        for col in [
            &p.shape,
            &p.material,
            &p.group,
            &p.first_sphere,
            &p.sphere_count,
        ] {
            w.seq(col, |w, v| w.u32(*v));
        }
        let s = &self.spheres;
        w.seq(&s.owner, |w, v| w.u32(*v));
        for col in [&s.body_offset, &s.offset, &s.pos] {
            w.seq(col, |w, v| w.vec3(*v));
        }
        w.seq(&s.radius, |w, v| w.f64(*v));
        w.seq(&self.sets, |w, set| {
            w.u64(set.state_columns() as u64);
            w.seq(&set.keys, |w, k| w.u64(*k));
            w.seq(set.raw(), |w, v| w.f64(*v));
        });
        w.seq(&self.contacts(), |w, c| {
            w.u64(c.key);
            w.u32(c.a);
            w.u32(c.b);
            w.bool(c.wall);
            w.u32(c.interaction);
            for v in [c.overlap, c.overlap_rate] {
                w.f64(v);
            }
            for v in [c.normal, c.tangential_velocity, c.relative_angular_velocity] {
                w.vec3(v);
            }
            for v in [c.reduced_radius, c.reduced_mass, c.young_eff, c.shear_eff] {
                w.f64(v);
            }
            w.vec3(c.lever_a);
            w.vec3(c.lever_b);
            w.f64(c.ratio);
            w.f64(c.overlap_volume);
            w.f64(c.contact_area);
        });
        let (warm_keys, warm_dirs) = self.forces.warm_starts();
        w.seq(warm_keys, |w, k| w.u64(*k));
        w.seq(warm_dirs, |w, d| w.vec3(*d));
        match &self.outputs {
            None => w.bool(false),
            Some(slots) => {
                w.bool(true);
                w.seq(slots, |w, slot| {
                    w.f64(slot.next);
                    let frames = |w: &mut Writer, f: &[(f64, String)]| {
                        w.seq(f, |w, (t, name)| {
                            w.f64(*t);
                            w.str(name);
                        })
                    };
                    match &slot.kind {
                        SlotKind::Vtk(v) => {
                            w.u8(0);
                            frames(w, &v.frames);
                            frames(w, &v.wall_frames);
                            w.u64(v.wall_files);
                            w.bool(v.walls_version.is_some());
                            w.u64(v.walls_version.unwrap_or(0));
                        }
                        SlotKind::Csv(c) => {
                            w.u8(1);
                            w.str(&c.text);
                        }
                        SlotKind::Checkpoint { .. } => w.u8(2),
                    }
                });
            }
        }
        crate::output::ensure_parent(path)?;
        crate::output::write_atomic(path, &w.finish())
    }

    /// Replaces the whole state by the checkpoint at `path`.
    pub fn load_checkpoint(&mut self, path: &Path) -> Result<(), RuntimeError> {
        let bytes = std::fs::read(path).map_err(|e| RuntimeError::io("cannot read", path, e))?;
        let mut r = Reader::new(&bytes, path)?;
        let hash = r.u64()?;
        if r.version() < 4 {
            if hash != self.fingerprint.legacy {
                return Err(r.error(
                    "it was written for a different scene (the case, its parameters or the --set values differ: resume with the command the first run printed)",
                ));
            }
        } else {
            let text = r.str()?;
            if hash != self.fingerprint.hash {
                return Err(r.error(self.fingerprint.mismatch(&text)));
            }
        }
        let dt = r.f64()?;
        if dt.to_bits() != self.dt.to_bits() {
            return Err(r.error(format!(
                "it was written with dt = {dt} s, this run has dt = {} s",
                self.dt
            )));
        }
        let time = r.f64()?;
        let steps = r.u64()?;
        let next_event = r.u64()? as usize;
        let forces_stale = r.bool()?;
        let max_ratio_seen = r.f64()?;
        let skin = r.f64()?;
        let next_id = r.u64()?;
        let walls_version = r.u64()?;
        let lost_count = r.u64()?;
        let lost = r.seq(32, |r| {
            Ok(LostParticle {
                id: r.u64()?,
                step: r.u64()?,
                time: r.f64()?,
                position: r.vec3()?.to_array(),
            })
        })?;
        if next_event > self.schedule.events.len() || !(skin.is_finite() && skin >= 0.0) {
            return Err(r.error("inconsistent header"));
        }
        let mut walls = self.walls.clone();
        let n = r.len(1)?;
        if n != walls.len() {
            return Err(r.error(format!("{n} walls, the scene has {}", walls.len())));
        }
        for wall in walls.iter_mut() {
            let tag = r.u8()?;
            match (&mut wall.geom, tag) {
                (WallGeom::Plane { point, normal }, 0) => {
                    *point = r.vec3()?;
                    *normal = r.vec3()?;
                }
                (WallGeom::Cylinder { center, axis, .. }, 1) => {
                    *center = r.vec3()?;
                    *axis = r.vec3()?;
                }
                (
                    WallGeom::Mesh {
                        rotation, origin, ..
                    },
                    2,
                ) => {
                    *rotation = r.quat()?;
                    *origin = r.vec3()?;
                }
                _ => return Err(r.error(format!("wall `{}` is of another kind", wall.name))),
            }
            wall.moving = r.bool()?;
            wall.active = r.bool()?;
        }
        let wall_force = r.seq(24, |r| r.vec3())?;
        let rng4 = |r: &mut Reader| -> Result<[u64; 4], RuntimeError> {
            Ok([r.u64()?, r.u64()?, r.u64()?, r.u64()?])
        };
        let pours = r.seq(40, |r| Ok((rng4(r)?, r.u64()?)))?;
        let sources = r.seq(96, |r| Ok([rng4(r)?, rng4(r)?, rng4(r)?]))?;
        if wall_force.len() != self.walls.len()
            || pours.len() != self.pours.len()
            || sources.len() != self.sources.len()
        {
            return Err(r.error("the walls, pours or groups do not match the scene"));
        }
        let mut p = Particles {
            id: r.seq(8, |r| r.u64())?,
            ..Particles::default()
        };
        let v3 = |r: &mut Reader| r.seq(24, |r| r.vec3());
        p.pos = v3(&mut r)?;
        p.vel = v3(&mut r)?;
        p.omega = v3(&mut r)?;
        p.angmom = v3(&mut r)?;
        p.force = v3(&mut r)?;
        p.torque = v3(&mut r)?;
        p.inertia = v3(&mut r)?;
        p.quat = r.seq(32, |r| r.quat())?;
        p.mass = r.seq(8, |r| r.f64())?;
        p.isotropic = r.seq(1, |r| r.bool())?;
        p.shape = r.seq(4, |r| r.u32())?;
        p.material = r.seq(4, |r| r.u32())?;
        p.group = r.seq(4, |r| r.u32())?;
        p.first_sphere = r.seq(4, |r| r.u32())?;
        p.sphere_count = r.seq(4, |r| r.u32())?;
        let mut sp = Spheres {
            owner: r.seq(4, |r| r.u32())?,
            ..Spheres::default()
        };
        sp.body_offset = v3(&mut r)?;
        sp.offset = v3(&mut r)?;
        sp.pos = v3(&mut r)?;
        sp.radius = r.seq(8, |r| r.f64())?;
        let np = p.id.len();
        let ns = sp.owner.len();
        let lens_ok = [
            p.pos.len(),
            p.vel.len(),
            p.omega.len(),
            p.angmom.len(),
            p.force.len(),
            p.torque.len(),
            p.inertia.len(),
            p.quat.len(),
            p.mass.len(),
            p.isotropic.len(),
            p.shape.len(),
            p.material.len(),
            p.group.len(),
            p.first_sphere.len(),
            p.sphere_count.len(),
        ]
        .iter()
        .all(|&l| l == np)
            && [
                sp.body_offset.len(),
                sp.offset.len(),
                sp.pos.len(),
                sp.radius.len(),
            ]
            .iter()
            .all(|&l| l == ns);
        let refs_ok = (0..np).all(|i| {
            (p.shape[i] as usize) < self.shapes.len()
                && (p.material[i] as usize) < self.nmat
                && (p.group[i] as usize) < self.group_names.len()
                && p.first_sphere[i] as usize + p.sphere_count[i] as usize <= ns
        }) && sp.owner.iter().all(|&o| (o as usize) < np);
        if !(lens_ok && refs_ok) {
            return Err(r.error("the particle arrays are inconsistent"));
        }
        let nsets = r.len(24)?;
        if nsets != self.sets.len() {
            return Err(r.error("the interactions do not match the scene"));
        }
        let mut sets = Vec::with_capacity(nsets);
        for k in 0..nsets {
            let cols = r.u64()? as usize;
            let keys = r.seq(8, |r| r.u64())?;
            let buf = r.seq(8, |r| r.f64())?;
            if cols != self.laws[k].state_columns() {
                return Err(r.error("a contact law's state does not match the scene's"));
            }
            let set = ContactSet::from_raw(keys, cols, buf)
                .ok_or_else(|| r.error("a contact set is inconsistent"))?;
            sets.push(set);
        }
        let v3 = r.version() >= 3;
        let record = 8 + 4 * 3 + 1 + 8 * 2 + 24 * 3 + 8 * 4 + 24 * 2 + 8 + if v3 { 16 } else { 0 };
        let contacts = r.seq(record, |r| {
            Ok(ContactGeom {
                key: r.u64()?,
                a: r.u32()?,
                b: r.u32()?,
                wall: r.bool()?,
                interaction: r.u32()?,
                overlap: r.f64()?,
                overlap_rate: r.f64()?,
                normal: r.vec3()?,
                tangential_velocity: r.vec3()?,
                relative_angular_velocity: r.vec3()?,
                reduced_radius: r.f64()?,
                reduced_mass: r.f64()?,
                young_eff: r.f64()?,
                shear_eff: r.f64()?,
                lever_a: r.vec3()?,
                lever_b: r.vec3()?,
                ratio: r.f64()?,
                overlap_volume: if v3 { r.f64()? } else { 0.0 },
                contact_area: if v3 { r.f64()? } else { 0.0 },
            })
        })?;
        let nw = self.walls.len();
        if !contacts.iter().all(|c| {
            (c.a as usize) < ns
                && (c.interaction as usize) < self.laws.len()
                && if c.wall {
                    (c.b as usize) < nw
                } else {
                    (c.b as usize) < ns
                }
        }) {
            return Err(r.error("a contact refers to a sphere or wall that does not exist"));
        }
        let warm_keys = r.seq(8, |r| r.u64())?;
        let warm_dirs = r.seq(24, |r| r.vec3())?;
        if warm_keys.len() != warm_dirs.len() || warm_keys.windows(2).any(|k| k[0] >= k[1]) {
            return Err(r.error("the warm starts are inconsistent"));
        }
        let outputs = if r.bool()? {
            let mut slots = self.make_slots()?;
            let n = r.len(9)?;
            if n != slots.len() {
                return Err(r.error("the schedule's outputs do not match"));
            }
            for slot in slots.iter_mut() {
                slot.next = r.f64()?;
                let tag = r.u8()?;
                let frames = |r: &mut Reader| r.seq(16, |r| Ok((r.f64()?, r.str()?)));
                match (&mut slot.kind, tag) {
                    (SlotKind::Vtk(v), 0) => {
                        v.frames = frames(&mut r)?;
                        v.wall_frames = frames(&mut r)?;
                        v.wall_files = r.u64()?;
                        let has = r.bool()?;
                        let ver = r.u64()?;
                        v.walls_version = has.then_some(ver);
                    }
                    (SlotKind::Csv(c), 1) => c.text = r.str()?,
                    (SlotKind::Checkpoint { .. }, 2) => {}
                    _ => return Err(r.error("the schedule's outputs do not match")),
                }
            }
            Some(slots)
        } else {
            None
        };
        r.end()?;
        // Everything read and checked: commit.
        self.time = time;
        self.steps = steps;
        self.next_event = next_event;
        self.forces_stale = forces_stale;
        self.max_ratio_seen = max_ratio_seen;
        let builds = self.nlist.builds;
        self.nlist = NeighborList::new(skin);
        self.nlist.builds = builds;
        self.next_id = next_id;
        self.walls_version = walls_version;
        self.lost_count = lost_count;
        self.lost = lost;
        self.walls = walls;
        self.wall_force = wall_force;
        for (pr, (st, inserted)) in self.pours.iter_mut().zip(pours) {
            pr.rng = Rng::from_state(st);
            pr.inserted = inserted;
        }
        for (src, st) in self.sources.iter_mut().zip(sources) {
            src.vel.set_rng_state(st[0]);
            src.omega.set_rng_state(st[1]);
            src.orientation.set_rng_state(st[2]);
        }
        self.particles = p;
        self.spheres = sp;
        self.sets = sets;
        self.contacts = contacts;
        self.contacts_live = false;
        // The state is the checkpoint's, at the end of its step.
        self.kick_pending = false;
        self.outputs = outputs;
        // Checked above, so this cannot fail.
        let _ = self.forces.set_warm_starts(warm_keys, warm_dirs);
        Ok(())
    }
}

/// Keeps the elements of `v` whose flag in `keep` is set, in order.
fn compact<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut i = 0;
    v.retain(|_| {
        let k = keep.get(i).copied().unwrap_or(true);
        i += 1;
        k
    });
}

/// What a checkpoint must agree with: the scene (without its file paths, which depend on the
/// folder the run is started from, and without its end time, so that a run can be resumed
/// to go on longer) and the time step, as JSON text (kept in the checkpoint, so that a
/// mismatch can name the fields that differ) and its hash.
#[derive(Debug, Clone)]
struct Fingerprint {
    text: String,
    hash: u64,
    /// The hash of checkpoint versions 2 and 3: the scene with its end time, in declaration
    /// order, and the bits of dt.
    legacy: u64,
}

impl Fingerprint {
    fn of(scene: &Scene, dt: f64) -> Fingerprint {
        let mut sc = scene.clone();
        for w in &mut sc.walls {
            if let crate::scene::WallKind::Mesh { path, .. } = &mut w.kind {
                path.clear();
            }
        }
        for g in &mut sc.groups {
            if let Placement::File { path } = &mut g.placement {
                path.clear();
            }
        }
        let mut bytes = serde_json::to_vec(&sc).unwrap_or_default();
        bytes.extend_from_slice(&dt.to_bits().to_le_bytes());
        let legacy = checkpoint::fnv1a(&bytes);
        sc.schedule.end_time = 0.0;
        let mut value = serde_json::to_value(&sc).unwrap_or_default();
        if let Some(o) = value.as_object_mut() {
            // The resolved step below stands for the schedule's (fixed or automatic) one.
            if let Some(sched) = o.get_mut("schedule").and_then(|v| v.as_object_mut()) {
                sched.remove("dt");
                // Outputs by their file, so that a difference names it.
                for out in sched
                    .get_mut("outputs")
                    .and_then(|v| v.as_array_mut())
                    .into_iter()
                    .flatten()
                {
                    let file = out
                        .pointer("/kind")
                        .and_then(|k| k.as_object())
                        .and_then(|k| k.values().next())
                        .and_then(|v| v.get("path"))
                        .cloned();
                    if let (Some(f), Some(o)) = (file, out.as_object_mut()) {
                        o.insert("name".into(), f);
                    }
                }
            }
            // Interactions by their materials' names, their parameters by name.
            let names: Vec<String> = scene.materials.iter().map(|m| m.name.clone()).collect();
            let name = |v: Option<&serde_json::Value>| {
                v.and_then(|v| v.as_u64())
                    .and_then(|k| names.get(k as usize))
                    .cloned()
                    .unwrap_or_default()
            };
            for it in o
                .get_mut("interactions")
                .and_then(|v| v.as_array_mut())
                .into_iter()
                .flatten()
                .filter_map(|v| v.as_object_mut())
            {
                let pair = it
                    .get("materials")
                    .and_then(|m| m.as_array())
                    .map(|m| format!("{} ~ {}", name(m.first()), name(m.get(1))));
                if let Some(pair) = pair {
                    it.insert("name".into(), pair.into());
                }
                let params: Option<serde_json::Map<String, serde_json::Value>> =
                    it.get("params").and_then(|p| p.as_array()).map(|p| {
                        p.iter()
                            .filter_map(|kv| {
                                Some((kv.get(0)?.as_str()?.to_string(), kv.get(1)?.clone()))
                            })
                            .collect()
                    });
                if let Some(params) = params {
                    it.insert("params".into(), params.into());
                }
            }
            o.remove("name");
            o.insert("dt".into(), serde_json::json!(dt));
        }
        let text = value.to_string();
        Fingerprint {
            hash: checkpoint::fnv1a(text.as_bytes()),
            text,
            legacy,
        }
    }

    /// The message for a checkpoint whose scene is `text`: the fields that differ.
    fn mismatch(&self, text: &str) -> String {
        let head = "it was written for a different scene";
        let hint =
            "resume with the case and the --set values of the first run (the command it printed)";
        let parsed = serde_json::from_str::<serde_json::Value>(text)
            .ok()
            .zip(serde_json::from_str::<serde_json::Value>(&self.text).ok());
        let Some((old, new)) = parsed else {
            return format!("{head}: {hint}");
        };
        let (lines, n) = checkpoint::differences(&old, &new, 3);
        if lines.is_empty() {
            return format!("{head}: {hint}");
        }
        let more = match n - lines.len() {
            0 => String::new(),
            k => format!("; and {k} more"),
        };
        format!(
            "{head}; what differs (values in SI units): {}{more}. To continue, {hint}",
            lines.join("; ")
        )
    }
}
/// The failure of an [`RuntimeError::Unstable`] error; any other error is passed on.
fn unstable(e: RuntimeError) -> Result<crate::monitor::Failure, RuntimeError> {
    match e {
        RuntimeError::Unstable { step, time, what } => {
            Ok(crate::monitor::Failure::new(what, step, time))
        }
        e => Err(e),
    }
}

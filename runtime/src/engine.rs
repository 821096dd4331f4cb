//! The simulation: builds the particle system from a [`Scene`], advances it step by step, and
//! runs a scene's schedule with its events and outputs.
//!
//! One step (velocity Verlet): events due; pouring; half kick with the last forces; drift of
//! positions, orientations and walls; neighbour list rebuilt if needed; narrow phase; contact
//! laws; forces summed in contact order; half kick; monitors.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::contact::{self, ContactGeom, ContactSet, PairProps};
use crate::error::RuntimeError;
use crate::grid::{NeighborList, PeriodicBox};
use crate::integrate;
use crate::law::ContactLaw;
use crate::math::{Quat, Vec3};
use crate::output::{CsvRecord, VtkSeries};
use crate::particles::{NewParticle, Particles, Spheres};
use crate::placement::{self, Occupancy, OrientationSource, VectorSource};
use crate::reference::col;
use crate::rng::Rng;
use crate::scene::{EventAction, OutputKind, Placement, Scene, Schedule};
use crate::shapes::ShapeInfo;
use crate::walls::WallState;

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

/// How [`Simulation::run_schedule`] runs.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Folder that output paths are relative to.
    pub out_dir: PathBuf,
    /// Stop after this many steps even if the schedule is longer (`dem plan`).
    pub max_steps: Option<u64>,
    /// Worker threads; 0 uses rayon's default (the number of cores).
    pub threads: usize,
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
}

/// The result of [`Simulation::run_schedule`], machine-readable.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Case name.
    pub case: String,
    /// "ok".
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
    /// Neighbour-list builds during the run.
    pub neighbor_rebuilds: u64,
    /// Files written (frames, series, records).
    pub files_written: usize,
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
    contacts: Vec<ContactGeom>,
    wall_force: Vec<Vec3>,
    max_ratio_seen: f64,
    pours: Vec<Pour>,
    sources: Vec<GroupSources>,
    group_names: Vec<String>,
    schedule: Schedule,
    next_event: usize,
    forces_stale: bool,
    max_bounding_radius: f64,
    densities: Vec<f64>,
    group_shapes: Vec<(usize, usize)>,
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
            });
            table[a * nmat + b] = props;
            table[b * nmat + a] = props;
        }
        let shapes: Vec<ShapeInfo> = scene
            .shapes
            .iter()
            .map(ShapeInfo::new)
            .collect::<Result<_, _>>()?;

        let mut walls = WallState::box_faces(&scene.domain);
        let box_walls = walls.len();
        for w in &scene.walls {
            walls.push(WallState::from_scene(w)?);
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
            if let OutputKind::Checkpoint { .. } = o.kind {
                return Err(RuntimeError::Unsupported(
                    "checkpoint outputs are not supported by the engine yet".into(),
                ));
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
            max_ratio_seen: 0.0,
            pours: Vec::new(),
            sources: Vec::new(),
            group_names: scene.groups.iter().map(|g| g.name.clone()).collect(),
            schedule: scene.schedule.clone(),
            next_event: 0,
            forces_stale: true,
            max_bounding_radius,
            densities: scene.materials.iter().map(|m| m.density).collect(),
            group_shapes: scene.groups.iter().map(|g| (g.shape, g.material)).collect(),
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
                    "the periodic box is {} m long along axis {ax}, it must exceed {need} m (twice the largest sphere diameter plus skin)",
                    self.pbox.len.get(ax)
                )));
            }
        }
        Ok(())
    }

    fn wall_blocks(&self, p: Vec3, r: f64) -> bool {
        self.walls
            .iter()
            .any(|w| w.active && w.contact(p, r).is_some())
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
        let info = &self.shapes[shape];
        let density = self.densities[material];
        let p = &mut self.particles;
        let idx = p.len() as u32;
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
    pub fn contacts(&self) -> &[ContactGeom] {
        &self.contacts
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
        if self.nlist.needs_rebuild(&self.spheres, &self.pbox) {
            self.nlist.build(&self.spheres, &self.pbox);
        }
        let mut contacts = contact::pair_contacts(
            &self.nlist,
            &self.spheres,
            &self.particles,
            &self.pbox,
            &self.table,
            self.nmat,
        );
        contacts.extend(contact::wall_contacts(
            &self.walls,
            &self.spheres,
            &self.particles,
            &self.table,
            self.nmat,
        ));
        let nk = self.laws.len();
        let mut idx: Vec<Vec<u32>> = vec![Vec::new(); nk];
        let mut slot = Vec::with_capacity(contacts.len());
        for (c, g) in contacts.iter().enumerate() {
            let k = g.interaction as usize;
            slot.push(idx[k].len() as u32);
            idx[k].push(c as u32);
        }
        let new_sets: Vec<ContactSet> = (0..nk)
            .map(|k| contact::evaluate(&self.laws[k], &contacts, &idx[k], &self.sets[k], self.dt))
            .collect();

        let p = &mut self.particles;
        p.force.iter_mut().for_each(|f| *f = Vec3::ZERO);
        p.torque.iter_mut().for_each(|t| *t = Vec3::ZERO);
        self.wall_force.iter_mut().for_each(|f| *f = Vec3::ZERO);
        let mut max_ratio: f64 = 0.0;
        let mut bad: Option<usize> = None;
        // Sequential sums in contact order: identical results for any thread count.
        for (c, g) in contacts.iter().enumerate() {
            let k = g.interaction as usize;
            let set = &new_sets[k];
            let t = slot[c] as usize;
            let fnorm = set.output(t, col::OUT_NORMAL_FORCE);
            let ft = Vec3::new(
                set.output(t, col::OUT_TANGENTIAL_FORCE),
                set.output(t, col::OUT_TANGENTIAL_FORCE + 1),
                set.output(t, col::OUT_TANGENTIAL_FORCE + 2),
            );
            let f = g.normal * fnorm + ft;
            let rolling = if self.laws[k].has_rolling_torque {
                Vec3::new(
                    set.output(t, col::OUT_ROLLING_TORQUE),
                    set.output(t, col::OUT_ROLLING_TORQUE + 1),
                    set.output(t, col::OUT_ROLLING_TORQUE + 2),
                )
            } else {
                Vec3::ZERO
            };
            let i = self.spheres.owner[g.a as usize] as usize;
            if !(f.is_finite() && rolling.is_finite()) && bad.is_none() {
                bad = Some(i);
            }
            max_ratio = max_ratio.max(g.ratio);
            p.force[i] += f;
            p.torque[i] += g.lever_a.cross(f) + rolling;
            if g.wall {
                self.wall_force[g.b as usize] -= f;
            } else {
                let j = self.spheres.owner[g.b as usize] as usize;
                p.force[j] -= f;
                p.torque[j] += g.lever_b.cross(-f) - rolling;
            }
        }
        if commit {
            self.sets = new_sets;
        }
        self.contacts = contacts;
        self.forces_stale = false;
        self.max_ratio_seen = self.max_ratio_seen.max(max_ratio);
        if let Some(i) = bad {
            return Err(RuntimeError::Diverged {
                step: self.steps,
                time: self.time,
                message: format!(
                    "the contact force on particle {i} is not finite (NaN or infinite): check the contact law and its parameters"
                ),
            });
        }
        if max_ratio > MAX_OVERLAP_RATIO {
            return Err(RuntimeError::Diverged {
                step: self.steps,
                time: self.time,
                message: format!(
                    "an overlap reached {max_ratio:.3} of a sphere radius: the time step is too large for the contact stiffness, or particles were placed overlapping"
                ),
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
        self.apply_events();
        self.pour();
        if self.forces_stale {
            self.compute_forces(false)?;
        }
        let h = 0.5 * self.dt;
        integrate::kick(&mut self.particles, self.gravity, h);
        integrate::drift(&mut self.particles, self.dt);
        for w in &mut self.walls {
            w.advance(self.dt);
        }
        if self.pbox.periodic.iter().any(|&b| b) {
            let pbox = self.pbox;
            self.particles
                .pos
                .par_iter_mut()
                .with_min_len(4096)
                .for_each(|x| *x = pbox.wrap(*x));
        }
        self.update_spheres();
        self.steps += 1;
        self.time = self.steps as f64 * self.dt;
        self.compute_forces(true)?;
        integrate::kick(&mut self.particles, self.gravity, h);
        Ok(())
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
        for i in 0..n {
            let m = p.mass[i];
            let v2 = p.vel[i].norm2();
            s.kinetic_energy += 0.5 * m * v2;
            s.rotational_energy += 0.5 * p.omega[i].dot(p.angmom[i]);
            s.potential_energy -= m * self.gravity.dot(p.pos[i]);
            vmax2 = vmax2.max(v2);
            s.max_height = s.max_height.max(p.pos[i].z);
            zsum += p.pos[i].z;
        }
        s.max_velocity = vmax2.sqrt();
        s.mean_height = if n == 0 { 0.0 } else { zsum / n as f64 };
        for c in &self.contacts {
            if c.wall {
                s.wall_contacts += 1;
            } else {
                s.contacts += 1;
            }
            s.max_overlap_ratio = s.max_overlap_ratio.max(c.ratio);
        }
        s.mean_coordination = if n == 0 {
            0.0
        } else {
            2.0 * s.contacts as f64 / n as f64
        };
        s.wall_force_z = self.wall_force.iter().map(|f| f.z).sum();
        s
    }

    /// Checks positions and velocities for NaN or infinity.
    fn check_finite(&self) -> Result<(), RuntimeError> {
        let p = &self.particles;
        if let Some(i) = (0..p.len())
            .find(|&i| !(p.pos[i].is_finite() && p.vel[i].is_finite() && p.omega[i].is_finite()))
        {
            return Err(RuntimeError::Diverged {
                step: self.steps,
                time: self.time,
                message: format!("particle {i} has a non-finite position or velocity"),
            });
        }
        Ok(())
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
        pool.install(|| self.run_inner(opts, threads, progress))
    }

    fn run_inner(
        &mut self,
        opts: &RunOptions,
        threads: usize,
        progress: &mut (dyn FnMut(&Progress) + Send),
    ) -> Result<RunSummary, RuntimeError> {
        std::fs::create_dir_all(&opts.out_dir)
            .map_err(|e| RuntimeError::io("cannot create output folder", &opts.out_dir, e))?;
        enum Writer {
            Vtk(VtkSeries),
            Csv(CsvRecord),
        }
        let mut writers = Vec::new();
        for o in &self.schedule.outputs {
            let w = match &o.kind {
                OutputKind::Vtk { path } => Writer::Vtk(VtkSeries::new(opts.out_dir.join(path))?),
                OutputKind::Record { quantities, path } => {
                    Writer::Csv(CsvRecord::create(opts.out_dir.join(path), quantities)?)
                }
                OutputKind::Checkpoint { .. } => {
                    return Err(RuntimeError::Unsupported(
                        "checkpoint outputs are not supported by the engine yet".into(),
                    ))
                }
            };
            writers.push((o.every, self.time, w));
        }
        let end = self.schedule.end_time;
        let mut total = ((end - self.time) / self.dt - 1e-6).ceil().max(0.0) as u64;
        if let Some(m) = opts.max_steps {
            total = total.min(m);
        }
        let report_every = (total / 100).max(1);
        let builds0 = self.nlist.builds;
        self.max_ratio_seen = 0.0;
        if self.forces_stale {
            self.compute_forces(false)?;
        }
        let t0 = Instant::now();
        let mut files = 0usize;
        let mut done = 0u64;
        loop {
            let horizon = self.time + 0.5 * self.dt;
            let stats = self.stats();
            for (every, next, w) in writers.iter_mut() {
                if *next <= horizon {
                    match w {
                        Writer::Vtk(v) => {
                            v.write_frame(self.time, &self.particles, &self.spheres, &self.shapes)?;
                            files += if v.frames() == 1 { 2 } else { 1 };
                        }
                        Writer::Csv(c) => {
                            c.write(&stats)?;
                            if done == 0 {
                                files += 1;
                            }
                        }
                    }
                    while *next <= horizon {
                        *next += *every;
                    }
                }
            }
            if done == total {
                break;
            }
            self.step()?;
            done += 1;
            if done.is_multiple_of(100) {
                self.check_finite()?;
            }
            if done.is_multiple_of(report_every) || done == total {
                let st = self.stats();
                progress(&Progress {
                    step: done,
                    total_steps: total,
                    time: self.time,
                    end_time: end,
                    particles: st.particles,
                    contacts: st.contacts,
                    kinetic_energy: st.kinetic_energy,
                });
            }
        }
        self.check_finite()?;
        let wall = t0.elapsed().as_secs_f64();
        let st = self.stats();
        Ok(RunSummary {
            case: self.name.clone(),
            status: "ok".into(),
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
            neighbor_rebuilds: self.nlist.builds - builds0,
            files_written: files,
        })
    }
}

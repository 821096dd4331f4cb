//! The force evaluation of a step: narrow phase, contact laws and force sums, built to keep
//! the engine's own work small next to the law's.
//!
//! - *Two passes over the neighbour list.* The first only tests the pairs for overlap (a
//!   squared distance) and keeps the touching ones; the second computes each contact's
//!   geometry and kinematics ([`crate::contact::pair_geom`]) straight into the law's input
//!   columns. No per-contact record is built or copied. Its square root and divisions run as
//!   one loop over column slices (`pair_arith`) that vectorises (AVX when the CPU has it).
//! - *Scratch columns per thread*, [`CHUNK`] contacts long and reused for every kernel call:
//!   inputs and outputs stay in cache and nothing is allocated per step.
//! - *The history in place.* A contact's state is carried from the last committed set by a
//!   sorted merge of keys (so it survives neighbour-list rebuilds and is dropped when a pair
//!   separates) into the new set's state columns, which the kernel then updates in place; the
//!   two sets are swapped, never copied.
//! - *Forces summed in contact order for any thread count.* On one thread each chunk adds its
//!   forces to the particles straight from its scratch columns as it finishes (no records).
//!   On several, one worker takes the chunks from the front and adds them the same way. In a
//!   scene of plain spheres a second one starts where the first stopped last step and adds
//!   straight to the particles that no contact before that point touches (known from the
//!   sorted neighbour list, [`NeighborList::first_partner`]); its terms of the other
//!   particles, and the forces on walls, become records. Every other chunk (taken from the
//!   back of either stretch, or all of them in other scenes) leaves records too. Once the
//!   chunks are done, every thread goes through the records in order and adds the ones
//!   acting on its own range of particles (`scatter_parts`). Each particle thus receives its
//!   terms in contact order: the same additions in the same order as a sequential loop, so
//!   the same bits on any number of threads, wherever the workers meet.
//! - *Wall candidates.* At each neighbour-list build, the spheres within reach of every fixed
//!   plane (radius plus skin) are listed; until the next build only they are tested, in
//!   parallel blocks joined in candidate order (so the same list on any number of threads).

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use crate::contact::{
    pair_props, pair_touch, sphere_wall_hits, wall_geom, Bodies, ContactGeom, ContactSet,
    PairProps, CHUNK,
};
use crate::exact::{Exact, Pending, Travel, XContact};
use crate::geometry::ellipsoid_lanes::{LaneQueue, Warm, PAIR_LANES};
use crate::grid::{NeighborList, PeriodicBox};
use crate::law::{ContactLaw, CONTACT_INPUT_COLUMNS, CONTACT_OUTPUT_COLUMNS};
use crate::math::Vec3;
use crate::mesh::MeshScratch;
use crate::particles::Spheres;
use crate::reference::col;
use crate::timers::{Lap, PhaseTimes};
use crate::walls::{WallGeom, WallHit, WallState};

/// Neighbour-list pairs per block of the overlap pass.
const PAIR_BLOCK: usize = 4096;

/// Candidate pairs with an exact body per block of the exact narrow phase (a few hundred
/// microseconds of work: enough to balance two threads, few enough buffers).
const EXACT_BLOCK: usize = 256;

/// Distance between the scratch columns, in values: a chunk plus one cache line, so that the
/// columns do not all fall into the same cache set (a stride of a power of two would make
/// the 23 columns of one contact evict each other).
const STRIDE: usize = CHUNK + 8;

/// A contact not in the last committed set (its state starts from the law's initial one).
const NEW_CONTACT: u32 = u32::MAX;

/// Marks a wall in a record's particle j (`Forces::rec_ij`).
const WALL_J: u32 = 1 << 31;

/// Marks a record's particle i whose term was added already (`Forces::rec_ij`, see
/// [`Sink::Mid`]).
const DONE_I: u32 = 1 << 31;

/// A record's particle j whose term was added already (`Forces::rec_ij`, see [`Sink::Mid`]).
const NO_J: u32 = u32::MAX;

/// Records per thread below which [`scatter_parts`] sums on one thread.
const PARTS_MIN_RECORDS: usize = 4096;

/// Candidate spheres of a plane wall per parallel block of [`Forces::find_walls`] (a few
/// microseconds of work for spheres, several times that for exact bodies).
const WALL_BLOCK: usize = 512;

/// Largest candidate list of a plane wall tested on the calling thread alone in a scene of
/// spheres.
const WALL_SERIAL: usize = 4096;

/// No precomputed exact-surface geometry for a [`WallContact`].
const NOT_EXACT: u32 = u32::MAX;

/// A sphere–wall contact found this step.
#[derive(Debug, Clone, Copy)]
struct WallContact {
    s: u32,
    w: u32,
    /// Index of the contact's geometry in `Forces::xwalls` for an exact body, else
    /// [`NOT_EXACT`] (the geometry then follows from `hit`).
    exact: u32,
    /// The sphere centre the hit was computed for (wrapped for a mesh).
    x: Vec3,
    hit: WallHit,
    props: PairProps,
}

/// What one contact adds to the particles: force on i (−f on j) and torque on i (the torque
/// on j is in `Forces::rec_tb`, or is this one: see [`same_arms`]).
#[derive(Debug, Clone, Copy, Default)]
struct ForceRec {
    f: Vec3,
    ta: Vec3,
}

/// Candidate spheres of a fixed plane wall, valid while the wall has this geometry.
#[derive(Debug, Clone)]
struct Candidates {
    geom: WallGeom,
    spheres: Vec<u32>,
}

/// The work columns of a chunk (x, y, z each): the levers from the two centres to the
/// contact point, the velocities gathered for plain spheres, and the force and torques.
mod wk {
    pub const LEVER_A: usize = 0;
    pub const LEVER_B: usize = 3;
    pub const VEL_I: usize = 6;
    pub const OMEGA_I: usize = 9;
    pub const VEL_J: usize = 12;
    pub const OMEGA_J: usize = 15;
    pub const FORCE: usize = 18;
    pub const TORQUE_A: usize = 21;
    pub const TORQUE_B: usize = 24;
    pub const COLUMNS: usize = 27;
}

/// Per-thread scratch of one kernel call.
struct Scratch {
    inputs: Vec<f64>,
    outputs: Vec<f64>,
    /// Work columns (see [`wk`]), [`STRIDE`] apart.
    work: Vec<f64>,
    /// Per contact of the chunk, the particles its force acts on (j: or the wall with
    /// [`WALL_J`]).
    pi: Vec<u32>,
    pj: Vec<u32>,
    si: Vec<u32>,
    sj: Vec<u32>,
    rj: Vec<f64>,
    arm_a: Vec<f64>,
    ratio: Vec<f64>,
    /// Per contact of the chunk, its index in the last committed set, or [`NEW_CONTACT`].
    from: Vec<u32>,
}

impl Scratch {
    fn new() -> Scratch {
        Scratch {
            inputs: vec![0.0; CONTACT_INPUT_COLUMNS * STRIDE],
            outputs: vec![0.0; CONTACT_OUTPUT_COLUMNS * STRIDE],
            work: vec![0.0; wk::COLUMNS * STRIDE],
            pi: vec![0; CHUNK],
            pj: vec![0; CHUNK],
            si: vec![0; CHUNK],
            sj: vec![0; CHUNK],
            rj: vec![0.0; CHUNK],
            arm_a: vec![0.0; CHUNK],
            ratio: vec![0.0; CHUNK],
            from: vec![0; CHUNK],
        }
    }
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::new());
}

/// A value alone on its cache lines (two, as the CPU may fetch lines in pairs), so that
/// threads writing it do not slow down those using its neighbours.
#[repr(align(128))]
struct Line<T>(T);

/// A raw pointer that worker threads may share; every use writes disjoint elements.
#[derive(Clone, Copy)]
struct Shared<T>(*mut T);
// SAFETY: the pointer is only dereferenced at indices that no other thread touches at the
// same time (disjoint chunks), or after a Release/Acquire hand-over (the finished chunks).
unsafe impl<T> Send for Shared<T> {}
// SAFETY: as above.
unsafe impl<T> Sync for Shared<T> {}

impl<T> Shared<T> {
    /// The pointer (a method, so that closures capture the whole `Shared`).
    #[inline(always)]
    fn ptr(self) -> *mut T {
        self.0
    }
}

/// What the simulation hands to a force evaluation.
pub struct World<'a> {
    /// Collision spheres.
    pub spheres: &'a Spheres,
    /// Per-particle velocities, masses, materials.
    pub bodies: Bodies<'a>,
    /// The box.
    pub pbox: &'a PeriodicBox,
    /// Interaction table, material × material.
    pub table: &'a [Option<PairProps>],
    /// Number of materials.
    pub nmat: usize,
    /// Walls (box faces first).
    pub walls: &'a [WallState],
    /// The neighbour list, up to date.
    pub nlist: &'a NeighborList,
    /// One law per interaction.
    pub laws: &'a [ContactLaw],
    /// Time step, s.
    pub dt: f64,
    /// The exact surfaces, when any particle has one (`None`: a scene of spheres and clumps,
    /// which then takes no exact-surface branch at all).
    pub exact: Option<Exact<'a>>,
    /// The radius of every collision sphere, when they all have the same (a scene of identical
    /// spheres): the overlap pass and the contacts then read no radii (the single-radius fast
    /// path; the same arithmetic on the same values, so the same bits).
    pub single_radius: Option<f64>,
    /// Every collision sphere is its own particle, centred on it (sphere s belongs to
    /// particle s with a zero offset): contacts read no owners or offsets (the offsets are
    /// then exactly +0, so the levers come out with the same bits).
    pub plain: bool,
    /// The reduced mass of every pair of particles, when they all have the same mass (the
    /// same arithmetic on the same values as per contact, so the same bits).
    pub reduced_mass: Option<f64>,
    /// The radius of every collision sphere, when they all have the same and every one
    /// stands for an exact surface (a bed of one grain shape): the overlap pass is then the
    /// distance test alone, four pairs at a time (the same bits).
    pub exact_radius: Option<f64>,
}

/// Where the sums go.
pub struct Sums<'a> {
    /// Force per particle, N (overwritten).
    pub force: &'a mut [Vec3],
    /// Torque per particle, N·m (overwritten).
    pub torque: &'a mut [Vec3],
    /// Force on each wall by the particles, N (overwritten).
    pub wall_force: &'a mut [Vec3],
    /// Whether `force` and `torque` hold zeros already (the plain-sphere drift clears them
    /// as it reads them), so that the evaluation need not.
    pub cleared: bool,
}

/// The outcome of an evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outcome {
    /// Sphere–sphere contacts.
    pub pair_contacts: usize,
    /// Sphere–wall contacts.
    pub wall_contacts: usize,
    /// Largest overlap over the smaller radius (0 without contacts).
    pub max_ratio: f64,
    /// The particle i of the first contact (in contact order) whose force or torque is not
    /// finite.
    pub non_finite: Option<usize>,
}

/// This step's contacts, shared with the workers.
struct Found<'a> {
    touch: &'a [u32],
    /// Pair contacts of exact bodies (after the sphere pairs in contact order).
    xpairs: XPairs<'a>,
    walls: &'a [WallContact],
    xwalls: &'a [ContactGeom],
    /// Per interaction, its contacts' global indices; empty with a single interaction.
    items: &'a [Vec<u32>],
}

/// The exact pair contacts, read in place from the blocks that found them.
#[derive(Debug, Clone, Copy)]
struct XPairs<'a> {
    blocks: &'a [Vec<XContact>],
    /// `blocks.len() + 1` prefix counts (empty when there are no blocks).
    start: &'a [u32],
}

impl<'a> XPairs<'a> {
    /// The pair contacts of blocks `xgeom` with prefix counts `xstart` (see [`Forces`]).
    fn of(xgeom: &'a [Vec<XContact>], xstart: &'a [u32]) -> XPairs<'a> {
        XPairs {
            blocks: &xgeom[..xstart.len().saturating_sub(1)],
            start: xstart,
        }
    }

    fn len(&self) -> usize {
        self.start.last().map_or(0, |&n| n as usize)
    }

    /// Contact `x`; `cursor` (a block index) makes a walk in ascending order constant time.
    #[inline]
    fn get(&self, x: usize, cursor: &mut usize) -> &'a XContact {
        let x = x as u32;
        let mut k = *cursor;
        if k >= self.blocks.len() || x < self.start[k] {
            k = self.start.partition_point(|&s| s <= x) - 1;
        }
        while x >= self.start[k + 1] {
            k += 1;
        }
        *cursor = k;
        &self.blocks[k][(x - self.start[k]) as usize]
    }

    fn iter(&self) -> impl Iterator<Item = &'a XContact> {
        self.blocks.iter().flatten()
    }
}

/// One block's share of a compacted list: `ids` stays as long as the block (every entry is
/// written before the count says whether to keep it), of which the first `n` count. *Why:*
/// truncated and grown again every step, the list was zero-filled every step.
#[derive(Debug, Default, Clone)]
struct Kept {
    ids: Vec<u32>,
    n: usize,
}

impl Kept {
    /// The buffer made `len` long (zero-filled only where it grows), nothing kept.
    fn reset(&mut self, len: usize) -> &mut [u32] {
        self.ids.resize(len, 0);
        self.n = 0;
        &mut self.ids
    }

    /// The kept entries.
    fn kept(&self) -> &[u32] {
        &self.ids[..self.n]
    }
}

/// The reusable buffers of the force evaluation.
#[derive(Debug, Default)]
pub struct Forces {
    blocks: Vec<Kept>,
    /// Touching neighbour-list pairs (indices into `nlist.pairs`), in list order.
    touch: Vec<u32>,
    /// Per block, the candidate pairs with an exact body whose bounding spheres overlap.
    xblocks: Vec<Kept>,
    /// Those candidates, in list order.
    xcand: Vec<u32>,
    /// Per sphere, whether it stands for a surface of its own (this evaluation's).
    exact_sphere: Vec<bool>,
    /// Per sphere, what the exact narrow phase's ellipsoid path reads of it, and the
    /// neighbour-list build it was gathered at (sphere indices change only with a build).
    lookup: Vec<crate::exact::Lookup>,
    lookup_build: Option<u64>,
    /// Per block of [`EXACT_BLOCK`] candidates, its contacts (reused buffers; the first
    /// `xstart.len() - 1` are this evaluation's), in list order.
    xgeom: Vec<Vec<XContact>>,
    /// Index of each block's first contact among all the exact pair contacts, and their
    /// number at the end (the blocks are read in place: no copy into one list).
    xstart: Vec<u32>,
    /// Per candidate, its key and direction (the warm start in, the next one out).
    xkeys: Vec<u64>,
    xdir: Vec<Vec3>,
    /// Warm starts: the exact candidate pairs of the last committed evaluation (keys
    /// ascending) and their last direction from i's body to j's. Keyed by pair, not by
    /// neighbour-list slot, so that they do not depend on when the list was rebuilt, and kept
    /// in checkpoints: a resumed run starts every Newton ascent where the uninterrupted one
    /// did, bit for bit.
    warm_keys: Vec<u64>,
    warm_dirs: Vec<Vec3>,
    /// Per warm start, the travel budget under which the pair is surely still apart along
    /// its direction (0: none; see [`Travel`]), recorded in epoch `budget_epoch` of `travel`.
    warm_budget: Vec<f64>,
    xbudget: Vec<f64>,
    budget_epoch: u64,
    travel: Travel,
    /// Whether pairs apart by a known gap are skipped while it lasts (on by default; off
    /// only to show that the skip changes no result).
    pub no_skip: bool,
    /// Candidate pairs skipped so far (see [`Travel`]).
    pub skipped: u64,
    /// The wall contacts and what finds them.
    wall: WallPart,
    /// Contacts of each interaction as global contact indices (only with several).
    items: Vec<Vec<u32>>,
    rec: Vec<ForceRec>,
    /// Each record's particles (i, j; j the wall index with [`WALL_J`] set for a wall), apart
    /// from the values: the parallel scatter scans these, and reads a record's values only
    /// where it acts on its own particles.
    rec_ij: Vec<[u32; 2]>,
    /// Each record's torque on j; empty where every record's is its torque on i
    /// ([`same_arms`]).
    rec_tb: Vec<Vec3>,
    /// Per chunk, the number of records it left (from the chunk's first contact on).
    rec_len: Vec<u32>,
    /// The share of the chunks the front worker took last evaluation: where the second
    /// worker starts this one (see [`Sink::Mid`]).
    split: Option<f64>,
    /// The sets being built (swapped with the committed ones).
    next: Vec<ContactSet>,
    /// Seconds spent so far in each phase of the evaluation (its pairs, exact, walls, laws
    /// and sums; the others stay zero here).
    pub times: PhaseTimes,
}

impl Forces {
    /// The contacts of exact bodies found by the last evaluation: pairs (in list order),
    /// then wall contacts (by wall, then sphere).
    pub fn exact_contacts(&self) -> (impl Iterator<Item = &XContact>, &[ContactGeom]) {
        (self.xpairs().iter(), &self.wall.xwalls)
    }

    /// The exact pair contacts of the last evaluation, in list order.
    fn xpairs(&self) -> XPairs<'_> {
        XPairs::of(&self.xgeom, &self.xstart)
    }

    /// Evaluates the contact forces of `world` into `sums`, carrying the state of the
    /// contacts in `sets`; with `commit`, `sets` becomes this evaluation's contacts.
    pub fn evaluate(
        &mut self,
        world: &World,
        sets: &mut [ContactSet],
        sums: Sums,
        commit: bool,
    ) -> Outcome {
        let nk = world.laws.len();
        let mut lap = Lap::start();
        if world.exact.is_none() && rayon::current_num_threads() > 1 {
            // Without exact bodies the wall phase reads only positions, radii and its own
            // candidate lists, nothing the pair phase writes: the two run side by side.
            // *Why:* the walls of a box are mostly a serial pass of a few thousand tests,
            // during which the second thread waited. The span is shared between the two
            // phases in proportion to each one's own time.
            let mut part = std::mem::take(&mut self.wall);
            let (own_pairs, own_walls) =
                timed_join(|| self.find_pairs(world), || part.find_walls(world, &[]));
            self.wall = part;
            let times = &mut self.times;
            lap.charge_split(
                (&mut times.pairs_s, own_pairs),
                (&mut times.walls_s, own_walls),
            );
            // No exact bodies: this only empties the exact candidates.
            self.find_exact_pairs(world, &[]);
            lap.restart();
        } else if world.exact.is_some() && rayon::current_num_threads() > 1 {
            self.find_pairs(world);
            lap.charge(&mut self.times.pairs_s);
            // The exact bodies' walls read the positions, orientations and lookups, nothing
            // the exact pair phase writes: the two run side by side. *Why:* a box's planes
            // are a few hundred candidates, a serial pass during which the second thread
            // waited (a tenth of a two-thread step of settling ellipsoids).
            let mut part = std::mem::take(&mut self.wall);
            let lookup = std::mem::take(&mut self.lookup);
            let (own_exact, own_walls) = timed_join(
                || self.find_exact_pairs(world, &lookup),
                || part.find_walls(world, &lookup),
            );
            (self.wall, self.lookup) = (part, lookup);
            let times = &mut self.times;
            lap.charge_split(
                (&mut times.exact_s, own_exact),
                (&mut times.walls_s, own_walls),
            );
        } else {
            self.find_pairs(world);
            lap.charge(&mut self.times.pairs_s);
            let lookup = std::mem::take(&mut self.lookup);
            self.find_exact_pairs(world, &lookup);
            // A scene with no exact bodies has no such phase (zero, not a few clock reads).
            if world.exact.is_some() {
                lap.charge(&mut self.times.exact_s);
            } else {
                lap.restart();
            }
            self.wall.find_walls(world, &lookup);
            self.lookup = lookup;
            lap.charge(&mut self.times.walls_s);
        }
        let nsph = self.touch.len();
        let npairs = nsph + self.xpairs().len();
        let total = npairs + self.wall.walls.len();
        self.rec.resize(total, ForceRec::default());
        self.rec_ij.resize(total, [0; 2]);
        // With one interaction whose pairs' torques on j are those on i, no record keeps one.
        let tb_is_ta = nk == 1 && same_arms(world, 0, false);
        self.rec_tb
            .resize(if tb_is_ta { 0 } else { total }, Vec3::ZERO);
        if self.next.len() != nk {
            self.next = (0..nk).map(|_| ContactSet::default()).collect();
        }
        // Contacts per interaction: all of them with one interaction, else split by index.
        if nk > 1 {
            self.items.resize(nk, Vec::new());
            self.items.iter_mut().for_each(Vec::clear);
            for g in 0..nsph {
                let (i, j) = world.nlist.pairs[self.touch[g] as usize];
                let props = pair_props(
                    i as usize,
                    j as usize,
                    world.spheres,
                    &world.bodies,
                    world.table,
                    world.nmat,
                );
                if let Some(pr) = props {
                    self.items[pr.interaction as usize].push(g as u32);
                }
            }
            for (x, c) in XPairs::of(&self.xgeom, &self.xstart).iter().enumerate() {
                self.items[c.interaction as usize].push((nsph + x) as u32);
            }
            for (w, wc) in self.wall.walls.iter().enumerate() {
                self.items[wc.props.interaction as usize].push((npairs + w) as u32);
            }
        }
        let counts: Vec<usize> = (0..nk)
            .map(|k| if nk == 1 { total } else { self.items[k].len() })
            .collect();
        for (k, set) in self.next.iter_mut().enumerate() {
            set.resize(counts[k], world.laws[k].state_columns());
        }
        if !sums.cleared {
            sums.force.fill(Vec3::ZERO);
            sums.torque.fill(Vec3::ZERO);
        }
        sums.wall_force.iter_mut().for_each(|f| *f = Vec3::ZERO);

        let jobs: Vec<(usize, usize)> = (0..nk)
            .flat_map(|k| (0..counts[k].div_ceil(CHUNK)).map(move |c| (k, c)))
            .collect();
        // With one interaction the chunks are in global contact order: on one thread each
        // is added to the sums as it finishes; on several, one thread takes the chunks from
        // the front and adds them, the others take them from the back and leave records,
        // summed afterwards in contact order by all threads, each for its own particles.
        // With several interactions every chunk leaves records.
        let ordered = nk == 1;
        let threads = rayon::current_num_threads().min(jobs.len()).max(1);
        let max_ratio = AtomicU64::new(0f64.to_bits());
        let first_bad = AtomicUsize::new(usize::MAX);
        let nj = jobs.len();
        // Plain spheres in one interaction on several threads: the second worker starts at
        // chunk `sc`, where the front worker is expected to end, and adds to the sums of the
        // particles the front cannot reach (see `Sink::Mid`). Elsewhere `sc` is the end.
        let first_partner = &world.nlist.first_partner;
        let mid = ordered
            && threads > 1
            && nj > 1
            && world.plain
            && world.exact.is_none()
            && first_partner.len() == world.spheres.len();
        let sc = if mid {
            let share = self.split.unwrap_or(0.5);
            ((share * nj as f64).round() as usize).clamp(1, nj - 1)
        } else {
            nj
        };
        // The pairs before chunk `sc` have an i of at most `i_s` (the pairs are sorted).
        let i_s = match self.touch.get(sc * CHUNK) {
            Some(&g) if mid => world.nlist.pairs[g as usize].0,
            _ => u32::MAX,
        };
        self.rec_len.resize(nj, 0);
        // The jobs not yet taken of [0, sc) and of [sc, nj): [front, back), packed as
        // front | back << 32.
        let spans = [
            Line(AtomicU64::new((sc as u64) << 32)),
            Line(AtomicU64::new((nj as u64) << 32 | sc as u64)),
        ];
        let xpairs = XPairs::of(&self.xgeom, &self.xstart);
        let Forces {
            touch,
            wall: WallPart { walls, xwalls, .. },
            items,
            rec,
            rec_ij,
            rec_tb,
            rec_len,
            split: split_share,
            next,
            times,
            ..
        } = self;
        let recp = (
            Shared(rec.as_mut_ptr()),
            Shared(rec_ij.as_mut_ptr()),
            Shared(rec_tb.as_mut_ptr()),
        );
        let rec_lens = Shared(rec_len.as_mut_ptr());
        let outs: Vec<(Shared<u64>, Shared<f64>, usize)> = next
            .iter_mut()
            .map(|s| {
                let n = s.len();
                let (keys, state) = s.parts_mut();
                (Shared(keys.as_mut_ptr()), Shared(state.as_mut_ptr()), n)
            })
            .collect();
        let found = Found {
            touch,
            xpairs,
            walls,
            xwalls,
            items: if nk > 1 { items } else { &[] },
        };
        let prev: &[ContactSet] = sets;
        // Takes the next job of a span from its front or from its back.
        let take = |span: &Line<AtomicU64>, front: bool| {
            let span = &span.0;
            let mut cur = span.load(Ordering::Relaxed);
            loop {
                let (f, b) = (cur & 0xffff_ffff, cur >> 32);
                if f >= b {
                    return None;
                }
                let (job, new) = if front {
                    (f, cur + 1)
                } else {
                    (b - 1, cur - (1 << 32))
                };
                match span.compare_exchange_weak(cur, new, Ordering::Relaxed, Ordering::Relaxed) {
                    Ok(_) => return Some(job as usize),
                    Err(seen) => cur = seen,
                }
            }
        };
        // The first non-finite contact (global index) and its particle i: a contact added
        // straight to the sums leaves no record to look the particle up in.
        let bad_particle: Mutex<Option<(usize, usize)>> = Mutex::new(None);
        let mut sums = sums;
        let sinks = SumPtrs {
            force: Shared(sums.force.as_mut_ptr()),
            torque: Shared(sums.torque.as_mut_ptr()),
            wall: Shared(sums.wall_force.as_mut_ptr()),
        };
        let split = MidSplit { i_s, first_partner };
        // The front worker (`role` 0) takes [0, sc) from the front and adds those chunks to
        // the sums (in contact order); the second (1) takes [sc, nj) from the front, adding
        // what the front worker cannot reach; every other chunk, taken from the back of
        // either span, leaves records. Returns the chunks taken from [0, sc) and in all.
        let worker = |role: usize| {
            let (mut first, mut taken) = (0, 0);
            // The largest overlap ratio of this worker's chunks (as the bits of a
            // non-negative f64, ordered as the values), shared once at the end: a shared
            // maximum per chunk moved its cache line between the cores.
            let mut ratio_bits = 0f64.to_bits();
            loop {
                let (job, sink) = match role {
                    0 => match take(&spans[0], true) {
                        Some(job) if ordered => {
                            first += 1;
                            (job, Sink::Direct(sinks))
                        }
                        Some(job) => (job, Sink::Records),
                        None => match take(&spans[1], false) {
                            Some(job) => (job, Sink::Records),
                            None => break,
                        },
                    },
                    1 => match take(&spans[1], true) {
                        Some(job) => (job, Sink::Mid(sinks, split)),
                        None => match take(&spans[0], false) {
                            Some(job) => (job, Sink::Records),
                            None => break,
                        },
                    },
                    _ => match take(&spans[1], false).or_else(|| take(&spans[0], false)) {
                        Some(job) => (job, Sink::Records),
                        None => break,
                    },
                };
                taken += 1;
                let (k, c) = jobs[job];
                let (keys, state, n) = outs[k];
                let (ratio, bad, nrec) = SCRATCH.with(|s| {
                    let mut s = s.borrow_mut();
                    // SAFETY: chunk c of set k is written by this job only; the records are
                    // per contact, disjoint between jobs; the sums of a particle are added
                    // to by one worker only (see `Sink`).
                    unsafe {
                        chunk(
                            world, &found, k, c, n, &prev[k], keys, state, recp, &mut s, sink,
                        )
                    }
                });
                // SAFETY: this job's own entry.
                unsafe { *rec_lens.ptr().add(job) = nrec as u32 };
                ratio_bits = ratio_bits.max(ratio.to_bits());
                if let Some((g, i)) = bad {
                    first_bad.fetch_min(g, Ordering::Relaxed);
                    let mut b = bad_particle.lock().unwrap_or_else(|e| e.into_inner());
                    if b.is_none_or(|(g0, _)| g < g0) {
                        *b = Some((g, i));
                    }
                }
            }
            max_ratio.fetch_max(ratio_bits, Ordering::Relaxed);
            (first, taken)
        };
        let (front_jobs, front_taken) = if threads == 1 {
            worker(0)
        } else {
            rayon::scope(|s| {
                for role in 1..threads {
                    s.spawn(move |_| {
                        worker(role);
                    });
                }
                worker(0)
            })
        };
        lap.charge(&mut times.laws_s);
        if mid {
            // Where the front worker stopped this time (the contacts change little between
            // steps): only the speed depends on it, never a sum.
            *split_share = Some(front_taken as f64 / nj as f64);
        }
        let bad_particle = bad_particle
            .into_inner()
            .unwrap_or_else(|e| e.into_inner())
            .map(|(_, i)| i);
        // The records in contact order: of each chunk after the first `front_jobs` (added
        // by the front worker), its first `rec_len`; with several interactions, all of them.
        let segs: Vec<(usize, usize)> = if ordered {
            (front_jobs..nj)
                .map(|job| (jobs[job].1 * CHUNK, rec_len[job] as usize))
                .filter(|&(_, len)| len > 0)
                .collect()
        } else {
            vec![(0, total)]
        };
        let tb = (!tb_is_ta).then_some(&rec_tb[..]);
        scatter_parts(rec, rec_ij, tb, &segs, &mut sums, threads);
        lap.charge(&mut times.sums_s);
        if commit {
            for (set, next) in sets.iter_mut().zip(next.iter_mut()) {
                std::mem::swap(set, next);
            }
            std::mem::swap(&mut self.warm_keys, &mut self.xkeys);
            std::mem::swap(&mut self.warm_dirs, &mut self.xdir);
            std::mem::swap(&mut self.warm_budget, &mut self.xbudget);
            self.budget_epoch = self.travel.epoch;
        }
        let bad = first_bad.into_inner();
        Outcome {
            pair_contacts: npairs,
            wall_contacts: walls.len(),
            max_ratio: f64::from_bits(max_ratio.into_inner()),
            non_finite: bad_particle
                .or_else(|| (bad != usize::MAX).then(|| rec_ij[bad][0] as usize)),
        }
    }

    /// The overlap pass: the touching pairs of the neighbour list, in list order.
    fn find_pairs(&mut self, world: &World) {
        let pairs = &world.nlist.pairs;
        let nb = pairs.len().div_ceil(PAIR_BLOCK);
        self.blocks.resize(nb, Kept::default());
        if let Some(ex) = &world.exact {
            self.find_pairs_mixed(world, ex);
            return;
        }
        let (sph, pbox) = (world.spheres, world.pbox);
        let (b, table, nmat) = (&world.bodies, world.table, world.nmat);
        let periodic = pbox.periodic.iter().any(|&p| p);
        // Every material pair interacts (the usual case): no table look-up per pair.
        let all_interact = table.iter().all(Option::is_some);
        // `pair_touch`'s (r_i + r_j)² with every radius the same.
        let single_rs2 = world.single_radius.map(|r| (r + r) * (r + r));
        self.blocks
            .par_iter_mut()
            .enumerate()
            .for_each(|(blk, out)| {
                let lo = blk * PAIR_BLOCK;
                let hi = (lo + PAIR_BLOCK).min(pairs.len());
                let kept = out;
                let out = kept.reset(hi - lo);
                let mut m = 0;
                if let (false, true, Some(rs2)) = (periodic, all_interact, single_rs2) {
                    // The usual scene (one radius, one material, no periodic axis): the test
                    // alone, with nothing else decided per pair.
                    kept.n = touching_pairs(&sph.pos, &pairs[lo..hi], lo as u32, rs2, out);
                    return;
                }
                for (q, &(i, j)) in pairs[lo..hi].iter().enumerate() {
                    let (i, j) = (i as usize, j as usize);
                    let mut touching = if periodic {
                        pair_touch(i, j, sph, pbox).is_some()
                    } else if let Some(rs2) = single_rs2 {
                        (sph.pos[i] - sph.pos[j]).norm2() < rs2
                    } else {
                        // The same test as `pair_touch` without the minimum image.
                        let rs = sph.radius[i] + sph.radius[j];
                        (sph.pos[i] - sph.pos[j]).norm2() < rs * rs
                    };
                    if !all_interact && touching {
                        touching = pair_props(i, j, sph, b, table, nmat).is_some();
                    }
                    // Branch-free compaction: about half the pairs touch, unpredictably.
                    out[m] = (lo + q) as u32;
                    m += touching as usize;
                }
                kept.n = m;
            });
        self.touch.clear();
        for blk in &self.blocks {
            self.touch.extend_from_slice(blk.kept());
        }
    }

    /// The overlap pass of a scene with exact bodies: a pair of spheres goes to `touch`, a
    /// pair with an exact body whose bounding spheres overlap to `xcand`.
    fn find_pairs_mixed(&mut self, world: &World, ex: &Exact) {
        let pairs = &world.nlist.pairs;
        let nb = self.blocks.len();
        self.xblocks.resize(nb, Kept::default());
        let (sph, pbox) = (world.spheres, world.pbox);
        let (b, table, nmat) = (&world.bodies, world.table, world.nmat);
        let periodic = pbox.periodic.iter().any(|&p| p);
        let all_interact = table.iter().all(Option::is_some);
        // Which spheres stand for a surface, looked up once per sphere rather than twice per
        // pair (and kept for the exact narrow phase's travel bounds), with what the narrow
        // phase reads of each: once per neighbour-list build, as sphere indices and shapes
        // change only with one.
        if self.lookup_build != Some(world.nlist.builds) || self.lookup.len() != sph.len() {
            ex.lookups(sph, &mut self.lookup);
            self.exact_sphere.clear();
            (0..sph.len())
                .into_par_iter()
                .with_min_len(4096)
                .map(|s| ex.is_exact(sph, s))
                .collect_into_vec(&mut self.exact_sphere);
            self.lookup_build = Some(world.nlist.builds);
        }
        let exact = &self.exact_sphere;
        // `pair_touch`'s (r_i + r_j)² of a scene of exact bodies of one bounding radius.
        let single_rs2 = world.exact_radius.map(|r| (r + r) * (r + r));
        self.blocks
            .par_iter_mut()
            .zip(self.xblocks.par_iter_mut())
            .enumerate()
            .for_each(|(blk, (out, xout))| {
                let lo = blk * PAIR_BLOCK;
                let hi = (lo + PAIR_BLOCK).min(pairs.len());
                let (kept, xkept) = (out, xout);
                let (out, xout) = (kept.reset(hi - lo), xkept.reset(hi - lo));
                if let (false, true, Some(rs2)) = (periodic, all_interact, single_rs2) {
                    // Exact bodies alone, of one bounding radius (a bed of one grain shape):
                    // every touching pair is a candidate, found four at a time.
                    kept.n = 0;
                    xkept.n = touching_pairs(&sph.pos, &pairs[lo..hi], lo as u32, rs2, xout);
                    return;
                }
                let (mut m, mut mx) = (0, 0);
                for (q, &(i, j)) in pairs[lo..hi].iter().enumerate() {
                    let (i, j) = (i as usize, j as usize);
                    let mut touching = if periodic {
                        pair_touch(i, j, sph, pbox).is_some()
                    } else {
                        // `pair_touch` without the minimum image (the same bits).
                        let rs = sph.radius[i] + sph.radius[j];
                        (sph.pos[i] - sph.pos[j]).norm2() < rs * rs
                    };
                    if !all_interact && touching {
                        touching = pair_props(i, j, sph, b, table, nmat).is_some();
                    }
                    // Branch-free compaction into the two lists (which one, and whether at
                    // all, is unpredictable).
                    let x = exact[i] | exact[j];
                    out[m] = (lo + q) as u32;
                    xout[mx] = (lo + q) as u32;
                    m += (touching & !x) as usize;
                    mx += (touching & x) as usize;
                }
                kept.n = m;
                xkept.n = mx;
            });
        self.touch.clear();
        for blk in &self.blocks {
            self.touch.extend_from_slice(blk.kept());
        }
        self.xcand.clear();
        for blk in &self.xblocks {
            self.xcand.extend_from_slice(blk.kept());
        }
    }

    /// The exact narrow phase of the candidates in `xcand` (see [`crate::exact`]), in list
    /// order, warm-started from the last evaluation's directions; `look` holds the lookups the
    /// overlap pass gathered.
    fn find_exact_pairs(&mut self, world: &World, look: &[crate::exact::Lookup]) {
        self.xstart.clear();
        let Some(ex) = &world.exact else {
            self.xcand.clear();
            return;
        };
        let pairs = &world.nlist.pairs;
        let sph = world.spheres;
        self.travel.update(sph, ex.quat, &self.exact_sphere);
        // Budgets of another epoch of the travels are void.
        let budgets_valid = self.budget_epoch == self.travel.epoch && !self.no_skip;
        let nc = self.xcand.len();
        self.xkeys.resize(nc, 0);
        self.xdir.resize(nc, Vec3::ZERO);
        self.xbudget.resize(nc, 0.0);
        let (warm_keys, warm_dirs, warm_budget) =
            (&self.warm_keys, &self.warm_dirs, &self.warm_budget);
        let pbox = world.pbox;
        let (b, table, nmat) = (&world.bodies, world.table, world.nmat);
        // One material: every pair's properties, without two lookups per pair.
        let one_material = (nmat == 1).then(|| table.first().copied().flatten());
        let travel = &self.travel;
        // Only the contacts are collected (in candidate order): most candidates are apart,
        // and a slot per candidate would copy a contact record's worth of bytes for each.
        // Each block of candidates fills its own reused buffer, which the chunks then read in
        // place (`XPairs`).
        let nb = self.xcand.len().div_ceil(EXACT_BLOCK);
        self.xgeom.resize_with(nb, Vec::new);
        let (xcand, xkeys) = (&self.xcand, &mut self.xkeys);
        let (xdir, xbudget) = (&mut self.xdir, &mut self.xbudget);
        let skipped = AtomicU64::new(0);
        self.xgeom
            .par_iter_mut()
            .zip(
                xcand
                    .par_chunks(EXACT_BLOCK)
                    .zip(xkeys.par_chunks_mut(EXACT_BLOCK)),
            )
            .zip(
                xdir.par_chunks_mut(EXACT_BLOCK)
                    .zip(xbudget.par_chunks_mut(EXACT_BLOCK)),
            )
            .for_each(|((out, (cand, keys)), (dirs, budgets))| {
                out.clear();
                let mut skips = 0;
                // The warm start of each candidate: a merge of two ascending key lists (the
                // list's pairs are sorted by (i, j)), from where this block's first key falls.
                for (key, &q) in keys.iter_mut().zip(cand) {
                    let (i, j) = pairs[q as usize];
                    *key = crate::exact::pair_key(i, j);
                }
                let mut w = keys
                    .first()
                    .map_or(0, |&k0| warm_keys.partition_point(|&x| x < k0));
                // The usual block of a settled bed: the same candidates as last step, one run
                // of the last step's keys, whose warm starts are copied as a block (no merge).
                let run = warm_keys.get(w..w + keys.len()) == Some(&keys[..]);
                if run {
                    dirs.copy_from_slice(&warm_dirs[w..w + keys.len()]);
                    match warm_budget.get(w..w + keys.len()) {
                        Some(b) if budgets_valid => budgets.copy_from_slice(b),
                        _ => budgets.fill(0.0),
                    }
                }
                for ((key, dir), budget) in keys
                    .iter()
                    .zip(dirs.iter_mut())
                    .zip(budgets.iter_mut())
                    .take(if run { 0 } else { keys.len() })
                {
                    while w < warm_keys.len() && warm_keys[w] < *key {
                        w += 1;
                    }
                    let found = w < warm_keys.len() && warm_keys[w] == *key;
                    *dir = if found { warm_dirs[w] } else { Vec3::ZERO };
                    *budget = match warm_budget.get(w) {
                        Some(&bud) if found && budgets_valid => bud,
                        _ => 0.0,
                    };
                }
                // Pairs of ellipsoids wait here for their Newton ascent, which runs
                // `PAIR_LANES` at a time; the queue is emptied before any other contact is
                // recorded, so the contacts stay in candidate order.
                let mut queue: LaneQueue<Pending> = LaneQueue::default();
                let mut found: Vec<Warm> = Vec::with_capacity(PAIR_LANES);
                let note = |r: crate::exact::Next,
                            (i, j): (usize, usize),
                            dirs: &mut [Vec3],
                            budgets: &mut [f64],
                            k: usize| {
                    dirs[k] = r.dir;
                    budgets[k] = if r.gap > 0.0 {
                        travel.budget(sph, i, j, r.gap)
                    } else {
                        0.0
                    };
                };
                let mut flush = |queue: &mut LaneQueue<Pending>,
                                 dirs: &mut [Vec3],
                                 budgets: &mut [f64],
                                 out: &mut Vec<XContact>| {
                    queue.solve(crate::exact::NEWTON_TOL, &mut found);
                    for (e, w) in found.iter().enumerate() {
                        let p = &queue.tags()[e];
                        let r = crate::exact::finish(queue, e, w, sph, out);
                        note(r, p.pair(), dirs, budgets, p.slot as usize);
                    }
                    queue.clear();
                };
                // Apart last time by more than the bodies have moved since: apart along the
                // same direction now (the direction and budget carry over). The candidates
                // left are listed first, without a branch: which ones are is unpredictable,
                // and a branch per candidate stalled the loads of the pairs tested.
                let mut todo = [0u16; EXACT_BLOCK];
                let mut m = 0;
                for (k, &q) in cand.iter().enumerate() {
                    let (i, j) = pairs[q as usize];
                    let skip =
                        (budgets[k] > 0.0) & travel.still_apart(i as usize, j as usize, budgets[k]);
                    todo[m] = k as u16;
                    m += !skip as usize;
                }
                skips += (cand.len() - m) as u64;
                for &k in &todo[..m] {
                    let k = k as usize;
                    let (i, j) = pairs[cand[k] as usize];
                    let (i, j) = (i as usize, j as usize);
                    let props = match one_material {
                        Some(p) => p,
                        None => pair_props(i, j, sph, b, table, nmat),
                    };
                    let Some(props) = props else {
                        (dirs[k], budgets[k]) = (Vec3::ZERO, 0.0);
                        continue;
                    };
                    // Without valid budgets (a resume, a restart of the travels) any warm
                    // pair may have been apart.
                    let was_apart = budgets[k] > 0.0 || !budgets_valid;
                    let dir = dirs[k];
                    match crate::exact::prepare(
                        i, j, sph, ex, pbox, props, dir, was_apart, k, &mut queue, look,
                    ) {
                        None => {
                            if queue.is_full() {
                                flush(&mut queue, dirs, budgets, out);
                            }
                        }
                        Some(r) => {
                            let next = crate::exact::Next {
                                dir: r.dir,
                                gap: r.gap,
                            };
                            if let Some(g) = r.contact {
                                flush(&mut queue, dirs, budgets, out);
                                out.push(g);
                            }
                            note(next, (i, j), dirs, budgets, k);
                        }
                    }
                }
                flush(&mut queue, dirs, budgets, out);
                skipped.fetch_add(skips, Ordering::Relaxed);
            });
        self.skipped += skipped.into_inner();
        let mut at = 0u32;
        self.xstart.push(0);
        for blk in &self.xgeom[..nb] {
            at += blk.len() as u32;
            self.xstart.push(at);
        }
    }

    /// The warm starts of the exact narrow phase (pair keys ascending, directions), for a
    /// checkpoint.
    pub fn warm_starts(&self) -> (&[u64], &[Vec3]) {
        (&self.warm_keys, &self.warm_dirs)
    }

    /// Replaces the warm starts (from a checkpoint); `None` if the keys are not ascending or
    /// the lengths differ.
    pub fn set_warm_starts(&mut self, keys: Vec<u64>, dirs: Vec<Vec3>) -> Option<()> {
        if keys.len() != dirs.len() || keys.windows(2).any(|k| k[0] >= k[1]) {
            return None;
        }
        self.warm_budget = vec![0.0; keys.len()];
        self.warm_keys = keys;
        self.warm_dirs = dirs;
        Some(())
    }

    /// Renames the warm starts' sphere indices after particles were removed (`map` is
    /// monotone, as the history's), dropping those of removed spheres.
    pub fn remap_warm_starts(&mut self, map: impl Fn(u64) -> Option<u64>) {
        let (keys, dirs): (Vec<u64>, Vec<Vec3>) = self
            .warm_keys
            .iter()
            .zip(&self.warm_dirs)
            .filter_map(|(k, d)| map(*k).map(|nk| (nk, *d)))
            .unzip();
        // Sphere indices changed: the travels start again (and void the budgets).
        self.warm_budget = vec![0.0; keys.len()];
        self.travel.restart();
        self.warm_keys = keys;
        self.warm_dirs = dirs;
    }
}

/// What the wall phase of an evaluation writes: the contacts with walls and the candidate
/// lists of plane walls. *Why apart from [`Forces`]:* for spheres this phase reads nothing
/// the pair phase writes, and runs beside it ([`Forces::evaluate`]).
#[derive(Debug, Default)]
struct WallPart {
    /// The contacts with walls, by wall, then sphere, then sub-contact.
    walls: Vec<WallContact>,
    /// Geometry of the wall contacts of exact bodies.
    xwalls: Vec<ContactGeom>,
    /// Per wall, the spheres that can touch it until the next neighbour-list build (plane
    /// walls of a closed box; `None` for the others).
    candidates: Vec<Option<Candidates>>,
    /// The neighbour-list build the candidates are of.
    candidates_build: Option<u64>,
}

impl WallPart {
    /// Sphere–wall contacts in order of wall, sphere, sub-contact. `lookup`: the exact
    /// bodies' lookups of this neighbour-list build (empty without exact bodies).
    fn find_walls(&mut self, world: &World, lookup: &[crate::exact::Lookup]) {
        let (sph, b, pbox) = (world.spheres, &world.bodies, world.pbox);
        let (table, nmat) = (world.table, world.nmat);
        if self.candidates_build != Some(world.nlist.builds)
            || self.candidates.len() != world.walls.len()
        {
            self.build_candidates(world);
        }
        self.walls.clear();
        self.xwalls.clear();
        let ex = world.exact.as_ref();
        let is_exact = |s: usize| ex.is_some_and(|e| e.is_exact(sph, s));
        let listed = |cands: &[Option<Candidates>], w: usize| {
            let wall = &world.walls[w];
            !wall.active || matches!(&cands[w], Some(c) if c.geom == wall.geom)
        };
        let nw = world.walls.len();
        let mut w = 0;
        while w < nw {
            let wall = &world.walls[w];
            if !wall.active {
                w += 1;
                continue;
            }
            if listed(&self.candidates, w) {
                // Exact bodies: the walls from here on with candidate lists, tested
                // together (a box's six planes are a few hundred candidates each, too few
                // to share one wall's among threads). Spheres: one wall at a time (their
                // tests are cheap, and six walls side by side were no faster on two
                // threads: performance.md).
                let mut end = w + 1;
                while ex.is_some() && end < nw && listed(&self.candidates, end) {
                    end += 1;
                }
                self.plane_walls(world, w..end, lookup);
                w = end;
                continue;
            }
            let props_of =
                |s: usize| table[b.material[sph.owner[s] as usize] as usize * nmat + wall.material];
            let found: Vec<(WallContact, Option<ContactGeom>)> = (0..sph.len())
                .into_par_iter()
                .with_min_len(512)
                .map_init(
                    || (MeshScratch::default(), Vec::new()),
                    |(scratch, hits), s| {
                        let x = sphere_wall_hits(wall, s, sph, pbox, scratch, hits);
                        let Some(props) = props_of(s) else {
                            return Vec::new();
                        };
                        let wc = |hit: WallHit| WallContact {
                            s: s as u32,
                            w: w as u32,
                            exact: NOT_EXACT,
                            x,
                            hit,
                            props,
                        };
                        match (is_exact(s), ex) {
                            // An exact body meets a mesh where its bounding sphere touches
                            // it (`exact::mesh_contacts`).
                            (true, Some(e)) if matches!(wall.geom, WallGeom::Mesh { .. }) => {
                                let mut found = Vec::new();
                                crate::exact::mesh_contacts(
                                    w, wall, hits, x, s, sph, b, e, pbox, props, &mut found,
                                );
                                found
                                    .into_iter()
                                    .map(|(hit, g)| (wc(hit), Some(g)))
                                    .collect::<Vec<_>>()
                            }
                            (true, Some(e)) => match hits.first() {
                                Some(&hit) => crate::exact::wall(w, wall, s, sph, b, e, props)
                                    .map(|g| vec![(wc(hit), Some(g))])
                                    .unwrap_or_default(),
                                None => Vec::new(),
                            },
                            _ => hits.iter().map(|&hit| (wc(hit), None)).collect(),
                        }
                    },
                )
                .flat_map_iter(|v| v)
                .collect();
            for (mut wc, g) in found {
                if let Some(g) = g {
                    wc.exact = self.xwalls.len() as u32;
                    self.xwalls.push(g);
                }
                self.walls.push(wc);
            }
            w += 1;
        }
    }

    /// The contacts of the walls `walls` (each inactive or with a candidate list for its
    /// present geometry), appended in order of wall and candidate.
    fn plane_walls(
        &mut self,
        world: &World,
        walls: std::ops::Range<usize>,
        lookup: &[crate::exact::Lookup],
    ) {
        let (sph, b) = (world.spheres, &world.bodies);
        let (table, nmat) = (world.table, world.nmat);
        let ex = world.exact.as_ref();
        let is_exact = |s: usize| ex.is_some_and(|e| e.is_exact(sph, s));
        let cands = &self.candidates;
        let lists = || {
            walls.clone().filter_map(|w| {
                let c = cands[w].as_ref().filter(|_| world.walls[w].active)?;
                Some((w, c.spheres.as_slice()))
            })
        };
        // The contacts of one block of candidates of wall `w`, the exact ones' geometry pushed
        // to `geoms` and indexed by their place there plus `base`.
        let block = |w: usize,
                     blk: &[u32],
                     found: &mut Vec<WallContact>,
                     geoms: &mut Vec<ContactGeom>,
                     base: u32| {
            let wall = &world.walls[w];
            let props_of =
                |s: usize| table[b.material[sph.owner[s] as usize] as usize * nmat + wall.material];
            if let (None, WallGeom::Plane { point, normal }) = (ex, &wall.geom) {
                // Spheres at a plane: first the overlaps of a run of candidates with no
                // branch, so that their position loads (far apart in memory) overlap each
                // other, then the contacts among them. The arithmetic is
                // `WallState::contact`'s.
                for part in blk.chunks(64) {
                    let mut ov = [0.0f64; 64];
                    for (o, &s) in ov.iter_mut().zip(part) {
                        let s = s as usize;
                        *o = sph.radius[s] - (sph.pos[s] - *point).dot(*normal);
                    }
                    for (&overlap, &s) in ov.iter().zip(part) {
                        // No contact unless `overlap > 0` (not for NaN), as in `contact`.
                        if overlap.is_nan() || overlap <= 0.0 {
                            continue;
                        }
                        let Some(props) = props_of(s as usize) else {
                            continue;
                        };
                        found.push(WallContact {
                            s,
                            w: w as u32,
                            exact: NOT_EXACT,
                            x: sph.pos[s as usize],
                            hit: WallHit {
                                overlap,
                                normal: *normal,
                                sub: 0,
                            },
                            props,
                        });
                    }
                }
                return;
            }
            for &s in blk {
                let s = s as usize;
                let Some(hit) = wall.contact(sph.pos[s], sph.radius[s]) else {
                    continue;
                };
                let Some(props) = props_of(s) else {
                    continue;
                };
                let mut exact = NOT_EXACT;
                if let (true, Some(e)) = (is_exact(s), ex) {
                    // The lookups are this neighbour-list build's (the overlap pass gathers
                    // them before).
                    let g = match lookup.get(s) {
                        Some(look) => crate::exact::wall_looked(w, wall, s, sph, b, e, look, props),
                        None => crate::exact::wall(w, wall, s, sph, b, e, props),
                    };
                    let Some(g) = g else {
                        continue;
                    };
                    exact = base + geoms.len() as u32;
                    geoms.push(g);
                }
                found.push(WallContact {
                    s: s as u32,
                    w: w as u32,
                    exact,
                    x: sph.pos[s],
                    hit,
                    props,
                });
            }
        };
        // A few thousand plane tests of spheres cost less than a fork and join (on two
        // threads the other thread would mostly wait); an exact body's test costs several
        // times a sphere's.
        let serial = if ex.is_some() {
            WALL_BLOCK
        } else {
            WALL_SERIAL
        };
        let total: usize = lists().map(|(_, c)| c.len()).sum();
        if total <= serial {
            // Straight into the lists: `xwalls` holds the geometry already found.
            for (w, c) in lists() {
                block(w, c, &mut self.walls, &mut self.xwalls, 0);
            }
            return;
        }
        // Blocks of candidates in parallel, each with its own contacts, joined in order of
        // wall and candidate: the same list on any number of threads.
        let tasks: Vec<(usize, &[u32])> = lists()
            .flat_map(|(w, c)| c.chunks(WALL_BLOCK).map(move |blk| (w, blk)))
            .collect();
        let found: Vec<(Vec<WallContact>, Vec<ContactGeom>)> = tasks
            .par_iter()
            .map(|&(w, blk)| {
                let (mut found, mut geoms) = (Vec::with_capacity(blk.len()), Vec::new());
                block(w, blk, &mut found, &mut geoms, 0);
                (found, geoms)
            })
            .collect();
        for (found, geoms) in found {
            let base = self.xwalls.len() as u32;
            self.walls.extend(found.into_iter().map(|mut wc| {
                if wc.exact != NOT_EXACT {
                    wc.exact += base;
                }
                wc
            }));
            self.xwalls.extend(geoms);
        }
    }

    /// Lists, per fixed plane wall, the spheres that can touch it before the neighbour list
    /// is rebuilt: until then no sphere moves more than half the skin, so a sphere farther
    /// than radius + skin from the plane now cannot reach it. Not for periodic boxes (a
    /// wrapped sphere jumps).
    fn build_candidates(&mut self, world: &World) {
        let sph = world.spheres;
        let skin = world.nlist.skin;
        let periodic = world.pbox.periodic.iter().any(|&p| p);
        self.candidates = world
            .walls
            .iter()
            .map(|wall| {
                if periodic || !matches!(wall.geom, WallGeom::Plane { .. }) {
                    return None;
                }
                let spheres = (0..sph.len() as u32)
                    .into_par_iter()
                    .with_min_len(2048)
                    .filter(|&s| {
                        let s = s as usize;
                        wall.contact(sph.pos[s], sph.radius[s] + skin).is_some()
                    })
                    .collect();
                Some(Candidates {
                    geom: wall.geom.clone(),
                    spheres,
                })
            })
            .collect();
        self.candidates_build = Some(world.nlist.builds);
    }
}

/// The sums of an evaluation, for workers that add to them at the same time (each to its own
/// particles, see [`Sink`]).
#[derive(Clone, Copy)]
struct SumPtrs {
    force: Shared<Vec3>,
    torque: Shared<Vec3>,
    wall: Shared<Vec3>,
}

/// Where the second worker of [`Sink::Mid`] starts: the pairs before it have an i of at
/// most `i_s`; `first_partner` is the neighbour list's.
#[derive(Clone, Copy)]
struct MidSplit<'a> {
    i_s: u32,
    first_partner: &'a [u32],
}

impl MidSplit<'_> {
    /// Whether particle `p` may have a term in a contact before the split: it is i of such
    /// a pair (p ≤ i_s), or j of one (a pair (i, p) with i ≤ i_s). Conservative, from the
    /// candidate pairs.
    #[inline(always)]
    fn reaches_front(&self, p: u32) -> bool {
        p <= self.i_s || self.first_partner[p as usize] <= self.i_s
    }
}

/// Where a chunk's forces go.
///
/// Every particle must receive its terms in contact order (the bits of a sequential loop on
/// any number of threads). The front worker takes the chunks from the first on and adds
/// them straight to the sums (`Direct`). The second takes them on from a split point, where
/// the front worker is expected to stop, and adds straight to the particles that no contact
/// before the split touches (`Mid`): no other worker adds to those before the records of the
/// chunks after its own, and it takes its chunks in order. A term of any other particle, and
/// the force on a wall, becomes a record, as do all the contacts of a chunk taken from the
/// back of either stretch (`Records`); the records are added afterwards, in contact order.
#[derive(Clone, Copy)]
enum Sink<'a> {
    Direct(SumPtrs),
    Mid(SumPtrs, MidSplit<'a>),
    Records,
}

/// Chunk `c` of interaction `k` (of `n` contacts): geometry into the input columns, state
/// carried from `prev`, one kernel call, then the forces, to `sink`. Returns the chunk's
/// largest overlap ratio, its first non-finite contact (global index and particle i), if
/// any, and the number of records it left from its first contact's place on.
///
/// # Safety
/// `keys` and `state` point to the new set's `n` keys and `n × state_columns` values,
/// `rec` to one record per contact (and to its particles on their own); no other thread
/// touches this chunk's entries, nor the sums of the particles the sink adds to.
#[allow(clippy::too_many_arguments)]
unsafe fn chunk(
    world: &World,
    found: &Found,
    k: usize,
    c: usize,
    n: usize,
    prev: &ContactSet,
    keys: Shared<u64>,
    state: Shared<f64>,
    rec: (Shared<ForceRec>, Shared<[u32; 2]>, Shared<Vec3>),
    s: &mut Scratch,
    sink: Sink,
) -> (f64, Option<(usize, usize)>, usize) {
    let law = &world.laws[k];
    let ns = law.state_columns();
    let base = c * CHUNK;
    let len = CHUNK.min(n - base);
    // Last step's keys and state of this chunk's place, which the merge and the state
    // carry below read after the gathers: asked for now, they arrive meanwhile. *Why:* the
    // copy of a settled chunk's state from last step's columns was 4.6 % of a dense bed's
    // samples (`perf`), waiting on lines the hardware prefetcher does not foresee (short
    // runs in several columns among the particles' random reads).
    // Whether last step's set can give this chunk its state (else the law's initial one).
    let carry = prev.state_columns() == ns && !prev.is_empty();
    if carry {
        let lo = base.min(prev.len());
        let hi = (base + len).min(prev.len());
        prefetch(&prev.keys[lo..hi]);
        for sc in 0..ns {
            prefetch(&prev.state_column(sc)[lo..hi]);
        }
    }
    let nsph = found.touch.len();
    let npairs = nsph + found.xpairs.len();
    let mut xcursor = 0;
    let items = (!found.items.is_empty()).then(|| found.items[k].as_slice());
    let (sph, b) = (world.spheres, &world.bodies);
    let pairs = &world.nlist.pairs;
    let fallback = PairProps {
        interaction: k as u32,
        young_eff: 0.0,
        shear_eff: 0.0,
        volume: law.reads_volume,
    };
    // One material pair data for every sphere pair (a single material, the usual case): no
    // table look-up per contact.
    let uniform = uniform_props(world);
    let mut max_ratio: f64 = 0.0;
    let inp = s.inputs.as_mut_ptr();
    let gi = |o: usize| items.map_or(base + o, |it| it[base + o] as usize);
    // Pairs come before walls in every interaction's order.
    let np = match items {
        None => nsph.saturating_sub(base).min(len),
        Some(it) => it[base..base + len].partition_point(|&g| (g as usize) < nsph),
    };
    // SAFETY (all column accesses below): column < 16 and o < len ≤ CHUNK, inside the scratch.
    let at = |cl: usize, o: usize| unsafe { inp.add(cl * STRIDE + o) };
    // Pairs, in three passes of short loops (gather separations; arithmetic; gather
    // velocities), so that the long latency chain of one contact (sqrt, divisions) overlaps
    // with its neighbours'. The arithmetic is exactly `contact::pair_geom`'s.
    let periodic = world.pbox.periodic.iter().any(|&p| p);
    for o in 0..np {
        let (i, j) = pairs[found.touch[gi(o)] as usize];
        s.si[o] = i;
        s.sj[o] = j;
        let (i, j) = (i as usize, j as usize);
        let d = if periodic {
            world.pbox.min_image(sph.pos[i] - sph.pos[j])
        } else {
            sph.pos[i] - sph.pos[j]
        };
        unsafe {
            *at(col::NORMAL, o) = d.x;
            *at(col::NORMAL + 1, o) = d.y;
            *at(col::NORMAL + 2, o) = d.z;
        }
        if world.single_radius.is_none() {
            unsafe { *at(col::REDUCED_RADIUS, o) = sph.radius[i] };
            s.rj[o] = sph.radius[j];
        }
    }
    if let Some(r) = world.single_radius {
        // SAFETY: one column of the scratch, `np` ≤ CHUNK values.
        unsafe { std::slice::from_raw_parts_mut(inp.add(col::REDUCED_RADIUS * STRIDE), np) }
            .fill(r);
        s.rj[..np].fill(r);
    }
    // SAFETY: five distinct columns of the scratch (each `np` ≤ CHUNK values, no overlap)
    // and the scratch's own vectors: the slices do not alias.
    let max_pairs = unsafe {
        let col = |cl: usize| std::slice::from_raw_parts_mut(inp.add(cl * STRIDE), np);
        pair_arith(PairCols {
            dx: col(col::NORMAL),
            dy: col(col::NORMAL + 1),
            dz: col(col::NORMAL + 2),
            radius: col(col::REDUCED_RADIUS),
            overlap: col(col::OVERLAP),
            rj: &mut s.rj[..np],
            arm_a: &mut s.arm_a[..np],
            ratio: &mut s.ratio[..np],
        })
    };
    max_ratio = max_ratio.max(max_pairs);
    let plain = world.plain;
    // Plain spheres of one material pair in one interaction (the usual sphere scene): the
    // same arithmetic over column slices of one length, with no owners, offsets, table or
    // index look-ups, so that the loop carries no bounds checks.
    let fast = plain && uniform.is_some() && items.is_none();
    if fast {
        // SAFETY: nine distinct input columns of the scratch (`np` ≤ CHUNK values each, no
        // overlap), this chunk's own keys (base..base + np < n) and the scratch's vectors.
        unsafe {
            let col = |cl: usize| std::slice::from_raw_parts_mut(inp.add(cl * STRIDE), np);
            let (nx, ny, nz) = (col(col::NORMAL), col(col::NORMAL + 1), col(col::NORMAL + 2));
            let rate = col(col::OVERLAP_RATE);
            let (tx, ty, tz) = (
                col(col::TANGENTIAL_VELOCITY),
                col(col::TANGENTIAL_VELOCITY + 1),
                col(col::TANGENTIAL_VELOCITY + 2),
            );
            let (wx, wy, wz) = (
                col(col::RELATIVE_ANGULAR_VELOCITY),
                col(col::RELATIVE_ANGULAR_VELOCITY + 1),
                col(col::RELATIVE_ANGULAR_VELOCITY + 2),
            );
            let my_keys = std::slice::from_raw_parts_mut(keys.ptr().add(base), np);
            let (si, sj) = (&s.si[..np], &s.sj[..np]);
            let w = s.work.as_mut_ptr();
            let wcol = |cl: usize| std::slice::from_raw_parts_mut(w.add(cl * STRIDE), np);
            let w3 = |cl: usize| [wcol(cl), wcol(cl + 1), wcol(cl + 2)];
            let (mut vi, mut wi) = (w3(wk::VEL_I), w3(wk::OMEGA_I));
            let (mut vj, mut wj) = (w3(wk::VEL_J), w3(wk::OMEGA_J));
            let (vel, omega) = (b.vel, b.omega);
            // The gathers, then the arithmetic as one loop over columns (vectorised).
            for o in 0..np {
                let (i, j) = (si[o] as usize, sj[o] as usize);
                put3(&mut vi, o, vel[i]);
                put3(&mut wi, o, omega[i]);
                put3(&mut vj, o, vel[j]);
                put3(&mut wj, o, omega[j]);
                my_keys[o] = (i as u64) << 32 | j as u64;
            }
            s.pi[..np].copy_from_slice(si);
            s.pj[..np].copy_from_slice(sj);
            kin_arith(KinCols {
                n: [nx, ny, nz],
                arm_a: &s.arm_a[..np],
                rj: &s.rj[..np],
                vi: vi.each_ref().map(|c| &**c),
                wi: wi.each_ref().map(|c| &**c),
                vj: vj.each_ref().map(|c| &**c),
                wj: wj.each_ref().map(|c| &**c),
                rate,
                vt: [tx, ty, tz],
                wr: [wx, wy, wz],
                la: w3(wk::LEVER_A),
                lb: w3(wk::LEVER_B),
            });
            if world.reduced_mass.is_none() {
                let red = col(col::REDUCED_MASS);
                for o in 0..np {
                    let (mi, mj) = (b.mass[si[o] as usize], b.mass[sj[o] as usize]);
                    red[o] = mi * mj / (mi + mj);
                }
            }
        }
    }
    let wp = s.work.as_mut_ptr();
    // SAFETY: column cl < wk::COLUMNS, o < CHUNK: inside the work columns.
    let put = |cl: usize, o: usize, v: Vec3| unsafe {
        *wp.add(cl * STRIDE + o) = v.x;
        *wp.add((cl + 1) * STRIDE + o) = v.y;
        *wp.add((cl + 2) * STRIDE + o) = v.z;
    };
    for o in 0..if fast { 0 } else { np } {
        let (i, j) = (s.si[o] as usize, s.sj[o] as usize);
        let (pi, pj) = if plain {
            (i, j)
        } else {
            (sph.owner[i] as usize, sph.owner[j] as usize)
        };
        if uniform.is_none() {
            let props = pair_props(i, j, sph, b, world.table, world.nmat).unwrap_or(fallback);
            unsafe {
                *at(col::YOUNG_EFF, o) = props.young_eff;
                *at(col::SHEAR_EFF, o) = props.shear_eff;
            }
        }
        unsafe {
            let normal = Vec3::new(
                *at(col::NORMAL, o),
                *at(col::NORMAL + 1, o),
                *at(col::NORMAL + 2, o),
            );
            let (off_i, off_j) = if plain {
                (Vec3::ZERO, Vec3::ZERO)
            } else {
                (sph.offset[i], sph.offset[j])
            };
            let lever_a = off_i - normal * s.arm_a[o];
            let lever_b = off_j + normal * s.rj[o];
            let (vel, omega) = (b.vel, b.omega);
            let v_rel = vel[pi] + omega[pi].cross(lever_a) - vel[pj] - omega[pj].cross(lever_b);
            let vn = v_rel.dot(normal);
            let vt = v_rel - normal * vn;
            let wr = omega[pi] - omega[pj];
            if world.reduced_mass.is_none() {
                let (mi, mj) = (b.mass[pi], b.mass[pj]);
                *at(col::REDUCED_MASS, o) = mi * mj / (mi + mj);
            }
            *at(col::OVERLAP_RATE, o) = -vn;
            *at(col::TANGENTIAL_VELOCITY, o) = vt.x;
            *at(col::TANGENTIAL_VELOCITY + 1, o) = vt.y;
            *at(col::TANGENTIAL_VELOCITY + 2, o) = vt.z;
            *at(col::RELATIVE_ANGULAR_VELOCITY, o) = wr.x;
            *at(col::RELATIVE_ANGULAR_VELOCITY + 1, o) = wr.y;
            *at(col::RELATIVE_ANGULAR_VELOCITY + 2, o) = wr.z;
            put(wk::LEVER_A, o, lever_a);
            put(wk::LEVER_B, o, lever_b);
            *keys.ptr().add(base + o) = (i as u64) << 32 | j as u64;
            s.pi[o] = pi as u32;
            s.pj[o] = pj as u32;
        }
    }
    // The columns that are the same for every pair, filled as streams.
    // SAFETY: three distinct columns of the scratch, `np` ≤ CHUNK values each.
    unsafe {
        let col = |cl: usize| std::slice::from_raw_parts_mut(inp.add(cl * STRIDE), np);
        if let Some(p) = uniform {
            col(col::YOUNG_EFF).fill(p.young_eff);
            col(col::SHEAR_EFF).fill(p.shear_eff);
        }
        col(col::DT).fill(world.dt);
        if let Some(m) = world.reduced_mass {
            col(col::REDUCED_MASS).fill(m);
        }
    }
    // A law on the overlap volume: the lens of each sphere pair (closed form).
    if law.reads_volume {
        for o in 0..np {
            let (i, j) = (s.si[o] as usize, s.sj[o] as usize);
            let (ri, rj) = (sph.radius[i], sph.radius[j]);
            // SAFETY: columns < CONTACT_INPUT_COLUMNS, o < np ≤ CHUNK.
            unsafe {
                let d = ri + rj - *at(col::OVERLAP, o);
                let (v, a) = crate::geometry::overlap_volume::sphere_lens(ri, rj, d);
                *at(col::OVERLAP_VOLUME, o) = v;
                *at(col::CONTACT_AREA, o) = a;
            }
        }
    }
    // Exact-surface pairs (precomputed), then walls.
    for o in np..len {
        let t = base + o;
        let g = gi(o);
        // By reference where the record exists already (no copy of it); an exact pair's
        // geometry with its kinematics and material data formed here, as for spheres.
        let owned;
        let geom: &ContactGeom = if g < npairs {
            let x = found.xpairs.get(g - nsph, &mut xcursor);
            let props = match uniform {
                Some(p) => p,
                None => pair_props(x.a as usize, x.b as usize, sph, b, world.table, world.nmat)
                    .unwrap_or(fallback),
            };
            owned = x.expand(sph, b, props);
            &owned
        } else {
            let wc = &found.walls[g - npairs];
            let w = wc.w as usize;
            if wc.exact != NOT_EXACT {
                &found.xwalls[wc.exact as usize]
            } else {
                owned = wall_geom(
                    w,
                    &world.walls[w],
                    wc.s as usize,
                    wc.x,
                    &wc.hit,
                    sph,
                    b,
                    wc.props,
                );
                &owned
            }
        };
        let vals = geom.law_inputs(world.dt);
        for (cl, v) in vals.iter().enumerate() {
            unsafe { *at(cl, o) = *v };
        }
        put(wk::LEVER_A, o, geom.lever_a);
        put(wk::LEVER_B, o, geom.lever_b);
        // SAFETY: t < n, this chunk's own key and record.
        unsafe {
            *keys.ptr().add(t) = geom.key;
        }
        s.pi[o] = sph.owner[geom.a as usize];
        s.pj[o] = if geom.wall {
            geom.b | WALL_J
        } else {
            sph.owner[geom.b as usize]
        };
        max_ratio = max_ratio.max(geom.ratio);
    }
    // The state: carried by key from the last committed set, else the law's initial one.
    // SAFETY: this chunk's keys, written above.
    let my_keys = unsafe { std::slice::from_raw_parts(keys.ptr().add(base), len) };
    // First where each contact's state comes from (a merge of two sorted key lists), then
    // the copy column by column: the merge's branches stay out of the copy, and each state
    // column is read and written as one stream.
    let from = &mut s.from[..len];
    // The usual chunk of a settled bed: no contact made or lost, so its keys are one run of
    // the last set's, found by comparing the two slices (no merge), and its state is copied
    // as a block. Otherwise no such run exists (a run starts at the first key's place).
    let mut run = None;
    if carry {
        let pk = prev.keys.as_slice();
        // The contacts before this chunk mostly were there last step too: the first key's
        // place is near `base`.
        let mut q = partition_near(pk, base, my_keys[0]);
        if pk.get(q..q + len) == Some(my_keys) {
            run = Some(q);
        } else {
            for (f, key) in from.iter_mut().zip(my_keys) {
                while q < pk.len() && pk[q] < *key {
                    q += 1;
                }
                *f = if q < pk.len() && pk[q] == *key {
                    q as u32
                } else {
                    NEW_CONTACT
                };
            }
        }
    } else {
        from.fill(NEW_CONTACT);
    }
    for sc in 0..ns {
        let init = law.state_init[sc];
        let src: &[f64] = if carry { prev.state_column(sc) } else { &[] };
        // SAFETY: column sc of n values, this chunk's contacts base..base + len.
        let dst = unsafe { std::slice::from_raw_parts_mut(state.ptr().add(sc * n + base), len) };
        if let Some(f0) = run {
            dst.copy_from_slice(&src[f0..f0 + len]);
            continue;
        }
        // A new contact's index (NEW_CONTACT) is past every set's end: one test does both.
        for (d, &f) in dst.iter_mut().zip(from.iter()) {
            *d = src.get(f as usize).copied().unwrap_or(init);
        }
    }
    // Outputs a law does not write must read as zero (the rolling torque is read only from
    // a law that writes it).
    let nout = if law.writes_forces {
        0
    } else if law.has_rolling_torque {
        CONTACT_OUTPUT_COLUMNS
    } else {
        col::OUT_ROLLING_TORQUE
    };
    for cl in 0..nout {
        s.outputs[cl * STRIDE..cl * STRIDE + len].fill(0.0);
    }
    // SAFETY: the kernel's layout contract (see `ContactKernel`): 18 input columns and
    // 7 output columns of at least `len` values in the scratch, `ns` state columns of
    // this chunk in the new set.
    unsafe {
        let inputs: [*const f64; CONTACT_INPUT_COLUMNS] =
            std::array::from_fn(|cl| inp.add(cl * STRIDE) as *const f64);
        let out = s.outputs.as_mut_ptr();
        let outputs: [*mut f64; CONTACT_OUTPUT_COLUMNS] =
            std::array::from_fn(|cl| out.add(cl * STRIDE));
        let mut state_cols: [*mut f64; 8] = [std::ptr::null_mut(); 8];
        let heap: Vec<*mut f64>;
        let state_ptr: *const *mut f64 = if ns == 0 {
            std::ptr::NonNull::<*mut f64>::dangling().as_ptr() as *const *mut f64
        } else if ns <= state_cols.len() {
            for (sc, p) in state_cols.iter_mut().enumerate().take(ns) {
                *p = state.ptr().add(sc * n + base);
            }
            state_cols.as_ptr()
        } else {
            heap = (0..ns).map(|sc| state.ptr().add(sc * n + base)).collect();
            heap.as_ptr()
        };
        law.call(
            len,
            inputs.as_ptr(),
            law.params.as_ptr(),
            state_ptr,
            outputs.as_ptr(),
        );
    }
    // Forces and torques into the records, over column slices of one length (no bounds
    // checks); finiteness is gathered without a branch and the first bad contact is looked
    // for only if there is one.
    let out = &s.outputs;
    let ocol = |cl: usize| &out[cl * STRIDE..cl * STRIDE + len];
    // SAFETY: three input columns of the scratch, `len` ≤ CHUNK values each, read only.
    let icol = |cl: usize| unsafe { std::slice::from_raw_parts(inp.add(cl * STRIDE), len) };
    let (nx, ny, nz) = (
        icol(col::NORMAL),
        icol(col::NORMAL + 1),
        icol(col::NORMAL + 2),
    );
    let fnc = ocol(col::OUT_NORMAL_FORCE);
    let (ftx, fty, ftz) = (
        ocol(col::OUT_TANGENTIAL_FORCE),
        ocol(col::OUT_TANGENTIAL_FORCE + 1),
        ocol(col::OUT_TANGENTIAL_FORCE + 2),
    );
    let roll = law.has_rolling_torque.then(|| {
        (
            ocol(col::OUT_ROLLING_TORQUE),
            ocol(col::OUT_ROLLING_TORQUE + 1),
            ocol(col::OUT_ROLLING_TORQUE + 2),
        )
    });
    let force = |o: usize| {
        let normal = Vec3::new(nx[o], ny[o], nz[o]);
        let f = normal * fnc[o] + Vec3::new(ftx[o], fty[o], ftz[o]);
        let rolling = match roll {
            Some((rx, ry, rz)) => Vec3::new(rx[o], ry[o], rz[o]),
            None => Vec3::ZERO,
        };
        (f, rolling)
    };
    let gi = |o: usize| items.map_or(base + o, |it| it[base + o] as usize);
    // τ_a serves for both, and τ_b is not formed.
    let same_arms = same_arms(world, k, items.is_some());
    let w = s.work.as_mut_ptr();
    // SAFETY: distinct work columns, `len` ≤ CHUNK values each; the mutable slices end with
    // the call, before the shared ones below are made.
    unsafe {
        let wcol = |cl: usize| std::slice::from_raw_parts_mut(w.add(cl * STRIDE), len);
        let w3 = |cl: usize| [wcol(cl), wcol(cl + 1), wcol(cl + 2)];
        let lever = |cl: usize| {
            let [x, y, z] = w3(cl);
            [&*x, &*y, &*z]
        };
        force_arith(ForceCols {
            n: [nx, ny, nz],
            fnorm: fnc,
            ft: [ftx, fty, ftz],
            roll: roll.map(|(x, y, z)| [x, y, z]),
            la: lever(wk::LEVER_A),
            lb: lever(wk::LEVER_B),
            f: w3(wk::FORCE),
            ta: w3(wk::TORQUE_A),
            tb: w3(wk::TORQUE_B),
            with_b: !same_arms,
        });
    }
    // SAFETY: work columns written just above, read only from here on.
    let r3 = |cl: usize| unsafe {
        let c = |k: usize| std::slice::from_raw_parts(w.add((cl + k) * STRIDE) as *const f64, len);
        [c(0), c(1), c(2)]
    };
    let (ff, ta) = (r3(wk::FORCE), r3(wk::TORQUE_A));
    let tb = if same_arms { ta } else { r3(wk::TORQUE_B) };
    let finite = ff.iter().all(|c| c.iter().all(|v| v.is_finite()))
        && roll.is_none_or(|(x, y, z)| [x, y, z].iter().all(|c| c.iter().all(|v| v.is_finite())));
    let (pi, pj) = (&s.pi[..len], &s.pj[..len]);
    let at3 = |c: &[&[f64]; 3], o: usize| Vec3::new(c[0][o], c[1][o], c[2][o]);
    let mut nrec = 0;
    match sink {
        // Straight into the sums, in contact order (the order of the records): the front
        // worker's chunks, see `Forces::evaluate`.
        // SAFETY (the sums): particles and walls of this step's contacts, which no other
        // worker adds to now (see `Sink`).
        Sink::Direct(sp) => {
            let (force, torque, wall) = (sp.force.ptr(), sp.torque.ptr(), sp.wall.ptr());
            // The contacts of one particle i follow each other (pairs are sorted by i, and
            // no j equals its contact's i): its force and torque are summed in registers
            // over the run and stored once, the same additions in the same order.
            let mut o = 0;
            while o < len {
                let i = pi[o];
                let iu = i as usize;
                let (mut fi, mut ti) = (*force.add(iu), *torque.add(iu));
                while o < len && pi[o] == i {
                    let f = at3(&ff, o);
                    fi += f;
                    ti += at3(&ta, o);
                    let j = pj[o];
                    if j & WALL_J != 0 {
                        *wall.add((j & !WALL_J) as usize) -= f;
                    } else {
                        let j = j as usize;
                        *force.add(j) -= f;
                        *torque.add(j) += at3(&tb, o);
                    }
                    o += 1;
                }
                *force.add(iu) = fi;
                *torque.add(iu) = ti;
            }
        }
        // The particles out of the front worker's reach straight into the sums, as above;
        // the terms of the others and the forces on walls as records, packed from the
        // chunk's first place on, in contact order (the chunk's contacts are `base..`).
        Sink::Mid(sp, split) => {
            let (force, torque) = (sp.force.ptr(), sp.torque.ptr());
            let mut o = 0;
            while o < len {
                let i = pi[o];
                let iu = i as usize;
                let own_i = !split.reaches_front(i);
                let (mut fi, mut ti) = if own_i {
                    (*force.add(iu), *torque.add(iu))
                } else {
                    (Vec3::ZERO, Vec3::ZERO)
                };
                while o < len && pi[o] == i {
                    let (f, t) = (at3(&ff, o), at3(&ta, o));
                    let j = pj[o];
                    let own_j = j & WALL_J == 0 && !split.reaches_front(j);
                    if own_i {
                        fi += f;
                        ti += t;
                    }
                    if own_j {
                        *force.add(j as usize) -= f;
                        *torque.add(j as usize) += at3(&tb, o);
                    }
                    if !(own_i && own_j) {
                        let at = base + nrec;
                        *rec.0.ptr().add(at) = ForceRec { f, ta: t };
                        *rec.1.ptr().add(at) = [
                            if own_i { i | DONE_I } else { i },
                            if own_j { NO_J } else { j },
                        ];
                        if !same_arms {
                            *rec.2.ptr().add(at) = at3(&tb, o);
                        }
                        nrec += 1;
                    }
                    o += 1;
                }
                if own_i {
                    *force.add(iu) = fi;
                    *torque.add(iu) = ti;
                }
            }
        }
        Sink::Records => {
            nrec = len;
            for o in 0..len {
                // SAFETY: this chunk's own record.
                let (r, ij) =
                    unsafe { (&mut *rec.0.ptr().add(gi(o)), &mut *rec.1.ptr().add(gi(o))) };
                *r = ForceRec {
                    f: at3(&ff, o),
                    ta: at3(&ta, o),
                };
                *ij = [pi[o], pj[o]];
                if !same_arms {
                    // SAFETY: this chunk's own entry (the torques are kept, see `evaluate`).
                    unsafe { *rec.2.ptr().add(gi(o)) = at3(&tb, o) };
                }
            }
        }
    }
    let first_bad = if finite {
        None
    } else {
        (0..len)
            .find(|&o| {
                let (f, rolling) = force(o);
                !(f.is_finite() && rolling.is_finite())
            })
            .map(|o| (gi(o), pi[o] as usize))
    };
    (max_ratio, first_bad, nrec)
}

/// `keys.partition_point(|&x| x < key)` for sorted `keys`, searched outwards from `guess`
/// (doubling steps, then halving): a few probes in neighbouring cache lines when the answer
/// is near the guess, where a search of the whole list takes ~16 probes far apart.
fn partition_near(keys: &[u64], guess: usize, key: u64) -> usize {
    let n = keys.len();
    let g = guess.min(n);
    // The answer p satisfies keys[..p] < key <= keys[p..]; bracket it in [lo, hi].
    let (mut lo, mut hi) = if g < n && keys[g] < key {
        // p > g: step right.
        let mut step = 1;
        let mut lo = g + 1;
        loop {
            let probe = g + step;
            if probe >= n {
                break (lo, n);
            }
            if keys[probe] >= key {
                break (lo, probe);
            }
            lo = probe + 1;
            step *= 2;
        }
    } else {
        // p <= g: step left.
        let mut step = 1;
        let mut hi = g;
        loop {
            if step > g {
                break (0, hi);
            }
            let probe = g - step;
            if keys[probe] < key {
                break (probe + 1, hi);
            }
            hi = probe;
            step *= 2;
        }
    };
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if keys[mid] < key {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo
}

/// `a` and `b` under one `rayon::join`, with the seconds each one took itself (for
/// `Lap::charge_split`).
fn timed_join(a: impl FnOnce() + Send, b: impl FnOnce() + Send) -> (f64, f64) {
    fn timed(f: impl FnOnce()) -> f64 {
        let t = std::time::Instant::now();
        f();
        t.elapsed().as_secs_f64()
    }
    rayon::join(|| timed(a), || timed(b))
}

/// Asks the CPU to bring the cache lines of `s` into L1, without waiting for them.
#[inline(always)]
fn prefetch<T>(s: &[T]) {
    #[cfg(target_arch = "x86_64")]
    {
        let bytes = std::mem::size_of_val(s);
        let p = s.as_ptr() as *const i8;
        // Line k of those `s` spans starts `64 k - lead` bytes into `s` (k ≥ 1), inside it.
        let lead = p as usize % 64;
        for k in 0..(lead + bytes).div_ceil(64) {
            // SAFETY: a prefetch has no effect on memory; the address lies inside `s` (at
            // its start when it is empty).
            unsafe {
                std::arch::x86_64::_mm_prefetch(
                    p.add((64 * k).saturating_sub(lead)),
                    std::arch::x86_64::_MM_HINT_T0,
                )
            };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = s;
}

/// The overlap test of equal spheres (`|x_i − x_j|² < rs2`) over `pairs`, the `base`-th
/// pair of the list onwards: the list indices of the touching ones into `out` (one entry per
/// pair at least), their number returned. Four pairs at a time where the CPU has AVX: each
/// centre one masked load, the four squared distances summed in [`Vec3::norm2`]'s order,
/// so the same bits as the scalar loop. *Why:* the scalar loop (two bounds checks, the
/// components one or two at a time) was 12–14 % of a dense bed's samples (`perf`, S1 and S1d).
fn touching_pairs(
    pos: &[Vec3],
    pairs: &[(u32, u32)],
    base: u32,
    rs2: f64,
    out: &mut [u32],
) -> usize {
    assert!(out.len() >= pairs.len());
    #[cfg(target_arch = "x86_64")]
    {
        // The unchecked loads below need every index inside `pos` (the list is built for the
        // current spheres; checked here once per block, cheaply).
        let top = pairs.iter().fold(0u32, |t, &(i, j)| t.max(i).max(j));
        if crate::lanes::simd() != crate::lanes::Simd::Baseline && (top as usize) < pos.len() {
            // SAFETY: the CPU has AVX (`simd`); every index is below `pos.len()` and `out`
            // has an entry per pair (asserted).
            return unsafe { touching_pairs_avx(pos, pairs, base, rs2, out) };
        }
    }
    touching_pairs_scalar(pos, pairs, base, rs2, out)
}

/// The portable loop of [`touching_pairs`]; `out` has an entry per pair.
fn touching_pairs_scalar(
    pos: &[Vec3],
    pairs: &[(u32, u32)],
    base: u32,
    rs2: f64,
    out: &mut [u32],
) -> usize {
    let mut m = 0;
    for (q, &(i, j)) in pairs.iter().enumerate() {
        let touching = (pos[i as usize] - pos[j as usize]).norm2() < rs2;
        // Branch-free compaction: about half the pairs touch, unpredictably.
        out[m] = base + q as u32;
        m += touching as usize;
    }
    m
}

/// [`touching_pairs`] with AVX, four pairs at a time, then the rest as the scalar loop.
///
/// # Safety
/// The CPU must support AVX; every index of `pairs` is below `pos.len()`; `out` has an
/// entry per pair.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn touching_pairs_avx(
    pos: &[Vec3],
    pairs: &[(u32, u32)],
    base: u32,
    rs2: f64,
    out: &mut [u32],
) -> usize {
    use std::arch::x86_64::*;
    // The set lanes of each 4-bit mask, packed to the front.
    const PACK: [[u32; 4]; 16] = {
        let mut t = [[0u32; 4]; 16];
        let mut mask = 0;
        while mask < 16 {
            let (mut k, mut lane) = (0, 0);
            while lane < 4 {
                if mask & (1 << lane) != 0 {
                    t[mask][k] = lane as u32;
                    k += 1;
                }
                lane += 1;
            }
            mask += 1;
        }
        t
    };
    let n = pairs.len();
    let p = pos.as_ptr() as *const f64;
    let op = out.as_mut_ptr();
    // x, y, z of a centre, the fourth lane zero (never read from memory).
    let xyz = _mm256_set_epi64x(0, -1, -1, -1);
    let limit = _mm256_set1_pd(rs2);
    let (mut m, mut q) = (0usize, 0usize);
    while q + 4 <= n {
        // SAFETY (the loads): i, j < pos.len(), so the three doubles of each centre lie in
        // `pos`; the masked-off lane is not accessed.
        let d2 = |k: usize| {
            let (i, j) = *pairs.get_unchecked(q + k);
            let a = _mm256_maskload_pd(p.add(3 * i as usize), xyz);
            let b = _mm256_maskload_pd(p.add(3 * j as usize), xyz);
            let d = _mm256_sub_pd(a, b);
            _mm256_mul_pd(d, d)
        };
        let (d0, d1, d2_, d3) = (d2(0), d2(1), d2(2), d2(3));
        // [x²+y² of 0, of 1, z² of 0, of 1] and the same of 2 and 3; then (x²+y²)+z², the
        // order of `norm2` (the zero lane adds exactly nothing).
        let s01 = _mm256_hadd_pd(d0, d1);
        let s23 = _mm256_hadd_pd(d2_, d3);
        let xy = _mm256_permute2f128_pd(s01, s23, 0x20);
        let z = _mm256_permute2f128_pd(s01, s23, 0x31);
        let n2 = _mm256_add_pd(xy, z);
        let mask = _mm256_movemask_pd(_mm256_cmp_pd(n2, limit, _CMP_LT_OQ)) as usize;
        // The touching pairs' indices, packed, stored as four (m ≤ q, so m + 4 ≤ n).
        let lanes = _mm_loadu_si128(PACK[mask].as_ptr() as *const __m128i);
        let idx = _mm_add_epi32(lanes, _mm_set1_epi32((base as usize + q) as i32));
        _mm_storeu_si128(op.add(m) as *mut __m128i, idx);
        m += mask.count_ones() as usize;
        q += 4;
    }
    m + touching_pairs_scalar(pos, &pairs[q..], base + q as u32, rs2, &mut out[m..])
}

/// Writes `v` at row `o` of three columns.
#[inline(always)]
fn put3(c: &mut [&mut [f64]; 3], o: usize, v: Vec3) {
    c[0][o] = v.x;
    c[1][o] = v.y;
    c[2][o] = v.z;
}

/// The columns of [`kin_arith`], all of the same length: in, the unit normal, the contact
/// point's distances from the two centres and the gathered velocities of plain spheres; out,
/// the law's kinematic inputs and the levers.
struct KinCols<'a> {
    n: [&'a mut [f64]; 3],
    arm_a: &'a [f64],
    rj: &'a [f64],
    vi: [&'a [f64]; 3],
    wi: [&'a [f64]; 3],
    vj: [&'a [f64]; 3],
    wj: [&'a [f64]; 3],
    rate: &'a mut [f64],
    vt: [&'a mut [f64]; 3],
    wr: [&'a mut [f64]; 3],
    la: [&'a mut [f64]; 3],
    lb: [&'a mut [f64]; 3],
}

/// The kinematics of plain-sphere contacts over columns: the operations of the general
/// loop in [`chunk`] in the same order (so the same bits), as one loop with no gathers, so
/// that it vectorises (AVX where the CPU has it, see [`pair_arith`]).
#[inline]
fn kin_arith(c: KinCols) {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::lanes::simd() != crate::lanes::Simd::Baseline {
            // SAFETY: the CPU supports AVX (`simd` checked).
            return unsafe { kin_arith_avx(c) };
        }
    }
    kin_arith_body(c)
}

/// [`kin_arith_body`] compiled for AVX.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn kin_arith_avx(c: KinCols) {
    kin_arith_body(c)
}

/// The portable body of [`kin_arith`]: the columns handed on as separate arguments (see
/// [`force_arith_body`]).
#[inline(always)]
fn kin_arith_body(c: KinCols) {
    let [nx, ny, nz] = c.n;
    let [tx, ty, tz] = c.vt;
    let [wx, wy, wz] = c.wr;
    let [lax, lay, laz] = c.la;
    let [lbx, lby, lbz] = c.lb;
    let [vi, wi, vj, wj] = [c.vi, c.wi, c.vj, c.wj];
    kin_cols(
        [nx, ny, nz].map(|x| &*x),
        c.arm_a,
        c.rj,
        [vi[0], vi[1], vi[2], wi[0], wi[1], wi[2]],
        [vj[0], vj[1], vj[2], wj[0], wj[1], wj[2]],
        c.rate,
        tx,
        ty,
        tz,
        wx,
        wy,
        wz,
        lax,
        lay,
        laz,
        lbx,
        lby,
        lbz,
    );
}

/// The loop of [`kin_arith_body`], one slice per argument.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn kin_cols(
    nn: [&[f64]; 3],
    arm_a: &[f64],
    rj: &[f64],
    i: [&[f64]; 6],
    j: [&[f64]; 6],
    rate: &mut [f64],
    tx: &mut [f64],
    ty: &mut [f64],
    tz: &mut [f64],
    wx: &mut [f64],
    wy: &mut [f64],
    wz: &mut [f64],
    lax: &mut [f64],
    lay: &mut [f64],
    laz: &mut [f64],
    lbx: &mut [f64],
    lby: &mut [f64],
    lbz: &mut [f64],
) {
    let n = rate.len();
    let (nx, ny, nz) = (&nn[0][..n], &nn[1][..n], &nn[2][..n]);
    let (arm_a, rj) = (&arm_a[..n], &rj[..n]);
    let i = i.map(|c| &c[..n]);
    let j = j.map(|c| &c[..n]);
    let (tx, ty, tz) = (&mut tx[..n], &mut ty[..n], &mut tz[..n]);
    let (wx, wy, wz) = (&mut wx[..n], &mut wy[..n], &mut wz[..n]);
    let (lax, lay, laz) = (&mut lax[..n], &mut lay[..n], &mut laz[..n]);
    let (lbx, lby, lbz) = (&mut lbx[..n], &mut lby[..n], &mut lbz[..n]);
    for o in 0..n {
        let normal = Vec3::new(nx[o], ny[o], nz[o]);
        let v_i = Vec3::new(i[0][o], i[1][o], i[2][o]);
        let w_i = Vec3::new(i[3][o], i[4][o], i[5][o]);
        let v_j = Vec3::new(j[0][o], j[1][o], j[2][o]);
        let w_j = Vec3::new(j[3][o], j[4][o], j[5][o]);
        // A plain sphere's offset is exactly +0 (a rotated zero vector).
        let lever_a = Vec3::ZERO - normal * arm_a[o];
        let lever_b = Vec3::ZERO + normal * rj[o];
        let v_rel = v_i + w_i.cross(lever_a) - v_j - w_j.cross(lever_b);
        let vn = v_rel.dot(normal);
        let vt = v_rel - normal * vn;
        let wr = w_i - w_j;
        rate[o] = -vn;
        (tx[o], ty[o], tz[o]) = (vt.x, vt.y, vt.z);
        (wx[o], wy[o], wz[o]) = (wr.x, wr.y, wr.z);
        (lax[o], lay[o], laz[o]) = (lever_a.x, lever_a.y, lever_a.z);
        (lbx[o], lby[o], lbz[o]) = (lever_b.x, lever_b.y, lever_b.z);
    }
}

/// The columns of [`force_arith`], all of the same length: in, the normal, the law's
/// outputs and the levers; out, the force on i and the torques on i and j.
struct ForceCols<'a> {
    n: [&'a [f64]; 3],
    fnorm: &'a [f64],
    ft: [&'a [f64]; 3],
    roll: Option<[&'a [f64]; 3]>,
    la: [&'a [f64]; 3],
    lb: [&'a [f64]; 3],
    f: [&'a mut [f64]; 3],
    ta: [&'a mut [f64]; 3],
    tb: [&'a mut [f64]; 3],
    /// Whether to form τ_b (left unset otherwise: see `chunk`'s `same_arms`).
    with_b: bool,
}

/// Force and torques of every contact of a chunk over columns (vectorised; AVX where the
/// CPU has it): f = n·F_n + F_t, τ_a = a × f + τ_r, τ_b = b × (−f) − τ_r, the same
/// operations in the same order as per contact.
#[inline]
fn force_arith(c: ForceCols) {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::lanes::simd() != crate::lanes::Simd::Baseline {
            // SAFETY: the CPU supports AVX (`simd` checked).
            return unsafe { force_arith_avx(c) };
        }
    }
    force_arith_body(c)
}

/// [`force_arith_body`] compiled for AVX.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn force_arith_avx(c: ForceCols) {
    force_arith_body(c)
}

/// The portable body of [`force_arith`]: the columns are handed on as separate arguments,
/// whose no-alias guarantee lets the loops vectorise without run-time overlap checks (too
/// many for the vectoriser with this many columns).
#[inline(always)]
fn force_arith_body(c: ForceCols) {
    let [fx, fy, fz] = c.f;
    let [ax, ay, az] = c.ta;
    let [bx, by, bz] = c.tb;
    let z: &[f64] = &[];
    let (r, roll) = match c.roll {
        Some(r) => (r, true),
        None => ([z, z, z], false),
    };
    if c.with_b {
        force_cols::<true>(
            c.n, c.fnorm, c.ft, c.la, c.lb, r, roll, fx, fy, fz, ax, ay, az, bx, by, bz,
        );
    } else {
        force_cols::<false>(
            c.n, c.fnorm, c.ft, c.la, c.lb, r, roll, fx, fy, fz, ax, ay, az, bx, by, bz,
        );
    }
}

/// The loops of [`force_arith_body`], one slice per argument; τ_b only with `B`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn force_cols<const B: bool>(
    nn: [&[f64]; 3],
    fnorm: &[f64],
    ft: [&[f64]; 3],
    la: [&[f64]; 3],
    lb: [&[f64]; 3],
    r: [&[f64]; 3],
    roll: bool,
    fx: &mut [f64],
    fy: &mut [f64],
    fz: &mut [f64],
    ax: &mut [f64],
    ay: &mut [f64],
    az: &mut [f64],
    bx: &mut [f64],
    by: &mut [f64],
    bz: &mut [f64],
) {
    let n = fnorm.len();
    let (fx, fy, fz) = (&mut fx[..n], &mut fy[..n], &mut fz[..n]);
    let (ax, ay, az) = (&mut ax[..n], &mut ay[..n], &mut az[..n]);
    let (bx, by, bz) = (&mut bx[..n], &mut by[..n], &mut bz[..n]);
    let (nx, ny, nz) = (&nn[0][..n], &nn[1][..n], &nn[2][..n]);
    let (tx, ty, tz) = (&ft[0][..n], &ft[1][..n], &ft[2][..n]);
    let (lax, lay, laz) = (&la[0][..n], &la[1][..n], &la[2][..n]);
    let (lbx, lby, lbz) = (&lb[0][..n], &lb[1][..n], &lb[2][..n]);
    for o in 0..n {
        let f = Vec3::new(nx[o], ny[o], nz[o]) * fnorm[o] + Vec3::new(tx[o], ty[o], tz[o]);
        // Without a rolling torque the zero is still added: it turns a −0 into +0, as the
        // per-contact form did.
        let a = Vec3::new(lax[o], lay[o], laz[o]).cross(f) + Vec3::ZERO;
        (fx[o], fy[o], fz[o]) = (f.x, f.y, f.z);
        (ax[o], ay[o], az[o]) = (a.x, a.y, a.z);
        if B {
            let b = Vec3::new(lbx[o], lby[o], lbz[o]).cross(-f) - Vec3::ZERO;
            (bx[o], by[o], bz[o]) = (b.x, b.y, b.z);
        }
    }
    if roll {
        let (rx, ry, rz) = (&r[0][..n], &r[1][..n], &r[2][..n]);
        for o in 0..n {
            // (a × f + 0) + τ_r is not a × f + τ_r when a × f is −0 and τ_r is −0: redo it.
            let f = Vec3::new(fx[o], fy[o], fz[o]);
            let rolling = Vec3::new(rx[o], ry[o], rz[o]);
            let a = Vec3::new(lax[o], lay[o], laz[o]).cross(f) + rolling;
            let b = Vec3::new(lbx[o], lby[o], lbz[o]).cross(-f) - rolling;
            (ax[o], ay[o], az[o]) = (a.x, a.y, a.z);
            (bx[o], by[o], bz[o]) = (b.x, b.y, b.z);
        }
    }
}

/// The columns of [`pair_arith`], all of the same length. On entry `dx, dy, dz` hold the
/// separation `x_i − x_j`, `radius` r_i and `rj` r_j; on exit `dx, dy, dz` the unit normal,
/// `radius` the reduced radius, `overlap` the overlap, `arm_a` / `rj` the distances of the
/// contact point from the two centres and `ratio` the overlap over the smaller radius.
struct PairCols<'a> {
    dx: &'a mut [f64],
    dy: &'a mut [f64],
    dz: &'a mut [f64],
    radius: &'a mut [f64],
    overlap: &'a mut [f64],
    rj: &'a mut [f64],
    arm_a: &'a mut [f64],
    ratio: &'a mut [f64],
}

/// The arithmetic of [`crate::contact::pair_geom`] (the same operations in the same order,
/// so the same bits) over columns of contacts; returns the largest ratio (0 if none).
///
/// *Why columns and a separate maximum:* a loop over slices with no reduction vectorises
/// (the `1e-300` branch becomes a blend), so the sqrt and the five divisions of a contact run
/// two or four lanes at a time instead of one latency chain per contact. With AVX (detected
/// at run time; the build itself stays baseline x86-64) the lanes are four wide. IEEE
/// division and square root are exact in every lane width, so the result does not depend on
/// the path taken.
#[inline]
fn pair_arith(c: PairCols) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::lanes::simd() != crate::lanes::Simd::Baseline {
            // SAFETY: the CPU supports AVX (`simd` checked).
            return unsafe { pair_arith_avx(c) };
        }
    }
    pair_arith_body(c)
}

/// [`pair_arith_body`] compiled for AVX.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn pair_arith_avx(c: PairCols) -> f64 {
    pair_arith_body(c)
}

/// The portable body of [`pair_arith`].
#[inline(always)]
fn pair_arith_body(c: PairCols) -> f64 {
    let n = c.dx.len();
    // Equal lengths, stated once, so that the loop has no bounds checks.
    let (dx, dy, dz) = (&mut c.dx[..n], &mut c.dy[..n], &mut c.dz[..n]);
    let (radius, overlap) = (&mut c.radius[..n], &mut c.overlap[..n]);
    let (rjs, arm_a, ratio) = (&mut c.rj[..n], &mut c.arm_a[..n], &mut c.ratio[..n]);
    for o in 0..n {
        let d = Vec3::new(dx[o], dy[o], dz[o]);
        let ri = radius[o];
        let rj = rjs[o];
        let rs = ri + rj;
        let dist = d.norm2().sqrt();
        // Coincident centres have no normal; pick one so that the pair is pushed apart.
        let normal = if dist > 1e-300 {
            d / dist
        } else {
            Vec3::new(0.0, 0.0, 1.0)
        };
        let ov = rs - dist;
        overlap[o] = ov;
        dx[o] = normal.x;
        dy[o] = normal.y;
        dz[o] = normal.z;
        radius[o] = ri * rj / rs;
        arm_a[o] = ri - 0.5 * ov;
        rjs[o] = rj - 0.5 * ov;
        ratio[o] = ov / ri.min(rj);
    }
    // Four independent maxima (a maximum is exact, so the grouping does not matter).
    let mut m = [0.0f64; 4];
    let mut quads = ratio.chunks_exact(4);
    for q in &mut quads {
        for k in 0..4 {
            m[k] = m[k].max(q[k]);
        }
    }
    for &r in quads.remainder() {
        m[0] = m[0].max(r);
    }
    m[0].max(m[1]).max(m[2].max(m[3]))
}

/// Whether the pair contacts of interaction `k` (with `several` interactions in the scene)
/// exert on j the torque they exert on i: plain spheres of one radius, one material pair,
/// a law without rolling torque. The levers of such a pair are exact opposites (0 − n·a and
/// 0 + n·a, with the same arm a), so τ_b = b × (−f) − 0 is τ_a = a × f + 0 but for the sign
/// of a zero, which no sum tells apart (a sum from +0 never holds −0; test
/// `same_arms_give_the_torque_sums_of_their_own`). A wall's τ_b is never read. *Why:* three
/// columns fewer to form and read per contact, and records of 48 bytes, not 72, in the
/// densest scenes.
fn same_arms(world: &World, k: usize, several: bool) -> bool {
    !several
        && world.plain
        && uniform_props(world).is_some()
        && world.single_radius.is_some()
        && !world.laws[k].has_rolling_torque
}

/// The material pair data of every pair of materials, where all are the same.
fn uniform_props(world: &World) -> Option<PairProps> {
    match world.table.first() {
        Some(&Some(p0)) if world.table.iter().all(|t| *t == Some(p0)) => Some(p0),
        _ => None,
    }
}

/// Adds the records of `segs` (stretches of the record arrays: start and length, in contact
/// order) to the sums, in order; `tb` holds their torques on j, or is `None` where those are
/// their torques on i ([`same_arms`]). A record's i with [`DONE_I`] or j of [`NO_J`] was
/// added already.
#[inline(always)]
fn scatter(
    recs: &[ForceRec],
    ij: &[[u32; 2]],
    tb: Option<&[Vec3]>,
    segs: &[(usize, usize)],
    sums: &mut Sums,
) {
    for &(a, len) in segs {
        let (r, p) = (&recs[a..a + len], &ij[a..a + len]);
        match tb {
            Some(tb) => scatter_with(r, p, |k, _| tb[a + k], sums),
            None => scatter_with(r, p, |_, r| r.ta, sums),
        }
    }
}

/// [`scatter`] of one stretch, with record k's torque on j `tb(k, record)`.
#[inline(always)]
fn scatter_with(
    recs: &[ForceRec],
    ij: &[[u32; 2]],
    tb: impl Fn(usize, &ForceRec) -> Vec3,
    sums: &mut Sums,
) {
    for (k, (r, &[i, j])) in recs.iter().zip(ij).enumerate() {
        if i & DONE_I == 0 {
            let i = i as usize;
            sums.force[i] += r.f;
            sums.torque[i] += r.ta;
        }
        if j == NO_J {
            continue;
        }
        if j & WALL_J != 0 {
            sums.wall_force[(j & !WALL_J) as usize] -= r.f;
        } else {
            let j = j as usize;
            sums.force[j] -= r.f;
            sums.torque[j] += tb(k, r);
        }
    }
}

/// [`scatter`] on up to `threads` threads, with the same bits: each thread takes a range of
/// particles (and the first also the walls) and goes through all the records in order,
/// adding those that act on its own; every particle thus receives its terms in record
/// order, as from [`scatter`]. The ranges split the records' particles i evenly. `ij` holds
/// each record's (i, j): a thread reads the values of the records it adds only.
fn scatter_parts(
    recs: &[ForceRec],
    ij: &[[u32; 2]],
    tb: Option<&[Vec3]>,
    segs: &[(usize, usize)],
    sums: &mut Sums,
    threads: usize,
) {
    let n = sums.force.len();
    let count: usize = segs.iter().map(|s| s.1).sum();
    let parts = threads.min(count / PARTS_MIN_RECORDS).max(1);
    if parts == 1 {
        scatter(recs, ij, tb, segs, sums);
        return;
    }
    // Particle i of the q-th record of the stretches.
    let i_of = |mut q: usize| -> usize {
        for &(a, len) in segs {
            if q < len {
                return (ij[a + q][0] & !DONE_I) as usize;
            }
            q -= len;
        }
        n
    };
    let mut bounds: Vec<usize> = (0..=parts)
        .map(|t| match t {
            0 => 0,
            t if t == parts => n,
            t => i_of(t * count / parts),
        })
        .collect();
    for t in 1..bounds.len() {
        bounds[t] = bounds[t].max(bounds[t - 1]).min(n);
    }
    let mut work = Vec::with_capacity(parts);
    let (mut force, mut torque) = (&mut *sums.force, &mut *sums.torque);
    let mut wall = Some(&mut *sums.wall_force);
    for t in 0..parts {
        let len = bounds[t + 1] - bounds[t];
        let (f, rest_f) = std::mem::take(&mut force).split_at_mut(len);
        let (q, rest_q) = std::mem::take(&mut torque).split_at_mut(len);
        force = rest_f;
        torque = rest_q;
        work.push((bounds[t], f, q, wall.take()));
    }
    work.into_par_iter()
        .for_each(|(lo, force, torque, mut wall)| {
            let hi = lo + force.len();
            let mine = |p: usize| (lo..hi).contains(&p);
            let walls = wall.is_some();
            for &(a, len) in segs {
                for k in a..a + len {
                    let [i, j] = ij[k];
                    let (i, wall_j) = (i as usize, j != NO_J && j & WALL_J != 0);
                    // A flagged i (`DONE_I`) is beyond every range.
                    let add_i = mine(i);
                    let add_j = j != NO_J && !wall_j && mine(j as usize);
                    if !(add_i | add_j | (wall_j & walls)) {
                        continue;
                    }
                    let r = &recs[k];
                    if add_i {
                        force[i - lo] += r.f;
                        torque[i - lo] += r.ta;
                    }
                    if wall_j {
                        if let Some(w) = wall.as_deref_mut() {
                            w[(j & !WALL_J) as usize] -= r.f;
                        }
                    } else if add_j {
                        let j = j as usize;
                        force[j - lo] -= r.f;
                        torque[j - lo] += tb.map_or(r.ta, |t| t[k]);
                    }
                }
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// The kinematics and force loops give the same bits on the vector path (AVX where the
    /// CPU has it), on the portable path and as the per-contact formulas of the general loop,
    /// for every remainder length.
    #[test]
    fn kin_and_force_paths_agree() {
        let mut rng = Rng::new(11);
        for n in [0usize, 1, 3, 4, 5, 17, CHUNK] {
            let mut col =
                |lo: f64, hi: f64| -> Vec<f64> { (0..n).map(|_| rng.uniform(lo, hi)).collect() };
            let nn: Vec<Vec<f64>> = (0..3).map(|_| col(-1.0, 1.0)).collect();
            let (arm_a, rj) = (col(0.5e-3, 1e-3), col(0.5e-3, 1e-3));
            let vel: Vec<Vec<f64>> = (0..12).map(|_| col(-0.3, 0.3)).collect();
            let (fnorm, ft) = (
                col(0.0, 2.0),
                (0..3).map(|_| col(-0.5, 0.5)).collect::<Vec<_>>(),
            );
            let run = |vector: bool| {
                let mut out: Vec<Vec<f64>> = vec![vec![0.0; n]; 13 + 9];
                let (kin, force) = out.split_at_mut(13);
                let [rate, tx, ty, tz, wx, wy, wz, lax, lay, laz, lbx, lby, lbz] = kin else {
                    unreachable!()
                };
                let mut nc = nn.clone();
                let [nx, ny, nz] = &mut nc[..] else {
                    unreachable!()
                };
                let c = KinCols {
                    n: [nx, ny, nz],
                    arm_a: &arm_a,
                    rj: &rj,
                    vi: [&vel[0], &vel[1], &vel[2]],
                    wi: [&vel[3], &vel[4], &vel[5]],
                    vj: [&vel[6], &vel[7], &vel[8]],
                    wj: [&vel[9], &vel[10], &vel[11]],
                    rate,
                    vt: [tx, ty, tz],
                    wr: [wx, wy, wz],
                    la: [lax, lay, laz],
                    lb: [lbx, lby, lbz],
                };
                if vector {
                    kin_arith(c)
                } else {
                    kin_arith_body(c)
                }
                let [fx, fy, fz, ax, ay, az, bx, by, bz] = force else {
                    unreachable!()
                };
                let c = ForceCols {
                    n: [&nn[0], &nn[1], &nn[2]],
                    fnorm: &fnorm,
                    ft: [&ft[0], &ft[1], &ft[2]],
                    roll: None,
                    la: [lax, lay, laz],
                    lb: [lbx, lby, lbz],
                    f: [fx, fy, fz],
                    ta: [ax, ay, az],
                    tb: [bx, by, bz],
                    with_b: true,
                };
                if vector {
                    force_arith(c)
                } else {
                    force_arith_body(c)
                }
                out
            };
            let (a, b) = (run(true), run(false));
            let bits = |v: &Vec<Vec<f64>>| -> Vec<u64> {
                v.iter().flatten().map(|x| x.to_bits()).collect()
            };
            assert_eq!(bits(&a), bits(&b));
            for o in 0..n {
                let v3 = |c: &[Vec<f64>], k: usize| Vec3::new(c[k][o], c[k + 1][o], c[k + 2][o]);
                let normal = v3(&nn, 0);
                let lever_a = Vec3::ZERO - normal * arm_a[o];
                let lever_b = Vec3::ZERO + normal * rj[o];
                let (vi, wi, vj, wj) = (v3(&vel, 0), v3(&vel, 3), v3(&vel, 6), v3(&vel, 9));
                let v_rel = vi + wi.cross(lever_a) - vj - wj.cross(lever_b);
                let vn = v_rel.dot(normal);
                let vt = v_rel - normal * vn;
                let f = normal * fnorm[o] + v3(&ft, 0);
                let ta = lever_a.cross(f) + Vec3::ZERO;
                let tb = lever_b.cross(-f) - Vec3::ZERO;
                assert_eq!((-vn).to_bits(), a[0][o].to_bits());
                assert_eq!(vt.z.to_bits(), a[3][o].to_bits());
                assert_eq!(lever_b.y.to_bits(), a[11][o].to_bits());
                assert_eq!(f.x.to_bits(), a[13][o].to_bits());
                assert_eq!(ta.y.to_bits(), a[17][o].to_bits());
                assert_eq!(tb.z.to_bits(), a[21][o].to_bits());
            }
        }
    }

    /// `chunk`'s `same_arms`: for plain spheres of one radius the torque on j, b × (−f) − 0
    /// with b = 0 + n·a, differs from the torque on i, (0 − n·a) × f + 0, at most in the sign
    /// of a zero, so sums of either, from +0, have the same bits. Axis-aligned normals and
    /// forces with zero components make such zeros.
    #[test]
    fn same_arms_give_the_torque_sums_of_their_own() {
        let mut rng = Rng::new(5);
        let n = 64;
        let axis = |rng: &mut Rng, k: usize| -> Vec3 {
            if k.is_multiple_of(3) {
                let v = Vec3::new(
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                );
                v / v.norm()
            } else {
                // ±x, ±y or ±z.
                let mut v = [0.0; 3];
                v[k % 3] = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
                Vec3::new(v[0], v[1], v[2])
            }
        };
        let normals: Vec<Vec3> = (0..n).map(|k| axis(&mut rng, k / 2)).collect();
        let arm = 1e-3 - 0.5 * 2e-6;
        let col = |f: &dyn Fn(usize) -> f64| -> Vec<f64> { (0..n).map(f).collect() };
        let nn = [
            col(&|o| normals[o].x),
            col(&|o| normals[o].y),
            col(&|o| normals[o].z),
        ];
        let la: Vec<Vec<f64>> = (0..3)
            .map(|k| col(&|o| (Vec3::ZERO - normals[o] * arm).get(k)))
            .collect();
        let lb: Vec<Vec<f64>> = (0..3)
            .map(|k| col(&|o| (Vec3::ZERO + normals[o] * arm).get(k)))
            .collect();
        let fnorm = col(&|o| if o % 5 == 0 { 0.0 } else { 0.1 + o as f64 });
        let ft: Vec<Vec<f64>> = (0..3)
            .map(|k| {
                col(&|o| {
                    if (o + k) % 4 == 0 {
                        0.0
                    } else {
                        1e-3 * (o as f64 - 30.0)
                    }
                })
            })
            .collect();
        let mut out = vec![vec![0.0; n]; 9];
        let [fx, fy, fz, ax, ay, az, bx, by, bz] = &mut out[..] else {
            unreachable!()
        };
        force_arith(ForceCols {
            n: [&nn[0], &nn[1], &nn[2]],
            fnorm: &fnorm,
            ft: [&ft[0], &ft[1], &ft[2]],
            roll: None,
            la: [&la[0], &la[1], &la[2]],
            lb: [&lb[0], &lb[1], &lb[2]],
            f: [fx, fy, fz],
            ta: [ax, ay, az],
            tb: [bx, by, bz],
            with_b: true,
        });
        let (mut zeros, mut signs) = (0, 0);
        for k in 0..3 {
            let pairs = || out[3 + k].iter().zip(&out[6 + k]).enumerate();
            for (o, (&a, &b)) in pairs() {
                assert_eq!(a, b, "component {k} of contact {o}");
                zeros += (a == 0.0) as usize;
                signs += (a.to_bits() != b.to_bits()) as usize;
            }
            // Sums from +0 over every prefix, as a particle's torque is gathered.
            let (mut sa, mut sb) = (0.0f64, 0.0f64);
            for (o, (&a, &b)) in pairs() {
                sa += a;
                sb += b;
                assert_eq!(sa.to_bits(), sb.to_bits(), "sum {k} after {o}");
            }
        }
        // Zeros of opposite signs do occur (the case the sums must not tell apart).
        assert!(
            zeros > 20 && signs > 0,
            "{zeros} zero components, {signs} of other signs"
        );
    }

    /// The vector path (AVX where the CPU has it) gives the bits of the portable loop and of
    /// `contact::pair_geom`, for every chunk length's remainder and coincident centres.
    #[test]
    fn pair_arith_paths_agree() {
        let mut rng = Rng::new(7);
        for n in [0usize, 1, 3, 4, 5, 17, CHUNK] {
            let mut cols: Vec<Vec<f64>> = (0..8)
                .map(|k| {
                    (0..n)
                        .map(|_| match k {
                            0..=2 => rng.uniform(-1e-3, 1e-3),
                            3 | 5 => rng.uniform(0.5e-3, 1.5e-3),
                            _ => 0.0,
                        })
                        .collect()
                })
                .collect();
            if n > 2 {
                cols[0][2] = 0.0;
                cols[1][2] = 0.0;
                cols[2][2] = 0.0;
            }
            let input = cols.clone();
            let run = |cols: &mut Vec<Vec<f64>>, vector: bool| {
                let [dx, dy, dz, radius, overlap, rj, arm_a, ratio] = &mut cols[..] else {
                    unreachable!()
                };
                let c = PairCols {
                    dx,
                    dy,
                    dz,
                    radius,
                    overlap,
                    rj,
                    arm_a,
                    ratio,
                };
                if vector {
                    pair_arith(c)
                } else {
                    pair_arith_body(c)
                }
            };
            let mut a = input.clone();
            let mut b = input.clone();
            let ma = run(&mut a, true);
            let mb = run(&mut b, false);
            assert_eq!(ma.to_bits(), mb.to_bits());
            for (ca, cb) in a.iter().zip(&b) {
                for (x, y) in ca.iter().zip(cb) {
                    assert_eq!(x.to_bits(), y.to_bits());
                }
            }
            let mut m = 0.0f64;
            for o in 0..n {
                let d = Vec3::new(input[0][o], input[1][o], input[2][o]);
                let sph = Spheres {
                    owner: vec![0, 1],
                    body_offset: vec![Vec3::ZERO; 2],
                    offset: vec![Vec3::ZERO; 2],
                    pos: vec![d, Vec3::ZERO],
                    radius: vec![input[3][o], input[5][o]],
                };
                let zero = [Vec3::ZERO; 2];
                let bodies = Bodies {
                    vel: &zero,
                    omega: &zero,
                    mass: &[1.0, 1.0],
                    material: &[0, 0],
                };
                let props = PairProps {
                    interaction: 0,
                    young_eff: 1.0,
                    shear_eff: 1.0,
                    volume: false,
                };
                let g = crate::contact::pair_geom(0, 1, d, d.norm2(), &sph, &bodies, props);
                assert_eq!(g.overlap.to_bits(), a[4][o].to_bits());
                assert_eq!(g.normal.x.to_bits(), a[0][o].to_bits());
                assert_eq!(g.normal.z.to_bits(), a[2][o].to_bits());
                assert_eq!(g.reduced_radius.to_bits(), a[3][o].to_bits());
                assert_eq!(g.ratio.to_bits(), a[7][o].to_bits());
                m = m.max(g.ratio);
            }
            assert_eq!(m.to_bits(), ma.to_bits());
        }
    }

    /// The overlap test four pairs at a time (AVX, where the CPU has it) keeps the pairs
    /// of the scalar loop: random centres, pairs with the last centre, a distance exactly at
    /// the limit (not touching), a NaN centre (never touching), and lists of every length
    /// modulo four.
    #[test]
    fn touching_pairs_matches_the_scalar_loop() {
        let mut rng = Rng::new(13);
        let n = 200;
        let mut pos: Vec<Vec3> = (0..n)
            .map(|_| {
                Vec3::new(
                    rng.uniform(0.0, 0.01),
                    rng.uniform(0.0, 0.01),
                    rng.uniform(0.0, 0.01),
                )
            })
            .collect();
        // Powers of two, so that pair (0, 1) is exactly at the limit, 2⁻⁸ m apart along x.
        let r = 1.0 / 256.0;
        let rs2 = r * r;
        pos[0] = Vec3::new(2.0 * r, r, 0.5 * r);
        pos[1] = pos[0] + Vec3::new(r, 0.0, 0.0);
        assert_eq!((pos[0] - pos[1]).norm2(), rs2);
        pos[7] = Vec3::new(f64::NAN, 0.0, 0.0);
        let mut pairs: Vec<(u32, u32)> = vec![(0, 1), (6, 7), (7, 9)];
        for i in 0..n as u32 {
            for j in i + 1..n as u32 {
                if rng.uniform(0.0, 1.0) < 0.05 || j == n as u32 - 1 {
                    pairs.push((i, j));
                }
            }
        }
        let touching = pairs
            .iter()
            .filter(|&&(i, j)| (pos[i as usize] - pos[j as usize]).norm2() < rs2)
            .count();
        assert!(
            touching > 100 && touching < pairs.len() - 100,
            "{touching} of {}",
            pairs.len()
        );
        for len in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, pairs.len() - 1, pairs.len()] {
            let p = &pairs[pairs.len() - len..];
            let (mut a, mut b) = (vec![0; len], vec![0; len]);
            let na = touching_pairs(&pos, p, 40, rs2, &mut a);
            let nb = touching_pairs_scalar(&pos, p, 40, rs2, &mut b);
            assert_eq!(a[..na], b[..nb], "{len} pairs");
        }
        let mut all = vec![0; pairs.len()];
        let m = touching_pairs(&pos, &pairs, 0, rs2, &mut all);
        assert_eq!(m, touching);
        assert!(!all[..m].contains(&0) && !all[..m].contains(&1) && !all[..m].contains(&2));
        // An index past the centres takes the checked loop, which panics, as before.
        let bad = [(0u32, n as u32)];
        let r = std::panic::catch_unwind(|| touching_pairs(&pos, &bad, 0, rs2, &mut [0]));
        assert!(r.is_err());
    }

    /// The search outwards from a guess finds what `partition_point` finds, for every guess
    /// and key, with repeated keys, and on an empty list.
    #[test]
    fn partition_near_matches_partition_point() {
        let lists: [Vec<u64>; 4] = [
            vec![],
            vec![5],
            vec![1, 3, 3, 3, 8, 9, 20, 21, 22, 40],
            (0..300).map(|k| k * 7 + (k % 3)).collect(),
        ];
        for keys in &lists {
            let top = keys.last().copied().unwrap_or(0) + 3;
            for key in 0..=top {
                let want = keys.partition_point(|&x| x < key);
                for guess in 0..keys.len() + 5 {
                    assert_eq!(
                        partition_near(keys, guess, key),
                        want,
                        "key {key}, guess {guess}, {} keys",
                        keys.len()
                    );
                }
            }
        }
    }

    /// The parallel sum of records gives the bits of the serial one, and both those of the
    /// loop written out, on any number of threads: with records sorted by particle i (as the
    /// contacts are) and wall records after them, with fewer records than the threshold,
    /// with terms marked as added already, and over stretches of the records with gaps.
    #[test]
    fn scatter_parts_matches_scatter() {
        let mut rng = Rng::new(5);
        let n = 3000;
        let mut v = |s: f64| Vec3::new(rng.uniform(-s, s), rng.uniform(-s, s), rng.uniform(-s, s));
        for count in [10, 5000, 40_000] {
            let (mut recs, mut ij): (Vec<ForceRec>, Vec<[u32; 2]>) = (0..count)
                .map(|k| {
                    let i = (k * (n - 40) / count) as u32;
                    let r = ForceRec {
                        f: v(1.0),
                        ta: v(1e-3),
                    };
                    // Some terms added already (as a second worker leaves them).
                    let i = if k % 11 == 3 { i | DONE_I } else { i };
                    let j = if k % 13 == 5 {
                        NO_J
                    } else {
                        (i & !DONE_I) + 1 + (k % 37) as u32
                    };
                    (r, [i, j])
                })
                .unzip();
            let mut tbs: Vec<Vec3> = (0..count).map(|_| v(1e-3)).collect();
            for k in 0..count / 10 {
                recs.push(ForceRec {
                    f: v(1.0),
                    ta: v(1e-3),
                });
                tbs.push(Vec3::ZERO);
                ij.push([((k * 7919) % n) as u32, WALL_J | (k % 3) as u32]);
            }
            let start = |k: usize| Vec3::new(k as f64 * 1e-3, -1.0, 0.5);
            // All the records, or stretches of them with gaps (the chunks a front worker
            // added itself).
            let total = recs.len();
            let mut gaps = Vec::new();
            let mut a = 0;
            while a < total {
                let len = (1 + (a * 7 + 3) % 300).min(total - a);
                if a % 3 != 1 {
                    gaps.push((a, len));
                }
                a += len + (a % 5);
            }
            let run = |threads: usize, tb: Option<&[Vec3]>, segs: &[(usize, usize)]| {
                let mut force: Vec<Vec3> = (0..n).map(start).collect();
                let mut torque: Vec<Vec3> = (0..n).map(|k| start(k) * 1e-3).collect();
                let mut wall_force = vec![Vec3::new(0.25, 0.0, -1.0); 3];
                let mut sums = Sums {
                    force: &mut force,
                    torque: &mut torque,
                    wall_force: &mut wall_force,
                    cleared: false,
                };
                if threads == 0 {
                    // The sequential loop, written out.
                    for &(a, len) in segs {
                        for k in a..a + len {
                            let (r, [i, j]) = (recs[k], ij[k]);
                            if i & DONE_I == 0 {
                                sums.force[i as usize] += r.f;
                                sums.torque[i as usize] += r.ta;
                            }
                            if j == NO_J {
                            } else if j & WALL_J != 0 {
                                sums.wall_force[(j & !WALL_J) as usize] -= r.f;
                            } else {
                                sums.force[j as usize] -= r.f;
                                sums.torque[j as usize] += tb.map_or(r.ta, |t| t[k]);
                            }
                        }
                    }
                } else if threads == 1 {
                    scatter(&recs, &ij, tb, segs, &mut sums);
                } else {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .expect("a thread pool");
                    pool.install(|| scatter_parts(&recs, &ij, tb, segs, &mut sums, threads));
                }
                let bits = |v: &[Vec3]| -> Vec<u64> {
                    v.iter()
                        .flat_map(|x| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()])
                        .collect::<Vec<u64>>()
                };
                (bits(&force), bits(&torque), bits(&wall_force))
            };
            // With the torques on j kept, and with those taken as the torques on i.
            let whole = [(0, total)];
            for segs in [&whole[..], &gaps[..]] {
                for tb in [Some(&tbs[..]), None] {
                    let want = run(0, tb, segs);
                    for threads in [1, 2, 3, 4] {
                        let got = run(threads, tb, segs);
                        assert!(got == want, "{count} records, {threads} threads");
                    }
                }
            }
            assert!(
                run(1, Some(&tbs), &whole) != run(1, None, &whole),
                "the torques on j were not read"
            );
            assert!(
                run(1, None, &whole) != run(1, None, &gaps),
                "the stretches were not kept to"
            );
        }
    }
}

//! Broad phase: a cell grid over the domain and a Verlet neighbour list with a skin.
//!
//! The list holds every pair of collision spheres (of different particles) closer than the
//! sum of their radii plus the skin. It is rebuilt only when some sphere has moved more than
//! half the skin since the last build, so between rebuilds no contact can be missed. Pairs are
//! stored sorted by (i, j), which the contact history relies on.

use rayon::prelude::*;

use crate::math::Vec3;
use crate::particles::Spheres;

/// The simulation box with its periodic axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodicBox {
    /// Lower corner, m.
    pub min: Vec3,
    /// Upper corner, m.
    pub max: Vec3,
    /// Edge lengths, m.
    pub len: Vec3,
    /// Periodic axes.
    pub periodic: [bool; 3],
}

impl PeriodicBox {
    /// A box from its corners.
    pub fn new(min: Vec3, max: Vec3, periodic: [bool; 3]) -> PeriodicBox {
        PeriodicBox {
            min,
            max,
            len: max - min,
            periodic,
        }
    }

    /// The minimum image of a separation vector.
    #[inline]
    pub fn min_image(&self, mut d: Vec3) -> Vec3 {
        for ax in 0..3 {
            if self.periodic[ax] {
                let l = self.len.get(ax);
                let v = d.get(ax);
                d.set(ax, v - l * (v / l).round());
            }
        }
        d
    }

    /// A position wrapped into the box along the periodic axes.
    #[inline]
    pub fn wrap(&self, mut x: Vec3) -> Vec3 {
        for ax in 0..3 {
            if self.periodic[ax] {
                let l = self.len.get(ax);
                let lo = self.min.get(ax);
                let mut v = x.get(ax);
                if v < lo || v >= lo + l {
                    v -= l * ((v - lo) / l).floor();
                    // Round-off can land exactly on the upper face.
                    if v >= lo + l {
                        v = lo;
                    }
                    x.set(ax, v);
                }
            }
        }
        x
    }
}

/// Verlet neighbour list of sphere pairs.
#[derive(Debug, Clone)]
pub struct NeighborList {
    /// Skin distance, m.
    pub skin: f64,
    /// Candidate pairs (i < j), sorted.
    pub pairs: Vec<(u32, u32)>,
    /// Sphere positions at the last build.
    ref_pos: Vec<Vec3>,
    /// Number of builds so far.
    pub builds: u64,
    /// Per sphere s, the smallest i of a pair (i, s) in `pairs`, or `u32::MAX` if none: with
    /// the pairs sorted, a pair of key below (i₀, ·) touches s only if s ≤ i₀ or this is
    /// ≤ i₀ (what the force sums on two threads need, see `forces`).
    pub first_partner: Vec<u32>,
}

/// Largest number of grid cells per sphere before the cells are made larger (bounds memory
/// for sparse scenes in big boxes).
const MAX_CELLS_PER_SPHERE: usize = 4;

impl NeighborList {
    /// An empty list with the given skin.
    pub fn new(skin: f64) -> NeighborList {
        NeighborList {
            skin,
            pairs: Vec::new(),
            ref_pos: Vec::new(),
            builds: 0,
            first_partner: Vec::new(),
        }
    }

    /// Forgets the list, so that the next check rebuilds it (after particles were removed,
    /// when sphere indices changed).
    pub fn invalidate(&mut self) {
        self.ref_pos.clear();
        self.pairs.clear();
        self.first_partner.clear();
    }

    /// Whether the list must be rebuilt: the number of spheres changed, or one moved more than
    /// half the skin since the last build.
    pub fn needs_rebuild(&self, spheres: &Spheres, pbox: &PeriodicBox) -> bool {
        if self.ref_pos.len() != spheres.len() || self.builds == 0 || self.ref_pos.is_empty() {
            return true;
        }
        let lim = 0.25 * self.skin * self.skin;
        spheres
            .pos
            .par_iter()
            .zip(self.ref_pos.par_iter())
            .with_min_len(4096)
            .any(|(p, r)| pbox.min_image(*p - *r).norm2() > lim)
    }

    /// The sphere positions of the last build (empty before the first).
    pub fn reference(&self) -> &[Vec3] {
        &self.ref_pos
    }

    /// [`NeighborList::needs_rebuild`] for `n` spheres when the caller's own pass found out
    /// whether one moved more than half the skin (`moved`; the plain-sphere drift does).
    pub fn needs_rebuild_moved(&self, n: usize, moved: bool) -> bool {
        self.ref_pos.len() != n || self.builds == 0 || self.ref_pos.is_empty() || moved
    }

    /// Rebuilds the list from the current sphere positions.
    pub fn build(&mut self, spheres: &Spheres, pbox: &PeriodicBox) {
        self.builds += 1;
        self.ref_pos.clone_from(&spheres.pos);
        let n = spheres.len();
        self.pairs.clear();
        self.first_partner.clear();
        self.first_partner.resize(n, u32::MAX);
        if n < 2 {
            return;
        }
        let rmax = spheres.radius.iter().copied().fold(0.0, f64::max);
        let mut cell = 2.0 * rmax + self.skin;
        let dims = loop {
            let d = [0, 1, 2].map(|ax| ((pbox.len.get(ax) / cell).floor() as usize).max(1));
            if d[0] * d[1] * d[2] <= (MAX_CELLS_PER_SPHERE * n).max(64) {
                break d;
            }
            cell *= 1.26;
        };
        let csize = Vec3::new(
            pbox.len.x / dims[0] as f64,
            pbox.len.y / dims[1] as f64,
            pbox.len.z / dims[2] as f64,
        );
        let cell_of = |p: Vec3| -> [usize; 3] {
            let q = pbox.wrap(p);
            [0, 1, 2].map(|ax| {
                let f = ((q.get(ax) - pbox.min.get(ax)) / csize.get(ax)).floor();
                (f.max(0.0) as usize).min(dims[ax] - 1)
            })
        };
        let flat = |c: [usize; 3]| (c[2] * dims[1] + c[1]) * dims[0] + c[0];
        let ncell = dims[0] * dims[1] * dims[2];
        let cells: Vec<[usize; 3]> = spheres.pos.par_iter().map(|p| cell_of(*p)).collect();
        let mut start = vec![0u32; ncell + 1];
        for c in &cells {
            start[flat(*c) + 1] += 1;
        }
        for k in 0..ncell {
            start[k + 1] += start[k];
        }
        // The spheres in cell order, with what the test reads of them: the cells of a row
        // along x lie side by side, so each of the nine rows around a sphere is one run.
        let mut fill = start.clone();
        let mut by_cell = CellOrder {
            pos: vec![Vec3::ZERO; n],
            radius: vec![0.0; n],
            index: vec![0u32; n],
            owner: vec![0u32; n],
        };
        for (i, c) in cells.iter().enumerate() {
            let f = flat(*c);
            let k = fill[f] as usize;
            fill[f] += 1;
            by_cell.pos[k] = spheres.pos[i];
            by_cell.radius[k] = spheres.radius[i];
            by_cell.index[k] = i as u32;
            by_cell.owner[k] = spheres.owner[i];
        }
        // Neighbouring cell indices along one axis, without repeats on small periodic grids.
        let neighbours_1d = |ax: usize, c: usize| -> ([usize; 3], usize) {
            let d = dims[ax];
            let mut out = [0usize; 3];
            let mut k = 0;
            for off in [-1i64, 0, 1] {
                let v = c as i64 + off;
                let v = if pbox.periodic[ax] {
                    v.rem_euclid(d as i64)
                } else if v < 0 || v >= d as i64 {
                    continue;
                } else {
                    v
                } as usize;
                if !out[..k].contains(&v) {
                    out[k] = v;
                    k += 1;
                }
            }
            (out, k)
        };
        let skin = self.skin;
        // The squared gap along axis `ax` from coordinate `p` to each of the cells `cs`:
        // zero on a periodic axis (no pruning there); an edge cell reaches to infinity, as
        // spheres beyond the box are counted in it.
        let cell_gaps = |ax: usize, p: f64, cs: &[usize]| -> [f64; 3] {
            let mut g = [0.0; 3];
            if pbox.periodic[ax] {
                return g;
            }
            let (lo0, w, d) = (pbox.min.get(ax), csize.get(ax), dims[ax]);
            for (g, &v) in g.iter_mut().zip(cs) {
                let lo = if v == 0 {
                    f64::NEG_INFINITY
                } else {
                    lo0 + v as f64 * w
                };
                let hi = if v + 1 == d {
                    f64::INFINITY
                } else {
                    lo0 + (v + 1) as f64 * w
                };
                let gap = (lo - p).max(p - hi).max(0.0);
                *g = gap * gap;
            }
            g
        };
        let periodic = pbox.periodic.iter().any(|&p| p);
        const CHUNK: usize = 2048;
        let chunks: Vec<Vec<(u32, u32)>> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|ch| {
                let mut out = Vec::new();
                let mut local: Vec<u32> = Vec::new();
                let end = ((ch + 1) * CHUNK).min(n);
                for (i, &c) in cells.iter().enumerate().take(end).skip(ch * CHUNK) {
                    let pi = spheres.pos[i];
                    let ri = spheres.radius[i];
                    let oi = spheres.owner[i];
                    local.clear();
                    let (xs, nx) = neighbours_1d(0, c[0]);
                    let (ys, ny) = neighbours_1d(1, c[1]);
                    let (zs, nz) = neighbours_1d(2, c[2]);
                    // A neighbouring cell wholly beyond the largest cut-off is passed over
                    // (about a third of the 27 for a cell as wide as the cut-off): the
                    // squared gap to it, per axis.
                    let reach = (ri + rmax + skin) * (1.0 + 1e-9);
                    let reach2 = reach * reach;
                    let (gx, gy, gz) = (
                        cell_gaps(0, pi.x, &xs[..nx]),
                        cell_gaps(1, pi.y, &ys[..ny]),
                        cell_gaps(2, pi.z, &zs[..nz]),
                    );
                    let probe = Probe {
                        pos: pi,
                        radius: ri,
                        index: i as u32,
                        owner: oi,
                        skin,
                    };
                    for (&z, &gz) in zs[..nz].iter().zip(&gz) {
                        for (&y, &gy) in ys[..ny].iter().zip(&gy) {
                            let row = gy + gz;
                            if row > reach2 {
                                continue;
                            }
                            if periodic {
                                // A periodic x axis may wrap the row: cell by cell.
                                for (&x, &gx) in xs[..nx].iter().zip(&gx) {
                                    if gx + row > reach2 {
                                        continue;
                                    }
                                    let f = flat([x, y, z]);
                                    let run = start[f] as usize..start[f + 1] as usize;
                                    by_cell.test::<true>(&probe, run, pbox, &mut local);
                                }
                            } else {
                                // The cells left within reach are consecutive along x.
                                let mut kept = xs[..nx]
                                    .iter()
                                    .zip(&gx)
                                    .filter(|&(_, &g)| g + row <= reach2)
                                    .map(|(&x, _)| x);
                                let Some(first) = kept.next() else {
                                    continue;
                                };
                                let last = kept.next_back().unwrap_or(first);
                                let run = start[flat([first, y, z])] as usize
                                    ..start[flat([last, y, z]) + 1] as usize;
                                by_cell.test::<false>(&probe, run, pbox, &mut local);
                            }
                        }
                    }
                    local.sort_unstable();
                    out.extend(local.iter().map(|&j| (i as u32, j)));
                }
                out
            })
            .collect();
        self.pairs.reserve(chunks.iter().map(Vec::len).sum());
        for c in chunks {
            self.pairs.extend_from_slice(&c);
        }
        // Sorted by i: the first pair that names s as j has the smallest i.
        for &(i, j) in &self.pairs {
            let f = &mut self.first_partner[j as usize];
            if *f == u32::MAX {
                *f = i;
            }
        }
    }
}

/// The spheres sorted by cell, with what the pair test reads of them.
struct CellOrder {
    pos: Vec<Vec3>,
    radius: Vec<f64>,
    /// Index in [`Spheres`].
    index: Vec<u32>,
    owner: Vec<u32>,
}

/// The sphere whose neighbours are sought.
struct Probe {
    pos: Vec3,
    radius: f64,
    index: u32,
    owner: u32,
    skin: f64,
}

impl CellOrder {
    /// Pushes the spheres of the cell-order `run` that pair with `p`: of a higher index, of
    /// another particle, and closer than the radii plus the skin.
    #[inline]
    fn test<const PERIODIC: bool>(
        &self,
        p: &Probe,
        run: std::ops::Range<usize>,
        pbox: &PeriodicBox,
        out: &mut Vec<u32>,
    ) {
        let (pos, radius) = (&self.pos[run.clone()], &self.radius[run.clone()]);
        let (index, owner) = (&self.index[run.clone()], &self.owner[run]);
        for k in 0..pos.len() {
            let j = index[k];
            if j <= p.index || owner[k] == p.owner {
                continue;
            }
            let cut = p.radius + radius[k] + p.skin;
            let d = p.pos - pos[k];
            let d = if PERIODIC { pbox.min_image(d) } else { d };
            if d.norm2() < cut * cut {
                out.push(j);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Every pair by brute force: of different particles, i < j, closer than the radii plus
    /// the skin (minimum image on periodic axes).
    fn brute(s: &Spheres, pbox: &PeriodicBox, skin: f64) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for i in 0..s.len() {
            for j in i + 1..s.len() {
                if s.owner[i] == s.owner[j] {
                    continue;
                }
                let cut = s.radius[i] + s.radius[j] + skin;
                if pbox.min_image(s.pos[i] - s.pos[j]).norm2() < cut * cut {
                    out.push((i as u32, j as u32));
                }
            }
        }
        out
    }

    /// The list is exactly the brute-force one, sorted, for boxes closed and periodic along
    /// each axis (grids down to one cell per axis), mixed radii, clumps of several spheres
    /// and spheres outside a closed box.
    #[test]
    fn build_matches_brute_force() {
        let mut rng = Rng::new(3);
        for case in 0..24 {
            let periodic = [case & 1 != 0, case & 2 != 0, case & 4 != 0];
            let len = Vec3::new(
                rng.uniform(0.004, 0.03),
                rng.uniform(0.004, 0.03),
                rng.uniform(0.004, 0.03),
            );
            let pbox = PeriodicBox::new(
                Vec3::new(-0.01, 0.0, 0.002),
                Vec3::new(-0.01, 0.0, 0.002) + len,
                periodic,
            );
            let n = 60 + 40 * (case % 5);
            let mut s = Spheres::default();
            for k in 0..n {
                // Some spheres a little outside the box, as between checks of a closed one.
                let p = Vec3::new(
                    pbox.min.x + rng.uniform(-0.05, 1.05) * len.x,
                    pbox.min.y + rng.uniform(-0.05, 1.05) * len.y,
                    pbox.min.z + rng.uniform(-0.05, 1.05) * len.z,
                );
                let p = pbox.wrap(p);
                s.owner.push((k / (1 + case % 3)) as u32);
                s.body_offset.push(Vec3::ZERO);
                s.offset.push(Vec3::ZERO);
                s.pos.push(p);
                s.radius.push(if case % 2 == 0 {
                    1e-3
                } else {
                    rng.uniform(0.4e-3, 1.6e-3)
                });
            }
            let skin = 0.5e-3;
            let mut list = NeighborList::new(skin);
            list.build(&s, &pbox);
            assert_eq!(list.pairs, brute(&s, &pbox, skin), "case {case}");
        }
    }
}

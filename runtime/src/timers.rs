//! Where a run's wall-clock time goes, by phase of the step: the breakdown LAMMPS and
//! LIGGGHTS print after a run ("Pair | Neigh | Comm | Output | Modify | Other"), for dem's
//! pipeline. *Why:* a user tuning a case (skin, output intervals, shapes) needs to know
//! which part costs, and a speed figure is only explained by its parts. The timers read the
//! monotonic clock a few times per step (tens of nanoseconds each), nothing per particle.

use serde::Serialize;
use std::time::Instant;

/// Seconds of wall-clock time by phase of the stepping loop; the phases add up to the run's
/// `wall_time_s` (the last, `other_s`, is what the others leave). On several threads each
/// phase is the time the calling thread waited for it, as in LAMMPS.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PhaseTimes {
    /// The kick and drift of the integrator, the collision spheres' update, periodic
    /// wrapping and the removal of lost particles.
    pub integrate_s: f64,
    /// Neighbour-list builds (binning and the pair list).
    pub neighbor_s: f64,
    /// Overlap tests of the neighbour pairs' spheres (bounding spheres for exact bodies).
    pub pairs_s: f64,
    /// The exact narrow phase of non-spherical bodies (ellipsoids, superquadrics,
    /// polyhedra): their contact points, normals and depths.
    pub exact_s: f64,
    /// Contact detection against walls and meshes.
    pub walls_s: f64,
    /// The contact laws, with the force sums they add to as they go.
    pub laws_s: f64,
    /// Force records summed after the laws (on several threads, in contact order).
    pub sums_s: f64,
    /// Frames, records, checkpoints, progress reports and the stability checks.
    pub output_s: f64,
    /// The rest of the wall time (events, pouring, the loop itself).
    pub other_s: f64,
}

impl PhaseTimes {
    /// The sum of the timed phases (all but `other_s`).
    pub fn timed(&self) -> f64 {
        self.integrate_s
            + self.neighbor_s
            + self.pairs_s
            + self.exact_s
            + self.walls_s
            + self.laws_s
            + self.sums_s
            + self.output_s
    }

    /// These times less `earlier` (the times at a run's start), `other_s` set so that the
    /// phases add up to `wall`.
    pub fn since(&self, earlier: &PhaseTimes, wall: f64) -> PhaseTimes {
        let mut d = PhaseTimes {
            integrate_s: self.integrate_s - earlier.integrate_s,
            neighbor_s: self.neighbor_s - earlier.neighbor_s,
            pairs_s: self.pairs_s - earlier.pairs_s,
            exact_s: self.exact_s - earlier.exact_s,
            walls_s: self.walls_s - earlier.walls_s,
            laws_s: self.laws_s - earlier.laws_s,
            sums_s: self.sums_s - earlier.sums_s,
            output_s: self.output_s - earlier.output_s,
            other_s: 0.0,
        };
        d.other_s = (wall - d.timed()).max(0.0);
        d
    }

    /// The phases with their names, in pipeline order.
    pub fn rows(&self) -> [(&'static str, f64); 9] {
        [
            ("integrate", self.integrate_s),
            ("neighbor", self.neighbor_s),
            ("pairs", self.pairs_s),
            ("exact", self.exact_s),
            ("walls", self.walls_s),
            ("laws", self.laws_s),
            ("sums", self.sums_s),
            ("output", self.output_s),
            ("other", self.other_s),
        ]
    }
}

/// A stopwatch that charges the time since its last mark to a phase.
#[derive(Debug, Clone, Copy)]
pub struct Lap(Instant);

impl Lap {
    /// Starts the watch now.
    pub fn start() -> Lap {
        Lap(Instant::now())
    }

    /// Marks now, charging the time since the last mark to no phase (it falls to `other`).
    pub fn restart(&mut self) {
        self.0 = Instant::now();
    }

    /// Adds the seconds since the last mark to `phase` and marks now.
    pub fn charge(&mut self, phase: &mut f64) {
        let now = Instant::now();
        *phase += now.duration_since(self.0).as_secs_f64();
        self.0 = now;
    }

    /// Adds the seconds since the last mark to two phases that ran side by side, shared in
    /// proportion to each one's own time (`a.1`, `b.1`, seconds), and marks now: the two
    /// shares add up to the span, as the phases of a run add up to its wall time. Equal
    /// shares if neither took any time.
    pub fn charge_split(&mut self, a: (&mut f64, f64), b: (&mut f64, f64)) {
        let now = Instant::now();
        let span = now.duration_since(self.0).as_secs_f64();
        let (wa, wb) = (a.1.max(0.0), b.1.max(0.0));
        let share = if wa + wb > 0.0 { wa / (wa + wb) } else { 0.5 };
        let part = span * share;
        *a.0 += part;
        *b.0 += span - part;
        self.0 = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_phases_add_up_to_the_wall_time() {
        let a = PhaseTimes {
            integrate_s: 1.0,
            laws_s: 2.0,
            ..PhaseTimes::default()
        };
        let b = PhaseTimes {
            integrate_s: 1.5,
            laws_s: 3.0,
            output_s: 0.25,
            ..PhaseTimes::default()
        };
        let d = b.since(&a, 2.0);
        assert_eq!(d.integrate_s, 0.5);
        assert_eq!(d.laws_s, 1.0);
        assert_eq!(d.output_s, 0.25);
        assert_eq!(d.other_s, 0.25);
        let total: f64 = d.rows().iter().map(|r| r.1).sum();
        assert_eq!(total, 2.0);
        // Clock granularity can make the timed phases exceed the wall: never a negative rest.
        assert_eq!(b.since(&a, 1.0).other_s, 0.0);
    }

    #[test]
    fn a_split_lap_shares_the_span_by_the_phases_own_times() {
        let mut lap = Lap::start();
        std::thread::sleep(std::time::Duration::from_millis(20));
        let (mut a, mut b) = (1.0, 2.0);
        lap.charge_split((&mut a, 0.03), (&mut b, 0.01));
        let (da, db) = (a - 1.0, b - 2.0);
        // The span is at least the 20 ms slept; the shares are 3 : 1 to rounding.
        assert!(da + db >= 0.02, "span {}", da + db);
        assert!((da - 3.0 * db).abs() < 1e-12, "shares {da} and {db}");
        let (mut c, mut d) = (0.0, 0.0);
        lap.charge_split((&mut c, 0.0), (&mut d, 0.0));
        assert_eq!(c, d);
    }

    #[test]
    fn a_lap_charges_the_time_since_its_last_mark() {
        let mut lap = Lap::start();
        let mut t = 0.0;
        std::thread::sleep(std::time::Duration::from_millis(20));
        lap.charge(&mut t);
        // Sleep guarantees at least the requested time (std::thread::sleep's contract).
        assert!(t >= 0.020, "{t}");
        let first = t;
        lap.charge(&mut t);
        assert!(t >= first && t - first < 0.020, "{t}");
    }
}

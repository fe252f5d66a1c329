//! Remodeling by dissolution (SPEC §6): a link whose segment [y_i, y_j] meets the ball of
//! radius (1 + δ_r) R_S about the body centre X is destroyed for good. "Meets" means the
//! distance from X to the segment is at most the radius: segments that cross the sphere, touch
//! it, or lie wholly inside are all destroyed.

use glam::DVec3;
use rayon::prelude::*;

use super::Network;

/// Distance from `c` to the segment [a, b].
#[inline]
pub fn segment_distance(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let d = b - a;
    let len2 = d.length_squared();
    let t = if len2 > 0.0 {
        ((c - a).dot(d) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - c).length()
}

/// Halvings of the bracket when locating a meeting (2⁻⁴⁸ of the step: below rounding).
const BISECTIONS: usize = 48;

impl Network {
    /// min over intact links of (distance from `centre` to the link's segment − `radius`):
    /// ≤ 0 when some intact link meets the ball; +∞ when no link is intact.
    pub fn clearance(&self, pos: &[DVec3], centre: DVec3, radius: f64) -> f64 {
        let l = &self.links;
        (0..l.len())
            .into_par_iter()
            .with_min_len(1024)
            .filter(|&e| l.intact[e])
            .map(|e| segment_distance(pos[l.i[e] as usize], pos[l.j[e] as usize], centre) - radius)
            .reduce(|| f64::INFINITY, f64::min)
    }

    /// The first time in [t0, t1] at which an intact link meets the ball of `radius` about
    /// the centre, for a motion given by `at(t, pos) → centre` (which fills the node
    /// positions at t): None when no intact link meets it at the sampled times
    /// t0 + (k/samples)(t1 − t0), k = 1 … samples. Otherwise the earliest sampled interval
    /// where the clearance falls to ≤ 0 is bisected to 2⁻⁴⁸ of its length, and the returned
    /// time is the bracket's right end, where at least one link meets the ball. At t0 the
    /// clearance is expected positive (links that met it were destroyed then).
    pub fn first_meeting(
        &self,
        t0: f64,
        t1: f64,
        radius: f64,
        samples: usize,
        pos: &mut Vec<DVec3>,
        mut at: impl FnMut(f64, &mut Vec<DVec3>) -> DVec3,
    ) -> Option<f64> {
        let mut clearance = |t: f64, pos: &mut Vec<DVec3>| {
            let c = at(t, pos);
            self.clearance(pos, c, radius)
        };
        let samples = samples.max(1);
        let mut lo = t0;
        for k in 1..=samples {
            let hi = if k == samples {
                t1
            } else {
                t0 + (t1 - t0) * k as f64 / samples as f64
            };
            if clearance(hi, pos) <= 0.0 {
                let mut hi = hi;
                for _ in 0..BISECTIONS {
                    let mid = 0.5 * (lo + hi);
                    if mid <= lo || mid >= hi {
                        break;
                    }
                    if clearance(mid, pos) <= 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return Some(hi);
            }
            lo = hi;
        }
        None
    }

    /// Destroy the intact links within `radius` of `centre`; returns how many were destroyed
    /// now. Destroyed links stay destroyed.
    pub fn dissolve(&mut self, pos: &[DVec3], centre: DVec3, radius: f64) -> usize {
        let l = &mut self.links;
        let (ii, jj) = (&l.i, &l.j);
        l.intact
            .par_iter_mut()
            .with_min_len(1024)
            .enumerate()
            .map(|(e, intact)| {
                let hit = *intact
                    && segment_distance(pos[ii[e] as usize], pos[jj[e] as usize], centre) <= radius;
                if hit {
                    *intact = false;
                }
                hit as usize
            })
            .sum()
    }
}

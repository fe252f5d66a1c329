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

impl Network {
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

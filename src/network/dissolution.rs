//! Remodeling by dissolution (SPEC §6): a link whose segment [y_i, y_j] meets the ball of
//! radius (1 + δ_r) R_S about the body centre X is destroyed for good. "Meets" means the
//! distance from X to the segment is at most the radius: segments that cross the sphere, touch
//! it, or lie wholly inside are all destroyed.

use glam::DVec3;
use rayon::prelude::*;

use super::Network;

/// Distance from `c` to the segment [a, b]. Where the nearest point is an end, the distance
/// is that end's own, |a − c| or |b − c|, computed from the end alone: the links that share a
/// node nearest the centre then have bitwise the same distance, so they meet the ball at the
/// same time (a + (b − a)·1 need not round to b, which split such ties arbitrarily).
#[inline]
pub fn segment_distance(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let d = b - a;
    let len2 = d.length_squared();
    let s = if len2 > 0.0 {
        (c - a).dot(d) / len2
    } else {
        0.0
    };
    if s <= 0.0 {
        (a - c).length()
    } else if s >= 1.0 {
        (b - c).length()
    } else {
        (a + d * s - c).length()
    }
}

/// Halvings of an interval when locating a meeting (2⁻⁴⁸ of the step: below rounding).
const BISECTIONS: usize = 48;

/// How much longer than its chord a node's path over an interval may be, in the bound of a
/// link's clearance between two sampled times (see [`Network::first_meeting`]).
const PATH_SAFETY: f64 = 2.0;

/// A link followed through the search: its clearance and its end nodes at one time.
#[derive(Clone, Copy)]
struct Probe {
    link: usize,
    clearance: f64,
    a: DVec3,
    b: DVec3,
}

/// Scratch of [`Network::first_meeting`], kept between steps so that the search allocates
/// nothing once the buffers have grown: the node positions at the two ends of a sampled
/// interval and at the midpoints of the search, every link's clearance at the two ends.
#[derive(Debug, Default)]
pub struct MeetingWork {
    lo: Vec<DVec3>,
    hi: Vec<DVec3>,
    mid: Vec<DVec3>,
    c_lo: Vec<f64>,
    c_hi: Vec<f64>,
}

/// The probed links at one time, and the centre then.
struct Sample {
    t: f64,
    centre: DVec3,
    probes: Vec<Probe>,
}

impl Network {
    /// Distance from `centre` to link `e`'s segment, less `radius`.
    fn link_clearance(&self, e: usize, pos: &[DVec3], centre: DVec3, radius: f64) -> f64 {
        let l = &self.links;
        segment_distance(pos[l.i[e] as usize], pos[l.j[e] as usize], centre) - radius
    }

    /// The first time in (t0, t1] at which an intact link meets the ball of `radius` about
    /// the centre, for a motion given by `at(t, pos) → centre` (which fills the node
    /// positions at t); None when none does. At t0 every intact link is expected clear of
    /// the ball (links that met it were destroyed then).
    ///
    /// Not only sign changes at sampled times are found, but also a graze that dips into
    /// the ball and out again between them. A link's clearance c(t) (distance from the
    /// centre to its segment, less the radius) changes by at most max(|Δy_i|, |Δy_j|) + |ΔX|
    /// over an interval (the distance to a segment is 1-Lipschitz in the centre and in each
    /// end), so with D that bound, c stays positive on [a, b] when c(a) + c(b) > D. The
    /// clearances are sampled at t0 + (k/samples)(t1 − t0); an interval where some link has
    /// c(b) ≤ 0, or fails that test, is halved (only those links followed), its left half
    /// first, down to 2⁻⁴⁸ of the step; the returned time is the right end of the first
    /// interval of that size where a link meets the ball. D is measured from the ends'
    /// chords and taken `PATH_SAFETY` = 2 times larger, for paths that curve inside an
    /// interval. A graze shallower than the motion over 2⁻⁴⁸ of a step is not an event.
    pub fn first_meeting(
        &self,
        t0: f64,
        t1: f64,
        radius: f64,
        samples: usize,
        work: &mut MeetingWork,
        mut at: impl FnMut(f64, &mut Vec<DVec3>) -> DVec3,
    ) -> Option<f64> {
        let l = &self.links;
        if t1 <= t0 || !l.intact.iter().any(|&k| k) {
            return None;
        }
        let samples = samples.max(1);
        let resolution = (t1 - t0) * 0.5f64.powi(BISECTIONS as i32);
        // Every link's clearance at a sampled time (+∞ for destroyed ones).
        let clearances = |pos: &[DVec3], centre: DVec3, out: &mut Vec<f64>| {
            (0..l.len())
                .into_par_iter()
                .with_min_len(1024)
                .map(|e| {
                    if l.intact[e] {
                        self.link_clearance(e, pos, centre, radius)
                    } else {
                        f64::INFINITY
                    }
                })
                .collect_into_vec(out);
        };
        let MeetingWork {
            lo,
            hi,
            mid,
            c_lo,
            c_hi,
        } = work;
        let mut centre_lo = at(t0, lo);
        clearances(lo, centre_lo, c_lo);
        let mut t_lo = t0;
        for k in 1..=samples {
            let t_hi = if k == samples {
                t1
            } else {
                t0 + (t1 - t0) * k as f64 / samples as f64
            };
            let centre_hi = at(t_hi, hi);
            clearances(hi, centre_hi, c_hi);
            let dc = (centre_hi - centre_lo).length();
            let (pos_lo, pos_hi, cl, ch) = (&*lo, &*hi, &*c_lo, &*c_hi);
            let doubtful: Vec<usize> = (0..l.len())
                .into_par_iter()
                .with_min_len(1024)
                .filter(|&e| {
                    let (i, j) = (l.i[e] as usize, l.j[e] as usize);
                    let moved = (pos_hi[i] - pos_lo[i])
                        .length()
                        .max((pos_hi[j] - pos_lo[j]).length())
                        + dc;
                    may_meet(cl[e], ch[e], moved)
                })
                .collect();
            if !doubtful.is_empty() {
                let probes = |p: &[DVec3], c: &[f64]| {
                    doubtful
                        .iter()
                        .map(|&e| Probe {
                            link: e,
                            clearance: c[e],
                            a: p[l.i[e] as usize],
                            b: p[l.j[e] as usize],
                        })
                        .collect()
                };
                let a = Sample {
                    t: t_lo,
                    centre: centre_lo,
                    probes: probes(pos_lo, cl),
                };
                let b = Sample {
                    t: t_hi,
                    centre: centre_hi,
                    probes: probes(pos_hi, ch),
                };
                if let Some(te) = self.search(a, b, radius, resolution, mid, &mut at) {
                    return Some(te);
                }
            }
            std::mem::swap(lo, hi);
            std::mem::swap(c_lo, c_hi);
            centre_lo = centre_hi;
            t_lo = t_hi;
        }
        None
    }

    /// The first meeting in (a.t, b.t] of the links probed in `a` and `b` (the same links,
    /// in the same order), or None; see [`Network::first_meeting`].
    fn search(
        &self,
        a: Sample,
        b: Sample,
        radius: f64,
        resolution: f64,
        pos: &mut Vec<DVec3>,
        at: &mut impl FnMut(f64, &mut Vec<DVec3>) -> DVec3,
    ) -> Option<f64> {
        // `pos` is scratch: the positions at the midpoint, copied into its probes.
        let mid = 0.5 * (a.t + b.t);
        if b.t - a.t <= resolution || mid <= a.t || mid >= b.t {
            let met = b.probes.iter().any(|p| p.clearance <= 0.0);
            return met.then_some(b.t);
        }
        let centre = at(mid, pos);
        let m = Sample {
            t: mid,
            centre,
            probes: a
                .probes
                .iter()
                .map(|p| Probe {
                    link: p.link,
                    clearance: self.link_clearance(p.link, pos, centre, radius),
                    a: pos[self.links.i[p.link] as usize],
                    b: pos[self.links.j[p.link] as usize],
                })
                .collect(),
        };
        if m.probes.iter().any(|p| p.clearance <= 0.0) {
            // A link meets the ball by mid: the first meeting is in the left half.
            let (a, m) = doubtful(&a, &m);
            return self.search(a, m, radius, resolution, pos, at);
        }
        let (a1, m1) = doubtful(&a, &m);
        if !a1.probes.is_empty() {
            if let Some(te) = self.search(a1, m1, radius, resolution, pos, at) {
                return Some(te);
            }
        }
        let (m2, b2) = doubtful(&m, &b);
        if m2.probes.is_empty() {
            return None;
        }
        self.search(m2, b2, radius, resolution, pos, at)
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

/// Whether a link with clearances `ca`, `cb` at the ends of an interval, whose ends and the
/// centre moved at most `moved` (the larger chord of its ends plus the centre's), may meet the
/// ball in it: it does by the end (cb ≤ 0), or its clearance is not proved positive throughout
/// (c stays above (ca + cb − D)/2 with D = `PATH_SAFETY` · moved bounding its change).
fn may_meet(ca: f64, cb: f64, moved: f64) -> bool {
    cb <= 0.0 || ca + cb <= PATH_SAFETY * moved
}

/// The links of two samples that may meet the ball between them: those with c(b) ≤ 0, and
/// those whose clearances do not prove them clear, c(a) + c(b) ≤ D (D bounds the change of
/// c over the interval, from the chords of its ends and the centre's).
fn doubtful(a: &Sample, b: &Sample) -> (Sample, Sample) {
    let dc = (b.centre - a.centre).length();
    let (pa, pb): (Vec<Probe>, Vec<Probe>) = a
        .probes
        .iter()
        .zip(&b.probes)
        .filter(|(p, q)| {
            let moved = (q.a - p.a).length().max((q.b - p.b).length()) + dc;
            may_meet(p.clearance, q.clearance, moved)
        })
        .map(|(p, q)| (*p, *q))
        .unzip();
    (
        Sample {
            t: a.t,
            centre: a.centre,
            probes: pa,
        },
        Sample {
            t: b.t,
            centre: b.centre,
            probes: pb,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::Links;

    /// `n` links, link k from node 2k to node 2k + 1.
    fn links(n: usize) -> Network {
        Network::new(
            vec![DVec3::ZERO; 2 * n],
            vec![false; 2 * n],
            Links {
                i: (0..n as u32).map(|k| 2 * k).collect(),
                j: (0..n as u32).map(|k| 2 * k + 1).collect(),
                stiffness: vec![1.0; n],
                viscosity: vec![f64::INFINITY; n],
                rest_length0: vec![2.0; n],
                rest_length: vec![2.0; n],
                intact: vec![true; n],
            },
        )
    }

    /// Links parallel to z, from z = −1 to 1, passing the centre (the origin) on straight
    /// lines: link k at (t − t_k, y_k) in x, y. Its segment is at distance
    /// √((t − t_k)² + y_k²) from the centre.
    fn passing(passes: Vec<(f64, f64)>) -> impl FnMut(f64, &mut Vec<DVec3>) -> DVec3 {
        move |t, pos| {
            pos.clear();
            for &(tk, yk) in &passes {
                pos.push(DVec3::new(t - tk, yk, -1.0));
                pos.push(DVec3::new(t - tk, yk, 1.0));
            }
            DVec3::ZERO
        }
    }

    const R: f64 = 0.8;

    #[test]
    fn links_that_share_the_nearest_node_are_equally_far() {
        // Node p nearest the centre on links to q (p first or second): the same distance,
        // to the bit, |p − c|, whichever end p is.
        let mut rng = crate::rng::SplitMix64::new(7);
        let mut u = || 2.0 * rng.uniform() - 1.0;
        for _ in 0..10_000 {
            let c = DVec3::new(u(), u(), u());
            let n = DVec3::new(u(), u(), u()).normalize_or(DVec3::X);
            let p = c + n * (0.5 + 0.3 * u());
            // q beyond p as seen from c (the nearest point of the segment is p).
            let q = p + n * (0.2 + 0.1 * u()) + n.any_orthonormal_vector() * 0.1 * u();
            let d = (p - c).length();
            assert_eq!(segment_distance(p, q, c), d);
            assert_eq!(segment_distance(q, p, c), d);
        }
    }

    /// When a link at closest distance R − depth first meets the ball of radius R.
    fn meets(tk: f64, depth: f64) -> f64 {
        let y = R - depth;
        tk - (R * R - y * y).sqrt()
    }

    #[test]
    fn a_graze_between_the_samples_is_found_at_its_time() {
        // Closest at t = 0.375, 10⁻⁶ inside the ball, inside it for ±1.3·10⁻³ only, while the
        // samples at t = 0, 0.25, …, 1 all see the link ≥ 0.0097 outside it.
        let (tk, y) = (0.375, R - 1e-6);
        for k in 0..=4 {
            let t = 0.25 * k as f64;
            assert!(((t - tk).powi(2) + y * y).sqrt() > R + 0.009);
        }
        let te = links(1)
            .first_meeting(
                0.0,
                1.0,
                R,
                4,
                &mut MeetingWork::default(),
                passing(vec![(tk, y)]),
            )
            .expect("the graze meets the ball");
        let exact = meets(tk, 1e-6);
        assert!((te - exact).abs() < 1e-12, "{te} vs {exact}");
    }

    #[test]
    fn a_graze_that_stays_clear_is_not_an_event() {
        let te = links(1).first_meeting(
            0.0,
            1.0,
            R,
            4,
            &mut MeetingWork::default(),
            passing(vec![(0.375, R + 1e-9)]),
        );
        assert_eq!(te, None);
    }

    #[test]
    fn the_first_of_several_meetings_is_found() {
        // A deep pass (met at 0.706, sampled inside the ball at 0.75), a clear one, and a graze at 0.3
        // (between samples): the graze comes first.
        let passes = vec![(1.5, 0.1), (0.45, R + 1e-7), (0.3, R - 1e-6)];
        let te = links(3)
            .first_meeting(
                0.0,
                1.0,
                R,
                4,
                &mut MeetingWork::default(),
                passing(passes.clone()),
            )
            .expect("links meet the ball");
        let exact = meets(0.3, 1e-6);
        assert!((te - exact).abs() < 1e-12, "{te} vs {exact}");
        // Without the graze, the deep pass.
        let te = links(2)
            .first_meeting(
                0.0,
                1.0,
                R,
                4,
                &mut MeetingWork::default(),
                passing(passes[..2].to_vec()),
            )
            .expect("links meet the ball");
        let exact = meets(1.5, R - 0.1);
        assert!((te - exact).abs() < 1e-12, "{te} vs {exact}");
    }
}

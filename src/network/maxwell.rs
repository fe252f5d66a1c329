//! Maxwell links (Wróbel, Cortez & Fauci, Phys. Fluids 26 (2014) 113102; SPEC §4). For link
//! (i, j) with current rest length ℓ and initial rest length ℓ0, the force on node i is
//!
//! ```text
//! g̃(y_i, y_j) = ℓ0² E (|y_j − y_i|/ℓ − 1) (y_j − y_i)/|y_j − y_i| = −g̃(y_j, y_i),
//! dℓ/dt       = (E ℓ0/η) (|y_j − y_i|/ℓ − 1),
//! PE          = Σ_links ℓ0³ E (|y_j − y_i|/ℓ − 1)²   (the paper's definition),
//! ```
//!
//! and the maximum relative stretch is max over intact links of |y_j − y_i|/ℓ0.
//! Everything here runs in parallel (rayon) and writes into caller-provided buffers, so the
//! time loop allocates nothing.

use glam::DVec3;
use rayon::prelude::*;

use super::Network;

/// Links per rayon task.
const CHUNK: usize = 1024;

impl Network {
    /// g̃ of every link (the force on its node i), into `out` (one per link).
    pub fn link_forces(&self, pos: &[DVec3], rest: &[f64], out: &mut [DVec3]) {
        let l = &self.links;
        assert_eq!(out.len(), l.len(), "one output per link");
        assert_eq!(rest.len(), l.len(), "one rest length per link");
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, o)| {
            for (k, f) in o.iter_mut().enumerate() {
                let e = c * CHUNK + k;
                let d = pos[l.j[e] as usize] - pos[l.i[e] as usize];
                let len = d.length();
                let stiff = l.effective_stiffness(e);
                *f = if stiff == 0.0 || len == 0.0 {
                    DVec3::ZERO
                } else {
                    let l0 = l.rest_length0[e];
                    d * (l0 * l0 * stiff * (len / rest[e] - 1.0) / len)
                };
            }
        });
    }

    /// g(y_i) = Σ_{links of i} ±g̃, from the link forces, into `out` (one per node).
    pub fn node_forces(&self, link_force: &[DVec3], out: &mut [DVec3]) {
        assert_eq!(out.len(), self.node_count(), "one output per node");
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, o)| {
            for (k, g) in o.iter_mut().enumerate() {
                let node = c * CHUNK + k;
                *g = self
                    .node_links(node)
                    .fold(DVec3::ZERO, |acc, (l, s)| acc + link_force[l] * s);
            }
        });
    }

    /// dℓ/dt of every link into `out`; zero for Hookean (η = ∞), tracer (E = 0) and destroyed
    /// links.
    pub fn rest_length_rates(&self, pos: &[DVec3], rest: &[f64], out: &mut [f64]) {
        let l = &self.links;
        assert_eq!(out.len(), l.len(), "one output per link");
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, o)| {
            for (k, r) in o.iter_mut().enumerate() {
                let e = c * CHUNK + k;
                let eta = l.viscosity[e];
                let stiff = l.effective_stiffness(e);
                *r = if stiff == 0.0 || eta.is_infinite() {
                    0.0
                } else {
                    let len = (pos[l.j[e] as usize] - pos[l.i[e] as usize]).length();
                    stiff * l.rest_length0[e] / eta * (len / rest[e] - 1.0)
                };
            }
        });
    }

    /// ∂(dℓ/dt)/∂ℓ = −(E ℓ0/η) |y_j − y_i|/ℓ² of every intact Maxwell link with a finite
    /// relaxation (the exact diagonal of the rest lengths' Jacobian), as (link, value).
    pub(crate) fn rest_length_jacobian(
        &self,
        pos: &[DVec3],
        rest: &[f64],
        out: &mut Vec<(usize, f64)>,
    ) {
        let l = &self.links;
        out.clear();
        for e in 0..l.len() {
            let eta = l.viscosity[e];
            let stiff = l.effective_stiffness(e);
            if stiff == 0.0 || eta.is_infinite() {
                continue;
            }
            let len = (pos[l.j[e] as usize] - pos[l.i[e] as usize]).length();
            out.push((
                e,
                -stiff * l.rest_length0[e] / eta * len / (rest[e] * rest[e]),
            ));
        }
    }

    /// PE = Σ ℓ0³ E (|y_j − y_i|/ℓ − 1)² over intact links. Summed in fixed chunks, so the
    /// result does not depend on how rayon schedules the work.
    pub fn potential_energy(&self, pos: &[DVec3], rest: &[f64]) -> f64 {
        let l = &self.links;
        let n = l.len();
        let chunks = n.div_ceil(CHUNK);
        let partial: Vec<f64> = (0..chunks)
            .into_par_iter()
            .map(|c| {
                let mut acc = 0.0;
                for e in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let stiff = l.effective_stiffness(e);
                    if stiff == 0.0 {
                        continue;
                    }
                    let len = (pos[l.j[e] as usize] - pos[l.i[e] as usize]).length();
                    let s = len / rest[e] - 1.0;
                    let l0 = l.rest_length0[e];
                    acc += l0 * l0 * l0 * stiff * s * s;
                }
                acc
            })
            .collect();
        partial.iter().sum()
    }

    /// max over intact links of |y_j − y_i|/ℓ0 (0 when no link is intact).
    pub fn max_relative_stretch(&self, pos: &[DVec3]) -> f64 {
        let l = &self.links;
        (0..l.len())
            .into_par_iter()
            .with_min_len(CHUNK)
            .filter(|&e| l.intact[e])
            .map(|e| (pos[l.j[e] as usize] - pos[l.i[e] as usize]).length() / l.rest_length0[e])
            .reduce(|| 0.0, f64::max)
    }
}

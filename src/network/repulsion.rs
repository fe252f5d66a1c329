//! The repulsion that keeps network nodes out of the swimmer's body (SPEC §5). For node i with
//! p_i = y_i − X and n_i = p_i/|p_i|,
//!
//! ```text
//! f_R(y_i) = − exp(−(|p_i| − R_S)/δ) · ( Σ_{j linked to i} min[ g̃(y_i, y_j)·n_i, 0 ] ) · n_i,
//! ```
//!
//! i.e. the inward pull of the node's links, cancelled in full at the body's surface and
//! decaying over δ outside it. δ is set by exp(−0.1 R_S/δ) = 5·10⁻⁴: δ = 0.1 R_S / ln 2000.
//! An equal and opposite force acts on the body; being radial, it exerts no torque about X.

use glam::DVec3;
use rayon::prelude::*;

use super::Network;

/// The default decay length δ = 0.1 R_S / ln 2000 (≈ 0.00816 μm for R_S = 0.6204 μm).
pub fn default_decay_length(body_radius: f64) -> f64 {
    0.1 * body_radius / 2000f64.ln()
}

/// Parameters of the repulsion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Repulsion {
    /// X, the body centre.
    pub centre: DVec3,
    /// R_S.
    pub body_radius: f64,
    /// δ.
    pub decay_length: f64,
}

/// Nodes farther than this many decay lengths from the surface feel no repulsion
/// (exp(−700) underflows anyway; the cut only saves the exponential).
const CUTOFF_DECAYS: f64 = 700.0;

/// Nodes per rayon task.
const CHUNK: usize = 512;

impl Network {
    /// g + f_R of every node into `out` (the link forces into `link_force`, f_R into
    /// `repulsion`, all resized): returns Σ f_R.
    pub fn known_forces(
        &self,
        pos: &[DVec3],
        rest: &[f64],
        rep: &Repulsion,
        link_force: &mut Vec<DVec3>,
        repulsion: &mut Vec<DVec3>,
        out: &mut Vec<DVec3>,
    ) -> DVec3 {
        let n = self.node_count();
        link_force.resize(self.links.len(), DVec3::ZERO);
        out.resize(n, DVec3::ZERO);
        repulsion.resize(n, DVec3::ZERO);
        self.link_forces(pos, rest, link_force);
        self.node_forces(link_force, out);
        let total = self.repulsion(pos, link_force, rep, repulsion);
        for (g, r) in out.iter_mut().zip(repulsion.iter()) {
            *g += *r;
        }
        total
    }

    /// f_R of every node into `out` (from the link forces of [`Network::link_forces`]);
    /// returns Σ_i f_R(y_i), which the swimmer's force balance needs.
    pub fn repulsion(
        &self,
        pos: &[DVec3],
        link_force: &[DVec3],
        rep: &Repulsion,
        out: &mut [DVec3],
    ) -> DVec3 {
        assert_eq!(out.len(), self.node_count(), "one output per node");
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, o)| {
            for (k, f) in o.iter_mut().enumerate() {
                let node = c * CHUNK + k;
                let p = pos[node] - rep.centre;
                let r = p.length();
                let gap = (r - rep.body_radius) / rep.decay_length;
                *f = if gap > CUTOFF_DECAYS || r == 0.0 {
                    DVec3::ZERO
                } else {
                    let n = p / r;
                    let inward: f64 = self
                        .node_links(node)
                        .map(|(l, s)| (link_force[l] * s).dot(n).min(0.0))
                        .sum();
                    n * (-(-gap).exp() * inward)
                };
            }
        });
        // A sequential sum: the total does not depend on rayon's scheduling.
        out.iter().copied().sum()
    }
}

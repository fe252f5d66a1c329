//! The paper's lattice (SPEC §4): nx × ny × nz nodes at spacing s, each node linked to its 6
//! axial and 12 face-diagonal neighbours, every node on the four lateral faces (y and z
//! extremes) anchored. The first layer is at x = R_S + g0 ahead of the body centre (the
//! origin), and the swimmer's axis (y = z = 0) runs through the centre of the y–z cross
//! section. Variants: seeded random displacement of the nodes (a fraction of s, uniform in a
//! ball), and per-region stiffness and viscosity.
//!
//! Closed-form counts: nodes nx·ny·nz; links (nx−1)ny nz + nx(ny−1)nz + nx ny(nz−1) axial and
//! 2[(nx−1)(ny−1)nz + (nx−1)ny(nz−1) + nx(ny−1)(nz−1)] diagonal; anchors
//! nx(ny nz − (ny−2)(nz−2)).

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::{Links, Network};
use crate::rng::SplitMix64;

/// Offsets of the links from a node to its "forward" neighbours (each link once).
const OFFSETS: [[i64; 3]; 9] = [
    [1, 0, 0],
    [0, 1, 0],
    [0, 0, 1],
    [1, 1, 0],
    [1, -1, 0],
    [1, 0, 1],
    [1, 0, -1],
    [0, 1, 1],
    [0, 1, -1],
];

/// A box region with its own link properties: a link belongs to it when its midpoint does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Lower corner, μm.
    pub min: [f64; 3],
    /// Upper corner, μm.
    pub max: [f64; 3],
    /// E inside, mPa (default: unchanged).
    pub stiffness: Option<f64>,
    /// η inside, mPa·s (default: unchanged); `inf` for Hookean.
    pub viscosity: Option<f64>,
}

impl Region {
    pub fn contains(&self, p: DVec3) -> bool {
        (0..3).all(|k| p[k] >= self.min[k] && p[k] <= self.max[k])
    }
}

/// Everything that defines a generated lattice.
#[derive(Clone, Debug, PartialEq)]
pub struct LatticeSpec {
    pub nodes: [usize; 3],
    pub spacing: f64,
    /// x of the first layer.
    pub x0: f64,
    pub stiffness: f64,
    pub viscosity: f64,
    /// Random displacement, as a fraction of the spacing (0: none).
    pub perturbation: f64,
    pub seed: u64,
    pub regions: Vec<Region>,
}

/// Closed-form counts (nodes, links, anchors) of an nx × ny × nz lattice.
pub fn counts(n: [usize; 3]) -> (usize, usize, usize) {
    let [x, y, z] = n;
    let m = |a: usize| a.saturating_sub(1);
    let axial = m(x) * y * z + x * m(y) * z + x * y * m(z);
    let diag = 2 * (m(x) * m(y) * z + m(x) * y * m(z) + x * m(y) * m(z));
    let inner = |a: usize| a.saturating_sub(2);
    let anchors = x * (y * z - inner(y) * inner(z));
    (x * y * z, axial + diag, anchors)
}

/// Build the lattice. Rest lengths are the initial link lengths (the network starts unstressed,
/// also when perturbed).
pub fn lattice(spec: &LatticeSpec) -> Network {
    let [nx, ny, nz] = spec.nodes;
    let s = spec.spacing;
    let idx = |i: usize, j: usize, k: usize| (i * ny + j) * nz + k;
    let mut positions = vec![DVec3::ZERO; nx * ny * nz];
    let mut anchored = vec![false; nx * ny * nz];
    let mut rng = SplitMix64::new(spec.seed);
    let (yc, zc) = (0.5 * (ny as f64 - 1.0) * s, 0.5 * (nz as f64 - 1.0) * s);
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                let mut p =
                    DVec3::new(spec.x0 + i as f64 * s, j as f64 * s - yc, k as f64 * s - zc);
                if spec.perturbation > 0.0 {
                    // uniform in the ball of radius perturbation·s, by rejection
                    let d = loop {
                        let v = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 2.0
                            - DVec3::ONE;
                        if v.length_squared() <= 1.0 {
                            break v;
                        }
                    };
                    p += d * (spec.perturbation * s);
                }
                positions[idx(i, j, k)] = p;
                anchored[idx(i, j, k)] = j == 0 || j + 1 == ny || k == 0 || k + 1 == nz;
            }
        }
    }
    let mut links = Links::default();
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                for o in OFFSETS {
                    let (a, b, c) = (i as i64 + o[0], j as i64 + o[1], k as i64 + o[2]);
                    if a < 0 || b < 0 || c < 0 || a >= nx as i64 || b >= ny as i64 || c >= nz as i64
                    {
                        continue;
                    }
                    let (p, q) = (idx(i, j, k), idx(a as usize, b as usize, c as usize));
                    let len = (positions[q] - positions[p]).length();
                    let mid = 0.5 * (positions[p] + positions[q]);
                    let (mut e, mut eta) = (spec.stiffness, spec.viscosity);
                    for r in &spec.regions {
                        if r.contains(mid) {
                            e = r.stiffness.unwrap_or(e);
                            eta = r.viscosity.unwrap_or(eta);
                        }
                    }
                    links.i.push(p as u32);
                    links.j.push(q as u32);
                    links.stiffness.push(e);
                    links.viscosity.push(eta);
                    links.rest_length0.push(len);
                    links.rest_length.push(len);
                    links.intact.push(true);
                }
            }
        }
    }
    Network::new(positions, anchored, links)
}

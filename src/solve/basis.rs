//! A reduced basis for the swimmer's response to the anchors (SPEC §7, the coupling).
//!
//! In the Gauss–Seidel coupling every sweep after the first changes the swimmer's
//! right-hand side only by the velocity δu that the change of the anchor forces induces at
//! the swimmer's nodes. The anchors are several μm away, so these fields are smooth: all of
//! them lie, to a relative 10⁻⁸, in a space of a few hundred dimensions. Before the run, the
//! fields of unit point forces at sample points all around the swimmer (on a cylinder just
//! inside the anchors' distance from the swimming axis, in rings of 24 along every axial
//! offset the traverse can bring, and one cylinder radius beyond) are sketched by a fixed
//! pseudo-random combination, orthonormalized by QR with column pivoting and cut at
//! `rank_tolerance`; the swimmer's response to each basis field is computed once
//! (R = A⁻¹ [Q; 0], one product with the inverse).
//!
//! A sweep then projects δu on the basis: c = Qᵀ δu, and the discarded part has the norm
//! |δu − Q c|. When that is within the allowance the caller gives (a fraction of the swimmer's
//! own surface velocity), the correction is R c: about 30 MB read instead of the 127 MB of the
//! blocked inverse. Otherwise the caller applies the inverse exactly. So the basis only
//! decides how fast a correction is, never how accurate: every discard is measured and
//! bounded.

use faer::prelude::*;
use glam::DVec3;
use rayon::prelude::*;

use crate::bem::swimmer::SwimmerOperator;
use crate::kernel::cortez2005::{prefactor, sym_tensor};
use crate::rng::SplitMix64;

/// Columns of the sketch of the fields' range.
const SKETCH: usize = 720;
/// Samples per ring.
const ANGLES: usize = 24;
/// Axial spacing of the rings relative to their distance from the origin.
const STEP: f64 = 0.1;

/// Where the anchors can be seen from the swimmer: everything the sampling needs.
#[derive(Clone, Copy, Debug)]
pub struct AnchorReach {
    /// Distance of the sampling cylinder from the swimmer's axis (μm).
    pub radius: f64,
    /// Axial offsets (anchor minus swimmer centre, along the axis) to cover (μm).
    pub axial: (f64, f64),
}

impl AnchorReach {
    /// The reach of anchors at `anchors` (lab) for a swimmer that starts at `start`, swims
    /// along the unit vector `axis` and travels at most `travel` μm. The cylinder sits at 95 %
    /// of the nearest anchor's distance from the axis, so that a swimmer that drifts a
    /// little off its line is still covered.
    pub fn new(anchors: &[DVec3], start: DVec3, axis: DVec3, travel: f64) -> Option<Self> {
        if anchors.is_empty() {
            return None;
        }
        let (mut rmin, mut lo, mut hi) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &a in anchors {
            let d = a - start;
            let s = d.dot(axis);
            rmin = rmin.min((d - axis * s).length());
            lo = lo.min(s);
            hi = hi.max(s);
        }
        (rmin.is_finite() && rmin > 0.0).then_some(AnchorReach {
            radius: 0.95 * rmin,
            axial: (lo - travel.max(0.0), hi),
        })
    }

    /// The sample points in the swimmer frame, whose axis is `axis` (unit) through the origin:
    /// rings of `ANGLES` at axial offsets spaced by `STEP` times their distance from the
    /// origin (the farther, the smoother the field and the sparser the rings), over `axial`
    /// widened by the radius at both ends.
    pub(crate) fn samples(&self, axis: DVec3) -> Vec<DVec3> {
        let (e2, e3) = axis.any_orthonormal_pair();
        let angles = ANGLES;
        // A field from just beyond the ends is made of samples around it: go one radius on.
        let (lo, hi) = (self.axial.0 - self.radius, self.axial.1 + self.radius);
        let step = |s: f64| STEP * (self.radius * self.radius + s * s).sqrt();
        let mut offsets = Vec::new();
        let start = 0.0f64.clamp(lo, hi);
        let mut s = start;
        while s <= hi {
            offsets.push(s);
            s += step(s);
        }
        let mut s = start - step(start);
        while s >= lo {
            offsets.push(s);
            s -= step(s);
        }
        let mut out = Vec::with_capacity(offsets.len() * angles);
        for s in offsets {
            for k in 0..angles {
                let th = std::f64::consts::TAU * k as f64 / angles as f64;
                out.push(axis * s + (e2 * th.cos() + e3 * th.sin()) * self.radius);
            }
        }
        out
    }
}

/// Q (3N × p, orthonormal columns) and R = A⁻¹ [Q; 0] (dim × p).
pub struct AnchorBasis {
    q: Mat<f64>,
    r: Mat<f64>,
    /// Sample points used.
    pub samples: usize,
}

impl AnchorBasis {
    /// The basis of the fields at `nodes` (swimmer frame) of unit regularized Stokeslets
    /// (ε = `epsilon`) at `samples`, cut where the pivots of the QR fall below
    /// `rank_tolerance` times the largest; None when nothing is left.
    pub fn new(
        nodes: &[DVec3],
        samples: &[DVec3],
        epsilon: f64,
        viscosity: f64,
        rank_tolerance: f64,
        operator: &SwimmerOperator,
    ) -> Option<Self> {
        let n3 = 3 * nodes.len();
        let m = 3 * samples.len();
        if m == 0 || n3 == 0 || rank_tolerance.is_nan() || rank_tolerance <= 0.0 {
            return None;
        }
        // F: the fields (3N × 3·samples, column-major), sample by sample in parallel.
        let eps2 = epsilon * epsilon;
        let c8 = prefactor(viscosity);
        let mut data = vec![0.0; n3 * m];
        data.par_chunks_mut(3 * n3)
            .zip(samples.par_iter())
            .for_each(|(cols, &y)| {
                for (i, &x) in nodes.iter().enumerate() {
                    let t = sym_tensor(x - y, eps2);
                    let full = [[t[0], t[1], t[2]], [t[1], t[3], t[4]], [t[2], t[4], t[5]]];
                    for b in 0..3 {
                        for a in 0..3 {
                            cols[b * n3 + 3 * i + a] = c8 * full[a][b];
                        }
                    }
                }
            });
        let f = MatRef::from_column_major_slice(&data, n3, m);
        // Its range, sketched with a fixed pseudo-random matrix (randomized range finder:
        // the singular values fall geometrically, so SKETCH columns hold all above the cut
        // when the rank is below about SKETCH − 100), then QR with column pivoting.
        let k = m.min(SKETCH);
        let mut rng = SplitMix64::new(0x5eed_ba515);
        let omega = Mat::from_fn(m, k, |_, _| 2.0 * rng.uniform() - 1.0);
        let y = if k < m { f * &omega } else { f.to_owned() };
        drop(data);
        let qr = y.col_piv_qr();
        let rr = qr.R();
        let kmax = rr.nrows().min(rr.ncols());
        let top = rr[(0, 0)].abs();
        let p = (0..kmax)
            .take_while(|&i| rr[(i, i)].abs() > rank_tolerance * top)
            .count();
        if p == 0 {
            return None;
        }
        let q = qr.compute_thin_Q().subcols(0, p).to_owned();
        let d = operator.dim();
        let qb = Mat::from_fn(d, p, |i, j| if i < n3 { -q[(i, j)] } else { 0.0 });
        // The right-hand side of the swimmer system holds −u at the nodes.
        let r = operator.apply_many(qb.as_ref());
        Some(AnchorBasis {
            q,
            r,
            samples: samples.len(),
        })
    }

    /// The number of basis fields.
    pub fn rank(&self) -> usize {
        self.q.ncols()
    }

    /// Add the swimmer's response to the background change `du` (at the nodes) to `x`, if
    /// the basis holds `du` to within `allowed` (absolute, in norm). Returns whether it did;
    /// `x` is left alone otherwise.
    pub(crate) fn correct(&self, du: &[DVec3], allowed: f64, x: &mut [f64]) -> bool {
        let n3 = self.q.nrows();
        assert_eq!(3 * du.len(), n3, "one velocity per swimmer node");
        let flat: Vec<f64> = du.iter().flat_map(|u| u.to_array()).collect();
        let v = faer::MatRef::from_column_major_slice(&flat, n3, 1);
        // Products on the calling thread (Par::Seq): faer's operators take the global
        // parallelism, whose split changes the last bits with the thread count.
        let product = |a: faer::MatRef<'_, f64>, b: faer::MatRef<'_, f64>| {
            let mut out = Mat::<f64>::zeros(a.nrows(), b.ncols());
            faer::linalg::matmul::matmul(&mut out, faer::Accum::Replace, a, b, 1.0, faer::Par::Seq);
            out
        };
        let c = product(self.q.transpose(), v);
        let discarded = (v.col(0) - product(self.q.as_ref(), c.as_ref()).col(0)).norm_l2();
        if discarded.is_nan() || discarded > allowed {
            return false;
        }
        let dx = product(self.r.as_ref(), c.as_ref());
        for (xi, d) in x.iter_mut().zip(dx.col(0).iter()) {
            *xi += d;
        }
        true
    }
}

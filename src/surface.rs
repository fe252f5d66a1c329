//! The single-layer integral of the regularized Stokeslet over one curved quadratic element
//! (SPEC §8): ∫_e S_ε(x − ξ) N_k(ξ) dS_ξ for the six shape functions N_k.
//!
//! Three regimes, chosen per target and element:
//! - the target is a node of the element: Duffy transformation about that node (the 1/r
//!   singularity cancels) with tensor Gauss–Legendre;
//! - the target is within `near_factor` element radii of the element's centroid: globally
//!   adaptive subdivision with an error estimate (ADSIMP-like, degree 5), to `tolerance`;
//! - otherwise: Radon's 7-point degree-5 rule.
//!
//! On singular elements the Duffy rule does not resolve the regularization length ε ≪ h; it
//! integrates the ε → 0 limit, whose difference from the regularized integral is O(ε/h)
//! relative to the element's own contribution (5·10⁻⁴ at the paper's ε_S = 4·10⁻⁵ μm and
//! h ≈ 0.08 μm, and far less in any velocity). The adaptive regime resolves ε whenever it
//! matters to the tolerance.

use glam::DVec3;

use crate::kernel::cortez2005::{sym_mul, sym_tensor};
use crate::mesh::{ElementGeom, Mesh};
use crate::quadrature::adaptive::{euclidean, integrate};
use crate::quadrature::singular::DuffyRules;
use crate::quadrature::{AdaptiveScratch, QuadParams, RADON7};

/// Per-element influence: for each local node k, the symmetric tensor ∫ 8πμ S_ε N_k dS,
/// flattened as 6·k + component.
pub(crate) type Influence = [f64; 36];

const REF_TRI: [[f64; 2]; 3] = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];

/// The Frobenius norm of the six symmetric tensors of an [`Influence`], which does not
/// depend on the orientation of the frame (so neither does the adaptive subdivision).
fn frobenius(a: &Influence) -> f64 {
    let mut s = 0.0;
    for t in a.chunks_exact(6) {
        s += t[0] * t[0]
            + t[3] * t[3]
            + t[5] * t[5]
            + 2.0 * (t[1] * t[1] + t[2] * t[2] + t[4] * t[4]);
    }
    s.sqrt()
}

/// A mesh prepared for quadrature: element geometries, centroids and radii, rules.
#[derive(Clone, Debug)]
pub struct Surface {
    pub mesh: Mesh,
    pub geoms: Vec<ElementGeom>,
    pub centres: Vec<DVec3>,
    pub radii: Vec<f64>,
    pub params: QuadParams,
    pub duffy: DuffyRules,
    /// The far rule's points on every element and their weights times the area element: the
    /// geometry of the far field does not depend on the target, so it is computed once.
    pub far_points: Vec<[DVec3; 7]>,
    pub far_weights: Vec<[f64; 7]>,
    /// A sphere outside which no target is near any element (centre, radius).
    pub near_bound: (DVec3, f64),
}

/// The smallest sphere about the centroids' mean that holds every element's near zone (with a
/// little slack for rounding).
fn near_bound(centres: &[DVec3], radii: &[f64], near_factor: f64) -> (DVec3, f64) {
    if centres.is_empty() {
        return (DVec3::ZERO, 0.0);
    }
    let c = centres.iter().copied().sum::<DVec3>() / centres.len() as f64;
    let r = centres
        .iter()
        .zip(radii)
        .map(|(&p, &r)| (p - c).length() + near_factor * r)
        .fold(0.0, f64::max);
    (c, r * (1.0 + 1e-12) + 1e-12)
}

/// The shape functions at the far rule's points (the same on every element).
pub(crate) fn far_shapes() -> [[f64; 6]; 7] {
    std::array::from_fn(|q| crate::mesh::shape(RADON7[q][0], RADON7[q][1]))
}

/// Scratch space for one thread.
#[derive(Default)]
pub struct Scratch {
    pub matrix: AdaptiveScratch<36>,
    pub vector: AdaptiveScratch<3>,
}

impl Surface {
    pub fn new(mesh: Mesh, params: QuadParams) -> Self {
        let geoms: Vec<ElementGeom> = (0..mesh.elements.len()).map(|e| mesh.element(e)).collect();
        let (centres, radii): (Vec<DVec3>, Vec<f64>) =
            geoms.iter().map(|g| g.centre_radius()).unzip();
        let (far_points, far_weights) = geoms
            .iter()
            .map(|g| {
                let mut pts = [DVec3::ZERO; 7];
                let mut w = [0.0; 7];
                for (q, p) in RADON7.iter().enumerate() {
                    let (x, _, j) = g.eval(p[0], p[1]);
                    pts[q] = x;
                    w[q] = p[2] * j;
                }
                (pts, w)
            })
            .unzip();
        let near_bound = near_bound(&centres, &radii, params.near_factor);
        Surface {
            mesh,
            geoms,
            centres,
            radii,
            far_points,
            far_weights,
            near_bound,
            duffy: DuffyRules::new(params.singular_order),
            params,
        }
    }

    #[inline]
    pub(crate) fn is_near(&self, x: DVec3, e: usize) -> bool {
        (x - self.centres[e]).length() < self.params.near_factor * self.radii[e]
    }

    /// The elements that are near `x` (in order) into `out`; none when x is outside
    /// [`Surface::near_bound`].
    pub(crate) fn near_elements(&self, x: DVec3, out: &mut Vec<usize>) {
        out.clear();
        let (c, r) = self.near_bound;
        if (x - c).length() >= r {
            return;
        }
        out.extend((0..self.centres.len()).filter(|&e| self.is_near(x, e)));
    }

    /// ∫_e 8πμ S_ε(x − ξ) N_k dS for k = 0..6. `local` is Some(k) when x is node k of e.
    pub(crate) fn influence(
        &self,
        x: DVec3,
        e: usize,
        local: Option<usize>,
        eps2: f64,
        scratch: &mut Scratch,
    ) -> Influence {
        let g = &self.geoms[e];
        let integrand = |s: f64, t: f64| -> Influence {
            let (p, n, j) = g.eval(s, t);
            let st = sym_tensor(x - p, eps2);
            let mut out = [0.0; 36];
            for k in 0..6 {
                let nk = n[k] * j;
                for c in 0..6 {
                    out[6 * k + c] = nk * st[c];
                }
            }
            out
        };
        if let Some(k) = local {
            let rule = &self.duffy.by_node[k];
            let mut acc = [0.0; 36];
            for (p, w) in rule.points.iter().zip(&rule.weights) {
                let v = integrand(p[0], p[1]);
                for c in 0..36 {
                    acc[c] += w * v[c];
                }
            }
            acc
        } else if self.is_near(x, e) {
            integrate(
                REF_TRI,
                integrand,
                frobenius,
                self.params.tolerance,
                0.0,
                self.params.max_regions,
                &mut scratch.matrix,
            )
            .0
        } else {
            self.far_influence(x, e, eps2)
        }
    }

    /// The far rule (Radon's 7 points, geometry precomputed) applied to the influence of
    /// element e at x, whatever the distance.
    pub(crate) fn far_influence(&self, x: DVec3, e: usize, eps2: f64) -> Influence {
        let shapes = far_shapes();
        let mut acc = [0.0; 36];
        for q in 0..7 {
            let st = sym_tensor(x - self.far_points[e][q], eps2);
            let w = self.far_weights[e][q];
            for k in 0..6 {
                let wk = w * shapes[q][k];
                for c in 0..6 {
                    acc[6 * k + c] += wk * st[c];
                }
            }
        }
        acc
    }

    /// The far rule's point forces of a nodal density on element e: F_q = w_q J_q f(ξ_q).
    /// With them the far-field velocity of the element is Σ_q S_ε(x − ξ_q) F_q.
    pub(crate) fn far_forces(
        &self,
        e: usize,
        density: &[DVec3; 6],
        shapes: &[[f64; 6]; 7],
    ) -> [DVec3; 7] {
        std::array::from_fn(|q| {
            let mut f = DVec3::ZERO;
            for k in 0..6 {
                f += density[k] * shapes[q][k];
            }
            f * self.far_weights[e][q]
        })
    }

    /// [`Surface::far_forces`] of every element for a nodal density (in parallel).
    pub(crate) fn all_far_forces(&self, density: &[DVec3]) -> Vec<[DVec3; 7]> {
        use rayon::prelude::*;
        let shapes = far_shapes();
        self.mesh
            .elements
            .par_iter()
            .enumerate()
            .map(|(e, el)| {
                let d: [DVec3; 6] = std::array::from_fn(|k| density[el[k]]);
                self.far_forces(e, &d, &shapes)
            })
            .collect()
    }

    /// ∫_e 8πμ S_ε(x − ξ) f(ξ) dS with f = Σ_k N_k f_k, for a target that is not a node
    /// (the far field included; [`Surface::far_forces`] gives a faster far field).
    pub(crate) fn element_velocity(
        &self,
        x: DVec3,
        e: usize,
        density: &[DVec3; 6],
        eps2: f64,
        scratch: &mut Scratch,
    ) -> DVec3 {
        let g = &self.geoms[e];
        let integrand = |s: f64, t: f64| -> [f64; 3] {
            let (p, n, j) = g.eval(s, t);
            let mut f = DVec3::ZERO;
            for k in 0..6 {
                f += density[k] * n[k];
            }
            let u = sym_mul(&sym_tensor(x - p, eps2), f) * j;
            [u.x, u.y, u.z]
        };
        if self.is_near(x, e) {
            let (v, _) = integrate(
                REF_TRI,
                integrand,
                euclidean,
                self.params.tolerance,
                0.0,
                self.params.max_regions,
                &mut scratch.vector,
            );
            DVec3::from_array(v)
        } else {
            let mut acc = DVec3::ZERO;
            for p in RADON7.iter() {
                acc += DVec3::from_array(integrand(p[0], p[1])) * p[2];
            }
            acc
        }
    }
}

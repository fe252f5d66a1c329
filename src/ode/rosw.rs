//! The linearly implicit stiff mode of the integrator: the Rosenbrock-W method ROS34PW2 of
//! Rang & Angermann (BIT 45 (2005) 761), four stages, order 3 with an embedded order-2
//! solution, L-stable for the exact Jacobian. A W-method keeps its order for *any* matrix W in
//! place of the Jacobian, so W can be a cheap, local approximation of the stiff part only
//! ([`StiffJacobian`]): errors in W cost stability, never accuracy, and the embedded error
//! estimate sees them.
//!
//! For dy/dt = f(y) (autonomous) and W ≈ ∂f/∂y, stage i solves
//!
//! ```text
//! (I − hγW) k_i = h f(y + Σ_{j<i} α_ij k_j) + h W Σ_{j<i} γ_ij k_j,
//! y_new = y + Σ b_i k_i,   error = Σ (b_i − b̂_i) k_i.
//! ```
//!
//! On the test equation y' = λy with W = (1 + e)λ the method is stable for every h·λ < 0 when
//! e ≥ −0.3 (W may overestimate the stiffness by any factor, or underestimate it by 30 %);
//! with W = 0 it is an explicit method stable to h·|λ| ≈ 2.0 (tests below). *Accuracy* at
//! h·|λ| ≫ 1 is another matter: the error of the stiff component grows with e·h·λ, so long
//! steps need W close to the true Jacobian on the stiff modes (measured on Prothero–Robinson,
//! λ = 10⁴, rtol 10⁻⁶: exact W, 0.1-s steps; 3 % off, 1-ms steps; 20 % off, no gain over
//! dopri5). Hence exact diagonal entries and finite-difference columns, not models.

use super::Rhs;
use crate::error::Result;

/// γ, the diagonal of the stage matrix.
pub(crate) const GAMMA: f64 = 4.358_665_215_084_59e-1;
/// α_ij (strictly lower triangular).
pub(crate) const ALPHA: [[f64; 4]; 4] = [
    [0.0; 4],
    [8.717_330_430_169_18e-1, 0.0, 0.0, 0.0],
    [
        8.445_706_001_536_942e-1,
        -1.129_906_423_648_418_5e-1,
        0.0,
        0.0,
    ],
    [0.0, 0.0, 1.0, 0.0],
];
/// γ_ij below the diagonal.
pub(crate) const GAMMAS: [[f64; 4]; 4] = [
    [0.0; 4],
    [-8.717_330_430_169_18e-1, 0.0, 0.0, 0.0],
    [
        -9.033_805_701_304_408e-1,
        5.418_067_238_809_533e-2,
        0.0,
        0.0,
    ],
    [
        2.421_238_070_609_534_6e-1,
        -1.223_250_583_904_514_7,
        5.452_602_553_351_021e-1,
        0.0,
    ],
];
/// The weights of the order-3 solution.
pub const B: [f64; 4] = [
    2.421_238_070_609_534_6e-1,
    -1.223_250_583_904_514_7,
    1.545_260_255_335_102,
    4.358_665_215_084_59e-1,
];
/// The weights of the embedded order-2 solution.
pub(crate) const B_HAT: [f64; 4] = [
    3.781_090_314_581_937e-1,
    -9.604_229_221_242_318e-2,
    0.5,
    2.179_332_607_542_295e-1,
];

/// The stage abscissae c_i = Σ_j α_ij (only passed on as the time of each evaluation).
pub(crate) fn abscissa(i: usize) -> f64 {
    ALPHA[i].iter().sum()
}

/// A sparse vector as (component, coefficient) pairs.
pub(crate) type SparseVector = Vec<(usize, f64)>;

/// An approximation W of the stiff part of ∂f/∂y: scalar entries on the diagonal plus
/// low-rank terms u vᵀ (u a full column, v sparse), W = D + Σ_k u_k v_kᵀ. Components not
/// named have no diagonal entry. The diagonal entries must be ≤ 0 (decaying modes).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StiffJacobian {
    /// (component i, ∂f_i/∂y_i).
    pub diagonal: Vec<(usize, f64)>,
    /// (u, v): the term u vᵀ, u of the state's length, v as (component, coefficient).
    pub low_rank: Vec<(Vec<f64>, SparseVector)>,
    /// What [`StiffJacobian::solve`] prepares once per s (all stages of a step share it):
    /// 1 − s·d of the diagonal entries, ũ_k = (I − sD)⁻¹ u_k, M = I − s[v_jᵀũ_k] (row-major).
    /// Set up after the entries are filled (`clear` drops it).
    prepared: Option<Prepared>,
}

#[derive(Clone, Debug, Default, PartialEq)]
struct Prepared {
    s: f64,
    dens: Vec<f64>,
    u_tilde: Vec<Vec<f64>>,
    m: Vec<f64>,
    /// Scratch of the P × P solve.
    m_work: Vec<f64>,
    w: Vec<f64>,
}

/// vᵀ x for a sparse v.
fn sparse_dot(v: &[(usize, f64)], x: &[f64]) -> f64 {
    v.iter().map(|&(i, c)| c * x[i]).sum()
}

impl StiffJacobian {
    pub fn clear(&mut self) {
        self.diagonal.clear();
        self.low_rank.clear();
        self.prepared = None;
    }

    /// out += c · W v.
    pub(crate) fn mul_add(&self, c: f64, x: &[f64], out: &mut [f64]) {
        for &(i, d) in &self.diagonal {
            out[i] += c * d * x[i];
        }
        for (u, v) in &self.low_rank {
            let s = c * sparse_dot(v, x);
            if s != 0.0 {
                for (o, ui) in out.iter_mut().zip(u) {
                    *o += s * ui;
                }
            }
        }
    }

    /// x ← (I − sW)⁻¹ x, in place (Woodbury on the low-rank part: with A = I − sD,
    /// x̃ = A⁻¹x, ũ_k = A⁻¹u_k, M = I − s[v_jᵀũ_k], x = x̃ + s Σ_k ũ_k (M⁻¹ Vᵀx̃)_k).
    /// Returns false when the stage matrix is singular (x is then of no use). A, ũ and M are
    /// made once for a given s and reused by the following calls with the same s.
    pub fn solve(&mut self, s: f64, x: &mut [f64]) -> bool {
        if self.prepared.as_ref().is_none_or(|p| p.s != s) && !self.prepare(s) {
            return false;
        }
        let pr = self.prepared.as_mut().expect("prepared just above");
        let p = self.low_rank.len();
        for (&(i, _), den) in self.diagonal.iter().zip(&pr.dens) {
            x[i] /= den;
        }
        if p == 0 {
            return true;
        }
        // M w = Vᵀ x̃.
        pr.w.clear();
        pr.w.extend(self.low_rank.iter().map(|(_, v)| sparse_dot(v, x)));
        pr.m_work.clear();
        pr.m_work.extend_from_slice(&pr.m);
        if !solve_small(&mut pr.m_work, &mut pr.w, p) {
            return false;
        }
        for (k, ut) in pr.u_tilde.iter().enumerate() {
            let c = s * pr.w[k];
            for (xi, ui) in x.iter_mut().zip(ut) {
                *xi += c * ui;
            }
        }
        true
    }

    /// Makes A = I − sD, ũ_k and M for `s`; false when A is singular.
    fn prepare(&mut self, s: f64) -> bool {
        let mut pr = self.prepared.take().unwrap_or_default();
        pr.s = s;
        pr.dens.clear();
        for &(_, d) in &self.diagonal {
            let den = 1.0 - s * d;
            if den == 0.0 || !den.is_finite() {
                return false;
            }
            pr.dens.push(den);
        }
        let p = self.low_rank.len();
        pr.u_tilde.resize_with(p, Vec::new);
        for ((u, _), ut) in self.low_rank.iter().zip(&mut pr.u_tilde) {
            ut.clear();
            ut.extend_from_slice(u);
            for (&(i, _), den) in self.diagonal.iter().zip(&pr.dens) {
                ut[i] /= den;
            }
        }
        pr.m.clear();
        for j in 0..p {
            for k in 0..p {
                let vu = sparse_dot(&self.low_rank[j].1, &pr.u_tilde[k]);
                pr.m.push(f64::from(u8::from(j == k)) - s * vu);
            }
        }
        self.prepared = Some(pr);
        true
    }

    /// Whether the diagonal entries are decaying modes (≤ 0) and everything is finite.
    pub(crate) fn admissible(&self) -> bool {
        self.diagonal.iter().all(|e| e.1 <= 0.0 && e.1.is_finite())
            && self
                .low_rank
                .iter()
                .all(|(u, v)| u.iter().all(|x| x.is_finite()) && v.iter().all(|e| e.1.is_finite()))
    }
}

/// Solves the p×p system m w = b in place (Gaussian elimination with partial pivoting);
/// false when m is singular.
fn solve_small(m: &mut [f64], b: &mut [f64], p: usize) -> bool {
    for c in 0..p {
        let piv = (c..p)
            .max_by(|&a, &b2| m[a * p + c].abs().total_cmp(&m[b2 * p + c].abs()))
            .unwrap_or(c);
        if m[piv * p + c] == 0.0 || !m[piv * p + c].is_finite() {
            return false;
        }
        if piv != c {
            for k in 0..p {
                m.swap(c * p + k, piv * p + k);
            }
            b.swap(c, piv);
        }
        for r in c + 1..p {
            let f = m[r * p + c] / m[c * p + c];
            for k in c..p {
                m[r * p + k] -= f * m[c * p + k];
            }
            b[r] -= f * b[c];
        }
    }
    for c in (0..p).rev() {
        let mut acc = b[c];
        for k in c + 1..p {
            acc -= m[c * p + k] * b[k];
        }
        b[c] = acc / m[c * p + c];
    }
    true
}

impl super::controller::Integrator {
    /// One trial step of the W-method ROS34PW2 of size h from (t, y) with W = `self.jac`
    /// (k₁ = f(t, y) on entry): the order-3 result in `y_new`, the error norm of the embedded
    /// order-2 one. The stage increments K_i go to k₂…k₅, the stage state to `tmp`, f at it to
    /// k₇, Σ γ_ij K_j to k₆. f(y_new) is not evaluated here (see [`Integrator::finish_stiff`]).
    pub(super) fn trial_w(&mut self, rhs: &mut dyn Rhs, t: f64, y: &[f64], h: f64) -> Result<f64> {
        let n = y.len();
        let s = h * GAMMA;
        for st in 0..4 {
            if st > 0 {
                for i in 0..n {
                    let (mut a, mut g) = (0.0, 0.0);
                    for j in 0..st {
                        a += ALPHA[st][j] * self.k[1 + j][i];
                        g += GAMMAS[st][j] * self.k[1 + j][i];
                    }
                    self.tmp[i] = y[i] + a;
                    self.k[5][i] = g;
                }
                let (before, after) = self.k.split_at_mut(6);
                rhs.eval(t + abscissa(st) * h, &self.tmp, &mut after[0])?;
                self.state.evaluations += 1;
                let (ks, sums) = before.split_at_mut(5);
                let (f, ks) = (&after[0], &mut ks[1 + st]);
                for i in 0..n {
                    ks[i] = h * f[i];
                }
                self.jac.mul_add(h, &sums[0], ks);
            } else {
                let (f, rest) = self.k.split_at_mut(1);
                for i in 0..n {
                    rest[0][i] = h * f[0][i];
                }
            }
            if !self.jac.solve(s, &mut self.k[1 + st]) {
                self.worst = (0, 0.0, 0.0);
                return Ok(f64::INFINITY);
            }
        }
        // y_new and the local error estimate Σ (b_i − b̂_i) K_i (into `tmp`).
        for i in 0..n {
            let (mut acc, mut e) = (0.0, 0.0);
            for j in 0..4 {
                acc += B[j] * self.k[1 + j][i];
                e += (B[j] - B_HAT[j]) * self.k[1 + j][i];
            }
            self.y_new[i] = y[i] + acc;
            self.tmp[i] = e;
        }
        Ok(self.error_norm(y))
    }

    /// After an accepted W-method step: f(t_new, y_new) into k₇ (the next step's k₁ and the
    /// end slope of the Hermite extension).
    pub(super) fn finish_stiff(&mut self, rhs: &mut dyn Rhs, t_new: f64) -> Result<()> {
        rhs.eval(t_new, &self.y_new, &mut self.k[6])?;
        self.state.evaluations += 1;
        Ok(())
    }

    #[cfg(test)]
    /// A W-method step of fixed size h with the stiff Jacobian at (t, y): for order tests.
    pub(crate) fn step_fixed_stiff(
        &mut self,
        rhs: &mut dyn Rhs,
        t: &mut f64,
        y: &mut [f64],
        h: f64,
    ) -> Result<f64> {
        self.ensure_fsal(rhs, *t, y)?;
        self.state.evaluations += rhs.stiff_jacobian(*t, y, &self.k[0], h, &mut self.jac)?;
        let err = self.trial_w(rhs, *t, y, h)?;
        self.finish_stiff(rhs, *t + h)?;
        self.keep_dense(*t, y, h, true);
        y.copy_from_slice(&self.y_new);
        *t += h;
        self.keep_fsal();
        self.state.accepted += 1;
        self.state.stiff_accepted += 1;
        Ok(err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stability function R(z) of the method on y' = λy with W = (1 + e)λ, z = hλ.
    fn stability(z: f64, e: f64, weights: &[f64; 4]) -> f64 {
        let w = z * (1.0 + e);
        let mut k = [0.0; 4];
        for i in 0..4 {
            let (mut a, mut g) = (1.0, 0.0);
            for j in 0..i {
                a += ALPHA[i][j] * k[j];
                g += GAMMAS[i][j] * k[j];
            }
            k[i] = (z * a + w * g) / (1.0 - GAMMA * w);
        }
        1.0 + (0..4).map(|i| weights[i] * k[i]).sum::<f64>()
    }

    /// The tableau has the stated orders whatever W is: the local error of R(z) against e^z
    /// falls as z⁴ (order 3) and that of the embedded weights as z³ (order 2), for W = 0, the
    /// exact λ and a wrong one.
    #[test]
    fn orders_hold_for_any_w() {
        for e in [-1.0, 0.0, 0.5, -0.4] {
            for (weights, local) in [(&B, 4.0), (&B_HAT, 3.0)] {
                let err = |z: f64| (stability(z, e, weights) - z.exp()).abs();
                let order = (err(-0.02) / err(-0.01)).log2();
                assert!(
                    (order - local).abs() < 0.15,
                    "e = {e}: local order {order}, expected {local}"
                );
            }
        }
    }

    /// Stable for every h·λ ∈ [−10⁶, 0) when W is exact, overestimates λ, or underestimates it
    /// by up to 30 %; with W = 0 the explicit limit is h·|λ| ≈ 2.
    #[test]
    fn stability_region() {
        let stable_to = |e: f64| {
            let mut x = 1e-3;
            while x < 1e6 {
                if stability(-x, e, &B).abs() > 1.0 + 1e-12 {
                    return x;
                }
                x *= 1.01;
            }
            f64::INFINITY
        };
        for e in [-0.3, -0.1, 0.0, 0.1, 1.0, 10.0] {
            assert_eq!(stable_to(e), f64::INFINITY, "e = {e}");
        }
        let explicit = stable_to(-1.0);
        assert!((1.9..2.1).contains(&explicit), "{explicit}");
        // L-stable with the exact Jacobian: R(−∞) = 0.
        assert!(stability(-1e12, 0.0, &B).abs() < 1e-9);
    }

    /// (I − sW)⁻¹ inverts (I − sW), and mul_add applies W, on diagonal entries and two
    /// low-rank terms that share components with them.
    #[test]
    fn solve_inverts_the_stage_matrix() {
        let mut w = StiffJacobian {
            diagonal: vec![(0, -3.0), (4, -0.5)],
            low_rank: vec![
                (
                    vec![0.1, -2.0, 0.3, 0.0, 1.5, -0.2],
                    vec![(1, 0.48), (2, -0.6), (3, 0.64)],
                ),
                (
                    vec![0.0, 0.7, 0.0, -4.0, 0.2, 0.0],
                    vec![(4, 1.0), (3, -1.0)],
                ),
            ],
            ..Default::default()
        };
        assert!(w.admissible());
        let x0 = [0.3, -1.0, 2.0, 0.5, 4.0, 9.0];
        let s = 0.37;
        // b = (I − sW) x0, then solve must give back x0.
        let mut b = x0;
        w.mul_add(-s, &x0, &mut b);
        let rhs = b;
        assert!(w.solve(s, &mut b));
        for (a, e) in b.iter().zip(&x0) {
            assert!((a - e).abs() < 1e-13, "{b:?}");
        }
        // A second solve with the same s (the prepared A, ũ, M reused) gives the same x, and
        // one with another s after it prepares afresh: solving (I − s'W)x0 again gives x0.
        let mut again = rhs;
        assert!(w.solve(s, &mut again));
        assert_eq!(again, b);
        let s2 = 0.11;
        let mut b2 = x0;
        w.mul_add(-s2, &x0, &mut b2);
        assert!(w.solve(s2, &mut b2));
        for (a, e) in b2.iter().zip(&x0) {
            assert!((a - e).abs() < 1e-13, "{b2:?}");
        }
        // The same with the diagonal only: component 5 has no entry and is untouched.
        let mut d = StiffJacobian {
            diagonal: vec![(0, -3.0)],
            ..Default::default()
        };
        let mut b = x0;
        d.mul_add(-s, &x0, &mut b);
        assert!(d.solve(s, &mut b));
        assert!((b[0] - x0[0]).abs() < 1e-15 && b[5] == 9.0);
        let bad = StiffJacobian {
            diagonal: vec![(0, 1.0)],
            ..Default::default()
        };
        assert!(!bad.admissible());
    }
}

//! The anchor–anchor solve A_AA f_A = b (SPEC §7): the forces that hold the anchors at rest
//! against the velocity −b the other forces give them.
//!
//! A_AA is the regularized-Stokeslet matrix of the anchors among themselves (ε_N, fixed
//! positions); it is symmetric positive definite (the blob's Stokeslet is a positive
//! definite kernel, Cortez et al. 2005). Two ways:
//! - **dense**: A_AA assembled and LU-factored once (lab frame; 2·(3N_A)² doubles while it
//!   is built, (3N_A)² kept), each solve O((3N_A)²) on the calling thread;
//! - **iterative**: conjugate gradients, A_AA applied by the evaluator's point sums in the
//!   frame at hand (the Stokeslet is rotation invariant), warm-started from the previous f_A,
//!   stopped when |A f − b| ≤ `anchor_tolerance`·|b| (unset: 10⁻¹² with exact sums, 1 % of
//!   the FMM's tolerance with it, [`crate::solve::CoupledParams::anchor_tolerance_for`]);
//!   memory O(N_A). Every inner product is
//!   summed in one order, so the numbers do not depend on the thread count.
//!
//! `auto` keeps the dense factors while they take at most [`DENSE_AUTO_LIMIT_BYTES`].

use faer::linalg::solvers::{PartialPivLu, ShapeCore};
use faer::prelude::*;
use glam::{DMat3, DVec3};

use crate::backend::Evaluator;
use crate::error::{Error, Result};
use crate::kernel::cortez2005::point_block;

/// `auto` takes the dense LU up to this size of its factors (1.5 GB: 3N_A ≤ 13 693, e.g.
/// the 3 120 anchors of configs/large_lattice.toml) and the iterative solve beyond.
pub(crate) const DENSE_AUTO_LIMIT_BYTES: f64 = 1.5e9;

/// `auto` on a hardware GPU that iterates itself (f64) and whose coupling sweeps run on the
/// host (`run.coupling.sweeps = "host"`) takes conjugate gradients from this many anchors on;
/// where the sweeps run on the device (`auto` there) the anchors' inverse is kept on the
/// device and applied from its memory, and the host's rule ([`DENSE_AUTO_LIMIT_BYTES`])
/// holds. Why (counted, not yet timed on a hardware GPU; `scripts/device_check.sh`
/// benches both): a dense solve reads its 8·(3N_A)² bytes of factors from host memory, 72 MB
/// at 1 000 anchors (≈ 7 ms at 10 GB/s), at every solve, two to four per right-hand side;
/// the device's iteration costs about ten products of N_A² interactions (10⁷: ≈ 0.1 ms at
/// 10¹¹ interactions per second) in one or two submissions. Below, the dense solve is cheap
/// anyway. On lavapipe (a software GPU, 10⁸ interactions per second) dense is faster:
/// lattice_1e4 5.8 s against 8.2 s per right-hand side, so software adapters keep the host
/// rule.
pub(crate) const DEVICE_ITERATIVE_FROM_ANCHORS: usize = 1000;

/// The choice of `run.coupling.anchor_solver`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AnchorSolverChoice {
    /// Dense while its factors fit [`DENSE_AUTO_LIMIT_BYTES`], else iterative.
    #[default]
    Auto,
    Dense,
    Iterative,
}

impl AnchorSolverChoice {
    /// Bytes of the dense factors for `anchors` anchors.
    pub(crate) fn dense_bytes(anchors: usize) -> f64 {
        let n = 3.0 * anchors as f64;
        8.0 * n * n
    }

    /// Whether `anchors` anchors are solved densely where the iteration runs on the host
    /// (what the memory estimate before set-up assumes: at most what the run will hold).
    pub fn is_dense(self, anchors: usize) -> bool {
        self.is_dense_with(anchors, false)
    }

    /// Whether `anchors` anchors are solved densely, `device_iterates` telling that the
    /// evaluator runs conjugate gradients on a hardware GPU: `auto` then takes the
    /// iteration from [`DEVICE_ITERATIVE_FROM_ANCHORS`] anchors on.
    pub fn is_dense_with(self, anchors: usize, device_iterates: bool) -> bool {
        match self {
            AnchorSolverChoice::Dense => true,
            AnchorSolverChoice::Iterative => false,
            AnchorSolverChoice::Auto if device_iterates => anchors < DEVICE_ITERATIVE_FROM_ANCHORS,
            AnchorSolverChoice::Auto => Self::dense_bytes(anchors) <= DENSE_AUTO_LIMIT_BYTES,
        }
    }
}

/// How the anchor block is solved in this run.
pub enum AnchorSolver {
    /// Factors of A_AA in the lab frame.
    Dense(PartialPivLu<f64>),
    /// Conjugate gradients with the point sums.
    Iterative {
        /// Relative residual at which to stop.
        tolerance: f64,
        /// Most iterations per solve.
        max_iterations: usize,
    },
}

/// Counts of the iterative solve (zero for the dense one).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AnchorSolveStats {
    pub solves: u64,
    pub iterations: u64,
}

impl AnchorSolver {
    /// The solver for anchors at `positions` (lab frame); `device_iterates`: the evaluator
    /// runs conjugate gradients on a hardware GPU ([`AnchorSolverChoice::is_dense_with`]).
    pub fn new(
        choice: AnchorSolverChoice,
        positions: &[DVec3],
        epsilon: f64,
        viscosity: f64,
        tolerance: f64,
        max_iterations: usize,
        device_iterates: bool,
    ) -> Self {
        if choice.is_dense_with(positions.len(), device_iterates) {
            let na = 3 * positions.len();
            let mut a = vec![0.0; na * na];
            point_block(positions, positions, epsilon, viscosity, &mut a, na, 0);
            AnchorSolver::Dense(Mat::from_fn(na, na, |i, j| a[i * na + j]).partial_piv_lu())
        } else {
            AnchorSolver::Iterative {
                tolerance,
                max_iterations,
            }
        }
    }

    pub fn name(&self) -> String {
        match self {
            AnchorSolver::Dense(lu) => format!(
                "dense LU of order {} ({:.0} MB)",
                lu.nrows(),
                8.0 * (lu.nrows() as f64).powi(2) / 1e6
            ),
            AnchorSolver::Iterative { tolerance, .. } => {
                format!(
                    "conjugate gradients with the point sums (relative residual ≤ {tolerance:.1e})"
                )
            }
        }
    }

    /// Solve A_AA f = b for anchors at `positions` in the frame whose rotation to the lab is
    /// `rotation` (b and f in that frame); `f` holds the starting guess (iterative) and
    /// receives the solution.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &self,
        eval: &dyn Evaluator,
        positions: &[DVec3],
        rotation: DMat3,
        epsilon: f64,
        viscosity: f64,
        b: &[DVec3],
        f: &mut [DVec3],
        stats: &mut AnchorSolveStats,
    ) -> Result<()> {
        match self {
            AnchorSolver::Dense(lu) => {
                let rhs = Mat::from_fn(3 * b.len(), 1, |i, _| (rotation * b[i / 3])[i % 3]);
                let x = lu_solve_sequential(lu, rhs);
                let rt = rotation.transpose();
                for (k, fk) in f.iter_mut().enumerate() {
                    *fk = rt * DVec3::new(x[(3 * k, 0)], x[(3 * k + 1, 0)], x[(3 * k + 2, 0)]);
                }
                Ok(())
            }
            AnchorSolver::Iterative {
                tolerance,
                max_iterations,
            } => {
                // On the evaluator's device where it offers that, else here with its sums.
                let n = match eval.device().and_then(|d| {
                    d.point_conjugate_gradients(
                        positions,
                        epsilon,
                        viscosity,
                        b,
                        f,
                        *tolerance,
                        *max_iterations,
                    )
                }) {
                    Some(done) => done?,
                    None => {
                        let apply = |x: &[DVec3], y: &mut [DVec3]| {
                            eval.point_velocities(positions, positions, x, epsilon, viscosity, y)
                        };
                        conjugate_gradients(apply, b, f, *tolerance, *max_iterations)?
                    }
                };
                stats.solves += 1;
                stats.iterations += n as u64;
                Ok(())
            }
        }
    }
}

fn dot(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(*y)).sum()
}

/// Conjugate gradients for the SPD operator `apply`: x from its starting value until
/// |b − A x| ≤ tolerance·|b|. Returns the iterations made; an error if `max_iterations` do not
/// reach the tolerance or the numbers stop being finite.
pub fn conjugate_gradients(
    apply: impl Fn(&[DVec3], &mut [DVec3]),
    b: &[DVec3],
    x: &mut [DVec3],
    tolerance: f64,
    max_iterations: usize,
) -> Result<usize> {
    let n = b.len();
    let bnorm = dot(b, b).sqrt();
    if bnorm == 0.0 {
        x.iter_mut().for_each(|v| *v = DVec3::ZERO);
        return Ok(0);
    }
    let target = tolerance * bnorm;
    let mut ap = vec![DVec3::ZERO; n];
    apply(x, &mut ap);
    let mut r: Vec<DVec3> = b.iter().zip(&ap).map(|(b, a)| *b - *a).collect();
    let mut rr = dot(&r, &r);
    if rr.sqrt() <= target {
        return Ok(0);
    }
    let mut p = r.clone();
    for it in 1..=max_iterations {
        apply(&p, &mut ap);
        let pap = dot(&p, &ap);
        if !(pap.is_finite() && pap > 0.0) {
            return Err(Error::Solve(format!(
                "the anchor solve (conjugate gradients) broke down at iteration {it}: pᵀAp = {pap:e}"
            )));
        }
        let alpha = rr / pap;
        for ((xi, pi), (ri, ai)) in x.iter_mut().zip(&p).zip(r.iter_mut().zip(&ap)) {
            *xi += alpha * *pi;
            *ri -= alpha * *ai;
        }
        let rr_new = dot(&r, &r);
        if rr_new.sqrt() <= target {
            return Ok(it);
        }
        let beta = rr_new / rr;
        for (pi, ri) in p.iter_mut().zip(&r) {
            *pi = *ri + beta * *pi;
        }
        rr = rr_new;
    }
    Err(Error::Solve(format!(
        "the anchor solve (conjugate gradients) did not reach the relative residual {tolerance:.1e} in {max_iterations} iterations ({:.2e}); raise run.coupling.anchor_max_iterations or use run.coupling.anchor_solver = \"dense\"",
        rr.sqrt() / bnorm
    )))
}

/// `lu⁻¹ · rhs` on the calling thread. faer's own `solve` takes the global parallelism,
/// which splits the work by the number of threads and so changes the last bits with it: the
/// per-instant dense work is kept sequential so that a run gives the same numbers with any
/// thread count (the N×M sums, parallel per target, are exact in any split).
fn lu_solve_sequential(lu: &PartialPivLu<f64>, mut rhs: Mat<f64>) -> Mat<f64> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::lu::partial_pivoting::solve;
    let n = rhs.nrows();
    let k = rhs.ncols();
    let mut mem = MemBuffer::new(solve::solve_in_place_scratch::<usize, f64>(
        n,
        k,
        faer::Par::Seq,
    ));
    solve::solve_in_place_with_conj(
        lu.L(),
        lu.U(),
        lu.P(),
        faer::Conj::No,
        rhs.as_mut(),
        faer::Par::Seq,
        MemStack::new(&mut mem),
    );
    rhs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::CpuEvaluator;

    /// A 4 × 4 × 4 lattice of spacing 1.24 μm, slightly disturbed.
    fn points() -> Vec<DVec3> {
        let mut rng = crate::rng::SplitMix64::new(7);
        let mut v = Vec::new();
        for i in 0..4 {
            for j in 0..4 {
                for k in 0..4 {
                    let jitter = DVec3::new(
                        rng.uniform() - 0.5,
                        rng.uniform() - 0.5,
                        rng.uniform() - 0.5,
                    ) * 0.1;
                    v.push(DVec3::new(i as f64, j as f64, k as f64) * 1.24 + jitter);
                }
            }
        }
        v
    }

    #[test]
    fn conjugate_gradients_agree_with_the_dense_lu_in_any_frame() {
        let pos = points();
        let eval = CpuEvaluator::default();
        let (eps, mu) = (0.0796, 1.0);
        let mut rng = crate::rng::SplitMix64::new(3);
        let b: Vec<DVec3> = (0..pos.len())
            .map(|_| DVec3::new(rng.uniform(), rng.uniform() - 0.5, rng.uniform()))
            .collect();
        let dense = AnchorSolver::new(AnchorSolverChoice::Dense, &pos, eps, mu, 0.0, 0, false);
        let cg = AnchorSolver::new(
            AnchorSolverChoice::Iterative,
            &pos,
            eps,
            mu,
            1e-12,
            500,
            false,
        );
        // A frame turned against the lab: positions and b in that frame, the LU in the lab.
        let rot = DMat3::from_quat(glam::DQuat::from_axis_angle(
            DVec3::new(1.0, 2.0, 3.0).normalize(),
            0.7,
        ));
        let rt = rot.transpose();
        let pos_f: Vec<DVec3> = pos.iter().map(|p| rt * *p).collect();
        let mut stats = AnchorSolveStats::default();
        let mut fd = vec![DVec3::ZERO; pos.len()];
        dense
            .solve(&eval, &pos_f, rot, eps, mu, &b, &mut fd, &mut stats)
            .unwrap();
        let mut fc = vec![DVec3::ZERO; pos.len()];
        cg.solve(&eval, &pos_f, rot, eps, mu, &b, &mut fc, &mut stats)
            .unwrap();
        let err = fd
            .iter()
            .zip(&fc)
            .map(|(a, c)| (*a - *c).length_squared())
            .sum::<f64>()
            .sqrt();
        let norm = fd.iter().map(|a| a.length_squared()).sum::<f64>().sqrt();
        // The residual bound 1e-12 times the condition number (≈ 10² here) bounds the error.
        assert!(err <= 1e-9 * norm, "relative error {}", err / norm);
        assert!(stats.iterations > 0 && stats.solves == 1);
        // Warm-started from the answer: no iteration.
        let before = stats.iterations;
        cg.solve(&eval, &pos_f, rot, eps, mu, &b, &mut fc, &mut stats)
            .unwrap();
        assert!(stats.iterations - before <= 1);
        // Too few iterations: an error that says what to change.
        let short = AnchorSolver::new(
            AnchorSolverChoice::Iterative,
            &pos,
            eps,
            mu,
            1e-14,
            2,
            false,
        );
        let mut f0 = vec![DVec3::ZERO; pos.len()];
        let e = short
            .solve(&eval, &pos_f, rot, eps, mu, &b, &mut f0, &mut stats)
            .unwrap_err()
            .to_string();
        assert!(e.contains("anchor_max_iterations"), "{e}");
    }

    #[test]
    fn the_residual_follows_the_sums_accuracy_unless_set() {
        use crate::solve::CoupledParams;
        let mut p = CoupledParams::default();
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b;
        assert_eq!(p.anchor_tolerance_for(None), 1e-12);
        assert!(near(p.anchor_tolerance_for(Some(1e-4)), 1e-6));
        assert!(near(p.anchor_tolerance_for(Some(1e-3)), 1e-5));
        // never tighter than with exact sums
        assert_eq!(p.anchor_tolerance_for(Some(1e-12)), 1e-12);
        p.anchor_tolerance = Some(1e-9);
        assert_eq!(p.anchor_tolerance_for(None), 1e-9);
        assert_eq!(p.anchor_tolerance_for(Some(1e-4)), 1e-9);
    }

    #[test]
    fn auto_keeps_the_dense_factors_while_they_are_small() {
        assert!(AnchorSolverChoice::Auto.is_dense(3120));
        assert!(!AnchorSolverChoice::Auto.is_dense(7000));
        assert!(AnchorSolverChoice::Dense.is_dense(7000));
        assert!(!AnchorSolverChoice::Iterative.is_dense(10));
        // Where a hardware GPU iterates itself, from a thousand anchors on; overridable.
        assert!(AnchorSolverChoice::Auto.is_dense_with(999, true));
        assert!(!AnchorSolverChoice::Auto.is_dense_with(1000, true));
        assert!(AnchorSolverChoice::Auto.is_dense_with(1000, false));
        assert!(AnchorSolverChoice::Dense.is_dense_with(3120, true));
        assert!(!AnchorSolverChoice::Iterative.is_dense_with(10, true));
    }
}

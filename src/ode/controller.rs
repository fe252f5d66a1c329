//! The integrator (SPEC §9): chooses the kind of each step (dopri5.rs, or with
//! `run.ode.method = "auto"` the linearly implicit W-method of rosw.rs where the stiff
//! Jacobian says dopri5's stability would hold the step below what accuracy allows), tries
//! it, measures its error in one weighted norm, and accepts or rejects it.
//!
//! Step-size control as in Hairer, Nørsett & Wanner, Solving ODEs I, §II.4 and their DOPRI5
//! code: error measured in the RMS norm with weights atol + rtol·max(|y|, |y_new|); after an
//! accepted step the proportional–integral controller of Gustafsson (h_new = h·0.9·err^(−α)·
//! err_prev^β, α = 0.2 − 0.75β, β = 0.04, the factor kept in [0.2, 5]); after a rejection
//! h·max(0.2, 0.9·err^(−1/5)) and no growth on the next step.
//!
//! **Stability cap** (measured, see docs/model.md): where the body pushes network nodes, the
//! repulsion makes the problem locally stiff (an eigenvalue ≈ −m_eff·f_R/δ, about −10⁴ s⁻¹ in
//! the paper's E = 25 lattice) and the step is limited by the method's stability, not its
//! accuracy. Each dopri5 step estimates the spectral radius along the step and the next step
//! is not proposed beyond `stability_safety` · 3.3/ρ (3.3: where dopri5's stability region
//! crosses the negative real axis), which replaces a cycle of too-long steps and rejections by
//! steps that are accepted.
//!
//! A step may also be refused by the right-hand side's check of its end state
//! ([`Rhs::admissible`]: a node too deep in the body); it is then halved.

use serde::{Deserialize, Serialize};

use super::dopri5::Dense;
use super::rosw::StiffJacobian;
use super::{OdeMethod, OdeOptions, Rhs, StepOutcome, StepRecord};
use crate::error::{Error, Result};

const BETA: f64 = 0.04;
const ALPHA: f64 = 0.2 - 0.75 * BETA;
/// Where dopri5's stability region meets the negative real axis (h·λ ≈ −3.3).
pub const STABILITY_BOUNDARY: f64 = 3.3;
/// Consecutive halvings of a step for an inadmissible end state before it is taken anyway.
pub const MAX_INADMISSIBLE_TRIES: u32 = 8;
/// `auto` takes a W-method step where the stiff Jacobian's spectral radius times the step
/// that accuracy asks for exceeds this (about where dopri5's stability cap would cut it).
const STIFF_SWITCH: f64 = 3.0;

/// What must be saved to continue a run bit for bit.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IntegratorState {
    /// The step to try next (0: choose one).
    pub h: f64,
    /// f(t, y) at the current point, when known (FSAL).
    pub fsal: Option<Vec<f64>>,
    pub accepted: u64,
    /// Steps rejected, for any reason (the error test or the right-hand side's own check).
    pub rejected: u64,
    /// Of those, the steps rejected by the right-hand side's check of the new state
    /// ([`Rhs::admissible`]: a node too deep in the body).
    pub rejected_inadmissible: u64,
    pub evaluations: u64,
    /// The previous step was rejected (no growth then).
    pub last_rejected: bool,
    /// The error norm of the last accepted step (the PI controller's memory; 0: none yet).
    pub err_prev: f64,
    /// The step that stability allows, 3.3·safety/ρ, from the last step (∞: no estimate).
    pub h_stable: f64,
    /// Of the accepted steps, those taken by the W-method.
    #[serde(default)]
    pub stiff_accepted: u64,
    /// The last accepted step was a W-method step.
    #[serde(default)]
    pub last_stiff: bool,
    /// The step the error control asked for before the stability cap cut it (0: as `h`).
    #[serde(default)]
    pub h_accurate: f64,
    /// The step the error control asked for after the last accepted W step (0: none yet).
    #[serde(default)]
    pub h_stiff: f64,
}

/// The integrator: its options, the state a checkpoint keeps, and its buffers.
pub struct Integrator {
    pub options: OdeOptions,
    pub state: IntegratorState,
    pub(super) k: [Vec<f64>; 7],
    pub(super) tmp: Vec<f64>,
    /// The state of the sixth stage (for the spectral-radius estimate).
    pub(super) y_six: Vec<f64>,
    pub(super) y_new: Vec<f64>,
    pub(super) dense: Option<Dense>,
    /// The stiff Jacobian at the start of the current step.
    pub(super) jac: StiffJacobian,
    /// The component with the largest weighted error in the last trial and its r_i², and
    /// Σ r_i² (for the trace).
    pub(super) worst: (usize, f64, f64),
    /// When on, every trial step is recorded here (the caller drains it).
    pub trace: Option<Vec<StepRecord>>,
}

impl Integrator {
    pub fn new(dim: usize, options: OdeOptions) -> Self {
        Integrator {
            options,
            state: IntegratorState::default(),
            k: std::array::from_fn(|_| vec![0.0; dim]),
            tmp: vec![0.0; dim],
            y_six: vec![0.0; dim],
            y_new: vec![0.0; dim],
            dense: None,
            jac: StiffJacobian::default(),
            worst: (0, 0.0, 0.0),
            trace: None,
        }
    }

    /// Forget f(t, y): the next step evaluates it afresh (after a discontinuity).
    pub(crate) fn restart(&mut self) {
        self.state.fsal = None;
    }

    pub(super) fn ensure_fsal(&mut self, rhs: &mut dyn Rhs, t: f64, y: &[f64]) -> Result<()> {
        match &self.state.fsal {
            Some(f) => self.k[0].copy_from_slice(f),
            None => {
                rhs.eval(t, y, &mut self.k[0])?;
                self.state.evaluations += 1;
                self.state.fsal = Some(self.k[0].clone());
            }
        }
        Ok(())
    }

    /// Keep f(t_new, y_new) = k7 for the next step, reusing the buffer.
    pub(super) fn keep_fsal(&mut self) {
        match &mut self.state.fsal {
            Some(f) => f.copy_from_slice(&self.k[6]),
            None => self.state.fsal = Some(self.k[6].clone()),
        }
    }

    /// Into the trace (when on): the trial just made from t with step h.
    fn record(&mut self, t: f64, h: f64, err: f64, outcome: StepOutcome, stiff: bool) {
        if self.trace.is_none() {
            return;
        }
        let rho = if stiff { 0.0 } else { self.spectral_radius() };
        let (dominant, top, sum) = self.worst;
        let dominant_share = if sum > 0.0 { (top / sum).sqrt() } else { 0.0 };
        if let Some(trace) = &mut self.trace {
            trace.push(StepRecord {
                t,
                h,
                err,
                outcome,
                stiff,
                rho,
                dominant,
                dominant_share,
            });
        }
    }

    /// One accepted adaptive step from (t, y), not beyond `t_max`. Updates t and y.
    ///
    /// With `method = auto` the step is a W-method step when the right-hand side's estimated
    /// stiffness ρ has ρ·h > 3 for the step h that the error control asks for (dopri5 would be
    /// held below it by stability) and the W step is the cheaper per unit time (see the code),
    /// else a dopri5 step. The error controller's memory is cleared when the kind of step
    /// changes; a dopri5 step after W steps starts below its stability cap.
    pub fn step(
        &mut self,
        rhs: &mut dyn Rhs,
        t: &mut f64,
        y: &mut [f64],
        t_max: f64,
    ) -> Result<()> {
        self.ensure_fsal(rhs, *t, y)?;
        if self.state.h <= 0.0 {
            self.state.h = self.initial_step(y);
        }
        // The step accuracy asked for, before the stability cap.
        if self.state.h_accurate <= 0.0 {
            self.state.h_accurate = self.state.h;
        }
        let h_acc = self.state.h_accurate;
        let (rho_est, columns) = match self.options.method {
            OdeMethod::Dopri5 => (0.0, 0),
            OdeMethod::Auto => rhs.stiff_estimate(*t, y, h_acc)?,
        };
        // dopri5's stability cap for the estimated stiffness.
        let cap = if rho_est > 0.0 {
            self.options.stability_safety.max(0.1) * STABILITY_BOUNDARY / rho_est
        } else {
            f64::INFINITY
        };
        // A W step pays when its cost per unit time, (3 stages + f at the end + the
        // Jacobian's columns) / h_w, is below dopri5's, 6 / h_dp, where h_dp is capped by
        // stability and h_w is what the last W steps achieved (accuracy at order 3), or what
        // accuracy asks.
        let h_w = if self.state.last_stiff || self.state.h_stiff <= 0.0 {
            h_acc
        } else {
            h_acc.min(self.state.h_stiff)
        };
        let stiff = if rho_est * h_acc > STIFF_SWITCH {
            let h_dp = h_acc.min(cap);
            let pays = (4 + columns) as f64 / h_w < 6.0 / h_dp;
            if !pays && !self.state.last_stiff {
                // Let the W steps be tried again later: what they achieved may have changed.
                self.state.h_stiff *= 1.5;
            }
            pays
        } else {
            false
        };
        // A W that is not made of decaying, finite modes is not used: dopri5 steps instead.
        let stiff = stiff && {
            self.state.evaluations += rhs.stiff_jacobian(*t, y, &self.k[0], h_w, &mut self.jac)?;
            self.jac.admissible()
        };
        if stiff {
            if !self.state.last_stiff {
                self.state.err_prev = 0.0;
                self.state.h = h_w;
            }
        } else if self.state.last_stiff {
            self.state.err_prev = 0.0;
            self.state.h = self.state.h.min(h_acc);
            self.state.h_stable = cap;
            if self.options.stability_safety > 0.0 {
                self.state.h = self.state.h.min(self.state.h_stable);
            }
        }
        let mut inadmissible_tries = 0;
        loop {
            let mut h = self.state.h;
            if self.options.h_max > 0.0 {
                h = h.min(self.options.h_max);
            }
            let clamped = *t + h >= t_max;
            if clamped {
                h = t_max - *t;
            }
            if h < self.options.h_min && !clamped {
                return Err(Error::Solve(format!(
                    "the time step fell to {h:.3e} s at t = {:.6e} s (below h_min = {:.1e}): the \
                     problem is too stiff or the state is blowing up",
                    *t, self.options.h_min
                )));
            }
            let err = if stiff {
                self.trial_w(rhs, *t, y, h)?
            } else {
                self.trial(rhs, *t, y, h)?
            };
            // The error exponent: 1/(q + 1) for the embedded order q (4 or 2).
            let expo = if stiff { 1.0 / 3.0 } else { 0.2 };
            if !err.is_finite() {
                // treat as a failed step: shrink hard
                self.record(*t, h, err, StepOutcome::RejectedError, stiff);
                self.state.h = 0.1 * h;
                self.state.rejected += 1;
                self.state.last_rejected = true;
                continue;
            }
            if err <= 1.0 {
                let t_new = if clamped { t_max } else { *t + h };
                if inadmissible_tries < MAX_INADMISSIBLE_TRIES
                    && !rhs.admissible(t_new, &self.y_new, y)?
                {
                    // The state is inadmissible (a node too deep in the body): half the step.
                    // After MAX_INADMISSIBLE_TRIES halvings the step is taken as it is, and the
                    // caller judges the state it ends in.
                    inadmissible_tries += 1;
                    self.record(*t, h, err, StepOutcome::RejectedContact, stiff);
                    self.state.h = 0.5 * h;
                    self.state.rejected += 1;
                    self.state.rejected_inadmissible += 1;
                    self.state.last_rejected = true;
                    continue;
                }
                self.record(*t, h, err, StepOutcome::Accepted, stiff);
                let rho = if stiff {
                    self.finish_stiff(rhs, t_new)?;
                    0.0
                } else {
                    self.spectral_radius()
                };
                self.keep_dense(*t, y, h, stiff);
                y.copy_from_slice(&self.y_new);
                *t = t_new;
                self.keep_fsal();
                self.state.accepted += 1;
                if stiff {
                    self.state.stiff_accepted += 1;
                }
                self.state.last_stiff = stiff;
                // Proportional–integral control (Gustafsson; Hairer's DOPRI5); the W-method
                // steps use the plain controller (β = 0).
                let e = err.max(1e-4);
                let prev = if self.state.err_prev > 0.0 {
                    self.state.err_prev
                } else {
                    e
                };
                let mut fac = if stiff {
                    0.9 * e.powf(-expo)
                } else {
                    0.9 * e.powf(-ALPHA) * prev.powf(BETA)
                }
                .clamp(0.2, 5.0);
                if self.state.last_rejected {
                    fac = fac.min(1.0);
                }
                self.state.err_prev = e;
                // A step shortened only to land on t_max does not shrink the next one.
                let mut h_next = h * fac;
                if clamped {
                    h_next = h_next.max(self.state.h);
                }
                self.state.h_accurate = h_next;
                let safety = self.options.stability_safety;
                self.state.h_stable = if safety > 0.0 && rho > 0.0 {
                    safety * STABILITY_BOUNDARY / rho
                } else {
                    f64::INFINITY
                };
                // The stability cap: never below a fifth of the step just taken, so that a
                // poor estimate cannot collapse the step.
                if h_next > self.state.h_stable {
                    h_next = self.state.h_stable.max(0.2 * h);
                }
                if stiff {
                    self.state.h_stiff = h_next;
                }
                self.state.h = h_next;
                self.state.last_rejected = false;
                return Ok(());
            }
            self.record(*t, h, err, StepOutcome::RejectedError, stiff);
            let fac = (0.9 * err.powf(-expo)).clamp(0.2, 1.0);
            self.state.h = h * fac;
            self.state.h_accurate = self.state.h;
            self.state.rejected += 1;
            self.state.last_rejected = true;
        }
    }

    /// Hairer's initial step guess from the size of y and f(t, y).
    fn initial_step(&self, y: &[f64]) -> f64 {
        let (rtol, atol) = (self.options.rtol, self.options.atol);
        let (mut d0, mut d1) = (0.0, 0.0);
        for (yi, fi) in y.iter().zip(&self.k[0]) {
            let sc = atol + rtol * yi.abs();
            d0 += (yi / sc).powi(2);
            d1 += (fi / sc).powi(2);
        }
        let n = y.len().max(1) as f64;
        let (d0, d1) = ((d0 / n).sqrt(), (d1 / n).sqrt());
        let h = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        if self.options.h_max > 0.0 {
            h.min(self.options.h_max)
        } else {
            h
        }
    }

    /// The weighted RMS norm of the local error estimate in `tmp` for the step from `y` to
    /// `y_new`, weights atol + rtol·max(|y|, |y_new|) (the one norm of both methods); its
    /// largest term is kept for the trace.
    pub(super) fn error_norm(&mut self, y: &[f64]) -> f64 {
        let n = y.len();
        let (rtol, atol) = (self.options.rtol, self.options.atol);
        let mut sum = 0.0;
        let mut worst = (0, 0.0);
        for i in 0..n {
            let sc = atol + rtol * y[i].abs().max(self.y_new[i].abs());
            let r = self.tmp[i] / sc;
            sum += r * r;
            if r * r > worst.1 {
                worst = (i, r * r);
            }
        }
        self.worst = (worst.0, worst.1, sum);
        (sum / n.max(1) as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ode::{IntegratorState, StiffJacobian};

    /// y'' = −y as a first-order system: y = (cos t, −sin t).
    struct Oscillator;
    impl Rhs for Oscillator {
        fn eval(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            dy[0] = y[1];
            dy[1] = -y[0];
            Ok(())
        }
    }

    /// y' = y cos t: y = exp(sin t) (non-autonomous).
    struct ExpSin;
    impl Rhs for ExpSin {
        fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            dy[0] = y[0] * t.cos();
            Ok(())
        }
    }

    fn fixed_error(n: usize) -> f64 {
        let mut ig = Integrator::new(1, OdeOptions::default());
        let (mut t, mut y) = (0.0, vec![1.0]);
        let h = 2.0 / n as f64;
        for _ in 0..n {
            ig.step_fixed(&mut ExpSin, &mut t, &mut y, h).unwrap();
        }
        (y[0] - 2f64.sin().exp()).abs()
    }

    /// y₀′ = −λ(y₀ − cos t) − sin t (stiff, y₀ = cos t) beside y₁′ = −y₁/10 (smooth).
    struct StiffAndSmooth;
    impl Rhs for StiffAndSmooth {
        fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            dy[0] = -2000.0 * (y[0] - t.cos()) - t.sin();
            dy[1] = -0.1 * y[1];
            Ok(())
        }
    }

    #[test]
    fn the_trace_records_every_trial_and_what_limited_it() {
        let mut ig = Integrator::new(
            2,
            OdeOptions {
                rtol: 1e-6,
                atol: 1e-8,
                stability_safety: 0.0,
                ..OdeOptions::default()
            },
        );
        ig.trace = Some(Vec::new());
        let (mut t, mut y) = (0.0, vec![1.0, 1.0]);
        while t < 1.0 {
            ig.step(&mut StiffAndSmooth, &mut t, &mut y, 1.0).unwrap();
        }
        let trace = ig.trace.take().unwrap();
        let accepted: Vec<&StepRecord> = trace
            .iter()
            .filter(|r| r.outcome == StepOutcome::Accepted)
            .collect();
        let rejected = trace.len() - accepted.len();
        assert_eq!(accepted.len() as u64, ig.state.accepted);
        assert_eq!(rejected as u64, ig.state.rejected);
        // Without the stability cap the controller runs into the stiff component's stability
        // limit (h·2000 ≈ 3.3) and is thrown back: rejections, each limited by y₀.
        assert!(rejected > 0, "no rejection in {} trials", trace.len());
        for r in trace.iter().filter(|r| r.outcome != StepOutcome::Accepted) {
            assert_eq!(r.dominant, 0, "{r:?}");
            assert!(r.err > 1.0 && r.dominant_share > 0.7, "{r:?}");
        }
        // The accepted steps tile [0, 1] in order, every one within the error test.
        let mut at = 0.0;
        for r in &accepted {
            assert_eq!(r.t, at);
            assert!(r.err <= 1.0 && !r.stiff && (0.0..=1.0).contains(&r.dominant_share));
            at += r.h;
        }
        assert!((at - 1.0).abs() < 1e-12, "{at}");
        // The stiffness estimate of the late steps sees λ = 2000.
        let rho = accepted.last().unwrap().rho;
        assert!((rho - 2000.0).abs() < 200.0, "ρ = {rho}");
    }

    #[test]
    fn fifth_order_convergence() {
        let errs: Vec<f64> = [10, 20, 40, 80].iter().map(|&n| fixed_error(n)).collect();
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(
                (order - 5.0).abs() < 0.4,
                "observed order {order} from {errs:?}"
            );
        }
    }

    #[test]
    fn adaptive_meets_tolerance_and_lands_on_t_max() {
        for rtol in [1e-4, 1e-7, 1e-10] {
            let mut ig = Integrator::new(
                2,
                OdeOptions {
                    rtol,
                    atol: rtol,
                    h_min: 1e-14,
                    ..OdeOptions::default()
                },
            );
            let (mut t, mut y) = (0.0, vec![1.0, 0.0]);
            let t_end = 10.0;
            while t < t_end {
                ig.step(&mut Oscillator, &mut t, &mut y, t_end).unwrap();
            }
            assert_eq!(t, t_end);
            let err = ((y[0] - t_end.cos()).powi(2) + (y[1] + t_end.sin()).powi(2)).sqrt();
            assert!(err < 100.0 * rtol, "rtol {rtol}: error {err}");
            assert!(ig.state.evaluations < 7 * ig.state.accepted + 7 * ig.state.rejected + 2);
        }
    }

    /// The continuous extension: exact at both ends of a step, and of order at least 4 inside
    /// (local error O(h⁵) or better: halving h divides it by 32 or more), on y' = y cos t.
    #[test]
    fn dense_output_is_fourth_order() {
        let err = |h: f64| {
            let mut ig = Integrator::new(1, OdeOptions::default());
            let (mut t, mut y) = (0.3, vec![0.3f64.sin().exp()]);
            let y0 = y[0];
            ig.step_fixed(&mut ExpSin, &mut t, &mut y, h).unwrap();
            let mut out = [0.0];
            assert!(ig.interpolate(0.3, &mut out));
            assert!((out[0] - y0).abs() <= 1e-15);
            assert!(ig.interpolate(0.3 + h, &mut out));
            assert!((out[0] - y[0]).abs() <= 1e-15);
            assert!(!ig.interpolate(0.3 + 1.01 * h, &mut out));
            let tm = 0.3 + 0.37 * h;
            assert!(ig.interpolate(tm, &mut out));
            (out[0] - tm.sin().exp()).abs()
        };
        let errs: Vec<f64> = [0.4, 0.2, 0.1].iter().map(|&h| err(h)).collect();
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(order >= 4.6, "local order {order} from {errs:?}");
        }
        assert!(errs[0] < 1e-5, "{errs:?}");
    }

    #[test]
    fn restart_state_round_trips() {
        // Stopping, saving the state and continuing gives bit-identical results.
        let opts = OdeOptions {
            rtol: 1e-8,
            atol: 1e-8,
            h_min: 1e-14,
            ..OdeOptions::default()
        };
        let run = |split: bool| {
            let mut ig = Integrator::new(2, opts);
            let (mut t, mut y) = (0.0, vec![1.0, 0.0]);
            for k in 0..40 {
                if split && k == 17 {
                    let saved = ig.state.clone();
                    ig = Integrator::new(2, opts);
                    ig.state = saved;
                }
                ig.step(&mut Oscillator, &mut t, &mut y, 100.0).unwrap();
            }
            (t, y)
        };
        assert_eq!(run(false), run(true));
    }
    /// Prothero–Robinson as an autonomous system (the clock is component 1):
    /// y₀' = −λ(y₀ − cos y₁) − sin y₁, y₁' = 1, solution y₀ = cos t. The stiff Jacobian offered
    /// is λ(1 + e) on component 0, i.e. wrong by the factor 1 + e.
    struct ProtheroRobinson {
        lambda: f64,
        e: f64,
    }
    impl Rhs for ProtheroRobinson {
        fn stiff_estimate(&mut self, _t: f64, _y: &[f64], _h: f64) -> Result<(f64, usize)> {
            Ok((self.lambda * (1.0 + self.e), 0))
        }
        fn eval(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            dy[0] = -self.lambda * (y[0] - y[1].cos()) - y[1].sin();
            dy[1] = 1.0;
            Ok(())
        }
        fn stiff_jacobian(
            &mut self,
            _t: f64,
            _y: &[f64],
            _f: &[f64],
            _h: f64,
            jac: &mut StiffJacobian,
        ) -> Result<u64> {
            jac.clear();
            jac.diagonal.push((0, -self.lambda * (1.0 + self.e)));
            Ok(0)
        }
    }

    fn prothero_robinson(method: OdeMethod, e: f64) -> (f64, IntegratorState) {
        let mut ig = Integrator::new(
            2,
            OdeOptions {
                method,
                rtol: 1e-6,
                atol: 1e-6,
                ..OdeOptions::default()
            },
        );
        let mut rhs = ProtheroRobinson { lambda: 1e4, e };
        let (mut t, mut y) = (0.0, vec![1.0, 0.0]);
        let mut worst: f64 = 0.0;
        while t < 10.0 {
            ig.step(&mut rhs, &mut t, &mut y, 10.0).unwrap();
            worst = worst.max((y[0] - y[1].cos()).abs());
        }
        assert_eq!(t, 10.0);
        (worst, ig.state)
    }

    /// On a stiff problem (λ = 10⁴) dopri5 alone is held to h ≈ 3/λ; the auto mode takes
    /// W-method steps set by accuracy and stays within the tolerance with a Jacobian exact or
    /// 0.1 % off (the gain falls fast with the Jacobian's error: 10⁻³ off costs ten times the
    /// steps of the exact one). With one 20 % off it gains nothing, but it is as accurate.
    #[test]
    fn stiff_mode_takes_accurate_long_steps() {
        let (err_explicit, explicit) = prothero_robinson(OdeMethod::Dopri5, 0.0);
        assert!(explicit.accepted > 10_000, "{explicit:?}");
        assert!(err_explicit < 1e-5, "{err_explicit}");
        for (e, gain) in [(-1e-3, 5), (0.0, 100), (1e-3, 5)] {
            let (err, st) = prothero_robinson(OdeMethod::Auto, e);
            assert!(err < 1e-5, "e = {e}: error {err}, {st:?}");
            assert!(
                st.accepted < explicit.accepted / gain,
                "e = {e}: {} steps against {}",
                st.accepted,
                explicit.accepted
            );
            assert!(st.stiff_accepted > st.accepted / 2, "e = {e}: {st:?}");
            assert!(st.rejected <= st.accepted / 5 + 2, "e = {e}: {st:?}");
        }
        for e in [-0.2, 1.0] {
            let (err, st) = prothero_robinson(OdeMethod::Auto, e);
            assert!(err < 1e-5, "e = {e}: error {err}, {st:?}");
        }
    }

    /// y₀' = y₀ cos y₁, y₁' = 1 (y₀ = exp(sin t)), with an arbitrary W (a decaying diagonal
    /// entry and a radial block on no real stiffness): the W-method step is of order 3.
    struct ExpSinClock;
    impl Rhs for ExpSinClock {
        fn eval(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            dy[0] = y[0] * y[1].cos();
            dy[1] = 1.0;
            dy[2] = -y[2] + y[0];
            dy[3] = 0.0;
            dy[4] = 0.0;
            Ok(())
        }
        fn stiff_jacobian(
            &mut self,
            _t: f64,
            _y: &[f64],
            _f: &[f64],
            _h: f64,
            jac: &mut StiffJacobian,
        ) -> Result<u64> {
            jac.clear();
            jac.diagonal.push((0, -2.0));
            jac.low_rank
                .push((vec![0.0, 0.0, -1.8, 0.0, -2.4], vec![(2, 0.6), (4, 0.8)]));
            Ok(0)
        }
    }

    #[test]
    fn stiff_step_is_third_order_whatever_w() {
        let err = |n: usize| {
            let mut ig = Integrator::new(5, OdeOptions::default());
            let (mut t, mut y) = (0.0, vec![1.0, 0.0, 0.5, 0.0, 0.0]);
            let h = 2.0 / n as f64;
            for _ in 0..n {
                ig.step_fixed_stiff(&mut ExpSinClock, &mut t, &mut y, h)
                    .unwrap();
            }
            (y[0] - 2f64.sin().exp()).abs()
        };
        let errs: Vec<f64> = [20, 40, 80, 160].iter().map(|&n| err(n)).collect();
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!((order - 3.0).abs() < 0.3, "order {order} from {errs:?}");
        }
    }

    /// The Hermite extension of a W-method step: exact at both ends, local error O(h⁴).
    #[test]
    fn stiff_dense_output_is_third_order() {
        let err = |h: f64| {
            let mut ig = Integrator::new(5, OdeOptions::default());
            let mut t = 0.3;
            let mut y = vec![0.3f64.sin().exp(), 0.3, 0.5, 0.0, 0.0];
            let y0 = y[0];
            ig.step_fixed_stiff(&mut ExpSinClock, &mut t, &mut y, h)
                .unwrap();
            let mut out = [0.0; 5];
            assert!(ig.interpolate(0.3, &mut out));
            assert!((out[0] - y0).abs() <= 1e-15);
            assert!(ig.interpolate(0.3 + h, &mut out));
            assert!((out[0] - y[0]).abs() <= 1e-15);
            let tm = 0.3 + 0.37 * h;
            assert!(ig.interpolate(tm, &mut out));
            (out[0] - tm.sin().exp()).abs()
        };
        let errs: Vec<f64> = [0.2, 0.1, 0.05].iter().map(|&h| err(h)).collect();
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(order >= 3.6, "local order {order} from {errs:?}");
        }
    }

    /// Saving and restoring the state in the middle of a run that switches between the two
    /// kinds of step gives bit-identical results.
    #[test]
    fn stiff_mode_restart_round_trips() {
        let opts = OdeOptions {
            method: OdeMethod::Auto,
            rtol: 1e-6,
            atol: 1e-6,
            ..OdeOptions::default()
        };
        let run = |split: bool| {
            let mut ig = Integrator::new(2, opts);
            let mut rhs = ProtheroRobinson {
                lambda: 1e4,
                e: 0.1,
            };
            let (mut t, mut y) = (0.0, vec![1.0, 0.0]);
            for k in 0..60 {
                if split && k == 23 {
                    let saved = ig.state.clone();
                    ig = Integrator::new(2, opts);
                    ig.state = saved;
                }
                ig.step(&mut rhs, &mut t, &mut y, 100.0).unwrap();
            }
            assert!(ig.state.stiff_accepted > 0);
            (t, y)
        };
        assert_eq!(run(false), run(true));
    }
}

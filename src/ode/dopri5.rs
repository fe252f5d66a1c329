//! Dormand & Prince, J. Comput. Appl. Math. 6 (1980) 19: the explicit Runge–Kutta pair of
//! orders 5 and 4 with seven stages, the last of which is the first of the next step (FSAL).
//! Step-size control as in Hairer, Nørsett & Wanner, Solving ODEs I, §II.4 and their DOPRI5
//! code: error measured in the RMS norm with weights atol + rtol·max(|y|, |y_new|); after an
//! accepted step the proportional–integral controller of Gustafsson (h_new = h·0.9·err^(−α)·
//! err_prev^β, α = 0.2 − 0.75β, β = 0.04, the factor kept in [0.2, 5]); after a rejection
//! h·max(0.2, 0.9·err^(−1/5)) and no growth on the next step.
//!
//! **Stability cap** (measured, see docs/model.md): where the body pushes network nodes, the
//! repulsion makes the problem locally stiff (an eigenvalue ≈ −m_eff·f_R/δ, about −10⁴ s⁻¹ in
//! the paper's E = 25 lattice) and the step is limited by the method's stability, not its
//! accuracy. Each step estimates the spectral radius along the step as
//! ρ = |k₇ − k₆| / |y₇ − y₆| (the last two stages, as Hairer's stiffness detection does) and the
//! next step is not proposed beyond `stability_safety` · 3.3/ρ (3.3: where dopri5's stability
//! region crosses the negative real axis), which replaces a cycle of too-long steps and
//! rejections by steps that are accepted.

use serde::{Deserialize, Serialize};

use super::rosw::{self, StiffJacobian};
use super::Rhs;
use crate::error::{Error, Result};

const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// b − b̂ (fifth minus fourth order weights).
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// Dense output (Hairer, Nørsett & Wanner, Solving ODEs I, §II.6; the continuous extension of
/// order 4 of dopri5): with θ = (t − t₀)/h,
/// y(t) ≈ r₁ + θ (r₂ + (1 − θ)(r₃ + θ (r₄ + (1 − θ) r₅))).
const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// The PI controller's exponents (Hairer's DOPRI5: β = 0.04, α = 0.2 − 0.75β).
const BETA: f64 = 0.04;
const ALPHA: f64 = 0.2 - 0.75 * BETA;
/// Where dopri5's stability region meets the negative real axis (h·λ ≈ −3.3).
pub const STABILITY_BOUNDARY: f64 = 3.3;
/// Consecutive halvings of a step for an inadmissible end state before it is taken anyway.
pub const MAX_INADMISSIBLE_TRIES: u32 = 8;
/// `auto` takes a W-method step where the stiff Jacobian's spectral radius times the step
/// that accuracy asks for exceeds this (about where dopri5's stability cap would cut it).
const STIFF_SWITCH: f64 = 3.0;

/// The continuous extension over the last accepted step [t₀, t₀ + h].
struct Dense {
    t0: f64,
    h: f64,
    r: [Vec<f64>; 5],
}

/// Which steps the integrator takes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OdeMethod {
    /// Dormand–Prince 5(4) steps, and a step of the linearly implicit W-method ROS34PW2
    /// wherever the right-hand side's stiff Jacobian says dopri5's stability would limit the
    /// step below what accuracy allows (`crate::ode::rosw`). Opt-in: measured in
    /// docs/model.md, it halves the right-hand sides of a rotation in contact but gains
    /// nothing over a whole contact run at rtol 10⁻⁶ (its order 3 limits the step there), and
    /// at full resolution it costs 24 % more right-hand sides than dopri5.
    Auto,
    /// Dormand–Prince 5(4) steps only (with the stability cap).
    #[default]
    Dopri5,
}

/// How a trial step ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepOutcome {
    Accepted,
    /// Its error norm exceeded 1 (or was not finite).
    RejectedError,
    /// The right-hand side's check of the end state refused it ([`Rhs::admissible`]).
    RejectedContact,
}

impl StepOutcome {
    pub fn name(self) -> &'static str {
        match self {
            StepOutcome::Accepted => "accepted",
            StepOutcome::RejectedError => "rejected_error",
            StepOutcome::RejectedContact => "rejected_contact",
        }
    }
}

/// One trial step, as the integrator's trace records it (`run.step_log`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord {
    /// Where the trial started, s.
    pub t: f64,
    pub h: f64,
    /// The error norm (RMS of the weighted local error estimate; ≤ 1 passes).
    pub err: f64,
    pub outcome: StepOutcome,
    /// A W-method step (else dopri5).
    pub stiff: bool,
    /// ρ = |k₇ − k₆|/|y₇ − y₆| of a dopri5 trial (0 for a W step).
    pub rho: f64,
    /// The state component with the largest weighted error, and its share of the norm
    /// (|r_i| / |r|: 1 when it carries all of it).
    pub dominant: usize,
    pub dominant_share: f64,
}

/// Tolerances and step limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdeOptions {
    pub method: OdeMethod,
    pub rtol: f64,
    pub atol: f64,
    /// Largest step, s (0: none).
    pub h_max: f64,
    /// Smallest step before the run is declared failed, s.
    pub h_min: f64,
    /// The next step is kept below this fraction of the stability limit 3.3/ρ (ρ the spectral
    /// radius estimated from the last two stages); 0 turns the cap off.
    pub stability_safety: f64,
}

impl Default for OdeOptions {
    fn default() -> Self {
        OdeOptions {
            method: OdeMethod::Dopri5,
            rtol: 1e-6,
            atol: 1e-8,
            h_max: 0.0,
            h_min: 1e-12,
            stability_safety: 0.9,
        }
    }
}

/// What must be saved to continue a run bit for bit.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Dopri5State {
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

pub struct Dopri5 {
    pub options: OdeOptions,
    pub state: Dopri5State,
    k: [Vec<f64>; 7],
    tmp: Vec<f64>,
    /// The state of the sixth stage (for the spectral-radius estimate).
    y_six: Vec<f64>,
    y_new: Vec<f64>,
    dense: Option<Dense>,
    /// The stiff Jacobian at the start of the current step.
    jac: StiffJacobian,
    /// The component with the largest weighted error in the last trial and its r_i², and
    /// Σ r_i² (for the trace).
    worst: (usize, f64, f64),
    /// When on, every trial step is recorded here (the caller drains it).
    pub trace: Option<Vec<StepRecord>>,
}

impl Dopri5 {
    pub fn new(dim: usize, options: OdeOptions) -> Self {
        Dopri5 {
            options,
            state: Dopri5State::default(),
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

    /// Keep the continuous extension of the step of size h from (t, y) just taken (y_new and
    /// the stages are those of the step).
    /// After a W-method step (`hermite`) the extension is the cubic Hermite interpolant of
    /// y, y_new, f(y) = k₁ and f(y_new) = k₇ (the same formula with r₅ = 0), of order 3 like
    /// the method.
    fn keep_dense(&mut self, t: f64, y: &[f64], h: f64, hermite: bool) {
        let n = y.len();
        let d = self.dense.get_or_insert_with(|| Dense {
            t0: 0.0,
            h: 0.0,
            r: std::array::from_fn(|_| vec![0.0; n]),
        });
        d.t0 = t;
        d.h = h;
        let [r1, r2, r3, r4, r5] = &mut d.r;
        for i in 0..n {
            let dy = self.y_new[i] - y[i];
            let b = h * self.k[0][i] - dy;
            r1[i] = y[i];
            r2[i] = dy;
            r3[i] = b;
            r4[i] = dy - h * self.k[6][i] - b;
            r5[i] = if hermite {
                0.0
            } else {
                let mut acc = 0.0;
                for j in 0..7 {
                    acc += D[j] * self.k[j][i];
                }
                h * acc
            };
        }
    }

    /// y(t) from the continuous extension of the last accepted step, for t in that step
    /// (within 1e-12 of its length); false, and `out` untouched, otherwise.
    pub fn interpolate(&self, t: f64, out: &mut [f64]) -> bool {
        let Some(d) = &self.dense else { return false };
        let th = (t - d.t0) / d.h;
        if !(-1e-12..=1.0 + 1e-12).contains(&th) || out.len() != d.r[0].len() {
            return false;
        }
        let th1 = 1.0 - th;
        let [r1, r2, r3, r4, r5] = &d.r;
        for i in 0..out.len() {
            out[i] = r1[i] + th * (r2[i] + th1 * (r3[i] + th * (r4[i] + th1 * r5[i])));
        }
        true
    }

    /// Forget f(t, y): the next step evaluates it afresh (after a discontinuity).
    pub fn restart(&mut self) {
        self.state.fsal = None;
    }

    fn ensure_fsal(&mut self, rhs: &mut dyn Rhs, t: f64, y: &[f64]) -> Result<()> {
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
    fn keep_fsal(&mut self) {
        match &mut self.state.fsal {
            Some(f) => f.copy_from_slice(&self.k[6]),
            None => self.state.fsal = Some(self.k[6].clone()),
        }
    }

    /// One trial step of size h from (t, y): the fifth-order result in `y_new` and the
    /// error norm.
    fn trial(&mut self, rhs: &mut dyn Rhs, t: f64, y: &[f64], h: f64) -> Result<f64> {
        let n = y.len();
        for s in 1..7 {
            for i in 0..n {
                let mut acc = 0.0;
                for j in 0..s {
                    acc += A[s][j] * self.k[j][i];
                }
                self.tmp[i] = y[i] + h * acc;
            }
            let (_, after) = self.k.split_at_mut(s);
            rhs.eval(t + C[s] * h, &self.tmp, &mut after[0])?;
            self.state.evaluations += 1;
            if s == 5 {
                self.y_six.copy_from_slice(&self.tmp);
            }
        }
        // Stage 7 was evaluated at y_new = tmp (row 7 of A is the fifth-order solution).
        self.y_new.copy_from_slice(&self.tmp);
        let (rtol, atol) = (self.options.rtol, self.options.atol);
        let mut sum = 0.0;
        let mut worst = (0, 0.0);
        for i in 0..n {
            let mut e = 0.0;
            for j in 0..7 {
                e += E[j] * self.k[j][i];
            }
            let sc = atol + rtol * y[i].abs().max(self.y_new[i].abs());
            let r = h * e / sc;
            sum += r * r;
            if r * r > worst.1 {
                worst = (i, r * r);
            }
        }
        self.worst = (worst.0, worst.1, sum);
        Ok((sum / n.max(1) as f64).sqrt())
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

    /// ρ ≈ |k₇ − k₆| / |y₇ − y₆|, the spectral radius of the Jacobian along the last trial step
    /// (y₆, y₇ the states of its last two stages); ∞ when they coincide.
    fn spectral_radius(&self) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..self.y_new.len() {
            num += (self.k[6][i] - self.k[5][i]).powi(2);
            den += (self.y_new[i] - self.y_six[i]).powi(2);
        }
        if den > 0.0 {
            (num / den).sqrt()
        } else {
            0.0
        }
    }

    /// One trial step of the W-method ROS34PW2 of size h from (t, y) with W = `self.jac`
    /// (k₁ = f(t, y) on entry): the order-3 result in `y_new`, the error norm of the embedded
    /// order-2 one. The stage increments K_i go to k₂…k₅, the stage state to `tmp`, f at it to
    /// k₇, Σ γ_ij K_j to k₆. f(y_new) is not evaluated here (see [`Dopri5::finish_stiff`]).
    fn trial_w(&mut self, rhs: &mut dyn Rhs, t: f64, y: &[f64], h: f64) -> Result<f64> {
        let n = y.len();
        let s = h * rosw::GAMMA;
        for st in 0..4 {
            if st > 0 {
                for i in 0..n {
                    let (mut a, mut g) = (0.0, 0.0);
                    for j in 0..st {
                        a += rosw::ALPHA[st][j] * self.k[1 + j][i];
                        g += rosw::GAMMAS[st][j] * self.k[1 + j][i];
                    }
                    self.tmp[i] = y[i] + a;
                    self.k[5][i] = g;
                }
                let (before, after) = self.k.split_at_mut(6);
                rhs.eval(t + rosw::abscissa(st) * h, &self.tmp, &mut after[0])?;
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
        let (rtol, atol) = (self.options.rtol, self.options.atol);
        let mut sum = 0.0;
        let mut worst = (0, 0.0);
        for i in 0..n {
            let (mut acc, mut e) = (0.0, 0.0);
            for j in 0..4 {
                acc += rosw::B[j] * self.k[1 + j][i];
                e += (rosw::B[j] - rosw::B_HAT[j]) * self.k[1 + j][i];
            }
            self.y_new[i] = y[i] + acc;
            let sc = atol + rtol * y[i].abs().max(self.y_new[i].abs());
            let r = e / sc;
            sum += r * r;
            if r * r > worst.1 {
                worst = (i, r * r);
            }
        }
        self.worst = (worst.0, worst.1, sum);
        Ok((sum / n.max(1) as f64).sqrt())
    }

    /// After an accepted W-method step: f(t_new, y_new) into k₇ (the next step's k₁ and the
    /// end slope of the Hermite extension).
    fn finish_stiff(&mut self, rhs: &mut dyn Rhs, t_new: f64) -> Result<()> {
        rhs.eval(t_new, &self.y_new, &mut self.k[6])?;
        self.state.evaluations += 1;
        Ok(())
    }

    /// A W-method step of fixed size h with the stiff Jacobian at (t, y): for order tests.
    pub fn step_fixed_stiff(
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

    /// A step of fixed size h (no error control): for order tests.
    pub fn step_fixed(
        &mut self,
        rhs: &mut dyn Rhs,
        t: &mut f64,
        y: &mut [f64],
        h: f64,
    ) -> Result<f64> {
        self.ensure_fsal(rhs, *t, y)?;
        let err = self.trial(rhs, *t, y, h)?;
        self.keep_dense(*t, y, h, false);
        y.copy_from_slice(&self.y_new);
        *t += h;
        self.keep_fsal();
        self.state.accepted += 1;
        Ok(err)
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
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let mut ig = Dopri5::new(1, OdeOptions::default());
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
        let mut ig = Dopri5::new(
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
            let mut ig = Dopri5::new(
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
            let mut ig = Dopri5::new(1, OdeOptions::default());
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
            let mut ig = Dopri5::new(2, opts);
            let (mut t, mut y) = (0.0, vec![1.0, 0.0]);
            for k in 0..40 {
                if split && k == 17 {
                    let saved = ig.state.clone();
                    ig = Dopri5::new(2, opts);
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

    fn prothero_robinson(method: OdeMethod, e: f64) -> (f64, Dopri5State) {
        let mut ig = Dopri5::new(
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
            let mut ig = Dopri5::new(5, OdeOptions::default());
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
            let mut ig = Dopri5::new(5, OdeOptions::default());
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
            let mut ig = Dopri5::new(2, opts);
            let mut rhs = ProtheroRobinson {
                lambda: 1e4,
                e: 0.1,
            };
            let (mut t, mut y) = (0.0, vec![1.0, 0.0]);
            for k in 0..60 {
                if split && k == 23 {
                    let saved = ig.state.clone();
                    ig = Dopri5::new(2, opts);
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

//! Adaptive time integration (SPEC §9), one operation per file:
//!
//! - options.rs: `run.ode` ([`OdeOptions`], [`OdeMethod`]) and its validation;
//! - trace.rs: what the trace records of each trial step ([`StepRecord`], [`StepOutcome`]);
//! - dopri5.rs: the Dormand–Prince 5(4) pair (tableau, trial step, continuous extension, ρ);
//! - rosw.rs: the linearly implicit W-method ROS34PW2 (tableau, its trial step, the sparse
//!   stiff Jacobian [`StiffJacobian`]);
//! - controller.rs: the [`Integrator`] (choose the method, try, accept or reject; one
//!   weighted error norm; PI control and the stability cap; the checkpointed state).
//!
//! **Choice:** the paper uses MATLAB's ode113 (variable-order Adams–Bashforth–Moulton). swimnet
//! uses the explicit Dormand–Prince 5(4) pair with an embedded error estimate and FSAL instead:
//! it is self-starting, so the restarts after dissolution events cost nothing special and
//! need no history; its error control is the same mixed relative/absolute test. The problem is
//! not stiff while the swimmer swims free; a node pressed on the body makes it locally stiff
//! (an eigenvalue ≈ −10⁴ s⁻¹ with the paper's mesh), which the stability cap handles at
//! 13–26 steps per motor rotation against 5.7 free, and with `body_flow = "sphere"` at 7.5
//! (docs/results.md, "Steps"). The W-method (`method = "auto"`) halves the right-hand sides of
//! a rotation in contact but gains nothing over a whole contact run at rtol 10⁻⁶ and costs
//! 24 % more at full resolution: opt-in (docs/model.md). The cost (right-hand sides per
//! flagellar rotation) is reported by `swimnet bench`. The integrator sits behind the small
//! [`Rhs`] trait.

mod controller;
pub mod dopri5;
mod options;
pub mod rosw;
mod trace;

pub use controller::{Integrator, IntegratorState, MAX_INADMISSIBLE_TRIES, STABILITY_BOUNDARY};
pub use options::{OdeMethod, OdeOptions};
pub use rosw::StiffJacobian;
pub use trace::{StepOutcome, StepRecord};

/// A right-hand side dy/dt = f(t, y).
pub trait Rhs {
    fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> crate::Result<()>;

    /// A check of a trial step's end state `y_new` at `t_new` (the step started at `y_old`)
    /// beyond the error test: `false` rejects the step, which is retried with half its size.
    /// The default admits every state.
    fn admissible(&mut self, _t_new: f64, _y_new: &[f64], _y_old: &[f64]) -> crate::Result<bool> {
        Ok(true)
    }

    /// A cheap estimate, at (t, y) for a step h, of the spectral radius of the stiff Jacobian
    /// that [`Rhs::stiff_jacobian`] would give and of how many right-hand sides it would cost
    /// (its columns): the integrator decides from it whether a linearly implicit step pays.
    /// The default: no stiffness.
    fn stiff_estimate(&mut self, _t: f64, _y: &[f64], _h: f64) -> crate::Result<(f64, usize)> {
        Ok((0.0, 0))
    }

    /// A sparse approximation of the stiff part of ∂f/∂y at (t, y) for the integrator's
    /// linearly implicit mode ([`rosw`]): any W keeps the method's order, a good one lets it
    /// take steps far beyond dopri5's stability limit. The default (and an empty `jac`) says
    /// there is no stiffness to treat.
    ///
    /// `f` is f(t, y) and `h` the step about to be tried (a hint for what is stiff at it).
    /// Returns how many right-hand sides it evaluated (finite-difference columns).
    fn stiff_jacobian(
        &mut self,
        _t: f64,
        _y: &[f64],
        _f: &[f64],
        _h: f64,
        jac: &mut StiffJacobian,
    ) -> crate::Result<u64> {
        jac.clear();
        Ok(0)
    }
}

//! What the integrator's trace records of each trial step (`run.step_log` writes it to
//! steps.csv).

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

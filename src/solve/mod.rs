//! The linear system at one instant (SPEC §7): swimmer tractions f_S, anchor forces f_A and
//! the rigid motion (U, Ω_B, Ω_F), given the configuration and the known node forces
//! g + f_R; then the velocity of every network node.
//!
//! Set-up (setup.rs): the inverted swimmer block, the factored anchor block, the reduced basis.
//! Fast path (fast.rs): the swimmer block with its constraint rows is inverted once in the swimmer frame
//! ([`SwimmerOperator`], the inverse stored blocked with low-rank far blocks); the anchor–anchor
//! block (anchors never move) is LU-factored once in the lab frame. The weak swimmer–anchor
//! coupling is resolved by block Gauss–Seidel: f_A predicted from the previous instant's
//! tractions, one full swimmer solve, then anchor updates and corrections of the tractions for
//! the change of f_A — from the reduced basis of the anchors' fields ([`AnchorBasis`]) when it
//! holds the change to a measured discard, else with the whole inverse — until the relative
//! error of f_A (the change, or the error estimated from the observed convergence) falls below
//! `tolerance`. All N×M sums run in the swimmer frame through the [`Evaluator`].
//!
//! Brute force ([`CoupledSystem::solve_dense`], dense.rs): assemble the whole
//! (3N_S + 3N_A + 7)² system in the lab frame from scratch and solve it with LU. Kept for
//! tests and for `swimnet bench`.

use glam::{DMat3, DVec3};

pub mod anchors;
pub mod basis;
pub mod body_flow;
mod dense;
mod fast;
mod setup;

pub use anchors::{AnchorSolveStats, AnchorSolver, AnchorSolverChoice};
pub use basis::{AnchorBasis, AnchorReach};
pub use body_flow::{BodyFlow, NodeImages, SphereImages};
pub use setup::CoupledSystem;

/// Tuning of the coupling iteration.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CoupledParams {
    /// Stop when the relative error of f_A is below `tolerance`: when |Δf_A| ≤ tolerance·|f_A|,
    /// or when the error left after a sweep, estimated from the observed linear convergence
    /// (ρ/(1−ρ)·|Δf_A|, ρ the ratio of the last two changes, ρ < ½), is; or when the change
    /// has stopped falling (round-off) below 1000·tolerance.
    pub tolerance: f64,
    pub max_iterations: usize,
    /// Rank cut of the reduced basis of the anchors' fields, relative to its largest pivot
    /// (0: no basis, every correction applies the whole inverse).
    pub basis_tolerance: f64,
    /// How the anchor block is solved: "auto" (dense LU while its factors take at most
    /// 1.5 GB, else iterative), "dense" or "iterative" (conjugate gradients, memory O(N_A)).
    pub anchor_solver: AnchorSolverChoice,
    /// The iterative anchor solve stops at this residual relative to its right-hand side;
    /// unset, it follows the point sums' accuracy ([`CoupledParams::anchor_tolerance_for`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub anchor_tolerance: Option<f64>,
    /// Most iterations of one iterative anchor solve.
    pub anchor_max_iterations: usize,
    /// Where the Gauss–Seidel sweeps run: "auto" (on the device where the backend is a
    /// hardware GPU in f64 and the anchor block is dense, else on the host), "host" or
    /// "device" (an f64 GPU and the dense anchor solve required).
    pub sweeps: DeviceChoice,
}

/// The iterative anchor solve's relative residual where the point sums are exact to
/// round-off (and `run.coupling.anchor_tolerance` is not set).
pub const EXACT_SUMS_ANCHOR_TOLERANCE: f64 = 1e-12;

/// Where the point sums are approximate (the FMM, relative error `run.fmm_tolerance`), the
/// anchor solve stops at this fraction of their error: 100 times below what every product it
/// iterates with, and the velocities b it balances, are accurate to, so the solve adds
/// nothing to the sums' error (measured on lattice_1e5: 4.1 iterations per solve at 10⁻⁶
/// against 17.1 at 10⁻¹², docs/results.md "The fast multipole method").
pub const ANCHOR_TOLERANCE_PER_SUMS_ERROR: f64 = 1e-2;

impl CoupledParams {
    /// The iterative anchor solve's relative residual with point sums of relative error
    /// `sums_tolerance` (None: exact): `anchor_tolerance` where it is set, else
    /// [`EXACT_SUMS_ANCHOR_TOLERANCE`] or [`ANCHOR_TOLERANCE_PER_SUMS_ERROR`] times the sums'.
    pub fn anchor_tolerance_for(&self, sums_tolerance: Option<f64>) -> f64 {
        self.anchor_tolerance.unwrap_or_else(|| {
            sums_tolerance.map_or(EXACT_SUMS_ANCHOR_TOLERANCE, |t| {
                (ANCHOR_TOLERANCE_PER_SUMS_ERROR * t).max(EXACT_SUMS_ANCHOR_TOLERANCE)
            })
        })
    }
}

/// Where a part of the right-hand side runs: `run.coupling.sweeps` and
/// `run.network_forces`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceChoice {
    #[default]
    Auto,
    Host,
    Device,
}

impl DeviceChoice {
    /// Whether the part is to run on the device, `hardware_f64` telling that the
    /// evaluator is a hardware GPU in f64.
    pub fn wants_device(self, hardware_f64: bool) -> bool {
        match self {
            DeviceChoice::Auto => hardware_f64,
            DeviceChoice::Host => false,
            DeviceChoice::Device => true,
        }
    }
}

impl Default for CoupledParams {
    fn default() -> Self {
        CoupledParams {
            tolerance: 1e-10,
            max_iterations: 60,
            basis_tolerance: 1e-8,
            anchor_solver: AnchorSolverChoice::Auto,
            anchor_tolerance: None,
            anchor_max_iterations: 1000,
            sweeps: DeviceChoice::Auto,
        }
    }
}

/// Which node velocities the anchoring forces f_A enter (SPEC §2; docs/model.md gives the
/// equations of each).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AnchorFlow {
    /// f_A is a force on the fluid like any other: the swimmer, the anchors and every free
    /// node feel its flow (the consistent reading, the default).
    #[default]
    All,
    /// The paper's equation (13) as printed: the free nodes move with the flow of the
    /// tractions and of g + f_R only; the swimmer's and the anchors' equations (10), (11) keep
    /// f_A, so the anchors are still at rest and f_S, f_A, U, Ω are those of `all`.
    AnchorsAndSwimmer,
}

impl AnchorFlow {
    /// Whether free nodes feel the anchors' flow.
    pub(crate) fn reaches_free_nodes(self) -> bool {
        self == AnchorFlow::All
    }
}

/// The configuration at one instant, in the lab frame.
pub struct InstantState<'a> {
    /// X.
    pub centre: DVec3,
    /// R_F: swimmer (flagellum) frame → lab.
    pub rotation: DMat3,
    /// All network node positions.
    pub positions: &'a [DVec3],
    /// The known node forces g + f_R (anchors: their g; f_A is solved for).
    pub forces: NodeForces<'a>,
}

/// The known node forces of an instant.
pub enum NodeForces<'a> {
    /// g + f_R at every node (lab frame), made on the host, and Σ f_R (which enters the
    /// swimmer's force balance).
    Host {
        force: &'a [DVec3],
        repulsion_total: DVec3,
    },
    /// Made where the evaluator sums, from the network ([`DeviceCoupling::network_velocities`]);
    /// on the host, in the swimmer frame, where it declines.
    ///
    /// [`DeviceCoupling::network_velocities`]: crate::backend::DeviceCoupling::network_velocities
    Network(crate::backend::NetworkForces<'a>),
}

impl InstantState<'_> {
    /// g + f_R at every node in the lab frame and Σ f_R, made on the host where the
    /// evaluator was to make them.
    pub(crate) fn host_forces(&self) -> (std::borrow::Cow<'_, [DVec3]>, DVec3) {
        match &self.forces {
            NodeForces::Host {
                force,
                repulsion_total,
            } => (std::borrow::Cow::Borrowed(*force), *repulsion_total),
            NodeForces::Network(net) => {
                // About the body's centre (the repulsion's centre there), lab axes.
                let shifted: Vec<DVec3> = self.positions.iter().map(|&y| y - self.centre).collect();
                let (mut links, mut rep, mut out) = (Vec::new(), Vec::new(), Vec::new());
                let total = net.on_host(&shifted, &mut links, &mut rep, &mut out);
                (std::borrow::Cow::Owned(out), total)
            }
        }
    }
}

/// The solution, in the lab frame.
#[derive(Clone, Debug, Default)]
pub struct CoupledSolution {
    pub velocity: DVec3,
    pub body_rate: DVec3,
    pub motor_rate: f64,
    /// Velocity of every network node (exactly zero at anchors).
    pub node_velocity: Vec<DVec3>,
    /// f_A, one per anchor (order of [`CoupledSystem::anchors`]).
    pub anchor_force: Vec<DVec3>,
    /// Nodal tractions in the swimmer frame.
    pub traction: Vec<DVec3>,
    /// Coupling iterations used (fast path; 0 for the dense path).
    pub iterations: usize,
    /// Why the coupling stopped (fast path; None for the dense path).
    pub stop: Option<CouplingStop>,
}

/// What the fast solve starts from and leaves for the next one: the anchor forces (lab) and
/// the swimmer's tractions (swimmer frame) of the previous instant. Empty vectors mean
/// "unknown" (zeros are used).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WarmStart {
    pub anchor_force: Vec<DVec3>,
    pub traction: Vec<DVec3>,
}

/// Why the coupling iteration of one instant stopped (see [`CoupledParams::tolerance`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CouplingStop {
    /// No anchors: one swimmer solve is the whole answer.
    NoAnchors,
    /// The relative change of f_A fell below the tolerance.
    Converged,
    /// The error left, estimated from the observed linear convergence, is below it.
    Estimated,
    /// The change stopped falling (round-off) below 1000 × the tolerance.
    RoundOff,
    /// The iteration limit was reached without convergence (the solve fails).
    IterationLimit,
}

/// How the coupling's swimmer solves were done and why its iterations stopped, summed over
/// a run (not checkpointed).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CouplingStats {
    /// Full solves (one per instant).
    pub full: u64,
    /// Corrections from the reduced basis.
    pub reduced: u64,
    /// Corrections applied with the whole inverse (the basis did not hold the change, or
    /// the sweeps ran on the device, which counts them in `device` too).
    pub exact: u64,
    /// Corrections made by sweeps on the device.
    pub device: u64,
    /// Anchor forces predicted from the previous tractions on the device.
    pub device_predictions: u64,
    /// Instants whose network forces were made on the device.
    pub device_forces: u64,
    /// Instants by why their iteration stopped.
    pub no_anchors: u64,
    pub converged: u64,
    pub estimated: u64,
    pub round_off: u64,
    pub iteration_limit: u64,
}

impl CouplingStats {
    pub fn record(&mut self, stop: CouplingStop) {
        *match stop {
            CouplingStop::NoAnchors => &mut self.no_anchors,
            CouplingStop::Converged => &mut self.converged,
            CouplingStop::Estimated => &mut self.estimated,
            CouplingStop::RoundOff => &mut self.round_off,
            CouplingStop::IterationLimit => &mut self.iteration_limit,
        } += 1;
    }
}

/// A correction from the reduced basis may leave out a part of its right-hand side of norm
/// up to DISCARD_FRACTION · tolerance · V, V the norm of the free Newtonian swimmer's surface
/// velocity at its nodes (the scale of the boundary condition it perturbs).
pub(crate) const DISCARD_FRACTION: f64 = 1e-2;

//! Set-up of the coupled solve, once per run: the swimmer block inverted in the swimmer
//! frame, the anchor–anchor block factored in the lab frame, the velocity scale of the
//! tolerance, the reduced basis of the anchors' fields.

use faer::linalg::solvers::DenseSolveCore;
use glam::DVec3;

use super::anchors::{AnchorSolveStats, AnchorSolver};
use super::basis::{AnchorBasis, AnchorReach};
use super::fast::Scratch;
use super::{AnchorFlow, CoupledParams, CouplingStats, DeviceChoice};
use crate::backend::Evaluator;
use crate::bem::swimmer::{SwimmerModel, SwimmerOperator};
use crate::error::Result;

/// The norm over the nodes of the swimmer's rigid velocity in `sol` (swimmer frame).
fn surface_velocity_norm(model: &SwimmerModel, sol: &crate::bem::swimmer::SwimmerSolution) -> f64 {
    let e = model.axis.normalize();
    model
        .nodes()
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let w = if i < model.n_body_nodes {
                sol.body_rate
            } else {
                sol.body_rate - e * sol.motor_rate
            };
            (sol.velocity + w.cross(x - model.centre)).length_squared()
        })
        .sum::<f64>()
        .sqrt()
}

/// Everything that is precomputed once per run.
pub struct CoupledSystem {
    pub model: SwimmerModel,
    pub(super) operator: SwimmerOperator,
    pub motor_torque: f64,
    /// ε_N.
    pub node_epsilon: f64,
    /// Indices of the anchored nodes.
    pub anchors: Vec<usize>,
    /// How A_AA f_A = b is solved (None without anchors).
    pub(super) anchor_solver: Option<AnchorSolver>,
    /// Whether the evaluator keeps the inverses and sweeps on its device.
    pub device_sweeps: bool,
    /// Solves and iterations of the iterative anchor solve.
    pub anchor_stats: AnchorSolveStats,
    pub params: CoupledParams,
    /// V: the norm over the swimmer's nodes of the free Newtonian swimmer's velocity
    /// (U + ω × (x − X), ω = Ω_B on the body, Ω_B − Ω_F ê on the flagellum).
    pub velocity_scale: f64,
    /// The reduced basis of the anchors' fields (see [`CoupledSystem::build_anchor_basis`]).
    pub basis: Option<AnchorBasis>,
    pub stats: CouplingStats,
    /// Which node velocities f_A enters.
    pub anchor_flow: AnchorFlow,
    /// `network.contact.body_flow = "sphere"`: the exact sphere's images of the nodes near
    /// the body (None: "mesh").
    pub sphere_images: Option<super::SphereImages>,
    pub(super) scratch: Scratch,
}

impl CoupledSystem {
    /// Assemble and factor the swimmer block (swimmer frame) and the anchor block (lab frame,
    /// from the anchors' positions, which never change). Fails when the free swimmer's solve
    /// (which sets the scale of the coupling's tolerance) fails.
    pub fn new(
        model: SwimmerModel,
        eval: &dyn Evaluator,
        motor_torque: f64,
        node_epsilon: f64,
        anchor_positions: &[DVec3],
        anchors: Vec<usize>,
        params: CoupledParams,
    ) -> Result<Self> {
        // Sweeps on the device keep the two inverses there; `auto` then keeps the anchor
        // block dense by the host's rule (its inverse is read from device memory in one
        // dispatch per sweep, nothing read back).
        let hardware_f64 = eval.device().is_some_and(|d| d.iterates_on_hardware());
        let sweeps_wanted = params.sweeps.wants_device(hardware_f64) && !anchors.is_empty();
        let anchor_solver = (!anchors.is_empty()).then(|| {
            AnchorSolver::new(
                params.anchor_solver,
                anchor_positions,
                node_epsilon,
                model.viscosity,
                params.anchor_tolerance_for(eval.sums_tolerance()),
                params.anchor_max_iterations,
                hardware_f64 && !sweeps_wanted,
            )
        });
        let dense_lu = match &anchor_solver {
            Some(AnchorSolver::Dense(lu)) => Some(lu),
            _ => None,
        };
        let (operator, device_sweeps) = match dense_lu {
            Some(lu) if sweeps_wanted && eval.device().is_some_and(|d| d.sweeps_coupling()) => {
                let (operator, inverse) = SwimmerOperator::with_inverse(&model, eval);
                let kept = match eval.device() {
                    Some(d) => {
                        d.keep_coupling_operators(inverse.as_ref(), lu.inverse().as_ref())?
                    }
                    None => false,
                };
                (operator, kept)
            }
            _ => (SwimmerOperator::new(&model, eval), false),
        };
        if params.sweeps == DeviceChoice::Device && !anchors.is_empty() && !device_sweeps {
            let why = if dense_lu.is_none() {
                "the dense anchor solve (run.coupling.anchor_solver = \"dense\", or \"auto\" within its limit)"
            } else {
                "the GPU backend in f64 with room for the two inverses in one binding per row"
            };
            return Err(crate::error::Error::invalid(
                "run.coupling.sweeps",
                format!("\"device\" needs {why}; the evaluator is {}", eval.name()),
            ));
        }
        let free = operator
            .solve(&model, None, DVec3::ZERO, motor_torque)
            .map_err(|e| e.context("the free swimmer at set-up (the coupling's velocity scale)"))?;
        let velocity_scale = surface_velocity_norm(&model, &free);
        Ok(CoupledSystem {
            model,
            operator,
            motor_torque,
            node_epsilon,
            anchors,
            anchor_solver,
            device_sweeps,
            anchor_stats: AnchorSolveStats::default(),
            params,
            velocity_scale,
            basis: None,
            stats: CouplingStats::default(),
            anchor_flow: AnchorFlow::default(),
            sphere_images: None,
            scratch: Scratch::default(),
        })
    }

    /// Build the reduced basis of the anchors' fields for anchors seen from the swimmer
    /// as `reach` says (with `params.basis_tolerance`; 0 means none). Returns its rank.
    pub fn build_anchor_basis(&mut self, reach: &AnchorReach) -> usize {
        self.basis = None;
        if self.anchors.is_empty() || self.params.basis_tolerance <= 0.0 {
            return 0;
        }
        let samples = reach.samples(self.model.axis.normalize());
        self.basis = AnchorBasis::new(
            self.model.nodes(),
            &samples,
            self.node_epsilon,
            self.model.viscosity,
            self.params.basis_tolerance,
            &self.operator,
        );
        self.basis.as_ref().map_or(0, AnchorBasis::rank)
    }

    /// Where the coupling sweeps run: "device" or "host".
    pub(crate) fn sweeps_name(&self) -> &'static str {
        if self.device_sweeps {
            "device"
        } else {
            "host"
        }
    }

    /// How the anchor block is solved ("none" without anchors).
    pub(crate) fn anchor_solver_name(&self) -> String {
        self.anchor_solver
            .as_ref()
            .map_or_else(|| "none (no anchors)".into(), AnchorSolver::name)
    }

    /// Entries of the stored swimmer inverse relative to the dense matrix.
    pub fn inverse_storage_ratio(&self) -> f64 {
        self.operator.storage_ratio()
    }

    /// The Newtonian swimmer (no network), in the swimmer frame.
    pub fn newtonian(&self) -> Result<crate::bem::swimmer::SwimmerSolution> {
        self.operator
            .solve(&self.model, None, DVec3::ZERO, self.motor_torque)
    }
}

//! The right-hand side of the time evolution (SPEC §9); the state's layout is in `state`.

use glam::{DQuat, DVec3};

use super::state::Layout;
use crate::backend::{Evaluator, KeptNetwork, NetworkForces};
use crate::error::{Error, Result};
use crate::network::repulsion::Repulsion;
use crate::network::Network;
use crate::ode::{Rhs, StiffJacobian};
use crate::solve::{CoupledSolution, CoupledSystem, InstantState, NodeForces, WarmStart};

/// Buffers reused by every evaluation.
#[derive(Default)]
pub struct Work {
    pub pos: Vec<DVec3>,
    /// A state-sized buffer (states from the continuous extension).
    pub state: Vec<f64>,
    pub link_force: Vec<DVec3>,
    pub node_force: Vec<DVec3>,
    pub repulsion: Vec<DVec3>,
    /// Scratch of the stiff Jacobian: a perturbed state, f there, the rest lengths' diagonal.
    pub perturbed: Vec<f64>,
    pub column: Vec<f64>,
    pub rest_diagonal: Vec<(usize, f64)>,
    /// Scratch of the dissolution events' search (`Network::first_meeting`).
    pub meeting: crate::network::dissolution::MeetingWork,
}

/// How the stiff Jacobian of the linearly implicit steps is formed (`crate::ode::rosw`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StiffSettings {
    /// An estimate of a pressed node's radial mobility relative to the body, μm/(s·fN):
    /// half the free-space self-mobility 1/(4πμε_N) (measured 0.497 of it at the paper's
    /// parameters, docs/model.md). It only picks the nodes whose column is worth computing
    /// (estimated |λ|·h > 1); the columns themselves are finite differences of the full
    /// right-hand side. 0 leaves the contact out of the stiff Jacobian.
    pub contact_mobility: f64,
    /// At most this many pressed nodes get a column (the stiffest first).
    pub max_columns: usize,
}

/// The finite-difference step of a contact column, in units of the repulsion length δ.
const COLUMN_STEP_DECAYS: f64 = 1e-3;

/// The deepest penetration of a free network node into the body at one state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Penetration {
    /// R_S − |y_i − X| of the deepest free node, μm (0 when no node is inside).
    pub depth: f64,
    /// That node (None when no node is inside).
    pub node: Option<usize>,
    /// Its distance from the body centre, μm.
    pub distance: f64,
}

/// The contact limits of a run in μm (`network.contact`, given in units of δ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLimits {
    /// A step ending with a node deeper than this, and deeper than where it started by more
    /// than `sink`, is rejected ([`Rhs::admissible`]).
    pub retry: f64,
    /// A node deeper than this after an accepted step stops the run.
    pub stop: f64,
    /// How much deeper than at its start a step may leave the deepest node past the retry
    /// depth: [`SINK_PER_STEP`] δ. A node that sinks slowly beyond the retry depth (the
    /// resolved contact of `body_flow = "sphere"` sits at 1–3 δ) then goes on in steps of
    /// ordinary size instead of being halved at every step until the step vanishes; an
    /// overshoot of a step (a jump) is still retried.
    pub sink: f64,
}

/// The deepening per step allowed past the retry depth, in units of δ.
pub(crate) const SINK_PER_STEP: f64 = 0.1;

/// Everything the right-hand side needs.
pub struct Dynamics {
    pub system: CoupledSystem,
    pub network: Network,
    /// The network's tables kept on the evaluator's device, which then makes its forces
    /// (`run.network_forces`).
    pub network_forces: Option<KeptNetwork>,
    pub eval: Box<dyn Evaluator>,
    pub repulsion: Repulsion,
    pub layout: Layout,
    /// Warm start of the coupling (saved in checkpoints).
    pub warm: WarmStart,
    /// The solution of the latest evaluation.
    pub last: CoupledSolution,
    /// Coupling iterations summed over all evaluations (for benchmarks).
    pub total_iterations: u64,
    pub contact: ContactLimits,
    pub stiff: StiffSettings,
    pub work: Work,
}

impl Dynamics {
    /// Where the network's forces are made: "device" or "host".
    pub fn network_forces_name(&self) -> &'static str {
        if self.network_forces.is_some() {
            "device"
        } else {
            "host"
        }
    }

    /// The deepest penetration of a free node into the body at the state `y` (anchors never
    /// move and are not counted).
    pub fn penetration(&self, y: &[f64]) -> Penetration {
        let y = self.layout.view(y);
        let x = y.centre();
        let r_s = self.repulsion.body_radius;
        let net = &self.network;
        let mut deepest = Penetration::default();
        for k in 0..net.node_count() {
            if net.anchored[k] {
                continue;
            }
            let d = (y.node(k) - x).length();
            if r_s - d > deepest.depth {
                deepest = Penetration {
                    depth: r_s - d,
                    node: Some(k),
                    distance: d,
                };
            }
        }
        deepest
    }

    /// Node positions of a state into the work buffer; link forces, node forces g + f_R.
    /// Returns Σ f_R.
    pub fn forces(&mut self, y: &[f64]) -> DVec3 {
        let w = &mut self.work;
        let y = self.layout.view(y);
        y.nodes_into(&mut w.pos);
        self.repulsion.centre = y.centre();
        self.network.known_forces(
            &w.pos,
            y.rest_lengths(),
            &self.repulsion,
            &mut w.link_force,
            &mut w.repulsion,
            &mut w.node_force,
        )
    }
}

impl Dynamics {
    /// The stiff parts at the state `y` for a step h: the rest lengths' Jacobian diagonal
    /// (into `work.rest_diagonal`) and the pressed nodes worth a column (estimated |λ|·h > 1,
    /// at most `stiff.max_columns`, the stiffest first) as (estimated |λ|, node, n).
    fn stiff_parts(&mut self, y: &[f64], h: f64) -> Vec<(f64, usize, DVec3)> {
        self.forces(y);
        let state = self.layout.view(y);
        let w = &mut self.work;
        self.network
            .rest_length_jacobian(&w.pos, state.rest_lengths(), &mut w.rest_diagonal);
        let m = self.stiff.contact_mobility;
        if m <= 0.0 || self.stiff.max_columns == 0 {
            return Vec::new();
        }
        let x = state.centre();
        let delta = self.repulsion.decay_length;
        let mut pressed: Vec<(f64, usize, DVec3)> = Vec::new();
        for (k, r) in w.repulsion.iter().enumerate() {
            if self.network.anchored[k] || *r == DVec3::ZERO {
                continue;
            }
            let p = w.pos[k] - x;
            let n = p / p.length();
            let lam = m * r.dot(n).max(0.0) / delta;
            if lam * h > 1.0 {
                pressed.push((lam, k, n));
            }
        }
        pressed.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        pressed.truncate(self.stiff.max_columns);
        pressed
    }
}

impl Rhs for Dynamics {
    fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
        if let Some(i) = y.iter().position(|v| !v.is_finite()) {
            return Err(Error::Solve(format!(
                "the state is not finite at t = {t:.6e} s (component {i}): the run blew up"
            )));
        }
        // The network's forces where the evaluator makes them, else here.
        let total = match self.network_forces {
            Some(_) => {
                self.layout.view(y).nodes_into(&mut self.work.pos);
                DVec3::ZERO
            }
            None => self.forces(y),
        };
        let state = self.layout.view(y);
        let x = state.centre();
        let (q, rf) = state.orientations();
        let forces = match &self.network_forces {
            Some(kept) => NodeForces::Network(NetworkForces {
                kept,
                network: &self.network,
                rest: state.rest_lengths(),
                body_radius: self.repulsion.body_radius,
                decay_length: self.repulsion.decay_length,
            }),
            None => NodeForces::Host {
                force: &self.work.node_force,
                repulsion_total: total,
            },
        };
        let inst = InstantState {
            centre: x,
            rotation: rf,
            positions: &self.work.pos,
            forces,
        };
        self.system
            .solve(self.eval.as_ref(), &inst, &mut self.warm, &mut self.last)
            .map_err(|e| e.context(&format!("at t = {t:.6e} s")))?;
        self.total_iterations += self.last.iterations as u64;
        let s = &self.last;
        let mut rate = self.layout.view_mut(dy);
        rate.set_centre(s.velocity);
        // dq/dt = ½ (Ω, 0) ⊗ q
        let w = DQuat::from_xyzw(s.body_rate.x, s.body_rate.y, s.body_rate.z, 0.0);
        rate.set_orientation((w * q) * 0.5);
        rate.set_phase(s.motor_rate);
        for (k, v) in s.node_velocity.iter().enumerate() {
            rate.set_node(k, *v);
        }
        self.network.rest_length_rates(
            &self.work.pos,
            state.rest_lengths(),
            rate.rest_lengths_mut(),
        );
        if let Some(i) = dy.iter().position(|v| !v.is_finite()) {
            return Err(Error::Solve(format!(
                "non-finite rate at t = {t:.6e} s (state component {i})"
            )));
        }
        Ok(())
    }

    /// W for the linearly implicit steps: the exact diagonal ∂(dℓ/dt)/∂ℓ of the rest lengths
    /// of relaxing links, and for each pressed node i (free, repulsion on, estimated
    /// |λ|·h > 1) the term u_i v_iᵀ: v_i = ∂r_i/∂y (n_i on y_i, −n_i on X; r_i = |y_i − X|,
    /// on which the stiff repulsion depends) and u_i = ∂f/∂r_i, the column of the full
    /// right-hand side by a forward difference (y_i moved by 10⁻³ δ along n_i: one coupled
    /// solve per column; their number is returned and counted with the evaluations).
    fn stiff_jacobian(
        &mut self,
        t: f64,
        y: &[f64],
        f: &[f64],
        h: f64,
        jac: &mut StiffJacobian,
    ) -> Result<u64> {
        jac.clear();
        let layout = self.layout;
        let pressed = self.stiff_parts(y, h);
        let base = layout.rest_offset();
        jac.diagonal
            .extend(self.work.rest_diagonal.iter().map(|&(e, d)| (base + e, d)));
        if pressed.is_empty() {
            return Ok(0);
        }
        let delta = self.repulsion.decay_length;
        let eps = COLUMN_STEP_DECAYS * delta;
        let c0 = layout.centre_offset();
        let mut perturbed = std::mem::take(&mut self.work.perturbed);
        let mut column = std::mem::take(&mut self.work.column);
        perturbed.clear();
        perturbed.extend_from_slice(y);
        column.resize(y.len(), 0.0);
        for &(_, k, n) in &pressed {
            let i0 = layout.node_offset(k);
            for a in 0..3 {
                perturbed[i0 + a] = y[i0 + a] + eps * n[a];
            }
            let res = self.eval(t, &perturbed, &mut column);
            perturbed[i0..i0 + 3].copy_from_slice(&y[i0..i0 + 3]);
            if let Err(e) = res {
                self.work.perturbed = perturbed;
                self.work.column = column;
                return Err(e);
            }
            let u: Vec<f64> = column.iter().zip(f).map(|(a, b)| (a - b) / eps).collect();
            let mut v = Vec::with_capacity(6);
            for a in 0..3 {
                v.push((i0 + a, n[a]));
                v.push((c0 + a, -n[a]));
            }
            jac.low_rank.push((u, v));
        }
        self.work.perturbed = perturbed;
        self.work.column = column;
        Ok(pressed.len() as u64)
    }

    fn stiff_estimate(&mut self, _t: f64, y: &[f64], h: f64) -> Result<(f64, usize)> {
        let pressed = self.stiff_parts(y, h);
        let rest = self
            .work
            .rest_diagonal
            .iter()
            .map(|e| e.1.abs())
            .fold(0.0, f64::max);
        let contact = pressed.iter().map(|p| p.0).fold(0.0, f64::max);
        Ok((rest.max(contact), pressed.len()))
    }

    /// SPEC §5: a step that ends with a node deeper than the retry depth, and deeper than the
    /// deepest node where it started by more than [`ContactLimits::sink`], is retried smaller.
    fn admissible(&mut self, _t_new: f64, y_new: &[f64], y_old: &[f64]) -> Result<bool> {
        let new = self.penetration(y_new).depth;
        Ok(new <= self.contact.retry || new <= self.penetration(y_old).depth + self.contact.sink)
    }
}

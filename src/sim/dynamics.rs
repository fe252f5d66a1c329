//! The right-hand side of the time evolution (SPEC §9); the state's layout is in `state`.

use glam::{DQuat, DVec3};

use super::state::Layout;
use crate::backend::Evaluator;
use crate::error::{Error, Result};
use crate::network::repulsion::Repulsion;
use crate::network::Network;
use crate::ode::Rhs;
use crate::solve::{CoupledSolution, CoupledSystem, Instant, WarmStart};

/// Buffers reused by every evaluation.
#[derive(Default)]
pub struct Work {
    pub pos: Vec<DVec3>,
    /// A state-sized buffer (states from the continuous extension).
    pub state: Vec<f64>,
    pub link_force: Vec<DVec3>,
    pub node_force: Vec<DVec3>,
    pub repulsion: Vec<DVec3>,
}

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
    /// A step ending with a node deeper than this, and deeper than where it started, is
    /// rejected ([`Rhs::admissible`]).
    pub retry: f64,
    /// A node deeper than this after an accepted step stops the run.
    pub stop: f64,
}

/// Everything the right-hand side needs.
pub struct Dynamics {
    pub system: CoupledSystem,
    pub network: Network,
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
    pub work: Work,
}

impl Dynamics {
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
        let n = self.layout.nodes;
        let w = &mut self.work;
        let y = self.layout.view(y);
        y.nodes_into(&mut w.pos);
        let rest = y.rest_lengths();
        w.link_force.resize(self.layout.links, DVec3::ZERO);
        w.node_force.resize(n, DVec3::ZERO);
        w.repulsion.resize(n, DVec3::ZERO);
        self.network.link_forces(&w.pos, rest, &mut w.link_force);
        self.network.node_forces(&w.link_force, &mut w.node_force);
        self.repulsion.centre = y.centre();
        let total =
            self.network
                .repulsion(&w.pos, &w.link_force, &self.repulsion, &mut w.repulsion);
        for (g, r) in w.node_force.iter_mut().zip(&w.repulsion) {
            *g += *r;
        }
        total
    }
}

impl Rhs for Dynamics {
    fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
        if let Some(i) = y.iter().position(|v| !v.is_finite()) {
            return Err(Error::Solve(format!(
                "the state is not finite at t = {t:.6e} s (component {i}): the run blew up"
            )));
        }
        let total = self.forces(y);
        let state = self.layout.view(y);
        let x = state.centre();
        let (q, rf) = state.orientations();
        let inst = Instant {
            centre: x,
            rotation: rf,
            positions: &self.work.pos,
            node_force: &self.work.node_force,
            repulsion_total: total,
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

    /// SPEC §5: a step that ends with a node deeper than the retry depth, and deeper than the
    /// deepest node where it started, is retried smaller.
    fn admissible(&mut self, _t_new: f64, y_new: &[f64], y_old: &[f64]) -> Result<bool> {
        let new = self.penetration(y_new).depth;
        Ok(new <= self.contact.retry || new <= self.penetration(y_old).depth)
    }
}

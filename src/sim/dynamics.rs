//! The right-hand side of the time evolution (SPEC §9). State layout (all f64):
//!
//! ```text
//! [0..3)   X, body centre (lab)
//! [3..7)   q, body orientation, unit quaternion (x, y, z, w), body frame → lab
//! [7]      θ_F, flagellar phase relative to the body (dθ_F/dt = Ω_F)
//! [8..8+3n) node positions y_i
//! [..+L)   current rest lengths ℓ of the links
//! ```
//!
//! The flagellum's (swimmer frame's) orientation is R_F = R_B · R_x(−θ_F): the flagellum turns
//! relative to the body with −Ω_F ê, ê = body x axis.

use glam::{DMat3, DQuat, DVec3};

use crate::backend::Evaluator;
use crate::error::{Error, Result};
use crate::network::repulsion::Repulsion;
use crate::network::Network;
use crate::ode::Rhs;
use crate::solve::{CoupledSolution, CoupledSystem, Instant, WarmStart};

/// Offsets into the state vector.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    pub nodes: usize,
    pub links: usize,
}

impl Layout {
    pub const POS: usize = 8;
    pub fn rest(&self) -> usize {
        Self::POS + 3 * self.nodes
    }
    pub fn dim(&self) -> usize {
        self.rest() + self.links
    }
}

/// Body orientation (normalized) and swimmer-frame rotation R_F from a state.
pub fn orientations(y: &[f64]) -> (DQuat, DMat3) {
    let q = DQuat::from_xyzw(y[3], y[4], y[5], y[6]).normalize();
    let rf = DMat3::from_quat(q) * DMat3::from_rotation_x(-y[7]);
    (q, rf)
}

pub fn centre(y: &[f64]) -> DVec3 {
    DVec3::new(y[0], y[1], y[2])
}

/// y_k, the position of network node k in a state.
#[inline]
pub fn node_position(y: &[f64], k: usize) -> DVec3 {
    let o = Layout::POS + 3 * k;
    DVec3::new(y[o], y[o + 1], y[o + 2])
}

/// The positions of the first `n` network nodes of a state into `out` (resized to n).
pub fn node_positions(y: &[f64], n: usize, out: &mut Vec<DVec3>) {
    out.clear();
    out.extend((0..n).map(|k| node_position(y, k)));
}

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
        let x = centre(y);
        let r_s = self.repulsion.body_radius;
        let net = &self.network;
        let mut deepest = Penetration::default();
        for k in 0..net.node_count() {
            if net.anchored[k] {
                continue;
            }
            let d = (node_position(y, k) - x).length();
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
        node_positions(y, n, &mut w.pos);
        let rest = &y[self.layout.rest()..self.layout.dim()];
        w.link_force.resize(self.layout.links, DVec3::ZERO);
        w.node_force.resize(n, DVec3::ZERO);
        w.repulsion.resize(n, DVec3::ZERO);
        self.network.link_forces(&w.pos, rest, &mut w.link_force);
        self.network.node_forces(&w.link_force, &mut w.node_force);
        self.repulsion.centre = centre(y);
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
        let x = centre(y);
        let (q, rf) = orientations(y);
        let inst = Instant {
            centre: x,
            rotation: rf,
            positions: &self.work.pos,
            node_force: &self.work.node_force,
            repulsion_total: total,
        };
        self.system
            .solve(self.eval.as_ref(), &inst, &mut self.warm, &mut self.last)
            .map_err(|e| Error::Solve(format!("at t = {t:.6e} s: {e}")))?;
        self.total_iterations += self.last.iterations as u64;
        let s = &self.last;
        dy[0] = s.velocity.x;
        dy[1] = s.velocity.y;
        dy[2] = s.velocity.z;
        // dq/dt = ½ (Ω, 0) ⊗ q
        let w = DQuat::from_xyzw(s.body_rate.x, s.body_rate.y, s.body_rate.z, 0.0);
        let dq = (w * q) * 0.5;
        dy[3] = dq.x;
        dy[4] = dq.y;
        dy[5] = dq.z;
        dy[6] = dq.w;
        dy[7] = s.motor_rate;
        for (k, v) in s.node_velocity.iter().enumerate() {
            let o = Layout::POS + 3 * k;
            dy[o] = v.x;
            dy[o + 1] = v.y;
            dy[o + 2] = v.z;
        }
        let r0 = self.layout.rest();
        let rates = &mut dy[r0..];
        self.network
            .rest_length_rates(&self.work.pos, &y[r0..], &mut rates[..self.layout.links]);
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

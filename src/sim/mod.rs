//! The coupled simulation (SPEC §9–10): the state and its right-hand side, steps with contact
//! checks and event-located dissolution, the metrics. It is built from a config by
//! `crate::setup::simulation`; the run loop in a run folder is `crate::run`, the folder
//! itself `crate::output`.

pub mod dynamics;
pub mod metrics;
pub mod state;

use glam::DVec3;

use crate::error::{Error, Result};
use crate::ode::{Integrator, Rhs};
use dynamics::{Dynamics, Penetration};
use metrics::{MetricsSetup, MetricsState, NewtonianRef, Row, RowInput};

/// Points per step at which the links' clearances are sampled before the search narrows.
const DISSOLUTION_SAMPLES: usize = 4;

/// The settings the metrics' rows use (from the config, at set-up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RowSettings {
    /// μ, mPa·s.
    pub viscosity: f64,
    /// τ, the motor torque.
    pub motor_torque: f64,
    /// run.break_free_tolerance.
    pub break_free_tolerance: f64,
}

/// A simulation in progress.
pub struct Simulation {
    /// What the metrics' rows need of the model's settings.
    pub settings: RowSettings,
    pub dynamics: Dynamics,
    pub integrator: Integrator,
    pub t: f64,
    pub y: Vec<f64>,
    pub reference: NewtonianRef,
    pub metrics: MetricsState,
    /// The initial network's bounding box.
    pub network_box: Option<(DVec3, DVec3)>,
    /// (1 + δ_r) R_S when dissolution is on.
    pub dissolution_radius: Option<f64>,
}

impl Simulation {
    /// Make sure the latest solution is the one at the current state (evaluates once if not).
    pub fn prime(&mut self) -> Result<()> {
        let mut dy = vec![0.0; self.y.len()];
        self.dynamics.eval(self.t, &self.y, &mut dy)?;
        if self.integrator.state.fsal.is_none() {
            self.integrator.state.fsal = Some(dy);
            self.integrator.state.evaluations += 1;
        }
        Ok(())
    }

    /// One accepted step, not beyond `t_max`, then the checks of the state and dissolution.
    /// Returns the number of links destroyed in this step.
    pub fn step(&mut self, t_max: f64) -> Result<usize> {
        self.advance(t_max)?;
        Ok(self.dissolve())
    }

    /// One accepted step, not beyond `t_max` (cut back to the first dissolution event inside
    /// it); then the contact check (SPEC §5): the deepest penetration is recorded, and a node
    /// deeper than the stop depth ends the run.
    pub(crate) fn advance(&mut self, t_max: f64) -> Result<()> {
        // A state that is already past the stop depth (one given from outside) is refused
        // before any step is tried on it.
        self.check_contact(&self.dynamics.penetration(&self.y))?;
        let t0 = self.t;
        self.integrator
            .step(&mut self.dynamics, &mut self.t, &mut self.y, t_max)?;
        if let Some(radius) = self.dissolution_radius {
            self.cut_at_dissolution(t0, radius);
        }
        let p = self.dynamics.penetration(&self.y);
        self.metrics.note_penetration(self.t, p.depth, p.node);
        self.check_contact(&p)
    }

    /// Event location (SPEC §6): when an intact link meets the dissolution sphere inside the
    /// step just taken from `t0`, the step is cut back to the first such time, the state there
    /// taken from the continuous extension; [`Simulation::dissolve`] then destroys the link(s)
    /// and restarts the integrator. The links' clearances are sampled at four points of the
    /// step and the intervals where they cross zero, or may dip below it, halved
    /// ([`Network::first_meeting`]), so which links go does not depend on where steps end.
    fn cut_at_dissolution(&mut self, t0: f64, radius: f64) {
        let t1 = self.t;
        let layout = self.dynamics.layout;
        let mut state = std::mem::take(&mut self.dynamics.work.state);
        state.resize(self.y.len(), 0.0);
        let mut meeting = std::mem::take(&mut self.dynamics.work.meeting);
        let integrator = &self.integrator;
        let hit = self.dynamics.network.first_meeting(
            t0,
            t1,
            radius,
            DISSOLUTION_SAMPLES,
            &mut meeting,
            |t, pos| {
                let ok = integrator.interpolate(t, &mut state);
                debug_assert!(ok, "t lies in the step just taken");
                let s = layout.view(&state);
                s.nodes_into(pos);
                s.centre()
            },
        );
        self.dynamics.work.meeting = meeting;
        self.dynamics.work.state = state;
        if let Some(te) = hit.filter(|&te| te < t1) {
            if self.integrator.interpolate(te, &mut self.y) {
                self.t = te;
                self.integrator.restart();
            }
        }
    }

    /// Dissolution at the current state (when on): destroys the links that cross the
    /// dissolution sphere, restarts the integrator if any did. Returns how many.
    pub fn dissolve(&mut self) -> usize {
        let Some(radius) = self.dissolution_radius else {
            return 0;
        };
        let y = self.dynamics.layout.view(&self.y);
        let x = y.centre();
        let pos = &mut self.dynamics.work.pos;
        y.nodes_into(pos);
        let destroyed = self.dynamics.network.dissolve(pos, x, radius);
        if destroyed > 0 {
            self.integrator.restart();
        }
        destroyed
    }

    /// Stop with a diagnosis when a free node is deeper in the body than the stop depth.
    fn check_contact(&self, p: &Penetration) -> Result<()> {
        let Some(k) = p.node else { return Ok(()) };
        let lim = self.dynamics.contact;
        if p.depth <= lim.stop {
            return Ok(());
        }
        let r_s = self.dynamics.repulsion.body_radius;
        let delta = self.dynamics.repulsion.decay_length;
        Err(Error::Solve(format!(
            "network {} entered the body at t = {:.6e} s (distance {:.6} μm from the \
             centre, R_S = {r_s} μm: {:.3e} μm = {:.2} δ deep, beyond network.contact.stop_depth \
             = {} δ): the contact has failed; tighten run.ode tolerances or check the network",
            self.dynamics.network.node_label(k),
            self.t,
            p.distance,
            p.depth,
            p.depth / delta,
            lim.stop / delta,
        )))
    }

    /// Swimmer nodes in the lab frame for the state `y` (body first, then flagellum).
    pub(crate) fn swimmer_nodes_lab_at(&self, y: &[f64]) -> Vec<DVec3> {
        let y = self.dynamics.layout.view(y);
        let (_, rf) = y.orientations();
        let x = y.centre();
        self.dynamics
            .system
            .model
            .nodes()
            .iter()
            .map(|&p| x + rf * p)
            .collect()
    }

    /// The state at time `t` inside the last accepted step, from the integrator's continuous
    /// extension, with the latest solution made the one there (a right-hand side, counted in
    /// the integrator's evaluations).
    pub(crate) fn state_at(&mut self, t: f64) -> Result<Vec<f64>> {
        let mut y = vec![0.0; self.y.len()];
        if !self.integrator.interpolate(t, &mut y) {
            return Err(Error::Solve(format!(
                "no continuous extension of the last step covers t = {t:.6e} s"
            )));
        }
        let mut dy = vec![0.0; y.len()];
        self.dynamics.eval(t, &y, &mut dy)?;
        self.integrator.state.evaluations += 1;
        Ok(y)
    }

    /// The output row at the current time (the latest solution must be current).
    pub fn row(&mut self) -> Row {
        let y = std::mem::take(&mut self.y);
        let row = self.row_for(self.t, &y);
        self.y = y;
        row
    }

    /// The row for the state `y` at `t`, with the latest solution (which must be the one at
    /// that state).
    pub(crate) fn row_for(&mut self, t: f64, y: &[f64]) -> Row {
        let lab = self.swimmer_nodes_lab_at(y);
        let state = self.dynamics.layout.view(y);
        let (q, _) = state.orientations();
        let x = state.centre();
        let nb = self.dynamics.system.model.n_body_nodes;
        let r_s = self.dynamics.repulsion.body_radius;
        let aabb = |pts: &[DVec3]| {
            pts.iter().fold(
                (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                |(a, b), p| (a.min(*p), b.max(*p)),
            )
        };
        let d = &self.dynamics;
        let mut pos = Vec::with_capacity(d.layout.nodes);
        state.nodes_into(&mut pos);
        let rest = state.rest_lengths();
        let pe = d.network.potential_energy(&pos, rest);
        let penetration = d.penetration(y);
        let max_stretch = d.network.max_relative_stretch(&pos);
        let inp = RowInput {
            t,
            x,
            q,
            theta_f: state.phase(),
            sol: &d.last,
            pe,
            max_stretch,
            penetration: penetration.depth,
            penetration_node: penetration.node,
            links_destroyed: d.network.destroyed_count(),
            body_box: (x - DVec3::splat(r_s), x + DVec3::splat(r_s)),
            flagellum_box: aabb(&lab[nb..]),
        };
        let setup = MetricsSetup {
            reference: &self.reference,
            network_box: self.network_box,
            viscosity: self.settings.viscosity,
            body_radius: r_s,
            motor_torque: self.settings.motor_torque,
            break_free_tolerance: self.settings.break_free_tolerance,
        };
        self.metrics.row(&setup, &inp)
    }
}

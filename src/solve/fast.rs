//! The fast coupled solve of one instant (the module docs of `solve` give the method), in
//! named steps: the configuration in the swimmer frame; the velocities of the known node
//! forces; f_A predicted from the previous tractions; the one full swimmer solve; the
//! Gauss–Seidel coupling with the anchors (its stop recorded); the network nodes' velocities.

use glam::{DMat3, DVec3};

use super::anchors::{AnchorSolveStats, AnchorSolver};
use super::{
    CoupledSolution, CoupledSystem, CouplingStop, InstantState, NodeForces, WarmStart,
    DISCARD_FRACTION,
};
use crate::backend::Evaluator;
use crate::bem::swimmer::{SwimmerModel, SwimmerSolution};
use crate::error::{Error, Result};

/// The anchor half of a Gauss–Seidel sweep.
struct AnchorSide<'a> {
    solver: &'a AnchorSolver,
    /// Anchor positions in the swimmer frame.
    positions: &'a [DVec3],
    /// Velocity at the anchors from the known node forces (swimmer frame).
    known: &'a [DVec3],
    /// R_F.
    rotation: DMat3,
    /// ε_N.
    epsilon: f64,
}

impl AnchorSide<'_> {
    /// The anchor forces (swimmer frame, into `fa`, which holds the previous ones) that hold
    /// the anchors at rest given the swimmer's tractions: A_AA f_A = −(u0 + A_AS f_S). `old`
    /// receives the previous f_A (scratch kept by the caller, so nothing is allocated here).
    /// Returns (|Δf_A|², |f_A|²).
    #[allow(clippy::too_many_arguments)]
    fn update(
        &self,
        eval: &dyn Evaluator,
        model: &SwimmerModel,
        traction: &[DVec3],
        scratch: &mut [DVec3],
        fa: &mut [DVec3],
        old: &mut Vec<DVec3>,
        stats: &mut AnchorSolveStats,
    ) -> Result<(f64, f64)> {
        eval.surface_velocities(
            self.positions,
            &model.surface,
            traction,
            model.epsilon,
            model.viscosity,
            scratch,
        );
        for (s, k) in scratch.iter_mut().zip(self.known) {
            *s = -(*k + *s);
        }
        old.clear();
        old.extend_from_slice(fa);
        self.solver.solve(
            eval,
            self.positions,
            self.rotation,
            self.epsilon,
            model.viscosity,
            scratch,
            fa,
            stats,
        )?;
        let (mut diff, mut norm) = (0.0, 0.0);
        for (new, old) in fa.iter().zip(old.iter()) {
            diff += (*new - *old).length_squared();
            norm += new.length_squared();
        }
        Ok((diff, norm))
    }
}

#[derive(Default)]
pub(super) struct Scratch {
    pos_sw: Vec<DVec3>,
    force_sw: Vec<DVec3>,
    anchors_sw: Vec<DVec3>,
    u0_swimmer: Vec<DVec3>,
    u0_anchor: Vec<DVec3>,
    u_bg: Vec<DVec3>,
    u_a: Vec<DVec3>,
    v_anchor: Vec<DVec3>,
    fa_sw: Vec<DVec3>,
    surface_u: Vec<DVec3>,
    point_u: Vec<DVec3>,
    traction: Vec<DVec3>,
    free: Vec<usize>,
    free_pos: Vec<DVec3>,
    /// The targets of the known forces' sums, in one call, and their velocities: every node
    /// then the swimmer's nodes where the anchors' flow does not reach the free nodes, else
    /// the swimmer's nodes then the anchors.
    known_targets: Vec<DVec3>,
    known_u: Vec<DVec3>,
    fa_old: Vec<DVec3>,
    dfa: Vec<DVec3>,
    /// Σ f_R in the swimmer frame.
    rep_sw: DVec3,
    /// Whether the device made this instant's network forces (force_sw is then empty).
    forces_on_device: bool,
    /// Scratch of network forces made here in the swimmer frame.
    link_force: Vec<DVec3>,
    repulsion: Vec<DVec3>,
    /// `body_flow = "sphere"`: this instant's images of the known forces, and positions
    /// relative to the body's centre.
    images: super::NodeImages,
    relative: Vec<DVec3>,
}

/// The coupling's stop test, after each sweep's anchor update (the same wherever the
/// sweeps run).
struct StopTest {
    tolerance: f64,
    max_iterations: usize,
    iterations: usize,
    previous_change: f64,
    stop: Option<CouplingStop>,
}

impl StopTest {
    fn new(params: &super::CoupledParams) -> Self {
        StopTest {
            tolerance: params.tolerance,
            max_iterations: params.max_iterations,
            iterations: 0,
            previous_change: f64::INFINITY,
            stop: None,
        }
    }

    /// One more sweep with |Δf_A|² = `diff`, |f_A|² = `norm`: why to stop now, None to go
    /// on; an error when the numbers are not finite or at the iteration limit.
    fn after_sweep(&mut self, diff: f64, norm: f64) -> Result<Option<CouplingStop>> {
        self.iterations += 1;
        let (tolerance, iterations) = (self.tolerance, self.iterations);
        if !(diff.is_finite() && norm.is_finite()) {
            return Err(Error::Solve("the anchor forces are not finite".into()));
        }
        let change = (diff / norm.max(1e-300)).sqrt();
        let ratio = change / self.previous_change;
        self.stop = if change <= tolerance {
            Some(CouplingStop::Converged)
        } else if iterations >= 2 && ratio < 0.5 && change * ratio / (1.0 - ratio) <= tolerance {
            // Linear convergence with ratio ρ: the error left is about ρ/(1−ρ) · change.
            Some(CouplingStop::Estimated)
        } else if iterations >= 3 && ratio >= 0.5 && change <= 1e3 * tolerance {
            // Round-off floor: the change has stopped falling, within 1000× the tolerance.
            Some(CouplingStop::RoundOff)
        } else {
            None
        };
        if self.stop.is_some() {
            return Ok(self.stop);
        }
        self.previous_change = change;
        if iterations >= self.max_iterations {
            return Err(Error::Solve(format!(
                "the swimmer–anchor coupling did not converge in {} iterations (relative change {:.3e})",
                iterations, change
            )));
        }
        Ok(None)
    }
}

impl CoupledSystem {
    /// The fast solve, from `warm` (updated with this instant's converged values). When the
    /// previous tractions are known, the anchor forces are first predicted from them at the
    /// new configuration (half a Gauss–Seidel sweep that needs no swimmer solve).
    pub fn solve(
        &mut self,
        eval: &dyn Evaluator,
        inst: &InstantState,
        warm: &mut WarmStart,
        out: &mut CoupledSolution,
    ) -> Result<()> {
        let mut sc = std::mem::take(&mut self.scratch);
        let result = self.solve_with(&mut sc, eval, inst, warm, out);
        self.scratch = sc;
        result
    }

    fn solve_with(
        &mut self,
        sc: &mut Scratch,
        eval: &dyn Evaluator,
        inst: &InstantState,
        warm: &mut WarmStart,
        out: &mut CoupledSolution,
    ) -> Result<()> {
        let na = self.anchors.len();
        if warm.anchor_force.len() != na {
            warm.anchor_force = vec![DVec3::ZERO; na];
        }
        let r = inst.rotation;
        self.to_swimmer_frame(sc, inst, &warm.anchor_force);
        self.known_velocities(sc, eval, inst)?;
        if warm.traction.len() == self.model.nodes().len() {
            self.predict_anchor_forces(sc, eval, r, &warm.traction)?;
        }
        // The first swimmer solve and the sweeps on the evaluator's device where it takes
        // them, else here.
        let mut x = Vec::new();
        let coupled = match self.couple_on_device(sc, eval, inst, &mut x) {
            Some(done) => done,
            None => {
                x = self.full_solve(sc, eval);
                self.couple(sc, eval, r, &mut x)
            }
        };
        let (iterations, stop) = match coupled {
            Ok(done) => done,
            Err(e) => {
                self.stats.record(CouplingStop::IterationLimit);
                return Err(e);
            }
        };
        self.stats.record(stop);
        let sol = self.model.unpack(&x)?;
        for (a, f) in warm.anchor_force.iter_mut().zip(&sc.fa_sw) {
            *a = r * *f;
        }
        self.node_velocities(sc, eval, inst, &sol, out)?;
        out.velocity = r * sol.velocity;
        out.body_rate = r * sol.body_rate;
        out.motor_rate = sol.motor_rate;
        out.anchor_force.clear();
        out.anchor_force.extend_from_slice(&warm.anchor_force);
        warm.traction.clear();
        warm.traction.extend_from_slice(&sol.traction);
        out.traction = sol.traction;
        out.iterations = iterations;
        out.stop = Some(stop);
        Ok(())
    }

    /// Node positions and forces, the anchors and the current f_A in the swimmer frame.
    fn to_swimmer_frame(&self, sc: &mut Scratch, inst: &InstantState, anchor_force: &[DVec3]) {
        let rt = inst.rotation.transpose();
        sc.pos_sw.clear();
        sc.pos_sw
            .extend(inst.positions.iter().map(|&y| rt * (y - inst.centre)));
        sc.force_sw.clear();
        sc.forces_on_device = false;
        if let NodeForces::Host {
            force,
            repulsion_total,
        } = &inst.forces
        {
            sc.force_sw.extend(force.iter().map(|&f| rt * f));
            sc.rep_sw = rt * *repulsion_total;
        }
        sc.anchors_sw.clear();
        sc.anchors_sw
            .extend(self.anchors.iter().map(|&a| sc.pos_sw[a]));
        sc.fa_sw.clear();
        sc.fa_sw.extend(anchor_force.iter().map(|&f| rt * f));
        // The free nodes: the anchors are at rest by construction.
        let n = inst.positions.len();
        if sc.free.len() + self.anchors.len() != n {
            let mut anchored = vec![false; n];
            for &a in &self.anchors {
                anchored[a] = true;
            }
            sc.free.clear();
            sc.free.extend((0..n).filter(|&k| !anchored[k]));
        }
        sc.free_pos.clear();
        sc.free_pos.extend(sc.free.iter().map(|&k| sc.pos_sw[k]));
    }

    /// The velocities of the known node forces g + f_R at the swimmer's nodes and at the
    /// anchors — and at the free nodes too when f_A's flow does not reach them, since their
    /// point sum is then known already — in one call (each target's sum is the same as in a
    /// call of its own). Fused, the targets are every node in the sources' order, then the
    /// swimmer's nodes: on a GPU the sources' positions are then the beginning of the
    /// targets' buffer and the node positions cross the bus once.
    ///
    /// Network forces that the evaluator makes are made in this call (Σ f_R with them); where
    /// it declines they are made here, in the swimmer frame.
    fn known_velocities(
        &mut self,
        sc: &mut Scratch,
        eval: &dyn Evaluator,
        inst: &InstantState,
    ) -> Result<()> {
        let (mu, eps_n) = (self.model.viscosity, self.node_epsilon);
        let ns = self.model.nodes().len();
        let na = self.anchors.len();
        let n = sc.pos_sw.len();
        let fused = !self.anchor_flow.reaches_free_nodes();
        sc.known_targets.clear();
        if fused {
            sc.known_targets.extend_from_slice(&sc.pos_sw);
            sc.known_targets
                .extend_from_slice(&self.model.surface.mesh.nodes);
        } else {
            sc.known_targets
                .extend_from_slice(&self.model.surface.mesh.nodes);
            sc.known_targets.extend_from_slice(&sc.anchors_sw);
        }
        sc.known_u.resize(sc.known_targets.len(), DVec3::ZERO);
        let mut summed = false;
        if let NodeForces::Network(net) = &inst.forces {
            match eval.device().and_then(|d| {
                d.network_velocities(
                    &sc.known_targets,
                    &sc.pos_sw,
                    net,
                    None,
                    eps_n,
                    mu,
                    &mut sc.known_u,
                )
            }) {
                Some(total) => {
                    sc.rep_sw = total?;
                    sc.forces_on_device = true;
                    self.stats.device_forces += 1;
                    summed = true;
                }
                None => {
                    sc.rep_sw = net.on_host(
                        &sc.pos_sw,
                        &mut sc.link_force,
                        &mut sc.repulsion,
                        &mut sc.force_sw,
                    );
                }
            }
        }
        if !summed {
            eval.point_velocities(
                &sc.known_targets,
                &sc.pos_sw,
                &sc.force_sw,
                eps_n,
                mu,
                &mut sc.known_u,
            );
        }
        sc.u0_swimmer.clear();
        sc.u0_anchor.clear();
        if fused {
            sc.u0_swimmer.extend_from_slice(&sc.known_u[n..]);
            sc.u0_anchor
                .extend(self.anchors.iter().map(|&a| sc.known_u[a]));
            sc.point_u.clear();
            sc.point_u.extend(sc.free.iter().map(|&k| sc.known_u[k]));
        } else {
            sc.u0_swimmer.extend_from_slice(&sc.known_u[..ns]);
            sc.u0_anchor.extend_from_slice(&sc.known_u[ns..ns + na]);
        }
        sc.u_bg.resize(ns, DVec3::ZERO);
        sc.u_a.resize(ns, DVec3::ZERO);
        sc.v_anchor.resize(na, DVec3::ZERO);
        self.sphere_images_of_known(sc)
    }

    /// `body_flow = "sphere"`: the images of the known forces near the body, added to their
    /// velocities at the swimmer's nodes and the anchors (the free nodes' in
    /// [`CoupledSystem::node_velocities`]); their force and torque go to the swimmer's rows.
    fn sphere_images_of_known(&self, sc: &mut Scratch) -> Result<()> {
        sc.images = super::NodeImages::default();
        let Some(images) = &self.sphere_images else {
            return Ok(());
        };
        if sc.forces_on_device {
            return Err(Error::Solve(
                "network.contact.body_flow = \"sphere\" needs the network's forces on the host"
                    .into(),
            ));
        }
        let c = self.model.centre;
        sc.relative.clear();
        sc.relative.extend(sc.pos_sw.iter().map(|&p| p - c));
        let anchors = &self.anchors;
        sc.images = images.reflect(&sc.relative, &sc.force_sw, |k| {
            anchors.binary_search(&k).is_ok()
        })?;
        if sc.images.is_empty() {
            return Ok(());
        }
        sc.relative.clear();
        sc.relative
            .extend(self.model.surface.mesh.nodes.iter().map(|&p| p - c));
        sc.images.add_velocities(&sc.relative, &mut sc.u0_swimmer);
        sc.relative.clear();
        sc.relative.extend(sc.anchors_sw.iter().map(|&p| p - c));
        sc.images.add_velocities(&sc.relative, &mut sc.u0_anchor);
        Ok(())
    }

    /// f_A that holds the anchors at rest against the previous instant's tractions, at the new
    /// configuration.
    fn predict_anchor_forces(
        &mut self,
        sc: &mut Scratch,
        eval: &dyn Evaluator,
        rotation: DMat3,
        traction: &[DVec3],
    ) -> Result<()> {
        if let Some(solver) = &self.anchor_solver {
            if self.device_sweeps {
                let problem = self.sweep_problem(&sc.anchors_sw, &sc.u0_anchor, rotation);
                if let Some(done) = eval
                    .device()
                    .and_then(|d| d.anchor_forces(&problem, traction, &mut sc.fa_sw))
                {
                    done?;
                    self.stats.device_predictions += 1;
                    return Ok(());
                }
            }
            let anchors = AnchorSide {
                solver,
                positions: &sc.anchors_sw,
                known: &sc.u0_anchor,
                rotation,
                epsilon: self.node_epsilon,
            };
            anchors.update(
                eval,
                &self.model,
                traction,
                &mut sc.v_anchor,
                &mut sc.fa_sw,
                &mut sc.fa_old,
                &mut self.anchor_stats,
            )?;
        }
        Ok(())
    }

    /// The one full swimmer solve, against the background of the known forces and the current
    /// f_A. Returns the swimmer's unknowns (tractions, then U, Ω_B, Ω_F).
    fn full_solve(&mut self, sc: &mut Scratch, eval: &dyn Evaluator) -> Vec<f64> {
        if !self.anchors.is_empty() {
            eval.point_velocities(
                &self.model.surface.mesh.nodes,
                &sc.anchors_sw,
                &sc.fa_sw,
                self.node_epsilon,
                self.model.viscosity,
                &mut sc.u_a,
            );
            for ((b, u0), ua) in sc.u_bg.iter_mut().zip(&sc.u0_swimmer).zip(&sc.u_a) {
                *b = *u0 + *ua;
            }
        } else {
            sc.u_bg.copy_from_slice(&sc.u0_swimmer);
        }
        let b = self.model.rhs_with_load(
            Some(&sc.u_bg),
            sc.rep_sw + sc.images.force,
            sc.images.torque,
            self.motor_torque,
        );
        self.stats.full += 1;
        self.operator.apply(&b)
    }

    /// What the device's sweeps need of this instant.
    fn sweep_problem<'a>(
        &'a self,
        anchors: &'a [DVec3],
        known: &'a [DVec3],
        rotation: DMat3,
    ) -> crate::backend::SweepProblem<'a> {
        crate::backend::SweepProblem {
            surface: &self.model.surface,
            anchors,
            known,
            rotation,
            surface_epsilon: self.model.epsilon,
            node_epsilon: self.node_epsilon,
            viscosity: self.model.viscosity,
        }
    }

    /// The first swimmer solve and the coupling sweeps on the evaluator's device
    /// ([`DeviceCoupling::coupling_sweeps`](crate::backend::DeviceCoupling::coupling_sweeps)), the swimmer's unknowns into `x`: None where the
    /// sweeps run here (nothing kept there, or the device declines this right-hand side).
    fn couple_on_device(
        &mut self,
        sc: &mut Scratch,
        eval: &dyn Evaluator,
        inst: &InstantState,
        x: &mut Vec<f64>,
    ) -> Option<Result<(usize, CouplingStop)>> {
        // (device_sweeps implies anchors: nothing is kept without them.)
        if !self.device_sweeps {
            return None;
        }
        // b without the anchors' flow: the device adds it from f_A.
        *x = self.model.rhs_with_load(
            Some(&sc.u0_swimmer),
            sc.rep_sw + sc.images.force,
            sc.images.torque,
            self.motor_torque,
        );
        let problem = self.sweep_problem(&sc.anchors_sw, &sc.u0_anchor, inst.rotation);
        let mut judge = StopTest::new(&self.params);
        let done = {
            let mut decide =
                |diff: f64, norm: f64| judge.after_sweep(diff, norm).map(|s| s.is_some());
            eval.device()?
                .coupling_sweeps(&problem, x, &mut sc.fa_sw, &mut decide)?
        };
        self.stats.full += 1;
        Some(done.map(|()| {
            let stop = judge.stop.expect("the sweeps end at a stop");
            let corrections = judge.iterations as u64 - 1;
            self.stats.exact += corrections;
            self.stats.device += corrections;
            (judge.iterations, stop)
        }))
    }

    /// Block Gauss–Seidel between the swimmer (unknowns `x`, corrected in place) and the
    /// anchors (f_A in the scratch), until the relative change of f_A meets the tolerance.
    /// Returns the sweeps made and why they stopped; an error at the iteration limit.
    fn couple(
        &mut self,
        sc: &mut Scratch,
        eval: &dyn Evaluator,
        rotation: DMat3,
        x: &mut [f64],
    ) -> Result<(usize, CouplingStop)> {
        let Some(solver) = &self.anchor_solver else {
            return Ok((0, CouplingStop::NoAnchors));
        };
        // A correction may leave out a part of its right-hand side this small (in norm).
        let allowed = DISCARD_FRACTION * self.params.tolerance * self.velocity_scale;
        let ns = self.model.nodes().len();
        sc.traction.resize(ns, DVec3::ZERO);
        let mut judge = StopTest::new(&self.params);
        loop {
            for (k, t) in sc.traction.iter_mut().enumerate() {
                *t = DVec3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
            }
            let anchors = AnchorSide {
                solver,
                positions: &sc.anchors_sw,
                known: &sc.u0_anchor,
                rotation,
                epsilon: self.node_epsilon,
            };
            let (diff, norm) = anchors.update(
                eval,
                &self.model,
                &sc.traction,
                &mut sc.v_anchor,
                &mut sc.fa_sw,
                &mut sc.fa_old,
                &mut self.anchor_stats,
            )?;
            if let Some(stop) = judge.after_sweep(diff, norm)? {
                return Ok((judge.iterations, stop));
            }
            // The swimmer's response to the change of f_A: from the reduced basis when it
            // holds the change's field, else exactly.
            sc.dfa.resize(sc.fa_sw.len(), DVec3::ZERO);
            for ((d, new), old) in sc.dfa.iter_mut().zip(&sc.fa_sw).zip(&sc.fa_old) {
                *d = *new - *old;
            }
            eval.point_velocities(
                &self.model.surface.mesh.nodes,
                &sc.anchors_sw,
                &sc.dfa,
                self.node_epsilon,
                self.model.viscosity,
                &mut sc.u_a,
            );
            let reduced = self
                .basis
                .as_ref()
                .is_some_and(|basis| basis.correct(&sc.u_a, allowed, x));
            if reduced {
                self.stats.reduced += 1;
            } else {
                let mut db = vec![0.0; x.len()];
                for (k, u) in sc.u_a.iter().enumerate() {
                    db[3 * k] = -u.x;
                    db[3 * k + 1] = -u.y;
                    db[3 * k + 2] = -u.z;
                }
                for (xi, d) in x.iter_mut().zip(self.operator.apply(&db)) {
                    *xi += d;
                }
                self.stats.exact += 1;
            }
        }
    }

    /// The velocity of every network node (lab frame; exactly zero at anchors): the flow of
    /// the swimmer's tractions plus that of the node forces, f_A included unless the printed
    /// reading of the paper's equation (13) is asked for.
    fn node_velocities(
        &self,
        sc: &mut Scratch,
        eval: &dyn Evaluator,
        inst: &InstantState,
        sol: &SwimmerSolution,
        out: &mut CoupledSolution,
    ) -> Result<()> {
        let n = inst.positions.len();
        let (mu, eps_n) = (self.model.viscosity, self.node_epsilon);
        let nf = sc.free.len();
        sc.surface_u.resize(nf, DVec3::ZERO);
        eval.surface_velocities(
            &sc.free_pos,
            &self.model.surface,
            &sol.traction,
            self.model.epsilon,
            mu,
            &mut sc.surface_u,
        );
        // Without f_A in their flow the free nodes' point sums came with the known ones.
        if self.anchor_flow.reaches_free_nodes() {
            sc.point_u.resize(nf, DVec3::ZERO);
            // The forces made on the device are made there again, with f_A at the anchors.
            let mut summed = false;
            if let (NodeForces::Network(net), true) = (&inst.forces, sc.forces_on_device) {
                match eval.device().and_then(|d| {
                    d.network_velocities(
                        &sc.free_pos,
                        &sc.pos_sw,
                        net,
                        Some(&sc.fa_sw),
                        eps_n,
                        mu,
                        &mut sc.point_u,
                    )
                }) {
                    Some(total) => {
                        total?;
                        summed = true;
                    }
                    None => {
                        net.on_host(
                            &sc.pos_sw,
                            &mut sc.link_force,
                            &mut sc.repulsion,
                            &mut sc.force_sw,
                        );
                    }
                }
            }
            if !summed {
                for (k, &a) in self.anchors.iter().enumerate() {
                    sc.force_sw[a] += sc.fa_sw[k];
                }
                eval.point_velocities(
                    &sc.free_pos,
                    &sc.pos_sw,
                    &sc.force_sw,
                    eps_n,
                    mu,
                    &mut sc.point_u,
                );
            }
        }
        if !sc.images.is_empty() {
            let c = self.model.centre;
            sc.relative.clear();
            sc.relative.extend(sc.free_pos.iter().map(|&p| p - c));
            sc.images.add_velocities(&sc.relative, &mut sc.surface_u);
        }
        out.node_velocity.clear();
        out.node_velocity.resize(n, DVec3::ZERO);
        for ((&k, s), p) in sc.free.iter().zip(&sc.surface_u).zip(&sc.point_u) {
            out.node_velocity[k] = inst.rotation * (*s + *p);
        }
        Ok(())
    }
}

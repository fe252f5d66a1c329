//! The linear system at one instant (SPEC §7): swimmer tractions f_S, anchor forces f_A and
//! the rigid motion (U, Ω_B, Ω_F), given the configuration and the known node forces
//! g + f_R; then the velocity of every network node.
//!
//! Fast path: the swimmer block with its constraint rows is inverted once in the swimmer frame
//! ([`SwimmerOperator`], the inverse stored blocked with low-rank far blocks); the anchor–anchor
//! block (anchors never move) is LU-factored once in the lab frame. The weak swimmer–anchor
//! coupling is resolved by block Gauss–Seidel: f_A predicted from the previous instant's
//! tractions, one full swimmer solve, then anchor updates and corrections of the tractions for
//! the change of f_A — from the reduced basis of the anchors' fields ([`AnchorBasis`]) when it
//! holds the change to a measured discard, else with the whole inverse — until the relative
//! error of f_A (the change, or the error estimated from the observed convergence) falls below
//! `tolerance`. All N×M sums run in the swimmer frame through the [`Evaluator`].
//!
//! Brute force ([`CoupledSystem::solve_dense`]): assemble the whole
//! (3N_S + 3N_A + 7)² system in the lab frame from scratch and solve it with LU. Kept for
//! tests and for `swimnet bench`.

use faer::linalg::solvers::PartialPivLu;
use faer::prelude::*;
use glam::{DMat3, DVec3};

use super::basis::{AnchorBasis, AnchorReach};
use crate::backend::{Evaluator, Targets};
use crate::bem::swimmer::{SwimmerModel, SwimmerOperator};
use crate::error::{Error, Result};
use crate::kernel::cortez2005::point_block;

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
}

impl Default for CoupledParams {
    fn default() -> Self {
        CoupledParams {
            tolerance: 1e-10,
            max_iterations: 60,
            basis_tolerance: 1e-8,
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
    pub fn reaches_free_nodes(self) -> bool {
        self == AnchorFlow::All
    }
}

/// The configuration at one instant, in the lab frame.
pub struct Instant<'a> {
    /// X.
    pub centre: DVec3,
    /// R_F: swimmer (flagellum) frame → lab.
    pub rotation: DMat3,
    /// All network node positions.
    pub positions: &'a [DVec3],
    /// g + f_R at every node (anchors: their g; f_A is solved for).
    pub node_force: &'a [DVec3],
    /// Σ f_R (enters the swimmer's force balance).
    pub repulsion_total: DVec3,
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
}

/// What the fast solve starts from and leaves for the next one: the anchor forces (lab) and
/// the swimmer's tractions (swimmer frame) of the previous instant. Empty vectors mean
/// "unknown" (zeros are used).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WarmStart {
    pub anchor_force: Vec<DVec3>,
    pub traction: Vec<DVec3>,
}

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

/// The anchor half of a Gauss–Seidel sweep.
struct AnchorSide<'a> {
    lu: &'a PartialPivLu<f64>,
    /// Anchor positions in the swimmer frame.
    positions: &'a [DVec3],
    /// Velocity at the anchors from the known node forces (swimmer frame).
    known: &'a [DVec3],
    /// R_F.
    rotation: DMat3,
}

impl AnchorSide<'_> {
    /// The anchor forces (swimmer frame, into `fa`) that hold the anchors at rest given the
    /// swimmer's tractions: A_AA f_A = −(u0 + A_AS f_S), solved in the lab frame, where A_AA
    /// was factored. Returns (|Δf_A|², |f_A|²).
    fn update(
        &self,
        eval: &dyn Evaluator,
        model: &SwimmerModel,
        traction: &[DVec3],
        scratch: &mut [DVec3],
        fa: &mut [DVec3],
    ) -> (f64, f64) {
        let r = self.rotation;
        eval.surface_velocities(
            self.positions,
            &model.surface,
            traction,
            model.epsilon,
            model.viscosity,
            scratch,
        );
        let rhs = Mat::from_fn(3 * fa.len(), 1, |i, _| {
            let v = r * (self.known[i / 3] + scratch[i / 3]);
            -v[i % 3]
        });
        let x = self.lu.solve(&rhs);
        let rt = r.transpose();
        let (mut diff, mut norm) = (0.0, 0.0);
        for (k, f) in fa.iter_mut().enumerate() {
            let new = rt * DVec3::new(x[(3 * k, 0)], x[(3 * k + 1, 0)], x[(3 * k + 2, 0)]);
            diff += (new - *f).length_squared();
            norm += new.length_squared();
            *f = new;
        }
        (diff, norm)
    }
}

/// Everything that is precomputed once per run.
pub struct CoupledSystem {
    pub model: SwimmerModel,
    operator: SwimmerOperator,
    pub motor_torque: f64,
    /// ε_N.
    pub node_epsilon: f64,
    /// Indices of the anchored nodes.
    pub anchors: Vec<usize>,
    anchor_lu: Option<PartialPivLu<f64>>,
    pub params: CoupledParams,
    /// V: the norm over the swimmer's nodes of the free Newtonian swimmer's velocity
    /// (U + ω × (x − X), ω = Ω_B on the body, Ω_B − Ω_F ê on the flagellum).
    pub velocity_scale: f64,
    /// The reduced basis of the anchors' fields (see [`CoupledSystem::build_anchor_basis`]).
    pub basis: Option<AnchorBasis>,
    pub stats: CouplingStats,
    /// Which node velocities f_A enters.
    pub anchor_flow: AnchorFlow,
    scratch: Scratch,
}

#[derive(Default)]
struct Scratch {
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
    fa_old: Vec<DVec3>,
    dfa: Vec<DVec3>,
}

/// How the coupling's swimmer solves were done, summed over a run (not checkpointed).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CouplingStats {
    /// Full solves (one per instant).
    pub full: u64,
    /// Corrections from the reduced basis.
    pub reduced: u64,
    /// Corrections applied with the whole inverse (the basis did not hold the change).
    pub exact: u64,
}

/// A correction from the reduced basis may leave out a part of its right-hand side of norm
/// up to DISCARD_FRACTION · tolerance · V, V the norm of the free Newtonian swimmer's surface
/// velocity at its nodes (the scale of the boundary condition it perturbs).
pub const DISCARD_FRACTION: f64 = 1e-2;

impl CoupledSystem {
    /// Assemble and factor the swimmer block (swimmer frame) and the anchor block (lab frame,
    /// from the anchors' positions, which never change).
    pub fn new(
        model: SwimmerModel,
        eval: &dyn Evaluator,
        motor_torque: f64,
        node_epsilon: f64,
        anchor_positions: &[DVec3],
        anchors: Vec<usize>,
        params: CoupledParams,
    ) -> Self {
        let operator = SwimmerOperator::new(&model, eval);
        let velocity_scale = operator
            .solve(&model, None, DVec3::ZERO, motor_torque)
            .map(|s| surface_velocity_norm(&model, &s))
            .unwrap_or(0.0);
        let anchor_lu = (!anchors.is_empty()).then(|| {
            let na = 3 * anchors.len();
            let mut a = vec![0.0; na * na];
            point_block(
                anchor_positions,
                anchor_positions,
                node_epsilon,
                model.viscosity,
                &mut a,
                na,
                0,
            );
            Mat::from_fn(na, na, |i, j| a[i * na + j]).partial_piv_lu()
        });
        CoupledSystem {
            model,
            operator,
            motor_torque,
            node_epsilon,
            anchors,
            anchor_lu,
            params,
            velocity_scale,
            basis: None,
            stats: CouplingStats::default(),
            anchor_flow: AnchorFlow::default(),
            scratch: Scratch::default(),
        }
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

    /// Entries of the stored swimmer inverse relative to the dense matrix.
    pub fn inverse_storage_ratio(&self) -> f64 {
        self.operator.storage_ratio()
    }

    /// The Newtonian swimmer (no network), in the swimmer frame.
    pub fn newtonian(&self) -> Result<crate::bem::swimmer::SwimmerSolution> {
        self.operator
            .solve(&self.model, None, DVec3::ZERO, self.motor_torque)
    }

    /// The fast solve, from `warm` (updated with this instant's converged values). When the
    /// previous tractions are known, the anchor forces are first predicted from them at the
    /// new configuration (half a Gauss–Seidel sweep that needs no swimmer solve).
    pub fn solve(
        &mut self,
        eval: &dyn Evaluator,
        inst: &Instant,
        warm: &mut WarmStart,
        out: &mut CoupledSolution,
    ) -> Result<()> {
        let n = inst.positions.len();
        let na = self.anchors.len();
        if warm.anchor_force.len() != na {
            warm.anchor_force = vec![DVec3::ZERO; na];
        }
        let anchor_force = &mut warm.anchor_force;
        let r = inst.rotation;
        let rt = r.transpose();
        let mu = self.model.viscosity;
        let (eps_n, eps_s) = (self.node_epsilon, self.model.epsilon);
        let ns = self.model.nodes().len();
        let sc = &mut self.scratch;
        sc.pos_sw.clear();
        sc.pos_sw
            .extend(inst.positions.iter().map(|&y| rt * (y - inst.centre)));
        sc.force_sw.clear();
        sc.force_sw.extend(inst.node_force.iter().map(|&f| rt * f));
        sc.anchors_sw.clear();
        sc.anchors_sw
            .extend(self.anchors.iter().map(|&a| sc.pos_sw[a]));
        let swimmer_nodes = &self.model.surface.mesh.nodes;
        sc.u0_swimmer.resize(ns, DVec3::ZERO);
        eval.point_velocities(
            swimmer_nodes,
            &sc.pos_sw,
            &sc.force_sw,
            eps_n,
            mu,
            &mut sc.u0_swimmer,
        );
        sc.u0_anchor.resize(na, DVec3::ZERO);
        eval.point_velocities(
            &sc.anchors_sw,
            &sc.pos_sw,
            &sc.force_sw,
            eps_n,
            mu,
            &mut sc.u0_anchor,
        );
        sc.fa_sw.clear();
        sc.fa_sw.extend(anchor_force.iter().map(|&f| rt * f));
        let rep_sw = rt * inst.repulsion_total;
        sc.u_bg.resize(ns, DVec3::ZERO);
        sc.u_a.resize(ns, DVec3::ZERO);
        sc.v_anchor.resize(na, DVec3::ZERO);
        let mut iterations = 0;
        let mut previous_change = f64::INFINITY;
        if let (Some(lu), true) = (&self.anchor_lu, warm.traction.len() == ns) {
            let anchors = AnchorSide {
                lu,
                positions: &sc.anchors_sw,
                known: &sc.u0_anchor,
                rotation: r,
            };
            anchors.update(
                eval,
                &self.model,
                &warm.traction,
                &mut sc.v_anchor,
                &mut sc.fa_sw,
            );
        }
        // The one full solve: the background from the known forces and the predicted f_A.
        if na > 0 {
            eval.point_velocities(
                swimmer_nodes,
                &sc.anchors_sw,
                &sc.fa_sw,
                eps_n,
                mu,
                &mut sc.u_a,
            );
            for ((b, u0), ua) in sc.u_bg.iter_mut().zip(&sc.u0_swimmer).zip(&sc.u_a) {
                *b = *u0 + *ua;
            }
        } else {
            sc.u_bg.copy_from_slice(&sc.u0_swimmer);
        }
        let b = self.model.rhs(Some(&sc.u_bg), rep_sw, self.motor_torque);
        // A correction may leave out a part of its right-hand side this small (in norm).
        let allowed = DISCARD_FRACTION * self.params.tolerance * self.velocity_scale;
        let mut x = self.operator.apply(&b);
        self.stats.full += 1;
        sc.traction.resize(ns, DVec3::ZERO);
        while let Some(lu) = &self.anchor_lu {
            iterations += 1;
            for (k, t) in sc.traction.iter_mut().enumerate() {
                *t = DVec3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
            }
            let anchors = AnchorSide {
                lu,
                positions: &sc.anchors_sw,
                known: &sc.u0_anchor,
                rotation: r,
            };
            sc.fa_old.clone_from(&sc.fa_sw);
            let (diff, norm) = anchors.update(
                eval,
                &self.model,
                &sc.traction,
                &mut sc.v_anchor,
                &mut sc.fa_sw,
            );
            if !(diff.is_finite() && norm.is_finite()) {
                return Err(Error::Solve("the anchor forces are not finite".into()));
            }
            let change = (diff / norm.max(1e-300)).sqrt();
            if change <= self.params.tolerance {
                break;
            }
            // Linear convergence with ratio ρ: the error left is about ρ/(1−ρ) · change.
            let ratio = change / previous_change;
            if iterations >= 2
                && ratio < 0.5
                && change * ratio / (1.0 - ratio) <= self.params.tolerance
            {
                break;
            }
            // Round-off floor: the change has stopped falling, within 1000× the tolerance.
            if iterations >= 3 && ratio >= 0.5 && change <= 1e3 * self.params.tolerance {
                break;
            }
            previous_change = change;
            if iterations >= self.params.max_iterations {
                return Err(Error::Solve(format!(
                    "the swimmer–anchor coupling did not converge in {} iterations (relative change {:.3e})",
                    iterations, change
                )));
            }
            // The swimmer's response to the change of f_A: from the reduced basis when it
            // holds the change's field, else exactly.
            sc.dfa.resize(na, DVec3::ZERO);
            for ((d, new), old) in sc.dfa.iter_mut().zip(&sc.fa_sw).zip(&sc.fa_old) {
                *d = *new - *old;
            }
            eval.point_velocities(
                swimmer_nodes,
                &sc.anchors_sw,
                &sc.dfa,
                eps_n,
                mu,
                &mut sc.u_a,
            );
            let reduced = self
                .basis
                .as_ref()
                .is_some_and(|basis| basis.correct(&sc.u_a, allowed, &mut x));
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
        let sol = self.model.unpack(&x)?;
        for (a, f) in anchor_force.iter_mut().zip(&sc.fa_sw) {
            *a = r * *f;
        }
        // Velocities of the free nodes: the swimmer's tractions plus the node forces, f_A
        // included unless the printed reading of the paper's equation (13) is asked for.
        if self.anchor_flow.reaches_free_nodes() {
            for (k, &a) in self.anchors.iter().enumerate() {
                sc.force_sw[a] += sc.fa_sw[k];
            }
        }
        // Only the free nodes: the anchors are at rest by construction.
        if sc.free.len() + na != n {
            let mut anchored = vec![false; n];
            for &a in &self.anchors {
                anchored[a] = true;
            }
            sc.free.clear();
            sc.free.extend((0..n).filter(|&k| !anchored[k]));
        }
        sc.free_pos.clear();
        sc.free_pos.extend(sc.free.iter().map(|&k| sc.pos_sw[k]));
        let nf = sc.free.len();
        sc.surface_u.resize(nf, DVec3::ZERO);
        eval.surface_velocities(
            &sc.free_pos,
            &self.model.surface,
            &sol.traction,
            eps_s,
            mu,
            &mut sc.surface_u,
        );
        sc.point_u.resize(nf, DVec3::ZERO);
        eval.point_velocities(
            &sc.free_pos,
            &sc.pos_sw,
            &sc.force_sw,
            eps_n,
            mu,
            &mut sc.point_u,
        );
        out.node_velocity.clear();
        out.node_velocity.resize(n, DVec3::ZERO);
        for ((&k, s), p) in sc.free.iter().zip(&sc.surface_u).zip(&sc.point_u) {
            out.node_velocity[k] = r * (*s + *p);
        }
        out.velocity = r * sol.velocity;
        out.body_rate = r * sol.body_rate;
        out.motor_rate = sol.motor_rate;
        out.anchor_force.clear();
        out.anchor_force.extend_from_slice(anchor_force);
        warm.traction.clear();
        warm.traction.extend_from_slice(&sol.traction);
        out.traction = sol.traction;
        out.iterations = iterations;
        Ok(())
    }

    /// Brute force: the whole system assembled in the lab frame and solved densely. Returns
    /// the solution and the residual velocity at the anchors (max |u|) for checking.
    pub fn solve_dense(
        &self,
        eval: &dyn Evaluator,
        inst: &Instant,
    ) -> Result<(CoupledSolution, f64)> {
        let lab = self.model.transformed(inst.rotation, inst.centre);
        let mu = lab.viscosity;
        let (eps_n, eps_s) = (self.node_epsilon, lab.epsilon);
        let ns = lab.nodes().len();
        let na = self.anchors.len();
        let (s3, a3) = (3 * ns, 3 * na);
        let d = s3 + a3 + 7;
        let sw = lab.assemble_system(eval);
        let ds = lab.dim();
        let map = |i: usize| if i < s3 { i } else { i + a3 };
        let mut m = vec![0.0; d * d];
        for i in 0..ds {
            let row = &mut m[map(i) * d..(map(i) + 1) * d];
            for j in 0..ds {
                row[map(j)] = sw[i * ds + j];
            }
        }
        drop(sw);
        let anchors_lab: Vec<DVec3> = self.anchors.iter().map(|&a| inst.positions[a]).collect();
        // A_SA: swimmer rows, anchor columns; A_AA; A_AS: anchor rows, swimmer columns.
        point_block(lab.nodes(), &anchors_lab, eps_n, mu, &mut m, d, s3);
        point_block(
            &anchors_lab,
            &anchors_lab,
            eps_n,
            mu,
            &mut m[s3 * d..],
            d,
            s3,
        );
        eval.assemble(
            Targets::Points(&anchors_lab),
            &lab.surface,
            eps_s,
            mu,
            &mut m[s3 * d..],
            d,
        );
        let mut u0s = vec![DVec3::ZERO; ns];
        eval.point_velocities(
            lab.nodes(),
            inst.positions,
            inst.node_force,
            eps_n,
            mu,
            &mut u0s,
        );
        let mut u0a = vec![DVec3::ZERO; na];
        eval.point_velocities(
            &anchors_lab,
            inst.positions,
            inst.node_force,
            eps_n,
            mu,
            &mut u0a,
        );
        let sw_rhs = lab.rhs(Some(&u0s), inst.repulsion_total, self.motor_torque);
        let mut b = vec![0.0; d];
        for i in 0..ds {
            b[map(i)] = sw_rhs[i];
        }
        for (k, u) in u0a.iter().enumerate() {
            for c in 0..3 {
                b[s3 + 3 * k + c] = -u[c];
            }
        }
        let mm = Mat::from_fn(d, d, |i, j| m[i * d + j]);
        drop(m);
        let x = mm.partial_piv_lu().solve(&Mat::from_fn(d, 1, |i, _| b[i]));
        let v = |i: usize| DVec3::new(x[(i, 0)], x[(i + 1, 0)], x[(i + 2, 0)]);
        let traction_lab: Vec<DVec3> = (0..ns).map(|k| v(3 * k)).collect();
        let anchor_force: Vec<DVec3> = (0..na).map(|k| v(s3 + 3 * k)).collect();
        if traction_lab
            .iter()
            .chain(&anchor_force)
            .any(|f| !f.is_finite())
        {
            return Err(Error::Solve(
                "the dense system gave non-finite values".into(),
            ));
        }
        let mut forces = inst.node_force.to_vec();
        for (k, &a) in self.anchors.iter().enumerate() {
            forces[a] += anchor_force[k];
        }
        let n = inst.positions.len();
        let mut us = vec![DVec3::ZERO; n];
        eval.surface_velocities(
            inst.positions,
            &lab.surface,
            &traction_lab,
            eps_s,
            mu,
            &mut us,
        );
        let mut up = vec![DVec3::ZERO; n];
        eval.point_velocities(inst.positions, inst.positions, &forces, eps_n, mu, &mut up);
        let mut node_velocity: Vec<DVec3> = us.iter().zip(&up).map(|(a, b)| *a + *b).collect();
        let residual = self
            .anchors
            .iter()
            .map(|&a| node_velocity[a].length())
            .fold(0.0, f64::max);
        if !self.anchor_flow.reaches_free_nodes() {
            // The printed reading: free nodes without f_A (summed afresh, not subtracted).
            let mut up = vec![DVec3::ZERO; n];
            eval.point_velocities(
                inst.positions,
                inst.positions,
                inst.node_force,
                eps_n,
                mu,
                &mut up,
            );
            node_velocity = us.iter().zip(&up).map(|(a, b)| *a + *b).collect();
        }
        for &a in &self.anchors {
            node_velocity[a] = DVec3::ZERO;
        }
        let rt = inst.rotation.transpose();
        Ok((
            CoupledSolution {
                velocity: v(s3 + a3),
                body_rate: v(s3 + a3 + 3),
                motor_rate: x[(s3 + a3 + 6, 0)],
                node_velocity,
                anchor_force,
                traction: traction_lab.iter().map(|&f| rt * f).collect(),
                iterations: 0,
            },
            residual,
        ))
    }
}

//! The brute-force reference of the coupled solve: the whole (3N_S + 3N_A + 7)² system
//! assembled in the lab frame from scratch and solved with LU (tests, `swimnet bench`).

use faer::prelude::*;
use glam::DVec3;

use super::{CoupledSolution, CoupledSystem, InstantState};
use crate::backend::{Evaluator, Targets};
use crate::error::{Error, Result};
use crate::kernel::cortez2005::point_block;

impl CoupledSystem {
    /// Brute force: the whole system assembled in the lab frame and solved densely. Returns
    /// the solution and the residual velocity at the anchors (max |u|) for checking.
    pub fn solve_dense(
        &self,
        eval: &dyn Evaluator,
        inst: &InstantState,
    ) -> Result<(CoupledSolution, f64)> {
        let lab = self.model.transformed(inst.rotation, inst.centre);
        let (node_force, repulsion_total) = inst.host_forces();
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
            &node_force,
            eps_n,
            mu,
            &mut u0s,
        );
        let mut u0a = vec![DVec3::ZERO; na];
        eval.point_velocities(
            &anchors_lab,
            inst.positions,
            &node_force,
            eps_n,
            mu,
            &mut u0a,
        );
        // body_flow = "sphere": the images of the known forces near the body (lab axes, about
        // the centre), at the swimmer's nodes, the anchors and every node.
        let images = match &self.sphere_images {
            None => super::NodeImages::default(),
            Some(images) => {
                let rel: Vec<DVec3> = inst.positions.iter().map(|&p| p - inst.centre).collect();
                let anchors = &self.anchors;
                images.reflect(&rel, &node_force, |k| anchors.binary_search(&k).is_ok())?
            }
        };
        let relative =
            |pts: &[DVec3]| -> Vec<DVec3> { pts.iter().map(|&p| p - inst.centre).collect() };
        images.add_velocities(&relative(lab.nodes()), &mut u0s);
        images.add_velocities(&relative(&anchors_lab), &mut u0a);
        let sw_rhs = lab.rhs_with_load(
            Some(&u0s),
            repulsion_total + images.force,
            images.torque,
            self.motor_torque,
        );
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
        let mut forces = node_force.to_vec();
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
        images.add_velocities(&relative(inst.positions), &mut us);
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
                &node_force,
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
                stop: None,
            },
            residual,
        ))
    }
}

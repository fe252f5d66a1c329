//! The free-swimming problem (SPEC §3, §7): a rigid sphere (body) and a rigid helical tube
//! (flagellum) turned against each other by a motor torque τ, force- and torque-free.
//!
//! Unknowns: nodal tractions f (3N), U, Ω_B (lab frame) and Ω_F (rotation rate of the
//! flagellum relative to the body about ê). Equations, with r = x − X:
//!
//! ```text
//! Σ A f − U − Ω_B × r                 = −u_bg(x)     x on B   (3 per node)
//! Σ A f − U − Ω_B × r + Ω_F ê × r     = −u_bg(x)     x on F
//! Σ_n w_n f_n                         = −Σ_i f_R(y_i)           (force-free)
//! Σ_n (m_n − w_n X) × f_n             = 0                       (torque-free)
//! ê · Σ_{n∈F} (m_n − w_n X) × f_n     = −τ                      (motor)
//! ```
//!
//! u_bg is the velocity that other forces in the fluid (the network) induce at the swimmer's
//! nodes. The sign of the motor row makes the left-handed flagellum of [`crate::mesh::helix`]
//! turn clockwise about +x seen from behind... that is, about −ê relative to the body
//! (Ω_F > 0), which pushes the swimmer body-first along +x.
//!
//! The body's surface nodes are fixed to the flagellum's frame (the body is a sphere centred
//! on the axis, so its surface is the same set of points at every phase): the whole matrix is
//! constant in the swimmer frame and is assembled and factored once ([`SwimmerOperator`]).

use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;
use glam::{DMat3, DVec3};
use serde::Serialize;

use super::blocked::BlockedMatrix;
use super::rigid::to_mat;
use super::Surface;
use crate::backend::{Evaluator, Targets};
use crate::error::{Error, Result};
use crate::mesh::{Mesh, NodalWeights};

/// Sign of the motor row: ê·(torque of the flagellum on the fluid) = MOTOR_SIGN · τ.
pub(crate) const MOTOR_SIGN: f64 = -1.0;

/// The swimmer's geometry prepared for the solve, in the swimmer frame.
#[derive(Clone, Debug)]
pub struct SwimmerModel {
    pub surface: Surface,
    pub n_body_nodes: usize,
    pub n_body_elements: usize,
    /// X, the body centre.
    pub centre: DVec3,
    /// ê, the flagellar axis (unit).
    pub axis: DVec3,
    pub weights: NodalWeights,
    pub epsilon: f64,
    pub viscosity: f64,
}

impl SwimmerModel {
    /// Body mesh first, then the flagellum mesh.
    pub fn new(
        body: &Mesh,
        flagellum: &Mesh,
        centre: DVec3,
        axis: DVec3,
        epsilon: f64,
        viscosity: f64,
        quad: crate::quadrature::QuadParams,
    ) -> Self {
        let mut mesh = body.clone();
        mesh.append(flagellum);
        let weights = mesh.nodal_weights();
        SwimmerModel {
            surface: Surface::new(mesh, quad),
            n_body_nodes: body.nodes.len(),
            n_body_elements: body.elements.len(),
            centre,
            axis: axis.normalize(),
            weights,
            epsilon,
            viscosity,
        }
    }

    pub fn nodes(&self) -> &[DVec3] {
        &self.surface.mesh.nodes
    }

    /// Number of unknowns (3N + 7).
    pub fn dim(&self) -> usize {
        3 * self.nodes().len() + 7
    }

    /// The same swimmer turned by `rot` about its centre and moved to `centre` (for tests and
    /// the brute-force path).
    pub fn transformed(&self, rot: DMat3, centre: DVec3) -> SwimmerModel {
        let x0 = self.centre;
        let mesh = self.surface.mesh.mapped(|p| centre + rot * (p - x0));
        let weights = mesh.nodal_weights();
        SwimmerModel {
            surface: Surface::new(mesh, self.surface.params),
            n_body_nodes: self.n_body_nodes,
            n_body_elements: self.n_body_elements,
            centre,
            axis: rot * self.axis,
            weights,
            epsilon: self.epsilon,
            viscosity: self.viscosity,
        }
    }

    /// The full (3N + 7)² system, row-major.
    pub fn assemble_system(&self, eval: &dyn Evaluator) -> Vec<f64> {
        let nodes = self.nodes();
        let nn = nodes.len();
        let n3 = 3 * nn;
        let d = self.dim();
        let mut a = vec![0.0; d * d];
        eval.assemble(
            Targets::SurfaceNodes,
            &self.surface,
            self.epsilon,
            self.viscosity,
            &mut a[..n3 * d],
            d,
        );
        let e = self.axis;
        for (i, &x) in nodes.iter().enumerate() {
            let r = x - self.centre;
            // (Ω × r)_a = Σ_b C_ab Ω_b
            let c = [[0.0, r.z, -r.y], [-r.z, 0.0, r.x], [r.y, -r.x, 0.0]];
            let exr = e.cross(r);
            for a_ in 0..3 {
                let row = &mut a[(3 * i + a_) * d..(3 * i + a_ + 1) * d];
                row[n3 + a_] = -1.0;
                for b in 0..3 {
                    row[n3 + 3 + b] = -c[a_][b];
                }
                if i >= self.n_body_nodes {
                    row[n3 + 6] = exr[a_];
                }
            }
        }
        for (i, (&w, &m)) in self
            .weights
            .weight
            .iter()
            .zip(&self.weights.moment)
            .enumerate()
        {
            let mu = m - self.centre * w;
            // (μ × f)_a = Σ_b D_ab f_b
            let dm = [[0.0, -mu.z, mu.y], [mu.z, 0.0, -mu.x], [-mu.y, mu.x, 0.0]];
            for a_ in 0..3 {
                a[(n3 + a_) * d + 3 * i + a_] = w;
                for b in 0..3 {
                    a[(n3 + 3 + a_) * d + 3 * i + b] = dm[a_][b];
                }
            }
            if i >= self.n_body_nodes {
                let exm = e.cross(mu);
                for b in 0..3 {
                    a[(n3 + 6) * d + 3 * i + b] = exm[b];
                }
            }
        }
        a
    }

    /// The right-hand side for a background velocity at the nodes (or none), the total
    /// repulsion force on the network nodes and the motor torque τ.
    pub fn rhs(
        &self,
        background: Option<&[DVec3]>,
        repulsion: DVec3,
        motor_torque: f64,
    ) -> Vec<f64> {
        self.rhs_with_load(background, repulsion, DVec3::ZERO, motor_torque)
    }

    /// As [`SwimmerModel::rhs`] with a body load besides the nodal tractions: `force` (the
    /// repulsion and any other force the body exerts on the fluid beyond its tractions) and
    /// `torque` about X (the exact sphere's images, `network.contact.body_flow = "sphere"`).
    pub(crate) fn rhs_with_load(
        &self,
        background: Option<&[DVec3]>,
        force: DVec3,
        torque: DVec3,
        motor_torque: f64,
    ) -> Vec<f64> {
        let nn = self.nodes().len();
        let mut b = vec![0.0; self.dim()];
        if let Some(bg) = background {
            for (i, u) in bg.iter().enumerate() {
                b[3 * i] = -u.x;
                b[3 * i + 1] = -u.y;
                b[3 * i + 2] = -u.z;
            }
        }
        for k in 0..3 {
            b[3 * nn + k] = -force[k];
            b[3 * nn + 3 + k] = -torque[k];
        }
        b[3 * nn + 6] = MOTOR_SIGN * motor_torque;
        b
    }

    /// The solution vector (tractions, U, Ω_B, Ω_F) as a [`SwimmerSolution`]; an error if any
    /// value is not finite.
    pub(crate) fn unpack(&self, x: &[f64]) -> Result<SwimmerSolution> {
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::Solve(
                "the swimmer system gave non-finite values (singular matrix?)".into(),
            ));
        }
        let nn = self.nodes().len();
        let v = |i: usize| DVec3::new(x[i], x[i + 1], x[i + 2]);
        Ok(SwimmerSolution {
            traction: (0..nn).map(|i| v(3 * i)).collect(),
            velocity: v(3 * nn),
            body_rate: v(3 * nn + 3),
            motor_rate: x[3 * nn + 6],
        })
    }

    /// Brute force: assemble and solve the whole system afresh with full pivoting.
    pub fn solve_dense(
        &self,
        eval: &dyn Evaluator,
        background: Option<&[DVec3]>,
        repulsion: DVec3,
        motor_torque: f64,
    ) -> Result<SwimmerSolution> {
        let d = self.dim();
        let a = to_mat(&self.assemble_system(eval), d, d, d);
        let b = self.rhs(background, repulsion, motor_torque);
        let bm = Mat::from_fn(d, 1, |i, _| b[i]);
        let x = a.full_piv_lu().solve(&bm);
        let xs: Vec<f64> = (0..d).map(|i| x[(i, 0)]).collect();
        self.unpack(&xs)
    }
}

/// Tractions and rigid motion of the swimmer at one instant.
#[derive(Clone, Debug)]
pub struct SwimmerSolution {
    pub traction: Vec<DVec3>,
    /// U, μm/s.
    pub velocity: DVec3,
    /// Ω_B, rad/s.
    pub body_rate: DVec3,
    /// Ω_F, rad/s (flagellum relative to body, about −ê... positive when the motor turns as
    /// for body-first swimming).
    pub motor_rate: f64,
}

impl SwimmerSolution {
    /// The same solution seen in a frame turned by `rot`.
    pub fn rotated(&self, rot: DMat3) -> SwimmerSolution {
        SwimmerSolution {
            traction: self.traction.iter().map(|&f| rot * f).collect(),
            velocity: rot * self.velocity,
            body_rate: rot * self.body_rate,
            motor_rate: self.motor_rate,
        }
    }
}

/// The swimmer system assembled once in the swimmer frame and inverted (LU with partial
/// pivoting, then the explicit inverse), the inverse stored as a [`BlockedMatrix`] over
/// slabs of nodes across the swimmer's axis. Applying it is one matrix–vector product, which
/// is memory-bound: for the default 5335² system on two cores about 12 ms with the dense
/// inverse and about half that blocked, against 21–28 ms for the two triangular solves with
/// the LU factors. The inverse also gives, in one product, the responses of the reduced
/// basis of the coupling ([`crate::solve::AnchorBasis`]). Setting it up costs about 5 s more
/// than the factorization alone, once per run.
pub struct SwimmerOperator {
    inverse: BlockedMatrix,
    dim: usize,
}

/// Nodes per slab of the blocked inverse.
const SLAB_NODES: usize = 222;
/// Relative truncation of its low-rank blocks.
const BLOCK_TOLERANCE: f64 = 1e-14;

impl SwimmerOperator {
    pub fn new(model: &SwimmerModel, eval: &dyn Evaluator) -> Self {
        Self::with_inverse(model, eval).0
    }

    /// The operator and the dense inverse it was made from (for a device that applies it).
    pub(crate) fn with_inverse(model: &SwimmerModel, eval: &dyn Evaluator) -> (Self, Mat<f64>) {
        let d = model.dim();
        let a = to_mat(&model.assemble_system(eval), d, d, d);
        let inverse = a.partial_piv_lu().inverse();
        drop(a);
        // Slabs of nodes along the axis (three unknowns each), then the 7 constraint rows.
        let nodes = model.nodes();
        let axis = model.axis.normalize();
        let mut order: Vec<usize> = (0..nodes.len()).collect();
        order.sort_by(|&i, &j| nodes[i].dot(axis).total_cmp(&nodes[j].dot(axis)));
        let slabs = (nodes.len() as f64 / SLAB_NODES as f64).round().max(1.0) as usize;
        let per = nodes.len().div_ceil(slabs).max(1);
        let mut clusters: Vec<Vec<usize>> = order
            .chunks(per)
            .map(|c| {
                c.iter()
                    .flat_map(|&k| [3 * k, 3 * k + 1, 3 * k + 2])
                    .collect()
            })
            .collect();
        clusters.push((3 * nodes.len()..d).collect());
        let operator = SwimmerOperator {
            inverse: BlockedMatrix::new(inverse.as_ref(), &clusters, BLOCK_TOLERANCE),
            dim: d,
        };
        (operator, inverse)
    }

    /// The order of the system (3N + 7).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Entries of the stored inverse relative to the dense one.
    pub(crate) fn storage_ratio(&self) -> f64 {
        self.inverse.storage_ratio()
    }

    /// x = A⁻¹ b (swimmer frame).
    pub fn apply(&self, b: &[f64]) -> Vec<f64> {
        assert_eq!(b.len(), self.dim, "right-hand side of the swimmer system");
        self.inverse.apply(b)
    }

    /// A⁻¹ B for several right-hand sides at once (columns of `b`, dim × k).
    pub(crate) fn apply_many(&self, b: MatRef<'_, f64>) -> Mat<f64> {
        assert_eq!(
            b.nrows(),
            self.dim,
            "right-hand sides of the swimmer system"
        );
        self.inverse.apply_many(b)
    }

    /// Solve with the inverted matrix (inputs in the swimmer frame).
    pub fn solve(
        &self,
        model: &SwimmerModel,
        background: Option<&[DVec3]>,
        repulsion: DVec3,
        motor_torque: f64,
    ) -> Result<SwimmerSolution> {
        let b = model.rhs(background, repulsion, motor_torque);
        model.unpack(&self.apply(&b))
    }
}

/// Long-time averages of the free swimmer's motion. In the swimmer frame U, Ω_B and Ω_F are
/// constant, so in the lab the swimmer frame turns steadily with the flagellum's angular
/// velocity ω_F = Ω_B − Ω_F ê and the swimmer moves on a helix about ω̂ = ω_F/|ω_F|. Averaged
/// over that motion, ū = (U·ω̂) ω̂ and Ω̄_B = (Ω_B·ω̂) ω̂.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct NewtonianMetrics {
    /// |ū|, μm/s.
    pub speed_um_s: f64,
    /// |Ω̄_B|/2π, Hz.
    pub body_hz: f64,
    /// Ω_F/2π, Hz.
    pub motor_hz: f64,
    /// ψ = 6πμR_S|ū|² / (τ Ω_F).
    pub efficiency: f64,
    /// ū/|ū| at t = 0 (swimmer frame = lab frame).
    pub direction: [f64; 3],
    /// T_B = 2π/|Ω̄_B|, s.
    pub body_period_s: f64,
}

pub fn newtonian_metrics(
    model: &SwimmerModel,
    sol: &SwimmerSolution,
    body_radius: f64,
    motor_torque: f64,
) -> NewtonianMetrics {
    let wf = sol.body_rate - model.axis * sol.motor_rate;
    let w_hat = wf.normalize();
    let u_par = sol.velocity.dot(w_hat);
    let ob = sol.body_rate.dot(w_hat).abs();
    let two_pi = 2.0 * std::f64::consts::PI;
    let dir = w_hat * u_par.signum();
    NewtonianMetrics {
        speed_um_s: u_par.abs(),
        body_hz: ob / two_pi,
        motor_hz: sol.motor_rate / two_pi,
        efficiency: 6.0 * std::f64::consts::PI * model.viscosity * body_radius * u_par * u_par
            / (motor_torque * sol.motor_rate),
        direction: dir.to_array(),
        body_period_s: two_pi / ob,
    }
}

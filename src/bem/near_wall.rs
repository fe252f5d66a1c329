//! The near-wall validation suite of the body mesh (docs/results.md, "Near the body: the
//! validation suite"): a sphere held fixed, meshed as the swimmer's body is, against exact
//! answers.
//!
//! - T1, quadrature alone: the exact traction of a translating sphere (3μU/2a, uniform) and
//!   of a rotating one (3μ Ω × n̂) through the single layer, at targets close above a vertex,
//!   an edge's midpoint and an element's centroid, against the exact flows
//!   (u = (3a/4r)(I + r̂r̂)U + (a³/4r³)(I − 3r̂r̂)U; u = (a³/r³) Ω × x);
//! - T2, the solve: the same with the traction the collocation solve finds;
//! - T3, a regularized network node (ε_N) pushed on the sphere: its self-mobility, the force
//!   and torque the sphere exerts, against the exact reflection
//!   ([`super::sphere_reflection`]), and their ripple as the mesh turns under the node.

use faer::linalg::solvers::PartialPivLu;
use faer::prelude::*;
use glam::DVec3;

use super::sphere_reflection::SphereReflection;
use super::Surface;
use crate::backend::{Evaluator, Targets};
use crate::error::{Error, Result};
use crate::kernel::cortez2005::{apply, prefactor};
use crate::mesh::sphere::sphere;
use crate::mesh::{Mesh, NodalWeights};
use crate::quadrature::QuadParams;

/// Where over the mesh a target sits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Site {
    Vertex,
    EdgeMidpoint,
    Centroid,
}

impl Site {
    pub const ALL: [Site; 3] = [Site::Vertex, Site::EdgeMidpoint, Site::Centroid];
    pub fn name(self) -> &'static str {
        match self {
            Site::Vertex => "vertex",
            Site::EdgeMidpoint => "edge midpoint",
            Site::Centroid => "centroid",
        }
    }
}

/// The exact flow of a sphere of radius a at the origin translating with U (outside; U on
/// and inside the surface).
pub fn translating_flow(x: DVec3, u: DVec3, a: f64) -> DVec3 {
    let r = x.length();
    if r <= a {
        return u;
    }
    let n = x / r;
    let un = n * n.dot(u);
    (u + un) * (0.75 * a / r) + (u - un * 3.0) * (0.25 * (a / r).powi(3))
}

/// The exact flow of a sphere of radius a at the origin rotating with Ω.
pub fn rotating_flow(x: DVec3, omega: DVec3, a: f64) -> DVec3 {
    let r = x.length();
    let k = if r <= a { 1.0 } else { (a / r).powi(3) };
    omega.cross(x) * k
}

/// A sphere at the origin meshed as the body is, held fixed: its single-layer matrix at
/// its nodes, factored.
pub struct FixedSphere {
    pub surface: Surface,
    pub weights: NodalWeights,
    pub radius: f64,
    pub epsilon: f64,
    pub viscosity: f64,
    lu: PartialPivLu<f64>,
}

impl FixedSphere {
    pub fn new(
        radius: f64,
        vertices: usize,
        epsilon: f64,
        viscosity: f64,
        quad: QuadParams,
        eval: &dyn Evaluator,
    ) -> Result<Self> {
        let mesh = sphere(radius, vertices, DVec3::ZERO)?;
        Self::from_mesh(mesh, radius, epsilon, viscosity, quad, eval)
    }

    /// The same for a given mesh of the sphere of radius `radius` about the origin (e.g. one
    /// graded under a node, `mesh::sphere::graded`).
    pub fn from_mesh(
        mesh: Mesh,
        radius: f64,
        epsilon: f64,
        viscosity: f64,
        quad: QuadParams,
        eval: &dyn Evaluator,
    ) -> Result<Self> {
        if let Some(x) = mesh
            .nodes
            .iter()
            .find(|x| (x.length() - radius).abs() > 1e-9 * radius)
        {
            return Err(Error::mesh(
                "fixed sphere",
                format!("node {x} is not on the sphere of radius {radius} μm about the origin"),
            ));
        }
        let weights = mesh.nodal_weights();
        let surface = Surface::new(mesh, quad);
        let n = 3 * surface.mesh.nodes.len();
        let mut buf = vec![0.0; n * n];
        eval.assemble(
            Targets::SurfaceNodes,
            &surface,
            epsilon,
            viscosity,
            &mut buf,
            n,
        );
        let a = super::rigid::to_mat(&buf, n, n, n);
        drop(buf);
        let lu = a.partial_piv_lu();
        Ok(FixedSphere {
            surface,
            weights,
            radius,
            epsilon,
            viscosity,
            lu,
        })
    }

    pub fn nodes(&self) -> &[DVec3] {
        &self.surface.mesh.nodes
    }

    /// The traction whose single layer is `velocity` at every node.
    pub fn traction_for(&self, velocity: &[DVec3]) -> Result<Vec<DVec3>> {
        let b = Mat::from_fn(3 * velocity.len(), 1, |r, _| velocity[r / 3][r % 3]);
        let x = self.lu.solve(&b);
        let out: Vec<DVec3> = (0..velocity.len())
            .map(|i| DVec3::new(x[(3 * i, 0)], x[(3 * i + 1, 0)], x[(3 * i + 2, 0)]))
            .collect();
        if out.iter().any(|v| !v.is_finite()) {
            return Err(Error::Solve(
                "the fixed sphere's traction is not finite".into(),
            ));
        }
        Ok(out)
    }

    /// The single layer of a nodal traction at points off the nodes.
    pub(crate) fn velocity_at(
        &self,
        eval: &dyn Evaluator,
        density: &[DVec3],
        x: &[DVec3],
    ) -> Vec<DVec3> {
        let mut out = vec![DVec3::ZERO; x.len()];
        eval.surface_velocities(
            x,
            &self.surface,
            density,
            self.epsilon,
            self.viscosity,
            &mut out,
        );
        out
    }

    /// T1's exact nodal tractions: of the sphere translating with U (3μU/2a, uniform) and
    /// rotating with Ω (3μ Ω × n̂), the traction it exerts on the fluid.
    pub fn translating_traction(&self, u: DVec3) -> Vec<DVec3> {
        vec![u * (1.5 * self.viscosity / self.radius); self.nodes().len()]
    }

    pub fn rotating_traction(&self, omega: DVec3) -> Vec<DVec3> {
        self.nodes()
            .iter()
            .map(|x| omega.cross(x.normalize()) * (3.0 * self.viscosity))
            .collect()
    }

    /// T1/T2: the worst error, over the three sites of the element nearest `near`, of the
    /// single layer of `density` against `exact`, relative to `scale`, at each of `heights`
    /// above the surface.
    pub fn velocity_errors(
        &self,
        eval: &dyn Evaluator,
        density: &[DVec3],
        exact: impl Fn(DVec3) -> DVec3,
        scale: f64,
        near: DVec3,
        heights: &[f64],
    ) -> Vec<f64> {
        let pts: Vec<DVec3> = Site::ALL
            .iter()
            .flat_map(|&site| {
                let (n, _) = self.site(site, near);
                heights.iter().map(move |h| n * (self.radius + h))
            })
            .collect();
        let got = self.velocity_at(eval, density, &pts);
        let mut worst = vec![0.0f64; heights.len()];
        for (k, (g, p)) in got.iter().zip(&pts).enumerate() {
            let e = (*g - exact(*p)).length() / scale;
            worst[k % heights.len()] = worst[k % heights.len()].max(e);
        }
        worst
    }

    /// ∮ g dS and ∮ x × g dS of a nodal traction.
    pub fn force_torque(&self, density: &[DVec3]) -> (DVec3, DVec3) {
        let mut f = DVec3::ZERO;
        let mut t = DVec3::ZERO;
        for (i, g) in density.iter().enumerate() {
            f += *g * self.weights.weight[i];
            t += self.weights.moment[i].cross(*g);
        }
        (f, t)
    }

    /// The unit direction of a site of the kind asked for, on the element nearest to `near`
    /// (a direction), and a unit tangent there.
    pub fn site(&self, kind: Site, near: DVec3) -> (DVec3, DVec3) {
        let near = near.normalize();
        let mesh = &self.surface.mesh;
        let e = (0..mesh.elements.len())
            .min_by(|&i, &j| {
                let di = (self.surface.centres[i].normalize() - near).length();
                let dj = (self.surface.centres[j].normalize() - near).length();
                di.total_cmp(&dj)
            })
            .expect("a sphere mesh has elements");
        let el = &mesh.elements[e];
        let p = match kind {
            Site::Vertex => mesh.nodes[el[0]],
            Site::EdgeMidpoint => mesh.nodes[el[3]],
            Site::Centroid => self.surface.geoms[e].eval(1.0 / 3.0, 1.0 / 3.0).0,
        };
        let n = p.normalize();
        let t = n.cross(DVec3::X);
        let t = if t.length() < 1e-6 {
            n.any_orthonormal_vector()
        } else {
            t.normalize()
        };
        (n, t)
    }

    /// T3 by the mesh: a force `force` with blob `node_epsilon` at `y`; the node's velocity
    /// (its own Stokeslet included), and the force and torque the sphere exerts on the fluid.
    pub fn pressed_node(
        &self,
        eval: &dyn Evaluator,
        y: DVec3,
        force: DVec3,
        node_epsilon: f64,
    ) -> Result<(DVec3, DVec3, DVec3)> {
        let c = prefactor(self.viscosity);
        let e2 = node_epsilon * node_epsilon;
        let data: Vec<DVec3> = self
            .nodes()
            .iter()
            .map(|&x| -apply(x - y, force, e2) * c)
            .collect();
        let g = self.traction_for(&data)?;
        let u = self.velocity_at(eval, &g, &[y])[0] + apply(DVec3::ZERO, force, e2) * c;
        let (f, t) = self.force_torque(&g);
        Ok((u, f, t))
    }
}

/// T3's errors at one gap, the worst over the three sites of the element nearest a direction:
/// relative errors of the normal and tangential self-mobility (`normal`, `tangential`) and of
/// the sphere's force (normal push) and torque (tangential push), and the exact mobilities
/// (those of the last site; on a sphere they depend on the gap only).
#[derive(Clone, Copy, Debug, Default)]
pub struct PressedNodeErrors {
    pub normal: f64,
    pub tangential: f64,
    pub force: f64,
    pub torque: f64,
    pub exact_normal: f64,
    pub exact_tangential: f64,
}

impl FixedSphere {
    /// T3 by the mesh against the exact reflection, a node of blob `reflection.epsilon` at
    /// `gap` above each site of the element nearest `near` (negative: inside the sphere).
    pub fn pressed_node_errors(
        &self,
        eval: &dyn Evaluator,
        reflection: &SphereReflection,
        near: DVec3,
        gap: f64,
    ) -> Result<PressedNodeErrors> {
        let eps = reflection.epsilon;
        let mut w = PressedNodeErrors::default();
        for site in Site::ALL {
            let (n, t) = self.site(site, near);
            let y = n * (self.radius + gap);
            let (un, f_mesh, _) = self.pressed_node(eval, y, n, eps)?;
            let (ut, _, t_mesh) = self.pressed_node(eval, y, t, eps)?;
            let (xn, f_exact, _) = pressed_node_exact(reflection, y, n)?;
            let (xt, _, t_exact) = pressed_node_exact(reflection, y, t)?;
            w.exact_normal = xn.dot(n);
            w.exact_tangential = xt.dot(t);
            w.normal = w.normal.max((un.dot(n) / w.exact_normal - 1.0).abs());
            w.tangential = w
                .tangential
                .max((ut.dot(t) / w.exact_tangential - 1.0).abs());
            w.force = w.force.max((f_mesh - f_exact).length() / f_exact.length());
            w.torque = w.torque.max((t_mesh - t_exact).length() / t_exact.length());
        }
        Ok(w)
    }
}

/// T3 by the exact reflection: the node's velocity, the sphere's force and torque.
pub fn pressed_node_exact(
    reflection: &SphereReflection,
    y: DVec3,
    force: DVec3,
) -> Result<(DVec3, DVec3, DVec3)> {
    let r = reflection.reflect(y, force)?;
    let e2 = reflection.epsilon * reflection.epsilon;
    let u = r.velocity(y) + apply(DVec3::ZERO, force, e2) * prefactor(reflection.viscosity);
    Ok((u, r.force(), r.torque()))
}

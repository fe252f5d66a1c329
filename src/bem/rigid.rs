//! The grand resistance matrix of a rigid body: (F, T) = R (U, Ω), with F and T the force and
//! torque the body exerts on the fluid (torque about a chosen origin). Column j of R comes from
//! solving the collocation system A f = u_j for the j-th unit rigid motion.

use faer::prelude::*;
use glam::DVec3;

use super::Surface;
use crate::backend::{Evaluator, Targets};
use crate::error::{Error, Result};

/// Row-major buffer → faer matrix.
pub(crate) fn to_mat(buf: &[f64], rows: usize, cols: usize, ld: usize) -> Mat<f64> {
    Mat::from_fn(rows, cols, |i, j| buf[i * ld + j])
}

/// The 6×6 resistance matrix about `origin`.
pub fn resistance_matrix(
    surface: &Surface,
    eval: &dyn Evaluator,
    epsilon: f64,
    viscosity: f64,
    origin: DVec3,
) -> Result<[[f64; 6]; 6]> {
    let nodes = &surface.mesh.nodes;
    let n = 3 * nodes.len();
    let mut buf = vec![0.0; n * n];
    eval.assemble(
        Targets::SurfaceNodes,
        surface,
        epsilon,
        viscosity,
        &mut buf,
        n,
    );
    let a = to_mat(&buf, n, n, n);
    drop(buf);
    let lu = a.partial_piv_lu();
    let rhs = Mat::from_fn(n, 6, |row, j| {
        let (i, c) = (row / 3, row % 3);
        let u = if j < 3 {
            let mut e = DVec3::ZERO;
            e[j] = 1.0;
            e
        } else {
            let mut w = DVec3::ZERO;
            w[j - 3] = 1.0;
            w.cross(nodes[i] - origin)
        };
        u[c]
    });
    let f = lu.solve(&rhs);
    let w = surface.mesh.nodal_weights();
    let mut r = [[0.0; 6]; 6];
    for j in 0..6 {
        let mut force = DVec3::ZERO;
        let mut torque = DVec3::ZERO;
        for i in 0..nodes.len() {
            let fi = DVec3::new(f[(3 * i, j)], f[(3 * i + 1, j)], f[(3 * i + 2, j)]);
            force += fi * w.weight[i];
            torque += (w.moment[i] - origin * w.weight[i]).cross(fi);
        }
        for k in 0..3 {
            r[k][j] = force[k];
            r[k + 3][j] = torque[k];
        }
    }
    if r.iter().flatten().any(|x| !x.is_finite()) {
        return Err(Error::Solve(
            "the resistance matrix is not finite: is the mesh degenerate?".into(),
        ));
    }
    Ok(r)
}

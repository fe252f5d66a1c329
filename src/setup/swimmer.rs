//! Building the swimmer of a config: meshes (generated or read), the model, and the
//! Newtonian solve.

use glam::DVec3;

use crate::backend::Evaluator;
use crate::bem::swimmer::{
    newtonian_metrics, NewtonianMetrics, SwimmerModel, SwimmerOperator, SwimmerSolution,
};
use crate::config::LoadedConfig;
use crate::error::{Error, Result};
use crate::mesh::{gmsh, helix, sphere, Mesh};

/// The body and flagellum meshes of a config, validated.
pub fn meshes(cfg: &LoadedConfig) -> Result<(Mesh, Mesh)> {
    let c = &cfg.config;
    let r = c.swimmer.body_radius;
    let body = match &c.mesh.body_file {
        Some(p) => {
            let path = cfg.resolve(p);
            let m = gmsh::read(&path)?;
            m.validate(&path.display().to_string())?;
            if let Some((i, x)) = m
                .nodes
                .iter()
                .enumerate()
                .find(|(_, x)| (x.length() - r).abs() > 1e-6 * r)
            {
                return Err(Error::mesh(
                    path.display().to_string(),
                    format!(
                        "{} at {x}, distance {} from the origin: the body must be a sphere of \
                         radius swimmer.body_radius = {r} μm centred at the origin",
                        m.node_label(i),
                        x.length()
                    ),
                ));
            }
            m
        }
        None => match &c.mesh.body_grading {
            Some(g) => g.mesh(r)?,
            None => sphere::sphere(r, c.mesh.body_vertices, DVec3::ZERO)?,
        },
    };
    let flag = match &c.mesh.flagellum_file {
        Some(p) => {
            let path = cfg.resolve(p);
            let m = gmsh::read(&path)?;
            m.validate(&path.display().to_string())?;
            // Swimmer frame: the body is the sphere of radius R_S about the origin.
            if let Some((i, x)) = m.nodes.iter().enumerate().find(|(_, x)| x.length() <= r) {
                return Err(Error::mesh(
                    path.display().to_string(),
                    format!(
                        "{} at {x} lies inside the body (distance {} ≤ swimmer.body_radius = {r} μm from the origin): the flagellum must be clear of the body",
                        m.node_label(i),
                        x.length()
                    ),
                ));
            }
            m
        }
        None => helix::flagellum(&c.helix())?,
    };
    Ok((body, flag))
}

/// The swimmer model of a config (swimmer frame: body at the origin, ê = +x).
pub fn model(cfg: &LoadedConfig) -> Result<SwimmerModel> {
    let (body, flag) = meshes(cfg)?;
    let c = &cfg.config;
    Ok(SwimmerModel::new(
        &body,
        &flag,
        DVec3::ZERO,
        DVec3::X,
        c.swimmer.epsilon,
        c.fluid.viscosity,
        c.quadrature,
    ))
}

/// The swimmer alone in the fluid: solution and long-time averages.
pub fn newtonian(
    cfg: &LoadedConfig,
    eval: &dyn Evaluator,
) -> Result<(SwimmerModel, SwimmerSolution, NewtonianMetrics)> {
    let m = model(cfg)?;
    let op = SwimmerOperator::new(&m, eval);
    let tau = cfg.config.swimmer.motor_torque;
    let sol = op.solve(&m, None, DVec3::ZERO, tau)?;
    let metrics = newtonian_metrics(&m, &sol, cfg.config.swimmer.body_radius, tau);
    Ok((m, sol, metrics))
}

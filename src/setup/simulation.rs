//! A [`Simulation`] from a config: the backend (`backend::open`), the checks of the start
//! (no node inside the swimmer), the resources estimated before anything large is allocated
//! (again with what the files held), the swimmer's operators and the anchors' (factored
//! once), the sphere's reflections, the Newtonian reference (or its cached copy), the reduced
//! basis, the initial state, the contact limits in μm.

use glam::DVec3;

use crate::bem::swimmer::newtonian_metrics;
use crate::config::LoadedConfig;
use crate::error::{Error, Result};
use crate::network::repulsion::Repulsion;
use crate::network::{Links, Network};
use crate::ode::Integrator;
use crate::setup::resources;
use crate::sim::dynamics::{self, ContactLimits, Dynamics, Work};
use crate::sim::metrics::{MetricsState, NewtonianRef};
use crate::sim::state::Layout;
use crate::sim::{RowSettings, Simulation};
use crate::solve::{AnchorReach, CoupledSolution, CoupledSystem};

/// A key that identifies what the Newtonian reference depends on: the fluid, swimmer, mesh
/// and quadrature settings (their `Debug` forms, which every value has, exact to the last
/// bit) and the contents of any mesh file the config names (a file edited in place changes
/// the key; one that cannot be read keys by its path, and the mesh's own reader reports it).
pub fn geometry_key(cfg: &LoadedConfig) -> String {
    let c = &cfg.config;
    let mut text = format!(
        "{:?}|{:?}|{:?}|{:?}",
        c.fluid, c.swimmer, c.mesh, c.quadrature
    );
    for file in [&c.mesh.body_file, &c.mesh.flagellum_file]
        .into_iter()
        .flatten()
    {
        let path = cfg.resolve(file);
        match std::fs::read(&path) {
            Ok(bytes) => text += &format!("|{:016x}", crate::files::fnv1a(&bytes)),
            Err(_) => text += &format!("|unreadable {}", path.display()),
        }
    }
    format!("{:016x}", crate::files::fnv1a(text.as_bytes()))
}

/// The network at the swimmer's start (SPEC §4): no node inside the body, nor inside the
/// generated flagellum (its tube: the points within d_f/2 of the centreline, swimmer frame).
fn check_start(cfg: &LoadedConfig, network: &Network) -> Result<()> {
    let c = &cfg.config;
    let r_s = c.swimmer.body_radius;
    let start = DVec3::from_array(c.start.position);
    // No node may start inside the body.
    for (k, p) in network.positions.iter().enumerate() {
        if (*p - start).length() <= r_s {
            return Err(Error::Config {
                file: cfg.source.clone(),
                message: format!(
                    "network {} at {p} lies inside the body at its start (radius {r_s} μm about start.position = {start})",
                    network.node_label(k)
                ),
            });
        }
    }
    // Nor inside the (generated) flagellum: its tube is the set of points within d_f/2
    // of the centreline, in the swimmer frame.
    if c.mesh.flagellum_file.is_none() {
        let line = crate::mesh::helix::Centreline::new(c.helix());
        let radius = 0.5 * c.swimmer.flagellum_diameter;
        let back = c.start.orientation().inverse();
        let reach = c.swimmer.amplitude + radius;
        let x_lo = -(r_s + c.swimmer.flagellum_diameter) - line.length_param() - radius;
        let x_hi = -r_s;
        for (k, p) in network.positions.iter().enumerate() {
            let q = back * (*p - start);
            if q.x < x_lo || q.x > x_hi || q.y.abs() > reach || q.z.abs() > reach {
                continue;
            }
            let d = line.distance(q);
            if d <= radius {
                return Err(Error::Config {
                    file: cfg.source.clone(),
                    message: format!(
                        "network {} at {p} lies inside the flagellum at its start ({d:.4} μm from its centreline, tube radius {radius} μm): move start.position or the network",
                        network.node_label(k)
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Build everything: meshes, network, factorizations, Newtonian reference (unless a cached
/// one with the right key is given), initial state.
pub fn simulation(cfg: LoadedConfig, cached: Option<NewtonianRef>) -> Result<Simulation> {
    let c = cfg.config.clone();
    // Before anything large is allocated: the sizes the config asks for must fit.
    resources::check(&resources::Sizes::from_config(&c), &cfg.source)?;
    let network = crate::setup::network(&cfg)?
        .unwrap_or_else(|| Network::new(Vec::new(), Vec::new(), Links::default()));
    check_start(&cfg, &network)?;
    let eval = crate::backend::open(
        c.run.backend,
        c.run.precision,
        c.run.sums,
        c.run.fmm_tolerance,
        network.node_count(),
        &cfg.source,
    )?;
    let model = crate::setup::swimmer::model(&cfg)?;
    // Again with what the files held.
    resources::check(
        &resources::Sizes {
            swimmer_nodes: model.nodes().len() as f64,
            network_nodes: network.node_count() as f64,
            links: network.links.len() as f64,
            anchors: network.anchor_count() as f64,
            anchor_solver: c.run.coupling.anchor_solver,
            fmm_order: resources::fmm_order(&c, network.node_count() as f64),
        },
        &cfg.source,
    )?;
    let r_s = c.swimmer.body_radius;
    let start = DVec3::from_array(c.start.position);
    let heading = DVec3::from_array(c.start.direction).normalize();
    let anchors: Vec<usize> = (0..network.node_count())
        .filter(|&k| network.anchored[k])
        .collect();
    let anchor_pos: Vec<DVec3> = anchors.iter().map(|&a| network.positions[a]).collect();
    let mut system = CoupledSystem::new(
        model,
        eval.as_ref(),
        c.swimmer.motor_torque,
        c.network.epsilon,
        &anchor_pos,
        anchors.clone(),
        c.run.coupling,
    )?;
    system.anchor_flow = c.network.anchor_flow;
    let sphere = c.network.contact.body_flow == crate::solve::BodyFlow::Sphere;
    if sphere {
        system.sphere_images = Some(crate::solve::SphereImages::new(
            r_s,
            c.network.epsilon,
            c.fluid.viscosity,
        )?);
    }
    if sphere && c.run.network_forces == crate::solve::DeviceChoice::Device {
        return Err(Error::Config {
            file: cfg.source.clone(),
            message:
                "run.network_forces = \"device\" with network.contact.body_flow = \"sphere\": \
                      the sphere's images are made on the host from the node forces there; \
                      use \"auto\" or \"host\""
                    .into(),
        });
    }
    // The network's forces made on the device: its tables kept there for the run (not
    // with the sphere's images, which need them on the host).
    let device_forces = c
        .run
        .network_forces
        .wants_device(eval.device().is_some_and(|d| d.iterates_on_hardware()))
        && network.node_count() > 0
        && !sphere;
    let network_forces = match eval.device() {
        Some(d) if device_forces => d.keep_network(&network, &anchors)?,
        _ => None,
    };
    if c.run.network_forces == crate::solve::DeviceChoice::Device
        && network.node_count() > 0
        && network_forces.is_none()
    {
        return Err(crate::error::Error::invalid(
            "run.network_forces",
            format!(
                "\"device\" needs the GPU backend in f64 with the network's tables within one binding; the evaluator is {}",
                eval.name()
            ),
        ));
    }
    let key = geometry_key(&cfg);
    let reference = match cached {
        Some(r) if r.key == key => r,
        _ => {
            let sol = system.newtonian()?;
            let m = newtonian_metrics(&system.model, &sol, r_s, c.swimmer.motor_torque);
            NewtonianRef {
                key,
                speed_um_s: m.speed_um_s,
                motor_hz: m.motor_hz,
                body_hz: m.body_hz,
                body_period_s: m.body_period_s,
                efficiency: m.efficiency,
            }
        }
    };
    // The reduced basis of the coupling: anchors as seen from a swimmer that starts at
    // its start along its axis and travels at most 1.25·U_N·t_end.
    if let Some(reach) = AnchorReach::new(
        &anchor_pos,
        start,
        heading,
        1.25 * reference.speed_um_s * c.run.t_end,
    ) {
        system.build_anchor_basis(&reach);
    }
    let layout = Layout {
        nodes: network.node_count(),
        links: network.links.len(),
    };
    let mut y = vec![0.0; layout.dim()];
    {
        let mut s = layout.view_mut(&mut y);
        s.set_centre(start);
        s.set_orientation(c.start.orientation());
        for (k, p) in network.positions.iter().enumerate() {
            s.set_node(k, *p);
        }
        s.rest_lengths_mut()
            .copy_from_slice(&network.links.rest_length);
    }
    let network_box = (network.node_count() > 0).then(|| network.bbox());
    let dissolution_radius = c
        .network
        .dissolution
        .then_some((1.0 + c.network.dissolution_distance) * r_s);
    let decay = c.network.decay_or_default(r_s);
    let dynamics = Dynamics {
        system,
        repulsion: Repulsion {
            centre: start,
            body_radius: r_s,
            decay_length: decay,
        },
        contact: ContactLimits {
            retry: c.network.contact.retry_depth * decay,
            stop: c.network.contact.stop_depth * decay,
            sink: dynamics::SINK_PER_STEP * decay,
        },
        stiff: dynamics::StiffSettings {
            contact_mobility: if c.network.contact.stiff_columns > 0 {
                0.5 / (4.0 * std::f64::consts::PI * c.fluid.viscosity * c.network.epsilon)
            } else {
                0.0
            },
            max_columns: c.network.contact.stiff_columns,
        },
        warm: Default::default(),
        network,
        network_forces,
        eval,
        layout,
        last: CoupledSolution::default(),
        total_iterations: 0,
        work: Work::default(),
    };
    Ok(Simulation {
        integrator: Integrator::new(layout.dim(), c.run.ode),
        settings: RowSettings {
            viscosity: c.fluid.viscosity,
            motor_torque: c.swimmer.motor_torque,
            break_free_tolerance: c.run.break_free_tolerance,
        },
        dynamics,
        t: 0.0,
        y,
        reference,
        metrics: MetricsState::new(),
        network_box,
        dissolution_radius,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_geometry_key_follows_a_mesh_file_s_contents_and_the_settings() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("body.msh"), "first").unwrap();
        let mut cfg = LoadedConfig::builtin();
        let builtin = geometry_key(&cfg);
        assert_eq!(builtin.len(), 16);
        cfg.dir = d.path().to_path_buf();
        cfg.config.mesh.body_file = Some("body.msh".into());
        let first = geometry_key(&cfg);
        assert_ne!(first, builtin);
        std::fs::write(d.path().join("body.msh"), "second").unwrap();
        let second = geometry_key(&cfg);
        assert_ne!(second, first, "the same path with other contents");
        assert_eq!(second, geometry_key(&cfg));
        let mut other = LoadedConfig::builtin();
        other.config.quadrature.tolerance *= 1.0 + 1e-15;
        assert_ne!(
            geometry_key(&other),
            builtin,
            "the last bit of a setting counts"
        );
    }
}

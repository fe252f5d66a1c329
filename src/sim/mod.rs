//! The coupled simulation (SPEC §9–10): set-up of the operators, the state and its
//! right-hand side, steps with contact checks and event-located dissolution, the metrics.
//! The run loop in a run folder is `crate::run`; the folder itself `crate::output`.

pub mod dynamics;
pub mod metrics;
pub mod resources;
pub mod state;

use glam::DVec3;

use crate::backend::cpu::CpuEvaluator;
use crate::backend::{BackendChoice, Evaluator, PrecisionChoice};
use crate::bem::swimmer::newtonian_metrics;
use crate::config::LoadedConfig;
use crate::error::{Error, Result};
use crate::network::repulsion::Repulsion;
use crate::network::{Links, Network};
use crate::ode::{Integrator, Rhs};
use crate::solve::{AnchorReach, CoupledSolution, CoupledSystem};
use dynamics::{ContactLimits, Dynamics, Penetration, Work};
use metrics::{MetricsSetup, MetricsState, NewtonianRef, Row, RowInput};
use state::Layout;

/// The evaluator a config asks for: `cpu`; `gpu` (the best adapter there is, software
/// adapters included; an error when there is none); `auto` (a hardware GPU when there is one,
/// else the CPU — never a software adapter). `precision`: "auto" (f64 where the adapter
/// offers it), "f32" or "f64"; the CPU always computes in f64.
pub fn evaluator(
    backend: BackendChoice,
    precision: PrecisionChoice,
    source: &str,
) -> Result<Box<dyn Evaluator>> {
    use crate::backend::gpu::{choose, Choice, GpuDevice, GpuEvaluator, Precision};
    let want = match precision {
        PrecisionChoice::Auto => None,
        PrecisionChoice::F32 => Some(Precision::F32),
        PrecisionChoice::F64 => Some(Precision::F64),
    };
    let choice = match backend {
        BackendChoice::Cpu => return Ok(Box::new(CpuEvaluator::default())),
        BackendChoice::Auto => Choice::Hardware,
        BackendChoice::Gpu => Choice::Any,
    };
    match choose(choice) {
        Some((adapter, summary)) => {
            let dev = GpuDevice::open(&adapter, summary, want)?;
            Ok(Box::new(GpuEvaluator::new(dev)))
        }
        None if choice == Choice::Hardware => Ok(Box::new(CpuEvaluator::default())),
        None => Err(Error::Config {
            file: source.into(),
            message: "run.backend = \"gpu\": wgpu finds no GPU adapter on this machine (see \
                      `swimnet info`); use \"cpu\", or \"auto\" to take a GPU only when there is one"
                .into(),
        }),
    }
}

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

/// Points per step at which the links' clearances are sampled before the search narrows.
const DISSOLUTION_SAMPLES: usize = 4;

/// A simulation in progress.
pub struct Simulation {
    pub cfg: LoadedConfig,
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
    /// Build everything: meshes, network, factorizations, Newtonian reference (unless a
    /// cached one with the right key is given), initial state.
    pub fn new(cfg: LoadedConfig, cached: Option<NewtonianRef>) -> Result<Self> {
        let c = cfg.config.clone();
        // Before anything large is allocated: the sizes the config asks for must fit.
        resources::check(&resources::Sizes::from_config(&c), &cfg.source)?;
        let network = crate::setup::network(&cfg)?
            .unwrap_or_else(|| Network::new(Vec::new(), Vec::new(), Links::default()));
        check_start(&cfg, &network)?;
        let eval = evaluator(c.run.backend, c.run.precision, &cfg.source)?;
        let model = crate::setup::swimmer::model(&cfg)?;
        // Again with what the files held.
        resources::check(
            &resources::Sizes {
                swimmer_nodes: model.nodes().len() as f64,
                network_nodes: network.node_count() as f64,
                links: network.links.len() as f64,
                anchors: network.anchor_count() as f64,
                anchor_solver: c.run.coupling.anchor_solver,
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
            .wants_device(eval.iterates_on_hardware())
            && network.node_count() > 0
            && !sphere;
        let network_forces = if device_forces {
            eval.keep_network(&network, &anchors)?
        } else {
            None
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
            cfg,
            dynamics,
            t: 0.0,
            y,
            reference,
            metrics: MetricsState::new(),
            network_box,
            dissolution_radius,
        })
    }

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
    pub fn advance(&mut self, t_max: f64) -> Result<()> {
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
    pub fn swimmer_nodes_lab_at(&self, y: &[f64]) -> Vec<DVec3> {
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
    pub fn state_at(&mut self, t: f64) -> Result<Vec<f64>> {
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
    pub fn row_for(&mut self, t: f64, y: &[f64]) -> Row {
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
            viscosity: self.cfg.config.fluid.viscosity,
            body_radius: r_s,
            motor_torque: self.cfg.config.swimmer.motor_torque,
            break_free_tolerance: self.cfg.config.run.break_free_tolerance,
        };
        self.metrics.row(&setup, &inp)
    }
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

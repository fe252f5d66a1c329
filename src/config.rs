//! The configuration of a run: serde types with the defaults of SPEC Table 1, read from TOML.
//! Unknown keys are rejected; every error names the file, the key and what was expected.
//! Units as in SPEC §1: μm, s, fN (so mPa·s = 1, mPa = 1 fN/μm², fN·μm = 1).

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::mesh::helix::HelixParams;
use crate::quadrature::QuadParams;

/// A whole run's configuration.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub fluid: FluidConfig,
    pub swimmer: SwimmerConfig,
    pub mesh: MeshConfig,
    pub quadrature: QuadParams,
    pub network: NetworkConfig,
    pub start: StartConfig,
    pub run: RunConfig,
}

/// Where the swimmer starts (SPEC §4): the body centre and the direction of its axis (the
/// way it swims, body first), in the lab frame. The default is the paper's: at the origin,
/// along +x, the axis through the middle of a pore.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StartConfig {
    /// X at t = 0, μm (an offset across the axis moves the swimmer off the pore's centre).
    pub position: [f64; 3],
    /// ê at t = 0 (any length but zero; normalized).
    pub direction: [f64; 3],
}

impl Default for StartConfig {
    fn default() -> Self {
        StartConfig {
            position: [0.0; 3],
            direction: [1.0, 0.0, 0.0],
        }
    }
}

impl StartConfig {
    /// The body orientation at t = 0: the shortest rotation taking +x to the direction.
    pub(crate) fn orientation(&self) -> glam::DQuat {
        glam::DQuat::from_rotation_arc(
            glam::DVec3::X,
            glam::DVec3::from_array(self.direction).normalize(),
        )
    }
}

/// `run.fmm_tolerance` by default (docs/results.md, "The fast multipole method").
pub const DEFAULT_FMM_TOLERANCE: f64 = 1e-4;

/// The time evolution and its outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// End of the run, s.
    pub t_end: f64,
    /// Interval of the rows of timeseries.csv, s.
    pub output_interval: f64,
    /// Interval of the VTK snapshots, s (0: none).
    pub vtk_interval: f64,
    /// Interval of the checkpoints, s of simulated time (0: none).
    pub checkpoint_interval: f64,
    /// The swimmer has broken free when it is out of the network box and its moving-average
    /// speed is within this fraction of the Newtonian speed.
    pub break_free_tolerance: f64,
    /// cpu, gpu or auto.
    pub backend: crate::backend::BackendChoice,
    /// Precision of the GPU sums: auto (f64 where offered), f32 or f64.
    pub precision: crate::backend::PrecisionChoice,
    pub ode: crate::ode::OdeOptions,
    pub coupling: crate::solve::CoupledParams,
    /// Where the network's node forces g + f_R are made: "auto" (on the device where the
    /// backend is a hardware GPU in f64), "host" or "device" (an f64 GPU required).
    pub network_forces: crate::solve::DeviceChoice,
    /// How the CPU sums over many points: "auto" (the fast multipole method for large
    /// networks, direct sums below), "direct" or "fmm" (docs/model.md, "Sums").
    pub sums: crate::backend::SumsChoice,
    /// The FMM's far-field error relative to the largest velocity of a sum (its near field
    /// and the FMM evaluator's direct sums then take the f32 kernel, ≈ 10⁻⁶: at most a tenth
    /// of the tightest tolerance allowed, 10⁻⁵).
    pub fmm_tolerance: f64,
    /// Write steps.csv: every trial step of the integrator (size, error, outcome, the state
    /// component that limited it), for finding out where a run spends its steps.
    pub step_log: bool,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            t_end: 2.5,
            output_interval: 0.002,
            vtk_interval: 0.05,
            checkpoint_interval: 0.05,
            break_free_tolerance: 0.02,
            backend: crate::backend::BackendChoice::Auto,
            precision: crate::backend::PrecisionChoice::Auto,
            ode: crate::ode::OdeOptions::default(),
            coupling: crate::solve::CoupledParams::default(),
            network_forces: crate::solve::DeviceChoice::Auto,
            sums: crate::backend::SumsChoice::Auto,
            fmm_tolerance: DEFAULT_FMM_TOLERANCE,
            step_log: false,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluidConfig {
    /// μ, mPa·s.
    pub viscosity: f64,
}

impl Default for FluidConfig {
    fn default() -> Self {
        FluidConfig { viscosity: 1.0 }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwimmerConfig {
    /// R_S, μm.
    pub body_radius: f64,
    /// d_f, μm.
    pub flagellum_diameter: f64,
    /// a, μm.
    pub amplitude: f64,
    /// 2π/k, μm.
    pub wavelength: f64,
    /// Number of helical wavelengths.
    pub wavelengths: f64,
    /// K_E, 1/μm.
    pub taper: f64,
    /// τ, fN·μm (magnitude; the sense is the one that swims body-first).
    pub motor_torque: f64,
    /// ε_S, μm.
    pub epsilon: f64,
}

impl Default for SwimmerConfig {
    fn default() -> Self {
        SwimmerConfig {
            body_radius: 0.6204,
            flagellum_diameter: 0.16,
            amplitude: 0.4,
            wavelength: 2.9,
            wavelengths: 1.5,
            taper: 1.543,
            motor_torque: 1000.0,
            epsilon: 4e-5,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeshConfig {
    /// Vertices of the body sphere (115 → 226 elements, 454 nodes).
    pub body_vertices: usize,
    /// Vertices around the flagellar tube.
    pub flagellum_around: usize,
    /// Segments along the flagellar tube.
    pub flagellum_along: usize,
    /// Vertex rings on each hemispherical cap between rim and pole.
    pub flagellum_cap_rings: usize,
    /// A Gmsh file for the body instead of the generated sphere (it must be a sphere of
    /// radius R_S about the origin: the solve relies on it). Relative to the config file.
    pub body_file: Option<PathBuf>,
    /// A Gmsh file for the flagellum instead of the generated tube (swimmer frame: body at the
    /// origin, flagellar axis along x). Relative to the config file.
    pub flagellum_file: Option<PathBuf>,
    /// A body sphere graded toward the poles of the swimmer's axis instead of the
    /// `body_vertices` one (`mesh::sphere::graded_poles`): fine where nodes press on the body
    /// at its front or by the flagellum's base, coarse elsewhere (docs/results.md, "A body
    /// graded at the poles").
    pub body_grading: Option<BodyGrading>,
}

/// A body mesh of rings about the swimmer's axis with vertex spacing h(d) = min(h_max, h_min +
/// growth · max(0, d − fine_radius)), d the geodesic distance (μm) to the nearer graded pole.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyGrading {
    /// The spacing at the graded poles, μm.
    pub h_min: f64,
    /// How far from a pole the spacing stays h_min, μm.
    pub fine_radius: f64,
    /// The spacing's growth per μm of distance beyond (dimensionless).
    pub growth: f64,
    /// The largest spacing, μm (edges of a uniform 454-vertex body: ≈ 0.11; of the paper's
    /// 115-vertex body: ≈ 0.22).
    pub h_max: f64,
    /// Which poles: "front" (+x, where the body meets the lattice), "rear" (−x, the
    /// flagellum's base) or "both".
    pub poles: GradedPoles,
}

impl Default for BodyGrading {
    fn default() -> Self {
        BodyGrading {
            h_min: 0.02,
            fine_radius: 0.1,
            growth: 0.3,
            h_max: 0.11,
            poles: GradedPoles::Both,
        }
    }
}

impl BodyGrading {
    pub fn law(&self) -> crate::mesh::sphere::Grading {
        crate::mesh::sphere::Grading {
            h_min: self.h_min,
            fine_radius: self.fine_radius,
            growth: self.growth,
            h_max: self.h_max,
        }
    }

    /// The body of radius `radius` about the origin (swimmer frame: the axis along x, the
    /// front at +x).
    pub fn mesh(&self, radius: f64) -> Result<crate::mesh::Mesh> {
        use crate::mesh::sphere::{graded, graded_poles};
        let (o, x) = (glam::DVec3::ZERO, glam::DVec3::X);
        match self.poles {
            GradedPoles::Both => graded_poles(radius, o, x, self.law()),
            GradedPoles::Front => graded(radius, o, x, self.law()),
            GradedPoles::Rear => graded(radius, o, -x, self.law()),
        }
    }

    /// The vertex count of `mesh` without its triangulation.
    pub fn vertex_count(&self, radius: f64) -> Result<usize> {
        let both = self.poles == GradedPoles::Both;
        crate::mesh::sphere::graded_vertex_count(radius, self.law(), both)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GradedPoles {
    Front,
    Rear,
    Both,
}

impl Default for MeshConfig {
    fn default() -> Self {
        MeshConfig {
            body_vertices: 115,
            flagellum_around: 6,
            flagellum_along: 52,
            flagellum_cap_rings: 1,
            body_file: None,
            flagellum_file: None,
            body_grading: None,
        }
    }
}

/// The network: the paper's lattice (default), a perturbed or zoned lattice, or CSV files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkConfig {
    /// false: the swimmer swims alone.
    pub enabled: bool,
    /// Lattice nodes along x, y, z.
    pub nodes: [usize; 3],
    /// Lattice spacing s, μm (default 2 R_S).
    pub spacing: Option<f64>,
    /// g0, μm: the first layer is at x = R_S + g0.
    pub gap: f64,
    /// E of every link, mPa.
    pub stiffness: f64,
    /// η of every link, mPa·s (`inf`: Hookean springs).
    pub viscosity: f64,
    /// Random displacement of the lattice nodes, as a fraction of s (uniform in a ball).
    pub perturbation: f64,
    /// Seed of that displacement.
    pub seed: u64,
    /// Boxes with their own E and/or η (a link belongs to a box when its midpoint does; later
    /// boxes win).
    pub regions: Vec<crate::network::lattice::Region>,
    /// CSV files instead of the lattice (both or neither; relative to the config file).
    pub nodes_file: Option<PathBuf>,
    pub links_file: Option<PathBuf>,
    /// ε_N, μm.
    pub epsilon: f64,
    /// δ of the repulsion, μm (default 0.1 R_S / ln 2000).
    pub repulsion_decay: Option<f64>,
    /// Dissolve links that the sphere of radius (1 + δ_r) R_S touches.
    pub dissolution: bool,
    /// δ_r.
    pub dissolution_distance: f64,
    /// How deep a node may go into the body (SPEC §5: a soft contact).
    pub contact: ContactConfig,
    /// Which node velocities the anchoring forces enter: "all" (the consistent reading, the
    /// default) or "anchors_and_swimmer" (the paper's equation (13) as printed: free nodes do
    /// not feel the anchors' flow). SPEC §2; docs/model.md.
    pub anchor_flow: crate::solve::AnchorFlow,
}

/// Limits on the penetration of free nodes into the body, in units of the repulsion's decay
/// length δ (docs/model.md, "Contact", says how the defaults were chosen from measurement).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// A step that ends with a node deeper than this (and deeper than it started) is rejected
    /// and retried with half the step, as a step that fails its error test (at most
    /// `stop_depth`; inf: never).
    pub retry_depth: f64,
    /// A node deeper than this at the end of an accepted step stops the run with a diagnosis.
    pub stop_depth: f64,
    /// With `run.ode.method = "auto"`: at most this many pressed nodes get a column of the
    /// stiff Jacobian (a finite difference of the right-hand side each, per stiff step), the
    /// stiffest first; 0 leaves the contact to dopri5's stability cap.
    pub stiff_columns: usize,
    /// How the body answers the network's forces: "mesh" (its BEM traction alone, the
    /// paper's numerics; converges only with a body mesh finer than the nodes' blobs) or
    /// "sphere" (the exact sphere's response to the nodes near it; docs/model.md).
    pub body_flow: crate::solve::BodyFlow,
}

impl Default for ContactConfig {
    fn default() -> Self {
        ContactConfig {
            retry_depth: 1.0,
            stop_depth: 10.0,
            stiff_columns: 16,
            body_flow: crate::solve::BodyFlow::Mesh,
        }
    }
}

impl Default for NetworkConfig {
    fn default() -> Self {
        NetworkConfig {
            enabled: true,
            nodes: [6, 12, 12],
            spacing: None,
            gap: 0.1,
            stiffness: 25.0,
            viscosity: f64::INFINITY,
            perturbation: 0.0,
            seed: 1,
            regions: Vec::new(),
            nodes_file: None,
            links_file: None,
            epsilon: 0.0796,
            repulsion_decay: None,
            dissolution: false,
            dissolution_distance: 0.2,
            contact: ContactConfig::default(),
            anchor_flow: crate::solve::AnchorFlow::All,
        }
    }
}

impl NetworkConfig {
    /// s, with its default 2 R_S.
    pub fn spacing_or_default(&self, body_radius: f64) -> f64 {
        self.spacing.unwrap_or(2.0 * body_radius)
    }
    /// δ, with its default.
    pub(crate) fn decay_or_default(&self, body_radius: f64) -> f64 {
        self.repulsion_decay
            .unwrap_or_else(|| crate::network::repulsion::default_decay_length(body_radius))
    }
}

/// A config together with the name of the file it came from (for messages and relative paths).
#[derive(Clone, Debug)]
pub struct LoadedConfig {
    pub config: Config,
    pub source: String,
    pub dir: PathBuf,
}

impl LoadedConfig {
    /// The built-in default (SPEC Table 1).
    pub fn builtin() -> Self {
        LoadedConfig {
            config: Config::default(),
            source: "<built-in default config>".into(),
            dir: PathBuf::from("."),
        }
    }

    /// Whether a config text sets nothing (only blank lines and comments): every value is
    /// then the default, the paper's full case.
    pub(crate) fn sets_nothing(text: &str) -> bool {
        text.lines()
            .map(str::trim)
            .all(|l| l.is_empty() || l.starts_with('#'))
    }

    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        if Self::sets_nothing(&text) {
            eprintln!(
                "swimnet: {} sets nothing: every value is the built-in default, the paper's full case at full resolution (configs/paper.toml, but with network.anchor_flow = \"all\", the consistent reading)",
                path.display()
            );
        }
        let source = path.display().to_string();
        let config = Config::from_toml(&text, &source)?;
        Ok(LoadedConfig {
            config,
            source,
            dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
        })
    }

    /// The built-in demo: a coarser swimmer and a smaller Hookean lattice with dissolution
    /// off, long enough for the swimmer to enter and cross it (about 25 s on two cores).
    pub fn demo() -> Self {
        let mut c = Config::default();
        c.mesh.body_vertices = 42;
        c.mesh.flagellum_around = 4;
        c.mesh.flagellum_along = 26;
        c.network.nodes = [3, 6, 6];
        c.run.t_end = 1.1;
        c.run.output_interval = 0.005;
        c.run.vtk_interval = 0.05;
        c.run.checkpoint_interval = 0.05;
        c.run.ode.rtol = 1e-5;
        c.run.ode.atol = 1e-7;
        LoadedConfig {
            config: c,
            source: "<built-in demo config>".into(),
            dir: PathBuf::from("."),
        }
    }

    /// `path` or the built-in default.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        match path {
            Some(p) => Self::from_file(p),
            None => Ok(Self::builtin()),
        }
    }

    /// A path from the config, relative to the config file's folder.
    pub(crate) fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        }
    }
}

fn positive(file: &str, key: &str, v: f64, what: &str) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::Config {
            file: file.into(),
            message: format!("{key} = {v}: expected a positive {what}"),
        })
    }
}

fn non_negative(file: &str, key: &str, v: f64, what: &str) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::Config {
            file: file.into(),
            message: format!("{key} = {v}: expected a non-negative {what}"),
        })
    }
}

/// A dashpot constant: η > 0, with inf meaning a Hookean spring.
fn dashpot(file: &str, key: &str, v: f64) -> Result<()> {
    if v > 0.0 {
        Ok(())
    } else {
        Err(Error::Config {
            file: file.into(),
            message: format!("{key} = {v}: expected η > 0 in mPa·s, or inf (Hookean)"),
        })
    }
}

fn at_least(file: &str, key: &str, v: usize, min: usize) -> Result<()> {
    if v >= min {
        Ok(())
    } else {
        Err(Error::Config {
            file: file.into(),
            message: format!("{key} = {v}: expected an integer ≥ {min}"),
        })
    }
}

/// `field = "device"` refused where it cannot go with another setting (`conflict`, named
/// with the reason).
fn refuse_device(f: &str, field: &str, conflict: Option<&str>) -> Result<()> {
    match conflict {
        Some(conflict) => Err(Error::Config {
            file: f.into(),
            message: format!(
                "{field} = \"device\" cannot go with {conflict}; expected \"auto\" or \"host\" there"
            ),
        }),
        None => Ok(()),
    }
}

impl Config {
    /// Parse and validate TOML text; `source` names the file in messages.
    pub fn from_toml(text: &str, source: &str) -> Result<Self> {
        let config: Config = toml::from_str(text).map_err(|e| Error::Config {
            file: source.into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        config.validate(source)?;
        Ok(config)
    }

    pub fn validate(&self, f: &str) -> Result<()> {
        self.validate_fluid_and_swimmer(f)?;
        self.validate_mesh(f)?;
        self.validate_network(f)?;
        self.validate_start(f)?;
        self.validate_run(f)?;
        Ok(())
    }

    /// The fluid and the swimmer's geometry and motor.
    fn validate_fluid_and_swimmer(&self, f: &str) -> Result<()> {
        positive(
            f,
            "fluid.viscosity",
            self.fluid.viscosity,
            "viscosity in mPa·s",
        )?;
        let s = &self.swimmer;
        positive(f, "swimmer.body_radius", s.body_radius, "length in μm")?;
        positive(
            f,
            "swimmer.flagellum_diameter",
            s.flagellum_diameter,
            "length in μm",
        )?;
        non_negative(f, "swimmer.amplitude", s.amplitude, "length in μm")?;
        positive(f, "swimmer.wavelength", s.wavelength, "length in μm")?;
        positive(
            f,
            "swimmer.wavelengths",
            s.wavelengths,
            "number of wavelengths",
        )?;
        non_negative(f, "swimmer.taper", s.taper, "taper constant in 1/μm")?;
        positive(f, "swimmer.motor_torque", s.motor_torque, "torque in fN·μm")?;
        positive(
            f,
            "swimmer.epsilon",
            s.epsilon,
            "regularization length in μm",
        )?;
        Ok(())
    }

    /// The swimmer's meshes (generated or read).
    fn validate_mesh(&self, f: &str) -> Result<()> {
        let m = &self.mesh;
        at_least(
            f,
            "mesh.body_vertices",
            m.body_vertices,
            crate::mesh::sphere::MIN_VERTICES,
        )?;
        at_least(f, "mesh.flagellum_around", m.flagellum_around, 3)?;
        at_least(f, "mesh.flagellum_along", m.flagellum_along, 1)?;
        if let Some(g) = &m.body_grading {
            let bad = |message: String| Error::Config {
                file: f.into(),
                message,
            };
            if m.body_file.is_some() {
                return Err(bad(
                    "mesh.body_grading and mesh.body_file are both given: expected one body".into(),
                ));
            }
            let default = MeshConfig::default().body_vertices;
            if m.body_vertices != default {
                return Err(bad(format!(
                    "mesh.body_vertices = {} with mesh.body_grading: the graded body sets its \
                     own vertices; expected one of them",
                    m.body_vertices
                )));
            }
            g.vertex_count(self.swimmer.body_radius)
                .map_err(|e| bad(format!("mesh.body_grading: {e}")))?;
        }
        Ok(())
    }

    /// The network: lattice, links' law, regions, files, repulsion, contact, dissolution.
    fn validate_network(&self, f: &str) -> Result<()> {
        let n = &self.network;
        for (k, v) in n.nodes.iter().enumerate() {
            at_least(f, &format!("network.nodes[{k}]"), *v, 1)?;
        }
        if let Some(sp) = n.spacing {
            positive(f, "network.spacing", sp, "length in μm")?;
        }
        if !n.gap.is_finite() {
            return Err(Error::Config {
                file: f.into(),
                message: format!("network.gap = {}: expected a finite length in μm", n.gap),
            });
        }
        non_negative(f, "network.stiffness", n.stiffness, "stiffness E in mPa")?;
        dashpot(f, "network.viscosity", n.viscosity)?;
        if !(0.0..0.5).contains(&n.perturbation) {
            return Err(Error::Config {
                file: f.into(),
                message: format!(
                    "network.perturbation = {}: expected a fraction of the spacing in [0, 0.5)",
                    n.perturbation
                ),
            });
        }
        for (k, r) in n.regions.iter().enumerate() {
            let key = format!("network.regions[{k}]");
            if (0..3)
                .any(|d| !(r.min[d].is_finite() && r.max[d].is_finite() && r.min[d] <= r.max[d]))
            {
                return Err(Error::Config {
                    file: f.into(),
                    message: format!("{key}: expected finite corners with min ≤ max, found min = {:?}, max = {:?}", r.min, r.max),
                });
            }
            if let Some(e) = r.stiffness {
                non_negative(f, &format!("{key}.stiffness"), e, "stiffness E in mPa")?;
            }
            if let Some(eta) = r.viscosity {
                dashpot(f, &format!("{key}.viscosity"), eta)?;
            }
        }
        if n.nodes_file.is_some() != n.links_file.is_some() {
            return Err(Error::Config {
                file: f.into(),
                message: "network.nodes_file and network.links_file: expected both or neither"
                    .into(),
            });
        }
        positive(
            f,
            "network.epsilon",
            n.epsilon,
            "regularization length in μm",
        )?;
        if let Some(d) = n.repulsion_decay {
            positive(f, "network.repulsion_decay", d, "length in μm")?;
        }
        non_negative(
            f,
            "network.dissolution_distance",
            n.dissolution_distance,
            "fraction of R_S",
        )?;
        // inf: no step is ever retried for its depth.
        if n.contact.retry_depth != f64::INFINITY {
            positive(
                f,
                "network.contact.retry_depth",
                n.contact.retry_depth,
                "depth in units of the repulsion decay length δ (or inf: no retries)",
            )?;
        }
        positive(
            f,
            "network.contact.stop_depth",
            n.contact.stop_depth,
            "depth in units of the repulsion decay length δ",
        )?;
        if n.contact.retry_depth.is_finite() && n.contact.retry_depth > n.contact.stop_depth {
            return Err(Error::Config {
                file: f.into(),
                message: format!(
                    "network.contact.retry_depth = {} is deeper than network.contact.stop_depth = {}: expected retry_depth ≤ stop_depth (a step is retried before the run would stop), or retry_depth = inf for no retries",
                    n.contact.retry_depth, n.contact.stop_depth
                ),
            });
        }
        Ok(())
    }

    /// The swimmer's start.
    fn validate_start(&self, f: &str) -> Result<()> {
        let st = &self.start;
        if st.position.iter().any(|v| !v.is_finite()) {
            return Err(Error::Config {
                file: f.into(),
                message: format!(
                    "start.position = {:?}: expected three finite coordinates in μm",
                    st.position
                ),
            });
        }
        let dir = glam::DVec3::from_array(st.direction);
        if !dir.is_finite() || dir.length() == 0.0 {
            return Err(Error::Config {
                file: f.into(),
                message: format!(
                    "start.direction = {:?}: expected a finite, non-zero vector (the swimmer's axis)",
                    st.direction
                ),
            });
        }
        Ok(())
    }

    /// Times, outputs, the integrator and the coupling.
    fn validate_run(&self, f: &str) -> Result<()> {
        let r = &self.run;
        positive(f, "run.t_end", r.t_end, "time in s")?;
        positive(f, "run.output_interval", r.output_interval, "time in s")?;
        non_negative(f, "run.vtk_interval", r.vtk_interval, "time in s")?;
        non_negative(
            f,
            "run.checkpoint_interval",
            r.checkpoint_interval,
            "time in s",
        )?;
        positive(
            f,
            "run.break_free_tolerance",
            r.break_free_tolerance,
            "fraction",
        )?;
        r.ode.validate("run.ode.").map_err(|m| Error::Config {
            file: f.into(),
            message: m,
        })?;
        if r.output_interval > r.t_end {
            return Err(Error::Config {
                file: f.into(),
                message: format!(
                    "run.output_interval = {} s is longer than the run (run.t_end = {} s): the time series would hold only the row at t = 0",
                    r.output_interval, r.t_end
                ),
            });
        }
        positive(
            f,
            "run.coupling.tolerance",
            r.coupling.tolerance,
            "relative tolerance",
        )?;
        at_least(
            f,
            "run.coupling.max_iterations",
            r.coupling.max_iterations,
            1,
        )?;
        if let Some(at) = r
            .coupling
            .anchor_tolerance
            .filter(|at| !(*at > 0.0 && *at < 1.0))
        {
            return Err(Error::Config {
                file: f.into(),
                message: format!(
                    "run.coupling.anchor_tolerance = {at}: expected a relative residual in (0, 1)"
                ),
            });
        }
        at_least(
            f,
            "run.coupling.anchor_max_iterations",
            r.coupling.anchor_max_iterations,
            1,
        )?;
        let bt = r.coupling.basis_tolerance;
        if !(0.0..1.0).contains(&bt) {
            return Err(Error::Config {
                file: f.into(),
                message: format!(
                    "run.coupling.basis_tolerance = {bt}: expected a number in [0, 1) (0 turns the reduced basis off)"
                ),
            });
        }
        if r.coupling.sweeps == crate::solve::DeviceChoice::Device {
            let conflict = if r.backend == crate::backend::BackendChoice::Cpu {
                Some("run.backend = \"cpu\" (the sweeps run on a GPU: run.backend = \"gpu\")")
            } else if r.precision == crate::backend::PrecisionChoice::F32 {
                Some("run.precision = \"f32\" (the sweeps on the device are f64 only)")
            } else if r.coupling.anchor_solver == crate::solve::AnchorSolverChoice::Iterative {
                Some("run.coupling.anchor_solver = \"iterative\" (the sweeps on the device apply the dense anchor inverse)")
            } else {
                None
            };
            refuse_device(f, "run.coupling.sweeps", conflict)?;
        }
        if r.network_forces == crate::solve::DeviceChoice::Device {
            let conflict = if r.backend == crate::backend::BackendChoice::Cpu {
                Some("run.backend = \"cpu\" (the forces are made on a GPU: run.backend = \"gpu\")")
            } else if r.precision == crate::backend::PrecisionChoice::F32 {
                Some("run.precision = \"f32\" (the network forces on the device are f64 only: in f32 the link strains would keep about three digits)")
            } else {
                None
            };
            refuse_device(f, "run.network_forces", conflict)?;
        }
        let ft = r.fmm_tolerance;
        if !(1e-5..=0.1).contains(&ft) {
            return Err(Error::Config {
                file: f.into(),
                message: format!(
                    "run.fmm_tolerance = {ft}: expected a relative error in [1e-5, 0.1] (below 1e-5 the FMM's order passes 7, whose operators take minutes to make: use run.sums = \"direct\")"
                ),
            });
        }
        if r.sums == crate::backend::SumsChoice::Fmm
            && r.backend == crate::backend::BackendChoice::Gpu
        {
            return Err(Error::Config {
                file: f.into(),
                message: "run.sums = \"fmm\" cannot go with run.backend = \"gpu\" (the FMM runs on the CPU; a GPU sums directly); expected run.sums = \"auto\" or \"direct\", or run.backend = \"cpu\"".into(),
            });
        }
        self.quadrature
            .validate("quadrature.")
            .map_err(|message| Error::Config {
                file: f.into(),
                message,
            })?;
        Ok(())
    }

    pub fn helix(&self) -> HelixParams {
        let s = &self.swimmer;
        HelixParams {
            body_radius: s.body_radius,
            diameter: s.flagellum_diameter,
            amplitude: s.amplitude,
            wavelength: s.wavelength,
            wavelengths: s.wavelengths,
            taper: s.taper,
            around: self.mesh.flagellum_around,
            along: self.mesh.flagellum_along,
            cap_rings: self.mesh.flagellum_cap_rings,
        }
    }

    pub(crate) fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a Config always serializes")
    }
}

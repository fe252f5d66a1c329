//! The evaluator interface: the three kinds of N×M regularized-Stokeslet work that dominate
//! the cost of a run. The CPU implementation ([`cpu::CpuEvaluator`], rayon) is the reference;
//! a GPU implementation (wgpu/WGSL) implements the same trait.
//!
//! Units: positions in μm, forces in fN, tractions in fN/μm², viscosity in mPa·s (= 1 in
//! these units), velocities in μm/s. All sums include the factor 1/(8πμ).

pub mod cpu;
pub mod gpu;

use glam::DVec3;

use crate::network::Network;
use crate::surface::Surface;

/// Which evaluator a run asks for (`run.backend`): the CPU; a GPU (the best adapter there is,
/// software adapters included; an error when there is none); or a hardware GPU when there is
/// one, else the CPU (never a software adapter).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum BackendChoice {
    Cpu,
    Gpu,
    #[default]
    Auto,
}

/// The precision of the GPU sums (`run.precision`): f64 where the adapter offers it, or the
/// one named. The CPU always computes in f64.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum PrecisionChoice {
    #[default]
    Auto,
    F32,
    F64,
}

/// How the CPU evaluator sums point forces (`run.sums`): directly (every pair), through the
/// fast multipole method ([`crate::fmm`]; far field to `run.fmm_tolerance`), or "auto":
/// in networks of [`cpu::AUTO_FMM_NODES`] nodes or more the FMM from
/// [`cpu::AUTO_FMM_PAIRS`] target–source pairs on, directly below. A GPU evaluator always
/// sums directly on the device.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SumsChoice {
    #[default]
    Auto,
    Direct,
    Fmm,
}

/// What a CPU evaluator's point sums did so far: how many went which way, their
/// target–source pairs and seconds (the surface sums' far rule through the FMM counted with
/// the FMM; a sum the FMM declined counted as direct), and the FMM's own account.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SumsStats {
    pub direct_sums: u64,
    pub direct_pairs: f64,
    pub direct_seconds: f64,
    pub fmm_sums: u64,
    pub fmm_pairs: f64,
    pub fmm_seconds: f64,
    pub fmm: Option<crate::fmm::FmmStats>,
}

impl SumsChoice {
    pub fn name(self) -> &'static str {
        match self {
            SumsChoice::Auto => "auto",
            SumsChoice::Direct => "direct",
            SumsChoice::Fmm => "fmm",
        }
    }
}

impl BackendChoice {
    pub fn name(self) -> &'static str {
        match self {
            BackendChoice::Cpu => "cpu",
            BackendChoice::Gpu => "gpu",
            BackendChoice::Auto => "auto",
        }
    }
}

impl PrecisionChoice {
    pub fn name(self) -> &'static str {
        match self {
            PrecisionChoice::Auto => "auto",
            PrecisionChoice::F32 => "f32",
            PrecisionChoice::F64 => "f64",
        }
    }
}

impl std::str::FromStr for BackendChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "cpu" => Ok(BackendChoice::Cpu),
            "gpu" => Ok(BackendChoice::Gpu),
            "auto" => Ok(BackendChoice::Auto),
            other => Err(format!(
                "run.backend = {other:?}: expected \"cpu\", \"gpu\" or \"auto\""
            )),
        }
    }
}

impl std::str::FromStr for PrecisionChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(PrecisionChoice::Auto),
            "f32" => Ok(PrecisionChoice::F32),
            "f64" => Ok(PrecisionChoice::F64),
            other => Err(format!(
                "run.precision = {other:?}: expected \"auto\", \"f32\" or \"f64\""
            )),
        }
    }
}

impl TryFrom<String> for BackendChoice {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl TryFrom<String> for PrecisionChoice {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl From<BackendChoice> for String {
    fn from(b: BackendChoice) -> String {
        b.name().into()
    }
}

impl From<PrecisionChoice> for String {
    fn from(p: PrecisionChoice) -> String {
        p.name().into()
    }
}

/// Where a block's rows are evaluated.
#[derive(Clone, Copy, Debug)]
pub enum Targets<'a> {
    /// The surface's own nodes, in order (singular elements are treated as such).
    SurfaceNodes,
    /// Arbitrary points off the surface's nodes.
    Points(&'a [DVec3]),
}

impl Targets<'_> {
    pub fn len(&self, surface: &Surface) -> usize {
        match self {
            Targets::SurfaceNodes => surface.mesh.nodes.len(),
            Targets::Points(p) => p.len(),
        }
    }
    pub fn is_empty(&self, surface: &Surface) -> bool {
        self.len(surface) == 0
    }
}

/// What the coupling sweeps need of one right-hand side, in the swimmer frame
/// ([`DeviceCoupling::coupling_sweeps`]).
pub struct SweepProblem<'a> {
    /// The swimmer's surface (its nodes carry the tractions of the unknowns).
    pub surface: &'a Surface,
    /// The anchors' positions.
    pub anchors: &'a [DVec3],
    /// The known node forces' velocity at the anchors.
    pub known: &'a [DVec3],
    /// R: the rotation of the swimmer frame to the lab (the anchor block is the lab's).
    pub rotation: glam::DMat3,
    /// ε of the surface's Stokeslets and ε_N of the anchors'.
    pub surface_epsilon: f64,
    pub node_epsilon: f64,
    pub viscosity: f64,
}

/// What a device needs to make the network's node forces g + f_R itself (SPEC §4–5;
/// [`DeviceCoupling::network_velocities`]): the positions are the sums' sources, the nodes in the
/// swimmer frame, which is centred on the body.
pub struct NetworkForces<'a> {
    /// The network's tables kept where the evaluator is ([`DeviceCoupling::keep_network`]).
    pub kept: &'a KeptNetwork,
    /// The network (its links' intact flags are read at each call).
    pub network: &'a Network,
    /// ℓ of every link.
    pub rest: &'a [f64],
    /// R_S and δ of the repulsion.
    pub body_radius: f64,
    pub decay_length: f64,
}

impl NetworkForces<'_> {
    /// g + f_R at `positions` (the nodes, the swimmer frame) into `out`, made on the host
    /// (where the device declines): returns Σ f_R. `link_force` and `repulsion` are scratch.
    pub fn on_host(
        &self,
        positions: &[DVec3],
        link_force: &mut Vec<DVec3>,
        repulsion: &mut Vec<DVec3>,
        out: &mut Vec<DVec3>,
    ) -> DVec3 {
        let rep = crate::network::repulsion::Repulsion {
            centre: DVec3::ZERO,
            body_radius: self.body_radius,
            decay_length: self.decay_length,
        };
        self.network
            .known_forces(positions, self.rest, &rep, link_force, repulsion, out)
    }
}

/// A network's tables kept on a device for a run ([`DeviceCoupling::keep_network`]); opaque.
pub struct KeptNetwork {
    pub(crate) tables: Box<dyn std::any::Any + Send + Sync>,
    /// Bytes kept on the device.
    pub bytes: u64,
}

/// What a backend evaluates.
pub trait Evaluator: Send + Sync {
    /// A short description (backend and device).
    fn name(&self) -> String;

    /// The floating-point precision of the sums ("f64" or "f32").
    fn precision(&self) -> &'static str {
        "f64"
    }

    /// The relative error of the point sums where they may be approximate (the FMM's
    /// `run.fmm_tolerance`); None where every sum is exact to round-off.
    fn sums_tolerance(&self) -> Option<f64> {
        None
    }

    /// What the point sums did so far (None: not counted, a GPU evaluator).
    fn sums_stats(&self) -> Option<SumsStats> {
        None
    }

    /// Host↔device traffic so far (None: a CPU evaluator, nothing crosses a bus).
    fn transfers(&self) -> Option<gpu::Transfers> {
        None
    }

    /// u_i = Σ_j S_ε(x_i − y_j) f_j for point forces f_j at y_j (`out` is overwritten).
    fn point_velocities(
        &self,
        targets: &[DVec3],
        sources: &[DVec3],
        forces: &[DVec3],
        epsilon: f64,
        viscosity: f64,
        out: &mut [DVec3],
    );

    /// u_i = ∫ S_ε(x_i − ξ) f(ξ) dS over `surface`, f interpolated from nodal `density`
    /// (`out` is overwritten). Targets must not be nodes of the surface.
    fn surface_velocities(
        &self,
        targets: &[DVec3],
        surface: &Surface,
        density: &[DVec3],
        epsilon: f64,
        viscosity: f64,
        out: &mut [DVec3],
    );

    /// The dense block B with u(target_i) = Σ_n B[3i+a, 3n+b] f_n[b], written row-major into
    /// `out` with leading dimension `ld` ≥ 3·nodes (rows 3 per target). Entries outside the
    /// block's columns are left alone.
    fn assemble(
        &self,
        targets: Targets,
        surface: &Surface,
        epsilon: f64,
        viscosity: f64,
        out: &mut [f64],
        ld: usize,
    );

    /// The parts only a device offers (the anchors' iteration, the coupling sweeps, the
    /// network's forces made where the sums are); None: an evaluator without a device (the
    /// CPU), whose callers do those parts themselves.
    fn device(&self) -> Option<&dyn DeviceCoupling> {
        None
    }
}

/// What an evaluator with a device does there beyond the sums every backend has: each may
/// decline (None, Ok(None), false) for a problem it does not take, and the caller then does it
/// on the host.
pub trait DeviceCoupling: Send + Sync {
    /// Conjugate gradients for A x = b, A the point sums among `points` (S_ε, viscosity),
    /// run where the evaluator's sums are, from the starting `x` until |b − A x| ≤
    /// tolerance·|b| (the iteration of `solve::anchors::conjugate_gradients`). None: not
    /// offered here (the caller iterates on the host with [`Evaluator::point_velocities`]).
    #[allow(clippy::too_many_arguments)]
    fn point_conjugate_gradients(
        &self,
        _points: &[DVec3],
        _epsilon: f64,
        _viscosity: f64,
        _b: &[DVec3],
        _x: &mut [DVec3],
        _tolerance: f64,
        _max_iterations: usize,
    ) -> Option<crate::error::Result<usize>> {
        None
    }

    /// Whether [`DeviceCoupling::point_conjugate_gradients`] runs on a hardware GPU (where the
    /// iterative anchor solve pays from about a thousand anchors on).
    fn iterates_on_hardware(&self) -> bool {
        false
    }

    /// Keep the explicit inverses of the swimmer system (swimmer frame) and of the anchor
    /// block (lab frame) where the evaluator sweeps ([`DeviceCoupling::coupling_sweeps`]).
    /// Ok(false): it does not sweep (a CPU evaluator, an f32 device, a matrix too large).
    fn keep_coupling_operators(
        &self,
        _swimmer_inverse: faer::MatRef<'_, f64>,
        _anchor_inverse: faer::MatRef<'_, f64>,
    ) -> crate::error::Result<bool> {
        Ok(false)
    }

    /// Whether [`DeviceCoupling::keep_coupling_operators`] can succeed here (an f64 GPU).
    fn sweeps_coupling(&self) -> bool {
        false
    }

    /// The first swimmer solve and the swimmer–anchor Gauss–Seidel sweeps where the
    /// evaluator is: `x` holds on entry the swimmer system's right-hand side without the
    /// anchors' flow (that of the anchor forces `fa`, swimmer frame, is added there), and
    /// the sweeps go on until `decide(|Δf_A|², |f_A|²)` (called after each sweep's anchor
    /// update) says stop or fails; `x` (the swimmer's unknowns) and `fa` then hold what the
    /// host's iteration holds at that stop (every correction by the whole inverse). None:
    /// not done here for this right-hand side (nothing kept, an anchor near the surface,
    /// the device failed) — the caller solves and sweeps itself, `decide` afresh.
    fn coupling_sweeps(
        &self,
        _problem: &SweepProblem,
        _x: &mut [f64],
        _fa: &mut [DVec3],
        _decide: &mut dyn FnMut(f64, f64) -> crate::error::Result<bool>,
    ) -> Option<crate::error::Result<()>> {
        None
    }

    /// The anchor half of one sweep where the evaluator is (as for
    /// [`DeviceCoupling::coupling_sweeps`]): `fa` receives the anchor forces that hold the anchors
    /// at rest against the velocity of the tractions `traction` (at the swimmer's nodes)
    /// and of the known forces. None: not done here (the caller solves itself).
    fn anchor_forces(
        &self,
        _problem: &SweepProblem,
        _traction: &[DVec3],
        _fa: &mut [DVec3],
    ) -> Option<crate::error::Result<()>> {
        None
    }

    /// Keep `network`'s tables (and which nodes are the `anchors`, in the order of f_A)
    /// where the evaluator sums, for [`DeviceCoupling::network_velocities`]. Ok(None): it does
    /// not make network forces (a CPU evaluator, an f32 device, a table too large).
    fn keep_network(
        &self,
        _network: &Network,
        _anchors: &[usize],
    ) -> crate::error::Result<Option<KeptNetwork>> {
        Ok(None)
    }

    /// As [`Evaluator::point_velocities`] with the network's nodes as `sources` (swimmer
    /// frame) and their forces g + f_R (plus `anchor_force` at the anchors, where given)
    /// made where the evaluator is, from `forces`; returns Σ f_R (swimmer frame). None: not
    /// done here (the caller makes the forces and sums them itself).
    #[allow(clippy::too_many_arguments)]
    fn network_velocities(
        &self,
        _targets: &[DVec3],
        _sources: &[DVec3],
        _forces: &NetworkForces,
        _anchor_force: Option<&[DVec3]>,
        _epsilon: f64,
        _viscosity: f64,
        _out: &mut [DVec3],
    ) -> Option<crate::error::Result<DVec3>> {
        None
    }
}

/// The evaluator a config asks for: `cpu`; `gpu` (the best adapter there is, software
/// adapters included; an error when there is none); `auto` (a hardware GPU when there is one,
/// else the CPU — never a software adapter). `precision`: "auto" (f64 where the adapter
/// offers it), "f32" or "f64"; the CPU always computes in f64.
pub fn open(
    backend: BackendChoice,
    precision: PrecisionChoice,
    sums: SumsChoice,
    fmm_tolerance: f64,
    network_nodes: usize,
    source: &str,
) -> crate::error::Result<Box<dyn Evaluator>> {
    use gpu::{choose, Choice, GpuDevice, GpuEvaluator, Precision};
    let want = match precision {
        PrecisionChoice::Auto => None,
        PrecisionChoice::F32 => Some(Precision::F32),
        PrecisionChoice::F64 => Some(Precision::F64),
    };
    let cpu = || {
        Box::new(cpu::CpuEvaluator::with_sums(
            sums,
            fmm_tolerance,
            network_nodes,
        ))
    };
    let choice = match backend {
        _ if sums == SumsChoice::Fmm => return Ok(cpu()),
        BackendChoice::Cpu => return Ok(cpu()),
        BackendChoice::Auto => Choice::Hardware,
        BackendChoice::Gpu => Choice::Any,
    };
    match choose(choice) {
        Some((adapter, summary)) => {
            let dev = GpuDevice::open(&adapter, summary, want)?;
            Ok(Box::new(GpuEvaluator::new(dev)))
        }
        None if choice == Choice::Hardware => Ok(cpu()),
        None => Err(crate::error::Error::Config {
            file: source.into(),
            message: "run.backend = \"gpu\": wgpu finds no GPU adapter on this machine (see \
                      `swimnet info`); use \"cpu\", or \"auto\" to take a GPU only when there is one"
                .into(),
        }),
    }
}

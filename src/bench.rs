//! `swimnet bench` as a library: the memory a config will need, one right-hand side on the
//! fast and the brute-force path, steps and right-hand sides per rotation free and in contact,
//! the projected run time — one typed [`BenchReport`], which the command prints as text or as
//! JSON (the same value; its keys are the JSON keys).

use glam::DVec3;
use serde::Serialize;
use std::time::Instant;

use crate::config::LoadedConfig;
use crate::error::Result;
use crate::ode::{Rhs, STABILITY_BOUNDARY};
use crate::sim::Simulation;
use crate::solve::{InstantState, NodeForces};

/// The brute-force reference is skipped above this order of its dense system (its LU would
/// take minutes and gigabytes).
pub const BRUTE_FORCE_MAX_ORDER: f64 = 12_000.0;

/// How far in time the state moves between the timed right-hand sides (s): about a
/// hundredth of a step of a run.
const BENCH_DT: f64 = 1e-6;

/// What to measure.
#[derive(Clone, Copy, Debug)]
pub struct BenchOptions {
    /// Fast right-hand sides to time (the median is reported).
    pub repeat: usize,
    /// Only the set-up and the right-hand sides (no brute force, no motor rotations).
    pub rhs_only: bool,
}

/// The memory a config will need, estimated before anything is allocated.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MemoryEstimate {
    pub bytes: f64,
    pub swimmer_nodes: f64,
    pub network_nodes: f64,
    pub anchors: f64,
    /// The anchor block's factors are dense (and counted).
    pub dense_anchors: bool,
}

impl MemoryEstimate {
    pub fn of(cfg: &LoadedConfig) -> Self {
        let sizes = crate::setup::resources::Sizes::from_config(&cfg.config);
        MemoryEstimate {
            bytes: sizes.bytes(),
            swimmer_nodes: sizes.swimmer_nodes,
            network_nodes: sizes.network_nodes,
            anchors: sizes.anchors,
            dense_anchors: cfg
                .config
                .run
                .coupling
                .anchor_solver
                .is_dense(sizes.anchors as usize),
        }
    }
}

/// Host↔device traffic per right-hand side (a GPU evaluator counts it).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TransfersPerRhs {
    pub bytes_up_per_rhs: f64,
    pub bytes_down_per_rhs: f64,
    pub submissions_per_rhs: f64,
}

/// One motor rotation with a node pressed on the body.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ContactReport {
    pub node: usize,
    pub steps_per_rotation: f64,
    pub stiff_steps_per_rotation: f64,
    pub rejected_per_rotation: f64,
    pub rhs_per_rotation: f64,
    pub rotation_wall_s: f64,
    pub max_penetration_um: f64,
    pub stiffness_per_s: f64,
}

/// What the whole bench adds to the right-hand sides (absent with `rhs_only`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RotationReport {
    pub rhs_ms_bruteforce: Option<f64>,
    pub ratio: Option<f64>,
    pub fast_vs_bruteforce_velocity_rel: Option<f64>,
    /// The order of the dense system (the brute force is skipped above
    /// [`BRUTE_FORCE_MAX_ORDER`]).
    #[serde(skip)]
    pub dense_order: f64,
    pub rhs_per_rotation: f64,
    pub steps_per_rotation: f64,
    pub rotation_wall_s: f64,
    pub coupling_iterations_per_rhs: f64,
    pub rhs_ms_in_run: f64,
    pub basis_rank: usize,
    pub inverse_storage_ratio: f64,
    pub velocity_scale: f64,
    pub corrections_reduced: u64,
    pub corrections_exact: u64,
    pub projected_run_s: f64,
    pub t_end_s: f64,
    pub state_dim: usize,
    pub rejected_per_rotation: f64,
    pub projected_run_contact_s: Option<f64>,
    pub stiffness_per_s: f64,
    pub contact: Option<ContactReport>,
}

/// The point sums of one right-hand side (a CPU evaluator): how many went directly and how
/// many through the FMM, with their pairs, and the share of the right-hand side's time each
/// took.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SumsPerRhs {
    pub direct_sums_per_rhs: f64,
    pub direct_pairs_per_rhs: f64,
    pub direct_share: f64,
    pub fmm_sums_per_rhs: f64,
    pub fmm_pairs_per_rhs: f64,
    pub fmm_share: f64,
    /// Of the FMM's time: its parts (operators, trees, upward pass, translations, leaves),
    /// as shares of the right-hand side.
    pub fmm_parts_share: Option<[f64; 5]>,
    pub fmm_order: Option<usize>,
    pub fmm_depth: Option<usize>,
    pub fmm_ranks: Option<Vec<usize>>,
}

impl SumsPerRhs {
    fn of(
        before: Option<crate::backend::SumsStats>,
        after: Option<crate::backend::SumsStats>,
        rhs: f64,
        seconds: f64,
        order: Option<usize>,
    ) -> Option<SumsPerRhs> {
        let (b, a) = (before?, after?);
        let fmm = a.fmm.as_ref().zip(b.fmm.as_ref());
        Some(SumsPerRhs {
            direct_sums_per_rhs: (a.direct_sums - b.direct_sums) as f64 / rhs,
            direct_pairs_per_rhs: (a.direct_pairs - b.direct_pairs) / rhs,
            direct_share: (a.direct_seconds - b.direct_seconds) / seconds,
            fmm_sums_per_rhs: (a.fmm_sums - b.fmm_sums) as f64 / rhs,
            fmm_pairs_per_rhs: (a.fmm_pairs - b.fmm_pairs) / rhs,
            fmm_share: (a.fmm_seconds - b.fmm_seconds) / seconds,
            fmm_parts_share: fmm.map(|(fa, fb)| {
                [
                    (fa.operator_seconds - fb.operator_seconds) / seconds,
                    (fa.tree_seconds - fb.tree_seconds) / seconds,
                    (fa.upward_seconds - fb.upward_seconds) / seconds,
                    (fa.translation_seconds - fb.translation_seconds) / seconds,
                    (fa.leaf_seconds - fb.leaf_seconds) / seconds,
                ]
            }),
            fmm_order: order,
            fmm_depth: a.fmm.as_ref().filter(|f| f.calls > 0).map(|f| f.depth),
            fmm_ranks: a
                .fmm
                .as_ref()
                .filter(|f| f.calls > 0)
                .map(|f| f.ranks.clone()),
        })
    }
}

/// The report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchReport {
    /// The config's source (for the text).
    #[serde(skip)]
    pub source: String,
    pub backend: String,
    pub swimmer_nodes: usize,
    pub network_nodes: usize,
    pub anchors: usize,
    pub anchor_solver: String,
    pub sweeps: String,
    pub network_forces: String,
    pub anchor_iterations_per_solve: Option<f64>,
    pub memory_estimate_bytes: f64,
    pub setup_s: f64,
    pub rhs_ms_fast: f64,
    pub coupling_iterations: usize,
    pub transfers: Option<TransfersPerRhs>,
    pub sums: Option<SumsPerRhs>,
    #[serde(flatten)]
    pub rotation: Option<RotationReport>,
}

/// Put the swimmer in the middle of a traverse, as the bench times it: body centre 1.5
/// lattice spacings past the first layer (no change without a network).
pub fn mid_traverse(sim: &mut Simulation, cfg: &LoadedConfig) {
    if let Some((lo, _)) = sim.network_box {
        let s = cfg
            .config
            .network
            .spacing_or_default(cfg.config.swimmer.body_radius);
        let mut c = sim.dynamics.layout.view(&sim.y).centre();
        c.x = lo.x + 1.5 * s;
        sim.dynamics.layout.view_mut(&mut sim.y).set_centre(c);
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Measure `cfg`.
pub fn bench(cfg: &LoadedConfig, opts: BenchOptions) -> Result<BenchReport> {
    let memory = MemoryEstimate::of(cfg);
    let t0 = Instant::now();
    let mut sim = crate::setup::simulation(cfg.clone(), None)?;
    let setup_s = t0.elapsed().as_secs_f64();
    mid_traverse(&mut sim, cfg);
    let y_start = sim.y.clone();
    let n = sim.y.len();
    let mut dy = vec![0.0; n];
    let y0 = sim.y.clone();
    sim.dynamics.eval(0.0, &y0, &mut dy)?; // warm start of the coupling, as in a run
                                           // Each timed right-hand side at a new state, as in a run (the state moved along its
                                           // velocity by BENCH_DT per evaluation), so that nothing of the previous evaluation's
                                           // positions is reused that a run could not reuse.
    let dy0 = dy.clone();
    let mut y = y0.clone();
    let mut times = Vec::new();
    let mut iterations = 0;
    let repeat = opts.repeat.max(1);
    // One untimed evaluation at a moved state (at y0 the network's forces may all vanish and
    // its sums be skipped): what a run makes once — the FMM's translation operators — is
    // made before the timing, as it is before a run's first step.
    for ((yi, y0i), d) in y.iter_mut().zip(&y0).zip(&dy0) {
        *yi = y0i + 0.5 * BENCH_DT * d;
    }
    sim.dynamics.eval(0.5 * BENCH_DT, &y, &mut dy)?;
    let before = sim.dynamics.eval.transfers();
    let sums_before = sim.dynamics.eval.sums_stats();
    for k in 0..repeat {
        let dt = (k + 1) as f64 * BENCH_DT;
        for ((yi, y0i), d) in y.iter_mut().zip(&y0).zip(&dy0) {
            *yi = y0i + dt * d;
        }
        let t = Instant::now();
        sim.dynamics.eval(dt, &y, &mut dy)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        iterations = sim.dynamics.last.iterations;
    }
    let transfers = crate::output::summary::HostDevice::per_rhs(
        before,
        sim.dynamics.eval.transfers(),
        repeat as u64,
    )
    .map(|t| TransfersPerRhs {
        bytes_up_per_rhs: t.bytes_up,
        bytes_down_per_rhs: t.bytes_down,
        submissions_per_rhs: t.submissions,
    });
    let sums = SumsPerRhs::of(
        sums_before,
        sim.dynamics.eval.sums_stats(),
        repeat as f64,
        times.iter().sum::<f64>() * 1e-3,
        (cfg.config.run.sums != crate::backend::SumsChoice::Direct)
            .then(|| crate::fmm::FmmParams::for_tolerance(cfg.config.run.fmm_tolerance).order),
    );
    let anchor = sim.dynamics.system.anchor_stats;
    let mut report = BenchReport {
        source: cfg.source.clone(),
        backend: sim.dynamics.eval.name().to_string(),
        swimmer_nodes: sim.dynamics.system.model.nodes().len(),
        network_nodes: sim.dynamics.layout.nodes,
        anchors: sim.dynamics.system.anchors.len(),
        anchor_solver: sim.dynamics.system.anchor_solver_name().to_string(),
        sweeps: sim.dynamics.system.sweeps_name().to_string(),
        network_forces: sim.dynamics.network_forces_name().to_string(),
        anchor_iterations_per_solve: (anchor.solves > 0)
            .then(|| anchor.iterations as f64 / anchor.solves as f64),
        memory_estimate_bytes: memory.bytes,
        setup_s,
        rhs_ms_fast: median(times),
        coupling_iterations: iterations,
        transfers,
        sums,
        rotation: None,
    };
    if !opts.rhs_only {
        report.rotation = Some(rotations(&mut sim, cfg, &y, &y_start, report.rhs_ms_fast)?);
    }
    Ok(report)
}

/// The brute force at the state `y`, then a free motor rotation and one in contact.
fn rotations(
    sim: &mut Simulation,
    cfg: &LoadedConfig,
    y: &[f64],
    y_start: &[f64],
    fast_ms: f64,
) -> Result<RotationReport> {
    // Brute force: forces, then the whole dense system assembled and solved, then the rates
    // (skipped for systems too large to assemble densely).
    let order = 3.0
        * (sim.dynamics.system.model.nodes().len() + sim.dynamics.system.anchors.len()) as f64
        + 7.0;
    let brute = if order <= BRUTE_FORCE_MAX_ORDER {
        let t = Instant::now();
        let total = sim.dynamics.forces(y);
        let state = sim.dynamics.layout.view(y);
        let (_, rf) = state.orientations();
        let inst = InstantState {
            centre: state.centre(),
            rotation: rf,
            positions: &sim.dynamics.work.pos,
            forces: NodeForces::Host {
                force: &sim.dynamics.work.node_force,
                repulsion_total: total,
            },
        };
        let (dense, _) = sim
            .dynamics
            .system
            .solve_dense(sim.dynamics.eval.as_ref(), &inst)?;
        let mut rates = vec![0.0; sim.dynamics.layout.links];
        sim.dynamics.network.rest_length_rates(
            &sim.dynamics.work.pos,
            state.rest_lengths(),
            &mut rates,
        );
        let brute_ms = t.elapsed().as_secs_f64() * 1e3;
        let agree =
            (dense.velocity - sim.dynamics.last.velocity).length() / dense.velocity.length();
        Some((brute_ms, agree))
    } else {
        None
    };
    // Steps and right-hand sides per flagellar (motor) rotation at the configured tolerances.
    let period = 1.0 / sim.reference.motor_hz;
    sim.integrator.state = Default::default();
    sim.prime()?;
    let (e0, s0) = (
        sim.integrator.state.evaluations,
        sim.integrator.state.accepted,
    );
    let i0 = sim.dynamics.total_iterations;
    let st0 = sim.dynamics.system.stats;
    let t = Instant::now();
    while sim.t < period {
        sim.step(period)?;
    }
    let rotation_s = t.elapsed().as_secs_f64();
    let rhs_per_rotation = (sim.integrator.state.evaluations - e0) as f64;
    let steps_per_rotation = (sim.integrator.state.accepted - s0) as f64;
    let iterations_per_rhs =
        (sim.dynamics.total_iterations - i0) as f64 / rhs_per_rotation.max(1.0);
    let st = sim.dynamics.system.stats;
    let rejected_per_rotation = sim.integrator.state.rejected as f64;
    let free_stiffness = stiffness(sim);
    let basis_rank = sim.dynamics.system.basis.as_ref().map_or(0, |b| b.rank());
    let inverse_storage_ratio = sim.dynamics.system.inverse_storage_ratio();
    let velocity_scale = sim.dynamics.system.velocity_scale;
    let state_dim = sim.y.len();
    let contact = in_contact(sim, cfg, y_start, period)?;
    let rotations = cfg.config.run.t_end * sim.reference.motor_hz;
    Ok(RotationReport {
        rhs_ms_bruteforce: brute.map(|b| b.0),
        ratio: brute.map(|b| b.0 / fast_ms),
        fast_vs_bruteforce_velocity_rel: brute.map(|b| b.1),
        dense_order: order,
        rhs_per_rotation,
        steps_per_rotation,
        rotation_wall_s: rotation_s,
        coupling_iterations_per_rhs: iterations_per_rhs,
        rhs_ms_in_run: rotation_s * 1e3 / rhs_per_rotation.max(1.0),
        basis_rank,
        inverse_storage_ratio,
        velocity_scale,
        corrections_reduced: st.reduced - st0.reduced,
        corrections_exact: st.exact - st0.exact,
        projected_run_s: rotations * rotation_s,
        t_end_s: cfg.config.run.t_end,
        state_dim,
        rejected_per_rotation,
        projected_run_contact_s: contact.as_ref().map(|c| rotations * c.rotation_wall_s),
        stiffness_per_s: free_stiffness,
        contact,
    })
}

/// The spectral radius ρ that dopri5's stability cap estimated at the last step (s⁻¹; the cap
/// is safety·3.3/ρ).
fn stiffness(sim: &Simulation) -> f64 {
    let st = &sim.integrator.state;
    let safety = sim.integrator.options.stability_safety;
    if st.h_stable.is_finite() && st.h_stable > 0.0 && safety > 0.0 {
        safety * STABILITY_BOUNDARY / st.h_stable
    } else {
        0.0
    }
}

/// One motor rotation with the body pressed on a free node, as when a swimmer is aimed at a
/// node: from the initial state, the free node nearest to the swimmer's axis two spacings
/// into the lattice is put on the body's front surface (a quarter of δ outside it) with the
/// body centre 0.3 R_S ahead of the node's rest position, so that its links, stretched by
/// 1.3 R_S, pull it inward (≈ 10² fN, the size of the contact forces of the paper's E = 25
/// runs) and the repulsion holds it: the stiff regime of SPEC §5.
fn in_contact(
    sim: &mut Simulation,
    cfg: &LoadedConfig,
    y_start: &[f64],
    period: f64,
) -> Result<Option<ContactReport>> {
    let Some((lo, _)) = sim.network_box else {
        return Ok(None);
    };
    let c = &cfg.config;
    let r_s = c.swimmer.body_radius;
    let s = c.network.spacing_or_default(r_s);
    let target = DVec3::new(lo.x + 2.0 * s, 0.0, 0.0);
    let net = &sim.dynamics.network;
    let layout = sim.dynamics.layout;
    let node_at = |y: &[f64], k: usize| layout.view(y).node(k);
    let Some(k) = (0..net.node_count())
        .filter(|&k| !net.anchored[k])
        .min_by(|&a, &b| {
            let da = (node_at(y_start, a) - target).length();
            let db = (node_at(y_start, b) - target).length();
            da.total_cmp(&db)
        })
    else {
        return Ok(None);
    };
    let rest = node_at(y_start, k);
    let x = rest + DVec3::X * (0.3 * r_s);
    let pressed = x + DVec3::X * (r_s + 0.25 * sim.dynamics.repulsion.decay_length);
    sim.y.copy_from_slice(y_start);
    {
        let mut s = layout.view_mut(&mut sim.y);
        s.set_centre(x);
        s.set_node(k, pressed);
    }
    sim.t = 0.0;
    sim.integrator.state = Default::default();
    sim.metrics = crate::sim::metrics::MetricsState::new();
    sim.prime()?;
    let t = Instant::now();
    while sim.t < period {
        sim.step(period)?;
    }
    let st = &sim.integrator.state;
    Ok(Some(ContactReport {
        node: k,
        steps_per_rotation: st.accepted as f64,
        stiff_steps_per_rotation: st.stiff_accepted as f64,
        rejected_per_rotation: st.rejected as f64,
        rhs_per_rotation: st.evaluations as f64,
        rotation_wall_s: t.elapsed().as_secs_f64(),
        max_penetration_um: sim.metrics.deepest_penetration,
        stiffness_per_s: stiffness(sim),
    }))
}

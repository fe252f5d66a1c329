//! The WGSL kernels against the CPU path, on whatever adapter wgpu finds (in CI: Mesa's
//! lavapipe, installed by .ci/run). Tolerances: f32 — error per velocity (or entry) at most
//! 1e-5 of the largest; f64 — at most 1e-12. Where no adapter exists the tests say that they
//! were skipped and why — except in CI with lavapipe installed, where that is a failure.
//!
//! One test binary, one file per kernel family: `point_sums`, `surface` (the swimmer's
//! quadrature and matrix blocks), `coupling` (the coupled right-hand side, conjugate
//! gradients, sweeps), `network` (repulsion, link forces), `flow` (images, snapshots' flow),
//! `workgroups` (shrunken kernels); the shared set-ups are here.

#[path = "../common/mod.rs"]
mod common;

mod coupling;
mod flow;
mod network;
mod point_sums;
mod surface;
mod workgroups;

use glam::DVec3;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::backend::gpu::{choose, Choice, GpuDevice, GpuEvaluator, GpuParams, Precision};
use swimnet::backend::{DeviceCoupling, Evaluator, Targets};
use swimnet::config::{Config, LoadedConfig};
use swimnet::ode::Rhs;
use swimnet::rng::SplitMix64;

fn lavapipe_installed() -> bool {
    ["/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d"]
        .iter()
        .any(|d| {
            std::fs::read_dir(d)
                .map(|r| {
                    r.filter_map(|e| e.ok())
                        .any(|e| e.file_name().to_string_lossy().starts_with("lvp_icd"))
                })
                .unwrap_or(false)
        })
}

/// The GPU evaluator in precision `p`, or None (with the reason printed) when the tests
/// cannot run here.
fn gpu(p: Precision) -> Option<GpuEvaluator> {
    gpu_with(p, GpuParams::default())
}

/// [`gpu`] with the kernels' sizes `params`.
fn gpu_with(p: Precision, params: GpuParams) -> Option<GpuEvaluator> {
    match choose(Choice::Any) {
        Some((adapter, s)) => {
            if p == Precision::F64 && !s.shader_f64 {
                eprintln!("skipped: the adapter {} has no SHADER_F64", s.name);
                return None;
            }
            let dev =
                GpuDevice::open_with(&adapter, s, Some(p), params).expect("the adapter opens");
            Some(GpuEvaluator::new(dev))
        }
        None => {
            if std::env::var("CI").as_deref() == Ok("true") && lavapipe_installed() {
                panic!("CI with lavapipe installed, but wgpu finds no adapter (is XDG_RUNTIME_DIR set?)");
            }
            eprintln!("skipped: wgpu finds no GPU adapter on this machine");
            None
        }
    }
}

fn tolerance(p: Precision) -> f64 {
    match p {
        Precision::F32 => 1e-5,
        Precision::F64 => 1e-12,
    }
}

fn worst(a: &[DVec3], b: &[DVec3]) -> f64 {
    let scale = b.iter().map(|v| v.length()).fold(0.0, f64::max);
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, f64::max)
        / scale
}

fn random_points(n: usize, seed: u64, scale: f64) -> Vec<DVec3> {
    let mut r = SplitMix64::new(seed);
    (0..n)
        .map(|_| DVec3::new(r.uniform() - 0.5, r.uniform() - 0.5, r.uniform() - 0.5) * scale)
        .collect()
}

fn coarse() -> (swimnet::bem::swimmer::SwimmerModel, Vec<DVec3>) {
    let mut c = Config::default();
    c.mesh.body_vertices = 42;
    c.mesh.flagellum_around = 4;
    c.mesh.flagellum_along = 24;
    let cfg = LoadedConfig {
        config: c,
        ..LoadedConfig::builtin()
    };
    let (m, sol, _) = swimnet::setup::swimmer::newtonian(&cfg, &CpuEvaluator::default()).unwrap();
    (m, sol.traction)
}

/// How far `got` is from `reference`: the largest node-velocity difference relative to the
/// largest node velocity, and the relative differences of U, Ω_B, Ω_F.
fn differences(
    got: &swimnet::solve::CoupledSolution,
    reference: &swimnet::solve::CoupledSolution,
) -> [f64; 4] {
    let vmax = reference
        .node_velocity
        .iter()
        .map(|v| v.length())
        .fold(0.0, f64::max);
    assert!(vmax > 0.0);
    let rel = |a: DVec3, b: DVec3| (a - b).length() / b.length();
    [
        worst(&got.node_velocity, &reference.node_velocity) / vmax,
        rel(got.velocity, reference.velocity),
        rel(got.body_rate, reference.body_rate),
        (got.motor_rate - reference.motor_rate).abs() / reference.motor_rate.abs(),
    ]
}

/// A simulation of a small lattice with the coarse swimmer a spacing and a half inside it, on
/// `backend` in `precision`, and the state there.
fn inside_lattice(
    backend: &str,
    precision: &str,
    anchor_flow: &str,
    anchor_solver: &str,
) -> (swimnet::sim::Simulation, Vec<f64>) {
    inside_lattice_with(backend, precision, anchor_flow, anchor_solver, "")
}

/// As [`inside_lattice`], with more lines of `[run.coupling]`.
fn inside_lattice_with(
    backend: &str,
    precision: &str,
    anchor_flow: &str,
    anchor_solver: &str,
    coupling: &str,
) -> (swimnet::sim::Simulation, Vec<f64>) {
    inside_lattice_run(backend, precision, anchor_flow, anchor_solver, coupling, "")
}

/// As [`inside_lattice_with`], with more lines of `[run]` too.
fn inside_lattice_run(
    backend: &str,
    precision: &str,
    anchor_flow: &str,
    anchor_solver: &str,
    coupling: &str,
    run: &str,
) -> (swimnet::sim::Simulation, Vec<f64>) {
    inside_lattice_contact(
        backend,
        precision,
        anchor_flow,
        anchor_solver,
        coupling,
        run,
        "",
    )
}

/// As [`inside_lattice_run`], with lines of `[network.contact]` too.
fn inside_lattice_contact(
    backend: &str,
    precision: &str,
    anchor_flow: &str,
    anchor_solver: &str,
    coupling: &str,
    run: &str,
    contact: &str,
) -> (swimnet::sim::Simulation, Vec<f64>) {
    let text = format!(
        r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16
[network]
nodes = [3, 6, 6]
stiffness = 25.0
anchor_flow = "{anchor_flow}"
[network.contact]
{contact}
[run]
backend = "{backend}"
precision = "{precision}"
{run}
[run.coupling]
anchor_solver = "{anchor_solver}"
{coupling}
"#
    );
    let config: Config = toml::from_str(&text).unwrap();
    let cfg = LoadedConfig {
        config,
        ..LoadedConfig::builtin()
    };
    let sim = swimnet::setup::simulation(cfg.clone(), None).unwrap();
    let (lo, _) = sim.network_box.unwrap();
    let s = cfg
        .config
        .network
        .spacing_or_default(cfg.config.swimmer.body_radius);
    let mut y = sim.y.clone();
    let mut c = sim.dynamics.layout.view(&y).centre();
    c.x = lo.x + 1.5 * s;
    sim.dynamics.layout.view_mut(&mut y).set_centre(c);
    (sim, y)
}

/// The lattice's spacing: its shortest links (the axial ones; the diagonals are √2 longer).
fn spacing(sim: &swimnet::sim::Simulation) -> f64 {
    sim.dynamics
        .network
        .links
        .rest_length0
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// Displace `sim`'s state `y` reproducibly: every free node by up to 5 % of the spacing,
/// every rest length by up to ±1 %, the free node nearest the body to 0.5 δ inside its
/// surface; and destroy link 5.
fn disturb(sim: &mut swimnet::sim::Simulation, y: &mut [f64]) {
    let layout = sim.dynamics.layout;
    let s = spacing(sim);
    let mut r = SplitMix64::new(11);
    let x = layout.view(y).centre();
    let net = &sim.dynamics.network;
    let mut nearest = (f64::INFINITY, 0);
    for k in 0..layout.nodes {
        if net.anchored[k] {
            continue;
        }
        let p = layout.view(y).node(k);
        let d = DVec3::new(r.uniform() - 0.5, r.uniform() - 0.5, r.uniform() - 0.5) * (0.1 * s);
        layout.view_mut(y).set_node(k, p + d);
        if (p - x).length() < nearest.0 {
            nearest = ((p - x).length(), k);
        }
    }
    let k = nearest.1;
    let dir = (layout.view(y).node(k) - x).normalize();
    let depth = sim.dynamics.repulsion.body_radius - 0.5 * sim.dynamics.repulsion.decay_length;
    layout.view_mut(y).set_node(k, x + dir * depth);
    for l in layout.view_mut(y).rest_lengths_mut() {
        *l *= 1.0 + 0.02 * (r.uniform() - 0.5);
    }
    sim.dynamics.network.links.intact[5] = false;
}

//! The WGSL kernels against the CPU path, on whatever adapter wgpu finds (in CI: Mesa's
//! lavapipe, installed by .ci/run). Tolerances: f32 — error per velocity (or entry) at most
//! 1e-5 of the largest; f64 — at most 1e-12. Where no adapter exists the tests say that they
//! were skipped and why — except in CI with lavapipe installed, where that is a failure.

mod common;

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

fn point_sums(p: Precision) {
    point_sums_with(p, GpuParams::default())
}

fn point_sums_with(p: Precision, params: GpuParams) {
    let Some(g) = gpu_with(p, params) else { return };
    // more targets and sources than one workgroup tile, not multiples of it
    let targets = random_points(1000, 1, 4.0);
    let mut sources = random_points(1501, 2, 4.0);
    sources[7] = targets[3]; // a target on a source (r = 0)
    let forces = random_points(1501, 3, 100.0);
    let mut a = vec![DVec3::ZERO; targets.len()];
    let mut b = vec![DVec3::ZERO; targets.len()];
    g.point_velocities(&targets, &sources, &forces, 0.0796, 1.3, &mut a);
    CpuEvaluator::default().point_velocities(&targets, &sources, &forces, 0.0796, 1.3, &mut b);
    let e = worst(&a, &b);
    eprintln!("point sums {}: {e:.3e}", p.name());
    assert!(e <= tolerance(p), "point sums {}: {e:.3e}", p.name());
    assert!(!g.has_failed());
}

/// Sums over many sources (10⁵, forces of one sign as a network's weight would give), in
/// f32: the interactions are f32, each tile of 64 summed in f32, the tiles accumulated with
/// compensation, so the error stays near that of the interactions (measured 4.6e-7 of the
/// largest velocity; 5.2e-6 without the compensation) — asserted at 2e-6. Also the check
/// that every source counts: lavapipe ends a loop after 65 535 iterations, which dropped all
/// sources past the 63 500th (error 0.36) until the sources were split into dispatches.
#[test]
fn f32_sums_over_many_sources_keep_their_accuracy() {
    let p = Precision::F32;
    let Some(g) = gpu(p) else { return };
    let targets = random_points(256, 11, 40.0);
    let m = 100_000;
    let sources = random_points(m, 12, 40.0);
    let forces: Vec<DVec3> = random_points(m, 13, 1.0)
        .into_iter()
        .map(|f| f + DVec3::new(0.5, 0.3, 0.1))
        .collect();
    let mut a = vec![DVec3::ZERO; targets.len()];
    let mut b = vec![DVec3::ZERO; targets.len()];
    g.point_velocities(&targets, &sources, &forces, 0.0796, 1.0, &mut a);
    CpuEvaluator::default().point_velocities(&targets, &sources, &forces, 0.0796, 1.0, &mut b);
    assert!(!g.has_failed());
    let e = worst(&a, &b);
    eprintln!("f32 point sums over 1e5 sources: {e:.3e}");
    assert!(e <= 2e-6, "{e:.3e}");
}

#[test]
fn point_sums_f32() {
    point_sums(Precision::F32)
}

#[test]
fn point_sums_f64() {
    point_sums(Precision::F64)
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

fn surface_sums(p: Precision) {
    surface_sums_with(p, GpuParams::default())
}

fn surface_sums_with(p: Precision, params: GpuParams) {
    let Some(g) = gpu_with(p, params) else { return };
    let (m, traction) = coarse();
    let s = &m.surface;
    // far targets, and near ones just off the surface (0.002–0.05 μm along the normal)
    let mut targets = random_points(300, 5, 12.0);
    targets.retain(|x| s.mesh.nodes.iter().all(|n| (*x - *n).length() > 0.5));
    let far_count = targets.len();
    let ne = s.mesh.elements.len();
    for (e, d) in [(3usize, 0.002), (40, 0.01), (ne / 2, 0.05), (ne - 1, 0.02)] {
        let (x, _, _) = s.mesh.element(e).eval(0.2, 0.3);
        targets.push(x + s.mesh.normal(e, 0.2, 0.3) * d);
    }
    let mut a = vec![DVec3::ZERO; targets.len()];
    let mut b = vec![DVec3::ZERO; targets.len()];
    g.surface_velocities(&targets, s, &traction, m.epsilon, 1.0, &mut a);
    CpuEvaluator::default().surface_velocities(&targets, s, &traction, m.epsilon, 1.0, &mut b);
    let (ef, en) = (
        worst(&a[..far_count], &b[..far_count]),
        worst(&a[far_count..], &b[far_count..]),
    );
    eprintln!("surface sums {}: far {ef:.3e}, near {en:.3e}", p.name());
    assert!(
        ef <= tolerance(p) && en <= tolerance(p),
        "surface sums {}: far {ef:.3e} near {en:.3e}",
        p.name()
    );
}

#[test]
fn surface_sums_near_and_far_f32() {
    surface_sums(Precision::F32)
}

#[test]
fn surface_sums_near_and_far_f64() {
    surface_sums(Precision::F64)
}

fn blocks(p: Precision) {
    let Some(g) = gpu(p) else { return };
    let s = swimnet::bem::Surface::new(
        swimnet::mesh::sphere::sphere(0.6, 60, DVec3::ZERO).unwrap(),
        Default::default(),
    );
    let nn = s.mesh.nodes.len();
    let ld = 3 * nn + 5; // a leading dimension wider than the block
                         // the surface's own nodes (singular and near pairs) and points off it
    let pts = {
        let mut v = random_points(40, 9, 5.0);
        v.push(DVec3::new(0.61, 0.0, 0.0));
        v
    };
    for targets in [Targets::SurfaceNodes, Targets::Points(&pts)] {
        let nt = targets.len(&s);
        let mut a = vec![7.0; 3 * nt * ld];
        let mut b = vec![7.0; 3 * nt * ld];
        g.assemble(targets, &s, 4e-5, 1.0, &mut a, ld);
        CpuEvaluator::default().assemble(targets, &s, 4e-5, 1.0, &mut b, ld);
        let scale = b.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let err = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
            / scale;
        eprintln!("block {}: {err:.3e}", p.name());
        assert!(err <= tolerance(p), "block {}: {err:.3e}", p.name());
        // the columns past the block are left alone
        assert!((0..3 * nt).all(|r| (3 * nn..ld).all(|c| a[r * ld + c] == 7.0)));
    }
}

#[test]
fn matrix_blocks_f32() {
    blocks(Precision::F32)
}

#[test]
fn matrix_blocks_f64() {
    blocks(Precision::F64)
}

#[test]
fn short_coupled_run_matches_the_cpu() {
    if gpu(Precision::F64).is_none() {
        return;
    }
    let text = r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16
[network]
nodes = [2, 4, 4]
[run]
t_end = 0.01
output_interval = 0.002
vtk_interval = 0.0
checkpoint_interval = 0.0
precision = "f64"
[run.ode]
rtol = 1e-5
atol = 1e-7
"#;
    let d = common::tempdir();
    let cfg = d.path().join("c.toml");
    std::fs::write(&cfg, text).unwrap();
    // And with the coupling sweeps and the network forces on the device.
    let cfg_device = d.path().join("device.toml");
    std::fs::write(
        &cfg_device,
        format!("{text}[run.coupling]\nsweeps = \"device\"\n"),
    )
    .unwrap();
    let cfg_forces = d.path().join("forces.toml");
    std::fs::write(
        &cfg_forces,
        text.replace(
            "precision = \"f64\"\n",
            "precision = \"f64\"\nnetwork_forces = \"device\"\n",
        ),
    )
    .unwrap();
    let mut sums = Vec::new();
    for (name, backend, cfg) in [
        ("cpu", "cpu", &cfg),
        ("gpu", "gpu", &cfg),
        ("gpu_sweeps", "gpu", &cfg_device),
        ("gpu_forces", "gpu", &cfg_forces),
    ] {
        let out = d.path().join(name);
        let o = common::swimnet(&[
            "run",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--backend",
            backend,
            "-q",
        ]);
        assert!(
            o.status.success(),
            "{backend}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let log = std::fs::read_to_string(out.join("run.log")).unwrap();
        let on_device = log.contains("coupling sweeps: on the device");
        assert_eq!(on_device, name == "gpu_sweeps", "{name}: {log}");
        let sweeps = if on_device { "device" } else { "host" };
        assert_eq!(v["coupling_sweeps"], sweeps, "{name}");
        let forces_there = log.contains("network forces: on the device");
        assert_eq!(forces_there, name == "gpu_forces", "{name}: {log}");
        let forces = if forces_there { "device" } else { "host" };
        assert_eq!(v["network_forces"], forces, "{name}");
        sums.push(v);
    }
    assert!(
        sums[1]["backend"].as_str().unwrap().starts_with("gpu"),
        "{}",
        sums[1]["backend"]
    );
    assert_eq!(sums[1]["precision"], "f64");
    // The GPU run's summary says what crossed the bus per right-hand side; the CPU's has none.
    assert!(sums[0]["host_device_per_rhs"].is_null());
    let traffic = &sums[1]["host_device_per_rhs"];
    for key in ["bytes_up", "bytes_down", "submissions"] {
        assert!(traffic[key].as_f64().unwrap() > 0.0, "{key}: {traffic}");
    }
    for key in [
        "mean_speed_norm",
        "min_speed_norm",
        "max_speed_norm",
        "mean_pe_fN_um",
    ] {
        let a = sums[0][key].as_f64().unwrap();
        for (name, v) in [
            ("gpu", &sums[1]),
            ("gpu, sweeps on the device", &sums[2]),
            ("gpu, network forces on the device", &sums[3]),
        ] {
            let b = v[key].as_f64().unwrap();
            let rel = (a - b).abs() / a.abs().max(1e-300);
            eprintln!("{key}: cpu {a} {name} {b} ({rel:.2e})");
            assert!(rel < 1e-8, "{key}: cpu {a} {name} {b}");
        }
    }
}

/// Device buffers are reused between calls: a small call after a large one (same buffers,
/// stale values beyond the small sizes) and the large one again still equal the CPU.
#[test]
fn reused_buffers_do_not_leak_between_calls() {
    let p = Precision::F32;
    let Some(g) = gpu(p) else { return };
    let cpu = CpuEvaluator::default();
    for (n, m, seed) in [(700, 900, 10), (37, 45, 20), (700, 900, 30), (5, 3, 40)] {
        let targets = random_points(n, seed, 3.0);
        let sources = random_points(m, seed + 1, 3.0);
        let forces = random_points(m, seed + 2, 50.0);
        let mut a = vec![DVec3::ZERO; n];
        let mut b = vec![DVec3::ZERO; n];
        g.point_velocities(&targets, &sources, &forces, 0.05, 1.0, &mut a);
        cpu.point_velocities(&targets, &sources, &forces, 0.05, 1.0, &mut b);
        assert!(!g.has_failed(), "the GPU path fell back to the CPU");
        let e = worst(&a, &b);
        assert!(e <= tolerance(p), "{n} × {m}: {e:.3e}");
    }
}

/// The host↔device counters count what a point-sum call moves: one submission; up, the
/// targets and the source positions (4 values each, kept on the device while they repeat),
/// the forces (4 values each) and the parameters (four u32, ε² and the scale), each padded
/// to 16 bytes; down, the 4 values per target. A second call at the same positions uploads
/// only the forces and the parameters. The CPU evaluator reports none.
#[test]
fn host_device_traffic_is_counted() {
    assert!(CpuEvaluator::default().transfers().is_none());
    for p in [Precision::F32, Precision::F64] {
        let Some(g) = gpu(p) else { return };
        let sz = match p {
            Precision::F32 => 4u64,
            Precision::F64 => 8,
        };
        let pad = |b: u64| b.div_ceil(16) * 16;
        // Other seeds for each size: points drawn from one seed would be the beginning of
        // an earlier upload and found on the device (what the known sums rely on).
        for (n, m, seed) in [(700usize, 900usize, 7), (5, 3, 70)] {
            let targets = random_points(n, seed, 3.0);
            let sources = random_points(m, seed + 1, 3.0);
            let mut a = vec![DVec3::ZERO; n];
            let (n64, m64) = (n as u64, m as u64);
            for (call, seed) in [(0, seed + 2), (1, seed + 3)] {
                let forces = random_points(m, seed, 50.0);
                let before = g.transfers().unwrap();
                g.point_velocities(&targets, &sources, &forces, 0.05, 1.0, &mut a);
                assert!(!g.has_failed());
                let d = g.transfers().unwrap() - before;
                assert_eq!(d.submissions, 1, "{p:?} {n} × {m}");
                assert_eq!(d.bytes_down, 4 * n64 * sz, "{p:?} {n} × {m}");
                let positions = if call == 0 {
                    pad(4 * n64 * sz) + pad(4 * m64 * sz)
                } else {
                    0
                };
                assert_eq!(
                    d.bytes_up,
                    positions + pad(4 * m64 * sz) + pad(16 + 2 * sz),
                    "{p:?} {n} × {m}, call {call}"
                );
            }
        }
    }
}

/// Positions kept on the device are used again only for exactly the same bytes (or the
/// beginning of a longer upload): a source moved by one ulp is uploaded anew, positions asked
/// for again after more distinct arrays than the device keeps still give the CPU's sums, and
/// sources that begin the targets' upload are found there.
#[test]
fn kept_positions_are_reused_only_when_equal() {
    let p = Precision::F64;
    let Some(g) = gpu(p) else { return };
    let cpu = CpuEvaluator::default();
    let (n, m) = (130, 170);
    let targets = random_points(n, 1, 3.0);
    let sources = random_points(m, 2, 3.0);
    let forces = random_points(m, 3, 50.0);
    let check = |t: &[DVec3], s: &[DVec3], what: &str| {
        let mut a = vec![DVec3::ZERO; t.len()];
        let mut b = vec![DVec3::ZERO; t.len()];
        g.point_velocities(t, s, &forces, 0.05, 1.0, &mut a);
        cpu.point_velocities(t, s, &forces, 0.05, 1.0, &mut b);
        assert!(!g.has_failed());
        let e = worst(&a, &b);
        assert!(e <= tolerance(p), "{what}: {e:.3e}");
    };
    check(&targets, &sources, "first");
    let mut moved = sources.clone();
    moved[m / 2].y = f64::from_bits(moved[m / 2].y.to_bits() + 1);
    let before = g.transfers().unwrap();
    check(&targets, &moved, "one source moved by one ulp");
    let d = g.transfers().unwrap() - before;
    let pad = |b: u64| b.div_ceil(16) * 16;
    assert_eq!(d.bytes_up, 2 * pad(4 * m as u64 * 8) + pad(16 + 16));
    for k in 0..12 {
        let t = random_points(n, 100 + k, 3.0);
        check(&t, &sources, "another target set");
    }
    check(&targets, &sources, "the first again");
    check(&targets, &moved, "the moved one again");
    // Sources that are the beginning of the targets' upload are found there: only the
    // forces and the parameters go up, and the sums are still right.
    let head = &targets[..n / 2];
    let part_forces = &forces[..n / 2];
    let mut a = vec![DVec3::ZERO; n];
    let mut b = vec![DVec3::ZERO; n];
    let before = g.transfers().unwrap();
    g.point_velocities(&targets, head, part_forces, 0.05, 1.0, &mut a);
    let d = g.transfers().unwrap() - before;
    cpu.point_velocities(&targets, head, part_forces, 0.05, 1.0, &mut b);
    assert!(worst(&a, &b) <= tolerance(p));
    assert_eq!(d.bytes_up, pad(4 * (n / 2) as u64 * 8) + pad(16 + 16));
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

/// The coupled right-hand side on the GPU against the CPU's f64 path, inside a lattice (the
/// sums at the swimmer, the anchors and every node; the swimmer operator assembled on the
/// device too): f64 to 1e-12 relative on every node velocity and on U, Ω_B, Ω_F; f32 to
/// the accuracy docs/results.md states (1e-5 of the largest node velocity, 1e-5 relative on
/// U, Ω_B, Ω_F; measured 2.5e-6 and 3e-7). And what one evaluation at a new state moves across the bus: the network's
/// positions and forces once (not once per coupling sweep), swimmer-sized vectors per sweep,
/// and 2 s + 3 submissions for s sweeps (one more where f_A's flow reaches the free nodes),
/// plus, for the iterative anchor solve, one or two per solve on an f64 device (the
/// iteration runs there) or one per product in f32 (iterated on the host).
#[test]
fn coupled_right_hand_side_on_the_gpu_matches_the_cpu() {
    let Some(probe) = gpu(Precision::F32) else {
        return;
    };
    let f64_offered = probe.device.adapter.shader_f64;
    drop(probe);
    for (flow, solver) in [("all", "dense"), ("anchors_and_swimmer", "iterative")] {
        let (mut cpu, y) = inside_lattice("cpu", "auto", flow, solver);
        let mut dy = vec![0.0; y.len()];
        cpu.dynamics.eval(0.0, &y, &mut dy).unwrap();
        let reference = cpu.dynamics.last.clone();
        let vmax = reference
            .node_velocity
            .iter()
            .map(|v| v.length())
            .fold(0.0, f64::max);
        assert!(vmax > 0.0);
        let precisions: &[&str] = if f64_offered {
            &["f64", "f32"]
        } else {
            &["f32"]
        };
        for &p in precisions {
            let (mut g, _) = inside_lattice("gpu", p, flow, solver);
            assert!(g.dynamics.eval.name().starts_with("gpu"));
            let mut dg = vec![0.0; y.len()];
            g.dynamics.eval(0.0, &y, &mut dg).unwrap();
            let [node, du, dob, dof] = differences(&g.dynamics.last, &reference);
            eprintln!(
                "{flow}, {solver}, {p}: node velocities {node:.2e}, U {du:.2e}, Ω_B {dob:.2e}, Ω_F {dof:.2e}"
            );
            let tol = if p == "f64" { 1e-12 } else { 1e-5 };
            for (what, e) in [("node", node), ("U", du), ("Ω_B", dob), ("Ω_F", dof)] {
                assert!(
                    e <= tol,
                    "{flow}, {solver}, {p}: {what} {e:.3e} > {tol:.0e}"
                );
            }

            // One more evaluation at a moved state: what crosses the bus.
            let moved: Vec<f64> = y.iter().zip(&dg).map(|(a, d)| a + 1e-6 * d).collect();
            let t0 = g.dynamics.eval.transfers().unwrap();
            let cg0 = g.dynamics.system.anchor_stats;
            g.dynamics.eval(1e-6, &moved, &mut dg).unwrap();
            let d = g.dynamics.eval.transfers().unwrap() - t0;
            let stats = g.dynamics.system.anchor_stats;
            let (cg_iterations, solves) =
                (stats.iterations - cg0.iterations, stats.solves - cg0.solves);
            let s = g.dynamics.last.iterations as u64;
            let sz = if p == "f64" { 8u64 } else { 4 };
            let n = g.dynamics.layout.nodes as u64;
            let na = g.dynamics.system.anchors.len() as u64;
            let model = &g.dynamics.system.model;
            let ns = model.nodes().len() as u64;
            eprintln!("  moved state: {s} sweeps, {solves} anchor solves, {cg_iterations} CG iterations, {d:?}");
            // (one more where f_A's flow reaches the free nodes: their point sum then waits
            // for f_A).
            let extra = u64::from(flow == "all");
            // New positions kept on the device per right-hand side: only those that moved.
            // Printed reading: the known sums' targets (every node, then the swimmer's nodes;
            // the sources are found inside), the anchors, the free nodes. Consistent reading:
            // the node positions, the known sums' targets (swimmer nodes, anchors), the
            // anchors, the free nodes. Never the swimmer's nodes, far-rule points or tables
            // again (they were kept from the first evaluation).
            assert_eq!(d.kept_uploads, 3 + extra, "{flow}, {solver}, {p}: {d:?}");
            let sums = 2 * s + 3 + extra;
            if solver == "dense" {
                assert_eq!(d.submissions, sums, "{flow}, {solver}, {p}");
            } else if p == "f64" {
                // On the device: a batch of iterations per submission, the batch one more
                // than the last solve took, so that a solve takes one or two.
                assert!(
                    d.submissions > sums && d.submissions <= sums + 2 * solves,
                    "{flow}, {solver}, {p}: {} submissions for {solves} solves",
                    d.submissions
                );
            } else {
                // f32: iterated on the host, one submission per product (the start's too).
                assert_eq!(
                    d.submissions,
                    sums + cg_iterations + solves,
                    "{flow}, {solver}, {p}"
                );
            }
            // Network-sized: the targets (swimmer nodes, anchors, free nodes), source
            // positions, forces, then the free nodes for the surface sum, once (and the
            // free nodes' point sum again where f_A's flow reaches them);
            // swimmer-sized per sum: the nodal density (the far-rule forces are made on the
            // device), anchor vectors; 64 bytes of parameters.
            let once = 4 * sz * (ns + 5 * n);
            let per_sum = 4 * sz * (ns + 2 * na) + 64;
            let bound = once + d.submissions * per_sum;
            assert!(
                d.bytes_up <= bound,
                "{flow}, {solver}, {p}: {} bytes up > {bound}",
                d.bytes_up
            );
            assert!(
                d.bytes_down <= 4 * sz * (ns + 2 * n + d.submissions * (ns + na)),
                "{flow}, {solver}, {p}: {} bytes down",
                d.bytes_down
            );
        }
    }
}

/// Conjugate gradients on the device against the host's iteration with the CPU's sums, on a
/// disturbed 8 × 8 × 8 lattice of anchors (spacing 1.24 μm, ε_N = 0.0796 μm): the same
/// solution (to 1e-12 of its size), the same number of iterations (±1: the dot products are
/// summed in another order), one submission when the batch holds the whole solve, x
/// started from a guess; and the host's error when the iteration limit is too low.
#[test]
fn conjugate_gradients_on_the_device_match_the_host() {
    conjugate_gradients_with(GpuParams::default());
}

/// The kernels with shrunken workgroups (8 and 32 instead of 64 and 256): the tiles of the
/// point sums and the reductions of the conjugate gradients run many times on these inputs,
/// and must give the CPU's numbers as the default sizes do.
#[test]
fn the_kernels_with_small_workgroups_match_the_cpu() {
    let small = GpuParams {
        workgroup: 8,
        wide: 32,
    };
    point_sums_with(Precision::F64, small);
    point_sums_with(Precision::F32, small);
    surface_sums_with(Precision::F64, small);
    conjugate_gradients_with(small);
    if let Some((adapter, s)) = choose(Choice::Any) {
        let bad = GpuParams {
            workgroup: 48,
            wide: 256,
        };
        let e = GpuDevice::open_with(&adapter, s, None, bad)
            .err()
            .expect("a workgroup of 48 is refused")
            .to_string();
        assert!(
            e.contains("GpuParams") && e.contains("powers of two"),
            "{e}"
        );
    }
}

fn conjugate_gradients_with(params: GpuParams) {
    let Some(g) = gpu_with(Precision::F64, params) else {
        return;
    };
    let mut r = SplitMix64::new(5);
    let mut points = Vec::new();
    for i in 0..8 {
        for j in 0..8 {
            for k in 0..8 {
                let jitter = DVec3::new(r.uniform(), r.uniform(), r.uniform()) * 0.1;
                points.push(DVec3::new(i as f64, j as f64, k as f64) * 1.24 + jitter);
            }
        }
    }
    let n = points.len();
    let b = random_points(n, 21, 10.0);
    let guess = random_points(n, 22, 0.01);
    let (eps, mu, tol) = (0.0796, 1.0, 1e-12);
    let cpu = CpuEvaluator::default();
    let mut xh = guess.clone();
    let apply =
        |x: &[DVec3], y: &mut [DVec3]| cpu.point_velocities(&points, &points, x, eps, mu, y);
    let host = swimnet::solve::anchors::conjugate_gradients(apply, &b, &mut xh, tol, 1000).unwrap();
    let mut xd = guess.clone();
    let before = g.transfers().unwrap();
    let device = g
        .point_conjugate_gradients(&points, eps, mu, &b, &mut xd, tol, 1000)
        .expect("an f64 device iterates itself")
        .unwrap();
    let d = g.transfers().unwrap() - before;
    let e = worst(&xd, &xh);
    eprintln!("{n} anchors: host {host} iterations, device {device} ({d:?}), difference {e:.2e}");
    assert!(host > 5);
    assert!(device.abs_diff(host) <= 1, "host {host}, device {device}");
    assert!(e <= 1e-12, "{e:.3e}");
    // Up: positions, b, x and the scalars; down: the scalars and x, per submission.
    let vec = 4 * 8 * n as u64;
    assert!(d.bytes_up <= 3 * vec + 256, "{d:?}");
    assert_eq!(d.bytes_down, d.submissions * (vec + 64), "{d:?}");
    // The next solve is batched to what this one took: one submission.
    let mut again = guess.clone();
    let before = g.transfers().unwrap();
    g.point_conjugate_gradients(&points, eps, mu, &b, &mut again, tol, 1000)
        .unwrap()
        .unwrap();
    assert_eq!((g.transfers().unwrap() - before).submissions, 1);
    assert_eq!(again, xd, "the same solve twice on the device");
    // Too few iterations allowed: the host's error.
    let mut x = guess.clone();
    let e = g
        .point_conjugate_gradients(&points, eps, mu, &b, &mut x, tol, 3)
        .unwrap()
        .unwrap_err()
        .to_string();
    assert!(e.contains("did not reach the relative residual"), "{e}");
    assert!(!g.has_failed());
}

/// The coupling sweeps on the device (`run.coupling.sweeps = "device"`: the two inverses
/// kept there, one submission per sweep) against the host's sweeps with the CPU's sums, both
/// readings of equation (13), every correction by the whole inverse on both sides (the
/// host's reduced basis off): f64 to 1e-12 relative on every node velocity and on U, Ω_B,
/// Ω_F, the same number of sweeps. At a moved state: s + 4 submissions for s sweeps (one
/// more where f_A's flow reaches the free nodes) against 2 s + 3 on the host (the first
/// swimmer solve is in the first sweep's submission), and per sweep only the two norms of
/// the stop test come back. The swimmer is turned against the lab.
#[test]
fn coupling_sweeps_on_the_device_match_the_host() {
    let Some(probe) = gpu(Precision::F64) else {
        return;
    };
    drop(probe);
    let exact = "basis_tolerance = 0.0";
    for flow in ["all", "anchors_and_swimmer"] {
        let (mut cpu, mut y) = inside_lattice_with("cpu", "auto", flow, "dense", exact);
        assert!(!cpu.dynamics.system.device_sweeps);
        // Turned against the lab, so that the anchor block's frame (the lab's) and the
        // swimmer's differ.
        let q = glam::DQuat::from_axis_angle(DVec3::new(1.0, 0.2, -0.1).normalize(), 0.7);
        cpu.dynamics.layout.view_mut(&mut y).set_orientation(q);
        let mut dy = vec![0.0; y.len()];
        cpu.dynamics.eval(0.0, &y, &mut dy).unwrap();
        let reference = cpu.dynamics.last.clone();
        let coupling = format!("{exact}\nsweeps = \"device\"");
        let (mut g, _) = inside_lattice_with("gpu", "f64", flow, "dense", &coupling);
        assert!(
            g.dynamics.system.device_sweeps,
            "{flow}: the inverses are kept"
        );
        let mut dg = vec![0.0; y.len()];
        g.dynamics.eval(0.0, &y, &mut dg).unwrap();
        let got = g.dynamics.last.clone();
        let stats = g.dynamics.system.stats;
        assert!(
            stats.device > 0 && stats.device == stats.exact,
            "{flow}: every correction made on the device: {stats:?}"
        );
        assert_eq!(got.iterations, reference.iterations, "{flow}: sweeps");
        let [node, du, dob, dof] = differences(&got, &reference);
        eprintln!(
            "{flow}: {} sweeps; node velocities {node:.2e}, U {du:.2e}, Ω_B {dob:.2e}, Ω_F {dof:.2e}",
            got.iterations
        );
        for (what, e) in [("node", node), ("U", du), ("Ω_B", dob), ("Ω_F", dof)] {
            assert!(e <= 1e-12, "{flow}: {what} {e:.3e} > 1e-12");
        }

        // A moved state: what crosses the bus.
        let moved: Vec<f64> = y.iter().zip(&dg).map(|(a, d)| a + 1e-6 * d).collect();
        let t0 = g.dynamics.eval.transfers().unwrap();
        let before = g.dynamics.system.stats.device;
        g.dynamics.eval(1e-6, &moved, &mut dg).unwrap();
        let d = g.dynamics.eval.transfers().unwrap() - t0;
        let s = g.dynamics.last.iterations as u64;
        let after = g.dynamics.system.stats;
        assert_eq!(after.device - before, s - 1, "{flow}: swept on the device");
        assert_eq!(
            after.device_predictions, 1,
            "{flow}: f_A predicted on the device"
        );
        // The same state on the CPU, from the same warm start: the anchor forces predicted
        // from the previous tractions (on the device there too), then the sweeps.
        cpu.dynamics.eval(1e-6, &moved, &mut dy).unwrap();
        let reference = &cpu.dynamics.last;
        let got = &g.dynamics.last;
        assert_eq!(
            got.iterations, reference.iterations,
            "{flow}: sweeps, moved"
        );
        let [moved_err, du, _, _] = differences(got, reference);
        assert!(
            moved_err <= 1e-12 && du <= 1e-12,
            "{flow}, moved: node velocities {moved_err:.3e}, U {du:.3e}"
        );
        let extra = u64::from(flow == "all");
        eprintln!("  moved state: {s} sweeps, node velocities {moved_err:.2e}, U {du:.2e}; {d:?}");
        // The known sums, the prediction, the first solve with the sweeps (one each), x and
        // f_A read back, the free nodes' surface sum (and their point sum with f_A).
        assert_eq!(d.submissions, s + 4 + extra, "{flow}: {d:?}");
        let n = g.dynamics.layout.nodes as u64;
        let na = g.dynamics.system.anchors.len() as u64;
        let ns = g.dynamics.system.model.nodes().len() as u64;
        // Down: the node-sized results of the sums outside the sweeps (the known sums, the
        // free nodes'), f_A predicted, 16 bytes per sweep, x and f_A once.
        let down = 32 * (2 * n + ns + na) + 32 * na + 16 * s + 8 * (3 * ns + 7) + 32 * na;
        assert!(
            d.bytes_down <= down,
            "{flow}: {} bytes down > {down}",
            d.bytes_down
        );
    }
}

/// With an anchor inside the swimmer's near-field bound (whose quadrature is the host's) the
/// device declines the sweeps and the host sweeps instead: the same velocities as the CPU.
#[test]
fn device_sweeps_leave_a_swimmer_near_the_anchors_to_the_host() {
    let Some(probe) = gpu(Precision::F64) else {
        return;
    };
    drop(probe);
    let exact = "basis_tolerance = 0.0";
    let (mut cpu, mut y) = inside_lattice_with("cpu", "auto", "all", "dense", exact);
    // Moved across to the pore next to an anchored face (y = lo): its anchors are within
    // the near bound of the body.
    let (lo, _) = cpu.network_box.unwrap();
    let s = spacing(&cpu);
    let mut c = cpu.dynamics.layout.view(&y).centre();
    c.y = lo.y + 0.5 * s;
    cpu.dynamics.layout.view_mut(&mut y).set_centre(c);
    let mut dy = vec![0.0; y.len()];
    cpu.dynamics.eval(0.0, &y, &mut dy).unwrap();
    let reference = cpu.dynamics.last.clone();
    let coupling = format!("{exact}\nsweeps = \"device\"");
    let (mut g, _) = inside_lattice_with("gpu", "f64", "all", "dense", &coupling);
    assert!(g.dynamics.system.device_sweeps);
    let mut dg = vec![0.0; y.len()];
    g.dynamics.eval(0.0, &y, &mut dg).unwrap();
    let stats = g.dynamics.system.stats;
    assert_eq!(stats.device, 0, "swept on the host: {stats:?}");
    assert!(stats.exact > 0, "{stats:?}");
    let [node, du, _, _] = differences(&g.dynamics.last, &reference);
    eprintln!("near the anchors: node velocities {node:.2e}, U {du:.2e}");
    assert!(node <= 1e-12 && du <= 1e-12, "node {node:.3e}, U {du:.3e}");
}

/// The repulsion made on the device, with the kernel's own exp (naga's f64 exp is wrong,
/// wgpu issue 6087), against the host's: one node pushed toward the body by a compressed
/// link, at gaps (|p| − R_S)/δ from −40 (inside the body: e^40) to 699.9 (e^−699.9, just
/// inside the cut) and 701 (past it: none). Σ f_R — that node's f_R, the other's link pulls
/// it outward — to 1e-14 relative (the exp to a few ulps), and the velocity it gives at a
/// target to 1e-13 of the CPU's.
#[test]
fn repulsion_on_the_device_matches_the_host_from_inside_to_the_cut() {
    use swimnet::backend::NetworkForces;
    use swimnet::network::{Links, Network};
    let Some(g) = gpu(Precision::F64) else {
        return;
    };
    let cpu = CpuEvaluator::default();
    let (r_s, delta) = (0.6204, 0.00816);
    let mut gaps: Vec<f64> = (-40..700).step_by(7).map(|k| k as f64 + 0.37).collect();
    gaps.extend([-0.5, 0.0, 699.9, 701.0]);
    let mut worst_total: f64 = 0.0;
    let mut worst_u: f64 = 0.0;
    for gap in gaps {
        let dir = DVec3::new(0.3, -0.5, 0.8).normalize();
        let a = dir * (r_s + gap * delta);
        let b = a + dir * 0.3 + DVec3::new(0.01, 0.02, -0.01);
        let links = Links {
            i: vec![0],
            j: vec![1],
            stiffness: vec![25.0],
            viscosity: vec![f64::INFINITY],
            rest_length0: vec![0.35],
            rest_length: vec![0.4],
            intact: vec![true],
        };
        let net = Network::new(vec![a, b], vec![false, false], links);
        let kept = g
            .keep_network(&net, &[])
            .unwrap()
            .expect("kept on an f64 device");
        let rest = [0.4];
        let forces = NetworkForces {
            kept: &kept,
            network: &net,
            rest: &rest,
            body_radius: r_s,
            decay_length: delta,
        };
        let targets = [DVec3::new(3.0, 0.5, 0.0), a + dir * 0.1];
        let mut u = [DVec3::ZERO; 2];
        let total = g
            .network_velocities(&targets, &[a, b], &forces, None, 0.05, 1.0, &mut u)
            .expect("made on the device")
            .unwrap();
        let (mut lf, mut rep, mut f) = (Vec::new(), Vec::new(), Vec::new());
        let host = forces.on_host(&[a, b], &mut lf, &mut rep, &mut f);
        let mut u_host = [DVec3::ZERO; 2];
        cpu.point_velocities(&targets, &[a, b], &f, 0.05, 1.0, &mut u_host);
        if gap > 700.0 {
            assert_eq!(host, DVec3::ZERO);
            assert_eq!(total, DVec3::ZERO, "past the cut");
        } else {
            // Scaled first: at e^−699 the squares of the components underflow.
            let m = host.abs().max_element();
            assert!(m > 0.0 && host.dot(dir) > 0.0, "gap {gap}: {host}");
            let rel = ((total - host) / m).length() / (host / m).length();
            worst_total = worst_total.max(rel);
            let e = |v: DVec3| v.to_array().map(|c| format!("{c:.6e}")).join(", ");
            assert!(
                rel <= 1e-14,
                "gap {gap}: Σ f_R ({}) against ({}) ({rel:.2e})",
                e(total),
                e(host)
            );
        }
        let e = worst(&u, &u_host);
        worst_u = worst_u.max(e);
        assert!(e <= 1e-13, "gap {gap}: velocities {e:.2e}");
    }
    eprintln!("Σ f_R worst {worst_total:.2e} relative, velocities {worst_u:.2e}");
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

/// The network's node forces made on the device (`run.network_forces = "device"`) in a
/// coupled right-hand side, against the CPU: a disturbed lattice (nodes displaced, rest
/// lengths off, a destroyed link, a node inside the body), both readings of eq. (13), and
/// with the sweeps on the device too: node velocities, U, Ω_B, Ω_F to 1e-12. At a moved
/// state: as many submissions and kept uploads as with the forces made on the host (they
/// are made in the first sum's submission), and the forces no longer go up — the bytes
/// up fall by at least their size (4 reals per node, twice where f_A's flow reaches the
/// free nodes) less f_A and the kernels' parameters.
#[test]
fn network_forces_on_the_device_match_the_cpu() {
    if gpu(Precision::F64).is_none() {
        return;
    }
    for (flow, sweeps) in [
        ("all", "host"),
        ("anchors_and_swimmer", "host"),
        ("all", "device"),
    ] {
        let prepare = |backend: &str, forces: &str| {
            let (mut sim, mut y) = inside_lattice_run(
                backend,
                if backend == "cpu" { "auto" } else { "f64" },
                flow,
                "dense",
                &format!("sweeps = \"{sweeps}\""),
                &format!("network_forces = \"{forces}\""),
            );
            disturb(&mut sim, &mut y);
            (sim, y)
        };
        let (mut cpu, y) = {
            let (mut sim, mut y) = inside_lattice_run(
                "cpu",
                "auto",
                flow,
                "dense",
                "",
                "network_forces = \"host\"",
            );
            disturb(&mut sim, &mut y);
            (sim, y)
        };
        let mut dy = vec![0.0; y.len()];
        cpu.dynamics.eval(0.0, &y, &mut dy).unwrap();
        let reference = cpu.dynamics.last.clone();
        let mut traffic = Vec::new();
        for forces in ["host", "device"] {
            let (mut g, _) = prepare("gpu", forces);
            assert_eq!(g.dynamics.network_forces_name(), forces);
            let mut dg = vec![0.0; y.len()];
            g.dynamics.eval(0.0, &y, &mut dg).unwrap();
            let [node, du, dob, dof] = differences(&g.dynamics.last, &reference);
            eprintln!(
                "{flow}, sweeps on the {sweeps}, forces on the {forces}: node velocities {node:.2e}, U {du:.2e}, Ω_B {dob:.2e}, Ω_F {dof:.2e}"
            );
            for (what, e) in [("node", node), ("U", du), ("Ω_B", dob), ("Ω_F", dof)] {
                assert!(e <= 1e-12, "{flow}, {sweeps}, {forces}: {what} {e:.3e}");
            }
            let made = g.dynamics.system.stats.device_forces;
            assert_eq!(made, u64::from(forces == "device"), "{forces}");
            let moved: Vec<f64> = y.iter().zip(&dy).map(|(a, d)| a + 1e-6 * d).collect();
            let t0 = g.dynamics.eval.transfers().unwrap();
            g.dynamics.eval(1e-6, &moved, &mut dg).unwrap();
            let d = g.dynamics.eval.transfers().unwrap() - t0;
            eprintln!(
                "  moved state: {} sweeps, {d:?}",
                g.dynamics.last.iterations
            );
            traffic.push((d, g.dynamics.last.iterations));
        }
        let ((host, s_host), (device, s_device)) = (traffic[0], traffic[1]);
        assert_eq!(s_host, s_device, "{flow}, {sweeps}: the same sweeps");
        assert_eq!(host.submissions, device.submissions, "{flow}, {sweeps}");
        assert_eq!(host.kept_uploads, device.kept_uploads, "{flow}, {sweeps}");
        let n = cpu.dynamics.layout.nodes as u64;
        let na = cpu.dynamics.system.anchors.len() as u64;
        let extra = u64::from(flow == "all");
        let saved = 32 * n * (1 + extra);
        let added = 32 * na * extra + 2 * 256;
        assert!(
            device.bytes_up + saved <= host.bytes_up + added,
            "{flow}, {sweeps}: {} bytes up with the forces on the device, {} on the host",
            device.bytes_up,
            host.bytes_up
        );
    }
}

/// The network's forces made on the device for more nodes than one dispatch of sources
/// (a 10 × 64 × 64 lattice: 40 960 nodes in two source chunks, 641 workgroups' sums of f_R),
/// stretched by 5 %, with the body in its first layer and a few nodes pressed on it or
/// inside: the velocities at 256 targets to 1e-12 of the CPU's with the host's forces (the
/// device's sums of the host's forces to 1e-13: what the forces alone change), Σ f_R to
/// 1e-12 relative.
#[test]
fn network_forces_over_many_sources_match_the_host() {
    use swimnet::backend::NetworkForces;
    use swimnet::network::lattice::{lattice, LatticeSpec};
    let Some(g) = gpu(Precision::F64) else {
        return;
    };
    let net = lattice(&LatticeSpec {
        nodes: [10, 64, 64],
        spacing: 1.2408,
        x0: 0.7204,
        stiffness: 25.0,
        viscosity: 10.0,
        perturbation: 0.1,
        seed: 3,
        regions: Vec::new(),
    });
    let n = net.node_count();
    assert!(n > swimnet::backend::gpu::point_sums::SOURCES_PER_DISPATCH);
    let (r_s, delta) = (
        0.6204,
        swimnet::network::repulsion::default_decay_length(0.6204),
    );
    // The body at a node of the first layer's middle, the nodes about it (lab axes).
    let centre = net.positions[n / 2 - 32 * 10] * DVec3::new(0.0, 1.0, 1.0)
        + DVec3::new(0.7204 - 0.2, 0.0, 0.0);
    let mut pos: Vec<DVec3> = net.positions.iter().map(|p| *p * 1.05 - centre).collect();
    // Three nodes pressed on the body (outside, at the surface, inside).
    let mut nearest: Vec<usize> = (0..n).collect();
    nearest.sort_by(|&a, &b| pos[a].length().total_cmp(&pos[b].length()));
    for (k, gap) in nearest.iter().take(3).zip([2.0, 0.0, -0.5]) {
        pos[*k] = pos[*k].normalize() * (r_s + gap * delta);
    }
    let mut rest = net.links.rest_length.clone();
    for (e, l) in rest.iter_mut().enumerate() {
        *l *= 1.0 + 0.01 * ((e % 7) as f64 - 3.0) / 3.0;
    }
    let kept = g.keep_network(&net, &[]).unwrap().expect("kept");
    let forces = NetworkForces {
        kept: &kept,
        network: &net,
        rest: &rest,
        body_radius: r_s,
        decay_length: delta,
    };
    let targets = random_points(256, 9, 20.0);
    let mut u = vec![DVec3::ZERO; targets.len()];
    let total = g
        .network_velocities(&targets, &pos, &forces, None, 0.0796, 1.0, &mut u)
        .expect("made on the device")
        .unwrap();
    let (mut lf, mut rep, mut f) = (Vec::new(), Vec::new(), Vec::new());
    let host = forces.on_host(&pos, &mut lf, &mut rep, &mut f);
    assert!(rep.iter().filter(|r| r.length() > 0.0).count() >= 3);
    let cpu = CpuEvaluator::default();
    let mut u_host = vec![DVec3::ZERO; targets.len()];
    cpu.point_velocities(&targets, &pos, &f, 0.0796, 1.0, &mut u_host);
    // And the device's sums of the host's forces: what the forces alone change.
    let mut u_sums = vec![DVec3::ZERO; targets.len()];
    g.point_velocities(&targets, &pos, &f, 0.0796, 1.0, &mut u_sums);
    let e = worst(&u, &u_host);
    let e_forces = worst(&u, &u_sums);
    let rel = (total - host).length() / host.length();
    eprintln!(
        "{n} nodes: velocities {e:.2e} of the CPU's ({e_forces:.2e} of the device's sums of the host's forces), Σ f_R {rel:.2e} (|Σ f_R| = {:.3e} fN)",
        host.length()
    );
    assert!(e <= 1e-12, "velocities {e:.2e}");
    assert!(
        e_forces <= 1e-13,
        "velocities {e_forces:.2e} from the forces alone"
    );
    assert!(rel <= 1e-12, "Σ f_R {total} against {host}");
}

/// `network.contact.body_flow = "sphere"`: the images are made on the host from the forces
/// there, the sums on the device — the right-hand side on the GPU in f64 against the CPU's to
/// 1e-12 (node velocities, U, Ω_B, Ω_F), and the images really change it (against "mesh").
/// The swimmer is moved 0.45 μm further (nodes 0.27 μm from the body) and the state disturbed
/// (a node 0.5 δ inside the body, the rest displaced); the explicit "device" network forces
/// are refused with both settings named.
#[test]
fn sphere_images_on_the_gpu_match_the_cpu() {
    let Some(probe) = gpu(Precision::F64) else {
        return;
    };
    drop(probe);
    let sphere = "body_flow = \"sphere\"";
    let at = |backend: &str, contact: &str| {
        let (sim, mut y) = inside_lattice_contact(backend, "f64", "all", "dense", "", "", contact);
        let mut c = sim.dynamics.layout.view(&y).centre();
        c.x += 0.45;
        sim.dynamics.layout.view_mut(&mut y).set_centre(c);
        let mut sim = sim;
        disturb(&mut sim, &mut y);
        (sim, y)
    };
    let (mut cpu, y) = at("cpu", sphere);
    let mut dy = vec![0.0; y.len()];
    cpu.dynamics.eval(0.0, &y, &mut dy).unwrap();
    let reference = cpu.dynamics.last.clone();
    let (mut mesh, _) = at("cpu", "");
    mesh.dynamics.eval(0.0, &y, &mut dy).unwrap();
    let [changed, ..] = differences(&mesh.dynamics.last, &reference);
    assert!(
        changed > 1e-4,
        "the images change the node velocities by {changed:.2e} only"
    );
    let (mut g, _) = at("gpu", sphere);
    assert!(g.dynamics.eval.name().starts_with("gpu"));
    g.dynamics.eval(0.0, &y, &mut dy).unwrap();
    for (what, e) in ["node", "U", "Ω_B", "Ω_F"]
        .iter()
        .zip(differences(&g.dynamics.last, &reference))
    {
        assert!(e <= 1e-12, "{what} {e:.3e}");
    }
    let text = "[network]\nnodes = [3, 6, 6]\n[network.contact]\nbody_flow = \"sphere\"\n\
                [run]\nbackend = \"gpu\"\nnetwork_forces = \"device\"\n";
    let cfg = LoadedConfig {
        config: toml::from_str(text).unwrap(),
        ..LoadedConfig::builtin()
    };
    let e = swimnet::setup::simulation(cfg, None)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("network_forces") && e.contains("sphere"), "{e}");
}

/// `swimnet flow`'s field (a plane through a contact with the sphere's reflections, every
/// part of the sum) on the device against the CPU.
#[test]
fn the_flow_of_a_snapshot_on_the_gpu_matches_the_cpu() {
    let Some(g) = gpu(Precision::F64) else { return };
    let d = common::tempdir();
    let cfg = d.path().join("case.toml");
    std::fs::write(
        &cfg,
        r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16

[network]
nodes = [2, 5, 5]
viscosity = 1.0

[network.contact]
body_flow = "sphere"

[run]
t_end = 0.003
output_interval = 0.003
vtk_interval = 0.003
backend = "cpu"
"#,
    )
    .unwrap();
    let dir = d.path().join("run");
    common::ok(&common::swimnet(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "-q",
    ]));
    let run = swimnet::output::RunDir::open(&dir).unwrap();
    let (t, id) = run.snapshots().unwrap().list.last().unwrap().clone();
    let s = swimnet::flow::SavedInstant::read(&run, t, &id).unwrap();
    let model = swimnet::flow::FlowModel::new(&run.config().unwrap()).unwrap();
    let region = swimnet::flow::Region::Plane {
        axis: 1,
        value: s.centre().y,
        within: None,
    };
    let grid = swimnet::flow::grid(&s, &region, Some(&[48, 32])).unwrap();
    let pts = grid.points();
    let cpu = model
        .velocities(&CpuEvaluator::default(), &s, &pts, true)
        .unwrap();
    let dev = model.velocities(&g, &s, &pts, true).unwrap();
    assert_eq!(cpu.fluid, dev.fluid);
    for (name, a, b) in [
        ("total", &dev.total, &cpu.total),
        ("swimmer", &dev.swimmer, &cpu.swimmer),
        ("network", &dev.network, &cpu.network),
        ("anchors", &dev.anchors, &cpu.anchors),
    ] {
        let e = worst(a, b);
        assert!(e <= 1e-12, "{name}: {e:.3e}");
    }
}

//! The CPU and GPU backends on the same inputs: point sums (targets × sources; on the CPU
//! also the FMM evaluator's direct sums, with the f32 kernel, up to 4 096²) and surface
//! sums (targets × elements of the default swimmer), at several sizes. Throughput is in
//! interactions (target–source pairs, or target–element pairs) per second. The GPU columns
//! appear when wgpu finds an adapter (`swimnet info`); set WGPU_BACKEND=vulkan for lavapipe.
//! And the network's node forces of 10⁵ nodes made on the host and on an f64 device; and a
//! whole right-hand side of the built-in paper case (115-vertex body, 864-node lattice) on
//! the CPU, with the swimmer mid-traverse as `swimnet bench` puts it, so that a slowdown of
//! the right-hand side shows here (issue 26, item 8).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::DVec3;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::backend::gpu::{choose, Choice, GpuDevice, GpuEvaluator, Precision};
use swimnet::backend::{Evaluator, SumsChoice};
use swimnet::config::LoadedConfig;
use swimnet::rng::SplitMix64;

fn points(n: usize, seed: u64) -> Vec<DVec3> {
    let mut r = SplitMix64::new(seed);
    (0..n)
        .map(|_| DVec3::new(r.uniform(), r.uniform(), r.uniform()) * 10.0)
        .collect()
}

fn backends() -> Vec<(String, Box<dyn Evaluator>)> {
    // the FMM evaluator at sums too small for a tree: its direct sums, the f32 kernel
    let fmm_direct = CpuEvaluator::with_sums(SumsChoice::Fmm, 1e-4, 0);
    let mut v: Vec<(String, Box<dyn Evaluator>)> = vec![
        ("cpu-f64".into(), Box::new(CpuEvaluator::default())),
        ("cpu-f32-fmm-direct".into(), Box::new(fmm_direct)),
    ];
    if let Some((a, s)) = choose(Choice::Any) {
        for p in [Precision::F32, Precision::F64] {
            if p == Precision::F64 && !s.shader_f64 {
                continue;
            }
            if let Ok(dev) = GpuDevice::open(&a, s.clone(), Some(p)) {
                v.push((
                    format!("gpu-{}", p.name()),
                    Box::new(GpuEvaluator::new(dev)),
                ));
            }
        }
    } else {
        eprintln!("no GPU adapter: CPU columns only");
    }
    v
}

fn point_sums(c: &mut Criterion) {
    let evals = backends();
    let mut g = c.benchmark_group("point sums");
    g.sample_size(10);
    for n in [1024usize, 4096, 16384] {
        let (t, s, f) = (points(n, 1), points(n, 2), points(n, 3));
        let mut out = vec![DVec3::ZERO; n];
        g.throughput(Throughput::Elements((n * n) as u64));
        for (name, e) in &evals {
            if name.contains("fmm-direct") && n > 4096 {
                // a tree would pay here: not the direct sum any more
                continue;
            }
            g.bench_with_input(BenchmarkId::new(name.as_str(), n), &n, |b, _| {
                b.iter(|| e.point_velocities(&t, &s, &f, 0.0796, 1.0, &mut out))
            });
        }
    }
    g.finish();
}

fn surface_sums(c: &mut Criterion) {
    let evals = backends();
    let model = swimnet::setup::swimmer::model(&LoadedConfig::builtin()).expect("default swimmer");
    let s = &model.surface;
    let density = points(s.mesh.nodes.len(), 4);
    let mut g = c.benchmark_group("surface sums (default swimmer, targets 3–13 μm away)");
    g.sample_size(10);
    for n in [256usize, 1024, 4096] {
        let t: Vec<DVec3> = points(n, 5)
            .into_iter()
            .map(|p| p + DVec3::new(3.0, 3.0, 3.0))
            .collect();
        let mut out = vec![DVec3::ZERO; n];
        g.throughput(Throughput::Elements((n * s.mesh.elements.len()) as u64));
        for (name, e) in &evals {
            g.bench_with_input(BenchmarkId::new(name.as_str(), n), &n, |b, _| {
                b.iter(|| e.surface_velocities(&t, s, &density, model.epsilon, 1.0, &mut out))
            });
        }
    }
    g.finish();
}

/// The network's node forces g + f_R of a 10⁵-node lattice (25 × 40 × 100, 5 % stretched,
/// the body among the first layers): made on the host, and on an f64 device
/// (`run.network_forces = "device"`: the two kernels and the workgroups' sums of f_R read
/// back, one submission; the positions and rest lengths already there, as in a run where
/// the sums have them). Throughput in links.
fn network_forces(c: &mut Criterion) {
    use swimnet::backend::NetworkForces;
    use swimnet::network::lattice::{lattice, LatticeSpec};
    use swimnet::network::repulsion::{default_decay_length, Repulsion};
    let net = lattice(&LatticeSpec {
        nodes: [25, 40, 100],
        spacing: 1.2408,
        x0: 0.7204,
        stiffness: 25.0,
        viscosity: 10.0,
        perturbation: 0.1,
        seed: 1,
        regions: Vec::new(),
    });
    let centre = DVec3::new(3.0, 24.0, 60.0);
    // About the body's centre, as the device reads them.
    let pos: Vec<DVec3> = net.positions.iter().map(|p| *p * 1.05 - centre).collect();
    let rest = net.links.rest_length.clone();
    let (r_s, delta) = (0.6204, default_decay_length(0.6204));
    let mut g = c.benchmark_group("network forces g + f_R (10⁵ nodes)");
    g.sample_size(10);
    g.throughput(Throughput::Elements(net.links.len() as u64));
    let rep = Repulsion {
        centre: DVec3::ZERO,
        body_radius: r_s,
        decay_length: delta,
    };
    let (mut lf, mut fr, mut out) = (Vec::new(), Vec::new(), Vec::new());
    g.bench_function("cpu-f64", |b| {
        b.iter(|| net.known_forces(&pos, &rest, &rep, &mut lf, &mut fr, &mut out))
    });
    for (name, e) in backends() {
        let Some(d) = e.device() else { continue };
        let Ok(Some(kept)) = d.keep_network(&net, &[]) else {
            continue;
        };
        let forces = NetworkForces {
            kept: &kept,
            network: &net,
            rest: &rest,
            body_radius: r_s,
            decay_length: delta,
        };
        g.bench_function(name.as_str(), |b| {
            b.iter(|| d.network_velocities(&[], &pos, &forces, None, 0.0796, 1.0, &mut []))
        });
    }
    g.finish();
}

fn right_hand_side(c: &mut Criterion) {
    use swimnet::ode::Rhs;
    let mut cfg = LoadedConfig::builtin();
    cfg.config.run.backend = swimnet::backend::BackendChoice::Cpu;
    let mut sim = swimnet::setup::simulation(cfg.clone(), None).expect("the built-in case");
    swimnet::bench::mid_traverse(&mut sim, &cfg);
    let y0 = sim.y.clone();
    let mut dy = vec![0.0; y0.len()];
    sim.dynamics
        .eval(0.0, &y0, &mut dy)
        .expect("a right-hand side");
    // Each sample at a new state along the motion, as in a run (nothing reused that a run
    // could not reuse).
    let v = dy.clone();
    let mut y = y0.clone();
    let mut k = 0u64;
    let mut g = c.benchmark_group("right-hand side (built-in paper case, CPU)");
    g.sample_size(20);
    g.bench_function("fast path", |b| {
        b.iter(|| {
            k += 1;
            let dt = 1e-7 * (k % 1000) as f64;
            for ((yi, a), d) in y.iter_mut().zip(&y0).zip(&v) {
                *yi = a + dt * d;
            }
            sim.dynamics
                .eval(dt, &y, &mut dy)
                .expect("a right-hand side")
        })
    });
    g.finish();
}

criterion_group!(
    benches,
    point_sums,
    surface_sums,
    network_forces,
    right_hand_side
);
criterion_main!(benches);

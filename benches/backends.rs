//! The CPU and GPU backends on the same inputs: point sums (targets × sources) and surface
//! sums (targets × elements of the default swimmer), at several sizes. Throughput is in
//! interactions (target–source pairs, or target–element pairs) per second. The GPU columns
//! appear when wgpu finds an adapter (`swimnet info`); set WGPU_BACKEND=vulkan for lavapipe.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::DVec3;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::backend::gpu::{choose, Choice, GpuDevice, GpuEvaluator, Precision};
use swimnet::backend::Evaluator;
use swimnet::config::LoadedConfig;
use swimnet::rng::SplitMix64;

fn points(n: usize, seed: u64) -> Vec<DVec3> {
    let mut r = SplitMix64::new(seed);
    (0..n)
        .map(|_| DVec3::new(r.uniform(), r.uniform(), r.uniform()) * 10.0)
        .collect()
}

fn backends() -> Vec<(String, Box<dyn Evaluator>)> {
    let mut v: Vec<(String, Box<dyn Evaluator>)> =
        vec![("cpu-f64".into(), Box::new(CpuEvaluator::default()))];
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

criterion_group!(benches, point_sums, surface_sums);
criterion_main!(benches);

//! Assembly and factorization of the default swimmer block (SPEC §7: done once per run), and
//! the sphere resistance problem.

use criterion::{criterion_group, criterion_main, Criterion};
use faer::prelude::*;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::config::LoadedConfig;

fn swimmer_block(c: &mut Criterion) {
    let cfg = LoadedConfig::builtin();
    let model = swimnet::swimmer::model(&cfg).expect("default swimmer");
    let eval = CpuEvaluator::default();
    let d = model.dim();
    let mut g = c.benchmark_group("default swimmer block (3N+7 = 5335)");
    g.sample_size(10);
    g.bench_function("assemble", |b| b.iter(|| model.assemble_system(&eval)));
    let a = model.assemble_system(&eval);
    let m = Mat::from_fn(d, d, |i, j| a[i * d + j]);
    g.bench_function("factor (faer partial-pivoting LU)", |b| {
        b.iter(|| m.partial_piv_lu())
    });
    let op = swimnet::bem::swimmer::SwimmerOperator::new(&model, &eval);
    g.bench_function("solve with the factored block", |b| {
        b.iter(|| {
            op.solve(&model, None, glam::DVec3::ZERO, 1000.0)
                .expect("solve")
        })
    });
    g.finish();
}

criterion_group!(benches, swimmer_block);
criterion_main!(benches);

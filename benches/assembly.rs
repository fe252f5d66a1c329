//! Assembly, factorization and inversion of the default swimmer block (SPEC §7: done once per
//! run), and one solve with the LU factors, the dense inverse and the blocked inverse.

use criterion::{criterion_group, criterion_main, Criterion};
use faer::prelude::*;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::config::LoadedConfig;

fn swimmer_block(c: &mut Criterion) {
    let cfg = LoadedConfig::builtin();
    let model = swimnet::setup::swimmer::model(&cfg).expect("default swimmer");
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
    // One solve three ways, on the same right-hand side: the LU factors (two triangular
    // solves), the dense explicit inverse, the blocked inverse that swimnet keeps.
    let lu = m.partial_piv_lu();
    let rhs = model.rhs(None, glam::DVec3::ZERO, 1000.0);
    let rhs_col = Mat::from_fn(d, 1, |i, _| rhs[i]);
    g.bench_function("solve with the LU factors", |b| {
        b.iter(|| lu.solve(&rhs_col))
    });
    let inverse = {
        use faer::linalg::solvers::DenseSolveCore;
        lu.inverse()
    };
    g.bench_function("apply the dense inverse", |b| {
        b.iter(|| &inverse * &rhs_col)
    });
    drop(inverse);
    let op = swimnet::bem::swimmer::SwimmerOperator::new(&model, &eval);
    g.bench_function("apply the blocked inverse (SwimmerOperator)", |b| {
        b.iter(|| op.apply(&rhs))
    });
    g.finish();
}

criterion_group!(benches, swimmer_block);
criterion_main!(benches);

//! Assembly, factorization and inversion of the default swimmer block (SPEC §7: done once per
//! run), and one solve with the LU factors, the dense inverse and the blocked inverse; the
//! exact sphere's reflection of one Stokeslet.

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

/// The exact sphere's reflection of one regularized Stokeslet (`bem::sphere_reflection`): the
/// projections for a node pressed on the body (0.005 μm) and one a lattice spacing away, and
/// one evaluation of each series at a target near the body and at one far from it — the
/// figures a `body_flow = "sphere"` right-hand side is made of.
fn sphere_reflection(c: &mut Criterion) {
    use glam::DVec3;
    use swimnet::bem::sphere_reflection::SphereReflection;
    let a = 0.6204;
    let s = SphereReflection::new(a, 0.0796, 1.0).expect("valid parameters");
    let dir = DVec3::new(0.3, -0.5, 0.8).normalize();
    let f = DVec3::new(1.0, 2.0, -0.7);
    let mut g = c.benchmark_group("exact sphere reflection");
    for gap in [0.005, 1.24] {
        let y = dir * (a + gap);
        let r = s.reflect(y, f).expect("a reflection");
        let label = format!("gap {gap} μm (degree {})", r.degree());
        g.bench_function(format!("reflect, {label}"), |b| b.iter(|| s.reflect(y, f)));
        let near = DVec3::new(a + 0.05, 0.1, 0.0);
        let far = DVec3::new(2.5, 1.2, -0.4);
        g.bench_function(format!("velocity near the body, {label}"), |b| {
            b.iter(|| r.velocity(near))
        });
        g.bench_function(format!("velocity 2.8 μm away, {label}"), |b| {
            b.iter(|| r.velocity(far))
        });
    }
    g.finish();
}

criterion_group!(benches, swimmer_block, sphere_reflection);
criterion_main!(benches);

//! Link forces, node forces, rest-length rates, energy, stretch and repulsion for the default
//! network (864 nodes) and for a lattice of 10⁵ nodes.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::DVec3;
use swimnet::network::lattice::{lattice, LatticeSpec};
use swimnet::network::repulsion::{default_decay_length, Repulsion};

fn network(c: &mut Criterion) {
    let mut g = c.benchmark_group("network evaluation (forces + rates + PE + stretch + repulsion)");
    for nodes in [[6, 12, 12], [25, 40, 100]] {
        let net = lattice(&LatticeSpec {
            nodes,
            spacing: 1.2408,
            x0: 0.7204,
            stiffness: 25.0,
            viscosity: 10.0,
            perturbation: 0.1,
            seed: 1,
            regions: Vec::new(),
        });
        let n = net.node_count();
        // a deformed state: everything stretched by 5 %
        let pos: Vec<DVec3> = net.positions.iter().map(|p| *p * 1.05).collect();
        let rest = net.links.rest_length.clone();
        let mut lf = vec![DVec3::ZERO; net.links.len()];
        let mut g_nodes = vec![DVec3::ZERO; n];
        let mut fr = vec![DVec3::ZERO; n];
        let mut rates = vec![0.0; net.links.len()];
        let rep = Repulsion {
            centre: DVec3::new(3.0, 0.0, 0.0),
            body_radius: 0.6204,
            decay_length: default_decay_length(0.6204),
        };
        g.throughput(Throughput::Elements(net.links.len() as u64));
        g.bench_with_input(
            BenchmarkId::from_parameter(format!("{n} nodes, {} links", net.links.len())),
            &n,
            |b, _| {
                b.iter(|| {
                    net.link_forces(&pos, &rest, &mut lf);
                    net.node_forces(&lf, &mut g_nodes);
                    let total = net.repulsion(&pos, &lf, &rep, &mut fr);
                    net.rest_length_rates(&pos, &rest, &mut rates);
                    let pe = net.potential_energy(&pos, &rest);
                    let st = net.max_relative_stretch(&pos);
                    (total, pe, st)
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, network);
criterion_main!(benches);

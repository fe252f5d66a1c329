//! The fast multipole method against the direct sum: error and cost for a cloud of N nodes.
//!
//! `cargo run --release --example fmm_scaling -- N [order] [truncation] [cloud] [near]`, or
//! `… -- ladder OUT_DIR [order] [truncation]`: N = 10⁴, 3·10⁴, 10⁵, 3·10⁵, 10⁶ (lattice),
//! one line each, then OUT_DIR/fmm_cost.csv and fmm_cost.png/.svg (log₁₀ seconds against
//! log₁₀ N, direct and FMM, with the fitted exponents in the legend).
//! cloud: `lattice` (a disturbed cubic lattice, spacing 1.24 μm, the network's), `random`
//! (uniform in a cube of the same density), `anchors` (the four faces of a 25 × s × s
//! lattice with 25 s² ≈ N: lattice_1e5's anchors at N = 102 400). near: the near field's
//! kernel, `f32` (default, as runs at `run.fmm_tolerance` ≥ 10⁻⁵) or `f64`. Prints one line: N, order, truncation, leaf,
//! the largest error relative to the largest velocity (on ≤ 2000 targets checked against
//! the direct sum), the FMM's seconds (first call: with its operators; second call: kept),
//! the direct sum's seconds (measured on the checked targets, scaled to all), the ratio.

use std::time::Instant;

use glam::DVec3;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::backend::Evaluator;
use swimnet::fmm::{Fmm, FmmParams};
use swimnet::rng::SplitMix64;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.first().map(|s| s.as_str()) == Some("ladder") {
        let dir = std::path::PathBuf::from(a.get(1).expect("ladder OUT_DIR"));
        let order: usize = a.get(2).map_or(6, |s| s.parse().expect("order"));
        let trunc: f64 = a.get(3).map_or(2.5e-5, |s| s.parse().expect("truncation"));
        ladder(&dir, order, trunc);
        return;
    }
    let n: usize = a.first().map_or(20_000, |s| s.parse().expect("N"));
    let order: usize = a.get(1).map_or(5, |s| s.parse().expect("order"));
    let trunc: f64 = a.get(2).map_or(1e-6, |s| s.parse().expect("truncation"));
    let cloud = a.get(3).map_or("lattice", |s| s.as_str());
    let single = match a.get(4).map_or("f32", |s| s.as_str()) {
        "f32" => true,
        "f64" => false,
        other => panic!("near: expected f32 or f64, got {other}"),
    };
    one(n, order, trunc, cloud, single);
}

/// Fitted slope of log y against log x (least squares).
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = (
        x.iter().map(|v| v.log10()).collect(),
        y.iter().map(|v| v.log10()).collect(),
    );
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

fn ladder(dir: &std::path::Path, order: usize, trunc: f64) {
    use swimnet::plot::{Figure, Panel, Series};
    std::fs::create_dir_all(dir).expect("the output folder");
    let ns = [10_000usize, 30_000, 100_000, 300_000, 1_000_000];
    let mut rows = Vec::new();
    for &n in &ns {
        rows.push(one(n, order, trunc, "lattice", true));
    }
    let mut csv = String::from("n,fmm_s,direct_s,error,fmm_operators_s\n");
    for (n, r) in ns.iter().zip(&rows) {
        csv += &format!("{n},{},{},{},{}\n", r.0, r.1, r.2, r.3);
    }
    std::fs::write(dir.join("fmm_cost.csv"), csv).expect("fmm_cost.csv");
    let x: Vec<f64> = ns.iter().map(|&n| n as f64).collect();
    let f: Vec<f64> = rows.iter().map(|r| r.0).collect();
    let d: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let (sf, sd) = (slope(&x, &f), slope(&x, &d));
    println!("fitted exponents: FMM {sf:.2}, direct {sd:.2}");
    let lg = |v: &[f64]| v.iter().map(|x| x.log10()).collect::<Vec<f64>>();
    let mut panel = Panel::new(
        &format!("One sum over a lattice of N nodes (order {order}, one thread)"),
        "log10 N",
        "log10 seconds",
    );
    panel.series.push(Series {
        label: format!("direct, N^{sd:.2}"),
        x: lg(&x),
        y: lg(&d),
        color: 0,
        dashed: true,
        markers: true,
    });
    panel.series.push(Series {
        label: format!("FMM, N^{sf:.2}"),
        x: lg(&x),
        y: lg(&f),
        color: 1,
        dashed: false,
        markers: true,
    });
    let fig = Figure {
        name: "fmm_cost".into(),
        title: "The network's sums: direct against the fast multipole method".into(),
        rows: 1,
        cols: 1,
        panels: vec![panel],
        size: (900, 600),
    };
    swimnet::plot::draw::figure(&fig, dir).expect("the figure");
}

/// One measurement: (FMM s, direct s, error, operators s).
fn one(n: usize, order: usize, trunc: f64, cloud: &str, single: bool) -> (f64, f64, f64, f64) {
    let h = 1.24;
    let mut r = SplitMix64::new(7);
    let mut u = || r.uniform() - 0.5;
    let side = (n as f64).cbrt().ceil() as usize;
    let pts: Vec<DVec3> = match cloud {
        "lattice" => (0..n)
            .map(|i| {
                let (x, y, z) = (i % side, (i / side) % side, i / (side * side));
                DVec3::new(x as f64, y as f64, z as f64) * h + DVec3::new(u(), u(), u()) * 0.2 * h
            })
            .collect(),
        // the anchors of an nx × s × s lattice (N = nx·s², s = √(N/25)): the nodes on its
        // four faces along x, as lattice_1e5's 6 300
        "anchors" => {
            let s = ((n as f64 / 25.0).sqrt().round() as usize).max(2);
            let mut v = Vec::new();
            for i in 0..25 * s * s {
                let (x, y, z) = (i % 25, (i / 25) % s, i / (25 * s));
                if y == 0 || z == 0 || y == s - 1 || z == s - 1 {
                    v.push(DVec3::new(x as f64, y as f64, z as f64) * h);
                }
            }
            v
        }
        _ => (0..n)
            .map(|_| DVec3::new(u(), u(), u()) * (side as f64 * h))
            .collect(),
    };
    let n = pts.len();
    let f: Vec<DVec3> = (0..n).map(|_| DVec3::new(u(), u(), u())).collect();
    let eps2 = 0.0796f64 * 0.0796;
    let fmm = Fmm::new(FmmParams {
        order,
        tolerance: trunc,
        single,
    });
    let mut out = vec![DVec3::ZERO; n];
    let t = Instant::now();
    let through = fmm.velocities(&pts, &pts, &f, eps2, &mut out);
    let first = t.elapsed().as_secs_f64();
    let t = Instant::now();
    fmm.velocities(&pts, &pts, &f, eps2, &mut out);
    let second = t.elapsed().as_secs_f64();
    // the direct sum at `targets` (μ = 1/(8π): the evaluator's factor 1/(8πμ) is 1, as the
    // FMM's)
    let direct_at = |targets: &[DVec3], out: &mut [DVec3]| {
        CpuEvaluator::default().point_velocities(
            targets,
            &pts,
            &f,
            eps2.sqrt(),
            1.0 / (8.0 * std::f64::consts::PI),
            out,
        )
    };
    if !through {
        // declined: what a caller does then
        println!("N {n} {cloud}: the cost model declines a tree (the direct sum is cheaper)");
        direct_at(&pts, &mut out);
    }
    let check: Vec<usize> = (0..n).step_by((n / 2000).max(1)).collect();
    let targets: Vec<DVec3> = check.iter().map(|&i| pts[i]).collect();
    let mut exact = vec![DVec3::ZERO; check.len()];
    let t = Instant::now();
    direct_at(&targets, &mut exact);
    let direct = t.elapsed().as_secs_f64() * n as f64 / check.len() as f64;
    let scale = exact.iter().map(|v| v.length()).fold(0.0, f64::max);
    let err = check
        .iter()
        .zip(&exact)
        .map(|(&i, e)| (out[i] - *e).length())
        .fold(0.0, f64::max)
        / scale;
    let s = fmm.stats();
    println!(
        "N {n} order {order} trunc {trunc:.0e} {cloud} near {}: err {err:.2e}  fmm {first:.3} s (first) {second:.3} s  direct {direct:.3} s  ratio {:.1}  depth {} leaves {} ranks {:?} near {} far {} | s: ops {:.2} tree {:.3} up {:.3} m2l {:.3} leaves {:.3}",
        if single { "f32" } else { "f64" },
        direct / second,
        s.depth,
        s.leaves,
        s.ranks,
        s.near_pairs,
        s.far_box_pairs,
        s.operator_seconds,
        s.tree_seconds,
        s.upward_seconds,
        s.translation_seconds,
        s.leaf_seconds,
    );
    (second, direct, err, s.operator_seconds)
}

//! The fast multipole method (`run.sums = "fmm"`) against the direct sums it replaces: a
//! random cloud, a disturbed lattice with nodes pressed against a body, separate targets
//! (a swimmer's nodes among the network), every velocity component, at two tolerances (the
//! error must stay below each and fall with it); the evaluator's sums and surface sums
//! through it; determinism; bad settings refused with their names.

mod common;

use glam::DVec3;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::backend::{Evaluator, SumsChoice};
use swimnet::fmm::{Fmm, FmmParams};
use swimnet::rng::SplitMix64;

const EPS: f64 = 0.0796;

fn cloud(n: usize, seed: u64) -> (Vec<DVec3>, Vec<DVec3>) {
    let mut r = SplitMix64::new(seed);
    let side = (n as f64).cbrt() * 1.24;
    let mut u = || r.uniform() - 0.5;
    let p = (0..n).map(|_| DVec3::new(u(), u(), u()) * side).collect();
    let f = (0..n).map(|_| DVec3::new(u(), u(), u())).collect();
    (p, f)
}

/// An n × n × n lattice (spacing 1.24 μm) disturbed by up to 20 % of the spacing, and 200
/// nodes pressed within 0.01 μm of a sphere of radius 1 μm at its centre (the lattice's
/// nodes inside it removed), forces of one sign plus noise.
fn lattice_with_pressed_nodes(n: usize, seed: u64) -> (Vec<DVec3>, Vec<DVec3>) {
    let mut r = SplitMix64::new(seed);
    let h = 1.24;
    let c = DVec3::splat((n as f64 - 1.0) * 0.5 * h);
    let mut p = Vec::new();
    for i in 0..n * n * n {
        let q = DVec3::new((i % n) as f64, ((i / n) % n) as f64, (i / (n * n)) as f64) * h
            + DVec3::new(r.uniform() - 0.5, r.uniform() - 0.5, r.uniform() - 0.5) * (0.2 * h);
        if (q - c).length() > 1.1 {
            p.push(q);
        }
    }
    for _ in 0..200 {
        let d = DVec3::new(r.uniform() - 0.5, r.uniform() - 0.5, r.uniform() - 0.5).normalize();
        p.push(c + d * (1.0 + 0.01 * r.uniform()));
    }
    let f = (0..p.len())
        .map(|_| DVec3::new(0.3, -0.2, 1.0) + DVec3::new(r.uniform(), r.uniform(), r.uniform()))
        .collect();
    (p, f)
}

/// The largest error of any component relative to the largest velocity component.
fn error(a: &[DVec3], b: &[DVec3]) -> f64 {
    let scale = b.iter().map(|v| v.abs().max_element()).fold(0.0, f64::max);
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).abs().max_element())
        .fold(0.0, f64::max)
        / scale
}

fn direct(targets: &[DVec3], sources: &[DVec3], forces: &[DVec3]) -> Vec<DVec3> {
    let mut out = vec![DVec3::ZERO; targets.len()];
    CpuEvaluator::default().point_velocities(targets, sources, forces, EPS, 1.0, &mut out);
    out
}

fn through_fmm(tol: f64, targets: &[DVec3], sources: &[DVec3], forces: &[DVec3]) -> Vec<DVec3> {
    let mut out = vec![DVec3::ZERO; targets.len()];
    CpuEvaluator::with_sums(SumsChoice::Fmm, tol, 0)
        .point_velocities(targets, sources, forces, EPS, 1.0, &mut out);
    out
}

/// Errors at tolerances 1e-3 and 1e-4 for one problem: each below its tolerance, the
/// tighter one smaller by at least a factor 3, and the tree really used.
fn check(name: &str, targets: &[DVec3], sources: &[DVec3], forces: &[DVec3]) {
    let exact = direct(targets, sources, forces);
    let mut last = f64::INFINITY;
    for tol in [1e-3, 1e-4] {
        let e = CpuEvaluator::with_sums(SumsChoice::Fmm, tol, 0);
        let mut out = vec![DVec3::ZERO; targets.len()];
        e.point_velocities(targets, sources, forces, EPS, 1.0, &mut out);
        let err = error(&out, &exact);
        let s = e.sums_stats().expect("a CPU evaluator counts its sums");
        let f = s.fmm.expect("the FMM's account");
        eprintln!(
            "{name}, tolerance {tol:.0e}: error {err:.2e} (order {}, depth {}, ranks {:?})",
            e.fmm.as_ref().unwrap().params.order,
            f.depth,
            f.ranks
        );
        assert_eq!(f.calls, 1, "{name}: the sum went through the tree");
        assert!(err <= tol, "{name}, tolerance {tol:.0e}: error {err:.2e}");
        assert!(err < last / 3.0, "{name}: {err:.2e} after {last:.2e}");
        last = err;
    }
}

#[test]
fn a_random_cloud_matches_the_direct_sum() {
    let (p, f) = cloud(12_000, 1);
    check("random cloud", &p, &p, &f);
}

#[test]
fn a_disturbed_lattice_with_pressed_nodes_matches_the_direct_sum() {
    let (p, f) = lattice_with_pressed_nodes(26, 2);
    check("lattice with pressed nodes", &p, &p, &f);
}

/// The network's own kind of forces: Hookean links between the neighbours of a disturbed
/// lattice, each link's tension on its two ends equal and opposite, so that the forces are
/// dipoles whose far fields cancel (Σ f = 0) and the velocities are much smaller than the
/// terms summed. The f32 near field (the default, tolerance ≥ 10⁻⁵) against the f64 one
/// and the direct f64 sum: both within the tolerance, the f32 one no more than 10⁻⁶
/// (of the largest velocity) worse.
#[test]
fn link_dipoles_through_the_f32_near_field_keep_the_tolerance() {
    let n = 22;
    let h = 1.24;
    let mut r = SplitMix64::new(9);
    let idx = |i: usize, j: usize, k: usize| (k * n + j) * n + i;
    let mut p = vec![DVec3::ZERO; n * n * n];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let jitter = DVec3::new(r.uniform() - 0.5, r.uniform() - 0.5, r.uniform() - 0.5);
                p[idx(i, j, k)] = DVec3::new(i as f64, j as f64, k as f64) * h + jitter * 0.2 * h;
            }
        }
    }
    let mut f = vec![DVec3::ZERO; p.len()];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let a = idx(i, j, k);
                for b in [
                    (i + 1 < n).then(|| idx(i + 1, j, k)),
                    (j + 1 < n).then(|| idx(i, j + 1, k)),
                    (k + 1 < n).then(|| idx(i, j, k + 1)),
                ]
                .into_iter()
                .flatten()
                {
                    let d = p[b] - p[a];
                    let t = 25.0 * (d.length() - h) * d.normalize();
                    f[a] += t;
                    f[b] -= t;
                }
            }
        }
    }
    let exact = direct(&p, &p, &f);
    let mut errs = Vec::new();
    for single in [true, false] {
        let params = FmmParams {
            single,
            ..FmmParams::for_tolerance(1e-4)
        };
        let fmm = Fmm::new(params);
        let mut out = vec![DVec3::ZERO; p.len()];
        // the factor 1/(8πμ) of `direct` (μ = 1) applied here
        assert!(
            fmm.velocities(&p, &p, &f, EPS * EPS, &mut out),
            "through the tree"
        );
        let c = 1.0 / (8.0 * std::f64::consts::PI);
        let out: Vec<DVec3> = out.iter().map(|v| *v * c).collect();
        errs.push(error(&out, &exact));
    }
    eprintln!(
        "link dipoles: error {:.2e} (f32 near field), {:.2e} (f64)",
        errs[0], errs[1]
    );
    assert!(errs.iter().all(|&e| e <= 1e-4), "{errs:?}");
    assert!(errs[0] <= errs[1] + 1e-6, "{errs:?}");
}

/// A blown-up trial state (lattice_1e5's contact met forces of 10²⁸ fN with nodes flung far
/// away: the f32 kernel overflowed to ∞ and NaN, which broke the anchors' conjugate
/// gradients; here forces of 10³⁸ fN, whose terms overflow f32 near the source): the FMM
/// evaluator's sums, through the tree and direct, stay finite and within the tolerance of
/// the f64 direct sum, as the f64 sums do (the integrator then rejects the step).
#[test]
fn blown_up_forces_stay_finite_in_the_f32_kernel() {
    let (p, f) = lattice_with_pressed_nodes(14, 4);
    let f: Vec<DVec3> = f.iter().map(|v| *v * 1e38).collect();
    let exact = direct(&p, &p, &f);
    for sums in [SumsChoice::Fmm, SumsChoice::Auto] {
        // Fmm: through the tree; Auto below its pair threshold: direct with the f32 kernel
        let e = CpuEvaluator::with_sums(sums, 1e-4, 10_240);
        let mut out = vec![DVec3::ZERO; p.len()];
        e.point_velocities(&p, &p, &f, EPS, 1.0, &mut out);
        assert!(out.iter().all(|v| v.is_finite()), "{sums:?}: finite");
        let err = error(&out, &exact);
        assert!(err <= 1e-4, "{sums:?}: error {err:.2e}");
    }
}

/// Targets apart from the sources: a swimmer's worth of points (a cluster 6 μm long) inside
/// the network, the network's sums at them, and the cluster's sums at the network.
#[test]
fn separate_targets_and_sources_match_the_direct_sum() {
    let (net, fnet) = lattice_with_pressed_nodes(34, 3);
    let mut r = SplitMix64::new(4);
    let c = DVec3::splat(16.5 * 1.24);
    let swimmer: Vec<DVec3> = (0..3000)
        .map(|_| {
            c + DVec3::new(
                6.0 * (r.uniform() - 0.5),
                r.uniform() - 0.5,
                r.uniform() - 0.5,
            )
        })
        .collect();
    let fs: Vec<DVec3> = (0..3000)
        .map(|_| DVec3::new(r.uniform(), -1.0, 0.5))
        .collect();
    check("network at the swimmer", &swimmer, &net, &fnet);
    // the coupled solve's layout: every node, then the swimmer's nodes, at the nodes' forces
    // (the sources are the first targets)
    let fused: Vec<DVec3> = net.iter().chain(&swimmer).copied().collect();
    check("network at itself and the swimmer", &fused, &net, &fnet);
    let exact = direct(&net, &swimmer, &fs);
    let got = through_fmm(1e-4, &net, &swimmer, &fs);
    let err = error(&got, &exact);
    eprintln!("swimmer at the network: {err:.2e}");
    assert!(err <= 1e-4, "swimmer at the network: {err:.2e}");
}

/// The same inputs give the same bits, whatever the number of threads.
#[test]
fn the_fmm_is_deterministic_across_threads() {
    let (p, f) = cloud(8_000, 5);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| through_fmm(1e-3, &p, &p, &f))
    };
    let (a, b, c) = (run(1), run(2), run(2));
    assert!(a == b && b == c, "the FMM's sums differ between runs");
}

/// Where a tree cannot pay (a few points, all in one place) the FMM evaluator sums
/// directly, with the f32 kernel (its sums are asked only to the tolerance): within that
/// kernel's error (2·10⁻⁶ of the largest velocity) of the f64 sum, and not to the last bit
/// (the f32 kernel is really the one used).
#[test]
fn small_and_degenerate_sums_are_summed_directly() {
    let (p, f) = cloud(50, 6);
    let same = vec![DVec3::new(1.0, 2.0, 3.0); 3000];
    let fs = vec![DVec3::X; 3000];
    for (p, f) in [(&p, &f), (&same, &fs)] {
        let e = CpuEvaluator::with_sums(SumsChoice::Fmm, 1e-3, 0);
        let mut out = vec![DVec3::ZERO; p.len()];
        e.point_velocities(p, p, f, EPS, 1.0, &mut out);
        let s = e.sums_stats().expect("a CPU evaluator counts its sums");
        assert_eq!((s.direct_sums, s.fmm_sums), (1, 0), "summed directly");
        assert_eq!(s.fmm.expect("the FMM's account").declined, 1);
        let exact = direct(p, p, f);
        let err = error(&out, &exact);
        assert!(err <= 2e-6 && err > 0.0, "f32 kernel: error {err:.2e}");
    }
}

#[test]
fn the_order_follows_the_tolerance_and_bad_parameters_are_named() {
    let orders: Vec<usize> = [1e-2, 1e-3, 1e-4, 1e-5]
        .iter()
        .map(|&t| FmmParams::for_tolerance(t).order)
        .collect();
    assert!(orders.windows(2).all(|w| w[0] <= w[1]), "{orders:?}");
    let bad = FmmParams {
        order: 1,
        tolerance: 1e-4,
        single: true,
    };
    assert!(bad.check().unwrap_err().contains("order 1"));
    let bad = FmmParams {
        order: 5,
        tolerance: 2.0,
        single: false,
    };
    assert!(bad.check().unwrap_err().contains("truncation 2"));
    let _ = Fmm::new(FmmParams::for_tolerance(1e-3));
    // "auto" leaves the paper's network (864 nodes) to the direct sums, takes the FMM from
    // 4096 nodes on; "direct" never does
    assert!(CpuEvaluator::with_sums(SumsChoice::Auto, 1e-4, 864)
        .fmm
        .is_none());
    assert!(CpuEvaluator::with_sums(SumsChoice::Auto, 1e-4, 10_240)
        .fmm
        .is_some());
    assert!(CpuEvaluator::with_sums(SumsChoice::Direct, 1e-4, 10_240)
        .fmm
        .is_none());
}

/// The swimmer's surface sums at a network around it (the far rule's points through the
/// FMM, less those of the elements near each target, plus the near elements' adaptive
/// quadrature) against the direct far rule, at targets far and just off the surface.
#[test]
fn surface_sums_through_the_fmm_match_the_direct_ones() {
    use swimnet::config::{Config, LoadedConfig};
    let mut c = Config::default();
    c.mesh.body_vertices = 42;
    c.mesh.flagellum_around = 4;
    c.mesh.flagellum_along = 24;
    let cfg = LoadedConfig {
        config: c,
        ..LoadedConfig::builtin()
    };
    let (m, sol, _) =
        swimnet::setup::swimmer::newtonian(&cfg, &CpuEvaluator::default()).expect("a swimmer");
    let s = &m.surface;
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for n in &s.mesh.nodes {
        lo = lo.min(*n);
        hi = hi.max(*n);
    }
    // a disturbed lattice around the swimmer, 40 000 nodes, its own nodes' neighbourhood left
    let mut r = SplitMix64::new(8);
    let mid = 0.5 * (lo + hi);
    let mut targets: Vec<DVec3> = (0..40_000)
        .map(|i| {
            let q = DVec3::new((i % 40) as f64, ((i / 40) % 40) as f64, (i / 1600) as f64)
                - DVec3::new(19.5, 19.5, 12.0);
            mid + q * 0.62 + DVec3::new(r.uniform(), r.uniform(), r.uniform()) * 0.05
        })
        .filter(|x| s.mesh.nodes.iter().all(|n| (*x - *n).length() > 0.05))
        .collect();
    let ne = s.mesh.elements.len();
    for (e, d) in [(3usize, 0.002), (40, 0.01), (ne / 2, 0.05), (ne - 1, 0.02)] {
        let (x, _, _) = s.mesh.element(e).eval(0.2, 0.3);
        targets.push(x + s.mesh.normal(e, 0.2, 0.3) * d);
    }
    let mut exact = vec![DVec3::ZERO; targets.len()];
    CpuEvaluator::default().surface_velocities(
        &targets,
        s,
        &sol.traction,
        m.epsilon,
        1.0,
        &mut exact,
    );
    let e = CpuEvaluator::with_sums(SumsChoice::Fmm, 1e-4, 0);
    let mut got = vec![DVec3::ZERO; targets.len()];
    e.surface_velocities(&targets, s, &sol.traction, m.epsilon, 1.0, &mut got);
    let err = error(&got, &exact);
    let f = e.sums_stats().unwrap().fmm.unwrap();
    eprintln!(
        "surface sums at {} targets: error {err:.2e} (depth {}, ranks {:?})",
        targets.len(),
        f.depth,
        f.ranks
    );
    assert_eq!(f.calls, 1, "the far rule went through the tree");
    assert!(err <= 1e-4, "surface sums through the FMM: {err:.2e}");
    let near = targets.len() - 4;
    let en = error(&got[near..], &exact[near..]);
    assert!(en <= 1e-4, "targets just off the surface: {en:.2e}");
}

/// A lattice of 10 × 20 × 20 nodes (both anchor solvers' products and every network sum
/// through the FMM) with the coarse swimmer 1.5 spacings inside it, one coupled right-hand
/// side at a disturbed state: `run.sums = "fmm"` against `"direct"`, node velocities (of the
/// largest) and U, Ω_B, Ω_F (relative) within the FMM's tolerance.
#[test]
fn a_coupled_right_hand_side_through_the_fmm_matches_the_direct_one() {
    use swimnet::config::{Config, LoadedConfig};
    use swimnet::ode::Rhs;
    let sim = |sums: &str, solver: &str| {
        let text = format!(
            r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16
[network]
nodes = [10, 20, 20]
stiffness = 25.0
[run]
backend = "cpu"
sums = "{sums}"
fmm_tolerance = 1e-3
[run.coupling]
anchor_solver = "{solver}"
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
        let layout = sim.dynamics.layout;
        let mut c = layout.view(&y).centre();
        c.x = lo.x + 1.5 * s;
        layout.view_mut(&mut y).set_centre(c);
        // every free node moved a little, so that the links pull
        let mut r = SplitMix64::new(9);
        for k in 0..layout.nodes {
            if !sim.dynamics.network.anchored[k] {
                let p = layout.view(&y).node(k);
                let d = DVec3::new(r.uniform() - 0.5, r.uniform() - 0.5, r.uniform() - 0.5);
                layout.view_mut(&mut y).set_node(k, p + d * (0.1 * s));
            }
        }
        (sim, y)
    };
    for solver in ["dense", "iterative"] {
        let (mut a, y) = sim("direct", solver);
        let (mut b, _) = sim("fmm", solver);
        let mut dy = vec![0.0; y.len()];
        a.dynamics.eval(0.0, &y, &mut dy).unwrap();
        b.dynamics.eval(0.0, &y, &mut dy).unwrap();
        let (ra, rb) = (&a.dynamics.last, &b.dynamics.last);
        let node = error(&rb.node_velocity, &ra.node_velocity);
        let rel = |x: DVec3, y: DVec3| (x - y).length() / y.length();
        let (du, dob) = (
            rel(rb.velocity, ra.velocity),
            rel(rb.body_rate, ra.body_rate),
        );
        let dof = (rb.motor_rate - ra.motor_rate).abs() / ra.motor_rate.abs();
        let s = b.dynamics.eval.sums_stats().unwrap();
        eprintln!(
            "{solver}: nodes {node:.2e}, U {du:.2e}, Ω_B {dob:.2e}, Ω_F {dof:.2e}; {} sums through the FMM, {} direct",
            s.fmm.as_ref().map_or(0, |f| f.calls),
            s.direct_sums
        );
        assert!(s.fmm.unwrap().calls > 0, "the tree was used");
        assert!(node <= 1e-3 && du <= 1e-3 && dob <= 1e-3 && dof <= 1e-3);
    }
}

/// A short coupled run of lattice_1e4's network (10 × 32 × 32, 10 240 nodes) with a coarse
/// swimmer, to t = 0.04 s, through `swimnet run`: with `run.sums = "fmm"` (the default
/// tolerance) and the anchors by conjugate gradients (whose residual then follows the FMM's
/// tolerance, 10⁻⁶; the direct runs' anchors are dense, exact)
/// every time-series column differs from the direct run by at most three times
/// the direct run's own error (its difference from the same run at rtol 10⁻⁷) — the run's
/// outputs unchanged at the run's own tolerance (measured at full resolution:
/// docs/results.md, "The fast multipole method"). run.log says which way the sums went.
#[test]
fn a_short_coupled_run_through_the_fmm_is_within_the_runs_own_error() {
    let d = common::tempdir();
    let run = |name: &str, sums: &str, anchors: &str, ode: &str| {
        let cfg = d.path().join(format!("{name}.toml"));
        std::fs::write(
            &cfg,
            format!(
                "[mesh]\nbody_vertices = 30\nflagellum_around = 4\nflagellum_along = 16\n\
                 [network]\nnodes = [10, 32, 32]\nstiffness = 25.0\n\
                 [run]\nt_end = 0.04\noutput_interval = 0.002\nvtk_interval = 0.0\n\
                 checkpoint_interval = 0.0\nbackend = \"cpu\"\nsums = \"{sums}\"\n\
                 [run.coupling]\nanchor_solver = \"{anchors}\"\n[run.ode]\n{ode}"
            ),
        )
        .unwrap();
        let out = d.path().join(name);
        common::ok(&common::swimnet(&[
            "run",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "-q",
        ]));
        let text = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
        let mut lines = text.lines();
        let head: Vec<String> = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_string)
            .collect();
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        let log = std::fs::read_to_string(out.join("run.log")).unwrap();
        (head, rows, log)
    };
    let (head, direct, _) = run("direct", "direct", "dense", "");
    let (_, tight, _) = run("tight", "direct", "dense", "rtol = 1e-7\natol = 1e-9\n");
    let (_, fmm, log) = run("fmm", "fmm", "iterative", "");
    assert!(
        log.contains("relative residual ≤ 1.0e-6"),
        "the anchors' residual follows the FMM's tolerance"
    );
    assert!(
        log.contains("point sums' kernel in f32"),
        "run.log says the near field is f32"
    );
    let line = log
        .lines()
        .find(|l| l.contains("point sums (run.sums)"))
        .expect("run.log accounts for the point sums");
    let calls: u64 = line
        .split("the FMM's tree in ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(calls > 0, "the FMM's tree was used: {line}");
    assert_eq!(direct.len(), fmm.len());
    let skip = [
        "t_s",
        "coupling_iterations",
        "location",
        "body_in",
        "flagellum_in",
        "exited",
    ];
    for (j, name) in head.iter().enumerate() {
        if skip.contains(&name.as_str()) {
            continue;
        }
        let scale = direct.iter().map(|r| r[j].abs()).fold(0.0, f64::max);
        // the tight run's rows at the same times (its rows are the same output times)
        let own = direct
            .iter()
            .zip(&tight)
            .map(|(a, b)| (a[j] - b[j]).abs())
            .fold(0.0, f64::max);
        let off = direct
            .iter()
            .zip(&fmm)
            .map(|(a, b)| (a[j] - b[j]).abs())
            .fold(0.0, f64::max);
        eprintln!("{name:18} own error {own:.2e}, FMM − direct {off:.2e} (scale {scale:.2e})");
        assert!(
            off <= 3.0 * own + 1e-9 * scale.max(1e-300),
            "{name}: FMM − direct {off:.2e} against the run's own error {own:.2e}"
        );
    }
}

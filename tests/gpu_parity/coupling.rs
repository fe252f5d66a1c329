//! The coupled right-hand side on the device: a short run, one evaluation inside a lattice,
//! the anchors' conjugate gradients and the coupling sweeps.

use super::*;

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

pub(crate) fn conjugate_gradients_with(params: GpuParams) {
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

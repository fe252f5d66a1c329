//! The network's forces made on the device: the repulsion from inside the body to its cut,
//! the link and node forces in a coupled right-hand side.

use super::*;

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

//! The coupled swimmer–network solve at one instant (SPEC §7) and the time evolution
//! (SPEC §9), on coarse cases.

mod common;

use glam::{DMat3, DVec3};
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::backend::Evaluator;
use swimnet::bem::swimmer::SwimmerModel;
use swimnet::config::{Config, LoadedConfig};
use swimnet::network::lattice::{lattice, LatticeSpec};
use swimnet::network::repulsion::{default_decay_length, Repulsion};
use swimnet::network::Network;
use swimnet::sim::Simulation;
use swimnet::solve::{
    AnchorReach, CoupledParams, CoupledSolution, CoupledSystem, CouplingStop, InstantState,
    NodeForces, WarmStart,
};

const RS: f64 = 0.6204;
const TAU: f64 = 1000.0;

fn coarse_config() -> LoadedConfig {
    let mut c = Config::default();
    c.mesh.body_vertices = 42;
    c.mesh.flagellum_around = 4;
    c.mesh.flagellum_along = 24;
    LoadedConfig {
        config: c,
        ..LoadedConfig::builtin()
    }
}

fn coarse_model() -> SwimmerModel {
    swimnet::setup::swimmer::model(&coarse_config()).unwrap()
}

fn system(model: SwimmerModel, net: &Network) -> CoupledSystem {
    let anchors: Vec<usize> = (0..net.node_count()).filter(|&k| net.anchored[k]).collect();
    let pos: Vec<DVec3> = anchors.iter().map(|&a| net.positions[a]).collect();
    CoupledSystem::new(
        model,
        &CpuEvaluator::default(),
        TAU,
        0.0796,
        &pos,
        anchors,
        CoupledParams::default(),
    )
    .unwrap()
}

/// A lattice around the swimmer in the middle of a traverse, deformed at random, with one
/// free node pushed against the body by compressed links (so that repulsion acts).
struct Case {
    net: Network,
    pos: Vec<DVec3>,
    force: Vec<DVec3>,
    repulsion: DVec3,
    centre: DVec3,
    rotation: DMat3,
}

fn mid_traverse(stiffness: f64) -> Case {
    mid_traverse_in(stiffness, [3, 4, 4])
}

fn mid_traverse_in(stiffness: f64, nodes: [usize; 3]) -> Case {
    mid_traverse_at(stiffness, nodes, 0.004)
}

/// [`mid_traverse_in`] with the pressed node `gap` μm from the body's surface.
fn mid_traverse_at(stiffness: f64, nodes: [usize; 3], gap: f64) -> Case {
    let centre = DVec3::new(1.3, 0.05, -0.03);
    let rotation = DMat3::from_euler(glam::EulerRot::ZYX, 0.05, -0.04, 2.1);
    let s = 2.0 * RS;
    let mut net = lattice(&LatticeSpec {
        nodes,
        spacing: s,
        x0: centre.x - s,
        stiffness,
        viscosity: 10.0,
        perturbation: 0.0,
        seed: 1,
        regions: Vec::new(),
    });
    let mut rng = swimnet::rng::SplitMix64::new(11);
    let mut pos = net.positions.clone();
    for (k, p) in pos.iter_mut().enumerate() {
        if !net.anchored[k] {
            *p += DVec3::new(
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
            ) * 0.1;
        }
    }
    // the free node nearest the body, moved to `gap` from its surface, with long rest
    // lengths on its links so that they push it inward
    let k = (0..pos.len())
        .filter(|&k| !net.anchored[k])
        .min_by(|&a, &b| {
            (pos[a] - centre)
                .length()
                .total_cmp(&(pos[b] - centre).length())
        })
        .unwrap();
    let n = (pos[k] - centre).normalize();
    pos[k] = centre + n * (RS + gap);
    for (l, s) in net.node_links(k).collect::<Vec<_>>() {
        let _ = s;
        net.links.rest_length[l] *= 1.6;
    }
    for p in &pos {
        assert!((*p - centre).length() > RS);
    }
    let mut lf = vec![DVec3::ZERO; net.links.len()];
    net.link_forces(&pos, &net.links.rest_length, &mut lf);
    let mut g = vec![DVec3::ZERO; pos.len()];
    net.node_forces(&lf, &mut g);
    let rep = Repulsion {
        centre,
        body_radius: RS,
        decay_length: default_decay_length(RS),
    };
    let mut fr = vec![DVec3::ZERO; pos.len()];
    let repulsion = net.repulsion(&pos, &lf, &rep, &mut fr);
    let force: Vec<DVec3> = g.iter().zip(&fr).map(|(a, b)| *a + *b).collect();
    Case {
        net,
        pos,
        force,
        repulsion,
        centre,
        rotation,
    }
}

fn instant(c: &Case) -> InstantState<'_> {
    InstantState {
        centre: c.centre,
        rotation: c.rotation,
        positions: &c.pos,
        forces: NodeForces::Host {
            force: &c.force,
            repulsion_total: c.repulsion,
        },
    }
}

fn fast(sys: &mut CoupledSystem, c: &Case) -> CoupledSolution {
    let mut warm = WarmStart::default();
    let mut out = CoupledSolution::default();
    sys.solve(&CpuEvaluator::default(), &instant(c), &mut warm, &mut out)
        .unwrap();
    // A second solve from the first one's warm start (the predictor path) agrees with it.
    let mut again = CoupledSolution::default();
    sys.solve(&CpuEvaluator::default(), &instant(c), &mut warm, &mut again)
        .unwrap();
    assert!((again.velocity - out.velocity).length() <= 1e-10 * out.velocity.length());
    out
}

fn max_norm(v: &[DVec3]) -> f64 {
    v.iter().map(|x| x.length()).fold(0.0, f64::max)
}

/// max_i |a_i − b_i|.
fn max_diff(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, f64::max)
}

/// The fast solution `f` equals the dense one `d` to `tol` (relative): rigid motion, every
/// node velocity (of the largest), every anchor force (of the largest).
fn assert_agree(f: &CoupledSolution, d: &CoupledSolution, tol: f64) {
    assert!(
        (f.velocity - d.velocity).length() <= tol * d.velocity.length(),
        "{} vs {}",
        f.velocity,
        d.velocity
    );
    assert!((f.body_rate - d.body_rate).length() <= tol * d.body_rate.length());
    assert!((f.motor_rate - d.motor_rate).abs() <= tol * d.motor_rate.abs());
    let vmax = max_norm(&d.node_velocity);
    let dv = max_diff(&f.node_velocity, &d.node_velocity);
    assert!(
        dv <= tol * vmax,
        "node velocities differ by {dv:.3e} of {vmax:.3e}"
    );
    let df = max_diff(&f.anchor_force, &d.anchor_force);
    assert!(
        df <= tol * max_norm(&d.anchor_force),
        "anchor forces differ by {df:.3e}"
    );
}

#[test]
fn fast_solve_equals_brute_force_mid_traverse() {
    let c = mid_traverse(25.0);
    assert!(
        c.repulsion.length() > 0.0,
        "the case must exercise the repulsion"
    );
    let mut sys = system(coarse_model(), &c.net);
    let f = fast(&mut sys, &c);
    let (d, residual) = sys
        .solve_dense(&CpuEvaluator::default(), &instant(&c))
        .unwrap();
    eprintln!(
        "coupling iterations {}, dense anchor residual {residual:.3e}",
        f.iterations
    );
    assert_agree(&f, &d, 1e-9);
    assert!(residual <= 1e-9 * d.velocity.length());
    // Why each of the two solves stopped is kept, in the solution and in the statistics.
    assert!(matches!(
        f.stop,
        Some(CouplingStop::Converged | CouplingStop::Estimated | CouplingStop::RoundOff)
    ));
    let st = sys.stats;
    assert_eq!(st.full, 2);
    assert_eq!(st.converged + st.estimated + st.round_off, 2, "{st:?}");
    assert_eq!((st.no_anchors, st.iteration_limit), (0, 0));
    // One sweep too few: the solve fails, names the limit, and the statistics say so.
    sys.params.max_iterations = 1;
    let mut out = CoupledSolution::default();
    let e = sys
        .solve(
            &CpuEvaluator::default(),
            &instant(&c),
            &mut WarmStart::default(),
            &mut out,
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("did not converge in 1 iterations"), "{e}");
    assert_eq!(sys.stats.iteration_limit, 1);
}

/// The same comparison with the reduced basis of the anchors' fields in use: the corrections
/// it gives (measured discards) keep the fast solve equal to the brute force at 1e-9, and it
/// is really used (most corrections come from it once the first, large ones are done). The
/// lattice is as wide as the paper's (12 × 12 nodes across), so that the anchors are as far.
#[test]
fn reduced_basis_corrections_equal_brute_force() {
    let c = mid_traverse_in(25.0, [3, 12, 12]);
    let model = coarse_model();
    let axis = c.rotation * model.axis.normalize();
    let mut sys = system(model, &c.net);
    let anchors: Vec<DVec3> = sys.anchors.iter().map(|&a| c.pos[a]).collect();
    let reach = AnchorReach::new(&anchors, c.centre, axis, 0.0).unwrap();
    let rank = sys.build_anchor_basis(&reach);
    assert!(rank > 10, "basis rank {rank}");
    let (d, _) = sys
        .solve_dense(&CpuEvaluator::default(), &instant(&c))
        .unwrap();
    // A cold start, then an instant nearby from the first one's warm start.
    let f = fast(&mut sys, &c);
    let mut moved = mid_traverse_in(25.0, [3, 12, 12]);
    moved.rotation = DMat3::from_rotation_x(0.02) * moved.rotation;
    moved.centre += DVec3::new(0.01, 0.0, 0.0);
    let mut warm = WarmStart {
        anchor_force: f.anchor_force.clone(),
        traction: f.traction.clone(),
    };
    let mut m = CoupledSolution::default();
    sys.solve(
        &CpuEvaluator::default(),
        &instant(&moved),
        &mut warm,
        &mut m,
    )
    .unwrap();
    let (dm, _) = sys
        .solve_dense(&CpuEvaluator::default(), &instant(&moved))
        .unwrap();
    let stats = sys.stats;
    eprintln!("rank {rank}, {stats:?}");
    assert!(stats.reduced > stats.exact, "{stats:?}");
    assert_agree(&f, &d, 1e-9);
    assert_agree(&m, &dm, 1e-9);
}

#[test]
fn anchors_are_at_rest_and_the_swimmer_is_free_with_repulsion() {
    let c = mid_traverse(25.0);
    let model = coarse_model();
    let mut sys = system(model.clone(), &c.net);
    let s = fast(&mut sys, &c);
    // Independently: velocity at each anchor from the lab-frame surface and all point forces.
    let lab = model.transformed(c.rotation, c.centre);
    let traction_lab: Vec<DVec3> = s.traction.iter().map(|&f| c.rotation * f).collect();
    let mut forces = c.force.clone();
    for (k, &a) in sys.anchors.iter().enumerate() {
        forces[a] += s.anchor_force[k];
    }
    let anchors: Vec<DVec3> = sys.anchors.iter().map(|&a| c.pos[a]).collect();
    let eval = CpuEvaluator::default();
    let mut us = vec![DVec3::ZERO; anchors.len()];
    eval.surface_velocities(
        &anchors,
        &lab.surface,
        &traction_lab,
        lab.epsilon,
        1.0,
        &mut us,
    );
    let mut up = vec![DVec3::ZERO; anchors.len()];
    eval.point_velocities(&anchors, &c.pos, &forces, 0.0796, 1.0, &mut up);
    let worst = us
        .iter()
        .zip(&up)
        .map(|(a, b)| (*a + *b).length())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-9 * s.velocity.length(),
        "anchor velocity {worst:.3e}"
    );
    assert!(s.anchor_force.iter().any(|f| f.length() > 0.0));
    // Force balance with the repulsion, torque balance, motor torque.
    let w = &model.weights;
    let (mut force, mut torque, mut motor, mut scale) = (DVec3::ZERO, DVec3::ZERO, 0.0, 0.0);
    for (i, f) in s.traction.iter().enumerate() {
        force += *f * w.weight[i];
        scale += f.length() * w.weight[i].abs();
        let mo = w.moment[i] - model.centre * w.weight[i];
        torque += mo.cross(*f);
        if i >= model.n_body_nodes {
            motor += model.axis.dot(mo.cross(*f));
        }
    }
    let rep_sw = c.rotation.transpose() * c.repulsion;
    assert!(
        (force + rep_sw).length() < 1e-10 * scale,
        "net force {}",
        force + rep_sw
    );
    assert!(torque.length() < 1e-10 * TAU);
    assert!((motor.abs() - TAU).abs() < 1e-10 * TAU);
}

#[test]
fn tracers_leave_the_swimmer_newtonian_and_follow_its_flow() {
    // E = 0 and no anchors: the network is passive and the swimmer exactly Newtonian.
    let mut c = mid_traverse(0.0);
    c.net.anchored.iter_mut().for_each(|a| *a = false);
    let net = Network::new(
        c.net.positions.clone(),
        c.net.anchored.clone(),
        c.net.links.clone(),
    );
    let mut lf = vec![DVec3::ZERO; net.links.len()];
    net.link_forces(&c.pos, &net.links.rest_length, &mut lf);
    assert!(lf.iter().all(|f| *f == DVec3::ZERO));
    c.force.iter_mut().for_each(|f| *f = DVec3::ZERO);
    c.repulsion = DVec3::ZERO;
    let model = coarse_model();
    let mut sys = system(model.clone(), &net);
    assert!(sys.anchors.is_empty());
    let s = fast(&mut sys, &c);
    let newt = sys.newtonian().unwrap().rotated(c.rotation);
    assert!((s.velocity - newt.velocity).length() < 1e-10 * newt.velocity.length());
    assert!((s.body_rate - newt.body_rate).length() < 1e-10 * newt.body_rate.length());
    // Without anchors there is no f_A: both readings of the paper's equation (13) are the same
    // model, exactly, on the fast and on the dense path.
    let mut printed = system(model.clone(), &net);
    printed.anchor_flow = swimnet::solve::AnchorFlow::AnchorsAndSwimmer;
    let p = fast(&mut printed, &c);
    assert_eq!(p.node_velocity, s.node_velocity);
    assert_eq!(
        (p.velocity, p.body_rate, p.motor_rate),
        (s.velocity, s.body_rate, s.motor_rate)
    );
    let (da, _) = sys
        .solve_dense(&CpuEvaluator::default(), &instant(&c))
        .unwrap();
    let (dp, _) = printed
        .solve_dense(&CpuEvaluator::default(), &instant(&c))
        .unwrap();
    assert_eq!(da.node_velocity, dp.node_velocity);
    assert_eq!((da.velocity, da.motor_rate), (dp.velocity, dp.motor_rate));
    // Each tracer moves with the Newtonian swimmer's flow at its position.
    let lab = model.transformed(c.rotation, c.centre);
    let mut u = vec![DVec3::ZERO; c.pos.len()];
    CpuEvaluator::default().surface_velocities(
        &c.pos,
        &lab.surface,
        &newt.traction,
        lab.epsilon,
        1.0,
        &mut u,
    );
    let du: Vec<DVec3> = s
        .node_velocity
        .iter()
        .zip(&u)
        .map(|(a, b)| *a - *b)
        .collect();
    assert!(
        max_norm(&du) < 1e-10 * max_norm(&u),
        "{:.3e}",
        max_norm(&du)
    );
    assert!(max_norm(&u) > 0.1);
}

fn simulate(mut cfg: LoadedConfig, t_end: f64) -> (Simulation, Vec<swimnet::sim::metrics::Row>) {
    cfg.config.run.t_end = t_end;
    let mut sim = swimnet::setup::simulation(cfg, None).unwrap();
    sim.prime().unwrap();
    let mut rows = vec![sim.row()];
    while sim.t < t_end {
        sim.step(t_end).unwrap();
        rows.push(sim.row());
    }
    (sim, rows)
}

fn traverse_config(stiffness: f64, dissolution: bool) -> LoadedConfig {
    let mut cfg = coarse_config();
    let n = &mut cfg.config.network;
    n.nodes = [3, 4, 4];
    n.stiffness = stiffness;
    n.viscosity = f64::INFINITY;
    n.dissolution = dissolution;
    cfg.config.run.ode.rtol = 1e-5;
    cfg.config.run.ode.atol = 1e-7;
    cfg
}

#[test]
fn anchored_tracer_lattice_barely_changes_the_swimmer() {
    // With E = 0 the only effect of the network is that of the anchors held against the
    // swimmer's flow (SPEC §2 Decision): small at this distance.
    let (sim, rows) = simulate(traverse_config(0.0, false), 0.02);
    let last = rows.last().unwrap();
    let rel = (last.speed - sim.reference.speed_um_s).abs() / sim.reference.speed_um_s;
    eprintln!(
        "E = 0, anchored lattice: instantaneous speed differs from Newtonian by {:.3} %",
        100.0 * rel
    );
    assert!(rel < 0.05);
    assert_eq!(last.pe, 0.0);
}

#[test]
fn hookean_network_slows_the_swimmer_and_dissolution_helps() {
    let t_end = 0.12;
    let (_, hooke) = simulate(traverse_config(25.0, false), t_end);
    let (sim_d, diss) = simulate(traverse_config(25.0, true), t_end);
    let mean = |rows: &[swimnet::sim::metrics::Row]| {
        let inside: Vec<f64> = rows.iter().filter(|r| r.body_in).map(|r| r.speed).collect();
        inside.iter().sum::<f64>() / inside.len() as f64
    };
    let u_n = sim_d.reference.speed_um_s;
    let (mh, md) = (mean(&hooke), mean(&diss));
    let destroyed = sim_d.dynamics.network.destroyed_count();
    eprintln!("inside the network: Hookean {:.4} × U_N, with dissolution {:.4} × U_N, {destroyed} links destroyed", mh / u_n, md / u_n);
    assert!(hooke.iter().any(|r| r.body_in));
    assert!(
        mh < 0.97 * u_n,
        "Hookean network: mean speed {mh} vs Newtonian {u_n}"
    );
    assert!(destroyed > 0);
    assert!(md > mh, "dissolution {md} vs Hookean {mh}");
    assert!(hooke.iter().all(|r| r.links_destroyed == 0));
}

#[test]
fn a_node_entering_the_body_stops_the_run_with_a_diagnosis() {
    let mut cfg = traverse_config(25.0, false);
    cfg.config.run.t_end = 0.01;
    let mut sim = swimnet::setup::simulation(cfg, None).unwrap();
    // put a free node just inside the body
    let k = (0..sim.dynamics.network.node_count())
        .find(|&k| !sim.dynamics.network.anchored[k])
        .unwrap();
    let layout = sim.dynamics.layout;
    layout
        .view_mut(&mut sim.y)
        .set_node(k, DVec3::new(0.5 * RS, 0.0, 0.0));
    let e = sim.step(0.01).unwrap_err().to_string();
    assert!(
        e.contains(&format!("network node {k} entered the body")),
        "{e}"
    );
}

/// The regularized Stokeslet of SPEC §2, written out here independently of the library.
fn stokeslet(d: DVec3, f: DVec3, eps: f64, mu: f64) -> DVec3 {
    let r2 = d.length_squared();
    (f * (r2 + 2.0 * eps * eps) + d * f.dot(d))
        / (8.0 * std::f64::consts::PI * mu * (r2 + eps * eps).powf(1.5))
}

#[test]
fn the_printed_reading_of_equation_13_leaves_free_nodes_without_the_anchors_flow() {
    use swimnet::solve::AnchorFlow;
    let c = mid_traverse(25.0);
    let model = coarse_model();
    let mut all = system(model.clone(), &c.net);
    let mut printed = system(model, &c.net);
    printed.anchor_flow = AnchorFlow::AnchorsAndSwimmer;
    let a = fast(&mut all, &c);
    let p = fast(&mut printed, &c);
    // The fast solve equals the brute force in this reading too.
    let (d, residual) = printed
        .solve_dense(&CpuEvaluator::default(), &instant(&c))
        .unwrap();
    assert_agree(&p, &d, 1e-9);
    // The swimmer's and the anchors' equations are those of the consistent reading: the same
    // rigid motion, tractions and anchor forces, and the anchors exactly at rest.
    assert!((a.velocity - p.velocity).length() <= 1e-12 * a.velocity.length());
    assert!((a.motor_rate - p.motor_rate).abs() <= 1e-12 * a.motor_rate.abs());
    assert!(max_diff(&a.anchor_force, &p.anchor_force) <= 1e-12 * max_norm(&a.anchor_force));
    assert!(residual <= 1e-9 * d.velocity.length());
    for &k in &printed.anchors {
        assert_eq!(p.node_velocity[k], DVec3::ZERO);
    }
    // Free nodes differ by exactly the anchors' regularized-Stokeslet flow.
    let anchored: Vec<bool> = (0..c.pos.len()).map(|k| c.net.anchored[k]).collect();
    let (mut worst, mut scale) = (0.0f64, 0.0f64);
    for k in (0..c.pos.len()).filter(|&k| !anchored[k]) {
        let flow: DVec3 = printed
            .anchors
            .iter()
            .zip(&a.anchor_force)
            .map(|(&m, &f)| stokeslet(c.pos[k] - c.pos[m], f, 0.0796, 1.0))
            .sum();
        let diff = a.node_velocity[k] - p.node_velocity[k];
        worst = worst.max((diff - flow).length());
        scale = scale.max(flow.length());
    }
    eprintln!("anchors' flow at free nodes up to {scale:.3e} μm/s; mismatch {worst:.3e}");
    assert!(scale > 1e-3, "the anchors' flow must be felt: {scale}");
    assert!(worst <= 1e-10 * scale, "{worst} of {scale}");
}

/// `network.contact.body_flow = "sphere"`: the system of `body_vertices` with the exact
/// sphere's images of the nodes near the body.
fn sphere_system(body_vertices: usize, net: &Network, sphere: bool) -> CoupledSystem {
    let mut cfg = coarse_config();
    cfg.config.mesh.body_vertices = body_vertices;
    let mut sys = system(swimnet::setup::swimmer::model(&cfg).unwrap(), net);
    if sphere {
        sys.sphere_images = Some(swimnet::solve::SphereImages::new(RS, 0.0796, 1.0).unwrap());
    }
    sys
}

#[test]
fn with_the_sphere_s_images_the_fast_solve_equals_brute_force() {
    // The pressed node (0.004 μm from the body) and its neighbours get images; the dense
    // path assembles the same model independently of the fast path's frames and sweeps.
    let c = mid_traverse(25.0);
    let mut sys = sphere_system(42, &c.net, true);
    let f = fast(&mut sys, &c);
    let (d, residual) = sys
        .solve_dense(&CpuEvaluator::default(), &instant(&c))
        .unwrap();
    assert_agree(&f, &d, 1e-9);
    assert!(residual <= 1e-9 * d.velocity.length());
    // And it is another model than the mesh's at this resolution (the pressed node moves
    // differently), not a no-op.
    let mut mesh = sphere_system(42, &c.net, false);
    let m = fast(&mut mesh, &c);
    assert!(max_diff(&m.node_velocity, &f.node_velocity) > 1e-3 * max_norm(&f.node_velocity));
}

/// The pressed node's radial velocity relative to the body, n·(u_k − U), and its tangential
/// speed, by the fast solve.
fn pressed_node_motion(sys: &mut CoupledSystem, c: &Case) -> (f64, f64) {
    let s = fast(sys, c);
    let k = (0..c.pos.len())
        .min_by(|&a, &b| {
            (c.pos[a] - c.centre)
                .length()
                .total_cmp(&(c.pos[b] - c.centre).length())
        })
        .unwrap();
    let n = (c.pos[k] - c.centre).normalize();
    let rel = s.node_velocity[k] - s.velocity - s.body_rate.cross(c.pos[k] - c.centre);
    (rel.dot(n), (rel - n * rel.dot(n)).length())
}

#[test]
fn with_the_sphere_s_images_a_pressed_node_does_not_depend_on_the_body_mesh() {
    // A node 0.004 μm from the body, pushed in by its links. Measured (radial, tangential
    // speed relative to the body, μm/s): with the images 0.2310, 2.031 at 115 body vertices,
    // 0.2306, 2.026 at 230, 0.2308, 2.023 at 454; with the mesh alone 8.47, 4.19 and 0.42
    // (radial) — the mesh cannot carry the node's flow. The paper's body (115 vertices) with
    // the images must agree with 454 within 1 %; the mesh alone moves by a factor between 115
    // and 230.
    let c = mid_traverse(25.0);
    let motion =
        |v: usize, sphere: bool| pressed_node_motion(&mut sphere_system(v, &c.net, sphere), &c);
    let (s115, s454) = (motion(115, true), motion(454, true));
    let (m115, m230) = (motion(115, false), motion(230, false));
    eprintln!("sphere 115 {s115:?} 454 {s454:?}; mesh 115 {m115:?} 230 {m230:?}");
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    assert!(
        rel(s115.0, s454.0) < 0.01,
        "radial {} vs {}",
        s115.0,
        s454.0
    );
    assert!(
        rel(s115.1, s454.1) < 0.01,
        "tangential {} vs {}",
        s115.1,
        s454.1
    );
    assert!(
        rel(m115.0, m230.0) > 0.3,
        "the mesh alone: {} vs {}",
        m115.0,
        m230.0
    );
}

#[test]
fn away_from_contact_the_sphere_s_images_and_the_mesh_give_the_same_swimmer() {
    // The node nearest the body 0.1 μm from its surface (within the images' full weight, and
    // far enough for a 454-vertex mesh to carry its flow: T3 error 6·10⁻³ at 0.08 μm): the
    // images and the mesh alone, on the same body, must give the same swimmer and node
    // motion — an independent check of the images' rows (flagellum, force, torque). Measured:
    // U, Ω_B, Ω_F within 10⁻⁷; the node's radial speed −4.1705 (images) against −4.1762
    // (mesh; −4.1715 with 1 000 vertices), tangential 43.6534 / 43.6531.
    let c = mid_traverse_at(25.0, [3, 4, 4], 0.1);
    let run = |sphere: bool| {
        let mut sys = sphere_system(454, &c.net, sphere);
        let s = fast(&mut sys, &c);
        (s, pressed_node_motion(&mut sys, &c))
    };
    let ((s, sn), (m, mn)) = (run(true), run(false));
    assert!((s.velocity - m.velocity).length() < 1e-6 * m.velocity.length());
    assert!((s.body_rate - m.body_rate).length() < 1e-6 * m.body_rate.length());
    assert!((s.motor_rate - m.motor_rate).abs() < 1e-6 * m.motor_rate);
    assert!(
        (sn.0 - mn.0).abs() < 0.01 * mn.0.abs(),
        "radial {} vs {}",
        sn.0,
        mn.0
    );
    assert!(
        (sn.1 - mn.1).abs() < 1e-3 * mn.1,
        "tangential {} vs {}",
        sn.1,
        mn.1
    );
}

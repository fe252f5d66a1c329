//! The free swimmer in a Newtonian fluid (SPEC §3, §7).

mod common;

use glam::{DMat3, DVec3};
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::bem::swimmer::{newtonian_metrics, SwimmerModel, SwimmerOperator, SwimmerSolution};
use swimnet::config::{Config, LoadedConfig};

fn cfg(body_vertices: usize, around: usize, along: usize, cap_rings: usize) -> LoadedConfig {
    let mut c = Config::default();
    c.mesh.body_vertices = body_vertices;
    c.mesh.flagellum_around = around;
    c.mesh.flagellum_along = along;
    c.mesh.flagellum_cap_rings = cap_rings;
    LoadedConfig {
        config: c,
        ..LoadedConfig::builtin()
    }
}

/// Force, torque (about X) and flagellar torque about ê of the tractions.
fn balances(m: &SwimmerModel, s: &SwimmerSolution) -> (DVec3, DVec3, f64, f64) {
    let mut force = DVec3::ZERO;
    let mut torque = DVec3::ZERO;
    let mut flag = 0.0;
    let mut scale = 0.0;
    for (i, f) in s.traction.iter().enumerate() {
        let (w, mo) = (
            m.weights.weight[i],
            m.weights.moment[i] - m.centre * m.weights.weight[i],
        );
        force += *f * w;
        torque += mo.cross(*f);
        scale += (f.length() * w).abs();
        if i >= m.n_body_nodes {
            flag += m.axis.dot(mo.cross(*f));
        }
    }
    (force, torque, flag, scale)
}

#[test]
fn default_swimmer_is_free_turns_its_motor_and_swims_body_first() {
    let c = LoadedConfig::builtin();
    let eval = CpuEvaluator::default();
    let (m, s, metrics) = swimnet::setup::swimmer::newtonian(&c, &eval).unwrap();
    assert_eq!(m.nodes().len(), 454 + 1322);
    let tau = c.config.swimmer.motor_torque;
    let (force, torque, flag, scale) = balances(&m, &s);
    // Solver precision: residuals relative to the size of the integrated tractions.
    assert!(force.length() < 1e-10 * scale, "net force {force}");
    assert!(torque.length() < 1e-10 * tau, "net torque {torque}");
    assert!(
        (flag.abs() - tau).abs() < 1e-10 * tau,
        "motor torque {flag}"
    );
    // Body first: the body is at +x of the flagellum, and the swimmer moves along +x.
    assert!(
        metrics.direction[0] > 0.99,
        "direction {:?}",
        metrics.direction
    );
    assert!(s.velocity.x > 0.0);
    assert!(metrics.motor_hz > 0.0 && metrics.body_hz > 0.0);
    // Body and flagellum counter-rotate: the body turns about +x, the flagellum about −x.
    let flag_rate = s.body_rate - m.axis * s.motor_rate;
    assert!(
        s.body_rate.x > 0.0 && flag_rate.x < 0.0,
        "{:?} {flag_rate}",
        s.body_rate
    );
    assert!(metrics.efficiency > 0.0 && metrics.efficiency < 0.05);
}

#[test]
fn speed_is_converged_to_one_percent() {
    let eval = CpuEvaluator::default();
    let coarse = swimnet::setup::swimmer::newtonian(&LoadedConfig::builtin(), &eval)
        .unwrap()
        .2;
    let fine = swimnet::setup::swimmer::newtonian(&cfg(230, 8, 72, 2), &eval)
        .unwrap()
        .2;
    let d = common::rel(coarse.speed_um_s, fine.speed_um_s);
    eprintln!(
        "speed default {:.5} fine {:.5} ({:.3} %); motor {:.4} / {:.4} Hz; body {:.4} / {:.4} Hz",
        coarse.speed_um_s,
        fine.speed_um_s,
        100.0 * d,
        coarse.motor_hz,
        fine.motor_hz,
        coarse.body_hz,
        fine.body_hz
    );
    assert!(d < 0.01, "speed changes by {} % on refinement", 100.0 * d);
    assert!(common::rel(coarse.motor_hz, fine.motor_hz) < 0.01);
    assert!(common::rel(coarse.body_hz, fine.body_hz) < 0.01);
}

#[test]
fn factored_swimmer_frame_solve_equals_brute_force_in_the_lab_frame() {
    let c = cfg(42, 4, 24, 1);
    let eval = CpuEvaluator::default();
    let m = swimnet::setup::swimmer::model(&c).unwrap();
    let op = SwimmerOperator::new(&m, &eval);
    let tau = c.config.swimmer.motor_torque;
    // A background flow and a repulsion force, so that every part of the right-hand side is
    // exercised: a uniform flow plus a shear, given in the lab frame.
    let rot = DMat3::from_euler(glam::EulerRot::ZYX, 0.7, -0.4, 1.9);
    let x_lab = DVec3::new(1.0, -2.0, 0.5);
    let lab = m.transformed(rot, x_lab);
    let flow = |x: DVec3| DVec3::new(0.3, -0.1, 0.2) + DVec3::new(0.0, 0.0, 0.5 * (x.y - x_lab.y));
    let bg_lab: Vec<DVec3> = lab.nodes().iter().map(|&x| flow(x)).collect();
    let rep_lab = DVec3::new(2.0, 1.0, -3.0);
    let dense = lab.solve_dense(&eval, Some(&bg_lab), rep_lab, tau).unwrap();
    // Fast path: swimmer frame, factored once; inputs rotated in, outputs rotated out.
    let inv = rot.transpose();
    let bg_sw: Vec<DVec3> = bg_lab.iter().map(|&u| inv * u).collect();
    let fast = op
        .solve(&m, Some(&bg_sw), inv * rep_lab, tau)
        .unwrap()
        .rotated(rot);
    let tol = 1e-9;
    assert!((fast.velocity - dense.velocity).length() < tol * dense.velocity.length());
    assert!((fast.body_rate - dense.body_rate).length() < tol * dense.body_rate.length());
    assert!(common::rel(fast.motor_rate, dense.motor_rate) < tol);
    let fmax = dense
        .traction
        .iter()
        .map(|f| f.length())
        .fold(0.0, f64::max);
    for (a, b) in fast.traction.iter().zip(&dense.traction) {
        assert!((*a - *b).length() < tol * fmax);
    }
}

#[test]
fn newtonian_metrics_are_frame_independent() {
    let c = cfg(42, 4, 24, 1);
    let eval = CpuEvaluator::default();
    let m = swimnet::setup::swimmer::model(&c).unwrap();
    let tau = c.config.swimmer.motor_torque;
    let rot = DMat3::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.8);
    let lab = m.transformed(rot, DVec3::new(3.0, 0.0, 0.0));
    let a = newtonian_metrics(
        &m,
        &m.solve_dense(&eval, None, DVec3::ZERO, tau).unwrap(),
        0.6204,
        tau,
    );
    let b = newtonian_metrics(
        &lab,
        &lab.solve_dense(&eval, None, DVec3::ZERO, tau).unwrap(),
        0.6204,
        tau,
    );
    assert!(common::rel(a.speed_um_s, b.speed_um_s) < 1e-9);
    assert!(common::rel(a.body_hz, b.body_hz) < 1e-9);
    assert!(common::rel(a.efficiency, b.efficiency) < 1e-9);
    let da = rot * DVec3::from_array(a.direction);
    assert!((da - DVec3::from_array(b.direction)).length() < 1e-9);
}

//! What a pressed node's velocity depends on, at the state of a run's checkpoint (a diagnostic
//! for the step control in contact; docs/results.md, "Why contact costs steps").
//!
//! ```text
//! cargo run --release --example contact_probe -- RUN_DIR radial NODES [STEP_UM]
//! cargo run --release --example contact_probe -- RUN_DIR turn NODES [POINTS]
//! ```
//!
//! `radial`: for each node, λ = −∂ṙ/∂r, the rate at which its radial velocity relative to the
//! body (ṙ = n·(u_i − U), r = |y_i − X|) changes with its distance from the centre, by central
//! differences of the full right-hand side (the node moved by ± STEP_UM along n, default
//! 10⁻³ δ). dopri5 is stable only for h·λ ≤ 3.3.
//!
//! `turn`: the nodes' velocities (CSV on stdout) as the swimmer's frame — flagellum and body
//! mesh, which SPEC §7 fixes to it — is turned about the body's axis by φ ∈ [0, 2π) (the phase
//! θ_F moved by φ), everything else held: for the sphere the model means, only the
//! flagellum's low harmonics in φ would show; the body mesh's elements add high ones.
//!
//! NODES is a comma-separated list of node numbers (from 0, as in steps.csv). Further
//! arguments `KEY=VALUE` change the checkpoint's config before the state is evaluated (a TOML
//! value at a dotted key, e.g. `mesh.body_vertices=454`: the same state with a finer body mesh);
//! the network must stay the same. The run folder is only read.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use swimnet::config::{Config, LoadedConfig};
use swimnet::ode::Rhs;
use swimnet::ode::STABILITY_BOUNDARY;
use swimnet::output::RunDir;
use swimnet::sweep::grid::set_path;

const USAGE: &str = "usage: contact_probe RUN_DIR radial NODES [STEP_UM] [KEY=VALUE ...] | \
                     RUN_DIR turn NODES [POINTS] [KEY=VALUE ...]";

/// The config text with `KEY=VALUE` set (a dotted key, a TOML value).
fn with_setting(text: &str, setting: &str) -> Result<String, String> {
    let bad = || format!("{setting:?}: expected KEY=VALUE with a dotted key and a TOML value");
    let (key, value) = setting.split_once('=').ok_or_else(bad)?;
    let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .map_err(|_| bad())?
        .remove("v")
        .ok_or_else(bad)?;
    let mut root: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    set_path(&mut root, key.trim(), value)?;
    toml::to_string(&root).map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    match probe() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("contact_probe: {e}");
            ExitCode::FAILURE
        }
    }
}

fn probe() -> Result<(), String> {
    let all: Vec<String> = std::env::args().skip(1).collect();
    let (settings, args): (Vec<String>, Vec<String>) =
        all.into_iter().partition(|a| a.contains('='));
    if args.len() < 3 || args.len() > 4 {
        return Err(USAGE.into());
    }
    let dir = PathBuf::from(&args[0]);
    let nodes = args[2]
        .split(',')
        .map(|s| s.trim().parse::<usize>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|_| {
            format!(
                "NODES = {:?}: expected node numbers separated by commas",
                args[2]
            )
        })?;
    let run = RunDir::at(&dir);
    let ck = run.checkpoint().map_err(|e| e.to_string())?;
    let source = run.checkpoint_path().display().to_string();
    let mut text = ck.config.clone();
    for setting in &settings {
        text = with_setting(&text, setting)?;
    }
    let config = Config::from_toml(&text, &source).map_err(|e| e.to_string())?;
    let cfg = LoadedConfig {
        config,
        source,
        dir: dir.clone(),
    };
    let mut sim = swimnet::setup::simulation(cfg, run.reference()).map_err(|e| e.to_string())?;
    let (r_s, delta) = (
        sim.dynamics.repulsion.body_radius,
        sim.dynamics.repulsion.decay_length,
    );
    if ck.y.len() != sim.y.len() {
        return Err(format!(
            "{}: the checkpoint does not match its config",
            dir.display()
        ));
    }
    sim.dynamics.network.links.intact = ck.intact.clone();
    let layout = sim.dynamics.layout;
    if let Some(&k) = nodes.iter().find(|&&k| k >= layout.nodes) {
        return Err(format!(
            "NODES: node {k} is not in the network (it has {} nodes)",
            layout.nodes
        ));
    }
    let mut dy = vec![0.0; ck.y.len()];
    let state = layout.view(&ck.y);
    let x = state.centre();
    let extra = args.get(3);
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let io = |e: std::io::Error| format!("stdout: {e}");
    match args[1].as_str() {
        "radial" => {
            let step = match extra {
                Some(s) => s
                    .parse::<f64>()
                    .ok()
                    .filter(|v| *v > 0.0)
                    .ok_or(format!("STEP_UM = {s:?}: expected a positive length in μm"))?,
                None => 1e-3 * delta,
            };
            writeln!(out, "t = {} s, R_S = {r_s} μm, δ = {delta:.5} μm", ck.t).map_err(io)?;
            for &k in &nodes {
                let p = state.node(k) - x;
                let n = p / p.length();
                let mut rate = [0.0; 3];
                for (j, s) in [-step, 0.0, step].into_iter().enumerate() {
                    let mut y = ck.y.clone();
                    layout.view_mut(&mut y).set_node(k, x + p + s * n);
                    sim.dynamics
                        .eval(ck.t, &y, &mut dy)
                        .map_err(|e| e.to_string())?;
                    let u = layout.view(&dy);
                    rate[j] = (u.node(k) - u.centre()).dot(n);
                }
                let lambda = -(rate[2] - rate[0]) / (2.0 * step);
                writeln!(
                    out,
                    "node {k}: gap {:.3e} μm ({:.3} δ), ṙ = {:.4e} μm/s, λ = {lambda:.4e} 1/s \
                     (one-sided {:.4e}, {:.4e}); dopri5 stable for h ≤ {:.3e} s",
                    p.length() - r_s,
                    (p.length() - r_s) / delta,
                    rate[1],
                    -(rate[1] - rate[0]) / step,
                    -(rate[2] - rate[1]) / step,
                    STABILITY_BOUNDARY / lambda.abs()
                )
                .map_err(io)?;
            }
        }
        "turn" => {
            let points = match extra {
                Some(s) => s
                    .parse::<usize>()
                    .ok()
                    .filter(|v| *v >= 8)
                    .ok_or(format!("POINTS = {s:?}: expected a whole number ≥ 8"))?,
                None => 1024,
            };
            write!(out, "phi_rad").map_err(io)?;
            for k in &nodes {
                write!(out, ",u{k}_x,u{k}_y,u{k}_z").map_err(io)?;
            }
            writeln!(out, ",U_x,U_y,U_z").map_err(io)?;
            for i in 0..points {
                let phi = std::f64::consts::TAU * i as f64 / points as f64;
                let mut y = ck.y.clone();
                layout.view_mut(&mut y).set_phase(state.phase() + phi);
                sim.dynamics
                    .eval(ck.t, &y, &mut dy)
                    .map_err(|e| e.to_string())?;
                write!(out, "{phi:.9e}").map_err(io)?;
                let rates = layout.view(&dy);
                for &k in &nodes {
                    let u = rates.node(k);
                    write!(out, ",{:.12e},{:.12e},{:.12e}", u.x, u.y, u.z).map_err(io)?;
                }
                let u = rates.centre();
                writeln!(out, ",{:.12e},{:.12e},{:.12e}", u.x, u.y, u.z).map_err(io)?;
            }
        }
        other => return Err(format!("mode {other:?}: expected radial or turn\n{USAGE}")),
    }
    out.flush().map_err(io)
}

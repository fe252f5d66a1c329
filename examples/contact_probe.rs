//! What a pressed node's velocity depends on, at the state of a run's checkpoint (a diagnostic
//! for the step control in contact; docs/results.md, "Why contact costs steps").
//!
//! ```text
//! cargo run --release --example contact_probe -- RUN_DIR radial NODES [STEP_UM]
//! cargo run --release --example contact_probe -- RUN_DIR turn NODES [POINTS]
//! cargo run --release --example contact_probe -- RUN_DIR velocity NODES
//! cargo run --release --example contact_probe -- RUN_DIR graded NODES H_MIN,...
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
//! `velocity`: the first row of `graded` alone — each node's velocity relative to the body and
//! the body's, with the checkpoint's config as changed by `KEY=VALUE` (e.g.
//! `mesh.body_vertices=1000 network.contact.body_flow='"mesh"'`: a uniform mesh's right-hand
//! side at the state of a run with the images).
//!
//! `graded`: for each node, its velocity relative to the body (radial ṙ and the tangential
//! part) and the body's, with the checkpoint's config as it is (the reference, e.g.
//! body_flow = "sphere"), and then with a body mesh graded under that node, with
//! `network.contact.body_flow = "mesh"` and with "sphere" (`mesh::sphere::graded`: spacing h_min within 0.1 μm of the
//! node's foot, growing by 0.25 per μm to 0.11 μm; `fine=`, `growth=`, `h_max=` change
//! these), for each H_MIN: a locally resolved BEM against the images, in the whole model.
//! The other nodes near the body (listed) sit on the coarser part of the graded mesh.
//!
//! NODES is a comma-separated list of node numbers (from 0, as in steps.csv). Further
//! arguments `KEY=VALUE` change the checkpoint's config before the state is evaluated (a TOML
//! value at a dotted key, e.g. `mesh.body_vertices=454`: the same state with a finer body mesh);
//! the network must stay the same. The run folder is only read.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use glam::DVec3;
use swimnet::config::{Config, LoadedConfig};
use swimnet::mesh::gmsh::write_msh22;
use swimnet::mesh::sphere::{graded, Grading};
use swimnet::ode::Rhs;
use swimnet::ode::STABILITY_BOUNDARY;
use swimnet::output::RunDir;
use swimnet::sweep::grid::set_path;

const USAGE: &str = "usage: contact_probe RUN_DIR radial NODES [STEP_UM] [KEY=VALUE ...] | \
                     RUN_DIR turn NODES [POINTS] [KEY=VALUE ...] | \
                     RUN_DIR velocity NODES [KEY=VALUE ...] | \
                     RUN_DIR graded NODES H_MIN,... [fine=F] [growth=G] [h_max=H] [KEY=VALUE ...]";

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
    let mut grading = Grading {
        h_min: 0.0,
        fine_radius: 0.1,
        growth: 0.25,
        h_max: 0.11,
    };
    let mut settings_for_config = Vec::new();
    let graded_mode = args.get(1).map(String::as_str) == Some("graded");
    for a in settings {
        let length = |v: &str| {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or(format!("{a:?}: expected a length in μm ≥ 0"))
        };
        match a.split_once('=') {
            Some((k @ ("fine" | "growth" | "h_max"), _)) if !graded_mode => {
                return Err(format!(
                    "{k}= is an option of the graded mode only\n{USAGE}"
                ))
            }
            Some(("fine", v)) => grading.fine_radius = length(v)?,
            Some(("growth", v)) => grading.growth = length(v)?,
            Some(("h_max", v)) => grading.h_max = length(v)?,
            _ => settings_for_config.push(a),
        }
    }
    let settings = settings_for_config;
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
    let base_flow = format!(
        "as configured (body_flow {:?}, {} body vertices)",
        config.network.contact.body_flow, config.mesh.body_vertices
    );
    let cfg = LoadedConfig {
        config,
        source: source.clone(),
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
        "graded" | "velocity" => {
            let h_mins = match (args[1].as_str(), extra) {
                ("velocity", None) => "",
                ("velocity", Some(_)) => return Err(format!("velocity takes no H_MIN\n{USAGE}")),
                (_, h) => h.ok_or(format!("graded needs H_MIN values\n{USAGE}"))?,
            };
            let h_mins = h_mins
                .split(',')
                .filter(|v| !v.is_empty())
                .map(|v| {
                    v.trim()
                        .parse::<f64>()
                        .ok()
                        .filter(|x| *x > 0.0)
                        .ok_or(format!("H_MIN = {v:?}: expected a positive length in μm"))
                })
                .collect::<Result<Vec<_>, _>>()?;
            let rf = state.swimmer_frame();
            writeln!(out, "t = {} s, R_S = {r_s} μm, δ = {delta:.5} μm", ck.t).map_err(io)?;
            let near: Vec<usize> = (0..layout.nodes)
                .filter(|&k| (state.node(k) - x).length() - r_s < 2.0 * delta)
                .collect();
            for &k in &near {
                let gap = (state.node(k) - x).length() - r_s;
                writeln!(
                    out,
                    "node {k} near the body: gap {gap:.4e} μm ({:.3} δ)",
                    gap / delta
                )
                .map_err(io)?;
            }
            writeln!(
                out,
                "node,body,vertices,gap_um,rdot_um_s,tangential_um_s,u_x,u_y,u_z,U_x,U_y,U_z"
            )
            .map_err(io)?;
            let tmp = std::env::temp_dir().join(format!("contact_probe_{}", std::process::id()));
            std::fs::create_dir_all(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
            for &k in &nodes {
                let p = state.node(k) - x;
                let n = p / p.length();
                let row = |out: &mut dyn Write, label: &str, vertices: usize, dy: &[f64]| {
                    let u = layout.view(dy);
                    let rel = u.node(k) - u.centre();
                    let rdot = rel.dot(n);
                    let big = u.centre();
                    writeln!(
                        out,
                        "{k},{label},{vertices},{:.6e},{rdot:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e}",
                        p.length() - r_s,
                        (rel - n * rdot).length(),
                        rel.x,
                        rel.y,
                        rel.z,
                        big.x,
                        big.y,
                        big.z
                    )
                };
                sim.dynamics
                    .eval(ck.t, &ck.y, &mut dy)
                    .map_err(|e| e.to_string())?;
                row(&mut out, &base_flow, 0, &dy).map_err(io)?;
                // The node's foot in the swimmer frame (the meshes' coordinates).
                let foot = rf.transpose() * n;
                for &h_min in &h_mins {
                    let mesh = graded(r_s, DVec3::ZERO, foot, Grading { h_min, ..grading })
                        .map_err(|e| e.to_string())?;
                    let vertices = (mesh.nodes.len() + 6) / 4;
                    let file = tmp.join(format!("body_{k}_{h_min}.msh"));
                    write_msh22(&mesh, &file).map_err(|e| e.to_string())?;
                    // One build for both: the images are applied per right-hand side, of
                    // the known forces only, so "sphere" is the "mesh" build with them set.
                    let t = with_setting(
                        &with_setting(&text, "network.contact.body_flow=\"mesh\"")?,
                        &format!("mesh.body_file={:?}", file.display().to_string()),
                    )?;
                    let config = Config::from_toml(&t, &source).map_err(|e| e.to_string())?;
                    let images = swimnet::solve::SphereImages::new(
                        r_s,
                        config.network.epsilon,
                        config.fluid.viscosity,
                    )
                    .map_err(|e| e.to_string())?;
                    let cfg = LoadedConfig {
                        config,
                        source: source.clone(),
                        dir: dir.clone(),
                    };
                    let mut g = swimnet::setup::simulation(cfg, None).map_err(|e| e.to_string())?;
                    g.dynamics.network.links.intact = ck.intact.clone();
                    let mut dg = vec![0.0; ck.y.len()];
                    for flow in ["mesh", "sphere"] {
                        if flow == "sphere" {
                            g.dynamics.system.sphere_images = Some(images);
                        }
                        g.dynamics
                            .eval(ck.t, &ck.y, &mut dg)
                            .map_err(|e| e.to_string())?;
                        let label = format!("{flow} graded h_min {h_min}");
                        row(&mut out, &label, vertices, &dg).map_err(io)?;
                        out.flush().map_err(io)?;
                    }
                    let _ = std::fs::remove_file(&file);
                }
            }
            let _ = std::fs::remove_dir(&tmp);
        }
        other => {
            return Err(format!(
                "mode {other:?}: expected radial, turn, velocity or graded\n{USAGE}"
            ))
        }
    }
    out.flush().map_err(io)
}

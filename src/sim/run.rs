//! Running a simulation into a run directory, and resuming one.
//!
//! ```text
//! DIR/config.toml        the resolved config (every key, absolute paths)
//! DIR/newtonian.json     the Newtonian reference (cached per swimmer geometry)
//! DIR/timeseries.csv     one row per output interval, flushed as it is written
//! DIR/summary.json       written at every checkpoint ("running") and at the end
//! DIR/checkpoint.bin     the latest checkpoint (atomic)
//! DIR/swimmer.pvd, DIR/network.pvd and DIR/vtk/*.vtu   snapshots for ParaView
//! DIR/run.log            what happened
//! ```

use glam::DVec3;
use serde_json::json;
use std::fs::{File, OpenOptions};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::checkpoint::Checkpoint;
use super::dynamics::{node_positions, orientations};
use super::metrics::{NewtonianRef, Row, HEADER};
use super::Simulation;
use crate::config::{Config, LoadedConfig};
use crate::error::{Error, Result};
use crate::mesh::vtk::{self, Field};
use crate::output::write_atomic;

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Replace an existing run in the directory.
    pub force: bool,
    /// Show progress on stderr (a bar on a terminal, log lines otherwise).
    pub progress: bool,
    /// Abort the process (as a kill would) after this many accepted steps: for tests of
    /// resumption.
    pub abort_after_steps: Option<u64>,
}

/// What the driver keeps between steps (and in checkpoints).
struct Driver {
    dir: PathBuf,
    next_output: u64,
    next_vtk: u64,
    next_checkpoint: u64,
    /// Fraction of t_end at the last plain progress line.
    last_report: f64,
    timeseries: File,
    timeseries_bytes: u64,
    snapshots: Vec<(f64, String)>,
    log: File,
    wall_offset: f64,
    started: Instant,
    steps_at_start: u64,
}

fn io<T>(path: &Path, r: std::io::Result<T>) -> Result<T> {
    r.map_err(|e| Error::io(path, e))
}

/// Paths in a config made absolute (so that the run directory's config works from anywhere).
fn resolved(cfg: &LoadedConfig) -> Config {
    let mut c = cfg.config.clone();
    let abs = |p: &mut Option<PathBuf>| {
        if let Some(q) = p {
            let r = cfg.resolve(q);
            *q = std::fs::canonicalize(&r).unwrap_or(r);
        }
    };
    abs(&mut c.mesh.body_file);
    abs(&mut c.mesh.flagellum_file);
    abs(&mut c.network.nodes_file);
    abs(&mut c.network.links_file);
    c
}

fn read_reference(dir: &Path) -> Option<NewtonianRef> {
    let t = std::fs::read_to_string(dir.join("newtonian.json")).ok()?;
    serde_json::from_str(&t).ok()
}

/// The mark a run folder carries (an empty file), so that swimnet recognizes its own folders.
const MARKER: &str = ".swimnet-run";

/// The files and folders a run writes in its folder.
const RUN_FILES: &[&str] = &[
    "config.toml",
    "newtonian.json",
    "timeseries.csv",
    "summary.json",
    "checkpoint.bin",
    "swimmer.pvd",
    "network.pvd",
    "run.log",
    "vtk",
];

/// A folder that swimnet made for a run: it carries the mark, or (runs of earlier versions)
/// both a config copy and a time series.
fn is_run_folder(dir: &Path) -> bool {
    dir.join(MARKER).exists()
        || (dir.join("config.toml").exists() && dir.join("timeseries.csv").exists())
}

/// Whether `dir` may receive a new run, and what to clear first: an absent or empty folder
/// always; a run folder with --force (its run files are replaced); a folder of other files
/// only with --force, and never one where a run file would replace a file swimnet did not
/// write.
fn check_out_dir(dir: &Path, force: bool) -> Result<bool> {
    let entries: Vec<String> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) if dir.is_file() => {
            return Err(Error::invalid(
                "--out",
                format!("{} is a file, not a folder ({e})", dir.display()),
            ))
        }
        Err(e) => return Err(Error::io(dir, e)),
    };
    if entries.is_empty() {
        return Ok(false);
    }
    if is_run_folder(dir) {
        if !force && (dir.join("timeseries.csv").exists() || dir.join("checkpoint.bin").exists()) {
            return Err(Error::invalid(
                "--out",
                format!(
                    "{} already holds a run: continue it with `swimnet resume {}`, or pass --force to replace it",
                    dir.display(),
                    dir.display()
                ),
            ));
        }
        return Ok(true);
    }
    let mut sample = entries.clone();
    sample.sort();
    sample.truncate(3);
    if !force {
        return Err(Error::invalid(
            "--out",
            format!(
                "{} is not empty and is not a swimnet run folder (it holds {}{}): choose a new or \
                 empty folder, or pass --force to write the run beside those files",
                dir.display(),
                sample.join(", "),
                if entries.len() > 3 { ", …" } else { "" }
            ),
        ));
    }
    let clash: Vec<&str> = RUN_FILES
        .iter()
        .copied()
        .filter(|f| entries.iter().any(|e| e == f))
        .collect();
    if !clash.is_empty() {
        return Err(Error::invalid(
            "--out",
            format!(
                "{} is not a swimnet run folder and holds {}, which a run would replace: swimnet \
                 never overwrites files it did not write; choose another folder",
                dir.display(),
                clash.join(", ")
            ),
        ));
    }
    Ok(false)
}

/// Start a run of `cfg` in `dir`. Everything is set up (and every input checked) before the
/// folder is touched, so a refused run leaves nothing behind.
pub fn start(cfg: LoadedConfig, dir: &Path, opts: &RunOptions) -> Result<PathBuf> {
    let replace = check_out_dir(dir, opts.force)?;
    let config = resolved(&cfg);
    let text = config.to_toml();
    let cached = if replace { read_reference(dir) } else { None };
    let mut sim = Simulation::new(
        LoadedConfig {
            config,
            source: cfg.source.clone(),
            dir: cfg.dir.clone(),
        },
        cached,
    )?;
    if replace {
        for f in RUN_FILES.iter().filter(|f| **f != "vtk") {
            let _ = std::fs::remove_file(dir.join(f));
        }
        let _ = std::fs::remove_dir_all(dir.join("vtk"));
    }
    io(dir, std::fs::create_dir_all(dir.join("vtk")))?;
    write_atomic(&dir.join(MARKER), b"")?;
    write_atomic(&dir.join("config.toml"), text.as_bytes())?;
    write_atomic(
        &dir.join("newtonian.json"),
        serde_json::to_string_pretty(&sim.reference)
            .expect("serializes")
            .as_bytes(),
    )?;
    let ts_path = dir.join("timeseries.csv");
    let mut timeseries = io(&ts_path, File::create(&ts_path))?;
    let header = format!("{HEADER}\n");
    io(&ts_path, timeseries.write_all(header.as_bytes()))?;
    let log_path = dir.join("run.log");
    let log = io(&log_path, File::create(&log_path))?;
    let mut d = Driver {
        dir: dir.to_path_buf(),
        next_output: 0,
        next_vtk: 0,
        next_checkpoint: 1,
        last_report: -1.0,
        timeseries,
        timeseries_bytes: header.len() as u64,
        snapshots: Vec::new(),
        log,
        wall_offset: 0.0,
        started: Instant::now(),
        steps_at_start: 0,
    };
    d.log(&format!(
        "start: {} swimmer nodes, {} network nodes ({} anchors), {} links; backend {}; Newtonian speed {:.4} μm/s, motor {:.3} Hz, T_B {:.5} s",
        sim.dynamics.system.model.nodes().len(),
        sim.dynamics.layout.nodes,
        sim.dynamics.system.anchors.len(),
        sim.dynamics.layout.links,
        sim.dynamics.eval.name(),
        sim.reference.speed_um_s,
        sim.reference.motor_hz,
        sim.reference.body_period_s
    ));
    // Links that the dissolution sphere meets at t = 0 go before the first step.
    let destroyed = sim.dissolve();
    if destroyed > 0 {
        d.log(&format!(
            "t = {:.6e} s: {destroyed} links dissolved ({destroyed} in all)",
            sim.t
        ));
    }
    sim.prime()?;
    drive(&mut sim, &mut d, opts)?;
    Ok(dir.to_path_buf())
}

/// Continue the run in `dir` from its checkpoint.
pub fn resume(dir: &Path, opts: &RunOptions) -> Result<PathBuf> {
    let ck_path = dir.join("checkpoint.bin");
    if !ck_path.exists() {
        return Err(Error::invalid(
            "run directory",
            format!("{} has no checkpoint.bin to resume from", dir.display()),
        ));
    }
    let ck = Checkpoint::read(&ck_path)?;
    let source = ck_path.display().to_string();
    let config = Config::from_toml(&ck.config, &source)?;
    let cfg = LoadedConfig {
        config,
        source,
        dir: dir.to_path_buf(),
    };
    let mut sim = Simulation::new(cfg, read_reference(dir))?;
    if ck.y.len() != sim.y.len() || ck.intact.len() != sim.dynamics.network.links.len() {
        return Err(Error::invalid(
            "checkpoint",
            format!(
                "{} does not match the network of its config",
                ck_path.display()
            ),
        ));
    }
    sim.t = ck.t;
    sim.y = ck.y;
    sim.integrator.state = ck.ode;
    sim.dynamics.network.links.intact = ck.intact;
    sim.dynamics.warm.anchor_force = ck
        .anchor_force
        .iter()
        .map(|a| DVec3::from_array(*a))
        .collect();
    sim.dynamics.warm.traction = ck.traction.iter().map(|a| DVec3::from_array(*a)).collect();
    sim.metrics = ck.metrics;
    let ts_path = dir.join("timeseries.csv");
    let timeseries = io(&ts_path, OpenOptions::new().write(true).open(&ts_path))?;
    io(&ts_path, timeseries.set_len(ck.timeseries_bytes))?;
    let timeseries = io(&ts_path, OpenOptions::new().append(true).open(&ts_path))?;
    let log_path = dir.join("run.log");
    let log = io(
        &log_path,
        OpenOptions::new().create(true).append(true).open(&log_path),
    )?;
    let mut d = Driver {
        dir: dir.to_path_buf(),
        next_output: ck.next_output,
        next_vtk: ck.next_vtk,
        next_checkpoint: ck.next_checkpoint,
        last_report: -1.0,
        timeseries,
        timeseries_bytes: ck.timeseries_bytes,
        snapshots: ck.snapshots,
        log,
        wall_offset: ck.wall_seconds,
        started: Instant::now(),
        steps_at_start: sim.integrator.state.accepted,
    };
    d.log(&format!("resume at t = {:.6e} s", sim.t));
    drive(&mut sim, &mut d, opts)?;
    Ok(dir.to_path_buf())
}

impl Driver {
    fn log(&mut self, line: &str) {
        let _ = writeln!(self.log, "[{:9.2} s] {line}", self.wall());
        let _ = self.log.flush();
    }
    fn wall(&self) -> f64 {
        self.wall_offset + self.started.elapsed().as_secs_f64()
    }
}

fn drive(sim: &mut Simulation, d: &mut Driver, opts: &RunOptions) -> Result<()> {
    let system = &sim.dynamics.system;
    d.log(&format!(
        "coupling: swimmer inverse stored at {:.3} of its dense size (low-rank far blocks)",
        system.inverse_storage_ratio()
    ));
    if let Some(b) = &system.basis {
        d.log(&format!(
            "coupling: reduced basis of the anchors' fields, rank {} from {} sample points",
            b.rank(),
            b.samples
        ));
    }
    let result = drive_inner(sim, d, opts);
    let st = sim.dynamics.system.stats;
    d.log(&format!(
        "coupling: {} full swimmer solves, {} corrections from the reduced basis, {} exact",
        st.full, st.reduced, st.exact
    ));
    match result {
        Ok(()) => {
            write_summary(sim, d, "completed", None)?;
            d.log(&format!("completed at t = {:.6e} s", sim.t));
            if opts.progress {
                eprintln!();
            }
            Ok(())
        }
        Err(e) => {
            let msg = e.to_string();
            let _ = write_summary(sim, d, "failed", Some(&msg));
            d.log(&format!("failed: {msg}"));
            if opts.progress {
                eprintln!();
            }
            Err(e)
        }
    }
}

/// Append a row to timeseries.csv (flushed by the caller) and show progress.
fn write_row(sim: &Simulation, d: &mut Driver, opts: &RunOptions, row: &Row) -> Result<()> {
    let line = format!("{}\n", row.csv());
    io(
        &d.dir.join("timeseries.csv"),
        d.timeseries.write_all(line.as_bytes()),
    )?;
    d.timeseries_bytes += line.len() as u64;
    d.next_output += 1;
    if opts.progress {
        let t_end = sim.cfg.config.run.t_end;
        let frac = row.t / t_end;
        if std::io::stderr().is_terminal() {
            let wall = d.started.elapsed().as_secs_f64();
            let eta = if frac > 0.0 {
                wall * (1.0 - frac) / frac.max(1e-9)
            } else {
                0.0
            };
            eprint!(
                "\r  t = {:.4}/{:.4} s  steps {}  speed {:.3} μm/s ({:.3}×)  destroyed {}  ETA {:.0} s   ",
                row.t,
                t_end,
                sim.integrator.state.accepted,
                row.speed_avg,
                row.speed_norm,
                row.links_destroyed,
                eta
            );
        } else if frac - d.last_report >= 0.1 || frac >= 1.0 {
            d.last_report = frac;
            eprintln!(
                "swimnet: t = {:.4}/{:.4} s, steps {}, speed {:.3} μm/s ({:.3}×), links destroyed {}",
                row.t, t_end, sim.integrator.state.accepted, row.speed_avg, row.speed_norm, row.links_destroyed
            );
        }
    }
    Ok(())
}

/// The time loop. Steps are not shortened to land on output times: the rows and snapshots due
/// inside an accepted step are made at their own times from the integrator's continuous
/// extension (order 4), each with a right-hand side there (for the velocities, forces and
/// tractions they show). Dissolution and checkpoints act at the ends of steps.
fn drive_inner(sim: &mut Simulation, d: &mut Driver, opts: &RunOptions) -> Result<()> {
    let rc = sim.cfg.config.run.clone();
    let (dt, vi) = (rc.output_interval, rc.vtk_interval);
    let t_end = rc.t_end;
    let due = |k: u64, interval: f64, t: f64| {
        interval > 0.0 && (k as f64) * interval <= t * (1.0 + 1e-12) + 1e-15
    };
    // Rows and a snapshot due at the current state (t = 0 of a new run; none after a resume).
    let mut wrote = false;
    while due(d.next_output, dt, sim.t) {
        let row = sim.row();
        write_row(sim, d, opts, &row)?;
        wrote = true;
    }
    if wrote {
        io(&d.dir.join("timeseries.csv"), d.timeseries.flush())?;
    }
    if due(d.next_vtk, vi, sim.t) {
        let (t, y) = (sim.t, sim.y.clone());
        snapshot(sim, d, t, &y)?;
        d.next_vtk = next_index(t, vi);
    }
    loop {
        let done = sim.t >= t_end;
        if rc.checkpoint_interval > 0.0
            && ((d.next_checkpoint as f64) * rc.checkpoint_interval <= sim.t * (1.0 + 1e-12)
                || done)
        {
            d.next_checkpoint = next_index(sim.t, rc.checkpoint_interval);
            checkpoint(sim, d)?;
        }
        if done {
            return Ok(());
        }
        sim.advance(t_end)?;
        // The rows and snapshots inside the step, in time order.
        let mut wrote = false;
        loop {
            let row_t =
                due(d.next_output, dt, sim.t).then(|| (d.next_output as f64 * dt).min(sim.t));
            let vtk_t = due(d.next_vtk, vi, sim.t).then(|| (d.next_vtk as f64 * vi).min(sim.t));
            let t = match (row_t, vtk_t) {
                (None, None) => break,
                (Some(a), Some(b)) => a.min(b),
                (Some(a), None) | (None, Some(a)) => a,
            };
            let y = sim.state_at(t)?;
            let same =
                |u: Option<f64>| u.is_some_and(|u| (u - t).abs() <= 1e-12 * t.abs().max(1.0));
            if same(row_t) {
                let row = sim.row_for(t, &y);
                write_row(sim, d, opts, &row)?;
                wrote = true;
            }
            if same(vtk_t) {
                snapshot(sim, d, t, &y)?;
                d.next_vtk = next_index(t, vi);
            }
        }
        if wrote {
            io(&d.dir.join("timeseries.csv"), d.timeseries.flush())?;
        }
        let destroyed = sim.dissolve();
        if destroyed > 0 {
            d.log(&format!(
                "t = {:.6e} s: {destroyed} links dissolved ({} in all)",
                sim.t,
                sim.dynamics.network.destroyed_count()
            ));
        }
        if let Some(n) = opts.abort_after_steps {
            if sim.integrator.state.accepted - d.steps_at_start >= n {
                d.log("aborting on request (--abort-after-steps)");
                std::process::abort();
            }
        }
    }
}

/// The index of the first multiple of `interval` after `t` (t itself counts as reached when
/// it is within rounding of a multiple).
fn next_index(t: f64, interval: f64) -> u64 {
    (t / interval + 1e-9).floor() as u64 + 1
}

fn checkpoint(sim: &Simulation, d: &mut Driver) -> Result<()> {
    let ck = Checkpoint {
        config: sim.cfg.config.to_toml(),
        t: sim.t,
        y: sim.y.clone(),
        ode: sim.integrator.state.clone(),
        intact: sim.dynamics.network.links.intact.clone(),
        anchor_force: sim
            .dynamics
            .warm
            .anchor_force
            .iter()
            .map(|a| a.to_array())
            .collect(),
        traction: sim
            .dynamics
            .warm
            .traction
            .iter()
            .map(|a| a.to_array())
            .collect(),
        metrics: sim.metrics.clone(),
        next_output: d.next_output,
        next_vtk: d.next_vtk,
        next_checkpoint: d.next_checkpoint,
        timeseries_bytes: d.timeseries_bytes,
        snapshots: d.snapshots.clone(),
        wall_seconds: d.wall(),
    };
    // The time series must be on disk up to the length the checkpoint records.
    io(&d.dir.join("timeseries.csv"), d.timeseries.sync_data())?;
    ck.write(&d.dir.join("checkpoint.bin"))?;
    write_summary(sim, d, "running", None)?;
    d.log(&format!("checkpoint at t = {:.6e} s", sim.t));
    Ok(())
}

/// VTK files of swimmer and network for the state `y` at `t` (the latest solution must be
/// the one at that state: it gives the tractions).
fn snapshot(sim: &Simulation, d: &mut Driver, t: f64, y: &[f64]) -> Result<()> {
    let k = d.snapshots.len();
    let (_, rf) = orientations(y);
    let model = &sim.dynamics.system.model;
    let mesh = crate::mesh::Mesh {
        nodes: sim.swimmer_nodes_lab_at(y),
        elements: model.surface.mesh.elements.clone(),
        ..Default::default()
    };
    let traction: Vec<DVec3> = sim.dynamics.last.traction.iter().map(|&f| rf * f).collect();
    let mut g = vtk::mesh_grid(&mesh, "swimnet swimmer");
    if traction.len() == mesh.nodes.len() {
        g.point_data.push(Field::Vector("traction", traction));
    }
    g.cell_data.push(Field::Scalar(
        "part",
        (0..mesh.elements.len())
            .map(|e| (e >= model.n_body_elements) as u8 as f64)
            .collect(),
    ));
    let sw = format!("vtk/swimmer_{k:05}.vtu");
    g.write_vtu(&d.dir.join(&sw))?;
    let net = &sim.dynamics.network;
    let nw = format!("vtk/network_{k:05}.vtu");
    let n = net.node_count();
    let mut pos = Vec::with_capacity(n);
    node_positions(y, n, &mut pos);
    let rest = y[sim.dynamics.layout.rest()..].to_vec();
    crate::network::vtk::grid(net, &pos, &rest).write_vtu(&d.dir.join(&nw))?;
    d.snapshots.push((t, format!("{k:05}")));
    for (name, prefix) in [("swimmer.pvd", "swimmer"), ("network.pvd", "network")] {
        let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n");
        for (t, id) in &d.snapshots {
            s += &format!(
                "<DataSet timestep=\"{t:.9e}\" part=\"0\" file=\"vtk/{prefix}_{id}.vtu\"/>\n"
            );
        }
        s += "</Collection>\n</VTKFile>\n";
        write_atomic(&d.dir.join(name), s.as_bytes())?;
    }
    Ok(())
}

fn write_summary(sim: &Simulation, d: &Driver, status: &str, message: Option<&str>) -> Result<()> {
    let m = &sim.metrics;
    let st = &sim.integrator.state;
    let rotations = sim.y[7] / (2.0 * std::f64::consts::PI);
    let finite = |v: f64| if v.is_finite() { Some(v) } else { None };
    let v = json!({
        "status": status,
        "message": message,
        "t_s": sim.t,
        "t_end_s": sim.cfg.config.run.t_end,
        "backend": sim.dynamics.eval.name(),
        "anchor_flow": sim.cfg.config.network.anchor_flow,
        "precision": sim.dynamics.eval.precision(),
        "newtonian": sim.reference,
        "min_speed_norm": finite(m.min_speed_norm),
        "max_speed_norm": finite(m.max_speed_norm),
        "mean_speed_norm": m.mean_speed_norm(),
        "mean_pe_fN_um": m.mean_pe(),
        "means_until_s": m.last_layer_time.or(m.previous.map(|p| p.0)),
        "reached_last_layer_s": m.last_layer_time,
        "links_destroyed": sim.dynamics.network.destroyed_count(),
        "broke_free": m.break_free_time.is_some(),
        "break_free_time_s": m.break_free_time,
        "steps_accepted": st.accepted,
        "steps_rejected": st.rejected,
        "steps_rejected_contact": st.rejected_inadmissible,
        "max_penetration_um": m.deepest_penetration,
        "max_penetration_depth_decays": m.deepest_penetration / sim.dynamics.repulsion.decay_length,
        "max_penetration_node": m.deepest_node,
        "max_penetration_time_s": m.deepest_time,
        "rhs_evaluations": st.evaluations,
        "motor_rotations": rotations,
        "steps_per_motor_rotation": if rotations > 0.0 { Some(st.accepted as f64 / rotations) } else { None },
        "rhs_per_motor_rotation": if rotations > 0.0 { Some(st.evaluations as f64 / rotations) } else { None },
        "rows": m.rows,
        "wall_seconds": d.wall(),
    });
    write_atomic(
        &d.dir.join("summary.json"),
        serde_json::to_string_pretty(&v)
            .expect("serializes")
            .as_bytes(),
    )
}

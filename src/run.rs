//! The time loop of a run in its run folder (the folder and its files: `crate::output`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::config::{Config, LoadedConfig};
use crate::error::Result;
use crate::output::checkpoint::{Checkpoint, LoopMarks};
use crate::output::progress::Progress;
use crate::output::run_dir::{resolved_config, NewRunDir, RunLock, RunLog};
use crate::output::snapshots::Snapshots;
use crate::output::steps::StepLogWriter;
use crate::output::summary::{Since, Status, Summary};
use crate::output::timeseries::TimeSeriesWriter;
use crate::output::RunDir;
use crate::sim::metrics::Row;
use crate::sim::Simulation;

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

/// What the loop keeps between steps (and in checkpoints) besides the simulation.
struct Driver {
    /// The run's resolved config.
    config: Config,
    run: RunDir,
    /// Held while the loop runs (released when the driver is dropped).
    _lock: RunLock,
    next_output: u64,
    next_vtk: u64,
    next_checkpoint: u64,
    timeseries: TimeSeriesWriter,
    /// steps.csv, with `run.step_log`.
    steps: Option<StepLogWriter>,
    snapshots: Snapshots,
    log: RunLog,
    progress: Progress,
    wall_offset: f64,
    started: Instant,
    steps_at_start: u64,
    /// The evaluator's host↔device counters and the right-hand sides when this process
    /// began its loop (the summary's traffic per right-hand side is since then).
    since: Since,
}

/// Start a run of `cfg` in `dir`. Everything is set up (and every input checked) before the
/// folder is touched, so a refused run leaves nothing behind.
pub fn start(cfg: LoadedConfig, dir: &Path, opts: &RunOptions) -> Result<PathBuf> {
    start_locked(cfg, dir, opts, None)
}

/// [`start`] in a folder whose lock the caller already holds (a sweep's claim of a case), or
/// taking the lock itself (`None`).
pub(crate) fn start_locked(
    cfg: LoadedConfig,
    dir: &Path,
    opts: &RunOptions,
    held: Option<RunLock>,
) -> Result<PathBuf> {
    let new = NewRunDir::check(dir, opts.force)?;
    let config = resolved_config(&cfg);
    let text = config.to_toml();
    let mut sim = crate::setup::simulation(
        LoadedConfig {
            config: config.clone(),
            source: cfg.source.clone(),
            dir: cfg.dir.clone(),
        },
        new.cached_reference(),
    )?;
    let (run, lock) = new.create(&text, &sim.reference, held)?;
    let mut d = Driver::new(&mut sim, config, run, lock, opts, Start::Fresh)?;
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
    resume_locked(dir, opts, None)
}

/// [`resume`] in a folder whose lock the caller already holds, or taking it (`None`).
pub(crate) fn resume_locked(
    dir: &Path,
    opts: &RunOptions,
    held: Option<RunLock>,
) -> Result<PathBuf> {
    let run = RunDir::at(dir);
    let ck = run.checkpoint()?;
    let lock = match held {
        Some(l) => l.for_folder(dir)?,
        None => RunLock::take(dir)?,
    };
    let ck_path = run.checkpoint_path();
    let source = ck_path.display().to_string();
    let config = Config::from_toml(&ck.config, &source)?;
    let cfg = LoadedConfig {
        config: config.clone(),
        source,
        dir: dir.to_path_buf(),
    };
    let mut sim = crate::setup::simulation(cfg, run.reference())?;
    sim.restore(&ck, &ck_path.display().to_string())?;
    let mut d = Driver::new(&mut sim, config, run, lock, opts, Start::From(&ck))?;
    d.log(&format!("resume at t = {:.6e} s", sim.t));
    drive(&mut sim, &mut d, opts)?;
    Ok(dir.to_path_buf())
}

/// How a driver begins: a new run, or from a checkpoint (the simulation already restored).
enum Start<'a> {
    Fresh,
    From(&'a Checkpoint),
}

impl Driver {
    /// The loop's files opened (created, or cut back to the checkpoint's lengths) and its
    /// marks set.
    fn new(
        sim: &mut Simulation,
        config: Config,
        run: RunDir,
        lock: RunLock,
        opts: &RunOptions,
        start: Start,
    ) -> Result<Self> {
        let resumed = matches!(start, Start::From(_));
        let (marks, timeseries, steps) = match start {
            Start::Fresh => (
                LoopMarks {
                    next_checkpoint: 1,
                    ..Default::default()
                },
                TimeSeriesWriter::create(&run.timeseries_path())?,
                step_log(sim, config.run.step_log, &run, None)?,
            ),
            Start::From(ck) => (
                ck.marks(),
                TimeSeriesWriter::resume(&run.timeseries_path(), ck.timeseries_bytes)?,
                step_log(sim, config.run.step_log, &run, Some(ck.steps_bytes))?,
            ),
        };
        let log = run.log(resumed)?;
        Ok(Driver {
            config,
            run,
            _lock: lock,
            next_output: marks.next_output,
            next_vtk: marks.next_vtk,
            next_checkpoint: marks.next_checkpoint,
            timeseries,
            steps,
            snapshots: Snapshots {
                list: marks.snapshots,
            },
            log,
            progress: Progress::new(opts.progress),
            wall_offset: marks.wall_seconds,
            started: Instant::now(),
            steps_at_start: sim.integrator.state.accepted,
            since: Since {
                transfers: sim.dynamics.eval.transfers(),
                evaluations: sim.integrator.state.evaluations,
            },
        })
    }

    fn log(&mut self, line: &str) {
        let wall = self.wall();
        self.log.line(wall, line);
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
    d.log(&format!("anchor solve: {}", system.anchor_solver_name()));
    d.log(if system.device_sweeps {
        "coupling sweeps: on the device (the swimmer and anchor inverses kept there)"
    } else {
        "coupling sweeps: on the host"
    });
    d.log(&match &sim.dynamics.network_forces {
        Some(kept) => format!(
            "network forces: on the device (its tables kept there, {} bytes)",
            kept.bytes
        ),
        None => "network forces: on the host".into(),
    });
    if let Some(b) = &system.basis {
        d.log(&format!(
            "coupling: reduced basis of the anchors' fields, rank {} from {} sample points",
            b.rank(),
            b.samples
        ));
    }
    let result = drive_inner(sim, d, opts);
    let a = sim.dynamics.system.anchor_stats;
    if a.solves > 0 {
        d.log(&format!(
            "anchor solve: {} iterative solves, {} iterations ({:.1} per solve)",
            a.solves,
            a.iterations,
            a.iterations as f64 / a.solves as f64
        ));
    }
    let st = sim.dynamics.system.stats;
    d.log(&format!(
        "coupling: {} full swimmer solves, {} corrections from the reduced basis, {} exact ({} of them on the device; {} anchor predictions there)",
        st.full, st.reduced, st.exact, st.device, st.device_predictions
    ));
    d.log(&format!(
        "coupling stopped: {} converged, {} at the estimated error, {} at the round-off floor, {} without anchors, {} at the iteration limit",
        st.converged, st.estimated, st.round_off, st.no_anchors, st.iteration_limit
    ));
    if let Some(s) = sim.dynamics.eval.sums_stats() {
        // this process's account (a resumed run's log has one per process)
        let fmm = s.fmm.as_ref().map_or(String::new(), |f| {
            format!(
                "; the FMM's tree in {} of them (depth {}, ranks {:?}), its operators made in {:.1} s",
                f.calls, f.depth, f.ranks, f.operator_seconds
            )
        });
        d.log(&format!(
            "point sums (run.sums): {} direct ({:.3e} pairs, {:.1} s), {} through the FMM ({:.3e} pairs, {:.1} s){fmm}",
            s.direct_sums, s.direct_pairs, s.direct_seconds, s.fmm_sums, s.fmm_pairs, s.fmm_seconds
        ));
    }
    match result {
        Ok(()) => {
            write_summary(sim, d, Status::Completed, None)?;
            d.log(&format!("completed at t = {:.6e} s", sim.t));
            d.progress.finish();
            Ok(())
        }
        Err(e) => {
            let msg = e.to_string();
            let _ = write_summary(sim, d, Status::Failed, Some(&msg));
            d.log(&format!("failed: {msg}"));
            d.progress.finish();
            Err(e)
        }
    }
}

/// Append a row to timeseries.csv (flushed by the caller) and show progress.
fn write_row(sim: &Simulation, d: &mut Driver, row: &Row) -> Result<()> {
    d.timeseries.append(row)?;
    d.next_output += 1;
    d.progress
        .row(row, d.config.run.t_end, sim.integrator.state.accepted);
    Ok(())
}

/// The time loop. Steps are not shortened to land on output times: the rows and snapshots due
/// inside an accepted step are made at their own times from the integrator's continuous
/// extension (order 4), each with a right-hand side there (for the velocities, forces and
/// tractions they show). Dissolution and checkpoints act at the ends of steps.
fn drive_inner(sim: &mut Simulation, d: &mut Driver, opts: &RunOptions) -> Result<()> {
    let rc = d.config.run.clone();
    let (dt, vi) = (rc.output_interval, rc.vtk_interval);
    let t_end = rc.t_end;
    let due = |k: u64, interval: f64, t: f64| {
        interval > 0.0 && (k as f64) * interval <= t * (1.0 + 1e-12) + 1e-15
    };
    // Rows and a snapshot due at the current state (t = 0 of a new run; none after a resume).
    let mut wrote = false;
    while due(d.next_output, dt, sim.t) {
        let row = sim.row();
        write_row(sim, d, &row)?;
        wrote = true;
    }
    if wrote {
        d.timeseries.flush()?;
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
        // The trial steps go to steps.csv before an error of the step is passed on, so that a
        // run that stops shows how it got there.
        let advanced = sim.advance(t_end);
        write_steps(sim, d)?;
        advanced?;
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
                write_row(sim, d, &row)?;
                wrote = true;
            }
            if same(vtk_t) {
                snapshot(sim, d, t, &y)?;
                d.next_vtk = next_index(t, vi);
            }
        }
        if wrote {
            d.timeseries.flush()?;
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

/// With `run.step_log`: the integrator's trace turned on and steps.csv, new (`resume_at`
/// None) or cut back to a checkpoint's length.
fn step_log(
    sim: &mut Simulation,
    on: bool,
    run: &RunDir,
    resume_at: Option<u64>,
) -> Result<Option<StepLogWriter>> {
    if !on {
        return Ok(None);
    }
    sim.integrator.trace = Some(Vec::new());
    let (path, layout) = (run.steps_path(), sim.dynamics.layout);
    let radius = sim.dynamics.repulsion.body_radius;
    Ok(Some(match resume_at {
        None => StepLogWriter::create(&path, layout, radius)?,
        Some(bytes) => StepLogWriter::resume(&path, bytes, layout, radius)?,
    }))
}

/// The integrator's trace of trial steps since the last call into steps.csv (with
/// `run.step_log`).
fn write_steps(sim: &mut Simulation, d: &mut Driver) -> Result<()> {
    if let (Some(trace), Some(w)) = (&mut sim.integrator.trace, &mut d.steps) {
        w.write(trace, &sim.y)?;
        trace.clear();
    }
    Ok(())
}

/// The index of the first multiple of `interval` after `t` (t itself counts as reached when
/// it is within rounding of a multiple).
fn next_index(t: f64, interval: f64) -> u64 {
    (t / interval + 1e-9).floor() as u64 + 1
}

fn checkpoint(sim: &Simulation, d: &mut Driver) -> Result<()> {
    let ck = Checkpoint::capture(
        sim,
        d.config.to_toml(),
        LoopMarks {
            next_output: d.next_output,
            next_vtk: d.next_vtk,
            next_checkpoint: d.next_checkpoint,
            timeseries_bytes: d.timeseries.bytes(),
            steps_bytes: d.steps.as_ref().map_or(0, |s| s.bytes()),
            snapshots: d.snapshots.list.clone(),
            wall_seconds: d.wall(),
        },
    );
    // The time series must be on disk up to the length the checkpoint records.
    d.timeseries.sync()?;
    if let Some(s) = &mut d.steps {
        s.sync()?;
    }
    ck.write(&d.run.checkpoint_path())?;
    write_summary(sim, d, Status::Running, None)?;
    d.log(&format!("checkpoint at t = {:.6e} s", sim.t));
    Ok(())
}

/// The snapshot of the state `y` at `t` (the latest solution must be the one there).
fn snapshot(sim: &Simulation, d: &mut Driver, t: f64, y: &[f64]) -> Result<()> {
    d.snapshots.take(d.run.path(), sim, t, y)
}

fn write_summary(
    sim: &Simulation,
    d: &Driver,
    status: Status,
    message: Option<&str>,
) -> Result<()> {
    Summary::of(sim, &d.config, status, message, d.wall(), d.since).write(&d.run.summary_path())
}

//! The run folder's life cycle: whether a folder may receive a run, its creation, opening an
//! existing run, and the paths and readers of its files (layout: the module docs of
//! `output`).

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::checkpoint::Checkpoint;
use super::snapshots::Snapshots;
use super::summary::Summary;
use super::{io, timeseries, write_atomic};
use crate::config::{Config, LoadedConfig};
use crate::error::{Error, Result};
use crate::sim::metrics::{NewtonianRef, Row};

/// The mark a run folder carries (an empty file), so that swimnet recognizes its own folders.
pub(crate) const MARKER: &str = ".swimnet-run";

/// The lock of a folder while a process runs in it (its process id and host).
pub(crate) const LOCK: &str = ".swimnet-lock";

/// The files and folders a run writes in its folder.
pub(crate) const RUN_FILES: &[&str] = &[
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

/// A folder that holds (or held) a run.
#[derive(Clone, Debug)]
pub struct RunDir {
    path: PathBuf,
}

/// A folder checked to receive a new run, not yet touched.
#[derive(Debug)]
pub(crate) struct NewRunDir {
    path: PathBuf,
    /// It holds an earlier run, to be replaced.
    replace: bool,
}

/// A folder that swimnet made for a run: it carries the mark, or (runs of earlier versions)
/// both a config copy and a time series.
pub(crate) fn is_run_folder(dir: &Path) -> bool {
    dir.join(MARKER).exists()
        || (dir.join("config.toml").exists() && dir.join("timeseries.csv").exists())
}

/// Paths in a config made absolute (so that the run folder's config works from anywhere).
pub(crate) fn resolved_config(cfg: &LoadedConfig) -> Config {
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

impl NewRunDir {
    /// Whether `dir` may receive a new run: an absent or empty folder always; a run folder
    /// with `force` (its run files are replaced); a folder of other files only with `force`,
    /// and never one where a run file would replace a file swimnet did not write.
    pub fn check(dir: &Path, force: bool) -> Result<Self> {
        let fresh = Ok(NewRunDir {
            path: dir.to_path_buf(),
            replace: false,
        });
        // The lock alone (a caller that claimed the folder first) does not make it a run's.
        let entries: Vec<String> = match std::fs::read_dir(dir) {
            Ok(rd) => rd
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n != LOCK)
                .collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return fresh,
            Err(e) if dir.is_file() => {
                return Err(Error::invalid(
                    "--out",
                    format!("{} is a file, not a folder ({e})", dir.display()),
                ))
            }
            Err(e) => return Err(Error::io(dir, e)),
        };
        if entries.is_empty() {
            return fresh;
        }
        if is_run_folder(dir) {
            if !force
                && (dir.join("timeseries.csv").exists() || dir.join("checkpoint.bin").exists())
            {
                return Err(Error::invalid(
                    "--out",
                    format!(
                        "{} already holds a run: continue it with `swimnet resume {}`, or pass --force to replace it",
                        dir.display(),
                        dir.display()
                    ),
                ));
            }
            return Ok(NewRunDir {
                path: dir.to_path_buf(),
                replace: true,
            });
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
        fresh
    }

    /// The Newtonian reference of the run being replaced, if it has one (reused when its key
    /// matches).
    pub(crate) fn cached_reference(&self) -> Option<NewtonianRef> {
        if self.replace {
            read_reference(&self.path)
        } else {
            None
        }
    }

    /// Clear an earlier run's files, make the folder with its mark, the resolved config and
    /// the Newtonian reference.
    /// `held`: the folder's lock, taken earlier by the caller (None: taken here).
    pub(crate) fn create(
        self,
        config_toml: &str,
        reference: &NewtonianRef,
        held: Option<RunLock>,
    ) -> Result<(RunDir, RunLock)> {
        let dir = &self.path;
        io(dir, std::fs::create_dir_all(dir))?;
        let lock = match held {
            Some(l) => l.for_folder(dir)?,
            None => RunLock::take(dir)?,
        };
        if self.replace {
            for f in RUN_FILES.iter().filter(|f| **f != "vtk") {
                let _ = std::fs::remove_file(dir.join(f));
            }
            let _ = std::fs::remove_dir_all(dir.join("vtk"));
        }
        io(dir, std::fs::create_dir_all(dir.join("vtk")))?;
        write_atomic(&dir.join(MARKER), b"")?;
        let run = RunDir {
            path: self.path.clone(),
        };
        write_atomic(&run.config_path(), config_toml.as_bytes())?;
        write_atomic(
            &run.file("newtonian.json"),
            serde_json::to_string_pretty(reference)
                .expect("serializes")
                .as_bytes(),
        )?;
        Ok((run, lock))
    }
}

fn read_reference(dir: &Path) -> Option<NewtonianRef> {
    let t = std::fs::read_to_string(dir.join("newtonian.json")).ok()?;
    serde_json::from_str(&t).ok()
}

impl RunDir {
    /// An existing run folder (for resuming or reading it).
    pub fn open(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            return Err(Error::invalid(
                "run directory",
                format!("{} is not a folder", dir.display()),
            ));
        }
        if !is_run_folder(dir) {
            return Err(Error::invalid(
                "run directory",
                format!(
                    "{} is not a swimnet run folder (no {MARKER}, config.toml or timeseries.csv)",
                    dir.display()
                ),
            ));
        }
        Ok(RunDir {
            path: dir.to_path_buf(),
        })
    }

    /// The folder as a run folder without checking it (resume checks its checkpoint).
    pub fn at(dir: &Path) -> Self {
        RunDir {
            path: dir.to_path_buf(),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A file of the run.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    pub(crate) fn config_path(&self) -> PathBuf {
        self.file("config.toml")
    }

    pub(crate) fn timeseries_path(&self) -> PathBuf {
        self.file("timeseries.csv")
    }

    pub(crate) fn steps_path(&self) -> PathBuf {
        self.file("steps.csv")
    }

    pub(crate) fn summary_path(&self) -> PathBuf {
        self.file("summary.json")
    }

    pub fn checkpoint_path(&self) -> PathBuf {
        self.file("checkpoint.bin")
    }

    /// The resolved config the run was made with.
    pub fn config(&self) -> Result<LoadedConfig> {
        let path = self.config_path();
        let text = io(&path, std::fs::read_to_string(&path))?;
        let source = path.display().to_string();
        Ok(LoadedConfig {
            config: Config::from_toml(&text, &source)?,
            source,
            dir: self.path.clone(),
        })
    }

    /// The cached Newtonian reference (None when absent or unreadable: it is recomputed).
    pub fn reference(&self) -> Option<NewtonianRef> {
        read_reference(&self.path)
    }

    pub fn summary(&self) -> Result<Summary> {
        Summary::read(&self.summary_path())
    }

    pub fn timeseries(&self) -> Result<Vec<Row>> {
        timeseries::read(&self.timeseries_path())
    }

    pub fn snapshots(&self) -> Result<Snapshots> {
        Snapshots::read(&self.path)
    }

    /// The latest checkpoint; an error saying so when the run has none.
    pub fn checkpoint(&self) -> Result<Checkpoint> {
        let path = self.checkpoint_path();
        if !self.path.exists() {
            return Err(Error::invalid(
                "run directory",
                format!("{} does not exist", self.path.display()),
            ));
        }
        if !path.exists() {
            return Err(Error::invalid(
                "run directory",
                format!(
                    "{} has no checkpoint.bin to resume from",
                    self.path.display()
                ),
            ));
        }
        Checkpoint::read(&path)
    }

    /// run.log, to append to.
    pub fn log(&self, append: bool) -> Result<RunLog> {
        let path = self.file("run.log");
        let file = if append {
            io(
                &path,
                OpenOptions::new().create(true).append(true).open(&path),
            )?
        } else {
            io(&path, File::create(&path))?
        };
        Ok(RunLog { file })
    }
}

/// The claim of a run folder by one process: `.swimnet-lock`, created exclusively, holding
/// the process id and the host; removed when the run ends (dropped). A lock left by a
/// process that no longer exists on this host (a killed run) is taken over; one held by a
/// live process, or by another host, refuses the run with a message naming it.
#[derive(Debug)]
pub(crate) struct RunLock {
    path: PathBuf,
}

fn host() -> String {
    std::fs::read_to_string("/etc/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "unknown-host".into())
}

/// Whether process `pid` is alive on this host (Linux: /proc; elsewhere assumed alive, so
/// that a lock is never stolen there).
fn alive(pid: u32) -> bool {
    if Path::new("/proc/self").exists() {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

/// What a lock file says about its holder: Some(its text) while the holder may be alive (a
/// live process here, or any process on another host), None for a stale lock.
fn live_holder(path: &Path) -> Option<String> {
    let held = std::fs::read_to_string(path).ok()?;
    let mut it = held.split_whitespace();
    let pid = it.next().and_then(|p| p.parse::<u32>().ok());
    let their_host = it.next().unwrap_or("");
    let stale = match pid {
        Some(p) => their_host == host() && !alive(p),
        None => false,
    };
    (!stale).then(|| held.trim().to_string())
}

impl RunLock {
    /// Who holds the lock of `dir` (None when nobody does, or its holder is dead).
    pub(crate) fn holder(dir: &Path) -> Option<String> {
        live_holder(&dir.join(LOCK))
    }

    /// This lock, checked to be the lock of `dir`.
    pub(crate) fn for_folder(self, dir: &Path) -> Result<Self> {
        if self.path == dir.join(LOCK) {
            Ok(self)
        } else {
            Err(Error::invalid(
                "run directory",
                format!(
                    "{} was given the lock {} of another folder",
                    dir.display(),
                    self.path.display()
                ),
            ))
        }
    }

    /// Claim `dir` for this process.
    pub fn take(dir: &Path) -> Result<Self> {
        let path = dir.join(LOCK);
        let me = format!("{} {}\n", std::process::id(), host());
        for _ in 0..2 {
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    io(&path, f.write_all(me.as_bytes()))?;
                    io(&path, f.sync_all())?;
                    return Ok(RunLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let live = live_holder(&path);
                    if let Some(held) = live {
                        return Err(Error::invalid(
                            "run directory",
                            format!(
                                "{} is in use by another swimnet process ({}, per {}); if no \
                                 such process runs, remove that file",
                                dir.display(),
                                held,
                                path.display()
                            ),
                        ));
                    }
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => return Err(Error::io(&path, e)),
            }
        }
        Err(Error::invalid(
            "run directory",
            format!("{}: could not take {LOCK}", dir.display()),
        ))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// run.log: one line per event, with the run's wall time.
pub struct RunLog {
    file: File,
}

impl RunLog {
    /// Append a line (flushed; a failure to log does not stop the run).
    pub fn line(&mut self, wall_s: f64, text: &str) {
        let _ = writeln!(self.file, "[{wall_s:9.2} s] {text}");
        let _ = self.file.flush();
    }
}

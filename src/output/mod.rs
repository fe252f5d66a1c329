//! The run folder: everything a run writes, and a reader beside each writer, so that
//! `resume`, and later `collect` and `plot`, read runs with the code that wrote them.
//!
//! ```text
//! DIR/.swimnet-run       the mark of a folder swimnet made for a run (empty)
//! DIR/config.toml        the resolved config (every key, absolute paths)
//! DIR/newtonian.json     the Newtonian reference (cached per swimmer geometry)
//! DIR/timeseries.csv     one row per output interval, flushed as it is written (timeseries.rs:
//!                        its columns are one table, from which header, row and reader come)
//! DIR/steps.csv        with `run.step_log`: one line per trial step of the integrator (steps.rs)
//! DIR/summary.json       written at every checkpoint ("running") and at the end (summary.rs)
//! DIR/checkpoint.bin     the latest checkpoint, atomic (checkpoint.rs)
//! DIR/swimmer.pvd, DIR/network.pvd and DIR/vtk/*.vtu   snapshots for ParaView (snapshots.rs):
//!                        the swimmer with its tractions, the network with its node velocities,
//!                        g + f_R and f_A; DIR/vtk/instant_*.json the rigid motion (the flow's inputs)
//! DIR/run.log            what happened
//! ```
//!
//! [`RunDir`] (run_dir.rs) owns the folder's life cycle: the checks before a run may use a
//! folder, its creation, opening an existing run. Every file is written atomically
//! ([`write_atomic`]) except the time series and the log, which are appended to and flushed.

pub mod append;
pub mod checkpoint;
pub mod progress;
pub mod run_dir;
pub mod snapshots;
pub mod steps;
pub mod summary;
pub mod timeseries;

pub use crate::files::{fnv1a, write_atomic};
pub use run_dir::RunDir;

use std::path::Path;

use crate::error::{Error, Result};

/// An I/O result with the path it concerns in its error.
pub(crate) fn io<T>(path: &Path, r: std::io::Result<T>) -> Result<T> {
    r.map_err(|e| Error::io(path, e))
}

//! The run folder: everything a run writes, and a reader beside each writer, so that
//! `resume`, and later `collect` and `plot`, read runs with the code that wrote them.
//!
//! ```text
//! DIR/.swimnet-run       the mark of a folder swimnet made for a run (empty)
//! DIR/config.toml        the resolved config (every key, absolute paths)
//! DIR/newtonian.json     the Newtonian reference (cached per swimmer geometry)
//! DIR/timeseries.csv     one row per output interval, flushed as it is written (timeseries.rs:
//!                        its columns are one table, from which header, row and reader come)
//! DIR/summary.json       written at every checkpoint ("running") and at the end (summary.rs)
//! DIR/checkpoint.bin     the latest checkpoint, atomic (checkpoint.rs)
//! DIR/swimmer.pvd, DIR/network.pvd and DIR/vtk/*.vtu   snapshots for ParaView (snapshots.rs)
//! DIR/run.log            what happened
//! ```
//!
//! [`RunDir`] (run_dir.rs) owns the folder's life cycle: the checks before a run may use a
//! folder, its creation, opening an existing run. Every file is written atomically
//! ([`write_atomic`]) except the time series and the log, which are appended to and flushed.

pub mod checkpoint;
pub mod progress;
pub mod run_dir;
pub mod snapshots;
pub mod summary;
pub mod timeseries;

pub use run_dir::RunDir;

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

/// Write `bytes` to `path` atomically: to a temporary file in the same folder, flushed, then
/// renamed over the target, so that a killed run never leaves a half file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    // Errors name the file asked for, not the hidden temporary one.
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written.map_err(|e| Error::io(path, e))
}

/// The 64-bit FNV-1a hash (checkpoint checksums, cache keys).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// An I/O result with the path it concerns in its error.
pub(crate) fn io<T>(path: &Path, r: std::io::Result<T>) -> Result<T> {
    r.map_err(|e| Error::io(path, e))
}

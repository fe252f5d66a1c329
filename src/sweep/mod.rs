//! Sweeps: a grid of cases over config keys, run on one machine (`--jobs`) or as a SLURM job
//! array, resumable, and collected into one table.
//!
//! ```text
//! DIR/manifest.csv     one row per case: index, id, the swept values, status, message
//! DIR/runs/<id>/       an ordinary run folder (crate::output), the case's resolved config inside
//! DIR/sweep.log        one line per case started, resumed, finished or skipped
//! DIR/summary.csv      `swimnet collect DIR`: the swept values and every summary quantity
//! DIR/swimnet.sbatch   `--slurm`: the job array (slurm/ holds its tasks' output)
//! ```
//!
//! grid.rs reads the sweep file and expands it; manifest.rs is the table of cases and their
//! statuses (read from the case folders); runner.rs claims and runs cases; slurm.rs writes
//! the sbatch script; collect.rs the table of results.

pub mod collect;
pub mod grid;
pub mod manifest;
pub mod runner;
pub mod slurm;

pub use grid::{Case, Sweep};
pub use manifest::{CaseStatus, Manifest};
pub use runner::{run, Selection, SweepOptions};

//! Progress of a run on stderr: a line rewritten in place on a terminal, a log line every
//! tenth of the run otherwise.

use std::io::IsTerminal;
use std::time::Instant;

use crate::sim::metrics::Row;

pub(crate) struct Progress {
    /// Whether to show anything.
    pub on: bool,
    /// Fraction of t_end at the last plain line.
    last_report: f64,
    started: Instant,
}

impl Progress {
    pub fn new(on: bool) -> Self {
        Progress {
            on,
            last_report: -1.0,
            started: Instant::now(),
        }
    }

    /// Show the state at a new row.
    pub fn row(&mut self, row: &Row, t_end: f64, steps: u64) {
        if !self.on {
            return;
        }
        let frac = row.t / t_end;
        if std::io::stderr().is_terminal() {
            let wall = self.started.elapsed().as_secs_f64();
            let eta = if frac > 0.0 {
                wall * (1.0 - frac) / frac.max(1e-9)
            } else {
                0.0
            };
            eprint!(
                "\r  t = {:.4}/{:.4} s  steps {}  speed {:.3} μm/s ({:.3}×)  destroyed {}  ETA {:.0} s   ",
                row.t, t_end, steps, row.speed_avg, row.speed_norm, row.links_destroyed, eta
            );
        } else if frac - self.last_report >= 0.1 || frac >= 1.0 {
            self.last_report = frac;
            eprintln!(
                "swimnet: t = {:.4}/{:.4} s, steps {}, speed {:.3} μm/s ({:.3}×), links destroyed {}",
                row.t, t_end, steps, row.speed_avg, row.speed_norm, row.links_destroyed
            );
        }
    }

    /// End the progress display (a newline after the line rewritten in place).
    pub fn finish(&self) {
        if self.on {
            eprintln!();
        }
    }
}

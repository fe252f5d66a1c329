//! steps.csv (`run.step_log = true`): one line per trial step of the integrator, accepted or
//! rejected, in the order they were tried, for finding out where a run spends its steps
//! (docs/model.md, "Outputs"). Columns:
//!
//! ```text
//! t_s               where the trial started, s
//! h_s               its size, s (an accepted step cut back to a dissolution event ends earlier)
//! error_norm        the RMS of the weighted local error estimate (≤ 1 passes)
//! outcome           accepted | rejected_error | rejected_contact
//! method            dopri5 | w (a step of the linearly implicit mode)
//! rho_per_s         dopri5's stiffness estimate |k₇ − k₆|/|y₇ − y₆| of the trial (0 for w)
//! dominant          the state component with the largest weighted error: centre.x,
//!                   orientation.w, phase, node 12.y, rest_length 7 (numbers from 0)
//! dominant_share    its share of the error norm, |r_i|/|r| (1: it carries all of it)
//! dominant_gap_um   when `dominant` is a network node: its distance from the body's surface,
//!                   |y_k − X| − R_S, μm (< 0 inside), at the end of the accepted step that
//!                   the trial belongs to (or where the run stopped); empty otherwise
//! ```

use std::path::Path;

use super::append::AppendFile;
use crate::error::Result;
use crate::ode::StepRecord;
use crate::sim::state::Layout;

pub(crate) const HEADER: &str =
    "t_s,h_s,error_norm,outcome,method,rho_per_s,dominant,dominant_share,dominant_gap_um";

/// One line of steps.csv; `y` the state at the end of the step the trial belongs to.
pub(crate) fn format_record(
    r: &StepRecord,
    layout: &Layout,
    y: &[f64],
    body_radius: f64,
) -> String {
    let gap = layout
        .node_of_component(r.dominant)
        .map(|k| {
            let s = layout.view(y);
            format!("{:.6e}", (s.node(k) - s.centre()).length() - body_radius)
        })
        .unwrap_or_default();
    format!(
        "{:.12e},{:.6e},{:.6e},{},{},{:.6e},{},{:.6},{gap}",
        r.t,
        r.h,
        r.err,
        r.outcome.name(),
        if r.stiff { "w" } else { "dopri5" },
        r.rho,
        layout.component_name(r.dominant),
        r.dominant_share
    )
}

/// steps.csv being written (cut back to a checkpoint's length on resume, like the time
/// series).
pub(crate) struct StepLogWriter {
    file: AppendFile,
    layout: Layout,
    body_radius: f64,
}

impl StepLogWriter {
    pub(crate) fn create(path: &Path, layout: Layout, body_radius: f64) -> Result<Self> {
        Ok(StepLogWriter {
            file: AppendFile::create(path, HEADER)?,
            layout,
            body_radius,
        })
    }

    pub fn resume(path: &Path, bytes: u64, layout: Layout, body_radius: f64) -> Result<Self> {
        Ok(StepLogWriter {
            file: AppendFile::resume(path, bytes)?,
            layout,
            body_radius,
        })
    }

    /// Append the records of one step (its trials; `y` the state it ended in) and flush.
    pub fn write(&mut self, records: &[StepRecord], y: &[f64]) -> Result<()> {
        for r in records {
            let line = format_record(r, &self.layout, y, self.body_radius);
            self.file.line(&line)?;
        }
        if !records.is_empty() {
            self.file.flush()?;
        }
        Ok(())
    }

    pub fn sync(&mut self) -> Result<()> {
        self.file.sync()
    }

    pub fn bytes(&self) -> u64 {
        self.file.bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ode::StepOutcome;

    #[test]
    fn a_record_has_a_value_for_every_column() {
        let layout = Layout { nodes: 4, links: 3 };
        let r = StepRecord {
            t: 0.25,
            h: 1.5e-3,
            err: 0.75,
            outcome: StepOutcome::RejectedContact,
            stiff: false,
            rho: 1.0e4,
            dominant: layout.node_offset(3) + 2,
            dominant_share: 0.9,
        };
        // Body centre at (1, 0, 0), node 3 at (1, 0, 2.5): 2.5 − R_S from the surface.
        let mut y = vec![0.0; layout.dim()];
        y[0] = 1.0;
        y[layout.node_offset(3)] = 1.0;
        y[layout.node_offset(3) + 2] = 2.5;
        let line = format_record(&r, &layout, &y, 0.5);
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), HEADER.split(',').count(), "{line}");
        assert_eq!(cells[0].parse::<f64>().unwrap(), 0.25);
        assert_eq!(cells[3], "rejected_contact");
        assert_eq!(cells[4], "dopri5");
        assert_eq!(cells[6], "node 3.z");
        assert_eq!(cells[7].parse::<f64>().unwrap(), 0.9);
        assert_eq!(cells[8].parse::<f64>().unwrap(), 2.0);
        // Not a node: no gap.
        let body = StepRecord { dominant: 4, ..r };
        let line = format_record(&body, &layout, &y, 0.5);
        assert!(line.ends_with(",orientation.y,0.900000,"), "{line}");
    }
}

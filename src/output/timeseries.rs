//! timeseries.csv: one row per output time. Its columns are defined once, in [`COLUMNS`]
//! (name, kind, how to read the value from a [`Row`] and how to put it back); the header, the
//! formatting of a row and the reader are all derived from that table.
//!
//! Numbers are written with 11 significant digits (`1.2345678901e-3`), counts as integers and
//! flags as 0/1. Definitions of the quantities: docs/model.md, "Outputs".

use std::path::Path;

use super::append::AppendFile;
use super::io;
use crate::error::{Error, Result};
use crate::sim::metrics::Row;

/// How a column's values are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    /// A real number, `{:.10e}`.
    Real,
    /// A non-negative integer.
    Count,
    /// 0 or 1.
    Flag,
}

/// One column of the time series.
pub(crate) struct Column {
    pub name: &'static str,
    pub kind: Kind,
    /// The column's value in a row.
    pub get: fn(&Row) -> f64,
    /// Put a value read from the file back into a row.
    pub set: fn(&mut Row, f64),
}

macro_rules! column {
    ($name:literal, Real, $($f:tt)+) => {
        Column {
            name: $name,
            kind: Kind::Real,
            get: |r: &Row| r.$($f)+,
            set: |r: &mut Row, v: f64| r.$($f)+ = v,
        }
    };
    ($name:literal, Count, $($f:tt)+) => {
        Column {
            name: $name,
            kind: Kind::Count,
            get: |r: &Row| r.$($f)+ as f64,
            set: |r: &mut Row, v: f64| r.$($f)+ = v as _,
        }
    };
    ($name:literal, Flag, $($f:tt)+) => {
        Column {
            name: $name,
            kind: Kind::Flag,
            get: |r: &Row| if r.$($f)+ { 1.0 } else { 0.0 },
            set: |r: &mut Row, v: f64| r.$($f)+ = v != 0.0,
        }
    };
}

/// The columns, in file order.
pub(crate) const COLUMNS: &[Column] = &[
    column!("t_s", Real, t),
    column!("x_um", Real, x.x),
    column!("y_um", Real, x.y),
    column!("z_um", Real, x.z),
    column!("qw", Real, q[3]),
    column!("qx", Real, q[0]),
    column!("qy", Real, q[1]),
    column!("qz", Real, q[2]),
    column!("yaw_rad", Real, euler_zyx[0]),
    column!("pitch_rad", Real, euler_zyx[1]),
    column!("roll_rad", Real, euler_zyx[2]),
    column!("theta_f_rad", Real, theta_f),
    column!("u_x_um_s", Real, u.x),
    column!("u_y_um_s", Real, u.y),
    column!("u_z_um_s", Real, u.z),
    column!("omega_bx_rad_s", Real, omega_b.x),
    column!("omega_by_rad_s", Real, omega_b.y),
    column!("omega_bz_rad_s", Real, omega_b.z),
    column!("omega_f_rad_s", Real, omega_f),
    column!("speed_um_s", Real, speed),
    column!("speed_avg_um_s", Real, speed_avg),
    column!("motor_hz_avg", Real, motor_hz_avg),
    column!("efficiency", Real, efficiency),
    column!("speed_norm", Real, speed_norm),
    column!("motor_norm", Real, motor_norm),
    column!("efficiency_norm", Real, efficiency_norm),
    column!("pe_fN_um", Real, pe),
    column!("max_stretch", Real, max_stretch),
    column!("penetration_um", Real, penetration),
    column!("links_destroyed", Count, links_destroyed),
    column!("body_in", Flag, body_in),
    column!("flagellum_in", Flag, flagellum_in),
    column!("exited", Flag, exited),
    column!("location", Count, location),
    column!("coupling_iterations", Count, coupling_iterations),
];

/// The header line (without the newline).
pub fn header() -> String {
    COLUMNS.iter().map(|c| c.name).collect::<Vec<_>>().join(",")
}

/// One row as a line of the file (without the newline).
pub fn format_row(row: &Row) -> String {
    COLUMNS
        .iter()
        .map(|c| {
            let v = (c.get)(row);
            match c.kind {
                Kind::Real => format!("{v:.10e}"),
                Kind::Count => format!("{}", v as u64),
                Kind::Flag => (if v != 0.0 { "1" } else { "0" }).to_string(),
            }
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// Parse a time series (the text of `name`). Columns are found by name, so files with extra
/// columns read; a missing column, a short row or a value that is not a number is an error
/// naming the file, the line and the column.
pub fn parse(text: &str, name: &str) -> Result<Vec<Row>> {
    let bad = |m: String| Error::Config {
        file: name.into(),
        message: m,
    };
    let mut lines = text.lines().enumerate();
    let (_, head) = lines
        .next()
        .ok_or_else(|| bad("empty: no header line".into()))?;
    let names: Vec<&str> = head.split(',').map(str::trim).collect();
    let index: Vec<usize> = COLUMNS
        .iter()
        .map(|c| {
            names
                .iter()
                .position(|n| *n == c.name)
                .ok_or_else(|| bad(format!("the header has no column {:?}", c.name)))
        })
        .collect::<Result<_>>()?;
    let mut rows = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        let mut row = Row::default();
        for (c, &k) in COLUMNS.iter().zip(&index) {
            let s = fields.get(k).map(|s| s.trim()).ok_or_else(|| {
                bad(format!(
                    "line {}: {} fields, column {:?} is field {}",
                    i + 1,
                    fields.len(),
                    c.name,
                    k + 1
                ))
            })?;
            let v: f64 = s.parse().map_err(|_| {
                bad(format!(
                    "line {}: column {:?} is {s:?}, expected a number",
                    i + 1,
                    c.name
                ))
            })?;
            (c.set)(&mut row, v);
        }
        rows.push(row);
    }
    Ok(rows)
}

/// Read a run's timeseries.csv.
pub fn read(path: &Path) -> Result<Vec<Row>> {
    let text = io(path, std::fs::read_to_string(path))?;
    parse(&text, &path.display().to_string())
}

/// The time series of a run being written: appended row by row, with its length kept (a
/// checkpoint records it, so that a resumed run cuts the file back to it).
pub(crate) struct TimeSeriesWriter {
    file: AppendFile,
}

impl TimeSeriesWriter {
    /// A new file with its header.
    pub(crate) fn create(path: &Path) -> Result<Self> {
        Ok(TimeSeriesWriter {
            file: AppendFile::create(path, &header())?,
        })
    }

    /// An existing file cut back to `bytes` (its length at a checkpoint), to append to.
    pub fn resume(path: &Path, bytes: u64) -> Result<Self> {
        Ok(TimeSeriesWriter {
            file: AppendFile::resume(path, bytes)?,
        })
    }

    /// Append a row (not yet flushed).
    pub fn append(&mut self, row: &Row) -> Result<()> {
        self.file.line(&format_row(row))
    }

    pub fn flush(&mut self) -> Result<()> {
        self.file.flush()
    }

    /// Flush to the disk (before a checkpoint records the length).
    pub fn sync(&mut self) -> Result<()> {
        self.file.sync()
    }

    /// The file's length so far, bytes.
    pub fn bytes(&self) -> u64 {
        self.file.bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn sample() -> Row {
        Row {
            t: 0.125,
            x: DVec3::new(1.5, -2.25e-3, 3.0e5),
            q: [0.1, 0.2, 0.3, 0.9],
            euler_zyx: [0.01, -0.02, 0.03],
            theta_f: 12.5,
            u: DVec3::new(10.0, 0.5, -0.25),
            omega_b: DVec3::new(-160.0, 1.0, 2.0),
            omega_f: 450.0,
            speed: 10.1,
            speed_avg: 9.9,
            motor_hz_avg: 71.7,
            efficiency: 3.7e-3,
            speed_norm: 0.82,
            motor_norm: 1.01,
            efficiency_norm: 0.67,
            pe: 81.9,
            max_stretch: 0.042,
            penetration: 1.0e-3,
            links_destroyed: 97,
            body_in: true,
            flagellum_in: false,
            exited: true,
            location: 3,
            coupling_iterations: 4,
        }
    }

    #[test]
    fn every_field_of_a_row_has_one_column_and_reads_back() {
        let row = sample();
        let text = format!("{}\n{}\n", header(), format_row(&row));
        let back = parse(&text, "t.csv").unwrap();
        assert_eq!(back.len(), 1);
        // Written with 11 significant digits: the values come back to that precision, and
        // writing them again gives the same line.
        assert_eq!(format_row(&back[0]), format_row(&row));
        let r = &back[0];
        assert!((r.x.y - row.x.y).abs() <= 1e-10 * row.x.y.abs());
        assert_eq!(
            (r.links_destroyed, r.location, r.body_in, r.flagellum_in),
            (97, 3, true, false)
        );
        // Every column changes the line when its value changes: no field is left out and no
        // two columns read the same field.
        let line = format_row(&row);
        for c in COLUMNS {
            let mut r = row.clone();
            let v = (c.get)(&r);
            (c.set)(
                &mut r,
                if c.kind == Kind::Flag {
                    1.0 - v
                } else {
                    v + 1.0
                },
            );
            let other = format_row(&r);
            let differing: Vec<usize> = line
                .split(',')
                .zip(other.split(','))
                .enumerate()
                .filter(|(_, (a, b))| a != b)
                .map(|(i, _)| i)
                .collect();
            assert_eq!(differing.len(), 1, "column {}", c.name);
            assert_eq!(COLUMNS[differing[0]].name, c.name);
        }
    }

    #[test]
    fn a_missing_column_or_a_bad_value_is_named() {
        let text = "t_s,x_um\n0,1\n";
        let e = parse(text, "ts.csv").unwrap_err().to_string();
        assert!(e.contains("ts.csv") && e.contains("y_um"), "{e}");
        let bad = format_row(&sample()).replacen("1.2500000000e-1", "abc", 1);
        let e = parse(&format!("{}\n{bad}\n", header()), "ts.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 2") && e.contains("t_s") && e.contains("abc"),
            "{e}"
        );
    }
}

//! `DIR/manifest.csv`: one row per case (index, id, the swept values, status, message). The
//! status is read from each case's folder (its summary and lock) whenever the manifest is
//! written, so the manifest is a view of the folders, never the other way round.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::files::{csv_field, csv_split, write_atomic};
use crate::output::run_dir::{is_run_folder, RunLock};
use crate::output::summary::{Status, Summary};

use super::grid::{value_text, Sweep};

pub const MANIFEST: &str = "manifest.csv";

/// Where a case stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum CaseStatus {
    /// Nothing run yet.
    Pending,
    /// A process holds the case's lock.
    Running,
    /// Started, not finished, nobody runs it: resumed from its checkpoint (or restarted when it
    /// has none) by the next sweep.
    Killed,
    Completed,
    Failed,
}

impl CaseStatus {
    pub fn name(self) -> &'static str {
        match self {
            CaseStatus::Pending => "pending",
            CaseStatus::Running => "running",
            CaseStatus::Killed => "killed",
            CaseStatus::Completed => "completed",
            CaseStatus::Failed => "failed",
        }
    }

    pub const ALL: [CaseStatus; 5] = [
        CaseStatus::Pending,
        CaseStatus::Running,
        CaseStatus::Killed,
        CaseStatus::Completed,
        CaseStatus::Failed,
    ];
}

/// The folder of a case.
pub fn case_dir(out: &Path, id: &str) -> PathBuf {
    out.join("runs").join(id)
}

/// The status of the case in `dir`, with the failure's message, and its summary if any.
pub(crate) fn case_status(dir: &Path) -> (CaseStatus, Option<String>, Option<Summary>) {
    if RunLock::holder(dir).is_some() {
        let s = Summary::read(&dir.join("summary.json")).ok();
        return (CaseStatus::Running, None, s);
    }
    folder_status(dir)
}

/// The status the files of `dir` give, whoever holds its lock.
pub fn folder_status(dir: &Path) -> (CaseStatus, Option<String>, Option<Summary>) {
    if !is_run_folder(dir) {
        return (CaseStatus::Pending, None, None);
    }
    match Summary::read(&dir.join("summary.json")) {
        Ok(s) => match s.status {
            Status::Completed => (CaseStatus::Completed, None, Some(s)),
            Status::Failed => (CaseStatus::Failed, s.message.clone(), Some(s)),
            Status::Running => (CaseStatus::Killed, None, Some(s)),
        },
        Err(_) => (CaseStatus::Killed, None, None),
    }
}

/// One row of the manifest.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub index: usize,
    pub id: String,
    /// The swept values, as written.
    pub values: Vec<String>,
    pub status: CaseStatus,
    pub message: Option<String>,
}

/// The manifest of a sweep folder.
#[derive(Clone, Debug, PartialEq)]
pub struct Manifest {
    /// The swept keys, in grid order.
    pub keys: Vec<String>,
    pub rows: Vec<Row>,
}

impl Manifest {
    /// The manifest of `sweep` with every case's status as its folder under `out` says.
    pub fn of(sweep: &Sweep, out: &Path) -> Self {
        let rows = (0..sweep.len())
            .map(|index| {
                let id = sweep.id(index);
                let values = sweep.values(index).iter().map(value_text).collect();
                let (status, message, _) = case_status(&case_dir(out, &id));
                Row {
                    index,
                    id,
                    values,
                    status,
                    message,
                }
            })
            .collect();
        Manifest {
            keys: sweep.axes.iter().map(|a| a.key.clone()).collect(),
            rows,
        }
    }

    /// The same cases with their statuses read again from the folders.
    pub fn refreshed(mut self, out: &Path) -> Self {
        for r in &mut self.rows {
            let (status, message, _) = case_status(&case_dir(out, &r.id));
            r.status = status;
            r.message = message;
        }
        self
    }

    pub(crate) fn to_csv(&self) -> String {
        let mut head = vec!["index".to_string(), "id".into()];
        head.extend(self.keys.iter().cloned());
        head.extend(["status".into(), "message".into()]);
        let mut s = head
            .iter()
            .map(|h| csv_field(h))
            .collect::<Vec<_>>()
            .join(",")
            + "\n";
        for r in &self.rows {
            let mut f = vec![r.index.to_string(), r.id.clone()];
            f.extend(r.values.iter().cloned());
            f.push(r.status.name().into());
            f.push(
                r.message
                    .clone()
                    .unwrap_or_default()
                    .replace(['\n', '\r'], " "),
            );
            s += &(f.iter().map(|x| csv_field(x)).collect::<Vec<_>>().join(",") + "\n");
        }
        s
    }

    pub fn write(&self, out: &Path) -> Result<()> {
        write_atomic(&out.join(MANIFEST), self.to_csv().as_bytes())
    }

    /// The manifest of a sweep folder.
    pub fn read(out: &Path) -> Result<Self> {
        let path = out.join(MANIFEST);
        if !path.is_file() {
            return Err(Error::invalid(
                "sweep folder",
                format!(
                    "{} has no {MANIFEST}: not a sweep folder (make one with `swimnet sweep SWEEP.toml --out {}`)",
                    out.display(),
                    out.display()
                ),
            ));
        }
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let bad = |line: usize, m: String| Error::Config {
            file: path.display().to_string(),
            message: format!("line {line}: {m}"),
        };
        let mut lines = text.lines();
        let head = csv_split(lines.next().unwrap_or_default());
        let n = head.len();
        if n < 4
            || head[0] != "index"
            || head[1] != "id"
            || head[n - 2] != "status"
            || head[n - 1] != "message"
        {
            return Err(bad(
                1,
                "expected the header index,id,<swept keys>,status,message".into(),
            ));
        }
        let keys = head[2..n - 2].to_vec();
        let mut rows = Vec::new();
        for (k, line) in lines.enumerate() {
            let f = csv_split(line);
            if f.len() != n {
                return Err(bad(k + 2, format!("{} fields, expected {n}", f.len())));
            }
            let index = f[0]
                .parse()
                .map_err(|_| bad(k + 2, format!("index {:?}: expected an integer", f[0])))?;
            let status = CaseStatus::ALL
                .into_iter()
                .find(|s| s.name() == f[n - 2])
                .ok_or_else(|| bad(k + 2, format!("status {:?}: unknown", f[n - 2])))?;
            rows.push(Row {
                index,
                id: f[1].clone(),
                values: f[2..n - 2].to_vec(),
                status,
                message: (!f[n - 1].is_empty()).then(|| f[n - 1].clone()),
            });
        }
        Ok(Manifest { keys, rows })
    }

    /// Whether this manifest lists the same cases as `other` (keys, ids and values).
    pub(crate) fn same_cases(&self, other: &Manifest) -> std::result::Result<(), String> {
        if self.keys != other.keys {
            return Err(format!(
                "its swept keys are {} and the sweep file's {}",
                self.keys.join(", "),
                other.keys.join(", ")
            ));
        }
        if self.rows.len() != other.rows.len() {
            return Err(format!(
                "it lists {} cases and the sweep file gives {}",
                self.rows.len(),
                other.rows.len()
            ));
        }
        for (a, b) in self.rows.iter().zip(&other.rows) {
            if a.id != b.id || a.values != b.values {
                return Err(format!(
                    "case {} is {} there and {} in the sweep file",
                    a.index, a.id, b.id
                ));
            }
        }
        Ok(())
    }

    /// How many cases have each status.
    pub fn counts(&self) -> Vec<(CaseStatus, usize)> {
        CaseStatus::ALL
            .into_iter()
            .map(|s| (s, self.rows.iter().filter(|r| r.status == s).count()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_manifest_reads_back_and_bad_ones_are_named() {
        let m = Manifest {
            keys: vec!["network.stiffness".into(), "network.viscosity".into()],
            rows: vec![
                Row {
                    index: 0,
                    id: "0_stiffness-1_viscosity-inf".into(),
                    values: vec!["1".into(), "inf".into()],
                    status: CaseStatus::Completed,
                    message: None,
                },
                Row {
                    index: 1,
                    id: "1_stiffness-2_viscosity-inf".into(),
                    values: vec!["2".into(), "inf".into()],
                    status: CaseStatus::Failed,
                    message: Some("solve failed: a, \"b\"".into()),
                },
            ],
        };
        let d = tempfile::tempdir().unwrap();
        m.write(d.path()).unwrap();
        assert_eq!(Manifest::read(d.path()).unwrap(), m);
        let mut other = m.clone();
        other.rows[1].values[0] = "3".into();
        assert!(m.same_cases(&other).unwrap_err().contains("case 1"));
        assert!(m.same_cases(&m).is_ok());
        std::fs::write(d.path().join(MANIFEST), "index,id,status\n").unwrap();
        let e = Manifest::read(d.path()).unwrap_err().to_string();
        assert!(e.contains("manifest.csv") && e.contains("header"), "{e}");
        std::fs::write(
            d.path().join(MANIFEST),
            "index,id,k,status,message\n0,a,1,done,\n",
        )
        .unwrap();
        let e = Manifest::read(d.path()).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("done"), "{e}");
    }
}

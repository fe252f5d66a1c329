//! `--slurm`: an sbatch script whose job array runs one case per task. Each task calls
//! `swimnet sweep SWEEP --out DIR --case $SLURM_ARRAY_TASK_ID --threads $SLURM_CPUS_PER_TASK`,
//! the same command a user may type by hand for one case; the case's claim (runner.rs) keeps
//! two tasks off one case.

use std::path::Path;
use toml::Value;

use crate::error::{Error, Result};

/// The knobs of the script (the sweep file's `[slurm]` table, overridable on the command line).
#[derive(Clone, Debug, PartialEq)]
pub struct SlurmOptions {
    /// `--partition` (none: the cluster's default).
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--time` per task, as SLURM writes it (`HH:MM:SS`, `D-HH:MM:SS`).
    pub time: String,
    /// `--cpus-per-task` (the rayon threads of the case).
    pub cpus: usize,
    /// `--mem` per task (e.g. `4G`; none: the cluster's default).
    pub mem: Option<String>,
    /// GPUs per task (`--gres=gpu:N`; 0: none). The case's config chooses the backend
    /// (`run.backend = "auto"` takes a hardware GPU when there is one).
    pub gpus: usize,
    /// At most this many tasks at once (`--array=0-N%M`; 0: no limit).
    pub max_parallel: usize,
}

impl Default for SlurmOptions {
    fn default() -> Self {
        SlurmOptions {
            partition: None,
            account: None,
            time: "04:00:00".into(),
            cpus: 2,
            mem: None,
            gpus: 0,
            max_parallel: 0,
        }
    }
}

fn bad(file: &Path, m: String) -> Error {
    Error::Config {
        file: file.display().to_string(),
        message: m,
    }
}

/// A SLURM time: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`, digits only.
pub(crate) fn valid_time(t: &str) -> bool {
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    let digits = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    days.is_none_or(digits)
        && !rest.is_empty()
        && rest.split(':').count() <= 3
        && rest.split(':').all(digits)
}

impl SlurmOptions {
    pub(crate) fn from_value(v: &Value, file: &Path) -> Result<Self> {
        let t = v
            .as_table()
            .ok_or_else(|| bad(file, "slurm: expected a table".into()))?;
        let mut o = SlurmOptions::default();
        for (k, v) in t {
            let key = format!("slurm.{k}");
            let string = || {
                v.as_str()
                    .map(str::to_string)
                    .ok_or_else(|| bad(file, format!("{key}: expected a string")))
            };
            let count = |min: i64| match v.as_integer() {
                Some(n) if n >= min => Ok(n as usize),
                _ => Err(bad(file, format!("{key}: expected an integer ≥ {min}"))),
            };
            match k.as_str() {
                "partition" => o.partition = Some(string()?),
                "account" => o.account = Some(string()?),
                "time" => o.time = string()?,
                "mem" => o.mem = Some(string()?),
                "cpus" => o.cpus = count(1)?,
                "gpus" => o.gpus = count(0)?,
                "max_parallel" => o.max_parallel = count(0)?,
                _ => {
                    return Err(bad(
                        file,
                        format!("{key}: unknown key (expected partition, account, time, cpus, mem, gpus, max_parallel)"),
                    ))
                }
            }
        }
        o.check(&file.display().to_string())?;
        Ok(o)
    }

    /// Refuse values sbatch would refuse (named with where they came from).
    pub fn check(&self, origin: &str) -> Result<()> {
        if !valid_time(&self.time) {
            return Err(Error::invalid(
                "slurm time",
                format!(
                    "{origin}: {:?}: expected SLURM's form, e.g. 04:00:00 or 1-12:00:00",
                    self.time
                ),
            ));
        }
        if self.cpus == 0 {
            return Err(Error::invalid(
                "slurm cpus",
                format!("{origin}: expected at least 1"),
            ));
        }
        for (name, v) in [
            ("partition", &self.partition),
            ("account", &self.account),
            ("mem", &self.mem),
        ] {
            if let Some(s) = v {
                if s.is_empty()
                    || s.chars()
                        .any(|c| c.is_whitespace() || c == '\'' || c == '"')
                {
                    return Err(Error::invalid(
                        format!("slurm {name}"),
                        format!("{origin}: {s:?}: expected a single word"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// A path quoted for bash.
pub(crate) fn shell_quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// The sbatch script of a sweep of `cases` cases. Paths should be absolute (tasks start in
/// the submission folder, but may not share the user's relative paths).
pub fn script(
    o: &SlurmOptions,
    name: &str,
    cases: usize,
    exe: &Path,
    sweep: &Path,
    out: &Path,
) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s += &format!(
        "# swimnet sweep as a SLURM job array: one task per case of {}.\n",
        sweep.display()
    );
    s += "# Submit with `sbatch` on this file; a task runs (or resumes, or skips if done) one case.\n";
    s += &format!("#SBATCH --job-name=swimnet-{name}\n");
    let limit = if o.max_parallel > 0 {
        format!("%{}", o.max_parallel)
    } else {
        String::new()
    };
    s += &format!("#SBATCH --array=0-{}{limit}\n", cases.saturating_sub(1));
    s += &format!("#SBATCH --cpus-per-task={}\n", o.cpus);
    s += "#SBATCH --ntasks=1\n";
    s += &format!("#SBATCH --time={}\n", o.time);
    if let Some(p) = &o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(a) = &o.account {
        s += &format!("#SBATCH --account={a}\n");
    }
    if let Some(m) = &o.mem {
        s += &format!("#SBATCH --mem={m}\n");
    }
    if o.gpus > 0 {
        s += &format!("#SBATCH --gres=gpu:{}\n", o.gpus);
    }
    s += &format!("#SBATCH --output={}/slurm/%A_%a.out\n", out.display());
    s += "set -euo pipefail\n";
    s += &format!(
        "exec {} sweep {} --out {} --case \"${{SLURM_ARRAY_TASK_ID:?not a SLURM array task}}\" --threads \"${{SLURM_CPUS_PER_TASK:-{}}}\"\n",
        shell_quote(exe),
        shell_quote(sweep),
        shell_quote(out),
        o.cpus
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_are_checked_like_sbatch_reads_them() {
        for t in ["30", "04:00:00", "1-12", "1-12:00", "2-00:00:00", "90:00"] {
            assert!(valid_time(t), "{t}");
        }
        for t in ["", "4h", "1-", "1:2:3:4", "-3", "a:00"] {
            assert!(!valid_time(t), "{t}");
        }
    }

    #[test]
    fn the_script_holds_the_knobs() {
        let o = SlurmOptions {
            partition: Some("gpu".into()),
            gpus: 1,
            max_parallel: 8,
            ..Default::default()
        };
        let s = script(
            &o,
            "grid",
            64,
            Path::new("/opt/swimnet"),
            Path::new("/a/s.toml"),
            Path::new("/a/o u t"),
        );
        assert!(s.contains("#SBATCH --array=0-63%8\n"), "{s}");
        assert!(s.contains("#SBATCH --partition=gpu\n"));
        assert!(s.contains("#SBATCH --gres=gpu:1\n"));
        assert!(s.contains("--out '/a/o u t' --case"));
        assert!(!s.contains("--account"));
    }
}

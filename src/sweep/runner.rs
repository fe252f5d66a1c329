//! Running the cases of a sweep: which cases (all, a shard, one), claiming each case's folder
//! (its run lock, taken before its state is read, so that two processes never run one case),
//! skip-if-done, resume-if-killed, retry-if-asked, and `--jobs` cases at a time in one
//! process, each in its own rayon pool.

use std::collections::VecDeque;
use std::io::Write as _;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use crate::error::{Error, Result};
use crate::output::run_dir::{resolved_config, RunLock};
use crate::run::{resume_locked, start_locked, RunOptions};

use super::grid::{Case, Sweep};
use super::manifest::{case_dir, folder_status, CaseStatus, Manifest};

/// Which cases a process runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Selection {
    All,
    /// Cases with index ≡ `index` (mod `count`), 0 ≤ index < count: the shards partition the
    /// grid, each a spread of it.
    Shard {
        index: usize,
        count: usize,
    },
    /// One case, by index.
    Case(usize),
}

impl Selection {
    /// `I/N` with 0 ≤ I < N.
    pub fn parse_shard(s: &str) -> Result<Self> {
        let bad = || {
            Error::invalid(
                "--shard",
                format!(
                    "{s:?}: expected I/N with 0 ≤ I < N, e.g. 0/4 (cases with index ≡ I mod N)"
                ),
            )
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Selection::Shard { index, count })
    }

    /// The indices of a grid of `n` cases this selection takes.
    pub fn indices(&self, n: usize) -> Result<Vec<usize>> {
        match *self {
            Selection::All => Ok((0..n).collect()),
            Selection::Shard { index, count } => Ok((index..n).step_by(count).collect()),
            Selection::Case(k) if k < n => Ok(vec![k]),
            Selection::Case(k) => Err(Error::invalid(
                "--case",
                format!(
                    "{k}: the sweep has {n} cases, numbered 0 to {}",
                    n.saturating_sub(1)
                ),
            )),
        }
    }
}

/// How to run a sweep.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    pub selection: Selection,
    /// Cases at a time.
    pub jobs: usize,
    /// Rayon threads per case (None: the cores this process may use, divided by `jobs`).
    pub threads: Option<usize>,
    /// Run failed cases again (from the start).
    pub retry_failed: bool,
    /// No line per case on stderr.
    pub quiet: bool,
    /// Passed to each run (tests of a killed sweep).
    pub abort_after_steps: Option<u64>,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            selection: Selection::All,
            jobs: 1,
            threads: None,
            retry_failed: false,
            quiet: false,
            abort_after_steps: None,
        }
    }
}

/// What happened to one case in this process.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Ran to its end now (started or resumed).
    Completed,
    /// Its summary already said completed.
    AlreadyDone,
    /// Failed now, with the message.
    Failed(String),
    /// Failed earlier; not retried without `--retry-failed`.
    FailedBefore(String),
    /// Another process holds it.
    Busy(String),
}

/// One case's outcome.
#[derive(Clone, Debug)]
pub struct CaseReport {
    pub index: usize,
    pub id: String,
    pub outcome: Outcome,
    pub wall_s: f64,
}

/// The sweep folder for `sweep`: made with its manifest, or checked to hold the same grid.
pub fn prepare(sweep: &Sweep, out: &Path) -> Result<Manifest> {
    let expected = Manifest::of(sweep, out);
    if out.join(super::manifest::MANIFEST).exists() {
        let old = Manifest::read(out)?;
        old.same_cases(&expected).map_err(|why| {
            Error::invalid(
                "--out",
                format!(
                    "{} holds a sweep of another grid than {} ({why}): use a new folder",
                    out.display(),
                    sweep.path.display()
                ),
            )
        })?;
    }
    std::fs::create_dir_all(out.join("runs")).map_err(|e| Error::io(out, e))?;
    expected.write(out)?;
    Ok(expected)
}

/// The cores this process may use.
pub fn available_cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Run the selected cases of `sweep` into `out`; the manifest is refreshed at the end.
pub fn run(sweep: &Sweep, out: &Path, opts: &SweepOptions) -> Result<Vec<CaseReport>> {
    let cases = sweep.cases()?;
    let indices = opts.selection.indices(cases.len())?;
    prepare(sweep, out)?;
    let jobs = opts.jobs.max(1).min(indices.len().max(1));
    let threads = opts
        .threads
        .unwrap_or_else(|| (available_cores() / jobs).max(1));
    let queue: Mutex<VecDeque<&Case>> = Mutex::new(indices.iter().map(|&i| &cases[i]).collect());
    let reports = Mutex::new(Vec::new());
    let log = Mutex::new(
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(out.join("sweep.log"))
            .map_err(|e| Error::io(out.join("sweep.log"), e))?,
    );
    let say = |line: String| {
        if !opts.quiet {
            eprintln!("swimnet sweep: {line}");
        }
        // One write per line: shards of an array append to the same log, and with O_APPEND
        // only a single write lands whole (`writeln!` writes the text and the newline apart).
        if let Ok(mut f) = log.lock() {
            let _ = f.write_all(format!("{line}\n").as_bytes());
        }
    };
    say(format!(
        "{} of {} cases selected, {jobs} at a time, {threads} threads each, into {}",
        indices.len(),
        cases.len(),
        out.display()
    ));
    let pool_error = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                    Ok(p) => p,
                    Err(e) => {
                        *pool_error.lock().expect("not poisoned") = Some(e.to_string());
                        return;
                    }
                };
                loop {
                    let Some(case) = queue.lock().expect("not poisoned").pop_front() else {
                        break;
                    };
                    let started = Instant::now();
                    let outcome = pool.install(|| run_case(case, out, opts, &say));
                    let wall_s = started.elapsed().as_secs_f64();
                    let line = match &outcome {
                        Outcome::Completed => format!("{} completed ({wall_s:.1} s)", case.id),
                        Outcome::AlreadyDone => format!("{} already completed: skipped", case.id),
                        Outcome::Failed(m) => format!("{} FAILED after {wall_s:.1} s: {m}", case.id),
                        Outcome::FailedBefore(m) => format!(
                            "{} failed in an earlier sweep (pass --retry-failed to run it again): {m}",
                            case.id
                        ),
                        Outcome::Busy(m) => format!("{} skipped: {m}", case.id),
                    };
                    say(line);
                    reports.lock().expect("not poisoned").push(CaseReport {
                        index: case.index,
                        id: case.id.clone(),
                        outcome,
                        wall_s,
                    });
                }
            });
        }
    });
    if let Some(e) = pool_error.into_inner().expect("not poisoned") {
        return Err(Error::invalid(
            "--threads",
            format!("could not make a thread pool: {e}"),
        ));
    }
    Manifest::read(out)?.refreshed(out).write(out)?;
    let mut reports = reports.into_inner().expect("not poisoned");
    reports.sort_by_key(|r| r.index);
    Ok(reports)
}

/// One case: claim its folder, then skip, resume, retry or start it.
fn run_case(
    case: &Case,
    out: &Path,
    opts: &SweepOptions,
    say: &(dyn Fn(String) + Sync),
) -> Outcome {
    let dir = case_dir(out, &case.id);
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return Outcome::Failed(Error::io(&dir, e).to_string());
    }
    let lock = match RunLock::take(&dir) {
        Ok(l) => l,
        Err(e) => {
            return Outcome::Busy(match RunLock::holder(&dir) {
                Some(h) => format!("claimed by another swimnet process ({h})"),
                None => e.to_string(),
            })
        }
    };
    let run_opts = RunOptions {
        force: true,
        progress: false,
        abort_after_steps: opts.abort_after_steps,
    };
    // The folder's config must be this case's (a sweep file edited since would mix runs).
    let wanted = resolved_config(&case.config).to_toml();
    let have = std::fs::read_to_string(dir.join("config.toml")).ok();
    // This process holds the lock now: the folder's own state says where the case stands.
    let (status, message, _) = folder_status(&dir);
    // A folder written by an older swimnet lacks keys added since; read through today's
    // config (their defaults filled in), it is the same case.
    let same = |have: &str| {
        have == wanted
            || toml::from_str::<crate::config::Config>(have).is_ok_and(|c| c.to_toml() == wanted)
    };
    if let Some(have) = &have {
        if !same(have) && status != CaseStatus::Pending {
            return Outcome::Failed(format!(
                "{} holds a run of another config than this case's (the sweep file or its base changed?): remove that folder to run the case again",
                dir.display()
            ));
        }
    }
    let result = match status {
        CaseStatus::Completed => return Outcome::AlreadyDone,
        CaseStatus::Failed if !opts.retry_failed => {
            return Outcome::FailedBefore(message.unwrap_or_default())
        }
        CaseStatus::Killed if dir.join("checkpoint.bin").exists() => {
            say(format!("{} resumes from its checkpoint", case.id));
            resume_locked(&dir, &run_opts, Some(lock))
        }
        _ => {
            say(format!("{} starts", case.id));
            start_locked(case.config.clone(), &dir, &run_opts, Some(lock))
        }
    };
    match result {
        Ok(_) => Outcome::Completed,
        Err(e) => Outcome::Failed(e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_cases_exactly() {
        for n in [0, 1, 5, 64] {
            for count in 1..=7 {
                let mut seen = vec![0; n];
                for index in 0..count {
                    for i in (Selection::Shard { index, count }).indices(n).unwrap() {
                        seen[i] += 1;
                    }
                }
                assert!(
                    seen.iter().all(|&s| s == 1),
                    "n = {n}, {count} shards: {seen:?}"
                );
            }
        }
        assert_eq!(
            Selection::parse_shard("1/4").unwrap(),
            Selection::Shard { index: 1, count: 4 }
        );
        for bad in ["4/4", "1", "a/2", "0/0"] {
            assert!(Selection::parse_shard(bad).is_err(), "{bad}");
        }
        assert!(Selection::Case(3).indices(3).is_err());
    }
}

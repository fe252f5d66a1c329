//! `swimnet sweep`: a grid of cases run side by side, as shards, one case, a SLURM job array,
//! or its status.

use std::path::{Path, PathBuf};

use swimnet::sweep::runner::{available_cores, prepare, Outcome};
use swimnet::sweep::slurm::{script, SlurmOptions};
use swimnet::sweep::{CaseStatus, Manifest, Selection, Sweep, SweepOptions};
use swimnet::Error;

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    pub action: Option<Action>,
    /// The sweep file (TOML: base, [set], [grid], [slurm]; see README).
    #[arg(required = true)]
    pub sweep: Option<PathBuf>,
    /// The sweep folder (manifest.csv, runs/<id>/, summary.csv).
    #[arg(long, value_name = "DIR", required = true)]
    pub out: Option<PathBuf>,
    /// Cases at a time on this machine.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Threads per case (default: the cores this process may use, divided by --jobs).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Only the cases with index ≡ I mod N (0 ≤ I < N).
    #[arg(long, value_name = "I/N", conflicts_with = "case")]
    pub shard: Option<String>,
    /// Only case K (0-based, as in manifest.csv; SLURM's array index).
    #[arg(long, value_name = "K")]
    pub case: Option<usize>,
    /// Run failed cases again, from their start.
    #[arg(long)]
    pub retry_failed: bool,
    /// Write DIR/swimnet.sbatch (a SLURM job array, one task per case) instead of running.
    #[arg(long)]
    pub slurm: bool,
    /// SLURM partition (overrides [slurm] partition).
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// SLURM account.
    #[arg(long, requires = "slurm")]
    pub account: Option<String>,
    /// SLURM time limit per case, e.g. 04:00:00.
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// SLURM cores per case.
    #[arg(long, requires = "slurm")]
    pub cpus: Option<usize>,
    /// SLURM memory per case, e.g. 4G.
    #[arg(long, requires = "slurm")]
    pub mem: Option<String>,
    /// GPUs per case (--gres=gpu:N).
    #[arg(long, requires = "slurm")]
    pub gpus: Option<usize>,
    /// At most this many array tasks at once.
    #[arg(long, requires = "slurm")]
    pub max_parallel: Option<usize>,
    /// No line per case.
    #[arg(short, long)]
    pub quiet: bool,
    /// Abort after this many steps of a case, as a kill would (tests).
    #[arg(long, hide = true)]
    pub abort_after_steps: Option<u64>,
}

#[derive(clap::Subcommand, Debug)]
pub enum Action {
    /// How many cases are pending, running, killed, completed, failed; the failed ones' messages.
    Status {
        /// The sweep folder.
        dir: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(a: Args) -> swimnet::Result<()> {
    if let Some(Action::Status { dir, json }) = &a.action {
        return status(dir, *json);
    }
    let (Some(file), Some(out)) = (a.sweep.as_deref(), a.out.as_deref()) else {
        return Err(Error::invalid(
            "arguments",
            "expected SWEEP.toml --out DIR, or `status DIR`",
        ));
    };
    let sweep = Sweep::from_file(file)?;
    if a.jobs == 0 {
        return Err(Error::invalid("--jobs", "0: expected at least 1"));
    }
    if a.threads == Some(0) {
        return Err(Error::invalid("--threads", "0: expected at least 1"));
    }
    if a.slurm {
        return write_slurm(&a, &sweep, out);
    }
    let selection = match (&a.shard, a.case) {
        (Some(s), _) => Selection::parse_shard(s)?,
        (None, Some(k)) => Selection::Case(k),
        (None, None) => Selection::All,
    };
    if a.jobs > available_cores() && a.threads.is_none() {
        eprintln!(
            "swimnet sweep: --jobs {} is more than the {} cores here: one thread each",
            a.jobs,
            available_cores()
        );
    }
    let opts = SweepOptions {
        selection,
        jobs: a.jobs,
        threads: a.threads,
        retry_failed: a.retry_failed,
        quiet: a.quiet,
        abort_after_steps: a.abort_after_steps,
    };
    let reports = swimnet::sweep::run(&sweep, out, &opts)?;
    let failed: Vec<String> = reports
        .iter()
        .filter_map(|r| match &r.outcome {
            Outcome::Failed(m) | Outcome::FailedBefore(m) => Some(format!("{}: {m}", r.id)),
            _ => None,
        })
        .collect();
    let manifest = Manifest::read(out)?;
    outln!("{}", counts_line(&manifest));
    if !failed.is_empty() {
        return Err(Error::invalid(
            "sweep",
            format!(
                "{} of the {} selected cases failed (`swimnet sweep status {}`; run them again with --retry-failed):\n  {}",
                failed.len(),
                reports.len(),
                out.display(),
                failed.join("\n  ")
            ),
        ));
    }
    Ok(())
}

fn counts_line(m: &Manifest) -> String {
    let parts: Vec<String> = m
        .counts()
        .into_iter()
        .filter(|(_, n)| *n > 0)
        .map(|(s, n)| format!("{n} {}", s.name()))
        .collect();
    format!("{} cases: {}", m.rows.len(), parts.join(", "))
}

fn status(dir: &Path, json: bool) -> swimnet::Result<()> {
    let m = Manifest::read(dir)?.refreshed(dir);
    m.write(dir)?;
    if json {
        let counts: serde_json::Map<String, serde_json::Value> = m
            .counts()
            .into_iter()
            .map(|(s, n)| (s.name().to_string(), n.into()))
            .collect();
        let failed: Vec<serde_json::Value> = m
            .rows
            .iter()
            .filter(|r| r.status == CaseStatus::Failed)
            .map(|r| serde_json::json!({"index": r.index, "id": r.id, "message": r.message}))
            .collect();
        let v = serde_json::json!({"cases": m.rows.len(), "counts": counts, "failed": failed});
        outln!("{}", serde_json::to_string_pretty(&v).expect("serializes"));
        return Ok(());
    }
    outln!("{}", counts_line(&m));
    for r in &m.rows {
        match r.status {
            CaseStatus::Failed => outln!(
                "  failed  {:>4} {}: {}",
                r.index,
                r.id,
                r.message.as_deref().unwrap_or("")
            ),
            CaseStatus::Running | CaseStatus::Killed => {
                // How far it got, from its last checkpoint's summary.
                let dir = swimnet::sweep::manifest::case_dir(dir, &r.id);
                let at = swimnet::sweep::manifest::folder_status(&dir)
                    .2
                    .map(|s| {
                        format!(
                            " (t = {:.3} of {} s at its last checkpoint)",
                            s.t_s, s.t_end_s
                        )
                    })
                    .unwrap_or_default();
                outln!("  {:<7} {:>4} {}{at}", r.status.name(), r.index, r.id)
            }
            _ => {}
        }
    }
    Ok(())
}

fn write_slurm(a: &Args, sweep: &Sweep, out: &Path) -> swimnet::Result<()> {
    sweep.cases()?;
    let mut o: SlurmOptions = sweep.slurm.clone();
    if let Some(p) = &a.partition {
        o.partition = Some(p.clone());
    }
    if let Some(p) = &a.account {
        o.account = Some(p.clone());
    }
    if let Some(t) = &a.time {
        o.time = t.clone();
    }
    if let Some(c) = a.cpus {
        o.cpus = c;
    }
    if let Some(m) = &a.mem {
        o.mem = Some(m.clone());
    }
    if let Some(g) = a.gpus {
        o.gpus = g;
    }
    if let Some(m) = a.max_parallel {
        o.max_parallel = m;
    }
    o.check("the command line or [slurm]")?;
    prepare(sweep, out)?;
    let abs = |p: &Path| std::fs::canonicalize(p).map_err(|e| Error::io(p, e));
    let out_abs = abs(out)?;
    std::fs::create_dir_all(out_abs.join("slurm")).map_err(|e| Error::io(&out_abs, e))?;
    let exe = std::env::current_exe().map_err(|e| Error::io("swimnet executable", e))?;
    let name = sweep
        .path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sweep".into());
    let text = script(&o, &name, sweep.len(), &exe, &abs(&sweep.path)?, &out_abs);
    let path = out_abs.join("swimnet.sbatch");
    swimnet::files::write_atomic(&path, text.as_bytes())?;
    outln!(
        "wrote {} ({} array tasks, one case each); submit with: sbatch {}",
        path.display(),
        sweep.len(),
        path.display()
    );
    if sweep.len() > 1001 {
        eprintln!(
            "swimnet sweep: {} array tasks is more than SLURM's default MaxArraySize (1001): ask your administrators, or submit shards of the array (sbatch --array=0-999 …, 1000-1999 …)",
            sweep.len()
        );
    }
    Ok(())
}

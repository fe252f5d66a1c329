//! `swimnet run` and `swimnet resume`: a coupled simulation into its run folder, and the
//! continuation of a killed one from its checkpoint.

use std::path::PathBuf;

use swimnet::config::LoadedConfig;
use swimnet::run::{resume, start, RunOptions};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The TOML config of the run.
    pub config: PathBuf,
    /// The run directory (default: ./<config name>-run).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// cpu, gpu or auto (overrides run.backend).
    #[arg(long)]
    pub backend: Option<swimnet::backend::BackendChoice>,
    /// Replace a run already in the directory.
    #[arg(long)]
    pub force: bool,
    /// No progress output.
    #[arg(short, long)]
    pub quiet: bool,
    /// Abort after this many steps, as a kill would (for testing `resume`).
    #[arg(long, hide = true)]
    pub abort_after_steps: Option<u64>,
}

#[derive(clap::Args, Debug)]
pub struct ResumeArgs {
    /// The run directory to continue.
    pub dir: PathBuf,
    #[arg(short, long)]
    pub quiet: bool,
    #[arg(long, hide = true)]
    pub abort_after_steps: Option<u64>,
}

fn options(quiet: bool, force: bool, abort: Option<u64>) -> RunOptions {
    RunOptions {
        force,
        progress: !quiet,
        abort_after_steps: abort,
    }
}

pub fn run(a: Args) -> swimnet::Result<()> {
    let mut cfg = LoadedConfig::from_file(&a.config)?;
    if let Some(b) = a.backend {
        cfg.config.run.backend = b;
        cfg.config
            .validate(&format!("{} (with --backend)", cfg.source))?;
    }
    let out = a.out.unwrap_or_else(|| {
        let stem = a
            .config
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "swimnet".into());
        PathBuf::from(format!("{stem}-run"))
    });
    let dir = start(cfg, &out, &options(a.quiet, a.force, a.abort_after_steps))?;
    report(&dir);
    Ok(())
}

pub fn resume_cmd(a: ResumeArgs) -> swimnet::Result<()> {
    let dir = resume(&a.dir, &options(a.quiet, false, a.abort_after_steps))?;
    report(&dir);
    Ok(())
}

/// The built-in demo into ./swimnet-demo (replacing an earlier demo there).
pub fn demo() -> swimnet::Result<()> {
    let dir = PathBuf::from("swimnet-demo");
    eprintln!(
        "swimnet: no subcommand given; running the built-in demo (coarse swimmer, 3 × 6 × 6 lattice) into {}/ (see `swimnet --help`)",
        dir.display()
    );
    let opts = RunOptions {
        force: true,
        progress: true,
        abort_after_steps: None,
    };
    start(LoadedConfig::demo(), &dir, &opts)?;
    report(&dir);
    Ok(())
}

fn report(dir: &std::path::Path) {
    outln!("results in {}/: timeseries.csv, summary.json, swimmer.pvd and network.pvd (ParaView), run.log", dir.display());
    if let Ok(s) = swimnet::output::RunDir::open(dir).and_then(|r| r.summary()) {
        let v = serde_json::to_value(&s).unwrap_or_default();
        outln!(
            "  status {}, t = {} s, mean speed {} × Newtonian, min {} / max {}, links destroyed {}, broke free at {}",
            v["status"], v["t_s"], v["mean_speed_norm"], v["min_speed_norm"], v["max_speed_norm"], v["links_destroyed"], v["break_free_time_s"]
        );
    }
}

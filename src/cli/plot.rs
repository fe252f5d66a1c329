//! `swimnet plot`: the figures of a run, of a sweep folder or collected table, or of several
//! runs side by side.

use std::path::PathBuf;

use swimnet::plot::run::RunPlotOptions;
use swimnet::Error;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A run folder, a sweep folder, a sweep's collected summary.csv, or several run folders
    /// (compared in one figure).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Where the figures go (default: DIR/plots for one folder, ./plots for several).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Times of the side and front views, s (the nearest snapshots), e.g. 0.5,1,1.5.
    #[arg(long, value_delimiter = ',', value_name = "T,T,…")]
    pub times: Option<Vec<f64>>,
}

pub fn run(a: Args) -> swimnet::Result<()> {
    if let Some(ts) = &a.times {
        if let Some(t) = ts.iter().find(|t| !t.is_finite() || **t < 0.0) {
            return Err(Error::invalid(
                "--times",
                format!("{t}: expected times ≥ 0 in s"),
            ));
        }
    }
    let out = a.out.clone().unwrap_or_else(|| match a.dirs.as_slice() {
        [one] if one.is_file() => one.with_file_name("plots"),
        [one] => one.join("plots"),
        _ => PathBuf::from("plots"),
    });
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    let written = match a.dirs.as_slice() {
        [one] if one.join(swimnet::sweep::manifest::MANIFEST).is_file() => {
            if a.times.is_some() {
                return Err(Error::invalid("--times", "the views are figures of a run; a sweep folder has none (plot one of its runs/<id>)"));
            }
            swimnet::plot::sweep::plot_sweep(one, &out)?
        }
        [one] if one.is_file() => {
            if a.times.is_some() {
                return Err(Error::invalid(
                    "--times",
                    "the views are figures of a run; a collected table has none",
                ));
            }
            swimnet::plot::sweep::plot_table(one, &out)?
        }
        [one] => swimnet::plot::run::plot_run(
            one,
            &out,
            &RunPlotOptions {
                times: a.times.clone(),
            },
        )?,
        many => {
            if a.times.is_some() {
                return Err(Error::invalid(
                    "--times",
                    "the views are figures of one run; with several runs only x(t) is drawn",
                ));
            }
            swimnet::plot::compare::plot_compare(many, &out)?
        }
    };
    for f in &written.files {
        outln!("{}", f.display());
    }
    Ok(())
}

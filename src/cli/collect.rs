//! `swimnet collect DIR`: a sweep folder's summaries gathered into `DIR/summary.csv`.

use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The sweep folder.
    pub dir: PathBuf,
}

pub fn run(a: Args) -> swimnet::Result<()> {
    let n = swimnet::sweep::collect::collect(&a.dir)?;
    outln!(
        "wrote {} ({n} cases)",
        a.dir.join(swimnet::sweep::collect::SUMMARY_CSV).display()
    );
    Ok(())
}

//! The command line: one file per subcommand; errors are returned to main, which prints them.

/// `println!` for results on stdout, except that a closed pipe (`swimnet sweep status D | head`)
/// ends the process quietly, as it does other Unix tools, instead of panicking.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout().lock(), $($arg)*).is_err() {
            std::process::exit(0);
        }
    }};
}

pub mod animate;
pub mod bench;
pub mod collect;
pub mod flow;
pub mod info;
pub mod mesh;
pub mod network;
pub mod newtonian;
pub mod plot;
pub mod resistance;
pub mod run;
pub mod sweep;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "swimnet",
    version,
    about = "Helical microswimmer in a viscoelastic network (regularized-Stokeslet BEM)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// The 6×6 resistance matrix of a rigid body: (F, T) = R (U, Ω), about the mesh origin.
    Resistance(resistance::Args),
    /// The swimmer alone in a Newtonian fluid: speed, rotation rates, efficiency.
    Newtonian(newtonian::Args),
    /// Write the swimmer mesh.
    Mesh(mesh::Args),
    /// Describe (and optionally write) the network of a config.
    Network(network::Args),
    /// Run a coupled simulation into a run directory.
    Run(run::Args),
    /// Continue a killed or stopped run from its checkpoint.
    Resume(run::ResumeArgs),
    /// List the GPU adapters wgpu sees and which one a run would take.
    Info(info::Args),
    /// Run a grid of cases (a sweep file) here or as a SLURM job array; `sweep status DIR`.
    Sweep(Box<sweep::Args>),
    /// Gather the summaries of a sweep's cases into DIR/summary.csv.
    Collect(collect::Args),
    /// Figures (PNG and SVG) of a run, of several runs, or of a sweep.
    Plot(plot::Args),
    /// An animated GIF (and MP4 where ffmpeg is found) of a run's snapshots.
    Animate(animate::Args),
    /// The fluid's velocity on a plane or in a box at a snapshot of a saved run (VTK image
    /// data and a PNG).
    Flow(flow::Args),
    /// Time the right-hand side (fast and brute-force paths) and project a whole run.
    Bench(bench::Args),
}

pub fn run(cli: Cli) -> swimnet::Result<()> {
    match cli.command {
        Some(Command::Resistance(a)) => resistance::run(a),
        Some(Command::Newtonian(a)) => newtonian::run(a),
        Some(Command::Mesh(a)) => mesh::run(a),
        Some(Command::Network(a)) => network::run(a),
        Some(Command::Run(a)) => run::run(a),
        Some(Command::Resume(a)) => run::resume_cmd(a),
        Some(Command::Bench(a)) => bench::run(a),
        Some(Command::Sweep(a)) => sweep::run(*a),
        Some(Command::Collect(a)) => collect::run(a),
        Some(Command::Plot(a)) => plot::run(a),
        Some(Command::Info(a)) => info::run(a),
        Some(Command::Flow(a)) => flow::run(a),
        Some(Command::Animate(a)) => animate::run(a),
        None => run::demo(),
    }
}

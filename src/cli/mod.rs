//! The command line: one file per subcommand; errors are returned to main, which prints them.

pub mod mesh;
pub mod network;
pub mod newtonian;
pub mod resistance;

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
}

pub fn run(cli: Cli) -> swimnet::Result<()> {
    match cli.command {
        Some(Command::Resistance(a)) => resistance::run(a),
        Some(Command::Newtonian(a)) => newtonian::run(a),
        Some(Command::Mesh(a)) => mesh::run(a),
        Some(Command::Network(a)) => network::run(a),
        None => {
            eprintln!(
                "swimnet: no subcommand given; solving the built-in default swimmer in a \
                 Newtonian fluid (see `swimnet --help`)"
            );
            newtonian::run(newtonian::Args {
                config: None,
                json: false,
            })
        }
    }
}

//! `swimnet mesh`: the swimmer's mesh of a config written as VTK for ParaView.

use std::path::PathBuf;

use swimnet::config::LoadedConfig;
use swimnet::mesh::vtk;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A TOML config (default: the built-in one).
    pub config: Option<PathBuf>,
    /// Write the swimmer's mesh (body and flagellum) to this VTK file.
    #[arg(long, value_name = "FILE")]
    pub vtk: PathBuf,
}

pub fn run(a: Args) -> swimnet::Result<()> {
    let cfg = LoadedConfig::load(a.config.as_deref())?;
    // The meshes alone: nothing here solves, so the run's dense blocks do not count.
    swimnet::setup::resources::check_meshes(
        &swimnet::setup::resources::Sizes::from_config(&cfg.config),
        &cfg.source,
    )?;
    let (body, flag) = swimnet::setup::swimmer::meshes(&cfg)?;
    let mut mesh = body.clone();
    mesh.append(&flag);
    vtk::swimmer_grid(&mesh, body.elements.len()).write(&a.vtk)?;
    outln!(
        "wrote {} ({} nodes, {} elements: body {} / {}, flagellum {} / {})",
        a.vtk.display(),
        mesh.nodes.len(),
        mesh.elements.len(),
        body.nodes.len(),
        body.elements.len(),
        flag.nodes.len(),
        flag.elements.len()
    );
    Ok(())
}

//! Building the network of a config: the lattice it describes, or the network of its CSV
//! files.

use crate::config::LoadedConfig;
use crate::error::Result;
use crate::network::{file, lattice, Network};

/// The network of a config (None when `network.enabled = false`).
pub fn network(cfg: &LoadedConfig) -> Result<Option<Network>> {
    let c = &cfg.config;
    let n = &c.network;
    if !n.enabled {
        return Ok(None);
    }
    if let (Some(nf), Some(lf)) = (&n.nodes_file, &n.links_file) {
        return file::read(&cfg.resolve(nf), &cfg.resolve(lf)).map(Some);
    }
    let r = c.swimmer.body_radius;
    Ok(Some(lattice::lattice(&lattice::LatticeSpec {
        nodes: n.nodes,
        spacing: n.spacing_or_default(r),
        x0: r + n.gap,
        stiffness: n.stiffness,
        viscosity: n.viscosity,
        perturbation: n.perturbation,
        seed: n.seed,
        regions: n.regions.clone(),
    })))
}

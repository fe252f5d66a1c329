//! `swimnet network`: a config's network (counts and extent), as text or JSON, VTK or CSV.

use std::path::PathBuf;

use swimnet::config::LoadedConfig;
use swimnet::Error;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A TOML config (default: the built-in one, the paper's lattice).
    pub config: Option<PathBuf>,
    /// Print JSON with keys nodes, links, anchors, spacing_um, bbox_um.
    #[arg(long)]
    pub json: bool,
    /// Write the network (nodes, links, strain and intact flags) to this VTK file.
    #[arg(long, value_name = "FILE")]
    pub vtk: Option<PathBuf>,
    /// Write the network as CSV files DIR/nodes.csv and DIR/links.csv.
    #[arg(long, value_name = "DIR")]
    pub csv: Option<PathBuf>,
}

pub fn run(a: Args) -> swimnet::Result<()> {
    let cfg = LoadedConfig::load(a.config.as_deref())?;
    swimnet::setup::resources::check_network(
        &swimnet::setup::resources::Sizes::from_config(&cfg.config),
        &cfg.source,
    )?;
    let net = swimnet::setup::network(&cfg)?.ok_or_else(|| Error::Config {
        file: cfg.source.clone(),
        message: "network.enabled = false: there is no network to describe".into(),
    })?;
    let n = &cfg.config.network;
    // Lattice spacing; for a network from files, the shortest initial rest length.
    let spacing = if n.nodes_file.is_some() {
        net.links
            .rest_length0
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    } else {
        n.spacing_or_default(cfg.config.swimmer.body_radius)
    };
    let (lo, hi) = net.bbox();
    if let Some(p) = &a.vtk {
        swimnet::network::vtk::write(&net, p)?;
    }
    if let Some(d) = &a.csv {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
        swimnet::network::file::write(&net, &d.join("nodes.csv"), &d.join("links.csv"))?;
    }
    if a.json {
        let v = serde_json::json!({
            "nodes": net.node_count(),
            "links": net.links.len(),
            "anchors": net.anchor_count(),
            "spacing_um": spacing,
            "bbox_um": [lo.to_array(), hi.to_array()],
        });
        outln!("{v}");
    } else {
        outln!("network of {}", cfg.source);
        outln!("  nodes    {}", net.node_count());
        outln!("  links    {}", net.links.len());
        outln!("  anchors  {}", net.anchor_count());
        outln!("  spacing  {spacing:.6} μm");
        outln!(
            "  extent   ({:.4}, {:.4}, {:.4}) to ({:.4}, {:.4}, {:.4}) μm",
            lo.x,
            lo.y,
            lo.z,
            hi.x,
            hi.y,
            hi.z
        );
        if let Some(p) = &a.vtk {
            outln!("  wrote    {}", p.display());
        }
        if let Some(d) = &a.csv {
            outln!("  wrote    {}/nodes.csv, links.csv", d.display());
        }
    }
    Ok(())
}

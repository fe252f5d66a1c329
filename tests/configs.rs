//! The shipped configs load; configs/paper.toml states exactly the built-in defaults except the
//! reading of the paper's equation (13), which the paper's configs take as printed.

use std::path::PathBuf;
use swimnet::config::{Config, LoadedConfig};
use swimnet::solve::AnchorFlow;

/// The built-in defaults with the paper's equation (13) as printed: what configs/paper.toml says.
fn paper_defaults() -> Config {
    let mut c = Config::default();
    c.network.anchor_flow = AnchorFlow::AnchorsAndSwimmer;
    c
}

fn configs() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_shipped_config_loads_and_builds_its_network() {
    let all = configs();
    assert!(all.len() >= 8);
    for p in all {
        let cfg = LoadedConfig::from_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let net = swimnet::setup::network(&cfg).unwrap().unwrap();
        let expected = swimnet::network::lattice::counts(cfg.config.network.nodes);
        let got = (net.node_count(), net.links.len(), net.anchor_count());
        assert_eq!(got, expected, "{}", p.display());
        if !p.ends_with("large_lattice.toml") {
            assert_eq!(expected, (864, 6396, 264), "{}", p.display());
        }
    }
}

#[test]
fn paper_config_is_the_default_but_for_the_printed_equation_13() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/paper.toml");
    let cfg = LoadedConfig::from_file(&p).unwrap();
    assert_eq!(cfg.config, paper_defaults());
    // A config that does not choose gets the consistent reading.
    assert_eq!(Config::default().network.anchor_flow, AnchorFlow::All);
}

#[test]
fn paper_cases_differ_only_in_the_network_law() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs");
    for (name, e, eta, diss) in [
        ("E25_hookean", 25.0, f64::INFINITY, false),
        ("E25_eta10", 25.0, 10.0, false),
        ("E25_eta1", 25.0, 1.0, false),
        ("E25_hookean_dissolve", 25.0, f64::INFINITY, true),
        ("E25_eta10_dissolve", 25.0, 10.0, true),
        ("E25_eta1_dissolve", 25.0, 1.0, true),
        ("E0", 0.0, f64::INFINITY, false),
    ] {
        let c = LoadedConfig::from_file(&dir.join(format!("{name}.toml")))
            .unwrap()
            .config;
        assert_eq!(
            (
                c.network.stiffness,
                c.network.viscosity,
                c.network.dissolution
            ),
            (e, eta, diss),
            "{name}"
        );
        assert_eq!(
            c.network.anchor_flow,
            AnchorFlow::AnchorsAndSwimmer,
            "{name} must use the paper's equation (13) as printed"
        );
        let mut d = c.clone();
        d.network.stiffness = 25.0;
        d.network.viscosity = f64::INFINITY;
        d.network.dissolution = false;
        assert_eq!(
            d,
            paper_defaults(),
            "{name} changes more than the network law"
        );
    }
}

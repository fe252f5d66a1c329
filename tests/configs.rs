//! The shipped configs load; configs/paper.toml states exactly the built-in defaults except the
//! reading of the paper's equation (13), which the paper's configs take as printed.

mod common;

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

/// Whether a file in configs/ is a sweep file (swimnet sweep) rather than a run config.
fn is_sweep(p: &std::path::Path) -> bool {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .any(|l| l.trim() == "[grid]")
}

/// The size ladder of issues 13 and 27 (every other run config has the paper's lattice).
const LARGE: [&str; 4] = [
    "large_lattice.toml",
    "lattice_1e4.toml",
    "lattice_1e5.toml",
    "lattice_1e6.toml",
];

#[test]
fn every_shipped_config_loads_and_builds_its_network() {
    let all: Vec<PathBuf> = configs().into_iter().filter(|p| !is_sweep(p)).collect();
    assert!(all.len() >= 10);
    for p in all {
        let cfg = LoadedConfig::from_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let net = swimnet::setup::network(&cfg).unwrap().unwrap();
        let expected = swimnet::network::lattice::counts(cfg.config.network.nodes);
        let got = (net.node_count(), net.links.len(), net.anchor_count());
        assert_eq!(got, expected, "{}", p.display());
        if !LARGE.iter().any(|l| p.ends_with(l)) {
            assert_eq!(expected, (864, 6396, 264), "{}", p.display());
        }
    }
}

#[test]
fn the_study_sweeps_expand_to_the_papers_grid() {
    // study_coarse_sphere.toml is half a grid, checked against study_coarse.toml below.
    let sweeps: Vec<PathBuf> = configs()
        .into_iter()
        .filter(|p| is_sweep(p) && !p.ends_with("study_coarse_sphere.toml"))
        .collect();
    assert_eq!(sweeps.len(), 2, "{sweeps:?}");
    for p in sweeps {
        let s =
            swimnet::sweep::Sweep::from_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let cases = s.cases().unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert_eq!(cases.len(), 64, "{}", p.display());
        let mut seen = std::collections::BTreeSet::new();
        for c in &cases {
            let n = &c.config.config.network;
            assert_eq!(
                n.anchor_flow,
                AnchorFlow::AnchorsAndSwimmer,
                "{}: {}",
                p.display(),
                c.id
            );
            assert_eq!(n.nodes, [6, 12, 12], "the paper's lattice");
            seen.insert((n.stiffness.to_bits(), n.viscosity.to_bits(), n.dissolution));
        }
        assert_eq!(seen.len(), 64, "every case differs");
        let es: std::collections::BTreeSet<u64> = cases
            .iter()
            .map(|c| c.config.config.network.stiffness.to_bits())
            .collect();
        let (lo, hi) = (
            f64::from_bits(*es.iter().next().unwrap()),
            f64::from_bits(*es.iter().next_back().unwrap()),
        );
        assert_eq!((lo, hi), (0.1, 100.0), "E from 0.1 to 100 mPa");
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
fn paper_cases_differ_only_in_the_network_law_and_the_dissolving_tolerance() {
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
        if diss {
            // The dissolving cases run at the tolerance where their events have converged
            // (docs/results.md, "Dissolution events converge").
            assert_eq!((c.run.ode.rtol, c.run.ode.atol), (1e-7, 1e-9), "{name}");
            d.run.ode.rtol = paper_defaults().run.ode.rtol;
            d.run.ode.atol = paper_defaults().run.ode.atol;
        }
        assert_eq!(
            d,
            paper_defaults(),
            "{name} changes more than the network law (and, dissolving, the tolerance)"
        );
    }
}

/// The resolved-body variant is the Hookean case with only the body's mesh refined.
#[test]
fn the_resolved_body_config_changes_only_the_body_mesh() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs");
    let load = |n: &str| LoadedConfig::from_file(&dir.join(n)).unwrap().config;
    let fine = load("E25_hookean_body454.toml");
    let mut paper = load("E25_hookean.toml");
    assert_eq!(
        (paper.mesh.body_vertices, fine.mesh.body_vertices),
        (115, 454)
    );
    paper.mesh.body_vertices = 454;
    assert_eq!(paper, fine);
}

/// `swimnet info CONFIG` says what a run of the config will hold before anything is built:
/// the lattice's node and anchor counts (10⁵ nodes: 102 400 and 6 300, the boundary of
/// 32 × 32 faces on 100 layers), the anchor solve and the coupling sweeps each kind of
/// machine takes, and the
/// memory estimate (the bench's); a missing file is refused with its name.
#[test]
fn info_reports_what_a_config_will_hold() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let cfg = dir.join("lattice_1e5.toml");
    let o = common::swimnet(&["info", cfg.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let r = &v["run"];
    assert_eq!(r["network_nodes"].as_f64(), Some(102_400.0));
    assert_eq!(r["anchors"].as_f64(), Some(6_300.0));
    assert_eq!(r["anchor_solver_on_cpu_or_software_gpu"], "iterative");
    assert_eq!(r["anchor_solver_on_hardware_f64_gpu"], "iterative");
    // (the dense anchor inverse would take 2.9 GB: the sweeps stay on the host.)
    assert_eq!(r["sweeps_on_hardware_f64_gpu"], "host");
    assert_eq!(
        r["device_inverses_bytes_on_hardware_f64_gpu"].as_f64(),
        Some(0.0)
    );
    // The network's forces are made there, with its tables and one call's buffers: at
    // least the link and node forces (4 doubles each), at most 80 bytes per link and node.
    assert_eq!(r["network_forces_on_hardware_f64_gpu"], "device");
    let held = r["device_network_bytes_on_hardware_f64_gpu"]
        .as_f64()
        .unwrap();
    let (n, l) = (
        r["network_nodes"].as_f64().unwrap(),
        r["links"].as_f64().unwrap(),
    );
    assert!(
        held >= 32.0 * (n + l) && held <= 80.0 * (n + l),
        "{held} bytes"
    );
    let loaded = LoadedConfig::from_file(&cfg).unwrap();
    let expected = swimnet::setup::resources::Sizes::from_config(&loaded.config).bytes();
    assert_eq!(r["memory_estimate_bytes"].as_f64(), Some(expected));
    // The paper's lattice: dense on either machine (264 anchors).
    let o = common::swimnet(&["info", dir.join("E0.toml").to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["run"]["anchors"].as_f64(), Some(264.0));
    assert_eq!(v["run"]["anchor_solver_on_hardware_f64_gpu"], "dense");
    assert_eq!(v["run"]["sweeps_on_hardware_f64_gpu"], "device");
    // The two inverses the sweeps keep there: (3 N_S + 7)² and (3 N_A)² doubles.
    let ns = v["run"]["swimmer_nodes"].as_f64().unwrap();
    let expected = 8.0 * ((3.0 * ns + 7.0).powi(2) + (3.0f64 * 264.0).powi(2));
    assert_eq!(
        v["run"]["device_inverses_bytes_on_hardware_f64_gpu"].as_f64(),
        Some(expected)
    );
    // 3 120 anchors: dense on a hardware GPU too, where the sweeps run on the device (with
    // the sweeps on the host, conjugate gradients there from 1 000 anchors on).
    let large = dir.join("large_lattice.toml");
    let o = common::swimnet(&["info", large.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["run"]["anchor_solver_on_hardware_f64_gpu"], "dense");
    assert_eq!(v["run"]["sweeps_on_hardware_f64_gpu"], "device");
    // Without a config: no run report.
    let o = common::swimnet(&["info", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["run"].is_null());
    let o = common::swimnet(&["info", "no_such_config.toml"]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("no_such_config.toml"), "{e}");
}

/// The converged cases are the paper's no-remodeling E = 25 cases with the sphere's exact
/// response for the nodes near the body, and nothing else changed.
#[test]
fn the_converged_configs_change_only_the_body_flow() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs");
    let load = |n: &str| LoadedConfig::from_file(&dir.join(n)).unwrap().config;
    for case in ["E25_hookean", "E25_eta10", "E25_eta1"] {
        let converged = load(&format!("converged/{case}_sphere.toml"));
        let mut paper = load(&format!("{case}.toml"));
        assert_eq!(
            paper.network.contact.body_flow,
            swimnet::solve::BodyFlow::Mesh
        );
        assert_eq!(
            converged.network.contact.body_flow,
            swimnet::solve::BodyFlow::Sphere
        );
        paper.network.contact.body_flow = swimnet::solve::BodyFlow::Sphere;
        assert_eq!(paper, converged, "{case}");
    }
}

/// The rear-graded converged case is the converged Hookean case on a body graded at its rear
/// pole, nothing else changed.
#[test]
fn the_rear_graded_converged_case_changes_only_the_body_mesh() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/converged");
    let load = |n: &str| LoadedConfig::from_file(&dir.join(n)).unwrap().config;
    let mut plain = load("E25_hookean_sphere.toml");
    let rear = load("E25_hookean_sphere_rear.toml");
    let g = rear.mesh.body_grading.expect("a graded body");
    assert_eq!(g.poles, swimnet::config::GradedPoles::Rear);
    plain.mesh.body_grading = Some(g);
    assert_eq!(plain, rear);
}

#[test]
fn the_converged_coarse_grid_is_the_coarse_grids_no_remodeling_half_with_the_images() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs");
    let cases = |n: &str| {
        swimnet::sweep::Sweep::from_file(&dir.join(n))
            .unwrap()
            .cases()
            .unwrap()
    };
    let sphere = cases("study_coarse_sphere.toml");
    let paper: Vec<_> = cases("study_coarse.toml")
        .into_iter()
        .filter(|c| !c.config.config.network.dissolution)
        .collect();
    assert_eq!(sphere.len(), 32);
    assert_eq!(sphere.len(), paper.len());
    for (s, p) in sphere.iter().zip(&paper) {
        let mut p = p.config.config.clone();
        assert_eq!(p.network.contact.body_flow, swimnet::solve::BodyFlow::Mesh);
        p.network.contact.body_flow = swimnet::solve::BodyFlow::Sphere;
        assert_eq!(p, s.config.config, "{}", s.id);
    }
}

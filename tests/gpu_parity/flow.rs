//! The sphere's images and the flow of a snapshot (`swimnet flow`) on the device.

use super::*;

/// `network.contact.body_flow = "sphere"`: the images are made on the host from the forces
/// there, the sums on the device — the right-hand side on the GPU in f64 against the CPU's to
/// 1e-12 (node velocities, U, Ω_B, Ω_F), and the images really change it (against "mesh").
/// The swimmer is moved 0.45 μm further (nodes 0.27 μm from the body) and the state disturbed
/// (a node 0.5 δ inside the body, the rest displaced); the explicit "device" network forces
/// are refused with both settings named.
#[test]
fn sphere_images_on_the_gpu_match_the_cpu() {
    let Some(probe) = gpu(Precision::F64) else {
        return;
    };
    drop(probe);
    let sphere = "body_flow = \"sphere\"";
    let at = |backend: &str, contact: &str| {
        let (sim, mut y) = inside_lattice_contact(backend, "f64", "all", "dense", "", "", contact);
        let mut c = sim.dynamics.layout.view(&y).centre();
        c.x += 0.45;
        sim.dynamics.layout.view_mut(&mut y).set_centre(c);
        let mut sim = sim;
        disturb(&mut sim, &mut y);
        (sim, y)
    };
    let (mut cpu, y) = at("cpu", sphere);
    let mut dy = vec![0.0; y.len()];
    cpu.dynamics.eval(0.0, &y, &mut dy).unwrap();
    let reference = cpu.dynamics.last.clone();
    let (mut mesh, _) = at("cpu", "");
    mesh.dynamics.eval(0.0, &y, &mut dy).unwrap();
    let [changed, ..] = differences(&mesh.dynamics.last, &reference);
    assert!(
        changed > 1e-4,
        "the images change the node velocities by {changed:.2e} only"
    );
    let (mut g, _) = at("gpu", sphere);
    assert!(g.dynamics.eval.name().starts_with("gpu"));
    g.dynamics.eval(0.0, &y, &mut dy).unwrap();
    for (what, e) in ["node", "U", "Ω_B", "Ω_F"]
        .iter()
        .zip(differences(&g.dynamics.last, &reference))
    {
        assert!(e <= 1e-12, "{what} {e:.3e}");
    }
    let text = "[network]\nnodes = [3, 6, 6]\n[network.contact]\nbody_flow = \"sphere\"\n\
                [run]\nbackend = \"gpu\"\nnetwork_forces = \"device\"\n";
    let cfg = LoadedConfig {
        config: toml::from_str(text).unwrap(),
        ..LoadedConfig::builtin()
    };
    let e = swimnet::setup::simulation(cfg, None)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("network_forces") && e.contains("sphere"), "{e}");
}

/// `swimnet flow`'s field (a plane through a contact with the sphere's reflections, every
/// part of the sum) on the device against the CPU.
#[test]
fn the_flow_of_a_snapshot_on_the_gpu_matches_the_cpu() {
    let Some(g) = gpu(Precision::F64) else { return };
    let d = common::tempdir();
    let cfg = d.path().join("case.toml");
    std::fs::write(
        &cfg,
        r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16

[network]
nodes = [2, 5, 5]
viscosity = 1.0

[network.contact]
body_flow = "sphere"

[run]
t_end = 0.003
output_interval = 0.003
vtk_interval = 0.003
backend = "cpu"
"#,
    )
    .unwrap();
    let dir = d.path().join("run");
    common::ok(&common::swimnet(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "-q",
    ]));
    let run = swimnet::output::RunDir::open(&dir).unwrap();
    let (t, id) = run.snapshots().unwrap().list.last().unwrap().clone();
    let s = swimnet::flow::SavedInstant::read(&run, t, &id).unwrap();
    let model = swimnet::flow::FlowModel::new(&run.config().unwrap()).unwrap();
    let region = swimnet::flow::Region::Plane {
        axis: 1,
        value: s.centre().y,
        within: None,
    };
    let grid = swimnet::flow::grid(&s, &region, Some(&[48, 32])).unwrap();
    let pts = grid.points();
    let cpu = model
        .velocities(&CpuEvaluator::default(), &s, &pts, true)
        .unwrap();
    let dev = model.velocities(&g, &s, &pts, true).unwrap();
    assert_eq!(cpu.fluid, dev.fluid);
    for (name, a, b) in [
        ("total", &dev.total, &cpu.total),
        ("swimmer", &dev.swimmer, &cpu.swimmer),
        ("network", &dev.network, &cpu.network),
        ("anchors", &dev.anchors, &cpu.anchors),
    ] {
        let e = worst(a, b);
        assert!(e <= 1e-12, "{name}: {e:.3e}");
    }
}

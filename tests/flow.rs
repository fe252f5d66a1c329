//! `swimnet flow`: the field made from a saved snapshot against independent truths — the
//! no-slip condition on the swimmer (its surface moves rigidly with the U, Ω the run solved
//! for) and the velocities the run gave its network nodes — and its refusals.

mod common;

use common::{ok, swimnet};
use glam::DVec3;
use std::fs;
use std::path::{Path, PathBuf};

use swimnet::backend::cpu::CpuEvaluator;
use swimnet::flow::{FlowModel, SavedInstant};
use swimnet::output::RunDir;

const BASE: &str = r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16

[network]
nodes = [2, 4, 4]
viscosity = 1.0

[run]
t_end = 0.006
output_interval = 0.003
vtk_interval = 0.003
backend = "cpu"

[run.ode]
rtol = 1e-5
atol = 1e-7
"#;

/// A run of BASE with `extra` appended (its own tables) into `dir/name`.
fn run(dir: &Path, name: &str, extra: &str) -> PathBuf {
    run_of(BASE, dir, name, extra)
}

/// A run of `base` with `extra` appended to its [network] table (`extra` may open tables of
/// its own after that).
fn run_of(base: &str, dir: &Path, name: &str, extra: &str) -> PathBuf {
    let cfg = dir.join(format!("{name}.toml"));
    let text = base.replacen(
        "viscosity = 1.0\n",
        &format!("viscosity = 1.0\n{extra}\n"),
        1,
    );
    fs::write(&cfg, text).unwrap();
    let out = dir.join(name);
    ok(&swimnet(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]));
    out
}

/// The last snapshot of a run and the model of its config.
fn last_snapshot(dir: &Path) -> (SavedInstant, FlowModel) {
    let run = RunDir::open(dir).unwrap();
    let snaps = run.snapshots().unwrap();
    let (t, id) = snaps.list.last().unwrap().clone();
    let s = SavedInstant::read(&run, t, &id).unwrap();
    let model = FlowModel::new(&run.config().unwrap()).unwrap();
    model.check(&s, "test").unwrap();
    (s, model)
}

#[test]
fn without_a_network_the_field_on_the_swimmer_is_its_rigid_motion() {
    let d = common::tempdir();
    let dir = run(d.path(), "alone", "enabled = false");
    let (s, model) = last_snapshot(&dir);
    assert!(s.positions.is_empty());
    let f = model
        .velocities(&CpuEvaluator::default(), &s, &s.swimmer_nodes, false)
        .unwrap();
    let i = &s.instant;
    let (x, u, wb) = (
        s.centre(),
        DVec3::from_array(i.velocity),
        DVec3::from_array(i.body_rate),
    );
    let axis = s.instant.rotation() * DVec3::X;
    let wf = wb - i.motor_rate * axis;
    let nb = model.model.n_body_nodes;
    let (mut worst, mut scale) = ([0.0f64; 2], [0.0f64; 2]);
    for (k, &p) in s.swimmer_nodes.iter().enumerate() {
        let part = (k >= nb) as usize;
        let w = [wb, wf][part];
        let rigid = u + w.cross(p - x);
        scale[part] = scale[part].max(rigid.length());
        worst[part] = worst[part].max((f.total[k] - rigid).length());
        assert_eq!(f.network[k], DVec3::ZERO);
    }
    // The solve collocates at the nodes with the Duffy rule about each node (the ε → 0
    // limit on a node's own elements, O(ε/h) off, src/surface.rs); the field at a point uses
    // the adaptive rule, which resolves ε, to 10⁻⁷. They agree to the Duffy rule's O(ε/h)
    // (measured: 4.8·10⁻⁵ on the body, 1.5·10⁻⁴ on the coarse 4-around flagellum).
    for (part, name, bound) in [(0, "body", 1e-4), (1, "flagellum", 5e-4)] {
        assert!(
            worst[part] <= bound * scale[part],
            "no-slip on the {name}: worst {:.3e} μm/s of {:.3e}",
            worst[part],
            scale[part]
        );
    }
    // Off the swimmer, the field decays as a force dipole's (a force-free swimmer).
    let far = [
        x + DVec3::new(0.0, 20.0, 0.0),
        x + DVec3::new(0.0, 40.0, 0.0),
    ];
    let g = model
        .velocities(&CpuEvaluator::default(), &s, &far, true)
        .unwrap();
    let ratio = g.total[0].length() / g.total[1].length();
    assert!(
        (3.0..5.5).contains(&ratio),
        "|u(20)|/|u(40)| = {ratio}: a dipole's 4 (a stokeslet's would be 2)"
    );
}

/// The field at the free nodes against the velocities the run gave them.
fn check_nodes(dir: &Path, with_anchors: bool) -> usize {
    let (s, model) = last_snapshot(dir);
    let free: Vec<usize> = (0..s.positions.len()).filter(|&k| !s.anchored[k]).collect();
    let targets: Vec<DVec3> = free.iter().map(|&k| s.positions[k]).collect();
    let f = model
        .velocities(&CpuEvaluator::default(), &s, &targets, false)
        .unwrap();
    let scale = free
        .iter()
        .map(|&k| s.velocity[k].length())
        .fold(0.0, f64::max);
    assert!(scale > 0.0);
    let mut worst = 0.0f64;
    for (j, &k) in free.iter().enumerate() {
        let field = if with_anchors {
            f.total[j]
        } else {
            f.total[j] - f.anchors[j]
        };
        worst = worst.max((field - s.velocity[k]).length());
    }
    assert!(
        worst <= 1e-7 * scale,
        "{}: field at the free nodes off their velocities by {worst:.3e} of {scale:.3e} μm/s",
        dir.display()
    );
    // The anchors' part is not nothing (else the printed reading's check proves little).
    let anchors = f.anchors.iter().map(|a| a.length()).fold(0.0, f64::max);
    assert!(anchors > 1e-6 * scale, "anchors' flow {anchors:.3e}");
    free.len()
}

#[test]
fn at_the_network_nodes_the_field_is_their_velocity() {
    let d = common::tempdir();
    // The consistent reading, with the sphere's reflections: the first layer starts 0.1 μm
    // from the body, within the images' reach.
    // An odd count puts a node of the first layer on the swimmer's axis.
    let sphere = run_of(
        &BASE.replace("nodes = [2, 4, 4]", "nodes = [2, 5, 5]"),
        d.path(),
        "sphere",
        "[network.contact]\nbody_flow = \"sphere\"",
    );
    {
        let (s, model) = last_snapshot(&sphere);
        let x = s.centre();
        let close = s
            .positions
            .iter()
            .map(|p| (*p - x).length() - model.body_radius)
            .fold(f64::INFINITY, f64::min);
        assert!(
            close < 0.3,
            "a node within the images' full weight: {close}"
        );
    }
    assert!(check_nodes(&sphere, true) > 0);
    // The paper's equation (13) as printed: the free nodes moved without the anchors' flow.
    let printed = run(d.path(), "printed", "anchor_flow = \"anchors_and_swimmer\"");
    assert!(check_nodes(&printed, false) > 0);
}

fn fails(args: &[&str]) -> String {
    let out = swimnet(args);
    assert!(!out.status.success(), "{args:?} should fail");
    let e = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!e.contains("panicked"), "{e}");
    e
}

#[test]
fn a_plane_is_written_as_vti_and_png_and_bad_arguments_are_refused() {
    let d = common::tempdir();
    let dir = run(d.path(), "run", "");
    let out = d.path().join("flow");
    let r = dir.to_str().unwrap();
    let o = out.to_str().unwrap();
    let files = ok(&swimnet(&[
        "flow",
        r,
        "--time",
        "0.006",
        "--plane",
        "z=0.1",
        "--grid",
        "40,30",
        "--out",
        o,
        "--backend",
        "cpu",
    ]));
    let paths: Vec<&str> = files.lines().collect();
    assert_eq!(paths.len(), 2, "{files}");
    let vti = fs::read_to_string(paths[0]).unwrap();
    assert!(
        vti.contains("WholeExtent=\"0 39 0 29 0 0\""),
        "x by y, one z"
    );
    assert!(vti.contains("Name=\"velocity\"") && vti.contains("Name=\"fluid\""));
    let png = png::Decoder::new(std::io::BufReader::new(fs::File::open(paths[1]).unwrap()));
    let info = png.read_info().unwrap();
    assert!(info.info().width > 500);
    // A box as .vti alone.
    let files = ok(&swimnet(&[
        "flow",
        r,
        "--time",
        "0",
        "--box=-2,2,-1,1,-1,1",
        "--grid",
        "5,4,3",
        "--out",
        o,
        "--backend",
        "cpu",
    ]));
    assert_eq!(files.lines().count(), 1, "{files}");
    // A plane within a box: the box's extent.
    let files = ok(&swimnet(&[
        "flow",
        r,
        "--time",
        "0",
        "--plane",
        "y=0",
        "--box=-2,2,-1,1,-1,1",
        "--grid",
        "9,5",
        "--out",
        o,
        "--backend",
        "cpu",
    ]));
    let vti = fs::read_to_string(files.lines().next().unwrap()).unwrap();
    assert!(vti.contains("WholeExtent=\"0 8 0 0 0 4\""), "x by z");
    assert!(vti.contains("Origin=\"-2.000000000000e0 0.000000000000e0 -1.000000000000e0\""));
    let e = fails(&[
        "flow",
        r,
        "--time",
        "0",
        "--plane",
        "y=1.5",
        "--box=-2,2,-1,1,-1,1",
    ]);
    assert!(
        e.contains("--plane") && e.contains("outside the --box"),
        "{e}"
    );

    let e = fails(&["flow", r, "--time", "99"]);
    assert!(e.contains("--time") && e.contains("outside"), "{e}");
    let e = fails(&["flow", r, "--time", "0", "--plane", "y=500"]);
    assert!(
        e.contains("--plane") && e.contains("outside the domain"),
        "{e}"
    );
    let e = fails(&["flow", r, "--time", "0", "--plane", "q=1"]);
    assert!(e.contains("--plane") && e.contains("AXIS=VALUE"), "{e}");
    let e = fails(&["flow", r, "--time", "0", "--grid", "0,5"]);
    assert!(e.contains("--grid") && e.contains("2 to 4096"), "{e}");
    let e = fails(&["flow", r, "--time", "0", "--grid", "5,5,5"]);
    assert!(e.contains("--grid") && e.contains("plane"), "{e}");
    let e = fails(&["flow", r, "--time", "0", "--box=1,0,-1,1,-1,1"]);
    assert!(e.contains("--box"), "{e}");
    let e = fails(&["flow", d.path().to_str().unwrap(), "--time", "0"]);
    assert!(e.contains("run"), "{e}");
    // A run without snapshots.
    let cfg = d.path().join("novtk.toml");
    fs::write(
        &cfg,
        BASE.replace("vtk_interval = 0.003", "vtk_interval = 0"),
    )
    .unwrap();
    let nv = d.path().join("novtk");
    ok(&swimnet(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        nv.to_str().unwrap(),
        "-q",
    ]));
    let e = fails(&["flow", nv.to_str().unwrap(), "--time", "0"]);
    assert!(e.contains("no snapshots"), "{e}");
    // A snapshot without the flow's inputs (a run of an older swimnet).
    fs::remove_file(dir.join("vtk/instant_00001.json")).unwrap();
    let e = fails(&["flow", r, "--time", "0.003"]);
    assert!(
        e.contains("instant_00001.json") && e.contains("older"),
        "{e}"
    );
}

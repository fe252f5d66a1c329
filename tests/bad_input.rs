//! Bad input through the command line: a clear message naming the file and what was wrong,
//! exit status 1, never a panic (which would exit with 101).

mod common;

use common::swimnet;
use std::fs;

fn fails_with(args: &[&str], needles: &[&str]) {
    let out = swimnet(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "args {args:?}: stderr {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "args {args:?}: expected {n:?} in {err:?}");
    }
}

#[test]
fn negative_sphere_radius() {
    fails_with(
        &["resistance", "--sphere", "-1"],
        &["--sphere", "positive radius"],
    );
}

#[test]
fn too_few_sphere_vertices() {
    fails_with(
        &["resistance", "--sphere", "1", "--vertices", "3"],
        &["vertices", "at least"],
    );
}

#[test]
fn empty_mesh_file() {
    let d = common::tempdir();
    let p = d.path().join("empty.msh");
    fs::write(&p, "").unwrap();
    fails_with(
        &["resistance", "--mesh", p.to_str().unwrap()],
        &["empty.msh", "MeshFormat"],
    );
}

#[test]
fn mesh_file_without_quadratic_triangles() {
    let d = common::tempdir();
    let p = d.path().join("linear.msh");
    fs::write(
        &p,
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n\
         $Elements\n1\n1 2 2 0 1 1 2 3\n$EndElements\n",
    )
    .unwrap();
    fails_with(
        &["resistance", "--mesh", p.to_str().unwrap()],
        &["linear.msh", "six-node"],
    );
}

#[test]
fn malformed_node_line_names_the_line() {
    let d = common::tempdir();
    let p = d.path().join("bad.msh");
    fs::write(
        &p,
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n2\n1 0 0 0\n2 1 zero 0\n$EndNodes\n",
    )
    .unwrap();
    fails_with(
        &["resistance", "--mesh", p.to_str().unwrap()],
        &["bad.msh, line 7", "tag x y z"],
    );
}

#[test]
fn truncated_mesh_file() {
    let d = common::tempdir();
    let p = d.path().join("cut.msh");
    fs::write(
        &p,
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n5\n1 0 0 0\n",
    )
    .unwrap();
    fails_with(
        &["resistance", "--mesh", p.to_str().unwrap()],
        &["cut.msh", "ends"],
    );
}

#[test]
fn open_mesh_is_refused() {
    // One six-node triangle: not a closed surface.
    let d = common::tempdir();
    let p = d.path().join("open.msh");
    fs::write(
        &p,
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n6\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0.5 0 0\n\
         5 0.5 0.5 0\n6 0 0.5 0\n$EndNodes\n$Elements\n1\n1 9 2 0 1 1 2 3 4 5 6\n$EndElements\n",
    )
    .unwrap();
    fails_with(
        &["resistance", "--mesh", p.to_str().unwrap()],
        &["open.msh", "not closed"],
    );
}

#[test]
fn binary_mesh_is_refused() {
    let d = common::tempdir();
    let p = d.path().join("bin.msh");
    fs::write(&p, "$MeshFormat\n4.1 1 8\n$EndMeshFormat\n").unwrap();
    fails_with(
        &["resistance", "--mesh", p.to_str().unwrap()],
        &["bin.msh", "binary"],
    );
}

#[test]
fn missing_mesh_file() {
    fails_with(
        &["resistance", "--mesh", "/nonexistent/x.msh"],
        &["/nonexistent/x.msh"],
    );
}

#[test]
fn unknown_config_key_is_named() {
    let d = common::tempdir();
    let p = d.path().join("c.toml");
    fs::write(&p, "[swimmer]\nbody_radius = 0.6\nbodyradius = 3\n").unwrap();
    fails_with(
        &["newtonian", p.to_str().unwrap()],
        &["c.toml", "bodyradius"],
    );
}

#[test]
fn invalid_config_value_is_named() {
    let d = common::tempdir();
    let p = d.path().join("c.toml");
    fs::write(&p, "[swimmer]\nmotor_torque = -5\n").unwrap();
    fails_with(
        &["newtonian", p.to_str().unwrap()],
        &["c.toml", "swimmer.motor_torque", "positive"],
    );
}

#[test]
fn invalid_basis_tolerance_is_named() {
    let d = common::tempdir();
    let p = d.path().join("c.toml");
    fs::write(&p, "[run.coupling]\nbasis_tolerance = 1.5\n").unwrap();
    fails_with(
        &["newtonian", p.to_str().unwrap()],
        &["c.toml", "run.coupling.basis_tolerance", "[0, 1)"],
    );
}

#[test]
fn device_sweeps_that_cannot_run_are_named() {
    let d = common::tempdir();
    for (k, (extra, why)) in [
        ("[run]\nbackend = \"cpu\"\n", "run.backend = \"cpu\""),
        ("[run]\nprecision = \"f32\"\n", "run.precision = \"f32\""),
        (
            "[run.coupling]\nanchor_solver = \"iterative\"\n",
            "anchor_solver = \"iterative\"",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let p = d.path().join(format!("c{k}.toml"));
        // The extra table first, then the sweeps (a second [run.coupling] header would be
        // a TOML error of its own).
        let text = if extra.starts_with("[run.coupling]") {
            format!("{extra}sweeps = \"device\"\n")
        } else {
            format!("{extra}[run.coupling]\nsweeps = \"device\"\n")
        };
        fs::write(&p, text).unwrap();
        let name = format!("c{k}.toml");
        fails_with(
            &["newtonian", p.to_str().unwrap()],
            &[name.as_str(), "run.coupling.sweeps = \"device\"", why],
        );
    }
    let p = d.path().join("bad.toml");
    fs::write(&p, "[run.coupling]\nsweeps = \"gpu\"\n").unwrap();
    fails_with(&["newtonian", p.to_str().unwrap()], &["bad.toml", "sweeps"]);
}

#[test]
fn device_network_forces_that_cannot_run_are_named() {
    let d = common::tempdir();
    for (k, (line, why)) in [
        ("backend = \"cpu\"\n", "run.backend = \"cpu\""),
        ("precision = \"f32\"\n", "run.precision = \"f32\""),
    ]
    .into_iter()
    .enumerate()
    {
        let p = d.path().join(format!("f{k}.toml"));
        fs::write(&p, format!("[run]\n{line}network_forces = \"device\"\n")).unwrap();
        let name = format!("f{k}.toml");
        fails_with(
            &["newtonian", p.to_str().unwrap()],
            &[name.as_str(), "run.network_forces = \"device\"", why],
        );
    }
    let p = d.path().join("bad.toml");
    fs::write(&p, "[run]\nnetwork_forces = \"gpu\"\n").unwrap();
    fails_with(
        &["newtonian", p.to_str().unwrap()],
        &["bad.toml", "network_forces"],
    );
}

#[test]
fn bad_sums_settings_are_named() {
    let d = common::tempdir();
    for (k, (body, needles)) in [
        ("sums = \"fast\"\n", vec!["sums", "fast"]),
        (
            "fmm_tolerance = 0.0\n",
            vec!["run.fmm_tolerance = 0", "[1e-5, 0.1]"],
        ),
        (
            "fmm_tolerance = 1e-9\n",
            vec!["run.fmm_tolerance = 0.000000001", "direct"],
        ),
        ("fmm_tolerance = 0.5\n", vec!["run.fmm_tolerance = 0.5"]),
        (
            "sums = \"fmm\"\nbackend = \"gpu\"\n",
            vec!["run.sums = \"fmm\"", "run.backend = \"gpu\""],
        ),
        (
            "coupling.anchor_tolerance = 1.5\n",
            vec!["run.coupling.anchor_tolerance = 1.5", "(0, 1)"],
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let name = format!("s{k}.toml");
        let p = d.path().join(&name);
        fs::write(&p, format!("[run]\n{body}")).unwrap();
        let mut n = needles.clone();
        n.push(name.as_str());
        fails_with(&["newtonian", p.to_str().unwrap()], &n);
    }
}

#[test]
fn config_with_wrong_type_is_named() {
    let d = common::tempdir();
    let p = d.path().join("c.toml");
    fs::write(&p, "[mesh]\nbody_vertices = \"many\"\n").unwrap();
    fails_with(
        &["newtonian", p.to_str().unwrap()],
        &["c.toml", "body_vertices"],
    );
}

#[test]
fn body_file_that_is_not_a_sphere() {
    let d = common::tempdir();
    let mesh = d.path().join("oct.msh");
    fs::copy(common::data("octahedron_v41.msh"), &mesh).unwrap();
    let p = d.path().join("c.toml");
    fs::write(&p, "[mesh]\nbody_file = \"oct.msh\"\n").unwrap();
    fails_with(
        &["newtonian", p.to_str().unwrap()],
        &["oct.msh", "sphere of radius", "node 101 at"],
    );
}

#[test]
fn body_grading_that_cannot_be_built_or_contradicts_is_named() {
    let d = common::tempdir();
    let p = d.path().join("c.toml");
    for (text, needles) in [
        (
            "[mesh.body_grading]\nh_min = 0.0\n",
            &["c.toml", "mesh.body_grading", "h_min"][..],
        ),
        (
            "[mesh.body_grading]\nh_max = 0.9\n",
            &["c.toml", "mesh.body_grading", "h_max"][..],
        ),
        (
            "[mesh]\nbody_vertices = 454\n[mesh.body_grading]\n",
            &["c.toml", "mesh.body_vertices = 454", "mesh.body_grading"][..],
        ),
        (
            "[mesh]\nbody_file = \"b.msh\"\n[mesh.body_grading]\n",
            &["c.toml", "mesh.body_file", "mesh.body_grading"][..],
        ),
        (
            "[mesh.body_grading]\npoles = \"side\"\n",
            &["c.toml", "side", "front", "rear", "both"][..],
        ),
    ] {
        fs::write(&p, text).unwrap();
        fails_with(&["mesh", "--vtk", "x.vtk", p.to_str().unwrap()], needles);
    }
}

#[test]
fn body_grading_builds_the_graded_body() {
    // The command line's body is the library's graded sphere, vertex for vertex.
    let d = common::tempdir();
    let p = d.path().join("c.toml");
    let vtk = d.path().join("s.vtk");
    fs::write(
        &p,
        "[mesh.body_grading]\nh_min = 0.03\nfine_radius = 0.05\npoles = \"rear\"\n",
    )
    .unwrap();
    let out = swimnet(&["mesh", "--vtk", vtk.to_str().unwrap(), p.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let g = swimnet::mesh::sphere::Grading {
        h_min: 0.03,
        fine_radius: 0.05,
        growth: 0.3,
        h_max: 0.11,
    };
    let r = swimnet::config::Config::default().swimmer.body_radius;
    let want = swimnet::mesh::sphere::graded(r, glam::DVec3::ZERO, -glam::DVec3::X, g).unwrap();
    let s = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        s.contains(&format!(
            "body {} / {}",
            want.nodes.len(),
            want.elements.len()
        )),
        "{s}"
    );
    // Its first node is the focus: the rear pole.
    let text = fs::read_to_string(&vtk).unwrap();
    let first: Vec<f64> = text
        .lines()
        .skip_while(|l| !l.starts_with("POINTS"))
        .nth(1)
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        (first[0] + r).abs() < 1e-12 && first[1].abs() < 1e-12,
        "{first:?}"
    );
}

#[test]
fn resistance_json_has_the_documented_keys() {
    let out = swimnet(&["resistance", "--sphere", "1", "--vertices", "40", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["nodes"], 154);
    assert_eq!(v["elements"], 76);
    let m = v["matrix"].as_array().unwrap();
    assert_eq!(m.len(), 6);
    assert!(m.iter().all(|r| r.as_array().unwrap().len() == 6));
    let f = m[0][0].as_f64().unwrap();
    assert!(common::rel(f, 6.0 * std::f64::consts::PI) < 0.02, "{f}");
}

#[test]
fn mesh_command_writes_vtk() {
    let d = common::tempdir();
    let p = d.path().join("swimmer.vtk");
    let out = swimnet(&["mesh", "--vtk", p.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = fs::read_to_string(&p).unwrap();
    assert!(s.starts_with("# vtk DataFile Version 3.0"));
    assert!(s.contains("POINTS 1776 double"));
    assert!(s.contains("CELLS 886 6202"));
}

// ---- Inputs that used to be accepted but wrong (resource limits, contradictions, meshes,
// networks, the user's files), and odd inputs that must keep working.

/// A tiny run: coarse swimmer, no network, two rows.
const TINY: &str = "[mesh]\nbody_vertices = 30\nflagellum_around = 4\nflagellum_along = 16\n\n\
[network]\nenabled = false\n\n[run]\nt_end = 0.002\noutput_interval = 0.001\nvtk_interval = 0.0\n\
checkpoint_interval = 0.001\nbackend = \"cpu\"\n";

fn write(dir: &std::path::Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// `swimnet run CFG --out DIR` is refused with the needles in its message and leaves no DIR.
fn refused_run(dir: &std::path::Path, cfg: &str, needles: &[&str]) {
    let out = dir.join("out");
    fails_with(&["run", cfg, "--out", out.to_str().unwrap(), "-q"], needles);
    assert!(!out.exists(), "a refused run leaves nothing behind");
}

/// The JSON a successful `swimnet ARGS` prints.
fn json_of(args: &[&str]) -> serde_json::Value {
    let out = swimnet(args);
    assert!(
        out.status.success(),
        "args {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn succeeds(args: &[&str]) -> String {
    let out = swimnet(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "args {args:?}: {err}");
    err
}

#[test]
fn a_config_too_large_for_memory_is_refused_before_allocating() {
    let d = common::tempdir();
    let cfg = write(
        d.path(),
        "huge.toml",
        "[network]\nnodes = [100000, 100000, 100000]\n",
    );
    fails_with(
        &["network", &cfg],
        &["huge.toml", "building this network", "network nodes", "GiB"],
    );
    // The free swimmer's solve needs none of that network.
    let cfg = write(
        d.path(),
        "huge_net.toml",
        &TINY.replace(
            "[network]\nenabled = false",
            "[network]\nnodes = [100000, 100000, 100000]",
        ),
    );
    refused_run(
        d.path(),
        &cfg,
        &["huge_net.toml", "this run needs", "memory"],
    );
    let v = json_of(&["newtonian", "--json", &cfg]);
    assert!(v["speed_um_s"].as_f64().unwrap() > 0.0, "{v}");
    let cfg = write(d.path(), "mesh.toml", "[mesh]\nbody_vertices = 100000000\n");
    refused_run(d.path(), &cfg, &["mesh.toml", "memory", "swimmer nodes"]);
    fails_with(
        &["newtonian", &cfg],
        &[
            "mesh.toml",
            "the free swimmer's solve needs",
            "swimmer nodes",
        ],
    );
    let vtk = d.path().join("m.vtk");
    fails_with(
        &["mesh", "--vtk", vtk.to_str().unwrap(), &cfg],
        &["mesh.toml", "writing these meshes", "GiB"],
    );
    // A body far too large to run (a dense block of order 240 000: terabytes) is only a
    // mesh for `swimnet mesh`, which solves nothing.
    let cfg = write(d.path(), "big.toml", "[mesh]\nbody_vertices = 20000\n");
    refused_run(d.path(), &cfg, &["big.toml", "this run needs", "memory"]);
    let out = succeeds(&["mesh", "--vtk", vtk.to_str().unwrap(), &cfg]);
    assert!(!out.contains("memory"), "{out}");
    assert!(vtk.exists());
    // Nor does `swimnet network` need the swimmer: it describes the lattice beside that body.
    let v = json_of(&["network", "--json", &cfg]);
    assert!(v["nodes"].as_u64().unwrap() > 0, "{v}");
}

#[test]
fn contradictory_run_settings_are_refused() {
    let d = common::tempdir();
    let cfg = write(
        d.path(),
        "steps.toml",
        &format!("{TINY}\n[run.ode]\nh_min = 0.01\nh_max = 0.001\n"),
    );
    fails_with(
        &["network", &cfg],
        &["steps.toml", "run.ode.h_min", "h_max"],
    );
    let cfg = write(
        d.path(),
        "rows.toml",
        &TINY.replace("output_interval = 0.001", "output_interval = 0.01"),
    );
    refused_run(
        d.path(),
        &cfg,
        &["rows.toml", "run.output_interval", "run.t_end"],
    );
}

#[test]
fn an_empty_config_says_it_means_the_paper_case() {
    let d = common::tempdir();
    let cfg = write(d.path(), "empty.toml", "# nothing set\n\n");
    let err = succeeds(&["network", &cfg, "--json"]);
    assert!(err.contains("empty.toml sets nothing"), "{err}");
}

#[test]
fn a_gmsh_node_tag_defined_twice_is_named() {
    let d = common::tempdir();
    let text = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n1 0 0 0\n2 1 0 0\n1 0 1 0\n\
                $EndNodes\n$Elements\n0\n$EndElements\n";
    let p = write(d.path(), "dup.msh", text);
    fails_with(
        &["resistance", "--mesh", &p],
        &["dup.msh", "line 8", "node tag 1 is defined twice"],
    );
}

#[test]
fn a_flagellum_mesh_inside_the_body_is_refused() {
    // The octahedron of radius 1 as a flagellum, with a body of radius 2 around it.
    let d = common::tempdir();
    let mesh = common::data("octahedron_v41.msh");
    let cfg = write(
        d.path(),
        "flag.toml",
        &format!(
            "[swimmer]\nbody_radius = 2.0\n\n[mesh]\nbody_vertices = 30\nflagellum_file = {:?}\n\n[network]\nenabled = false\n",
            mesh.to_str().unwrap()
        ),
    );
    fails_with(
        &["newtonian", &cfg],
        &[
            "octahedron_v41.msh",
            "inside the body",
            "swimmer.body_radius",
        ],
    );
}

fn network_config(dir: &std::path::Path, nodes: &str, links: &str) -> String {
    write(dir, "nodes.csv", nodes);
    write(dir, "links.csv", links);
    write(
        dir,
        "net.toml",
        "[network]\nnodes_file = \"nodes.csv\"\nlinks_file = \"links.csv\"\n",
    )
}

/// `swimnet network` on these CSV texts fails with the needles in its message.
fn network_fails(nodes: &str, links: &str, needles: &[&str]) {
    let d = common::tempdir();
    let cfg = network_config(d.path(), nodes, links);
    fails_with(&["network", &cfg], needles);
}

const NODES: &str = "id,x,y,z,anchored\n1,3,0,0,0\n2,4,0,0,0\n3,4,1,0,1\n";

#[test]
fn a_link_given_twice_is_named_with_both_lines() {
    // (1, 2) and then (2, 1): the same link, which would double its stiffness.
    network_fails(
        NODES,
        "i,j,stiffness,viscosity\n1,2,25,inf\n2,3,25,inf\n2,1,25,inf\n",
        &["links.csv", "line 4", "already given on line 2"],
    );
}

#[test]
fn a_link_between_coincident_nodes_is_refused() {
    network_fails(
        "id,x,y,z,anchored\n1,3,0,0,0\n2,3,0,0,0\n",
        "i,j,stiffness,viscosity\n1,2,25,inf\n",
        &["links.csv", "line 2", "same position"],
    );
}

#[test]
fn csv_with_a_byte_order_mark_and_crlf_reads() {
    let d = common::tempdir();
    let nodes = format!("\u{feff}{}", NODES.replace('\n', "\r\n"));
    let cfg = network_config(
        d.path(),
        &nodes,
        "\u{feff}i,j,stiffness,viscosity\r\n1,2,25,inf\r\n2,3,25,inf\r\n",
    );
    let v = json_of(&["network", &cfg, "--json"]);
    assert_eq!(
        (v["nodes"].as_u64(), v["links"].as_u64()),
        (Some(3), Some(2))
    );
}

#[test]
fn a_node_inside_the_flagellum_at_the_start_is_refused() {
    // One layer of 4 × 4 nodes; the swimmer's axis through the node line at (·, s/2, s/2),
    // the body 0.83 μm ahead of the node: the node lies 0.05 μm into the flagellum's tube.
    let d = common::tempdir();
    let (rs, df) = (0.6204, 0.16);
    let s = 2.0 * rs;
    let x = rs + 0.1 + rs + df + 0.05;
    let cfg = write(
        d.path(),
        "flag.toml",
        &format!(
            "[mesh]\nbody_vertices = 30\nflagellum_around = 4\nflagellum_along = 16\n\n[network]\nnodes = [1, 4, 4]\n\n[start]\nposition = [{x}, {h}, {h}]\n",
            h = 0.5 * s
        ),
    );
    refused_run(
        d.path(),
        &cfg,
        &["flag.toml", "inside the flagellum", "start.position"],
    );
}

#[test]
fn a_run_never_writes_into_a_folder_of_other_files() {
    let d = common::tempdir();
    let cfg = write(d.path(), "tiny.toml", TINY);
    let mine = d.path().join("mine");
    fs::create_dir(&mine).unwrap();
    fs::write(mine.join("notes.txt"), "my notes").unwrap();
    fs::write(mine.join("config.toml"), "my own config").unwrap();
    // Refused without --force: not a run folder.
    fails_with(
        &["run", &cfg, "--out", mine.to_str().unwrap(), "-q"],
        &["not empty", "not a swimnet run folder", "--force"],
    );
    // Refused with --force too: config.toml is the user's.
    fails_with(
        &[
            "run",
            &cfg,
            "--out",
            mine.to_str().unwrap(),
            "-q",
            "--force",
        ],
        &["config.toml", "never overwrites"],
    );
    assert_eq!(
        fs::read_to_string(mine.join("config.toml")).unwrap(),
        "my own config"
    );
    let names: Vec<String> = fs::read_dir(&mine)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "nothing was added: {names:?}");
    // With --force beside files that do not clash, the run goes in and the notes stay.
    fs::remove_file(mine.join("config.toml")).unwrap();
    succeeds(&[
        "run",
        &cfg,
        "--out",
        mine.to_str().unwrap(),
        "-q",
        "--force",
    ]);
    assert_eq!(
        fs::read_to_string(mine.join("notes.txt")).unwrap(),
        "my notes"
    );
    assert!(mine.join("summary.json").exists());
}

#[test]
fn odd_but_valid_uses_keep_working() {
    let d = common::tempdir();
    // CRLF line endings in a config.
    let cfg = write(d.path(), "crlf.toml", &TINY.replace('\n', "\r\n"));
    let out = d.path().join("run");
    let o = out.to_str().unwrap();
    succeeds(&["run", &cfg, "--out", o, "-q"]);
    // --force over an earlier run, and resume of a finished run (it stays completed).
    succeeds(&["run", &cfg, "--out", o, "-q", "--force"]);
    let before = fs::read_to_string(out.join("timeseries.csv")).unwrap();
    succeeds(&["resume", o, "-q"]);
    let after = fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert_eq!(before, after);
    let s: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "completed");
    // A network without anchors.
    let nd = d.path().join("net");
    fs::create_dir(&nd).unwrap();
    let cfg = network_config(
        &nd,
        "id,x,y,z,anchored\n1,3,0,0,0\n2,4,0,0,0\n",
        "i,j,stiffness,viscosity\n1,2,25,inf\n",
    );
    let v = json_of(&["network", &cfg, "--json"]);
    assert_eq!(v["anchors"].as_u64(), Some(0));
}

#[test]
fn mesh_messages_name_the_files_own_tags() {
    // An element whose edges run the wrong way round (nodes 2 and 3 swapped in element 7 of
    // the octahedron): the message names the file's element tag, not an internal index.
    let d = common::tempdir();
    let text = fs::read_to_string(common::data("octahedron_v41.msh")).unwrap();
    let elements = text.find("$Elements").unwrap();
    let (head, tail) = text.split_at(elements);
    let mut lines: Vec<String> = tail.lines().map(String::from).collect();
    // The first element line of the block: "tag n1 n2 n3 n4 n5 n6"; swap n2 and n3.
    let k = lines
        .iter()
        .position(|l| l.split_whitespace().count() == 7)
        .unwrap();
    let mut f: Vec<&str> = lines[k].split_whitespace().collect();
    let tag = f[0].to_string();
    f.swap(2, 3);
    f.swap(4, 6);
    lines[k] = f.join(" ");
    let p = write(
        d.path(),
        "flipped.msh",
        &format!("{head}{}\n", lines.join("\n")),
    );
    let out = swimnet(&["resistance", "--mesh", &p]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("flipped.msh") && err.contains("not consistently oriented"),
        "{err}"
    );
    // The file's node tags are 101–118 and its element tags 1–10 (internal indices would be
    // 0–17 and 0–7): every node the message names is a file tag.
    let named = |what: &str| -> Vec<u64> {
        err.split(what)
            .skip(1)
            .filter_map(|r| r.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok())
            .collect()
    };
    let nodes = named("node ");
    assert!(
        !nodes.is_empty() && nodes.iter().all(|&n| (101..=118).contains(&n)),
        "{err}"
    );
    let elements = named("element ");
    assert!(
        !elements.is_empty() && elements.iter().all(|&e| e >= 3),
        "{err} (flipped {tag})"
    );
}

#[test]
fn huge_coordinates_are_blamed_on_the_coordinates() {
    let d = common::tempdir();
    let cfg = network_config(
        d.path(),
        "id,x,y,z,anchored\n1,1e300,0,0,0\n2,-1e300,0,0,0\n",
        "i,j,stiffness,viscosity\n1,2,25,inf\n",
    );
    let out = swimnet(&["network", &cfg]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    // The node, its line and its coordinate are named, not the link's distance.
    assert!(
        err.contains("nodes.csv, line 2") && err.contains("node 1") && err.contains("1e300"),
        "{err}"
    );
    assert!(
        err.contains("column `x`") && !err.contains("inf") && !err.contains("rest_length0"),
        "{err}"
    );
}

#[test]
fn a_file_node_inside_the_body_is_named_by_its_id_and_line() {
    let d = common::tempdir();
    let cfg = network_config(
        d.path(),
        "id,x,y,z,anchored\n7,3,0,0,0\n# a comment line\n42,0.3,0,0,0\n",
        "i,j,stiffness,viscosity\n7,42,25,inf\n",
    );
    refused_run(
        d.path(),
        &cfg,
        &[
            "net.toml",
            "node 42",
            "nodes.csv, line 4",
            "inside the body",
        ],
    );
}

#[test]
fn an_unknown_anchor_flow_reading_is_named() {
    let d = common::tempdir();
    let cfg = write(d.path(), "af.toml", "[network]\nanchor_flow = \"some\"\n");
    fails_with(
        &["network", &cfg],
        &["af.toml", "anchor_flow", "all", "anchors_and_swimmer"],
    );
}

#[test]
fn a_zero_start_direction_and_non_positive_contact_depths_are_named() {
    let d = common::tempdir();
    let cfg = write(
        d.path(),
        "dir.toml",
        "[start]\ndirection = [0.0, 0.0, 0.0]\n",
    );
    fails_with(
        &["network", &cfg],
        &["dir.toml", "start.direction", "non-zero"],
    );
    let cfg = write(
        d.path(),
        "pos.toml",
        "[start]\nposition = [0.0, nan, 0.0]\n",
    );
    fails_with(
        &["network", &cfg],
        &["pos.toml", "start.position", "finite"],
    );
    let cfg = write(
        d.path(),
        "depth.toml",
        "[network.contact]\nstop_depth = 0.0\n",
    );
    fails_with(
        &["network", &cfg],
        &["depth.toml", "network.contact.stop_depth", "δ"],
    );
    let cfg = write(d.path(), "cap.toml", "[run.ode]\nstability_safety = 1.5\n");
    fails_with(
        &["network", &cfg],
        &["cap.toml", "run.ode.stability_safety"],
    );
}

#[test]
fn a_retry_depth_past_the_stop_depth_and_an_rtol_of_one_are_refused() {
    let d = common::tempdir();
    let cfg = write(
        d.path(),
        "depths.toml",
        "[network.contact]\nretry_depth = 12.0\nstop_depth = 10.0\n",
    );
    fails_with(
        &["network", &cfg],
        &["depths.toml", "network.contact.retry_depth", "stop_depth"],
    );
    // inf turns the retries off and is accepted.
    let cfg = write(
        d.path(),
        "off.toml",
        "[network.contact]\nretry_depth = inf\n",
    );
    succeeds(&["network", &cfg]);
    let cfg = write(d.path(), "rtol.toml", "[run.ode]\nrtol = 1.0\n");
    fails_with(
        &["network", &cfg],
        &["rtol.toml", "run.ode.rtol", "below 1"],
    );
}

#[test]
fn resuming_a_folder_that_does_not_exist_says_so() {
    let d = common::tempdir();
    let missing = d.path().join("no-such-run");
    fails_with(
        &["resume", missing.to_str().unwrap()],
        &["no-such-run", "does not exist"],
    );
}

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
        &["oct.msh", "sphere of radius"],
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

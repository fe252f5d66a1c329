//! `swimnet bench` reports the cost of a free rotation and of one in contact.

mod common;

use common::swimnet;

#[test]
fn bench_reports_a_free_and_a_contact_rotation() {
    let d = common::tempdir();
    let cfg = d.path().join("b.toml");
    std::fs::write(
        &cfg,
        "[mesh]\nbody_vertices = 30\nflagellum_around = 4\nflagellum_along = 16\n\n\
         [network]\nnodes = [4, 4, 4]\n\n[run]\nbackend = \"cpu\"\n\n[run.ode]\nrtol = 1e-5\natol = 1e-7\n",
    )
    .unwrap();
    let out = swimnet(&["bench", cfg.to_str().unwrap(), "--json", "--repeat", "1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("{v}");
    let free = v["steps_per_rotation"].as_f64().unwrap();
    let c = &v["contact"];
    let contact = c["steps_per_rotation"].as_f64().unwrap();
    assert!(free >= 1.0 && contact >= 1.0);
    // Pressed on the body, the node makes the problem stiff: more steps, a larger
    // estimated spectral radius.
    assert!(contact > free, "contact {contact} vs free {free}");
    assert!(c["stiffness_per_s"].as_f64().unwrap() > v["stiffness_per_s"].as_f64().unwrap());
    assert!(c["rhs_per_rotation"].as_f64().unwrap() > 0.0);
    assert!(c["node"].is_u64());
}

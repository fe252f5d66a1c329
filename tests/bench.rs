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

#[test]
fn bench_reports_memory_and_the_anchor_solve() {
    let d = common::tempdir();
    let cfg = d.path().join("b.toml");
    std::fs::write(
        &cfg,
        "[mesh]\nbody_vertices = 30\nflagellum_around = 4\nflagellum_along = 16\n\n\
         [network]\nnodes = [3, 6, 6]\n\n[run]\nbackend = \"cpu\"\n\n\
         [run.coupling]\nanchor_solver = \"iterative\"\n",
    )
    .unwrap();
    let out = swimnet(&[
        "bench",
        cfg.to_str().unwrap(),
        "--json",
        "--repeat",
        "2",
        "--rhs-only",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // The estimate of resources.rs, which for this config is dominated by the swimmer block
    // (order 3·420 + 7, five dense copies: 64 MB).
    let mem = v["memory_estimate_bytes"].as_f64().unwrap();
    let swimmer = 5.0 * 8.0 * (3.0f64 * 420.0 + 7.0).powi(2);
    assert!(mem > swimmer && mem < 2.0 * swimmer, "{mem} vs {swimmer}");
    assert!(
        v["anchor_solver"]
            .as_str()
            .unwrap()
            .contains("conjugate gradients"),
        "{v}"
    );
    assert!(
        v["anchor_iterations_per_solve"].as_f64().unwrap() >= 1.0,
        "{v}"
    );
    assert!(v["rhs_ms_fast"].as_f64().unwrap() > 0.0);
    assert!(
        v.get("steps_per_rotation").is_none(),
        "--rhs-only runs no rotation"
    );
}

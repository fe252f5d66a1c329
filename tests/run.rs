//! Run directories end to end: outputs, resumption after a kill, refused checkpoints, a
//! failing run that keeps its data.

mod common;

use common::swimnet;
use std::fs;
use std::path::Path;

const CONFIG: &str = r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16

[network]
nodes = [2, 4, 4]
stiffness = 25.0
viscosity = 1.0
dissolution = true

[run]
t_end = 0.04
output_interval = 0.004
vtk_interval = 0.02
checkpoint_interval = 0.008
step_log = true

[run.ode]
rtol = 1e-5
atol = 1e-7
"#;

fn write_config(dir: &Path, text: &str) -> String {
    let p = dir.join("case.toml");
    fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

fn summary(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("wall_seconds");
    v
}

#[test]
fn killed_run_resumes_to_the_same_result() {
    let d = common::tempdir();
    let cfg = write_config(d.path(), CONFIG);
    let a = d.path().join("a");
    let b = d.path().join("b");
    let out = swimnet(&["run", &cfg, "--out", a.to_str().unwrap(), "-q"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The same run, killed after 12 steps (past at least one checkpoint), then resumed.
    let out = swimnet(&[
        "run",
        &cfg,
        "--out",
        b.to_str().unwrap(),
        "-q",
        "--abort-after-steps",
        "12",
    ]);
    assert!(!out.status.success(), "the run should have been aborted");
    assert!(b.join("checkpoint.bin").exists());
    let partial = summary(&b);
    assert_eq!(partial["status"], "running");
    let out = swimnet(&["resume", b.to_str().unwrap(), "-q"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (sa, sb) = (summary(&a), summary(&b));
    assert_eq!(sa["status"], "completed");
    assert_eq!(sa, sb, "summaries differ");
    assert_eq!(
        fs::read(a.join("timeseries.csv")).unwrap(),
        fs::read(b.join("timeseries.csv")).unwrap()
    );
    // The step log too (cut back to the checkpoint on resume): one line per trial step.
    let steps = fs::read_to_string(a.join("steps.csv")).unwrap();
    assert_eq!(steps, fs::read_to_string(b.join("steps.csv")).unwrap());
    let trials = sa["steps_accepted"].as_u64().unwrap() + sa["steps_rejected"].as_u64().unwrap();
    assert_eq!(
        steps.lines().count() as u64,
        1 + trials,
        "header and one line per trial"
    );
    let accepted = steps.lines().filter(|l| l.contains(",accepted,")).count() as u64;
    assert_eq!(accepted, sa["steps_accepted"].as_u64().unwrap());
    let starts: Vec<f64> = steps
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(starts[0], 0.0);
    assert!(
        starts.windows(2).all(|w| w[1] >= w[0]),
        "trials in time order"
    );
    // Every output the run promises is there.
    for f in [
        "config.toml",
        "newtonian.json",
        "run.log",
        "swimmer.pvd",
        "network.pvd",
        "vtk/swimmer_00000.vtu",
        "vtk/network_00002.vtu",
    ] {
        assert!(a.join(f).exists(), "{f} missing");
    }
    let ts = fs::read_to_string(a.join("timeseries.csv")).unwrap();
    assert_eq!(
        ts.lines().count(),
        1 + 11,
        "header and one row per output interval"
    );
    assert!(ts
        .lines()
        .next()
        .unwrap()
        .starts_with("t_s,x_um,y_um,z_um,qw"));
    // The resolved config in the run directory runs again by itself.
    let again = d.path().join("c");
    let out = swimnet(&[
        "run",
        a.join("config.toml").to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
        "-q",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(summary(&again), sa);
    // An existing run is not overwritten without --force.
    let out = swimnet(&["run", &cfg, "--out", a.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("already holds a run"));
}

#[test]
fn corrupt_or_truncated_checkpoints_are_refused() {
    let d = common::tempdir();
    let mut text = CONFIG.replace("t_end = 0.04", "t_end = 0.008");
    text = text.replace("checkpoint_interval = 0.008", "checkpoint_interval = 0.004");
    let cfg = write_config(d.path(), &text);
    let a = d.path().join("a");
    let out = swimnet(&["run", &cfg, "--out", a.to_str().unwrap(), "-q"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ck = fs::read(a.join("checkpoint.bin")).unwrap();
    fs::write(a.join("checkpoint.bin"), &ck[..ck.len() / 2]).unwrap();
    let out = swimnet(&["resume", a.to_str().unwrap(), "-q"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("checkpoint.bin") && err.contains("truncated"),
        "{err}"
    );
    let mut bad = ck.clone();
    let n = bad.len();
    bad[n - 10] ^= 0x5a;
    fs::write(a.join("checkpoint.bin"), &bad).unwrap();
    let out = swimnet(&["resume", a.to_str().unwrap(), "-q"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("corrupted"), "{err}");
    fs::write(a.join("checkpoint.bin"), b"hello").unwrap();
    let out = swimnet(&["resume", a.to_str().unwrap(), "-q"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a usable checkpoint"));
    let out = swimnet(&["resume", d.path().join("nothing").to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not exist"));
    // A run folder without a checkpoint says so.
    fs::remove_file(a.join("checkpoint.bin")).unwrap();
    let out = swimnet(&["resume", a.to_str().unwrap(), "-q"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("no checkpoint.bin"));
}

#[test]
fn a_failing_run_stops_with_a_diagnosis_and_keeps_its_outputs() {
    let d = common::tempdir();
    // h_min larger than any step the integrator can take: the first step fails.
    let text = CONFIG.replace("atol = 1e-7", "atol = 1e-7\nh_min = 1.0");
    let cfg = write_config(d.path(), &text);
    let a = d.path().join("a");
    let out = swimnet(&["run", &cfg, "--out", a.to_str().unwrap(), "-q"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("time step fell"), "{err}");
    let s = summary(&a);
    assert_eq!(s["status"], "failed");
    assert!(s["message"].as_str().unwrap().contains("time step"));
    let ts = fs::read_to_string(a.join("timeseries.csv")).unwrap();
    assert_eq!(ts.lines().count(), 2, "header and the row at t = 0");
    assert!(fs::read_to_string(a.join("run.log"))
        .unwrap()
        .contains("failed"));
}

#[test]
fn bad_run_settings_are_named() {
    let d = common::tempdir();
    let cfg = write_config(d.path(), &CONFIG.replace("t_end = 0.04", "t_end = -1"));
    let out = swimnet(&["run", &cfg, "-q"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        err.contains("case.toml") && err.contains("run.t_end"),
        "{err}"
    );
    let cfg = write_config(d.path(), CONFIG);
    let out = swimnet(&["run", &cfg, "-q", "--backend", "quantum"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("run.backend"));
    let cfg = write_config(
        d.path(),
        &CONFIG.replace("[run]", "[run]\nprecision = \"f16\""),
    );
    let out = swimnet(&["run", &cfg, "-q"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        err.contains("run.precision") && err.contains("f32"),
        "{err}"
    );
}

#[test]
fn the_iterative_anchor_solve_reproduces_the_dense_run() {
    let d = common::tempdir();
    let text = CONFIG.replace("nodes = [2, 4, 4]", "nodes = [3, 6, 6]");
    let run = |solver: &str, name: &str| {
        let cfg = write_config(
            d.path(),
            &format!("{text}\n[run.coupling]\nanchor_solver = \"{solver}\"\n"),
        );
        let dir = d.path().join(name);
        let out = swimnet(&["run", &cfg, "--out", dir.to_str().unwrap(), "-q"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        (
            summary(&dir),
            fs::read_to_string(dir.join("run.log")).unwrap(),
        )
    };
    let (dense, dense_log) = run("dense", "dense");
    let (cg, cg_log) = run("iterative", "cg");
    assert!(
        dense_log.contains("anchor solve: dense LU of order 180"),
        "{dense_log}"
    );
    assert!(
        cg_log.contains("anchor solve: conjugate gradients"),
        "{cg_log}"
    );
    assert!(cg_log.contains("iterative solves"), "{cg_log}");
    // The anchor residual 1e-12 (times the block's condition number, ~10²) and the coupling
    // tolerance 1e-10 bound what may differ: 1e-8 relative on every number of the summary.
    let mut compared = 0;
    for (k, a) in dense.as_object().unwrap() {
        let b = &cg[k];
        if let (Some(x), Some(y)) = (a.as_f64(), b.as_f64()) {
            assert!(
                (x - y).abs() <= 1e-8 * x.abs().max(1e-300),
                "{k}: dense {x}, iterative {y}"
            );
            compared += 1;
        } else if k != "newtonian" {
            assert_eq!(a, b, "{k}");
        }
    }
    assert!(compared >= 15);
    // An unknown solver is named with the allowed ones.
    let cfg = write_config(
        d.path(),
        &format!("{text}\n[run.coupling]\nanchor_solver = \"krylov\"\n"),
    );
    let out = swimnet(&["run", &cfg, "-q"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("krylov") && err.contains("iterative"), "{err}");
}

#[test]
fn no_adapter_gpu_is_refused_and_auto_takes_the_cpu() {
    // WGPU_BACKEND=metal on Linux leaves wgpu with no adapter at all.
    let d = common::tempdir();
    let cfg = write_config(d.path(), &CONFIG.replace("t_end = 0.04", "t_end = 0.004"));
    let run = |backend: &str, out: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_swimnet"))
            .args([
                "run",
                &cfg,
                "-q",
                "--backend",
                backend,
                "--out",
                d.path().join(out).to_str().unwrap(),
            ])
            .env("WGPU_BACKEND", "metal")
            .output()
            .unwrap()
    };
    let out = run("gpu", "g");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no GPU adapter") && !err.contains("panicked"),
        "{err}"
    );
    let out = run("auto", "a");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&d.path().join("a"));
    assert!(
        s["backend"].as_str().unwrap().starts_with("cpu"),
        "{}",
        s["backend"]
    );
    assert_eq!(s["precision"], "f64");
    let info = std::process::Command::new(env!("CARGO_BIN_EXE_swimnet"))
        .args(["info"])
        .env("WGPU_BACKEND", "metal")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(
        info.status.success()
            && text.contains("adapters wgpu sees (0)")
            && text.contains("the CPU (no hardware GPU)"),
        "{text}"
    );
}

/// The readers of `output` read back what the run wrote: the resolved config, every row of
/// the time series (to the 11 digits written, checked against the file's own text), the
/// summary, the snapshot index; and a folder that is not a run is refused by name.
#[test]
fn a_run_folder_reads_back_with_the_code_that_wrote_it() {
    use swimnet::output::summary::Status;
    use swimnet::output::timeseries;
    use swimnet::output::RunDir;
    let d = common::tempdir();
    let cfg = write_config(d.path(), CONFIG);
    let a = d.path().join("a");
    let out = swimnet(&["run", &cfg, "--out", a.to_str().unwrap(), "-q"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = RunDir::open(&a).unwrap();
    let c = run.config().unwrap().config;
    assert_eq!((c.network.nodes, c.run.t_end), ([2, 4, 4], 0.04));
    let s = run.summary().unwrap();
    assert_eq!(s.status, Status::Completed);
    assert_eq!(s.t_s, 0.04);
    let rows = run.timeseries().unwrap();
    assert_eq!(rows.len() as u64, s.rows);
    assert_eq!(rows.len(), 11, "t = 0, 0.004, …, 0.04");
    let text = fs::read_to_string(a.join("timeseries.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], timeseries::header());
    for (row, line) in rows.iter().zip(&lines[1..]) {
        assert_eq!(&timeseries::format_row(row), line);
    }
    assert!((rows[10].t - 0.04).abs() < 1e-12);
    assert_eq!(rows[10].links_destroyed, s.links_destroyed);
    let snaps = run.snapshots().unwrap();
    let times: Vec<f64> = snaps.list.iter().map(|(t, _)| *t).collect();
    assert_eq!(times.len(), 3, "{times:?}");
    for (t, id) in &snaps.list {
        assert!(a.join(format!("vtk/swimmer_{id}.vtu")).exists(), "{t}");
        assert!(a.join(format!("vtk/network_{id}.vtu")).exists(), "{t}");
    }
    let e = RunDir::open(d.path()).unwrap_err().to_string();
    assert!(e.contains("not a swimnet run folder"), "{e}");
}

/// Two processes never run in one folder: a folder whose lock is held (here: by a process on
/// another host) is refused, naming the lock file; a lock left by a killed run (its process
/// is gone) does not block `resume` (covered by the kill test above); after a run ends its
/// lock is gone.
#[test]
fn a_folder_in_use_by_another_process_is_refused() {
    let d = common::tempdir();
    let cfg = write_config(d.path(), CONFIG);
    let a = d.path().join("a");
    let out = swimnet(&["run", &cfg, "--out", a.to_str().unwrap(), "-q"]);
    assert!(out.status.success());
    assert!(
        !a.join(".swimnet-lock").exists(),
        "the lock goes with the run"
    );
    fs::write(a.join(".swimnet-lock"), "12345 some-other-host\n").unwrap();
    for args in [
        vec!["resume", a.to_str().unwrap(), "-q"],
        vec!["run", &cfg, "--out", a.to_str().unwrap(), "--force", "-q"],
    ] {
        let out = swimnet(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(
            err.contains("in use by another swimnet process")
                && err.contains("12345 some-other-host")
                && err.contains(".swimnet-lock"),
            "{err}"
        );
    }
    // The refused --force run left the earlier run as it was.
    assert!(a.join("summary.json").exists());
    fs::remove_file(a.join(".swimnet-lock")).unwrap();
    let out = swimnet(&["resume", a.to_str().unwrap(), "-q"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The same config and backend give the same numbers with any number of threads: the
/// demo's swimmer and lattice to t = 0.2 s with one and with two rayon threads write
/// byte-identical time series. (Before the per-instant dense products and anchor solves were
/// made sequential, faer's thread-count-dependent splitting made these runs differ from
/// t ≈ 0.15 s on, at ~1e-9 relative.)
#[test]
fn the_thread_count_does_not_change_the_numbers() {
    let d = common::tempdir();
    let text = "[mesh]\nbody_vertices = 42\nflagellum_around = 4\nflagellum_along = 26\n\n\
                [network]\nnodes = [3, 6, 6]\n\n[run]\nt_end = 0.2\noutput_interval = 0.005\n\
                vtk_interval = 0.0\ncheckpoint_interval = 0.0\nbackend = \"cpu\"\n\n\
                [run.ode]\nrtol = 1e-5\natol = 1e-7\n";
    let cfg = write_config(d.path(), text);
    let mut series = Vec::new();
    for threads in ["1", "2"] {
        let out_dir = d.path().join(format!("t{threads}"));
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_swimnet"))
            .args(["run", &cfg, "--out", out_dir.to_str().unwrap(), "-q"])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        series.push(fs::read_to_string(out_dir.join("timeseries.csv")).unwrap());
    }
    assert_eq!(series[0].lines().count(), 42);
    assert!(
        series[0] == series[1],
        "the time series differ with 1 and 2 threads"
    );
}

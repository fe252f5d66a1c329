//! Sweeps end to end through the binary: expansion into folders, shards, a killed sweep
//! restarted, failed cases, claims, the SLURM script run by hand, collect.

mod common;

use common::{ok, swimnet};
use std::fs;
use std::path::Path;

/// A small, quick case (about 2 s on one core).
const BASE: &str = r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16

[network]
nodes = [2, 4, 4]
viscosity = 1.0

[run]
t_end = 0.02
output_interval = 0.004
vtk_interval = 0.01
checkpoint_interval = 0.004
backend = "cpu"

[run.ode]
rtol = 1e-5
atol = 1e-7
"#;

const GRID: &str = r#"
base = "base.toml"
[set]
"network.anchor_flow" = "anchors_and_swimmer"
[grid]
"network.stiffness" = [0, 25]
"network.dissolution" = [false, true]
"#;

fn setup(dir: &Path, grid: &str) -> String {
    fs::write(dir.join("base.toml"), BASE).unwrap();
    let p = dir.join("sweep.toml");
    fs::write(&p, grid).unwrap();
    p.to_str().unwrap().to_string()
}

/// summary.csv without the columns that depend on the wall clock.
fn table(dir: &Path) -> Vec<Vec<String>> {
    let text = fs::read_to_string(dir.join("summary.csv")).unwrap();
    let rows: Vec<Vec<String>> = text.lines().map(swimnet::files::csv_split).collect();
    let skip: Vec<usize> = rows[0]
        .iter()
        .enumerate()
        .filter(|(_, h)| h.as_str() == "wall_seconds")
        .map(|(i, _)| i)
        .collect();
    assert_eq!(skip.len(), 1, "summary.csv has a wall_seconds column");
    rows.into_iter()
        .map(|r| {
            r.into_iter()
                .enumerate()
                .filter(|(i, _)| !skip.contains(i))
                .map(|(_, v)| v)
                .collect()
        })
        .collect()
}

fn starts(dir: &Path, id: &str) -> usize {
    fs::read_to_string(dir.join("sweep.log"))
        .unwrap()
        .lines()
        .filter(|l| {
            *l == format!("{id} starts") || *l == format!("{id} resumes from its checkpoint")
        })
        .count()
}

#[test]
fn a_sweep_makes_one_run_folder_per_case_and_collects_them() {
    let d = common::tempdir();
    let sweep = setup(d.path(), GRID);
    let out = d.path().join("out");
    let o = out.to_str().unwrap();
    let text = ok(&swimnet(&[
        "sweep",
        &sweep,
        "--out",
        o,
        "--jobs",
        "2",
        "--threads",
        "1",
        "-q",
    ]));
    assert!(text.contains("4 cases: 4 completed"), "{text}");
    let manifest = fs::read_to_string(out.join("manifest.csv")).unwrap();
    let lines: Vec<&str> = manifest.lines().collect();
    assert_eq!(
        lines[0],
        "index,id,network.stiffness,network.dissolution,status,message"
    );
    assert_eq!(
        lines[4],
        "3,003_stiffness-25_dissolution-true,25,true,completed,"
    );
    // Each case folder is an ordinary run whose config holds the case's values.
    for (id, e, diss) in [
        ("000_stiffness-0_dissolution-false", 0.0, false),
        ("003_stiffness-25_dissolution-true", 25.0, true),
    ] {
        let cfg = swimnet::output::RunDir::open(&out.join("runs").join(id))
            .unwrap()
            .config()
            .unwrap()
            .config;
        assert_eq!(cfg.network.stiffness, e);
        assert_eq!(cfg.network.dissolution, diss);
        assert_eq!(
            cfg.network.anchor_flow,
            swimnet::solve::AnchorFlow::AnchorsAndSwimmer
        );
        assert_eq!(cfg.mesh.body_vertices, 30, "the base's values are kept");
    }
    ok(&swimnet(&["collect", o]));
    let t = table(&out);
    assert_eq!(t.len(), 5);
    // The collected values are the summaries' values, exactly.
    let h = &t[0];
    let col = |name: &str| h.iter().position(|x| x == name).unwrap();
    for row in &t[1..] {
        let s: serde_json::Value = serde_json::from_str(
            &fs::read_to_string(out.join("runs").join(&row[1]).join("summary.json")).unwrap(),
        )
        .unwrap();
        for key in [
            "mean_speed_norm",
            "min_speed_norm",
            "links_destroyed",
            "steps_accepted",
        ] {
            let v: f64 = row[col(key)].parse().unwrap();
            assert_eq!(v, s[key].as_f64().unwrap(), "{key} of {}", row[1]);
        }
        assert_eq!(
            row[col("newtonian.speed_um_s")].parse::<f64>().unwrap(),
            s["newtonian"]["speed_um_s"].as_f64().unwrap()
        );
    }
    // A second sweep finds everything done and runs nothing.
    let before = fs::read_to_string(out.join("sweep.log"))
        .unwrap()
        .lines()
        .count();
    ok(&swimnet(&["sweep", &sweep, "--out", o, "-q"]));
    let log = fs::read_to_string(out.join("sweep.log")).unwrap();
    let new: Vec<&str> = log.lines().skip(before).collect();
    assert_eq!(
        new.iter()
            .filter(|l| l.ends_with("already completed: skipped"))
            .count(),
        4,
        "{new:?}"
    );
    // A folder of another grid is refused.
    fs::write(
        d.path().join("other.toml"),
        GRID.replace("[0, 25]", "[0, 10]"),
    )
    .unwrap();
    let r = swimnet(&[
        "sweep",
        d.path().join("other.toml").to_str().unwrap(),
        "--out",
        o,
    ]);
    assert_eq!(r.status.code(), Some(1));
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("another grid") && e.contains("case 2"), "{e}");
}

#[test]
fn shards_partition_the_grid_and_run_side_by_side() {
    let d = common::tempdir();
    let sweep = setup(d.path(), GRID);
    let out = d.path().join("out");
    let o = out.to_str().unwrap().to_string();
    // Three shards of four cases at once, as three array tasks would.
    let handles: Vec<_> = (0..3)
        .map(|i| {
            let (s, o) = (sweep.clone(), o.clone());
            std::thread::spawn(move || {
                swimnet(&[
                    "sweep",
                    &s,
                    "--out",
                    &o,
                    "--shard",
                    &format!("{i}/3"),
                    "--threads",
                    "1",
                    "-q",
                ])
            })
        })
        .collect();
    for h in handles {
        ok(&h.join().unwrap());
    }
    let status = ok(&swimnet(&["sweep", "status", &o]));
    assert!(status.starts_with("4 cases: 4 completed"), "{status}");
    for k in 0..4 {
        let id = fs::read_to_string(out.join("manifest.csv"))
            .unwrap()
            .lines()
            .nth(k + 1)
            .unwrap()
            .split(',')
            .nth(1)
            .unwrap()
            .to_string();
        assert_eq!(starts(&out, &id), 1, "case {id} ran once");
    }
    // Three processes appended to one log: every line whole, none run into another.
    let log = fs::read_to_string(out.join("sweep.log")).unwrap();
    for line in log.lines() {
        let whole = line.contains(" cases selected, ")
            || (line.starts_with("00") && line.matches("_stiffness-").count() == 1);
        assert!(whole, "a torn line in sweep.log: {line:?}\n{log}");
    }
    let r = swimnet(&["sweep", &sweep, "--out", &o, "--shard", "3/3"]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("0 ≤ I < N"));
}

#[test]
fn a_killed_sweep_restarted_runs_only_what_is_missing_and_ends_the_same() {
    let d = common::tempdir();
    let sweep = setup(d.path(), GRID);
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    let (ao, bo) = (a.to_str().unwrap(), b.to_str().unwrap());
    ok(&swimnet(&[
        "sweep",
        &sweep,
        "--out",
        ao,
        "--threads",
        "1",
        "-q",
    ]));
    ok(&swimnet(&["collect", ao]));
    // b: case 0, then the whole sweep killed in case 1 (after 9 of its 13 steps, past a checkpoint).
    ok(&swimnet(&[
        "sweep",
        &sweep,
        "--out",
        bo,
        "--case",
        "0",
        "--threads",
        "1",
        "-q",
    ]));
    let r = swimnet(&[
        "sweep",
        &sweep,
        "--out",
        bo,
        "--threads",
        "1",
        "-q",
        "--abort-after-steps",
        "9",
    ]);
    assert!(!r.status.success(), "the sweep should have been killed");
    // Case 0's folder as an older swimnet wrote it: a key added since (with its default)
    // missing from its config.toml. It is still this case, and done.
    let c0 = b.join("runs/000_stiffness-0_dissolution-false/config.toml");
    let text = fs::read_to_string(&c0).unwrap();
    assert!(text.contains("stiff_columns = 16"), "{text}");
    let older: String = text
        .lines()
        .filter(|l| !l.starts_with("stiff_columns"))
        .map(|l| format!("{l}\n"))
        .collect();
    fs::write(&c0, older).unwrap();
    let status = ok(&swimnet(&["sweep", "status", bo]));
    assert!(
        status.contains("2 pending")
            && status.contains("1 killed")
            && status.contains("1 completed"),
        "{status}"
    );
    ok(&swimnet(&[
        "sweep",
        &sweep,
        "--out",
        bo,
        "--threads",
        "1",
        "-q",
    ]));
    let log = fs::read_to_string(b.join("sweep.log")).unwrap();
    assert!(
        log.contains("000_stiffness-0_dissolution-false already completed: skipped"),
        "{log}"
    );
    assert!(
        log.contains("001_stiffness-0_dissolution-true resumes from its checkpoint"),
        "{log}"
    );
    assert_eq!(starts(&b, "000_stiffness-0_dissolution-false"), 1);
    assert_eq!(starts(&b, "002_stiffness-25_dissolution-false"), 1);
    ok(&swimnet(&["collect", bo]));
    assert_eq!(table(&a), table(&b), "the collected tables differ");
}

#[test]
fn failed_cases_are_reported_and_retried_only_when_asked() {
    let d = common::tempdir();
    // h_min = 0.01 s: the first step cannot be taken; the case fails with the integrator's message.
    let sweep = setup(
        d.path(),
        "base = \"base.toml\"\n[grid]\n\"run.ode.h_min\" = [1e-9, 0.01]\n",
    );
    let out = d.path().join("out");
    let o = out.to_str().unwrap();
    let r = swimnet(&["sweep", &sweep, "--out", o, "--threads", "1", "-q"]);
    assert_eq!(r.status.code(), Some(1));
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        e.contains("1 of the 2 selected cases failed")
            && e.contains("001_h_min-0.01")
            && e.contains("h_min"),
        "{e}"
    );
    let status = ok(&swimnet(&["sweep", "status", o]));
    assert!(
        status.contains("1 completed, 1 failed") && status.contains("below h_min"),
        "{status}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&ok(&swimnet(&["sweep", "status", o, "--json"]))).unwrap();
    assert_eq!(json["counts"]["failed"], 1);
    assert_eq!(json["failed"][0]["index"], 1);
    // Again without --retry-failed: not run, still reported.
    let r = swimnet(&["sweep", &sweep, "--out", o, "--threads", "1"]);
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("pass --retry-failed"));
    assert_eq!(starts(&out, "001_h_min-0.01"), 1);
    let r = swimnet(&[
        "sweep",
        &sweep,
        "--out",
        o,
        "--threads",
        "1",
        "--retry-failed",
        "-q",
    ]);
    assert_eq!(r.status.code(), Some(1));
    assert_eq!(starts(&out, "001_h_min-0.01"), 2, "retried once when asked");
}

#[test]
fn a_case_claimed_by_a_live_process_is_left_alone() {
    let d = common::tempdir();
    let sweep = setup(d.path(), GRID);
    let out = d.path().join("out");
    let o = out.to_str().unwrap();
    let case = out.join("runs/002_stiffness-25_dissolution-false");
    fs::create_dir_all(&case).unwrap();
    // This test's own process is alive: its pid in the lock stands for another sweep.
    let host = fs::read_to_string("/etc/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "unknown-host".into());
    fs::write(
        case.join(".swimnet-lock"),
        format!("{} {host}\n", std::process::id()),
    )
    .unwrap();
    let r = swimnet(&["sweep", &sweep, "--out", o, "--case", "2", "--threads", "1"]);
    ok(&r);
    assert!(String::from_utf8_lossy(&r.stderr).contains("claimed by another swimnet process"));
    assert!(
        !case.join("timeseries.csv").exists(),
        "the claimed case was not run"
    );
    let status = ok(&swimnet(&["sweep", "status", o]));
    assert!(
        status.contains("1 running") && status.contains("3 pending"),
        "{status}"
    );
}

#[test]
fn the_slurm_script_runs_one_case_by_hand() {
    let d = common::tempdir();
    let sweep = setup(d.path(), GRID);
    let out = d.path().join("out");
    let o = out.to_str().unwrap();
    let text = ok(&swimnet(&[
        "sweep",
        &sweep,
        "--out",
        o,
        "--slurm",
        "--partition",
        "short",
        "--time",
        "1-00:00:00",
        "--gpus",
        "1",
    ]));
    assert!(text.contains("4 array tasks"), "{text}");
    let script = fs::read_to_string(out.join("swimnet.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=0-3",
        "#SBATCH --partition=short",
        "#SBATCH --time=1-00:00:00",
        "#SBATCH --gres=gpu:1",
        "#SBATCH --cpus-per-task=2",
    ] {
        assert!(
            script.lines().any(|l| l == line),
            "{line} missing:\n{script}"
        );
    }
    assert!(
        out.join("slurm").is_dir(),
        "the tasks' output folder exists"
    );
    // The script as one array task would run it (SBATCH lines are comments to bash).
    let r = std::process::Command::new("bash")
        .arg(out.join("swimnet.sbatch"))
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_CPUS_PER_TASK", "1")
        .output()
        .unwrap();
    ok(&r);
    let manifest = fs::read_to_string(out.join("manifest.csv")).unwrap();
    let status: Vec<&str> = manifest
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(4).unwrap())
        .collect();
    assert_eq!(status, ["pending", "pending", "completed", "pending"]);
    // Output into a pipe closed early (`| head`): a quiet end, not a panic.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_swimnet"))
        .args(["sweep", "status", o])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let r = child.wait_with_output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!String::from_utf8_lossy(&r.stderr).contains("panicked"));
    let r = swimnet(&["sweep", &sweep, "--out", o, "--slurm", "--time", "4h"]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("04:00:00"));
    let r = swimnet(&["sweep", &sweep, "--out", o, "--case", "4"]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("numbered 0 to 3"));
}

#[test]
fn bad_sweep_files_are_named() {
    let d = common::tempdir();
    let out = d.path().join("out");
    for (text, want) in [
        ("base = \"base.toml\"\n", "no [grid]"),
        ("base = \"base.toml\"\n[grid]\n\"network.stiffness\" = []\n", "at least one value"),
        ("base = \"base.toml\"\n[grid]\n\"network.stifness\" = [1]\n", "stifness"),
        ("base = \"base.toml\"\n[set]\n\"network.stiffness\" = 1\n[grid]\n\"network.stiffness\" = [1, 2]\n", "same config value"),
    ] {
        let sweep = setup(d.path(), text);
        let r = swimnet(&["sweep", &sweep, "--out", out.to_str().unwrap()]);
        assert_eq!(r.status.code(), Some(1), "{text}");
        let e = String::from_utf8_lossy(&r.stderr);
        assert!(e.contains("sweep.toml") && e.contains(want), "{text}: {e}");
        assert!(!out.exists(), "nothing written for a bad sweep file");
    }
    let r = swimnet(&["sweep", "status", d.path().to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("no manifest.csv"));
}

//! Node–body contact (SPEC §5), event-located dissolution (SPEC §6) and the swimmer's aim:
//! runs through contact record their penetration and stay within the limits, a node past the
//! stop depth ends the run with a diagnosis and every output kept, and a link is destroyed at
//! the time its segment meets the dissolution sphere.

mod common;

use common::swimnet;
use glam::DVec3;
use std::fs;
use std::path::Path;
use swimnet::network::dissolution::MeetingWork;
use swimnet::network::{Links, Network};
use swimnet::ode::{Integrator, OdeOptions, Rhs};

const RS: f64 = 0.6204;

/// A coarse swimmer aimed straight at a node of a stiff (E = 100 mPa) 2 × 4 × 4 Hookean
/// lattice: the axis goes through the line of nodes at (·, s/2, s/2), the first of them
/// 0.01 μm ahead of the body's surface, so that the body pushes it within 20 ms.
fn aimed_config(extra: &str) -> String {
    let s = 2.0 * RS;
    format!(
        r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16

[network]
nodes = [2, 4, 4]
stiffness = 100.0
viscosity = inf
gap = 0.01

[start]
position = [0.0, {h}, {h}]

[run]
t_end = 0.03
output_interval = 0.001
vtk_interval = 0.0
checkpoint_interval = 0.01
backend = "cpu"

[run.ode]
rtol = 1e-5
atol = 1e-7
{extra}
"#,
        h = 0.5 * s
    )
}

fn run_case(dir: &Path, text: &str) -> (std::process::Output, std::path::PathBuf) {
    let cfg = dir.join("case.toml");
    fs::write(&cfg, text).unwrap();
    let out_dir = dir.join("run");
    let out = swimnet(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "-q",
    ]);
    (out, out_dir)
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The `penetration_um` column of a time series.
fn penetration_column(dir: &Path) -> Vec<f64> {
    let ts = fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = ts.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "penetration_um").unwrap();
    lines
        .map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap())
        .collect()
}

fn delta() -> f64 {
    0.1 * RS / 2000f64.ln()
}

#[test]
fn a_swimmer_aimed_at_a_node_runs_through_contact_within_the_limits() {
    let d = common::tempdir();
    let (out, dir) = run_case(d.path(), &aimed_config(""));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&dir);
    assert_eq!(s["status"], "completed");
    let deepest = s["max_penetration_um"].as_f64().unwrap();
    let stop = 10.0 * delta();
    eprintln!(
        "aimed at a node: deepest penetration {deepest:.3e} μm ({:.3} δ) of node {} at t = {} s; {} steps rejected for contact, {} accepted",
        deepest / delta(),
        s["max_penetration_node"],
        s["max_penetration_time_s"],
        s["steps_rejected_contact"],
        s["steps_accepted"]
    );
    assert!(deepest > 0.0, "the body must have pushed a node: {s}");
    assert!(deepest < stop, "{deepest} μm past the stop depth {stop}");
    assert!(s["max_penetration_node"].is_u64());
    let col = penetration_column(&dir);
    assert!(col.iter().all(|&p| (0.0..stop).contains(&p)), "{col:?}");
    assert!(col.iter().all(|&p| p <= deepest));
}

#[test]
fn a_node_past_the_stop_depth_ends_the_run_and_keeps_its_outputs() {
    // The same contact with limits that it exceeds: retries off (retry_depth = inf; a finite
    // one past the stop depth is refused) and a stop depth of a thousandth of δ (the contact
    // reaches ~0.004 δ).
    let d = common::tempdir();
    let text = aimed_config("").replace(
        "gap = 0.01\n",
        "gap = 0.01\n\n[network.contact]\nretry_depth = inf\nstop_depth = 0.001\n",
    );
    let (out, dir) = run_case(d.path(), &text);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("entered the body"), "{err}");
    assert!(err.contains("network.contact.stop_depth"), "{err}");
    let s = summary(&dir);
    assert_eq!(s["status"], "failed");
    assert!(s["message"].as_str().unwrap().contains("entered the body"));
    // Every row up to the failure is there: complete lines, the last one shortly before the
    // failure (the rows inside the failing step are not written).
    let t_fail = s["t_s"].as_f64().unwrap();
    assert!(t_fail > 0.0 && t_fail < 0.03, "{t_fail}");
    let ts = fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let times: Vec<f64> = ts
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(times.len() >= 2, "{ts}");
    for (k, t) in times.iter().enumerate() {
        assert!((t - 0.001 * k as f64).abs() < 1e-12, "row {k} at {t}");
    }
    let last = *times.last().unwrap();
    assert!(
        last <= t_fail && t_fail - last < 0.005,
        "last row {last}, failure {t_fail}"
    );
    assert!(ts.ends_with('\n'));
    assert!(fs::read_to_string(dir.join("run.log"))
        .unwrap()
        .contains("failed"));
}

/// Two nodes joined by one link, moving on known paths: y_a = (2 cos t, −1, 0),
/// y_b = (2 cos t, 1, 0) (the state is integrated from their velocities), the centre fixed
/// at the origin. The link's segment is then at distance 2 cos t from the centre, so it meets
/// the ball of radius r at t* = acos(r/2).
struct Closing;
impl Rhs for Closing {
    fn eval(&mut self, t: f64, _y: &[f64], dy: &mut [f64]) -> swimnet::Result<()> {
        dy.fill(0.0);
        dy[0] = -2.0 * t.sin();
        dy[3] = -2.0 * t.sin();
        Ok(())
    }
}

#[test]
fn event_location_finds_the_time_a_segment_meets_the_sphere() {
    let net = Network::new(
        vec![DVec3::new(2.0, -1.0, 0.0), DVec3::new(2.0, 1.0, 0.0)],
        vec![false, false],
        Links {
            i: vec![0],
            j: vec![1],
            stiffness: vec![1.0],
            viscosity: vec![f64::INFINITY],
            rest_length0: vec![2.0],
            rest_length: vec![2.0],
            intact: vec![true],
        },
    );
    for (radius, rtol) in [(0.9, 1e-6), (1.3, 1e-9), (1.9, 1e-12)] {
        let exact = (radius / 2.0f64).acos();
        let mut ig = Integrator::new(
            6,
            OdeOptions {
                rtol,
                atol: rtol,
                ..OdeOptions::default()
            },
        );
        let (mut t, mut y) = (0.0, vec![2.0, -1.0, 0.0, 2.0, 1.0, 0.0]);
        let mut meeting = MeetingWork::default();
        let mut found = None;
        let mut steps = 0;
        while found.is_none() && t < 2.0 {
            let t0 = t;
            ig.step(&mut Closing, &mut t, &mut y, 2.0).unwrap();
            steps += 1;
            let mut state = vec![0.0; 6];
            found = net.first_meeting(t0, t, radius, 4, &mut meeting, |s, pos| {
                assert!(ig.interpolate(s, &mut state));
                pos.clear();
                pos.push(DVec3::new(state[0], state[1], state[2]));
                pos.push(DVec3::new(state[3], state[4], state[5]));
                DVec3::ZERO
            });
            if let Some(te) = found {
                // Inside the step that crossed, strictly (the step did not end on it).
                assert!(te > t0 && te <= t, "{t0} {te} {t}");
            }
        }
        let te = found.expect("the link meets the sphere");
        eprintln!(
            "radius {radius}, rtol {rtol:.0e}: met at {te:.12} s, exact {exact:.12} s, error {:.2e} s, {steps} steps",
            (te - exact).abs()
        );
        // The continuous extension is accurate to the tolerance; the bisection to 2⁻⁴⁸.
        assert!((te - exact).abs() <= 20.0 * rtol + 1e-11, "{te} vs {exact}");
    }
}

#[test]
fn dissolution_events_are_located_inside_steps() {
    // A run with dissolution at two tolerances, 100× apart: the events are located inside
    // steps, so the first link goes at the same time in both (to the looser tolerance), not
    // at whichever step end comes first after it (steps here are ~1 ms), and the same links go.
    let d = common::tempdir();
    // Pore-centred and 0.25 μm from the first layer: the sphere reaches its links at ~10 ms.
    let times = |rtol: &str, sub: &str| {
        let text = aimed_config("")
            .replace("gap = 0.01\n", "gap = 0.25\ndissolution = true\n")
            .replace(
                "position = [0.0, 0.6204, 0.6204]",
                "position = [0.0, 0.0, 0.0]",
            )
            .replace("rtol = 1e-5", rtol)
            .replace("t_end = 0.03", "t_end = 0.02");
        let dir = d.path().join(sub);
        fs::create_dir_all(&dir).unwrap();
        let (out, run) = run_case(&dir, &text);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let log = fs::read_to_string(run.join("run.log")).unwrap();
        log.lines()
            .filter(|l| l.contains("links dissolved"))
            .map(|l| {
                let t = l.split("t = ").nth(1).unwrap().split(' ').next().unwrap();
                let n: usize = l
                    .split(": ")
                    .nth(1)
                    .unwrap()
                    .split(' ')
                    .next()
                    .unwrap()
                    .parse()
                    .unwrap();
                (t.parse::<f64>().unwrap(), n)
            })
            .collect::<Vec<_>>()
    };
    let loose = times("rtol = 1e-5", "loose");
    let tight = times("rtol = 1e-7", "tight");
    eprintln!("events at rtol 1e-5: {loose:?}\nevents at rtol 1e-7: {tight:?}");
    assert!(!loose.is_empty(), "the sphere must reach some links");
    // The first event at the same time in both runs, and after the start.
    assert!(loose[0].0 > 0.005, "{loose:?}");
    assert!(
        (loose[0].0 - tight[0].0).abs() < 1e-5,
        "first event at {} s vs {} s",
        loose[0].0,
        tight[0].0
    );
    let total = |v: &[(f64, usize)]| v.iter().map(|e| e.1).sum::<usize>();
    assert_eq!(total(&loose), total(&tight), "{loose:?} vs {tight:?}");
}

#[test]
fn the_start_position_and_direction_are_used() {
    // A swimmer started off the origin and turned: its first row is there.
    let d = common::tempdir();
    let text = r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16

[network]
enabled = false

[start]
position = [1.0, 2.0, -3.0]
direction = [0.0, 0.0, 2.0]

[run]
t_end = 0.004
output_interval = 0.002
vtk_interval = 0.0
checkpoint_interval = 0.0
backend = "cpu"
"#;
    let (out, dir) = run_case(d.path(), text);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ts = fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let rows: Vec<Vec<f64>> = ts
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // t, x, y, z, qw, qx, qy, qz: at t = 0 the body is at the start, its x axis along +z.
    assert_eq!(&rows[0][1..4], &[1.0, 2.0, -3.0]);
    let q = glam::DQuat::from_xyzw(rows[0][5], rows[0][6], rows[0][7], rows[0][4]);
    assert!((q * DVec3::X - DVec3::Z).length() < 1e-9, "{q}");
    // It swims along its axis (+z), at the Newtonian speed (no network).
    let last = rows.last().unwrap();
    let moved = DVec3::new(last[1] - 1.0, last[2] - 2.0, last[3] + 3.0);
    assert!(moved.z > 0.9 * moved.length(), "{moved}");
}

/// The column `name` of a time series.
fn column(dir: &Path, name: &str) -> Vec<f64> {
    let ts = fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = ts.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap())
        .collect()
}

/// The linearly implicit mode (`run.ode.method = "auto"`) in the aimed contact takes
/// W-method steps and agrees with a dopri5 run at a tolerance 10⁴ times tighter: the body
/// centre's path and the pushed node's penetration, row by row.
#[test]
fn the_stiff_mode_agrees_with_a_tight_reference_in_contact() {
    let d = common::tempdir();
    let run = |sub: &str, extra: &str, rtol: &str| {
        let dir = d.path().join(sub);
        fs::create_dir_all(&dir).unwrap();
        let text = aimed_config(extra)
            .replace("rtol = 1e-5", rtol)
            .replace("atol = 1e-7", "atol = 1e-9");
        let (out, run_dir) = run_case(&dir, &text);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        run_dir
    };
    let stiff = run("auto", "method = \"auto\"", "rtol = 1e-5");
    let reference = run("ref", "method = \"dopri5\"", "rtol = 1e-9");
    let s = summary(&stiff);
    let r = summary(&reference);
    eprintln!(
        "auto at 1e-5: {} steps ({} W-method), {} rejected, {} RHS; dopri5 at 1e-9: {} steps, {} RHS",
        s["steps_accepted"], s["steps_stiff"], s["steps_rejected"], s["rhs_evaluations"],
        r["steps_accepted"], r["rhs_evaluations"]
    );
    assert!(s["steps_stiff"].as_u64().unwrap() > 0, "{s}");
    let (xs, xr) = (column(&stiff, "x_um"), column(&reference, "x_um"));
    assert_eq!(xs.len(), xr.len());
    let dx = xs
        .iter()
        .zip(&xr)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let travelled = xr.last().unwrap() - xr[0];
    let (ps, pr) = (penetration_column(&stiff), penetration_column(&reference));
    let dp = ps
        .iter()
        .zip(&pr)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    eprintln!("max |Δx| {dx:.3e} μm of {travelled:.3e} travelled; max |Δ penetration| {dp:.3e} μm");
    assert!(dx <= 1e-4 * travelled.abs().max(1.0), "{dx}");
    assert!(dp <= 0.05 * delta(), "{dp}");
}

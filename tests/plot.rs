//! Figures from real run output: the files are valid PNGs of the stated size (and SVGs), and
//! the series drawn are the values in the run's files, read here independently of the crate's
//! readers.

mod common;

use common::{ok, swimnet};
use std::fs;
use std::path::Path;

use swimnet::plot::{compare, run, sweep, Figure};

const BASE: &str = r#"
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16

[network]
nodes = [2, 4, 4]
viscosity = 1.0
dissolution = true

[run]
t_end = 0.03
output_interval = 0.003
vtk_interval = 0.01
checkpoint_interval = 0.01
backend = "cpu"

[run.ode]
rtol = 1e-5
atol = 1e-7
"#;

/// A column of a CSV file, by header name.
fn column(path: &Path, name: &str) -> Vec<f64> {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let c = head
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines
        .map(|l| l.split(',').nth(c).unwrap().parse().unwrap())
        .collect()
}

/// Decode a PNG: its size, and whether it has more than one colour.
fn png_info(path: &Path) -> (u32, u32, bool) {
    let decoder = png::Decoder::new(std::io::BufReader::new(fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let px = &buf[..info.buffer_size()];
    let varied = px.chunks(3).any(|c| c != &px[..3]);
    (info.width, info.height, varied)
}

fn check_files(fig: &Figure, dir: &Path) {
    let (w, h, varied) = png_info(&dir.join(format!("{}.png", fig.name)));
    assert_eq!((w, h), fig.size, "{}.png has the stated size", fig.name);
    assert!(varied, "{}.png is not blank", fig.name);
    let svg = fs::read_to_string(dir.join(format!("{}.svg", fig.name))).unwrap();
    assert!(
        svg.contains("<svg") && svg.contains("</svg>"),
        "{}.svg",
        fig.name
    );
}

#[test]
fn a_run_is_plotted_from_its_files() {
    let d = common::tempdir();
    let cfg = d.path().join("case.toml");
    fs::write(&cfg, BASE).unwrap();
    let dir = d.path().join("run");
    ok(&swimnet(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "-q",
    ]));
    let out = d.path().join("plots");
    fs::create_dir_all(&out).unwrap();
    let w = run::plot_run(
        &dir,
        &out,
        &run::RunPlotOptions {
            times: Some(vec![0.0, 0.031]),
        },
    )
    .unwrap();
    let ts = dir.join("timeseries.csv");
    let t = column(&ts, "t_s");
    assert_eq!(t.len(), 11);
    let speed = w.figures.iter().find(|f| f.name == "speed").unwrap();
    for (panel, col) in [
        ("speed", "speed_norm"),
        ("motor frequency", "motor_norm"),
        ("efficiency", "efficiency_norm"),
    ] {
        let s = speed.panel(panel).unwrap().series(col).unwrap();
        assert_eq!(s.x, t, "{panel}: x is t_s");
        assert_eq!(s.y, column(&ts, col), "{panel}: y is {col}");
    }
    let energy = w.figures.iter().find(|f| f.name == "energy").unwrap();
    assert_eq!(
        energy
            .panel("elastic energy")
            .unwrap()
            .series("pe_fN_um")
            .unwrap()
            .y,
        column(&ts, "pe_fN_um")
    );
    assert_eq!(
        energy
            .panel("largest stretch")
            .unwrap()
            .series("max_stretch")
            .unwrap()
            .y,
        column(&ts, "max_stretch")
    );
    // The phases shaded are where `location` says: every row inside a band has its code.
    let loc = column(&ts, "location");
    for b in &speed.panels[0].bands {
        for (ti, li) in t.iter().zip(&loc) {
            if *ti >= b.x0 && *ti < b.x1 {
                assert_eq!(
                    *li as usize,
                    b.color + 1,
                    "t = {ti} in the band {}",
                    b.label
                );
            }
        }
    }
    for f in &w.figures {
        check_files(f, &out);
    }
    // Views at the snapshots nearest 0 and 0.031 s (the first and the last, t = 0.03).
    assert_eq!(w.views.len(), 2);
    assert_eq!((w.views[0].t, w.views[1].t), (0.0, 0.03));
    let destroyed = column(&ts, "links_destroyed");
    assert!(
        destroyed[0] > 0.0,
        "the dissolution sphere takes links at t = 0 (a test of the dashed links)"
    );
    assert_eq!(
        w.views[0].links_destroyed, destroyed[0] as usize,
        "destroyed links drawn = the time series' count"
    );
    assert_eq!(
        w.views[1].links_destroyed,
        *destroyed.last().unwrap() as usize
    );
    let links = w.views[0].links_intact + w.views[0].links_destroyed;
    assert_eq!(w.views[1].links_intact + w.views[1].links_destroyed, links);
    let (vw, vh, varied) = png_info(&out.join("views.png"));
    assert!(varied && vw == 1200 && vh == 330 * 2 + 60);
    // Through the command line: the same files, listed.
    let r = swimnet(&["plot", dir.to_str().unwrap()]);
    ok(&r);
    let listed = String::from_utf8_lossy(&r.stdout);
    for f in ["speed.png", "speed.svg", "energy.png", "views.png"] {
        assert!(
            dir.join("plots").join(f).exists() && listed.contains(f),
            "{f}"
        );
    }
    let r = swimnet(&["plot", dir.to_str().unwrap(), "--times=-1,0.01"]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("--times"));
    // A time after the run's last snapshot is refused, not drawn as the last one.
    let r = swimnet(&["plot", dir.to_str().unwrap(), "--times", "99"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--times") && err.contains("99") && err.contains("outside the run"),
        "{err}"
    );
}

#[test]
fn runs_are_compared_and_a_sweep_is_plotted_from_its_summaries() {
    let d = common::tempdir();
    fs::write(d.path().join("base.toml"), BASE).unwrap();
    let sweep_file = d.path().join("sweep.toml");
    fs::write(
        &sweep_file,
        "base = \"base.toml\"\n[grid]\n\"network.viscosity\" = [1.0, inf]\n\"network.dissolution\" = [false, true]\n\"network.stiffness\" = [2.5, 100]\n",
    )
    .unwrap();
    let sw = d.path().join("sweep");
    ok(&swimnet(&[
        "sweep",
        sweep_file.to_str().unwrap(),
        "--out",
        sw.to_str().unwrap(),
        "--jobs",
        "2",
        "--threads",
        "1",
        "-q",
    ]));
    // Two runs that differ in η: labelled by it, x(t) as in their files.
    let (a, b) = (
        sw.join("runs/000_viscosity-1_dissolution-false_stiffness-2.5"),
        sw.join("runs/004_viscosity-inf_dissolution-false_stiffness-2.5"),
    );
    let out = d.path().join("cmp");
    fs::create_dir_all(&out).unwrap();
    let w = compare::plot_compare(&[a.clone(), b.clone()], &out).unwrap();
    let p = &w.figures[0].panels[0];
    assert_eq!(p.series[0].label, "viscosity = 1");
    assert_eq!(p.series[1].label, "viscosity = inf");
    assert_eq!(p.series[0].y, column(&a.join("timeseries.csv"), "x_um"));
    assert_eq!(p.series[1].x, column(&b.join("timeseries.csv"), "t_s"));
    check_files(&w.figures[0], &out);
    // The sweep: E on x, one curve per η, dissolution off and on side by side.
    let out = d.path().join("splots");
    fs::create_dir_all(&out).unwrap();
    let w = sweep::plot_sweep(&sw, &out).unwrap();
    let fig = w.figures.iter().find(|f| f.name == "sweep_speed").unwrap();
    assert_eq!((fig.rows, fig.cols), (4, 2));
    let p = fig.panel("mean speed, dissolution = true").unwrap();
    assert!(p.log_x, "E spans 40×: log axis");
    let s = p.series("η = ∞ mPa·s").unwrap();
    assert_eq!(s.x, vec![2.5, 100.0]);
    for (e, y) in s.x.iter().zip(&s.y) {
        let id = format!(
            "{}_viscosity-inf_dissolution-true_stiffness-{e}",
            if *e == 2.5 { "006" } else { "007" }
        );
        let summary: serde_json::Value = serde_json::from_str(
            &fs::read_to_string(sw.join("runs").join(&id).join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(*y, summary["mean_speed_norm"].as_f64().unwrap(), "{id}");
    }
    let links = w.figures.iter().find(|f| f.name == "sweep_links").unwrap();
    let s = links
        .panel("links destroyed, dissolution = false")
        .unwrap()
        .series("η = 1 mPa·s")
        .unwrap();
    assert_eq!(s.y, vec![0.0, 0.0], "no links go without dissolution");
    // The time to leave the network: these short cases never do (a gap in every curve).
    let left = w
        .figures
        .iter()
        .find(|f| f.name == "sweep_left_network")
        .unwrap();
    assert!(left
        .panels
        .iter()
        .flat_map(|p| &p.series)
        .all(|s| s.y.iter().all(|y| y.is_nan())));
    for f in &w.figures {
        check_files(f, &out);
    }
    // The collected table alone, moved away from its folder, gives the same figures.
    ok(&swimnet(&["collect", sw.to_str().unwrap()]));
    let lone = d.path().join("elsewhere");
    fs::create_dir_all(&lone).unwrap();
    fs::copy(sw.join("summary.csv"), lone.join("summary.csv")).unwrap();
    let out2 = d.path().join("tplots");
    fs::create_dir_all(&out2).unwrap();
    let w2 = sweep::plot_table(&lone.join("summary.csv"), &out2).unwrap();
    assert_eq!(w2.figures.len(), w.figures.len());
    for (a, b) in w.figures.iter().zip(&w2.figures) {
        assert_eq!(a.name, b.name);
        for (pa, pb) in a.panels.iter().zip(&b.panels) {
            assert_eq!(pa.title, pb.title);
            for (sa, sb) in pa.series.iter().zip(&pb.series) {
                // (NaN marks a case without the quantity: compared by its bits.)
                let bits = |y: &[f64]| y.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!((&sa.label, &sa.x), (&sb.label, &sb.x));
                assert_eq!(bits(&sa.y), bits(&sb.y), "{}", sa.label);
            }
        }
        check_files(b, &out2);
    }
    // A file that is not a collected table is refused with its name.
    fs::write(lone.join("bad.csv"), "a,b\n1,2\n").unwrap();
    let e = sweep::plot_table(&lone.join("bad.csv"), &out2)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.csv") && e.contains("id"), "{e}");
}

/// A GIF's frames: (count, logical width, height, each frame's delay in 1/100 s).
fn gif_info(path: &Path) -> (usize, u16, u16, Vec<u16>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::Indexed);
    let mut d = opts.read_info(fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width(), d.height());
    let mut delays = Vec::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!((f.width, f.height), (w, h), "every frame fills the picture");
        let distinct = f
            .buffer
            .iter()
            .collect::<std::collections::BTreeSet<_>>()
            .len();
        assert!(distinct > 3, "a frame is drawn, not blank");
        delays.push(f.delay);
    }
    (delays.len(), w, h, delays)
}

#[test]
fn a_run_is_animated_one_frame_per_snapshot_and_bad_arguments_are_refused() {
    let d = common::tempdir();
    let cfg = d.path().join("case.toml");
    fs::write(&cfg, BASE).unwrap();
    let dir = d.path().join("run");
    ok(&swimnet(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "-q",
    ]));
    let r = dir.to_str().unwrap();
    let snaps = fs::read_dir(dir.join("vtk"))
        .unwrap()
        .filter(|e| {
            let name = e.as_ref().unwrap().file_name();
            name.to_string_lossy().starts_with("swimmer_")
        })
        .count();
    assert_eq!(snaps, 4, "t = 0, 0.01, 0.02, 0.03");
    let gif = d.path().join("a.gif");
    let frames = d.path().join("frames");
    let files = ok(&swimnet(&[
        "animate",
        r,
        "--out",
        gif.to_str().unwrap(),
        "--views",
        "side,front,3d",
        "--fps",
        "5",
        "--width",
        "800",
        "--frames",
        frames.to_str().unwrap(),
        "--no-mp4",
        "-q",
    ]));
    assert_eq!(files.trim(), gif.to_str().unwrap());
    let (n, w, h, delays) = gif_info(&gif);
    assert_eq!(n, snaps);
    assert_eq!(w, 800);
    assert!(h > 300);
    assert!(delays.iter().all(|&x| x == 20), "5 fps: {delays:?}");
    for id in 0..snaps {
        let (pw, ph, varied) = png_info(&frames.join(format!("frame_{id:05}.png")));
        assert_eq!((pw, ph), (w as u32, h as u32));
        assert!(varied);
    }
    // A range: the snapshots in it.
    ok(&swimnet(&[
        "animate",
        r,
        "--out",
        gif.to_str().unwrap(),
        "--from",
        "0.01",
        "--to",
        "0.02",
        "--no-mp4",
        "-q",
    ]));
    assert_eq!(gif_info(&gif).0, 2);

    let bad = |args: &[&str], want: &[&str]| {
        let mut all = vec!["animate", r];
        all.extend_from_slice(args);
        let out = swimnet(&all);
        assert!(!out.status.success(), "{all:?} should fail");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(!e.contains("panicked"), "{e}");
        for w in want {
            assert!(e.contains(w), "{all:?}: {e}");
        }
    };
    bad(&["--fps", "0"], &["--fps"]);
    bad(&["--views", "top"], &["--views", "side, front or 3d"]);
    bad(&["--from", "5"], &["--from", "outside the run's snapshots"]);
    bad(&["--from", "0.02", "--to", "0.01"], &["--from", "after"]);
    bad(&["--out", "x.png"], &["--out", ".gif"]);
    bad(&["--width", "10"], &["--width"]);
    let e = swimnet(&["animate", d.path().to_str().unwrap()]);
    assert!(!e.status.success());
}

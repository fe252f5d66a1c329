//! The figures of one run: `speed` (normalized speed, motor frequency, efficiency against t),
//! `energy` (PE and the maximum relative stretch against t), both with the phases of the
//! traverse shaded from the `location` column; `views` (side x–z and front y–z views of
//! swimmer and network at chosen snapshot times, links coloured by stretch, destroyed links
//! dashed).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::draw::{register_font, FAMILY};
use super::{draw_error, Band, Figure, Panel, Series, Written};
use crate::error::{Error, Result};
use crate::mesh::vtk::{VtuData, VTK_LINE, VTK_QUADRATIC_TRIANGLE};
use crate::output::snapshots::Snapshots;
use crate::output::RunDir;
use crate::sim::metrics::Row;

/// How to plot a run.
#[derive(Clone, Debug, Default)]
pub struct RunPlotOptions {
    /// Times of the views (the nearest snapshot of each); None: four snapshots spread over the run.
    pub times: Option<Vec<f64>>,
}

/// The phases of `location` (docs/model.md): code, label.
const PHASES: [(u8, &str); 4] = [
    (1, "body in, flagellum not"),
    (2, "both in"),
    (3, "flagellum only"),
    (4, "swimmer out"),
];

/// Shaded intervals of the phases, from the rows' `location`.
pub(crate) fn phase_bands(rows: &[Row]) -> Vec<Band> {
    let mut bands: Vec<Band> = Vec::new();
    for w in rows.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let Some(k) = PHASES.iter().position(|(c, _)| *c == a.location) else {
            continue;
        };
        match bands.last_mut() {
            Some(last) if last.color == k && last.x1 == a.t => last.x1 = b.t,
            _ => bands.push(Band {
                x0: a.t,
                x1: b.t,
                label: PHASES[k].1.into(),
                color: k,
            }),
        }
    }
    bands
}

fn line(label: &str, rows: &[Row], f: impl Fn(&Row) -> f64, color: usize) -> Series {
    Series {
        label: label.into(),
        x: rows.iter().map(|r| r.t).collect(),
        y: rows.iter().map(f).collect(),
        color,
        dashed: false,
        markers: false,
    }
}

/// The time-series figures of a run's rows.
pub(crate) fn timeseries_figures(rows: &[Row], title: &str) -> Vec<Figure> {
    let bands = phase_bands(rows);
    let panel = |t: &str, y: &str, s: Series, reference: Option<f64>| {
        let mut p = Panel::new(t, "t (s)", y);
        p.series.push(s);
        p.bands = bands.clone();
        p.reference_y = reference;
        p
    };
    let speed = Figure {
        name: "speed".into(),
        title: format!("{title}: speed, motor frequency, efficiency (÷ Newtonian)"),
        rows: 3,
        cols: 1,
        panels: vec![
            panel(
                "speed",
                "U / U_N",
                line("speed_norm", rows, |r| r.speed_norm, 0),
                Some(1.0),
            ),
            panel(
                "motor frequency",
                "f_M / f_M,N",
                line("motor_norm", rows, |r| r.motor_norm, 1),
                Some(1.0),
            ),
            panel(
                "efficiency",
                "ψ / ψ_N",
                line("efficiency_norm", rows, |r| r.efficiency_norm, 2),
                Some(1.0),
            ),
        ],
        size: (1000, 1100),
    };
    let energy = Figure {
        name: "energy".into(),
        title: format!("{title}: network energy and stretch"),
        rows: 2,
        cols: 1,
        panels: vec![
            panel(
                "elastic energy",
                "PE (fN·μm)",
                line("pe_fN_um", rows, |r| r.pe, 0),
                None,
            ),
            panel(
                "largest stretch",
                "max |y_j − y_i| / ℓ0",
                line("max_stretch", rows, |r| r.max_stretch, 1),
                Some(1.0),
            ),
        ],
        size: (1000, 800),
    };
    vec![speed, energy]
}

/// One row of the views figure: what was drawn at one snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct Views {
    /// The snapshot's time and id.
    pub t: f64,
    pub id: String,
    pub links_intact: usize,
    pub links_destroyed: usize,
    pub swimmer_triangles: usize,
    /// Smallest and largest stretch of the intact links.
    pub stretch_range: (f64, f64),
}

/// A stretch as a colour: blue compressed, grey at rest length, red stretched (saturating at
/// ±25 %).
pub(crate) fn stretch_colour(s: f64) -> RGBColor {
    let t = ((s - 1.0) / 0.25).clamp(-1.0, 1.0);
    let mix = |a: u8, b: u8, f: f64| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    let grey = (150u8, 150u8, 150u8);
    if t >= 0.0 {
        RGBColor(mix(grey.0, 200, t), mix(grey.1, 20, t), mix(grey.2, 20, t))
    } else {
        RGBColor(
            mix(grey.0, 20, -t),
            mix(grey.1, 60, -t),
            mix(grey.2, 210, -t),
        )
    }
}

struct Snapshot {
    t: f64,
    swimmer: VtuData,
    network: VtuData,
    /// Node positions of the run's first snapshot, where destroyed links are drawn (their
    /// nodes, freed, drift with the flow and would draw lines across the picture).
    initial: std::sync::Arc<Vec<glam::DVec3>>,
}

/// The views figure (`views.png`, `views.svg`) of the snapshots at `picked`.
pub fn views(
    run: &RunDir,
    picked: &[(f64, String)],
    out: &Path,
    title: &str,
) -> Result<(Vec<Views>, Vec<std::path::PathBuf>)> {
    let mut snaps = Vec::new();
    let first = run.snapshots()?.list.first().map(|(_, id)| id.clone());
    let initial = match &first {
        Some(id) => {
            std::sync::Arc::new(VtuData::read(&run.file(&Snapshots::file("network", id)))?.points)
        }
        None => std::sync::Arc::new(Vec::new()),
    };
    let mut report = Vec::new();
    for (t, id) in picked {
        let swimmer = VtuData::read(&run.file(&Snapshots::file("swimmer", id)))?;
        let network = VtuData::read(&run.file(&Snapshots::file("network", id)))?;
        let intact = network
            .cell("intact")
            .map(<[f64]>::to_vec)
            .unwrap_or_default();
        let stretch = network
            .cell("stretch")
            .map(<[f64]>::to_vec)
            .unwrap_or_default();
        let lines: Vec<usize> = (0..network.cells.len())
            .filter(|&e| network.cells[e].0 == VTK_LINE)
            .collect();
        if intact.len() != network.cells.len() || stretch.len() != network.cells.len() {
            return Err(Error::mesh(
                run.file(&Snapshots::file("network", id))
                    .display()
                    .to_string(),
                "expected the cell data intact and stretch for every link",
            ));
        }
        let on: Vec<usize> = lines
            .iter()
            .copied()
            .filter(|&e| intact[e] != 0.0)
            .collect();
        let range = on
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &e| {
                (lo.min(stretch[e]), hi.max(stretch[e]))
            });
        report.push(Views {
            t: *t,
            id: id.clone(),
            links_intact: on.len(),
            links_destroyed: lines.len() - on.len(),
            swimmer_triangles: swimmer
                .cells
                .iter()
                .filter(|c| c.0 == VTK_QUADRATIC_TRIANGLE)
                .count(),
            stretch_range: range,
        });
        snaps.push(Snapshot {
            t: *t,
            swimmer,
            network,
            initial: initial.clone(),
        });
    }
    if snaps.is_empty() {
        return Ok((report, Vec::new()));
    }
    register_font();
    let size = (1200u32, 330 * snaps.len() as u32 + 60);
    let png = out.join("views.png");
    let svg = out.join("views.svg");
    let heading = format!("{title}: side (x–z) and front (y–z); links blue compressed · grey at rest · red stretched ≥ 1.25 ℓ0; dashed: destroyed (where they were at t = 0)");
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw_views(&root, &snaps, &heading).map_err(|e| draw_error(&png, e))?;
        root.present().map_err(|e| draw_error(&png, e))?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw_views(&root, &snaps, &heading).map_err(|e| draw_error(&svg, e))?;
        root.present().map_err(|e| draw_error(&svg, e))?;
    }
    Ok((report, vec![png, svg]))
}

type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw_views<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    snaps: &[Snapshot],
    heading: &str,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let body = root.titled(heading, (FAMILY, 15))?;
    // One frame for all times: the extent of everything drawn.
    let all = snaps
        .iter()
        .flat_map(|s| s.network.points.iter().chain(&s.swimmer.points));
    let (mut lo, mut hi) = (
        glam::DVec3::splat(f64::INFINITY),
        glam::DVec3::splat(f64::NEG_INFINITY),
    );
    for p in all {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let pad = 0.03 * (hi - lo).max_element().max(1e-6);
    let (lo, hi) = (lo - glam::DVec3::splat(pad), hi + glam::DVec3::splat(pad));
    let rows = body.split_evenly((snaps.len(), 1));
    for (s, row) in snaps.iter().zip(rows.iter()) {
        let (w, _) = row.dim_in_pixel();
        let span_side = hi.x - lo.x;
        let span_front = hi.y - lo.y;
        let split = (w as f64 * span_side / (span_side + span_front)).round() as u32;
        let (left, right) = row.split_horizontally(split.clamp(100, w.saturating_sub(100)));
        draw_projection(
            &left,
            s,
            &Projection::SIDE,
            lo,
            hi,
            &format!("t = {:.3} s, side (x–z)", s.t),
        )?;
        draw_projection(
            &right,
            s,
            &Projection::FRONT,
            lo,
            hi,
            &format!("t = {:.3} s, front (y–z)", s.t),
        )?;
    }
    Ok(())
}

/// A view: an orthographic projection onto `right` and `up`, seen from `toward_viewer`
/// (orthonormal, lab frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Projection {
    pub right: glam::DVec3,
    pub up: glam::DVec3,
    pub toward_viewer: glam::DVec3,
    /// Axis labels (None: a 3-d view, drawn without axes).
    pub labels: Option<(&'static str, &'static str)>,
}

impl Projection {
    /// Side (x–z), seen from −y (looking along +y).
    pub(crate) const SIDE: Projection = Projection {
        right: glam::DVec3::X,
        up: glam::DVec3::Z,
        toward_viewer: glam::DVec3::NEG_Y,
        labels: Some(("x (μm)", "z (μm)")),
    };
    /// Front (y–z), seen from ahead of the swimmer (+x, looking along −x).
    pub(crate) const FRONT: Projection = Projection {
        right: glam::DVec3::Y,
        up: glam::DVec3::Z,
        toward_viewer: glam::DVec3::X,
        labels: Some(("y (μm)", "z (μm)")),
    };

    /// An oblique 3-d view from `from` (a direction toward the viewer), z up.
    pub(crate) fn oblique(from: glam::DVec3) -> Projection {
        let v = from.normalize();
        let forward = -v;
        let right = forward.cross(glam::DVec3::Z).normalize();
        let up = right.cross(forward);
        Projection {
            right,
            up,
            toward_viewer: v,
            labels: None,
        }
    }

    pub fn project(&self, p: glam::DVec3) -> (f64, f64) {
        (p.dot(self.right), p.dot(self.up))
    }

    /// The projected extent of the box lo…hi: (a0, a1, b0, b1).
    pub fn extent(&self, lo: glam::DVec3, hi: glam::DVec3) -> (f64, f64, f64, f64) {
        let mut e = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for k in 0..8 {
            let c = glam::DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            let (a, b) = self.project(c);
            e = (e.0.min(a), e.1.max(a), e.2.min(b), e.3.max(b));
        }
        e
    }
}

/// One view: the network's links and the swimmer's triangles projected by `view`, in the
/// frame of the box lo…hi.
fn draw_projection<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &Snapshot,
    view: &Projection,
    lo: glam::DVec3,
    hi: glam::DVec3,
    caption: &str,
) -> DrawResult<DB> {
    draw_view(
        area,
        &s.swimmer,
        &s.network,
        &s.initial,
        view,
        (lo, hi),
        caption,
    )
}

/// One view of a snapshot's swimmer and network (destroyed links dashed where they were in
/// `initial`), in the frame of the box `frame`.
pub(crate) fn draw_view<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    swimmer: &VtuData,
    net: &VtuData,
    initial: &[glam::DVec3],
    view: &Projection,
    frame: (glam::DVec3, glam::DVec3),
    caption: &str,
) -> DrawResult<DB> {
    let (w, h) = area.dim_in_pixel();
    let (lw, lh) = if view.labels.is_some() {
        (60.0, 60.0)
    } else {
        (12.0, 30.0)
    };
    // Equal scales: widen the shorter range to the area's aspect (label areas included).
    let (pw, ph) = ((w as f64 - lw).max(10.0), (h as f64 - lh).max(10.0));
    let (mut a0, mut a1, mut b0, mut b1) = view.extent(frame.0, frame.1);
    let scale = ((a1 - a0) / pw).max((b1 - b0) / ph);
    let (ca, cb) = (0.5 * (a0 + a1), 0.5 * (b0 + b1));
    (a0, a1) = (ca - 0.5 * scale * pw, ca + 0.5 * scale * pw);
    (b0, b1) = (cb - 0.5 * scale * ph, cb + 0.5 * scale * ph);
    let labelled = view.labels.is_some();
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 13))
        .margin(4)
        .x_label_area_size(if labelled { 30 } else { 0 })
        .y_label_area_size(if labelled { 34 } else { 0 })
        .build_cartesian_2d(a0..a1, b0..b1)?;
    if let Some((xl, yl)) = view.labels {
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(xl)
            .y_desc(yl)
            .label_style((FAMILY, 11))
            .axis_desc_style((FAMILY, 11))
            .draw()?;
    }
    let intact = net.cell("intact").unwrap_or(&[]);
    let stretch = net.cell("stretch").unwrap_or(&[]);
    let p2 = |p: glam::DVec3| view.project(p);
    let dashed = RGBColor(230, 140, 30);
    // Intact links first, destroyed ones over them (dashed, where they were at t = 0).
    for pass_destroyed in [false, true] {
        for (e, (t, c)) in net.cells.iter().enumerate() {
            if *t != VTK_LINE || c.len() != 2 {
                continue;
            }
            let destroyed = intact.get(e).copied().unwrap_or(1.0) == 0.0;
            if destroyed != pass_destroyed {
                continue;
            }
            if destroyed {
                let at = |k: usize| initial.get(k).copied().unwrap_or(net.points[k]);
                let pts = vec![p2(at(c[0])), p2(at(c[1]))];
                chart.draw_series(std::iter::once(plotters::element::DashedPathElement::new(
                    pts,
                    3,
                    3,
                    dashed.stroke_width(1),
                )))?;
            } else {
                let pts = vec![p2(net.points[c[0]]), p2(net.points[c[1]])];
                let col = stretch_colour(stretch.get(e).copied().unwrap_or(1.0));
                chart.draw_series(std::iter::once(PathElement::new(pts, col.stroke_width(1))))?;
            }
        }
    }
    let part = swimmer.cell("part").unwrap_or(&[]);
    // Far triangles first.
    let depth = |c: &[usize]| {
        c[..3]
            .iter()
            .map(|&k| swimmer.points[k].dot(view.toward_viewer))
            .sum::<f64>()
    };
    let mut order: Vec<usize> = (0..swimmer.cells.len())
        .filter(|&e| swimmer.cells[e].0 == VTK_QUADRATIC_TRIANGLE && swimmer.cells[e].1.len() >= 3)
        .collect();
    order.sort_by(|&a, &b| depth(&swimmer.cells[a].1).total_cmp(&depth(&swimmer.cells[b].1)));
    for e in order {
        let c = &swimmer.cells[e].1;
        let col = if part.get(e).copied().unwrap_or(0.0) == 0.0 {
            RGBColor(70, 70, 70)
        } else {
            RGBColor(40, 110, 60)
        };
        let tri: Vec<(f64, f64)> = c[..3].iter().map(|&k| p2(swimmer.points[k])).collect();
        chart.draw_series(std::iter::once(Polygon::new(tri, col.filled())))?;
    }
    Ok(())
}

/// Every figure of the run in `dir`, into `out`.
pub fn plot_run(dir: &Path, out: &Path, opts: &RunPlotOptions) -> Result<Written> {
    let run = RunDir::open(dir)?;
    let rows = run.timeseries()?;
    if rows.len() < 2 {
        return Err(Error::invalid(
            "run directory",
            format!(
                "{}: its timeseries.csv has {} rows; a plot needs two",
                dir.display(),
                rows.len()
            ),
        ));
    }
    let title = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string());
    let mut w = Written::default();
    for fig in timeseries_figures(&rows, &title) {
        w.figure(out, fig)?;
    }
    let snaps = run.snapshots()?;
    let picked = snaps.pick(opts.times.as_deref())?;
    let (views, files) = views(&run, &picked, out, &title)?;
    w.views = views;
    w.files.extend(files);
    Ok(w)
}

//! The flow in a plane as a picture (`swimnet flow`): speed in colour (viridis, with its
//! scale), arrows of the in-plane velocity, the swimmer's cut (the masked points, dark), the
//! network's nodes near the plane (dots) and its intact links with both ends near it (lines);
//! and [`flow`], the whole of `swimnet flow` (the field of `crate::flow`, its files).

use std::path::Path;

use glam::DVec3;
use plotters::prelude::*;

use super::draw::{register_font, FAMILY};
use super::draw_error;
use crate::error::{Error, Result};
use crate::flow::{
    grid, nearest_snapshot, write_vti, FlowGrid, FlowModel, FlowParts, Region, SavedInstant,
};
use crate::output::snapshots::Snapshots;
use crate::output::RunDir;
use std::path::PathBuf;

/// Viridis at nine stops, interpolated.
fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The part of the segment p–q inside the rectangle (x0, x1, y0, y1) (Liang–Barsky), if any.
fn clip(p: (f64, f64), q: (f64, f64), r: (f64, f64, f64, f64)) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (den, num) in [
        (-dx, p.0 - r.0),
        (dx, r.1 - p.0),
        (-dy, p.1 - r.2),
        (dy, r.3 - p.1),
    ] {
        if den == 0.0 {
            if num < 0.0 {
                return None;
            }
        } else {
            let t = num / den;
            if den < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some((
        (p.0 + t0 * dx, p.1 + t0 * dy),
        (p.0 + t1 * dx, p.1 + t1 * dy),
    ))
}

/// Draw the plane of `grid` (which must be a plane) as a PNG at `path`, `size` pixels.
pub(crate) fn plane_png(
    path: &Path,
    size: (u32, u32),
    s: &SavedInstant,
    grid: &FlowGrid,
    f: &FlowParts,
    title: &str,
) -> Result<()> {
    let Some(normal) = grid.plane_axis else {
        return Err(Error::invalid(
            "--box",
            "a picture is drawn of a plane only (the box is written as .vti)",
        ));
    };
    register_font();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    draw(&root, s, grid, f, normal, title).map_err(|e| draw_error(path, e))?;
    root.present().map_err(|e| draw_error(path, e))?;
    Ok(())
}

type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    s: &SavedInstant,
    g: &FlowGrid,
    f: &FlowParts,
    normal: usize,
    title: &str,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let body = root.titled(title, (FAMILY, 15))?;
    let (w, _) = body.dim_in_pixel();
    let (plot, bar) = body.split_horizontally(w.saturating_sub(110));
    let (a, b) = match normal {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let names = ["x (μm)", "y (μm)", "z (μm)"];
    let (na, nb) = (g.dims[a], g.dims[b]);
    let (a0, b0) = (g.origin[a], g.origin[b]);
    let (da, db) = (g.spacing[a], g.spacing[b]);
    let (a1, b1) = (a0 + da * (na - 1) as f64, b0 + db * (nb - 1) as f64);
    // The same scale on both axes.
    let (pw, ph) = plot.dim_in_pixel();
    let (pw, ph) = ((pw as f64 - 60.0).max(10.0), (ph as f64 - 50.0).max(10.0));
    let scale = ((a1 - a0 + da) / pw).max((b1 - b0 + db) / ph);
    let (ca, cb) = (0.5 * (a0 + a1), 0.5 * (b0 + b1));
    let (xa0, xa1) = (ca - 0.5 * scale * pw, ca + 0.5 * scale * pw);
    let (yb0, yb1) = (cb - 0.5 * scale * ph, cb + 0.5 * scale * ph);
    let mut chart = ChartBuilder::on(&plot)
        .margin(6)
        .x_label_area_size(30)
        .y_label_area_size(36)
        .build_cartesian_2d(xa0..xa1, yb0..yb1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(names[a])
        .y_desc(names[b])
        .label_style((FAMILY, 11))
        .axis_desc_style((FAMILY, 11))
        .draw()?;
    let idx = |i: usize, j: usize| {
        let mut ijk = [0usize; 3];
        ijk[a] = i;
        ijk[b] = j;
        ijk[0] + g.dims[0] * (ijk[1] + g.dims[1] * ijk[2])
    };
    let top = f
        .total
        .iter()
        .zip(&f.fluid)
        .filter(|(_, &fl)| fl)
        .map(|(u, _)| u.length())
        .fold(0.0, f64::max)
        .max(1e-300);
    let dark = RGBColor(60, 60, 60);
    chart.draw_series(
        (0..na)
            .flat_map(|i| (0..nb).map(move |j| (i, j)))
            .map(|(i, j)| {
                let k = idx(i, j);
                let (pa, pb) = (a0 + da * i as f64, b0 + db * j as f64);
                let col = if f.fluid[k] {
                    viridis(f.total[k].length() / top)
                } else {
                    dark
                };
                Rectangle::new(
                    [
                        (pa - 0.5 * da, pb - 0.5 * db),
                        (pa + 0.5 * da, pb + 0.5 * db),
                    ],
                    col.filled(),
                )
            }),
    )?;
    // The network near the plane: within half the median link length.
    let mut lengths: Vec<f64> = s
        .links
        .iter()
        .map(|&(i, j)| (s.positions[i] - s.positions[j]).length())
        .collect();
    lengths.sort_by(f64::total_cmp);
    let slab = 0.5 * lengths.get(lengths.len() / 2).copied().unwrap_or(1.0);
    let value = g.origin[normal];
    let near = |p: DVec3| (p[normal] - value).abs() <= slab;
    let p2 = |p: DVec3| (p[a], p[b]);
    // Only what lies over the field: links clipped to it, nodes in it.
    let over = (a0 - 0.5 * da, a1 + 0.5 * da, b0 - 0.5 * db, b1 + 0.5 * db);
    for &(i, j) in &s.links {
        let (p, q) = (s.positions[i], s.positions[j]);
        if near(p) && near(q) {
            if let Some(seg) = clip(p2(p), p2(q), over) {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![seg.0, seg.1],
                    RGBColor(235, 235, 235).stroke_width(1),
                )))?;
            }
        }
    }
    let inside = |(x, y): (f64, f64)| x >= over.0 && x <= over.1 && y >= over.2 && y <= over.3;
    chart.draw_series(
        s.positions
            .iter()
            .enumerate()
            .filter(|(_, p)| near(**p) && inside(p2(**p)))
            .map(|(k, p)| {
                let col = if s.anchored.get(k).copied().unwrap_or(false) {
                    RGBColor(230, 90, 30)
                } else {
                    WHITE
                };
                Circle::new(p2(*p), 3, col.filled())
            }),
    )?;
    // Arrows of the in-plane velocity on a coarser grid (about 28 along the longer axis).
    let step = (na.max(nb) / 28).max(1);
    let len = step as f64 * da.min(db) * 0.9;
    let mut top_in = 0.0f64;
    for i in (0..na).step_by(step) {
        for j in (0..nb).step_by(step) {
            let k = idx(i, j);
            if f.fluid[k] {
                top_in = top_in.max(DVec3::new(f.total[k][a], f.total[k][b], 0.0).length());
            }
        }
    }
    if top_in > 0.0 {
        for i in (0..na).step_by(step) {
            for j in (0..nb).step_by(step) {
                let k = idx(i, j);
                if !f.fluid[k] {
                    continue;
                }
                let (ua, ub) = (f.total[k][a] / top_in, f.total[k][b] / top_in);
                let m = (ua * ua + ub * ub).sqrt();
                if m < 0.05 {
                    continue;
                }
                let (pa, pb) = (a0 + da * i as f64, b0 + db * j as f64);
                let (ea, eb) = (pa + ua * len, pb + ub * len);
                let style = WHITE.stroke_width(1);
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(pa, pb), (ea, eb)],
                    style,
                )))?;
                // The head: two strokes 0.3 of the arrow long, ±0.5 rad off its direction.
                let (da_, db_) = (ua / m, ub / m);
                let hl = 0.3 * len * m;
                let side = |th: f64| {
                    let (c, sn) = (th.cos(), th.sin());
                    (
                        ea - hl * (da_ * c - db_ * sn),
                        eb - hl * (da_ * sn + db_ * c),
                    )
                };
                let (l, r) = (side(0.5), side(-0.5));
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![l, (ea, eb), r],
                    style,
                )))?;
            }
        }
    }
    // The colour bar.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(30)
        .margin_bottom(40)
        .margin_right(6)
        .y_label_area_size(62)
        .build_cartesian_2d(0.0..1.0, 0.0..top)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("|u| (μm/s)")
        .label_style((FAMILY, 10))
        .axis_desc_style((FAMILY, 11))
        .draw()?;
    let n = 100;
    cb.draw_series((0..n).map(|k| {
        let (v0, v1) = (top * k as f64 / n as f64, top * (k + 1) as f64 / n as f64);
        Rectangle::new(
            [(0.0, v0), (1.0, v1)],
            viridis((k as f64 + 0.5) / n as f64).filled(),
        )
    }))?;
    Ok(())
}

/// What `swimnet flow` wrote.
#[derive(Clone, Debug)]
pub struct FlowOutput {
    pub t: f64,
    pub id: String,
    pub grid: FlowGrid,
    pub parts: FlowParts,
    pub files: Vec<PathBuf>,
}

/// How to make a flow field from a run.
#[derive(Clone, Debug)]
pub struct FlowRequest {
    /// The snapshot nearest to this time, s.
    pub time: f64,
    /// None: the plane y = X_y through the body's centre.
    pub region: Option<Region>,
    /// Points per axis (see [`grid`]).
    pub grid: Option<Vec<usize>>,
    pub backend: crate::backend::BackendChoice,
    /// Where the files go.
    pub out: PathBuf,
}

/// The field of `req` from the run in `dir`: `flow_<id>_<region>.vti`, and for a plane a
/// `.png` too, in `req.out`.
pub fn flow(dir: &Path, req: &FlowRequest) -> Result<FlowOutput> {
    let run = RunDir::open(dir)?;
    let (t, id) = nearest_snapshot(&run, req.time)?;
    let s = SavedInstant::read(&run, t, &id)?;
    let cfg = run.config()?;
    let model = FlowModel::new(&cfg)?;
    model.check(
        &s,
        &run.file(&Snapshots::file("swimmer", &id))
            .display()
            .to_string(),
    )?;
    let region = req.region.clone().unwrap_or(Region::Plane {
        axis: 1,
        value: s.centre().y,
        within: None,
    });
    let g = grid(&s, &region, req.grid.as_deref())?;
    let eval = crate::backend::open(
        req.backend,
        cfg.config.run.precision,
        cfg.config.run.sums,
        cfg.config.run.fmm_tolerance,
        s.positions.len(),
        "--backend",
    )?;
    let parts = model.velocities(eval.as_ref(), &s, &g.points(), true)?;
    std::fs::create_dir_all(&req.out).map_err(|e| Error::io(&req.out, e))?;
    let tag = match region {
        Region::Plane { axis, value, .. } => format!("{}{value:.3}", ["x", "y", "z"][axis]),
        Region::Box { .. } => "box".into(),
    };
    let stem = format!("flow_{id}_{tag}");
    let vti = req.out.join(format!("{stem}.vti"));
    write_vti(&vti, &g, &parts)?;
    let mut files = vec![vti];
    if let Some(axis) = g.plane_axis {
        let png = req.out.join(format!("{stem}.png"));
        let free: Vec<usize> = (0..3).filter(|&a| a != axis).collect();
        let span = |a: usize| g.spacing[a] * (g.dims[a] - 1) as f64;
        let aspect = span(free[1]) / span(free[0]).max(1e-12);
        let width = 1100u32;
        let height = ((width as f64 - 150.0) * aspect + 110.0).clamp(300.0, 1400.0) as u32;
        let run_name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let reading = if model.anchor_flow.reaches_free_nodes() {
            ""
        } else {
            " (anchors' flow included; the run's free nodes did not feel it)"
        };
        let title = format!(
            "{run_name}: |u| and in-plane u at t = {t:.3} s, {}{reading}",
            match region {
                Region::Plane { axis, value, .. } =>
                    format!("{} = {value:.3} μm", ["x", "y", "z"][axis]),
                Region::Box { .. } => String::new(),
            }
        );
        plane_png(&png, (width, height), &s, &g, &parts, &title)?;
        files.push(png);
    }
    Ok(FlowOutput {
        t,
        id,
        grid: g,
        parts,
        files,
    })
}

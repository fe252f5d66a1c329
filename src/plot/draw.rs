//! Drawing [`Figure`]s with plotters, on the bitmap (PNG) and the SVG backend alike.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{draw_error, Figure, Panel};
use crate::error::Result;

/// DejaVu Sans (Bitstream Vera licence, assets/fonts/DejaVuSans-LICENSE.txt).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// The family every text of swimnet's figures uses.
pub(crate) const FAMILY: &str = "sans-serif";

pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        // The bundled font is a valid TrueType file (checked by the tests that draw).
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Line colours (colour-blind friendly: Okabe & Ito).
pub(crate) const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(240, 228, 66),
];

/// Band colours (light).
pub(crate) const BANDS: [RGBColor; 4] = [
    RGBColor(255, 226, 180),
    RGBColor(200, 230, 201),
    RGBColor(197, 202, 233),
    RGBColor(225, 225, 225),
];

/// Draw `fig` as `dir/NAME.png` and `dir/NAME.svg`.
pub fn figure(fig: &Figure, dir: &Path) -> Result<(PathBuf, PathBuf)> {
    register_font();
    let png = dir.join(format!("{}.png", fig.name));
    let svg = dir.join(format!("{}.svg", fig.name));
    {
        let root = BitMapBackend::new(&png, fig.size).into_drawing_area();
        draw_figure(fig, &root).map_err(|e| draw_error(&png, e))?;
        root.present().map_err(|e| draw_error(&png, e))?;
    }
    {
        let root = SVGBackend::new(&svg, fig.size).into_drawing_area();
        draw_figure(fig, &root).map_err(|e| draw_error(&svg, e))?;
        root.present().map_err(|e| draw_error(&svg, e))?;
    }
    Ok((png, svg))
}

type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw_figure<DB: DrawingBackend>(fig: &Figure, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let body = if fig.title.is_empty() {
        root.clone()
    } else {
        root.titled(&fig.title, (FAMILY, 22))?
    };
    let areas = body.split_evenly((fig.rows.max(1), fig.cols.max(1)));
    for (panel, area) in fig.panels.iter().zip(areas.iter()) {
        draw_panel(panel, area)?;
    }
    Ok(())
}

/// The extent of finite values, padded; a flat or empty range gets a width.
fn extent(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * hi.abs().max(1.0) {
        let w = if hi == 0.0 { 1.0 } else { 0.05 * hi.abs() };
        return (lo - w, hi + w);
    }
    let p = pad * (hi - lo);
    (lo - p, hi + p)
}

/// A tick label on an axis whose ticks are about `step` apart: enough decimals to tell
/// neighbours apart.
pub(crate) fn tick_at(v: f64, step: f64) -> String {
    let a = v.abs().max(step.abs());
    if !(step.is_finite() && step > 0.0 && (1e-3..1e5).contains(&a)) {
        return tick(v);
    }
    let digits = (1 - step.log10().floor() as i32).clamp(0, 9) as usize;
    let s = format!("{v:.digits$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// A tick label: 3 significant digits, plain where short.
pub(crate) fn tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{v:.2e}")
    }
}

fn draw_panel<DB: DrawingBackend>(p: &Panel, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
    let xs = p
        .series
        .iter()
        .flat_map(|s| s.x.iter().copied())
        .chain(p.bands.iter().flat_map(|b| [b.x0, b.x1]))
        .filter(|x| !p.log_x || *x > 0.0);
    let (x0, x1) = if p.log_x {
        // Padded by a factor on the log axis; an empty one spans a decade.
        let (lo, hi) = extent(xs.map(f64::log10), 0.04);
        (10f64.powf(lo), 10f64.powf(hi))
    } else {
        extent(xs, 0.0)
    };
    let ys = p
        .series
        .iter()
        .flat_map(|s| s.y.iter().copied())
        .chain(p.reference_y);
    let (y0, y1) = extent(ys, 0.06);
    let builder = |area| {
        let mut b = ChartBuilder::on(area);
        b.caption(&p.title, (FAMILY, 16))
            .margin(10)
            .x_label_area_size(38)
            .y_label_area_size(62);
        b
    };
    if p.log_x {
        let chart = builder(area).build_cartesian_2d((x0..x1).log_scale(), y0..y1)?;
        fill_panel(p, chart, (x0, x1), (y0, y1))
    } else {
        let chart = builder(area).build_cartesian_2d(x0..x1, y0..y1)?;
        fill_panel(p, chart, (x0, x1), (y0, y1))
    }
}

/// The corner of the panel where its curves have the fewest points (for the legend).
fn legend_corner(p: &Panel, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
    let nx = |x: f64| {
        if p.log_x {
            (x.log10() - x0.log10()) / (x1.log10() - x0.log10())
        } else {
            (x - x0) / (x1 - x0)
        }
    };
    let mut count = [0usize; 4];
    for s in &p.series {
        for (&x, &y) in s.x.iter().zip(&s.y) {
            let (u, v) = (nx(x), (y - y0) / (y1 - y0));
            if !(u.is_finite() && v.is_finite()) {
                continue;
            }
            let (right, left, top, bottom) = (u > 0.55, u < 0.45, v > 0.6, v < 0.4);
            for (k, inside) in [right && top, left && top, right && bottom, left && bottom]
                .into_iter()
                .enumerate()
            {
                count[k] += inside as usize;
            }
        }
    }
    let best = (0..4).min_by_key(|&k| count[k]).unwrap_or(0);
    match best {
        1 => SeriesLabelPosition::UpperLeft,
        2 => SeriesLabelPosition::LowerRight,
        3 => SeriesLabelPosition::LowerLeft,
        _ => SeriesLabelPosition::UpperRight,
    }
}

/// The mesh, bands, reference line, curves and legend of a panel on its axes.
fn fill_panel<'a, DB, X>(
    p: &Panel,
    mut chart: ChartContext<'a, DB, Cartesian2d<X, plotters::coord::types::RangedCoordf64>>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> DrawResult<DB>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let fx = |x: f64| x;
    let xfmt = |v: &f64| tick(*v);
    let y_step = (y1 - y0) / 10.0;
    let yfmt = move |v: &f64| tick_at(*v, y_step);
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .label_style((FAMILY, 12))
        .axis_desc_style((FAMILY, 13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    // Bands first, under the curves; each label once in the legend.
    let mut labelled: Vec<&str> = Vec::new();
    for b in &p.bands {
        let c = BANDS[b.color % BANDS.len()];
        let a = chart.draw_series(std::iter::once(Rectangle::new(
            [(fx(b.x0).max(x0), y0), (fx(b.x1).min(x1), y1)],
            c.filled(),
        )))?;
        if !labelled.contains(&b.label.as_str()) {
            labelled.push(&b.label);
            a.label(b.label.as_str())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], c.filled()));
        }
    }
    if let Some(r) = p.reference_y {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x0, r), (x1, r)],
            RGBColor(120, 120, 120).stroke_width(1),
        )))?;
    }
    let mut legend = !labelled.is_empty();
    for s in &p.series {
        let c = PALETTE[s.color % PALETTE.len()];
        let style = c.stroke_width(2);
        // Runs of finite points.
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for (&x, &y) in s.x.iter().zip(&s.y) {
            let ok = x.is_finite() && y.is_finite() && (!p.log_x || x > 0.0);
            if ok {
                runs.last_mut().expect("one run").push((fx(x), y));
            } else if !runs.last().expect("one run").is_empty() {
                runs.push(Vec::new());
            }
        }
        let mut first = true;
        for run in runs.into_iter().filter(|r| !r.is_empty()) {
            let a = if s.dashed {
                chart.draw_series(DashedLineSeries::new(run.clone(), 6, 4, style))?
            } else {
                chart.draw_series(LineSeries::new(run.clone(), style))?
            };
            if first && !s.label.is_empty() {
                let dashed = s.dashed;
                a.label(s.label.as_str()).legend(move |(x, y)| {
                    if dashed {
                        PathElement::new(vec![(x, y), (x + 7, y)], c.stroke_width(2))
                    } else {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                    }
                });
                legend = true;
            }
            first = false;
            if s.markers {
                chart.draw_series(run.iter().map(|&(x, y)| Circle::new((x, y), 3, c.filled())))?;
            }
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .position(legend_corner(p, (x0, x1), (y0, y1)))
            .label_font((FAMILY, 11))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_well() {
        assert_eq!(tick(0.0), "0");
        assert_eq!(tick(2.5), "2.5");
        assert_eq!(tick(100.0), "100");
        assert_eq!(tick(0.1), "0.1");
        assert_eq!(tick(0.31622), "0.316");
        assert_eq!(tick(1234.6), "1235");
        assert_eq!(tick(2.0e-5), "2.00e-5");
        // Ticks 0.001 apart keep the digits that tell them apart.
        assert_eq!(tick_at(1.007, 0.001), "1.007");
        assert_eq!(tick_at(1.01, 0.001), "1.01");
        assert_eq!(tick_at(450.0, 40.0), "450");
        assert_eq!(tick_at(0.95, 0.05), "0.95");
    }
}

//! Figures from run outputs, headless: PNG (plotters' bitmap backend, text drawn with the
//! bundled DejaVu Sans, so no system fonts are needed) and SVG of every figure.
//!
//! Every figure is first built as data ([`Figure`]: panels of line series, shaded bands) from
//! the run folder's readers (`crate::output`), then drawn; the builders return that data, so
//! what a figure shows can be checked against the files it came from (tests/plot.rs).
//!
//! run.rs: one run's time series and its side/front views; compare.rs: several runs; sweep.rs:
//! a sweep's summary table against E.

pub mod animate;
pub mod compare;
pub mod draw;
pub mod flow;
pub mod run;
pub mod sweep;

use std::path::{Path, PathBuf};

/// One curve: (x, y) pairs as drawn (non-finite points break the line).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Index into the palette.
    pub color: usize,
    pub dashed: bool,
    /// Mark each point.
    pub markers: bool,
}

/// A shaded interval of x (the phases of a traverse).
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    pub x0: f64,
    pub x1: f64,
    pub label: String,
    /// Index into the band palette.
    pub color: usize,
}

/// One chart.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// A log10 axis for x (all x > 0).
    pub log_x: bool,
    pub series: Vec<Series>,
    pub bands: Vec<Band>,
    /// A horizontal reference line (e.g. 1 for a normalized speed).
    pub reference_y: Option<f64>,
}

impl Panel {
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            log_x: false,
            series: Vec::new(),
            bands: Vec::new(),
            reference_y: None,
        }
    }

    /// The series of this panel with the label.
    pub fn series(&self, label: &str) -> Option<&Series> {
        self.series.iter().find(|s| s.label == label)
    }
}

/// A figure: a grid of panels, `rows` × `cols`, filled row by row.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// The file stem (`speed` → speed.png, speed.svg).
    pub name: String,
    pub title: String,
    pub rows: usize,
    pub cols: usize,
    pub panels: Vec<Panel>,
    /// Pixels of the PNG (and the SVG's size).
    pub size: (u32, u32),
}

impl Figure {
    pub fn panel(&self, title: &str) -> Option<&Panel> {
        self.panels.iter().find(|p| p.title == title)
    }
}

/// What a plot command wrote.
#[derive(Clone, Debug, Default)]
pub struct Written {
    pub files: Vec<PathBuf>,
    pub figures: Vec<Figure>,
    pub views: Vec<run::Views>,
}

impl Written {
    /// Draw `fig` into `dir` as PNG and SVG.
    pub fn figure(&mut self, dir: &Path, fig: Figure) -> crate::Result<()> {
        let (png, svg) = draw::figure(&fig, dir)?;
        self.files.extend([png, svg]);
        self.figures.push(fig);
        Ok(())
    }
}

/// Where plotting failed, as an error naming the file.
pub(crate) fn draw_error(path: &Path, e: impl std::fmt::Display) -> crate::Error {
    crate::Error::io(path, std::io::Error::other(format!("drawing failed: {e}")))
}

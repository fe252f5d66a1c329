//! `swimnet animate`: a run's snapshots as an animated GIF (and an MP4 from the same frames
//! where `ffmpeg` is on the PATH; never required). Each frame holds the chosen views of
//! `swimnet plot` (side x–z, front y–z, an oblique 3-d view; links coloured by stretch,
//! destroyed links dashed where they were at t = 0, the swimmer from its mesh), the clock and
//! the speed trace with a marker at the frame's time. Frames are drawn in parallel (rayon)
//! in chunks, then encoded in order; all frames share one frame of reference (the extent of
//! everything drawn in the range).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use plotters::prelude::*;
use rayon::prelude::*;

use super::draw::{register_font, FAMILY};
use super::draw_error;
use super::run::{draw_view, Projection};
use crate::error::{Error, Result};
use crate::mesh::vtk::VtuData;
use crate::output::snapshots::Snapshots;
use crate::output::RunDir;

/// A view of the animation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ViewKind {
    Side,
    Front,
    ThreeD,
}

impl ViewKind {
    /// "side", "front" or "3d".
    pub fn parse(name: &str) -> Result<Self> {
        match name.trim() {
            "side" => Ok(ViewKind::Side),
            "front" => Ok(ViewKind::Front),
            "3d" => Ok(ViewKind::ThreeD),
            other => Err(Error::invalid(
                "--views",
                format!("{other:?}: expected side, front or 3d (comma-separated)"),
            )),
        }
    }

    fn projection(self) -> Projection {
        match self {
            ViewKind::Side => Projection::SIDE,
            ViewKind::Front => Projection::FRONT,
            ViewKind::ThreeD => Projection::oblique(glam::DVec3::new(0.55, -1.0, 0.6)),
        }
    }

    fn name(self) -> &'static str {
        match self {
            ViewKind::Side => "side (x–z)",
            ViewKind::Front => "front (y–z)",
            ViewKind::ThreeD => "3-d",
        }
    }
}

/// How to animate a run.
#[derive(Clone, Debug)]
pub struct AnimateOptions {
    /// The GIF (an MP4 beside it, same stem, where ffmpeg is on the PATH).
    pub out: PathBuf,
    /// Frames per second (one frame per snapshot).
    pub fps: u32,
    pub views: Vec<ViewKind>,
    /// The snapshots from `from` to `to`, s (None: the whole run).
    pub from: Option<f64>,
    pub to: Option<f64>,
    /// Frame width in pixels (the height follows the views).
    pub width: u32,
    /// A progress bar on stderr (drawn only on a terminal).
    pub progress: bool,
    /// Make the MP4 where ffmpeg is found.
    pub mp4: bool,
    /// Also write every frame as `frame_NNNNN.png` (NNNNN the snapshot's id) into this folder.
    pub frames: Option<PathBuf>,
}

/// What was written.
#[derive(Clone, Debug, PartialEq)]
pub struct Animation {
    pub files: Vec<PathBuf>,
    /// The snapshots' times, one per frame.
    pub times: Vec<f64>,
    pub size: (u32, u32),
}

/// Frames drawn in parallel per chunk (then encoded in order and dropped).
const CHUNK: usize = 24;

/// Height of the views' row and of the speed trace, pixels.
const VIEW_HEIGHT: u32 = 400;
const TRACE_HEIGHT: u32 = 170;

/// Animate the run in `dir`.
pub fn animate(dir: &Path, opts: &AnimateOptions) -> Result<Animation> {
    if opts.fps == 0 || opts.fps > 100 {
        return Err(Error::invalid(
            "--fps",
            format!("{}: expected 1 to 100 frames per second", opts.fps),
        ));
    }
    if opts.views.is_empty() {
        return Err(Error::invalid(
            "--views",
            "no view: expected side, front or 3d",
        ));
    }
    if !(300..=4000).contains(&opts.width) {
        return Err(Error::invalid(
            "--width",
            format!("{} pixels: expected 300 to 4000", opts.width),
        ));
    }
    let run = RunDir::open(dir)?;
    let snaps = run.snapshots()?;
    if snaps.list.is_empty() {
        return Err(Error::invalid(
            "run directory",
            format!(
                "{}: no snapshots to animate (swimmer.pvd is missing or empty; run.vtk_interval = 0 writes none)",
                dir.display()
            ),
        ));
    }
    let (first, last) = (snaps.list[0].0, snaps.list[snaps.list.len() - 1].0);
    let slack = 1e-9 * last.abs().max(1.0);
    for (name, v) in [("--from", opts.from), ("--to", opts.to)] {
        if let Some(t) = v {
            if !t.is_finite() || t < first - slack || t > last + slack {
                return Err(Error::invalid(
                    name,
                    format!(
                        "{t} s is outside the run's snapshots (t = {first} … {last} s, {} of them)",
                        snaps.list.len()
                    ),
                ));
            }
        }
    }
    let (from, to) = (opts.from.unwrap_or(first), opts.to.unwrap_or(last));
    if from > to {
        return Err(Error::invalid(
            "--from",
            format!("{from} s is after --to {to} s"),
        ));
    }
    let picked: Vec<(f64, String)> = snaps
        .list
        .iter()
        .filter(|(t, _)| *t >= from - slack && *t <= to + slack)
        .cloned()
        .collect();
    if picked.is_empty() {
        return Err(Error::invalid(
            "--from",
            format!("no snapshot between {from} and {to} s"),
        ));
    }
    let rows = run.timeseries()?;
    let trace: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.speed_norm.is_finite())
        .map(|r| (r.t, r.speed_norm))
        .collect();
    let read = |id: &str| -> Result<(VtuData, VtuData)> {
        Ok((
            VtuData::read(&run.file(&Snapshots::file("swimmer", id)))?,
            VtuData::read(&run.file(&Snapshots::file("network", id)))?,
        ))
    };
    let initial = VtuData::read(&run.file(&Snapshots::file("network", &snaps.list[0].1)))?.points;
    // One frame of reference: everything drawn in the range (a first pass, in parallel).
    let boxes = picked
        .par_iter()
        .map(|(_, id)| {
            let (s, n) = read(id)?;
            let (mut lo, mut hi) = (
                glam::DVec3::splat(f64::INFINITY),
                glam::DVec3::splat(f64::NEG_INFINITY),
            );
            for p in s.points.iter().chain(&n.points) {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
            Ok((lo, hi))
        })
        .collect::<Result<Vec<_>>>()?;
    let (mut lo, mut hi) = boxes.iter().fold(
        (
            glam::DVec3::splat(f64::INFINITY),
            glam::DVec3::splat(f64::NEG_INFINITY),
        ),
        |(a, b), (l, h)| (a.min(*l), b.max(*h)),
    );
    let pad = 0.03 * (hi - lo).max_element().max(1e-6);
    lo -= glam::DVec3::splat(pad);
    hi += glam::DVec3::splat(pad);
    // Widths of the views in proportion to their projected aspect.
    let views: Vec<(ViewKind, Projection)> =
        opts.views.iter().map(|&v| (v, v.projection())).collect();
    let aspects: Vec<f64> = views
        .iter()
        .map(|(_, p)| {
            let (a0, a1, b0, b1) = p.extent(lo, hi);
            ((a1 - a0) / (b1 - b0).max(1e-9)).clamp(0.3, 4.0)
        })
        .collect();
    let size = (opts.width, 36 + VIEW_HEIGHT + TRACE_HEIGHT);
    let title = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string());
    let scene = Scene {
        views,
        aspects,
        frame: (lo, hi),
        initial,
        trace,
        span: (first.min(from), last.max(to)),
        title,
    };
    register_font();

    if let Some(parent) = opts.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    let gif_path = opts.out.clone();
    let file = std::fs::File::create(&gif_path).map_err(|e| Error::io(&gif_path, e))?;
    let (w, h) = size;
    let gif_err = |e: gif::EncodingError| {
        Error::io(
            &gif_path,
            std::io::Error::other(format!("GIF encoding failed: {e}")),
        )
    };
    let mut encoder = gif::Encoder::new(std::io::BufWriter::new(file), w as u16, h as u16, &[])
        .map_err(gif_err)?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
    let mp4_path = gif_path.with_extension("mp4");
    let mut ffmpeg = if opts.mp4 {
        spawn_ffmpeg(&mp4_path, size, opts.fps)
    } else {
        None
    };
    let bar = if opts.progress && std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        let b = indicatif::ProgressBar::new(picked.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("  frames {bar:30} {pos}/{len}  ETA {eta}")
                .expect("a valid template"),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    if let Some(d) = &opts.frames {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    let delay = (100.0 / opts.fps as f64).round().max(1.0) as u16;
    for chunk in picked.chunks(CHUNK) {
        let frames = chunk
            .par_iter()
            .map(|(t, id)| {
                let (s, n) = read(id)?;
                let mut rgb = vec![0u8; (w * h * 3) as usize];
                {
                    let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
                    scene
                        .draw(&root, *t, &s, &n)
                        .map_err(|e| draw_error(&gif_path, e))?;
                    root.present().map_err(|e| draw_error(&gif_path, e))?;
                }
                if let Some(d) = &opts.frames {
                    let png = d.join(format!("frame_{id}.png"));
                    let root = BitMapBackend::new(&png, size).into_drawing_area();
                    scene
                        .draw(&root, *t, &s, &n)
                        .map_err(|e| draw_error(&png, e))?;
                    root.present().map_err(|e| draw_error(&png, e))?;
                }
                let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &rgb, 10);
                frame.delay = delay;
                bar.inc(1);
                Ok((rgb, frame))
            })
            .collect::<Result<Vec<_>>>()?;
        for (rgb, frame) in frames {
            encoder.write_frame(&frame).map_err(gif_err)?;
            if let Some(child) = &mut ffmpeg {
                let ok = child
                    .stdin
                    .as_mut()
                    .map(|s| s.write_all(&rgb).is_ok())
                    .unwrap_or(false);
                if !ok {
                    let _ = child.kill();
                    ffmpeg = None;
                }
            }
        }
    }
    bar.finish_and_clear();
    drop(encoder);
    let mut files = vec![gif_path.clone()];
    if let Some(mut child) = ffmpeg {
        drop(child.stdin.take());
        if child.wait().map(|s| s.success()).unwrap_or(false) {
            files.push(mp4_path);
        }
    }
    Ok(Animation {
        files,
        times: picked.iter().map(|(t, _)| *t).collect(),
        size,
    })
}

/// ffmpeg reading raw RGB frames from its stdin into an H.264 MP4, or None where there is no
/// ffmpeg.
fn spawn_ffmpeg(out: &Path, size: (u32, u32), fps: u32) -> Option<std::process::Child> {
    let found = Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !found {
        return None;
    }
    Command::new("ffmpeg")
        .args([
            "-y",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
        ])
        .args(["-s", &format!("{}x{}", size.0, size.1)])
        .args(["-r", &fps.to_string(), "-i", "-"])
        .args([
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            "-pix_fmt",
            "yuv420p",
        ])
        .arg(out)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .ok()
}

/// What every frame shares.
struct Scene {
    views: Vec<(ViewKind, Projection)>,
    aspects: Vec<f64>,
    frame: (glam::DVec3, glam::DVec3),
    initial: Vec<glam::DVec3>,
    trace: Vec<(f64, f64)>,
    span: (f64, f64),
    title: String,
}

type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

impl Scene {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
        t: f64,
        swimmer: &VtuData,
        network: &VtuData,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let body = root.titled(&format!("{}    t = {t:.3} s", self.title), (FAMILY, 18))?;
        let (views_area, trace_area) = body.split_vertically(VIEW_HEIGHT);
        // Split the row among the views in proportion to their aspects.
        let (w, _) = views_area.dim_in_pixel();
        let total: f64 = self.aspects.iter().sum();
        let mut rest = views_area;
        for (k, ((kind, proj), aspect)) in self.views.iter().zip(&self.aspects).enumerate() {
            let area = if k + 1 == self.views.len() {
                rest.clone()
            } else {
                let px = ((w as f64 * aspect / total).round() as u32).max(60);
                let (a, b) = rest.split_horizontally(px);
                rest = b;
                a
            };
            draw_view(
                &area,
                swimmer,
                network,
                &self.initial,
                proj,
                self.frame,
                kind.name(),
            )?;
        }
        // The speed trace with a marker at t.
        let top = self
            .trace
            .iter()
            .map(|p| p.1)
            .fold(1.1f64, f64::max)
            .min(3.0);
        let mut chart = ChartBuilder::on(&trace_area)
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(44)
            .build_cartesian_2d(self.span.0..self.span.1.max(self.span.0 + 1e-9), 0.0..top)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("t (s)")
            .y_desc("U / U_N")
            .label_style((FAMILY, 11))
            .axis_desc_style((FAMILY, 11))
            .draw()?;
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(self.span.0, 1.0), (self.span.1, 1.0)],
            RGBColor(180, 180, 180).stroke_width(1),
        )))?;
        chart.draw_series(LineSeries::new(
            self.trace.iter().copied(),
            RGBColor(0, 114, 178).stroke_width(2),
        ))?;
        let here = self
            .trace
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .map(|p| p.1);
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(t, 0.0), (t, top)],
            RGBColor(213, 94, 0).stroke_width(1),
        )))?;
        if let Some(u) = here {
            chart.draw_series(std::iter::once(Circle::new(
                (t, u.min(top)),
                5,
                RGBColor(213, 94, 0).filled(),
            )))?;
        }
        Ok(())
    }
}

//! `swimnet animate`: a run's snapshots as an animated GIF (and an MP4 where ffmpeg is on the
//! PATH): the views of `swimnet plot`, the clock and the speed trace (`swimnet::plot::animate`).

use std::path::PathBuf;

use swimnet::plot::animate::{AnimateOptions, ViewKind};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run folder.
    pub dir: PathBuf,
    /// The GIF (default: DIR/animation.gif; an MP4 of the same name beside it where ffmpeg is
    /// on the PATH).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Frames per second (one frame per snapshot).
    #[arg(long, default_value_t = 10)]
    pub fps: u32,
    /// The views, side by side: side, front, 3d.
    #[arg(long, value_delimiter = ',', default_value = "side,front")]
    pub views: Vec<String>,
    /// The first snapshot's time, s (default: the run's first).
    #[arg(long, value_name = "T")]
    pub from: Option<f64>,
    /// The last snapshot's time, s (default: the run's last).
    #[arg(long, value_name = "T")]
    pub to: Option<f64>,
    /// Frame width, pixels.
    #[arg(long, default_value_t = 1100)]
    pub width: u32,
    /// Also write every frame as DIR/frame_NNNNN.png.
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// No MP4 even where ffmpeg is found.
    #[arg(long)]
    pub no_mp4: bool,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn run(a: Args) -> swimnet::Result<()> {
    let views = a
        .views
        .iter()
        .map(|v| ViewKind::parse(v))
        .collect::<swimnet::Result<Vec<_>>>()?;
    let out = a.out.clone().unwrap_or_else(|| a.dir.join("animation.gif"));
    if out.extension().and_then(|e| e.to_str()) != Some("gif") {
        return Err(swimnet::Error::invalid(
            "--out",
            format!("{}: expected a file name ending in .gif", out.display()),
        ));
    }
    let done = swimnet::plot::animate::animate(
        &a.dir,
        &AnimateOptions {
            out,
            fps: a.fps,
            views,
            from: a.from,
            to: a.to,
            width: a.width,
            progress: !a.quiet,
            mp4: !a.no_mp4,
            frames: a.frames.clone(),
        },
    )?;
    for f in &done.files {
        outln!("{}", f.display());
    }
    Ok(())
}

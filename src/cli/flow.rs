//! `swimnet flow`: the fluid's velocity at a snapshot of a saved run, on a plane or in a box
//! (VTK image data for ParaView; a PNG for a plane). The field is SPEC §2's sum of every force
//! the snapshot saved; nothing is solved again (`swimnet::flow`).

use std::path::PathBuf;

use glam::DVec3;
use swimnet::flow::Region;
use swimnet::plot::flow::FlowRequest;
use swimnet::Error;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run folder.
    pub dir: PathBuf,
    /// The time, s (the nearest snapshot).
    #[arg(long)]
    pub time: f64,
    /// A plane, e.g. y=0.5 or z=-1 (μm); default: y through the body's centre. With --box,
    /// the plane within the box.
    #[arg(long, value_name = "AXIS=VALUE")]
    pub plane: Option<String>,
    /// A box x0,x1,y0,y1,z0,z1 (μm), written as .vti only; with --plane, the plane's extent
    /// (write --box=-2,2,… when the first value is negative).
    #[arg(long = "box", value_delimiter = ',', value_name = "X0,X1,Y0,Y1,Z0,Z1")]
    pub r#box: Option<Vec<f64>>,
    /// Points per axis: NX,NY for a plane (its two axes in x, y, z order), NX,NY,NZ for a box
    /// (default: 200 along the longest side).
    #[arg(long, value_delimiter = ',', value_name = "N,N[,N]")]
    pub grid: Option<Vec<usize>>,
    /// Where the files go (default: DIR/flow).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// cpu, gpu or auto (default auto: a hardware GPU when there is one).
    #[arg(long, default_value = "auto")]
    pub backend: swimnet::backend::BackendChoice,
}

fn plane(text: &str) -> swimnet::Result<Region> {
    let bad = || {
        Error::invalid(
            "--plane",
            format!(
                "{text:?}: expected AXIS=VALUE with AXIS x, y or z and VALUE in μm, e.g. y=0.5"
            ),
        )
    };
    let (axis, value) = text.split_once('=').ok_or_else(bad)?;
    let axis = match axis.trim() {
        "x" => 0,
        "y" => 1,
        "z" => 2,
        _ => return Err(bad()),
    };
    let value: f64 = value.trim().parse().map_err(|_| bad())?;
    if !value.is_finite() {
        return Err(bad());
    }
    Ok(Region::Plane {
        axis,
        value,
        within: None,
    })
}

pub fn run(a: Args) -> swimnet::Result<()> {
    if !a.time.is_finite() || a.time < 0.0 {
        return Err(Error::invalid(
            "--time",
            format!("{}: expected a time ≥ 0 in s", a.time),
        ));
    }
    let within = match &a.r#box {
        Some(b) => {
            if b.len() != 6 || b.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    "--box",
                    format!("{b:?}: expected six finite numbers x0,x1,y0,y1,z0,z1 (μm)"),
                ));
            }
            Some((DVec3::new(b[0], b[2], b[4]), DVec3::new(b[1], b[3], b[5])))
        }
        None => None,
    };
    let region = match (&a.plane, within) {
        (Some(p), within) => Some(match plane(p)? {
            Region::Plane { axis, value, .. } => Region::Plane {
                axis,
                value,
                within,
            },
            other => other,
        }),
        (None, Some((lo, hi))) => Some(Region::Box { lo, hi }),
        (None, None) => None,
    };
    let req = FlowRequest {
        time: a.time,
        region,
        grid: a.grid.clone(),
        backend: a.backend,
        out: a.out.clone().unwrap_or_else(|| a.dir.join("flow")),
    };
    let out = swimnet::plot::flow::flow(&a.dir, &req)?;
    let fluid: Vec<f64> = out
        .parts
        .total
        .iter()
        .zip(&out.parts.fluid)
        .filter(|(_, &f)| f)
        .map(|(u, _)| u.length())
        .collect();
    let top = fluid.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "snapshot {} at t = {} s: {} points ({} in the fluid), largest speed {top:.4} μm/s",
        out.id,
        out.t,
        out.parts.total.len(),
        fluid.len()
    );
    for f in &out.files {
        outln!("{}", f.display());
    }
    Ok(())
}

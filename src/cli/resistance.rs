//! `swimnet resistance`: the 6×6 resistance matrix of a mesh or a generated sphere.

use std::path::PathBuf;

use glam::DVec3;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::bem::{rigid::resistance_matrix, Surface};
use swimnet::mesh::{gmsh, sphere};
use swimnet::quadrature::QuadParams;
use swimnet::Error;

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("body").required(true).args(["mesh", "sphere"])))]
pub struct Args {
    /// A Gmsh MSH file (ASCII 2.2 or 4.1) with six-node triangles.
    #[arg(long, value_name = "FILE")]
    pub mesh: Option<PathBuf>,
    /// A generated sphere of this radius (μm), centred at the origin.
    #[arg(long, value_name = "RADIUS", allow_negative_numbers = true)]
    pub sphere: Option<f64>,
    /// Vertices of the generated sphere.
    #[arg(long, default_value_t = 115, requires = "sphere")]
    pub vertices: usize,
    /// Regularization ε (μm).
    #[arg(long, default_value_t = 4e-5, allow_negative_numbers = true)]
    pub epsilon: f64,
    /// Viscosity μ (mPa·s).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub viscosity: f64,
    /// Print JSON: {"matrix": 6×6, "nodes": N, "elements": M}.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: Args) -> swimnet::Result<()> {
    if !(a.epsilon.is_finite() && a.epsilon > 0.0) {
        return Err(Error::invalid(
            "--epsilon",
            format!("{}: expected a positive length in μm", a.epsilon),
        ));
    }
    if !(a.viscosity.is_finite() && a.viscosity > 0.0) {
        return Err(Error::invalid(
            "--viscosity",
            format!("{}: expected a positive viscosity in mPa·s", a.viscosity),
        ));
    }
    let mesh = match (&a.mesh, a.sphere) {
        (Some(p), _) => {
            let m = gmsh::read(p)?;
            m.validate(&p.display().to_string())?;
            m
        }
        (None, Some(r)) => {
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::invalid(
                    "--sphere",
                    format!("{r}: expected a positive radius in μm"),
                ));
            }
            sphere::sphere(r, a.vertices, DVec3::ZERO)?
        }
        (None, None) => unreachable!("clap requires --mesh or --sphere"),
    };
    let (nodes, elements) = (mesh.nodes.len(), mesh.elements.len());
    let surface = Surface::new(mesh, QuadParams::default());
    let r = resistance_matrix(
        &surface,
        &CpuEvaluator::default(),
        a.epsilon,
        a.viscosity,
        DVec3::ZERO,
    )?;
    if a.json {
        let v = serde_json::json!({ "matrix": r, "nodes": nodes, "elements": elements });
        outln!("{v}");
    } else {
        outln!("resistance matrix (F, T) = R (U, Ω) about the origin; {nodes} nodes, {elements} elements");
        outln!("units: fN/(μm/s), fN/(rad/s), fN·μm/(μm/s), fN·μm/(rad/s)");
        for row in &r {
            let s: Vec<String> = row.iter().map(|x| format!("{x:>13.6e}")).collect();
            outln!("{}", s.join(" "));
        }
    }
    Ok(())
}

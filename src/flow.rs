//! The fluid's velocity anywhere, from a saved snapshot (`swimnet flow`): SPEC §2's sum of
//! every force in the fluid,
//!
//! ```text
//! u(x) = ∫ S_εS(x − ξ) f_S(ξ) dS  +  Σ_i S_εN(x − y_i) (g + f_R)(y_i)  +  Σ_anchors S_εN(x − y_a) f_A
//!        [+ with body_flow = "sphere": the body's exact reflections of the nodes' forces near it]
//! ```
//!
//! evaluated with the model's own sums (the swimmer's quadrature with its near-field
//! refinement, the point sums, the sphere's reflection), in the swimmer frame as the solve
//! does, from what the snapshot saved: the tractions, g + f_R and f_A, the rigid motion. No
//! solve is repeated. The anchors' part is always included — it is the fluid's velocity —
//! and kept apart as well: with `network.anchor_flow = "anchors_and_swimmer"` (the paper's
//! equation 13 as printed) the free nodes moved without it.
//!
//! Points inside the body, or inside a generated flagellum's tube, are masked (the field
//! there is the regularized boundary integral's interior, not fluid).

use glam::DVec3;
use std::path::Path;

use crate::backend::Evaluator;
use crate::bem::swimmer::SwimmerModel;
use crate::config::LoadedConfig;
use crate::error::{Error, Result};
use crate::mesh::helix::Centreline;
use crate::mesh::vtk::VtuData;
use crate::output::snapshots::{SnapshotInstant, Snapshots};
use crate::output::RunDir;
use crate::solve::{AnchorFlow, BodyFlow, SphereImages};

/// One snapshot of a run with the forces that were in the fluid, lab frame.
#[derive(Clone, Debug)]
pub struct SavedInstant {
    pub t: f64,
    pub id: String,
    pub instant: SnapshotInstant,
    /// Swimmer nodes (lab) and their tractions.
    pub swimmer_nodes: Vec<DVec3>,
    pub traction: Vec<DVec3>,
    /// Network nodes, g + f_R, f_A (zero at free nodes), velocities, anchored flags.
    pub positions: Vec<DVec3>,
    pub force: Vec<DVec3>,
    pub anchor_force: Vec<DVec3>,
    pub velocity: Vec<DVec3>,
    pub anchored: Vec<bool>,
    /// Links (i, j) that are intact.
    pub links: Vec<(usize, usize)>,
}

/// A point field of a VTU as vectors, or a clear error naming the file and field.
fn vectors(data: &VtuData, name: &str, file: &Path) -> Result<Vec<DVec3>> {
    let v = data
        .point_data
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| v.as_slice())
        .ok_or_else(|| {
            Error::mesh(
                file.display().to_string(),
                format!(
                    "no point data {name:?} (a run made by a swimnet older than the flow's \
                     inputs in its snapshots; run it again to have them)"
                ),
            )
        })?;
    if v.len() != 3 * data.points.len() {
        return Err(Error::mesh(
            file.display().to_string(),
            format!(
                "point data {name:?} has {} values for {} points",
                v.len(),
                data.points.len()
            ),
        ));
    }
    Ok(v.chunks(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect())
}

impl SavedInstant {
    /// Snapshot `id` (taken at `t`) of the run in `run`.
    pub fn read(run: &RunDir, t: f64, id: &str) -> Result<Self> {
        let instant = SnapshotInstant::read(run.path(), id)?;
        let sw_path = run.file(&Snapshots::file("swimmer", id));
        let net_path = run.file(&Snapshots::file("network", id));
        let swimmer = VtuData::read(&sw_path)?;
        let network = VtuData::read(&net_path)?;
        let traction = vectors(&swimmer, "traction", &sw_path)?;
        let n = network.points.len();
        let (force, anchor_force, velocity, anchored) = if n == 0 {
            Default::default()
        } else {
            let anchored = network
                .point_data
                .iter()
                .find(|(n, _)| n == "anchored")
                .map(|(_, v)| v.iter().map(|&a| a != 0.0).collect())
                .unwrap_or_else(|| vec![false; n]);
            (
                vectors(&network, "force", &net_path)?,
                vectors(&network, "anchor_force", &net_path)?,
                vectors(&network, "velocity", &net_path)?,
                anchored,
            )
        };
        let intact = network.cell("intact").unwrap_or(&[]);
        let links = network
            .cells
            .iter()
            .enumerate()
            .filter(|(e, (_, c))| c.len() == 2 && intact.get(*e).copied().unwrap_or(1.0) != 0.0)
            .map(|(_, (_, c))| (c[0], c[1]))
            .collect();
        Ok(SavedInstant {
            t,
            id: id.into(),
            instant,
            swimmer_nodes: swimmer.points,
            traction,
            positions: network.points,
            force,
            anchor_force,
            velocity,
            anchored,
            links,
        })
    }

    /// X.
    pub fn centre(&self) -> DVec3 {
        DVec3::from_array(self.instant.centre)
    }
}

/// The velocity at a set of points, in parts (lab frame, μm/s). Masked points have zeros.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlowParts {
    /// The sum of the parts.
    pub total: Vec<DVec3>,
    /// The swimmer's tractions.
    pub swimmer: Vec<DVec3>,
    /// g + f_R at the network's nodes, with their reflections in the body where
    /// body_flow = "sphere".
    pub network: Vec<DVec3>,
    /// f_A at the anchors.
    pub anchors: Vec<DVec3>,
    /// Whether each point is in the fluid (false inside the body or the flagellum's tube).
    pub fluid: Vec<bool>,
}

/// What the field needs of the run's model: the swimmer's surface in its own frame, ε_N, μ,
/// the reflections, the masks.
pub struct FlowModel {
    pub model: SwimmerModel,
    pub node_epsilon: f64,
    pub viscosity: f64,
    pub body_radius: f64,
    pub images: Option<SphereImages>,
    pub anchor_flow: AnchorFlow,
    /// The generated flagellum's centreline and tube radius (None for a flagellum from a file).
    tube: Option<(Centreline, f64)>,
}

impl FlowModel {
    pub fn new(cfg: &LoadedConfig) -> Result<Self> {
        let c = &cfg.config;
        let model = crate::setup::swimmer::model(cfg)?;
        let images = match c.network.contact.body_flow {
            BodyFlow::Sphere => Some(SphereImages::new(
                c.swimmer.body_radius,
                c.network.epsilon,
                c.fluid.viscosity,
            )?),
            BodyFlow::Mesh => None,
        };
        let tube = c.mesh.flagellum_file.is_none().then(|| {
            (
                Centreline::new(c.helix()),
                0.5 * c.swimmer.flagellum_diameter,
            )
        });
        Ok(FlowModel {
            model,
            node_epsilon: c.network.epsilon,
            viscosity: c.fluid.viscosity,
            body_radius: c.swimmer.body_radius,
            images,
            anchor_flow: c.network.anchor_flow,
            tube,
        })
    }

    /// The snapshot's swimmer must be this model's, placed by its instant: the same node count
    /// and every node where X + R_F p puts it (to 10⁻⁹ of the body's radius).
    pub fn check(&self, s: &SavedInstant, source: &str) -> Result<()> {
        let nodes = self.model.nodes();
        if nodes.len() != s.swimmer_nodes.len() || s.traction.len() != nodes.len() {
            return Err(Error::mesh(
                source,
                format!(
                    "snapshot {}: {} swimmer nodes, the run's config makes {}",
                    s.id,
                    s.swimmer_nodes.len(),
                    nodes.len()
                ),
            ));
        }
        let (x, r) = (s.centre(), s.instant.rotation());
        let worst = nodes
            .iter()
            .zip(&s.swimmer_nodes)
            .map(|(&p, &q)| (x + r * p - q).length())
            .fold(0.0, f64::max);
        // The VTU keeps 13 digits: a run of this config is within 10⁻¹¹ μm.
        if worst > 1e-6 {
            return Err(Error::mesh(
                source,
                format!(
                    "snapshot {}: its swimmer nodes are up to {worst:.3e} μm from where the run's \
                     config and the snapshot's placement put them",
                    s.id
                ),
            ));
        }
        Ok(())
    }

    /// Whether a lab point is in the fluid at the instant.
    pub(crate) fn in_fluid(&self, s: &SavedInstant, x: DVec3) -> bool {
        let q = s.instant.rotation().transpose() * (x - s.centre());
        if q.length() < self.body_radius {
            return false;
        }
        match &self.tube {
            Some((line, radius)) => q.x > 0.0 || line.distance(q) >= *radius,
            None => true,
        }
    }

    /// The velocity at `targets` (lab), in parts. `mask`: zero the points outside the fluid
    /// (else every point is evaluated, e.g. on the swimmer's own nodes).
    pub fn velocities(
        &self,
        eval: &dyn Evaluator,
        s: &SavedInstant,
        targets: &[DVec3],
        mask: bool,
    ) -> Result<FlowParts> {
        let (x, r) = (s.centre(), s.instant.rotation());
        let rt = r.transpose();
        let fluid: Vec<bool> = targets
            .iter()
            .map(|&p| !mask || self.in_fluid(s, p))
            .collect();
        let keep: Vec<usize> = (0..targets.len()).filter(|&k| fluid[k]).collect();
        let sw = |v: &[DVec3]| -> Vec<DVec3> { v.iter().map(|&a| rt * a).collect() };
        let tgt: Vec<DVec3> = keep.iter().map(|&k| rt * (targets[k] - x)).collect();
        let m = keep.len();
        let mu = self.viscosity;
        let mut u_s = vec![DVec3::ZERO; m];
        eval.surface_velocities(
            &tgt,
            &self.model.surface,
            &sw(&s.traction),
            self.model.epsilon,
            mu,
            &mut u_s,
        );
        let (mut u_n, mut u_a) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
        if !s.positions.is_empty() {
            let pos: Vec<DVec3> = s.positions.iter().map(|&p| rt * (p - x)).collect();
            let force = sw(&s.force);
            eval.point_velocities(&tgt, &pos, &force, self.node_epsilon, mu, &mut u_n);
            let anchors: Vec<usize> = (0..pos.len()).filter(|&k| s.anchored[k]).collect();
            if !anchors.is_empty() {
                let ap: Vec<DVec3> = anchors.iter().map(|&k| pos[k]).collect();
                let af: Vec<DVec3> = anchors.iter().map(|&k| rt * s.anchor_force[k]).collect();
                eval.point_velocities(&tgt, &ap, &af, self.node_epsilon, mu, &mut u_a);
            }
            if let Some(images) = &self.images {
                let c = self.model.centre;
                let rel: Vec<DVec3> = pos.iter().map(|&p| p - c).collect();
                let im = images.reflect(&rel, &force, |k| s.anchored[k])?;
                let rel_t: Vec<DVec3> = tgt.iter().map(|&p| p - c).collect();
                im.add_velocities(&rel_t, &mut u_n);
            }
        }
        let n = targets.len();
        let mut out = FlowParts {
            total: vec![DVec3::ZERO; n],
            swimmer: vec![DVec3::ZERO; n],
            network: vec![DVec3::ZERO; n],
            anchors: vec![DVec3::ZERO; n],
            fluid,
        };
        for (j, &k) in keep.iter().enumerate() {
            out.swimmer[k] = r * u_s[j];
            out.network[k] = r * u_n[j];
            out.anchors[k] = r * u_a[j];
            out.total[k] = out.swimmer[k] + out.network[k] + out.anchors[k];
        }
        Ok(out)
    }
}

/// Where the field is evaluated: a plane (an axis held at a value) or a box, with the grid's
/// points per axis.
#[derive(Clone, Debug, PartialEq)]
pub enum Region {
    /// `axis` (0 x, 1 y, 2 z) = value; the plane's extent is the domain's in the other axes,
    /// or that of the box `within` (which must contain the plane).
    Plane {
        axis: usize,
        value: f64,
        within: Option<(DVec3, DVec3)>,
    },
    /// Lower and upper corners.
    Box { lo: DVec3, hi: DVec3 },
}

/// A regular grid of points: VTK image data.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowGrid {
    pub origin: DVec3,
    pub spacing: DVec3,
    /// Points per axis (1 along a plane's normal).
    pub dims: [usize; 3],
    /// The plane's normal axis, for a plane.
    pub plane_axis: Option<usize>,
}

impl FlowGrid {
    /// The points, x fastest (VTK's order).
    pub fn points(&self) -> Vec<DVec3> {
        let [nx, ny, nz] = self.dims;
        let mut p = Vec::with_capacity(nx * ny * nz);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    p.push(self.origin + self.spacing * DVec3::new(i as f64, j as f64, k as f64));
                }
            }
        }
        p
    }
}

/// The box of the network's nodes and the swimmer's at an instant, widened on every side by
/// `fraction` of its largest side (at least `least` μm).
fn widened_box(s: &SavedInstant, fraction: f64, least: f64) -> (DVec3, DVec3) {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in s.positions.iter().chain(&s.swimmer_nodes) {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let pad = (fraction * (hi - lo).max_element()).max(least);
    (lo - DVec3::splat(pad), hi + DVec3::splat(pad))
}

/// The default extent of a plane: the network and the swimmer, widened by a tenth (at least
/// 1 μm).
pub fn domain(s: &SavedInstant) -> (DVec3, DVec3) {
    widened_box(s, 0.1, 1.0)
}

/// Where a plane or box may be: the network and the swimmer widened by half their largest
/// side (at least 2 μm). It only catches a plane or box put where nothing is (a typo): the
/// field is defined everywhere.
pub fn limits(s: &SavedInstant) -> (DVec3, DVec3) {
    widened_box(s, 0.5, 2.0)
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// The grid of `region` at an instant with `grid` points per axis (two for a plane, three
/// for a box; None: 200 along the longest side, the others in proportion). A plane outside
/// the domain, a box not inside it, or fewer than two points on an axis are refused, named.
pub fn grid(s: &SavedInstant, region: &Region, grid: Option<&[usize]>) -> Result<FlowGrid> {
    let (dlo, dhi) = limits(s);
    let checked_box = |lo: DVec3, hi: DVec3| -> Result<()> {
        for a in 0..3 {
            if lo[a].partial_cmp(&hi[a]) != Some(std::cmp::Ordering::Less) {
                return Err(Error::invalid(
                    "--box",
                    format!(
                        "{0} from {1} to {2}: expected {0}0 < {0}1",
                        AXES[a], lo[a], hi[a]
                    ),
                ));
            }
        }
        if lo.cmplt(dlo).any() || hi.cmpgt(dhi).any() {
            return Err(Error::invalid(
                "--box",
                format!(
                    "{lo} … {hi} reaches outside the domain at t = {} s ({dlo:.3} … {dhi:.3} μm: the network and the swimmer, widened by half)",
                    s.t
                ),
            ));
        }
        Ok(())
    };
    let (lo, hi, plane_axis) = match *region {
        Region::Plane {
            axis,
            value,
            within,
        } => {
            if !(value >= dlo[axis] && value <= dhi[axis]) {
                return Err(Error::invalid(
                    "--plane",
                    format!(
                        "{}={value} is outside the domain at t = {} s ({} from {:.3} to {:.3} μm: the network and the swimmer, widened by half)",
                        AXES[axis], s.t, AXES[axis], dlo[axis], dhi[axis]
                    ),
                ));
            }
            let (mut lo, mut hi) = domain(s);
            if let Some((blo, bhi)) = within {
                checked_box(blo, bhi)?;
                if value < blo[axis] || value > bhi[axis] {
                    return Err(Error::invalid(
                        "--plane",
                        format!(
                            "{}={value} is outside the --box ({} from {} to {} μm)",
                            AXES[axis], AXES[axis], blo[axis], bhi[axis]
                        ),
                    ));
                }
                (lo, hi) = (blo, bhi);
            }
            lo[axis] = value;
            hi[axis] = value;
            (lo, hi, Some(axis))
        }
        Region::Box { lo, hi } => {
            checked_box(lo, hi)?;
            (lo, hi, None)
        }
    };
    let free: Vec<usize> = (0..3).filter(|&a| Some(a) != plane_axis).collect();
    let counts: Vec<usize> = match grid {
        Some(g) => {
            if g.len() != free.len() {
                return Err(Error::invalid(
                    "--grid",
                    format!(
                        "{} numbers for a {}: expected {} (points along {})",
                        g.len(),
                        if plane_axis.is_some() { "plane" } else { "box" },
                        free.len(),
                        free.iter().map(|&a| AXES[a]).collect::<Vec<_>>().join(", ")
                    ),
                ));
            }
            if let Some(n) = g.iter().find(|&&n| !(2..=4096).contains(&n)) {
                return Err(Error::invalid(
                    "--grid",
                    format!("{n} points on an axis: expected 2 to 4096"),
                ));
            }
            g.to_vec()
        }
        None => {
            let longest = free.iter().map(|&a| hi[a] - lo[a]).fold(0.0, f64::max);
            free.iter()
                .map(|&a| ((200.0 * (hi[a] - lo[a]) / longest).round() as usize).max(2))
                .collect()
        }
    };
    let mut dims = [1usize; 3];
    let mut spacing = DVec3::ONE;
    for (&a, &n) in free.iter().zip(&counts) {
        dims[a] = n;
        spacing[a] = (hi[a] - lo[a]) / (n - 1) as f64;
    }
    Ok(FlowGrid {
        origin: lo,
        spacing,
        dims,
        plane_axis,
    })
}

/// The field on a grid as VTK XML image data (.vti, ASCII): point data `velocity` (μm/s),
/// `speed`, `fluid` (1 in the fluid, 0 masked), and the parts `velocity_swimmer`,
/// `velocity_network`, `velocity_anchors`.
pub(crate) fn write_vti(path: &Path, g: &FlowGrid, f: &FlowParts) -> Result<()> {
    use std::fmt::Write as _;
    let [nx, ny, nz] = g.dims;
    let extent = format!("0 {} 0 {} 0 {}", nx - 1, ny - 1, nz - 1);
    let mut s = String::new();
    let _ = write!(
        s,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"0.1\" byte_order=\"LittleEndian\">\n\
         <ImageData WholeExtent=\"{extent}\" Origin=\"{:.12e} {:.12e} {:.12e}\" Spacing=\"{:.12e} {:.12e} {:.12e}\">\n\
         <Piece Extent=\"{extent}\">\n<PointData Vectors=\"velocity\" Scalars=\"speed\">\n",
        g.origin.x, g.origin.y, g.origin.z, g.spacing.x, g.spacing.y, g.spacing.z
    );
    let vector = |s: &mut String, name: &str, v: &[DVec3]| {
        let _ = writeln!(
            s,
            "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"ascii\">"
        );
        for a in v {
            let _ = write!(s, "{:.9e} {:.9e} {:.9e} ", a.x, a.y, a.z);
        }
        s.push_str("\n</DataArray>\n");
    };
    vector(&mut s, "velocity", &f.total);
    s.push_str("<DataArray type=\"Float64\" Name=\"speed\" format=\"ascii\">\n");
    for a in &f.total {
        let _ = write!(s, "{:.9e} ", a.length());
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"UInt8\" Name=\"fluid\" format=\"ascii\">\n");
    for &b in &f.fluid {
        let _ = write!(s, "{} ", b as u8);
    }
    s.push_str("\n</DataArray>\n");
    vector(&mut s, "velocity_swimmer", &f.swimmer);
    vector(&mut s, "velocity_network", &f.network);
    vector(&mut s, "velocity_anchors", &f.anchors);
    s.push_str("</PointData>\n</Piece>\n</ImageData>\n</VTKFile>\n");
    crate::files::write_atomic(path, s.as_bytes())
}

/// A snapshot's time and id nearest to `t`; a time outside the snapshots' span (beyond half
/// an interval) is refused, naming the span; a run without snapshots too.
pub(crate) fn nearest_snapshot(run: &RunDir, t: f64) -> Result<(f64, String)> {
    let snaps = run.snapshots()?;
    if snaps.list.is_empty() {
        return Err(Error::invalid(
            "run directory",
            format!(
                "{}: no snapshots (swimmer.pvd is missing or empty; run.vtk_interval = 0 writes none)",
                run.path().display()
            ),
        ));
    }
    let picked = snaps.pick(Some(&[t])).map_err(|e| match e {
        Error::Invalid { message, .. } => Error::invalid("--time", message),
        other => other,
    })?;
    Ok(picked[0].clone())
}

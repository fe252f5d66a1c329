//! Snapshots for ParaView: `vtk/swimmer_NNNNN.vtu` and `vtk/network_NNNNN.vtu` at chosen times,
//! indexed by `swimmer.pvd` and `network.pvd` (collections with the time of each file), which
//! are rewritten (atomically) after every snapshot; beside each pair `vtk/instant_NNNNN.json`,
//! the swimmer's rigid motion at that instant ([`SnapshotInstant`]). With the tractions in the
//! swimmer's file and the node forces in the network's, a snapshot holds every force in the
//! fluid, so the flow anywhere can be made from it without a solve (`crate::flow`).

use std::path::Path;

use glam::DVec3;

use super::{io, write_atomic};
use crate::error::{Error, Result};
use crate::mesh::vtk::{self, Field, Grid};
use crate::sim::Simulation;

/// The two series of snapshot files.
const SERIES: [&str; 2] = ["swimmer", "network"];

/// The snapshots of a run: (t, id) of each, id the five-digit number in the file names.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshots {
    pub list: Vec<(f64, String)>,
}

impl Snapshots {
    /// Write the snapshot at `t` of swimmer and network into `dir` and index it.
    pub fn write(
        &mut self,
        dir: &Path,
        t: f64,
        swimmer: &Grid,
        network: &Grid,
        instant: &SnapshotInstant,
    ) -> Result<()> {
        let id = format!("{:05}", self.list.len());
        swimmer.write_vtu(&dir.join(Self::file(SERIES[0], &id)))?;
        network.write_vtu(&dir.join(Self::file(SERIES[1], &id)))?;
        let json = serde_json::to_string_pretty(instant).expect("plain numbers serialize");
        write_atomic(&dir.join(Self::instant_file(&id)), json.as_bytes())?;
        self.list.push((t, id));
        for prefix in SERIES {
            write_atomic(
                &dir.join(format!("{prefix}.pvd")),
                self.pvd(prefix).as_bytes(),
            )?;
        }
        Ok(())
    }

    /// The snapshot of `sim` at the state `y` at `t` into `dir` (the latest solution must be
    /// the one at that state: it gives the tractions, the node velocities and f_A), with every
    /// force in the fluid: the tractions (swimmer), g + f_R and f_A (network), and the rigid
    /// motion (`vtk/instant_NNNNN.json`).
    pub fn take(&mut self, dir: &Path, sim: &Simulation, t: f64, y: &[f64]) -> Result<()> {
        let state = sim.dynamics.layout.view(y);
        let (_, rf) = state.orientations();
        let model = &sim.dynamics.system.model;
        let mesh = crate::mesh::Mesh {
            nodes: sim.swimmer_nodes_lab_at(y),
            elements: model.surface.mesh.elements.clone(),
            ..Default::default()
        };
        let last = &sim.dynamics.last;
        let traction: Vec<DVec3> = last.traction.iter().map(|&f| rf * f).collect();
        let mut swimmer = vtk::swimmer_grid(&mesh, model.n_body_elements);
        if traction.len() == mesh.nodes.len() {
            swimmer.point_data.push(Field::Vector("traction", traction));
        }
        let net = &sim.dynamics.network;
        let mut pos = Vec::with_capacity(net.node_count());
        state.nodes_into(&mut pos);
        let mut network = crate::network::vtk::grid(net, &pos, state.rest_lengths());
        if net.node_count() > 0 {
            let mut repulsion = sim.dynamics.repulsion;
            repulsion.centre = state.centre();
            let (mut links, mut rep, mut force) = (Vec::new(), Vec::new(), Vec::new());
            net.known_forces(
                &pos,
                state.rest_lengths(),
                &repulsion,
                &mut links,
                &mut rep,
                &mut force,
            );
            let mut anchor = vec![DVec3::ZERO; net.node_count()];
            for (&a, &f) in sim.dynamics.system.anchors.iter().zip(&last.anchor_force) {
                anchor[a] = f;
            }
            let mut velocity = last.node_velocity.clone();
            velocity.resize(net.node_count(), DVec3::ZERO);
            network.point_data.push(Field::Vector("velocity", velocity));
            network.point_data.push(Field::Vector("force", force));
            network
                .point_data
                .push(Field::Vector("anchor_force", anchor));
        }
        let rows = rf.transpose().to_cols_array_2d();
        let instant = SnapshotInstant {
            t,
            centre: state.centre().to_array(),
            rotation: rows,
            velocity: last.velocity.to_array(),
            body_rate: last.body_rate.to_array(),
            motor_rate: last.motor_rate,
        };
        self.write(dir, t, &swimmer, &network, &instant)
    }

    /// The file of one snapshot, relative to the run folder.
    pub fn file(prefix: &str, id: &str) -> String {
        format!("vtk/{prefix}_{id}.vtu")
    }

    /// The snapshots nearest to `times` (each once), or four spread over the run. A time outside
    /// the snapshots' span (beyond half a snapshot interval) is refused, naming the span.
    pub(crate) fn pick(&self, times: Option<&[f64]>) -> Result<Vec<(f64, String)>> {
        let list = &self.list;
        if list.is_empty() {
            return Ok(Vec::new());
        }
        if let Some(ts) = times {
            let (first, last) = (list[0].0, list[list.len() - 1].0);
            let slack = if list.len() > 1 {
                0.5 * (last - first) / (list.len() - 1) as f64
            } else {
                0.0
            } + 1e-9 * last.abs().max(1.0);
            if let Some(t) = ts.iter().find(|&&t| t < first - slack || t > last + slack) {
                return Err(Error::invalid(
                    "--times",
                    format!(
                        "{t} s is outside the run's snapshots (t = {first} … {last} s, {} of them)",
                        list.len()
                    ),
                ));
            }
        }
        let mut picked: Vec<usize> = match times {
            Some(ts) => ts
                .iter()
                .map(|&t| {
                    (0..list.len())
                        .min_by(|&a, &b| (list[a].0 - t).abs().total_cmp(&(list[b].0 - t).abs()))
                        .expect("not empty")
                })
                .collect(),
            None => {
                let n = list.len().min(4);
                (0..n)
                    .map(|k| {
                        if n == 1 {
                            0
                        } else {
                            k * (list.len() - 1) / (n - 1)
                        }
                    })
                    .collect()
            }
        };
        picked.dedup();
        Ok(picked.into_iter().map(|i| list[i].clone()).collect())
    }

    /// The swimmer's motion at one snapshot, relative to the run folder.
    pub(crate) fn instant_file(id: &str) -> String {
        format!("vtk/instant_{id}.json")
    }

    /// The collection file of one series.
    pub fn pvd(&self, prefix: &str) -> String {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
        );
        for (t, id) in &self.list {
            s += &format!(
                "<DataSet timestep=\"{t:.9e}\" part=\"0\" file=\"{}\"/>\n",
                Self::file(prefix, id)
            );
        }
        s += "</Collection>\n</VTKFile>\n";
        s
    }

    /// The snapshots of the run in `dir`, from its swimmer.pvd (none when there is no file).
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join("swimmer.pvd");
        if !path.exists() {
            return Ok(Snapshots::default());
        }
        let text = io(&path, std::fs::read_to_string(&path))?;
        Self::parse(&text, &path.display().to_string())
    }

    fn parse(text: &str, name: &str) -> Result<Self> {
        let bad = |m: String| Error::Config {
            file: name.into(),
            message: m,
        };
        let attr = |line: &str, key: &str| -> Option<String> {
            let start = line.find(&format!("{key}=\""))? + key.len() + 2;
            let len = line[start..].find('"')?;
            Some(line[start..start + len].to_string())
        };
        let mut list = Vec::new();
        for (i, line) in text.lines().enumerate() {
            if !line.trim_start().starts_with("<DataSet") {
                continue;
            }
            let t = attr(line, "timestep")
                .and_then(|v| v.parse::<f64>().ok())
                .ok_or_else(|| bad(format!("line {}: a DataSet without a timestep", i + 1)))?;
            let file = attr(line, "file")
                .ok_or_else(|| bad(format!("line {}: a DataSet without a file", i + 1)))?;
            let id = file
                .strip_prefix("vtk/swimmer_")
                .and_then(|f| f.strip_suffix(".vtu"))
                .ok_or_else(|| bad(format!("line {}: unexpected file {file:?}", i + 1)))?;
            list.push((t, id.to_string()));
        }
        Ok(Snapshots { list })
    }
}

/// The swimmer's placement and rigid motion at a snapshot (lab frame): what, with the
/// snapshot's tractions and node forces, gives the flow at any point.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SnapshotInstant {
    /// s.
    pub t: f64,
    /// X, the body centre, μm.
    pub centre: [f64; 3],
    /// R_F (swimmer frame → lab), row by row: a swimmer node p (in the frame the body and the
    /// flagellum share, SPEC §7) is at X + R_F p.
    pub rotation: [[f64; 3]; 3],
    /// U, μm/s.
    pub velocity: [f64; 3],
    /// Ω_B, 1/s.
    pub body_rate: [f64; 3],
    /// Ω_F, 1/s (about the swimmer's axis).
    pub motor_rate: f64,
}

impl SnapshotInstant {
    /// R_F.
    pub fn rotation(&self) -> glam::DMat3 {
        glam::DMat3::from_cols_array_2d(&self.rotation).transpose()
    }

    /// The instant of snapshot `id` of the run in `dir`; a clear error for a run made before
    /// snapshots kept it.
    pub fn read(dir: &Path, id: &str) -> Result<Self> {
        let path = dir.join(Snapshots::instant_file(id));
        if !path.exists() {
            return Err(Error::invalid(
                "run directory",
                format!(
                    "{}: snapshot {id} has no {} (the run was made by a swimnet older than \
                     the flow's inputs in its snapshots; run it again to have them)",
                    dir.display(),
                    Snapshots::instant_file(id)
                ),
            ));
        }
        let text = io(&path, std::fs::read_to_string(&path))?;
        serde_json::from_str(&text).map_err(|e| Error::Config {
            file: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_index_reads_back() {
        let s = Snapshots {
            list: vec![(0.0, "00000".into()), (0.05, "00001".into())],
        };
        let back = Snapshots::parse(&s.pvd("swimmer"), "swimmer.pvd").unwrap();
        assert_eq!(back, s);
        assert!(s.pvd("network").contains("file=\"vtk/network_00001.vtu\""));
        let e = Snapshots::parse("<DataSet part=\"0\" file=\"x\"/>\n", "s.pvd")
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.pvd") && e.contains("timestep"), "{e}");
    }
}

//! A network as a VTK grid of lines: point data `anchored`; cell data `strain`
//! (|y_j − y_i|/ℓ − 1, against the current rest length), `stretch` (|y_j − y_i|/ℓ0),
//! `intact`, `stiffness`. A run's snapshots add point data `velocity`, `force` (g + f_R, the
//! known force each node exerts on the fluid) and `anchor_force` (f_A; zero at free nodes).

use glam::DVec3;
use std::path::Path;

use super::Network;
use crate::error::Result;
use crate::mesh::vtk::{Field, Grid, VTK_LINE};

pub fn grid<'a>(net: &'a Network, pos: &'a [DVec3], rest: &[f64]) -> Grid<'a> {
    let l = &net.links;
    let len = |e: usize| (pos[l.j[e] as usize] - pos[l.i[e] as usize]).length();
    Grid {
        title: "swimnet network",
        points: pos,
        cells: (0..l.len())
            .map(|e| (VTK_LINE, vec![l.i[e] as usize, l.j[e] as usize]))
            .collect(),
        point_data: vec![Field::Scalar(
            "anchored",
            net.anchored.iter().map(|&a| a as u8 as f64).collect(),
        )],
        cell_data: vec![
            Field::Scalar(
                "strain",
                (0..l.len()).map(|e| len(e) / rest[e] - 1.0).collect(),
            ),
            Field::Scalar(
                "stretch",
                (0..l.len()).map(|e| len(e) / l.rest_length0[e]).collect(),
            ),
            Field::Scalar("intact", l.intact.iter().map(|&a| a as u8 as f64).collect()),
            Field::Scalar("stiffness", l.stiffness.clone()),
        ],
    }
}

/// Write the network in its initial state.
pub fn write(net: &Network, path: &Path) -> Result<()> {
    grid(net, &net.positions, &net.links.rest_length).write(path)
}

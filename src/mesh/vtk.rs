//! Legacy ASCII VTK unstructured grids, which ParaView opens directly. Quadratic triangles are
//! VTK cell type 22 (node order as Gmsh's), links are type 3 (lines).

use glam::DVec3;
use std::fmt::Write as _;
use std::path::Path;

use super::Mesh;
use crate::error::Result;

pub const VTK_LINE: u8 = 3;
pub const VTK_QUADRATIC_TRIANGLE: u8 = 22;

/// Data attached to points or cells.
pub enum Field<'a> {
    Scalar(&'a str, Vec<f64>),
    Vector(&'a str, Vec<DVec3>),
}

/// One grid: points, cells (type and node indices) and data.
pub struct Grid<'a> {
    pub title: &'a str,
    pub points: &'a [DVec3],
    pub cells: Vec<(u8, Vec<usize>)>,
    pub point_data: Vec<Field<'a>>,
    pub cell_data: Vec<Field<'a>>,
}

fn write_fields(s: &mut String, fields: &[Field]) {
    for f in fields {
        match f {
            Field::Scalar(name, v) => {
                let _ = writeln!(s, "SCALARS {name} double 1\nLOOKUP_TABLE default");
                for x in v {
                    let _ = writeln!(s, "{x:.9e}");
                }
            }
            Field::Vector(name, v) => {
                let _ = writeln!(s, "VECTORS {name} double");
                for x in v {
                    let _ = writeln!(s, "{:.9e} {:.9e} {:.9e}", x.x, x.y, x.z);
                }
            }
        }
    }
}

impl Grid<'_> {
    pub fn to_string_vtk(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# vtk DataFile Version 3.0\n{}\nASCII\nDATASET UNSTRUCTURED_GRID",
            self.title
        );
        let _ = writeln!(s, "POINTS {} double", self.points.len());
        for p in self.points {
            let _ = writeln!(s, "{:.12e} {:.12e} {:.12e}", p.x, p.y, p.z);
        }
        let size: usize = self.cells.iter().map(|c| c.1.len() + 1).sum();
        let _ = writeln!(s, "CELLS {} {}", self.cells.len(), size);
        for (_, c) in &self.cells {
            let _ = write!(s, "{}", c.len());
            for k in c {
                let _ = write!(s, " {k}");
            }
            s.push('\n');
        }
        let _ = writeln!(s, "CELL_TYPES {}", self.cells.len());
        for (t, _) in &self.cells {
            let _ = writeln!(s, "{t}");
        }
        if !self.point_data.is_empty() {
            let _ = writeln!(s, "POINT_DATA {}", self.points.len());
            write_fields(&mut s, &self.point_data);
        }
        if !self.cell_data.is_empty() {
            let _ = writeln!(s, "CELL_DATA {}", self.cells.len());
            write_fields(&mut s, &self.cell_data);
        }
        s
    }

    /// The grid as a VTK XML unstructured grid (.vtu, ASCII), the format ParaView's .pvd
    /// collections refer to.
    pub fn to_string_vtu(&self) -> String {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n",
        );
        let _ = writeln!(
            s,
            "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
            self.points.len(),
            self.cells.len()
        );
        let xml_fields = |s: &mut String, tag: &str, fields: &[Field]| {
            let _ = writeln!(s, "<{tag}>");
            for f in fields {
                match f {
                    Field::Scalar(name, v) => {
                        let _ = writeln!(
                            s,
                            "<DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">"
                        );
                        for x in v {
                            let _ = write!(s, "{x:.9e} ");
                        }
                    }
                    Field::Vector(name, v) => {
                        let _ = writeln!(
                            s,
                            "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"ascii\">"
                        );
                        for x in v {
                            let _ = write!(s, "{:.9e} {:.9e} {:.9e} ", x.x, x.y, x.z);
                        }
                    }
                }
                let _ = writeln!(s, "\n</DataArray>");
            }
            let _ = writeln!(s, "</{tag}>");
        };
        xml_fields(&mut s, "PointData", &self.point_data);
        xml_fields(&mut s, "CellData", &self.cell_data);
        s += "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
        for p in self.points {
            let _ = write!(s, "{:.12e} {:.12e} {:.12e} ", p.x, p.y, p.z);
        }
        s += "\n</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
        for (_, c) in &self.cells {
            for k in c {
                let _ = write!(s, "{k} ");
            }
        }
        s += "\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
        let mut off = 0;
        for (_, c) in &self.cells {
            off += c.len();
            let _ = write!(s, "{off} ");
        }
        s += "\n</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n";
        for (t, _) in &self.cells {
            let _ = write!(s, "{t} ");
        }
        s += "\n</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";
        s
    }

    /// Write as .vtu, atomically.
    pub fn write_vtu(&self, path: &Path) -> Result<()> {
        crate::files::write_atomic(path, self.to_string_vtu().as_bytes())
    }

    /// Write atomically (temporary file, then rename).
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::files::write_atomic(path, self.to_string_vtk().as_bytes())
    }
}

/// A grid of a mesh's quadratic triangles, with optional point and cell data.
pub fn mesh_grid<'a>(mesh: &'a Mesh, title: &'a str) -> Grid<'a> {
    Grid {
        title,
        points: &mesh.nodes,
        cells: mesh
            .elements
            .iter()
            .map(|e| (VTK_QUADRATIC_TRIANGLE, e.to_vec()))
            .collect(),
        point_data: Vec::new(),
        cell_data: Vec::new(),
    }
}

/// The swimmer's grid: body and flagellum in one mesh (the body's elements first), with the
/// cell data `part` (0 body, 1 flagellum).
pub fn swimmer_grid(mesh: &Mesh, n_body_elements: usize) -> Grid<'_> {
    let mut g = mesh_grid(mesh, "swimnet swimmer");
    g.cell_data.push(Field::Scalar(
        "part",
        (0..mesh.elements.len())
            .map(|e| if e < n_body_elements { 0.0 } else { 1.0 })
            .collect(),
    ));
    g
}

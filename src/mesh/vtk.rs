//! Legacy ASCII VTK unstructured grids, which ParaView opens directly. Quadratic triangles are
//! VTK cell type 22 (node order as Gmsh's), links are type 3 (lines).

use glam::DVec3;
use std::fmt::Write as _;
use std::path::Path;

use super::Mesh;
use crate::error::Result;

pub(crate) const VTK_LINE: u8 = 3;
pub(crate) const VTK_QUADRATIC_TRIANGLE: u8 = 22;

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
    pub(crate) fn to_string_vtk(&self) -> String {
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
    /// collections refer to, written into `w` as it is made (a network of 10⁶ nodes makes a
    /// file of ≈ 1 GB: never held in memory whole).
    pub(crate) fn write_vtu_into(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        w.write_all(
            b"<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n",
        )?;
        writeln!(
            w,
            "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
            self.points.len(),
            self.cells.len()
        )?;
        let xml_fields = |w: &mut dyn std::io::Write,
                          tag: &str,
                          fields: &[Field]|
         -> std::io::Result<()> {
            writeln!(w, "<{tag}>")?;
            for f in fields {
                match f {
                    Field::Scalar(name, v) => {
                        writeln!(
                            w,
                            "<DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">"
                        )?;
                        for x in v {
                            write!(w, "{x:.9e} ")?;
                        }
                    }
                    Field::Vector(name, v) => {
                        writeln!(
                            w,
                            "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"ascii\">"
                        )?;
                        for x in v {
                            write!(w, "{:.9e} {:.9e} {:.9e} ", x.x, x.y, x.z)?;
                        }
                    }
                }
                writeln!(w, "\n</DataArray>")?;
            }
            writeln!(w, "</{tag}>")
        };
        xml_fields(w, "PointData", &self.point_data)?;
        xml_fields(w, "CellData", &self.cell_data)?;
        w.write_all(
            b"<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
        )?;
        for p in self.points {
            write!(w, "{:.12e} {:.12e} {:.12e} ", p.x, p.y, p.z)?;
        }
        w.write_all(b"\n</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n")?;
        for (_, c) in &self.cells {
            for k in c {
                write!(w, "{k} ")?;
            }
        }
        w.write_all(
            b"\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n",
        )?;
        let mut off = 0;
        for (_, c) in &self.cells {
            off += c.len();
            write!(w, "{off} ")?;
        }
        w.write_all(
            b"\n</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n",
        )?;
        for (t, _) in &self.cells {
            write!(w, "{t} ")?;
        }
        w.write_all(b"\n</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")
    }

    /// [`Grid::write_vtu_into`] as a string.
    #[cfg(test)]
    pub(crate) fn to_string_vtu(&self) -> String {
        let mut v = Vec::new();
        self.write_vtu_into(&mut v).expect("writing into memory");
        String::from_utf8(v).expect("ASCII")
    }

    /// Write as .vtu, atomically, streamed into the file.
    pub(crate) fn write_vtu(&self, path: &Path) -> Result<()> {
        crate::files::write_atomic_with(path, |w| self.write_vtu_into(w))
    }

    /// Write atomically (temporary file, then rename).
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::files::write_atomic(path, self.to_string_vtk().as_bytes())
    }
}

/// A grid of a mesh's quadratic triangles, with optional point and cell data.
pub(crate) fn mesh_grid<'a>(mesh: &'a Mesh, title: &'a str) -> Grid<'a> {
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

/// A .vtu file as [`Grid::write_vtu_into`] writes it, read back (for `swimnet plot`): points,
/// cells, and the scalar and vector data by name (vectors flattened, three per entry).
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct VtuData {
    pub points: Vec<DVec3>,
    pub cells: Vec<(u8, Vec<usize>)>,
    pub point_data: Vec<(String, Vec<f64>)>,
    pub cell_data: Vec<(String, Vec<f64>)>,
}

impl VtuData {
    /// A cell field by name.
    pub fn cell(&self, name: &str) -> Option<&[f64]> {
        self.cell_data
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| crate::Error::io(path, e))?;
        Self::parse(&text).map_err(|m| crate::Error::mesh(path.display().to_string(), m))
    }

    /// Parse the ASCII VTU of this module (any DataArray order; ascii format only).
    pub fn parse(text: &str) -> std::result::Result<Self, String> {
        let mut out = VtuData::default();
        let mut section = "";
        let mut conn: Vec<usize> = Vec::new();
        let mut offsets: Vec<usize> = Vec::new();
        let mut types: Vec<u8> = Vec::new();
        let mut rest = text;
        while let Some(open) = rest.find('<') {
            let close = rest[open..].find('>').ok_or("an unterminated tag")? + open;
            let tag = &rest[open + 1..close];
            rest = &rest[close + 1..];
            for s in ["PointData", "CellData", "Points", "Cells"] {
                if tag == s || tag.starts_with(&format!("{s} ")) {
                    section = s;
                }
            }
            if !tag.starts_with("DataArray") {
                continue;
            }
            if !tag.contains("format=\"ascii\"") {
                return Err(format!("<{tag}>: only ascii data arrays are read"));
            }
            let name = tag
                .split("Name=\"")
                .nth(1)
                .and_then(|s| s.split('"').next())
                .unwrap_or("")
                .to_string();
            let end = rest
                .find("</DataArray>")
                .ok_or("a DataArray without its end")?;
            let body = &rest[..end];
            rest = &rest[end..];
            let numbers = || -> std::result::Result<Vec<f64>, String> {
                body.split_whitespace()
                    .map(|w| {
                        w.parse::<f64>()
                            .map_err(|_| format!("{name:?}: {w:?} is not a number"))
                    })
                    .collect()
            };
            match (section, name.as_str()) {
                ("Points", _) => {
                    let v = numbers()?;
                    if v.len() % 3 != 0 {
                        return Err("points: not a multiple of three coordinates".into());
                    }
                    out.points = v.chunks(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect();
                }
                ("Cells", "connectivity") => {
                    conn = numbers()?.iter().map(|&x| x as usize).collect()
                }
                ("Cells", "offsets") => offsets = numbers()?.iter().map(|&x| x as usize).collect(),
                ("Cells", "types") => types = numbers()?.iter().map(|&x| x as u8).collect(),
                ("PointData", _) => out.point_data.push((name.clone(), numbers()?)),
                ("CellData", _) => out.cell_data.push((name.clone(), numbers()?)),
                _ => {}
            }
        }
        if offsets.len() != types.len() {
            return Err(format!(
                "{} cell offsets but {} cell types",
                offsets.len(),
                types.len()
            ));
        }
        let mut start = 0;
        for (&end, &t) in offsets.iter().zip(&types) {
            if end < start || end > conn.len() {
                return Err(format!(
                    "cell offset {end} outside the connectivity ({} entries)",
                    conn.len()
                ));
            }
            let nodes = conn[start..end].to_vec();
            if nodes.iter().any(|&n| n >= out.points.len()) {
                return Err(format!(
                    "a cell refers to a point beyond the {} points",
                    out.points.len()
                ));
            }
            out.cells.push((t, nodes));
            start = end;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vtu_reads_back() {
        let points = [
            DVec3::new(0.0, 1.0, 2.0),
            DVec3::new(-1.5e-3, 2.0, 3.0),
            DVec3::new(7.0, 8.0, 9.25),
        ];
        let g = Grid {
            title: "t",
            points: &points,
            cells: vec![(VTK_LINE, vec![0, 1]), (VTK_LINE, vec![1, 2])],
            point_data: vec![Field::Scalar("anchored", vec![1.0, 0.0, 1.0])],
            cell_data: vec![
                Field::Scalar("stretch", vec![1.25, 0.5]),
                Field::Scalar("intact", vec![1.0, 0.0]),
            ],
        };
        let back = VtuData::parse(&g.to_string_vtu()).unwrap();
        assert_eq!(back.points, points);
        assert_eq!(back.cells, g.cells);
        assert_eq!(back.cell("stretch").unwrap(), &[1.25, 0.5]);
        assert_eq!(back.cell("intact").unwrap(), &[1.0, 0.0]);
        assert_eq!(back.point_data[0].1, vec![1.0, 0.0, 1.0]);
        assert!(VtuData::parse(&g.to_string_vtu().replace("\"ascii\"", "\"binary\"")).is_err());
    }
}

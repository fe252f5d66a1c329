//! Gmsh MSH files, ASCII versions 2.2 and 4.1 (the format that Gmsh, SALOME and Netgen
//! export). Only six-node triangles (Gmsh element type 9) are read; other elements (lines,
//! points, linear triangles, volume elements) are skipped, and nodes used by no six-node
//! triangle are dropped. A file with no six-node triangle is an error. Node order within an
//! element is Gmsh's, which is also swimnet's.

use glam::DVec3;
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use super::Mesh;
use crate::error::{Error, Result};

const TRI6: usize = 9;

struct Lines<'a> {
    file: &'a str,
    lines: Vec<(usize, &'a str)>,
    pos: usize,
}

impl<'a> Lines<'a> {
    fn err(&self, line: usize, msg: impl Into<String>) -> Error {
        Error::mesh(format!("{}, line {line}", self.file), msg)
    }
    fn next(&mut self, what: &str) -> Result<(usize, &'a str)> {
        match self.lines.get(self.pos) {
            Some(&l) => {
                self.pos += 1;
                Ok(l)
            }
            None => Err(Error::mesh(
                self.file,
                format!("the file ends where {what} was expected"),
            )),
        }
    }
    fn numbers<T: std::str::FromStr>(
        &mut self,
        what: &str,
        at_least: usize,
    ) -> Result<(usize, Vec<T>)> {
        let (ln, l) = self.next(what)?;
        let v: std::result::Result<Vec<T>, _> = l.split_whitespace().map(str::parse).collect();
        match v {
            Ok(v) if v.len() >= at_least => Ok((ln, v)),
            Ok(v) => Err(self.err(
                ln,
                format!(
                    "expected {what} ({at_least} numbers), found {} numbers",
                    v.len()
                ),
            )),
            Err(_) => Err(self.err(ln, format!("expected {what}, found {l:?}"))),
        }
    }
    fn expect_end(&mut self, section: &str) -> Result<()> {
        let (ln, l) = self.next(&format!("$End{section}"))?;
        if l.trim() == format!("$End{section}") {
            Ok(())
        } else {
            Err(self.err(ln, format!("expected $End{section}, found {l:?}")))
        }
    }
}

/// Read a mesh from an MSH file.
pub fn read(path: &Path) -> Result<Mesh> {
    let text = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let name = path.display().to_string();
    let text = String::from_utf8(text).map_err(|_| {
        Error::mesh(
            &name,
            "not a text file: only ASCII MSH files are read (in Gmsh, save with \
             Mesh.Binary = 0)",
        )
    })?;
    parse(&text, &name)
}

/// Parse the text of an MSH file; `name` is used in messages.
pub fn parse(text: &str, name: &str) -> Result<Mesh> {
    let mut lines = Lines {
        file: name,
        lines: text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty())
            .collect(),
        pos: 0,
    };
    let mut version: Option<f64> = None;
    let mut nodes: HashMap<u64, DVec3> = HashMap::new();
    let mut tris: Vec<(u64, [u64; 6])> = Vec::new();
    while lines.pos < lines.lines.len() {
        let (ln, l) = lines.next("a section")?;
        match l {
            "$MeshFormat" => {
                let (ln2, f) = lines.next("the format line")?;
                let parts: Vec<&str> = f.split_whitespace().collect();
                let v: f64 = parts.first().and_then(|s| s.parse().ok()).ok_or_else(|| {
                    lines.err(ln2, format!("expected a format version, found {f:?}"))
                })?;
                if parts.get(1) != Some(&"0") {
                    return Err(lines.err(
                        ln2,
                        "binary MSH files are not read: save as ASCII (Mesh.Binary = 0)",
                    ));
                }
                if !(v == 2.2 || (4.0..4.2).contains(&v) || (2.0..2.3).contains(&v)) {
                    return Err(lines.err(
                        ln2,
                        format!("MSH version {v} is not supported: expected 2.2 or 4.1"),
                    ));
                }
                version = Some(v);
                lines.expect_end("MeshFormat")?;
            }
            "$Nodes" => {
                let v = version.ok_or_else(|| lines.err(ln, "$Nodes before $MeshFormat"))?;
                if v < 4.0 {
                    read_nodes2(&mut lines, &mut nodes)?;
                } else {
                    read_nodes4(&mut lines, &mut nodes)?;
                }
                lines.expect_end("Nodes")?;
            }
            "$Elements" => {
                let v = version.ok_or_else(|| lines.err(ln, "$Elements before $MeshFormat"))?;
                if v < 4.0 {
                    read_elements2(&mut lines, &mut tris)?;
                } else {
                    read_elements4(&mut lines, &mut tris)?;
                }
                lines.expect_end("Elements")?;
            }
            s if s.starts_with("$End") => {
                return Err(lines.err(ln, format!("unexpected {s}")));
            }
            s if s.starts_with('$') => {
                // Skip a section we do not need ($Entities, $PhysicalNames, $NodeData, ...).
                let end = format!("$End{}", &s[1..]);
                loop {
                    let (_, l) = lines.next(&end)?;
                    if l == end {
                        break;
                    }
                }
            }
            other => {
                return Err(lines.err(
                    ln,
                    format!("expected a section such as $Nodes, found {other:?}"),
                ));
            }
        }
    }
    if version.is_none() {
        return Err(Error::mesh(name, "not an MSH file: no $MeshFormat section"));
    }
    if tris.is_empty() {
        return Err(Error::mesh(
            name,
            "the file holds no six-node triangles (Gmsh element type 9): mesh the surface with \
             Mesh.ElementOrder = 2",
        ));
    }
    // Keep the used nodes in the order of their tags, so that a file written by
    // `write_msh22` reads back with the same numbering.
    let mut used: Vec<u64> = tris.iter().flat_map(|t| t.1).collect();
    used.sort_unstable();
    used.dedup();
    let mut index: HashMap<u64, usize> = HashMap::with_capacity(used.len());
    let mut out = Mesh::default();
    for tag in used {
        let p = nodes.get(&tag).ok_or_else(|| {
            Error::mesh(
                name,
                format!("an element refers to node {tag}, which is not in $Nodes"),
            )
        })?;
        index.insert(tag, out.nodes.len());
        out.nodes.push(*p);
        out.node_tags.push(tag);
    }
    out.elements = tris.iter().map(|t| t.1.map(|tag| index[&tag])).collect();
    out.element_tags = tris.iter().map(|t| t.0).collect();
    Ok(out)
}

fn read_nodes2(lines: &mut Lines, nodes: &mut HashMap<u64, DVec3>) -> Result<()> {
    let (_, n) = lines.numbers::<usize>("the number of nodes", 1)?;
    for _ in 0..n[0] {
        let (ln, v) = lines.numbers::<f64>("a node: tag x y z", 4)?;
        if v[0] < 0.0 || v[0].fract() != 0.0 {
            return Err(lines.err(
                ln,
                format!("node tag {}: expected a positive integer", v[0]),
            ));
        }
        if nodes
            .insert(v[0] as u64, DVec3::new(v[1], v[2], v[3]))
            .is_some()
        {
            return Err(lines.err(ln, format!("node tag {} is defined twice", v[0])));
        }
    }
    Ok(())
}

fn read_nodes4(lines: &mut Lines, nodes: &mut HashMap<u64, DVec3>) -> Result<()> {
    let (_, h) = lines.numbers::<usize>("numEntityBlocks numNodes minNodeTag maxNodeTag", 4)?;
    for _ in 0..h[0] {
        let (ln, b) =
            lines.numbers::<usize>("entityDim entityTag parametric numNodesInBlock", 4)?;
        if b[2] > 1 {
            return Err(lines.err(ln, format!("parametric flag {}: expected 0 or 1", b[2])));
        }
        let mut tags = Vec::with_capacity(b[3]);
        for _ in 0..b[3] {
            let (_, t) = lines.numbers::<u64>("a node tag", 1)?;
            tags.push(t[0]);
        }
        for tag in tags {
            let (ln, x) = lines.numbers::<f64>("node coordinates x y z", 3)?;
            if nodes.insert(tag, DVec3::new(x[0], x[1], x[2])).is_some() {
                return Err(lines.err(ln, format!("node tag {tag} is defined twice")));
            }
        }
    }
    Ok(())
}

fn read_elements2(lines: &mut Lines, tris: &mut Vec<(u64, [u64; 6])>) -> Result<()> {
    let (_, n) = lines.numbers::<usize>("the number of elements", 1)?;
    for _ in 0..n[0] {
        let (ln, v) = lines.numbers::<u64>("an element: tag type ntags tags... nodes...", 3)?;
        let (ty, ntags) = (v[1] as usize, v[2] as usize);
        if ty != TRI6 {
            continue;
        }
        if v.len() != 3 + ntags + 6 {
            return Err(lines.err(
                ln,
                format!(
                    "a six-node triangle needs 6 node tags after its {ntags} tags, found {}",
                    v.len().saturating_sub(3 + ntags)
                ),
            ));
        }
        tris.push((v[0], std::array::from_fn(|k| v[3 + ntags + k])));
    }
    Ok(())
}

fn read_elements4(lines: &mut Lines, tris: &mut Vec<(u64, [u64; 6])>) -> Result<()> {
    let (_, h) =
        lines.numbers::<usize>("numEntityBlocks numElements minElementTag maxElementTag", 4)?;
    for _ in 0..h[0] {
        let (_, b) =
            lines.numbers::<usize>("entityDim entityTag elementType numElementsInBlock", 4)?;
        for _ in 0..b[3] {
            let (ln, v) = lines.numbers::<u64>("an element: tag and node tags", 2)?;
            if b[2] != TRI6 {
                continue;
            }
            if v.len() != 7 {
                return Err(lines.err(
                    ln,
                    format!(
                        "a six-node triangle needs a tag and 6 node tags, found {} numbers",
                        v.len()
                    ),
                ));
            }
            tris.push((v[0], std::array::from_fn(|k| v[1 + k])));
        }
    }
    Ok(())
}

/// Write a mesh as an ASCII MSH 2.2 file (one physical surface, tag 1).
pub fn write_msh22(mesh: &Mesh, path: &Path) -> Result<()> {
    let mut s = String::from("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n");
    s += &format!("{}\n", mesh.nodes.len());
    for (i, p) in mesh.nodes.iter().enumerate() {
        s += &format!("{} {:.17e} {:.17e} {:.17e}\n", i + 1, p.x, p.y, p.z);
    }
    s += &format!("$EndNodes\n$Elements\n{}\n", mesh.elements.len());
    for (i, e) in mesh.elements.iter().enumerate() {
        s += &format!("{} 9 2 1 1", i + 1);
        for k in e {
            s += &format!(" {}", k + 1);
        }
        s += "\n";
    }
    s += "$EndElements\n";
    let mut f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    f.write_all(s.as_bytes()).map_err(|e| Error::io(path, e))
}

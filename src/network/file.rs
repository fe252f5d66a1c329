//! Networks as two CSV files that spreadsheets, pandas or any script can make.
//!
//! Nodes (`nodes.csv`), one row per node:
//!
//! ```text
//! id,x,y,z,anchored
//! 0,0.72,-6.82,-6.82,1
//! ```
//!
//! `id`: any distinct non-negative integers (links refer to them); x, y, z in μm; `anchored`:
//! 1/0 or true/false.
//!
//! Links (`links.csv`), one row per link:
//!
//! ```text
//! i,j,stiffness,viscosity,rest_length0,rest_length,intact
//! 0,1,25,inf,1.2408,1.2408,1
//! ```
//!
//! `i`, `j`: node ids; `stiffness` E ≥ 0 in mPa; `viscosity` η > 0 in mPa·s, `inf` for a
//! Hookean spring. Optional: `rest_length0` ℓ0 (default: the initial distance of the nodes),
//! `rest_length` ℓ (default ℓ0), `intact` (default 1). Columns may come in any order; unknown
//! columns are errors; lines starting with `#` and blank lines are skipped. Numbers are written
//! in Rust's shortest round-trip form, so a written network reads back exactly.

use glam::DVec3;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use super::{Links, Network};
use crate::error::{Error, Result};

struct Table<'a> {
    file: String,
    columns: HashMap<&'a str, usize>,
    ncols: usize,
    rows: Vec<(usize, Vec<&'a str>)>,
}

fn table<'a>(text: &'a str, file: &str, required: &[&str], optional: &[&str]) -> Result<Table<'a>> {
    let err = |line: usize, message: String| Error::Network {
        file: file.into(),
        line,
        message,
    };
    // A UTF-8 byte-order mark (spreadsheets write one) is not part of the first column's name.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let expected = required.join(",");
    let (hl, header) = lines.next().ok_or_else(|| {
        err(
            0,
            format!("the file is empty: expected a header line `{expected}`"),
        )
    })?;
    let mut columns = HashMap::new();
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    for (k, name) in names.iter().enumerate() {
        if !required.contains(name) && !optional.contains(name) {
            return Err(err(
                hl,
                format!(
                    "unknown column `{name}`: expected {expected}{}{}",
                    if optional.is_empty() {
                        ""
                    } else {
                        " and optionally "
                    },
                    optional.join(",")
                ),
            ));
        }
        if columns.insert(*name, k).is_some() {
            return Err(err(hl, format!("column `{name}` appears twice")));
        }
    }
    for r in required {
        if !columns.contains_key(r) {
            return Err(err(
                hl,
                format!("missing column `{r}` in the header (expected {expected})"),
            ));
        }
    }
    let rows = lines
        .map(|(n, l)| (n, l.split(',').map(str::trim).collect::<Vec<_>>()))
        .collect::<Vec<_>>();
    for (n, r) in &rows {
        if r.len() != names.len() {
            return Err(err(
                *n,
                format!(
                    "expected {} fields ({}), found {}",
                    names.len(),
                    names.join(","),
                    r.len()
                ),
            ));
        }
    }
    Ok(Table {
        file: file.into(),
        columns,
        ncols: names.len(),
        rows,
    })
}

impl Table<'_> {
    fn get(&self, row: &[&str], col: &str) -> Option<usize> {
        debug_assert_eq!(row.len(), self.ncols);
        self.columns.get(col).copied()
    }
    fn f64(&self, line: usize, row: &[&str], col: &str) -> Result<Option<f64>> {
        let Some(k) = self.get(row, col) else {
            return Ok(None);
        };
        row[k].parse::<f64>().map(Some).map_err(|_| Error::Network {
            file: self.file.clone(),
            line,
            message: format!("column `{col}`: expected a number, found {:?}", row[k]),
        })
    }
    fn id(&self, line: usize, row: &[&str], col: &str) -> Result<u64> {
        let k = self.get(row, col).expect("required column");
        row[k].parse::<u64>().map_err(|_| Error::Network {
            file: self.file.clone(),
            line,
            message: format!(
                "column `{col}`: expected a non-negative integer id, found {:?}",
                row[k]
            ),
        })
    }
    fn flag(&self, line: usize, row: &[&str], col: &str) -> Result<Option<bool>> {
        let Some(k) = self.get(row, col) else {
            return Ok(None);
        };
        match row[k].to_ascii_lowercase().as_str() {
            "1" | "true" => Ok(Some(true)),
            "0" | "false" => Ok(Some(false)),
            other => Err(Error::Network {
                file: self.file.clone(),
                line,
                message: format!("column `{col}`: expected 1/0 or true/false, found {other:?}"),
            }),
        }
    }
}

/// The largest coordinate a node may have, μm (1 m: beyond it distances lose their meaning
/// long before they overflow).
pub(crate) const MAX_COORDINATE: f64 = 1e6;

/// Parse the two CSV texts; `nodes_name` and `links_name` are used in messages.
pub fn parse(
    nodes_text: &str,
    nodes_name: &str,
    links_text: &str,
    links_name: &str,
) -> Result<Network> {
    let nt = table(
        nodes_text,
        nodes_name,
        &["id", "x", "y", "z", "anchored"],
        &[],
    )?;
    let mut index: HashMap<u64, usize> = HashMap::new();
    let mut positions = Vec::with_capacity(nt.rows.len());
    let mut anchored = Vec::with_capacity(nt.rows.len());
    let mut origin = super::NodeOrigin {
        file: nodes_name.into(),
        ..Default::default()
    };
    for (line, row) in &nt.rows {
        let id = nt.id(*line, row, "id")?;
        origin.ids.push(id);
        origin.lines.push(*line);
        let mut p = DVec3::ZERO;
        for (k, c) in ["x", "y", "z"].iter().enumerate() {
            let v = nt.f64(*line, row, c)?.expect("required column");
            if !v.is_finite() {
                return Err(Error::Network {
                    file: nodes_name.into(),
                    line: *line,
                    message: format!("column `{c}`: expected a finite coordinate, found {v}"),
                });
            }
            if v.abs() > MAX_COORDINATE {
                return Err(Error::Network {
                    file: nodes_name.into(),
                    line: *line,
                    message: format!(
                        "node {id}, column `{c}`: {v:e} μm: expected a coordinate within ±{MAX_COORDINATE:e} μm (1 m)"
                    ),
                });
            }
            p[k] = v;
        }
        if index.insert(id, positions.len()).is_some() {
            return Err(Error::Network {
                file: nodes_name.into(),
                line: *line,
                message: format!("node id {id} appears twice"),
            });
        }
        positions.push(p);
        anchored.push(nt.flag(*line, row, "anchored")?.expect("required column"));
    }
    if positions.is_empty() {
        return Err(Error::Network {
            file: nodes_name.into(),
            line: 0,
            message: "no nodes".into(),
        });
    }
    let lt = table(
        links_text,
        links_name,
        &["i", "j", "stiffness", "viscosity"],
        &["rest_length0", "rest_length", "intact"],
    )?;
    let mut links = Links::default();
    let lerr = |line: usize, message: String| Error::Network {
        file: links_name.into(),
        line,
        message,
    };
    let mut seen: HashMap<(usize, usize), usize> = HashMap::new();
    for (line, row) in &lt.rows {
        let line = *line;
        let mut ends = [0usize; 2];
        let mut ids = [0u64; 2];
        for (k, c) in ["i", "j"].iter().enumerate() {
            let id = lt.id(line, row, c)?;
            ids[k] = id;
            ends[k] = *index.get(&id).ok_or_else(|| {
                lerr(
                    line,
                    format!("column `{c}`: link to node {id}, which is not in {nodes_name}"),
                )
            })?;
        }
        if ends[0] == ends[1] {
            return Err(lerr(line, format!("link from node {} to itself", ids[0])));
        }
        let key = (ends[0].min(ends[1]), ends[0].max(ends[1]));
        if let Some(first) = seen.insert(key, line) {
            return Err(lerr(
                line,
                format!(
                    "the link between nodes {} and {} is already given on line {first}: each pair of nodes takes one link (a second would double its stiffness)",
                    ids[0], ids[1]
                ),
            ));
        }
        if positions[ends[0]] == positions[ends[1]] {
            return Err(lerr(
                line,
                format!(
                    "the link joins nodes {} and {}, which are at the same position {}: a link needs a direction",
                    ids[0], ids[1], positions[ends[0]]
                ),
            ));
        }
        let e = lt.f64(line, row, "stiffness")?.expect("required column");
        if !(e.is_finite() && e >= 0.0) {
            return Err(lerr(
                line,
                format!("column `stiffness`: E = {e}: expected a finite E ≥ 0 (mPa)"),
            ));
        }
        let eta = lt.f64(line, row, "viscosity")?.expect("required column");
        if eta.is_nan() || eta <= 0.0 {
            return Err(lerr(
                line,
                format!("column `viscosity`: η = {eta}: expected η > 0 (mPa·s), or inf"),
            ));
        }
        let dist = (positions[ends[1]] - positions[ends[0]]).length();
        let given_l0 = lt.f64(line, row, "rest_length0")?;
        if given_l0.is_none() && !(dist.is_finite() && dist > 0.0) {
            // The rest length defaults to the distance, which the coordinates make unusable:
            // say so of the coordinates, not of a column the user never wrote.
            return Err(lerr(
                line,
                format!(
                    "nodes {} and {} are {dist} μm apart (their coordinates in {nodes_name}): the link's rest length, their distance, must be a finite positive length",
                    ids[0], ids[1]
                ),
            ));
        }
        let l0 = given_l0.unwrap_or(dist);
        let l = lt.f64(line, row, "rest_length")?.unwrap_or(l0);
        for (name, v) in [("rest_length0", l0), ("rest_length", l)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(lerr(
                    line,
                    format!("column `{name}`: {v}: expected a positive length (μm)"),
                ));
            }
        }
        links.i.push(ends[0] as u32);
        links.j.push(ends[1] as u32);
        links.stiffness.push(e);
        links.viscosity.push(eta);
        links.rest_length0.push(l0);
        links.rest_length.push(l);
        links
            .intact
            .push(lt.flag(line, row, "intact")?.unwrap_or(true));
    }
    let mut net = Network::new(positions, anchored, links);
    net.origin = Some(origin);
    Ok(net)
}

/// Read a network from its two CSV files.
pub fn read(nodes: &Path, links: &Path) -> Result<Network> {
    let nt = std::fs::read_to_string(nodes).map_err(|e| Error::io(nodes, e))?;
    let lt = std::fs::read_to_string(links).map_err(|e| Error::io(links, e))?;
    parse(
        &nt,
        &nodes.display().to_string(),
        &lt,
        &links.display().to_string(),
    )
}

/// The two CSV texts of a network (every column).
pub(crate) fn to_csv(net: &Network) -> (String, String) {
    let mut n = String::from("id,x,y,z,anchored\n");
    for (k, (p, a)) in net.positions.iter().zip(&net.anchored).enumerate() {
        let _ = writeln!(n, "{k},{},{},{},{}", p.x, p.y, p.z, *a as u8);
    }
    let l = &net.links;
    let mut s = String::from("i,j,stiffness,viscosity,rest_length0,rest_length,intact\n");
    for e in 0..l.len() {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            l.i[e],
            l.j[e],
            l.stiffness[e],
            l.viscosity[e],
            l.rest_length0[e],
            l.rest_length[e],
            l.intact[e] as u8
        );
    }
    (n, s)
}

/// Write a network as two CSV files (atomically).
pub fn write(net: &Network, nodes: &Path, links: &Path) -> Result<()> {
    let (n, l) = to_csv(net);
    crate::files::write_atomic(nodes, n.as_bytes())?;
    crate::files::write_atomic(links, l.as_bytes())
}

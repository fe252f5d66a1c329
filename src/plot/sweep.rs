//! The figures of a sweep, from its collected table (`swimnet collect`, computed afresh):
//! `sweep_speed` (minimum, mean, maximum normalized speed and mean PE against the swept
//! stiffness, log axis), `sweep_links` (links destroyed) and `sweep_left_network` (the time
//! the whole swimmer left the network box), one curve per value of a second
//! key (η), panels side by side for a third (dissolution off/on). Only completed cases are
//! drawn; the titles say how many. A collected `summary.csv` alone can be plotted too
//! ([`plot_table`]).

use std::path::Path;

use super::{Figure, Panel, Series, Written};
use crate::error::{Error, Result};
use crate::files::csv_split;
use crate::sweep::collect;
use crate::sweep::manifest::Manifest;

/// The collected table, by column name.
pub struct Table {
    pub head: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn parse(text: &str) -> Self {
        let mut lines = text.lines().map(csv_split);
        let head = lines.next().unwrap_or_default();
        Table {
            head,
            rows: lines.collect(),
        }
    }

    pub fn col(&self, name: &str) -> Option<usize> {
        self.head.iter().position(|h| h == name)
    }
}

/// A readable name of a swept key.
fn symbol(key: &str) -> String {
    match key {
        "network.stiffness" => "E".into(),
        "network.viscosity" => "η".into(),
        other => other.rsplit('.').next().unwrap_or(other).into(),
    }
}

fn unit(key: &str) -> &'static str {
    match key {
        "network.stiffness" => " (mPa)",
        "network.viscosity" => " mPa·s",
        _ => "",
    }
}

fn shown(v: &str) -> String {
    if v == "inf" {
        "∞".into()
    } else {
        v.into()
    }
}

/// Which swept key is x, which gives the curves and which the panels.
pub(crate) struct Roles {
    pub x: String,
    pub curves: Option<String>,
    pub panels: Option<String>,
}

/// The roles of the keys: x is the stiffness if swept (else the first numeric key), panels a
/// dissolution switch (else the key with fewer values), curves the rest.
pub(crate) fn roles(keys: &[String], table: &Table) -> Result<Roles> {
    let values = |k: &str| -> Vec<String> {
        let c = table.col(k).expect("a manifest key is a column");
        let mut v: Vec<String> = Vec::new();
        for r in &table.rows {
            if !v.contains(&r[c]) {
                v.push(r[c].clone());
            }
        }
        v
    };
    let numeric = |k: &str| {
        values(k)
            .iter()
            .all(|v| v.parse::<f64>().is_ok_and(f64::is_finite))
    };
    if keys.len() > 3 {
        return Err(Error::invalid(
            "sweep folder",
            format!("its grid sweeps {} keys ({}); the sweep figures take up to three (x, curves, panels)", keys.len(), keys.join(", ")),
        ));
    }
    let x = keys
        .iter()
        .find(|k| k.ends_with("stiffness") && numeric(k))
        .or_else(|| keys.iter().find(|k| numeric(k)))
        .cloned()
        .ok_or_else(|| {
            Error::invalid(
                "sweep folder",
                format!(
                    "none of its swept keys ({}) is numeric: nothing to put on the x axis",
                    keys.join(", ")
                ),
            )
        })?;
    let mut rest: Vec<String> = keys.iter().filter(|k| **k != x).cloned().collect();
    let panels = if rest.len() == 2 {
        let pick = rest
            .iter()
            .position(|k| k.ends_with("dissolution"))
            .unwrap_or_else(|| {
                if values(&rest[0]).len() <= values(&rest[1]).len() {
                    0
                } else {
                    1
                }
            });
        Some(rest.remove(pick))
    } else {
        None
    };
    Ok(Roles {
        x,
        curves: rest.pop(),
        panels,
    })
}

/// The sweep figures of the sweep folder `dir`, into `out`.
pub fn plot_sweep(dir: &Path, out: &Path) -> Result<Written> {
    let manifest = Manifest::read(dir)?;
    let table = Table::parse(&collect::table(dir)?);
    let figs = sweep_figures(&manifest.keys, &table)?;
    let mut w = Written::default();
    for f in figs {
        w.figure(out, f)?;
    }
    Ok(w)
}

/// The sweep figures of a collected table alone (`DIR/summary.csv`, copied from a cluster or
/// joined from several collects), into `out`. The swept keys are its columns between `id`
/// and `status`, as `swimnet collect` writes them.
pub fn plot_table(path: &Path, out: &Path) -> Result<Written> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let table = Table::parse(&text);
    let (Some(id), Some(status)) = (table.col("id"), table.col("status")) else {
        return Err(Error::Config {
            file: path.display().to_string(),
            message: "not a collected sweep table: expected the columns index, id, the swept keys and status (as `swimnet collect` writes summary.csv)".into(),
        });
    };
    if status <= id + 1 {
        return Err(Error::Config {
            file: path.display().to_string(),
            message: "no swept keys between the columns id and status".into(),
        });
    }
    if let Some(k) = table.rows.iter().position(|r| r.len() != table.head.len()) {
        return Err(Error::Config {
            file: path.display().to_string(),
            message: format!(
                "row {} has {} fields, the header {}",
                k + 2,
                table.rows[k].len(),
                table.head.len()
            ),
        });
    }
    let keys = table.head[id + 1..status].to_vec();
    let figs = sweep_figures(&keys, &table)?;
    let mut w = Written::default();
    for f in figs {
        w.figure(out, f)?;
    }
    Ok(w)
}

/// The figures of a collected table whose swept keys are `keys`.
pub(crate) fn sweep_figures(keys: &[String], table: &Table) -> Result<Vec<Figure>> {
    let r = roles(keys, table)?;
    let status = table.col("status").expect("collect writes a status");
    let done: Vec<&Vec<String>> = table
        .rows
        .iter()
        .filter(|row| row[status] == "completed")
        .collect();
    let distinct = |k: &Option<String>| -> Vec<Option<String>> {
        match k {
            None => vec![None],
            Some(k) => {
                let c = table.col(k).expect("a column");
                let mut v: Vec<Option<String>> = Vec::new();
                for row in &table.rows {
                    if !v.contains(&Some(row[c].clone())) {
                        v.push(Some(row[c].clone()));
                    }
                }
                v
            }
        }
    };
    let (panel_values, curve_values) = (distinct(&r.panels), distinct(&r.curves));
    let xc = table.col(&r.x).expect("a column");
    let xs: Vec<f64> = table
        .rows
        .iter()
        .filter_map(|row| row[xc].parse().ok())
        .collect();
    let (lo, hi) = xs
        .iter()
        .fold((f64::INFINITY, 0f64), |(a, b), &x| (a.min(x), b.max(x)));
    let log_x = lo > 0.0 && hi / lo >= 20.0;
    let x_label = format!("{}{}", symbol(&r.x), unit(&r.x));
    let quantity = |name: &str, y_label: &str, title: &str| -> Vec<Panel> {
        let qc = table.col(name);
        panel_values
            .iter()
            .map(|pv| {
                let ptitle = match (&r.panels, pv) {
                    (Some(k), Some(v)) => format!("{title}, {} = {}", symbol(k), v),
                    _ => title.to_string(),
                };
                let mut p = Panel::new(&ptitle, &x_label, y_label);
                p.log_x = log_x;
                for (ci, cv) in curve_values.iter().enumerate() {
                    let rows: Vec<&&Vec<String>> = done
                        .iter()
                        .filter(|row| {
                            let m = |k: &Option<String>, v: &Option<String>| match (k, v) {
                                (Some(k), Some(v)) => row[table.col(k).expect("a column")] == *v,
                                _ => true,
                            };
                            m(&r.panels, pv) && m(&r.curves, cv)
                        })
                        .collect();
                    let mut pts: Vec<(f64, f64)> = rows
                        .iter()
                        .filter_map(|row| {
                            let x = row[xc].parse::<f64>().ok()?;
                            let y = qc
                                .and_then(|c| row[c].parse::<f64>().ok())
                                .unwrap_or(f64::NAN);
                            Some((x, y))
                        })
                        .collect();
                    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                    let label = match (&r.curves, cv) {
                        (Some(k), Some(v)) => format!("{} = {}{}", symbol(k), shown(v), unit(k)),
                        _ => String::new(),
                    };
                    p.series.push(Series {
                        label,
                        x: pts.iter().map(|p| p.0).collect(),
                        y: pts.iter().map(|p| p.1).collect(),
                        color: ci,
                        dashed: false,
                        markers: true,
                    });
                }
                p
            })
            .collect()
    };
    let cols = panel_values.len();
    let count = format!("{} of {} cases completed", done.len(), table.rows.len());
    let mut speed_panels = Vec::new();
    for (name, y, t) in [
        ("min_speed_norm", "min U / U_N", "minimum speed"),
        ("mean_speed_norm", "mean U / U_N", "mean speed"),
        ("max_speed_norm", "max U / U_N", "maximum speed"),
        ("mean_pe_fN_um", "mean PE (fN·μm)", "mean elastic energy"),
    ] {
        speed_panels.extend(quantity(name, y, t));
    }
    for p in speed_panels
        .iter_mut()
        .filter(|p| p.y_label.contains("U / U_N"))
    {
        p.reference_y = Some(1.0);
    }
    Ok(vec![
        Figure {
            name: "sweep_speed".into(),
            title: format!("speed and energy against {} ({count})", symbol(&r.x)),
            rows: 4,
            cols,
            panels: speed_panels,
            size: (620 * cols as u32 + 40, 1500),
        },
        Figure {
            name: "sweep_links".into(),
            title: format!("links destroyed against {} ({count})", symbol(&r.x)),
            rows: 1,
            cols,
            panels: quantity("links_destroyed", "links destroyed", "links destroyed"),
            size: (620 * cols as u32 + 40, 500),
        },
        Figure {
            name: "sweep_left_network".into(),
            title: format!(
                "time to leave the network against {} ({count}; a gap: still inside at the end)",
                symbol(&r.x)
            ),
            rows: 1,
            cols,
            panels: quantity(
                "left_network_s",
                "t (s)",
                "whole swimmer out of the network box",
            ),
            size: (620 * cols as u32 + 40, 500),
        },
    ])
}

//! Several runs in one figure (`x_compare`): x of the body centre against t, one curve per
//! run, each labelled by the config values that differ between the runs.

use std::path::{Path, PathBuf};

use super::{Figure, Panel, Series, Written};
use crate::error::{Error, Result};
use crate::output::RunDir;
use crate::sweep::grid::value_text;

/// A config as dotted keys and their values (as written in tables).
fn flat_config(run: &RunDir) -> Result<Vec<(String, String)>> {
    let cfg = run.config()?.config;
    let v = toml::Value::try_from(&cfg).map_err(|e| {
        Error::invalid(
            "run config",
            format!("{}: {e}", run.config_path().display()),
        )
    })?;
    let mut out = Vec::new();
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<(String, String)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, v, out);
                }
            }
            other => out.push((prefix.into(), value_text(other))),
        }
    }
    walk("", &v, &mut out);
    Ok(out)
}

/// For each run, a label naming what differs between the runs' configs (short key names;
/// the folder name when nothing differs or when the same label would stand for two runs).
pub(crate) fn labels(runs: &[RunDir]) -> Result<Vec<String>> {
    let flats: Vec<Vec<(String, String)>> = runs.iter().map(flat_config).collect::<Result<_>>()?;
    let mut keys: Vec<String> = flats.iter().flatten().map(|(k, _)| k.clone()).collect();
    keys.sort();
    keys.dedup();
    let get =
        |f: &[(String, String)], k: &str| f.iter().find(|(fk, _)| fk == k).map(|(_, v)| v.clone());
    let differing: Vec<&String> = keys
        .iter()
        .filter(|k| flats.iter().any(|f| get(f, k) != get(&flats[0], k)))
        .collect();
    let folder = |r: &RunDir| {
        r.path()
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| r.path().display().to_string())
    };
    let mut labels: Vec<String> = flats
        .iter()
        .zip(runs)
        .map(|(f, r)| {
            if differing.is_empty() {
                return folder(r);
            }
            let parts: Vec<String> = differing
                .iter()
                .take(4)
                .map(|k| {
                    format!(
                        "{} = {}",
                        k.rsplit('.').next().unwrap_or(k),
                        get(f, k).unwrap_or_else(|| "—".into())
                    )
                })
                .collect();
            let more = if differing.len() > 4 { ", …" } else { "" };
            format!("{}{more}", parts.join(", "))
        })
        .collect();
    for i in 0..labels.len() {
        if labels.iter().filter(|l| **l == labels[i]).count() > 1 {
            labels[i] = format!("{} ({})", labels[i], folder(&runs[i]));
        }
    }
    Ok(labels)
}

/// The figure of x against t for the runs in `dirs`.
pub fn plot_compare(dirs: &[PathBuf], out: &Path) -> Result<Written> {
    let runs: Vec<RunDir> = dirs
        .iter()
        .map(|d| RunDir::open(d))
        .collect::<Result<_>>()?;
    let labels = labels(&runs)?;
    let mut panel = Panel::new("body centre", "t (s)", "x (μm)");
    for (k, (run, label)) in runs.iter().zip(labels).enumerate() {
        let rows = run.timeseries()?;
        panel.series.push(Series {
            label,
            x: rows.iter().map(|r| r.t).collect(),
            y: rows.iter().map(|r| r.x.x).collect(),
            color: k,
            dashed: k >= super::draw::PALETTE.len(),
            markers: false,
        });
    }
    let mut w = Written::default();
    w.figure(
        out,
        Figure {
            name: "x_compare".into(),
            title: format!("{} runs: x of the body centre", runs.len()),
            rows: 1,
            cols: 1,
            panels: vec![panel],
            size: (1100, 650),
        },
    )?;
    Ok(w)
}

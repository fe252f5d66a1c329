//! `swimnet collect DIR`: `DIR/summary.csv`, one row per case: index, id, the swept values,
//! the status, then every key of the case's summary.json (SPEC §10; nested keys joined with
//! a dot, `newtonian.speed_um_s`), numbers exactly as they are in the JSON (shortest form that
//! reads back to the same double), empty where a case has no summary or the value is null.

use std::collections::BTreeSet;
use std::path::Path;

use serde_json::Value;

use crate::error::Result;
use crate::files::{csv_field, write_atomic};
use crate::output::summary::Summary;

use super::manifest::{case_dir, case_status, Manifest};

pub const SUMMARY_CSV: &str = "summary.csv";

fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, String)>) {
    match v {
        Value::Object(m) => {
            for (k, v) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        Value::Null => out.push((prefix.into(), String::new())),
        Value::String(s) => out.push((prefix.into(), s.replace(['\n', '\r'], " "))),
        other => out.push((prefix.into(), other.to_string())),
    }
}

/// A summary's fields as (key, text), keys sorted.
pub(crate) fn summary_fields(s: &Summary) -> Vec<(String, String)> {
    let v = serde_json::to_value(s).expect("a summary always serializes");
    let mut out = Vec::new();
    flatten("", &v, &mut out);
    out.sort();
    out
}

/// The table of a sweep folder (the manifest's statuses refreshed from the folders).
pub fn table(out: &Path) -> Result<String> {
    let manifest = Manifest::read(out)?.refreshed(out);
    let rows: Vec<Option<Vec<(String, String)>>> = manifest
        .rows
        .iter()
        .map(|r| {
            case_status(&case_dir(out, &r.id))
                .2
                .map(|s| summary_fields(&s))
        })
        .collect();
    let keys: BTreeSet<String> = rows
        .iter()
        .flatten()
        .flat_map(|f| f.iter().map(|(k, _)| k.clone()))
        .filter(|k| k != "status")
        .collect();
    let mut head = vec!["index".to_string(), "id".into()];
    head.extend(manifest.keys.iter().cloned());
    head.push("status".into());
    head.extend(keys.iter().cloned());
    let mut s = head
        .iter()
        .map(|h| csv_field(h))
        .collect::<Vec<_>>()
        .join(",")
        + "\n";
    for (r, fields) in manifest.rows.iter().zip(&rows) {
        let mut f = vec![r.index.to_string(), r.id.clone()];
        f.extend(r.values.iter().cloned());
        f.push(r.status.name().into());
        for k in &keys {
            let v = fields
                .as_ref()
                .and_then(|fs| fs.iter().find(|(fk, _)| fk == k))
                .map(|(_, v)| v.clone())
                .unwrap_or_default();
            f.push(v);
        }
        s += &(f.iter().map(|x| csv_field(x)).collect::<Vec<_>>().join(",") + "\n");
    }
    Ok(s)
}

/// Write `DIR/summary.csv` (and the refreshed manifest); the number of rows.
pub fn collect(out: &Path) -> Result<usize> {
    let text = table(out)?;
    write_atomic(&out.join(SUMMARY_CSV), text.as_bytes())?;
    Manifest::read(out)?.refreshed(out).write(out)?;
    Ok(text.lines().count().saturating_sub(1))
}

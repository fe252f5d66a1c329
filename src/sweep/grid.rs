//! The sweep file and its expansion into cases.
//!
//! ```toml
//! base = "paper.toml"                 # a run config, relative to this file (default: built-in)
//! [set]                               # applied to every case
//! "mesh.body_vertices" = 30
//! [grid]                              # the axes, in this order (the first varies slowest)
//! "network.stiffness" = { logspace = { from = 0.1, to = 100, num = 7 } }
//! "network.viscosity" = [0.1, 1, 10, inf]
//! "network.dissolution" = [false, true]
//! [slurm]                             # the knobs of `--slurm` (slurm.rs)
//! ```
//!
//! Keys are dotted paths into the run config (quoted, or written as nested tables in `set`).
//! A grid axis is a list of values or a helper: `linspace` / `logspace` with `from`, `to` and
//! `num` ≥ 2 (end points included; logspace is evenly spaced in log10, both ends > 0; values
//! rounded to 12 significant digits so that ids stay readable). Cases are the Cartesian product
//! of the axes; each case's config is the base with `set` and its grid values applied, then
//! validated like any run config, before anything runs.

use std::path::{Path, PathBuf};
use toml::Value;

use crate::config::{Config, LoadedConfig};
use crate::error::{Error, Result};

use super::slurm::SlurmOptions;

/// One axis of the grid: a config key and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<Value>,
}

/// A parsed sweep file.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The sweep file, as given.
    pub path: PathBuf,
    /// The base config (None: the built-in default).
    pub base: Option<PathBuf>,
    /// Values applied to every case.
    pub set: Vec<(String, Value)>,
    pub axes: Vec<Axis>,
    pub slurm: SlurmOptions,
}

/// One case of a sweep.
#[derive(Clone, Debug)]
pub struct Case {
    /// 0-based, in grid order (`--case K`, `SLURM_ARRAY_TASK_ID`).
    pub index: usize,
    /// The name of its folder under `runs/`: the index and the swept values.
    pub id: String,
    /// One value per axis.
    pub values: Vec<Value>,
    /// The case's config, validated.
    pub config: LoadedConfig,
}

fn err(file: &Path, message: impl Into<String>) -> Error {
    Error::Config {
        file: file.display().to_string(),
        message: message.into(),
    }
}

/// A value as written in ids, manifests and tables: numbers in their shortest form, `inf`,
/// booleans, strings without quotes.
pub(crate) fn value_text(v: &Value) -> String {
    match v {
        Value::Float(f) if f.is_infinite() => {
            if *f > 0.0 {
                "inf".into()
            } else {
                "-inf".into()
            }
        }
        Value::Float(f) => {
            // Plain unless that is long and the exponent form is shorter (1e-9, not 0.000000001).
            let (plain, exp) = (format!("{f}"), format!("{f:e}"));
            if plain.len() > 8 && exp.len() < plain.len() {
                exp
            } else {
                plain
            }
        }
        Value::Integer(i) => format!("{i}"),
        Value::Boolean(b) => format!("{b}"),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Flatten nested tables of `set` into dotted keys (arrays and non-tables are leaves).
fn flatten(prefix: &str, t: &toml::Table, out: &mut Vec<(String, Value)>) {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Table(inner) => flatten(&key, inner, out),
            other => out.push((key, other.clone())),
        }
    }
}

/// Round to 12 significant digits.
fn round12(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

/// The values of one axis from its entry in `[grid]`.
fn axis_values(file: &Path, key: &str, v: &Value) -> Result<Vec<Value>> {
    let k = format!("grid.\"{key}\"");
    match v {
        Value::Array(a) => {
            if a.is_empty() {
                return Err(err(file, format!("{k} = []: expected at least one value")));
            }
            Ok(a.clone())
        }
        Value::Table(t) if t.len() == 1 && (t.contains_key("linspace") || t.contains_key("logspace")) => {
            let (name, spec) = t.iter().next().expect("one entry");
            let spec = spec.as_table().ok_or_else(|| {
                err(file, format!("{k}.{name}: expected a table {{ from = …, to = …, num = … }}"))
            })?;
            for key in spec.keys() {
                if !["from", "to", "num"].contains(&key.as_str()) {
                    return Err(err(file, format!("{k}.{name}.{key}: unknown key (expected from, to, num)")));
                }
            }
            let num_f = |field: &str| -> Result<f64> {
                match spec.get(field) {
                    Some(Value::Float(f)) if f.is_finite() => Ok(*f),
                    Some(Value::Integer(i)) => Ok(*i as f64),
                    _ => Err(err(file, format!("{k}.{name}.{field}: expected a finite number"))),
                }
            };
            let (from, to) = (num_f("from")?, num_f("to")?);
            let num = match spec.get("num") {
                Some(Value::Integer(n)) if *n >= 2 => *n as usize,
                _ => {
                    return Err(err(
                        file,
                        format!("{k}.{name}.num: expected an integer ≥ 2 (the number of values, ends included)"),
                    ))
                }
            };
            if from == to {
                return Err(err(file, format!("{k}.{name}: from = to = {from}: expected two different ends")));
            }
            let log = name == "logspace";
            if log && (from <= 0.0 || to <= 0.0) {
                return Err(err(
                    file,
                    format!("{k}.logspace: from = {from}, to = {to}: expected both ends > 0 (the values themselves, not exponents)"),
                ));
            }
            Ok((0..num)
                .map(|i| {
                    let s = i as f64 / (num - 1) as f64;
                    let x = if i == 0 {
                        from
                    } else if i == num - 1 {
                        to
                    } else if log {
                        round12(10f64.powf(from.log10() * (1.0 - s) + to.log10() * s))
                    } else {
                        round12(from + (to - from) * s)
                    };
                    Value::Float(x)
                })
                .collect())
        }
        _ => Err(err(
            file,
            format!("{k}: expected a list of values, or {{ linspace = {{ from, to, num }} }} or {{ logspace = {{ from, to, num }} }}"),
        )),
    }
}

/// Whether one dotted key is the other or lies inside it.
fn overlapping(a: &str, b: &str) -> bool {
    a == b || a.starts_with(&format!("{b}.")) || b.starts_with(&format!("{a}."))
}

/// Put `v` at the dotted `key` of a config table, making the tables on the way (a key the
/// config does not know is refused when the table is read as a config).
pub fn set_path(root: &mut toml::Table, key: &str, v: Value) -> std::result::Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = root;
    for (n, p) in parts.iter().enumerate() {
        if p.is_empty() {
            return Err(format!("{key:?}: an empty part in the dotted key"));
        }
        if n + 1 == parts.len() {
            t.insert((*p).to_string(), v);
            return Ok(());
        }
        let entry = t
            .entry((*p).to_string())
            .or_insert_with(|| Value::Table(toml::Table::new()));
        t = match entry {
            Value::Table(inner) => inner,
            _ => {
                return Err(format!(
                    "{key:?}: {p} is a value, not a table of the config"
                ))
            }
        };
    }
    Ok(())
}

/// The readable part of an id: `stiffness-2.5_viscosity-inf`.
fn slug(axes: &[Axis], values: &[Value]) -> String {
    let part = |a: &Axis, v: &Value| {
        let name = a.key.rsplit('.').next().unwrap_or(&a.key);
        let text: String = format!("{name}-{}", value_text(v))
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "._+-".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        text
    };
    axes.iter()
        .zip(values)
        .map(|(a, v)| part(a, v))
        .collect::<Vec<_>>()
        .join("_")
}

impl Sweep {
    /// Read and check a sweep file (the cases are expanded and validated by [`Sweep::cases`]).
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let doc: toml::Table =
            toml::from_str(text).map_err(|e| err(path, e.to_string().trim_end()))?;
        for key in doc.keys() {
            if !["base", "set", "grid", "slurm"].contains(&key.as_str()) {
                return Err(err(
                    path,
                    format!("{key}: unknown key (expected base, [set], [grid], [slurm])"),
                ));
            }
        }
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let base = match doc.get("base") {
            None => None,
            Some(Value::String(s)) => {
                let p = PathBuf::from(s);
                let p = if p.is_absolute() { p } else { dir.join(p) };
                if !p.is_file() {
                    return Err(err(
                        path,
                        format!("base = {s:?}: no such config file ({})", p.display()),
                    ));
                }
                Some(p)
            }
            Some(_) => {
                return Err(err(
                    path,
                    "base: expected the path of a run config (a string)",
                ))
            }
        };
        let mut set = Vec::new();
        match doc.get("set") {
            None => {}
            Some(Value::Table(t)) => flatten("", t, &mut set),
            Some(_) => return Err(err(path, "set: expected a table of config keys")),
        }
        let grid = match doc.get("grid") {
            Some(Value::Table(t)) => t,
            None => return Err(err(path, "no [grid]: expected at least one swept key, e.g. \"network.stiffness\" = [1, 10, 100]")),
            Some(_) => return Err(err(path, "grid: expected a table of config keys and their values")),
        };
        if grid.is_empty() {
            return Err(err(path, "[grid] is empty: expected at least one swept key, e.g. \"network.stiffness\" = [1, 10, 100]"));
        }
        let mut axes = Vec::new();
        for (key, v) in grid {
            if let Value::Table(t) = v {
                if !(t.contains_key("linspace") || t.contains_key("logspace")) {
                    return Err(err(
                        path,
                        format!("grid.{key}: a table; write swept keys as quoted dotted paths (\"{key}.…\" = [...])"),
                    ));
                }
            }
            let values = axis_values(path, key, v)?;
            for (i, a) in values.iter().enumerate() {
                if values[..i].contains(a) {
                    return Err(err(
                        path,
                        format!("grid.\"{key}\": the value {} is listed twice (two cases would be the same)", value_text(a)),
                    ));
                }
            }
            axes.push(Axis {
                key: key.clone(),
                values,
            });
        }
        // Contradictions: a key swept and also set, or one key inside another.
        let keys: Vec<(&str, &str)> = axes
            .iter()
            .map(|a| (a.key.as_str(), "grid"))
            .chain(set.iter().map(|(k, _)| (k.as_str(), "set")))
            .collect();
        for (i, (a, wa)) in keys.iter().enumerate() {
            for (b, wb) in &keys[..i] {
                if overlapping(a, b) {
                    return Err(err(
                        path,
                        format!("{wb}.\"{b}\" and {wa}.\"{a}\" set the same config value: give it in one place"),
                    ));
                }
            }
        }
        let slurm = match doc.get("slurm") {
            None => SlurmOptions::default(),
            Some(v) => SlurmOptions::from_value(v, path)?,
        };
        Ok(Sweep {
            path: path.to_path_buf(),
            base,
            set,
            axes,
            slurm,
        })
    }

    /// The number of cases (the product of the axes' lengths).
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values of case `index`: the first axis varies slowest.
    pub fn values(&self, index: usize) -> Vec<Value> {
        let mut rest = index;
        let mut out = vec![Value::Boolean(false); self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            out[k] = a.values[rest % a.values.len()].clone();
            rest /= a.values.len();
        }
        out
    }

    /// The id of case `index`.
    pub fn id(&self, index: usize) -> String {
        let width = format!("{}", self.len().saturating_sub(1)).len().max(3);
        format!("{index:0width$}_{}", slug(&self.axes, &self.values(index)))
    }

    /// Every case, its config built and validated (the first invalid case is the error).
    pub fn cases(&self) -> Result<Vec<Case>> {
        let base = LoadedConfig::load(self.base.as_deref())?;
        let base_table = toml::Table::try_from(&base.config).map_err(|e| {
            err(
                &self.path,
                format!("the base config does not serialize: {e}"),
            )
        })?;
        (0..self.len())
            .map(|index| {
                let values = self.values(index);
                let id = self.id(index);
                let mut t = base_table.clone();
                let assigned = self.set.iter().cloned().chain(
                    self.axes
                        .iter()
                        .map(|a| a.key.clone())
                        .zip(values.iter().cloned()),
                );
                for (key, v) in assigned {
                    set_path(&mut t, &key, v)
                        .map_err(|m| err(&self.path, format!("case {id}: {m}")))?;
                }
                let source = format!("{} (case {id})", self.path.display());
                let config: Config = t.try_into().map_err(|e: toml::de::Error| {
                    err(
                        &self.path,
                        format!("case {id}: {}", e.to_string().trim_end()),
                    )
                })?;
                config.validate(&source)?;
                Ok(Case {
                    index,
                    id,
                    values,
                    config: LoadedConfig {
                        config,
                        source,
                        dir: base.dir.clone(),
                    },
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Sweep> {
        Sweep::parse(text, Path::new("s.toml"))
    }

    #[test]
    fn logspace_has_its_ends_and_equal_ratios() {
        let s = parse(
            "[grid]\n\"network.stiffness\" = { logspace = { from = 0.1, to = 100, num = 7 } }\n",
        )
        .unwrap();
        let v: Vec<f64> = s.axes[0]
            .values
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect();
        let want = [
            0.1,
            0.316227766017,
            1.0,
            3.16227766017,
            10.0,
            31.6227766017,
            100.0,
        ];
        assert_eq!(v.len(), 7);
        for (a, b) in v.iter().zip(want) {
            assert!((a - b).abs() <= 1e-11 * b, "{a} vs {b}");
        }
        let s = parse("[grid]\n\"run.t_end\" = { linspace = { from = 1, to = 2, num = 5 } }\n")
            .unwrap();
        let v: Vec<f64> = s.axes[0]
            .values
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect();
        assert_eq!(v, vec![1.0, 1.25, 1.5, 1.75, 2.0]);
    }

    #[test]
    fn the_product_is_in_grid_order_with_unique_ids() {
        let s = parse(
            "[grid]\n\"network.stiffness\" = [1, 2.5, 10]\n\"network.viscosity\" = [1, inf]\n\"network.dissolution\" = [false, true]\n",
        )
        .unwrap();
        assert_eq!(s.len(), 12);
        assert_eq!(value_text(&s.values(0)[0]), "1");
        assert_eq!(s.id(0), "000_stiffness-1_viscosity-1_dissolution-false");
        assert_eq!(s.id(3), "003_stiffness-1_viscosity-inf_dissolution-true");
        assert_eq!(s.id(11), "011_stiffness-10_viscosity-inf_dissolution-true");
        let mut ids: Vec<String> = (0..s.len()).map(|i| s.id(i)).collect();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), 12);
        let cases = s.cases().unwrap();
        // Case 7 = (1, 1, 1) in the axes' digits: E = 2.5, η = ∞, dissolution on.
        assert_eq!(cases[7].config.config.network.stiffness, 2.5);
        assert!(cases[7].config.config.network.viscosity.is_infinite());
        assert!(cases[7].config.config.network.dissolution);
        assert!(!cases[6].config.config.network.dissolution);
        assert_eq!(cases[5].config.config.network.viscosity, 1.0);
    }

    #[test]
    fn set_applies_to_every_case_and_nested_tables_flatten() {
        let s = parse("[set.mesh]\nbody_vertices = 30\n[set]\n\"run.t_end\" = 0.5\n[grid]\n\"network.stiffness\" = [1, 2]\n").unwrap();
        let cases = s.cases().unwrap();
        assert!(cases
            .iter()
            .all(|c| c.config.config.mesh.body_vertices == 30 && c.config.config.run.t_end == 0.5));
    }

    #[test]
    fn empty_or_contradictory_grids_are_refused() {
        let msg = |t: &str| parse(t).unwrap_err().to_string();
        assert!(msg("[set]\n\"run.t_end\" = 1\n").contains("no [grid]"));
        assert!(msg("[grid]\n").contains("[grid] is empty"));
        assert!(msg("[grid]\n\"network.stiffness\" = []\n").contains("at least one value"));
        assert!(msg("[grid]\n\"network.stiffness\" = [1, 1]\n").contains("listed twice"));
        assert!(
            msg("[set]\n\"network.stiffness\" = 3\n[grid]\n\"network.stiffness\" = [1, 2]\n")
                .contains("same config value")
        );
        assert!(
            msg("[grid]\n\"network.contact\" = [1]\n\"network.contact.stop_depth\" = [2]\n")
                .contains("same config value")
        );
        assert!(msg("[grid]\nx = { logspace = { from = 0, to = 1, num = 3 } }\n").contains("> 0"));
        assert!(msg("[grid]\nx = { logspace = { from = 1, to = 10, num = 1 } }\n").contains("≥ 2"));
        assert!(
            msg("[grid]\nx = { linspace = { from = 1, to = 1, num = 3 } }\n")
                .contains("different ends")
        );
        assert!(msg("[grid]\nx = 3\n").contains("expected a list"));
        assert!(msg("griid = 1\n").contains("unknown key"));
        assert!(msg("base = \"no-such.toml\"\n[grid]\nx = [1]\n").contains("no such config file"));
        // Keys the config does not have, and values of the wrong kind, are named with the case.
        let e = parse("[grid]\n\"network.stifness\" = [1, 2]\n")
            .unwrap()
            .cases()
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("case 000_stifness-1") && e.contains("stifness"),
            "{e}"
        );
        let e = parse("[grid]\n\"network.stiffness\" = [1, -2]\n")
            .unwrap()
            .cases()
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("case 001_stiffness--2") && e.contains("network.stiffness = -2"),
            "{e}"
        );
        let e = parse("[grid]\n\"network.stiffness.x\" = [1]\n")
            .unwrap()
            .cases()
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a table"), "{e}");
    }
}

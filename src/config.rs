//! The configuration of a run: serde types with the defaults of SPEC Table 1, read from TOML.
//! Unknown keys are rejected; every error names the file, the key and what was expected.
//! Units as in SPEC §1: μm, s, fN (so mPa·s = 1, mPa = 1 fN/μm², fN·μm = 1).

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::mesh::helix::HelixParams;
use crate::quadrature::QuadParams;

/// A whole run's configuration.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub fluid: FluidConfig,
    pub swimmer: SwimmerConfig,
    pub mesh: MeshConfig,
    pub quadrature: QuadParams,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluidConfig {
    /// μ, mPa·s.
    pub viscosity: f64,
}

impl Default for FluidConfig {
    fn default() -> Self {
        FluidConfig { viscosity: 1.0 }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwimmerConfig {
    /// R_S, μm.
    pub body_radius: f64,
    /// d_f, μm.
    pub flagellum_diameter: f64,
    /// a, μm.
    pub amplitude: f64,
    /// 2π/k, μm.
    pub wavelength: f64,
    /// Number of helical wavelengths.
    pub wavelengths: f64,
    /// K_E, 1/μm.
    pub taper: f64,
    /// τ, fN·μm (magnitude; the sense is the one that swims body-first).
    pub motor_torque: f64,
    /// ε_S, μm.
    pub epsilon: f64,
}

impl Default for SwimmerConfig {
    fn default() -> Self {
        SwimmerConfig {
            body_radius: 0.6204,
            flagellum_diameter: 0.16,
            amplitude: 0.4,
            wavelength: 2.9,
            wavelengths: 1.5,
            taper: 1.543,
            motor_torque: 1000.0,
            epsilon: 4e-5,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeshConfig {
    /// Vertices of the body sphere (115 → 226 elements, 454 nodes).
    pub body_vertices: usize,
    /// Vertices around the flagellar tube.
    pub flagellum_around: usize,
    /// Segments along the flagellar tube.
    pub flagellum_along: usize,
    /// Vertex rings on each hemispherical cap between rim and pole.
    pub flagellum_cap_rings: usize,
    /// A Gmsh file for the body instead of the generated sphere (it must be a sphere of
    /// radius R_S about the origin: the solve relies on it). Relative to the config file.
    pub body_file: Option<PathBuf>,
    /// A Gmsh file for the flagellum instead of the generated tube (swimmer frame: body at the
    /// origin, flagellar axis along x). Relative to the config file.
    pub flagellum_file: Option<PathBuf>,
}

impl Default for MeshConfig {
    fn default() -> Self {
        MeshConfig {
            body_vertices: 115,
            flagellum_around: 6,
            flagellum_along: 52,
            flagellum_cap_rings: 1,
            body_file: None,
            flagellum_file: None,
        }
    }
}

/// A config together with the name of the file it came from (for messages and relative paths).
#[derive(Clone, Debug)]
pub struct LoadedConfig {
    pub config: Config,
    pub source: String,
    pub dir: PathBuf,
}

impl LoadedConfig {
    /// The built-in default (SPEC Table 1).
    pub fn builtin() -> Self {
        LoadedConfig {
            config: Config::default(),
            source: "<built-in default config>".into(),
            dir: PathBuf::from("."),
        }
    }

    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let source = path.display().to_string();
        let config = Config::from_toml(&text, &source)?;
        Ok(LoadedConfig {
            config,
            source,
            dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
        })
    }

    /// `path` or the built-in default.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        match path {
            Some(p) => Self::from_file(p),
            None => Ok(Self::builtin()),
        }
    }

    /// A path from the config, relative to the config file's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        }
    }
}

fn positive(file: &str, key: &str, v: f64, what: &str) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::Config {
            file: file.into(),
            message: format!("{key} = {v}: expected a positive {what}"),
        })
    }
}

fn non_negative(file: &str, key: &str, v: f64, what: &str) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::Config {
            file: file.into(),
            message: format!("{key} = {v}: expected a non-negative {what}"),
        })
    }
}

fn at_least(file: &str, key: &str, v: usize, min: usize) -> Result<()> {
    if v >= min {
        Ok(())
    } else {
        Err(Error::Config {
            file: file.into(),
            message: format!("{key} = {v}: expected an integer ≥ {min}"),
        })
    }
}

impl Config {
    /// Parse and validate TOML text; `source` names the file in messages.
    pub fn from_toml(text: &str, source: &str) -> Result<Self> {
        let config: Config = toml::from_str(text).map_err(|e| Error::Config {
            file: source.into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        config.validate(source)?;
        Ok(config)
    }

    pub fn validate(&self, f: &str) -> Result<()> {
        positive(
            f,
            "fluid.viscosity",
            self.fluid.viscosity,
            "viscosity in mPa·s",
        )?;
        let s = &self.swimmer;
        positive(f, "swimmer.body_radius", s.body_radius, "length in μm")?;
        positive(
            f,
            "swimmer.flagellum_diameter",
            s.flagellum_diameter,
            "length in μm",
        )?;
        non_negative(f, "swimmer.amplitude", s.amplitude, "length in μm")?;
        positive(f, "swimmer.wavelength", s.wavelength, "length in μm")?;
        positive(
            f,
            "swimmer.wavelengths",
            s.wavelengths,
            "number of wavelengths",
        )?;
        non_negative(f, "swimmer.taper", s.taper, "taper constant in 1/μm")?;
        positive(f, "swimmer.motor_torque", s.motor_torque, "torque in fN·μm")?;
        positive(
            f,
            "swimmer.epsilon",
            s.epsilon,
            "regularization length in μm",
        )?;
        let m = &self.mesh;
        at_least(
            f,
            "mesh.body_vertices",
            m.body_vertices,
            crate::mesh::sphere::MIN_VERTICES,
        )?;
        at_least(f, "mesh.flagellum_around", m.flagellum_around, 3)?;
        at_least(f, "mesh.flagellum_along", m.flagellum_along, 1)?;
        self.quadrature
            .validate("quadrature.")
            .map_err(|message| Error::Config {
                file: f.into(),
                message,
            })?;
        Ok(())
    }

    pub fn helix(&self) -> HelixParams {
        let s = &self.swimmer;
        HelixParams {
            body_radius: s.body_radius,
            diameter: s.flagellum_diameter,
            amplitude: s.amplitude,
            wavelength: s.wavelength,
            wavelengths: s.wavelengths,
            taper: s.taper,
            around: self.mesh.flagellum_around,
            along: self.mesh.flagellum_along,
            cap_rings: self.mesh.flagellum_cap_rings,
        }
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a Config always serializes")
    }
}

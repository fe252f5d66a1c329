//! Checkpoints: everything needed to continue a run bit for bit, in one file written
//! atomically. Layout: the magic `SWIMNET-CKPT`, a format version (u32 LE), the payload length
//! (u64 LE), a 64-bit FNV-1a hash of the payload, then the payload (postcard). A truncated or
//! corrupted file is refused with a message saying which.

use serde::{Deserialize, Serialize};
use std::path::Path;

use glam::DVec3;

use super::fnv1a;
use crate::error::{Error, Result};
use crate::ode::IntegratorState;
use crate::sim::metrics::MetricsState;
use crate::sim::Simulation;

const MAGIC: &[u8; 12] = b"SWIMNET-CKPT";
const VERSION: u32 = 5;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The resolved config the run was started with (TOML).
    pub config: String,
    pub t: f64,
    pub y: Vec<f64>,
    pub ode: IntegratorState,
    pub intact: Vec<bool>,
    pub anchor_force: Vec<[f64; 3]>,
    /// The previous tractions (swimmer frame), the coupling's predictor.
    pub traction: Vec<[f64; 3]>,
    pub metrics: MetricsState,
    /// Index of the next output row, VTK snapshot and checkpoint (times are index × interval).
    pub next_output: u64,
    pub next_vtk: u64,
    pub next_checkpoint: u64,
    /// Length of timeseries.csv when the checkpoint was taken.
    pub timeseries_bytes: u64,
    /// Length of steps.csv then (0: no step log).
    pub steps_bytes: u64,
    /// (t, file) of the snapshots written so far.
    pub snapshots: Vec<(f64, String)>,
    pub wall_seconds: f64,
}

/// Where the run loop stood: the run folder's part of a checkpoint.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoopMarks {
    pub next_output: u64,
    pub next_vtk: u64,
    pub next_checkpoint: u64,
    pub timeseries_bytes: u64,
    pub steps_bytes: u64,
    pub snapshots: Vec<(f64, String)>,
    pub wall_seconds: f64,
}

impl Checkpoint {
    /// The checkpoint of `sim` (run with the config `config`, TOML) with the loop at `marks` (the simulation's part field by field
    /// here, and restored by [`Simulation::restore`] below).
    pub(crate) fn capture(sim: &Simulation, config: String, marks: LoopMarks) -> Self {
        let vec3s = |v: &[DVec3]| v.iter().map(|a| a.to_array()).collect();
        Checkpoint {
            config,
            t: sim.t,
            y: sim.y.clone(),
            ode: sim.integrator.state.clone(),
            intact: sim.dynamics.network.links.intact.clone(),
            anchor_force: vec3s(&sim.dynamics.warm.anchor_force),
            traction: vec3s(&sim.dynamics.warm.traction),
            metrics: sim.metrics.clone(),
            next_output: marks.next_output,
            next_vtk: marks.next_vtk,
            next_checkpoint: marks.next_checkpoint,
            timeseries_bytes: marks.timeseries_bytes,
            steps_bytes: marks.steps_bytes,
            snapshots: marks.snapshots,
            wall_seconds: marks.wall_seconds,
        }
    }

    /// The loop's part.
    pub fn marks(&self) -> LoopMarks {
        LoopMarks {
            next_output: self.next_output,
            next_vtk: self.next_vtk,
            next_checkpoint: self.next_checkpoint,
            timeseries_bytes: self.timeseries_bytes,
            steps_bytes: self.steps_bytes,
            snapshots: self.snapshots.clone(),
            wall_seconds: self.wall_seconds,
        }
    }

    pub(crate) fn to_bytes(&self) -> Vec<u8> {
        let payload = postcard::to_allocvec(self).expect("a checkpoint always serializes");
        let mut out = Vec::with_capacity(payload.len() + 32);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&fnv1a(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        out
    }

    pub(crate) fn from_bytes(b: &[u8], name: &str) -> Result<Self> {
        let bad = |m: String| Error::Config {
            file: name.into(),
            message: format!("not a usable checkpoint: {m}"),
        };
        if b.len() < 32 || &b[..12] != MAGIC {
            return Err(bad(
                "it does not start with a swimnet checkpoint header".into()
            ));
        }
        let version = u32::from_le_bytes(b[12..16].try_into().expect("4 bytes"));
        if version != VERSION {
            return Err(bad(format!(
                "format version {version}, this swimnet reads {VERSION}"
            )));
        }
        let len = u64::from_le_bytes(b[16..24].try_into().expect("8 bytes")) as usize;
        let hash = u64::from_le_bytes(b[24..32].try_into().expect("8 bytes"));
        let payload = &b[32..];
        if payload.len() != len {
            return Err(bad(format!(
                "truncated: {} bytes of payload, the header says {len}",
                payload.len()
            )));
        }
        if fnv1a(payload) != hash {
            return Err(bad("corrupted: the checksum does not match".into()));
        }
        postcard::from_bytes(payload).map_err(|e| bad(format!("undecodable payload ({e})")))
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        super::write_atomic(path, &self.to_bytes())
    }

    pub fn read(path: &Path) -> Result<Self> {
        let b = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_bytes(&b, &path.display().to_string())
    }
}

impl Simulation {
    /// Put the simulation where `ck` left it (built from `ck`'s config); a checkpoint whose
    /// state does not fit the network is refused, naming `source`.
    pub(crate) fn restore(&mut self, ck: &Checkpoint, source: &str) -> Result<()> {
        if ck.y.len() != self.y.len() || ck.intact.len() != self.dynamics.network.links.len() {
            return Err(Error::invalid(
                "checkpoint",
                format!("{source} does not match the network of its config"),
            ));
        }
        let vec3s = |v: &[[f64; 3]]| v.iter().map(|a| DVec3::from_array(*a)).collect();
        self.t = ck.t;
        self.y.clone_from(&ck.y);
        self.integrator.state = ck.ode.clone();
        self.dynamics.network.links.intact.clone_from(&ck.intact);
        self.dynamics.warm.anchor_force = vec3s(&ck.anchor_force);
        self.dynamics.warm.traction = vec3s(&ck.traction);
        self.metrics = ck.metrics.clone();
        Ok(())
    }
}

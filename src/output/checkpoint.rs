//! Checkpoints: everything needed to continue a run bit for bit, in one file written
//! atomically. Layout: the magic `SWIMNET-CKPT`, a format version (u32 LE), the payload length
//! (u64 LE), a 64-bit FNV-1a hash of the payload, then the payload (postcard). A truncated or
//! corrupted file is refused with a message saying which.

use serde::{Deserialize, Serialize};
use std::path::Path;

use super::fnv1a;
use crate::error::{Error, Result};
use crate::ode::IntegratorState;
use crate::sim::metrics::MetricsState;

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

impl Checkpoint {
    pub fn to_bytes(&self) -> Vec<u8> {
        let payload = postcard::to_allocvec(self).expect("a checkpoint always serializes");
        let mut out = Vec::with_capacity(payload.len() + 32);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&fnv1a(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        out
    }

    pub fn from_bytes(b: &[u8], name: &str) -> Result<Self> {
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

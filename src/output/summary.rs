//! summary.json: the run's state and its summary quantities (SPEC §10), written at every
//! checkpoint (status "running") and at the end ("completed" or "failed", with the message).
//! Keys are written in alphabetical order; null marks a quantity that does not exist (yet).

use serde::{Deserialize, Serialize};
use std::path::Path;

use super::{io, write_atomic};
use crate::error::{Error, Result};
use crate::sim::metrics::NewtonianRef;
use crate::solve::AnchorFlow;

/// Where a run stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Running,
    Completed,
    Failed,
}

/// The contents of summary.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub status: Status,
    /// Why a failed run stopped.
    pub message: Option<String>,
    pub t_s: f64,
    pub t_end_s: f64,
    pub backend: String,
    pub anchor_flow: AnchorFlow,
    pub precision: String,
    /// Where the coupling sweeps ran: "host" or "device" (`run.coupling.sweeps`).
    #[serde(default)]
    pub coupling_sweeps: String,
    /// Where the network's forces were made: "host" or "device" (`run.network_forces`).
    #[serde(default)]
    pub network_forces: String,
    pub newtonian: NewtonianRef,
    /// Normalized speed, extremes until the swimmer broke free (null before the first row).
    pub min_speed_norm: Option<f64>,
    pub max_speed_norm: Option<f64>,
    /// Time means of the normalized speed and of PE until the body centre reaches the last
    /// layer (`means_until_s`).
    pub mean_speed_norm: Option<f64>,
    #[serde(rename = "mean_pe_fN_um")]
    pub mean_pe_fn_um: Option<f64>,
    pub means_until_s: Option<f64>,
    pub reached_last_layer_s: Option<f64>,
    pub links_destroyed: usize,
    pub broke_free: bool,
    pub break_free_time_s: Option<f64>,
    /// The first output time with the whole swimmer outside the initial network box (null:
    /// not yet, or never inside; absent from summaries of older versions).
    #[serde(default)]
    pub left_network_s: Option<f64>,
    pub steps_accepted: u64,
    pub steps_rejected: u64,
    pub steps_rejected_contact: u64,
    /// Of the accepted steps, those taken by the linearly implicit W-method.
    #[serde(default)]
    pub steps_stiff: u64,
    pub max_penetration_um: f64,
    pub max_penetration_depth_decays: f64,
    pub max_penetration_node: Option<usize>,
    pub max_penetration_time_s: Option<f64>,
    pub rhs_evaluations: u64,
    pub motor_rotations: f64,
    pub steps_per_motor_rotation: Option<f64>,
    pub rhs_per_motor_rotation: Option<f64>,
    pub rows: u64,
    pub wall_seconds: f64,
    /// GPU backends: host↔device traffic per right-hand side evaluated by the process that
    /// wrote this summary (counted by the code; null on the CPU).
    #[serde(default)]
    pub host_device_per_rhs: Option<HostDevice>,
}

/// Host↔device traffic per right-hand side: bytes written to the device, bytes read back,
/// command submissions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HostDevice {
    pub bytes_up: f64,
    pub bytes_down: f64,
    pub submissions: f64,
}

impl HostDevice {
    /// The traffic between two readings of an evaluator's counters, per right-hand side of
    /// the `evaluations` made in between (None without counters or evaluations).
    pub fn per_rhs(
        before: Option<crate::backend::gpu::Transfers>,
        after: Option<crate::backend::gpu::Transfers>,
        evaluations: u64,
    ) -> Option<Self> {
        let (a, b) = (before?, after?);
        if evaluations == 0 {
            return None;
        }
        let t = b - a;
        let k = evaluations as f64;
        Some(HostDevice {
            bytes_up: t.bytes_up as f64 / k,
            bytes_down: t.bytes_down as f64 / k,
            submissions: t.submissions as f64 / k,
        })
    }
}

impl Summary {
    /// As written: pretty JSON, keys sorted.
    pub fn to_json(&self) -> String {
        // Through a Value, whose map keeps its keys sorted (also those of `newtonian`).
        let v = serde_json::to_value(self).expect("a summary always serializes");
        serde_json::to_string_pretty(&v).expect("a summary always serializes")
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_json().as_bytes())
    }

    pub fn read(path: &Path) -> Result<Self> {
        let text = io(path, std::fs::read_to_string(path))?;
        serde_json::from_str(&text).map_err(|e| Error::Config {
            file: path.display().to_string(),
            message: format!("not a swimnet summary: {e}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_summary_reads_back_and_its_keys_are_sorted() {
        let s = Summary {
            status: Status::Failed,
            message: Some("network node 3 went 11 δ into the body".into()),
            t_s: 0.25,
            t_end_s: 2.5,
            backend: "cpu".into(),
            anchor_flow: AnchorFlow::AnchorsAndSwimmer,
            precision: "f64".into(),
            coupling_sweeps: "host".into(),
            network_forces: "host".into(),
            newtonian: NewtonianRef {
                key: "k".into(),
                speed_um_s: 12.0,
                motor_hz: 71.0,
                body_hz: 26.0,
                body_period_s: 0.038,
                efficiency: 3.7e-3,
            },
            min_speed_norm: Some(0.5),
            max_speed_norm: None,
            mean_speed_norm: Some(0.75),
            mean_pe_fn_um: Some(81.0),
            means_until_s: None,
            reached_last_layer_s: None,
            links_destroyed: 3,
            broke_free: false,
            break_free_time_s: None,
            left_network_s: Some(1.25),
            steps_accepted: 10,
            steps_rejected: 2,
            steps_rejected_contact: 1,
            steps_stiff: 4,
            max_penetration_um: 1e-3,
            max_penetration_depth_decays: 0.12,
            max_penetration_node: Some(7),
            max_penetration_time_s: Some(0.2),
            rhs_evaluations: 80,
            motor_rotations: 17.0,
            steps_per_motor_rotation: Some(10.0 / 17.0),
            rhs_per_motor_rotation: Some(80.0 / 17.0),
            rows: 51,
            wall_seconds: 3.5,
            host_device_per_rhs: Some(HostDevice {
                bytes_up: 2.5e5,
                bytes_down: 6.0e4,
                submissions: 8.5,
            }),
        };
        let text = s.to_json();
        let back: Summary = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
        assert!(text.contains("\"mean_pe_fN_um\": 81.0"), "{text}");
        assert!(text.contains("\"status\": \"failed\""), "{text}");
        let keys: Vec<&str> = text
            .lines()
            .filter(|l| l.starts_with("  \"") && !l.starts_with("    "))
            .map(|l| l.trim_start().split('"').nth(1).unwrap())
            .collect();
        let mut sorted = keys.clone();
        sorted.sort();
        assert_eq!(keys, sorted);
        assert_eq!(keys.len(), 35);
    }
}

//! summary.json: the run's state and its summary quantities (SPEC §10), written at every
//! checkpoint (status "running") and at the end ("completed" or "failed", with the message).
//! Keys are written in alphabetical order; null marks a quantity that does not exist (yet).

use serde::{Deserialize, Serialize};
use std::path::Path;

use super::{io, write_atomic};
use crate::error::{Error, Result};
use crate::sim::metrics::NewtonianRef;
use crate::sim::Simulation;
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
    pub(crate) fn per_rhs(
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

/// What this process's share of a run is counted from (a resumed run counts the host↔device
/// traffic of its own right-hand sides).
#[derive(Clone, Copy, Debug, Default)]
pub struct Since {
    pub transfers: Option<crate::backend::gpu::Transfers>,
    pub evaluations: u64,
}

impl Summary {
    /// The summary of `sim` (run with `config`) as it stands.
    pub fn of(
        sim: &Simulation,
        config: &crate::config::Config,
        status: Status,
        message: Option<&str>,
        wall_seconds: f64,
        since: Since,
    ) -> Self {
        let m = &sim.metrics;
        let st = &sim.integrator.state;
        let rotations = sim.dynamics.layout.view(&sim.y).phase() / (2.0 * std::f64::consts::PI);
        let finite = |v: f64| v.is_finite().then_some(v);
        let per_rotation = |n: u64| (rotations > 0.0).then(|| n as f64 / rotations);
        let host_device_per_rhs = HostDevice::per_rhs(
            since.transfers,
            sim.dynamics.eval.transfers(),
            st.evaluations.saturating_sub(since.evaluations),
        );
        Summary {
            status,
            message: message.map(str::to_string),
            t_s: sim.t,
            t_end_s: config.run.t_end,
            backend: sim.dynamics.eval.name(),
            anchor_flow: config.network.anchor_flow,
            precision: sim.dynamics.eval.precision().to_string(),
            coupling_sweeps: sim.dynamics.system.sweeps_name().into(),
            network_forces: sim.dynamics.network_forces_name().into(),
            newtonian: sim.reference.clone(),
            min_speed_norm: finite(m.min_speed_norm),
            max_speed_norm: finite(m.max_speed_norm),
            mean_speed_norm: m.mean_speed_norm(),
            mean_pe_fn_um: m.mean_pe(),
            means_until_s: m.last_layer_time.or(m.previous.map(|p| p.0)),
            reached_last_layer_s: m.last_layer_time,
            links_destroyed: sim.dynamics.network.destroyed_count(),
            broke_free: m.break_free_time.is_some(),
            break_free_time_s: m.break_free_time,
            left_network_s: m.left_network_time,
            steps_accepted: st.accepted,
            steps_rejected: st.rejected,
            steps_rejected_contact: st.rejected_inadmissible,
            steps_stiff: st.stiff_accepted,
            max_penetration_um: m.deepest_penetration,
            max_penetration_depth_decays: m.deepest_penetration
                / sim.dynamics.repulsion.decay_length,
            max_penetration_node: m.deepest_node,
            max_penetration_time_s: m.deepest_time,
            rhs_evaluations: st.evaluations,
            motor_rotations: rotations,
            steps_per_motor_rotation: per_rotation(st.accepted),
            rhs_per_motor_rotation: per_rotation(st.evaluations),
            rows: m.rows,
            wall_seconds,
            host_device_per_rhs,
        }
    }

    /// As written: pretty JSON, keys sorted.
    pub(crate) fn to_json(&self) -> String {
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

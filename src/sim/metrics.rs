//! The metrics of SPEC §10, computed at every output time, and the run's summary.
//! Definitions are in docs/model.md.

use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::f64::consts::PI;

/// The Newtonian reference of a swimmer geometry (cached in the run directory).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NewtonianRef {
    /// Identifies the geometry, fluid and quadrature it was computed for.
    pub key: String,
    pub speed_um_s: f64,
    pub motor_hz: f64,
    pub body_hz: f64,
    pub body_period_s: f64,
    pub efficiency: f64,
}

/// Where the swimmer is relative to the initial network box.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) enum Location {
    /// Not yet touching the box.
    Before = 0,
    /// Body partly inside, flagellum not.
    BodyIn = 1,
    /// Both partly inside.
    BothIn = 2,
    /// Flagellum partly inside, body out (leaving).
    FlagellumIn = 3,
    /// Entirely out, after having been inside.
    Exited = 4,
}

/// One row of the time series (its columns: `output::timeseries::COLUMNS`).
#[derive(Clone, Debug, Default)]
pub struct Row {
    pub t: f64,
    pub x: DVec3,
    pub q: [f64; 4],
    pub euler_zyx: [f64; 3],
    pub theta_f: f64,
    pub u: DVec3,
    pub omega_b: DVec3,
    pub omega_f: f64,
    pub speed: f64,
    pub speed_avg: f64,
    pub motor_hz_avg: f64,
    pub efficiency: f64,
    pub speed_norm: f64,
    pub motor_norm: f64,
    pub efficiency_norm: f64,
    pub pe: f64,
    pub max_stretch: f64,
    /// The deepest penetration of a free node into the body, μm (0 when none).
    pub penetration: f64,
    pub links_destroyed: usize,
    pub body_in: bool,
    pub flagellum_in: bool,
    pub exited: bool,
    pub location: u8,
    pub coupling_iterations: usize,
}

/// The evolving part of the metrics (saved in checkpoints).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsState {
    /// (t, X, θ_F) at output times within the last body period.
    pub history: VecDeque<(f64, [f64; 3], f64)>,
    pub entered: bool,
    pub break_free_time: Option<f64>,
    /// The first output time at which the whole swimmer (body and flagellum) was outside the
    /// initial network box, after having been inside it (the paper's transition to
    /// network-free swimming).
    pub left_network_time: Option<f64>,
    pub last_layer_time: Option<f64>,
    pub min_speed_norm: f64,
    pub max_speed_norm: f64,
    /// ∫ speed_norm dt and ∫ PE dt up to the last layer, and the previous sample for the
    /// trapezoid rule.
    pub speed_integral: f64,
    pub pe_integral: f64,
    pub integral_time: f64,
    pub previous: Option<(f64, f64, f64)>,
    pub rows: u64,
    /// The deepest penetration of a free node into the body seen so far (at step ends and
    /// output rows), μm, with its node and time (None when no node has been inside).
    pub deepest_penetration: f64,
    pub deepest_node: Option<usize>,
    pub deepest_time: Option<f64>,
}

/// Axis-aligned boxes overlap.
fn overlaps(a: (DVec3, DVec3), b: (DVec3, DVec3)) -> bool {
    (0..3).all(|k| a.0[k] <= b.1[k] && b.0[k] <= a.1[k])
}

/// What a row needs besides the state.
pub struct RowInput<'a> {
    pub t: f64,
    pub x: DVec3,
    pub q: glam::DQuat,
    pub theta_f: f64,
    pub sol: &'a crate::solve::CoupledSolution,
    pub pe: f64,
    pub max_stretch: f64,
    pub penetration: f64,
    pub penetration_node: Option<usize>,
    pub links_destroyed: usize,
    pub body_box: (DVec3, DVec3),
    pub flagellum_box: (DVec3, DVec3),
}

/// Constants of the metrics.
pub struct MetricsSetup<'a> {
    pub reference: &'a NewtonianRef,
    pub network_box: Option<(DVec3, DVec3)>,
    pub viscosity: f64,
    pub body_radius: f64,
    pub motor_torque: f64,
    pub break_free_tolerance: f64,
}

impl MetricsState {
    pub fn new() -> Self {
        MetricsState {
            min_speed_norm: f64::INFINITY,
            max_speed_norm: f64::NEG_INFINITY,
            ..Default::default()
        }
    }

    /// Record a penetration of `depth` μm by `node` at `t` if it is the deepest so far.
    pub(crate) fn note_penetration(&mut self, t: f64, depth: f64, node: Option<usize>) {
        if node.is_some() && depth > self.deepest_penetration {
            self.deepest_penetration = depth;
            self.deepest_node = node;
            self.deepest_time = Some(t);
        }
    }

    /// The row at one output time; updates the summary accumulators.
    pub fn row(&mut self, s: &MetricsSetup, inp: &RowInput) -> Row {
        self.note_penetration(inp.t, inp.penetration, inp.penetration_node);
        let r = s.reference;
        let tb = r.body_period_s;
        self.history
            .push_back((inp.t, inp.x.to_array(), inp.theta_f));
        while self.history.len() > 2 && self.history[1].0 <= inp.t - tb {
            self.history.pop_front();
        }
        // Sample at t − T_B by linear interpolation (or the oldest one early in the run).
        let (t0, x0, th0) = {
            let target = inp.t - tb;
            let h = &self.history;
            if h[0].0 >= target || h.len() < 2 {
                (h[0].0, DVec3::from_array(h[0].1), h[0].2)
            } else {
                let (a, b) = (h[0], h[1]);
                let w = (target - a.0) / (b.0 - a.0);
                (
                    target,
                    DVec3::from_array(a.1).lerp(DVec3::from_array(b.1), w),
                    a.2 + w * (b.2 - a.2),
                )
            }
        };
        let span = inp.t - t0;
        let (speed_avg, motor_hz_avg) = if span > 0.0 {
            (
                ((inp.x - x0) / span).length(),
                (inp.theta_f - th0) / (2.0 * PI * span),
            )
        } else {
            (inp.sol.velocity.length(), inp.sol.motor_rate / (2.0 * PI))
        };
        let efficiency = 6.0 * PI * s.viscosity * s.body_radius * speed_avg * speed_avg
            / (s.motor_torque * 2.0 * PI * motor_hz_avg);
        let speed_norm = speed_avg / r.speed_um_s;
        let (body_in, flagellum_in) = match s.network_box {
            Some(b) => (overlaps(inp.body_box, b), overlaps(inp.flagellum_box, b)),
            None => (false, false),
        };
        if body_in || flagellum_in {
            self.entered = true;
        }
        let exited = self.entered && !body_in && !flagellum_in;
        if exited && self.left_network_time.is_none() {
            self.left_network_time = Some(inp.t);
        }
        let location = if exited {
            Location::Exited
        } else if body_in && flagellum_in {
            Location::BothIn
        } else if body_in {
            Location::BodyIn
        } else if flagellum_in {
            Location::FlagellumIn
        } else {
            Location::Before
        };
        // Summary: min/max until broken free; means until the body centre reaches the last layer.
        if self.break_free_time.is_none() {
            self.min_speed_norm = self.min_speed_norm.min(speed_norm);
            self.max_speed_norm = self.max_speed_norm.max(speed_norm);
            if exited && (speed_norm - 1.0).abs() <= s.break_free_tolerance {
                self.break_free_time = Some(inp.t);
            }
        }
        if self.last_layer_time.is_none() {
            if let Some((tp, sp, pp)) = self.previous {
                let dt = inp.t - tp;
                self.speed_integral += 0.5 * (sp + speed_norm) * dt;
                self.pe_integral += 0.5 * (pp + inp.pe) * dt;
                self.integral_time += dt;
            }
            self.previous = Some((inp.t, speed_norm, inp.pe));
            let last_layer = s.network_box.map_or(f64::INFINITY, |b| b.1.x);
            if inp.x.x >= last_layer {
                self.last_layer_time = Some(inp.t);
            }
        }
        self.rows += 1;
        let (ez, ey, ex) = inp.q.to_euler(glam::EulerRot::ZYX);
        Row {
            t: inp.t,
            x: inp.x,
            q: inp.q.to_array(),
            euler_zyx: [ez, ey, ex],
            theta_f: inp.theta_f,
            u: inp.sol.velocity,
            omega_b: inp.sol.body_rate,
            omega_f: inp.sol.motor_rate,
            speed: inp.sol.velocity.length(),
            speed_avg,
            motor_hz_avg,
            efficiency,
            speed_norm,
            motor_norm: motor_hz_avg / r.motor_hz,
            efficiency_norm: efficiency / r.efficiency,
            pe: inp.pe,
            max_stretch: inp.max_stretch,
            penetration: inp.penetration,
            links_destroyed: inp.links_destroyed,
            body_in,
            flagellum_in,
            exited,
            location: location as u8,
            coupling_iterations: inp.sol.iterations,
        }
    }

    pub fn mean_speed_norm(&self) -> Option<f64> {
        (self.integral_time > 0.0).then(|| self.speed_integral / self.integral_time)
    }

    pub(crate) fn mean_pe(&self) -> Option<f64> {
        (self.integral_time > 0.0).then(|| self.pe_integral / self.integral_time)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A swimmer 2 μm long (body box 1 μm, flagellum box behind it) moving along +x through
    /// a network box from x = 0 to 3 at 10 μm/s: it enters at t = 0.1 (body) and is whole
    /// outside once the flagellum's back passes x = 3 at t = 0.7. Rows every 0.04 s: the
    /// first row outside is t = 0.72.
    #[test]
    fn the_time_the_whole_swimmer_left_the_box_is_the_first_row_outside() {
        let reference = NewtonianRef {
            key: "k".into(),
            speed_um_s: 10.0,
            motor_hz: 100.0,
            body_hz: 30.0,
            body_period_s: 0.033,
            efficiency: 0.01,
        };
        let setup = MetricsSetup {
            reference: &reference,
            network_box: Some((DVec3::new(0.0, -1.0, -1.0), DVec3::new(3.0, 1.0, 1.0))),
            viscosity: 1.0,
            body_radius: 0.5,
            motor_torque: 1000.0,
            break_free_tolerance: 0.05,
        };
        let sol = crate::solve::CoupledSolution::default();
        let mut m = MetricsState::new();
        let mut first_out = None;
        for k in 0..=25 {
            let t = 0.04 * k as f64;
            let front = -1.0 + 10.0 * t;
            let inp = RowInput {
                t,
                x: DVec3::new(front - 0.5, 0.0, 0.0),
                q: glam::DQuat::IDENTITY,
                theta_f: 0.0,
                sol: &sol,
                pe: 0.0,
                max_stretch: 1.0,
                penetration: 0.0,
                penetration_node: None,
                links_destroyed: 0,
                body_box: (
                    DVec3::new(front - 1.0, -0.5, -0.5),
                    DVec3::new(front, 0.5, 0.5),
                ),
                flagellum_box: (
                    DVec3::new(front - 3.0, -0.3, -0.3),
                    DVec3::new(front - 1.0, 0.3, 0.3),
                ),
            };
            let row = m.row(&setup, &inp);
            if row.exited && first_out.is_none() {
                first_out = Some(t);
            }
            assert_eq!(m.left_network_time, first_out, "t = {t}");
        }
        let t = m.left_network_time.expect("the swimmer left");
        assert!((t - 0.72).abs() < 1e-12, "{t}");
    }
}

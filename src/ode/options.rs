//! The integrator's settings (`run.ode`): which steps it takes, its tolerances and step
//! limits, and their validation.

use serde::{Deserialize, Serialize};

/// Which steps the integrator takes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OdeMethod {
    /// Dormand–Prince 5(4) steps, and a step of the linearly implicit W-method ROS34PW2
    /// wherever the right-hand side's stiff Jacobian says dopri5's stability would limit the
    /// step below what accuracy allows (`crate::ode::rosw`). Opt-in: measured in
    /// docs/model.md, it halves the right-hand sides of a rotation in contact but gains
    /// nothing over a whole contact run at rtol 10⁻⁶ (its order 3 limits the step there), and
    /// at full resolution it costs 24 % more right-hand sides than dopri5.
    Auto,
    /// Dormand–Prince 5(4) steps only (with the stability cap).
    #[default]
    Dopri5,
}

/// Tolerances and step limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdeOptions {
    pub method: OdeMethod,
    pub rtol: f64,
    pub atol: f64,
    /// Largest step, s (0: none).
    pub h_max: f64,
    /// Smallest step before the run is declared failed, s.
    pub h_min: f64,
    /// The next step is kept below this fraction of the stability limit 3.3/ρ (ρ the spectral
    /// radius estimated from the last two stages); 0 turns the cap off.
    pub stability_safety: f64,
}

impl Default for OdeOptions {
    fn default() -> Self {
        OdeOptions {
            method: OdeMethod::Dopri5,
            rtol: 1e-6,
            atol: 1e-8,
            h_max: 0.0,
            h_min: 1e-12,
            stability_safety: 0.9,
        }
    }
}

impl OdeOptions {
    /// The options' own consistency (`prefix`: where they sit in the config, for messages).
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        let positive = |key: &str, v: f64, what: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{prefix}{key} = {v}: expected a positive {what}"))
            }
        };
        positive("rtol", self.rtol, "relative tolerance")?;
        if self.rtol >= 1.0 {
            return Err(format!(
                "{prefix}rtol = {}: expected a relative tolerance below 1 (1e-6 … 1e-9 are the useful ones)",
                self.rtol
            ));
        }
        positive("atol", self.atol, "absolute tolerance")?;
        if !(self.h_max.is_finite() && self.h_max >= 0.0) {
            return Err(format!(
                "{prefix}h_max = {}: expected a non-negative time step in s",
                self.h_max
            ));
        }
        positive("h_min", self.h_min, "time step in s")?;
        if self.h_max > 0.0 && self.h_min > self.h_max {
            return Err(format!(
                "{prefix}h_min = {} is larger than {prefix}h_max = {}: expected h_min ≤ h_max (h_max = 0 means no limit)",
                self.h_min, self.h_max
            ));
        }
        let ss = self.stability_safety;
        if !(0.0..=1.0).contains(&ss) {
            return Err(format!(
                "{prefix}stability_safety = {ss}: expected a fraction in [0, 1] (0 turns the stability cap off)"
            ));
        }
        Ok(())
    }
}

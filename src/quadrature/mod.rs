//! Quadrature over the parametric triangle T = {(s, t): s, t ≥ 0, s + t ≤ 1} (SPEC §8).
//!
//! - [`rules`]: Gauss–Legendre on [0, 1], the 7-point degree-5 triangle rule (Radon 1948,
//!   Stroud T2:5-1) and collapsed (Duffy) Gauss rules of any order;
//! - [`adaptive`]: globally adaptive subdivision with an error estimate, in the manner of
//!   ADSIMP (Genz & Cools 2003), on the degree-5 rule;
//! - [`singular`]: the Duffy transformation about a point of the triangle, which cancels the
//!   1/r singularity of the Stokeslet when the target is one of the element's nodes.

pub mod adaptive;
pub mod rules;
pub mod singular;

pub use adaptive::{AdaptiveScratch, AdaptiveStats};
pub use rules::{collapsed_gauss, gauss_legendre, TriRule, RADON7};

/// Tuning of the element quadrature. `Default` gives the accuracy contract of SPEC §8
/// (sphere drag and torque within 0.2 % at default resolution); tests shrink or stretch it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadParams {
    /// A target closer than `near_factor` element radii to an element's centroid is treated
    /// with adaptive subdivision; farther ones with the fixed degree-5 rule.
    pub near_factor: f64,
    /// Relative tolerance of the adaptive rule (on the max-norm of the element integral).
    pub tolerance: f64,
    /// Most subregions the adaptive rule may make for one element and target.
    pub max_regions: usize,
    /// Gauss–Legendre points per direction of the Duffy rule on singular elements.
    pub singular_order: usize,
}

impl Default for QuadParams {
    fn default() -> Self {
        QuadParams {
            near_factor: 5.0,
            tolerance: 1e-7,
            max_regions: 400,
            singular_order: 12,
        }
    }
}

impl QuadParams {
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        if !(self.near_factor.is_finite() && self.near_factor >= 1.0) {
            return Err(format!(
                "{prefix}near_factor = {}: expected a number ≥ 1",
                self.near_factor
            ));
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(format!(
                "{prefix}tolerance = {}: expected a number in (0, 1)",
                self.tolerance
            ));
        }
        if self.max_regions < 4 {
            return Err(format!(
                "{prefix}max_regions = {}: expected at least 4",
                self.max_regions
            ));
        }
        if !(2..=64).contains(&self.singular_order) {
            return Err(format!(
                "{prefix}singular_order = {}: expected an integer in 2..=64",
                self.singular_order
            ));
        }
        Ok(())
    }
}

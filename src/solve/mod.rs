//! The instantaneous coupled solve of SPEC §7.

pub mod coupled;

pub use coupled::{CoupledParams, CoupledSolution, CoupledSystem, Instant, WarmStart};

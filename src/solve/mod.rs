//! The instantaneous coupled solve of SPEC §7.

pub mod basis;
pub mod coupled;

pub use basis::{AnchorBasis, AnchorReach};
pub use coupled::{AnchorFlow, CoupledParams, CoupledSolution, CoupledSystem, Instant, WarmStart};

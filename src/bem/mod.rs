//! Boundary element method for rigid bodies in Stokes flow with regularized Stokeslets
//! (Cortez et al. 2005; Smith 2009 for the boundary-element form): collocation at every node
//! of the quadratic mesh,
//!
//! ```text
//! u(x_i) = Σ_e ∫_e S_ε(x_i − ξ) Σ_k N_k(ξ) f_{n(e,k)} dS_ξ   for every node x_i,
//! ```
//!
//! with f the traction the body exerts on the fluid.

pub mod blocked;
pub mod near_wall;
pub mod rigid;
pub mod sphere_reflection;
pub mod swimmer;

pub use crate::surface::{Scratch, Surface};

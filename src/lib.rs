//! swimnet: a bacterium-like helical microswimmer swimming into, through and out of a discrete
//! viscoelastic network, after Schuech, Cortez & Fauci, Fluids 7 (2022) 257. The model is
//! specified in SPEC.md (restated in docs/model.md); units are μm, s and fN throughout.
//!
//! Data flow: [`config`] → geometry ([`mesh`]) → precompute ([`bem`]: blocks, factorizations)
//! → evaluation ([`backend`]) → outputs ([`output`]).

pub mod backend;
pub mod bem;
pub mod bench;
pub mod config;
pub mod error;
pub mod files;
pub mod flow;
pub mod fmm;
pub mod kernel;
pub mod mesh;
pub mod network;
pub mod ode;
pub mod output;
pub mod plot;
pub mod quadrature;
pub mod rng;
pub mod run;
pub mod setup;
pub mod sim;
pub mod solve;
pub mod surface;
pub mod sweep;

pub use error::{Error, Result};

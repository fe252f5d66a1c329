//! From a config to the model: the one place where config values become model objects
//! (swimmer meshes and model, the network). Below it nothing reads the config; above it the
//! simulation (`sim`) assembles the precomputed operators and runs the time loop.

pub mod network;
pub mod swimmer;

pub use network::network;

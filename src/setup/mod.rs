//! From a config to the model: the one place where config values become model objects —
//! the swimmer's meshes and model (swimmer.rs), the network (network.rs), and the whole
//! [`crate::sim::Simulation`] with its backend, start checks, resources and assembly
//! (simulation.rs). The simulation it builds steps without reading the config again but for
//! a few run settings it carries.

pub mod network;
pub mod resources;
pub mod simulation;
pub mod swimmer;

pub use network::network;
pub use simulation::{geometry_key, simulation};

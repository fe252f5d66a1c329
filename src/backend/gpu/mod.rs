//! The wgpu compute backend: WGSL kernels for the N×M Stokeslet sums, with the CPU keeping
//! the near-field quadrature (the same adaptive and Duffy rules as the CPU path), the
//! factorizations and the time stepping.
//!
//! - [`point_sums`]: velocities from point forces (also the far field of surface sums, whose
//!   far-rule points are point forces);
//! - [`block`]: far-field entries of BEM matrix blocks.
//!
//! - [`network`]: the network's node forces g + f_R (f64 devices), with the kernel's own exp;
//! - [`sweep`], [`cg`]: the coupling sweeps and the anchors' conjugate gradients (f64).
//!
//! Precision: f32 everywhere, f64 where the adapter offers `SHADER_F64` (selectable). The
//! kernels use only arithmetic, sqrt, floor and integer operations, which naga translates
//! exactly in f64 (tests/shaders.rs refuses the functions it does not: wgpu issue 6087).
//! When the device is lost or a transfer fails mid-run, the evaluator says so once on stderr
//! and carries on with the CPU path.
//!
//! The device's room, one part per file: precision.rs (the kernels' float type, packing, the
//! prelude), adapter.rs (discovery and choice), device.rs (the opened device, pipelines,
//! dispatch, submission and read-back, the traffic counters), pool.rs (buffers taken from and
//! given back to a pool, uploads kept on the device by content, persistent ones).

pub mod adapter;
pub mod block;
pub mod cg;
pub mod device;
pub mod evaluator;
pub mod network;
pub mod point_sums;
pub mod pool;
pub mod precision;
pub mod sweep;

pub use adapter::{adapters, choose, AdapterSummary, Choice};
pub use device::{GpuDevice, Transfers};
pub use evaluator::GpuEvaluator;
pub use pool::{Bindable, Kept, Pass, Slot, SlotPart};
pub use precision::{params, GpuParams, Precision, PRELUDE};

//! The regularized Stokeslet (SPEC §2).

pub mod cortez2005;
pub mod sums;

pub use cortez2005::{apply, sym_tensor, SymTensor};

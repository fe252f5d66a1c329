//! The evaluator interface: the three kinds of N×M regularized-Stokeslet work that dominate
//! the cost of a run. The CPU implementation ([`cpu::CpuEvaluator`], rayon) is the reference;
//! a GPU implementation (wgpu/WGSL) implements the same trait.
//!
//! Units: positions in μm, forces in fN, tractions in fN/μm², viscosity in mPa·s (= 1 in
//! these units), velocities in μm/s. All sums include the factor 1/(8πμ).

pub mod cpu;
pub mod gpu;

use glam::DVec3;

use crate::surface::Surface;

/// Where a block's rows are evaluated.
#[derive(Clone, Copy, Debug)]
pub enum Targets<'a> {
    /// The surface's own nodes, in order (singular elements are treated as such).
    SurfaceNodes,
    /// Arbitrary points off the surface's nodes.
    Points(&'a [DVec3]),
}

impl Targets<'_> {
    pub fn len(&self, surface: &Surface) -> usize {
        match self {
            Targets::SurfaceNodes => surface.mesh.nodes.len(),
            Targets::Points(p) => p.len(),
        }
    }
    pub fn is_empty(&self, surface: &Surface) -> bool {
        self.len(surface) == 0
    }
}

/// What a backend evaluates.
pub trait Evaluator: Send + Sync {
    /// A short description (backend and device).
    fn name(&self) -> String;

    /// The floating-point precision of the sums ("f64" or "f32").
    fn precision(&self) -> &'static str {
        "f64"
    }

    /// u_i = Σ_j S_ε(x_i − y_j) f_j for point forces f_j at y_j (`out` is overwritten).
    fn point_velocities(
        &self,
        targets: &[DVec3],
        sources: &[DVec3],
        forces: &[DVec3],
        epsilon: f64,
        viscosity: f64,
        out: &mut [DVec3],
    );

    /// u_i = ∫ S_ε(x_i − ξ) f(ξ) dS over `surface`, f interpolated from nodal `density`
    /// (`out` is overwritten). Targets must not be nodes of the surface.
    fn surface_velocities(
        &self,
        targets: &[DVec3],
        surface: &Surface,
        density: &[DVec3],
        epsilon: f64,
        viscosity: f64,
        out: &mut [DVec3],
    );

    /// The dense block B with u(target_i) = Σ_n B[3i+a, 3n+b] f_n[b], written row-major into
    /// `out` with leading dimension `ld` ≥ 3·nodes (rows 3 per target). Entries outside the
    /// block's columns are left alone.
    fn assemble(
        &self,
        targets: Targets,
        surface: &Surface,
        epsilon: f64,
        viscosity: f64,
        out: &mut [f64],
        ld: usize,
    );
}

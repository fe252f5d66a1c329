//! The CPU evaluator: rayon over targets, each thread with its own quadrature scratch.

use glam::DVec3;
use rayon::prelude::*;

use super::{Evaluator, Targets};
use crate::kernel::cortez2005::prefactor;
use crate::kernel::sums::PointSoa;
use crate::surface::{Scratch, Surface};

/// Tunables of the CPU evaluator.
#[derive(Clone, Copy, Debug)]
pub struct CpuParams {
    /// Targets per rayon task.
    pub chunk: usize,
}

impl Default for CpuParams {
    fn default() -> Self {
        CpuParams { chunk: 16 }
    }
}

#[derive(Clone, Debug, Default)]
pub struct CpuEvaluator {
    pub params: CpuParams,
}

impl Evaluator for CpuEvaluator {
    fn name(&self) -> String {
        format!("cpu (rayon, {} threads, f64)", rayon::current_num_threads())
    }

    fn point_velocities(
        &self,
        targets: &[DVec3],
        sources: &[DVec3],
        forces: &[DVec3],
        epsilon: f64,
        viscosity: f64,
        out: &mut [DVec3],
    ) {
        assert_eq!(sources.len(), forces.len(), "one force per source");
        assert_eq!(targets.len(), out.len(), "one output per target");
        let eps2 = epsilon * epsilon;
        let c = prefactor(viscosity);
        let soa = PointSoa::new(sources, forces);
        let all = 0..soa.len();
        out.par_chunks_mut(self.params.chunk)
            .zip(targets.par_chunks(self.params.chunk))
            .for_each(|(o, t)| {
                for (u, &x) in o.iter_mut().zip(t) {
                    *u = soa.velocity(x, all.clone(), eps2) * c;
                }
            });
    }

    fn surface_velocities(
        &self,
        targets: &[DVec3],
        surface: &Surface,
        density: &[DVec3],
        epsilon: f64,
        viscosity: f64,
        out: &mut [DVec3],
    ) {
        assert_eq!(
            density.len(),
            surface.mesh.nodes.len(),
            "one density per node"
        );
        assert_eq!(targets.len(), out.len(), "one output per target");
        let eps2 = epsilon * epsilon;
        let c = prefactor(viscosity);
        // The far field as point forces at the far rule's points, computed once per density;
        // element e's points are 7e..7e+7.
        let far = surface.all_far_forces(density);
        let soa = PointSoa::new(surface.far_points.as_flattened(), far.as_flattened());
        out.par_chunks_mut(self.params.chunk)
            .zip(targets.par_chunks(self.params.chunk))
            .for_each_init(
                || (Scratch::default(), Vec::new()),
                |(scratch, near), (o, t)| {
                    for (u, &x) in o.iter_mut().zip(t) {
                        surface.near_elements(x, near);
                        let mut acc = DVec3::ZERO;
                        let mut start = 0;
                        for &e in near.iter() {
                            acc += soa.velocity(x, start..7 * e, eps2);
                            start = 7 * e + 7;
                        }
                        acc += soa.velocity(x, start..soa.len(), eps2);
                        for &e in near.iter() {
                            let el = &surface.mesh.elements[e];
                            let d: [DVec3; 6] = std::array::from_fn(|k| density[el[k]]);
                            acc += surface.element_velocity(x, e, &d, eps2, scratch);
                        }
                        *u = acc * c;
                    }
                },
            );
    }

    fn assemble(
        &self,
        targets: Targets,
        surface: &Surface,
        epsilon: f64,
        viscosity: f64,
        out: &mut [f64],
        ld: usize,
    ) {
        let nt = targets.len(surface);
        let nn = surface.mesh.nodes.len();
        assert!(ld >= 3 * nn, "leading dimension {ld} < 3·{nn}");
        assert!(
            out.len() >= 3 * nt * ld,
            "output too small for {nt} targets"
        );
        let eps2 = epsilon * epsilon;
        let c = prefactor(viscosity);
        out[..3 * nt * ld]
            .par_chunks_mut(3 * ld)
            .enumerate()
            .for_each_init(Scratch::default, |scratch, (i, rows)| {
                let x = match targets {
                    Targets::SurfaceNodes => surface.mesh.nodes[i],
                    Targets::Points(p) => p[i],
                };
                for col in 0..3 * nn {
                    rows[col] = 0.0;
                    rows[ld + col] = 0.0;
                    rows[2 * ld + col] = 0.0;
                }
                for (e, el) in surface.mesh.elements.iter().enumerate() {
                    let local = match targets {
                        Targets::SurfaceNodes => el.iter().position(|&k| k == i),
                        Targets::Points(_) => None,
                    };
                    let inf = surface.influence(x, e, local, eps2, scratch);
                    for (k, &n) in el.iter().enumerate() {
                        let t = &inf[6 * k..6 * k + 6];
                        let col = 3 * n;
                        rows[col] += c * t[0];
                        rows[col + 1] += c * t[1];
                        rows[col + 2] += c * t[2];
                        rows[ld + col] += c * t[1];
                        rows[ld + col + 1] += c * t[3];
                        rows[ld + col + 2] += c * t[4];
                        rows[2 * ld + col] += c * t[2];
                        rows[2 * ld + col + 1] += c * t[4];
                        rows[2 * ld + col + 2] += c * t[5];
                    }
                }
            });
    }
}

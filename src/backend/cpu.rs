//! The CPU evaluator: rayon over targets, each thread with its own quadrature scratch; sums
//! over many points directly or through the fast multipole method (`run.sums`).

use std::sync::{Arc, Mutex};
use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;

use super::{Evaluator, SumsChoice, SumsStats, Targets};
use crate::fmm::{Fmm, FmmParams};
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

/// `run.sums = "auto"` takes the FMM for networks of at least [`AUTO_FMM_NODES`] nodes, and
/// there for the sums of at least this many target–source pairs (measured: docs/results.md,
/// "The fast multipole method": lattice_1e5's anchor sums, 4·10⁷ pairs, pay).
pub const AUTO_FMM_PAIRS: u64 = 10_000_000;

/// The smallest network whose sums `run.sums = "auto"` sends to the FMM: below it (the
/// paper's 864 nodes included, whatever its swimmer's mesh) every sum is direct.
pub const AUTO_FMM_NODES: usize = 4096;

#[derive(Clone, Debug, Default)]
pub struct CpuEvaluator {
    pub params: CpuParams,
    /// The FMM, where sums of at least `fmm_from_pairs` pairs go through it.
    pub fmm: Option<Arc<Fmm>>,
    pub fmm_from_pairs: u64,
    /// The FMM's relative far-field error (`run.fmm_tolerance`; unused without the FMM).
    pub fmm_tolerance: f64,
    /// What the point sums did (direct and through the FMM).
    counts: Arc<Mutex<SumsStats>>,
}

impl CpuEvaluator {
    /// The evaluator of `run.sums` for a network of `network_nodes` (`tolerance`: the FMM's
    /// relative far-field error).
    pub fn with_sums(sums: SumsChoice, tolerance: f64, network_nodes: usize) -> CpuEvaluator {
        let fmm = || Some(Arc::new(Fmm::new(FmmParams::for_tolerance(tolerance))));
        match sums {
            SumsChoice::Direct => CpuEvaluator::default(),
            SumsChoice::Auto if network_nodes < AUTO_FMM_NODES => CpuEvaluator::default(),
            SumsChoice::Fmm => CpuEvaluator {
                fmm: fmm(),
                fmm_from_pairs: 0,
                fmm_tolerance: tolerance,
                ..Default::default()
            },
            SumsChoice::Auto => CpuEvaluator {
                fmm: fmm(),
                fmm_from_pairs: AUTO_FMM_PAIRS,
                fmm_tolerance: tolerance,
                ..Default::default()
            },
        }
    }

    fn count(&self, fmm: bool, pairs: f64, t0: Instant) {
        let dt = t0.elapsed().as_secs_f64();
        let mut s = self.counts.lock().expect("sums stats");
        if fmm {
            s.fmm_sums += 1;
            s.fmm_pairs += pairs;
            s.fmm_seconds += dt;
        } else {
            s.direct_sums += 1;
            s.direct_pairs += pairs;
            s.direct_seconds += dt;
        }
    }

    /// The FMM, if a sum of `targets` × `sources` goes through it.
    pub fn fmm_for(&self, targets: usize, sources: usize) -> Option<&Fmm> {
        let pairs = targets as u64 * sources as u64;
        self.fmm
            .as_deref()
            .filter(|_| pairs >= self.fmm_from_pairs && pairs > 0)
    }
}

impl Evaluator for CpuEvaluator {
    fn name(&self) -> String {
        let sums = match &self.fmm {
            None => String::new(),
            Some(f) => format!(
                ", FMM order {} from {} pairs{}",
                f.params.order,
                self.fmm_from_pairs,
                if f.params.single {
                    ", point sums' kernel in f32"
                } else {
                    ""
                }
            ),
        };
        format!(
            "cpu (rayon, {} threads, f64{sums})",
            rayon::current_num_threads()
        )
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
        let t0 = Instant::now();
        let pairs = (targets.len() * sources.len()) as f64;
        if let Some(f) = self.fmm_for(targets.len(), sources.len()) {
            if f.velocities(targets, sources, forces, eps2, out) {
                out.par_iter_mut().for_each(|u| *u *= c);
                self.count(true, pairs, t0);
                return;
            }
        }
        // an FMM evaluator's sums are asked only to its tolerance, its direct ones too
        let single = self.fmm.as_ref().is_some_and(|f| f.params.single);
        let soa = if single {
            PointSoa::new_single(sources, forces)
        } else {
            PointSoa::new(sources, forces)
        };
        let all = 0..soa.len();
        out.par_chunks_mut(self.params.chunk)
            .zip(targets.par_chunks(self.params.chunk))
            .for_each(|(o, t)| {
                for (u, &x) in o.iter_mut().zip(t) {
                    let v = if single {
                        soa.velocity_single(x, all.clone(), eps2)
                    } else {
                        soa.velocity(x, all.clone(), eps2)
                    };
                    *u = v * c;
                }
            });
        self.count(false, pairs, t0);
    }

    fn precision(&self) -> &'static str {
        if self.fmm.as_ref().is_some_and(|f| f.params.single) {
            "f64 (point sums' near field and direct part f32)"
        } else {
            "f64"
        }
    }

    fn sums_tolerance(&self) -> Option<f64> {
        self.fmm.as_ref().map(|_| self.fmm_tolerance)
    }

    fn sums_stats(&self) -> Option<SumsStats> {
        let mut s = self.counts.lock().expect("sums stats").clone();
        s.fmm = self.fmm.as_ref().map(|f| f.stats());
        Some(s)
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
        let t0 = Instant::now();
        let pairs = (targets.len() * soa.len()) as f64;
        // Through the FMM: the far rule of every element, less that of the near ones.
        let mut all_far = Vec::new();
        if let Some(f) = self.fmm_for(targets.len(), soa.len()) {
            let mut v = vec![DVec3::ZERO; targets.len()];
            let points = surface.far_points.as_flattened();
            if f.velocities(targets, points, far.as_flattened(), eps2, &mut v) {
                all_far = v;
                self.count(true, pairs, t0);
            }
        }
        let chunk = self.params.chunk;
        out.par_chunks_mut(chunk)
            .zip(targets.par_chunks(chunk))
            .enumerate()
            .for_each_init(
                || (Scratch::default(), Vec::new()),
                |(scratch, near), (ci, (o, t))| {
                    for (q, (u, &x)) in o.iter_mut().zip(t).enumerate() {
                        surface.near_elements(x, near);
                        let mut acc = DVec3::ZERO;
                        if all_far.is_empty() {
                            let mut start = 0;
                            for &e in near.iter() {
                                acc += soa.velocity(x, start..7 * e, eps2);
                                start = 7 * e + 7;
                            }
                            acc += soa.velocity(x, start..soa.len(), eps2);
                        } else {
                            acc = all_far[ci * chunk + q];
                            for &e in near.iter() {
                                acc -= soa.velocity(x, 7 * e..7 * e + 7, eps2);
                            }
                        }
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

//! The GPU evaluator: the far-field (point-like) work on the GPU, the near-field quadrature
//! on the CPU with exactly the CPU path's rules.
//!
//! - Point sums: entirely on the GPU.
//! - Surface sums: the far rule of every element is a set of point forces, summed on the GPU
//!   for every target; then, for each (target, element) pair that the CPU path treats as
//!   near, the CPU adds its adaptive integral and takes away the far-rule value the GPU
//!   included.
//! - Blocks: the far-rule entries of all (target, node) pairs on the GPU; near and singular
//!   pairs corrected on the CPU the same way.

use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::block::Block;
use super::cg::DeviceCg;
use super::network::{DeviceNetwork, NetworkKernels};
use super::point_sums::{FarForces, Forces, PointSums};
use super::sweep::{DeviceMatrix, DeviceSweep, SweepOperators};
use super::{GpuDevice, Precision};
use crate::backend::cpu::CpuEvaluator;
use crate::backend::{
    DeviceCoupling, Evaluator, KeptNetwork, NetworkForces, SweepProblem, Targets,
};
use crate::error::Result;
use crate::kernel::cortez2005::{apply, prefactor};
use crate::network::Network;
use crate::surface::{far_shapes, Scratch, Surface};

pub struct GpuEvaluator {
    pub device: GpuDevice,
    point_sums: PointSums,
    far_forces: FarForces,
    block: Block,
    /// Conjugate gradients on the device (f64 devices).
    cg: Option<DeviceCg>,
    /// Iterations the last device solve took: the next one encodes one more per submission.
    cg_batch: AtomicUsize,
    /// The coupling sweeps' kernels (f64 devices) and the run's inverses once kept.
    sweep: Option<DeviceSweep>,
    /// The network-force kernels (f64 devices).
    network: Option<NetworkKernels>,
    operators: std::sync::Mutex<Option<SweepOperators>>,
    cpu: CpuEvaluator,
    failed: AtomicBool,
}

impl GpuEvaluator {
    pub fn new(device: GpuDevice) -> Self {
        GpuEvaluator {
            point_sums: PointSums::new(&device),
            far_forces: FarForces::new(&device),
            block: Block::new(&device),
            cg: DeviceCg::new(&device),
            cg_batch: AtomicUsize::new(8),
            sweep: DeviceSweep::new(&device),
            network: NetworkKernels::new(&device),
            operators: std::sync::Mutex::new(None),
            device,
            cpu: CpuEvaluator::default(),
            failed: AtomicBool::new(false),
        }
    }

    pub fn precision(&self) -> Precision {
        self.device.precision
    }

    /// Has the GPU failed (every call then runs on the CPU)?
    pub fn has_failed(&self) -> bool {
        self.failed.load(Ordering::SeqCst)
    }

    fn fail(&self, what: &str, e: crate::Error) {
        if !self.failed.swap(true, Ordering::SeqCst) {
            eprintln!("swimnet: GPU {what} failed ({e}); carrying on with the CPU backend");
        }
    }

    /// `work` on the device, unless the device has failed: its value, or None — the caller
    /// then does it on the CPU — when the device has failed before or fails now (any error
    /// of `work` counts as the device's, said once on stderr).
    fn on_device<T>(&self, what: &str, work: impl FnOnce() -> Result<T>) -> Option<T> {
        if self.has_failed() {
            return None;
        }
        match work() {
            Ok(v) => Some(v),
            Err(e) => {
                self.fail(what, e);
                None
            }
        }
    }

    /// As [`GpuEvaluator::on_device`] for work whose own errors (not the device's: a solve
    /// that does not converge) are the caller's: those are returned, a GPU error falls back.
    fn on_device_or_err<T>(
        &self,
        what: &str,
        work: impl FnOnce() -> Result<T>,
    ) -> Option<Result<T>> {
        if self.has_failed() {
            return None;
        }
        match work() {
            Ok(v) => Some(Ok(v)),
            Err(e @ crate::Error::Gpu(_)) => {
                self.fail(what, e);
                None
            }
            Err(e) => Some(Err(e)),
        }
    }

    /// The sweeps (or, without `decide`, the anchor half of one) on the device, where the
    /// inverses are kept, they fit this problem and no anchor is near the surface.
    fn sweep_on_device(
        &self,
        problem: &SweepProblem,
        x: &mut [f64],
        fa: &mut [DVec3],
        decide: Option<&mut dyn FnMut(f64, f64) -> Result<bool>>,
    ) -> Option<Result<()>> {
        if self.has_failed() {
            return None;
        }
        let sweep = self.sweep.as_ref()?;
        let kept = self.operators.lock().unwrap_or_else(|e| e.into_inner());
        let ops = kept.as_ref()?;
        if !DeviceSweep::matches(ops, problem, x) {
            return None;
        }
        // The near-field corrections at the anchors are the host's: sweep there while an
        // anchor is near the surface.
        let mut near = Vec::new();
        for &a in problem.anchors {
            problem.surface.near_elements(a, &mut near);
            if !near.is_empty() {
                return None;
            }
        }
        self.on_device_or_err("coupling sweeps", || {
            sweep.run(
                &self.device,
                &self.point_sums,
                &self.far_forces,
                ops,
                problem,
                x,
                fa,
                decide,
            )
        })
    }

    /// The far rule of every element at every target, on the device: the nodal density goes
    /// up, the far-rule forces are made there (shaders/point_sums_far.wgsl).
    fn surface_far(
        &self,
        targets: &[DVec3],
        surface: &Surface,
        density: &[DVec3],
        epsilon: f64,
        viscosity: f64,
        out: &mut [DVec3],
    ) -> Result<()> {
        self.point_sums
            .run(
                &self.device,
                targets,
                surface.far_points.as_flattened(),
                Forces::FarRule {
                    expand: &self.far_forces,
                    surface,
                    density,
                },
                epsilon,
                prefactor(viscosity),
                out,
            )
            .map(|_| ())
    }
}

impl Evaluator for GpuEvaluator {
    fn name(&self) -> String {
        let a = &self.device.adapter;
        format!(
            "gpu ({}, {}, {}, {}){}",
            a.name,
            a.device_type,
            a.backend,
            self.device.precision.name(),
            if self.has_failed() {
                " — failed, running on the CPU"
            } else {
                ""
            }
        )
    }

    fn precision(&self) -> &'static str {
        if self.has_failed() {
            "f64"
        } else {
            self.device.precision.name()
        }
    }

    fn transfers(&self) -> Option<super::Transfers> {
        Some(self.device.transfers())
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
        let done = self.on_device("point sums", || {
            self.point_sums.run(
                &self.device,
                targets,
                sources,
                Forces::Host(forces),
                epsilon,
                prefactor(viscosity),
                out,
            )
        });
        if done.is_some() {
            return;
        }
        self.cpu
            .point_velocities(targets, sources, forces, epsilon, viscosity, out)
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
        let far = self.on_device("surface sums", || {
            self.surface_far(targets, surface, density, epsilon, viscosity, out)
        });
        if far.is_none() {
            return self
                .cpu
                .surface_velocities(targets, surface, density, epsilon, viscosity, out);
        }
        let eps2 = epsilon * epsilon;
        let c = prefactor(viscosity);
        let shapes = far_shapes();
        // Only targets inside the surface's near bound have near elements (one distance
        // for every other target, as on the CPU path).
        out.par_iter_mut().zip(targets.par_iter()).for_each_init(
            || (Scratch::default(), Vec::new()),
            |(scratch, near), (u, &x)| {
                surface.near_elements(x, near);
                if near.is_empty() {
                    return;
                }
                let mut corr = DVec3::ZERO;
                for &e in near.iter() {
                    let el = &surface.mesh.elements[e];
                    let d: [DVec3; 6] = std::array::from_fn(|k| density[el[k]]);
                    corr += surface.element_velocity(x, e, &d, eps2, scratch);
                    let far = surface.far_forces(e, &d, &shapes);
                    for (p, f) in surface.far_points[e].iter().zip(&far) {
                        corr -= apply(x - *p, *f, eps2);
                    }
                }
                *u += corr * c;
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
        let pts: Vec<DVec3> = match targets {
            Targets::SurfaceNodes => surface.mesh.nodes.clone(),
            Targets::Points(p) => p.to_vec(),
        };
        let c = prefactor(viscosity);
        let far = self.on_device("block assembly", || {
            self.block
                .run(&self.device, &pts, surface, epsilon, c, out, ld)
        });
        if far.is_none() {
            return self
                .cpu
                .assemble(targets, surface, epsilon, viscosity, out, ld);
        }
        let eps2 = epsilon * epsilon;
        let nt = pts.len();
        out[..3 * nt * ld]
            .par_chunks_mut(3 * ld)
            .enumerate()
            .for_each_init(Scratch::default, |scratch, (i, rows)| {
                let x = pts[i];
                for (e, el) in surface.mesh.elements.iter().enumerate() {
                    let local = match targets {
                        Targets::SurfaceNodes => el.iter().position(|&k| k == i),
                        Targets::Points(_) => None,
                    };
                    if local.is_none() && !surface.is_near(x, e) {
                        continue;
                    }
                    let exact = surface.influence(x, e, local, eps2, scratch);
                    let far = surface.far_influence(x, e, eps2);
                    for (k, &n) in el.iter().enumerate() {
                        let t: [f64; 6] =
                            std::array::from_fn(|m| c * (exact[6 * k + m] - far[6 * k + m]));
                        let col = 3 * n;
                        let full = [[t[0], t[1], t[2]], [t[1], t[3], t[4]], [t[2], t[4], t[5]]];
                        for a in 0..3 {
                            for b in 0..3 {
                                rows[a * ld + col + b] += full[a][b];
                            }
                        }
                    }
                }
            });
    }

    fn device(&self) -> Option<&dyn DeviceCoupling> {
        Some(self)
    }
}

impl DeviceCoupling for GpuEvaluator {
    fn point_conjugate_gradients(
        &self,
        points: &[DVec3],
        epsilon: f64,
        viscosity: f64,
        b: &[DVec3],
        x: &mut [DVec3],
        tolerance: f64,
        max_iterations: usize,
    ) -> Option<Result<usize>> {
        if self.has_failed() {
            return None;
        }
        let cg = self.cg.as_ref()?;
        if !DeviceCg::fits(b.len()) {
            return None;
        }
        let batch = self.cg_batch.load(Ordering::Relaxed);
        let solved = self.on_device_or_err("conjugate gradients", || {
            cg.solve(
                &self.device,
                &self.point_sums,
                points,
                epsilon,
                prefactor(viscosity),
                b,
                x,
                tolerance,
                max_iterations,
                batch,
            )
        });
        if let Some(Ok(n)) = solved {
            self.cg_batch.store(n + 1, Ordering::Relaxed);
        }
        solved
    }

    fn iterates_on_hardware(&self) -> bool {
        self.cg.is_some() && self.device.adapter.hardware && !self.has_failed()
    }

    fn keep_coupling_operators(
        &self,
        swimmer_inverse: faer::MatRef<'_, f64>,
        anchor_inverse: faer::MatRef<'_, f64>,
    ) -> Result<bool> {
        if !self.sweeps_coupling() {
            return Ok(false);
        }
        let (Some(swimmer), Some(anchors)) = (
            DeviceMatrix::upload(&self.device, swimmer_inverse),
            DeviceMatrix::upload(&self.device, anchor_inverse),
        ) else {
            return Ok(false);
        };
        let mut kept = self.operators.lock().unwrap_or_else(|e| e.into_inner());
        *kept = Some(SweepOperators { swimmer, anchors });
        Ok(true)
    }

    fn sweeps_coupling(&self) -> bool {
        self.sweep.is_some() && !self.has_failed()
    }

    fn coupling_sweeps(
        &self,
        problem: &SweepProblem,
        x: &mut [f64],
        fa: &mut [DVec3],
        decide: &mut dyn FnMut(f64, f64) -> Result<bool>,
    ) -> Option<Result<()>> {
        self.sweep_on_device(problem, x, fa, Some(decide))
    }

    fn anchor_forces(
        &self,
        problem: &SweepProblem,
        traction: &[DVec3],
        fa: &mut [DVec3],
    ) -> Option<Result<()>> {
        let dim = self
            .operators
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .as_ref()?
            .swimmer
            .rows;
        // The tractions as the swimmer's unknowns (the rigid-body ones are not read).
        let mut x = vec![0.0; dim];
        for (k, t) in traction.iter().enumerate().take(dim / 3) {
            x[3 * k..3 * k + 3].copy_from_slice(&t.to_array());
        }
        self.sweep_on_device(problem, &mut x, fa, None)
    }

    fn keep_network(&self, network: &Network, anchors: &[usize]) -> Result<Option<KeptNetwork>> {
        if self.has_failed() || self.network.is_none() {
            return Ok(None);
        }
        Ok(
            DeviceNetwork::upload(&self.device, network, anchors).map(|kept| KeptNetwork {
                bytes: kept.bytes(),
                tables: Box::new(kept),
            }),
        )
    }

    fn network_velocities(
        &self,
        targets: &[DVec3],
        sources: &[DVec3],
        forces: &NetworkForces,
        anchor_force: Option<&[DVec3]>,
        epsilon: f64,
        viscosity: f64,
        out: &mut [DVec3],
    ) -> Option<Result<DVec3>> {
        if self.has_failed() {
            return None;
        }
        let kernels = self.network.as_ref()?;
        let kept = forces.kept.tables.downcast_ref::<DeviceNetwork>()?;
        let fits = sources.len() == kept.nodes
            && forces.rest.len() == kept.links
            && forces.network.links.len() == kept.links
            && anchor_force.is_none_or(|f| f.len() == kept.anchors);
        if !fits {
            return None;
        }
        self.on_device("network forces", || {
            self.point_sums.run(
                &self.device,
                targets,
                sources,
                Forces::Network {
                    kernels,
                    kept,
                    inputs: forces,
                    anchor_force,
                },
                epsilon,
                prefactor(viscosity),
                out,
            )
        })
        .map(|total| Ok(total.expect("the network's sum returns Σ f_R")))
    }
}

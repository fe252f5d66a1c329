//! Conjugate gradients for the anchors' solve A x = b on the device (shaders/cg.wgsl), A the
//! regularized-Stokeslet matrix of points among themselves, applied by the point-sum kernel
//! bound to the iteration's own buffers. The vectors and scalars stay on the device: one
//! submission runs the start and a batch of iterations, and only the scalars and x come back
//! (O(N) bytes per solve instead of per iteration). f64 devices only: in f32 the iteration
//! could not reach the anchors' tolerance (1e-12), so f32 devices keep the host's iteration
//! with device sums.

use glam::DVec3;

use super::point_sums::{PointSums, SOURCES_PER_DISPATCH};
use super::{GpuDevice, Precision};
use crate::error::{Error, Result};

pub(crate) const SOURCE: &str = include_str!("../../../shaders/cg.wgsl");

/// Slots of the scalar buffer (shaders/cg.wgsl).
const S_RR: usize = 0;
const S_PAP: usize = 1;
const S_TARGET: usize = 2;
const S_DONE: usize = 3;
const S_ITERATIONS: usize = 4;
const S_BROKEN: usize = 5;
const SCALARS: usize = 8;

pub(crate) struct DeviceCg {
    layout: wgpu::BindGroupLayout,
    start: wgpu::ComputePipeline,
    start_norm: wgpu::ComputePipeline,
    curvature: wgpu::ComputePipeline,
    advance: wgpu::ComputePipeline,
    residual: wgpu::ComputePipeline,
    direction: wgpu::ComputePipeline,
}

fn storage_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: false },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

impl DeviceCg {
    /// The kernels, on an f64 device (None on an f32 one).
    pub fn new(dev: &GpuDevice) -> Option<Self> {
        if dev.precision != Precision::F64 {
            return None;
        }
        let mut entries = vec![wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }];
        entries.extend((1..=6).map(storage_entry));
        let layout = dev
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("cg"),
                entries: &entries,
            });
        let pipeline_layout = dev
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("cg"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
        let text = dev.precision.shader(SOURCE);
        let module = dev
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("cg"),
                source: wgpu::ShaderSource::Wgsl(text.into()),
            });
        let pipeline = |entry: &str| {
            dev.device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(entry),
                    layout: Some(&pipeline_layout),
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    cache: None,
                })
        };
        Some(DeviceCg {
            start: pipeline("start"),
            start_norm: pipeline("start_norm"),
            curvature: pipeline("curvature"),
            advance: pipeline("advance"),
            residual: pipeline("residual"),
            direction: pipeline("direction"),
            layout,
        })
    }

    /// Whether a solve of `n` unknowns fits (the sums of one product in one dispatch).
    pub(crate) fn fits(n: usize) -> bool {
        (1..=SOURCES_PER_DISPATCH).contains(&n)
    }

    /// Solve A x = b (A: the point sums among `points` at ε = `epsilon`, scaled by `scale`;
    /// as many points as unknowns, [`DeviceCg::fits`]) from the starting `x` until
    /// |b − A x| ≤ tolerance·|b|, as the host's `conjugate_gradients` does; `batch`
    /// iterations are encoded per submission. Returns the iterations made.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &self,
        dev: &GpuDevice,
        sums: &PointSums,
        points: &[DVec3],
        epsilon: f64,
        scale: f64,
        b: &[DVec3],
        x: &mut [DVec3],
        tolerance: f64,
        max_iterations: usize,
        batch: usize,
    ) -> Result<usize> {
        if dev.is_lost() {
            return Err(Error::Gpu("the GPU device is lost".into()));
        }
        let n = b.len();
        assert!(Self::fits(n) && points.len() == n && x.len() == n);
        let bnorm = b.iter().map(|v| v.length_squared()).sum::<f64>().sqrt();
        if bnorm == 0.0 {
            x.iter_mut().for_each(|v| *v = DVec3::ZERO);
            return Ok(0);
        }
        let p = dev.precision;
        let vec_bytes = (4 * n * p.size()) as u64;
        let positions = dev.resident(&p.packed(points));
        let bbuf = dev.storage(&p.packed(b));
        let xbuf = dev.storage(&p.packed(x));
        let (rbuf, pbuf, apbuf) = (
            dev.output(vec_bytes),
            dev.output(vec_bytes),
            dev.output(vec_bytes),
        );
        let mut scalars = [0.0; SCALARS];
        scalars[S_TARGET] = tolerance * bnorm;
        let sbuf = dev.storage(&p.bytes(&scalars));
        let mut cg_params = Vec::new();
        cg_params.extend_from_slice(&(n as u32).to_le_bytes());
        cg_params.extend_from_slice(&[0u8; 12]);
        let cg_ubuf = dev.uniform(&cg_params);
        let sums_ubuf = dev.uniform(&super::point_sums::point_params(
            p,
            n as u32,
            n as u32,
            false,
            epsilon * epsilon,
            scale,
        ));
        let sums_layout = sums.pipeline().get_bind_group_layout(0);
        // A x into ap (the start), A p into ap (each iteration).
        let ax = dev.bind_group(
            &sums_layout,
            &[&sums_ubuf, &positions, &positions, &xbuf, &apbuf],
        );
        let apg = dev.bind_group(
            &sums_layout,
            &[&sums_ubuf, &positions, &positions, &pbuf, &apbuf],
        );
        let cg = dev.bind_group(
            &self.layout,
            &[&cg_ubuf, &bbuf, &xbuf, &rbuf, &pbuf, &apbuf, &sbuf],
        );
        // The point sums' workgroup (WG), and the vector kernels' (WG_WIDE).
        let sums_groups = (n as u32).div_ceil(dev.params.workgroup);
        let vec_groups = (n as u32).div_ceil(dev.params.wide);
        let mut first = true;
        let mut made = 0;
        loop {
            // Never past the limit: the host's iteration stops there too.
            let iterations_now = batch.max(1).min(max_iterations - made);
            let mut enc = dev.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("cg"),
                    timestamp_writes: None,
                });
                if first {
                    pass.set_pipeline(sums.pipeline());
                    pass.set_bind_group(0, &ax, &[]);
                    pass.dispatch_workgroups(sums_groups, 1, 1);
                    pass.set_bind_group(0, &cg, &[]);
                    pass.set_pipeline(&self.start);
                    pass.dispatch_workgroups(vec_groups, 1, 1);
                    pass.set_pipeline(&self.start_norm);
                    pass.dispatch_workgroups(1, 1, 1);
                }
                for _ in 0..iterations_now {
                    pass.set_pipeline(sums.pipeline());
                    pass.set_bind_group(0, &apg, &[]);
                    pass.dispatch_workgroups(sums_groups, 1, 1);
                    pass.set_bind_group(0, &cg, &[]);
                    pass.set_pipeline(&self.curvature);
                    pass.dispatch_workgroups(1, 1, 1);
                    pass.set_pipeline(&self.advance);
                    pass.dispatch_workgroups(vec_groups, 1, 1);
                    pass.set_pipeline(&self.residual);
                    pass.dispatch_workgroups(1, 1, 1);
                    pass.set_pipeline(&self.direction);
                    pass.dispatch_workgroups(vec_groups, 1, 1);
                }
            }
            first = false;
            let s_bytes = (SCALARS * p.size()) as u64;
            let back =
                dev.submit_and_read(enc, &[(sbuf.buffer(), s_bytes), (xbuf.buffer(), vec_bytes)])?;
            let s = p.values(&back[0]);
            let iterations = s[S_ITERATIONS] as usize;
            made = iterations;
            if s[S_BROKEN] != 0.0 {
                return Err(Error::Solve(format!(
                    "the anchor solve (conjugate gradients) broke down at iteration {}: pᵀAp = {:e}",
                    iterations + 1,
                    s[S_PAP]
                )));
            }
            if s[S_DONE] != 0.0 {
                let v = p.values(&back[1]);
                for (k, xk) in x.iter_mut().enumerate() {
                    *xk = DVec3::new(v[4 * k], v[4 * k + 1], v[4 * k + 2]);
                }
                return Ok(iterations);
            }
            if !s[S_RR].is_finite() {
                return Err(Error::Solve(
                    "the anchor solve (conjugate gradients) produced numbers that are not finite"
                        .into(),
                ));
            }
            if iterations >= max_iterations || iterations_now == 0 {
                return Err(Error::Solve(format!(
                    "the anchor solve (conjugate gradients) did not reach the relative residual {tolerance:.1e} in {max_iterations} iterations ({:.2e}); raise run.coupling.anchor_max_iterations or use run.coupling.anchor_solver = \"dense\"",
                    s[S_RR].sqrt() / bnorm
                )));
            }
        }
    }
}

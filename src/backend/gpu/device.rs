//! An opened device: its queue and limits, kernels compiled into pipelines, bind groups,
//! dispatches in one submission with their read-back, and the host↔device traffic counted.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use super::adapter::AdapterSummary;
use super::pool::{Bindable, Pass, Resident, Slot};
use super::precision::{GpuParams, Precision};
use crate::error::{Error, Result};

/// An opened device with its kernels.
pub struct GpuDevice {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: AdapterSummary,
    pub precision: Precision,
    /// The kernels' sizes (the prelude's WG, WG_WIDE).
    pub params: GpuParams,
    pub limits: wgpu::Limits,
    pub(super) lost: Arc<AtomicBool>,
    /// Buffers kept for reuse (usage, buffer): a call takes what it needs and gives it back,
    /// so that a run does not create device buffers at every evaluation.
    pub(super) pool: std::sync::Mutex<Vec<(wgpu::BufferUsages, wgpu::Buffer)>>,
    /// Uploads kept on the device by their content (see [`GpuDevice::resident`]), with the
    /// clock of their last use.
    pub(super) resident: std::sync::Mutex<(u64, Vec<Resident>)>,
    /// Host↔device traffic since the device was opened (counted by the code, not measured).
    pub(super) bytes_up: std::sync::atomic::AtomicU64,
    pub(super) bytes_down: std::sync::atomic::AtomicU64,
    pub(super) submissions: std::sync::atomic::AtomicU64,
    pub(super) kept_uploads: std::sync::atomic::AtomicU64,
}

/// Host↔device traffic of a GPU evaluator: bytes written to the device (buffer uploads,
/// padding included), bytes read back, command submissions, and how many of the uploads were
/// of positions kept on the device (a new array of them; each repeat is found instead).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Transfers {
    pub bytes_up: u64,
    pub bytes_down: u64,
    pub submissions: u64,
    pub kept_uploads: u64,
}

impl std::ops::Sub for Transfers {
    type Output = Transfers;
    fn sub(self, o: Transfers) -> Transfers {
        Transfers {
            bytes_up: self.bytes_up - o.bytes_up,
            bytes_down: self.bytes_down - o.bytes_down,
            submissions: self.submissions - o.submissions,
            kept_uploads: self.kept_uploads - o.kept_uploads,
        }
    }
}

impl GpuDevice {
    /// Open `adapter` in the requested precision (None: f64 when offered, else f32).
    pub fn open(
        adapter: &wgpu::Adapter,
        summary: AdapterSummary,
        precision: Option<Precision>,
    ) -> Result<Self> {
        Self::open_with(adapter, summary, precision, GpuParams::default())
    }

    /// [`GpuDevice::open`] with the kernels' sizes `params` (tests shrink them so that every
    /// loop over tiles and every reduction runs many times on small inputs).
    pub fn open_with(
        adapter: &wgpu::Adapter,
        summary: AdapterSummary,
        precision: Option<Precision>,
        params: GpuParams,
    ) -> Result<Self> {
        if !params.valid() {
            return Err(Error::invalid(
                "GpuParams",
                format!(
                    "workgroup {} and wide {}: expected powers of two from 2 to 256",
                    params.workgroup, params.wide
                ),
            ));
        }
        let precision = match precision {
            Some(Precision::F64) if !summary.shader_f64 => {
                return Err(Error::invalid(
                    "precision",
                    format!(
                        "f64 was asked for, but the adapter {} has no SHADER_F64",
                        summary.name
                    ),
                ))
            }
            Some(p) => p,
            None if summary.shader_f64 => Precision::F64,
            None => Precision::F32,
        };
        let mut features = wgpu::Features::empty();
        if precision == Precision::F64 {
            features |= wgpu::Features::SHADER_F64;
        }
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("swimnet"),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| Error::Gpu(format!("could not open the GPU {}: {e}", summary.name)))?;
        let lost = Arc::new(AtomicBool::new(false));
        let flag = lost.clone();
        device.set_device_lost_callback(move |_, msg| {
            flag.store(true, Ordering::SeqCst);
            eprintln!("swimnet: the GPU device was lost ({msg})");
        });
        Ok(GpuDevice {
            device,
            queue,
            adapter: summary,
            precision,
            params,
            limits,
            lost,
            pool: std::sync::Mutex::new(Vec::new()),
            resident: std::sync::Mutex::new((0, Vec::new())),
            bytes_up: Default::default(),
            bytes_down: Default::default(),
            submissions: Default::default(),
            kept_uploads: Default::default(),
        })
    }

    /// The traffic so far.
    pub fn transfers(&self) -> Transfers {
        Transfers {
            bytes_up: self.bytes_up.load(Ordering::Relaxed),
            bytes_down: self.bytes_down.load(Ordering::Relaxed),
            submissions: self.submissions.load(Ordering::Relaxed),
            kept_uploads: self.kept_uploads.load(Ordering::Relaxed),
        }
    }

    pub(crate) fn is_lost(&self) -> bool {
        self.lost.load(Ordering::SeqCst)
    }

    /// The largest storage binding, in bytes (also bounded by the largest buffer).
    pub(crate) fn max_binding(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
    }

    pub(crate) fn pipeline(&self, label: &str, source: &str) -> wgpu::ComputePipeline {
        let text = self.precision.shader_with(source, &self.params);
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(text.into()),
            });
        self.device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: None,
                module: &module,
                entry_point: Some("main"),
                compilation_options: Default::default(),
                cache: None,
            })
    }

    /// One dispatch of `pipeline` with `buffers` bound in order, then `out_size` bytes of
    /// `out` read back (one submission).
    pub fn run(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&dyn Bindable],
        workgroups: (u32, u32),
        out: &Slot,
        out_size: u64,
    ) -> Result<Vec<u8>> {
        self.run_passes(&[(pipeline, buffers, workgroups)], out, out_size)
    }

    /// Several dispatches, in order, each with its kernel and bindings, in one submission;
    /// then `out_size` bytes of `out` read back.
    pub(crate) fn run_passes(&self, passes: &[Pass], out: &Slot, out_size: u64) -> Result<Vec<u8>> {
        let mut data = self.run_passes_reading(passes, &[(out, out_size)])?;
        Ok(data.pop().expect("one read-back"))
    }

    /// Several dispatches, in order, in one submission; then the first bytes of each of
    /// `reads` read back (in that order).
    pub(crate) fn run_passes_reading(
        &self,
        passes: &[Pass],
        reads: &[(&Slot, u64)],
    ) -> Result<Vec<Vec<u8>>> {
        if self.is_lost() {
            return Err(Error::Gpu("the GPU device is lost".into()));
        }
        let groups: Vec<(&wgpu::ComputePipeline, wgpu::BindGroup, (u32, u32))> = passes
            .iter()
            .map(|(pipeline, buffers, workgroups)| {
                let layout = pipeline.get_bind_group_layout(0);
                (*pipeline, self.bind_group(&layout, buffers), *workgroups)
            })
            .collect();
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: None,
                timestamp_writes: None,
            });
            for (pipeline, group, workgroups) in &groups {
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, group, &[]);
                pass.dispatch_workgroups(workgroups.0, workgroups.1, 1);
            }
        }
        let reads: Vec<(&wgpu::Buffer, u64)> =
            reads.iter().map(|(s, size)| (s.buffer(), *size)).collect();
        self.submit_and_read(enc, &reads)
    }

    /// A bind group of `layout` with `buffers` bound in order (each at its size in use).
    pub(crate) fn bind_group(
        &self,
        layout: &wgpu::BindGroupLayout,
        buffers: &[&dyn Bindable],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(k, b)| {
                let (buffer, offset, size) = b.binding();
                wgpu::BindGroupEntry {
                    binding: k as u32,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer,
                        offset,
                        size: std::num::NonZeroU64::new(size),
                    }),
                }
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout,
            entries: &entries,
        })
    }

    /// Submit `enc` (one submission), after copying the first `size` bytes of each buffer in
    /// `reads` to a staging buffer; wait, and return those bytes.
    pub(crate) fn submit_and_read(
        &self,
        mut enc: wgpu::CommandEncoder,
        reads: &[(&wgpu::Buffer, u64)],
    ) -> Result<Vec<Vec<u8>>> {
        let padded: Vec<u64> = reads
            .iter()
            .map(|(_, size)| size.max(&16).div_ceil(16) * 16)
            .collect();
        let total: u64 = padded.iter().sum();
        let staging_slot = self.take(
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            total,
        );
        let staging = staging_slot.buffer();
        let mut offset = 0;
        for ((buffer, _), &len) in reads.iter().zip(&padded) {
            enc.copy_buffer_to_buffer(buffer, 0, staging, offset, len.min(buffer.size()));
            offset += len;
        }
        self.queue.submit(Some(enc.finish()));
        self.submissions.fetch_add(1, Ordering::Relaxed);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(format!("GPU wait failed: {e}")))?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(Error::Gpu(format!("GPU read-back failed: {e}"))),
            Err(_) => return Err(Error::Gpu("GPU read-back never completed".into())),
        }
        let mut out = Vec::with_capacity(reads.len());
        let mut offset = 0;
        {
            let view = staging
                .get_mapped_range(..)
                .map_err(|e| Error::Gpu(format!("GPU read-back failed: {e:?}")))?;
            for ((_, size), &len) in reads.iter().zip(&padded) {
                out.push(view[offset as usize..(offset + size) as usize].to_vec());
                self.bytes_down.fetch_add(*size, Ordering::Relaxed);
                offset += len;
            }
        }
        staging.unmap();
        if self.is_lost() {
            return Err(Error::Gpu(
                "the GPU device was lost during the computation".into(),
            ));
        }
        Ok(out)
    }
}

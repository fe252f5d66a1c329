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

pub mod block;
pub mod cg;
pub mod network;
pub mod point_sums;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use glam::DVec3;

use crate::error::{Error, Result};

/// The prelude of every kernel (see [`Precision::shader`]).
pub const PRELUDE: &str = include_str!("../../../shaders/common/stokeslet.wgsl");

/// Floating-point precision of the kernels.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    F32,
    F64,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
    pub fn size(self) -> usize {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }
    /// A kernel's full text: the shared prelude (shaders/common/stokeslet.wgsl: the scalar
    /// type `real`, aliased to this precision, and the regularized Stokeslet) before the
    /// kernel's own `source`.
    pub fn shader(self, source: &str) -> String {
        let prelude = match self {
            Precision::F32 => PRELUDE.to_string(),
            Precision::F64 => PRELUDE.replacen("alias real = f32;", "alias real = f64;", 1),
        };
        format!("{prelude}\n{source}")
    }
    pub fn bytes(self, v: &[f64]) -> Vec<u8> {
        match self {
            Precision::F32 => v.iter().flat_map(|x| (*x as f32).to_le_bytes()).collect(),
            Precision::F64 => bytemuck::cast_slice(v).to_vec(),
        }
    }
    /// Points or vectors as the kernels read them: 4 values each (x, y, z, 0).
    pub(crate) fn packed(self, v: &[DVec3]) -> Vec<u8> {
        let mut out = Vec::with_capacity(4 * self.size() * v.len());
        for q in v {
            for c in [q.x, q.y, q.z, 0.0] {
                match self {
                    Precision::F32 => out.extend_from_slice(&(c as f32).to_le_bytes()),
                    Precision::F64 => out.extend_from_slice(&c.to_le_bytes()),
                }
            }
        }
        out
    }
    pub fn values(self, b: &[u8]) -> Vec<f64> {
        match self {
            Precision::F32 => b
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64)
                .collect(),
            // The read-back buffer has no alignment guarantee: copy out unaligned.
            Precision::F64 => bytemuck::pod_collect_to_vec(b),
        }
    }
}

/// What `swimnet info` shows of an adapter.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub device_type: String,
    pub backend: String,
    pub driver: String,
    pub shader_f64: bool,
    pub hardware: bool,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroups_per_dimension: u32,
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

fn is_hardware(t: wgpu::DeviceType) -> bool {
    matches!(
        t,
        wgpu::DeviceType::DiscreteGpu
            | wgpu::DeviceType::IntegratedGpu
            | wgpu::DeviceType::VirtualGpu
    )
}

fn summary(a: &wgpu::Adapter) -> AdapterSummary {
    let i = a.get_info();
    let l = a.limits();
    AdapterSummary {
        name: i.name.clone(),
        device_type: format!("{:?}", i.device_type),
        backend: format!("{:?}", i.backend),
        driver: format!("{} {}", i.driver, i.driver_info).trim().to_string(),
        shader_f64: a.features().contains(wgpu::Features::SHADER_F64),
        hardware: is_hardware(i.device_type),
        max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
        max_buffer_size: l.max_buffer_size,
        max_compute_workgroups_per_dimension: l.max_compute_workgroups_per_dimension,
    }
}

/// The adapters wgpu sees (compute-capable ones), best first: hardware before software.
pub fn adapters() -> Vec<(wgpu::Adapter, AdapterSummary)> {
    let inst = instance();
    let mut v: Vec<(wgpu::Adapter, AdapterSummary)> =
        pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()))
            .into_iter()
            .map(|a| {
                let s = summary(&a);
                (a, s)
            })
            .collect();
    v.sort_by_key(|(_, s)| {
        (
            !s.hardware,
            !matches!(s.device_type.as_str(), "DiscreteGpu"),
            !s.shader_f64,
        )
    });
    v
}

/// Which adapters a backend choice may take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    /// A hardware GPU only (`auto`: never a software adapter for speed).
    Hardware,
    /// The best adapter there is, software included (`gpu`).
    Any,
}

/// The adapter a choice would take.
pub fn choose(choice: Choice) -> Option<(wgpu::Adapter, AdapterSummary)> {
    adapters()
        .into_iter()
        .find(|(_, s)| choice == Choice::Any || s.hardware)
}

/// An opened device with its kernels.
pub struct GpuDevice {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: AdapterSummary,
    pub precision: Precision,
    pub limits: wgpu::Limits,
    lost: Arc<AtomicBool>,
    /// Buffers kept for reuse (usage, buffer): a call takes what it needs and gives it back,
    /// so that a run does not create device buffers at every evaluation.
    pool: std::sync::Mutex<Vec<(wgpu::BufferUsages, wgpu::Buffer)>>,
    /// Uploads kept on the device by their content (see [`GpuDevice::resident`]), with the
    /// clock of their last use.
    resident: std::sync::Mutex<(u64, Vec<Resident>)>,
    /// Host↔device traffic since the device was opened (counted by the code, not measured).
    bytes_up: std::sync::atomic::AtomicU64,
    bytes_down: std::sync::atomic::AtomicU64,
    submissions: std::sync::atomic::AtomicU64,
    kept_uploads: std::sync::atomic::AtomicU64,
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

/// Buffers, and bytes, kept in the pool at most (beyond that, returned buffers are freed).
const POOL_BUFFERS: usize = 32;
const POOL_BYTES: u64 = 512 << 20;

/// Resident uploads kept at most, and their bytes (the least recently used go first). One
/// right-hand side uses about ten (the node positions, the known sums' targets, the anchors,
/// the free nodes, the swimmer's nodes and far-rule points, the element tables): with 8 the
/// consistent reading evicted constant ones at every evaluation (tests/gpu_parity.rs counts
/// the uploads).
const RESIDENT_ENTRIES: usize = 16;
const RESIDENT_BYTES: u64 = 1 << 30;

/// An upload kept on the device: its bytes (padded), a host copy to recognise them by, and
/// the clock of its last use.
struct Resident {
    bytes: Vec<u8>,
    buffer: wgpu::Buffer,
    used: u64,
}

/// Something a kernel binds: a buffer, the offset and the size of the part in use.
pub trait Bindable {
    fn binding(&self) -> (&wgpu::Buffer, u64, u64);
}

impl Bindable for Slot<'_> {
    fn binding(&self) -> (&wgpu::Buffer, u64, u64) {
        (self.buffer(), 0, self.size)
    }
}

/// One dispatch: the kernel, the buffers bound in order and the workgroups.
pub type Pass<'a, 'b> = (
    &'a wgpu::ComputePipeline,
    &'a [&'b dyn Bindable],
    (u32, u32),
);

/// A part of a pool buffer (from `offset`, `size` bytes; the offset a multiple of the
/// device's storage offset alignment, which the caller keeps).
pub struct SlotPart<'a> {
    pub slot: &'a Slot<'a>,
    pub offset: u64,
    pub size: u64,
}

impl Bindable for SlotPart<'_> {
    fn binding(&self) -> (&wgpu::Buffer, u64, u64) {
        (self.slot.buffer(), self.offset, self.size)
    }
}

/// A read-only storage buffer whose contents were uploaded once and are kept on the device
/// while the same bytes keep being asked for ([`GpuDevice::resident`]).
pub struct Kept {
    buffer: wgpu::Buffer,
    offset: u64,
    pub size: u64,
}

impl Kept {
    /// `size` bytes of it from `offset` (a multiple of the device's storage offset
    /// alignment, which the caller keeps).
    pub fn part(&self, offset: u64, size: u64) -> Kept {
        assert!(
            offset + size <= self.offset + self.size,
            "a part inside the buffer"
        );
        Kept {
            buffer: self.buffer.clone(),
            offset: self.offset + offset,
            size,
        }
    }
}

impl Bindable for Kept {
    fn binding(&self) -> (&wgpu::Buffer, u64, u64) {
        (&self.buffer, self.offset, self.size)
    }
}

/// A buffer taken from the device's pool, with the size in use (bound exactly); it goes back
/// to the pool when dropped.
pub struct Slot<'a> {
    dev: &'a GpuDevice,
    usage: wgpu::BufferUsages,
    buffer: Option<wgpu::Buffer>,
    pub size: u64,
}

impl Slot<'_> {
    pub fn buffer(&self) -> &wgpu::Buffer {
        self.buffer.as_ref().expect("a live slot has its buffer")
    }
}

impl Drop for Slot<'_> {
    fn drop(&mut self) {
        if let (Some(b), Ok(mut pool)) = (self.buffer.take(), self.dev.pool.lock()) {
            let held: u64 = pool.iter().map(|(_, b)| b.size()).sum();
            if pool.len() < POOL_BUFFERS && held + b.size() <= POOL_BYTES {
                pool.push((self.usage, b));
            }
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

    /// A buffer with `usage` of at least `size` bytes: the smallest fitting one from the pool,
    /// else a new one (capacity rounded up to a power of two, at least 256 bytes, at most the
    /// device's largest buffer).
    fn take(&self, usage: wgpu::BufferUsages, size: u64) -> Slot<'_> {
        let size = size.max(16).div_ceil(16) * 16;
        let found = self.pool.lock().ok().and_then(|mut pool| {
            let best = pool
                .iter()
                .enumerate()
                .filter(|(_, (u, b))| *u == usage && b.size() >= size)
                .min_by_key(|(_, (_, b))| b.size())
                .map(|(k, _)| k)?;
            Some(pool.swap_remove(best).1)
        });
        let buffer = found.unwrap_or_else(|| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("swimnet"),
                size: size
                    .next_power_of_two()
                    .max(256)
                    .min(self.limits.max_buffer_size.max(size)),
                usage,
                mapped_at_creation: false,
            })
        });
        Slot {
            dev: self,
            usage,
            buffer: Some(buffer),
            size,
        }
    }

    /// A buffer holding `bytes` (padded with zeros to a multiple of 16).
    fn filled(&self, usage: wgpu::BufferUsages, bytes: &[u8]) -> Slot<'_> {
        let slot = self.take(usage | wgpu::BufferUsages::COPY_DST, bytes.len() as u64);
        let mut padded = bytes.to_vec();
        padded.resize(slot.size as usize, 0);
        self.queue.write_buffer(slot.buffer(), 0, &padded);
        self.bytes_up
            .fetch_add(padded.len() as u64, Ordering::Relaxed);
        slot
    }

    /// A read-only storage buffer holding `bytes` (padded with zeros to a multiple of 16),
    /// uploaded only if these exact bytes are not already on the device from an earlier
    /// call, alone or as the beginning of a longer upload: positions that several sums of
    /// one evaluation share (the nodes, the anchors, the swimmer's nodes and its far-rule
    /// points) cross the bus once. Recognised by comparing the bytes with a host copy, so
    /// it is exact; a new buffer per upload (never one that a handle taken earlier may still
    /// bind), the least recently used dropped beyond [`RESIDENT_ENTRIES`] or
    /// [`RESIDENT_BYTES`].
    pub(crate) fn resident(&self, bytes: &[u8]) -> Kept {
        let size = (bytes.len() as u64).max(16).div_ceil(16) * 16;
        let mut guard = self.resident.lock().unwrap_or_else(|e| e.into_inner());
        let (clock, kept) = &mut *guard;
        *clock += 1;
        // The same bytes, or the beginning of a longer upload (the nodes as sources are
        // the beginning of the targets of the known sums); the padding is never read.
        if let Some(r) = kept
            .iter_mut()
            .find(|r| r.bytes.get(..bytes.len()) == Some(bytes))
        {
            r.used = *clock;
            // r.bytes is padded to 16 too, so it holds `size` bytes.
            return Kept {
                buffer: r.buffer.clone(),
                offset: 0,
                size,
            };
        }
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("swimnet resident"),
            size,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut padded = bytes.to_vec();
        padded.resize(size as usize, 0);
        self.queue.write_buffer(&buffer, 0, &padded);
        self.bytes_up.fetch_add(size, Ordering::Relaxed);
        self.kept_uploads.fetch_add(1, Ordering::Relaxed);
        kept.push(Resident {
            bytes: padded,
            buffer: buffer.clone(),
            used: *clock,
        });
        loop {
            let held: u64 = kept.iter().map(|r| r.bytes.len() as u64).sum();
            if kept.len() <= 1 || (kept.len() <= RESIDENT_ENTRIES && held <= RESIDENT_BYTES) {
                break;
            }
            let oldest = (0..kept.len())
                .min_by_key(|&k| kept[k].used)
                .expect("not empty");
            kept.swap_remove(oldest);
        }
        Kept {
            buffer,
            offset: 0,
            size,
        }
    }

    /// A read-only storage buffer holding `bytes` (padded to 16) for the rest of the run,
    /// outside the pool and the kept uploads (the coupling's inverses, uploaded once).
    pub(crate) fn persistent(&self, bytes: &[u8]) -> Kept {
        let size = (bytes.len() as u64).max(16).div_ceil(16) * 16;
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("swimnet persistent"),
            size,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        self.queue.write_buffer(&buffer, 0, bytes);
        if size > bytes.len() as u64 {
            let pad = vec![0u8; (size - bytes.len() as u64) as usize];
            self.queue.write_buffer(&buffer, bytes.len() as u64, &pad);
        }
        self.bytes_up.fetch_add(size, Ordering::Relaxed);
        Kept {
            buffer,
            offset: 0,
            size,
        }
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
        let text = self.precision.shader(source);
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

    /// A read-only storage buffer holding `bytes` (from the pool).
    pub fn storage(&self, bytes: &[u8]) -> Slot<'_> {
        self.filled(
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            bytes,
        )
    }

    /// A uniform buffer holding `bytes` (from the pool).
    pub fn uniform(&self, bytes: &[u8]) -> Slot<'_> {
        self.filled(wgpu::BufferUsages::UNIFORM, bytes)
    }

    /// An output storage buffer of `size` bytes (from the pool; the kernels write every value
    /// that is read back).
    pub fn output(&self, size: u64) -> Slot<'_> {
        self.take(
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            size,
        )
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

/// Params uniform: two counts, then ε² and the scale in the kernel's precision.
pub fn params(p: Precision, a: u32, b: u32, eps2: f64, scale: f64) -> Vec<u8> {
    let mut v = Vec::new();
    v.extend_from_slice(&a.to_le_bytes());
    v.extend_from_slice(&b.to_le_bytes());
    v.extend_from_slice(&p.bytes(&[eps2, scale]));
    v
}

pub mod evaluator;
pub mod sweep;
pub use evaluator::GpuEvaluator;

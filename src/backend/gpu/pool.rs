//! Device buffers reused across evaluations: a pool of buffers taken and given back, uploads
//! kept on the device by their content (positions that several sums share cross the bus
//! once), persistent uploads for the run.

use std::sync::atomic::Ordering;

use super::device::GpuDevice;

/// Buffers, and bytes, kept in the pool at most (beyond that, returned buffers are freed).
const POOL_BUFFERS: usize = 32;
const POOL_BYTES: u64 = 512 << 20;

/// Resident uploads kept at most, and their bytes (the least recently used go first). One
/// right-hand side uses about ten (the node positions, the known sums' targets, the anchors,
/// the free nodes, the swimmer's nodes and far-rule points, the element tables): with 8 the
/// consistent reading evicted constant ones at every evaluation (tests/gpu_parity/point_sums.rs counts
/// the uploads).
const RESIDENT_ENTRIES: usize = 16;
const RESIDENT_BYTES: u64 = 1 << 30;

/// An upload kept on the device: its bytes (padded), a host copy to recognise them by, and
/// the clock of its last use.
pub(super) struct Resident {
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
    /// A buffer with `usage` of at least `size` bytes: the smallest fitting one from the pool,
    /// else a new one (capacity rounded up to a power of two, at least 256 bytes, at most the
    /// device's largest buffer).
    pub(super) fn take(&self, usage: wgpu::BufferUsages, size: u64) -> Slot<'_> {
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
    pub(super) fn filled(&self, usage: wgpu::BufferUsages, bytes: &[u8]) -> Slot<'_> {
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
}

//! The wgpu compute backend: WGSL kernels for the N×M Stokeslet sums, with the CPU keeping
//! the near-field quadrature (the same adaptive and Duffy rules as the CPU path), the
//! factorizations and the time stepping.
//!
//! - [`point_sums`]: velocities from point forces (also the far field of surface sums, whose
//!   far-rule points are point forces);
//! - [`block`]: far-field entries of BEM matrix blocks.
//!
//! Precision: f32 everywhere, f64 where the adapter offers `SHADER_F64` (selectable). The
//! kernels use only arithmetic and sqrt, which naga translates exactly in f64.
//! When the device is lost or a transfer fails mid-run, the evaluator says so once on stderr
//! and carries on with the CPU path.

pub mod block;
pub mod point_sums;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::{Error, Result};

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
    /// The shader text with `real` aliased to this precision.
    pub fn shader(self, source: &str) -> String {
        match self {
            Precision::F32 => source.to_string(),
            Precision::F64 => source.replacen("alias real = f32;", "alias real = f64;", 1),
        }
    }
    pub fn bytes(self, v: &[f64]) -> Vec<u8> {
        match self {
            Precision::F32 => v.iter().flat_map(|x| (*x as f32).to_le_bytes()).collect(),
            Precision::F64 => bytemuck::cast_slice(v).to_vec(),
        }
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
        .map_err(|e| Error::Solve(format!("could not open the GPU {}: {e}", summary.name)))?;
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
        })
    }

    pub fn is_lost(&self) -> bool {
        self.lost.load(Ordering::SeqCst)
    }

    /// The largest storage binding, in bytes (also bounded by the largest buffer).
    pub fn max_binding(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
    }

    pub fn pipeline(&self, label: &str, source: &str) -> wgpu::ComputePipeline {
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

    pub fn storage(&self, label: &str, bytes: &[u8]) -> wgpu::Buffer {
        use wgpu::util::DeviceExt;
        // wgpu refuses empty bindings: keep at least 16 bytes.
        let mut padded;
        let contents = if bytes.len() < 16 {
            padded = bytes.to_vec();
            padded.resize(16, 0);
            &padded[..]
        } else {
            bytes
        };
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            })
    }

    pub fn uniform(&self, bytes: &[u8]) -> wgpu::Buffer {
        use wgpu::util::DeviceExt;
        let mut b = bytes.to_vec();
        b.resize(b.len().div_ceil(16) * 16, 0);
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("params"),
                contents: &b,
                usage: wgpu::BufferUsages::UNIFORM,
            })
    }

    pub fn output(&self, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("output"),
            size: size.max(16),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        })
    }

    /// Bind `buffers` in order to group 0 of `pipeline`, dispatch, and read back `out`.
    pub fn run(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&wgpu::Buffer],
        workgroups: (u32, u32),
        out: &wgpu::Buffer,
        out_size: u64,
    ) -> Result<Vec<u8>> {
        if self.is_lost() {
            return Err(Error::Solve("the GPU device is lost".into()));
        }
        let layout = pipeline.get_bind_group_layout(0);
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(k, b)| wgpu::BindGroupEntry {
                binding: k as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &layout,
            entries: &entries,
        });
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("staging"),
            size: out_size.max(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: None,
                timestamp_writes: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &group, &[]);
            pass.dispatch_workgroups(workgroups.0, workgroups.1, 1);
        }
        enc.copy_buffer_to_buffer(out, 0, &staging, 0, out_size.max(16));
        self.queue.submit(Some(enc.finish()));
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Solve(format!("GPU wait failed: {e}")))?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(Error::Solve(format!("GPU read-back failed: {e}"))),
            Err(_) => return Err(Error::Solve("GPU read-back never completed".into())),
        }
        let data = staging
            .get_mapped_range(..out_size)
            .map_err(|e| Error::Solve(format!("GPU read-back failed: {e:?}")))?
            .to_vec();
        staging.unmap();
        if self.is_lost() {
            return Err(Error::Solve(
                "the GPU device was lost during the computation".into(),
            ));
        }
        Ok(data)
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
pub use evaluator::GpuEvaluator;

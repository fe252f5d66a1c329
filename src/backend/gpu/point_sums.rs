//! Wrapper of shaders/point_sums.wgsl: u_i = (1/8πμ) Σ_j S_ε(x_i − y_j) f_j, chunked over
//! targets and sources to respect the device's buffer and dispatch limits. Target and source
//! positions are uploaded as resident buffers (once while they repeat), forces each call.

use glam::DVec3;

use super::network::{DeviceNetwork, NetworkKernels};
use super::{Bindable, GpuDevice, Kept, Pass, Precision, Slot, SlotPart};
use crate::backend::NetworkForces;
use crate::error::Result;
use crate::surface::{far_shapes, Surface};

pub(crate) const SOURCE: &str = include_str!("../../../shaders/point_sums.wgsl");

/// Sources per dispatch at most; the dispatches of one call add into the same velocities
/// in one submission. Mesa's llvmpipe (lavapipe) ends any loop after 65 535 iterations of
/// one invocation (its loop limiter), which silently dropped every source past about the
/// 63 500th (the sources plus the tiles); real GPUs have no such limit.
pub const SOURCES_PER_DISPATCH: usize = 32_768;

/// Params uniform of the kernel: the two counts, whether to add to the velocities already
/// there (later source chunks), then ε² and the scale in the kernel's precision.
pub(super) fn point_params(
    p: Precision,
    a: u32,
    b: u32,
    accumulate: bool,
    eps2: f64,
    scale: f64,
) -> Vec<u8> {
    let mut v = Vec::new();
    v.extend_from_slice(&a.to_le_bytes());
    v.extend_from_slice(&b.to_le_bytes());
    v.extend_from_slice(&u32::from(accumulate).to_le_bytes());
    v.extend_from_slice(&0u32.to_le_bytes());
    v.extend_from_slice(&p.bytes(&[eps2, scale]));
    v
}

/// [0, n) in consecutive ranges of at most `size`.
pub(super) fn ranges(n: usize, size: usize) -> Vec<(usize, usize)> {
    (0..n)
        .step_by(size)
        .map(|a| (a, (a + size).min(n)))
        .collect()
}

/// Each source chunk's positions and forces, as parts of whole buffers (the chunks are whole
/// tiles of 64 points, so their offsets can be bound).
pub(super) fn source_parts<'a>(
    positions: &Kept,
    forces: &'a Slot<'a>,
    chunks: &[(usize, usize)],
    stride: u64,
) -> Vec<(Kept, SlotPart<'a>)> {
    chunks
        .iter()
        .map(|&(s0, s1)| {
            let (offset, size) = (s0 as u64 * stride, (s1 - s0) as u64 * stride);
            let part = SlotPart {
                slot: forces,
                offset,
                size,
            };
            (positions.part(offset, size), part)
        })
        .collect()
}

pub(crate) struct PointSums {
    pipeline: wgpu::ComputePipeline,
}

pub(crate) const FAR_SOURCE: &str = include_str!("../../../shaders/point_sums_far.wgsl");

/// Where the forces of a point sum come from.
#[derive(Clone, Copy)]
pub(crate) enum Forces<'a> {
    /// From the host, uploaded at each call.
    Host(&'a [DVec3]),
    /// The far rule's point forces of a nodal `density` on `surface`, made on the device
    /// (shaders/point_sums_far.wgsl) from the density: the sources must be the surface's
    /// far-rule points.
    FarRule {
        expand: &'a FarForces,
        surface: &'a Surface,
        density: &'a [DVec3],
    },
    /// The network's node forces made on the device from its tables and the sources'
    /// positions (src/backend/gpu/network.rs): the sources must be the network's nodes.
    Network {
        kernels: &'a NetworkKernels,
        kept: &'a DeviceNetwork,
        inputs: &'a NetworkForces<'a>,
        /// f_A added at the anchors.
        anchor_force: Option<&'a [DVec3]>,
    },
}

/// The kernel that makes far-rule forces from a nodal density.
pub(crate) struct FarForces {
    pipeline: wgpu::ComputePipeline,
}

/// The far-rule kernel with its params and tables for one surface (the tables kept on the
/// device), and its workgroups; the density and the forces are bound after them.
pub(crate) struct FarTables<'a> {
    pub pipeline: &'a wgpu::ComputePipeline,
    params: Slot<'a>,
    elements: Kept,
    weights: Kept,
    shapes: Kept,
    pub groups: u32,
}

impl FarTables<'_> {
    /// The bindings of one expansion of `density` into `forces`.
    pub(crate) fn bindings<'b>(
        &'b self,
        density: &'b dyn Bindable,
        forces: &'b dyn Bindable,
    ) -> [&'b dyn Bindable; 6] {
        [
            &self.params,
            &self.elements,
            &self.weights,
            &self.shapes,
            density,
            forces,
        ]
    }
}

/// One call's far-rule forces: the tables, the density, the output.
pub(crate) struct PreparedFar<'a> {
    tables: FarTables<'a>,
    density: Slot<'a>,
    pub forces: Slot<'a>,
}

impl FarForces {
    pub fn new(dev: &GpuDevice) -> Self {
        FarForces {
            pipeline: dev.pipeline("far_forces", FAR_SOURCE),
        }
    }

    /// The kernel and its tables for `surface`.
    pub fn tables<'a>(&'a self, dev: &'a GpuDevice, surface: &Surface) -> FarTables<'a> {
        let p = dev.precision;
        let ne = surface.mesh.elements.len();
        let elements: Vec<u32> = surface
            .mesh
            .elements
            .iter()
            .flat_map(|el| el.iter().map(|&n| n as u32))
            .collect();
        let weights: Vec<f64> = surface.far_weights.as_flattened().to_vec();
        let shapes: Vec<f64> = far_shapes().as_flattened().to_vec();
        let mut params = Vec::new();
        params.extend_from_slice(&(ne as u32).to_le_bytes());
        params.extend_from_slice(&[0u8; 12]);
        FarTables {
            pipeline: &self.pipeline,
            params: dev.uniform(&params),
            elements: dev.resident(bytemuck::cast_slice(&elements)),
            weights: dev.resident(&p.bytes(&weights)),
            shapes: dev.resident(&p.bytes(&shapes)),
            groups: (7 * ne).div_ceil(dev.params.workgroup as usize) as u32,
        }
    }

    /// The buffers of one expansion of `density` on `surface` (`bytes`: the forces' size).
    fn prepare<'a>(
        &'a self,
        dev: &'a GpuDevice,
        surface: &Surface,
        density: &[DVec3],
        bytes: u64,
    ) -> PreparedFar<'a> {
        PreparedFar {
            tables: self.tables(dev, surface),
            density: dev.storage(&dev.precision.packed(density)),
            forces: dev.output(bytes),
        }
    }
}

impl PointSums {
    pub fn new(dev: &GpuDevice) -> Self {
        PointSums {
            pipeline: dev.pipeline("point_sums", SOURCE),
        }
    }

    pub(super) fn pipeline(&self) -> &wgpu::ComputePipeline {
        &self.pipeline
    }

    /// Velocities at `targets` (overwrites `out`), scaled by `scale` = 1/(8πμ), of point
    /// forces at `sources` given by `forces`; with the network's forces, Σ f_R is returned.
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &self,
        dev: &GpuDevice,
        targets: &[DVec3],
        sources: &[DVec3],
        forces: Forces,
        epsilon: f64,
        scale: f64,
        out: &mut [DVec3],
    ) -> Result<Option<DVec3>> {
        match forces {
            Forces::Host(f) => assert_eq!(sources.len(), f.len(), "one force per source"),
            Forces::FarRule { surface, .. } => assert_eq!(
                sources.len(),
                7 * surface.mesh.elements.len(),
                "the far-rule points of the surface"
            ),
            Forces::Network { kept, .. } => {
                assert_eq!(sources.len(), kept.nodes, "the network's nodes")
            }
        }
        assert_eq!(targets.len(), out.len(), "one output per target");
        out.iter_mut().for_each(|u| *u = DVec3::ZERO);
        if (targets.is_empty() || sources.is_empty()) && !matches!(forces, Forces::Network { .. }) {
            return Ok(None);
        }
        let p = dev.precision;
        let max = dev.max_binding() as usize;
        // A multiple of 64 points (and so of any smaller tile), so that every chunk's part of
        // the positions' buffer starts at an offset the device can bind (1 or 2 KiB).
        let wg = dev.params.workgroup as usize;
        let align = wg.max(64);
        let src_chunk = (max / (4 * p.size())).clamp(align, SOURCES_PER_DISPATCH) / align * align;
        let tgt_chunk = (max / (4 * p.size()))
            .min(dev.limits.max_compute_workgroups_per_dimension as usize * wg)
            .max(wg);
        let stride = (4 * p.size()) as u64;
        let chunks = ranges(sources.len(), src_chunk);
        // The targets first: the sources' positions may be the beginning of their buffer
        // (then found there instead of sent again).
        let tchunks = ranges(targets.len(), tgt_chunk);
        let tbufs: Vec<Kept> = tchunks
            .iter()
            .map(|&(t0, t1)| dev.resident(&p.packed(&targets[t0..t1])))
            .collect();
        // The sources' positions and their forces once for every target chunk, each source
        // chunk binding its part (offsets of whole tiles: aligned). Far-rule forces are made
        // on the device from the density, in the first submission; they stay for the later.
        let yall = dev.resident(&p.packed(sources));
        let far = match forces {
            Forces::FarRule {
                expand,
                surface,
                density,
            } => Some(expand.prepare(dev, surface, density, sources.len() as u64 * stride)),
            _ => None,
        };
        let host = match forces {
            Forces::Host(f) => Some(dev.storage(&p.packed(f))),
            _ => None,
        };
        let network = match forces {
            Forces::Network {
                kernels,
                kept,
                inputs,
                anchor_force,
            } => Some(kernels.prepare(dev, kept, inputs, anchor_force, &yall)),
            _ => None,
        };
        let fslot = far
            .as_ref()
            .map(|f| &f.forces)
            .or(host.as_ref())
            .or(network.as_ref().map(|n| &n.forces))
            .expect("forces from the host, the far rule or the network");
        let network_passes = network.as_ref().map(|n| n.passes());
        // Without targets the network's forces are still made (for Σ f_R).
        if targets.is_empty() {
            let Some(((lk, lb, lg), (nk, nb, ng))) = &network_passes else {
                return Ok(None);
            };
            let net = network.as_ref().expect("prepared with its passes");
            let passes: [Pass; 2] = [(*lk, &lb[..], *lg), (*nk, &nb[..], *ng)];
            let size = net.partials.size;
            let bytes = dev.run_passes(&passes, &net.partials, size)?;
            return Ok(Some(net.total(p, &bytes)));
        }
        let parts = source_parts(&yall, fslot, &chunks, stride);
        let expand_bindings: Option<[&dyn Bindable; 6]> = far
            .as_ref()
            .map(|f| f.tables.bindings(&f.density, &f.forces));
        let mut total = None;
        for (&(t0, t1), tbuf) in tchunks.iter().zip(&tbufs) {
            let out_size = (4 * (t1 - t0) * p.size()) as u64;
            let obuf = dev.output(out_size);
            let uniforms: Vec<Slot> = chunks
                .iter()
                .enumerate()
                .map(|(k, &(s0, s1))| {
                    dev.uniform(&point_params(
                        p,
                        (t1 - t0) as u32,
                        (s1 - s0) as u32,
                        k > 0,
                        epsilon * epsilon,
                        scale,
                    ))
                })
                .collect();
            let bindings: Vec<[&dyn Bindable; 5]> = uniforms
                .iter()
                .zip(&parts)
                .map(|(u, (y, f))| [u as &dyn Bindable, tbuf, y, f, &obuf])
                .collect();
            let groups = (t1 - t0).div_ceil(wg) as u32;
            let mut passes: Vec<Pass> = Vec::with_capacity(bindings.len() + 2);
            if let (Some(b), Some(prepared), true) = (&expand_bindings, &far, t0 == 0) {
                passes.push((
                    prepared.tables.pipeline,
                    &b[..],
                    (prepared.tables.groups, 1),
                ));
            }
            let first_network = network_passes.as_ref().filter(|_| t0 == 0);
            if let Some(((lk, lb, lg), (nk, nb, ng))) = first_network {
                passes.push((*lk, &lb[..], *lg));
                passes.push((*nk, &nb[..], *ng));
            }
            passes.extend(
                bindings
                    .iter()
                    .map(|b| (&self.pipeline, &b[..], (groups, 1))),
            );
            let mut reads: Vec<(&Slot, u64)> = vec![(&obuf, out_size)];
            if let (Some(net), true) = (&network, first_network.is_some()) {
                reads.push((&net.partials, net.partials.size));
            }
            let mut data = dev.run_passes_reading(&passes, &reads)?;
            if data.len() > 1 {
                let net = network.as_ref().expect("read with its partials");
                total = Some(net.total(p, &data[1]));
            }
            let bytes = data.swap_remove(0);
            let v = p.values(&bytes);
            for (k, u) in out[t0..t1].iter_mut().enumerate() {
                *u = DVec3::new(v[4 * k], v[4 * k + 1], v[4 * k + 2]);
            }
        }
        Ok(total)
    }
}

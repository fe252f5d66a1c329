//! The network's node forces g + f_R made on the device (`run.network_forces`): the link
//! forces (shaders/network_links.wgsl), then per node their sum and the repulsion from the
//! body with a workgroup sum of f_R (shaders/network_nodes.wgsl), written where the point
//! sums read their forces, in the same submission as the first sum that uses them. The
//! positions are the sums' sources (the swimmer frame, centred on the body), already on the
//! device; the topology and ℓ0²E are uploaded once per run ([`DeviceNetwork`]), the links'
//! intact flags (a bit each) and the rest lengths by content (nothing crosses again while
//! they do not change: a Hookean network's rest lengths never do). Only the workgroups'
//! sums of f_R come back. f64 devices only: in f32 the link strains (|d|/ℓ − 1 ~ 10⁻³ of
//! positions ~10 μm) would keep three digits.

use glam::DVec3;
use rayon::prelude::*;

use super::{Bindable, GpuDevice, Kept, Slot};
use crate::backend::NetworkForces;
use crate::network::Network;

pub(crate) const LINKS_SOURCE: &str = include_str!("../../../shaders/network_links.wgsl");
pub(crate) const NODES_SOURCE: &str = include_str!("../../../shaders/network_nodes.wgsl");
/// An adjacency entry's top bit: the node is the link's j (its force counts with −).
const SIGN_BIT: u32 = 0x8000_0000;
const NO_ANCHOR: u32 = u32::MAX;

/// The two kernels.
pub(crate) struct NetworkKernels {
    links: wgpu::ComputePipeline,
    nodes: wgpu::ComputePipeline,
}

/// A network's tables on the device for a run: the links (i, j), the node → link adjacency,
/// ℓ0²E of every link and every node's anchor index.
pub(crate) struct DeviceNetwork {
    pub nodes: usize,
    pub links: usize,
    pub anchors: usize,
    topology: Kept,
    coefficient: Kept,
    slots: Kept,
    start_offset: u32,
    entry_offset: u32,
}

impl DeviceNetwork {
    /// Upload `network`'s tables (None where a table does not fit one binding or the links
    /// one dispatch, or the indices do not fit the sign bit).
    pub fn upload(dev: &GpuDevice, network: &Network, anchors: &[usize]) -> Option<Self> {
        let (n, nl) = (network.node_count(), network.links.len());
        let max = dev.max_binding();
        let groups = u64::from(dev.limits.max_compute_workgroups_per_dimension)
            * u64::from(dev.params.workgroup);
        let entries = 4 * nl + n + 1;
        if n == 0
            || nl as u64 >= u64::from(SIGN_BIT)
            || (4 * entries) as u64 > max
            || (32 * nl.max(n)) as u64 > max
            || nl.max(n) as u64 > groups
        {
            return None;
        }
        let l = &network.links;
        let mut topology: Vec<u32> = Vec::with_capacity(entries);
        for (&i, &j) in l.i.iter().zip(&l.j) {
            topology.extend([i, j]);
        }
        let start_offset = topology.len() as u32;
        let mut entry: Vec<u32> = Vec::with_capacity(2 * nl);
        for k in 0..n {
            topology.push(entry.len() as u32);
            entry.extend(network.node_links(k).map(|(link, s)| {
                if s < 0.0 {
                    link as u32 | SIGN_BIT
                } else {
                    link as u32
                }
            }));
        }
        topology.push(entry.len() as u32);
        let entry_offset = topology.len() as u32;
        topology.extend(entry);
        let coefficient: Vec<f64> = (0..nl)
            .map(|e| l.rest_length0[e] * l.rest_length0[e] * l.stiffness[e])
            .collect();
        let mut slots = vec![NO_ANCHOR; n];
        for (s, &a) in anchors.iter().enumerate() {
            slots[a] = s as u32;
        }
        let p = dev.precision;
        Some(DeviceNetwork {
            nodes: n,
            links: nl,
            anchors: anchors.len(),
            topology: dev.persistent(bytemuck::cast_slice(&topology)),
            coefficient: dev.persistent(&p.bytes(&coefficient)),
            slots: dev.persistent(bytemuck::cast_slice(&slots)),
            start_offset,
            entry_offset,
        })
    }

    /// The bytes kept on the device.
    pub fn bytes(&self) -> u64 {
        self.topology.size + self.coefficient.size + self.slots.size
    }
}

/// What the network's forces hold on an f64 device for `nodes` and `links`, before anything is
/// built (`swimnet info`): the tables of [`DeviceNetwork::upload`] (links and adjacency 4 u32
/// a link and one a node, ℓ0²E, the anchor slots) and one call's buffers of
/// [`NetworkKernels::prepare`] (link and node forces 4 reals each, the rest lengths, the
/// intact bits, the workgroups' sums).
pub fn estimated_bytes(nodes: f64, links: f64) -> f64 {
    let tables = 4.0 * (4.0 * links + nodes + 1.0) + 8.0 * links + 4.0 * nodes;
    let wg = f64::from(super::GpuParams::default().workgroup);
    let per_call = 32.0 * (links + nodes) + 8.0 * links + links / 8.0 + 32.0 * nodes / wg;
    tables + per_call
}

/// One call's buffers: the params, the per-call inputs, the link forces, the node forces
/// (bound by the point sums) and the workgroups' sums of f_R (read back).
pub(crate) struct PreparedNetwork<'a> {
    /// The kernels' workgroup (the device's WG).
    wg: usize,
    kernels: &'a NetworkKernels,
    kept: &'a DeviceNetwork,
    link_params: Slot<'a>,
    node_params: Slot<'a>,
    intact: Kept,
    rest: Kept,
    positions: Kept,
    anchor_force: Slot<'a>,
    link_force: Slot<'a>,
    pub forces: Slot<'a>,
    pub partials: Slot<'a>,
}

impl NetworkKernels {
    /// The kernels, on f64 devices only.
    pub fn new(dev: &GpuDevice) -> Option<Self> {
        (dev.precision == super::Precision::F64).then(|| NetworkKernels {
            links: dev.pipeline("network_links", LINKS_SOURCE),
            nodes: dev.pipeline("network_nodes", NODES_SOURCE),
        })
    }

    /// The buffers of one call: the forces of `inputs` at `positions` (the resident buffer
    /// of the sums' sources, 4 reals per node), f_A added at the anchors where given.
    pub fn prepare<'a>(
        &'a self,
        dev: &'a GpuDevice,
        kept: &'a DeviceNetwork,
        inputs: &NetworkForces,
        anchor_force: Option<&[DVec3]>,
        positions: &Kept,
    ) -> PreparedNetwork<'a> {
        let p = dev.precision;
        let (n, nl) = (kept.nodes, kept.links);
        // A bit per link, 32 links a word (in parallel: a pass over the links per call).
        let mut words = vec![0u32; nl.div_ceil(32).max(1)];
        words
            .par_iter_mut()
            .zip(inputs.network.links.intact.par_chunks(32))
            .for_each(|(w, chunk)| {
                *w = chunk
                    .iter()
                    .enumerate()
                    .fold(0, |a, (k, &alive)| a | (u32::from(alive) << k));
            });
        let mut link_params = Vec::new();
        link_params.extend_from_slice(&(nl as u32).to_le_bytes());
        link_params.extend_from_slice(&[0u8; 12]);
        let mut node_params = Vec::new();
        for v in [
            n as u32,
            u32::from(anchor_force.is_some()),
            kept.start_offset,
            kept.entry_offset,
        ] {
            node_params.extend_from_slice(&v.to_le_bytes());
        }
        node_params.extend_from_slice(&p.bytes(&[inputs.body_radius, inputs.decay_length]));
        let anchor_bytes = match anchor_force {
            Some(f) if !f.is_empty() => p.packed(f),
            _ => vec![0u8; 16],
        };
        let stride = 4 * p.size() as u64;
        PreparedNetwork {
            wg: dev.params.workgroup as usize,
            kernels: self,
            kept,
            link_params: dev.uniform(&link_params),
            node_params: dev.uniform(&node_params),
            intact: dev.resident(bytemuck::cast_slice(&words)),
            // The state's own bytes (the kernels are f64 only), compared and uploaded
            // without a copy.
            rest: dev.resident(bytemuck::cast_slice(inputs.rest)),
            positions: positions.part(0, n as u64 * stride),
            anchor_force: dev.storage(&anchor_bytes),
            link_force: dev.output(nl.max(1) as u64 * stride),
            forces: dev.output(n as u64 * stride),
            partials: dev.output(n.div_ceil(dev.params.workgroup as usize) as u64 * stride),
        }
    }
}

impl PreparedNetwork<'_> {
    /// The two dispatches' kernels, bindings and workgroups, in order.
    #[allow(clippy::type_complexity)]
    pub fn passes(
        &self,
    ) -> (
        (&wgpu::ComputePipeline, [&dyn Bindable; 7], (u32, u32)),
        (&wgpu::ComputePipeline, [&dyn Bindable; 8], (u32, u32)),
    ) {
        let (n, nl) = (self.kept.nodes, self.kept.links);
        (
            (
                &self.kernels.links,
                [
                    &self.link_params,
                    &self.kept.topology,
                    &self.kept.coefficient,
                    &self.intact,
                    &self.rest,
                    &self.positions,
                    &self.link_force,
                ],
                (nl.div_ceil(self.wg).max(1) as u32, 1),
            ),
            (
                &self.kernels.nodes,
                [
                    &self.node_params,
                    &self.kept.topology,
                    &self.link_force,
                    &self.positions,
                    &self.kept.slots,
                    &self.anchor_force,
                    &self.forces,
                    &self.partials,
                ],
                (n.div_ceil(self.wg) as u32, 1),
            ),
        )
    }

    /// Σ f_R from the workgroups' sums read back (added in order).
    pub fn total(&self, precision: super::Precision, bytes: &[u8]) -> DVec3 {
        let v = precision.values(bytes);
        v.chunks_exact(4)
            .map(|c| DVec3::new(c[0], c[1], c[2]))
            .fold(DVec3::ZERO, |a, b| a + b)
    }
}

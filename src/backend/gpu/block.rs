//! Wrapper of shaders/block.wgsl: far-field entries of a BEM block for all (target, node)
//! pairs, chunked over targets.

use glam::DVec3;

use super::{params, GpuDevice};
use crate::error::Result;
use crate::surface::{far_shapes, Surface};

pub(crate) const SOURCE: &str = include_str!("../../../shaders/block.wgsl");

pub(crate) struct Block {
    pipeline: wgpu::ComputePipeline,
}

/// Per node, the far-rule points of its elements with coefficient w_q J_q N_k(q).
pub(crate) fn node_points(surface: &Surface) -> (Vec<u32>, Vec<f64>) {
    let nn = surface.mesh.nodes.len();
    let shapes = far_shapes();
    let mut per_node: Vec<Vec<[f64; 4]>> = vec![Vec::new(); nn];
    for (e, el) in surface.mesh.elements.iter().enumerate() {
        for (k, &n) in el.iter().enumerate() {
            for q in 0..7 {
                let p = surface.far_points[e][q];
                per_node[n].push([p.x, p.y, p.z, surface.far_weights[e][q] * shapes[q][k]]);
            }
        }
    }
    let mut start = Vec::with_capacity(nn + 1);
    let mut pts = Vec::new();
    start.push(0u32);
    for v in per_node {
        for p in v {
            pts.extend_from_slice(&p);
        }
        start.push((pts.len() / 4) as u32);
    }
    (start, pts)
}

impl Block {
    pub fn new(dev: &GpuDevice) -> Self {
        Block {
            pipeline: dev.pipeline("block", SOURCE),
        }
    }

    /// Far-rule block entries for `targets` × all nodes, written row-major into `out` with
    /// leading dimension `ld` (rows 3 per target, columns 3 per node), scaled by `scale`.
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &self,
        dev: &GpuDevice,
        targets: &[DVec3],
        surface: &Surface,
        epsilon: f64,
        scale: f64,
        out: &mut [f64],
        ld: usize,
    ) -> Result<()> {
        let p = dev.precision;
        let nn = surface.mesh.nodes.len();
        let (start, pts) = node_points(surface);
        let sbuf = dev.storage(bytemuck::cast_slice(&start));
        let pbuf = dev.storage(&p.bytes(&pts));
        let row_bytes = 9 * nn * p.size();
        let max = dev.max_binding() as usize;
        let chunk = (max / row_bytes.max(1))
            .min(dev.limits.max_compute_workgroups_per_dimension as usize)
            .max(1);
        for t0 in (0..targets.len()).step_by(chunk) {
            let t1 = (t0 + chunk).min(targets.len());
            let tbuf = dev.storage(&p.packed(&targets[t0..t1]));
            let out_size = ((t1 - t0) * row_bytes) as u64;
            let obuf = dev.output(out_size);
            let ubuf = dev.uniform(&params(
                p,
                (t1 - t0) as u32,
                nn as u32,
                epsilon * epsilon,
                scale,
            ));
            let groups = (
                nn.div_ceil(dev.params.workgroup as usize) as u32,
                (t1 - t0) as u32,
            );
            let bytes = dev.run(
                &self.pipeline,
                &[&ubuf, &tbuf, &sbuf, &pbuf, &obuf],
                groups,
                &obuf,
                out_size,
            )?;
            let v = p.values(&bytes);
            for i in t0..t1 {
                for n in 0..nn {
                    let o = 9 * ((i - t0) * nn + n);
                    for a in 0..3 {
                        for b in 0..3 {
                            out[(3 * i + a) * ld + 3 * n + b] = v[o + 3 * a + b];
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

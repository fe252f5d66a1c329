//! Wrapper of shaders/point_sums.wgsl: u_i = (1/8πμ) Σ_j S_ε(x_i − y_j) f_j, chunked over
//! targets and sources to respect the device's buffer and dispatch limits. Target and source
//! positions are uploaded as resident buffers (once while they repeat), forces each call.

use glam::DVec3;

use super::{params, GpuDevice};
use crate::error::Result;

pub const SOURCE: &str = include_str!("../../../shaders/point_sums.wgsl");
const WG: usize = 64;

pub struct PointSums {
    pipeline: wgpu::ComputePipeline,
}

impl PointSums {
    pub fn new(dev: &GpuDevice) -> Self {
        PointSums {
            pipeline: dev.pipeline("point_sums", SOURCE),
        }
    }

    /// Velocities at `targets` (overwrites `out`), scaled by `scale` = 1/(8πμ).
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &self,
        dev: &GpuDevice,
        targets: &[DVec3],
        sources: &[DVec3],
        forces: &[DVec3],
        epsilon: f64,
        scale: f64,
        out: &mut [DVec3],
    ) -> Result<()> {
        assert_eq!(sources.len(), forces.len(), "one force per source");
        assert_eq!(targets.len(), out.len(), "one output per target");
        out.iter_mut().for_each(|u| *u = DVec3::ZERO);
        if targets.is_empty() || sources.is_empty() {
            return Ok(());
        }
        let p = dev.precision;
        let max = dev.max_binding() as usize;
        let src_chunk = (max / (4 * p.size())).max(WG);
        let tgt_chunk = (max / (4 * p.size()))
            .min(dev.limits.max_compute_workgroups_per_dimension as usize * WG)
            .max(WG);
        let packed = |v: &[DVec3]| -> Vec<u8> {
            let flat: Vec<f64> = v.iter().flat_map(|x| [x.x, x.y, x.z, 0.0]).collect();
            p.bytes(&flat)
        };
        for t0 in (0..targets.len()).step_by(tgt_chunk) {
            let t1 = (t0 + tgt_chunk).min(targets.len());
            // Positions stay on the device while later calls ask for the same ones.
            let tbuf = dev.resident(&packed(&targets[t0..t1]));
            let out_size = (4 * (t1 - t0) * p.size()) as u64;
            let obuf = dev.output(out_size);
            for s0 in (0..sources.len()).step_by(src_chunk) {
                let s1 = (s0 + src_chunk).min(sources.len());
                let ybuf = dev.resident(&packed(&sources[s0..s1]));
                let fbuf = dev.storage(&packed(&forces[s0..s1]));
                let ubuf = dev.uniform(&params(
                    p,
                    (t1 - t0) as u32,
                    (s1 - s0) as u32,
                    epsilon * epsilon,
                    scale,
                ));
                let groups = (t1 - t0).div_ceil(WG) as u32;
                let bytes = dev.run(
                    &self.pipeline,
                    &[&ubuf, &tbuf, &ybuf, &fbuf, &obuf],
                    (groups, 1),
                    &obuf,
                    out_size,
                )?;
                let v = p.values(&bytes);
                for (k, u) in out[t0..t1].iter_mut().enumerate() {
                    *u += DVec3::new(v[4 * k], v[4 * k + 1], v[4 * k + 2]);
                }
            }
        }
        Ok(())
    }
}

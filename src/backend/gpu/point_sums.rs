//! Wrapper of shaders/point_sums.wgsl: u_i = (1/8πμ) Σ_j S_ε(x_i − y_j) f_j, chunked over
//! targets and sources to respect the device's buffer and dispatch limits.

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
        let src_chunk = (max / (8 * p.size())).max(WG);
        let tgt_chunk = (max / (4 * p.size()))
            .min(dev.limits.max_compute_workgroups_per_dimension as usize * WG)
            .max(WG);
        for t0 in (0..targets.len()).step_by(tgt_chunk) {
            let t1 = (t0 + tgt_chunk).min(targets.len());
            let tv: Vec<f64> = targets[t0..t1]
                .iter()
                .flat_map(|x| [x.x, x.y, x.z, 0.0])
                .collect();
            let tbuf = dev.storage(&p.bytes(&tv));
            let out_size = (4 * (t1 - t0) * p.size()) as u64;
            let obuf = dev.output(out_size);
            for s0 in (0..sources.len()).step_by(src_chunk) {
                let s1 = (s0 + src_chunk).min(sources.len());
                let sv: Vec<f64> = (s0..s1)
                    .flat_map(|j| {
                        let (y, f) = (sources[j], forces[j]);
                        [y.x, y.y, y.z, 0.0, f.x, f.y, f.z, 0.0]
                    })
                    .collect();
                let sbuf = dev.storage(&p.bytes(&sv));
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
                    &[&ubuf, &tbuf, &sbuf, &obuf],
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

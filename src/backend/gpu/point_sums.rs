//! Wrapper of shaders/point_sums.wgsl: u_i = (1/8πμ) Σ_j S_ε(x_i − y_j) f_j, chunked over
//! targets and sources to respect the device's buffer and dispatch limits. Target and source
//! positions are uploaded as resident buffers (once while they repeat), forces each call.

use glam::DVec3;

use super::{Bindable, GpuDevice, Pass, Precision};
use crate::error::Result;

pub const SOURCE: &str = include_str!("../../../shaders/point_sums.wgsl");
const WG: usize = 64;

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

pub struct PointSums {
    pipeline: wgpu::ComputePipeline,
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
        // A multiple of the tile, so that every chunk's part of the positions' buffer starts
        // at an offset the device can bind (64 points: 1 or 2 KiB).
        let src_chunk = (max / (4 * p.size())).clamp(WG, SOURCES_PER_DISPATCH) / WG * WG;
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
            let chunks: Vec<(usize, usize)> = (0..sources.len())
                .step_by(src_chunk)
                .map(|s0| (s0, (s0 + src_chunk).min(sources.len())))
                .collect();
            // All the sources' positions at once (they may be the beginning of the targets'
            // buffer), each chunk binding its part (offsets of 32 768 points: aligned).
            let yall = dev.resident(&packed(sources));
            let stride = (4 * p.size()) as u64;
            let mut held = Vec::with_capacity(chunks.len());
            for (k, &(s0, s1)) in chunks.iter().enumerate() {
                let ybuf = yall.part(s0 as u64 * stride, (s1 - s0) as u64 * stride);
                let fbuf = dev.storage(&packed(&forces[s0..s1]));
                let ubuf = dev.uniform(&point_params(
                    p,
                    (t1 - t0) as u32,
                    (s1 - s0) as u32,
                    k > 0,
                    epsilon * epsilon,
                    scale,
                ));
                held.push((ubuf, ybuf, fbuf));
            }
            let bindings: Vec<[&dyn Bindable; 5]> = held
                .iter()
                .map(|(u, y, f)| [u as &dyn Bindable, &tbuf, y, f, &obuf])
                .collect();
            let groups = (t1 - t0).div_ceil(WG) as u32;
            let passes: Vec<Pass> = bindings.iter().map(|b| (&b[..], (groups, 1))).collect();
            let bytes = dev.run_passes(&self.pipeline, &passes, &obuf, out_size)?;
            let v = p.values(&bytes);
            for (k, u) in out[t0..t1].iter_mut().enumerate() {
                *u = DVec3::new(v[4 * k], v[4 * k + 1], v[4 * k + 2]);
            }
        }
        Ok(())
    }
}

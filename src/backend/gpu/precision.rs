//! The kernels' floating-point type: the WGSL prelude with `alias real`, the packing of f64
//! data into the device's precision and back, the params uniform.

use glam::DVec3;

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
        self.shader_with(source, &GpuParams::default())
    }

    /// A kernel's source with the prelude for this precision and the sizes of `params`.
    pub fn shader_with(self, source: &str, params: &GpuParams) -> String {
        let prelude = match self {
            Precision::F32 => PRELUDE.to_string(),
            Precision::F64 => PRELUDE.replacen("alias real = f32;", "alias real = f64;", 1),
        };
        format!(
            "{prelude}\n// GpuParams\nconst WG: u32 = {}u;\nconst WG_WIDE: u32 = {}u;\n\n{source}",
            params.workgroup, params.wide
        )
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

/// The kernels' sizes, given to the WGSL as the prelude's constants `WG` (the workgroup of
/// most kernels, and the tile of the point sums) and `WG_WIDE` (the reductions of the
/// conjugate gradients and the sweeps' norms): one place for what the shaders and their
/// wrappers must agree on, which tests can shrink.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpuParams {
    pub workgroup: u32,
    pub wide: u32,
}

impl Default for GpuParams {
    fn default() -> Self {
        GpuParams {
            workgroup: 64,
            wide: 256,
        }
    }
}

impl GpuParams {
    /// Both sizes powers of two (the reductions halve them) within the WebGPU limit of 256
    /// invocations.
    pub fn valid(&self) -> bool {
        [self.workgroup, self.wide]
            .iter()
            .all(|&n| n.is_power_of_two() && (2..=256).contains(&n))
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

// One Gauss–Seidel sweep of the swimmer–anchor coupling on the device
// (src/backend/gpu/sweep.rs), first step: the swimmer's nodal tractions, the first 3 N_S
// entries of its unknowns x, as the 4-real vectors the far-rule kernel reads.

struct Params {
    n: u32,
    unused0: u32,
    unused1: u32,
    unused2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> x: array<real>;
@group(0) @binding(2) var<storage, read_write> density: array<real>;

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if k >= params.n {
        return;
    }
    density[4u * k] = x[3u * k];
    density[4u * k + 1u] = x[3u * k + 1u];
    density[4u * k + 2u] = x[3u * k + 2u];
    density[4u * k + 3u] = 0.0;
}

// A coupling sweep on the device (src/backend/gpu/sweep.rs): the new anchor forces back in
// the swimmer frame, f = Rᵀ y (y = A_AA⁻¹ b in the lab frame, R row-major), their change
// d = f − f_old, and f kept as the current forces.

struct Params {
    n: u32,
    unused0: u32,
    unused1: u32,
    unused2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> rot: array<real>;
@group(0) @binding(2) var<storage, read> y: array<real>;
@group(0) @binding(3) var<storage, read_write> fa: array<real>;
@group(0) @binding(4) var<storage, read_write> dfa: array<real>;

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if k >= params.n {
        return;
    }
    let yl = vec3<real>(y[3u * k], y[3u * k + 1u], y[3u * k + 2u]);
    for (var i = 0u; i < 3u; i++) {
        let f = rot[i] * yl.x + rot[3u + i] * yl.y + rot[6u + i] * yl.z;
        dfa[4u * k + i] = f - fa[4u * k + i];
        fa[4u * k + i] = f;
    }
    dfa[4u * k + 3u] = 0.0;
    fa[4u * k + 3u] = 0.0;
}

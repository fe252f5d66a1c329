// A coupling sweep on the device (src/backend/gpu/sweep.rs): the right-hand side of the
// anchors' solve in the lab frame, b = R (−(u0 + v)) per anchor, u0 the known forces'
// velocity and v the swimmer's tractions' velocity at the anchor (swimmer frame), R the
// rotation of the swimmer frame to the lab (row-major).

struct Params {
    n: u32,
    unused0: u32,
    unused1: u32,
    unused2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> rot: array<real>;
@group(0) @binding(2) var<storage, read> known: array<real>;
@group(0) @binding(3) var<storage, read> v: array<real>;
@group(0) @binding(4) var<storage, read_write> b: array<real>;

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if k >= params.n {
        return;
    }
    let w = -(vec3<real>(known[4u * k], known[4u * k + 1u], known[4u * k + 2u])
        + vec3<real>(v[4u * k], v[4u * k + 1u], v[4u * k + 2u]));
    for (var i = 0u; i < 3u; i++) {
        b[3u * k + i] = rot[3u * i] * w.x + rot[3u * i + 1u] * w.y + rot[3u * i + 2u] * w.z;
    }
}

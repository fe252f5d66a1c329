// A coupling sweep on the device (src/backend/gpu/sweep.rs): the right-hand side of the
// swimmer's correction, −u at each swimmer node (u: the velocity of the anchors' change of
// force there, 4 reals per node) and zero in the 7 constraint rows after them.

struct Params {
    n: u32,
    dim: u32,
    unused0: u32,
    unused1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> u: array<real>;
@group(0) @binding(2) var<storage, read_write> db: array<real>;

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= params.dim {
        return;
    }
    if i < 3u * params.n {
        db[i] = -u[4u * (i / 3u) + i % 3u];
    } else {
        db[i] = 0.0;
    }
}

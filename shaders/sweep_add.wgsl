// A coupling sweep on the device (src/backend/gpu/sweep.rs), last step: the swimmer's
// unknowns after the correction, next = x + dx (a second buffer, so that x stays what the
// sweep started from when the host's stop test ends the iteration before this correction).

struct Params {
    n: u32,
    unused0: u32,
    unused1: u32,
    unused2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> x: array<real>;
@group(0) @binding(2) var<storage, read> dx: array<real>;
@group(0) @binding(3) var<storage, read_write> next: array<real>;

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i < params.n {
        next[i] = x[i] + dx[i];
    }
}

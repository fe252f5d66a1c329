// A coupling sweep on the device (src/backend/gpu/sweep.rs): s[0] = |Δf_A|², s[1] = |f_A|²,
// what the host's stop test reads. One workgroup of WG_WIDE (256): each thread a strided part, then a
// fixed tree, so the sums do not depend on timing.

struct Params {
    n: u32,
    unused0: u32,
    unused1: u32,
    unused2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> fa: array<real>;
@group(0) @binding(2) var<storage, read> dfa: array<real>;
@group(0) @binding(3) var<storage, read_write> s: array<real>;

var<workgroup> diff: array<real, WG_WIDE>;
var<workgroup> norm: array<real, WG_WIDE>;

@compute @workgroup_size(WG_WIDE)
fn main(@builtin(local_invocation_id) lid: vec3<u32>) {
    var a = real(0.0);
    var b = real(0.0);
    for (var k = lid.x; k < params.n; k += WG_WIDE) {
        let d = vec3<real>(dfa[4u * k], dfa[4u * k + 1u], dfa[4u * k + 2u]);
        let f = vec3<real>(fa[4u * k], fa[4u * k + 1u], fa[4u * k + 2u]);
        a += dot(d, d);
        b += dot(f, f);
    }
    diff[lid.x] = a;
    norm[lid.x] = b;
    workgroupBarrier();
    for (var half = WG_WIDE / 2u; half > 0u; half = half / 2u) {
        if lid.x < half {
            diff[lid.x] += diff[lid.x + half];
            norm[lid.x] += norm[lid.x + half];
        }
        workgroupBarrier();
    }
    if lid.x == 0u {
        s[0] = diff[0];
        s[1] = norm[0];
    }
}

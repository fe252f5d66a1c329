// y[row0 + r] = Σ_c m[r, c] x[c] for the rows of one block of a dense matrix kept on the
// device (row-major; src/backend/gpu/sweep.rs: the swimmer's inverse and the anchors'
// inverse of the coupling sweeps). One workgroup per row: each thread a strided part of
// the row, then a fixed tree, so the sum does not depend on timing.

struct Params {
    rows: u32,
    cols: u32,
    row0: u32,
    unused: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> m: array<real>;
@group(0) @binding(2) var<storage, read> x: array<real>;
@group(0) @binding(3) var<storage, read_write> y: array<real>;

var<workgroup> partial: array<real, WG>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let r = wid.x;
    // r is the same for the whole workgroup, so every thread reaches the barriers.
    let base = r * params.cols;
    var acc = real(0.0);
    if r < params.rows {
        for (var c = lid.x; c < params.cols; c += WG) {
            acc += m[base + c] * x[c];
        }
    }
    partial[lid.x] = acc;
    workgroupBarrier();
    for (var half = WG / 2u; half > 0u; half = half / 2u) {
        if lid.x < half {
            partial[lid.x] += partial[lid.x + half];
        }
        workgroupBarrier();
    }
    if lid.x == 0u && r < params.rows {
        y[params.row0 + r] = partial[0];
    }
}

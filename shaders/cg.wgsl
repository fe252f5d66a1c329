// Conjugate gradients for A x = b on the device (src/backend/gpu/cg.rs), A the regularized
// Stokeslet matrix of the anchors among themselves (its product A p comes from the point-sum
// kernel, bound to the same buffers). The same iteration as the CPU's
// `solve::anchors::conjugate_gradients`: stop when |r| ≤ target; the scalars live in `s`, so
// that many iterations are encoded in one submission with nothing read back in between
// (after the stop every kernel leaves the vectors alone). Vectors: 4 reals per anchor.
// Dot products: one workgroup of WG_WIDE (256 by default), each thread a strided part, then a fixed tree, so the
// sums do not depend on timing.
//
// s: 0 rr (r·r of the current residual), 1 pᵀAp, 2 target, 3 done (1: stopped),
//    4 iterations, 5 broken down (1: pᵀAp ≤ 0 or not a number), 6 β.

struct Params {
    n: u32,
    unused0: u32,
    unused1: u32,
    unused2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> b: array<real>;
@group(0) @binding(2) var<storage, read_write> x: array<real>;
@group(0) @binding(3) var<storage, read_write> r: array<real>;
@group(0) @binding(4) var<storage, read_write> p: array<real>;
@group(0) @binding(5) var<storage, read_write> ap: array<real>;
@group(0) @binding(6) var<storage, read_write> s: array<real>;

var<workgroup> partial: array<real, WG_WIDE>;

fn load_b(i: u32) -> vec3<real> {
    return vec3<real>(b[4u * i], b[4u * i + 1u], b[4u * i + 2u]);
}
fn load_x(i: u32) -> vec3<real> {
    return vec3<real>(x[4u * i], x[4u * i + 1u], x[4u * i + 2u]);
}
fn load_r(i: u32) -> vec3<real> {
    return vec3<real>(r[4u * i], r[4u * i + 1u], r[4u * i + 2u]);
}
fn load_p(i: u32) -> vec3<real> {
    return vec3<real>(p[4u * i], p[4u * i + 1u], p[4u * i + 2u]);
}
fn load_ap(i: u32) -> vec3<real> {
    return vec3<real>(ap[4u * i], ap[4u * i + 1u], ap[4u * i + 2u]);
}
fn store_x(i: u32, v: vec3<real>) {
    x[4u * i] = v.x;
    x[4u * i + 1u] = v.y;
    x[4u * i + 2u] = v.z;
    x[4u * i + 3u] = 0.0;
}
fn store_r(i: u32, v: vec3<real>) {
    r[4u * i] = v.x;
    r[4u * i + 1u] = v.y;
    r[4u * i + 2u] = v.z;
    r[4u * i + 3u] = 0.0;
}
fn store_p(i: u32, v: vec3<real>) {
    p[4u * i] = v.x;
    p[4u * i + 1u] = v.y;
    p[4u * i + 2u] = v.z;
    p[4u * i + 3u] = 0.0;
}

// The workgroup's threads hold their parts in `partial`; thread 0 gets the total.
fn reduce(lid: u32) -> real {
    workgroupBarrier();
    for (var half = WG_WIDE / 2u; half > 0u; half = half / 2u) {
        if lid < half {
            partial[lid] += partial[lid + half];
        }
        workgroupBarrier();
    }
    return partial[0];
}

// r·r, summed by the workgroup (thread 0 gets it).
fn residual_squared(lid: u32) -> real {
    var acc = real(0.0);
    for (var i = lid; i < params.n; i += WG_WIDE) {
        let ri = load_r(i);
        acc += dot(ri, ri);
    }
    partial[lid] = acc;
    return reduce(lid);
}

// r = b − A x (A x already in ap), p = r.
@compute @workgroup_size(WG_WIDE)
fn start(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i < params.n {
        let ri = load_b(i) - load_ap(i);
        store_r(i, ri);
        store_p(i, ri);
    }
}

// rr = r·r of the starting residual; stopped at once if |r| ≤ target.
@compute @workgroup_size(WG_WIDE)
fn start_norm(@builtin(local_invocation_id) lid: vec3<u32>) {
    let total = residual_squared(lid.x);
    if lid.x == 0u {
        s[0] = total;
        s[4] = 0.0;
        s[5] = 0.0;
        if sqrt(total) <= s[2] {
            s[3] = 1.0;
        } else {
            s[3] = 0.0;
        }
    }
}

// pᵀAp (after A p into ap); a breakdown stops the iteration.
@compute @workgroup_size(WG_WIDE)
fn curvature(@builtin(local_invocation_id) lid: vec3<u32>) {
    var acc = real(0.0);
    for (var i = lid.x; i < params.n; i += WG_WIDE) {
        acc += dot(load_p(i), load_ap(i));
    }
    partial[lid.x] = acc;
    let total = reduce(lid.x);
    if lid.x == 0u && s[3] == 0.0 {
        s[1] = total;
        if !(total > 0.0) {
            s[5] = 1.0;
            s[3] = 1.0;
        }
    }
}

// x += α p, r −= α A p, α = rr / pᵀAp.
@compute @workgroup_size(WG_WIDE)
fn advance(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i < params.n && s[3] == 0.0 {
        let alpha = s[0] / s[1];
        store_x(i, load_x(i) + alpha * load_p(i));
        store_r(i, load_r(i) - alpha * load_ap(i));
    }
}

// The new r·r: one more iteration made; stop if |r| ≤ target, else β = rr_new / rr.
@compute @workgroup_size(WG_WIDE)
fn residual(@builtin(local_invocation_id) lid: vec3<u32>) {
    let total = residual_squared(lid.x);
    if lid.x == 0u && s[3] == 0.0 {
        s[4] += 1.0;
        if sqrt(total) <= s[2] {
            s[3] = 1.0;
        } else {
            s[6] = total / s[0];
        }
        s[0] = total;
    }
}

// p = r + β p.
@compute @workgroup_size(WG_WIDE)
fn direction(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i < params.n && s[3] == 0.0 {
        store_p(i, load_r(i) + s[6] * load_p(i));
    }
}

// Far-field entries of a BEM matrix block: for target i and mesh node n,
//   B[i, n] = scale · Σ_p c_p S(x_i − ξ_p)      (a 3×3 block, written as 9 reals),
// over the far-rule points p of the elements that contain n, with c_p = w_q J_q N_k(q)
// (quadrature weight, area element, shape function of n). The CPU replaces the entries of
// near and singular (target, element) pairs by its accurate integrals. One thread per
// (target, node) pair. `real` and `stokeslet_factors` come from the prelude,
// common/stokeslet.wgsl.

struct Params {
    n_targets: u32,
    n_nodes: u32,
    eps2: real,
    scale: real,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> targets: array<real>;        // 4 per target
@group(0) @binding(2) var<storage, read> node_start: array<u32>;      // n_nodes + 1
@group(0) @binding(3) var<storage, read> points: array<real>;         // 4 per point: ξ, c
@group(0) @binding(4) var<storage, read_write> block: array<real>;    // 9 per (target, node)

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = gid.x;
    let i = gid.y;
    if n >= params.n_nodes || i >= params.n_targets {
        return;
    }
    let x = vec3<real>(targets[4u * i], targets[4u * i + 1u], targets[4u * i + 2u]);
    let eps2 = params.eps2;
    var xx: real = 0.0;
    var xy: real = 0.0;
    var xz: real = 0.0;
    var yy: real = 0.0;
    var yz: real = 0.0;
    var zz: real = 0.0;
    for (var p = node_start[n]; p < node_start[n + 1u]; p++) {
        let d = x - vec3<real>(points[4u * p], points[4u * p + 1u], points[4u * p + 2u]);
        let c = points[4u * p + 3u];
        let h = c * stokeslet_factors(dot(d, d), eps2);
        let h1 = h.x;
        let h2 = h.y;
        xx += h1 + d.x * d.x * h2;
        xy += d.x * d.y * h2;
        xz += d.x * d.z * h2;
        yy += h1 + d.y * d.y * h2;
        yz += d.y * d.z * h2;
        zz += h1 + d.z * d.z * h2;
    }
    let o = 9u * (i * params.n_nodes + n);
    let k = params.scale;
    block[o] = k * xx;
    block[o + 1u] = k * xy;
    block[o + 2u] = k * xz;
    block[o + 3u] = k * xy;
    block[o + 4u] = k * yy;
    block[o + 5u] = k * yz;
    block[o + 6u] = k * xz;
    block[o + 7u] = k * yz;
    block[o + 8u] = k * zz;
}

// The far rule's point forces of a nodal density on every element (Surface::far_forces on
// the host): F_eq = w_eq Σ_k N_k(ξ_q) f_{n(e,k)}, for Radon's 7 points q of element e, in
// the same order of operations. Written where the point-sum kernel reads its forces, so that
// a surface sum sends the nodal density, not the 7 forces per element.

struct Params {
    n_elements: u32,
    unused0: u32,
    unused1: u32,
    unused2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
// 6 node indices per element
@group(0) @binding(1) var<storage, read> elements: array<u32>;
// 7 weights per element (w_q J_q)
@group(0) @binding(2) var<storage, read> weights: array<real>;
// N_k(ξ_q) at [6 q + k]
@group(0) @binding(3) var<storage, read> shapes: array<real>;
// 4 reals per node
@group(0) @binding(4) var<storage, read> density: array<real>;
// 4 reals per far-rule point (element e, point q at 7 e + q)
@group(0) @binding(5) var<storage, read_write> forces: array<real>;

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= 7u * params.n_elements {
        return;
    }
    let e = i / 7u;
    let q = i % 7u;
    var f = vec3<real>(0.0, 0.0, 0.0);
    for (var k = 0u; k < 6u; k++) {
        let n = elements[6u * e + k];
        let d = vec3<real>(density[4u * n], density[4u * n + 1u], density[4u * n + 2u]);
        f += d * shapes[6u * q + k];
    }
    f = f * weights[7u * e + q];
    forces[4u * i] = f.x;
    forces[4u * i + 1u] = f.y;
    forces[4u * i + 2u] = f.z;
    forces[4u * i + 3u] = 0.0;
}

// The network's link forces on the device (src/backend/gpu/network.rs; the host's
// Network::link_forces, in the same order of operations): for link l = (i, j),
//   g̃_l = c_l (|d|/ℓ_l − 1) / |d| · d,   d = y_j − y_i,   c_l = ℓ0² E (made on the host),
// zero for a destroyed link, a tracer (c_l = 0) or coincident nodes. The positions are the
// swimmer frame's (centred on the body): a length does not depend on the frame, so g̃ comes
// out in the swimmer frame, where the point sums that use it are.

struct Params {
    n_links: u32,
    unused0: u32,
    unused1: u32,
    unused2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
// (i_l, j_l) at [2 l], [2 l + 1]; the node → link adjacency follows (read by network_nodes)
@group(0) @binding(1) var<storage, read> topology: array<u32>;
// c_l = ℓ0² E
@group(0) @binding(2) var<storage, read> coefficient: array<real>;
// bit l % 32 of word l / 32: link l is intact
@group(0) @binding(3) var<storage, read> intact: array<u32>;
// ℓ_l, the current rest lengths
@group(0) @binding(4) var<storage, read> rest: array<real>;
// 4 reals per node
@group(0) @binding(5) var<storage, read> positions: array<real>;
// 4 reals per link
@group(0) @binding(6) var<storage, read_write> link_force: array<real>;

fn position(k: u32) -> vec3<real> {
    return vec3<real>(positions[4u * k], positions[4u * k + 1u], positions[4u * k + 2u]);
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let l = gid.x;
    if l >= params.n_links {
        return;
    }
    let d = position(topology[2u * l + 1u]) - position(topology[2u * l]);
    let len = sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    let c = coefficient[l];
    var g = vec3<real>(0.0, 0.0, 0.0);
    let alive = (intact[l / 32u] >> (l % 32u)) & 1u;
    if alive != 0u && c != 0.0 && len != 0.0 {
        g = d * (c * (len / rest[l] - 1.0) / len);
    }
    link_force[4u * l] = g.x;
    link_force[4u * l + 1u] = g.y;
    link_force[4u * l + 2u] = g.z;
    link_force[4u * l + 3u] = 0.0;
}

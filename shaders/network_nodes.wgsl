// The network's node forces on the device (src/backend/gpu/network.rs; the host's
// Network::node_forces and Network::repulsion, in the same order of operations), from the
// link forces of network_links: for node k, with p = y_k − X (the swimmer frame's positions
// are centred on the body), r = |p|, n = p/r, gap = (r − R_S)/δ,
//   g_k   = Σ_{links of k} ±g̃_l                      (+ where k is the link's i),
//   f_R,k = −exp(−gap) · Σ_{links of k} min(±g̃_l · n, 0) · n   (0 where gap > 700 or r = 0),
// written as g_k + f_R,k (plus f_A at an anchor, when asked) where the point sums read their
// forces; and Σ f_R over each workgroup's WG nodes (a fixed tree, so the same every time),
// which the host adds in order for the swimmer's force balance.
// exp is the kernel's own (exp_real below): naga translates f64 exp wrongly (wgpu 6087).

struct Params {
    n_nodes: u32,
    // 1: add f_A at the anchors (anchor_force, by anchor_slot)
    add_anchors: u32,
    // where the adjacency's starts (n_nodes + 1) and entries begin in `topology`
    start_offset: u32,
    entry_offset: u32,
    body_radius: real,
    decay_length: real,
}

@group(0) @binding(0) var<uniform> params: Params;
// links, then for node k its entries [start[k], start[k + 1]): link index, top bit set
// where k is the link's j
@group(0) @binding(1) var<storage, read> topology: array<u32>;
// 4 reals per link
@group(0) @binding(2) var<storage, read> link_force: array<real>;
// 4 reals per node
@group(0) @binding(3) var<storage, read> positions: array<real>;
// per node: its anchor's index, or 0xffffffff
@group(0) @binding(4) var<storage, read> anchor_slot: array<u32>;
// 4 reals per anchor
@group(0) @binding(5) var<storage, read> anchor_force: array<real>;
// 4 reals per node
@group(0) @binding(6) var<storage, read_write> forces: array<real>;
// 4 reals per workgroup: Σ f_R over its nodes
@group(0) @binding(7) var<storage, read_write> partials: array<real>;

var<workgroup> part: array<vec3<real>, WG>;

const NO_ANCHOR: u32 = 0xffffffffu;
const SIGN_BIT: u32 = 0x80000000u;
// Nodes farther than this many decay lengths from the surface feel no repulsion (the
// host's CUTOFF_DECAYS).
const CUTOFF_DECAYS = 700.0;

// exp(x) from arithmetic only (exact in f64 on every backend): x = k ln 2 + r with
// |r| ≤ ln 2 / 2 (Cody–Waite: ln 2 in a part whose products with k are exact, and the
// rest), the Taylor polynomial of degree 13 in r (truncation < 5e-18 relative), times 2^k
// made by exact multiplications of powers of two. For |x| ≤ 708 (the repulsion asks for
// x ≤ 700); past that it overflows to +inf or goes to 0 as exp does. Tested against the
// host's exp in tests/gpu_parity.rs.
fn exp_real(x: real) -> real {
    let k = floor(x * 1.4426950408889634 + 0.5);
    let r = (x - k * 0.6931471803691238) - k * 1.9082149292705877e-10;
    var p: real = 1.6059043836821613e-10;
    p = p * r + 2.08767569878681e-09;
    p = p * r + 2.505210838544172e-08;
    p = p * r + 2.755731922398589e-07;
    p = p * r + 2.7557319223985893e-06;
    p = p * r + 2.48015873015873e-05;
    p = p * r + 0.0001984126984126984;
    p = p * r + 0.001388888888888889;
    p = p * r + 0.008333333333333333;
    p = p * r + 0.041666666666666664;
    p = p * r + 0.16666666666666666;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    var e = i32(k);
    var b: real = 2.0;
    if e < 0 {
        e = -e;
        b = 0.5;
    }
    var scale: real = 1.0;
    for (var bit = 0; bit < 11; bit++) {
        if (e & 1) != 0 {
            scale = scale * b;
        }
        b = b * b;
        e = e >> 1u;
    }
    return p * scale;
}

fn link_vector(e: u32) -> vec3<real> {
    let l = e & ~SIGN_BIT;
    let v = vec3<real>(link_force[4u * l], link_force[4u * l + 1u], link_force[4u * l + 2u]);
    if (e & SIGN_BIT) != 0u {
        return -v;
    }
    return v;
}

@compute @workgroup_size(WG)
fn main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let k = gid.x;
    var f_r = vec3<real>(0.0, 0.0, 0.0);
    if k < params.n_nodes {
        let first = topology[params.start_offset + k];
        let last = topology[params.start_offset + k + 1u];
        var g = vec3<real>(0.0, 0.0, 0.0);
        for (var q = first; q < last; q++) {
            g = g + link_vector(topology[params.entry_offset + q]);
        }
        let p = vec3<real>(positions[4u * k], positions[4u * k + 1u], positions[4u * k + 2u]);
        let r = sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
        let gap = (r - params.body_radius) / params.decay_length;
        if !(gap > CUTOFF_DECAYS || r == 0.0) {
            let n = p / r;
            var inward: real = 0.0;
            for (var q = first; q < last; q++) {
                let v = link_vector(topology[params.entry_offset + q]);
                inward = inward + min(v.x * n.x + v.y * n.y + v.z * n.z, 0.0);
            }
            f_r = n * (-exp_real(-gap) * inward);
        }
        var f = g + f_r;
        if params.add_anchors != 0u {
            let s = anchor_slot[k];
            if s != NO_ANCHOR {
                f = f + vec3<real>(anchor_force[4u * s], anchor_force[4u * s + 1u], anchor_force[4u * s + 2u]);
            }
        }
        forces[4u * k] = f.x;
        forces[4u * k + 1u] = f.y;
        forces[4u * k + 2u] = f.z;
        forces[4u * k + 3u] = 0.0;
    }
    part[li] = f_r;
    workgroupBarrier();
    for (var stride = 32u; stride > 0u; stride = stride >> 1u) {
        if li < stride {
            part[li] = part[li] + part[li + stride];
        }
        workgroupBarrier();
    }
    if li == 0u {
        let s = part[0];
        partials[4u * wid.x] = s.x;
        partials[4u * wid.x + 1u] = s.y;
        partials[4u * wid.x + 2u] = s.z;
        partials[4u * wid.x + 3u] = 0.0;
    }
}

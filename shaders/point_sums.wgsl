// Velocities at many targets from many regularized point forces (SPEC §2):
//   u_i = scale · Σ_j [ f_j (r² + 2ε²) + (f_j·d) d ] / (r² + ε²)^{3/2},  d = x_i − y_j,
// scale = 1/(8πμ). One thread per target; sources are staged through workgroup memory in
// tiles of WG. `real` and `stokeslet_factors` come from the prelude, common/stokeslet.wgsl.

struct Params {
    n_targets: u32,
    n_sources: u32,
    eps2: real,
    scale: real,
}

@group(0) @binding(0) var<uniform> params: Params;
// 4 reals per target: x, y, z, unused
@group(0) @binding(1) var<storage, read> targets: array<real>;
// 4 reals per source: y (x, y, z, unused)
@group(0) @binding(2) var<storage, read> sources: array<real>;
// 4 reals per source: f (x, y, z, unused)
@group(0) @binding(3) var<storage, read> forces: array<real>;
// 4 reals per target
@group(0) @binding(4) var<storage, read_write> velocities: array<real>;

const WG: u32 = 64u;
var<workgroup> tile_pos: array<vec3<real>, 64>;
var<workgroup> tile_force: array<vec3<real>, 64>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let i = gid.x;
    let in_range = i < params.n_targets;
    var x = vec3<real>(0.0, 0.0, 0.0);
    if in_range {
        x = vec3<real>(targets[4u * i], targets[4u * i + 1u], targets[4u * i + 2u]);
    }
    let eps2 = params.eps2;
    var acc = vec3<real>(0.0, 0.0, 0.0);
    for (var base = 0u; base < params.n_sources; base += WG) {
        let j = base + lid.x;
        if j < params.n_sources {
            tile_pos[lid.x] = vec3<real>(sources[4u * j], sources[4u * j + 1u], sources[4u * j + 2u]);
            tile_force[lid.x] = vec3<real>(forces[4u * j], forces[4u * j + 1u], forces[4u * j + 2u]);
        } else {
            tile_pos[lid.x] = vec3<real>(0.0, 0.0, 0.0);
            tile_force[lid.x] = vec3<real>(0.0, 0.0, 0.0);
        }
        workgroupBarrier();
        let count = min(WG, params.n_sources - base);
        for (var k = 0u; k < count; k++) {
            let d = x - tile_pos[k];
            let f = tile_force[k];
            let h = stokeslet_factors(dot(d, d), eps2);
            acc += f * h.x + d * (dot(f, d) * h.y);
        }
        workgroupBarrier();
    }
    if in_range {
        velocities[4u * i] = acc.x * params.scale;
        velocities[4u * i + 1u] = acc.y * params.scale;
        velocities[4u * i + 2u] = acc.z * params.scale;
        velocities[4u * i + 3u] = 0.0;
    }
}

// Velocities at many targets from many regularized point forces (SPEC §2):
//   u_i = scale · Σ_j [ f_j (r² + 2ε²) + (f_j·d) d ] / (r² + ε²)^{3/2},  d = x_i − y_j,
// scale = 1/(8πμ). One thread per target; sources are staged through workgroup memory in
// tiles of WG. `real` and `stokeslet_factors` come from the prelude, common/stokeslet.wgsl.

struct Params {
    n_targets: u32,
    n_sources: u32,
    // 1: add to the velocities of an earlier dispatch (a later chunk of sources)
    accumulate: u32,
    unused: u32,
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

var<workgroup> tile_pos: array<vec3<real>, WG>;
var<workgroup> tile_force: array<vec3<real>, WG>;

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let i = gid.x;
    let in_range = i < params.n_targets;
    var x = vec3<real>(0.0, 0.0, 0.0);
    if in_range {
        x = vec3<real>(targets[4u * i], targets[4u * i + 1u], targets[4u * i + 2u]);
    }
    let eps2 = params.eps2;
    var acc = vec3<real>(0.0, 0.0, 0.0);
    var carry = vec3<real>(0.0, 0.0, 0.0);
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
        var tile = vec3<real>(0.0, 0.0, 0.0);
        for (var k = 0u; k < count; k++) {
            let d = x - tile_pos[k];
            let f = tile_force[k];
            let h = stokeslet_factors(dot(d, d), eps2);
            tile += f * h.x + d * (dot(f, d) * h.y);
        }
        // The tile's sum added with compensation (Kahan): the rounding of the running
        // total is carried in `carry`, so that in f32 the error does not grow with the
        // number of tiles.
        let t = tile - carry;
        let next = acc + t;
        carry = (next - acc) - t;
        acc = next;
        workgroupBarrier();
    }
    if in_range {
        var u = acc * params.scale;
        if params.accumulate == 1u {
            u += vec3<real>(velocities[4u * i], velocities[4u * i + 1u], velocities[4u * i + 2u]);
        }
        velocities[4u * i] = u.x;
        velocities[4u * i + 1u] = u.y;
        velocities[4u * i + 2u] = u.z;
        velocities[4u * i + 3u] = 0.0;
    }
}

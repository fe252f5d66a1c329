//! The viscoelastic network (SPEC §4–6): lattice counts, Maxwell links, force balance,
//! repulsion, dissolution, files.

mod common;

use glam::DVec3;
use swimnet::network::dissolution::segment_distance;
use swimnet::network::lattice::{lattice, LatticeSpec, Region};
use swimnet::network::repulsion::{default_decay_length, Repulsion};
use swimnet::network::{file, Links, Network};

const RS: f64 = 0.6204;

fn spec(nodes: [usize; 3]) -> LatticeSpec {
    LatticeSpec {
        nodes,
        spacing: 2.0 * RS,
        x0: RS + 0.1,
        stiffness: 25.0,
        viscosity: f64::INFINITY,
        perturbation: 0.0,
        seed: 1,
        regions: Vec::new(),
    }
}

/// Counts by brute force over all node pairs: axial neighbours are at distance s, face
/// diagonals at s√2 (and no other pair is that close in a cubic lattice).
fn brute_force_counts(net: &Network, s: f64) -> (usize, usize) {
    let p = &net.positions;
    let mut pairs = 0;
    for a in 0..p.len() {
        for b in a + 1..p.len() {
            let d2 = (p[a] - p[b]).length_squared() / (s * s);
            if (d2 - 1.0).abs() < 1e-9 || (d2 - 2.0).abs() < 1e-9 {
                pairs += 1;
            }
        }
    }
    let lateral = p
        .iter()
        .filter(|q| {
            let (lo, hi) = net.bbox();
            (q.y - lo.y).abs() < 1e-9
                || (q.y - hi.y).abs() < 1e-9
                || (q.z - lo.z).abs() < 1e-9
                || (q.z - hi.z).abs() < 1e-9
        })
        .count();
    (pairs, lateral)
}

#[test]
fn default_lattice_counts_and_placement() {
    let net = lattice(&spec([6, 12, 12]));
    assert_eq!(net.node_count(), 864);
    assert_eq!(net.links.len(), 6396);
    assert_eq!(net.anchor_count(), 264);
    let (lo, hi) = net.bbox();
    assert!((lo.x - (RS + 0.1)).abs() < 1e-12);
    // the swimmer axis runs through the middle of the cross-section (a pore's centre)
    assert!((lo.y + hi.y).abs() < 1e-12 && (lo.z + hi.z).abs() < 1e-12);
    let size = hi - lo;
    assert!((size.x - 6.204).abs() < 1e-9 && (size.y - 13.6488).abs() < 1e-9);
}

#[test]
fn lattice_counts_match_closed_form_and_brute_force() {
    for n in [[1, 1, 1], [2, 2, 2], [3, 4, 5], [6, 12, 12], [7, 3, 2]] {
        let net = lattice(&spec(n));
        let (nodes, links, anchors) = swimnet::network::lattice::counts(n);
        assert_eq!(net.node_count(), nodes, "{n:?}");
        assert_eq!(net.links.len(), links, "{n:?}");
        assert_eq!(net.anchor_count(), anchors, "{n:?}");
        let (pairs, lateral) = brute_force_counts(&net, 2.0 * RS);
        assert_eq!(pairs, links, "{n:?}");
        assert_eq!(lateral, anchors, "{n:?}");
    }
}

fn two_nodes(len: f64, rest: f64, e: f64, eta: f64) -> Network {
    Network::new(
        vec![DVec3::ZERO, DVec3::new(len, 0.0, 0.0)],
        vec![false, false],
        Links {
            i: vec![0],
            j: vec![1],
            stiffness: vec![e],
            viscosity: vec![eta],
            rest_length0: vec![rest],
            rest_length: vec![rest],
            intact: vec![true],
        },
    )
}

#[test]
fn single_link_force_matches_the_formula_and_is_equal_and_opposite() {
    let (l0, len, e) = (1.0, 1.3, 25.0);
    let net = two_nodes(len, l0, e, f64::INFINITY);
    let mut lf = vec![DVec3::ZERO; 1];
    net.link_forces(&net.positions, &net.links.rest_length, &mut lf);
    let mut g = vec![DVec3::ZERO; 2];
    net.node_forces(&lf, &mut g);
    let expected = l0 * l0 * e * (len / l0 - 1.0);
    assert!((g[0].x - expected).abs() < 1e-12, "{}", g[0].x);
    assert_eq!(g[0], -g[1]);
    assert!(g[0].y == 0.0 && g[0].z == 0.0);
    // PE and stretch by hand
    let pe = net.potential_energy(&net.positions, &net.links.rest_length);
    assert!((pe - l0.powi(3) * e * 0.3f64.powi(2)).abs() < 1e-12);
    assert!((net.max_relative_stretch(&net.positions) - 1.3).abs() < 1e-15);
}

/// The exact solution of ℓ dℓ/dt = k (L − ℓ) (fixed length L, k = E ℓ0/η):
/// ℓ + L ln(L − ℓ) = ℓ(0) + L ln(L − ℓ(0)) − k t for ℓ < L, solved for ℓ by Newton.
fn exact_rest_length(l_init: f64, big_l: f64, k: f64, t: f64) -> f64 {
    let c = l_init + big_l * (big_l - l_init).ln() - k * t;
    let mut l = l_init;
    for _ in 0..100 {
        let f = l + big_l * (big_l - l).ln() - c;
        let df = 1.0 - big_l / (big_l - l);
        let step = f / df;
        l -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    l
}

#[test]
fn maxwell_link_at_fixed_stretch_relaxes_as_the_analytic_law() {
    let (l0, big_l, e, eta) = (1.0, 1.5, 25.0, 10.0);
    let net = two_nodes(big_l, l0, e, eta);
    let k = e * l0 / eta;
    // RK4 on dℓ/dt from the library's rate function, with the nodes held fixed.
    let mut l = l0;
    let mut rate = vec![0.0];
    let dt = 1e-4;
    let mut t = 0.0;
    let mut f = |x: f64| {
        net.rest_length_rates(&net.positions, &[x], &mut rate);
        rate[0]
    };
    for step in 1..=4000 {
        let x = l;
        let k1 = f(x);
        let k2 = f(x + 0.5 * dt * k1);
        let k3 = f(x + 0.5 * dt * k2);
        let k4 = f(x + dt * k3);
        l = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        t += dt;
        if step % 500 == 0 {
            let exact = exact_rest_length(l0, big_l, k, t);
            assert!((l - exact).abs() < 1e-10, "t = {t}: {l} vs {exact}");
        }
    }
    // Near equilibrium the law is exponential with time constant η L / (E ℓ0).
    let eps = 1e-4;
    let (la, lb) = (
        exact_rest_length(big_l - eps, big_l, k, 0.0),
        exact_rest_length(big_l - eps, big_l, k, 0.05),
    );
    let tau = eta * big_l / (e * l0);
    assert!(((big_l - lb) / (big_l - la) - (-0.05 / tau).exp()).abs() < 1e-3);
}

#[test]
fn hookean_and_tracer_limits() {
    let mut rate = vec![1.0];
    let hooke = two_nodes(1.5, 1.0, 25.0, f64::INFINITY);
    hooke.rest_length_rates(&hooke.positions, &[1.0], &mut rate);
    assert_eq!(rate[0], 0.0);
    let tracer = two_nodes(1.5, 1.0, 0.0, 10.0);
    tracer.rest_length_rates(&tracer.positions, &[1.0], &mut rate);
    assert_eq!(rate[0], 0.0);
    let mut lf = vec![DVec3::ONE];
    tracer.link_forces(&tracer.positions, &[1.0], &mut lf);
    assert_eq!(lf[0], DVec3::ZERO);
    assert_eq!(tracer.potential_energy(&tracer.positions, &[1.0]), 0.0);
}

#[test]
fn link_forces_of_any_network_sum_to_zero() {
    let mut s = spec([5, 6, 7]);
    s.perturbation = 0.3;
    s.seed = 7;
    let net = lattice(&s);
    // deform it randomly
    let mut rng = swimnet::rng::SplitMix64::new(3);
    let pos: Vec<DVec3> = net
        .positions
        .iter()
        .map(|p| *p + DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 0.3)
        .collect();
    let mut lf = vec![DVec3::ZERO; net.links.len()];
    net.link_forces(&pos, &net.links.rest_length, &mut lf);
    let mut g = vec![DVec3::ZERO; net.node_count()];
    net.node_forces(&lf, &mut g);
    let total: DVec3 = g.iter().copied().sum();
    let scale: f64 = g.iter().map(|v| v.length()).sum();
    assert!(scale > 1.0);
    assert!(total.length() < 1e-12 * scale, "{total}");
    // and the total torque vanishes too (central forces)
    let torque: DVec3 = pos.iter().zip(&g).map(|(p, f)| p.cross(*f)).sum();
    assert!(torque.length() < 1e-11 * scale * 10.0, "{torque}");
    // undeformed: no forces at all (rest lengths are the initial lengths)
    net.link_forces(&net.positions, &net.links.rest_length, &mut lf);
    assert!(lf.iter().all(|f| f.length() < 1e-12));
}

#[test]
fn perturbed_lattice_is_reproducible_and_bounded() {
    let mut s = spec([4, 5, 6]);
    s.perturbation = 0.2;
    let a = lattice(&s);
    let b = lattice(&s);
    assert_eq!(a, b);
    s.seed = 2;
    let c = lattice(&s);
    assert_ne!(a.positions, c.positions);
    let base = lattice(&spec([4, 5, 6]));
    let max_d = a
        .positions
        .iter()
        .zip(&base.positions)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f64::max);
    assert!(
        max_d <= 0.2 * 2.0 * RS && max_d > 0.05 * 2.0 * RS,
        "{max_d}"
    );
}

#[test]
fn regions_set_their_own_properties() {
    let mut s = spec([6, 4, 4]);
    // a softer, viscous band near the entry face: link midpoints with x < first layer + s
    let x_cut = RS + 0.1 + 2.0 * RS;
    s.regions.push(Region {
        min: [-1e9, -1e9, -1e9],
        max: [x_cut, 1e9, 1e9],
        stiffness: Some(1.0),
        viscosity: Some(0.5),
    });
    let net = lattice(&s);
    let l = &net.links;
    for e in 0..l.len() {
        let mid = 0.5 * (net.positions[l.i[e] as usize] + net.positions[l.j[e] as usize]);
        if mid.x <= x_cut {
            assert_eq!((l.stiffness[e], l.viscosity[e]), (1.0, 0.5));
        } else {
            assert_eq!((l.stiffness[e], l.viscosity[e]), (25.0, f64::INFINITY));
        }
    }
}

/// Node A at distance h outside the body surface along +x, linked to B further out.
fn repulsion_case(h: f64, link_len: f64, rest: f64) -> (DVec3, DVec3) {
    let a = DVec3::new(RS + h, 0.0, 0.0);
    let mut net = two_nodes(link_len, rest, 25.0, f64::INFINITY);
    net.positions = vec![a, a + DVec3::new(link_len, 0.0, 0.0)];
    let mut lf = vec![DVec3::ZERO];
    net.link_forces(&net.positions, &[rest], &mut lf);
    let mut g = vec![DVec3::ZERO; 2];
    net.node_forces(&lf, &mut g);
    let rep = Repulsion {
        centre: DVec3::ZERO,
        body_radius: RS,
        decay_length: default_decay_length(RS),
    };
    let mut fr = vec![DVec3::ZERO; 2];
    let total = net.repulsion(&net.positions, &lf, &rep, &mut fr);
    assert!((total - (fr[0] + fr[1])).length() < 1e-15);
    (g[0], fr[0])
}

#[test]
fn repulsion_ignores_outward_pulls_and_cancels_inward_ones_at_the_surface() {
    let delta = default_decay_length(RS);
    assert!(((-0.1 * RS / delta).exp() - 5e-4).abs() < 1e-12);
    assert!((delta - 0.00816).abs() < 1e-5);
    // stretched link: pulls A outward: no repulsion
    let (g, fr) = repulsion_case(0.01, 1.2, 1.0);
    assert!(g.x > 0.0);
    assert_eq!(fr, DVec3::ZERO);
    // compressed link: pushes A toward the body: repulsion exp(−h/δ)|g| outward
    let mut last = 0.0;
    for h in [0.05, 0.02, 0.01, 0.005, 0.0, -0.005] {
        let (g, fr) = repulsion_case(h, 0.8, 1.0);
        assert!(g.x < 0.0);
        let expected = (-h / delta).exp() * (-g.x);
        assert!(
            (fr.x - expected).abs() < 1e-12 * expected.max(1e-300),
            "h = {h}: {} vs {expected}",
            fr.x
        );
        assert!(fr.x > last, "repulsion must grow as the node approaches");
        last = fr.x;
        if h == 0.0 {
            assert!(
                (fr.x + g.x).abs() < 1e-12,
                "at the surface the inward pull is cancelled"
            );
        }
    }
}

#[test]
fn segment_sphere_cases() {
    let (c, r) = (DVec3::ZERO, 1.0);
    let hit = |a: DVec3, b: DVec3| segment_distance(a, b, c) <= r;
    // crossing
    assert!(hit(DVec3::new(-2.0, 0.5, 0.0), DVec3::new(2.0, 0.5, 0.0)));
    // tangent (distance exactly r)
    assert!(hit(DVec3::new(-2.0, 1.0, 0.0), DVec3::new(2.0, 1.0, 0.0)));
    // both ends inside
    assert!(hit(DVec3::new(-0.3, 0.1, 0.0), DVec3::new(0.2, -0.1, 0.4)));
    // one end inside
    assert!(hit(DVec3::new(0.5, 0.0, 0.0), DVec3::new(3.0, 0.0, 0.0)));
    // missing: passes by
    assert!(!hit(
        DVec3::new(-2.0, 1.01, 0.0),
        DVec3::new(2.0, 1.01, 0.0)
    ));
    // missing: the line would cross, the segment stops short
    assert!(!hit(DVec3::new(1.5, 0.0, 0.0), DVec3::new(3.0, 0.0, 0.0)));
    // degenerate segment (a point)
    assert!(!hit(DVec3::new(1.5, 0.0, 0.0), DVec3::new(1.5, 0.0, 0.0)));
}

#[test]
fn dissolution_is_permanent_and_counted() {
    let mut net = lattice(&spec([3, 4, 4]));
    let n = net.links.len();
    let pos = net.positions.clone();
    // a dissolution sphere at the centre of the lattice
    let (lo, hi) = net.bbox();
    let c = 0.5 * (lo + hi);
    let radius = 1.2 * RS;
    let destroyed = net.dissolve(&pos, c, radius);
    let expected = (0..n)
        .filter(|&e| {
            segment_distance(
                pos[net.links.i[e] as usize],
                pos[net.links.j[e] as usize],
                c,
            ) <= radius
        })
        .count();
    assert!(destroyed > 0);
    assert_eq!(destroyed, expected);
    assert_eq!(net.destroyed_count(), destroyed);
    // moving the sphere away destroys nothing more and restores nothing
    assert_eq!(
        net.dissolve(&pos, c + DVec3::new(100.0, 0.0, 0.0), radius),
        0
    );
    assert_eq!(net.destroyed_count(), destroyed);
    // destroyed links carry no force, have no rate, no energy, and are left out of the stretch
    let stretched: Vec<DVec3> = pos.iter().map(|p| *p * 1.1).collect();
    let mut lf = vec![DVec3::ZERO; n];
    net.link_forces(&stretched, &net.links.rest_length, &mut lf);
    for e in 0..n {
        if !net.links.intact[e] {
            assert_eq!(lf[e], DVec3::ZERO);
        } else {
            assert!(lf[e].length() > 0.0);
        }
    }
    // the same dissolution applied twice counts each link once
    let mut again = lattice(&spec([3, 4, 4]));
    assert_eq!(
        again.dissolve(&pos, c, radius) + again.dissolve(&pos, c, radius),
        destroyed
    );
}

#[test]
fn network_files_round_trip_exactly() {
    let mut s = spec([3, 4, 5]);
    s.perturbation = 0.25;
    s.viscosity = 3.7;
    let mut net = lattice(&s);
    net.links.rest_length[5] = 1.234_567_890_123_456_7;
    net.links.intact[7] = false;
    net.links.viscosity[2] = f64::INFINITY;
    let dir = common::tempdir();
    let (np, lp) = (dir.path().join("nodes.csv"), dir.path().join("links.csv"));
    file::write(&net, &np, &lp).unwrap();
    let back = file::read(&np, &lp).unwrap();
    assert_eq!(back, net);
}

fn parse_err(nodes: &str, links: &str) -> String {
    file::parse(nodes, "nodes.csv", links, "links.csv")
        .unwrap_err()
        .to_string()
}

const NODES: &str = "id,x,y,z,anchored\n0,0,0,0,1\n1,1,0,0,0\n2,0,1,0,false\n";

#[test]
fn malformed_network_files_name_the_line() {
    let ok = file::parse(
        NODES,
        "n",
        "i,j,stiffness,viscosity\n0,1,25,inf\n1,2,3,4\n",
        "l",
    )
    .unwrap();
    assert_eq!(
        (ok.node_count(), ok.links.len(), ok.anchor_count()),
        (3, 2, 1)
    );
    assert!(
        (ok.links.rest_length0[1] - 2f64.sqrt()).abs() < 1e-15,
        "default ℓ0 is the distance"
    );
    let cases = [
        (
            NODES,
            "i,j,stiffness\n0,1,25\n",
            "links.csv, line 1: missing column `viscosity`",
        ),
        (
            NODES,
            "i,j,stiffness,viscosity\n0,1,25,inf\n0,9,25,inf\n",
            "links.csv, line 3: column `j`: link to node 9",
        ),
        (
            NODES,
            "i,j,stiffness,viscosity\n0,1,-2,inf\n",
            "links.csv, line 2: column `stiffness`: E = -2",
        ),
        (
            NODES,
            "i,j,stiffness,viscosity\n0,1,2,0\n",
            "links.csv, line 2: column `viscosity`",
        ),
        (
            NODES,
            "i,j,stiffness,viscosity\n0,1,2\n",
            "links.csv, line 2: expected 4 fields",
        ),
        (
            NODES,
            "i,j,stiffness,viscosity\n1,1,2,3\n",
            "links.csv, line 2: link from node 1 to itself",
        ),
        (
            NODES,
            "i,j,stiffness,viscosity,colour\n",
            "links.csv, line 1: unknown column `colour`",
        ),
        (
            "id,x,y,z\n0,0,0,0\n",
            "i,j,stiffness,viscosity\n",
            "nodes.csv, line 1: missing column `anchored`",
        ),
        (
            "id,x,y,z,anchored\n0,0,0,0,1\n0,1,0,0,1\n",
            "i,j,stiffness,viscosity\n",
            "nodes.csv, line 3: node id 0 appears twice",
        ),
        (
            "id,x,y,z,anchored\n0,0,zero,0,1\n",
            "i,j,stiffness,viscosity\n",
            "nodes.csv, line 2: column `y`: expected a number",
        ),
        (
            "id,x,y,z,anchored\n0,0,0,0,maybe\n",
            "i,j,stiffness,viscosity\n",
            "nodes.csv, line 2: column `anchored`",
        ),
        (
            "",
            "i,j,stiffness,viscosity\n",
            "nodes.csv: the file is empty",
        ),
    ];
    for (n, l, needle) in cases {
        let e = parse_err(n, l);
        assert!(e.contains(needle), "expected {needle:?} in {e:?}");
    }
}

#[test]
fn network_command_json_vtk_and_csv() {
    let d = common::tempdir();
    let vtk = d.path().join("net.vtk");
    let out = common::swimnet(&[
        "network",
        "--json",
        "--vtk",
        vtk.to_str().unwrap(),
        "--csv",
        d.path().to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (
            v["nodes"].as_u64(),
            v["links"].as_u64(),
            v["anchors"].as_u64()
        ),
        (Some(864), Some(6396), Some(264))
    );
    assert!((v["spacing_um"].as_f64().unwrap() - 1.2408).abs() < 1e-12);
    let bbox = v["bbox_um"].as_array().unwrap();
    assert_eq!(bbox.len(), 2);
    let vt = std::fs::read_to_string(&vtk).unwrap();
    assert!(
        vt.contains("POINTS 864 double")
            && vt.contains("CELLS 6396 19188")
            && vt.contains("SCALARS strain")
    );
    // the CSV files it wrote describe the same network when read back through a config
    let cfg = d.path().join("c.toml");
    std::fs::write(
        &cfg,
        "[network]\nnodes_file = \"nodes.csv\"\nlinks_file = \"links.csv\"\n",
    )
    .unwrap();
    let out = common::swimnet(&["network", cfg.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let w: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (
            w["nodes"].clone(),
            w["links"].clone(),
            w["anchors"].clone(),
            w["bbox_um"].clone()
        ),
        (
            v["nodes"].clone(),
            v["links"].clone(),
            v["anchors"].clone(),
            v["bbox_um"].clone()
        )
    );
    // a bad link file through the command line: named, with its line, exit 1
    std::fs::write(
        d.path().join("links.csv"),
        "i,j,stiffness,viscosity\n0,1,25,inf\n0,100000,1,1\n",
    )
    .unwrap();
    let out = common::swimnet(&["network", cfg.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        err.contains("links.csv, line 3") && err.contains("100000"),
        "{err}"
    );
}

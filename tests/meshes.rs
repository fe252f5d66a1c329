//! Mesh generators and readers: counts, nodes on the exact surface, outward normals, closed
//! surfaces (area and enclosed volume against the exact values).

mod common;

use glam::DVec3;
use std::f64::consts::PI;
use swimnet::mesh::helix::{flagellum, Centreline, HelixParams};
use swimnet::mesh::{gmsh, sphere::sphere};
use swimnet::quadrature::gauss_legendre;

#[test]
fn default_sphere_has_the_papers_counts_and_lies_on_the_sphere() {
    let r = 0.6204;
    let m = sphere(r, 115, DVec3::ZERO).unwrap();
    assert_eq!((m.nodes.len(), m.elements.len()), (454, 226));
    m.validate("sphere").unwrap();
    for p in &m.nodes {
        assert!((p.length() - r).abs() < 1e-14 * r);
    }
    // outward normals at every element's centre
    for e in 0..m.elements.len() {
        let g = m.element(e);
        let (x, _, _) = g.eval(1.0 / 3.0, 1.0 / 3.0);
        assert!(m.normal(e, 1.0 / 3.0, 1.0 / 3.0).dot(x) > 0.0);
    }
    let (area, vol) = m.area_volume();
    assert!(common::rel(area, 4.0 * PI * r * r) < 1e-3, "area {area}");
    assert!(
        common::rel(vol, 4.0 / 3.0 * PI * r * r * r) < 1e-3,
        "volume {vol}"
    );
}

#[test]
fn sphere_area_and_volume_converge() {
    let errs: Vec<f64> = [40, 160, 640]
        .iter()
        .map(|&v| {
            let (a, _) = sphere(1.0, v, DVec3::ZERO).unwrap().area_volume();
            common::rel(a, 4.0 * PI)
        })
        .collect();
    assert!(errs[1] < errs[0] && errs[2] < errs[1], "{errs:?}");
}

/// Arc length of the centreline by composite Gauss–Legendre, independent of the mesh code's
/// Simpson table.
fn arc_length(c: &Centreline) -> f64 {
    let (x, w) = gauss_legendre(20);
    let l = c.length_param();
    let panels = 400;
    let mut s = 0.0;
    for p in 0..panels {
        let (a, b) = (
            l * p as f64 / panels as f64,
            l * (p + 1) as f64 / panels as f64,
        );
        for (xi, wi) in x.iter().zip(&w) {
            s += wi * (b - a) * c.dp(a + xi * (b - a)).length();
        }
    }
    s
}

#[test]
fn default_flagellum_counts_surface_normals_area_volume() {
    let p = HelixParams::default();
    let m = flagellum(&p).unwrap();
    // around·(along + 1 + 2·cap_rings) + 2 vertices, 2V − 4 elements, 4V − 6 nodes
    let v = p.around * (p.along + 1 + 2 * p.cap_rings) + 2;
    assert_eq!(v, 332);
    assert_eq!(m.elements.len(), 2 * v - 4);
    assert_eq!(m.nodes.len(), 4 * v - 6);
    m.validate("flagellum").unwrap();
    let c = Centreline::new(p);
    let r = 0.5 * p.diameter;
    for (i, x) in m.nodes.iter().enumerate() {
        let d = c.distance(*x);
        assert!(
            (d - r).abs() < 1e-9,
            "node {i} at distance {d} from the centreline"
        );
    }
    for e in 0..m.elements.len() {
        let (x, _, _) = m.element(e).eval(1.0 / 3.0, 1.0 / 3.0);
        let n = m.normal(e, 1.0 / 3.0, 1.0 / 3.0);
        assert!(
            c.distance(x + n * 1e-3) > c.distance(x),
            "element {e} normal points inward"
        );
    }
    // exact tube: area 2πrℓ + 4πr², volume πr²ℓ + 4/3 πr³
    let ell = arc_length(&c);
    assert!(common::rel(c.arc_length(), ell) < 1e-10);
    let (area, vol) = m.area_volume();
    let area_exact = 2.0 * PI * r * ell + 4.0 * PI * r * r;
    let vol_exact = PI * r * r * ell + 4.0 / 3.0 * PI * r * r * r;
    assert!(
        common::rel(area, area_exact) < 5e-3,
        "area {area} vs {area_exact}"
    );
    assert!(
        common::rel(vol, vol_exact) < 1e-2,
        "volume {vol} vs {vol_exact}"
    );
    // The gap between body and flagellum surface is d_f/2.
    let gap = m.nodes.iter().map(|x| x.length()).fold(f64::MAX, f64::min) - p.body_radius;
    assert!((gap - 0.5 * p.diameter).abs() < 1e-12, "gap {gap}");
}

#[test]
fn flagellum_area_converges_with_resolution() {
    let base = HelixParams::default();
    let c = Centreline::new(base);
    let r = 0.5 * base.diameter;
    let exact = 2.0 * PI * r * arc_length(&c) + 4.0 * PI * r * r;
    let errs: Vec<f64> = [(4, 26), (6, 52), (10, 104)]
        .iter()
        .map(|&(around, along)| {
            let m = flagellum(&HelixParams {
                around,
                along,
                cap_rings: around / 4,
                ..base
            })
            .unwrap();
            common::rel(m.area_volume().0, exact)
        })
        .collect();
    assert!(errs[1] < errs[0] && errs[2] < errs[1], "{errs:?}");
    assert!(errs[2] < 5e-4, "{errs:?}");
}

#[test]
fn gmsh_41_file_with_other_elements_is_read() {
    let m = gmsh::read(&common::data("octahedron_v41.msh")).unwrap();
    assert_eq!((m.nodes.len(), m.elements.len()), (18, 8));
    m.validate("octahedron").unwrap();
    for p in &m.nodes {
        assert!((p.length() - 1.0).abs() < 1e-15);
    }
    let (_, vol) = m.area_volume();
    assert!(vol > 0.0 && vol < 4.0 / 3.0 * PI);
}

#[test]
fn gmsh_22_round_trip_is_exact() {
    let m = sphere(0.7, 50, DVec3::new(0.1, 0.2, 0.3)).unwrap();
    let dir = common::tempdir();
    let path = dir.path().join("s.msh");
    gmsh::write_msh22(&m, &path).unwrap();
    let r = gmsh::read(&path).unwrap();
    assert_eq!(r.elements, m.elements);
    assert_eq!(r.nodes, m.nodes);
}

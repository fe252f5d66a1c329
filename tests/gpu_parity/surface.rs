//! Sums from the swimmer's surface (the near/far quadrature) and the assembled matrix blocks.

use super::*;

fn surface_sums(p: Precision) {
    surface_sums_with(p, GpuParams::default())
}

pub(crate) fn surface_sums_with(p: Precision, params: GpuParams) {
    let Some(g) = gpu_with(p, params) else { return };
    let (m, traction) = coarse();
    let s = &m.surface;
    // far targets, and near ones just off the surface (0.002–0.05 μm along the normal)
    let mut targets = random_points(300, 5, 12.0);
    targets.retain(|x| s.mesh.nodes.iter().all(|n| (*x - *n).length() > 0.5));
    let far_count = targets.len();
    let ne = s.mesh.elements.len();
    for (e, d) in [(3usize, 0.002), (40, 0.01), (ne / 2, 0.05), (ne - 1, 0.02)] {
        let (x, _, _) = s.mesh.element(e).eval(0.2, 0.3);
        targets.push(x + s.mesh.normal(e, 0.2, 0.3) * d);
    }
    let mut a = vec![DVec3::ZERO; targets.len()];
    let mut b = vec![DVec3::ZERO; targets.len()];
    g.surface_velocities(&targets, s, &traction, m.epsilon, 1.0, &mut a);
    CpuEvaluator::default().surface_velocities(&targets, s, &traction, m.epsilon, 1.0, &mut b);
    let (ef, en) = (
        worst(&a[..far_count], &b[..far_count]),
        worst(&a[far_count..], &b[far_count..]),
    );
    eprintln!("surface sums {}: far {ef:.3e}, near {en:.3e}", p.name());
    assert!(
        ef <= tolerance(p) && en <= tolerance(p),
        "surface sums {}: far {ef:.3e} near {en:.3e}",
        p.name()
    );
}

#[test]
fn surface_sums_near_and_far_f32() {
    surface_sums(Precision::F32)
}

#[test]
fn surface_sums_near_and_far_f64() {
    surface_sums(Precision::F64)
}

fn blocks(p: Precision) {
    let Some(g) = gpu(p) else { return };
    let s = swimnet::bem::Surface::new(
        swimnet::mesh::sphere::sphere(0.6, 60, DVec3::ZERO).unwrap(),
        Default::default(),
    );
    let nn = s.mesh.nodes.len();
    let ld = 3 * nn + 5; // a leading dimension wider than the block
                         // the surface's own nodes (singular and near pairs) and points off it
    let pts = {
        let mut v = random_points(40, 9, 5.0);
        v.push(DVec3::new(0.61, 0.0, 0.0));
        v
    };
    for targets in [Targets::SurfaceNodes, Targets::Points(&pts)] {
        let nt = targets.len(&s);
        let mut a = vec![7.0; 3 * nt * ld];
        let mut b = vec![7.0; 3 * nt * ld];
        g.assemble(targets, &s, 4e-5, 1.0, &mut a, ld);
        CpuEvaluator::default().assemble(targets, &s, 4e-5, 1.0, &mut b, ld);
        let scale = b.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let err = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
            / scale;
        eprintln!("block {}: {err:.3e}", p.name());
        assert!(err <= tolerance(p), "block {}: {err:.3e}", p.name());
        // the columns past the block are left alone
        assert!((0..3 * nt).all(|r| (3 * nn..ld).all(|c| a[r * ld + c] == 7.0)));
    }
}

#[test]
fn matrix_blocks_f32() {
    blocks(Precision::F32)
}

#[test]
fn matrix_blocks_f64() {
    blocks(Precision::F64)
}

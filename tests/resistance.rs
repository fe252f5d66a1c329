//! Rigid-body resistance against exact results: the sphere (Stokes: 6πμa, 8πμa³) and the
//! prolate spheroid (Oberbeck 1876; Chwang & Wu, J. Fluid Mech. 67 (1975) 787).

mod common;

use common::rel;
use glam::DVec3;
use std::f64::consts::PI;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::bem::{rigid::resistance_matrix, Surface};
use swimnet::mesh::sphere::{graded_poles, sphere, Grading};
use swimnet::mesh::{gmsh, Mesh};
use swimnet::quadrature::QuadParams;

const EPS: f64 = 4e-5;

fn resistance(mesh: Mesh, mu: f64) -> [[f64; 6]; 6] {
    let s = Surface::new(mesh, QuadParams::default());
    resistance_matrix(&s, &CpuEvaluator::default(), EPS, mu, DVec3::ZERO).unwrap()
}

/// Largest relative errors of the translational and rotational diagonal terms.
fn sphere_errors(r: &[[f64; 6]; 6], a: f64, mu: f64) -> (f64, f64) {
    let ft = 6.0 * PI * mu * a;
    let tr = 8.0 * PI * mu * a * a * a;
    let et = (0..3).map(|i| rel(r[i][i], ft)).fold(0.0, f64::max);
    let er = (3..6).map(|i| rel(r[i][i], tr)).fold(0.0, f64::max);
    (et, er)
}

/// A sphere's R: off-diagonal terms negligible against the diagonal, and R symmetric.
fn assert_diagonal_and_symmetric(r: &[[f64; 6]; 6]) {
    let scale = |i: usize, j: usize| (r[i][i] * r[j][j]).sqrt();
    for i in 0..6 {
        for j in 0..6 {
            if i != j {
                assert!(
                    r[i][j].abs() < 1e-4 * scale(i, j),
                    "R[{i}][{j}] = {}",
                    r[i][j]
                );
            }
            assert!(
                (r[i][j] - r[j][i]).abs() < 1e-4 * scale(i, j),
                "asymmetry at {i},{j}: {} vs {}",
                r[i][j],
                r[j][i]
            );
        }
    }
}

#[test]
fn sphere_default_resolution_within_0_2_percent() {
    let (a, mu) = (0.6204, 1.3);
    let r = resistance(sphere(a, 115, DVec3::ZERO).unwrap(), mu);
    let (et, er) = sphere_errors(&r, a, mu);
    assert!(et < 2e-3, "translation error {et}");
    assert!(er < 2e-3, "rotation error {er}");
    assert_diagonal_and_symmetric(&r);
}

#[test]
fn a_body_graded_at_its_poles_resists_as_stokes_sphere() {
    // `mesh.body_grading`'s mesh (fine at both ends of x, a uniform 454-vertex body's spacing elsewhere) is a
    // body for a whole run: its drag and torque must be the sphere's as the uniform mesh's are.
    let (a, mu) = (0.6204, 1.3);
    let g = Grading {
        h_min: 0.04,
        fine_radius: 0.05,
        growth: 0.3,
        h_max: 0.11,
    };
    let mesh = graded_poles(a, DVec3::ZERO, DVec3::X, g).unwrap();
    let r = resistance(mesh, mu);
    let (et, er) = sphere_errors(&r, a, mu);
    eprintln!("graded at the poles: translation {et:.2e}, rotation {er:.2e}");
    assert!(et < 1e-4, "translation error {et}");
    assert!(er < 1e-4, "rotation error {er}");
    assert_diagonal_and_symmetric(&r);
}

#[test]
fn sphere_errors_fall_with_refinement() {
    let (a, mu) = (1.0, 1.0);
    let errs: Vec<(f64, f64)> = [30usize, 115, 400]
        .iter()
        .map(|&v| sphere_errors(&resistance(sphere(a, v, DVec3::ZERO).unwrap(), mu), a, mu))
        .collect();
    for w in errs.windows(2) {
        assert!(w[1].0 < w[0].0, "translation errors {errs:?}");
        assert!(w[1].1 < w[0].1, "rotation errors {errs:?}");
    }
    assert!(errs[2].0 < 5e-5 && errs[2].1 < 5e-5, "{errs:?}");
}

#[test]
fn torque_about_a_shifted_origin_follows_rigid_body_transport() {
    // A sphere centred at c: translating it produces a torque c × F about the origin.
    let c = DVec3::new(0.3, -0.2, 0.5);
    let r = resistance(sphere(1.0, 115, c).unwrap(), 1.0);
    let f = 6.0 * PI;
    // T = c × F for a unit U along x: F = (f,0,0) → T = (0, c_z f, −c_y f)
    assert!(
        rel(r[4][0], c.z * r[0][0]) < 1e-3,
        "{} vs {}",
        r[4][0],
        c.z * f
    );
    assert!(rel(r[5][0], -c.y * r[0][0]) < 1e-3);
}

/// Exact resistance of a prolate spheroid with semi-axes a (along x) > b = c.
fn spheroid_exact(a: f64, b: f64, mu: f64) -> [f64; 4] {
    let e = (1.0 - b * b / (a * a)).sqrt();
    let l = ((1.0 + e) / (1.0 - e)).ln();
    let e3 = e * e * e;
    let fx = 16.0 * PI * mu * a * e3 / ((1.0 + e * e) * l - 2.0 * e);
    let fy = 32.0 * PI * mu * a * e3 / (2.0 * e + (3.0 * e * e - 1.0) * l);
    let tx = 32.0 / 3.0 * PI * mu * a * b * b * e3 / (2.0 * e - (1.0 - e * e) * l);
    let ty = 32.0 / 3.0 * PI * mu * a * a * a * e3 * (2.0 - e * e) / (-2.0 * e + (1.0 + e * e) * l);
    [fx, fy, tx, ty]
}

#[test]
fn prolate_spheroid_from_a_mesh_file() {
    // Map a sphere mesh onto the spheroid x²/a² + (y² + z²)/b² = 1 (nodes stay exactly on the
    // surface), write it as an MSH 2.2 file, read it back and compute its resistance.
    let (a, b, mu) = (1.0, 0.5, 1.0);
    let unit = sphere(1.0, 400, DVec3::ZERO).unwrap();
    let spheroid = unit.mapped(|p| DVec3::new(a * p.x, b * p.y, b * p.z));
    let dir = common::tempdir();
    let path = dir.path().join("spheroid.msh");
    gmsh::write_msh22(&spheroid, &path).unwrap();
    let read = gmsh::read(&path).unwrap();
    read.validate("spheroid").unwrap();
    assert_eq!(read.nodes.len(), spheroid.nodes.len());
    let r = resistance(read, mu);
    let [fx, fy, tx, ty] = spheroid_exact(a, b, mu);
    eprintln!(
        "prolate spheroid 2:1, {} nodes: relative errors Fx {:.2e} Fy {:.2e} Tx {:.2e} Ty {:.2e}",
        spheroid.nodes.len(),
        rel(r[0][0], fx),
        rel(r[1][1], fy),
        rel(r[3][3], tx),
        rel(r[4][4], ty)
    );
    let tol = 1e-4;
    assert!(rel(r[0][0], fx) < tol, "Fx {} vs {fx}", r[0][0]);
    assert!(rel(r[1][1], fy) < tol, "Fy {} vs {fy}", r[1][1]);
    assert!(rel(r[2][2], fy) < tol, "Fz {} vs {fy}", r[2][2]);
    assert!(rel(r[3][3], tx) < tol, "Tx {} vs {tx}", r[3][3]);
    assert!(rel(r[4][4], ty) < tol, "Ty {} vs {ty}", r[4][4]);
    assert!(rel(r[5][5], ty) < tol, "Tz {} vs {ty}", r[5][5]);
}

#[test]
fn exact_spheroid_formulas_tend_to_the_sphere() {
    // Sanity of the reference itself: as b → a the spheroid values approach 6πμa and 8πμa³.
    let [fx, fy, tx, ty] = spheroid_exact(1.0, 0.9999, 1.0);
    for (v, e) in [
        (fx, 6.0 * PI),
        (fy, 6.0 * PI),
        (tx, 8.0 * PI),
        (ty, 8.0 * PI),
    ] {
        assert!(rel(v, e) < 5e-4, "{v} vs {e}");
    }
}

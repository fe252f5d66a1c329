//! The near-wall validation suite (docs/results.md, "Near the body: the validation suite"),
//! at the body resolutions CI affords (115 and 454 vertices; `examples/near_wall.rs` reports
//! the same up to 1 400): T1 the quadrature of exact tractions, T2 the collocation solve, T3 a
//! regularized node pressed on a fixed sphere against the exact reflection. The exact
//! reflection itself is checked in `src/bem/sphere_reflection.rs` (its boundary condition,
//! force and torque by the reciprocal theorem, Faxén's law, divergence); here the mesh and
//! the reflection, computed independently, meet where the mesh converges.

use std::sync::OnceLock;

use glam::DVec3;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::bem::near_wall::{rotating_flow, translating_flow, FixedSphere};
use swimnet::bem::sphere_reflection::SphereReflection;
use swimnet::mesh::sphere::{graded, Grading};
use swimnet::quadrature::QuadParams;

const RS: f64 = 0.6204;
const EPS_S: f64 = 4e-5;
const EPS_N: f64 = 0.0796;
const MU: f64 = 1.0;
const HEIGHTS: [f64; 4] = [0.001, 0.01, 0.03, 0.1];

fn sphere(vertices: usize) -> &'static FixedSphere {
    static S115: OnceLock<FixedSphere> = OnceLock::new();
    static S454: OnceLock<FixedSphere> = OnceLock::new();
    let cell = match vertices {
        115 => &S115,
        454 => &S454,
        _ => unreachable!("the suite uses 115 and 454 vertices"),
    };
    cell.get_or_init(|| {
        FixedSphere::new(
            RS,
            vertices,
            EPS_S,
            MU,
            QuadParams::default(),
            &CpuEvaluator::default(),
        )
        .expect("a sphere mesh")
    })
}

/// Away from the mesh's poles, 60° from the axis.
fn near() -> DVec3 {
    DVec3::new(0.5, 0.75f64.sqrt(), 0.0)
}

/// The worst velocity error over the three sites and the heights, for a nodal traction and
/// the exact flow it should make, relative to `scale`.
fn worst_error(
    s: &FixedSphere,
    density: &[DVec3],
    exact: impl Fn(DVec3) -> DVec3,
    scale: f64,
) -> f64 {
    s.velocity_errors(
        &CpuEvaluator::default(),
        density,
        exact,
        scale,
        near(),
        &HEIGHTS,
    )
    .into_iter()
    .fold(0.0, f64::max)
}

/// T1 errors (translation, rotation) of the exact tractions at a resolution.
fn t1(vertices: usize) -> (f64, f64) {
    let s = sphere(vertices);
    let u = DVec3::new(0.3, -0.5, 0.8).normalize();
    let om = DVec3::new(-0.6, 0.2, 0.75).normalize();
    (
        worst_error(
            s,
            &s.translating_traction(u),
            |x| translating_flow(x, u, RS),
            1.0,
        ),
        worst_error(
            s,
            &s.rotating_traction(om),
            |x| rotating_flow(x, om, RS),
            RS,
        ),
    )
}

#[test]
fn t1_exact_tractions_give_the_exact_flow_near_the_surface() {
    // Measured: 115 vertices 3.0e-4 / 5.3e-4, 454 vertices 1.8e-5 / 3.1e-5 (fourth order in
    // the node spacing).
    let (a_t, a_r) = t1(115);
    let (b_t, b_r) = t1(454);
    assert!(a_t < 6e-4 && a_r < 1e-3, "115 vertices: {a_t:e}, {a_r:e}");
    assert!(b_t < 4e-5 && b_r < 6e-5, "454 vertices: {b_t:e}, {b_r:e}");
    assert!(
        a_t / b_t > 8.0 && a_r / b_r > 8.0,
        "{a_t:e}/{b_t:e}, {a_r:e}/{b_r:e}"
    );
}

#[test]
fn t2_the_solved_traction_gives_the_exact_flow_near_the_surface() {
    // Measured at 115 vertices: 1.4e-4 (translation), 2.8e-4 (rotation); drag and torque
    // from the same traction 5e-5, 1.5e-4.
    let s = sphere(115);
    let u = DVec3::new(0.3, -0.5, 0.8).normalize();
    let om = DVec3::new(-0.6, 0.2, 0.75).normalize();
    let tr = s.traction_for(&vec![u; s.nodes().len()]).unwrap();
    let rot = s
        .traction_for(&s.nodes().iter().map(|x| om.cross(*x)).collect::<Vec<_>>())
        .unwrap();
    let e_t = worst_error(s, &tr, |x| translating_flow(x, u, RS), 1.0);
    let e_r = worst_error(s, &rot, |x| rotating_flow(x, om, RS), RS);
    assert!(e_t < 3e-4 && e_r < 6e-4, "{e_t:e}, {e_r:e}");
    let pi = std::f64::consts::PI;
    let (f, _) = s.force_torque(&tr);
    let (_, t) = s.force_torque(&rot);
    assert!((f - u * 6.0 * pi * MU * RS).length() < 2e-4 * 6.0 * pi * MU * RS);
    assert!((t - om * 8.0 * pi * MU * RS.powi(3)).length() < 4e-4 * 8.0 * pi * MU * RS.powi(3));
}

/// T3 at one resolution and gap: the worst relative errors over the sites of the normal and
/// the tangential self-mobility and of the sphere's force (normal push).
fn t3(vertices: usize, gap: f64) -> (f64, f64, f64) {
    let refl = SphereReflection::new(RS, EPS_N, MU).unwrap();
    let w = sphere(vertices)
        .pressed_node_errors(&CpuEvaluator::default(), &refl, near(), gap)
        .unwrap();
    (w.normal, w.tangential, w.force)
}

#[test]
fn t3_the_mesh_converges_to_the_exact_reflection_away_from_contact() {
    // At a 0.16 μm gap the data is smooth on the mesh's scale: measured 454 vertices 1.7e-4
    // (normal), 2.6e-5 (tangential), the force 6e-6; 115 vertices 4.1e-3, 5.7e-4.
    let (n4, t4, f4) = t3(454, 0.16);
    assert!(n4 < 5e-4 && t4 < 1e-4 && f4 < 5e-5, "{n4:e} {t4:e} {f4:e}");
    let (n1, t1, _) = t3(115, 0.16);
    assert!(n1 < 1e-2 && t1 < 2e-3, "{n1:e} {t1:e}");
    assert!(
        n1 / n4 > 8.0 && t1 / t4 > 8.0,
        "{n1:e}/{n4:e}, {t1:e}/{t4:e}"
    );
}

#[test]
fn t3_near_contact_the_mesh_error_falls_with_refinement() {
    // Pressed (0.005 μm, 0.6 δ) the paper's mesh is far off (measured: M_n 43× too large at
    // 115 vertices, 6.9× at 454; docs/results.md); each refinement must still bring it
    // toward the reflection, at every gap.
    for gap in [0.005, 0.02, 0.08] {
        let (n1, t1, f1) = t3(115, gap);
        let (n4, t4, f4) = t3(454, gap);
        assert!(
            n4 < n1 && t4 < t1 && f4 < f1,
            "gap {gap}: normal {n1:e} → {n4:e}, tangential {t1:e} → {t4:e}, force {f1:e} → {f4:e}"
        );
    }
}

/// T3's worst errors (normal, tangential) over the three sites of the element nearest the
/// focus of a mesh graded under it, at each gap.
fn t3_graded(h_min: f64, eps_s: f64, gaps: &[f64]) -> Vec<(f64, f64)> {
    let eval = CpuEvaluator::default();
    let g = Grading {
        h_min,
        fine_radius: 0.1,
        growth: 0.25,
        h_max: 0.11,
    };
    let mesh = graded(RS, DVec3::ZERO, near(), g).unwrap();
    let s = FixedSphere::from_mesh(mesh, RS, eps_s, MU, QuadParams::default(), &eval).unwrap();
    let refl = SphereReflection::new(RS, EPS_N, MU).unwrap();
    gaps.iter()
        .map(|&gap| {
            let w = s.pressed_node_errors(&eval, &refl, near(), gap).unwrap();
            (w.normal, w.tangential)
        })
        .collect()
}

#[test]
fn t3_a_mesh_graded_under_the_node_meets_the_reflection_at_contact() {
    // Two independent computations of a pressed node's self-mobility: the BEM on a mesh
    // graded to 0.02 μm under the node (634 vertices) with a body blob ε_S = 2.5·10⁻⁶ μm,
    // and Lamb's reflection (the singular no-slip sphere). Measured (docs/results.md, "A
    // body mesh graded under the node"): M_n 2.3e-2 / 6.1e-3 / 1.3e-3 / 2.3e-4 at gaps
    // 0.002 / 0.005 / 0.01 / 0.02 μm, M_t ≤ 3.8e-4.
    let gaps = [0.002, 0.005, 0.01, 0.02];
    let fine = t3_graded(0.02, 2.5e-6, &gaps);
    for (&gap, (&(n, t), bound)) in gaps.iter().zip(fine.iter().zip([4e-2, 1.2e-2, 3e-3, 5e-4])) {
        assert!(
            n < bound && t < 1e-3,
            "gap {gap}: normal {n:e}, tangential {t:e}"
        );
    }
    // The model's own blob (ε_S = 4·10⁻⁵ μm) on the same mesh: what is left at 0.005 μm is
    // the body's regularization, not the mesh (measured 5.1e-2: the regularized single layer
    // lets a pressed node move ≈ 5 % more than the singular one).
    let model = t3_graded(0.02, EPS_S, &[0.005]);
    assert!(
        model[0].0 > 5.0 * fine[1].0 && model[0].0 < 0.1,
        "ε_S = {EPS_S}: {:e} against {:e} at 2.5e-6",
        model[0].0,
        fine[1].0
    );
}

//! The Duffy transformation about a point p of the parametric triangle T (Duffy, SIAM J.
//! Numer. Anal. 19 (1982) 1260). T is cut into subtriangles having p as a corner; on each,
//! (u, v) ∈ [0,1]² ↦ p + u[(1 − v)(q₁ − p) + v(q₂ − p)] with Jacobian u·|det(q₁ − p, q₂ − p)|.
//! The factor u cancels the 1/r singularity of a Stokeslet placed at p, leaving a smooth
//! integrand that tensor Gauss–Legendre integrates to high accuracy.

use super::rules::gauss_legendre;

/// Parametric positions of the six nodes of a quadratic triangle (vertices, then the
/// midpoints of edges 0–1, 1–2, 2–0, as in Gmsh's 6-node triangle).
pub(crate) const NODE_PARAMS: [[f64; 2]; 6] = [
    [0.0, 0.0],
    [1.0, 0.0],
    [0.0, 1.0],
    [0.5, 0.0],
    [0.5, 0.5],
    [0.0, 0.5],
];

/// A Duffy rule about a node: points (s, t) and weights (summing to |T| = 1/2).
#[derive(Clone, Debug)]
pub struct DuffyRule {
    pub points: Vec<[f64; 2]>,
    pub weights: Vec<f64>,
}

/// The subtriangles of T with the node `local` (0..6) as first corner, each halved once more
/// through the midpoint of its far edge: narrower angles at p make the integrand smoother in
/// the angular Duffy variable (at mid-edge nodes this gains three orders of magnitude at
/// order 10).
fn subtriangles(local: usize) -> Vec<[[f64; 2]; 3]> {
    let mut out = Vec::new();
    for [p, a, b] in coarse_subtriangles(local) {
        let m = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
        out.push([p, a, m]);
        out.push([p, m, b]);
    }
    out
}

fn coarse_subtriangles(local: usize) -> Vec<[[f64; 2]; 3]> {
    let v = [NODE_PARAMS[0], NODE_PARAMS[1], NODE_PARAMS[2]];
    let p = NODE_PARAMS[local];
    match local {
        0 => vec![[v[0], v[1], v[2]]],
        1 => vec![[v[1], v[2], v[0]]],
        2 => vec![[v[2], v[0], v[1]]],
        // midpoint of edge (a, b) with opposite vertex c: (p, b, c) and (p, c, a)
        3 => vec![[p, v[1], v[2]], [p, v[2], v[0]]],
        4 => vec![[p, v[2], v[0]], [p, v[0], v[1]]],
        5 => vec![[p, v[0], v[1]], [p, v[1], v[2]]],
        _ => unreachable!("a quadratic triangle has six nodes"),
    }
}

/// The Duffy rule with `order` × `order` Gauss points on each subtriangle about node `local`.
pub(crate) fn duffy_rule(local: usize, order: usize) -> DuffyRule {
    let (x, w) = gauss_legendre(order);
    let mut points = Vec::new();
    let mut weights = Vec::new();
    for tri in subtriangles(local) {
        let (p, q1, q2) = (tri[0], tri[1], tri[2]);
        let a = [q1[0] - p[0], q1[1] - p[1]];
        let b = [q2[0] - p[0], q2[1] - p[1]];
        let det = (a[0] * b[1] - a[1] * b[0]).abs();
        for (i, &u) in x.iter().enumerate() {
            for (j, &v) in x.iter().enumerate() {
                let dir = [(1.0 - v) * a[0] + v * b[0], (1.0 - v) * a[1] + v * b[1]];
                points.push([p[0] + u * dir[0], p[1] + u * dir[1]]);
                weights.push(w[i] * w[j] * u * det);
            }
        }
    }
    DuffyRule { points, weights }
}

/// Duffy rules for all six nodes, built once per order.
#[derive(Clone, Debug)]
pub struct DuffyRules {
    pub order: usize,
    pub by_node: [DuffyRule; 6],
}

impl DuffyRules {
    pub fn new(order: usize) -> Self {
        DuffyRules {
            order,
            by_node: std::array::from_fn(|k| duffy_rule(k, order)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ 1/|x − p| over the plane triangle (p, a, b), in closed form: with h the distance from
    /// p to the line ab and σ the signed positions of a and b along it from the foot of the
    /// perpendicular, h (asinh(σ_b/h) − asinh(σ_a/h)).
    fn inverse_distance_exact(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
        let (ax, ay, bx, by) = (a[0] - p[0], a[1] - p[1], b[0] - p[0], b[1] - p[1]);
        let l = ((bx - ax).powi(2) + (by - ay).powi(2)).sqrt();
        let (ux, uy) = ((bx - ax) / l, (by - ay) / l);
        let t0 = -(ax * ux + ay * uy);
        let h = ((ax + t0 * ux).powi(2) + (ay + t0 * uy).powi(2)).sqrt();
        let (sa, sb) = (ax * ux + ay * uy, bx * ux + by * uy);
        h * ((sb / h).asinh() - (sa / h).asinh())
    }

    #[test]
    fn weights_sum_to_area_and_cancel_singularity() {
        for k in 0..6 {
            let r = duffy_rule(k, 12);
            let area: f64 = r.weights.iter().sum();
            assert!((area - 0.5).abs() < 1e-14);
            let p = NODE_PARAMS[k];
            let g = |s: f64, t: f64| 1.0 / ((s - p[0]).powi(2) + (t - p[1]).powi(2)).sqrt();
            let q: f64 = r
                .points
                .iter()
                .zip(&r.weights)
                .map(|(x, w)| w * g(x[0], x[1]))
                .sum();
            let exact: f64 = coarse_subtriangles(k)
                .iter()
                .map(|t| inverse_distance_exact(t[0], t[1], t[2]))
                .sum();
            assert!((q - exact).abs() < 1e-9 * exact, "node {k}: {q} vs {exact}");
            if k == 0 {
                assert!((exact - 2f64.sqrt() * (1.0 + 2f64.sqrt()).ln()).abs() < 1e-14);
            }
        }
    }
}

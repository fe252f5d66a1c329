//! Fixed quadrature rules.

/// A rule on the reference triangle T: points (s, t) and weights summing to |T| = 1/2.
#[derive(Clone, Debug)]
pub struct TriRule {
    pub points: Vec<[f64; 2]>,
    pub weights: Vec<f64>,
}

const R7_A1: f64 = 0.059_715_871_789_769_82;
const R7_B1: f64 = 0.470_142_064_105_115_1;
const R7_A2: f64 = 0.797_426_985_353_087_3;
const R7_B2: f64 = 0.101_286_507_323_456_3;
const R7_W0: f64 = 0.225 / 2.0;
const R7_W1: f64 = 0.132_394_152_788_506_2 / 2.0;
const R7_W2: f64 = 0.125_939_180_544_827_2 / 2.0;

/// Radon's 7-point rule, exact for polynomials of degree ≤ 5, as (s, t, weight), weights
/// summing to 1/2. In barycentric form: the centroid and two orbits of three points.
pub const RADON7: [[f64; 3]; 7] = [
    [1.0 / 3.0, 1.0 / 3.0, R7_W0],
    [R7_B1, R7_B1, R7_W1],
    [R7_A1, R7_B1, R7_W1],
    [R7_B1, R7_A1, R7_W1],
    [R7_B2, R7_B2, R7_W2],
    [R7_A2, R7_B2, R7_W2],
    [R7_B2, R7_A2, R7_W2],
];

/// Gauss–Legendre nodes and weights on [0, 1] (Newton iteration on P_n; weights sum to 1).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    assert!(n >= 1, "Gauss–Legendre needs at least one point");
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        // Initial guess (Tricomi), then Newton on P_n(z).
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            // p1 = P_n(z), p0 = P_{n-1}(z)
            dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = 0.5 * (1.0 - z);
        w[i] = 1.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// The collapsed Gauss rule with n × n points: (u, v) ∈ [0,1]² ↦ (s, t) = (u(1 − v), uv),
/// Jacobian u; exact for polynomials of degree ≤ 2n − 2 on T.
pub fn collapsed_gauss(n: usize) -> TriRule {
    let (x, w) = gauss_legendre(n);
    let mut points = Vec::with_capacity(n * n);
    let mut weights = Vec::with_capacity(n * n);
    for (i, &u) in x.iter().enumerate() {
        for (j, &v) in x.iter().enumerate() {
            points.push([u * (1.0 - v), u * v]);
            weights.push(w[i] * w[j] * u);
        }
    }
    TriRule { points, weights }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫_T s^a t^b = a! b! / (a + b + 2)!
    fn monomial_exact(a: u32, b: u32) -> f64 {
        let f = |k: u32| (1..=k).map(|x| x as f64).product::<f64>();
        f(a) * f(b) / f(a + b + 2)
    }

    #[test]
    fn gauss_legendre_integrates_degree_2n_minus_1() {
        for n in [1, 2, 5, 12, 30] {
            let (x, w) = gauss_legendre(n);
            for p in 0..(2 * n) as i32 {
                let q: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(p)).sum();
                let exact = 1.0 / (p as f64 + 1.0);
                assert!((q - exact).abs() < 1e-13, "n={n} p={p}: {q} vs {exact}");
            }
        }
    }

    #[test]
    fn radon7_is_degree_five_and_not_six() {
        for a in 0..=5u32 {
            for b in 0..=(5 - a) {
                let q: f64 = RADON7
                    .iter()
                    .map(|p| p[2] * p[0].powi(a as i32) * p[1].powi(b as i32))
                    .sum();
                assert!((q - monomial_exact(a, b)).abs() < 1e-15, "s^{a} t^{b}");
            }
        }
        let q6: f64 = RADON7.iter().map(|p| p[2] * p[0].powi(6)).sum();
        assert!((q6 - monomial_exact(6, 0)).abs() > 1e-6);
    }

    #[test]
    fn collapsed_gauss_degree() {
        for n in [2, 4, 7] {
            let r = collapsed_gauss(n);
            let deg = 2 * n as u32 - 2;
            for a in 0..=deg {
                for b in 0..=(deg - a) {
                    let q: f64 = r
                        .points
                        .iter()
                        .zip(&r.weights)
                        .map(|(p, w)| w * p[0].powi(a as i32) * p[1].powi(b as i32))
                        .sum();
                    assert!(
                        (q - monomial_exact(a, b)).abs() < 1e-14,
                        "n={n} s^{a} t^{b}"
                    );
                }
            }
        }
    }
}

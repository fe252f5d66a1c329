//! Chebyshev interpolation on a box: the nodes, the interpolating polynomials S_a, the
//! matrices that move an expansion between a box and its children, and the separable
//! application of a tensor product of 1-d matrices to a p × p × p grid of 3-vectors.

/// The 1-d Chebyshev machinery of order p (p nodes on [−1, 1]).
#[derive(Clone, Debug)]
pub(crate) struct Cheb {
    pub p: usize,
    /// x_a = cos((2a + 1)π / 2p).
    pub nodes: Vec<f64>,
    /// T_k(x_a), row a, column k.
    t_at_nodes: Vec<f64>,
    /// A_σ[n][m] = S_n(σ/2 + x_m/2) for σ = −1 (index 0) and +1 (index 1): the parent's
    /// polynomials at a child's nodes (row-major, p × p).
    pub child: [Vec<f64>; 2],
    /// The transposes of `child` (L2L).
    pub child_t: [Vec<f64>; 2],
}

impl Cheb {
    pub fn new(p: usize) -> Self {
        assert!(p >= 2, "Chebyshev order {p} < 2");
        let nodes: Vec<f64> = (0..p)
            .map(|a| ((2 * a + 1) as f64 * std::f64::consts::PI / (2 * p) as f64).cos())
            .collect();
        let mut t_at_nodes = vec![0.0; p * p];
        for (a, &x) in nodes.iter().enumerate() {
            chebyshev_t(x, &mut t_at_nodes[a * p..(a + 1) * p]);
        }
        let mut c = Cheb {
            p,
            nodes,
            t_at_nodes,
            child: [vec![0.0; p * p], vec![0.0; p * p]],
            child_t: [vec![0.0; p * p], vec![0.0; p * p]],
        };
        let mut s = vec![0.0; p];
        for (i, sigma) in [-1.0, 1.0].into_iter().enumerate() {
            for m in 0..p {
                c.weights(0.5 * sigma + 0.5 * c.nodes[m], &mut s);
                for n in 0..p {
                    c.child[i][n * p + m] = s[n];
                    c.child_t[i][m * p + n] = s[n];
                }
            }
        }
        c
    }

    /// S_a(x) = 1/p + (2/p) Σ_{k=1}^{p−1} T_k(x_a) T_k(x) for every node a, into `out`.
    pub fn weights(&self, x: f64, out: &mut [f64]) {
        let p = self.p;
        let mut t = [0.0; MAX_ORDER];
        chebyshev_t(x.clamp(-1.0, 1.0), &mut t[..p]);
        let w = 2.0 / p as f64;
        for (a, o) in out[..p].iter_mut().enumerate() {
            let row = &self.t_at_nodes[a * p..(a + 1) * p];
            let mut acc = 0.0;
            for k in 1..p {
                acc += row[k] * t[k];
            }
            *o = 1.0 / p as f64 + w * acc;
        }
    }
}

/// The largest interpolation order offered.
pub(crate) const MAX_ORDER: usize = 16;

/// T_0(x) … T_{n−1}(x) into `out` (n = out.len()).
fn chebyshev_t(x: f64, out: &mut [f64]) {
    let n = out.len();
    if n > 0 {
        out[0] = 1.0;
    }
    if n > 1 {
        out[1] = x;
    }
    for k in 2..n {
        out[k] = 2.0 * x * out[k - 1] - out[k - 2];
    }
}

/// out[a′b′c′] (+)= Σ ax[a′][a] ay[b′][b] az[c′][c] input[abc], 3 components per grid point
/// (index ((a·p + b)·p + c)·3 + j); the matrices are p × p row-major. `tmp` holds 2·3p³.
pub(crate) fn apply3(
    p: usize,
    ax: &[f64],
    ay: &[f64],
    az: &[f64],
    input: &[f64],
    out: &mut [f64],
    tmp: &mut Vec<f64>,
) {
    let n3 = 3 * p * p * p;
    tmp.clear();
    tmp.resize(2 * n3, 0.0);
    let (t1, t2) = tmp.split_at_mut(n3);
    // along z: t1[a][b][c'] = Σ_c az[c'][c] in[a][b][c]
    for ab in 0..p * p {
        let src = &input[ab * 3 * p..(ab + 1) * 3 * p];
        let dst = &mut t1[ab * 3 * p..(ab + 1) * 3 * p];
        for c2 in 0..p {
            let row = &az[c2 * p..(c2 + 1) * p];
            let mut v = [0.0; 3];
            for c in 0..p {
                let w = row[c];
                v[0] += w * src[3 * c];
                v[1] += w * src[3 * c + 1];
                v[2] += w * src[3 * c + 2];
            }
            dst[3 * c2..3 * c2 + 3].copy_from_slice(&v);
        }
    }
    // along y: t2[a][b'][c] = Σ_b ay[b'][b] t1[a][b][c]
    let plane = 3 * p;
    for a in 0..p {
        let base = a * p * plane;
        for b2 in 0..p {
            let dst = base + b2 * plane;
            for b in 0..p {
                let w = ay[b2 * p + b];
                let src = base + b * plane;
                for q in 0..plane {
                    t2[dst + q] += w * t1[src + q];
                }
            }
        }
    }
    // along x: out[a'][b][c] += Σ_a ax[a'][a] t2[a][b][c]
    let slab = p * plane;
    for a2 in 0..p {
        let dst = &mut out[a2 * slab..(a2 + 1) * slab];
        for a in 0..p {
            let w = ax[a2 * p + a];
            let src = &t2[a * slab..(a + 1) * slab];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += w * s;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interpolant reproduces polynomials of degree < p exactly.
    #[test]
    fn interpolation_is_exact_for_low_degree_polynomials() {
        let c = Cheb::new(6);
        let f = |x: f64| 1.0 - 2.0 * x + 0.5 * x.powi(3) - x.powi(5);
        let mut w = vec![0.0; 6];
        for &x in &[-1.0, -0.37, 0.0, 0.81, 1.0] {
            c.weights(x, &mut w);
            let v: f64 = (0..6).map(|a| w[a] * f(c.nodes[a])).sum();
            assert!((v - f(x)).abs() < 1e-13, "{x}: {v} vs {}", f(x));
        }
    }

    /// apply3 with the identity along two axes is the 1-d matrix along the third.
    #[test]
    fn separable_application_matches_the_dense_product() {
        let p = 3;
        let c = Cheb::new(p);
        let input: Vec<f64> = (0..3 * p * p * p)
            .map(|i| (i as f64 * 0.37).sin())
            .collect();
        let mut out = vec![0.0; input.len()];
        let mut tmp = Vec::new();
        apply3(
            p,
            &c.child[0],
            &c.child[1],
            &c.child_t[0],
            &input,
            &mut out,
            &mut tmp,
        );
        for a2 in 0..p {
            for b2 in 0..p {
                for c2 in 0..p {
                    for j in 0..3 {
                        let mut v = 0.0;
                        for a in 0..p {
                            for b in 0..p {
                                for cc in 0..p {
                                    v += c.child[0][a2 * p + a]
                                        * c.child[1][b2 * p + b]
                                        * c.child_t[0][c2 * p + cc]
                                        * input[((a * p + b) * p + cc) * 3 + j];
                                }
                            }
                        }
                        let got = out[((a2 * p + b2) * p + c2) * 3 + j];
                        assert!((got - v).abs() < 1e-14, "{got} vs {v}");
                    }
                }
            }
        }
    }
}

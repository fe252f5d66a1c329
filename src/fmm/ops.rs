//! The translation operators of one level (Fong & Darve's black-box FMM, J. Comput. Phys.
//! 228 (2009)): the kernel between the Chebyshev nodes of two well-separated boxes, K_o for
//! each of the 316 offsets o ∈ [−3, 3]³ \ [−1, 1]³, compressed in one basis U that every
//! offset shares. Because S_ε is even and symmetric, K_{−o} = K_oᵀ, so the fat matrix
//! [K_o …] and the thin one [K_o; …] have the same left singular vectors: U is the leading
//! eigenvectors of G = Σ_o K_o K_oᵀ, kept down to σ_k ≥ tolerance·σ_0, and each offset's
//! operator is C_o = Uᵀ K_o U (k × k).

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par, Side};

use super::cheb::Cheb;

/// The offsets' slots: index (o + 3) in base 7.
pub(crate) fn offset_index(o: [i64; 3]) -> usize {
    ((o[0] + 3) * 49 + (o[1] + 3) * 7 + (o[2] + 3)) as usize
}

/// The 316 offsets of well-separated boxes whose parents touch, in a fixed order.
pub(crate) fn far_offsets() -> Vec<[i64; 3]> {
    let mut v = Vec::new();
    for i in -3..=3i64 {
        for j in -3..=3i64 {
            for k in -3..=3i64 {
                if i.abs().max(j.abs()).max(k.abs()) >= 2 {
                    v.push([i, j, k]);
                }
            }
        }
    }
    v
}

/// One level's operators.
#[derive(Debug)]
pub(crate) struct LevelOps {
    /// What they were made for: order, tolerance and ε² bits, the box side's exponent.
    pub key: (usize, u64, u64, i32),
    /// The rank kept.
    pub rank: usize,
    /// U, 3p³ × k, column-major.
    pub u: Vec<f64>,
    /// C_o, k × k column-major, by [`offset_index`] (empty for the near offsets).
    pub c: Vec<Vec<f64>>,
}

/// 8πμ S_ε(d) as a symmetric 3 × 3 (row-major).
#[inline]
fn tensor(d: [f64; 3], eps2: f64) -> [f64; 9] {
    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let s = r2 + eps2;
    let h2 = 1.0 / (s * s.sqrt());
    let h1 = (s + eps2) * h2;
    let mut t = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            t[3 * i + j] = d[i] * d[j] * h2 + if i == j { h1 } else { 0.0 };
        }
    }
    t
}

/// K_o into `k` (3p³ × 3p³ column block of a larger matrix, at column `col0`).
fn fill_kernel(cheb: &Cheb, side: f64, eps2: f64, o: [i64; 3], k: &mut Mat<f64>, col0: usize) {
    let p = cheb.p;
    let half = 0.5 * side;
    let node = |m: usize| {
        let (a, b, c) = (m / (p * p), (m / p) % p, m % p);
        [cheb.nodes[a], cheb.nodes[b], cheb.nodes[c]]
    };
    let p3 = p * p * p;
    for m in 0..p3 {
        let xm = node(m);
        for n in 0..p3 {
            let yn = node(n);
            let d = [
                side * o[0] as f64 + half * (xm[0] - yn[0]),
                side * o[1] as f64 + half * (xm[1] - yn[1]),
                side * o[2] as f64 + half * (xm[2] - yn[2]),
            ];
            let t = tensor(d, eps2);
            for i in 0..3 {
                for j in 0..3 {
                    k[(3 * m + i, col0 + 3 * n + j)] = t[3 * i + j];
                }
            }
        }
    }
}

impl LevelOps {
    /// The operators for boxes of side `2^{exponent/4}` μm.
    pub fn build(cheb: &Cheb, tolerance: f64, eps2: f64, exponent: i32) -> LevelOps {
        let side = super::tree::side_of(exponent);
        let n3 = 3 * cheb.p.pow(3);
        let all = far_offsets();
        let chunk = 8;
        let mut g = Mat::<f64>::zeros(n3, n3);
        let mut block = Mat::<f64>::zeros(n3, chunk * n3);
        for group in all.chunks(chunk) {
            if group.len() < chunk {
                block = Mat::<f64>::zeros(n3, group.len() * n3);
            }
            for (q, &o) in group.iter().enumerate() {
                fill_kernel(cheb, side, eps2, o, &mut block, q * n3);
            }
            matmul(
                &mut g,
                Accum::Add,
                &block,
                block.transpose(),
                1.0,
                Par::rayon(0),
            );
        }
        let evd = g
            .self_adjoint_eigen(Side::Lower)
            .expect("the eigendecomposition of a symmetric matrix converges");
        let s = evd.S().column_vector();
        // eigenvalues ascending: λ = σ²
        let top = s[n3 - 1].max(0.0).sqrt();
        let rank = (0..n3)
            .rev()
            .take_while(|&i| s[i].max(0.0).sqrt() >= tolerance * top)
            .count()
            .max(1);
        let mut u = Mat::<f64>::zeros(n3, rank);
        for r in 0..rank {
            for i in 0..n3 {
                u[(i, r)] = evd.U()[(i, n3 - 1 - r)];
            }
        }
        let mut c = vec![Vec::new(); 343];
        let mut ko = Mat::<f64>::zeros(n3, n3);
        let mut ku = Mat::<f64>::zeros(n3, rank);
        let mut co = Mat::<f64>::zeros(rank, rank);
        for &o in &all {
            fill_kernel(cheb, side, eps2, o, &mut ko, 0);
            matmul(&mut ku, Accum::Replace, &ko, &u, 1.0, Par::rayon(0));
            matmul(
                &mut co,
                Accum::Replace,
                u.transpose(),
                &ku,
                1.0,
                Par::rayon(0),
            );
            let mut v = vec![0.0; rank * rank];
            for j in 0..rank {
                for i in 0..rank {
                    v[j * rank + i] = co[(i, j)];
                }
            }
            c[offset_index(o)] = v;
        }
        let mut uflat = vec![0.0; n3 * rank];
        for r in 0..rank {
            for i in 0..n3 {
                uflat[r * n3 + i] = u[(i, r)];
            }
        }
        LevelOps {
            key: (cheb.p, tolerance.to_bits(), eps2.to_bits(), exponent),
            rank,
            u: uflat,
            c,
        }
    }
}

//! A dense matrix stored by blocks, the blocks between well-separated clusters of unknowns as
//! low-rank products: the explicit inverse of the swimmer system, applied once per
//! right-hand side.
//!
//! The inverse of a boundary-element single-layer matrix is data-sparse: its block between
//! two parts of the surface that are apart has a rank that falls with the distance (the
//! swimmer is slender, so clusters are slabs across its axis). Blocks whose column-pivoted
//! QR falls below `tolerance` × (the largest pivot of the whole matrix) early enough are
//! kept as U W (U: m × k orthonormal, W = R₁..ₖ Pᵀ), the others densely. At the default
//! resolution that stores 0.56 of the dense matrix, and the product with a vector (memory-
//! bound) takes 3.5 ms against 7.3 ms dense (criterion, `benches/assembly.rs`). A block's
//! truncation error is typically a small multiple of its first dropped pivot, so the
//! product's error is ~10⁻¹³ of ‖A⁻¹‖‖x‖ at the default tolerance (unit test below), far
//! below the coupling's tolerance and the brute-force comparison's 10⁻⁹.

use faer::linalg::matmul::matmul;
use faer::prelude::*;
use faer::{Accum, Par};
use rayon::prelude::*;

/// Q, R and the column order of a block's column-pivoted QR.
type PivotedQr = (Mat<f64>, Mat<f64>, Vec<usize>);

enum Block {
    Dense(Mat<f64>),
    LowRank { u: Mat<f64>, w: Mat<f64> },
}

/// The matrix, with its rows and columns permuted so that clusters are contiguous.
pub(crate) struct BlockedMatrix {
    n: usize,
    /// perm[i]: the original index of permuted index i.
    perm: Vec<usize>,
    /// Cluster boundaries in permuted indices.
    offsets: Vec<usize>,
    /// Row-major over clusters: blocks[I · nc + J].
    blocks: Vec<Block>,
}

impl BlockedMatrix {
    /// Store `a` (n × n) by the clusters `clusters` (original indices; together a partition
    /// of 0..n), compressing the blocks between clusters that are not neighbours in the
    /// list at relative `tolerance` (0: keep everything dense).
    pub fn new(a: MatRef<'_, f64>, clusters: &[Vec<usize>], tolerance: f64) -> Self {
        let n = a.nrows();
        assert_eq!(a.ncols(), n, "square matrix");
        let perm: Vec<usize> = clusters.iter().flatten().copied().collect();
        assert_eq!(perm.len(), n, "the clusters must partition the indices");
        let mut offsets = vec![0];
        for c in clusters {
            offsets.push(offsets.last().unwrap() + c.len());
        }
        let nc = clusters.len();
        let dense = |i: usize, j: usize| {
            Mat::from_fn(clusters[i].len(), clusters[j].len(), |r, c| {
                a[(clusters[i][r], clusters[j][c])]
            })
        };
        let pairs: Vec<(usize, usize)> =
            (0..nc).flat_map(|i| (0..nc).map(move |j| (i, j))).collect();
        // Candidates: column-pivoted QR of every block between non-neighbours.
        let compress = tolerance > 0.0;
        let qrs: Vec<Option<PivotedQr>> = pairs
            .par_iter()
            .map(|&(i, j)| {
                if !compress || i.abs_diff(j) < 2 {
                    return None;
                }
                let b = dense(i, j);
                let qr = b.col_piv_qr();
                let (fwd, _) = qr.P().arrays();
                Some((qr.compute_thin_Q(), qr.R().to_owned(), fwd.to_vec()))
            })
            .collect();
        let scale = qrs
            .iter()
            .flatten()
            .map(|(_, r, _)| r[(0, 0)].abs())
            .fold(0.0, f64::max)
            .max(a.norm_max());
        let blocks = pairs
            .par_iter()
            .zip(qrs)
            .map(|(&(i, j), qr)| {
                let Some((q, r, fwd)) = qr else {
                    return Block::Dense(dense(i, j));
                };
                let (m, nn) = (q.nrows(), r.ncols());
                let kmax = r.nrows().min(nn);
                let k = (0..kmax)
                    .take_while(|&d| r[(d, d)].abs() > tolerance * scale)
                    .count();
                if k * (m + nn) >= m * nn * 4 / 5 {
                    return Block::Dense(dense(i, j));
                }
                let u = q.subcols(0, k).to_owned();
                // B P = Q R, so B = Q R Pᵀ: column c of R is column fwd[c] of B.
                let mut w = Mat::zeros(k, nn);
                for c in 0..nn {
                    for row in 0..k.min(c + 1) {
                        w[(row, fwd[c])] = r[(row, c)];
                    }
                }
                Block::LowRank { u, w }
            })
            .collect();
        BlockedMatrix {
            n,
            perm,
            offsets,
            blocks,
        }
    }

    /// Entries stored, relative to the dense n².
    pub(crate) fn storage_ratio(&self) -> f64 {
        let stored: usize = self
            .blocks
            .iter()
            .map(|b| match b {
                Block::Dense(d) => d.nrows() * d.ncols(),
                Block::LowRank { u, w } => u.nrows() * u.ncols() + w.nrows() * w.ncols(),
            })
            .sum();
        stored as f64 / (self.n * self.n) as f64
    }

    /// y = A x.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        let y = self.apply_many(MatRef::from_column_major_slice(x, x.len(), 1));
        y.col(0).iter().copied().collect()
    }

    /// Y = A X for several columns.
    pub(crate) fn apply_many(&self, x: MatRef<'_, f64>) -> Mat<f64> {
        assert_eq!(x.nrows(), self.n, "vector length");
        let k = x.ncols();
        let nc = self.offsets.len() - 1;
        let xp = Mat::from_fn(self.n, k, |i, c| x[(self.perm[i], c)]);
        let rows = |j: usize| self.offsets[j + 1] - self.offsets[j];
        let parts: Vec<Mat<f64>> = (0..nc)
            .into_par_iter()
            .map(|i| {
                let mut y = Mat::<f64>::zeros(rows(i), k);
                for j in 0..nc {
                    let xj = xp.subrows(self.offsets[j], rows(j));
                    match &self.blocks[i * nc + j] {
                        Block::Dense(d) => matmul(&mut y, Accum::Add, d, xj, 1.0, Par::Seq),
                        Block::LowRank { u, w } => {
                            let mut t = Mat::<f64>::zeros(w.nrows(), k);
                            matmul(&mut t, Accum::Replace, w, xj, 1.0, Par::Seq);
                            matmul(&mut y, Accum::Add, u, &t, 1.0, Par::Seq);
                        }
                    }
                }
                y
            })
            .collect();
        let mut out = Mat::zeros(self.n, k);
        for (i, y) in parts.iter().enumerate() {
            for c in 0..k {
                for r in 0..y.nrows() {
                    out[(self.perm[self.offsets[i] + r], c)] = y[(r, c)];
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth kernel matrix on points along a line (far blocks of low rank), against the
    /// dense product.
    #[test]
    fn product_equals_the_dense_one() {
        let n = 600;
        let pts: Vec<f64> = (0..n)
            .map(|i| (i as f64 * 0.37).sin() * 0.1 + i as f64 / 60.0)
            .collect();
        let a = Mat::from_fn(n, n, |i, j| {
            let d = pts[i] - pts[j];
            1.0 / (d * d + 0.01).sqrt() + if i == j { 5.0 } else { 0.0 }
        });
        // Clusters by position (points are nearly sorted already), in scrambled index order.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&x, &y| pts[x].total_cmp(&pts[y]));
        let clusters: Vec<Vec<usize>> = order.chunks(75).map(|c| c.to_vec()).collect();
        let b = BlockedMatrix::new(a.as_ref(), &clusters, 1e-14);
        assert!(b.storage_ratio() < 0.6, "ratio {}", b.storage_ratio());
        let x: Vec<f64> = (0..n)
            .map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0)
            .collect();
        let y = b.apply(&x);
        let yd = &a * ColRef::from_slice(&x);
        // Norm-wise: |y − A x| ≤ 1e-13 ‖A‖_F |x|.
        let scale = a.norm_l2() * ColRef::from_slice(&x).norm_l2();
        let err = (0..n).map(|i| (y[i] - yd[i]).powi(2)).sum::<f64>().sqrt();
        assert!(err <= 1e-13 * scale, "error {err:.3e} of {scale:.3e}");
        let dense = BlockedMatrix::new(a.as_ref(), &clusters, 0.0);
        assert_eq!(dense.storage_ratio(), 1.0);
        let many = b.apply_many(Mat::from_fn(n, 2, |i, c| x[i] * (c + 1) as f64).as_ref());
        for i in 0..n {
            assert!((many[(i, 1)] - 2.0 * y[i]).abs() <= 1e-15 * scale);
        }
    }
}

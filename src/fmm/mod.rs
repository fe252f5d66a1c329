//! A fast multipole method for the network's sums: u_i = Σ_j S_ε(x_i − y_j) f_j over many
//! targets and sources at a cost that grows linearly with their number.
//!
//! The method is Fong & Darve's black-box FMM (J. Comput. Phys. 228 (2009) 8712), written
//! for the regularized Stokeslet itself: the kernel is smooth at any distance (ε > 0), so its
//! Chebyshev interpolant of order p on two well-separated boxes converges spectrally and
//! the far field is that interpolant; the near field (a leaf and its 26 neighbours) is the
//! direct sum of [`crate::kernel::sums`], in f32 where the tolerance allows
//! ([`FmmParams::single`]: the points about the leaf's centre, [`LocalSoa`]). The 3 × 3 kernel is interpolated whole (no
//! decomposition into harmonic potentials, so no cancellation of large terms), and each
//! level's 316 translation operators share one SVD basis (see [`ops`]). The tree is
//! uniform (see [`tree`]), rebuilt at every call (the points move); the operators depend
//! only on the box side, ε, p and the tolerance and are kept between calls.
//!
//! Deterministic: sorted keys and binary searches (no hash maps), every target's sum in a
//! fixed order whatever the number of threads.

mod cheb;
mod ops;
mod tree;

use std::sync::{Arc, Mutex};
use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use crate::kernel::sums::{self, LocalSoa, PointSoa};
use cheb::{apply3, Cheb, MAX_ORDER};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use ops::{offset_index, LevelOps};
use tree::{decode, shifted, CostModel, Octree};

/// How the far field is made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FmmParams {
    /// Chebyshev order p (p³ nodes per box).
    pub order: usize,
    /// Singular values of the translation operators kept down to this fraction of the
    /// largest.
    pub tolerance: f64,
    /// The near field's kernel in f32 ([`LocalSoa::velocity`], relative error ≈ 10⁻⁶), and
    /// so the FMM evaluator's direct sums ([`PointSoa::velocity_single`]): where the far
    /// field is asked for no better than [`SINGLE_FROM_TOLERANCE`].
    pub single: bool,
}

/// The tightest tolerance at which the near field (and an FMM evaluator's direct sums)
/// go through the f32 kernel: its error (≈ 10⁻⁶, measured in tests/fmm.rs) is then at most a
/// tenth of the tolerance.
pub const SINGLE_FROM_TOLERANCE: f64 = 1e-5;

impl FmmParams {
    /// The order and truncation that give a relative far-field error of about `tol`
    /// (measured: docs/results.md, "The fast multipole method").
    ///
    /// Measured on a disturbed lattice of 2·10⁴ nodes with random forces: the error of
    /// order p with every singular value kept is about 5.8·10⁻⁴ · 4.7^{−(p−4)} (the
    /// interpolation's), and a truncation τ adds about 2.2 τ; so p is the lowest order whose
    /// own error is below 0.7 tol, and τ = tol/4.
    pub fn for_tolerance(tol: f64) -> FmmParams {
        let need = (5.8e-4 / (0.7 * tol)).ln() / 4.7f64.ln();
        FmmParams {
            order: (4 + need.ceil().max(-1.0) as i64).clamp(3, 12) as usize,
            tolerance: tol / 4.0,
            single: tol >= SINGLE_FROM_TOLERANCE,
        }
    }

    /// Why these parameters cannot be used, if they cannot.
    pub fn check(&self) -> Result<(), String> {
        if !(2..=MAX_ORDER).contains(&self.order) {
            return Err(format!(
                "Chebyshev order {} outside 2..={MAX_ORDER}",
                self.order
            ));
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(format!("truncation {} outside (0, 1)", self.tolerance));
        }
        Ok(())
    }
}

/// What the last evaluations did (for `swimnet bench`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct FmmStats {
    /// Evaluations through the tree, and those declined (no tree pays: the caller summed
    /// them directly).
    pub calls: u64,
    pub declined: u64,
    /// Of the last evaluation through the tree: depth, leaves with sources, the rank kept
    /// per level (2..=depth), target–source pairs summed exactly, box pairs translated.
    pub depth: usize,
    pub leaves: usize,
    pub ranks: Vec<usize>,
    pub near_pairs: u64,
    pub far_box_pairs: u64,
    /// Seconds in all evaluations, and of those in making operators, building trees, the
    /// upward pass (P2M, M2M, compression), the translations (M2L, L2L) and the leaves
    /// (L2P and the exact near field).
    pub seconds: f64,
    pub operator_seconds: f64,
    pub tree_seconds: f64,
    pub upward_seconds: f64,
    pub translation_seconds: f64,
    pub leaf_seconds: f64,
}

/// The method with its kept operators.
#[derive(Debug)]
pub struct Fmm {
    pub params: FmmParams,
    cheb: Cheb,
    ops: Mutex<Vec<Arc<LevelOps>>>,
    stats: Mutex<FmmStats>,
}

/// Boxes per block of the translations' matrix products (fixed: the sums' order does not
/// depend on the number of threads).
const COLUMNS: usize = 32;

/// The 27 displacements of a box's neighbourhood (itself included).
const NEIGHBOURS: [[i64; 3]; 27] = {
    let mut v = [[0i64; 3]; 27];
    let mut i = 0;
    while i < 27 {
        v[i] = [
            (i / 9) as i64 - 1,
            ((i / 3) % 3) as i64 - 1,
            (i % 3) as i64 - 1,
        ];
        i += 1;
    }
    v
};

/// Operators kept at most (a run meets a few box sides; at order 6 one level's take 70 MB).
const KEEP_OPS: usize = 16;

impl Fmm {
    /// The method with `params` (panics on parameters [`FmmParams::check`] refuses: the
    /// config's `run.fmm_tolerance` is validated before, and `for_tolerance` gives valid ones).
    pub fn new(params: FmmParams) -> Fmm {
        if let Err(why) = params.check() {
            panic!("FMM parameters: {why}");
        }
        Fmm {
            params,
            cheb: Cheb::new(params.order),
            ops: Mutex::new(Vec::new()),
            stats: Mutex::new(FmmStats::default()),
        }
    }

    pub fn stats(&self) -> FmmStats {
        self.stats.lock().expect("stats").clone()
    }

    /// The cost model of the tree's depth (measured on this machine's kind, one thread:
    /// 1.1 ns per directly summed pair, 1.0 in the near field (with its L2P) with the f64
    /// kernel, 0.35 and 0.3 with the f32 one, 0.06 ns per multiply–add of the translations'
    /// matrix products), with the rank of the operators kept so far (before any, 5p²: the
    /// ranks measured at the default truncation are 90 at p = 4 and 167 at p = 6; a guess
    /// much above them would decline every tree of a run, and so never make an operator).
    fn cost(&self) -> CostModel {
        let n3 = 3 * self.params.order.pow(3);
        let p2 = self.params.order.pow(2);
        let k = self
            .ops
            .lock()
            .expect("ops")
            .last()
            .map_or((5 * p2).min(n3), |o| o.rank) as f64;
        let (pair, near_pair) = if self.params.single {
            (0.35e-9, 0.3e-9)
        } else {
            (1.1e-9, 1.0e-9)
        };
        CostModel {
            pair,
            near_pair,
            m2l: 0.06e-9 * k * k,
            per_box: 0.1e-9 * (2.0 * n3 as f64 * k) + 1e-6,
        }
    }

    fn ops_for(&self, exponent: i32, eps2: f64) -> Arc<LevelOps> {
        let key = (
            self.params.order,
            self.params.tolerance.to_bits(),
            eps2.to_bits(),
            exponent,
        );
        {
            // least recently used last out: a hit moves to the back
            let mut kept = self.ops.lock().expect("ops");
            if let Some(i) = kept.iter().position(|o| o.key == key) {
                let o = kept.remove(i);
                kept.push(o.clone());
                return o;
            }
        }
        let o = Arc::new(LevelOps::build(
            &self.cheb,
            self.params.tolerance,
            eps2,
            exponent,
        ));
        let mut kept = self.ops.lock().expect("ops");
        if kept.len() >= KEEP_OPS {
            kept.remove(0);
        }
        kept.push(o.clone());
        o
    }

    /// out_i = Σ_j 8πμ S_ε(x_i − y_j) f_j (the factor 1/(8πμ) left out), `eps2` = ε², through
    /// the tree: true. False where the cost model says no tree pays (or all points sit in one
    /// place): `out` is then untouched and the caller sums directly.
    pub fn velocities(
        &self,
        targets: &[DVec3],
        sources: &[DVec3],
        forces: &[DVec3],
        eps2: f64,
        out: &mut [DVec3],
    ) -> bool {
        assert_eq!(sources.len(), forces.len(), "one force per source");
        assert_eq!(targets.len(), out.len(), "one output per target");
        let t0 = Instant::now();
        let tree = Octree::build(targets, sources, &self.cost());
        self.stats.lock().expect("stats").tree_seconds += t0.elapsed().as_secs_f64();
        let Some(tree) = tree else {
            let mut s = self.stats.lock().expect("stats");
            s.declined += 1;
            s.seconds += t0.elapsed().as_secs_f64();
            return false;
        };
        let (near, far, ranks) = self.through_tree(&tree, targets, sources, forces, eps2, out);
        let mut s = self.stats.lock().expect("stats");
        s.calls += 1;
        s.depth = tree.depth;
        s.leaves = tree.src_leaves.len();
        s.near_pairs = near;
        s.far_box_pairs = far;
        s.ranks = ranks;
        s.seconds += t0.elapsed().as_secs_f64();
        true
    }

    fn through_tree(
        &self,
        tree: &Octree,
        targets: &[DVec3],
        sources: &[DVec3],
        forces: &[DVec3],
        eps2: f64,
        out: &mut [DVec3],
    ) -> (u64, u64, Vec<usize>) {
        let cheb = &self.cheb;
        let p = cheb.p;
        let n3 = 3 * p * p * p;
        let depth = tree.depth;
        let mut clock = Instant::now();
        let mut lap = |f: fn(&mut FmmStats) -> &mut f64| {
            *f(&mut self.stats.lock().expect("stats")) += clock.elapsed().as_secs_f64();
            clock = Instant::now();
        };
        let sp: Vec<DVec3> = tree.src_order.iter().map(|&i| sources[i]).collect();
        let sf: Vec<DVec3> = tree.src_order.iter().map(|&i| forces[i]).collect();
        let ops: Vec<Option<Arc<LevelOps>>> = (0..=depth)
            .map(|l| {
                (l >= 2).then(|| self.ops_for(tree.leaf_exponent + 4 * (depth - l) as i32, eps2))
            })
            .collect();

        lap(|s| &mut s.operator_seconds);
        // upward: P2M at the leaves, M2M to level 2
        let mut w: Vec<Vec<f64>> = vec![Vec::new(); depth + 1];
        let half_leaf = 0.5 * tree.side(depth);
        let mut wl = vec![0.0; tree.src_leaves.len() * n3];
        wl.par_chunks_mut(n3)
            .zip(tree.src_leaves.par_iter())
            .for_each(|(wb, (key, range))| {
                let c = tree.centre(depth, *key);
                let (mut sx, mut sy, mut sz) =
                    ([0.0; MAX_ORDER], [0.0; MAX_ORDER], [0.0; MAX_ORDER]);
                for j in range.clone() {
                    let xi = (sp[j] - c) / half_leaf;
                    cheb.weights(xi.x, &mut sx);
                    cheb.weights(xi.y, &mut sy);
                    cheb.weights(xi.z, &mut sz);
                    // S_c(z) f, then added into each (a, b) row with S_a S_b
                    let f = sf[j];
                    let mut v = [0.0; 3 * MAX_ORDER];
                    for cc in 0..p {
                        v[3 * cc] = sz[cc] * f.x;
                        v[3 * cc + 1] = sz[cc] * f.y;
                        v[3 * cc + 2] = sz[cc] * f.z;
                    }
                    for a in 0..p {
                        for b in 0..p {
                            let sab = sx[a] * sy[b];
                            let row = &mut wb[(a * p + b) * 3 * p..(a * p + b + 1) * 3 * p];
                            for (r, vc) in row.iter_mut().zip(&v[..3 * p]) {
                                *r += sab * vc;
                            }
                        }
                    }
                }
            });
        w[depth] = wl;
        for l in (2..depth).rev() {
            let children = &tree.src_boxes[l + 1];
            let wc = &w[l + 1];
            let mut wp = vec![0.0; tree.src_boxes[l].len() * n3];
            wp.par_chunks_mut(n3)
                .zip(tree.src_boxes[l].par_iter())
                .for_each_init(Vec::new, |tmp, (wb, &key)| {
                    let first = children.partition_point(|&k| k < key << 3);
                    let last = children.partition_point(|&k| k < (key << 3) + 8);
                    for (ci, &ck) in children[first..last].iter().enumerate() {
                        let [bx, by, bz] = [(ck >> 2) & 1, (ck >> 1) & 1, ck & 1];
                        apply3(
                            p,
                            &cheb.child[bx as usize],
                            &cheb.child[by as usize],
                            &cheb.child[bz as usize],
                            &wc[(first + ci) * n3..(first + ci + 1) * n3],
                            wb,
                            tmp,
                        );
                    }
                });
            w[l] = wp;
        }

        // compressed multipoles W̃ = Uᵀ W per level (k × boxes, column-major)
        let wt: Vec<Vec<f64>> = (0..=depth)
            .map(|l| match &ops[l] {
                None => Vec::new(),
                Some(o) => {
                    let k = o.rank;
                    let u = MatRef::from_column_major_slice(&o.u, n3, k);
                    let mut v = vec![0.0; tree.src_boxes[l].len() * k];
                    v.par_chunks_mut(k * COLUMNS)
                        .zip(w[l].par_chunks(n3 * COLUMNS))
                        .for_each(|(t, wb)| {
                            let m = wb.len() / n3;
                            let mut t = MatMut::from_column_major_slice_mut(t, k, m);
                            let wb = MatRef::from_column_major_slice(wb, n3, m);
                            matmul(&mut t, Accum::Replace, u.transpose(), wb, 1.0, Par::Seq);
                        });
                    v
                }
            })
            .collect();
        drop(w);
        lap(|s| &mut s.upward_seconds);

        // downward: M2L (blocks of target boxes, one product per offset) and L2L
        let mut far_pairs = 0u64;
        let mut lfull_parent: Vec<f64> = Vec::new();
        for l in 2..=depth {
            let o = ops[l].as_ref().expect("operators from level 2");
            let k = o.rank;
            let u = MatRef::from_column_major_slice(&o.u, n3, k);
            let tb = &tree.tgt_boxes[l];
            let sb = &tree.src_boxes[l];
            let parents = &tree.tgt_boxes[l - 1];
            let wtl = &wt[l];
            let mut lf = vec![0.0; tb.len() * n3];
            let pairs: u64 = lf
                .par_chunks_mut(n3 * COLUMNS)
                .zip(tb.par_chunks(COLUMNS))
                .map(|(lb, keys)| {
                    let m = keys.len();
                    let mut lt = Mat::<f64>::zeros(k, m);
                    let mut x = Mat::<f64>::zeros(k, m);
                    let mut y = Mat::<f64>::zeros(k, m);
                    // the interaction list of each box: the children of its parent's
                    // neighbours that do not touch it, bucketed by offset
                    let mut buckets: Vec<Vec<(usize, usize)>> = vec![Vec::new(); 343];
                    for (j, &key) in keys.iter().enumerate() {
                        let tc = decode(key);
                        for d in NEIGHBOURS {
                            let Some(pn) = shifted(key >> 3, d, l - 1) else {
                                continue;
                            };
                            let first = sb.partition_point(|&k| k < pn << 3);
                            let last = sb.partition_point(|&k| k < (pn << 3) + 8);
                            for (si, &sk) in sb.iter().enumerate().take(last).skip(first) {
                                let sc = decode(sk);
                                let off = [
                                    tc[0] as i64 - sc[0] as i64,
                                    tc[1] as i64 - sc[1] as i64,
                                    tc[2] as i64 - sc[2] as i64,
                                ];
                                if off.iter().all(|v| v.abs() <= 1) {
                                    continue;
                                }
                                buckets[offset_index(off)].push((j, si));
                            }
                        }
                    }
                    let mut n = 0u64;
                    for (oi, cols) in buckets.iter().enumerate() {
                        if cols.is_empty() {
                            continue;
                        }
                        n += cols.len() as u64;
                        let q = cols.len();
                        for (c, &(_, si)) in cols.iter().enumerate() {
                            x.col_as_slice_mut(c)
                                .copy_from_slice(&wtl[si * k..(si + 1) * k]);
                        }
                        let cm = MatRef::from_column_major_slice(&o.c[oi], k, k);
                        matmul(
                            y.as_mut().subcols_mut(0, q),
                            Accum::Replace,
                            cm,
                            x.as_ref().subcols(0, q),
                            1.0,
                            Par::Seq,
                        );
                        for (c, &(j, _)) in cols.iter().enumerate() {
                            let add = y.col_as_slice(c);
                            for (l, a) in lt.col_as_slice_mut(j).iter_mut().zip(add) {
                                *l += a;
                            }
                        }
                    }
                    // L = U L̃, + the parent's local expansion interpolated (L2L)
                    let mut lm = MatMut::from_column_major_slice_mut(lb, n3, m);
                    matmul(&mut lm, Accum::Replace, u, &lt, 1.0, Par::Seq);
                    if l > 2 {
                        let mut tmp = Vec::new();
                        for (j, &key) in keys.iter().enumerate() {
                            let Ok(pi) = parents.binary_search(&(key >> 3)) else {
                                continue;
                            };
                            let [bx, by, bz] = [(key >> 2) & 1, (key >> 1) & 1, key & 1];
                            apply3(
                                p,
                                &cheb.child_t[bx as usize],
                                &cheb.child_t[by as usize],
                                &cheb.child_t[bz as usize],
                                &lfull_parent[pi * n3..(pi + 1) * n3],
                                &mut lb[j * n3..(j + 1) * n3],
                                &mut tmp,
                            );
                        }
                    }
                    n
                })
                .sum();
            far_pairs += pairs;
            lfull_parent = lf;
        }

        lap(|s| &mut s.translation_seconds);
        // leaves: L2P and the exact near field (f32 where asked and the points allow)
        let single_scale = if self.params.single {
            sums::single_scale(&sp, &sf).filter(|_| sums::in_single_range(targets))
        } else {
            None
        };
        let leaves = &tree.src_leaves;
        let leaf_keys: Vec<u64> = leaves.iter().map(|l| l.0).collect();
        let mut sorted_out = vec![DVec3::ZERO; targets.len()];
        let mut chunks: Vec<&mut [DVec3]> = Vec::with_capacity(tree.tgt_leaves.len());
        let mut rest = sorted_out.as_mut_slice();
        for (_, r) in &tree.tgt_leaves {
            let (a, b) = rest.split_at_mut(r.len());
            chunks.push(a);
            rest = b;
        }
        let near_pairs: u64 = chunks
            .into_par_iter()
            .enumerate()
            .map(|(ti, o)| {
                let (key, range) = &tree.tgt_leaves[ti];
                let c = tree.centre(depth, *key);
                let lb = &lfull_parent[ti * n3..(ti + 1) * n3];
                // the near field's sources gathered into one run (one long vector loop
                // per target instead of 27 short ones)
                let ranges = NEIGHBOURS.iter().filter_map(|&d| {
                    let nk = shifted(*key, d, depth)?;
                    let si = leaf_keys.binary_search(&nk).ok()?;
                    Some(leaves[si].1.clone())
                });
                let near = NearField::gather(c, single_scale, ranges, &sp, &sf);
                let (mut sx, mut sy, mut sz) =
                    ([0.0; MAX_ORDER], [0.0; MAX_ORDER], [0.0; MAX_ORDER]);
                let mut n = 0u64;
                for (u, &t) in o.iter_mut().zip(&tree.tgt_order[range.clone()]) {
                    let x = targets[t];
                    let xi = (x - c) / half_leaf;
                    cheb.weights(xi.x, &mut sx);
                    cheb.weights(xi.y, &mut sy);
                    cheb.weights(xi.z, &mut sz);
                    let acc = local_at(p, lb, &sx, &sy, &sz);
                    *u = DVec3::from(acc) + near.velocity(x, eps2);
                    n += near.len() as u64;
                }
                n
            })
            .sum();
        for (s, &t) in sorted_out.iter().zip(&tree.tgt_order) {
            out[t] = *s;
        }
        lap(|s| &mut s.leaf_seconds);
        let ranks = ops.iter().flatten().map(|o| o.rank).collect();
        (near_pairs, far_pairs, ranks)
    }
}

/// A leaf's near field: its 27 neighbours' sources in one run, about the leaf's centre in
/// f32 for the f32 kernel (`scale`: their forces' [`sums::single_scale`]), in f64 otherwise.
enum NearField {
    Single(LocalSoa),
    Double(PointSoa),
}

impl NearField {
    fn gather(
        centre: DVec3,
        scale: Option<f64>,
        ranges: impl Iterator<Item = std::ops::Range<usize>>,
        points: &[DVec3],
        forces: &[DVec3],
    ) -> NearField {
        match scale {
            Some(k) => {
                let mut local = LocalSoa::about(centre, k);
                for r in ranges {
                    local.extend(&points[r.clone()], &forces[r]);
                }
                NearField::Single(local)
            }
            None => {
                let (mut np, mut nf) = (Vec::new(), Vec::new());
                for r in ranges {
                    np.extend_from_slice(&points[r.clone()]);
                    nf.extend_from_slice(&forces[r]);
                }
                NearField::Double(PointSoa::new(&np, &nf))
            }
        }
    }

    fn len(&self) -> usize {
        match self {
            NearField::Single(l) => l.len(),
            NearField::Double(d) => d.len(),
        }
    }

    fn velocity(&self, x: DVec3, eps2: f64) -> DVec3 {
        match self {
            NearField::Single(l) => l.velocity(x, eps2),
            NearField::Double(d) => d.velocity(x, 0..d.len(), eps2),
        }
    }
}

/// L2P: Σ_abc S_a(x) S_b(y) S_c(z) L_abc of a box's local expansion `lb` (p³ 3-vectors, c
/// fastest) at the weights `sx`, `sy`, `sz`: the (a, b) rows (3p contiguous numbers each)
/// added with the weights S_a S_b into one row (a loop the compiler vectorizes), which is
/// then contracted with S_c.
#[inline]
fn local_at(p: usize, lb: &[f64], sx: &[f64], sy: &[f64], sz: &[f64]) -> [f64; 3] {
    let n = 3 * p;
    let mut y = [0.0; 3 * MAX_ORDER];
    for (a, &wa) in sx[..p].iter().enumerate() {
        for (b, &wb) in sy[..p].iter().enumerate() {
            let w = wa * wb;
            let row = &lb[(a * p + b) * n..(a * p + b + 1) * n];
            for (yi, r) in y[..n].iter_mut().zip(row) {
                *yi += w * r;
            }
        }
    }
    let mut acc = [0.0; 3];
    for (c, &wc) in sz[..p].iter().enumerate() {
        for k in 0..3 {
            acc[k] += wc * y[3 * c + k];
        }
    }
    acc
}

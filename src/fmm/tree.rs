//! The octree of one evaluation: a cube over the sources and targets, cut uniformly to a
//! depth where a non-empty leaf holds about `leaf` sources; points sorted by their leaf's
//! Morton key (ties by index, so the order is deterministic); per level the sorted keys of
//! the boxes that hold sources and of those that hold targets. Box sides are powers of two
//! (in μm), so that every sum of a run, whatever its points' extent, meets the same few box
//! sizes again and reuses their translation operators.

use std::ops::Range;

use glam::DVec3;
use rayon::prelude::*;

/// The deepest tree built (21 bits per coordinate fit a u64 key).
pub(crate) const MAX_DEPTH: usize = 20;

#[derive(Clone, Debug)]
pub(crate) struct Octree {
    /// The cube's lower corner.
    pub lo: DVec3,
    /// The depth of the leaves (the root is level 0).
    pub depth: usize,
    /// The leaf side as 2^{j/4} μm: this j (a multiple of 4).
    pub leaf_exponent: i32,
    /// Sources in leaf order (indices into the caller's arrays), and the leaves that hold
    /// them: (key, range in that order).
    pub src_order: Vec<usize>,
    pub src_leaves: Vec<(u64, Range<usize>)>,
    /// The same for the targets.
    pub tgt_order: Vec<usize>,
    pub tgt_leaves: Vec<(u64, Range<usize>)>,
    /// Per level 0..=depth, the sorted keys of the boxes with sources / with targets.
    pub src_boxes: Vec<Vec<u64>>,
    pub tgt_boxes: Vec<Vec<u64>>,
}

/// 2^{j/4}.
pub(crate) fn side_of(exponent: i32) -> f64 {
    2f64.powf(exponent as f64 / 4.0)
}

impl Octree {
    /// The tree of `targets` and `sources` whose estimated cost (`cost`) is the least over
    /// the depths 2 … D (D about log₈ of the points, plus one) that have a far field, or
    /// None where summing directly is estimated cheaper, where no depth has a far field
    /// (every target box touches every source box), or where all points sit in one place.
    pub fn build(targets: &[DVec3], sources: &[DVec3], cost: &CostModel) -> Option<Octree> {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in targets.iter().chain(sources) {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let extent = (hi - lo).max_element();
        if !extent.is_finite() || extent <= 0.0 || sources.is_empty() || targets.is_empty() {
            return None;
        }
        let most = sources.len().max(targets.len()) as f64;
        let top = ((most.ln() / 8f64.ln()).ceil() as usize + 1).clamp(2, MAX_DEPTH);
        // box sides are powers of two (exponents multiples of 4), whatever the sum: every
        // sum of a run meets the same few sides, and their operators are made once
        let mut exponent = 4 * (extent / (1u64 << top) as f64).log2().ceil() as i32;
        // the cube reaches just past hi: no point sits on its upper face
        while side_of(exponent) * ((1u64 << top) as f64) <= extent {
            exponent += 4;
        }
        let skeys = leaf_keys(sources, lo, side_of(exponent), top);
        let src_order = sorted_order(&skeys);
        let ss: Vec<u64> = src_order.iter().map(|&i| skeys[i]).collect();
        // a sum of the points on themselves (the network's) sorts them once
        let same = std::ptr::eq(targets, sources);
        let (tgt_order, ts) = if same {
            (src_order.clone(), ss.clone())
        } else {
            let tkeys = leaf_keys(targets, lo, side_of(exponent), top);
            let order = sorted_order(&tkeys);
            let ts: Vec<u64> = order.iter().map(|&i| tkeys[i]).collect();
            (order, ts)
        };
        // the estimate of each depth: per level the boxes with targets and with sources,
        // and at the leaves Σ targets·sources over shared boxes (their neighbours alike)
        let direct = cost.pair * targets.len() as f64 * sources.len() as f64;
        let mut best: Option<(f64, usize)> = None;
        let mut far = 0.0;
        for d in 2..=top {
            let shift = 3 * (top - d) as u32;
            let (sr, tr) = (runs(&ss, shift), runs(&ts, shift));
            far += cost.m2l * tr.len() as f64 * (sr.len().min(189)) as f64
                + cost.per_box * (tr.len() + sr.len()) as f64;
            if all_adjacent(&tr, &sr) {
                // no far field at this depth: the direct sum in disguise, with overhead
                continue;
            }
            let mut shared = 0.0;
            let mut j = 0;
            for &(k, nt) in &tr {
                while j < sr.len() && sr[j].0 < k {
                    j += 1;
                }
                if j < sr.len() && sr[j].0 == k {
                    shared += nt as f64 * sr[j].1 as f64;
                }
            }
            let total = far + cost.near_pair * 27.0 * shared;
            if best.is_none_or(|(c, _)| total < c) {
                best = Some((total, d));
            }
        }
        let (estimate, depth) = best?;
        if estimate >= direct {
            return None;
        }
        let shift = 3 * (top - depth) as u32;
        let (src_leaves, tgt_leaves) = (leaves(&ss, shift), leaves(&ts, shift));
        let levels = |leaves: &[(u64, Range<usize>)]| {
            let mut out = vec![Vec::new(); depth + 1];
            out[depth] = leaves.iter().map(|l| l.0).collect::<Vec<u64>>();
            for l in (0..depth).rev() {
                let mut v: Vec<u64> = out[l + 1].iter().map(|k| k >> 3).collect();
                v.dedup();
                out[l] = v;
            }
            out
        };
        Some(Octree {
            lo,
            depth,
            leaf_exponent: exponent + 4 * (top - depth) as i32,
            src_boxes: levels(&src_leaves),
            tgt_boxes: levels(&tgt_leaves),
            src_order,
            src_leaves,
            tgt_order,
            tgt_leaves,
        })
    }

    /// The side of a box at `level`.
    pub fn side(&self, level: usize) -> f64 {
        side_of(self.leaf_exponent) * (1u64 << (self.depth - level)) as f64
    }

    /// The centre of the box `key` at `level`.
    pub fn centre(&self, level: usize, key: u64) -> DVec3 {
        let [i, j, k] = decode(key);
        let s = self.side(level);
        self.lo + DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * s
    }
}

fn leaf_keys(points: &[DVec3], lo: DVec3, side: f64, depth: usize) -> Vec<u64> {
    let max = (1u64 << depth) - 1;
    points
        .par_iter()
        .map(|p| {
            let c = ((*p - lo) / side).floor();
            let ix = |v: f64| (v.max(0.0) as u64).min(max);
            encode([ix(c.x), ix(c.y), ix(c.z)])
        })
        .collect()
}

/// The order that sorts `keys` (ties by index: deterministic).
fn sorted_order(keys: &[u64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..keys.len()).collect();
    // (key, index) pairs are distinct: the parallel sort's result is the only sorted one
    order.par_sort_unstable_by_key(|&i| (keys[i], i));
    order
}

/// The leaves of sorted `keys` at `shift`: (key >> shift, its range in `keys`).
fn leaves(keys: &[u64], shift: u32) -> Vec<(u64, Range<usize>)> {
    let mut start = 0;
    runs(keys, shift)
        .into_iter()
        .map(|(k, n)| {
            start += n;
            (k, start - n..start)
        })
        .collect()
}

/// Whether every box of `a` touches (or is) every box of `b` (keys of one level): then no
/// pair of them is far enough apart for a translation at this level or below.
fn all_adjacent(a: &[(u64, usize)], b: &[(u64, usize)]) -> bool {
    let range = |v: &[(u64, usize)]| {
        v.iter()
            .fold(([u64::MAX; 3], [0u64; 3]), |(lo, hi), &(k, _)| {
                let c = decode(k);
                (
                    [lo[0].min(c[0]), lo[1].min(c[1]), lo[2].min(c[2])],
                    [hi[0].max(c[0]), hi[1].max(c[1]), hi[2].max(c[2])],
                )
            })
    };
    let ((alo, ahi), (blo, bhi)) = (range(a), range(b));
    (0..3).all(|i| ahi[i] <= blo[i] + 1 && bhi[i] <= alo[i] + 1)
}

/// The runs of equal `key >> shift` in sorted `keys`: (key, count).
fn runs(keys: &[u64], shift: u32) -> Vec<(u64, usize)> {
    let mut out: Vec<(u64, usize)> = Vec::new();
    for &k in keys {
        let k = k >> shift;
        match out.last_mut() {
            Some((last, n)) if *last == k => *n += 1,
            _ => out.push((k, 1)),
        }
    }
    out
}

/// Seconds per unit of the work of an evaluation, for choosing the tree's depth: a pair
/// summed directly (outside and inside the tree's near field), a translation between two
/// boxes, the fixed work of a box at a level.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CostModel {
    pub pair: f64,
    pub near_pair: f64,
    pub m2l: f64,
    pub per_box: f64,
}

fn spread(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x1f00000000ffff;
    x = (x | (x << 16)) & 0x1f0000ff0000ff;
    x = (x | (x << 8)) & 0x100f00f00f00f00f;
    x = (x | (x << 4)) & 0x10c30c30c30c30c3;
    (x | (x << 2)) & 0x1249249249249249
}

fn compact(v: u64) -> u64 {
    let mut x = v & 0x1249249249249249;
    x = (x | (x >> 2)) & 0x10c30c30c30c30c3;
    x = (x | (x >> 4)) & 0x100f00f00f00f00f;
    x = (x | (x >> 8)) & 0x1f0000ff0000ff;
    x = (x | (x >> 16)) & 0x1f00000000ffff;
    (x | (x >> 32)) & 0x1f_ffff
}

/// The Morton key of integer box coordinates (x in the highest of each 3 bits).
pub(crate) fn encode(c: [u64; 3]) -> u64 {
    (spread(c[0]) << 2) | (spread(c[1]) << 1) | spread(c[2])
}

pub(crate) fn decode(key: u64) -> [u64; 3] {
    [compact(key >> 2), compact(key >> 1), compact(key)]
}

/// The box `key`'s coordinates moved by `d`, or None outside a level of 2^level boxes a side.
pub(crate) fn shifted(key: u64, d: [i64; 3], level: usize) -> Option<u64> {
    let c = decode(key);
    let n = 1i64 << level;
    let mut out = [0u64; 3];
    for a in 0..3 {
        let v = c[a] as i64 + d[a];
        if v < 0 || v >= n {
            return None;
        }
        out[a] = v as u64;
    }
    Some(encode(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_keys_round_trip_and_nest() {
        for c in [[0, 0, 0], [1, 2, 3], [0x1f_ffff, 5, 0x10_0000], [7, 7, 7]] {
            assert_eq!(decode(encode(c)), c);
            let parent = encode([c[0] >> 1, c[1] >> 1, c[2] >> 1]);
            assert_eq!(encode(c) >> 3, parent);
        }
    }

    /// A depth at which every target box touches every source box has no far field (its
    /// "tree" is the direct sum with overhead): never chosen, and None where no other is.
    #[test]
    fn a_depth_without_far_field_is_not_chosen() {
        // sources over [0, 0.6]³ (the cube is 1 wide: at depth 2, boxes 0.25 wide, they
        // fill boxes 0–2 of each axis), targets a small cluster in box 1: at depth 2 all
        // touch, at depth 3 they do not (a swimmer inside a tube of anchors)
        let sources: Vec<DVec3> = (0..512)
            .map(|i| {
                DVec3::new((i % 8) as f64, ((i / 8) % 8) as f64, (i / 64) as f64) * (0.6 / 7.0)
            })
            .collect();
        let cluster = |c: DVec3, n: usize| -> Vec<DVec3> {
            (0..n)
                .map(|i| {
                    c + DVec3::new((i % 4) as f64, ((i / 4) % 4) as f64, (i / 16) as f64) * 0.003
                })
                .collect()
        };
        let targets = cluster(DVec3::splat(0.3), 64);
        let near_free = CostModel {
            pair: 1.0,
            near_pair: 0.0,
            m2l: 1e-9,
            per_box: 1e-9,
        };
        let t = Octree::build(&targets, &sources, &near_free).expect("a tree");
        assert_eq!(t.depth, 3, "the cheapest depth with a far field");
        let keys = |l: &[(u64, Range<usize>)]| runs(&l.iter().map(|l| l.0).collect::<Vec<_>>(), 0);
        assert!(!all_adjacent(&keys(&t.tgt_leaves), &keys(&t.src_leaves)));
        // few points: only depth 2 is tried, and it has no far field
        let corners: Vec<DVec3> = (0..8)
            .map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, (i >> 2) as f64) * 0.6)
            .collect();
        assert!(Octree::build(&targets[..1], &corners, &near_free).is_none());
        // two clusters in boxes 0 and 2: a far field at depth 2, which is kept
        let (a, b) = (
            cluster(DVec3::splat(0.01), 64),
            cluster(DVec3::splat(0.6), 64),
        );
        let t = Octree::build(&a, &b, &near_free).expect("a tree");
        assert_eq!(t.depth, 2);
    }

    #[test]
    fn every_point_lands_in_its_leaf() {
        let pts: Vec<DVec3> = (0..5000)
            .map(|i| {
                let t = i as f64;
                DVec3::new((t * 0.731).sin() * 10.0, (t * 0.377).cos() * 3.0, t * 1e-3)
            })
            .collect();
        let cost = CostModel {
            pair: 1e-9,
            near_pair: 1.5e-9,
            m2l: 1e-8,
            per_box: 1e-8,
        };
        let t = Octree::build(&pts, &pts, &cost).expect("a tree");
        let s = t.side(t.depth);
        for (key, range) in &t.src_leaves {
            let c = t.centre(t.depth, *key);
            for &i in &t.src_order[range.clone()] {
                let d = (pts[i] - c).abs();
                assert!(
                    d.max_element() <= 0.5 * s * (1.0 + 1e-12),
                    "point {i} outside"
                );
            }
        }
        let n: usize = t.src_leaves.iter().map(|l| l.1.len()).sum();
        assert_eq!(n, pts.len());
        assert!(t.depth >= 2);
    }
}

//! Incremental 3-D convex hull (Clarkson–Shor style, O(n·F)) for points in convex
//! position, used to triangulate points on a sphere. Faces are oriented outward.

use glam::DVec3;
use std::collections::HashMap;

#[inline]
fn orient(a: DVec3, b: DVec3, c: DVec3, p: DVec3) -> f64 {
    (b - a).cross(c - a).dot(p - a)
}

/// Triangles of the convex hull of `pts`, counter-clockwise seen from outside. Returns
/// `None` when the points are degenerate (all coplanar) or some point is not a hull vertex.
pub(crate) fn convex_hull(pts: &[DVec3]) -> Option<Vec<[usize; 3]>> {
    let n = pts.len();
    if n < 4 {
        return None;
    }
    let scale = pts
        .iter()
        .fold(0.0f64, |m, p| m.max(p.length()))
        .max(1e-300);
    let tol = 1e-12 * scale * scale * scale;
    // Initial tetrahedron.
    let i0 = 0;
    let i1 = (1..n).max_by(|&a, &b| {
        (pts[a] - pts[i0])
            .length_squared()
            .total_cmp(&(pts[b] - pts[i0]).length_squared())
    })?;
    let line = |p: DVec3| (p - pts[i0]).cross(pts[i1] - pts[i0]).length_squared();
    let i2 = (0..n).max_by(|&a, &b| line(pts[a]).total_cmp(&line(pts[b])))?;
    let plane = |p: DVec3| orient(pts[i0], pts[i1], pts[i2], p).abs();
    let i3 = (0..n).max_by(|&a, &b| plane(pts[a]).total_cmp(&plane(pts[b])))?;
    if plane(pts[i3]) <= tol {
        return None;
    }
    let mut faces: Vec<[usize; 3]> = Vec::new();
    let mut alive: Vec<bool> = Vec::new();
    let centre = (pts[i0] + pts[i1] + pts[i2] + pts[i3]) / 4.0;
    for f in [[i0, i1, i2], [i0, i1, i3], [i0, i2, i3], [i1, i2, i3]] {
        let mut f = f;
        if orient(pts[f[0]], pts[f[1]], pts[f[2]], centre) > 0.0 {
            f.swap(1, 2);
        }
        faces.push(f);
        alive.push(true);
    }
    let mut edge_face: HashMap<(usize, usize), usize> = HashMap::new();
    for (fi, f) in faces.iter().enumerate() {
        for k in 0..3 {
            edge_face.insert((f[k], f[(k + 1) % 3]), fi);
        }
    }
    let mut visible = Vec::new();
    for p in 0..n {
        if p == i0 || p == i1 || p == i2 || p == i3 {
            continue;
        }
        visible.clear();
        for (fi, f) in faces.iter().enumerate() {
            if alive[fi] && orient(pts[f[0]], pts[f[1]], pts[f[2]], pts[p]) > tol {
                visible.push(fi);
            }
        }
        if visible.is_empty() {
            return None; // p inside the hull: not in convex position
        }
        let mut horizon = Vec::new();
        for &fi in &visible {
            alive[fi] = false;
        }
        for &fi in &visible {
            let f = faces[fi];
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                let twin = edge_face.get(&(b, a)).copied();
                if let Some(t) = twin {
                    if alive[t] {
                        horizon.push((a, b));
                    }
                }
            }
        }
        for &fi in &visible {
            let f = faces[fi];
            for k in 0..3 {
                let e = (f[k], f[(k + 1) % 3]);
                if edge_face.get(&e) == Some(&fi) {
                    edge_face.remove(&e);
                }
            }
        }
        for (a, b) in horizon {
            let fi = faces.len();
            faces.push([a, b, p]);
            alive.push(true);
            edge_face.insert((a, b), fi);
            edge_face.insert((b, p), fi);
            edge_face.insert((p, a), fi);
        }
    }
    let out: Vec<[usize; 3]> = faces
        .into_iter()
        .zip(alive)
        .filter_map(|(f, a)| a.then_some(f))
        .collect();
    // Every point must be a vertex (convex position).
    let mut used = vec![false; n];
    for f in &out {
        for &k in f {
            used[k] = true;
        }
    }
    used.iter().all(|&u| u).then_some(out)
}

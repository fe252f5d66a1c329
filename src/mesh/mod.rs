//! Surface meshes of six-node curved (quadratic) triangles (SPEC §3).
//!
//! Node order within an element is Gmsh's: the three vertices, then the midpoints of the
//! edges 0–1, 1–2 and 2–0. The element is the image of the parametric triangle
//! T = {(s, t): s, t ≥ 0, s + t ≤ 1} under ξ(s, t) = Σ_k N_k(s, t) x_k with the quadratic
//! Lagrange shape functions N_k; tractions are interpolated with the same N_k.

pub mod gmsh;
pub mod helix;
mod hull;
pub mod sphere;
pub mod vtk;

use glam::DVec3;
use std::collections::HashMap;

use crate::error::{Error, Result};
use crate::quadrature::collapsed_gauss;

/// A closed surface of quadratic triangles.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub nodes: Vec<DVec3>,
    pub elements: Vec<[usize; 6]>,
    /// The tags a mesh file gave its nodes and elements (empty for generated meshes), so that
    /// messages name what the user's file says.
    pub node_tags: Vec<u64>,
    pub element_tags: Vec<u64>,
}

/// The quadratic shape functions at (s, t).
#[inline(always)]
pub(crate) fn shape(s: f64, t: f64) -> [f64; 6] {
    let l = 1.0 - s - t;
    [
        l * (2.0 * l - 1.0),
        s * (2.0 * s - 1.0),
        t * (2.0 * t - 1.0),
        4.0 * l * s,
        4.0 * s * t,
        4.0 * t * l,
    ]
}

/// ∂N_k/∂s and ∂N_k/∂t at (s, t).
#[inline(always)]
pub(crate) fn shape_derivatives(s: f64, t: f64) -> ([f64; 6], [f64; 6]) {
    let l = 1.0 - s - t;
    (
        [
            1.0 - 4.0 * l,
            4.0 * s - 1.0,
            0.0,
            4.0 * (l - s),
            4.0 * t,
            -4.0 * t,
        ],
        [
            1.0 - 4.0 * l,
            0.0,
            4.0 * t - 1.0,
            -4.0 * s,
            4.0 * s,
            4.0 * (l - t),
        ],
    )
}

/// The six node positions of one element, with the map and its derivatives.
#[derive(Clone, Copy, Debug)]
pub struct ElementGeom {
    pub x: [DVec3; 6],
}

impl ElementGeom {
    /// ξ(s, t), the shape functions there, and the area element J = |∂ξ/∂s × ∂ξ/∂t|.
    #[inline(always)]
    pub fn eval(&self, s: f64, t: f64) -> (DVec3, [f64; 6], f64) {
        let (p, n, dn) = self.eval_oriented(s, t);
        (p, n, dn.length())
    }

    /// ξ(s, t), the shape functions and the oriented area vector ∂ξ/∂s × ∂ξ/∂t.
    #[inline(always)]
    pub(crate) fn eval_oriented(&self, s: f64, t: f64) -> (DVec3, [f64; 6], DVec3) {
        let n = shape(s, t);
        let (ds, dt) = shape_derivatives(s, t);
        let mut p = DVec3::ZERO;
        let mut xs = DVec3::ZERO;
        let mut xt = DVec3::ZERO;
        for k in 0..6 {
            p += self.x[k] * n[k];
            xs += self.x[k] * ds[k];
            xt += self.x[k] * dt[k];
        }
        (p, n, xs.cross(xt))
    }

    /// Centroid of the nodes and the largest node distance from it (the element's radius).
    pub(crate) fn centre_radius(&self) -> (DVec3, f64) {
        let c = self.x.iter().copied().sum::<DVec3>() / 6.0;
        let r = self.x.iter().fold(0.0f64, |m, p| m.max((*p - c).length()));
        (c, r)
    }
}

/// Integrals of the shape functions over the surface, per node: w_n = ∫ N_n dS and the first
/// moments m_n = ∫ N_n ξ dS. With them ∫ f dS = Σ w_n f_n and ∫ ξ × f dS = Σ m_n × f_n for
/// any quadratically interpolated density f.
#[derive(Clone, Debug)]
pub struct NodalWeights {
    pub weight: Vec<f64>,
    pub moment: Vec<DVec3>,
}

impl Mesh {
    pub fn element(&self, e: usize) -> ElementGeom {
        let el = &self.elements[e];
        ElementGeom {
            x: std::array::from_fn(|k| self.nodes[el[k]]),
        }
    }

    /// Nodal weights and moments by a collapsed Gauss rule of degree 14 (the integrands are
    /// polynomials times the area element, which is smooth).
    pub(crate) fn nodal_weights(&self) -> NodalWeights {
        let rule = collapsed_gauss(8);
        let mut weight = vec![0.0; self.nodes.len()];
        let mut moment = vec![DVec3::ZERO; self.nodes.len()];
        for (e, el) in self.elements.iter().enumerate() {
            let g = self.element(e);
            for (p, w) in rule.points.iter().zip(&rule.weights) {
                let (x, n, j) = g.eval(p[0], p[1]);
                for k in 0..6 {
                    weight[el[k]] += w * j * n[k];
                    moment[el[k]] += x * (w * j * n[k]);
                }
            }
        }
        NodalWeights { weight, moment }
    }

    /// Surface area and enclosed volume (the volume is positive when normals point outward).
    pub fn area_volume(&self) -> (f64, f64) {
        let rule = collapsed_gauss(8);
        let mut area = 0.0;
        let mut vol = 0.0;
        for e in 0..self.elements.len() {
            let g = self.element(e);
            for (p, w) in rule.points.iter().zip(&rule.weights) {
                let (x, _, n) = g.eval_oriented(p[0], p[1]);
                area += w * n.length();
                vol += w * x.dot(n) / 3.0;
            }
        }
        (area, vol)
    }

    /// Unit normal of element `e` at (s, t), in the element's orientation.
    pub fn normal(&self, e: usize, s: f64, t: f64) -> DVec3 {
        self.element(e).eval_oriented(s, t).2.normalize()
    }

    /// "node TAG" (the file's tag) or "node i" (0-based, generated meshes).
    pub(crate) fn node_label(&self, i: usize) -> String {
        match self.node_tags.get(i) {
            Some(t) => format!("node {t}"),
            None => format!("node {i}"),
        }
    }

    /// "element TAG" or "element e", as [`Mesh::node_label`].
    pub(crate) fn element_label(&self, e: usize) -> String {
        match self.element_tags.get(e) {
            Some(t) => format!("element {t}"),
            None => format!("element {e}"),
        }
    }

    /// Checks that the mesh is a usable closed surface: indices in range, no degenerate
    /// element, every edge shared by exactly two elements with the same midpoint node and
    /// opposite directions (a closed, consistently oriented surface), no unused node.
    pub fn validate(&self, source_name: &str) -> Result<()> {
        let err = |m: String| Error::mesh(source_name, m);
        if self.elements.is_empty() {
            return Err(err("the mesh has no six-node triangles".into()));
        }
        let n = self.nodes.len();
        for (i, p) in self.nodes.iter().enumerate() {
            if !p.is_finite() {
                return Err(err(format!(
                    "{} has a non-finite coordinate",
                    self.node_label(i)
                )));
            }
        }
        let mut used = vec![false; n];
        // directed edge (a, b) -> (midpoint node, element)
        let mut edges: HashMap<(usize, usize), (usize, usize)> = HashMap::new();
        for (e, el) in self.elements.iter().enumerate() {
            for &k in el {
                if k >= n {
                    return Err(err(format!(
                        "{} refers to node {k}, but there are {n} nodes",
                        self.element_label(e)
                    )));
                }
                used[k] = true;
            }
            let mut sorted = *el;
            sorted.sort_unstable();
            if sorted.windows(2).any(|w| w[0] == w[1]) {
                return Err(err(format!("{} repeats a node", self.element_label(e))));
            }
            for (a, b, m) in [
                (el[0], el[1], el[3]),
                (el[1], el[2], el[4]),
                (el[2], el[0], el[5]),
            ] {
                if edges.insert((a, b), (m, e)).is_some() {
                    return Err(err(format!(
                        "the edge from {} to {} is used twice in the same direction ({}): \
                         the surface is not consistently oriented or not a manifold",
                        self.node_label(a),
                        self.node_label(b),
                        self.element_label(e)
                    )));
                }
            }
            let (_, _, j) = self.element(e).eval(1.0 / 3.0, 1.0 / 3.0);
            if j.is_nan() || j <= 0.0 {
                return Err(err(format!(
                    "{} is degenerate (zero area)",
                    self.element_label(e)
                )));
            }
        }
        for (&(a, b), &(m, e)) in &edges {
            match edges.get(&(b, a)) {
                None => {
                    return Err(err(format!(
                        "the mesh is not closed: the edge from {} to {} of {} has no neighbour",
                        self.node_label(a),
                        self.node_label(b),
                        self.element_label(e)
                    )))
                }
                Some(&(m2, _)) if m2 != m => {
                    return Err(err(format!(
                    "the edge from {} to {}: elements disagree on its midpoint node ({} and {})",
                    self.node_label(a),
                    self.node_label(b),
                    self.node_label(m),
                    self.node_label(m2)
                )))
                }
                _ => {}
            }
        }
        if let Some(i) = used.iter().position(|u| !u) {
            return Err(err(format!("{} belongs to no element", self.node_label(i))));
        }
        Ok(())
    }

    /// Append `other`, renumbering its nodes after this mesh's.
    pub fn append(&mut self, other: &Mesh) {
        let off = self.nodes.len();
        self.nodes.extend_from_slice(&other.nodes);
        self.elements
            .extend(other.elements.iter().map(|el| el.map(|k| k + off)));
    }

    /// A copy with every node mapped by `f`.
    pub fn mapped(&self, f: impl Fn(DVec3) -> DVec3) -> Mesh {
        Mesh {
            nodes: self.nodes.iter().map(|&p| f(p)).collect(),
            elements: self.elements.clone(),
            node_tags: self.node_tags.clone(),
            element_tags: self.element_tags.clone(),
        }
    }
}

/// Builds the mid-edge nodes of a vertex triangulation: each edge gets one node, placed by
/// `midpoint(element, local_edge)` the first time the edge is seen.
pub(crate) fn quadratic_from_triangles(
    vertices: Vec<DVec3>,
    triangles: &[[usize; 3]],
    mut midpoint: impl FnMut(usize, usize) -> DVec3,
) -> Mesh {
    let mut nodes = vertices;
    let mut mids: HashMap<(usize, usize), usize> = HashMap::new();
    let mut elements = Vec::with_capacity(triangles.len());
    for (e, tri) in triangles.iter().enumerate() {
        let mut el = [tri[0], tri[1], tri[2], 0, 0, 0];
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let key = (a.min(b), a.max(b));
            el[3 + k] = *mids.entry(key).or_insert_with(|| {
                nodes.push(midpoint(e, k));
                nodes.len() - 1
            });
        }
        elements.push(el);
    }
    Mesh {
        nodes,
        elements,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_functions_partition_unity_and_interpolate() {
        use crate::quadrature::singular::NODE_PARAMS;
        for (k, p) in NODE_PARAMS.iter().enumerate() {
            let n = shape(p[0], p[1]);
            for (j, v) in n.iter().enumerate() {
                assert!((v - if j == k { 1.0 } else { 0.0 }).abs() < 1e-15);
            }
        }
        let (ds, dt) = shape_derivatives(0.2, 0.3);
        assert!(ds.iter().sum::<f64>().abs() < 1e-14);
        assert!(dt.iter().sum::<f64>().abs() < 1e-14);
        // derivatives against central differences
        let h = 1e-6;
        let (a, b) = (shape(0.2 + h, 0.3), shape(0.2 - h, 0.3));
        for k in 0..6 {
            assert!(((a[k] - b[k]) / (2.0 * h) - ds[k]).abs() < 1e-8);
        }
    }
}

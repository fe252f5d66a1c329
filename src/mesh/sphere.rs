//! Sphere meshes with any number of vertices: a Fibonacci lattice of points on the sphere
//! (poles on the x axis, the swimmer's axis), triangulated by its convex hull (which is the
//! spherical Delaunay triangulation), with every mid-edge node projected onto the sphere, so
//! that all nodes lie exactly on the surface. V vertices give 2V − 4 elements and 4V − 6
//! nodes; the paper's body (115 vertices) has 226 elements and 454 nodes.

use glam::DVec3;

use super::{hull::convex_hull, quadratic_from_triangles, Mesh};
use crate::error::{Error, Result};

/// The smallest vertex count accepted (an octahedron).
pub(crate) const MIN_VERTICES: usize = 6;

/// A sphere of radius `radius` centred at `centre` with `vertices` vertices.
pub fn sphere(radius: f64, vertices: usize, centre: DVec3) -> Result<Mesh> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(Error::invalid(
            "sphere radius",
            format!("{radius}: expected a positive length in μm"),
        ));
    }
    if vertices < MIN_VERTICES {
        return Err(Error::invalid(
            "sphere vertices",
            format!("{vertices}: expected at least {MIN_VERTICES}"),
        ));
    }
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let unit: Vec<DVec3> = (0..vertices)
        .map(|i| {
            let x = 1.0 - (2.0 * i as f64 + 1.0) / vertices as f64;
            let r = (1.0 - x * x).max(0.0).sqrt();
            let phi = golden * i as f64;
            DVec3::new(x, r * phi.cos(), r * phi.sin())
        })
        .collect();
    let tris = convex_hull(&unit).ok_or_else(|| {
        Error::mesh(
            "sphere generator",
            format!("could not triangulate {vertices} points"),
        )
    })?;
    let t2 = tris.clone();
    let u2 = unit.clone();
    let m = quadratic_from_triangles(unit, &tris, |e, k| {
        let (a, b) = (t2[e][k], t2[e][(k + 1) % 3]);
        (u2[a] + u2[b]).normalize()
    });
    Ok(m.mapped(|p| centre + p * radius))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_follow_euler() {
        for v in [6, 20, 115, 301] {
            let m = sphere(1.0, v, DVec3::ZERO).unwrap();
            assert_eq!(m.elements.len(), 2 * v - 4);
            assert_eq!(m.nodes.len(), 4 * v - 6);
            m.validate("test").unwrap();
        }
    }
}

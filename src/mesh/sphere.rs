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
    check_radius(radius)?;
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
    on_sphere(unit, radius, centre, "sphere generator")
}

fn check_radius(radius: f64) -> Result<()> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(Error::invalid(
            "sphere radius",
            format!("{radius}: expected a positive length in μm"),
        ));
    }
    Ok(())
}

/// The quadratic mesh of unit vectors triangulated by their convex hull, every mid-edge node
/// projected onto the sphere, scaled to `radius` about `centre`.
fn on_sphere(unit: Vec<DVec3>, radius: f64, centre: DVec3, generator: &str) -> Result<Mesh> {
    let tris = convex_hull(&unit).ok_or_else(|| {
        Error::mesh(
            generator,
            format!("could not triangulate {} points", unit.len()),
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

/// How a graded sphere's vertex spacing grows with the geodesic distance d (μm) from its
/// focus: h(d) = min(h_max, h_min + growth · max(0, d − fine_radius)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grading {
    pub h_min: f64,
    pub fine_radius: f64,
    pub growth: f64,
    pub h_max: f64,
}

impl Grading {
    pub fn spacing(&self, d: f64) -> f64 {
        (self.h_min + self.growth * (d - self.fine_radius).max(0.0)).min(self.h_max)
    }
}

/// A sphere of radius `radius` centred at `centre`, meshed finely about the direction
/// `focus` and coarsely elsewhere (a reference for a node pressed on the body,
/// docs/results.md "Near the body"): a vertex at the focus, then rings of vertices about it at
/// geodesic distances d_k (d_{k+1} = d_k + h(d_k)), each with round(2π R sin(d_k/R) / h(d_k))
/// vertices (at least 6), turned by the golden angle from ring to ring, and a vertex at the
/// antipode; triangulated by the convex hull as `sphere` is.
pub fn graded(radius: f64, centre: DVec3, focus: DVec3, g: Grading) -> Result<Mesh> {
    let unit = graded_units(radius, focus, g, false)?;
    on_sphere(unit, radius, centre, "graded sphere generator")
}

/// As `graded`, but fine about both ends of the axis `axis` (the spacing h of the geodesic
/// distance to the nearer pole): a body mesh for a whole run (`mesh.body_grading`), since its
/// rings about the swimmer's axis are the same however the body turns about that axis
/// (SPEC §7 keeps the body's nodes in the flagellum's frame).
pub fn graded_poles(radius: f64, centre: DVec3, axis: DVec3, g: Grading) -> Result<Mesh> {
    let unit = graded_units(radius, axis, g, true)?;
    on_sphere(unit, radius, centre, "graded sphere generator")
}

/// The vertex count of `graded` (`both` false) or `graded_poles` (true), without the
/// triangulation.
pub fn graded_vertex_count(radius: f64, g: Grading, both: bool) -> Result<usize> {
    Ok(graded_units(radius, DVec3::X, g, both)?.len())
}

/// The unit vertices of a ring mesh about `focus` (and its antipode where `both`).
fn graded_units(radius: f64, focus: DVec3, g: Grading, both: bool) -> Result<Vec<DVec3>> {
    check_radius(radius)?;
    if !(focus.is_finite() && focus.length() > 0.0) {
        return Err(Error::invalid(
            "graded sphere focus",
            format!("{focus}: expected a non-zero direction"),
        ));
    }
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !(ok(g.h_min) && g.h_max >= g.h_min && g.fine_radius >= 0.0 && g.growth >= 0.0)
        || g.h_max > radius
    {
        return Err(Error::invalid(
            "graded sphere spacing",
            format!(
                "{g:?}: expected 0 < h_min ≤ h_max ≤ the radius {radius} μm, \
                 fine_radius ≥ 0 and growth ≥ 0"
            ),
        ));
    }
    if (std::f64::consts::PI * radius / g.h_min) > 2.0e3 {
        return Err(Error::invalid(
            "graded sphere spacing",
            format!(
                "h_min = {} μm: more than 2 000 rings on a sphere of radius {radius} μm",
                g.h_min
            ),
        ));
    }
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let half = std::f64::consts::PI * radius;
    let spacing = |d: f64| g.spacing(if both { d.min(half - d) } else { d });
    // Unit vectors in a frame whose pole is +z.
    let mut unit = vec![DVec3::Z];
    let mut d = spacing(0.0);
    let mut ring = 0usize;
    while half - d > 0.5 * spacing(d) {
        let h = spacing(d);
        let polar = d / radius;
        let count = ((std::f64::consts::TAU * radius * polar.sin() / h).round() as usize).max(6);
        let offset = golden * ring as f64;
        for j in 0..count {
            let phi = offset + std::f64::consts::TAU * j as f64 / count as f64;
            unit.push(DVec3::new(
                polar.sin() * phi.cos(),
                polar.sin() * phi.sin(),
                polar.cos(),
            ));
        }
        ring += 1;
        d += h;
    }
    unit.push(-DVec3::Z);
    let to_focus = glam::DQuat::from_rotation_arc(DVec3::Z, focus.normalize());
    Ok(unit.into_iter().map(|p| to_focus * p).collect())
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

    /// Every element's longest edge against the law at its centre, `d` the geodesic distance
    /// that sets h there: within a factor ≈ 1.6 (Delaunay triangles between rings of
    /// different counts), never a sliver.
    fn check_law(m: &Mesh, g: Grading, d: impl Fn(DVec3) -> f64) {
        m.validate("test").unwrap();
        let v = (m.nodes.len() + 6) / 4;
        assert_eq!(m.elements.len(), 2 * v - 4);
        for e in 0..m.elements.len() {
            let el = m.elements[e];
            let x = [m.nodes[el[0]], m.nodes[el[1]], m.nodes[el[2]]];
            let d = d((x[0] + x[1] + x[2]) / 3.0);
            let edges = [
                (x[0] - x[1]).length(),
                (x[1] - x[2]).length(),
                (x[2] - x[0]).length(),
            ];
            let longest = edges.iter().cloned().fold(0.0, f64::max);
            let shortest = edges.iter().cloned().fold(f64::MAX, f64::min);
            let h = g.spacing(d);
            assert!(
                longest < 1.7 * h && longest > 0.6 * h,
                "element {e}: {longest} against {h} at d = {d}"
            );
            assert!(shortest > 0.3 * longest, "element {e}: edges {edges:?}");
        }
    }

    /// The distance from the nearest vertex to the point `r · dir`.
    fn nearest(m: &Mesh, r: f64, dir: DVec3) -> f64 {
        m.nodes
            .iter()
            .map(|p| (*p / r - dir).length() * r)
            .fold(f64::MAX, f64::min)
    }

    const LAW: Grading = Grading {
        h_min: 0.02,
        fine_radius: 0.1,
        growth: 0.3,
        h_max: 0.11,
    };

    #[test]
    fn graded_spacing_follows_its_law() {
        let g = LAW;
        let focus = DVec3::new(0.5, 0.75f64.sqrt(), 0.0);
        let m = graded(0.62, DVec3::ZERO, focus, g).unwrap();
        check_law(&m, g, |c| {
            0.62 * c.normalize().dot(focus).clamp(-1.0, 1.0).acos()
        });
        // The finest vertex spacing is at the focus.
        assert!(nearest(&m, 0.62, focus) < 1e-9, "a vertex at the focus");
        assert!(graded(0.62, DVec3::ZERO, DVec3::ZERO, g).is_err());
        assert!(graded(0.62, DVec3::ZERO, focus, Grading { h_min: 0.0, ..g }).is_err());
    }

    #[test]
    fn graded_at_both_poles_follows_its_law_at_each() {
        let g = LAW;
        let m = graded_poles(0.62, DVec3::ZERO, DVec3::X, g).unwrap();
        check_law(&m, g, |c| {
            let a = c.normalize().x.clamp(-1.0, 1.0).acos();
            0.62 * a.min(std::f64::consts::PI - a)
        });
        for pole in [DVec3::X, -DVec3::X] {
            assert!(nearest(&m, 0.62, pole) < 1e-9, "a vertex at {pole}");
        }
        let v = (m.nodes.len() + 6) / 4;
        assert_eq!(graded_vertex_count(0.62, g, true).unwrap(), v);
        let one = graded(0.62, DVec3::ZERO, DVec3::X, g).unwrap();
        assert_eq!(
            graded_vertex_count(0.62, g, false).unwrap(),
            (one.nodes.len() + 6) / 4
        );
        // Fine at both ends costs more vertices than at one, fewer than twice as many.
        assert!(v > (one.nodes.len() + 6) / 4 && v < (one.nodes.len() + 6) / 2);
        assert!(graded_poles(0.62, DVec3::ZERO, DVec3::ZERO, g).is_err());
    }
}

//! How the body answers the network's forces (`network.contact.body_flow`; SPEC §5,
//! "Resolution of contact"; docs/model.md, "The sphere's exact response").
//!
//! "mesh": the body's traction is the BEM's alone (the paper's numerics). "sphere": the part of
//! the body's traction that cancels a node's flow on the body is the exact sphere's
//! ([`crate::bem::sphere_reflection`]), for every node within `outer` of the body's surface,
//! weighted by a smooth w(gap) (1 within `inner`, 0 beyond `outer`, C^∞ between), so that
//! the mesh's traction carries only the smooth rest: the rigid motion, the flagellum, and the
//! (1 − w) part of the farther nodes' flows, which are smooth on the mesh's scale (measured in
//! docs/results.md, "Near the body"). With u_b,k the node's blob flow and u_r,k its reflection
//! (u_b,k + u_r,k = 0 on the sphere):
//!
//! ```text
//! at every swimmer node, every anchor and every free node:  u_bg += Σ_k w_k u_r,k(x)
//! force and torque rows of the swimmer:  −Σ f_R − Σ_k w_k F_r,k,   −Σ_k w_k T_r,k
//! ```
//!
//! (at a body node the sum cancels w_k u_b,k, so the mesh no longer has to). The swimmer's
//! factored inverse is unchanged. Anchors' forces f_A get no reflection: an anchor within
//! `outer` of the body is refused (the anchors' block would then depend on the swimmer).

use glam::DVec3;
use rayon::prelude::*;

use crate::bem::sphere_reflection::{Reflected, SphereReflection};
use crate::error::{Error, Result};

/// `network.contact.body_flow`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BodyFlow {
    /// The BEM's body traction alone (the paper's numerics).
    #[default]
    Mesh,
    /// The exact sphere's response to the nodes near the body.
    Sphere,
}

/// The exact sphere's images of the nodes near the body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereImages {
    pub reflection: SphereReflection,
    /// Gaps (μm, from the surface) within which w = 1, and beyond which w = 0.
    pub inner: f64,
    pub outer: f64,
}

/// The weighted reflections of one instant's node forces.
#[derive(Clone, Debug, Default)]
pub struct NodeImages {
    /// (node, w, reflection) of every node with w > 0.
    pub sources: Vec<(usize, f64, Reflected)>,
    /// Σ w F_r and Σ w T_r (about the centre): the reflections' force and torque on the fluid.
    pub force: DVec3,
    pub torque: DVec3,
}

/// e^{−1/t} for t > 0, else 0 (the smooth step's building block).
fn bump(t: f64) -> f64 {
    if t > 0.0 {
        (-1.0 / t).exp()
    } else {
        0.0
    }
}

impl SphereImages {
    /// The defaults: w = 1 to 0.3 μm from the surface, 0 from 0.6 μm (the paper's 115-vertex
    /// body gives the self-mobility of a node 0.32 μm away within 1.5·10⁻⁴ of the exact one,
    /// 0.64 μm away within 7·10⁻⁶: docs/results.md, "Near the body").
    pub(crate) const INNER: f64 = 0.3;
    pub(crate) const OUTER: f64 = 0.6;

    /// Fails when a node on the surface (the worst case) would need more than
    /// [`crate::bem::sphere_reflection::MAX_DEGREE`] degrees (a blob far smaller than the body).
    pub fn new(radius: f64, epsilon: f64, viscosity: f64) -> Result<Self> {
        let reflection = SphereReflection::new(radius, epsilon, viscosity)?;
        reflection.degree_for(radius).map_err(|e| {
            Error::invalid(
                "network.epsilon",
                format!(
                    "{epsilon} μm with network.contact.body_flow = \"sphere\" and R_S = {radius} μm: {e}"
                ),
            )
        })?;
        Ok(SphereImages {
            reflection,
            inner: Self::INNER,
            outer: Self::OUTER,
        })
    }

    /// w at a gap (μm) from the surface: 1 within `inner`, 0 beyond `outer`, C^∞.
    pub fn weight(&self, gap: f64) -> f64 {
        let t = (gap - self.inner) / (self.outer - self.inner);
        if t <= 0.0 {
            1.0
        } else if t >= 1.0 {
            0.0
        } else {
            let (a, b) = (bump(1.0 - t), bump(t));
            a / (a + b)
        }
    }

    /// The reflections of `forces` at `positions` (relative to the body's centre); `anchored`
    /// says which nodes carry an anchor force, which may not be near the body.
    pub fn reflect(
        &self,
        positions: &[DVec3],
        forces: &[DVec3],
        anchored: impl Fn(usize) -> bool,
    ) -> Result<NodeImages> {
        let a = self.reflection.radius;
        let near: Vec<(usize, f64)> = positions
            .iter()
            .enumerate()
            .filter_map(|(k, p)| {
                let w = self.weight(p.length() - a);
                (w > 0.0).then_some((k, w))
            })
            .collect();
        if let Some(&(k, _)) = near.iter().find(|(k, _)| anchored(*k)) {
            return Err(Error::invalid(
                "network.contact.body_flow",
                format!(
                    "\"sphere\": anchored node {k} is {:.4} μm from the body's surface, within {} μm: \
                     anchor forces get no image (use \"mesh\", or anchors farther from the swimmer's path)",
                    positions[k].length() - a,
                    self.outer
                ),
            ));
        }
        let sources = near
            .par_iter()
            .map(|&(k, w)| Ok((k, w, self.reflection.reflect(positions[k], forces[k])?)))
            .collect::<Result<Vec<_>>>()?;
        let (mut force, mut torque) = (DVec3::ZERO, DVec3::ZERO);
        for (_, w, r) in &sources {
            force += r.force() * *w;
            torque += r.torque() * *w;
        }
        Ok(NodeImages {
            sources,
            force,
            torque,
        })
    }
}

impl NodeImages {
    pub fn is_empty(&self) -> bool {
        self.sources.is_empty()
    }

    /// out[i] += Σ_k w_k u_r,k(targets[i]) (targets relative to the body's centre).
    pub(crate) fn add_velocities(&self, targets: &[DVec3], out: &mut [DVec3]) {
        assert_eq!(targets.len(), out.len(), "one output per target");
        if self.sources.is_empty() {
            return;
        }
        out.par_iter_mut().zip(targets).for_each(|(u, &x)| {
            for (_, w, r) in &self.sources {
                *u += r.velocity(x) * *w;
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_weight_is_smooth_and_bounded() {
        let s = SphereImages::new(0.6204, 0.0796, 1.0).unwrap();
        assert_eq!(s.weight(-0.01), 1.0);
        assert_eq!(s.weight(0.3), 1.0);
        assert_eq!(s.weight(0.6), 0.0);
        assert_eq!(s.weight(5.0), 0.0);
        assert!((s.weight(0.45) - 0.5).abs() < 1e-12);
        let mut last = 1.0;
        for k in 0..=300 {
            let w = s.weight(0.3 + 0.001 * k as f64);
            assert!((0.0..=1.0).contains(&w) && w <= last, "{k}: {w}");
            // No jumps: neighbouring samples differ by at most a few percent.
            assert!(last - w < 0.02, "{k}: {last} → {w}");
            last = w;
        }
    }

    #[test]
    fn an_anchor_near_the_body_is_refused_and_far_nodes_get_no_image() {
        let s = SphereImages::new(0.6204, 0.0796, 1.0).unwrap();
        let pos = [DVec3::new(0.7, 0.0, 0.0), DVec3::new(3.0, 0.0, 0.0)];
        let f = [DVec3::X, DVec3::Y];
        let im = s.reflect(&pos, &f, |_| false).unwrap();
        assert_eq!(im.sources.len(), 1);
        assert_eq!(im.sources[0].0, 0);
        let e = s.reflect(&pos, &f, |k| k == 0).unwrap_err().to_string();
        assert!(
            e.contains("anchored node 0") && e.contains("body_flow"),
            "{e}"
        );
        assert!(s.reflect(&pos, &f, |k| k == 1).is_ok());
        // A blob too small for the series is refused when the images are set up.
        let e = SphereImages::new(0.6204, 1e-5, 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("network.epsilon") && e.contains("degree"), "{e}");
    }
}

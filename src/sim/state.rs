//! The state vector of the time evolution and the one place that knows its layout (all f64):
//!
//! ```text
//! [0..3)    X, body centre (lab)
//! [3..7)    q, body orientation, unit quaternion (x, y, z, w), body frame → lab
//! [7]       θ_F, flagellar phase relative to the body (dθ_F/dt = Ω_F)
//! [8..8+3n) node positions y_i
//! [..+L)    current rest lengths ℓ of the links
//! ```
//!
//! A rate vector (dy/dt) has the same layout. The flagellum's (swimmer frame's) orientation is
//! R_F = R_B · R_x(−θ_F): the flagellum turns relative to the body with −Ω_F ê, ê = body x axis.

use glam::{DMat3, DQuat, DVec3};

/// The sizes that fix the layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Network nodes (anchors included).
    pub nodes: usize,
    pub links: usize,
}

const CENTRE: usize = 0;
const ORIENTATION: usize = 3;
const PHASE: usize = 7;
const NODES: usize = 8;

impl Layout {
    fn rest(&self) -> usize {
        NODES + 3 * self.nodes
    }

    /// The index of X's first component.
    pub(crate) fn centre_offset(&self) -> usize {
        CENTRE
    }

    /// The index of node k's first component.
    pub(crate) fn node_offset(&self, k: usize) -> usize {
        NODES + 3 * k
    }

    /// The index of the first rest length.
    pub(crate) fn rest_offset(&self) -> usize {
        self.rest()
    }

    /// The length of a state vector.
    pub fn dim(&self) -> usize {
        self.rest() + self.links
    }

    /// What component `i` of a state vector is, as written in steps.csv: `centre.x`,
    /// `orientation.w`, `phase`, `node 12.y`, `rest_length 7` (node and link numbers from 0).
    pub(crate) fn component_name(&self, i: usize) -> String {
        const XYZ: [&str; 3] = ["x", "y", "z"];
        if i < ORIENTATION {
            format!("centre.{}", XYZ[i - CENTRE])
        } else if i < PHASE {
            format!("orientation.{}", ["x", "y", "z", "w"][i - ORIENTATION])
        } else if i == PHASE {
            "phase".to_string()
        } else if let Some(k) = self.node_of_component(i) {
            format!("node {k}.{}", XYZ[(i - NODES) % 3])
        } else if i < self.dim() {
            format!("rest_length {}", i - self.rest())
        } else {
            format!("component {i} (outside the state)")
        }
    }

    /// The network node whose position component `i` is, if it is one.
    pub(crate) fn node_of_component(&self, i: usize) -> Option<usize> {
        (NODES..self.rest()).contains(&i).then(|| (i - NODES) / 3)
    }

    /// A read-only view of the state (or rate) vector `y`.
    pub fn view<'a>(&self, y: &'a [f64]) -> State<'a> {
        debug_assert_eq!(y.len(), self.dim());
        State { y, layout: *self }
    }

    /// A writable view of the state (or rate) vector `y`.
    pub fn view_mut<'a>(&self, y: &'a mut [f64]) -> StateMut<'a> {
        debug_assert_eq!(y.len(), self.dim());
        StateMut { y, layout: *self }
    }
}

/// A state vector read by name.
#[derive(Clone, Copy)]
pub struct State<'a> {
    y: &'a [f64],
    layout: Layout,
}

impl<'a> State<'a> {
    /// X, the body centre.
    pub fn centre(&self) -> DVec3 {
        DVec3::from_slice(&self.y[CENTRE..CENTRE + 3])
    }

    /// The body orientation q, normalized.
    pub(crate) fn orientation(&self) -> DQuat {
        let o = ORIENTATION;
        DQuat::from_xyzw(self.y[o], self.y[o + 1], self.y[o + 2], self.y[o + 3]).normalize()
    }

    /// The body orientation (normalized) and the swimmer-frame rotation R_F.
    pub(crate) fn orientations(&self) -> (DQuat, DMat3) {
        let q = self.orientation();
        (
            q,
            DMat3::from_quat(q) * DMat3::from_rotation_x(-self.phase()),
        )
    }

    /// R_F, the rotation from the swimmer frame (the meshes' coordinates) to the lab: a
    /// swimmer node p of the meshes is at X + R_F p.
    pub fn swimmer_frame(&self) -> DMat3 {
        self.orientations().1
    }

    /// θ_F, the flagellar phase relative to the body (rad).
    pub fn phase(&self) -> f64 {
        self.y[PHASE]
    }

    /// y_k, the position of network node k.
    #[inline]
    pub fn node(&self, k: usize) -> DVec3 {
        let o = NODES + 3 * k;
        DVec3::new(self.y[o], self.y[o + 1], self.y[o + 2])
    }

    /// The positions of all network nodes into `out` (resized).
    pub(crate) fn nodes_into(&self, out: &mut Vec<DVec3>) {
        out.clear();
        out.extend((0..self.layout.nodes).map(|k| self.node(k)));
    }

    /// The current rest lengths ℓ of the links.
    pub(crate) fn rest_lengths(&self) -> &'a [f64] {
        &self.y[self.layout.rest()..self.layout.dim()]
    }
}

/// A state (or rate) vector written by name.
pub struct StateMut<'a> {
    y: &'a mut [f64],
    layout: Layout,
}

impl StateMut<'_> {
    pub fn set_centre(&mut self, x: DVec3) {
        self.y[CENTRE..CENTRE + 3].copy_from_slice(&x.to_array());
    }

    /// The orientation components as they are (a quaternion, or its rate), (x, y, z, w).
    pub fn set_orientation(&mut self, q: DQuat) {
        self.y[ORIENTATION..ORIENTATION + 4].copy_from_slice(&q.to_array());
    }

    pub fn set_phase(&mut self, theta: f64) {
        self.y[PHASE] = theta;
    }

    pub fn set_node(&mut self, k: usize, p: DVec3) {
        let o = NODES + 3 * k;
        self.y[o..o + 3].copy_from_slice(&p.to_array());
    }

    pub fn rest_lengths_mut(&mut self) -> &mut [f64] {
        let (a, b) = (self.layout.rest(), self.layout.dim());
        &mut self.y[a..b]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_part_of_the_state_has_its_own_place() {
        let l = Layout { nodes: 3, links: 2 };
        assert_eq!(l.dim(), 8 + 9 + 2);
        let mut y = vec![f64::NAN; l.dim()];
        let q = DQuat::from_rotation_z(0.3);
        {
            let mut m = l.view_mut(&mut y);
            m.set_centre(DVec3::new(1.0, 2.0, 3.0));
            m.set_orientation(q);
            m.set_phase(0.7);
            for k in 0..3 {
                m.set_node(k, DVec3::splat(10.0 + k as f64));
            }
            m.rest_lengths_mut().copy_from_slice(&[5.0, 6.0]);
        }
        // The setters together cover the whole vector.
        assert!(y.iter().all(|v| v.is_finite()), "{y:?}");
        let v = l.view(&y);
        assert_eq!(v.centre(), DVec3::new(1.0, 2.0, 3.0));
        assert!((v.orientation().dot(q) - 1.0).abs() < 1e-15);
        assert_eq!(v.phase(), 0.7);
        assert_eq!(v.node(2), DVec3::splat(12.0));
        assert_eq!(v.rest_lengths(), &[5.0, 6.0]);
        let mut pos = Vec::new();
        v.nodes_into(&mut pos);
        assert_eq!(
            pos,
            vec![DVec3::splat(10.0), DVec3::splat(11.0), DVec3::splat(12.0)]
        );
        // R_F = R_B · R_x(−θ_F)
        let (_, rf) = v.orientations();
        let want = DMat3::from_quat(q) * DMat3::from_rotation_x(-0.7);
        assert!((rf.x_axis - want.x_axis).length() < 1e-15);
        assert!((rf.z_axis - want.z_axis).length() < 1e-15);
    }

    #[test]
    fn component_names_follow_the_layout() {
        let l = Layout { nodes: 3, links: 2 };
        let names: Vec<String> = (0..l.dim() + 1).map(|i| l.component_name(i)).collect();
        assert_eq!(names[0], "centre.x");
        assert_eq!(names[2], "centre.z");
        assert_eq!(names[3], "orientation.x");
        assert_eq!(names[6], "orientation.w");
        assert_eq!(names[7], "phase");
        assert_eq!(names[8], "node 0.x");
        assert_eq!(names[l.node_offset(2) + 1], "node 2.y");
        assert_eq!(names[l.rest_offset() + 1], "rest_length 1");
        assert!(names[l.dim()].contains("outside"));
        assert_eq!(l.node_of_component(l.node_offset(2) + 2), Some(2));
        assert_eq!(l.node_of_component(7), None);
        assert_eq!(l.node_of_component(l.rest_offset()), None);
        // Every component of the state has a different name.
        let mut unique = names[..l.dim()].to_vec();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), l.dim());
    }
}

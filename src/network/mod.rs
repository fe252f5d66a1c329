//! The discrete viscoelastic network (SPEC §4–6): nodes joined by Maxwell links (a spring of
//! stiffness E in series with a dashpot η), some nodes anchored.
//!
//! - [`maxwell`]: link forces g, rest-length rates, potential energy, stretch;
//! - [`repulsion`]: the force that keeps nodes out of the swimmer's body;
//! - [`dissolution`]: links touched by the swimmer's dissolution sphere are destroyed;
//! - [`lattice`]: the paper's lattice, perturbed lattices, per-region properties;
//! - [`file`]: CSV files of nodes and links; [`vtk`]: VTK output.
//!
//! Links are stored as structure-of-arrays; a node → link adjacency (CSR) lets every sum over
//! a node's links run in parallel over nodes without write conflicts. η = ∞ is a Hookean
//! spring (rest length fixed); E = 0 a tracer link (no force). A destroyed link keeps its
//! row but is no longer intact: its E counts as 0 from then on.

pub mod dissolution;
pub mod file;
pub mod lattice;
pub mod maxwell;
pub mod repulsion;
pub mod vtk;

use glam::DVec3;

/// A network: node positions, anchors and links with their properties.
#[derive(Clone, Debug, Default)]
pub struct Network {
    /// y_i, μm.
    pub positions: Vec<DVec3>,
    pub anchored: Vec<bool>,
    pub links: Links,
    adjacency: Adjacency,
    /// Where the nodes came from, when from a file (for messages); not part of the network.
    pub origin: Option<NodeOrigin>,
}

/// The file a network's nodes were read from, and each node's id and line there.
#[derive(Clone, Debug, Default)]
pub struct NodeOrigin {
    pub file: String,
    pub ids: Vec<u64>,
    pub lines: Vec<usize>,
}

impl PartialEq for Network {
    /// Networks are equal when their nodes, anchors and links are; where they came from does
    /// not matter.
    fn eq(&self, other: &Self) -> bool {
        self.positions == other.positions
            && self.anchored == other.anchored
            && self.links == other.links
            && self.adjacency == other.adjacency
    }
}

/// Links (i, j) with their own properties, structure-of-arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Links {
    pub i: Vec<u32>,
    pub j: Vec<u32>,
    /// E, mPa (= fN/μm²).
    pub stiffness: Vec<f64>,
    /// η, mPa·s (= fN·s/μm²); `f64::INFINITY` for a Hookean spring.
    pub viscosity: Vec<f64>,
    /// ℓ0, μm: initial rest length.
    pub rest_length0: Vec<f64>,
    /// ℓ, μm: current rest length (the initial condition of the time evolution).
    pub rest_length: Vec<f64>,
    /// false once destroyed by dissolution.
    pub intact: Vec<bool>,
}

impl Links {
    pub fn len(&self) -> usize {
        self.i.len()
    }
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }
    /// E if intact, else 0.
    #[inline(always)]
    pub(crate) fn effective_stiffness(&self, l: usize) -> f64 {
        if self.intact[l] {
            self.stiffness[l]
        } else {
            0.0
        }
    }
}

/// For each node, the links it belongs to, with +1 when it is the link's i and −1 when j.
#[derive(Clone, Debug, Default, PartialEq)]
struct Adjacency {
    start: Vec<usize>,
    link: Vec<u32>,
    sign: Vec<f64>,
}

impl Adjacency {
    fn build(nodes: usize, links: &Links) -> Self {
        let mut count = vec![0usize; nodes + 1];
        for (&a, &b) in links.i.iter().zip(&links.j) {
            count[a as usize + 1] += 1;
            count[b as usize + 1] += 1;
        }
        for k in 0..nodes {
            count[k + 1] += count[k];
        }
        let start = count.clone();
        let mut fill = count;
        let mut link = vec![0u32; 2 * links.len()];
        let mut sign = vec![0.0; 2 * links.len()];
        for (l, (&a, &b)) in links.i.iter().zip(&links.j).enumerate() {
            for (node, s) in [(a as usize, 1.0), (b as usize, -1.0)] {
                link[fill[node]] = l as u32;
                sign[fill[node]] = s;
                fill[node] += 1;
            }
        }
        Adjacency { start, link, sign }
    }
}

impl Network {
    /// A network from its parts; indices must be valid (the constructors in [`lattice`] and
    /// [`file`] check them and report errors).
    pub fn new(positions: Vec<DVec3>, anchored: Vec<bool>, links: Links) -> Self {
        assert_eq!(positions.len(), anchored.len(), "one anchor flag per node");
        let n = positions.len();
        assert!(
            links.i.iter().chain(&links.j).all(|&k| (k as usize) < n),
            "link to a node that does not exist"
        );
        let adjacency = Adjacency::build(n, &links);
        Network {
            positions,
            anchored,
            links,
            adjacency,
            origin: None,
        }
    }

    /// "node k" for a generated network; "node ID (FILE, line L)" for one read from a file.
    pub(crate) fn node_label(&self, k: usize) -> String {
        match &self.origin {
            Some(o) if k < o.ids.len() => {
                format!("node {} ({}, line {})", o.ids[k], o.file, o.lines[k])
            }
            _ => format!("node {k}"),
        }
    }

    pub fn node_count(&self) -> usize {
        self.positions.len()
    }

    pub fn anchor_count(&self) -> usize {
        self.anchored.iter().filter(|&&a| a).count()
    }

    /// Number of links destroyed so far.
    pub fn destroyed_count(&self) -> usize {
        self.links.intact.iter().filter(|&&a| !a).count()
    }

    /// The links of node `k`, with their sign (+1: k is the link's i).
    #[inline]
    pub fn node_links(&self, k: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let a = &self.adjacency;
        (a.start[k]..a.start[k + 1]).map(move |p| (a.link[p] as usize, a.sign[p]))
    }

    /// Axis-aligned bounding box of the nodes (min, max corners).
    pub fn bbox(&self) -> (DVec3, DVec3) {
        self.positions.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        )
    }
}

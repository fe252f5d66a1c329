//! The memory a run will need, estimated from its config before anything large is allocated,
//! so that a config that cannot fit is refused with the estimate instead of aborting in an
//! allocation (or swapping for minutes).
//!
//! The dense blocks dominate: the swimmer block of order 3N_S + 7 is held as the assembled
//! matrix, its LU factors, the explicit inverse and the blocked copy (five dense copies,
//! measured: 1.16 GB resident for the paper case, whose copies are 228 MB each); the anchor
//! block of order 3N_A as matrix and factors. The rest is linear in the network (positions,
//! links, the integrator's ten state-sized vectors).

use crate::config::Config;
use crate::error::{Error, Result};

/// Counts that set the memory of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sizes {
    pub swimmer_nodes: f64,
    pub network_nodes: f64,
    pub links: f64,
    pub anchors: f64,
    /// How the anchor block will be solved (its dense factors count only when dense).
    pub anchor_solver: crate::solve::AnchorSolverChoice,
    /// The FMM's order where the network's sums may go through it (`run.sums`).
    pub fmm_order: Option<usize>,
}

impl Sizes {
    /// From the config alone (generated meshes and lattice; files count as what they hold,
    /// which is known only once read: `None` then for that part).
    pub fn from_config(c: &Config) -> Sizes {
        let m = &c.mesh;
        // A closed quadratic mesh of V vertices has 2V − 4 triangles and 4V − 6 nodes.
        let body = if m.body_file.is_some() {
            0.0
        } else if let Some(g) = &m.body_grading {
            // Validated with the config; an invalid law counts as no body.
            g.vertex_count(c.swimmer.body_radius)
                .map_or(0.0, |v| 4.0 * v as f64)
        } else {
            4.0 * m.body_vertices as f64
        };
        let flagellum = if m.flagellum_file.is_some() {
            0.0
        } else {
            let around = m.flagellum_around as f64;
            let vertices = around
                * (m.flagellum_along as f64 + 1.0 + 2.0 * m.flagellum_cap_rings as f64)
                + 2.0;
            4.0 * vertices
        };
        let n = &c.network;
        let (nodes, links, anchors) = if !n.enabled || n.nodes_file.is_some() {
            (0.0, 0.0, 0.0)
        } else {
            let [x, y, z] = n.nodes.map(|v| v as f64);
            let inner = |a: f64| (a - 2.0).max(0.0);
            (
                x * y * z,
                9.0 * x * y * z,
                x * (y * z - inner(y) * inner(z)),
            )
        };
        Sizes {
            swimmer_nodes: body + flagellum,
            network_nodes: nodes,
            links,
            anchors,
            anchor_solver: c.run.coupling.anchor_solver,
            fmm_order: fmm_order(c, nodes),
        }
    }

    /// The FMM's memory: the operators it keeps (at most 16 levels, each 316 k × k
    /// translations and a 3p³ × k basis, k ≈ 0.26 · 3p³ as measured at orders 4–7) and, per
    /// sum, its sorted copies, keys and orders (≈ 100 bytes a point) and the leaves'
    /// multipole and local expansions (3p³ doubles a leaf box each, and the parents' locals:
    /// ≈ 450 bytes a point at the ≈ 30 points a leaf of a 10⁶-node lattice): 800 bytes a
    /// point, with a margin (at 300, a lattice_1e6 run peaked 7 % above the estimate:
    /// 5.73 GB against 5.33).
    fn fmm_bytes(&self) -> f64 {
        let Some(p) = self.fmm_order else {
            return 0.0;
        };
        let n3 = 3.0 * (p as f64).powi(3);
        let k = 0.26 * n3;
        16.0 * 8.0 * (316.0 * k * k + n3 * k) + 800.0 * (self.network_nodes + self.swimmer_nodes)
    }

    /// The run's per-swimmer-node term (20 kB a node): all that building and writing the
    /// meshes holds.
    pub fn mesh_bytes(&self) -> f64 {
        2.0e4 * self.swimmer_nodes
    }

    /// The free swimmer's solve: the five dense copies of its block and the meshes.
    pub fn swimmer_bytes(&self) -> f64 {
        let swimmer = 3.0 * self.swimmer_nodes + 7.0;
        8.0 * 5.0 * swimmer * swimmer + self.mesh_bytes()
    }

    /// The network itself: its nodes and links, without the integrator's state.
    pub fn network_bytes(&self) -> f64 {
        400.0 * self.network_nodes + 120.0 * self.links
    }

    /// Bytes the run will hold at its peak.
    pub fn bytes(&self) -> f64 {
        let anchors = 3.0 * self.anchors;
        let dense_anchors = if self.anchor_solver.is_dense(self.anchors as usize) {
            2.0 * anchors * anchors
        } else {
            0.0
        };
        let state = 3.0 * self.network_nodes + self.links;
        self.swimmer_bytes()
            + 8.0 * dense_anchors
            + self.network_bytes()
            + 8.0 * 12.0 * state
            + self.fmm_bytes()
    }
}

/// The FMM's order if a config's network sums may go through it: `run.sums = "fmm"`, or
/// "auto" with a network past the crossover.
pub fn fmm_order(c: &Config, nodes: f64) -> Option<usize> {
    use crate::backend::SumsChoice;
    let through = match c.run.sums {
        SumsChoice::Direct => false,
        SumsChoice::Fmm => true,
        SumsChoice::Auto => nodes >= crate::backend::cpu::AUTO_FMM_NODES as f64,
    };
    through.then(|| crate::fmm::FmmParams::for_tolerance(c.run.fmm_tolerance).order)
}

/// Memory the system says is available (`MemAvailable` of /proc/meminfo), where it says so.
pub fn available_bytes() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// Refuse sizes whose estimate exceeds the memory available (or 2⁴⁰ bytes where the system
/// does not say).
pub fn check(sizes: &Sizes, source: &str) -> Result<()> {
    let counts = format!(
        "{:.0} swimmer nodes: a dense swimmer block of order {:.0}; {:.0} network nodes, {:.0} \
         links, {:.0} anchors",
        sizes.swimmer_nodes,
        3.0 * sizes.swimmer_nodes + 7.0,
        sizes.network_nodes,
        sizes.links,
        sizes.anchors,
    );
    refuse_beyond(
        sizes.bytes(),
        source,
        "this run",
        &counts,
        "mesh.* or network.nodes",
    )
}

/// As `check`, for a command that only builds and writes the meshes (`swimnet mesh`): the
/// per-node term of the run's estimate, none of its dense blocks.
pub fn check_meshes(sizes: &Sizes, source: &str) -> Result<()> {
    let counts = format!("{:.0} swimmer nodes", sizes.swimmer_nodes);
    refuse_beyond(
        sizes.mesh_bytes(),
        source,
        "writing these meshes",
        &counts,
        "mesh.*",
    )
}

/// As `check`, for a command that solves the free swimmer alone (`swimnet newtonian`): the
/// swimmer's dense blocks and per-node terms, none of the network's.
pub fn check_swimmer(sizes: &Sizes, source: &str) -> Result<()> {
    let counts = format!(
        "{:.0} swimmer nodes: a dense swimmer block of order {:.0}",
        sizes.swimmer_nodes,
        3.0 * sizes.swimmer_nodes + 7.0
    );
    refuse_beyond(
        sizes.swimmer_bytes(),
        source,
        "the free swimmer's solve",
        &counts,
        "mesh.*",
    )
}

/// As `check`, for a command that only builds and writes the network (`swimnet network`):
/// the run's per-node and per-link terms, none of the swimmer's or the integrator's.
pub fn check_network(sizes: &Sizes, source: &str) -> Result<()> {
    let counts = format!(
        "{:.0} network nodes, {:.0} links",
        sizes.network_nodes, sizes.links
    );
    refuse_beyond(
        sizes.network_bytes(),
        source,
        "building this network",
        &counts,
        "network.nodes",
    )
}

fn refuse_beyond(need: f64, source: &str, what: &str, counts: &str, coarsen: &str) -> Result<()> {
    let have = available_bytes().unwrap_or(1024f64.powi(4));
    if need.is_finite() && need <= have {
        return Ok(());
    }
    let gib = |b: f64| b / 1024f64.powi(3);
    Err(Error::Config {
        file: source.into(),
        message: format!(
            "{what} needs about {:.3e} GiB of memory ({counts}) and {:.1} GiB are available: \
             coarsen {coarsen}",
            gib(need),
            gib(have)
        ),
    })
}

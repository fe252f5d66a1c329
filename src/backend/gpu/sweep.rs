//! The swimmer–anchor coupling sweeps on the device (`run.coupling.sweeps`; the method is
//! in the docs of `solve`). The explicit inverses of the swimmer system (swimmer frame) and
//! of the anchor block (lab frame) are uploaded once per run; each Gauss–Seidel sweep is then
//! one submission:
//!
//! 1. the swimmer's tractions (in its unknowns x) → their far rule's point forces
//!    (shaders/sweep_pack.wgsl, shaders/point_sums_far.wgsl) → their velocity v at the anchors
//!    (shaders/point_sums.wgsl);
//! 2. b = R(−(u0 + v)), f_A = Rᵀ A_AA⁻¹ b, Δf_A and the two norms of the stop test
//!    (sweep_anchor_rhs, gemv, sweep_finish, sweep_norms);
//! 3. the velocity of Δf_A at the swimmer's nodes, and x + A_S⁻¹(−u, 0) into a second
//!    buffer (point_sums, sweep_correct, gemv, sweep_add),
//!
//! and only |Δf_A|² and |f_A|² come back for the host's stop test; x and f_A come back once,
//! when it stops (x as the sweep found it: the last correction is not applied, as on the
//! host). f64 devices only; used only while no anchor is near the swimmer's surface (the
//! near-field corrections are the host's), else that right-hand side sweeps on the host.
//! Every correction applies the whole inverse (the host's reduced basis is not used here).

use faer::MatRef;
use glam::DVec3;

use super::point_sums::{
    point_params, ranges, source_parts, FarForces, PointSums, SOURCES_PER_DISPATCH,
};
use super::{Bindable, GpuDevice, Kept, Pass, Precision, Slot};
use crate::backend::SweepProblem;
use crate::error::{Error, Result};
use crate::kernel::cortez2005::prefactor;

/// A dense matrix kept on the device by blocks of rows, each within one binding and one
/// dispatch dimension.
pub(crate) struct DeviceMatrix {
    pub rows: usize,
    pub cols: usize,
    /// (first row, rows, entries row-major).
    blocks: Vec<(usize, usize, Kept)>,
}

impl DeviceMatrix {
    /// Upload `m` (None when not even one row fits a binding).
    pub fn upload(dev: &GpuDevice, m: MatRef<'_, f64>) -> Option<Self> {
        let (rows, cols) = (m.nrows(), m.ncols());
        let row_bytes = 8 * cols.max(1) as u64;
        let per = (dev.max_binding() / row_bytes)
            .min(u64::from(dev.limits.max_compute_workgroups_per_dimension))
            as usize;
        if per == 0 || rows == 0 {
            return None;
        }
        let blocks = (0..rows)
            .step_by(per)
            .map(|r0| {
                let r1 = (r0 + per).min(rows);
                let mut bytes = Vec::with_capacity((r1 - r0) * cols * 8);
                for r in r0..r1 {
                    for c in 0..cols {
                        bytes.extend_from_slice(&m[(r, c)].to_le_bytes());
                    }
                }
                (r0, r1 - r0, dev.persistent(&bytes))
            })
            .collect();
        Some(DeviceMatrix { rows, cols, blocks })
    }
}

/// The two inverses of a run.
pub(crate) struct SweepOperators {
    pub swimmer: DeviceMatrix,
    pub anchors: DeviceMatrix,
}

/// The sweep's kernels.
pub(crate) struct DeviceSweep {
    pack: wgpu::ComputePipeline,
    anchor_rhs: wgpu::ComputePipeline,
    gemv: wgpu::ComputePipeline,
    finish: wgpu::ComputePipeline,
    norms: wgpu::ComputePipeline,
    correct: wgpu::ComputePipeline,
    add: wgpu::ComputePipeline,
}

/// A params uniform of two counts (then padding).
fn counts(a: u32, b: u32, c: u32) -> Vec<u8> {
    [a, b, c, 0].iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn groups(n: usize, wg: u32) -> (u32, u32) {
    ((n as u32).div_ceil(wg), 1)
}

/// One dispatch of `pipeline` per set of bindings, the k-th with `groups(k)` workgroups.
fn dispatches<'a, 'b, const K: usize>(
    v: &mut Vec<Pass<'a, 'b>>,
    pipeline: &'a wgpu::ComputePipeline,
    bindings: &'a [[&'b dyn Bindable; K]],
    groups: impl Fn(usize) -> (u32, u32),
) {
    for (k, b) in bindings.iter().enumerate() {
        v.push((pipeline, &b[..], groups(k)));
    }
}

/// The bindings of y = M x, one per block of M's rows.
fn gemv_bindings<'b>(
    m: &'b DeviceMatrix,
    uniforms: &'b [Slot],
    x: &'b dyn Bindable,
    y: &'b dyn Bindable,
) -> Vec<[&'b dyn Bindable; 4]> {
    uniforms
        .iter()
        .zip(&m.blocks)
        .map(|(u, blk)| [u as &dyn Bindable, &blk.2, x, y])
        .collect()
}

impl DeviceSweep {
    /// The kernels, on an f64 device (None on an f32 one).
    pub fn new(dev: &GpuDevice) -> Option<Self> {
        if dev.precision != Precision::F64 {
            return None;
        }
        let k = |label: &str, src: &str| dev.pipeline(label, src);
        Some(DeviceSweep {
            pack: k(
                "sweep_pack",
                include_str!("../../../shaders/sweep_pack.wgsl"),
            ),
            anchor_rhs: k(
                "sweep_anchor_rhs",
                include_str!("../../../shaders/sweep_anchor_rhs.wgsl"),
            ),
            gemv: k("gemv", include_str!("../../../shaders/sweep_gemv.wgsl")),
            finish: k(
                "sweep_finish",
                include_str!("../../../shaders/sweep_finish.wgsl"),
            ),
            norms: k(
                "sweep_norms",
                include_str!("../../../shaders/sweep_norms.wgsl"),
            ),
            correct: k(
                "sweep_correct",
                include_str!("../../../shaders/sweep_correct.wgsl"),
            ),
            add: k("sweep_add", include_str!("../../../shaders/sweep_add.wgsl")),
        })
    }

    /// Whether `ops` are the inverses of this problem (x of the swimmer's order, three
    /// unknowns per anchor).
    pub fn matches(ops: &SweepOperators, problem: &SweepProblem, x: &[f64]) -> bool {
        ops.swimmer.rows == x.len()
            && ops.swimmer.cols == x.len()
            && ops.anchors.rows == 3 * problem.anchors.len()
            && ops.anchors.cols == 3 * problem.anchors.len()
            && x.len() >= 3 * problem.surface.mesh.nodes.len()
    }

    /// The first swimmer solve, x = A_S⁻¹(b − (u_A, 0)) with b in `x` on entry (the swimmer
    /// system's right-hand side without the anchors' flow) and u_A the velocity of the
    /// anchor forces `fa` at the swimmer's nodes, then sweeps until `decide(|Δf_A|², |f_A|²)`
    /// says stop (or fails); then `x` and `fa` hold what the host's loop would hold at that
    /// stop. Nothing is written to them on an error. Without `decide`, only the anchor half
    /// of one sweep: `fa` receives the anchor forces that hold the anchors against the
    /// tractions in `x` (x is left alone).
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &self,
        dev: &GpuDevice,
        sums: &PointSums,
        far: &FarForces,
        ops: &SweepOperators,
        problem: &SweepProblem,
        x: &mut [f64],
        fa: &mut [DVec3],
        mut decide: Option<&mut dyn FnMut(f64, f64) -> Result<bool>>,
    ) -> Result<()> {
        let wg = dev.params.workgroup;
        if dev.is_lost() {
            return Err(Error::Gpu("the GPU device is lost".into()));
        }
        let p = dev.precision;
        let surface = problem.surface;
        let (ns, na, dim) = (surface.mesh.nodes.len(), problem.anchors.len(), x.len());
        let nf = 7 * surface.mesh.elements.len();
        let stride = (4 * p.size()) as u64;
        // Kept on the device from the earlier sums of this right-hand side.
        let anchors4 = dev.resident(&p.packed(problem.anchors));
        let nodes4 = dev.resident(&p.packed(&surface.mesh.nodes));
        let far_points = dev.resident(&p.packed(surface.far_points.as_flattened()));
        let tables = far.tables(dev, surface);
        // Uploaded per right-hand side.
        let xb = [
            dev.storage(&p.bytes(x)),
            dev.output(dim as u64 * p.size() as u64),
        ];
        let fa4 = dev.storage(&p.packed(fa));
        let known4 = dev.storage(&p.packed(problem.known));
        let rot = dev.storage(&p.bytes(&problem.rotation.transpose().to_cols_array()));
        // Made on the device.
        let density4 = dev.output(ns as u64 * stride);
        let far_forces = dev.output(nf as u64 * stride);
        let v4 = dev.output(na as u64 * stride);
        let b = dev.output(3 * na as u64 * 8);
        let y = dev.output(3 * na as u64 * 8);
        let dfa4 = dev.output(na as u64 * stride);
        let ua4 = dev.output(ns as u64 * stride);
        let db = dev.output(dim as u64 * 8);
        let dx = dev.output(dim as u64 * 8);
        let s = dev.output(16);
        let scale = prefactor(problem.viscosity);
        let u_pack = dev.uniform(&counts(ns as u32, 0, 0));
        let u_anchors = dev.uniform(&counts(na as u32, 0, 0));
        let u_correct = dev.uniform(&counts(ns as u32, dim as u32, 0));
        let u_add = dev.uniform(&counts(dim as u32, 0, 0));
        // The point sums in source chunks (each within one dispatch's loop limit).
        let (far_chunks, anchor_chunks) = (
            ranges(nf, SOURCES_PER_DISPATCH),
            ranges(na, SOURCES_PER_DISPATCH),
        );
        let eps_s = problem.surface_epsilon * problem.surface_epsilon;
        let eps_n = problem.node_epsilon * problem.node_epsilon;
        let u_far: Vec<Slot> = far_chunks
            .iter()
            .enumerate()
            .map(|(k, &(s0, s1))| {
                dev.uniform(&point_params(
                    p,
                    na as u32,
                    (s1 - s0) as u32,
                    k > 0,
                    eps_s,
                    scale,
                ))
            })
            .collect();
        let u_back: Vec<Slot> = anchor_chunks
            .iter()
            .enumerate()
            .map(|(k, &(s0, s1))| {
                dev.uniform(&point_params(
                    p,
                    ns as u32,
                    (s1 - s0) as u32,
                    k > 0,
                    eps_n,
                    scale,
                ))
            })
            .collect();
        let far_parts = source_parts(&far_points, &far_forces, &far_chunks, stride);
        let anchor_parts = source_parts(&anchors4, &dfa4, &anchor_chunks, stride);
        let gemv_uniforms = |m: &DeviceMatrix| -> Vec<Slot> {
            m.blocks
                .iter()
                .map(|&(r0, rows, _)| dev.uniform(&counts(rows as u32, m.cols as u32, r0 as u32)))
                .collect()
        };
        let (u_gemv_a, u_gemv_s) = (gemv_uniforms(&ops.anchors), gemv_uniforms(&ops.swimmer));

        // The bindings of both parities (x in buffer j, the corrected x into 1 − j).
        let expand = tables.bindings(&density4, &far_forces);
        let far_sums: Vec<[&dyn Bindable; 5]> = u_far
            .iter()
            .zip(&far_parts)
            .map(|(u, (y, f))| [u as &dyn Bindable, &anchors4, y, f, &v4])
            .collect();
        let rhs: [&dyn Bindable; 5] = [&u_anchors, &rot, &known4, &v4, &b];
        let gemv_a = gemv_bindings(&ops.anchors, &u_gemv_a, &b, &y);
        let finish: [&dyn Bindable; 5] = [&u_anchors, &rot, &y, &fa4, &dfa4];
        let norms: [&dyn Bindable; 4] = [&u_anchors, &fa4, &dfa4, &s];
        let back_sums: Vec<[&dyn Bindable; 5]> = u_back
            .iter()
            .zip(&anchor_parts)
            .map(|(u, (y, f))| [u as &dyn Bindable, &nodes4, y, f, &ua4])
            .collect();
        let correct: [&dyn Bindable; 3] = [&u_correct, &ua4, &db];
        let gemv_s = gemv_bindings(&ops.swimmer, &u_gemv_s, &db, &dx);
        // The first solve: u_A of f_A, b − (u_A, 0) into dx, its solve into x buffer 1.
        let start_parts = source_parts(&anchors4, &fa4, &anchor_chunks, stride);
        let start_sums: Vec<[&dyn Bindable; 5]> = u_back
            .iter()
            .zip(&start_parts)
            .map(|(u, (y, f))| [u as &dyn Bindable, &nodes4, y, f, &ua4])
            .collect();
        let start_add: [&dyn Bindable; 4] = [&u_add, &xb[0], &db, &dx];
        let start_gemv = gemv_bindings(&ops.swimmer, &u_gemv_s, &dx, &xb[1]);
        let pack: [[&dyn Bindable; 3]; 2] =
            [[&u_pack, &xb[0], &density4], [&u_pack, &xb[1], &density4]];
        let add: [[&dyn Bindable; 4]; 2] =
            [[&u_add, &xb[0], &dx, &xb[1]], [&u_add, &xb[1], &dx, &xb[0]]];
        let half = decide.is_none();
        // A product with a kept inverse: one dispatch per block, a workgroup per row.
        let rows = |m: &DeviceMatrix, k: usize| (m.blocks[k].1 as u32, 1);
        let (anchors_m, swimmer_m) = (&ops.anchors, &ops.swimmer);
        let first_solve = || -> Vec<Pass> {
            let mut v: Vec<Pass> = Vec::new();
            dispatches(&mut v, sums.pipeline(), &start_sums, |_| groups(ns, wg));
            v.push((&self.correct, &correct[..], groups(dim, wg)));
            v.push((&self.add, &start_add[..], groups(dim, wg)));
            dispatches(&mut v, &self.gemv, &start_gemv, |k| rows(swimmer_m, k));
            v
        };
        let sweep = |j: usize| -> Vec<Pass> {
            let mut v: Vec<Pass> = vec![(&self.pack, &pack[j][..], groups(ns, wg))];
            v.push((tables.pipeline, &expand[..], (tables.groups, 1)));
            dispatches(&mut v, sums.pipeline(), &far_sums, |_| groups(na, wg));
            v.push((&self.anchor_rhs, &rhs[..], groups(na, wg)));
            dispatches(&mut v, &self.gemv, &gemv_a, |k| rows(anchors_m, k));
            v.push((&self.finish, &finish[..], groups(na, wg)));
            v.push((&self.norms, &norms[..], (1, 1)));
            if half {
                return v;
            }
            dispatches(&mut v, sums.pipeline(), &back_sums, |_| groups(ns, wg));
            v.push((&self.correct, &correct[..], groups(dim, wg)));
            dispatches(&mut v, &self.gemv, &gemv_s, |k| rows(swimmer_m, k));
            v.push((&self.add, &add[j][..], groups(dim, wg)));
            v
        };
        let read_fa = |bytes: &[u8], fa: &mut [DVec3]| {
            let f = p.values(bytes);
            for (k, fk) in fa.iter_mut().enumerate() {
                *fk = DVec3::new(f[4 * k], f[4 * k + 1], f[4 * k + 2]);
            }
        };
        let Some(decide) = decide.as_mut() else {
            let bytes = dev.run_passes(&sweep(0), &fa4, na as u64 * stride)?;
            read_fa(&bytes, fa);
            return Ok(());
        };
        // x buffer 0 holds b; the first solve puts x into buffer 1, where the sweeps start.
        let mut j = 1;
        let mut passes = first_solve();
        loop {
            passes.extend(sweep(j));
            let bytes = dev.run_passes(&passes, &s, 2 * p.size() as u64)?;
            passes.clear();
            let v = p.values(&bytes);
            if decide(v[0], v[1])? {
                let enc = dev.device.create_command_encoder(&Default::default());
                let back = dev.submit_and_read(
                    enc,
                    &[
                        (xb[j].buffer(), dim as u64 * p.size() as u64),
                        (fa4.buffer(), na as u64 * stride),
                    ],
                )?;
                x.copy_from_slice(&p.values(&back[0]));
                read_fa(&back[1], fa);
                return Ok(());
            }
            j = 1 - j;
        }
    }
}

//! Point sums (regularized Stokeslets from points at points): f32 and f64 against the CPU,
//! many sources, buffer reuse, the host↔device traffic and the positions kept on the device.

use super::*;

fn point_sums(p: Precision) {
    point_sums_with(p, GpuParams::default())
}

pub(crate) fn point_sums_with(p: Precision, params: GpuParams) {
    let Some(g) = gpu_with(p, params) else { return };
    // more targets and sources than one workgroup tile, not multiples of it
    let targets = random_points(1000, 1, 4.0);
    let mut sources = random_points(1501, 2, 4.0);
    sources[7] = targets[3]; // a target on a source (r = 0)
    let forces = random_points(1501, 3, 100.0);
    let mut a = vec![DVec3::ZERO; targets.len()];
    let mut b = vec![DVec3::ZERO; targets.len()];
    g.point_velocities(&targets, &sources, &forces, 0.0796, 1.3, &mut a);
    CpuEvaluator::default().point_velocities(&targets, &sources, &forces, 0.0796, 1.3, &mut b);
    let e = worst(&a, &b);
    eprintln!("point sums {}: {e:.3e}", p.name());
    assert!(e <= tolerance(p), "point sums {}: {e:.3e}", p.name());
    assert!(!g.has_failed());
}

/// Sums over many sources (10⁵, forces of one sign as a network's weight would give), in
/// f32: the interactions are f32, each tile of 64 summed in f32, the tiles accumulated with
/// compensation, so the error stays near that of the interactions (measured 4.6e-7 of the
/// largest velocity; 5.2e-6 without the compensation) — asserted at 2e-6. Also the check
/// that every source counts: lavapipe ends a loop after 65 535 iterations, which dropped all
/// sources past the 63 500th (error 0.36) until the sources were split into dispatches.
#[test]
fn f32_sums_over_many_sources_keep_their_accuracy() {
    let p = Precision::F32;
    let Some(g) = gpu(p) else { return };
    let targets = random_points(256, 11, 40.0);
    let m = 100_000;
    let sources = random_points(m, 12, 40.0);
    let forces: Vec<DVec3> = random_points(m, 13, 1.0)
        .into_iter()
        .map(|f| f + DVec3::new(0.5, 0.3, 0.1))
        .collect();
    let mut a = vec![DVec3::ZERO; targets.len()];
    let mut b = vec![DVec3::ZERO; targets.len()];
    g.point_velocities(&targets, &sources, &forces, 0.0796, 1.0, &mut a);
    CpuEvaluator::default().point_velocities(&targets, &sources, &forces, 0.0796, 1.0, &mut b);
    assert!(!g.has_failed());
    let e = worst(&a, &b);
    eprintln!("f32 point sums over 1e5 sources: {e:.3e}");
    assert!(e <= 2e-6, "{e:.3e}");
}

#[test]
fn point_sums_f32() {
    point_sums(Precision::F32)
}

#[test]
fn point_sums_f64() {
    point_sums(Precision::F64)
}

/// Device buffers are reused between calls: a small call after a large one (same buffers,
/// stale values beyond the small sizes) and the large one again still equal the CPU.
#[test]
fn reused_buffers_do_not_leak_between_calls() {
    let p = Precision::F32;
    let Some(g) = gpu(p) else { return };
    let cpu = CpuEvaluator::default();
    for (n, m, seed) in [(700, 900, 10), (37, 45, 20), (700, 900, 30), (5, 3, 40)] {
        let targets = random_points(n, seed, 3.0);
        let sources = random_points(m, seed + 1, 3.0);
        let forces = random_points(m, seed + 2, 50.0);
        let mut a = vec![DVec3::ZERO; n];
        let mut b = vec![DVec3::ZERO; n];
        g.point_velocities(&targets, &sources, &forces, 0.05, 1.0, &mut a);
        cpu.point_velocities(&targets, &sources, &forces, 0.05, 1.0, &mut b);
        assert!(!g.has_failed(), "the GPU path fell back to the CPU");
        let e = worst(&a, &b);
        assert!(e <= tolerance(p), "{n} × {m}: {e:.3e}");
    }
}

/// The host↔device counters count what a point-sum call moves: one submission; up, the
/// targets and the source positions (4 values each, kept on the device while they repeat),
/// the forces (4 values each) and the parameters (four u32, ε² and the scale), each padded
/// to 16 bytes; down, the 4 values per target. A second call at the same positions uploads
/// only the forces and the parameters. The CPU evaluator reports none.
#[test]
fn host_device_traffic_is_counted() {
    assert!(CpuEvaluator::default().transfers().is_none());
    for p in [Precision::F32, Precision::F64] {
        let Some(g) = gpu(p) else { return };
        let sz = match p {
            Precision::F32 => 4u64,
            Precision::F64 => 8,
        };
        let pad = |b: u64| b.div_ceil(16) * 16;
        // Other seeds for each size: points drawn from one seed would be the beginning of
        // an earlier upload and found on the device (what the known sums rely on).
        for (n, m, seed) in [(700usize, 900usize, 7), (5, 3, 70)] {
            let targets = random_points(n, seed, 3.0);
            let sources = random_points(m, seed + 1, 3.0);
            let mut a = vec![DVec3::ZERO; n];
            let (n64, m64) = (n as u64, m as u64);
            for (call, seed) in [(0, seed + 2), (1, seed + 3)] {
                let forces = random_points(m, seed, 50.0);
                let before = g.transfers().unwrap();
                g.point_velocities(&targets, &sources, &forces, 0.05, 1.0, &mut a);
                assert!(!g.has_failed());
                let d = g.transfers().unwrap() - before;
                assert_eq!(d.submissions, 1, "{p:?} {n} × {m}");
                assert_eq!(d.bytes_down, 4 * n64 * sz, "{p:?} {n} × {m}");
                let positions = if call == 0 {
                    pad(4 * n64 * sz) + pad(4 * m64 * sz)
                } else {
                    0
                };
                assert_eq!(
                    d.bytes_up,
                    positions + pad(4 * m64 * sz) + pad(16 + 2 * sz),
                    "{p:?} {n} × {m}, call {call}"
                );
            }
        }
    }
}

/// Positions kept on the device are used again only for exactly the same bytes (or the
/// beginning of a longer upload): a source moved by one ulp is uploaded anew, positions asked
/// for again after more distinct arrays than the device keeps still give the CPU's sums, and
/// sources that begin the targets' upload are found there.
#[test]
fn kept_positions_are_reused_only_when_equal() {
    let p = Precision::F64;
    let Some(g) = gpu(p) else { return };
    let cpu = CpuEvaluator::default();
    let (n, m) = (130, 170);
    let targets = random_points(n, 1, 3.0);
    let sources = random_points(m, 2, 3.0);
    let forces = random_points(m, 3, 50.0);
    let check = |t: &[DVec3], s: &[DVec3], what: &str| {
        let mut a = vec![DVec3::ZERO; t.len()];
        let mut b = vec![DVec3::ZERO; t.len()];
        g.point_velocities(t, s, &forces, 0.05, 1.0, &mut a);
        cpu.point_velocities(t, s, &forces, 0.05, 1.0, &mut b);
        assert!(!g.has_failed());
        let e = worst(&a, &b);
        assert!(e <= tolerance(p), "{what}: {e:.3e}");
    };
    check(&targets, &sources, "first");
    let mut moved = sources.clone();
    moved[m / 2].y = f64::from_bits(moved[m / 2].y.to_bits() + 1);
    let before = g.transfers().unwrap();
    check(&targets, &moved, "one source moved by one ulp");
    let d = g.transfers().unwrap() - before;
    let pad = |b: u64| b.div_ceil(16) * 16;
    assert_eq!(d.bytes_up, 2 * pad(4 * m as u64 * 8) + pad(16 + 16));
    for k in 0..12 {
        let t = random_points(n, 100 + k, 3.0);
        check(&t, &sources, "another target set");
    }
    check(&targets, &sources, "the first again");
    check(&targets, &moved, "the moved one again");
    // Sources that are the beginning of the targets' upload are found there: only the
    // forces and the parameters go up, and the sums are still right.
    let head = &targets[..n / 2];
    let part_forces = &forces[..n / 2];
    let mut a = vec![DVec3::ZERO; n];
    let mut b = vec![DVec3::ZERO; n];
    let before = g.transfers().unwrap();
    g.point_velocities(&targets, head, part_forces, 0.05, 1.0, &mut a);
    let d = g.transfers().unwrap() - before;
    cpu.point_velocities(&targets, head, part_forces, 0.05, 1.0, &mut b);
    assert!(worst(&a, &b) <= tolerance(p));
    assert_eq!(d.bytes_up, pad(4 * (n / 2) as u64 * 8) + pad(16 + 16));
}

//! The kernels with shrunken workgroups give the CPU's numbers as the default sizes do.

use super::coupling::conjugate_gradients_with;
use super::point_sums::point_sums_with;
use super::surface::surface_sums_with;
use super::*;

/// The kernels with shrunken workgroups (8 and 32 instead of 64 and 256): the tiles of the
/// point sums and the reductions of the conjugate gradients run many times on these inputs,
/// and must give the CPU's numbers as the default sizes do.
#[test]
fn the_kernels_with_small_workgroups_match_the_cpu() {
    let small = GpuParams {
        workgroup: 8,
        wide: 32,
    };
    point_sums_with(Precision::F64, small);
    point_sums_with(Precision::F32, small);
    surface_sums_with(Precision::F64, small);
    conjugate_gradients_with(small);
    if let Some((adapter, s)) = choose(Choice::Any) {
        let bad = GpuParams {
            workgroup: 48,
            wide: 256,
        };
        let e = GpuDevice::open_with(&adapter, s, None, bad)
            .err()
            .expect("a workgroup of 48 is refused")
            .to_string();
        assert!(
            e.contains("GpuParams") && e.contains("powers of two"),
            "{e}"
        );
    }
}

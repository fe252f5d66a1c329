//! The regularized Stokeslet of Cortez, Fauci & Medovikov (Phys. Fluids 17, 031504, 2005),
//! blob φ_ε(r) = 15ε⁴ / (8π (r²+ε²)^{7/2}) (Cortez 2001, SIAM J. Sci. Comput. 23, 1204).
//!
//! For a force f at y and d = x − y, r = |d| (SPEC §2):
//!
//! ```text
//! u(x) = S_ε(d) f = [ f (r² + 2ε²) + (f·d) d ] / ( 8π μ (r² + ε²)^{3/2} )
//! ```
//!
//! The functions here leave out the factor 1/(8πμ); callers multiply once by
//! [`prefactor`]. At r = 0 the tensor is 2ε²/ε³ I = (2/ε) I, i.e. S_ε = I/(4πμε).

use glam::DVec3;

/// The six independent components (xx, xy, xz, yy, yz, zz) of a symmetric 3×3 tensor.
pub type SymTensor = [f64; 6];

/// 1/(8πμ), the factor left out of [`apply`] and [`sym_tensor`].
#[inline]
pub(crate) fn prefactor(viscosity: f64) -> f64 {
    1.0 / (8.0 * std::f64::consts::PI * viscosity)
}

/// 8πμ S_ε(d) f, with `eps2` = ε².
#[inline(always)]
pub fn apply(d: DVec3, f: DVec3, eps2: f64) -> DVec3 {
    let r2 = d.length_squared();
    let s = r2 + eps2;
    let h2 = 1.0 / (s * s.sqrt());
    let h1 = (r2 + 2.0 * eps2) * h2;
    f * h1 + d * (f.dot(d) * h2)
}

/// The components of 8πμ S_ε(d), with `eps2` = ε².
#[inline(always)]
pub fn sym_tensor(d: DVec3, eps2: f64) -> SymTensor {
    let r2 = d.length_squared();
    let s = r2 + eps2;
    let h2 = 1.0 / (s * s.sqrt());
    let h1 = (r2 + 2.0 * eps2) * h2;
    [
        h1 + d.x * d.x * h2,
        d.x * d.y * h2,
        d.x * d.z * h2,
        h1 + d.y * d.y * h2,
        d.y * d.z * h2,
        h1 + d.z * d.z * h2,
    ]
}

/// Multiply a symmetric tensor by a vector.
#[inline(always)]
pub(crate) fn sym_mul(t: &SymTensor, f: DVec3) -> DVec3 {
    DVec3::new(
        t[0] * f.x + t[1] * f.y + t[2] * f.z,
        t[1] * f.x + t[3] * f.y + t[4] * f.z,
        t[2] * f.x + t[4] * f.y + t[5] * f.z,
    )
}

/// The dense block of point Stokeslets, S_ε(x_i − y_j)/(8πμ) at rows 3i.., columns
/// `col0` + 3j.., row-major with leading dimension `ld`.
pub(crate) fn point_block(
    targets: &[DVec3],
    sources: &[DVec3],
    epsilon: f64,
    viscosity: f64,
    out: &mut [f64],
    ld: usize,
    col0: usize,
) {
    let c = prefactor(viscosity);
    let eps2 = epsilon * epsilon;
    for (i, &x) in targets.iter().enumerate() {
        for (j, &y) in sources.iter().enumerate() {
            let t = sym_tensor(x - y, eps2);
            let full = [[t[0], t[1], t[2]], [t[1], t[3], t[4]], [t[2], t[4], t[5]]];
            for a in 0..3 {
                let row =
                    &mut out[(3 * i + a) * ld + col0 + 3 * j..(3 * i + a) * ld + col0 + 3 * j + 3];
                for b in 0..3 {
                    row[b] = c * full[a][b];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tensor_matches_apply() {
        let d = DVec3::new(0.3, -0.7, 1.1);
        let f = DVec3::new(-2.0, 0.5, 0.25);
        let eps2 = 0.01;
        let a = apply(d, f, eps2);
        let b = sym_mul(&sym_tensor(d, eps2), f);
        assert!((a - b).length() < 1e-14 * a.length());
    }

    #[test]
    fn value_at_origin_is_two_over_eps() {
        let eps = 0.05;
        let t = sym_tensor(DVec3::ZERO, eps * eps);
        assert!((t[0] - 2.0 / eps).abs() < 1e-12 * t[0]);
        assert_eq!(t[1], 0.0);
    }

    #[test]
    fn far_field_is_the_singular_stokeslet() {
        // For r ≫ ε the regularized Stokeslet tends to the Oseen tensor (I/r + d d/r³).
        let d = DVec3::new(1.0, 2.0, -0.5);
        let r = d.length();
        let t = sym_tensor(d, 1e-16);
        let oseen_xy = d.x * d.y / (r * r * r);
        let oseen_xx = 1.0 / r + d.x * d.x / (r * r * r);
        assert!((t[1] - oseen_xy).abs() < 1e-12);
        assert!((t[0] - oseen_xx).abs() < 1e-12);
    }

    #[test]
    fn velocity_is_divergence_free() {
        // The regularized Stokeslet flow is exactly incompressible: check by central differences.
        let f = DVec3::new(0.3, -1.0, 0.7);
        let eps2 = 0.04;
        let x = DVec3::new(0.2, 0.1, -0.15);
        let h = 1e-5;
        let mut div = 0.0;
        for k in 0..3 {
            let mut e = DVec3::ZERO;
            e[k] = h;
            div += (apply(x + e, f, eps2)[k] - apply(x - e, f, eps2)[k]) / (2.0 * h);
        }
        assert!(div.abs() < 1e-6, "divergence {div}");
    }
}

//! Sums of regularized Stokeslets over many point forces at one target, the inner loop of
//! every N×M evaluation on the CPU. Sources are kept as structure-of-arrays so that four
//! interactions go through the floating-point units at once: with AVX and FMA (detected at
//! run time on x86-64) by explicit 256-bit intrinsics, elsewhere by a portable loop over
//! four-wide lanes. Both sum in the same order (lane j takes sources j, j+4, j+8, ...; the
//! lanes are added at the end, then the tail of fewer than four sources), so a machine's
//! result does not depend on the thread count; the two paths differ only by the rounding
//! of fused multiply–adds (a few ulp).

use std::ops::Range;

use glam::DVec3;

/// Point forces as structure-of-arrays (positions and forces, one array per component).
#[derive(Clone, Debug, Default)]
pub(crate) struct PointSoa {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub fx: Vec<f64>,
    pub fy: Vec<f64>,
    pub fz: Vec<f64>,
}

impl PointSoa {
    pub fn new(points: &[DVec3], forces: &[DVec3]) -> Self {
        assert_eq!(points.len(), forces.len(), "one force per point");
        let col = |v: &[DVec3], c: usize| v.iter().map(|p| p[c]).collect::<Vec<f64>>();
        PointSoa {
            x: col(points, 0),
            y: col(points, 1),
            z: col(points, 2),
            fx: col(forces, 0),
            fy: col(forces, 1),
            fz: col(forces, 2),
        }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Σ_{j ∈ range} 8πμ S_ε(x − y_j) f_j (the factor 1/(8πμ) left out), `eps2` = ε².
    #[inline]
    pub fn velocity(&self, x: DVec3, range: Range<usize>, eps2: f64) -> DVec3 {
        assert!(range.end <= self.len() && self.fx.len() == self.len());
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx_fma() {
                // SAFETY: the CPU has AVX and FMA (checked above); the range is in bounds of
                // all six arrays (asserted above).
                return unsafe { avx::velocity(self, x, range, eps2) };
            }
        }
        portable(self, x, range, eps2)
    }
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn has_avx_fma() -> bool {
    std::is_x86_feature_detected!("avx") && std::is_x86_feature_detected!("fma")
}

/// Whether the vectorized path is in use on this machine (for `swimnet info`).
pub fn simd_path() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx_fma() {
            return "avx+fma";
        }
    }
    "portable"
}

/// One interaction, 8πμ S_ε(d) f.
#[inline(always)]
fn one(d: DVec3, f: DVec3, eps2: f64) -> DVec3 {
    let r2 = d.x * d.x + d.y * d.y + d.z * d.z;
    let s = r2 + eps2;
    let h2 = 1.0 / (s * s.sqrt());
    let h1 = (s + eps2) * h2;
    let g = (f.x * d.x + f.y * d.y + f.z * d.z) * h2;
    DVec3::new(f.x * h1 + d.x * g, f.y * h1 + d.y * g, f.z * h1 + d.z * g)
}

fn tail(s: &PointSoa, x: DVec3, range: Range<usize>, eps2: f64) -> DVec3 {
    let mut acc = DVec3::ZERO;
    for j in range {
        let d = DVec3::new(x.x - s.x[j], x.y - s.y[j], x.z - s.z[j]);
        acc += one(d, DVec3::new(s.fx[j], s.fy[j], s.fz[j]), eps2);
    }
    acc
}

fn portable(s: &PointSoa, x: DVec3, range: Range<usize>, eps2: f64) -> DVec3 {
    let (a, b) = (range.start, range.end);
    let n4 = (b - a) / 4 * 4;
    let mut lanes = [DVec3::ZERO; 4];
    for j in (a..a + n4).step_by(4) {
        for (l, lane) in lanes.iter_mut().enumerate() {
            let k = j + l;
            let d = DVec3::new(x.x - s.x[k], x.y - s.y[k], x.z - s.z[k]);
            *lane += one(d, DVec3::new(s.fx[k], s.fy[k], s.fz[k]), eps2);
        }
    }
    let sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    sum + tail(s, x, a + n4..b, eps2)
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;
    use std::ops::Range;

    use glam::DVec3;

    use super::PointSoa;

    #[inline]
    #[target_feature(enable = "avx,fma")]
    fn hsum(v: __m256d) -> [f64; 4] {
        let mut out = [0.0; 4];
        // SAFETY: `out` holds four f64.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
        out
    }

    /// # Safety
    /// The CPU must have AVX and FMA; `range` must be within all six arrays of `s`.
    #[target_feature(enable = "avx,fma")]
    pub unsafe fn velocity(s: &PointSoa, x: DVec3, range: Range<usize>, eps2: f64) -> DVec3 {
        let (a, b) = (range.start, range.end);
        let n4 = (b - a) / 4 * 4;
        let tx = _mm256_set1_pd(x.x);
        let ty = _mm256_set1_pd(x.y);
        let tz = _mm256_set1_pd(x.z);
        let e2 = _mm256_set1_pd(eps2);
        let one = _mm256_set1_pd(1.0);
        let (mut ux, mut uy, mut uz) = (
            _mm256_setzero_pd(),
            _mm256_setzero_pd(),
            _mm256_setzero_pd(),
        );
        let mut j = a;
        while j < a + n4 {
            // SAFETY: j + 3 < b ≤ len of every array (caller's contract).
            let (sx, sy, sz, fx, fy, fz) = unsafe {
                (
                    _mm256_loadu_pd(s.x.as_ptr().add(j)),
                    _mm256_loadu_pd(s.y.as_ptr().add(j)),
                    _mm256_loadu_pd(s.z.as_ptr().add(j)),
                    _mm256_loadu_pd(s.fx.as_ptr().add(j)),
                    _mm256_loadu_pd(s.fy.as_ptr().add(j)),
                    _mm256_loadu_pd(s.fz.as_ptr().add(j)),
                )
            };
            let dx = _mm256_sub_pd(tx, sx);
            let dy = _mm256_sub_pd(ty, sy);
            let dz = _mm256_sub_pd(tz, sz);
            let r2 = _mm256_fmadd_pd(dz, dz, _mm256_fmadd_pd(dy, dy, _mm256_mul_pd(dx, dx)));
            let sv = _mm256_add_pd(r2, e2);
            let h2 = _mm256_div_pd(one, _mm256_mul_pd(sv, _mm256_sqrt_pd(sv)));
            let h1 = _mm256_mul_pd(_mm256_add_pd(sv, e2), h2);
            let fd = _mm256_fmadd_pd(fz, dz, _mm256_fmadd_pd(fy, dy, _mm256_mul_pd(fx, dx)));
            let g = _mm256_mul_pd(fd, h2);
            ux = _mm256_add_pd(ux, _mm256_fmadd_pd(fx, h1, _mm256_mul_pd(dx, g)));
            uy = _mm256_add_pd(uy, _mm256_fmadd_pd(fy, h1, _mm256_mul_pd(dy, g)));
            uz = _mm256_add_pd(uz, _mm256_fmadd_pd(fz, h1, _mm256_mul_pd(dz, g)));
            j += 4;
        }
        let (lx, ly, lz) = (hsum(ux), hsum(uy), hsum(uz));
        let lane = |l: usize| DVec3::new(lx[l], ly[l], lz[l]);
        let sum = (lane(0) + lane(1)) + (lane(2) + lane(3));
        sum + super::tail(s, x, a + n4..b, eps2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::apply;

    fn cloud(n: usize, seed: u64) -> (Vec<DVec3>, Vec<DVec3>) {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let p = (0..n).map(|_| DVec3::new(next(), next(), next())).collect();
        let f = (0..n).map(|_| DVec3::new(next(), next(), next())).collect();
        (p, f)
    }

    /// Both paths against the plain sum of `apply`, for every length 0..=13 and offsets
    /// (all tails), including a target on a source.
    #[test]
    fn simd_and_portable_equal_the_plain_sum() {
        let (p, f) = cloud(40, 7);
        let s = PointSoa::new(&p, &f);
        let eps2 = 0.05f64.powi(2);
        for x in [DVec3::new(0.3, -0.2, 0.9), p[5]] {
            for a in 0..5 {
                for len in 0..=13 {
                    let r = a..a + len;
                    let plain: DVec3 = r.clone().map(|j| apply(x - p[j], f[j], eps2)).sum();
                    let scale = r
                        .clone()
                        .map(|j| apply(x - p[j], f[j], eps2).length())
                        .sum::<f64>()
                        .max(1e-300);
                    let v = s.velocity(x, r.clone(), eps2);
                    let w = portable(&s, x, r.clone(), eps2);
                    assert!((v - plain).length() <= 1e-14 * scale, "{a} {len}");
                    assert!((w - plain).length() <= 1e-14 * scale, "{a} {len}");
                }
            }
        }
    }
}

//! Sums of regularized Stokeslets over many point forces at one target, the inner loop of
//! every N×M evaluation on the CPU. Sources are kept as structure-of-arrays so that four
//! interactions go through the floating-point units at once: with AVX and FMA (detected at
//! run time on x86-64) by explicit 256-bit intrinsics, elsewhere by a portable loop over
//! four-wide lanes. Both sum in the same order (lane j takes sources j, j+4, j+8, ...; the
//! lanes are added at the end, then the tail of fewer than four sources), so a machine's
//! result does not depend on the thread count; the two paths differ only by the rounding
//! of fused multiply–adds (a few ulp).
//!
//! Sums that are only asked to a relative accuracy (those of the fast multipole method,
//! `run.fmm_tolerance` ≥ 10⁻⁵) have a second inner loop, [`PointSoa::velocity_single`]: the
//! differences x − y_j in f64 (so that nothing is lost to where the points sit), the kernel
//! in f32 (sixteen interactions at once with AVX-512; the reciprocal square root as a
//! 14-bit estimate and one Newton step instead of a division and a square root), the sums
//! in f32 within blocks of [`SINGLE_BLOCK`] sources and in f64 across them. Its error is
//! ≈ 10⁻⁶ of the sum (measured in the tests below and in tests/fmm.rs), far below the
//! tolerances it serves; it is about three times as fast as the f64 loop.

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
    /// The forces divided by `f32_scale` and rounded to f32, for
    /// [`PointSoa::velocity_single`]; None unless made by [`PointSoa::new_single`] for points
    /// f32 can hold ([`single_scale`]).
    pub f32: Option<[Vec<f32>; 3]>,
    pub f32_scale: f64,
}

/// The largest coordinate (μm) the f32 loops take: differences up to twice it square to
/// well within f32's range (≈ 3.4·10³⁸).
const SINGLE_MAX_COORDINATE: f64 = 1e12;

/// Whether every point is finite and within [`SINGLE_MAX_COORDINATE`] (the f32 loops' range).
pub(crate) fn in_single_range(points: &[DVec3]) -> bool {
    points
        .iter()
        .all(|p| p.is_finite() && p.abs().max_element() <= SINGLE_MAX_COORDINATE)
}

/// The power of two by which forces are divided before they are rounded to f32, so that the
/// largest is in [½, 1) and no term or block sum of the f32 loop can overflow, whatever the
/// forces' size (a trial step of a blown-up state has forces of 10²⁸ fN: in f32 they
/// overflowed to ∞ and NaN where the f64 sums stay finite and the step is rejected). None
/// where a position or a force is not finite or a coordinate exceeds
/// [`SINGLE_MAX_COORDINATE`]: such sums take the f64 loop.
pub(crate) fn single_scale(points: &[DVec3], forces: &[DVec3]) -> Option<f64> {
    let far = !in_single_range(points);
    let fmax = forces
        .iter()
        .map(|f| f.abs().max_element())
        .fold(
            0.0f64,
            |a, b| if b.is_nan() { f64::INFINITY } else { a.max(b) },
        );
    if far || !fmax.is_finite() {
        return None;
    }
    if fmax == 0.0 {
        return Some(1.0);
    }
    Some(2f64.powi(fmax.log2().floor() as i32 + 1))
}

/// Sources per block of [`PointSoa::velocity_single`]: within a block the lanes add in f32,
/// across blocks in f64, so that the rounding of a long sum grows with the block, not the
/// sum.
pub const SINGLE_BLOCK: usize = 512;

impl PointSoa {
    /// For [`PointSoa::velocity`] (f64); `velocity_single` on it takes the f64 loop too.
    pub fn new(points: &[DVec3], forces: &[DVec3]) -> Self {
        assert_eq!(points.len(), forces.len(), "one force per point");
        let col = |v: &[DVec3], c: usize| v.iter().map(|p| p[c]).collect::<Vec<f64>>();
        PointSoa {
            f32: None,
            f32_scale: 1.0,
            x: col(points, 0),
            y: col(points, 1),
            z: col(points, 2),
            fx: col(forces, 0),
            fy: col(forces, 1),
            fz: col(forces, 2),
        }
    }

    /// [`PointSoa::new`] with the scaled f32 forces of [`PointSoa::velocity_single`] (where
    /// [`single_scale`] allows them).
    pub fn new_single(points: &[DVec3], forces: &[DVec3]) -> Self {
        let mut soa = PointSoa::new(points, forces);
        if let Some(k) = single_scale(points, forces) {
            let single = |c: usize| forces.iter().map(|f| (f[c] / k) as f32).collect();
            soa.f32 = Some([single(0), single(1), single(2)]);
            soa.f32_scale = k;
        }
        soa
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

    /// [`PointSoa::velocity`] with the kernel in f32 (relative error ≈ 10⁻⁶; see the
    /// module's doc): for sums asked only to a tolerance.
    #[inline]
    pub fn velocity_single(&self, x: DVec3, range: Range<usize>, eps2: f64) -> DVec3 {
        let Some(f) = &self.f32 else {
            return self.velocity(x, range, eps2);
        };
        if !in_single_range(&[x]) {
            return self.velocity(x, range, eps2);
        }
        assert!(range.end <= self.len() && f.iter().all(|f| f.len() == self.len()));
        self.f32_scale * self.single_unscaled(x, range, eps2)
    }

    fn single_unscaled(&self, x: DVec3, range: Range<usize>, eps2: f64) -> DVec3 {
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx512() {
                // SAFETY: the CPU has AVX-512 F and DQ (checked above); the range is in
                // bounds of the positions and the f32 forces (asserted above).
                return unsafe {
                    let p = avx512::Mixed::new(x, [&self.x, &self.y, &self.z]);
                    avx512::single(&p, self.single_forces(), range, eps2)
                };
            }
            if has_avx2_fma() {
                // SAFETY: the CPU has AVX2 and FMA (checked above); bounds as above.
                return unsafe {
                    let p = avx2::Mixed::new(x, [&self.x, &self.y, &self.z]);
                    avx2::single(&p, self.single_forces(), range, eps2)
                };
            }
        }
        let d = |k: usize| {
            [
                (x.x - self.x[k]) as f32,
                (x.y - self.y[k]) as f32,
                (x.z - self.z[k]) as f32,
            ]
        };
        portable_single(d, self.single_forces(), range, eps2)
    }

    fn single_forces(&self) -> [&[f32]; 3] {
        let f = self
            .f32
            .as_ref()
            .expect("f32 forces (checked by the caller)");
        [&f[0], &f[1], &f[2]]
    }
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn has_avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn has_avx512() -> bool {
    std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512dq")
}

/// The single-precision loop without SIMD: the same lanes (sixteen), blocks and order of
/// addition as the AVX-512 loop, the reciprocal square root exact in f32; `d(k)` is the
/// difference x − y_k in f32. The sixteen lanes of a step are one fixed-length loop, which
/// the compiler vectorizes for the target's baseline SIMD.
fn portable_single(
    d: impl Fn(usize) -> [f32; 3],
    f: [&[f32]; 3],
    range: Range<usize>,
    eps2: f64,
) -> DVec3 {
    #[inline(always)]
    fn step(d: [f32; 3], f: [f32; 3], e2: f32, acc: &mut [[f32; 16]; 3], l: usize) {
        let sv = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + e2;
        let y = 1.0 / sv.sqrt();
        let h2 = y * y * y;
        let h1 = (sv + e2) * h2;
        let g = (f[0] * d[0] + f[1] * d[1] + f[2] * d[2]) * h2;
        for c in 0..3 {
            acc[c][l] += f[c] * h1 + d[c] * g;
        }
    }
    let e2 = eps2 as f32;
    let force = |k: usize| [f[0][k], f[1][k], f[2][k]];
    let mut total = [[0.0f64; 16]; 3];
    let mut j = range.start;
    while j < range.end {
        let end = (j + SINGLE_BLOCK).min(range.end);
        let mut acc = [[0.0f32; 16]; 3];
        while j + 16 <= end {
            for l in 0..16 {
                step(d(j + l), force(j + l), e2, &mut acc, l);
            }
            j += 16;
        }
        for k in j..end {
            step(d(k), force(k), e2, &mut acc, k - j);
        }
        j = end;
        for c in 0..3 {
            for l in 0..16 {
                total[c][l] += acc[c][l] as f64;
            }
        }
    }
    let lanes = |c: usize| total[c].iter().sum::<f64>();
    DVec3::new(lanes(0), lanes(1), lanes(2))
}

/// Point forces in f32 with their positions relative to an `origin` (a box's centre), for
/// the near field of the fast multipole method: within a few boxes of the origin f32
/// positions lose nothing that matters (2⁻²⁴ of a box side against ε), and the loop needs
/// no f64 at all ([`LocalSoa::velocity`], the kernel of [`PointSoa::velocity_single`]).
#[derive(Clone, Debug, Default)]
pub(crate) struct LocalSoa {
    pub origin: DVec3,
    pub pos: [Vec<f32>; 3],
    /// The forces divided by `scale` (a [`single_scale`] of every force that will be
    /// added).
    pub f: [Vec<f32>; 3],
    pub scale: f64,
}

impl LocalSoa {
    /// Empty, about `origin`, for forces divided by `scale` (from [`single_scale`] of
    /// all the points and forces it will hold).
    pub fn about(origin: DVec3, scale: f64) -> Self {
        LocalSoa {
            origin,
            scale,
            ..Default::default()
        }
    }

    pub fn len(&self) -> usize {
        self.pos[0].len()
    }

    /// Appends point forces.
    pub fn extend(&mut self, points: &[DVec3], forces: &[DVec3]) {
        assert_eq!(points.len(), forces.len(), "one force per point");
        for (p, f) in points.iter().zip(forces) {
            let r = *p - self.origin;
            for c in 0..3 {
                self.pos[c].push(r[c] as f32);
                self.f[c].push((f[c] / self.scale) as f32);
            }
        }
    }

    /// Σ_j 8πμ S_ε(x − y_j) f_j over all points (the factor 1/(8πμ) left out), `eps2` = ε²,
    /// the kernel in f32 (relative error ≈ 10⁻⁶); `x` within a few boxes of the origin.
    pub fn velocity(&self, x: DVec3, eps2: f64) -> DVec3 {
        self.scale * self.unscaled(x, eps2)
    }

    fn unscaled(&self, x: DVec3, eps2: f64) -> DVec3 {
        let n = self.len();
        assert!(self.pos.iter().chain(&self.f).all(|v| v.len() == n));
        let r = x - self.origin;
        let t = [r.x as f32, r.y as f32, r.z as f32];
        let f = [&self.f[0][..], &self.f[1][..], &self.f[2][..]];
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx512() {
                // SAFETY: the CPU has AVX-512 F and DQ (checked above); all six arrays
                // hold n numbers (asserted above).
                return unsafe {
                    let p = avx512::Local::new(t, &self.pos);
                    avx512::single(&p, f, 0..n, eps2)
                };
            }
            if has_avx2_fma() {
                // SAFETY: the CPU has AVX2 and FMA (checked above); sizes as above.
                return unsafe {
                    let p = avx2::Local::new(t, &self.pos);
                    avx2::single(&p, f, 0..n, eps2)
                };
            }
        }
        let p = &self.pos;
        portable_single(
            |k| [t[0] - p[0][k], t[1] - p[1][k], t[2] - p[2][k]],
            f,
            0..n,
            eps2,
        )
    }
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn has_avx_fma() -> bool {
    std::is_x86_feature_detected!("avx") && std::is_x86_feature_detected!("fma")
}

/// Which vectorized paths are in use on this machine (for `swimnet info`): the f64 loop's,
/// then the f32 loop's (sums asked to a tolerance).
pub fn simd_path() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        match (has_avx_fma(), has_avx512()) {
            (true, true) => return "f64 avx+fma, f32 avx512",
            (true, false) => return "f64 avx+fma, f32 portable",
            (false, true) => return "f64 portable, f32 avx512",
            (false, false) => {}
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

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;
    use std::ops::Range;

    use glam::DVec3;

    use super::SINGLE_BLOCK;

    /// Where the sixteen differences x − y_j of a step come from.
    pub trait Differences {
        /// Component `c` of x − y_{j..j+16} in f32, zero in the lanes past `mask`.
        ///
        /// # Safety
        /// The CPU must have AVX-512 F and DQ; the lanes in `mask` must be within the
        /// positions.
        unsafe fn load(&self, c: usize, j: usize, mask: u16) -> __m512;
    }

    /// f64 positions: the differences made in f64, then rounded.
    pub struct Mixed<'a> {
        t: [__m512d; 3],
        p: [&'a [f64]; 3],
    }

    impl<'a> Mixed<'a> {
        /// # Safety
        /// The CPU must have AVX-512 F.
        #[target_feature(enable = "avx512f")]
        pub unsafe fn new(x: DVec3, p: [&'a [f64]; 3]) -> Self {
            Mixed {
                t: [
                    _mm512_set1_pd(x.x),
                    _mm512_set1_pd(x.y),
                    _mm512_set1_pd(x.z),
                ],
                p,
            }
        }
    }

    impl Differences for Mixed<'_> {
        #[inline]
        #[target_feature(enable = "avx512f,avx512dq")]
        unsafe fn load(&self, c: usize, j: usize, mask: u16) -> __m512 {
            let base = self.p[c].as_ptr().wrapping_add(j);
            // SAFETY: masked-out lanes are not read (AVX-512 masked loads do not touch
            // them); the others are within the positions (caller's contract).
            let (a, b) = unsafe {
                (
                    _mm512_maskz_loadu_pd(mask as u8, base),
                    _mm512_maskz_loadu_pd((mask >> 8) as u8, base.wrapping_add(8)),
                )
            };
            let lo = _mm512_cvtpd_ps(_mm512_sub_pd(self.t[c], a));
            let hi = _mm512_cvtpd_ps(_mm512_sub_pd(self.t[c], b));
            _mm512_insertf32x8::<1>(_mm512_castps256_ps512(lo), hi)
        }
    }

    /// f32 positions about an origin (the target given about the same origin).
    pub struct Local<'a> {
        t: [__m512; 3],
        p: &'a [Vec<f32>; 3],
    }

    impl<'a> Local<'a> {
        /// # Safety
        /// The CPU must have AVX-512 F.
        #[target_feature(enable = "avx512f")]
        pub unsafe fn new(x: [f32; 3], p: &'a [Vec<f32>; 3]) -> Self {
            Local {
                t: [
                    _mm512_set1_ps(x[0]),
                    _mm512_set1_ps(x[1]),
                    _mm512_set1_ps(x[2]),
                ],
                p,
            }
        }
    }

    impl Differences for Local<'_> {
        #[inline]
        #[target_feature(enable = "avx512f,avx512dq")]
        unsafe fn load(&self, c: usize, j: usize, mask: u16) -> __m512 {
            // SAFETY: as for `Mixed`.
            let y = unsafe { _mm512_maskz_loadu_ps(mask, self.p[c].as_ptr().wrapping_add(j)) };
            _mm512_sub_ps(self.t[c], y)
        }
    }

    /// # Safety
    /// The CPU must have AVX-512 F and DQ.
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn widen(v: __m512) -> (__m512d, __m512d) {
        (
            _mm512_cvtps_pd(_mm512_castps512_ps256(v)),
            _mm512_cvtps_pd(_mm512_extractf32x8_ps::<1>(v)),
        )
    }

    /// Σ_{j ∈ range} 8πμ S_ε(d_j) f_j with the kernel in f32 (see the module's doc).
    ///
    /// # Safety
    /// The CPU must have AVX-512 F and DQ; `range` must be within the positions of `p` and
    /// the forces `f`.
    #[target_feature(enable = "avx512f,avx512dq")]
    pub unsafe fn single<P: Differences>(
        p: &P,
        f: [&[f32]; 3],
        range: Range<usize>,
        eps2: f64,
    ) -> DVec3 {
        let e2 = _mm512_set1_ps(eps2 as f32);
        let half = _mm512_set1_ps(0.5);
        let three_halves = _mm512_set1_ps(1.5);
        let mut total = [_mm512_setzero_pd(); 6];
        let mut j = range.start;
        while j < range.end {
            let end = (j + SINGLE_BLOCK).min(range.end);
            let mut u = [_mm512_setzero_ps(); 3];
            while j < end {
                let left = end - j;
                let mask: u16 = if left >= 16 {
                    u16::MAX
                } else {
                    (1u16 << left) - 1
                };
                // SAFETY: lanes in `mask` are below `end` ≤ the arrays' length (caller's
                // contract); masked-out lanes are not read.
                let (dx, dy, dz, fx, fy, fz) = unsafe {
                    (
                        p.load(0, j, mask),
                        p.load(1, j, mask),
                        p.load(2, j, mask),
                        _mm512_maskz_loadu_ps(mask, f[0].as_ptr().wrapping_add(j)),
                        _mm512_maskz_loadu_ps(mask, f[1].as_ptr().wrapping_add(j)),
                        _mm512_maskz_loadu_ps(mask, f[2].as_ptr().wrapping_add(j)),
                    )
                };
                // masked-out lanes have zero force and add nothing
                let r2 = _mm512_fmadd_ps(dz, dz, _mm512_fmadd_ps(dy, dy, _mm512_mul_ps(dx, dx)));
                let sv = _mm512_add_ps(r2, e2);
                // 1/√s: the 14-bit estimate and one Newton step (relative error ≈ 10⁻⁸)
                let y0 = _mm512_rsqrt14_ps(sv);
                let hs = _mm512_mul_ps(half, sv);
                let y = _mm512_mul_ps(
                    y0,
                    _mm512_fnmadd_ps(hs, _mm512_mul_ps(y0, y0), three_halves),
                );
                let h2 = _mm512_mul_ps(_mm512_mul_ps(y, y), y);
                let h1 = _mm512_mul_ps(_mm512_add_ps(sv, e2), h2);
                let fd = _mm512_fmadd_ps(fz, dz, _mm512_fmadd_ps(fy, dy, _mm512_mul_ps(fx, dx)));
                let g = _mm512_mul_ps(fd, h2);
                u[0] = _mm512_add_ps(u[0], _mm512_fmadd_ps(fx, h1, _mm512_mul_ps(dx, g)));
                u[1] = _mm512_add_ps(u[1], _mm512_fmadd_ps(fy, h1, _mm512_mul_ps(dy, g)));
                u[2] = _mm512_add_ps(u[2], _mm512_fmadd_ps(fz, h1, _mm512_mul_ps(dz, g)));
                j += 16;
            }
            j = end;
            for c in 0..3 {
                // SAFETY: the CPU has AVX-512 F and DQ (this function's contract).
                let (lo, hi) = unsafe { widen(u[c]) };
                total[2 * c] = _mm512_add_pd(total[2 * c], lo);
                total[2 * c + 1] = _mm512_add_pd(total[2 * c + 1], hi);
            }
        }
        let sum = |c: usize| _mm512_reduce_add_pd(_mm512_add_pd(total[2 * c], total[2 * c + 1]));
        DVec3::new(sum(0), sum(1), sum(2))
    }
}

/// The f32 loop with AVX2 and FMA (CPUs without AVX-512): eight lanes, masked loads for the
/// last step, 1/√s from the 12-bit `rsqrt` estimate and one Newton step (relative error
/// ≈ 10⁻⁷); blocks and the f64 sums across them as in [`avx512`].
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;
    use std::ops::Range;

    use glam::DVec3;

    use super::SINGLE_BLOCK;

    /// Where the eight differences x − y_j of a step come from.
    pub trait Differences {
        /// Component `c` of x − y_{j..j+8} in f32, zero in lanes `left..8`.
        ///
        /// # Safety
        /// The CPU must have AVX2; lanes below `left` must be within the positions.
        unsafe fn load(&self, c: usize, j: usize, left: usize) -> __m256;
    }

    /// The mask of the first `left` of eight 32-bit lanes.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn mask32(left: usize) -> __m256i {
        let n = left.min(8) as i32;
        _mm256_cmpgt_epi32(
            _mm256_set1_epi32(n),
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        )
    }

    /// The mask of the first `left` of four 64-bit lanes.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn mask64(left: usize) -> __m256i {
        let n = left.min(4) as i64;
        _mm256_cmpgt_epi64(_mm256_set1_epi64x(n), _mm256_setr_epi64x(0, 1, 2, 3))
    }

    /// f64 positions: the differences made in f64, then rounded.
    pub struct Mixed<'a> {
        t: [__m256d; 3],
        p: [&'a [f64]; 3],
    }

    impl<'a> Mixed<'a> {
        /// # Safety
        /// The CPU must have AVX.
        #[target_feature(enable = "avx")]
        pub unsafe fn new(x: DVec3, p: [&'a [f64]; 3]) -> Self {
            Mixed {
                t: [
                    _mm256_set1_pd(x.x),
                    _mm256_set1_pd(x.y),
                    _mm256_set1_pd(x.z),
                ],
                p,
            }
        }
    }

    impl Differences for Mixed<'_> {
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn load(&self, c: usize, j: usize, left: usize) -> __m256 {
            let base = self.p[c].as_ptr().wrapping_add(j);
            // SAFETY: masked loads read only the lanes in their mask (the first `left`,
            // within the positions by the caller's contract).
            let (a, b) = unsafe {
                (
                    _mm256_maskload_pd(base, mask64(left)),
                    _mm256_maskload_pd(base.wrapping_add(4), mask64(left.saturating_sub(4))),
                )
            };
            let lo = _mm256_cvtpd_ps(_mm256_sub_pd(self.t[c], a));
            let hi = _mm256_cvtpd_ps(_mm256_sub_pd(self.t[c], b));
            _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(lo), hi)
        }
    }

    /// f32 positions about an origin (the target given about the same origin).
    pub struct Local<'a> {
        t: [__m256; 3],
        p: &'a [Vec<f32>; 3],
    }

    impl<'a> Local<'a> {
        /// # Safety
        /// The CPU must have AVX.
        #[target_feature(enable = "avx")]
        pub unsafe fn new(x: [f32; 3], p: &'a [Vec<f32>; 3]) -> Self {
            Local {
                t: [
                    _mm256_set1_ps(x[0]),
                    _mm256_set1_ps(x[1]),
                    _mm256_set1_ps(x[2]),
                ],
                p,
            }
        }
    }

    impl Differences for Local<'_> {
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn load(&self, c: usize, j: usize, left: usize) -> __m256 {
            // SAFETY: as for `Mixed`.
            let y = unsafe { _mm256_maskload_ps(self.p[c].as_ptr().wrapping_add(j), mask32(left)) };
            _mm256_sub_ps(self.t[c], y)
        }
    }

    /// Σ_{j ∈ range} 8πμ S_ε(d_j) f_j with the kernel in f32.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA; `range` must be within the positions of `p` and the
    /// forces `f`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn single<P: Differences>(
        p: &P,
        f: [&[f32]; 3],
        range: Range<usize>,
        eps2: f64,
    ) -> DVec3 {
        let e2 = _mm256_set1_ps(eps2 as f32);
        let half = _mm256_set1_ps(0.5);
        let three_halves = _mm256_set1_ps(1.5);
        let mut total = [_mm256_setzero_pd(); 6];
        let mut j = range.start;
        while j < range.end {
            let end = (j + SINGLE_BLOCK).min(range.end);
            let mut u = [_mm256_setzero_ps(); 3];
            while j < end {
                let left = end - j;
                let m = mask32(left);
                // SAFETY: lanes below `left` are below `end` ≤ the arrays' length (caller's
                // contract); masked loads read no other lane.
                let (dx, dy, dz, fx, fy, fz) = unsafe {
                    (
                        p.load(0, j, left),
                        p.load(1, j, left),
                        p.load(2, j, left),
                        _mm256_maskload_ps(f[0].as_ptr().wrapping_add(j), m),
                        _mm256_maskload_ps(f[1].as_ptr().wrapping_add(j), m),
                        _mm256_maskload_ps(f[2].as_ptr().wrapping_add(j), m),
                    )
                };
                // masked-out lanes have zero force and add nothing
                let r2 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
                let sv = _mm256_add_ps(r2, e2);
                let y0 = _mm256_rsqrt_ps(sv);
                let hs = _mm256_mul_ps(half, sv);
                let y = _mm256_mul_ps(
                    y0,
                    _mm256_fnmadd_ps(hs, _mm256_mul_ps(y0, y0), three_halves),
                );
                let h2 = _mm256_mul_ps(_mm256_mul_ps(y, y), y);
                let h1 = _mm256_mul_ps(_mm256_add_ps(sv, e2), h2);
                let fd = _mm256_fmadd_ps(fz, dz, _mm256_fmadd_ps(fy, dy, _mm256_mul_ps(fx, dx)));
                let g = _mm256_mul_ps(fd, h2);
                u[0] = _mm256_add_ps(u[0], _mm256_fmadd_ps(fx, h1, _mm256_mul_ps(dx, g)));
                u[1] = _mm256_add_ps(u[1], _mm256_fmadd_ps(fy, h1, _mm256_mul_ps(dy, g)));
                u[2] = _mm256_add_ps(u[2], _mm256_fmadd_ps(fz, h1, _mm256_mul_ps(dz, g)));
                j += 8;
            }
            j = end;
            for c in 0..3 {
                let lo = _mm256_cvtps_pd(_mm256_castps256_ps128(u[c]));
                let hi = _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(u[c]));
                total[2 * c] = _mm256_add_pd(total[2 * c], lo);
                total[2 * c + 1] = _mm256_add_pd(total[2 * c + 1], hi);
            }
        }
        let mut out = [0.0; 3];
        for (c, o) in out.iter_mut().enumerate() {
            let mut l = [0.0; 4];
            // SAFETY: `l` holds four f64.
            unsafe {
                _mm256_storeu_pd(
                    l.as_mut_ptr(),
                    _mm256_add_pd(total[2 * c], total[2 * c + 1]),
                )
            };
            *o = (l[0] + l[1]) + (l[2] + l[3]);
        }
        DVec3::from(out)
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
    /// Σ_{j ∈ r} apply(x − p_j, f_j) and the sum of the terms' sizes.
    fn plain_sum(p: &[DVec3], f: &[DVec3], x: DVec3, r: Range<usize>, eps2: f64) -> (DVec3, f64) {
        let terms = || r.clone().map(|j| apply(x - p[j], f[j], eps2));
        let scale = terms().map(|t| t.length()).sum::<f64>().max(1e-300);
        (terms().sum(), scale)
    }

    #[test]
    fn simd_and_portable_equal_the_plain_sum() {
        let (p, f) = cloud(40, 7);
        let s = PointSoa::new(&p, &f);
        let eps2 = 0.05f64.powi(2);
        for x in [DVec3::new(0.3, -0.2, 0.9), p[5]] {
            for a in 0..5 {
                for len in 0..=13 {
                    let r = a..a + len;
                    let (plain, scale) = plain_sum(&p, &f, x, r.clone(), eps2);
                    let v = s.velocity(x, r.clone(), eps2);
                    let w = portable(&s, x, r.clone(), eps2);
                    assert!((v - plain).length() <= 1e-14 * scale, "{a} {len}");
                    assert!((w - plain).length() <= 1e-14 * scale, "{a} {len}");
                }
            }
        }
    }

    /// The single-precision loop (every path this CPU has: AVX-512, AVX2, portable; both
    /// kinds of positions) against the f64 sum of `apply`: within 2·10⁻⁶ of the sum of the terms' sizes, for lengths around every
    /// lane and block boundary, a target on a source included.
    #[test]
    fn the_single_precision_loop_is_within_its_stated_error() {
        let n = 2 * SINGLE_BLOCK + 40;
        let (p, f1) = cloud(n, 11);
        let eps2 = 0.08f64.powi(2);
        let mut worst = 0.0f64;
        // forces of any size: a blown-up trial state's 10²⁸ fN must not overflow f32
        for size in [1.0, 1e30, 1e-30] {
            let f: Vec<DVec3> = f1.iter().map(|v| *v * size).collect();
            let s = PointSoa::new_single(&p, &f);
            for x in [DVec3::new(0.3, -0.2, 0.9), p[5], DVec3::new(20.0, 0.0, 0.0)] {
                for a in [0, 1, 7] {
                    for len in [
                        0,
                        1,
                        15,
                        16,
                        17,
                        31,
                        33,
                        SINGLE_BLOCK,
                        SINGLE_BLOCK + 3,
                        n - 7,
                    ] {
                        let r = a..a + len;
                        let (plain, scale) = plain_sum(&p, &f, x, r.clone(), eps2);
                        let d = |k: usize| {
                            let v = x - p[k];
                            [v.x as f32, v.y as f32, v.z as f32]
                        };
                        let k = single_scale(&p[r.clone()], &f[r.clone()]).expect("in range");
                        let mut local = LocalSoa::about(p[3] + DVec3::new(0.1, 0.0, -0.1), k);
                        local.extend(&p[r.clone()], &f[r.clone()]);
                        let t = (x - local.origin).as_vec3().to_array();
                        let q = &local.pos;
                        let dl = |k: usize| [t[0] - q[0][k], t[1] - q[1][k], t[2] - q[2][k]];
                        let lf = [&local.f[0][..], &local.f[1][..], &local.f[2][..]];
                        let ks = s.f32_scale;
                        let mut paths = vec![
                            s.velocity_single(x, r.clone(), eps2),
                            ks * portable_single(d, s.single_forces(), r.clone(), eps2),
                            local.velocity(x, eps2),
                            k * portable_single(dl, lf, 0..local.len(), eps2),
                        ];
                        #[cfg(target_arch = "x86_64")]
                        if has_avx2_fma() {
                            // SAFETY: the CPU has AVX2 and FMA; the ranges are in bounds.
                            unsafe {
                                let m = avx2::Mixed::new(x, [&s.x, &s.y, &s.z]);
                                let v = avx2::single(&m, s.single_forces(), r.clone(), eps2);
                                paths.push(ks * v);
                                let l = avx2::Local::new(t, &local.pos);
                                paths.push(k * avx2::single(&l, lf, 0..local.len(), eps2));
                            }
                        }
                        for v in paths {
                            let e = (v - plain).length() / scale;
                            worst = worst.max(e);
                            assert!(e <= 2e-6, "{size:e} {a} {len}: {e:.2e}");
                        }
                    }
                }
            }
        }
        eprintln!("single precision: worst error {worst:.2e} of the terms' sizes");
        // the f32 path is really in use: its error is far above f64 rounding
        assert!(worst > 1e-12, "the single loop rounds like f32");
    }

    /// Points f32 cannot hold (beyond [`SINGLE_MAX_COORDINATE`], or not finite) take the
    /// f64 loop: the same bits as `velocity`.
    #[test]
    fn points_out_of_f32_range_take_the_f64_loop() {
        let (mut p, f) = cloud(40, 3);
        p[7].x = 2e12;
        let s = PointSoa::new_single(&p, &f);
        let eps2 = 0.08f64.powi(2);
        let x = DVec3::new(0.1, 0.2, 0.3);
        assert!(s.f32.is_none());
        assert_eq!(
            s.velocity_single(x, 0..40, eps2),
            s.velocity(x, 0..40, eps2)
        );
        let (p, f) = cloud(40, 3);
        let s = PointSoa::new_single(&p, &f);
        let far = DVec3::new(3e12, 0.0, 0.0);
        assert_eq!(
            s.velocity_single(far, 0..40, eps2),
            s.velocity(far, 0..40, eps2)
        );
        assert_eq!(single_scale(&p, &[DVec3::splat(f64::NAN)]), None);
        assert_eq!(single_scale(&p, &[DVec3::new(0.75, -3.0, 0.0)]), Some(4.0));
        assert_eq!(single_scale(&p, &[]), Some(1.0));
    }
}

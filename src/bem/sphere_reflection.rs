//! The exact response of a rigid no-slip sphere to a regularized Stokeslet near it: the flow
//! of the single layer on the sphere that cancels the Stokeslet's flow on its surface, by
//! Lamb's general solution in vector spherical harmonics (Lamb, *Hydrodynamics* §335;
//! Happel & Brenner, *Low Reynolds number hydrodynamics* §3.2; Kim & Karrila, *Microhydro-
//! dynamics* ch. 4). The derivation is in docs/model.md, "The sphere's exact response".
//!
//! A force f with blob ε at y (|y| = d, the sphere's centre at the origin, radius a) makes
//! u_b(x) = S_ε(x − y) f (SPEC §2). The body's traction (the BEM's in the limit of a fine
//! mesh and ε_S → 0; at the model's ε_S = 4·10⁻⁵ μm the resolved BEM lets a node pressed to
//! 0.005 μm move 5 % more along the normal, docs/model.md) is the density g on the sphere
//! whose single layer is −u_b on the surface. Its flow, u_r
//! ("the reflection"), is the Stokes flow outside the sphere that equals −u_b on r = a and
//! decays (the exterior Dirichlet problem, unique), and inside it the interior one with the
//! same data (a single layer is continuous across its surface). So u_b + u_r vanishes on
//! the sphere, whatever the blob's overlap with it.
//!
//! In the frame whose third axis is ŷ, the data of a normal force (along ŷ) is axisymmetric
//! (degree n, order 0) and that of a tangential one is of order 1 (cos φ, sin φ), so each is a
//! series in the degree alone:
//!
//! ```text
//! data  = Σ_n  A_n Y_n r̂ + B_n Ψ_n + C_n Φ_n          Ψ_n = r ∇Y_n,  Φ_n = r̂ × Ψ_n
//! outside (ρ = a/r):
//!   u = Σ_n [α_n(−(n+1) ρ^{n+2}) + β_n (n+1)/(2(2n−1)) ρ^n] Y_n r̂
//!         + [α_n ρ^{n+2} + β_n (2−n)/(2n(2n−1)) ρ^n] Ψ_n + C_n ρ^{n+1} Φ_n
//!   β_n = n(2n−1)(A_n + (n+1)B_n)/(n+1),  α_n = B_n − (2−n)(A_n + (n+1)B_n)/(2(n+1))
//! inside (s = r/a):
//!   u = Σ_n [α'_n n s^{n−1} + β'_n n/(2(2n+3)) s^{n+1}] Y_n r̂
//!         + [α'_n s^{n−1} + β'_n (n+3)/(2(n+1)(2n+3)) s^{n+1}] Ψ_n + C_n s^n Φ_n
//!   β'_n = −(n+1)(2n+3)(A_n − n B_n)/n,  α'_n = B_n − (n+3) β'_n /(2(n+1)(2n+3))
//! ```
//!
//! (α: the potential flows ∇(r^{−n−1}Y_n), ∇(r^n Y_n); β: Lamb's pressure terms; C: the
//! toroidal ones). The coefficients come from Gauss–Legendre projections of the data in
//! cos θ. The data is analytic in cos θ up to x* = (a² + d² + ε²)/(2ad) > 1, so the
//! coefficients fall like ϱ^{−n} with ϱ = x* + √(x*² − 1) ≈ 1 + ε/a near contact; the degree
//! is chosen from ϱ and the tolerance. The sphere's force and torque on the fluid are the
//! degree-1 terms: F = 4πμaβ₁ along the force's component, T = −8πμa²C₁ ŷ₂ (frame below);
//! equivalently (reciprocal theorem with the translating and rotating sphere) F = (3μ/2a)∮ data
//! and T = 3μ ∮ n̂ × data, which the tests check by direct quadrature.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use glam::DVec3;

use crate::error::{Error, Result};
use crate::kernel::cortez2005::{apply, prefactor};
use crate::quadrature::gauss_legendre;

/// The largest degree a reflection may need before it is refused (a blob far smaller than
/// the sphere pressed on it).
pub(crate) const MAX_DEGREE: usize = 4000;

/// A sphere (centre at the origin of the positions given to it) and the blob of the forces
/// it reflects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereReflection {
    /// a, μm.
    pub radius: f64,
    /// ε of the reflected Stokeslets, μm.
    pub epsilon: f64,
    /// μ, mPa·s.
    pub viscosity: f64,
    /// Relative size of the first neglected term of the series.
    pub tolerance: f64,
}

/// The coefficients of one degree, from the data's A, B, C: exterior (α, β), interior
/// (α', β') and the toroidal C (the same on both sides).
#[derive(Clone, Copy, Debug, Default)]
struct Degree {
    c: f64,
    alpha: f64,
    beta: f64,
    alpha_in: f64,
    beta_in: f64,
}

impl Degree {
    fn new(n: usize, a: f64, b: f64, c: f64) -> Self {
        let nf = n as f64;
        let s = a + (nf + 1.0) * b;
        let beta = nf * (2.0 * nf - 1.0) * s / (nf + 1.0);
        let alpha = b - (2.0 - nf) * s / (2.0 * (nf + 1.0));
        let beta_in = -(nf + 1.0) * (2.0 * nf + 3.0) * (a - nf * b) / nf;
        let alpha_in = b - (nf + 3.0) * beta_in / (2.0 * (nf + 1.0) * (2.0 * nf + 3.0));
        Degree {
            c,
            alpha,
            beta,
            alpha_in,
            beta_in,
        }
    }
}

/// The reflection of one force: the frame, the force's normal and tangential parts, and the
/// series of each for a unit force.
#[derive(Clone, Debug)]
pub struct Reflected {
    radius: f64,
    viscosity: f64,
    /// ŷ₃ = ŷ (the source's direction); ŷ₁ along the force's tangential part; ŷ₂ = ŷ₃ × ŷ₁.
    frame: [DVec3; 3],
    normal: f64,
    tangential: f64,
    /// Degrees 1..=N (index n − 1) of the unit normal force (C = 0).
    normal_series: Vec<Degree>,
    /// Degrees 1..=N of the unit tangential force (order 1).
    tangential_series: Vec<Degree>,
    /// A₀ of the normal data: the data's net flux / (4πa²), zero for a divergence-free blob
    /// (kept as a check of the projection).
    pub flux_coefficient: f64,
    /// ln ϱ (the coefficients fall like ϱ^{−n}) and ln(1/tolerance): a target at a/r = q (or
    /// r/a = q inside) needs the degrees up to ln(1/tol)/(ln ϱ − ln q) only.
    log_rho: f64,
    log_tolerance: f64,
}

/// Legendre P_n(x) and P_n'(x) for n = 0, 1, 2, … by their recurrences, (2n+1)xP_n =
/// (n+1)P_{n+1} + nP_{n−1} and P'_{n+1} = P'_{n−1} + (2n+1)P_n, one degree at a time (the
/// series are summed as they go: nothing is stored).
struct Legendre {
    x: f64,
    n: usize,
    /// (P_{n−1}, P_n) and (P'_{n−1}, P'_n).
    p: (f64, f64),
    dp: (f64, f64),
}

impl Legendre {
    fn new(x: f64) -> Self {
        Legendre {
            x,
            n: 0,
            p: (0.0, 1.0),
            dp: (0.0, 0.0),
        }
    }
}

impl Iterator for Legendre {
    /// (n, P_n(x), P_n'(x)).
    type Item = (usize, f64, f64);
    fn next(&mut self) -> Option<Self::Item> {
        let out = (self.n, self.p.1, self.dp.1);
        let nf = self.n as f64;
        let next = if self.n == 0 {
            (self.x, 1.0)
        } else {
            (
                ((2.0 * nf + 1.0) * self.x * self.p.1 - nf * self.p.0) / (nf + 1.0),
                self.dp.0 + (2.0 * nf + 1.0) * self.p.1,
            )
        };
        self.p = (self.p.1, next.0);
        self.dp = (self.dp.1, next.1);
        self.n += 1;
        Some(out)
    }
}

/// The Gauss–Legendre rule with `n` points on [0, 1], made once per process and size: the
/// reflections of a run (a few per right-hand side) reuse them instead of solving for the
/// nodes each time.
fn rule(n: usize) -> Arc<(Vec<f64>, Vec<f64>)> {
    type Rules = Mutex<HashMap<usize, Arc<(Vec<f64>, Vec<f64>)>>>;
    static RULES: OnceLock<Rules> = OnceLock::new();
    let rules = RULES.get_or_init(Default::default);
    let cached = |r: &Rules| {
        r.lock()
            .expect("nothing panics while the rule cache is held")
            .get(&n)
            .cloned()
    };
    if let Some(r) = cached(rules) {
        return r;
    }
    // Made outside the lock (other threads go on); the first one stored is kept.
    let made = Arc::new(gauss_legendre(n));
    rules
        .lock()
        .expect("nothing panics while the rule cache is held")
        .entry(n)
        .or_insert(made)
        .clone()
}

/// A frame with `e3` as its third axis and the part of `t` across `e3` as its first (any
/// axis across `e3` where that part vanishes).
fn frame(e3: DVec3, t: DVec3) -> [DVec3; 3] {
    let across = t - e3 * t.dot(e3);
    let e1 = if across.length() > 1e-12 * t.length().max(f64::MIN_POSITIVE) {
        across.normalize()
    } else {
        e3.any_orthonormal_vector()
    };
    [e1, e3.cross(e1), e3]
}

impl SphereReflection {
    pub fn new(radius: f64, epsilon: f64, viscosity: f64) -> Result<Self> {
        for (name, v) in [
            ("sphere radius", radius),
            ("blob epsilon", epsilon),
            ("viscosity", viscosity),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("{v}: expected a positive number"),
                ));
            }
        }
        Ok(SphereReflection {
            radius,
            epsilon,
            viscosity,
            tolerance: 1e-13,
        })
    }

    /// ln ϱ of a source at distance d from the centre (infinite at the centre).
    fn log_rho(&self, d: f64) -> f64 {
        let a = self.radius;
        let eps = self.epsilon;
        if d <= 1e-9 * a {
            f64::INFINITY
        } else {
            // ln ϱ = acosh x* with x* − 1 = ((d − a)² + ε²)/(2ad), without cancellation.
            let u = ((d - a) * (d - a) + eps * eps) / (2.0 * a * d);
            (u + (u * (2.0 + u)).sqrt()).ln_1p()
        }
    }

    /// The highest degree the series of a source at distance d from the centre needs, and
    /// the Gauss–Legendre points of its projections.
    pub(crate) fn degree_for(&self, d: f64) -> Result<(usize, usize)> {
        let a = self.radius;
        let eps = self.epsilon;
        let log_tol = -self.tolerance.ln();
        let per = self.log_rho(d);
        let needed = if per.is_finite() { log_tol / per } else { 0.0 };
        if needed > MAX_DEGREE as f64 {
            return Err(Error::invalid(
                "sphere reflection",
                format!(
                    "a blob of ε = {eps} μm at {d} μm from the centre of a sphere of radius {a} \
                     μm needs degree {} > {MAX_DEGREE}",
                    needed.ceil()
                ),
            ));
        }
        let n = (needed.ceil() as usize + 4).max(4);
        let quad = if per.is_finite() {
            n + (0.5 * log_tol / per).ceil() as usize + 16
        } else {
            n + 16
        };
        Ok((n, quad))
    }

    /// −S_ε(x − y) f on the sphere at polar angle θ (cos θ = `x`) and azimuth φ, in the
    /// frame with y = d ŷ₃: the data, in the frame's components.
    fn data(&self, d: f64, f: DVec3, cos_t: f64, phi: f64) -> (DVec3, [DVec3; 3]) {
        let a = self.radius;
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let (sp, cp) = phi.sin_cos();
        let r_hat = DVec3::new(sin_t * cp, sin_t * sp, cos_t);
        let t_hat = DVec3::new(cos_t * cp, cos_t * sp, -sin_t);
        let p_hat = DVec3::new(-sp, cp, 0.0);
        let x = r_hat * a;
        let u = apply(x - DVec3::new(0.0, 0.0, d), f, self.epsilon * self.epsilon)
            * prefactor(self.viscosity);
        (-u, [r_hat, t_hat, p_hat])
    }

    /// The reflection of a force `force` at `source` (positions relative to the centre).
    pub fn reflect(&self, source: DVec3, force: DVec3) -> Result<Reflected> {
        let d = source.length();
        let e3 = if d > 0.0 { source / d } else { DVec3::Z };
        let frame = frame(e3, force);
        let normal = force.dot(frame[2]);
        let tangential = force.dot(frame[0]);
        let (n_max, n_quad) = self.degree_for(d)?;
        let rule = rule(n_quad);
        let (xs, ws) = (&rule.0, &rule.1);
        let mut sums_n = vec![[0.0f64; 2]; n_max + 1];
        let mut sums_t = vec![[0.0f64; 3]; n_max + 1];
        for (&s, &w) in xs.iter().zip(ws) {
            // Gauss–Legendre on [0, 1] → x = cos θ on [−1, 1] (dx = sin θ dθ).
            let x = 1.0 - 2.0 * s;
            let w = 2.0 * w;
            let sin_t = (1.0 - x * x).max(0.0).sqrt();
            // Normal force: g_r, g_θ at φ = 0.
            let (g, [rh, th, _]) = self.data(d, DVec3::Z, x, 0.0);
            let (gr, gt) = (g.dot(rh), g.dot(th));
            // Tangential force (along ŷ₁): g_r, g_θ ∝ cos φ (read at φ = 0), g_φ ∝ sin φ
            // (read at φ = π/2).
            let (g0, [rh0, th0, _]) = self.data(d, DVec3::X, x, 0.0);
            let (g1, [_, _, ph1]) = self.data(d, DVec3::X, x, std::f64::consts::FRAC_PI_2);
            let (tr, tt, tp) = (g0.dot(rh0), g0.dot(th0), g1.dot(ph1));
            for (n, pn, dpn) in Legendre::new(x).take(n_max + 1) {
                let nn1 = (n * (n + 1)) as f64;
                // Y_n = P_n, ∂θY_n = −sin θ P_n'.
                sums_n[n][0] += w * gr * pn;
                sums_n[n][1] += w * gt * (-sin_t * dpn);
                // Y = P_n¹ cos φ with P_n¹ = sin θ P_n': P_n¹/sin θ = P_n',
                // ∂θP_n¹ = n(n+1)P_n − x P_n'.
                let p1 = sin_t * dpn;
                let p1_over_sin = dpn;
                let dp1 = nn1 * pn - x * dpn;
                sums_t[n][0] += w * tr * p1;
                sums_t[n][1] += w * (tt * dp1 - tp * p1_over_sin);
                sums_t[n][2] += w * (-tt * p1_over_sin + tp * dp1);
            }
        }
        let mut normal_series = Vec::with_capacity(n_max);
        let mut tangential_series = Vec::with_capacity(n_max);
        for n in 1..=n_max {
            let nf = n as f64;
            let nn1 = nf * (nf + 1.0);
            let k = 2.0 * nf + 1.0;
            normal_series.push(Degree::new(
                n,
                k / 2.0 * sums_n[n][0],
                k / (2.0 * nn1) * sums_n[n][1],
                0.0,
            ));
            tangential_series.push(Degree::new(
                n,
                k / (2.0 * nn1) * sums_t[n][0],
                k / (2.0 * nn1 * nn1) * sums_t[n][1],
                k / (2.0 * nn1 * nn1) * sums_t[n][2],
            ));
        }
        Ok(Reflected {
            radius: self.radius,
            viscosity: self.viscosity,
            frame,
            normal,
            tangential,
            normal_series,
            tangential_series,
            flux_coefficient: 0.5 * sums_n[0][0] * normal,
            log_rho: self.log_rho(d),
            log_tolerance: -self.tolerance.ln(),
        })
    }
}

impl Reflected {
    /// The highest degree of the series.
    pub fn degree(&self) -> usize {
        self.normal_series.len()
    }

    /// The reflection's velocity at `x` (relative to the centre): outside the sphere the
    /// exterior solution, inside it the interior one.
    pub fn velocity(&self, x: DVec3) -> DVec3 {
        let a = self.radius;
        let local = DVec3::new(
            x.dot(self.frame[0]),
            x.dot(self.frame[1]),
            x.dot(self.frame[2]),
        );
        let r = local.length();
        let (cos_t, sin_t, cp, sp) = if r > 0.0 {
            let c = (local.z / r).clamp(-1.0, 1.0);
            let rho = local.x.hypot(local.y);
            if rho > 0.0 {
                (c, rho / r, local.x / rho, local.y / rho)
            } else {
                (c, 0.0, 1.0, 0.0)
            }
        } else {
            (1.0, 0.0, 1.0, 0.0)
        };
        let r_hat = DVec3::new(sin_t * cp, sin_t * sp, cos_t);
        let t_hat = DVec3::new(cos_t * cp, cos_t * sp, -sin_t);
        let p_hat = DVec3::new(-sp, cp, 0.0);
        let outside = r >= a;
        let q = if outside { a / r } else { r / a };
        // The degrees this target needs: the terms fall like (q/ϱ)^n.
        let n_max = if q < 1.0 && self.log_rho.is_finite() {
            let needed = self.log_tolerance / (self.log_rho - q.max(f64::MIN_POSITIVE).ln());
            (needed.ceil() as usize + 4).min(self.degree())
        } else {
            self.degree()
        };
        // q^n, kept as the series runs (q ≤ 1 on both sides).
        let mut qn = 1.0;
        let (mut ur_n, mut ut_n) = (0.0, 0.0);
        let (mut ur_t, mut ut_t, mut up_t) = (0.0, 0.0, 0.0);
        for (n, pn, dpn) in Legendre::new(cos_t).take(n_max + 1).skip(1) {
            qn *= q;
            let nf = n as f64;
            let (ra, ta, rb, tb, tc) = if outside {
                (
                    -(nf + 1.0) * qn * q * q,
                    qn * q * q,
                    (nf + 1.0) / (2.0 * (2.0 * nf - 1.0)) * qn,
                    (2.0 - nf) / (2.0 * nf * (2.0 * nf - 1.0)) * qn,
                    qn * q,
                )
            } else {
                let qm = if q > 0.0 {
                    qn / q
                } else if n == 1 {
                    1.0
                } else {
                    0.0
                };
                (
                    nf * qm,
                    qm,
                    nf / (2.0 * (2.0 * nf + 3.0)) * qn * q,
                    (nf + 3.0) / (2.0 * (nf + 1.0) * (2.0 * nf + 3.0)) * qn * q,
                    qn,
                )
            };
            let coef = |s: &Degree| -> (f64, f64, f64) {
                let (al, be) = if outside {
                    (s.alpha, s.beta)
                } else {
                    (s.alpha_in, s.beta_in)
                };
                (al * ra + be * rb, al * ta + be * tb, s.c * tc)
            };
            // Normal force: Y = P_n, Ψ = −sin θ P_n' θ̂.
            let (rn, tn, _) = coef(&self.normal_series[n - 1]);
            ur_n += rn * pn;
            ut_n += tn * (-sin_t * dpn);
            // Tangential force: Y = P_n¹ cos φ, Ψ = ∂θP_n¹ cos φ θ̂ − P_n' sin φ φ̂,
            // Φ (of P_n¹ sin φ) = ∂θP_n¹ sin φ φ̂ − P_n' cos φ θ̂.
            let (rt, tt, ct) = coef(&self.tangential_series[n - 1]);
            let dp1 = nf * (nf + 1.0) * pn - cos_t * dpn;
            ur_t += rt * sin_t * dpn * cp;
            ut_t += tt * dp1 * cp - ct * dpn * cp;
            up_t += -tt * dpn * sp + ct * dp1 * sp;
        }
        let v = (r_hat * ur_n + t_hat * ut_n) * self.normal
            + (r_hat * ur_t + t_hat * ut_t + p_hat * up_t) * self.tangential;
        self.frame[0] * v.x + self.frame[1] * v.y + self.frame[2] * v.z
    }

    /// The force the sphere exerts on the fluid (∮ g dS): the Stokeslet of the far field.
    pub fn force(&self) -> DVec3 {
        let k = 4.0 * std::f64::consts::PI * self.viscosity * self.radius;
        (self.frame[2] * (self.normal_series[0].beta * self.normal)
            + self.frame[0] * (self.tangential_series[0].beta * self.tangential))
            * k
    }

    /// The torque the sphere exerts on the fluid about its centre (∮ a n̂ × g dS).
    pub fn torque(&self) -> DVec3 {
        let k = 8.0 * std::f64::consts::PI * self.viscosity * self.radius * self.radius;
        -self.frame[1] * self.tangential_series[0].c * self.tangential * k
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const A: f64 = 0.6204;
    const EPS: f64 = 0.0796;
    const MU: f64 = 1.3;

    fn blob(x: DVec3, y: DVec3, f: DVec3, eps: f64) -> DVec3 {
        apply(x - y, f, eps * eps) * prefactor(MU)
    }

    /// Points spread over the unit sphere (a Fibonacci lattice).
    fn directions(n: usize) -> Vec<DVec3> {
        let golden = PI * (3.0 - 5f64.sqrt());
        (0..n)
            .map(|i| {
                let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
                let r = (1.0 - z * z).sqrt();
                let p = golden * i as f64;
                DVec3::new(r * p.cos(), r * p.sin(), z)
            })
            .collect()
    }

    /// Sources from inside the sphere (a node pushed a little in) to far away, in an
    /// oblique direction, with an oblique force.
    fn cases() -> Vec<(DVec3, DVec3)> {
        let dir = DVec3::new(0.3, -0.5, 0.8).normalize();
        let f = DVec3::new(1.0, 2.0, -0.7);
        [-0.004, 0.0, 0.002, 0.005, 0.02, 0.16, 0.6, 3.0]
            .iter()
            .map(|&gap| (dir * (A + gap), f))
            .collect()
    }

    #[test]
    fn the_reflection_cancels_the_blob_on_the_sphere() {
        let s = SphereReflection::new(A, EPS, MU).unwrap();
        for (y, f) in cases() {
            let r = s.reflect(y, f).unwrap();
            let pts = directions(400);
            let scale = pts
                .iter()
                .map(|&n| blob(n * A, y, f, EPS).length())
                .fold(0.0, f64::max);
            // Also the direction of the source itself, where the data peaks.
            for n in pts.iter().copied().chain([y.normalize()]) {
                for side in [1.0 - 1e-13, 1.0 + 1e-13] {
                    let x = n * A * side;
                    let res = (r.velocity(x) + blob(x, y, f, EPS)).length();
                    assert!(
                        res < 1e-10 * scale,
                        "gap {}: residual {res:e} of {scale:e} at {x} (degree {})",
                        y.length() - A,
                        r.degree()
                    );
                }
            }
            assert!(
                r.flux_coefficient.abs() < 1e-11 * scale,
                "{}",
                r.flux_coefficient
            );
        }
    }

    #[test]
    fn force_and_torque_match_the_reciprocal_theorem_by_direct_quadrature() {
        // F = (3μ/2a) ∮ g dS, T = 3μ ∮ n̂ × g dS with g = −u_b on the sphere, by a tensor
        // rule in (cos θ, φ) about the source's direction (fine enough for the peak).
        let s = SphereReflection::new(A, EPS, MU).unwrap();
        let (xs, ws) = gauss_legendre(600);
        let nphi = 256;
        for (y, f) in cases() {
            let r = s.reflect(y, f).unwrap();
            let e3 = y.normalize();
            let [e1, e2, _] = frame(e3, f);
            let (mut fi, mut ti) = (DVec3::ZERO, DVec3::ZERO);
            for (&sx, &w) in xs.iter().zip(&ws) {
                let c = 1.0 - 2.0 * sx;
                let sn = (1.0 - c * c).sqrt();
                for k in 0..nphi {
                    let p = 2.0 * PI * k as f64 / nphi as f64;
                    let n = e1 * (sn * p.cos()) + e2 * (sn * p.sin()) + e3 * c;
                    let g = -blob(n * A, y, f, EPS);
                    let da = 2.0 * w * (2.0 * PI / nphi as f64) * A * A;
                    fi += g * da;
                    ti += n.cross(g) * da;
                }
            }
            fi *= 1.5 * MU / A;
            ti *= 3.0 * MU;
            let scale = f.length();
            assert!(
                (r.force() - fi).length() < 1e-9 * scale,
                "{} vs {fi}",
                r.force()
            );
            assert!(
                (r.torque() - ti).length() < 1e-9 * scale * A,
                "{} vs {ti}",
                r.torque()
            );
        }
    }

    #[test]
    fn far_from_a_small_blob_the_force_is_faxen_s() {
        // A singular Stokeslet at distance d from a fixed sphere: the sphere feels
        // 6πμa(1 + a²∇²/6)u(0) (Faxén), normal (3a/2d − a³/2d³) f, tangential
        // (3a/4d + a³/4d³) f; the sphere pushes the fluid with minus that.
        let s = SphereReflection::new(A, 1e-4, MU).unwrap();
        for d in [1.5 * A, 3.0 * A] {
            let y = DVec3::new(0.0, 0.0, d);
            let n = s.reflect(y, DVec3::Z).unwrap().force();
            let t = s.reflect(y, DVec3::X).unwrap().force();
            let (q, q3) = (A / d, (A / d).powi(3));
            assert!((n.z + 1.5 * q - 0.5 * q3).abs() < 1e-7, "{n}");
            assert!((t.x + 0.75 * q + 0.25 * q3).abs() < 1e-7, "{t}");
            assert!(n.x.abs() + n.y.abs() + t.y.abs() + t.z.abs() < 1e-12);
        }
    }

    #[test]
    fn the_reflection_is_divergence_free_and_its_far_field_is_its_stokeslet() {
        let s = SphereReflection::new(A, EPS, MU).unwrap();
        let (y, f) = cases()[3];
        let r = s.reflect(y, f).unwrap();
        let h = 1e-4;
        for x in [
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::new(0.9, -0.4, 0.6),
            y * 1.01,
            DVec3::new(-1.5, 0.7, 0.2),
        ] {
            let mut div = 0.0;
            let mut grad = 0.0f64;
            for c in 0..3 {
                let mut e = DVec3::ZERO;
                e[c] = h;
                let dv = (r.velocity(x + e) - r.velocity(x - e)) / (2.0 * h);
                div += dv[c];
                grad = grad.max(dv.length());
            }
            assert!(
                div.abs() < 1e-6 * grad,
                "∇·u = {div:e} at {x} (|∇u| {grad:e})"
            );
        }
        let fo = r.force();
        for dir in directions(6) {
            let x = dir * 1e4;
            let far = apply(x, fo, 0.0) * prefactor(MU);
            assert!((r.velocity(x) - far).length() < 1e-3 * far.length());
        }
    }

    #[test]
    fn a_target_s_truncated_series_equals_the_whole_one() {
        // Each target sums only the degrees its distance needs: against the same reflection
        // to a tolerance 100 times tighter (more degrees, for every target).
        let s = SphereReflection::new(A, EPS, MU).unwrap();
        let tight = SphereReflection {
            tolerance: 1e-15,
            ..s
        };
        for (y, f) in cases() {
            let (r, t) = (s.reflect(y, f).unwrap(), tight.reflect(y, f).unwrap());
            let scale = blob(y.normalize() * A, y, f, EPS).length();
            for dir in directions(40) {
                for k in [0.3, 0.9, 0.999, 1.001, 1.05, 1.5, 3.0, 20.0] {
                    let x = dir * A * k;
                    let d = (r.velocity(x) - t.velocity(x)).length();
                    assert!(
                        d < 1e-11 * scale,
                        "{d:e} at r = {k} a, source gap {}",
                        y.length() - A
                    );
                }
            }
        }
    }

    #[test]
    fn a_source_at_the_centre_and_bad_parameters() {
        let s = SphereReflection::new(A, EPS, MU).unwrap();
        let r = s.reflect(DVec3::ZERO, DVec3::X).unwrap();
        let x = DVec3::new(0.0, A, 0.0);
        assert!((r.velocity(x) + blob(x, DVec3::ZERO, DVec3::X, EPS)).length() < 1e-12);
        assert!(SphereReflection::new(-1.0, EPS, MU).is_err());
        assert!(SphereReflection::new(A, 0.0, MU).is_err());
        let tiny = SphereReflection::new(A, 1e-9, MU).unwrap();
        let e = tiny
            .reflect(DVec3::new(A + 1e-9, 0.0, 0.0), DVec3::X)
            .unwrap_err();
        assert!(e.to_string().contains("needs degree"), "{e}");
    }
}

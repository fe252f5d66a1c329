//! Globally adaptive subdivision of the parametric triangle, after ADSIMP (Genz & Cools,
//! ACM TOMS 29 (2003) 297–308): keep a list of subtriangles, each with a value and an error
//! estimate; split the one with the largest error into four until the summed error meets the
//! tolerance. Basic rule: Radon's degree-5 7-point rule; a subtriangle's value is the sum of
//! the rule over its four children and its error the difference from the rule on itself
//! (a conservative estimate, since it measures the coarser of the two values).

use super::rules::RADON7;

/// Parametric subtriangle: three corners (s, t).
type Tri = [[f64; 2]; 3];

#[derive(Clone, Copy)]
struct Region<const K: usize> {
    tri: Tri,
    kids: [[f64; K]; 4],
    err: f64,
}

/// Reusable storage, so that repeated integrations do not allocate.
pub struct AdaptiveScratch<const K: usize> {
    regions: Vec<Region<K>>,
}

impl<const K: usize> Default for AdaptiveScratch<K> {
    fn default() -> Self {
        AdaptiveScratch {
            regions: Vec::new(),
        }
    }
}

/// What one adaptive integration did.
#[derive(Clone, Copy, Debug, Default)]
pub struct AdaptiveStats {
    pub regions: usize,
    pub error: f64,
    pub converged: bool,
}

#[inline]
fn children(t: &Tri) -> [Tri; 4] {
    let mid = |a: [f64; 2], b: [f64; 2]| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
    let (a, b, c) = (t[0], t[1], t[2]);
    let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
    [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
}

/// The degree-5 rule on a subtriangle of T; `f(s, t)` returns the integrand (already
/// multiplied by whatever Jacobian of the element the caller wants).
#[inline]
fn rule<const K: usize>(t: &Tri, f: &mut impl FnMut(f64, f64) -> [f64; K]) -> [f64; K] {
    let e1 = [t[1][0] - t[0][0], t[1][1] - t[0][1]];
    let e2 = [t[2][0] - t[0][0], t[2][1] - t[0][1]];
    // |det| / |T|·|T| = |det|: the reference weights already sum to |T| = 1/2.
    let det = (e1[0] * e2[1] - e1[1] * e2[0]).abs();
    let mut acc = [0.0; K];
    for p in RADON7.iter() {
        let s = t[0][0] + p[0] * e1[0] + p[1] * e2[0];
        let u = t[0][1] + p[0] * e1[1] + p[1] * e2[1];
        let v = f(s, u);
        let w = p[2] * det;
        for k in 0..K {
            acc[k] += w * v[k];
        }
    }
    acc
}

/// The norm in which errors are measured; callers pick one that is invariant under the
/// symmetries of their integrand (e.g. the Frobenius norm for tensors, so that the
/// subdivision does not depend on the orientation of the coordinate frame).
pub(crate) type Norm<const K: usize> = fn(&[f64; K]) -> f64;

/// The Euclidean norm (rotation-invariant for vectors).
pub(crate) fn euclidean<const K: usize>(a: &[f64; K]) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn make_region<const K: usize>(
    tri: Tri,
    own: &[f64; K],
    f: &mut impl FnMut(f64, f64) -> [f64; K],
    norm: Norm<K>,
) -> Region<K> {
    let ch = children(&tri);
    let mut kids = [[0.0; K]; 4];
    let mut diff = *own;
    for (c, kid) in ch.iter().zip(kids.iter_mut()) {
        *kid = rule(c, f);
        for k in 0..K {
            diff[k] -= kid[k];
        }
    }
    Region {
        tri,
        kids,
        err: norm(&diff),
    }
}

/// Integrate `f` over the subtriangle `tri` of T to the relative tolerance `rel_tol` (in
/// `norm`) or an absolute error `abs_tol`, with at most `max_regions` subtriangles. Returns
/// the integral and what it took.
pub(crate) fn integrate<const K: usize>(
    tri: [[f64; 2]; 3],
    mut f: impl FnMut(f64, f64) -> [f64; K],
    norm: Norm<K>,
    rel_tol: f64,
    abs_tol: f64,
    max_regions: usize,
    scratch: &mut AdaptiveScratch<K>,
) -> ([f64; K], AdaptiveStats) {
    let regions = &mut scratch.regions;
    regions.clear();
    let own = rule(&tri, &mut f);
    regions.push(make_region(tri, &own, &mut f, norm));
    loop {
        let mut total = [0.0; K];
        let mut err = 0.0;
        let mut worst = 0;
        for (i, r) in regions.iter().enumerate() {
            for kid in &r.kids {
                for k in 0..K {
                    total[k] += kid[k];
                }
            }
            err += r.err;
            if r.err > regions[worst].err {
                worst = i;
            }
        }
        let converged = err <= abs_tol.max(rel_tol * norm(&total));
        if converged || regions.len() + 3 > max_regions {
            return (
                total,
                AdaptiveStats {
                    regions: regions.len(),
                    error: err,
                    converged,
                },
            );
        }
        let r = regions.swap_remove(worst);
        for (c, kid) in children(&r.tri).iter().zip(r.kids.iter()) {
            let nr = make_region(*c, kid, &mut f, norm);
            regions.push(nr);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Tri = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];

    #[test]
    fn polynomials_need_no_subdivision() {
        let mut sc = AdaptiveScratch::default();
        let (v, st) = integrate(
            T,
            |s, t| [s * s * t, 1.0],
            euclidean,
            1e-12,
            0.0,
            100,
            &mut sc,
        );
        assert!((v[0] - 2.0 / 120.0).abs() < 1e-15);
        assert!((v[1] - 0.5).abs() < 1e-15);
        assert!(st.converged);
        assert_eq!(st.regions, 1);
    }

    #[test]
    fn nearly_singular_integrand_reaches_tolerance() {
        // ∫_T 1/sqrt((s-0.3)² + (t-0.3)² + h²) for a point h above the triangle: compare with a
        // very fine composite reference computed independently (midpoint-refined polar sum is
        // overkill; instead use the adaptive result at a much tighter tolerance and check the
        // estimated error bounds the true one).
        let h = 1e-3;
        let f = |s: f64, t: f64| [1.0 / ((s - 0.3).powi(2) + (t - 0.3).powi(2) + h * h).sqrt()];
        let mut sc = AdaptiveScratch::default();
        let (reference, st_ref) = integrate(T, f, euclidean, 1e-10, 0.0, 20000, &mut sc);
        assert!(st_ref.converged);
        let (v, st) = integrate(T, f, euclidean, 1e-6, 0.0, 2000, &mut sc);
        assert!(st.converged, "{st:?}");
        let true_err = (v[0] - reference[0]).abs();
        assert!(
            true_err <= st.error,
            "estimate {} true {}",
            st.error,
            true_err
        );
        assert!(true_err < 1e-6 * reference[0]);
    }

    #[test]
    fn integrable_singularity_against_closed_form() {
        // ∫_T 1/sqrt(s²+t²) ds dt = ∫_0^{π/2} dθ / (cos θ + sin θ) = √2 ln(1 + √2)
        // (polar coordinates about the corner).
        let f = |s: f64, t: f64| [1.0 / (s * s + t * t).sqrt()];
        let mut sc = AdaptiveScratch::default();
        let (v, _) = integrate(T, f, euclidean, 1e-7, 0.0, 5000, &mut sc);
        let exact = 2f64.sqrt() * (1.0 + 2f64.sqrt()).ln();
        assert!((v[0] - exact).abs() < 1e-5, "{} vs {}", v[0], exact);
    }
}

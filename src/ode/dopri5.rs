//! Dormand & Prince, J. Comput. Appl. Math. 6 (1980) 19: the explicit Runge–Kutta pair of
//! orders 5 and 4 with seven stages, the last of which is the first of the next step (FSAL):
//! its tableau, a trial step, the continuous extension of order 4, and the spectral-radius
//! estimate ρ = |k₇ − k₆| / |y₇ − y₆| along a step (the last two stages, as Hairer's
//! stiffness detection does) that the stability cap of the controller (controller.rs) uses.
//! The integrator's default: free swimming takes 5.7 steps per motor rotation at rtol 10⁻⁶
//! (docs/model.md).

use super::controller::Integrator;
use super::Rhs;
use crate::error::Result;

pub(super) const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// b − b̂ (fifth minus fourth order weights).
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// Dense output (Hairer, Nørsett & Wanner, Solving ODEs I, §II.6; the continuous extension of
/// order 4 of dopri5): with θ = (t − t₀)/h,
/// y(t) ≈ r₁ + θ (r₂ + (1 − θ)(r₃ + θ (r₄ + (1 − θ) r₅))).
const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// The PI controller's exponents (Hairer's DOPRI5: β = 0.04, α = 0.2 − 0.75β).
/// The continuous extension over the last accepted step [t₀, t₀ + h].
pub(super) struct Dense {
    pub(super) t0: f64,
    pub(super) h: f64,
    pub(super) r: [Vec<f64>; 5],
}

impl Integrator {
    /// One trial step of size h from (t, y): the fifth-order result in `y_new` and the
    /// error norm.
    pub(super) fn trial(&mut self, rhs: &mut dyn Rhs, t: f64, y: &[f64], h: f64) -> Result<f64> {
        let n = y.len();
        for s in 1..7 {
            for i in 0..n {
                let mut acc = 0.0;
                for j in 0..s {
                    acc += A[s][j] * self.k[j][i];
                }
                self.tmp[i] = y[i] + h * acc;
            }
            let (_, after) = self.k.split_at_mut(s);
            rhs.eval(t + C[s] * h, &self.tmp, &mut after[0])?;
            self.state.evaluations += 1;
            if s == 5 {
                self.y_six.copy_from_slice(&self.tmp);
            }
        }
        // Stage 7 was evaluated at y_new = tmp (row 7 of A is the fifth-order solution).
        self.y_new.copy_from_slice(&self.tmp);
        // The local error estimate h Σ e_j k_j into `tmp` (free after the last stage).
        for i in 0..n {
            let mut e = 0.0;
            for j in 0..7 {
                e += E[j] * self.k[j][i];
            }
            self.tmp[i] = h * e;
        }
        Ok(self.error_norm(y))
    }

    /// ρ ≈ |k₇ − k₆| / |y₇ − y₆|, the spectral radius of the Jacobian along the last trial step
    /// (y₆, y₇ the states of its last two stages); ∞ when they coincide.
    pub(super) fn spectral_radius(&self) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..self.y_new.len() {
            num += (self.k[6][i] - self.k[5][i]).powi(2);
            den += (self.y_new[i] - self.y_six[i]).powi(2);
        }
        if den > 0.0 {
            (num / den).sqrt()
        } else {
            0.0
        }
    }

    /// Keep the continuous extension of the step of size h from (t, y) just taken (y_new and
    /// the stages are those of the step).
    /// After a W-method step (`hermite`) the extension is the cubic Hermite interpolant of
    /// y, y_new, f(y) = k₁ and f(y_new) = k₇ (the same formula with r₅ = 0), of order 3 like
    /// the method.
    pub(super) fn keep_dense(&mut self, t: f64, y: &[f64], h: f64, hermite: bool) {
        let n = y.len();
        let d = self.dense.get_or_insert_with(|| Dense {
            t0: 0.0,
            h: 0.0,
            r: std::array::from_fn(|_| vec![0.0; n]),
        });
        d.t0 = t;
        d.h = h;
        let [r1, r2, r3, r4, r5] = &mut d.r;
        for i in 0..n {
            let dy = self.y_new[i] - y[i];
            let b = h * self.k[0][i] - dy;
            r1[i] = y[i];
            r2[i] = dy;
            r3[i] = b;
            r4[i] = dy - h * self.k[6][i] - b;
            r5[i] = if hermite {
                0.0
            } else {
                let mut acc = 0.0;
                for j in 0..7 {
                    acc += D[j] * self.k[j][i];
                }
                h * acc
            };
        }
    }

    /// y(t) from the continuous extension of the last accepted step, for t in that step
    /// (within 1e-12 of its length); false, and `out` untouched, otherwise.
    pub fn interpolate(&self, t: f64, out: &mut [f64]) -> bool {
        let Some(d) = &self.dense else { return false };
        let th = (t - d.t0) / d.h;
        if !(-1e-12..=1.0 + 1e-12).contains(&th) || out.len() != d.r[0].len() {
            return false;
        }
        let th1 = 1.0 - th;
        let [r1, r2, r3, r4, r5] = &d.r;
        for i in 0..out.len() {
            out[i] = r1[i] + th * (r2[i] + th1 * (r3[i] + th * (r4[i] + th1 * r5[i])));
        }
        true
    }

    #[cfg(test)]
    /// A step of fixed size h (no error control): for order tests.
    pub(crate) fn step_fixed(
        &mut self,
        rhs: &mut dyn Rhs,
        t: &mut f64,
        y: &mut [f64],
        h: f64,
    ) -> Result<f64> {
        self.ensure_fsal(rhs, *t, y)?;
        let err = self.trial(rhs, *t, y, h)?;
        self.keep_dense(*t, y, h, false);
        y.copy_from_slice(&self.y_new);
        *t += h;
        self.keep_fsal();
        self.state.accepted += 1;
        Ok(err)
    }
}

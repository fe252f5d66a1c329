// The prelude of every kernel (the wrapper puts it before the kernel's own source): the
// scalar type and the regularized Stokeslet of Cortez, Fauci & Medovikov (2005),
//   S_ε(d) f = [ f (r² + 2ε²) + (f·d) d ] / (r² + ε²)^{3/2}   (times 1/(8πμ), applied by the caller),
// r = |d|. Only arithmetic and sqrt are used: exact in f64 on every backend (naga's f64
// exp/log/pow/trigonometry are not, wgpu issue 6087).
// This line is replaced by `alias real = f64;` for the double-precision variant.
alias real = f32;

// The two factors of S_ε at squared distance r2: S_ε(d) = h1 I + h2 d dᵀ, returned as (h1, h2).
fn stokeslet_factors(r2: real, eps2: real) -> vec2<real> {
    let s = r2 + eps2;
    let h2 = 1.0 / (s * sqrt(s));
    return vec2<real>((r2 + 2.0 * eps2) * h2, h2);
}

use faer::{Mat, RowRef};
use ferreus_bbfmm::{FmmParams, FmmTree, KernelFunction, M2LCompressionType};
use std::f64::consts::PI;
use std::time::Instant;

const EPS: f64 = 0.08;
const MU: f64 = 1.0;

// ---------- RNG (splitmix64) ----------
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    fn uni(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uni()
    }
}

// ---------- kernels ----------
/// K1 = 1/sqrt(r^2+eps^2), gradient w.r.t. target
struct K1 {
    e2: f64,
}
impl KernelFunction for K1 {
    #[inline(always)]
    fn evaluate(&self, t: RowRef<f64>, s: RowRef<f64>) -> f64 {
        let dx = t[0] - s[0];
        let dy = t[1] - s[1];
        let dz = t[2] - s[2];
        1.0 / (dx * dx + dy * dy + dz * dz + self.e2).sqrt()
    }
    #[inline(always)]
    fn evaluate_value_gradient(&self, t: RowRef<f64>, s: RowRef<f64>, g: &mut [f64]) -> Option<f64> {
        let dx = t[0] - s[0];
        let dy = t[1] - s[1];
        let dz = t[2] - s[2];
        let ip = 1.0 / (dx * dx + dy * dy + dz * dz + self.e2).sqrt();
        let ip3 = ip * ip * ip;
        g[0] = -dx * ip3;
        g[1] = -dy * ip3;
        g[2] = -dz * ip3;
        Some(ip)
    }
}
/// K2 = eps^2 / (r^2+eps^2)^{3/2}
struct K2 {
    e2: f64,
}
impl KernelFunction for K2 {
    #[inline(always)]
    fn evaluate(&self, t: RowRef<f64>, s: RowRef<f64>) -> f64 {
        let dx = t[0] - s[0];
        let dy = t[1] - s[1];
        let dz = t[2] - s[2];
        let ip = 1.0 / (dx * dx + dy * dy + dz * dz + self.e2).sqrt();
        self.e2 * ip * ip * ip
    }
}

// ---------- direct sums ----------
fn direct_tensor(x: &[[f64; 3]], y: &[[f64; 3]], f: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let e2 = EPS * EPS;
    let c = 1.0 / (8.0 * PI * MU);
    x.iter()
        .map(|xi| {
            let mut u = [0.0; 3];
            for (yn, fnn) in y.iter().zip(f) {
                let d = [xi[0] - yn[0], xi[1] - yn[1], xi[2] - yn[2]];
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let ip = 1.0 / (r2 + e2).sqrt();
                let ip3 = ip * ip * ip;
                let fd = fnn[0] * d[0] + fnn[1] * d[1] + fnn[2] * d[2];
                let a = (r2 + 2.0 * e2) * ip3;
                for k in 0..3 {
                    u[k] += fnn[k] * a + fd * d[k] * ip3;
                }
            }
            [u[0] * c, u[1] * c, u[2] * c]
        })
        .collect()
}

/// identity evaluated directly (no FMM), to check the algebra
fn direct_identity(x: &[[f64; 3]], y: &[[f64; 3]], f: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let e2 = EPS * EPS;
    let c = 1.0 / (8.0 * PI * MU);
    x.iter()
        .map(|xi| {
            // phi_j (j=0..3), grad phi_j, psi_i
            let mut phi = [0.0; 4];
            let mut gphi = [[0.0; 3]; 4];
            let mut psi = [0.0; 3];
            for (yn, fnn) in y.iter().zip(f) {
                let d = [xi[0] - yn[0], xi[1] - yn[1], xi[2] - yn[2]];
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let ip = 1.0 / (r2 + e2).sqrt();
                let ip3 = ip * ip * ip;
                let dens = [fnn[0], fnn[1], fnn[2], yn[0] * fnn[0] + yn[1] * fnn[1] + yn[2] * fnn[2]];
                for j in 0..4 {
                    phi[j] += dens[j] * ip;
                    for k in 0..3 {
                        gphi[j][k] += -d[k] * ip3 * dens[j];
                    }
                }
                for k in 0..3 {
                    psi[k] += e2 * ip3 * fnn[k];
                }
            }
            let mut u = [0.0; 3];
            for i in 0..3 {
                u[i] = phi[i] + psi[i] + gphi[3][i]
                    - (xi[0] * gphi[0][i] + xi[1] * gphi[1][i] + xi[2] * gphi[2][i]);
                u[i] *= c;
            }
            u
        })
        .collect()
}

fn max_rel(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let mut en = 0.0f64;
    let mut bn = 0.0f64;
    for (p, q) in a.iter().zip(b) {
        for k in 0..3 {
            en = en.max((p[k] - q[k]).abs());
            bn = bn.max(q[k].abs());
        }
    }
    en / bn
}

// ---------- point sets ----------
fn random_cube(n: usize, l: f64, seed: u64) -> Vec<[f64; 3]> {
    let mut r = Rng(seed);
    (0..n)
        .map(|_| [r.range(0.0, l), r.range(0.0, l), r.range(0.0, l)])
        .collect()
}
fn perturbed_lattice(n: usize, h: f64, seed: u64) -> Vec<[f64; 3]> {
    let m = (n as f64).cbrt().ceil() as usize;
    let mut r = Rng(seed);
    let mut v = Vec::with_capacity(n);
    'outer: for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                if v.len() == n {
                    break 'outer;
                }
                v.push([
                    (i as f64 + r.range(-0.2, 0.2)) * h,
                    (j as f64 + r.range(-0.2, 0.2)) * h,
                    (k as f64 + r.range(-0.2, 0.2)) * h,
                ]);
            }
        }
    }
    v
}
fn forces(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut r = Rng(seed);
    (0..n)
        .map(|_| [r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0)])
        .collect()
}

fn centre_of(pts: &[[f64; 3]]) -> [f64; 3] {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in pts {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, (lo[2] + hi[2]) / 2.0]
}

fn to_mat(p: &[[f64; 3]], c: [f64; 3]) -> Mat<f64> {
    Mat::from_fn(p.len(), 3, |i, k| p[i][k] - c[k])
}

struct Opts {
    order: usize,
    comp: M2LCompressionType,
    tol: Option<f64>,
    leaf: usize,
    adaptive: bool,
    sparse: bool,
}

struct FmmStokes {
    t1: FmmTree<K1>,
    t2: FmmTree<K2>,
    c: [f64; 3],
    t_build: f64,
}

impl FmmStokes {
    /// sources y, optional extents covering targets too (shifted frame)
    fn new(y: &[[f64; 3]], c: [f64; 3], extents: Option<Vec<f64>>, o: &Opts) -> Self {
        let e2 = EPS * EPS;
        let ym = to_mat(y, c);
        let params = FmmParams {
            max_points_per_cell: o.leaf,
            compression_type: o.comp,
            epsilon: o.tol.unwrap_or(10f64.powi(-(o.order as i32))),
            eval_chunk_size: 1024,
        };
        let t0 = Instant::now();
        let t1 = FmmTree::new(ym.clone(), o.order, K1 { e2 }, o.adaptive, o.sparse, extents.clone(), Some(params));
        let t2 = FmmTree::new(ym, o.order, K2 { e2 }, o.adaptive, o.sparse, extents, Some(params));
        let t_build = t0.elapsed().as_secs_f64();
        FmmStokes { t1, t2, c, t_build }
    }
    /// returns velocities at targets x, and (t_matvec)
    fn apply(&mut self, y: &[[f64; 3]], f: &[[f64; 3]], x: &[[f64; 3]]) -> (Vec<[f64; 3]>, f64) {
        let c = self.c;
        let n = y.len();
        let w1 = Mat::from_fn(n, 4, |i, j| {
            if j < 3 {
                f[i][j]
            } else {
                let ys = [y[i][0] - c[0], y[i][1] - c[1], y[i][2] - c[2]];
                ys[0] * f[i][0] + ys[1] * f[i][1] + ys[2] * f[i][2]
            }
        });
        let w2 = Mat::from_fn(n, 3, |i, j| f[i][j]);
        let xm = to_mat(x, c);
        let t0 = Instant::now();
        self.t1.set_weights(&w1.as_ref());
        let (v1, g1) = self.t1.evaluate_with_gradients(&w1.as_ref(), &xm).expect("eval1");
        self.t2.set_weights(&w2.as_ref());
        let v2 = self.t2.evaluate(&w2.as_ref(), &xm).expect("eval2");
        let t = t0.elapsed().as_secs_f64();
        let cc = 1.0 / (8.0 * PI * MU);
        let out = (0..x.len())
            .map(|m| {
                let xs = [xm[(m, 0)], xm[(m, 1)], xm[(m, 2)]];
                let mut u = [0.0; 3];
                for i in 0..3 {
                    // g1 columns: rhs j -> [3j, 3j+1, 3j+2]
                    let mut s = v1[(m, i)] + v2[(m, i)] + g1[(m, 9 + i)];
                    for j in 0..3 {
                        s -= xs[j] * g1[(m, 3 * j + i)];
                    }
                    u[i] = s * cc;
                }
                u
            })
            .collect();
        (out, t)
    }
}

fn subset(x: &[[f64; 3]], m: usize) -> Vec<[f64; 3]> {
    let step = x.len() / m;
    (0..m).map(|i| x[i * step]).collect()
}

fn comp_from(s: &str) -> M2LCompressionType {
    match s {
        "aca" => M2LCompressionType::ACA,
        "svd" => M2LCompressionType::SVD,
        "none" => M2LCompressionType::None,
        _ => panic!("comp"),
    }
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mode = a.get(1).map(|s| s.as_str()).unwrap_or("identity");
    match mode {
        "identity" => {
            let y = random_cube(200, 20.0, 1);
            let f = forces(200, 2);
            // evaluate at sources, in original (uncentred) frame and centred frame
            let ud = direct_tensor(&y, &y, &f);
            let ui = direct_identity(&y, &y, &f);
            println!("identity (raw coords [0,20]^3): max rel err = {:e}", max_rel(&ui, &ud));
            let c = centre_of(&y);
            let yc: Vec<[f64; 3]> = y.iter().map(|p| [p[0] - c[0], p[1] - c[1], p[2] - c[2]]).collect();
            let ui = direct_identity(&yc, &yc, &f);
            println!("identity (centred coords):      max rel err = {:e}", max_rel(&ui, &ud));
            let yf: Vec<[f64; 3]> = y.iter().map(|p| [p[0] + 1000.0, p[1] + 1000.0, p[2] + 1000.0]).collect();
            let ui = direct_identity(&yf, &yf, &f);
            println!("identity (shifted +1000 um):    max rel err = {:e}", max_rel(&ui, &ud));
        }
        // acc <set:cube|lattice> <N> <order> <comp> <tol|-> <leaf> <adaptive 0/1>
        "acc" | "speed" => {
            let set = a[2].as_str();
            let n: usize = a[3].parse().unwrap();
            let order: usize = a[4].parse().unwrap();
            let comp = comp_from(&a[5]);
            let tol = if a[6] == "-" { None } else { Some(a[6].parse().unwrap()) };
            let leaf: usize = a[7].parse().unwrap();
            let adaptive = a[8] == "1";
            let y = match set {
                "cube" => random_cube(n, 20.0, 11),
                "cubeL" => random_cube(n, (n as f64 / 2.5).cbrt(), 11), // same density as 2e4 in 20um
                "lattice" => perturbed_lattice(n, 1.24, 11),
                _ => panic!(),
            };
            let f = forces(n, 12);
            let c = centre_of(&y);
            let o = Opts { order, comp, tol, leaf, adaptive, sparse: false };
            let mut fm = FmmStokes::new(&y, c, None, &o);
            let (u, tmv) = fm.apply(&y, &f, &y);
            let xs_idx: Vec<usize> = (0..500).map(|i| i * (n / 500)).collect();
            let xs: Vec<[f64; 3]> = xs_idx.iter().map(|&i| y[i]).collect();
            let t0 = Instant::now();
            let ud = direct_tensor(&xs, &y, &f);
            let tdir = t0.elapsed().as_secs_f64();
            let uf: Vec<[f64; 3]> = xs_idx.iter().map(|&i| u[i]).collect();
            let err = max_rel(&uf, &ud);
            let tdir_full = tdir * (n as f64 / 500.0);
            println!(
                "RESULT set={set} N={n} p={order} comp={} tol={:?} leaf={leaf} adaptive={adaptive} build_s={:.3} matvec_s={:.3} direct500_s={:.4} direct_full_est_s={:.2} maxrel={:.3e}",
                a[5], tol, fm.t_build, tmv, tdir, tdir_full, err
            );
            if mode == "speed" {
                // second mat-vec (tree reuse) timing
                let (_u2, tmv2) = fm.apply(&y, &f, &y);
                println!("second matvec_s={:.3}", tmv2);
            }
        }
        // det <N> <order>: print a hash of the output bits
        "det" => {
            let n: usize = a[2].parse().unwrap();
            let order: usize = a[3].parse().unwrap();
            let y = random_cube(n, 20.0, 11);
            let f = forces(n, 12);
            let c = centre_of(&y);
            let o = Opts { order, comp: M2LCompressionType::ACA, tol: None, leaf: 256, adaptive: true, sparse: false };
            let mut fm = FmmStokes::new(&y, c, None, &o);
            let (u, _) = fm.apply(&y, &f, &y);
            let (u2, _) = fm.apply(&y, &f, &y);
            let mut h: u64 = 0xcbf29ce484222325;
            for p in &u {
                for k in 0..3 {
                    h ^= p[k].to_bits();
                    h = h.wrapping_mul(0x100000001b3);
                }
            }
            let same_in_proc = u.iter().zip(&u2).all(|(p, q)| (0..3).all(|k| p[k].to_bits() == q[k].to_bits()));
            let maxdiff = u.iter().zip(&u2).map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max);
            println!("DET hash={h:016x} second_call_in_same_process_identical={same_in_proc} maxdiff={maxdiff:e} u0={:?}", u[0]);
        }
        // targets: sources in cube, targets = separate random set (some in empty regions / outside)
        "targets" => {
            let n: usize = a[2].parse().unwrap();
            let order: usize = a[3].parse().unwrap();
            let sparse = a[4] == "1";
            let mut y = random_cube(n, 20.0, 11);
            if a.get(6).map(|s| s == "half").unwrap_or(false) {
                for p in y.iter_mut() { p[0] *= 0.5; } // sources only in x<10: targets with x>10 sit in empty leaves
            }
            let f = forces(n, 12);
            // targets in slab region of the box, plus a patch in a void
            let x = random_cube(500, 20.0, 99);
            let c = [10.0, 10.0, 10.0];
            let o = Opts { order, comp: M2LCompressionType::ACA, tol: None, leaf: 256, adaptive: true, sparse };
            let ext = if a.get(5).map(|s| s == "ext").unwrap_or(false) {
                Some(vec![-10.0, -10.0, -10.0, 10.0, 10.0, 10.0])
            } else {
                None
            };
            let mut fm = FmmStokes::new(&y, c, ext, &o);
            let xx = if a.get(7).map(|s| s == "outside").unwrap_or(false) { let mut v = x.clone(); v[7] = [25.0, 5.0, 5.0]; v } else { x.clone() };
            let x = xx;
            let (u, _) = fm.apply(&y, &f, &x);
            let ud = direct_tensor(&x, &y, &f);
            println!("TARGETS sparse={sparse} maxrel={:.3e}", max_rel(&u, &ud));
        }
        // degenerate inputs
        "degen" => {
            let which = a[2].as_str();
            let n = 2000;
            let mut y = random_cube(n, 20.0, 11);
            match which {
                "coincident" => {
                    for i in 0..n / 2 {
                        y[2 * i + 1] = y[2 * i];
                    }
                }
                "allsame" => {
                    for i in 0..n {
                        y[i] = [3.0, 3.0, 3.0];
                    }
                }
                "plane" => {
                    for p in y.iter_mut() {
                        p[2] = 5.0;
                    }
                }
                "line" => {
                    for p in y.iter_mut() {
                        p[1] = 5.0;
                        p[2] = 5.0;
                    }
                }
                "clustered" => {
                    // 90% in a 0.5um ball, rest spread: deep adaptive tree
                    let mut r = Rng(5);
                    for i in 0..n * 9 / 10 {
                        y[i] = [10.0 + r.range(-0.25, 0.25), 10.0 + r.range(-0.25, 0.25), 10.0 + r.range(-0.25, 0.25)];
                    }
                }
                "tiny" => {
                    y.truncate(3);
                }
                _ => panic!(),
            }
            let n = y.len();
            let f = forces(n, 12);
            let c = centre_of(&y);
            let o = Opts { order: 6, comp: M2LCompressionType::ACA, tol: None, leaf: 64, adaptive: true, sparse: false };
            let mut fm = FmmStokes::new(&y, c, None, &o);
            let (u, _) = fm.apply(&y, &f, &y);
            let ud = direct_tensor(&y, &y, &f);
            println!("DEGEN {which}: maxrel={:.3e} finite={}", max_rel(&u, &ud), u.iter().all(|p| p.iter().all(|v| v.is_finite())));
        }
        "pieces" => {
            // error of the individual scalar FMM outputs vs direct, on 500 targets
            let n: usize = a[2].parse().unwrap();
            let order: usize = a[3].parse().unwrap();
            let comp = comp_from(&a[4]);
            let tol = if a[5] == "-" { None } else { Some(a[5].parse().unwrap()) };
            let y = random_cube(n, 20.0, 11);
            let f = forces(n, 12);
            let c = centre_of(&y);
            let o = Opts { order, comp, tol, leaf: 256, adaptive: true, sparse: false };
            let mut fm = FmmStokes::new(&y, c, None, &o);
            let w1 = Mat::from_fn(n, 1, |i, _| f[i][0]);
            let xs: Vec<[f64; 3]> = subset(&y, 500);
            let xm = to_mat(&xs, c);
            fm.t1.set_weights(&w1.as_ref());
            let (v1, g1) = fm.t1.evaluate_with_gradients(&w1.as_ref(), &xm).unwrap();
            fm.t2.set_weights(&w1.as_ref());
            let v2 = fm.t2.evaluate(&w1.as_ref(), &xm).unwrap();
            let e2 = EPS * EPS;
            let (mut ev, mut mv, mut eg, mut mg, mut e2v, mut m2v) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
            for (m, xi) in xs.iter().enumerate() {
                let (mut p, mut g, mut q) = (0.0, [0.0; 3], 0.0);
                for (yn, fnn) in y.iter().zip(&f) {
                    let d = [xi[0] - yn[0], xi[1] - yn[1], xi[2] - yn[2]];
                    let ip = 1.0 / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + e2).sqrt();
                    p += fnn[0] * ip;
                    for k in 0..3 { g[k] -= fnn[0] * d[k] * ip * ip * ip; }
                    q += fnn[0] * e2 * ip * ip * ip;
                }
                ev = ev.max((v1[(m, 0)] - p).abs()); mv = mv.max(p.abs());
                for k in 0..3 { eg = eg.max((g1[(m, k)] - g[k]).abs()); mg = mg.max(g[k].abs()); }
                e2v = e2v.max((v2[(m, 0)] - q).abs()); m2v = m2v.max(q.abs());
            }
            println!("PIECES p={order} comp={} tol={:?}: K1 value rel={:.3e}  K1 grad rel={:.3e}  K2 value rel={:.3e}", a[4], tol, ev / mv, eg / mg, e2v / m2v);
        }
        "direct" => {
            let n: usize = a[2].parse().unwrap();
            let y = random_cube(n, 20.0, 11);
            let f = forces(n, 12);
            let xs = subset(&y, 500);
            let t0 = Instant::now();
            let ud = direct_tensor(&xs, &y, &f);
            let t = t0.elapsed().as_secs_f64();
            println!("direct 500 x {n}: {t:.4}s -> full est {:.2}s  ({:.2} ns/pair) {}", t * n as f64 / 500.0, t * 1e9 / (500.0 * n as f64), ud[0][0]);
        }
        _ => panic!("mode"),
    }
}

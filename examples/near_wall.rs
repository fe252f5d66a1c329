//! The near-wall validation suite at several body resolutions, as Markdown tables
//! (docs/results.md, "Near the body: the validation suite"; the tests in tests/near_wall.rs
//! check the same quantities at the resolutions CI affords).
//!
//! ```text
//! cargo run --release --example near_wall -- [VERTICES,...]      (default 115,230,454,700,1000)
//! cargo run --release --example near_wall -- graded H_MIN,... [FINE_RADIUS GROWTH H_MAX]
//! ```
//!
//! T1: the exact traction of a translating / rotating sphere through the single layer;
//! T2: the traction the collocation solve finds; both at targets 0.001–0.1 μm above a vertex,
//! an edge midpoint and a centroid, errors against the exact flows (relative to |U|, |Ω|a).
//! T3: a network node (ε_N) pushed normally / tangentially at gaps 0.002–0.16 μm over the
//! same sites: its self-mobility against the exact reflection, the sphere's force and torque,
//! and the ripple of the normal mobility as the mesh turns under the node.
//!
//! `graded`: T3 by meshes graded under the node (`mesh::sphere::graded`, the focus at 60° from
//! the axis; vertex spacing h_min within `fine` μm of it, growing by `growth` per μm to
//! `h_max`; defaults 0.1, 0.25, 0.11), for each body blob ε_S of `eps_s` (default the
//! model's 4·10⁻⁵ μm): a locally refined BEM, a reference for T3 independent of the
//! reflection. Sites: the three of the element nearest the focus, and 24 points on a
//! circle of radius FINE_RADIUS / 2 about it (the ripple as the node moves over the fine mesh).

use std::process::ExitCode;
use std::time::Instant;

use glam::DVec3;
use swimnet::backend::cpu::CpuEvaluator;
use swimnet::bem::near_wall::{pressed_node_exact, rotating_flow, translating_flow, FixedSphere};
use swimnet::bem::rigid::resistance_matrix;
use swimnet::bem::sphere_reflection::SphereReflection;
use swimnet::mesh::sphere::{graded, Grading};
use swimnet::quadrature::QuadParams;

const RS: f64 = 0.6204;
const EPS_S: f64 = 4e-5;
const EPS_N: f64 = 0.0796;
const MU: f64 = 1.0;
const HEIGHTS: [f64; 5] = [0.001, 0.003, 0.01, 0.03, 0.1];
const GAPS: [f64; 9] = [0.002, 0.005, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32, 0.64];

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("graded") {
        return match graded_args(&args[1..]).and_then(|(h, g, eps, gaps)| {
            graded_report(&h, g, &eps, &gaps).map_err(|e| e.to_string())
        }) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("near_wall: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let arg = args.first().cloned();
    let vertices: Vec<usize> = match arg.as_deref() {
        None => vec![115, 230, 454, 700, 1000],
        Some(s) => match s.split(',').map(|v| v.trim().parse()).collect() {
            Ok(v) => v,
            Err(_) => {
                eprintln!("near_wall: {s:?}: expected vertex counts such as 115,454");
                return ExitCode::FAILURE;
            }
        },
    };
    match report(&vertices) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("near_wall: {e}");
            ExitCode::FAILURE
        }
    }
}

fn report(vertices: &[usize]) -> swimnet::error::Result<()> {
    let eval = CpuEvaluator::default();
    let quad = QuadParams::default();
    let refl = SphereReflection::new(RS, EPS_N, MU)?;
    let near = DVec3::new(0.5, 0.75f64.sqrt(), 0.0);
    let u = DVec3::new(0.3, -0.5, 0.8).normalize();
    let om = DVec3::new(-0.6, 0.2, 0.75).normalize();
    let mut t12 = String::new();
    let mut t3 = String::new();
    let mut ripple = String::new();
    let mut forces = String::new();
    for &v in vertices {
        let t0 = Instant::now();
        let s = FixedSphere::new(RS, v, EPS_S, MU, quad, &eval)?;
        let setup = t0.elapsed().as_secs_f64();
        let r = resistance_matrix(&s.surface, &eval, EPS_S, MU, DVec3::ZERO)?;
        let drag = (0..3)
            .map(|i| (r[i][i] / (6.0 * std::f64::consts::PI * MU * RS) - 1.0).abs())
            .fold(0.0, f64::max);
        let torque = (3..6)
            .map(|i| (r[i][i] / (8.0 * std::f64::consts::PI * MU * RS.powi(3)) - 1.0).abs())
            .fold(0.0, f64::max);
        // T1/T2: exact and solved tractions.
        let nodes = s.nodes().to_vec();
        let exact_t = s.translating_traction(u);
        let exact_r = s.rotating_traction(om);
        let solved_t = s.traction_for(&vec![u; nodes.len()])?;
        let solved_r = s.traction_for(&nodes.iter().map(|x| om.cross(*x)).collect::<Vec<_>>())?;
        let err = |density: &[DVec3], exact: &dyn Fn(DVec3) -> DVec3, scale: f64| {
            s.velocity_errors(&eval, density, exact, scale, near, &HEIGHTS)
        };
        let rows = [
            (
                "T1 translation",
                err(&exact_t, &|x| translating_flow(x, u, RS), 1.0),
            ),
            (
                "T1 rotation",
                err(&exact_r, &|x| rotating_flow(x, om, RS), RS),
            ),
            (
                "T2 translation",
                err(&solved_t, &|x| translating_flow(x, u, RS), 1.0),
            ),
            (
                "T2 rotation",
                err(&solved_r, &|x| rotating_flow(x, om, RS), RS),
            ),
        ];
        for (name, e) in rows {
            t12 += &format!(
                "| {v} | {name} | {} |\n",
                e.iter()
                    .map(|x| format!("{x:.1e}"))
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
        }
        t12 += &format!("| {v} | T2 drag, torque | {drag:.1e} | {torque:.1e} | | | |\n");
        // T3: pressed nodes.
        for &gap in &GAPS {
            let w = s.pressed_node_errors(&eval, &refl, near, gap)?;
            t3 += &format!(
                "| {v} | {gap} | {:.4e} | {:.1e} | {:.4e} | {:.1e} |\n",
                w.exact_normal, w.normal, w.exact_tangential, w.tangential
            );
            forces += &format!("| {v} | {gap} | {:.1e} | {:.1e} |\n", w.force, w.torque);
        }
        // Ripple: the node at 60° from the axis, the mesh turned about the axis under it
        // (equivalently the node turned the other way), 96 angles of a turn.
        for gap in [0.005, 0.02] {
            let y0 = near.normalize() * (RS + gap);
            let mut m = Vec::new();
            for k in 0..96 {
                let rot = glam::DMat3::from_axis_angle(
                    DVec3::X,
                    2.0 * std::f64::consts::PI * k as f64 / 96.0,
                );
                let y = rot * y0;
                let n = y.normalize();
                m.push(s.pressed_node(&eval, y, n, EPS_N)?.0.dot(n));
            }
            let mean = m.iter().sum::<f64>() / m.len() as f64;
            let (lo, hi) = m
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
            let exact = pressed_node_exact(&refl, y0, y0.normalize())?
                .0
                .dot(y0.normalize());
            ripple += &format!(
                "| {v} | {gap} | {:.2} % | {:+.1} % |\n",
                100.0 * (hi - lo) / mean,
                100.0 * (mean / exact - 1.0)
            );
        }
        eprintln!(
            "{v} vertices ({} nodes): set-up {setup:.1} s, all {:.1} s",
            nodes.len(),
            t0.elapsed().as_secs_f64()
        );
    }
    println!("### T1 and T2: velocity errors at a height h above the surface (worst of the three sites)\n");
    println!("| vertices | case | h = 0.001 | 0.003 | 0.01 | 0.03 | 0.1 μm |");
    println!("|---|---|---|---|---|---|---|");
    print!("{t12}");
    println!("\n### T3: a pressed node's self-mobility, the mesh against the exact reflection\n");
    println!("| vertices | gap μm | M_n exact (μm/s/fN) | error | M_t exact | error |");
    println!("|---|---|---|---|---|---|");
    print!("{t3}");
    println!("\n### T3: the sphere's force (normal push) and torque (tangential push)\n");
    println!("| vertices | gap μm | force error | torque error |");
    println!("|---|---|---|---|");
    print!("{forces}");
    println!("\n### T3: ripple of M_n as the mesh turns under the node (96 angles)\n");
    println!("| vertices | gap μm | peak to peak / mean | mean against exact |");
    println!("|---|---|---|---|");
    print!("{ripple}");
    Ok(())
}

type GradedArgs = (Vec<f64>, Grading, Vec<f64>, Vec<f64>);

fn graded_args(args: &[String]) -> Result<GradedArgs, String> {
    let usage = "usage: near_wall graded H_MIN,... [fine=FINE_RADIUS] [growth=GROWTH] \
                 [h_max=H_MAX] [eps_s=EPS_S,...] [gaps=GAP,...] (lengths in μm; a negative \
                 gap is inside the sphere)";
    let num = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| format!("{s:?}: expected a number ≥ 0\n{usage}"))
    };
    let list = |s: &str| s.split(',').map(num).collect::<Result<Vec<_>, _>>();
    let (first, rest) = args.split_first().ok_or(usage)?;
    let h = list(first)?;
    let mut g = Grading {
        h_min: 0.0,
        fine_radius: 0.1,
        growth: 0.25,
        h_max: 0.11,
    };
    let mut eps = vec![EPS_S];
    let mut gaps = GAPS[..7].to_vec();
    for a in rest {
        match a.split_once('=') {
            Some(("fine", v)) => g.fine_radius = num(v)?,
            Some(("growth", v)) => g.growth = num(v)?,
            Some(("h_max", v)) => g.h_max = num(v)?,
            Some(("eps_s", v)) => eps = list(v)?,
            Some(("gaps", v)) => {
                gaps = v
                    .split(',')
                    .map(|g| {
                        g.trim()
                            .parse::<f64>()
                            .ok()
                            .filter(|x| x.is_finite() && x.abs() < 0.5 * RS && *x != 0.0)
                            .ok_or_else(|| format!("gap {g:?}: expected a non-zero length in μm"))
                    })
                    .collect::<Result<_, _>>()?
            }
            _ => return Err(format!("{a:?}: not an option\n{usage}")),
        }
    }
    Ok((h, g, eps, gaps))
}

fn graded_report(
    h_mins: &[f64],
    base: Grading,
    eps_s: &[f64],
    gaps: &[f64],
) -> swimnet::error::Result<()> {
    let eval = CpuEvaluator::default();
    let quad = QuadParams::default();
    let refl = SphereReflection::new(RS, EPS_N, MU)?;
    let focus = DVec3::new(0.5, 0.75f64.sqrt(), 0.0);
    let side = focus.cross(DVec3::Z).normalize();
    let up = side.cross(focus);
    let mut t3 = String::new();
    let mut ripple = String::new();
    for (&h_min, &eps) in h_mins
        .iter()
        .flat_map(|h| eps_s.iter().map(move |e| (h, e)))
    {
        let g = Grading { h_min, ..base };
        let t0 = Instant::now();
        let mesh = graded(RS, DVec3::ZERO, focus, g)?;
        let vertices = (mesh.nodes.len() + 6) / 4;
        let s = FixedSphere::from_mesh(mesh, RS, eps, MU, quad, &eval)?;
        let setup = t0.elapsed().as_secs_f64();
        let label = format!("{h_min} ({vertices}) | {eps:e}");
        for &gap in gaps {
            let w = s.pressed_node_errors(&eval, &refl, focus, gap)?;
            t3 += &format!(
                "| {label} | {gap} | {:.4e} | {:.1e} | {:.4e} | {:.1e} | {:.1e} | {:.1e} |\n",
                w.exact_normal, w.normal, w.exact_tangential, w.tangential, w.force, w.torque
            );
        }
        for gap in [0.005, 0.02] {
            let mut m = Vec::new();
            let mut worst = 0.0f64;
            for k in 0..24 {
                let a = std::f64::consts::TAU * k as f64 / 24.0;
                let n = (focus + (side * a.cos() + up * a.sin()) * (0.5 * g.fine_radius / RS))
                    .normalize();
                let y = n * (RS + gap);
                let got = s.pressed_node(&eval, y, n, EPS_N)?.0.dot(n);
                let exact = pressed_node_exact(&refl, y, n)?.0.dot(n);
                worst = worst.max((got / exact - 1.0).abs());
                m.push(got);
            }
            let mean = m.iter().sum::<f64>() / m.len() as f64;
            let (lo, hi) = m
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
            ripple += &format!(
                "| {label} | {gap} | {:.2} % | {:.1e} |\n",
                100.0 * (hi - lo) / mean,
                worst
            );
        }
        eprintln!(
            "h_min {h_min}, ε_S {eps:e}: {vertices} vertices ({} nodes), set-up {setup:.1} s, all {:.1} s",
            s.nodes().len(),
            t0.elapsed().as_secs_f64()
        );
    }
    println!(
        "### T3 by graded meshes (fine radius {} μm, growth {}, h_max {} μm): errors against the reflection, worst of the three sites\n",
        base.fine_radius, base.growth, base.h_max
    );
    println!("| h_min μm (vertices) | ε_S μm | gap μm | M_n exact | M_n error | M_t exact | M_t error | force error | torque error |");
    println!("|---|---|---|---|---|---|---|---|---|");
    print!("{t3}");
    println!("\n### T3 by graded meshes: M_n as the node moves over the fine mesh (24 points, radius fine_radius / 2)\n");
    println!("| h_min μm (vertices) | ε_S μm | gap μm | peak to peak / mean | worst error |");
    println!("|---|---|---|---|---|");
    print!("{ripple}");
    Ok(())
}

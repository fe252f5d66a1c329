//! `swimnet bench`: the memory a config will need, one right-hand side on the fast and the
//! brute-force path, steps and right-hand sides per rotation, the projected run time (text or
//! JSON).

use std::path::PathBuf;
use std::time::Instant;

use swimnet::config::LoadedConfig;
use swimnet::ode::Rhs;
use swimnet::sim::Simulation;
use swimnet::solve::InstantState as Inst;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A TOML config (default: the built-in paper-resolution case).
    pub config: Option<PathBuf>,
    /// cpu, gpu or auto (overrides run.backend).
    #[arg(long)]
    pub backend: Option<swimnet::backend::BackendChoice>,
    /// Fast right-hand sides to time (the median is reported).
    #[arg(long, default_value_t = 7)]
    pub repeat: usize,
    /// Print JSON with keys rhs_ms_fast, rhs_ms_bruteforce, ratio, rhs_per_rotation,
    /// projected_run_s (and more).
    #[arg(long)]
    pub json: bool,
    /// Only the set-up and the right-hand sides (no brute force, no motor rotations): for
    /// networks too large for the rest.
    #[arg(long)]
    pub rhs_only: bool,
}

/// The brute-force reference is skipped above this order of its dense system (its LU would
/// take minutes and gigabytes).
const BRUTE_FORCE_MAX_ORDER: f64 = 12_000.0;

/// How far in time the state moves between the timed right-hand sides (s): about a
/// hundredth of a step of a run.
const BENCH_DT: f64 = 1e-6;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn run(a: Args) -> swimnet::Result<()> {
    let mut cfg = LoadedConfig::load(a.config.as_deref())?;
    if let Some(b) = a.backend {
        cfg.config.run.backend = b;
        cfg.config.validate(&cfg.source.clone())?;
    }
    // What the run will hold, before anything is allocated.
    let sizes = swimnet::sim::resources::Sizes::from_config(&cfg.config);
    let memory = sizes.bytes();
    let dense_anchors = cfg
        .config
        .run
        .coupling
        .anchor_solver
        .is_dense(sizes.anchors as usize);
    if !a.json {
        outln!(
            "swimnet bench: {}: about {:.2} GiB at its peak ({:.0} swimmer nodes, {:.0} network nodes, {:.0} anchors, {})",
            cfg.source,
            memory / 1024f64.powi(3),
            sizes.swimmer_nodes,
            sizes.network_nodes,
            sizes.anchors,
            if dense_anchors {
                "their dense factors counted (a hardware GPU with the sweeps on the host may iterate instead)"
            } else {
                "solved iteratively"
            }
        );
    }
    let t0 = Instant::now();
    let mut sim = Simulation::new(cfg.clone(), None)?;
    let setup_s = t0.elapsed().as_secs_f64();
    // The swimmer in the middle of a traverse: body centre 1.5 spacings past the first layer.
    if let Some((lo, _)) = sim.network_box {
        let s = cfg
            .config
            .network
            .spacing_or_default(cfg.config.swimmer.body_radius);
        let mut c = sim.dynamics.layout.view(&sim.y).centre();
        c.x = lo.x + 1.5 * s;
        sim.dynamics.layout.view_mut(&mut sim.y).set_centre(c);
    }
    let y_start = sim.y.clone();
    let n = sim.y.len();
    let mut dy = vec![0.0; n];
    let y0 = sim.y.clone();
    sim.dynamics.eval(0.0, &y0, &mut dy)?; // warm start of the coupling, as in a run
                                           // Each timed right-hand side at a new state, as in a run (the state moved along its
                                           // velocity by BENCH_DT per evaluation), so that nothing of the previous evaluation's
                                           // positions is reused that a run could not reuse.
    let dy0 = dy.clone();
    let mut y = y0.clone();
    let mut times = Vec::new();
    let mut iterations = 0;
    let before = sim.dynamics.eval.transfers();
    for k in 0..a.repeat.max(1) {
        let dt = (k + 1) as f64 * BENCH_DT;
        for ((yi, y0i), d) in y.iter_mut().zip(&y0).zip(&dy0) {
            *yi = y0i + dt * d;
        }
        let t = Instant::now();
        sim.dynamics.eval(dt, &y, &mut dy)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        iterations = sim.dynamics.last.iterations;
    }
    let fast_ms = median(times);
    // Host↔device traffic per right-hand side (GPU evaluators count it).
    let per_rhs = swimnet::output::summary::HostDevice::per_rhs(
        before,
        sim.dynamics.eval.transfers(),
        a.repeat.max(1) as u64,
    );
    let transfers = per_rhs.as_ref().map(|t| {
        serde_json::json!({
            "bytes_up_per_rhs": t.bytes_up,
            "bytes_down_per_rhs": t.bytes_down,
            "submissions_per_rhs": t.submissions,
        })
    });
    let transfer_line = per_rhs.as_ref().map(|t| {
        format!(
            "  host↔device per right-hand side    {:.3e} bytes up, {:.3e} bytes down, {:.1} submissions",
            t.bytes_up, t.bytes_down, t.submissions
        )
    });
    let anchor = sim.dynamics.system.anchor_stats;
    let anchor_iterations_per_solve = if anchor.solves > 0 {
        Some(anchor.iterations as f64 / anchor.solves as f64)
    } else {
        None
    };
    let sweeps = sim.dynamics.system.sweeps_name();
    if a.rhs_only {
        let v = serde_json::json!({
            "backend": sim.dynamics.eval.name(),
            "swimmer_nodes": sim.dynamics.system.model.nodes().len(),
            "network_nodes": sim.dynamics.layout.nodes,
            "anchors": sim.dynamics.system.anchors.len(),
            "anchor_solver": sim.dynamics.system.anchor_solver_name(),
            "sweeps": sweeps,
            "network_forces": sim.dynamics.network_forces_name(),
            "anchor_iterations_per_solve": anchor_iterations_per_solve,
            "memory_estimate_bytes": memory,
            "setup_s": setup_s,
            "rhs_ms_fast": fast_ms,
            "coupling_iterations": iterations,
            "transfers": transfers,
        });
        if a.json {
            outln!("{v}");
        } else {
            outln!(
                "  set-up {setup_s:.2} s; anchor solve: {}; coupling sweeps on the {sweeps}; network forces on the {}",
                v["anchor_solver"].as_str().unwrap_or(""),
                v["network_forces"].as_str().unwrap_or("")
            );
            outln!("  one right-hand side, fast path     {fast_ms:10.2} ms  ({iterations} coupling iterations{})",
                anchor_iterations_per_solve.map_or(String::new(), |k| format!(", {k:.1} conjugate-gradient iterations per anchor solve")));
            if let Some(l) = &transfer_line {
                outln!("{l}");
            }
        }
        return Ok(());
    }
    // Brute force: forces, then the whole dense system assembled and solved, then the rates
    // (skipped for systems too large to assemble densely).
    let order = 3.0
        * (sim.dynamics.system.model.nodes().len() + sim.dynamics.system.anchors.len()) as f64
        + 7.0;
    let brute = if order <= BRUTE_FORCE_MAX_ORDER {
        let t = Instant::now();
        let total = sim.dynamics.forces(&y);
        let state = sim.dynamics.layout.view(&y);
        let (_, rf) = state.orientations();
        let inst = Inst {
            centre: state.centre(),
            rotation: rf,
            positions: &sim.dynamics.work.pos,
            forces: swimnet::solve::NodeForces::Host {
                force: &sim.dynamics.work.node_force,
                repulsion_total: total,
            },
        };
        let (dense, _) = sim
            .dynamics
            .system
            .solve_dense(sim.dynamics.eval.as_ref(), &inst)?;
        let mut rates = vec![0.0; sim.dynamics.layout.links];
        sim.dynamics.network.rest_length_rates(
            &sim.dynamics.work.pos,
            state.rest_lengths(),
            &mut rates,
        );
        let brute_ms = t.elapsed().as_secs_f64() * 1e3;
        let agree =
            (dense.velocity - sim.dynamics.last.velocity).length() / dense.velocity.length();
        Some((brute_ms, agree))
    } else {
        None
    };
    // Steps and right-hand sides per flagellar (motor) rotation at the configured tolerances.
    let period = 1.0 / sim.reference.motor_hz;
    sim.integrator.state = Default::default();
    sim.prime()?;
    let (e0, s0) = (
        sim.integrator.state.evaluations,
        sim.integrator.state.accepted,
    );
    let i0 = sim.dynamics.total_iterations;
    let st0 = sim.dynamics.system.stats;
    let t = Instant::now();
    while sim.t < period {
        sim.step(period)?;
    }
    let rotation_s = t.elapsed().as_secs_f64();
    let rhs_per_rotation = (sim.integrator.state.evaluations - e0) as f64;
    let steps_per_rotation = (sim.integrator.state.accepted - s0) as f64;
    let iterations_per_rhs =
        (sim.dynamics.total_iterations - i0) as f64 / rhs_per_rotation.max(1.0);
    let st = sim.dynamics.system.stats;
    let rhs_ms_in_run = rotation_s * 1e3 / rhs_per_rotation.max(1.0);
    let basis_rank = sim.dynamics.system.basis.as_ref().map_or(0, |b| b.rank());
    let rejected_per_rotation = sim.integrator.state.rejected as f64;
    let free_stiffness = stiffness(&sim);
    let contact = in_contact(&mut sim, &y_start, period)?;
    let rotations = cfg.config.run.t_end * sim.reference.motor_hz;
    let projected = rotations * rotation_s;
    let v = serde_json::json!({
        "backend": sim.dynamics.eval.name(),
        "swimmer_nodes": sim.dynamics.system.model.nodes().len(),
        "network_nodes": sim.dynamics.layout.nodes,
        "anchors": sim.dynamics.system.anchors.len(),
        "anchor_solver": sim.dynamics.system.anchor_solver_name(),
        "sweeps": sweeps,
        "network_forces": sim.dynamics.network_forces_name(),
        "anchor_iterations_per_solve": anchor_iterations_per_solve,
        "memory_estimate_bytes": memory,
        "setup_s": setup_s,
        "rhs_ms_fast": fast_ms,
        "rhs_ms_bruteforce": brute.map(|b| b.0),
        "ratio": brute.map(|b| b.0 / fast_ms),
        "coupling_iterations": iterations,
        "fast_vs_bruteforce_velocity_rel": brute.map(|b| b.1),
        "rhs_per_rotation": rhs_per_rotation,
        "steps_per_rotation": steps_per_rotation,
        "rotation_wall_s": rotation_s,
        "coupling_iterations_per_rhs": iterations_per_rhs,
        "rhs_ms_in_run": rhs_ms_in_run,
        "basis_rank": basis_rank,
        "inverse_storage_ratio": sim.dynamics.system.inverse_storage_ratio(),
        "velocity_scale": sim.dynamics.system.velocity_scale,
        "corrections_reduced": st.reduced - st0.reduced,
        "corrections_exact": st.exact - st0.exact,
        "projected_run_s": projected,
        "t_end_s": cfg.config.run.t_end,
        "state_dim": n,
        "rejected_per_rotation": rejected_per_rotation,
        "projected_run_contact_s": contact.as_ref().map(|c| rotations * c.wall_s),
        "stiffness_per_s": free_stiffness,
        "transfers": transfers,
        "contact": contact.as_ref().map(|c| serde_json::json!({
            "node": c.node,
            "steps_per_rotation": c.steps,
            "stiff_steps_per_rotation": c.stiff_steps,
            "rejected_per_rotation": c.rejected,
            "rhs_per_rotation": c.rhs,
            "rotation_wall_s": c.wall_s,
            "max_penetration_um": c.max_penetration_um,
            "stiffness_per_s": c.stiffness_per_s,
        })),
    });
    if a.json {
        outln!("{v}");
    } else {
        outln!(
            "swimnet bench ({}; {})",
            cfg.source,
            v["backend"].as_str().unwrap_or("")
        );
        outln!(
            "  swimmer nodes {}, network nodes {} ({} anchors); setup (assemble, invert, compress, basis) {:.2} s; inverse stored at {:.3} of dense",
            v["swimmer_nodes"], v["network_nodes"], v["anchors"], setup_s, sim.dynamics.system.inverse_storage_ratio()
        );
        outln!("  one right-hand side, fast path     {fast_ms:10.2} ms  ({iterations} coupling iterations)");
        if let Some(l) = &transfer_line {
            outln!("{l}");
        }
        match brute {
            Some((brute_ms, agree)) => {
                outln!("  one right-hand side, brute force   {brute_ms:10.2} ms");
                outln!(
                    "  ratio                              {:10.1}",
                    brute_ms / fast_ms
                );
                outln!("  fast vs brute-force velocity       {agree:10.2e} (relative)");
            }
            None => outln!(
                "  brute force                        skipped: a dense system of order {order:.0} (more than {BRUTE_FORCE_MAX_ORDER:.0})"
            ),
        }
        if let Some(k) = anchor_iterations_per_solve {
            outln!("  anchor solve                       {k:10.1} conjugate-gradient iterations per solve");
        }
        outln!("  per flagellar rotation             {rhs_per_rotation} right-hand sides, {steps_per_rotation} steps, {rotation_s:.2} s, {iterations_per_rhs:.2} coupling iterations per right-hand side");
        outln!(
            "  in that rotation                   {rhs_ms_in_run:10.2} ms per right-hand side; coupling corrections {} from the reduced basis (rank {basis_rank}), {} exact",
            st.reduced - st0.reduced,
            st.exact - st0.exact
        );
        outln!(
            "  free swimming: {rejected_per_rotation} steps rejected in that rotation; estimated stiffness ρ ≈ {free_stiffness:.3e} s⁻¹"
        );
        match &contact {
            Some(c) => outln!(
                "  in contact (node {} pressed on the body): per rotation {} steps ({} of them W-method), {} rejected, {} right-hand sides, {:.2} s; deepest penetration {:.3e} μm; estimated stiffness ρ ≈ {:.3e} s⁻¹",
                c.node, c.steps, c.stiff_steps, c.rejected, c.rhs, c.wall_s, c.max_penetration_um, c.stiffness_per_s
            ),
            None => outln!("  in contact: no free network node to press on the body"),
        }
        outln!(
            "  projected run to t = {} s         {:.0} s ({:.1} min) swimming free; {} in contact throughout",
            cfg.config.run.t_end,
            projected,
            projected / 60.0,
            contact.as_ref().map_or("—".to_string(), |c| format!(
                "{:.0} s ({:.1} min)",
                rotations * c.wall_s,
                rotations * c.wall_s / 60.0
            ))
        );
    }
    Ok(())
}

/// The spectral radius ρ that dopri5's stability cap estimated at the last step (s⁻¹; the cap
/// is safety·3.3/ρ).
fn stiffness(sim: &Simulation) -> f64 {
    let st = &sim.integrator.state;
    let safety = sim.integrator.options.stability_safety;
    if st.h_stable.is_finite() && st.h_stable > 0.0 && safety > 0.0 {
        safety * 3.3 / st.h_stable
    } else {
        0.0
    }
}

/// One motor rotation in contact.
struct Contact {
    node: usize,
    steps: f64,
    stiff_steps: f64,
    rejected: f64,
    rhs: f64,
    wall_s: f64,
    max_penetration_um: f64,
    stiffness_per_s: f64,
}

/// One motor rotation with the body pressed on a free node, as when a swimmer is aimed at a
/// node: from the initial state, the free node nearest to the swimmer's axis two spacings
/// into the lattice is put on the body's front surface (a quarter of δ outside it) with the
/// body centre 0.3 R_S ahead of the node's rest position, so that its links, stretched by
/// 1.3 R_S, pull it inward (≈ 10² fN, the size of the contact forces of the paper's E = 25
/// runs) and the repulsion holds it: the stiff regime of SPEC §5.
fn in_contact(
    sim: &mut Simulation,
    y_start: &[f64],
    period: f64,
) -> swimnet::Result<Option<Contact>> {
    use glam::DVec3;
    let Some((lo, _)) = sim.network_box else {
        return Ok(None);
    };
    let c = &sim.cfg.config;
    let r_s = c.swimmer.body_radius;
    let s = c.network.spacing_or_default(r_s);
    let target = DVec3::new(lo.x + 2.0 * s, 0.0, 0.0);
    let net = &sim.dynamics.network;
    let layout = sim.dynamics.layout;
    let node_at = |y: &[f64], k: usize| layout.view(y).node(k);
    let Some(k) = (0..net.node_count())
        .filter(|&k| !net.anchored[k])
        .min_by(|&a, &b| {
            let da = (node_at(y_start, a) - target).length();
            let db = (node_at(y_start, b) - target).length();
            da.total_cmp(&db)
        })
    else {
        return Ok(None);
    };
    let rest = node_at(y_start, k);
    let x = rest + DVec3::X * (0.3 * r_s);
    let pressed = x + DVec3::X * (r_s + 0.25 * sim.dynamics.repulsion.decay_length);
    sim.y.copy_from_slice(y_start);
    {
        let mut s = layout.view_mut(&mut sim.y);
        s.set_centre(x);
        s.set_node(k, pressed);
    }
    sim.t = 0.0;
    sim.integrator.state = Default::default();
    sim.metrics = swimnet::sim::metrics::MetricsState::new();
    sim.prime()?;
    let t = std::time::Instant::now();
    while sim.t < period {
        sim.step(period)?;
    }
    let st = &sim.integrator.state;
    Ok(Some(Contact {
        node: k,
        steps: st.accepted as f64,
        stiff_steps: st.stiff_accepted as f64,
        rejected: st.rejected as f64,
        rhs: st.evaluations as f64,
        wall_s: t.elapsed().as_secs_f64(),
        max_penetration_um: sim.metrics.deepest_penetration,
        stiffness_per_s: stiffness(sim),
    }))
}

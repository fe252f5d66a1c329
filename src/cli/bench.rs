//! `swimnet bench`: the memory a config will need, one right-hand side on the fast and the
//! brute-force path, steps and right-hand sides per rotation, the projected run time (text or
//! JSON of the one typed report that `swimnet::bench` measures).

use std::path::PathBuf;

use swimnet::bench::{BenchOptions, BenchReport, MemoryEstimate, BRUTE_FORCE_MAX_ORDER};
use swimnet::config::LoadedConfig;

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

pub fn run(a: Args) -> swimnet::Result<()> {
    let mut cfg = LoadedConfig::load(a.config.as_deref())?;
    if let Some(b) = a.backend {
        cfg.config.run.backend = b;
        cfg.config.validate(&cfg.source.clone())?;
    }
    // What the run will hold, before anything is allocated.
    let memory = MemoryEstimate::of(&cfg);
    if !a.json {
        outln!(
            "swimnet bench: {}: about {:.2} GiB at its peak ({:.0} swimmer nodes, {:.0} network nodes, {:.0} anchors, {})",
            cfg.source,
            memory.bytes / 1024f64.powi(3),
            memory.swimmer_nodes,
            memory.network_nodes,
            memory.anchors,
            if memory.dense_anchors {
                "their dense factors counted (a hardware GPU with the sweeps on the host may iterate instead)"
            } else {
                "solved iteratively"
            }
        );
    }
    let report = swimnet::bench::bench(
        &cfg,
        BenchOptions {
            repeat: a.repeat,
            rhs_only: a.rhs_only,
        },
    )?;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string(&report).expect("plain numbers and strings serialize")
        );
    } else {
        print_text(&report);
    }
    Ok(())
}

fn print_text(r: &BenchReport) {
    let fast_ms = r.rhs_ms_fast;
    let iterations = r.coupling_iterations;
    let transfer_line = r.transfers.map(|t| {
        format!(
            "  host↔device per right-hand side    {:.3e} bytes up, {:.3e} bytes down, {:.1} submissions",
            t.bytes_up_per_rhs, t.bytes_down_per_rhs, t.submissions_per_rhs
        )
    });
    let sums_lines: Vec<String> = r.sums.as_ref().map_or(Vec::new(), |s| {
        let mut v = vec![format!(
            "  point sums per right-hand side     {:.1} direct ({:.3e} pairs, {:.0} % of the time), {:.1} through the FMM ({:.3e} pairs, {:.0} %)",
            s.direct_sums_per_rhs,
            s.direct_pairs_per_rhs,
            100.0 * s.direct_share,
            s.fmm_sums_per_rhs,
            s.fmm_pairs_per_rhs,
            100.0 * s.fmm_share
        )];
        if let (Some(p), Some(order)) = (s.fmm_parts_share, s.fmm_order) {
            if s.fmm_sums_per_rhs > 0.0 {
                v.push(format!(
                    "  FMM (order {order}, depth {}, ranks {:?})  operators {:.0} %, trees {:.0} %, upward {:.0} %, translations {:.0} %, leaves {:.0} % of the time",
                    s.fmm_depth.unwrap_or(0),
                    s.fmm_ranks.clone().unwrap_or_default(),
                    100.0 * p[0],
                    100.0 * p[1],
                    100.0 * p[2],
                    100.0 * p[3],
                    100.0 * p[4]
                ));
            }
        }
        v
    });
    let Some(v) = &r.rotation else {
        outln!(
            "  set-up {:.2} s; anchor solve: {}; coupling sweeps on the {}; network forces on the {}",
            r.setup_s, r.anchor_solver, r.sweeps, r.network_forces
        );
        outln!("  one right-hand side, fast path     {fast_ms:10.2} ms  ({iterations} coupling iterations{})",
            r.anchor_iterations_per_solve.map_or(String::new(), |k| format!(", {k:.1} conjugate-gradient iterations per anchor solve")));
        if let Some(l) = &transfer_line {
            outln!("{l}");
        }
        for l in &sums_lines {
            outln!("{l}");
        }
        return;
    };
    outln!("swimnet bench ({}; {})", r.source, r.backend);
    outln!(
        "  swimmer nodes {}, network nodes {} ({} anchors); setup (assemble, invert, compress, basis) {:.2} s; inverse stored at {:.3} of dense",
        r.swimmer_nodes, r.network_nodes, r.anchors, r.setup_s, v.inverse_storage_ratio
    );
    outln!("  one right-hand side, fast path     {fast_ms:10.2} ms  ({iterations} coupling iterations)");
    if let Some(l) = &transfer_line {
        outln!("{l}");
    }
    for l in &sums_lines {
        outln!("{l}");
    }
    match (v.rhs_ms_bruteforce, v.fast_vs_bruteforce_velocity_rel) {
        (Some(brute_ms), Some(agree)) => {
            outln!("  one right-hand side, brute force   {brute_ms:10.2} ms");
            outln!(
                "  ratio                              {:10.1}",
                brute_ms / fast_ms
            );
            outln!("  fast vs brute-force velocity       {agree:10.2e} (relative)");
        }
        _ => outln!(
            "  brute force                        skipped: a dense system of order {:.0} (more than {BRUTE_FORCE_MAX_ORDER:.0})",
            v.dense_order
        ),
    }
    if let Some(k) = r.anchor_iterations_per_solve {
        outln!(
            "  anchor solve                       {k:10.1} conjugate-gradient iterations per solve"
        );
    }
    outln!(
        "  per flagellar rotation             {} right-hand sides, {} steps, {:.2} s, {:.2} coupling iterations per right-hand side",
        v.rhs_per_rotation, v.steps_per_rotation, v.rotation_wall_s, v.coupling_iterations_per_rhs
    );
    outln!(
        "  in that rotation                   {:10.2} ms per right-hand side; coupling corrections {} from the reduced basis (rank {}), {} exact",
        v.rhs_ms_in_run, v.corrections_reduced, v.basis_rank, v.corrections_exact
    );
    outln!(
        "  free swimming: {} steps rejected in that rotation; estimated stiffness ρ ≈ {:.3e} s⁻¹",
        v.rejected_per_rotation,
        v.stiffness_per_s
    );
    match &v.contact {
        Some(c) => outln!(
            "  in contact (node {} pressed on the body): per rotation {} steps ({} of them W-method), {} rejected, {} right-hand sides, {:.2} s; deepest penetration {:.3e} μm; estimated stiffness ρ ≈ {:.3e} s⁻¹",
            c.node, c.steps_per_rotation, c.stiff_steps_per_rotation, c.rejected_per_rotation, c.rhs_per_rotation, c.rotation_wall_s, c.max_penetration_um, c.stiffness_per_s
        ),
        None => outln!("  in contact: no free network node to press on the body"),
    }
    outln!(
        "  projected run to t = {} s         {:.0} s ({:.1} min) swimming free; {} in contact throughout",
        v.t_end_s,
        v.projected_run_s,
        v.projected_run_s / 60.0,
        v.projected_run_contact_s.map_or("—".to_string(), |s| format!(
            "{s:.0} s ({:.1} min)",
            s / 60.0
        ))
    );
}

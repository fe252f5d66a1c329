//! `swimnet info`: the GPU adapters wgpu sees and which one a run would take; with a config,
//! what a run of it will hold and the memory estimated before anything is allocated.

use swimnet::backend::gpu::{adapters, choose, Choice};

use swimnet::config::LoadedConfig;
use swimnet::setup::resources::{available_bytes, Sizes};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A TOML config: also say what a run of it will hold (sizes, the anchor solve, the
    /// memory estimated before anything is allocated) against the memory available.
    pub config: Option<std::path::PathBuf>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

fn solver(dense: bool) -> &'static str {
    if dense {
        "dense"
    } else {
        "iterative"
    }
}

/// What a run of a config will hold, from the config alone.
fn config_report(cfg: &LoadedConfig) -> serde_json::Value {
    let sizes = Sizes::from_config(&cfg.config);
    let choice = cfg.config.run.coupling.anchor_solver;
    let anchors = sizes.anchors as usize;
    // On a hardware f64 GPU `auto` sweeps on the device, and the anchor block then stays
    // dense by the host's rule (its inverse is applied there).
    let device_sweeps = cfg.config.run.coupling.sweeps.wants_device(true);
    let hardware_dense = choice.is_dense_with(anchors, !device_sweeps);
    let sweeps_there = device_sweeps && hardware_dense && anchors > 0;
    // What the sweeps keep on such a device: the two explicit inverses, in f64.
    let dim = 3.0 * sizes.swimmer_nodes + 7.0;
    let inverses = if sweeps_there {
        8.0 * (dim * dim + (3.0 * sizes.anchors).powi(2))
    } else {
        0.0
    };
    // What the network's forces hold on such a device where made there.
    let forces_there =
        cfg.config.run.network_forces.wants_device(true) && sizes.network_nodes > 0.0;
    let network_bytes = if forces_there {
        swimnet::backend::gpu::network::estimated_bytes(sizes.network_nodes, sizes.links)
    } else {
        0.0
    };
    serde_json::json!({
        "config": cfg.source,
        "swimmer_nodes": sizes.swimmer_nodes,
        "network_nodes": sizes.network_nodes,
        "links": sizes.links,
        "anchors": sizes.anchors,
        "anchor_solver_on_cpu_or_software_gpu": solver(choice.is_dense(anchors)),
        "anchor_solver_on_hardware_f64_gpu": solver(hardware_dense),
        "sweeps_on_hardware_f64_gpu": if sweeps_there { "device" } else { "host" },
        "device_inverses_bytes_on_hardware_f64_gpu": inverses,
        "network_forces_on_hardware_f64_gpu": if forces_there { "device" } else { "host" },
        "device_network_bytes_on_hardware_f64_gpu": network_bytes,
        "memory_estimate_bytes": sizes.bytes(),
        "memory_available_bytes": available_bytes(),
        "config_sums": cfg.config.run.sums.name(),
        "network_sums_on_cpu": match sizes.fmm_order {
            Some(p) => format!("fmm (order {p})"),
            None => "direct".to_string(),
        },
    })
}

pub fn run(a: Args) -> swimnet::Result<()> {
    let report = match &a.config {
        Some(path) => Some(config_report(&LoadedConfig::load(Some(path))?)),
        None => None,
    };
    let all: Vec<_> = adapters().into_iter().map(|(_, s)| s).collect();
    let auto = choose(Choice::Hardware).map(|(_, s)| s.name);
    let gpu = choose(Choice::Any).map(|(_, s)| s.name);
    if a.json {
        let v = serde_json::json!({ "adapters": all, "auto": auto, "gpu": gpu, "cpu_threads": rayon::current_num_threads(), "cpu_point_sums": swimnet::kernel::sums::simd_path(), "run": report });
        outln!("{v}");
        return Ok(());
    }
    outln!("adapters wgpu sees ({}):", all.len());
    for s in &all {
        outln!(
            "  {} — {}, {}, {}; f64: {}; max storage binding {} MiB, max buffer {} MiB, {} workgroups per dimension",
            s.name,
            s.device_type,
            s.backend,
            if s.hardware { "hardware" } else { "software" },
            if s.shader_f64 { "yes" } else { "no" },
            s.max_storage_buffer_binding_size >> 20,
            s.max_buffer_size >> 20,
            s.max_compute_workgroups_per_dimension
        );
    }
    outln!(
        "--backend auto takes: {}",
        auto.as_deref().unwrap_or("the CPU (no hardware GPU)")
    );
    outln!(
        "--backend gpu takes:  {}",
        gpu.as_deref()
            .unwrap_or("nothing: no adapter (the run is refused)")
    );
    outln!(
        "--backend cpu:        rayon on {} threads, f64 (point sums: {})",
        rayon::current_num_threads(),
        swimnet::kernel::sums::simd_path()
    );
    if let Some(r) = report {
        let gib = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN) / 1024f64.powi(3);
        let count = |k: &str| r[k].as_f64().unwrap_or(0.0);
        outln!(
            "{}: {:.0} swimmer nodes, {:.0} network nodes, at most {:.0} links, {:.0} anchors (anchor solve: {} on the CPU or a software GPU, {} on a hardware f64 GPU, coupling sweeps there on the {})",
            r["config"].as_str().unwrap_or(""),
            count("swimmer_nodes"),
            count("network_nodes"),
            count("links"),
            count("anchors"),
            r["anchor_solver_on_cpu_or_software_gpu"].as_str().unwrap_or(""),
            r["anchor_solver_on_hardware_f64_gpu"].as_str().unwrap_or(""),
            r["sweeps_on_hardware_f64_gpu"].as_str().unwrap_or("")
        );
        let available = if r["memory_available_bytes"].is_null() {
            "unknown".to_string()
        } else {
            format!("{:.2} GiB", gib(&r["memory_available_bytes"]))
        };
        outln!(
            "  network sums on the CPU: {} (run.sums = \"{}\"; a GPU sums directly)",
            r["network_sums_on_cpu"].as_str().unwrap_or(""),
            r["config_sums"].as_str().unwrap_or("")
        );
        outln!(
            "  memory: about {:.2} GiB at its peak (estimated before allocating; dense anchor factors counted where the CPU rule takes them); available: {available}",
            gib(&r["memory_estimate_bytes"])
        );
        if count("device_inverses_bytes_on_hardware_f64_gpu") > 0.0 {
            outln!(
                "  on a hardware f64 GPU the coupling sweeps keep {:.2} GiB of inverses on the device",
                gib(&r["device_inverses_bytes_on_hardware_f64_gpu"])
            );
        }
        if count("device_network_bytes_on_hardware_f64_gpu") > 0.0 {
            outln!(
                "  on a hardware f64 GPU the network's forces are made there, with {:.3} GiB of tables and buffers",
                gib(&r["device_network_bytes_on_hardware_f64_gpu"])
            );
        }
    }
    Ok(())
}

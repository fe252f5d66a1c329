use swimnet::backend::gpu::{adapters, choose, Choice};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: Args) -> swimnet::Result<()> {
    let all: Vec<_> = adapters().into_iter().map(|(_, s)| s).collect();
    let auto = choose(Choice::Hardware).map(|(_, s)| s.name);
    let gpu = choose(Choice::Any).map(|(_, s)| s.name);
    if a.json {
        let v = serde_json::json!({ "adapters": all, "auto": auto, "gpu": gpu, "cpu_threads": rayon::current_num_threads(), "cpu_point_sums": swimnet::kernel::sums::simd_path() });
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
    Ok(())
}

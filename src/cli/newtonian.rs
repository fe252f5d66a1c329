//! `swimnet newtonian`: the free swimmer alone (speed, body and motor rates, efficiency).

use std::path::PathBuf;

use swimnet::backend::cpu::CpuEvaluator;
use swimnet::config::LoadedConfig;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A TOML config (default: the built-in one, SPEC Table 1).
    pub config: Option<PathBuf>,
    /// Print JSON with keys speed_um_s, body_hz, motor_hz, efficiency, direction.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: Args) -> swimnet::Result<()> {
    let cfg = LoadedConfig::load(a.config.as_deref())?;
    swimnet::setup::resources::check_swimmer(
        &swimnet::setup::resources::Sizes::from_config(&cfg.config),
        &cfg.source,
    )?;
    let eval = CpuEvaluator::default();
    let t0 = std::time::Instant::now();
    let (model, _sol, m) = swimnet::setup::swimmer::newtonian(&cfg, &eval)?;
    if a.json {
        outln!("{}", serde_json::to_string(&m).expect("metrics serialize"));
    } else {
        outln!(
            "swimmer in a Newtonian fluid ({}; {} nodes, {} elements; {:.1} s)",
            cfg.source,
            model.nodes().len(),
            model.surface.mesh.elements.len(),
            t0.elapsed().as_secs_f64()
        );
        outln!("  speed                 {:.4} μm/s", m.speed_um_s);
        outln!(
            "  body rotation rate    {:.4} Hz (period {:.4} s)",
            m.body_hz,
            m.body_period_s
        );
        outln!("  motor rate (relative) {:.4} Hz", m.motor_hz);
        outln!("  efficiency            {:.5e}", m.efficiency);
        outln!(
            "  direction             ({:.5}, {:.5}, {:.5})",
            m.direction[0],
            m.direction[1],
            m.direction[2]
        );
    }
    Ok(())
}

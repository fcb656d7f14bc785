//! `flocktune stability`: the linear stability of both integrators.

use super::args::count;
use anyhow::{bail, Result};
use flocktune::input::GainSource;
use flocktune::limits::{MAX_AGENTS, MAX_DT, MAX_STABILITY_NEIGHBOURS, MAX_SUBSTEPS};
use flocktune::stability;

#[derive(clap::Args)]
pub(crate) struct StabilityArgs {
    /// Flock size whose Table I gains to analyse, with `--gains paper` [default: 115].
    #[arg(long, allow_negative_numbers = true, value_parser = count::<usize>(1, i64::from(MAX_AGENTS)))]
    agents: Option<usize>,
    /// `paper` or a gains file.
    #[arg(long, default_value = "paper")]
    gains: GainSource,
    /// Controller period dt.
    #[arg(long, default_value_t = 0.02, allow_hyphen_values = true)]
    dt: f64,
    /// Physics sub-steps of the symplectic integrator.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true, value_parser = count::<u32>(1, i64::from(MAX_SUBSTEPS)))]
    substeps: u32,
    /// Neighbours at full consensus weight in the dense-cluster mode.
    #[arg(long, default_value_t = 6, allow_negative_numbers = true, value_parser = count::<usize>(0, MAX_STABILITY_NEIGHBOURS as i64))]
    neighbours: usize,
}

pub(crate) fn stability_table(args: StabilityArgs) -> Result<()> {
    if !(args.dt.is_finite() && args.dt > 0.0 && args.dt <= MAX_DT) {
        bail!("--dt must be a positive finite number of at most {MAX_DT}");
    }
    let agents = match (&args.gains, args.agents) {
        (GainSource::File(path), Some(_)) => {
            bail!("--agents picks a Table I row; it has no effect with --gains {}", path.display())
        }
        (_, agents) => agents.unwrap_or(115),
    };
    let loaded = args.gains.load(agents)?;
    let params = loaded.params.map_or(flocktune_shared::FlockParams::PAPER, |p| *p.get());
    let modes = stability::modes(loaded.gains.get(), &params, args.dt, args.substeps, args.neighbours);
    println!("dt = {}, symplectic sub-steps = {}; stable when rho < 1", args.dt, args.substeps);
    println!(
        "{:<52} {:>10} {:>9} {:>11} {:>15}",
        "mode", "stiffness", "damping", "rho paper", "rho symplectic"
    );
    for m in modes {
        println!(
            "{:<52} {:>10.2} {:>9.2} {:>11.4} {:>15.4}",
            m.name, m.stiffness, m.damping, m.rho_paper, m.rho_symplectic
        );
    }
    Ok(())
}

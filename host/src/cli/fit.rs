//! `flocktune robot`: whether a real robot fits a scenario's scale, from
//! its figures in SI units (`flocktune::fit`).

use super::args::count;
use anyhow::{bail, Result};
use flocktune::fit::{self, RobotFigures, Verdict};
use flocktune::input::{GainSource, ScenarioSource};
use flocktune::limits::MAX_AGENTS;

#[derive(clap::Args)]
pub(crate) struct RobotCheckArgs {
    /// The control rate, Hz (one command per period).
    #[arg(long, value_name = "HZ", allow_hyphen_values = true)]
    rate: f64,
    /// Body radius, m.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    radius: f64,
    /// The spacing the robots are to keep, centre to centre, m (it sets
    /// the unit: the spacing over the scenario's lattice distance d).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    spacing: f64,
    /// Top speed, m/s [default: none].
    #[arg(long, value_name = "M/S", allow_hyphen_values = true)]
    max_speed: Option<f64>,
    /// Largest acceleration (traction, thrust or torque), m/s^2 [default: none].
    #[arg(long, value_name = "M/S^2", allow_hyphen_values = true)]
    max_accel: Option<f64>,
    /// The actuators' time constant (63 % of a step response), s [default: none].
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    lag: Option<f64>,
    /// Standard deviation of the sensed positions' noise per coordinate, m.
    #[arg(long, value_name = "M", default_value_t = 0.0, allow_hyphen_values = true)]
    position_noise: f64,
    /// Standard deviation of the sensed velocities' noise per coordinate, m/s.
    #[arg(long, value_name = "M/S", default_value_t = 0.0, allow_hyphen_values = true)]
    velocity_noise: f64,
    /// Time from sensing to actuation, s.
    #[arg(long, value_name = "S", default_value_t = 0.0, allow_hyphen_values = true)]
    latency: f64,
    /// Share of neighbours' messages lost per period, 0 to 1.
    #[arg(long, value_name = "SHARE", default_value_t = 0.0, allow_hyphen_values = true)]
    loss: f64,
    /// The scenario whose scale to fit: built-in name or TOML file.
    #[arg(long, default_value = "paper-free")]
    scenario: ScenarioSource,
    /// `paper` (the Table I row for --agents) or a gains file, whose modes are checked at the robot's period.
    #[arg(long, default_value = "paper")]
    gains: GainSource,
    /// Flock size whose Table I gains to check, with `--gains paper`.
    #[arg(long, default_value_t = 45, allow_negative_numbers = true, value_parser = count::<usize>(1, i64::from(MAX_AGENTS)))]
    agents: usize,
    /// Print the mapping and every condition as JSON.
    #[arg(long)]
    json: bool,
}

/// Prints the robot's mapping and each condition; fails when one does not hold.
pub(crate) fn robot_check(args: RobotCheckArgs) -> Result<()> {
    let scenario = args.scenario.load()?;
    let gains = args.gains.load(args.agents)?;
    let figures = RobotFigures {
        rate_hz: args.rate,
        radius_m: args.radius,
        spacing_m: args.spacing,
        max_speed_m_s: args.max_speed,
        max_accel_m_s2: args.max_accel,
        lag_s: args.lag,
        position_noise_m: args.position_noise,
        velocity_noise_m_s: args.velocity_noise,
        latency_s: args.latency,
        loss: args.loss,
    };
    let fit = fit::assess(&figures, &scenario, gains.gains.get())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&fit)?);
    } else {
        let m = &fit.mapping;
        println!(
            "1 unit = {:.4} m (a spacing of {} m is the lattice distance d = {} of `{}`), dt = {} s",
            m.unit_m, args.spacing, scenario.params.d, fit.scenario, m.dt
        );
        for f in &fit.findings {
            let verdict = match f.verdict {
                Verdict::Fits => "fits",
                Verdict::Caution => "caution",
                Verdict::DoesNotFit => "does not fit",
            };
            let check = serde_json::to_value(f.check)?;
            println!("  {verdict:<13} {:<8} {}", check.as_str().unwrap_or_default(), f.message);
        }
        println!("simulate, optimize and verify this robot with:\n  {}", m.flags());
    }
    let failed: Vec<_> = fit
        .findings
        .iter()
        .filter(|f| f.verdict == Verdict::DoesNotFit)
        .map(|f| {
            serde_json::to_value(f.check).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default()
        })
        .collect();
    if !failed.is_empty() {
        bail!("the scale of `{}` does not fit this robot: {}", fit.scenario, failed.join(", "));
    }
    Ok(())
}

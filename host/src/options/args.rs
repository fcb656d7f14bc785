//! Argument groups shared by several subcommands (and the Python package).

pub use super::parse::{count, seed};
use super::{Note, NoteLevel, OptionsError, SampledFlag};
use crate::input::{GainSource, ScenarioSource};
use crate::limits::{MAX_AGENTS, MAX_STEPS, MAX_SUBSTEPS, MAX_THREADS};
use crate::sim::Integrator;
use flocktune_firmware::TargetTerm;
use std::path::PathBuf;

/// `--integrator`: how a run is integrated.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum IntegratorArg {
    /// The paper's update: q += dt p + dt^2/2 u, p = (q_new - q) / dt.
    Paper,
    /// u held over dt, physics in semi-implicit Euler sub-steps.
    Symplectic,
    /// A real robot's motion: u held over dt, integrated exactly through
    /// the actuators' lag.
    Exact,
}

/// `--target-term`: the control law's target term.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum TargetTermArg {
    /// -c1t (q_i - q_t) - c2t (p_i - p_t), the paper's equation (4).
    Linear,
    /// -c1t sigma_1(q_i - q_t) - c2t (p_i - p_t), Olfati-Saber's bounded pull.
    Bounded,
}

/// How a run is integrated and judged; shared by `simulate`, `optimize` and `hil`.
#[derive(clap::Args)]
pub struct DynamicsArgs {
    /// Integrator [default: the update rule the gains were certified under,
    /// else paper for the paper's point robot and exact for any other].
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorArg>,
    /// Physics sub-steps per controller period, for --integrator symplectic [default: 10].
    #[arg(long, allow_negative_numbers = true, value_parser = count::<u32>(1, i64::from(MAX_SUBSTEPS)))]
    pub substeps: Option<u32>,
    /// Target term of the control law [default: the one the gains were certified under, else linear].
    #[arg(long, value_enum)]
    pub target_term: Option<TargetTermArg>,
    /// The robot's flags.
    #[command(flatten)]
    pub robot: super::robot::RobotArgs,
    /// The sensing disturbances' flags.
    #[command(flatten)]
    pub disturbance: super::robot::DisturbanceArgs,
    /// Run the on-board safety filter on every robot (needs --max-accel;
    /// docs/robot-model.md, rules S1-S4) [default: as the gain blob asks].
    #[arg(long)]
    pub safety_filter: bool,
    /// Run no safety filter, even where the gain blob asks for one.
    #[arg(long, conflicts_with_all = ["safety_filter", "safety_margin", "safety_gamma"])]
    pub no_safety_filter: bool,
    /// Distance the safety filter keeps beyond contact [default: the gain blob's, else 0.2].
    #[arg(long, allow_hyphen_values = true)]
    pub safety_margin: Option<f32>,
    /// The safety filter's barrier gain gamma [default: the gain blob's, else 1].
    #[arg(long, allow_hyphen_values = true)]
    pub safety_gamma: Option<f32>,
    /// Which barriers the safety filter imposes: `continuous` (rules S1-S4)
    /// or `sampled` (rules S5-S13, derived for the run's period, update
    /// rule, robot lag and sensing disturbances) [default: the gain blob's,
    /// else continuous].
    #[arg(long, value_enum)]
    pub barriers: Option<BarriersArg>,
    /// With sampled barriers: count on no neighbour to run the filter
    /// (rule S11): each robot takes the whole of each pair's constraint
    /// against neighbours that may brake to rest within max-accel or pull
    /// towards it at up to this acceleration (0: neighbours that brake or
    /// coast; below max-accel / sqrt(3)) [default: the gain blob's, else
    /// neighbours share it].
    #[arg(long, allow_hyphen_values = true, value_name = "ACCEL", conflicts_with = "braking_check")]
    pub uncooperative_neighbours: Option<f32>,
    /// With sampled barriers under the exact motion: take a command only if,
    /// whatever a neighbour commands over the coming period, both robots
    /// braking to rest from the next sample on stay apart, else brake to
    /// rest (rule S14: a fallback safe by design with any number of
    /// neighbours, all running it) [default: as the gain blob's].
    #[arg(long)]
    pub braking_check: bool,
    /// With --braking-check: every robot sends the acceleration its
    /// actuators apply with its state, and the check bounds a neighbour
    /// from the velocity it settles at as sent (rule S15) [default: as the
    /// gain blob's].
    #[arg(long, requires = "braking_check")]
    pub send_accelerations: bool,
    /// With sampled barriers: keep each robot's speed one it can stop
    /// from within its sensing range (rule S12: r, or r' with obstacles),
    /// so that what it cannot yet sense (a robot at rest, an obstacle) is
    /// never first seen inside its braking distance [default: as the gain
    /// blob keeps it].
    #[arg(long)]
    pub keep_within_sight: bool,
    /// How random starts are drawn: `uniform` in the spawn box (the paper's;
    /// bodies may start in contact) or `apart` (no two bodies closer than
    /// twice the robot radius) [default: the scenario's `[spawn] apart`,
    /// else uniform; optimize: apart, unless --paper].
    #[arg(long, value_enum)]
    pub start: Option<StartArg>,
}

/// The barriers a run's filter imposes ([`DynamicsArgs::barrier_choice`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarrierChoice {
    /// The barriers.
    pub barriers: crate::sim::Barriers,
    /// What the barriers count on neighbours doing.
    pub cooperation: crate::sim::Cooperation,
    sight: Sight,
}

/// What distance sampled barriers keep each robot's speed within (rule S12).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Sight {
    /// Not kept.
    None,
    /// The run's own sensing range (`--keep-within-sight`).
    SensingRange,
    /// The gain blob's.
    Distance(f32),
}

impl BarrierChoice {
    /// Sets `spec`'s barriers, cooperation and sight.
    pub fn apply(&self, spec: &mut crate::sim::RunSpec) {
        spec.barriers = self.barriers;
        spec.cooperation = self.cooperation;
        spec.sight = match self.sight {
            Sight::None => None,
            Sight::SensingRange => Some(spec.sensing_range()),
            Sight::Distance(d) => Some(d),
        };
    }

    /// Whether the run keeps speeds within its own sensing range.
    pub fn keeps_within_sight(&self) -> bool {
        self.sight == Sight::SensingRange
    }
}

/// `--barriers`: which barriers the safety filter imposes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BarriersArg {
    /// Continuous-time barriers on exact states (rules S1-S4).
    Continuous,
    /// Barriers held at the next sample in the run's world (rules S5-S9).
    Sampled,
}

impl BarriersArg {
    /// The run's barriers.
    pub const fn get(self) -> crate::sim::Barriers {
        match self {
            Self::Continuous => crate::sim::Barriers::Continuous,
            Self::Sampled => crate::sim::Barriers::Sampled,
        }
    }
}

/// `--start`: how random starts are drawn.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum StartArg {
    /// Uniform in the spawn box (the paper's).
    Uniform,
    /// Uniform, each body redrawn until it touches none placed before it.
    Apart,
}

impl DynamicsArgs {
    /// The integrator, `default` where no flag names one; `--substeps`
    /// only goes with the symplectic one.
    pub fn integrator(&self, default: Integrator) -> Result<Integrator, OptionsError> {
        match (self.integrator, self.substeps) {
            (None, None) => Ok(default),
            (None, Some(s)) => match default {
                Integrator::Symplectic { .. } => Ok(Integrator::Symplectic { substeps: s }),
                _ => Err(OptionsError::SubstepsWithout { integrator: default, named: false }),
            },
            (Some(IntegratorArg::Paper), None) => Ok(Integrator::Paper),
            (Some(IntegratorArg::Paper), Some(_)) => {
                Err(OptionsError::SubstepsWithout { integrator: Integrator::Paper, named: true })
            }
            (Some(IntegratorArg::Exact), None) => Ok(Integrator::Exact),
            (Some(IntegratorArg::Exact), Some(_)) => {
                Err(OptionsError::SubstepsWithout { integrator: Integrator::Exact, named: true })
            }
            // The default's own sub-steps where it is symplectic (a blob's certificate).
            (Some(IntegratorArg::Symplectic), s) => Ok(Integrator::Symplectic {
                substeps: s.unwrap_or(match default {
                    Integrator::Symplectic { substeps } => substeps,
                    _ => 10,
                }),
            }),
        }
    }

    /// The barriers a run's filter imposes, the flags over the gain blob's
    /// sampled world `made_for` (none: the blob's filter, if any, runs the
    /// continuous barriers); refuses `--uncooperative-neighbours` and
    /// `--keep-within-sight` without sampled barriers.
    pub fn barrier_choice(
        &self,
        made_for: Option<&flocktune_shared::barriers::World>,
    ) -> Result<BarrierChoice, OptionsError> {
        use crate::sim::{Barriers, Cooperation};
        let barriers = match (self.barriers, made_for) {
            (Some(b), _) => b.get(),
            (None, Some(_)) => Barriers::Sampled,
            (None, None) => Barriers::Continuous,
        };
        if barriers != Barriers::Sampled {
            if self.uncooperative_neighbours.is_some() {
                return Err(OptionsError::NeedsSampledBarriers(SampledFlag::UncooperativeNeighbours));
            }
            if self.keep_within_sight {
                return Err(OptionsError::NeedsSampledBarriers(SampledFlag::KeepWithinSight));
            }
            if self.braking_check {
                return Err(OptionsError::NeedsSampledBarriers(SampledFlag::BrakingCheck));
            }
            return Ok(BarrierChoice { barriers, cooperation: Cooperation::Shared, sight: Sight::None });
        }
        let cooperation = match (self.uncooperative_neighbours, made_for) {
            // The motion is checked with the run (SafetyError::BrakingMotion).
            _ if self.send_accelerations => Cooperation::BrakingWithAccelerations,
            // --braking-check keeps a blob's own check with accelerations sent.
            (_, Some(w)) if self.braking_check && w.cooperation.sends_accelerations() => w.cooperation,
            _ if self.braking_check => Cooperation::Braking,
            // The bound is checked with the run (SafetyError::NeighbourAccel).
            (Some(neighbour_accel), _) => Cooperation::Alone { neighbour_accel },
            (None, Some(w)) => w.cooperation,
            (None, None) => Cooperation::Shared,
        };
        let sight = match (self.keep_within_sight, made_for.and_then(|w| w.sight)) {
            (true, _) => Sight::SensingRange,
            (false, Some(d)) => Sight::Distance(d),
            (false, None) => Sight::None,
        };
        Ok(BarrierChoice { barriers, cooperation, sight })
    }

    /// The safety filter's settings, if it runs (checked with the run):
    /// `--safety-filter` or a margin or gamma turns it on over `default`'s
    /// (the gain blob's; else the defaults), `--no-safety-filter` off.
    pub fn safety(
        &self,
        default: Option<flocktune_shared::SafetySettings>,
    ) -> Option<flocktune_shared::SafetySettings> {
        if self.no_safety_filter {
            return None;
        }
        let on = self.safety_filter || self.safety_margin.is_some() || self.safety_gamma.is_some();
        let base = match default {
            Some(d) => d,
            None if on => flocktune_shared::SafetySettings::DEFAULT,
            None => return None,
        };
        Some(flocktune_shared::SafetySettings {
            margin: self.safety_margin.unwrap_or(base.margin),
            gamma: self.safety_gamma.unwrap_or(base.gamma),
        })
    }

    /// The scenario with the start rule the flags ask for.
    pub fn with_start(
        &self,
        mut scenario: flocktune_shared::scenario::Scenario,
    ) -> flocktune_shared::scenario::Scenario {
        match self.start {
            Some(StartArg::Uniform) => scenario.spawn.apart = false,
            Some(StartArg::Apart) => scenario.spawn.apart = true,
            None => {}
        }
        scenario
    }

    /// The target term, `default` where no flag names one.
    pub fn target_term(&self, default: TargetTerm) -> TargetTerm {
        match self.target_term {
            None => default,
            Some(TargetTermArg::Linear) => TargetTerm::Linear,
            Some(TargetTermArg::Bounded) => TargetTerm::Bounded,
        }
    }
}

/// What one run is: shared by `simulate` and `hil`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Built-in scenario (paper-free, paper-obstacles) or a TOML scenario
    /// file [default: the gain blob's scenario where it is built in, else
    /// paper-free].
    #[arg(long)]
    pub scenario: Option<ScenarioSource>,
    /// Flock size n [default: the scenario's, or the rows of --initial-positions].
    #[arg(long, allow_negative_numbers = true, value_parser = count::<usize>(1, i64::from(MAX_AGENTS)))]
    pub agents: Option<usize>,
    /// Seed of the random start positions and of the sensing disturbances (verify: of its trials) [default: 1].
    #[arg(long, allow_negative_numbers = true, value_parser = seed(), conflicts_with = "initial_positions")]
    pub seed: Option<u64>,
    /// Iterations Kd [default: the scenario's].
    #[arg(long, allow_negative_numbers = true, value_parser = count::<u32>(1, i64::from(MAX_STEPS)))]
    pub steps: Option<u32>,
    /// Controller period dt [default: the scenario's].
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// `paper` (the Table I row for the flock size), a gain blob, or a TOML
    /// gains file [default: paper; hil: the gains in its image].
    #[arg(long)]
    pub gains: Option<GainSource>,
    /// CSV of start positions, one `x,y` (or `x,y,z`) line per robot.
    #[arg(long)]
    pub initial_positions: Option<PathBuf>,
    /// How the run is integrated and judged.
    #[command(flatten)]
    pub dynamics: DynamicsArgs,
    /// Worker threads [default: one per core]; results do not depend on it.
    #[arg(long, allow_negative_numbers = true, value_parser = count::<usize>(1, MAX_THREADS as i64))]
    pub threads: Option<usize>,
    /// The share of the robots (0 to 1) that die, each at a random step:
    /// they brake to a stop within their limit and stay (rule F1).
    #[arg(long, value_name = "SHARE", default_value_t = 0.0, allow_hyphen_values = true)]
    pub dying: f64,
    /// Dead robots stop broadcasting: their neighbours no longer sense them (rule F2).
    #[arg(long)]
    pub silent: bool,
    /// The share of the robots (0 to 1) that run no safety filter (rule F3).
    #[arg(long, value_name = "SHARE", default_value_t = 0.0, allow_hyphen_values = true)]
    pub unfiltered: f64,
}

impl RunArgs {
    /// The files the run reads: its scenario, gains and start positions
    /// (an output folder may not hold them).
    pub fn input_files(&self) -> Vec<PathBuf> {
        let scenario = match &self.scenario {
            Some(ScenarioSource::File(p)) => Some(p.clone()),
            _ => None,
        };
        let gains = match &self.gains {
            Some(GainSource::File(p)) => Some(p.clone()),
            _ => None,
        };
        [scenario, gains, self.initial_positions.clone()].into_iter().flatten().collect()
    }

    /// The gains given, else the paper's.
    pub fn gain_source(&self) -> GainSource {
        self.gains.clone().unwrap_or(GainSource::Paper)
    }
}

/// Where a run's folder goes; shared by `simulate` and `hil`.
#[derive(clap::Args)]
pub struct OutArgs {
    /// Write summary.json, scenario.json, metrics.csv, trajectories.csv, the
    /// figures (PNG and SVG) and report.md into this folder (built beside
    /// it and moved into place when complete).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write every K-th step (and the last) to metrics.csv and trajectories.csv [default: 1].
    #[arg(long, requires = "out", allow_negative_numbers = true, value_parser = count::<u32>(1, i64::from(crate::limits::MAX_RECORD_EVERY)))]
    pub record_every: Option<u32>,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Also draw the run as an animated GIF (run.gif in --out; slower).
    #[arg(long, requires = "out")]
    pub gif: bool,
}

/// `threads`, or one per core.
fn threads_or_cores(threads: Option<usize>) -> usize {
    threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
}

/// A pool of `threads` workers (default: one per core) for one run.
pub fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool, OptionsError> {
    let n = threads_or_cores(threads);
    rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(OptionsError::Threads)
}

/// A pool of `threads` workers (default: one per core) for runs like
/// `spec`, fewer if the runs' delayed states would together exceed
/// [`crate::limits::MAX_DELAYED_STATES`] (results do not depend on it),
/// with a note saying so.
pub fn pool_for(
    spec: &crate::sim::RunSpec,
    threads: Option<usize>,
) -> Result<(rayon::ThreadPool, Option<Note>), OptionsError> {
    let wanted = threads_or_cores(threads);
    let delay = u64::from(spec.disturbance.delay);
    let per_run = if delay > 0 { (delay + 1) * spec.agents as u64 } else { 0 };
    let fits = crate::limits::MAX_DELAYED_STATES.checked_div(per_run).map_or(wanted, |k| k.max(1) as usize);
    let n = wanted.min(fits);
    let note = (n < wanted).then(|| Note {
        level: NoteLevel::Note,
        text: format!("{n} worker threads, not {wanted}: each run keeps {per_run} delayed robot states"),
    });
    Ok((pool(Some(n))?, note))
}

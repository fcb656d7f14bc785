//! The run `simulate`, `verify` and `hil` perform for their arguments,
//! validated: with a gain blob, in the conditions it was made and
//! certified for unless a flag overrides one (rule V5), each override
//! named in a note.

use super::args::RunArgs;
use super::{Note, NoteLevel, OptionsError};
use crate::input::positions::load_positions;
use crate::input::ScenarioSource;
use crate::sim::{Integrator, RunSpec};
use crate::verify::made_for::{integrator_of, target_term_of, MadeFor};
use flocktune_firmware::TargetTerm;
use flocktune_shared::conditions::StartRule;
use flocktune_shared::scenario::Scenario;

/// A validated run, and what it departs from.
#[derive(Clone, Debug)]
pub struct BuiltSpec {
    /// The run.
    pub spec: RunSpec,
    /// Where it departs from what stored gains were made for, or from the
    /// scenario named, in the order found.
    pub notes: Vec<Note>,
}

/// Collects notes.
#[derive(Default)]
struct Notes(Vec<Note>);

impl Notes {
    fn note(&mut self, text: String) {
        self.0.push(Note { level: NoteLevel::Note, text });
    }
    fn warn(&mut self, text: String) {
        self.0.push(Note { level: NoteLevel::Warning, text });
    }
}

/// The validated run for `args`, with notes where the run departs from
/// what stored gains were made for.
pub fn build_spec(args: &RunArgs) -> Result<BuiltSpec, OptionsError> {
    let mut notes = Notes::default();
    let loaded = args.gain_source().load_stored()?;
    let made_for = loaded.as_ref().and_then(|l| l.blob.as_ref()).map(MadeFor::of);
    let certified = made_for.as_ref().and_then(|m| m.certified.as_ref());
    // The sampled world of a blob's filter, where its barriers are sampled:
    // its period, update rule and disturbances are the certificate's.
    let world = made_for.as_ref().and_then(|m| m.world);
    let (source, scenario_said) = scenario_source(args, made_for.as_ref(), &mut notes);
    let mut scenario = source.load()?;
    // The scenario as its source states it, before the gains' own conditions.
    let own = scenario.clone();
    if let Some(c) = &certified {
        scenario.spawn.apart = c.conditions.start == StartRule::Apart;
    }
    let scenario = args.dynamics.with_start(scenario);
    let dimension = usize::from(scenario.dimension);
    let initial_positions =
        args.initial_positions.as_deref().map(|p| load_positions(p, dimension)).transpose()?;
    let agents = match (args.agents, &initial_positions, &made_for) {
        (Some(n), _, _) => n,
        (None, Some(rows), _) => rows.len(),
        (None, None, Some(m)) => m.agents as usize,
        (None, None, None) => scenario.agents as usize,
    };
    let loaded = match loaded {
        Some(l) => l,
        None => args.gain_source().load(agents)?,
    };
    let params = match loaded.params {
        Some(stored) => {
            if stored.get() != &scenario.params {
                notes.note("using the flocking parameters stored with the gains, not the scenario's".into());
            }
            stored
        }
        None => scenario.params.validate().map_err(OptionsError::Params)?,
    };
    // The robot: the flags over the one the blob was made for, else a
    // scenario's own `[robot]`, else the paper's.
    let robot_base = match (loaded.robot, scenario.robot) {
        // A scenario's own robot replaced is named with the rest (say_replaced).
        (Some(stored), _) => *stored.get(),
        _ => scenario.robot(),
    };
    let dt = match (args.dt, &certified) {
        (Some(dt), _) => dt,
        // The scenario's own period where it is the certificate's (an f32
        // widened back would not be), else the certificate's.
        (None, Some(c)) if scenario.dt as f32 == c.conditions.dt => scenario.dt,
        (None, Some(c)) => crate::sim::spec::widen(c.conditions.dt),
        (None, None) => match &world {
            Some(w) if scenario.dt as f32 != w.dt => crate::sim::spec::widen(w.dt),
            _ => scenario.dt,
        },
    };
    let robot = args.dynamics.robot.model(robot_base)?;
    let update = certified.map(|c| c.conditions.update).or(world.map(|w| w.update));
    let integrator = args
        .dynamics
        .integrator(update.map_or_else(|| Integrator::default_for(robot.get()), integrator_of))?;
    let target_term = args
        .dynamics
        .target_term(certified.map_or(TargetTerm::Linear, |c| target_term_of(c.conditions.target)));
    let disturbance_base =
        certified.map(|c| c.disturbance).or(world.map(|w| w.disturbance)).unwrap_or(scenario.disturbance);
    let barriers = args.dynamics.barrier_choice(world.as_ref())?;
    let mut spec = RunSpec {
        steps: args.steps.or(certified.and_then(|c| c.steps_on(&scenario.name))).unwrap_or(scenario.steps),
        dt,
        integrator,
        target_term,
        seed: args.seed.unwrap_or(1),
        initial_positions,
        robot,
        disturbance: args.dynamics.disturbance.model(disturbance_base)?,
        safety: args.dynamics.safety(made_for.as_ref().and_then(|m| m.safety)),
        faults: crate::sim::faults::Faults {
            dying: args.dying,
            silent: args.silent,
            unfiltered: args.unfiltered,
        },
        ..RunSpec::new(scenario, params, loaded.gains, agents)
    };
    barriers.apply(&mut spec);
    check_barrier_flags(&args.dynamics, &spec)?;
    let spec = check_and_say(args, spec, made_for.as_ref(), &own, scenario_said, &mut notes)?;
    Ok(BuiltSpec { spec, notes: notes.0 })
}

/// Refuses the sampled barriers' flags where no safety filter runs.
fn check_barrier_flags(d: &super::args::DynamicsArgs, spec: &RunSpec) -> Result<(), OptionsError> {
    if spec.safety.is_none()
        && (d.uncooperative_neighbours.is_some() || d.keep_within_sight || d.braking_check)
    {
        return Err(OptionsError::NeedsSafetyFilter { barriers: false });
    }
    if d.barriers == Some(super::args::BarriersArg::Sampled) && spec.safety.is_none() {
        return Err(OptionsError::NeedsSafetyFilter { barriers: true });
    }
    Ok(())
}

/// Notes each value of a scenario the user named that the gains' own
/// conditions (or a flag) replaced in `spec` (rule V5).
fn say_replaced(own: &Scenario, spec: &RunSpec, notes: &mut Notes) {
    let mut replaced = Vec::new();
    let mut differ = |what: &str, scenario: String, runs: String| {
        if scenario != runs {
            replaced.push(format!("{what} {runs} (the scenario's: {scenario})"));
        }
    };
    differ("robots", own.agents.to_string(), spec.agents.to_string());
    differ("steps", own.steps.to_string(), spec.steps.to_string());
    differ("dt", own.dt.to_string(), spec.dt.to_string());
    let start = |apart: bool| if apart { "apart" } else { "uniform" }.to_owned();
    differ("start", start(own.spawn.apart), start(spec.scenario.spawn.apart));
    differ("disturbance", format!("{:?}", own.disturbance), format!("{:?}", spec.disturbance));
    if let Some(robot) = own.robot {
        differ("robot", format!("{robot:?}"), format!("{:?}", spec.robot.get()));
    }
    if !replaced.is_empty() {
        notes.note(format!(
            "the run takes the gains' own conditions (or the flags') over the scenario's: {} \
             (--agents, --steps, --dt, --start, the robot and disturbance flags set them)",
            replaced.join("; ")
        ));
    }
}

/// Notes each way `spec` departs from what its blob was made for; a
/// scenario the certificate does not cover is a warning.
fn say_departures(made_for: &MadeFor, spec: &RunSpec, scenario_said: bool, notes: &mut Notes) {
    let mut departures = made_for.departures(spec);
    if scenario_said {
        departures.retain(|d| d.what != "scenario");
    }
    if let Some(c) = &made_for.certified {
        match c.on(&spec.scenario.name) {
            None => notes.warn(format!(
                "the gains' certificate covers {} only, and this run is on `{}`",
                c.names(),
                spec.scenario.name
            )),
            Some(covered) if spec.scenario.facts() != covered.facts => notes.warn(format!(
                "this scenario is named `{}` like the one the gains' certificate covers, but its \
                 steps, dt or obstacles differ: the certificate does not cover it",
                spec.scenario.name
            )),
            Some(_) => {}
        }
    }
    if departures.is_empty() {
        return;
    }
    let what = if made_for.certified.is_some() { "made and certified for" } else { "made for" };
    let list: Vec<String> = departures.iter().map(ToString::to_string).collect();
    notes.note(format!("the run departs from what the gains were {what}: {}", list.join("; ")));
}

/// The scenario to run: the flag, else the blob's where it is built in
/// (else paper-free, noted: then `true`).
fn scenario_source(args: &RunArgs, made_for: Option<&MadeFor>, notes: &mut Notes) -> (ScenarioSource, bool) {
    match (&args.scenario, made_for) {
        (Some(s), _) => (s.clone(), false),
        (None, Some(m)) if Scenario::builtin(&m.scenario).is_some() => {
            (ScenarioSource::parse(&m.scenario), false)
        }
        (None, Some(m)) => {
            notes.note(format!(
                "the gains were made for scenario `{}`, which is no built-in: running paper-free \
                 (--scenario FILE runs theirs)",
                m.scenario
            ));
            (ScenarioSource::parse("paper-free"), true)
        }
        (None, None) => (ScenarioSource::parse("paper-free"), false),
    }
}

/// `spec` checked, with what it departs from noted: its blob's
/// own conditions (`made_for`), a named scenario's values replaced
/// (`own`), and fault shares that fail no robot.
fn check_and_say(
    args: &RunArgs,
    spec: RunSpec,
    made_for: Option<&MadeFor>,
    own: &Scenario,
    scenario_said: bool,
    notes: &mut Notes,
) -> Result<RunSpec, OptionsError> {
    let from_blob = spec.safety.is_some() && !args.dynamics.safety_filter;
    if let Err(e) = spec.check() {
        return Err(if from_blob { OptionsError::FilterOfBlob(e) } else { OptionsError::Spec(e) });
    }
    for (flag, share) in [("--dying", args.dying), ("--unfiltered", args.unfiltered)] {
        if share > 0.0 && (share * spec.agents as f64).round() == 0.0 {
            notes.warn(format!("{flag} {share} of {} robots rounds to none: no robot fails", spec.agents));
        }
    }
    if let Some(m) = made_for {
        say_departures(m, &spec, scenario_said, notes);
        if args.scenario.is_some() {
            say_replaced(own, &spec, notes);
        }
    }
    Ok(spec)
}

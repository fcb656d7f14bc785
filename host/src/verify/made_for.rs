//! What a gain blob was made and certified for, the conditions `verify`,
//! `simulate` and `hil` run it in unless a flag says otherwise, and how a
//! run departs from them (rule V5 of `docs/equations.md`): the flock size,
//! scenario, robot and safety filter its record names, and, where a
//! certificate binds the gains, the steps, controller period, update rule,
//! target term, start rule and disturbances of its trials.

use crate::sim::{Integrator, RunSpec};
use flocktune_firmware::deploy::blob::ValidBlob;
use flocktune_firmware::TargetTerm;
use flocktune_shared::barriers::{Cooperation, World};
use flocktune_shared::certificate::ScenarioFacts;
use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions, UpdateRule};
use flocktune_shared::robot::Disturbance;
use flocktune_shared::{RobotModel, SafetySettings};
use std::fmt;

/// The integrator an update rule names.
pub const fn integrator_of(rule: UpdateRule) -> Integrator {
    match rule {
        UpdateRule::Paper => Integrator::Paper,
        UpdateRule::Symplectic(substeps) => Integrator::Symplectic { substeps },
        UpdateRule::Exact => Integrator::Exact,
    }
}

/// The target term a certificate's target pull names.
pub const fn target_term_of(pull: TargetPull) -> TargetTerm {
    match pull {
        TargetPull::Linear => TargetTerm::Linear,
        TargetPull::Bounded => TargetTerm::Bounded,
    }
}

/// One scenario a certificate covers, as its trials ran on it.
#[derive(Clone, Debug, PartialEq)]
pub struct Covered {
    /// The scenario's name.
    pub name: String,
    /// What the scenario was: its steps, dt and obstacles.
    pub facts: ScenarioFacts,
    /// Steps per trial.
    pub steps: u32,
}

/// What a certificate's trials ran under.
#[derive(Clone, Debug, PartialEq)]
pub struct CertifiedUnder {
    /// Controller period, update rule, target term and start rule.
    pub conditions: TrialConditions,
    /// The sensing disturbances.
    pub disturbance: Disturbance,
    /// The scenarios it covers, the gains' own first.
    pub covered: Vec<Covered>,
}

impl CertifiedUnder {
    /// The covered scenario named `name`, if there is one.
    pub fn on(&self, name: &str) -> Option<&Covered> {
        self.covered.iter().find(|c| c.name == name)
    }

    /// The steps per trial on the scenario named `name`, or on the gains'
    /// own where it covers none of that name.
    pub fn steps_on(&self, name: &str) -> Option<u32> {
        self.on(name).or(self.covered.first()).map(|c| c.steps)
    }

    /// The covered scenarios' names, for a sentence (scenario `a`,
    /// scenarios `a` and `b`).
    pub fn names(&self) -> String {
        let noun = if self.covered.len() == 1 { "scenario" } else { "scenarios" };
        format!("{noun} {}", quoted_names(self.covered.iter().map(|c| c.name.as_str())))
    }
}

/// Scenario names for a sentence: `a` and `b`.
pub fn quoted_names<'a>(names: impl IntoIterator<Item = &'a str>) -> String {
    let quoted: Vec<String> = names.into_iter().map(|n| format!("`{n}`")).collect();
    quoted.join(" and ")
}

/// What a blob was made, and where a certificate binds its gains
/// certified, for.
#[derive(Clone, Debug, PartialEq)]
pub struct MadeFor {
    /// Flock size.
    pub agents: u32,
    /// Dimension.
    pub dimension: u8,
    /// The scenario's name.
    pub scenario: String,
    /// The robot (none for a version-1 blob, which names none).
    pub robot: Option<RobotModel>,
    /// The safety filter's settings, if the robots run it.
    pub safety: Option<SafetySettings>,
    /// The sampled world its barriers are derived for, if they are sampled.
    pub world: Option<World>,
    /// The trials of the certificate that binds the gains, if one does.
    pub certified: Option<CertifiedUnder>,
}

impl MadeFor {
    /// What `blob` was made for.
    pub fn of(blob: &ValidBlob) -> Self {
        let r = blob.record();
        Self {
            agents: r.agents,
            dimension: r.dimension,
            scenario: r.scenario.as_str().to_owned(),
            robot: (blob.version() >= 2).then_some(r.robot),
            safety: r.safety,
            world: r.world,
            certified: blob.verification().certificate().map(|c| CertifiedUnder {
                conditions: c.conditions,
                disturbance: c.disturbance,
                covered: c
                    .scenarios
                    .iter()
                    .map(|s| Covered {
                        name: s.scenario.as_str().to_owned(),
                        facts: s.scenario_facts,
                        steps: s.steps,
                    })
                    .collect(),
            }),
        }
    }

    /// Every way `spec` departs from what the blob was made for, in a fixed
    /// order: flock size, scenario (one its certificate does not cover, or
    /// another than the record's where none binds it), steps, dt, update
    /// rule, target term, start rule, robot, disturbances, safety filter,
    /// barriers. Empty: the run is the blob's own.
    pub fn departures(&self, spec: &RunSpec) -> Vec<Departure> {
        let mut out = Vec::new();
        let mut differ = |what, made_for: String, runs: String| {
            if made_for != runs {
                out.push(Departure { what, made_for, runs });
            }
        };
        differ("robots", self.agents.to_string(), spec.agents.to_string());
        differ("dimension", format!("{}-D", self.dimension), format!("{}-D", spec.scenario.dimension));
        let name = spec.scenario.name.as_str();
        match &self.certified {
            Some(c) if c.on(name).is_none() => {
                let names: Vec<&str> = c.covered.iter().map(|c| c.name.as_str()).collect();
                differ("scenario", names.join(" and "), name.to_owned());
            }
            Some(_) => {}
            None => differ("scenario", self.scenario.clone(), name.to_owned()),
        }
        if let Some(c) = &self.certified {
            let run = super::conditions_of(spec);
            if let Some(steps) = c.steps_on(name) {
                differ("steps", steps.to_string(), spec.steps.to_string());
            }
            differ("dt", c.conditions.dt.to_string(), run.dt.to_string());
            differ("update", update_name(c.conditions.update), update_name(run.update));
            differ("target term", pull_name(c.conditions.target), pull_name(run.target));
            differ("start", start_name(c.conditions.start), start_name(run.start));
            differ("disturbance", disturbance_words(&c.disturbance), disturbance_words(&spec.disturbance));
        }
        if let Some(robot) = &self.robot {
            differ("robot", robot_words(robot), robot_words(spec.robot.get()));
        }
        if let (None, Some(w)) = (&self.certified, &self.world) {
            // An uncertified blob's world names the period, update rule
            // and disturbances its barriers are derived for.
            let run = super::conditions_of(spec);
            differ("dt", w.dt.to_string(), run.dt.to_string());
            differ("update", update_name(w.update), update_name(run.update));
            differ("disturbance", disturbance_words(&w.disturbance), disturbance_words(&spec.disturbance));
        }
        differ("safety filter", safety_words(self.safety), safety_words(spec.safety));
        if self.safety.is_some() && spec.safety.is_some() {
            differ("barriers", barrier_words(self.world.as_ref()), barrier_words(spec.world().as_ref()));
        }
        out
    }
}

/// One way a run departs from what a blob was made for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Departure {
    /// What differs.
    pub what: &'static str,
    /// The blob's.
    pub made_for: String,
    /// The run's.
    pub runs: String,
}

impl fmt::Display for Departure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {} (the blob's: {})", self.what, self.runs, self.made_for)
    }
}

/// The barriers a filter imposes, as `departures` names them.
pub fn barrier_words(world: Option<&World>) -> String {
    let Some(w) = world else { return "continuous".to_owned() };
    let mut s = "sampled".to_owned();
    match w.cooperation {
        Cooperation::Alone { neighbour_accel } => {
            s += &format!(", neighbours not counted on (pull up to {neighbour_accel})")
        }
        Cooperation::Braking => s += ", braking check",
        Cooperation::BrakingWithAccelerations => s += ", braking check, accelerations sent",
        _ => {}
    }
    if let Some(sight) = w.sight {
        s += &format!(", kept within sight {sight}");
    }
    s
}

fn update_name(u: UpdateRule) -> String {
    match u {
        UpdateRule::Paper => "paper".to_owned(),
        UpdateRule::Symplectic(n) => format!("symplectic/{n}"),
        UpdateRule::Exact => "exact".to_owned(),
    }
}

fn pull_name(t: TargetPull) -> String {
    match t {
        TargetPull::Linear => "linear",
        TargetPull::Bounded => "bounded",
    }
    .to_owned()
}

fn start_name(s: StartRule) -> String {
    match s {
        StartRule::Uniform => "uniform",
        StartRule::Apart => "apart",
    }
    .to_owned()
}

fn limit(v: Option<f32>) -> String {
    v.map_or_else(|| "none".to_owned(), |v| v.to_string())
}

fn robot_words(r: &RobotModel) -> String {
    format!(
        "radius {} max-speed {} max-accel {} actuator-lag {}",
        r.radius,
        limit(r.max_speed),
        limit(r.max_accel),
        limit(r.actuator_lag)
    )
}

fn disturbance_words(d: &Disturbance) -> String {
    format!("noise {}/{} delay {} loss {}", d.position_noise, d.velocity_noise, d.delay, d.loss)
}

fn safety_words(s: Option<SafetySettings>) -> String {
    s.map_or_else(|| "off".to_owned(), |s| format!("margin {} gamma {}", s.margin, s.gamma))
}

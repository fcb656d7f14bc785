//! A certificate checked against the evidence it claims: its trials run
//! again on each scenario it covers, from what it records (per scenario
//! the seed, trials and steps; the trial conditions and disturbances, and
//! the record's gains, flock, robot and safety filter), and what they
//! find compared with what it says, bit for bit (the runs are
//! deterministic). The subject digest
//! binds a certificate to its gains but anyone can compute it; only the
//! trials themselves tell an honest certificate from a made-up one.

use super::{conditions_of, verify, VerifyError, VerifySummary};
use crate::sim::RunSpec;
use flocktune_shared::certificate::ScenarioTrials;
use flocktune_shared::conditions::StartRule;
use flocktune_shared::scenario::Scenario;
use flocktune_shared::GainRecord;
use std::fmt;

/// What the trials found that the certificate does not say.
#[derive(Clone, Debug, PartialEq)]
pub struct Discrepancy {
    /// The covered scenario whose trials differ.
    pub scenario: String,
    /// The certificate's field.
    pub field: &'static str,
    /// What it records.
    pub recorded: String,
    /// What its trials give.
    pub found: String,
}

/// Why a certificate could not be replayed, or what replaying it found.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ReplayError {
    /// The blob carries no certificate.
    NoCertificate,
    /// A scenario given is not the certificate's (its name or facts
    /// differ), or not one for each scenario it covers.
    OtherScenario,
    /// The certificate's controller period, stored in f32, does not give
    /// back the period its trials ran at, so they cannot be run again exactly.
    InexactPeriod(f32),
    /// The record or the run it describes is invalid.
    Invalid(String),
    /// The trials could not run.
    Verify(VerifyError),
    /// The trials ran and do not give what the certificate says.
    Differs(Vec<Discrepancy>),
}

impl fmt::Display for ReplayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoCertificate => f.write_str("the blob carries no certificate to replay"),
            Self::OtherScenario => {
                f.write_str("the scenarios given are not the certificate's (a name, steps, dt or obstacles differ)")
            }
            Self::InexactPeriod(dt) => write!(
                f,
                "the certificate's dt {dt} (stored in f32) does not give back the period its trials ran at exactly"
            ),
            Self::Invalid(why) => write!(f, "the certificate describes no run: {why}"),
            Self::Verify(e) => write!(f, "its trials could not run: {e}"),
            Self::Differs(d) => {
                f.write_str("its trials do not give what the certificate says:")?;
                for x in d {
                    write!(f, " on {}, {} recorded {}, its trials give {};", x.scenario, x.field, x.recorded, x.found)?;
                }
                f.write_str(" the certificate was not made by these trials")
            }
        }
    }
}

impl std::error::Error for ReplayError {}

/// The run every trial of `record`'s certificate made on the covered
/// scenario `part`, which is `scenario`.
pub fn replay_spec(
    record: &GainRecord,
    part: &ScenarioTrials,
    scenario: &Scenario,
) -> Result<RunSpec, ReplayError> {
    let c = record.certificate.as_ref().ok_or(ReplayError::NoCertificate)?;
    if scenario.name != part.scenario || scenario.facts() != part.scenario_facts {
        return Err(ReplayError::OtherScenario);
    }
    let dt = crate::sim::spec::widen(c.conditions.dt);
    let invalid = |e: &dyn fmt::Display| ReplayError::Invalid(e.to_string());
    let mut scenario = scenario.clone();
    scenario.spawn.apart = c.conditions.start == StartRule::Apart;
    let params = record.params.validate().map_err(|e| invalid(&e))?;
    let gains = record.gains.validate().map_err(|e| invalid(&e))?;
    let robot = record.robot.validate().map_err(|e| invalid(&e))?;
    let spec = RunSpec {
        steps: part.steps,
        dt,
        integrator: super::made_for::integrator_of(c.conditions.update),
        target_term: super::made_for::target_term_of(c.conditions.target),
        robot,
        disturbance: c.disturbance,
        safety: record.safety,
        ..RunSpec::new(scenario, params, gains, record.agents as usize)
    };
    // The barriers the blob names: sampled ones for its world, with its
    // cooperation and sight (the world's dt, update and disturbances are
    // the certificate's, checked below).
    let spec = match record.world {
        Some(w) => RunSpec {
            barriers: crate::sim::Barriers::Sampled,
            cooperation: w.cooperation,
            sight: w.sight,
            ..spec
        },
        None => spec,
    };
    if conditions_of(&spec) != c.conditions {
        return Err(ReplayError::InexactPeriod(c.conditions.dt));
    }
    if spec.world() != record.world {
        return Err(ReplayError::Invalid(
            "the blob's sampled world is not the certificate's trials' own".into(),
        ));
    }
    Ok(spec)
}

/// Runs `record`'s certificate's trials again on each scenario it covers
/// (`scenarios`, one per covered scenario in its order, each the
/// certificate's own by name and facts) on `pool`, and checks that they
/// find what it records: the trials with contacts and with obstacle
/// entries, the worst separation and clearance, no trial diverged.
pub fn replay(
    record: &GainRecord,
    scenarios: &[Scenario],
    pool: &rayon::ThreadPool,
) -> Result<(), ReplayError> {
    let c = record.certificate.as_ref().ok_or(ReplayError::NoCertificate)?;
    if scenarios.len() != c.scenarios.len() {
        return Err(ReplayError::OtherScenario);
    }
    let mut differs = Vec::new();
    for (part, scenario) in c.scenarios.iter().zip(scenarios) {
        let spec = replay_spec(record, part, scenario)?;
        let results = verify(&spec, part.trials, part.seed, pool, &|_| {}).map_err(ReplayError::Verify)?;
        let s = VerifySummary::of(&results, 0);
        let mut check = |field, recorded: String, found: String| {
            if recorded != found {
                differs.push(Discrepancy { scenario: part.scenario.to_string(), field, recorded, found });
            }
        };
        check(
            "trials with contacts",
            part.trials_with_contacts.to_string(),
            s.trials_with_contacts.to_string(),
        );
        check(
            "trials with obstacle entries",
            part.trials_with_obstacle_entries.to_string(),
            s.trials_with_obstacle_entries.to_string(),
        );
        check("trials diverged", "0".into(), s.trials_diverged.to_string());
        let bits = |x: f32| format!("{x} ({:#010x})", x.to_bits());
        check(
            "worst separation",
            bits(part.worst_separation),
            bits(VerifySummary::worst_separation(&results)),
        );
        let clearance = |x: Option<f32>| x.map_or_else(|| "none".to_owned(), bits);
        check(
            "worst clearance",
            clearance(part.worst_clearance),
            clearance(VerifySummary::worst_clearance(&results)),
        );
    }
    if differs.is_empty() {
        Ok(())
    } else {
        Err(ReplayError::Differs(differs))
    }
}

//! The one policy a certificate is held to, on the robot and on the host
//! alike: what a certificate may claim, and whether it is enough to run
//! gains as certified (rules P1 to P9 of `docs/robot-model.md`).
//!
//! A robot applies it at boot (its boot line says whether its gains are
//! certified under it) and to every update it is sent; `flocktune flash`,
//! `sign`, `update`, `inspect` and `verify --certify` apply the same
//! function. The one number in it, the fewest trials a certificate may
//! rest on, travels with the image: built in (`FLOCKTUNE_MIN_TRIALS` when
//! the image is built, 100 by default) and provisioned into its key store
//! by `flocktune flash --trust`.

use flocktune_shared::certificate::ScenarioTrials;
use flocktune_shared::conditions::TargetPull;
use flocktune_shared::scenario::Scenario;
use flocktune_shared::verdict::{ClaimDefect, Uncertified};
use flocktune_shared::{Certificate, GainRecord};

use super::blob::{ValidBlob, Verification};

/// What a robot accepts as certified gains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct GainPolicy {
    min_trials: u32,
}

impl Default for GainPolicy {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl GainPolicy {
    /// The fewest trials a certificate rests on unless an image says
    /// otherwise: what `flocktune verify` and the main job run.
    pub const DEFAULT_MIN_TRIALS: u32 = 100;

    /// [`GainPolicy::DEFAULT_MIN_TRIALS`].
    pub const DEFAULT: Self = Self { min_trials: Self::DEFAULT_MIN_TRIALS };

    /// A policy asking for at least `min_trials` trials; `None` for zero
    /// (a certificate of no trials is no evidence).
    ///
    /// ```
    /// use flocktune_firmware::deploy::policy::GainPolicy;
    /// assert_eq!(GainPolicy::new(100), Some(GainPolicy::DEFAULT));
    /// assert_eq!(GainPolicy::new(0), None);
    /// ```
    pub const fn new(min_trials: u32) -> Option<Self> {
        if min_trials == 0 {
            None
        } else {
            Some(Self { min_trials })
        }
    }

    /// The fewest trials a certificate may rest on.
    pub const fn min_trials(&self) -> u32 {
        self.min_trials
    }

    /// Whether `blob`'s gains count as certified under the policy: a
    /// certificate that binds them ([`ValidBlob::verification`]), whose
    /// claim is possible ([`check_claim`]), records no contact and no
    /// obstacle entry, and rests on at least [`GainPolicy::min_trials`]
    /// trials on each covered scenario (rule P8). The certificate, or the
    /// first reason it does not count.
    pub fn judge<'a>(&self, blob: &'a ValidBlob) -> Result<&'a Certificate, Uncertified> {
        let c = match blob.verification() {
            Verification::Unverified(why) => return Err(why),
            Verification::Certified(c) | Verification::Unsafe(c) => c,
        };
        check_claim(blob.record(), c).map_err(Uncertified::Claim)?;
        if !c.is_safe() {
            return Err(Uncertified::Unsafe {
                trials: c.trials(),
                trials_with_contacts: c.trials_with_contacts(),
                trials_with_obstacle_entries: c.trials_with_obstacle_entries(),
            });
        }
        if c.fewest_trials() < self.min_trials {
            return Err(Uncertified::TooFewTrials { trials: c.fewest_trials(), required: self.min_trials });
        }
        Ok(c)
    }
}

/// What a certificate of `record` may claim, the first defect if any:
/// a flock of two or more robots (P1) with a body (P2); first the scenario
/// the gains are for (P3); for each covered scenario, a built-in
/// scenario's own steps, dt and obstacles where it names one (P4), trials
/// at its controller period (P5) covering its whole run (P6), a clearance
/// recorded exactly where it has obstacles (P7); the linear target term
/// robots run (P9).
pub fn check_claim(record: &GainRecord, c: &Certificate) -> Result<(), ClaimDefect> {
    if record.agents < 2 {
        return Err(ClaimDefect::SingleRobot);
    }
    if record.robot.radius <= 0.0 {
        return Err(ClaimDefect::NoBody);
    }
    if c.primary().is_none_or(|s| s.scenario != record.scenario) {
        return Err(ClaimDefect::OtherScenario);
    }
    c.scenarios.iter().try_for_each(|s| check_scenario(c, s))?;
    if c.conditions.target != TargetPull::Linear {
        return Err(ClaimDefect::OtherTargetTerm);
    }
    Ok(())
}

/// Rules P4 to P7 on one covered scenario's trials.
fn check_scenario(c: &Certificate, s: &ScenarioTrials) -> Result<(), ClaimDefect> {
    let facts = s.scenario_facts;
    if Scenario::builtin_facts(&s.scenario).is_some_and(|builtin| builtin != facts) {
        return Err(ClaimDefect::NotTheBuiltin);
    }
    if c.conditions.dt.to_bits() != facts.dt.to_bits() {
        return Err(ClaimDefect::OtherDt);
    }
    if s.steps < facts.steps {
        return Err(ClaimDefect::ShortTrials);
    }
    match (facts.obstacles, s.worst_clearance) {
        (0, Some(_)) => Err(ClaimDefect::ClearanceWithoutObstacles),
        (n, None) if n > 0 => Err(ClaimDefect::NoClearance),
        _ => Ok(()),
    }
}

//! The certificate policy: what a certificate may claim and when it is
//! enough, one test per rule, and the crafted certificates that no honest
//! verification could produce.

use flocktune_firmware::deploy::blob::{certify, decode, encode, ValidBlob, MAX_BLOB_LEN};
use flocktune_firmware::deploy::policy::{check_claim, GainPolicy};
use flocktune_shared::certificate::{ScenarioFacts, SubjectDigest};
use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions, UpdateRule};
use flocktune_shared::robot::Disturbance;
use flocktune_shared::verdict::{ClaimDefect, Uncertified};
use flocktune_shared::{Certificate, FlockParams, GainRecord, Gains, RobotModel};

fn record(scenario: &str) -> GainRecord {
    GainRecord {
        dimension: 2,
        agents: 45,
        params: FlockParams::PAPER,
        gains: Gains::paper(45).unwrap(),
        scenario: heapless::String::try_from(scenario).unwrap(),
        fitness: 0.2,
        seed: 1,
        robot: RobotModel::PAPER,
        safety: None,
        world: None,
        certificate: None,
    }
}

/// An honest certificate of 100 clean trials on `paper-free` as the
/// scenario runs it.
fn honest() -> Certificate {
    Certificate {
        scenario: heapless::String::try_from("paper-free").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 0 },
        steps: 400,
        conditions: TrialConditions {
            dt: 0.02,
            update: UpdateRule::Paper,
            target: TargetPull::Linear,
            start: StartRule::Apart,
        },
        disturbance: Disturbance::NONE,
        trials: 100,
        seed: 9,
        trials_with_contacts: 0,
        trials_with_obstacle_entries: 0,
        worst_separation: 1.2,
        worst_clearance: None,
        subject: SubjectDigest([0; 16]),
    }
}

/// `record` with `certificate` bound to it, as a blob would decode.
fn valid(record: GainRecord, certificate: Certificate) -> ValidBlob {
    let mut out = [0u8; MAX_BLOB_LEN];
    let len = encode(&certify(record, certificate), &mut out).unwrap();
    decode(&out[..len]).unwrap()
}

fn judged(record: GainRecord, certificate: Certificate) -> Result<(), Uncertified> {
    GainPolicy::DEFAULT.judge(&valid(record, certificate)).map(|_| ())
}

#[test]
fn an_honest_certificate_is_accepted() {
    assert_eq!(judged(record("paper-free"), honest()), Ok(()));
    // A scenario file's facts are its own.
    let own = Certificate {
        scenario: heapless::String::try_from("corridor").unwrap(),
        scenario_facts: ScenarioFacts { steps: 600, dt: 0.05, obstacles: 3 },
        steps: 600,
        conditions: TrialConditions { dt: 0.05, ..honest().conditions },
        worst_clearance: Some(0.9),
        ..honest()
    };
    assert_eq!(judged(record("corridor"), own), Ok(()));
}

#[test]
fn each_claim_no_verification_could_make_is_refused() {
    let claim = |r: GainRecord, c: Certificate| {
        judged(r, c).map_err(|e| match e {
            Uncertified::Claim(d) => d,
            other => panic!("{other:?}"),
        })
    };
    let free = || record("paper-free");
    // P1, P2: a flock of one, a robot of radius 0.
    assert_eq!(claim(GainRecord { agents: 1, ..free() }, honest()), Err(ClaimDefect::SingleRobot));
    let point = RobotModel { radius: 0.0, ..RobotModel::PAPER };
    assert_eq!(
        claim(GainRecord { robot: point, ..free() }, Certificate { worst_separation: 0.0, ..honest() }),
        Err(ClaimDefect::NoBody)
    );
    // P3: a certificate of another scenario than the gains'.
    assert_eq!(claim(record("paper-obstacles"), honest()), Err(ClaimDefect::OtherScenario));
    // P4: a built-in scenario's name with other facts.
    let facts = ScenarioFacts { steps: 1, dt: 0.02, obstacles: 0 };
    assert_eq!(
        claim(free(), Certificate { scenario_facts: facts, steps: 1, ..honest() }),
        Err(ClaimDefect::NotTheBuiltin)
    );
    // P5: trials at another dt than the scenario's; one below a
    // microsecond (`verify --certify --dt 1e-30`) is no blob at all.
    let short = TrialConditions { dt: 0.001, ..honest().conditions };
    assert_eq!(claim(free(), Certificate { conditions: short, ..honest() }), Err(ClaimDefect::OtherDt));
    let tiny = TrialConditions { dt: 1e-30, ..honest().conditions };
    let mut out = [0u8; MAX_BLOB_LEN];
    assert!(encode(&certify(free(), Certificate { conditions: tiny, ..honest() }), &mut out).is_err());
    // P6: trials shorter than the scenario: one step.
    assert_eq!(claim(free(), Certificate { steps: 1, ..honest() }), Err(ClaimDefect::ShortTrials));
    assert_eq!(claim(free(), Certificate { steps: 399, ..honest() }), Err(ClaimDefect::ShortTrials));
    // P7: an obstacle scenario without a clearance, and a clearance without obstacles.
    let obstacles = Certificate {
        scenario: heapless::String::try_from("paper-obstacles").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 2 },
        ..honest()
    };
    assert_eq!(claim(record("paper-obstacles"), obstacles.clone()), Err(ClaimDefect::NoClearance));
    assert_eq!(
        judged(record("paper-obstacles"), Certificate { worst_clearance: Some(3.0), ..obstacles }),
        Ok(())
    );
    assert_eq!(
        claim(free(), Certificate { worst_clearance: Some(3.0), ..honest() }),
        Err(ClaimDefect::ClearanceWithoutObstacles)
    );
    // check_claim is the same rule.
    let r = GainRecord { agents: 1, ..free() };
    assert_eq!(check_claim(&r, &honest()), Err(ClaimDefect::SingleRobot));
}

#[test]
fn enough_trials_safe_and_bound_or_not_certified() {
    let free = || record("paper-free");
    assert_eq!(
        judged(free(), Certificate { trials: 99, ..honest() }),
        Err(Uncertified::TooFewTrials { trials: 99, required: 100 })
    );
    assert_eq!(
        judged(free(), Certificate { trials: 1, ..honest() }),
        Err(Uncertified::TooFewTrials { trials: 1, required: 100 })
    );
    let lenient = GainPolicy::new(1).unwrap();
    assert!(lenient.judge(&valid(free(), Certificate { trials: 1, ..honest() })).is_ok());
    assert_eq!(
        judged(free(), Certificate { trials_with_contacts: 1, worst_separation: 0.5, ..honest() }),
        Err(Uncertified::Unsafe { trials: 100, trials_with_contacts: 1, trials_with_obstacle_entries: 0 })
    );
    // Unbound: edited after certification, or no certificate.
    let mut edited = certify(free(), honest());
    edited.gains.c1a = 5000.0;
    let mut out = [0u8; MAX_BLOB_LEN];
    let len = encode(&edited, &mut out).unwrap();
    assert_eq!(GainPolicy::DEFAULT.judge(&decode(&out[..len]).unwrap()), Err(Uncertified::Mismatch));
    let len = encode(&free(), &mut out).unwrap();
    assert_eq!(GainPolicy::DEFAULT.judge(&decode(&out[..len]).unwrap()), Err(Uncertified::NoCertificate));
    assert_eq!(GainPolicy::new(0), None);
}

#[test]
fn verdicts_read_as_sentences() {
    assert_eq!(
        Uncertified::TooFewTrials { trials: 1, required: 100 }.to_string(),
        "weak evidence: the certificate rests on 1 trials, fewer than the 100 required"
    );
    assert_eq!(
        Uncertified::Claim(ClaimDefect::ShortTrials).to_string(),
        "a certificate no honest verification could give: its trials are shorter than the scenario's run"
    );
    assert!(Uncertified::Mismatch.to_string().contains("does not match"));
}

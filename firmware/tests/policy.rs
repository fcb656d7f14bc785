//! The certificate policy: what a certificate may claim and when it is
//! enough, one test per rule, and the crafted certificates that no honest
//! verification could produce.

use flocktune_firmware::deploy::blob::VerificationState;
use flocktune_firmware::deploy::blob::{certify, decode, encode, ValidBlob, MAX_BLOB_LEN};
use flocktune_firmware::deploy::boot::BootLine;
use flocktune_firmware::deploy::policy::{check_claim, GainPolicy};
use flocktune_firmware::deploy::trust::Signer;
use flocktune_shared::certificate::{ScenarioFacts, ScenarioTrials, SubjectDigest};
use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions, UpdateRule};
use flocktune_shared::risk::RiskBound;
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

/// 100 clean trials on `paper-free`, as the scenario runs it.
fn free_trials() -> ScenarioTrials {
    ScenarioTrials {
        scenario: heapless::String::try_from("paper-free").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 0 },
        steps: 400,
        trials: 100,
        seed: 9,
        trials_with_contacts: 0,
        trials_with_obstacle_entries: 0,
        worst_separation: 1.2,
        worst_clearance: None,
    }
}

/// 100 clean trials on `paper-obstacles`, as the scenario runs it.
fn obstacle_trials() -> ScenarioTrials {
    ScenarioTrials {
        scenario: heapless::String::try_from("paper-obstacles").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 2 },
        seed: 10,
        worst_clearance: Some(3.0),
        ..free_trials()
    }
}

/// A certificate covering `scenarios` (the gains' own first), trials at
/// the paper's scenarios' period.
fn covering(scenarios: &[ScenarioTrials]) -> Certificate {
    Certificate {
        scenarios: heapless::Vec::from_slice(scenarios).unwrap(),
        conditions: TrialConditions {
            dt: 0.02,
            update: UpdateRule::Paper,
            target: TargetPull::Linear,
            start: StartRule::Apart,
        },
        disturbance: Disturbance::NONE,
        subject: SubjectDigest([0; 16]),
    }
}

/// A certificate of `trials` alone.
fn on(trials: ScenarioTrials) -> Certificate {
    covering(&[trials])
}

/// An honest certificate of 100 clean trials on `paper-free` as the
/// scenario runs it.
fn honest() -> Certificate {
    on(free_trials())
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
        conditions: TrialConditions { dt: 0.05, ..honest().conditions },
        ..on(ScenarioTrials {
            scenario: heapless::String::try_from("corridor").unwrap(),
            scenario_facts: ScenarioFacts { steps: 600, dt: 0.05, obstacles: 3 },
            steps: 600,
            worst_clearance: Some(0.9),
            ..free_trials()
        })
    };
    assert_eq!(judged(record("corridor"), own), Ok(()));
    // Gains tuned on one scenario, verified on it and on another.
    assert_eq!(judged(record("paper-free"), covering(&[free_trials(), obstacle_trials()])), Ok(()));
    assert_eq!(judged(record("paper-obstacles"), covering(&[obstacle_trials(), free_trials()])), Ok(()));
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
        claim(
            GainRecord { robot: point, ..free() },
            on(ScenarioTrials { worst_separation: 0.0, ..free_trials() })
        ),
        Err(ClaimDefect::NoBody)
    );
    // P3: a certificate of another scenario than the gains'.
    assert_eq!(claim(record("paper-obstacles"), honest()), Err(ClaimDefect::OtherScenario));
    // The gains' own scenario comes first: covering it second is not enough.
    let theirs_second = covering(&[obstacle_trials(), free_trials()]);
    assert_eq!(claim(free(), theirs_second), Err(ClaimDefect::OtherScenario));
    assert_eq!(claim(record("corridor"), covering(&[free_trials()])), Err(ClaimDefect::OtherScenario));
    // P4: a built-in scenario's name with other facts.
    let facts = ScenarioFacts { steps: 1, dt: 0.02, obstacles: 0 };
    assert_eq!(
        claim(free(), on(ScenarioTrials { scenario_facts: facts, steps: 1, ..free_trials() })),
        Err(ClaimDefect::NotTheBuiltin)
    );
    // Rules P4 to P7 hold on every covered scenario, the second too.
    let second = |s: ScenarioTrials| claim(free(), covering(&[free_trials(), s]));
    let three = ScenarioFacts { steps: 400, dt: 0.02, obstacles: 3 };
    assert_eq!(
        second(ScenarioTrials { scenario_facts: three, ..obstacle_trials() }),
        Err(ClaimDefect::NotTheBuiltin)
    );
    // P5: trials at another dt than the scenario's; one below a
    // microsecond (`verify --certify --dt 1e-30`) is no blob at all.
    let short = TrialConditions { dt: 0.001, ..honest().conditions };
    assert_eq!(claim(free(), Certificate { conditions: short, ..honest() }), Err(ClaimDefect::OtherDt));
    let tiny = TrialConditions { dt: 1e-30, ..honest().conditions };
    let mut out = [0u8; MAX_BLOB_LEN];
    assert!(encode(&certify(free(), Certificate { conditions: tiny, ..honest() }), &mut out).is_err());
    // A second scenario (a file's) run at another period than the trials'.
    let corridor = ScenarioTrials {
        scenario: heapless::String::try_from("corridor").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.05, obstacles: 3 },
        worst_clearance: Some(0.9),
        ..free_trials()
    };
    assert_eq!(second(corridor), Err(ClaimDefect::OtherDt));
    // P6: trials shorter than the scenario: one step.
    assert_eq!(
        claim(free(), on(ScenarioTrials { steps: 1, ..free_trials() })),
        Err(ClaimDefect::ShortTrials)
    );
    assert_eq!(
        claim(free(), on(ScenarioTrials { steps: 399, ..free_trials() })),
        Err(ClaimDefect::ShortTrials)
    );
    assert_eq!(second(ScenarioTrials { steps: 399, ..obstacle_trials() }), Err(ClaimDefect::ShortTrials));
    // P7: an obstacle scenario without a clearance, and a clearance without obstacles.
    let no_clearance = ScenarioTrials { worst_clearance: None, ..obstacle_trials() };
    assert_eq!(claim(record("paper-obstacles"), on(no_clearance.clone())), Err(ClaimDefect::NoClearance));
    assert_eq!(judged(record("paper-obstacles"), on(obstacle_trials())), Ok(()));
    assert_eq!(
        claim(free(), on(ScenarioTrials { worst_clearance: Some(3.0), ..free_trials() })),
        Err(ClaimDefect::ClearanceWithoutObstacles)
    );
    assert_eq!(second(no_clearance), Err(ClaimDefect::NoClearance));
    let free_with_clearance = ScenarioTrials { worst_clearance: Some(3.0), ..free_trials() };
    assert_eq!(
        claim(record("paper-obstacles"), covering(&[obstacle_trials(), free_with_clearance])),
        Err(ClaimDefect::ClearanceWithoutObstacles)
    );
    assert_eq!(second(obstacle_trials()), Ok(()));
    // check_claim is the same rule.
    let r = GainRecord { agents: 1, ..free() };
    assert_eq!(check_claim(&r, &honest()), Err(ClaimDefect::SingleRobot));
}

#[test]
fn enough_trials_safe_and_bound_or_not_certified() {
    let free = || record("paper-free");
    let trials = |trials| ScenarioTrials { trials, ..free_trials() };
    assert_eq!(judged(free(), on(trials(99))), Err(Uncertified::TooFewTrials { trials: 99, required: 100 }));
    assert_eq!(judged(free(), on(trials(1))), Err(Uncertified::TooFewTrials { trials: 1, required: 100 }));
    let lenient = GainPolicy::new(1).unwrap();
    assert!(lenient.judge(&valid(free(), on(trials(1)))).is_ok());
    // The fewest trials of any covered scenario count, not all of them together.
    let few = |n| ScenarioTrials { trials: n, ..obstacle_trials() };
    assert_eq!(
        judged(free(), covering(&[trials(1000), few(99)])),
        Err(Uncertified::TooFewTrials { trials: 99, required: 100 })
    );
    assert_eq!(
        judged(free(), covering(&[trials(60), few(1000)])),
        Err(Uncertified::TooFewTrials { trials: 60, required: 100 })
    );
    assert_eq!(judged(free(), covering(&[trials(100), few(100)])), Ok(()));
    assert!(lenient.judge(&valid(free(), covering(&[trials(1000), few(1)]))).is_ok());
    let contact = ScenarioTrials { trials_with_contacts: 1, worst_separation: 0.5, ..free_trials() };
    assert_eq!(
        judged(free(), on(contact)),
        Err(Uncertified::Unsafe { trials: 100, trials_with_contacts: 1, trials_with_obstacle_entries: 0 })
    );
    // A contact or an obstacle entry on the second scenario is as unsafe,
    // the counts those of every covered scenario.
    let contact = ScenarioTrials { trials_with_contacts: 1, worst_separation: 0.5, ..obstacle_trials() };
    assert_eq!(
        judged(free(), covering(&[free_trials(), contact])),
        Err(Uncertified::Unsafe { trials: 200, trials_with_contacts: 1, trials_with_obstacle_entries: 0 })
    );
    let entries =
        ScenarioTrials { trials_with_obstacle_entries: 2, worst_clearance: Some(-0.5), ..obstacle_trials() };
    assert_eq!(
        judged(free(), covering(&[trials(1000), entries])),
        Err(Uncertified::Unsafe { trials: 1100, trials_with_contacts: 0, trials_with_obstacle_entries: 2 })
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

#[test]
fn the_boot_line_names_the_second_scenario_covered() {
    let both = covering(&[free_trials(), ScenarioTrials { trials: 1000, ..obstacle_trials() }]);
    let blob = valid(record("paper-free"), both.clone());
    let line = BootLine::running(&blob, Signer::Unsigned, &GainPolicy::DEFAULT);
    // The bound of the scenario with the fewest trials (100).
    let risk = RiskBound::clean(100);
    assert_eq!(
        line,
        BootLine::GainsOk {
            agents: 45,
            dimension: 2,
            safety_filter: false,
            scenario: "paper-free",
            verification: VerificationState::Certified,
            also_on: Some("paper-obstacles"),
            reason: "",
            risk: Some(risk),
            signer: Signer::Unsigned,
        }
    );
    let text = line.to_string();
    assert_eq!(
        text,
        format!(
            "flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free, certified, \
             also on paper-obstacles, risk per run at most {risk} (95 % confidence)"
        )
    );
    let read = BootLine::parse(&text);
    assert!(
        matches!(
            read,
            Some(BootLine::GainsOk {
                scenario: "paper-free",
                verification: VerificationState::Certified,
                also_on: Some("paper-obstacles"),
                risk: Some(_),
                ..
            })
        ),
        "{read:?}"
    );
    // One scenario covered: no second named.
    let one = valid(record("paper-free"), honest());
    let line = BootLine::running(&one, Signer::Unsigned, &GainPolicy::DEFAULT);
    assert!(matches!(line, BootLine::GainsOk { also_on: None, risk: Some(_), .. }), "{line:?}");
    assert!(!line.to_string().contains("also on"));
    // Two covered but not certified (too few trials on the second): no second named either.
    let weak = covering(&[free_trials(), ScenarioTrials { trials: 10, ..obstacle_trials() }]);
    let weak = valid(record("paper-free"), weak);
    let line = BootLine::running(&weak, Signer::Unsigned, &GainPolicy::DEFAULT);
    assert!(
        matches!(
            line,
            BootLine::GainsOk { verification: VerificationState::Unverified, also_on: None, risk: None, .. }
        ),
        "{line:?}"
    );
    assert!(!line.to_string().contains("also on"));
}

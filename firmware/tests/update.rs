//! Updates over the link, the robot's side, on a simulated NOR flash: an
//! update goes into the other slot and runs at once; every forged,
//! replayed, truncated, reordered, duplicated, oversized, uncertified or
//! unfitting update is refused with its reason and leaves the running
//! gains and the flash as they were; a power cut at every step of an
//! install boots the old gains or the new, never none; a key set rotates
//! or revokes keys; a robot without keys fails closed.

mod common;

use common::{recertified, SimFlash};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::slots::{SlotId, Slots};
use flocktune_firmware::deploy::trust::{
    seal, seal_key_set, FleetId, KeyId, PublicKey, TrustError, TrustedKeys, MAX_SIGNED_KEY_SET_LEN,
    MAX_SIGNED_LEN,
};
use flocktune_firmware::deploy::update::MAX_UPDATE_LEN;
use flocktune_firmware::link::hil::Responder;
use flocktune_firmware::link::service::Robot;
use flocktune_shared::certificate::ScenarioTrials;
use flocktune_shared::frame::{HostFrame, RobotFrame, SenseFrame, StateFrame};
use flocktune_shared::update::KeySetRefusal;
use flocktune_shared::update::{Mismatch, UpdateRefusal, UpdateReply, UpdateRequest, UPDATE_CHUNK};
use flocktune_shared::verdict::{ClaimDefect, Uncertified};
use flocktune_shared::{GainRecord, Gains};

type TestRobot = Robot<SimFlash, 8, 2>;

fn pair(seed: u8) -> salty::Keypair {
    salty::Keypair::from(&[seed; 32])
}

fn public(seed: u8) -> PublicKey {
    PublicKey(pair(seed).public.to_bytes())
}

fn keys() -> TrustedKeys {
    common::trusting_keys(&[public(1)])
}

use common::{certified, encoded as blob};

/// `record` signed by key `key` with `sequence`, for the tests' fleet.
fn signed(key: u8, record: &GainRecord, sequence: u32) -> Vec<u8> {
    signed_for(common::fleet(), key, record, sequence)
}

/// `record` signed by key `key` with `sequence`, for `fleet`.
fn signed_for(fleet: FleetId, key: u8, record: &GainRecord, sequence: u32) -> Vec<u8> {
    let p = pair(key);
    let mut out = [0u8; MAX_SIGNED_LEN];
    let n =
        seal(&blob(record), sequence, public(key).id(), fleet, |m| p.sign(m).to_bytes(), &mut out).unwrap();
    out[..n].to_vec()
}

fn slots(flash: SimFlash) -> Slots<SimFlash> {
    Slots::new(flash, common::LAYOUT).unwrap()
}

/// A flash provisioned with `keys()` in key sector A.
fn provisioned() -> SimFlash {
    let mut s = slots(SimFlash::new());
    s.install_keys(SlotId::A, &keys()).unwrap();
    s.into_flash()
}

/// A robot with keys, booted on `certified(1)` signed with sequence 1 in slot A.
fn robot() -> TestRobot {
    let mut s = slots(provisioned());
    s.install(SlotId::A, &signed(1, &certified(1), 1), Some(&keys())).unwrap();
    TestRobot::boot(s).unwrap()
}

fn step(robot: &mut TestRobot, request: UpdateRequest) -> UpdateReply {
    match robot.handle(&HostFrame::Update { id: 7, request }) {
        RobotFrame::Update { id: 7, reply } => reply,
        other => panic!("{other:?}"),
    }
}

fn chunk(bytes: &[u8], offset: usize, len: usize) -> UpdateRequest {
    let end = (offset + len).min(bytes.len());
    UpdateRequest::Chunk {
        offset: offset as u16,
        data: heapless::Vec::from_slice(&bytes[offset..end]).unwrap(),
    }
}

/// Begin, every chunk in order (each answered with the progress), commit.
fn send(robot: &mut TestRobot, bytes: &[u8]) -> UpdateReply {
    let len = bytes.len() as u16;
    assert_eq!(step(robot, UpdateRequest::Begin { len }), UpdateReply::Progress { received: 0, len });
    for offset in (0..bytes.len()).step_by(UPDATE_CHUNK) {
        let received = (offset + UPDATE_CHUNK).min(bytes.len()) as u16;
        assert_eq!(step(robot, chunk(bytes, offset, UPDATE_CHUNK)), UpdateReply::Progress { received, len });
    }
    step(robot, UpdateRequest::Commit)
}

/// The seed and sequence of the gains a robot runs, and their slot.
fn running(robot: &TestRobot) -> (SlotId, u64, Option<u32>) {
    let (slot, opened) = robot.running().expect("gains");
    (*slot, opened.blob.record().seed, opened.signer.sequence())
}

fn sense() -> HostFrame {
    let state = |x: f32| StateFrame { q: [x, 0.0, 0.0], p: [0.0; 3] };
    HostFrame::Sense(SenseFrame {
        seq: 3,
        dimension: 2,
        own: state(0.0),
        target: state(10.0),
        neighbours: [state(3.0)].into_iter().collect(),
        obstacles: heapless::Vec::new(),
    })
}

#[test]
fn an_update_goes_into_the_other_slot_runs_at_once_and_boots_next_time() {
    let mut robot = robot();
    assert_eq!(running(&robot), (SlotId::A, 1, Some(1)));
    let mut new = certified(2);
    new.gains.c1a *= 1.5;
    let new = recertified(new, common::certificate(100));
    let reply = send(&mut robot, &signed(1, &new, 2));
    assert_eq!(reply, UpdateReply::Installed { slot: 1, sequence: 2 });
    assert_eq!(running(&robot), (SlotId::B, 2, Some(2)));
    // The next control step runs the new gains.
    let HostFrame::Sense(frame) = sense() else { unreachable!() };
    let mut expected: Responder<8, 2> = Responder::for_blob(&robot.running().unwrap().1.blob);
    let RobotFrame::Control(answer) = robot.handle(&sense()) else { panic!() };
    assert_eq!(answer.u.map(f32::to_bits), expected.respond(&frame).u.map(f32::to_bits));
    // Booted again from its flash: the new gains, from slot B.
    let flash = robot.into_slots().into_flash();
    let mut robot = TestRobot::boot(slots(flash)).unwrap();
    assert_eq!(running(&robot), (SlotId::B, 2, Some(2)));
    // The next update goes back into A.
    assert_eq!(
        send(&mut robot, &signed(1, &certified(3), 3)),
        UpdateReply::Installed { slot: 0, sequence: 3 }
    );
    assert_eq!(running(&robot), (SlotId::A, 3, Some(3)));
}

#[test]
fn every_bad_update_is_refused_and_leaves_the_gains_and_the_flash_alone() {
    let good = signed(1, &certified(2), 2);
    let mut forged = good.clone();
    forged[40] ^= 0x01;
    let again = |mut r: GainRecord| {
        let c = r.certificate.take().unwrap();
        recertified(r, c)
    };
    let mut other_agents = certified(2);
    other_agents.agents = 46;
    other_agents.gains = Gains::paper(46).unwrap_or(other_agents.gains);
    let other_agents = again(other_agents);
    let mut other_robot = certified(2);
    other_robot.robot.max_speed = Some(50.0);
    let other_robot = again(other_robot);
    let mut other_params = certified(2);
    other_params.params.d = 6.0;
    let other_params = again(other_params);
    let mut unverified = certified(2);
    unverified.certificate = None;
    let unsafe_gains = recertified(
        certified(2),
        common::covering(&[ScenarioTrials { trials_with_contacts: 3, ..common::free_trials(100) }]),
    );
    // Edited after certification: the certificate no longer binds them.
    let mut edited = certified(2);
    edited.gains.c1a = 5000.0;
    // Crafted: one trial, one-step trials.
    let one_trial = recertified(certified(2), common::certificate(1));
    let one_step = recertified(
        certified(2),
        common::covering(&[ScenarioTrials { steps: 1, ..common::free_trials(100) }]),
    );
    let other = FleetId::new("other-fleet").unwrap();
    let cases: [(&str, Vec<u8>, UpdateRefusal); 14] = [
        ("forged", forged, UpdateRefusal::BadSignature),
        ("another key", signed(2, &certified(2), 2), UpdateRefusal::UntrustedKey),
        ("unsigned", blob(&certified(2)), UpdateRefusal::NotSigned),
        ("another fleet", signed_for(other, 1, &certified(2), 2), UpdateRefusal::OtherFleet),
        ("replayed", signed(1, &certified(1), 1), UpdateRefusal::Rollback { running: 1, offered: 1 }),
        ("unverified", signed(1, &unverified, 2), UpdateRefusal::NotCertified(Uncertified::NoCertificate)),
        (
            "unsafe",
            signed(1, &unsafe_gains, 2),
            UpdateRefusal::NotCertified(Uncertified::Unsafe {
                trials: 100,
                trials_with_contacts: 3,
                trials_with_obstacle_entries: 0,
            }),
        ),
        ("edited", signed(1, &edited, 2), UpdateRefusal::NotCertified(Uncertified::Mismatch)),
        (
            "one trial",
            signed(1, &one_trial, 2),
            UpdateRefusal::NotCertified(Uncertified::TooFewTrials { trials: 1, required: 100 }),
        ),
        (
            "one step",
            signed(1, &one_step, 2),
            UpdateRefusal::NotCertified(Uncertified::Claim(ClaimDefect::ShortTrials)),
        ),
        ("other flock", signed(1, &other_agents, 2), UpdateRefusal::Incompatible(Mismatch::Agents)),
        ("other robot", signed(1, &other_robot, 2), UpdateRefusal::Incompatible(Mismatch::Robot)),
        ("other params", signed(1, &other_params, 2), UpdateRefusal::Incompatible(Mismatch::Params)),
        (
            "a key set signed by nobody trusted",
            rotation(&keys_at(&[2], 2), &[2]),
            UpdateRefusal::KeySet(KeySetRefusal::TooFewSignatures { valid: 0, required: 1 }),
        ),
    ];
    for (name, bytes, refusal) in cases {
        let before = robot().into_slots().into_flash().mem;
        let mut robot = TestRobot::boot(slots(SimFlash { mem: before.clone(), ..SimFlash::new() })).unwrap();
        assert_eq!(send(&mut robot, &bytes), UpdateReply::Refused(refusal), "{name}");
        assert_eq!(running(&robot), (SlotId::A, 1, Some(1)), "{name}");
        let RobotFrame::Control(answer) = robot.handle(&sense()) else { panic!() };
        assert_eq!(answer.status, flocktune_shared::frame::ControlStatus::Ok, "{name}");
        // Committed again (its answer lost): the same answer.
        assert_eq!(step(&mut robot, UpdateRequest::Commit), UpdateReply::Refused(refusal), "{name}");
        assert_eq!(robot.into_slots().into_flash().mem, before, "{name}: the flash changed");
    }
    // The same blob again after it was installed: a replay. Its commit sent
    // again (the answer lost) is answered the same, and installs nothing.
    let mut robot = robot();
    assert_eq!(send(&mut robot, &good), UpdateReply::Installed { slot: 1, sequence: 2 });
    let flash = robot.clone().into_slots().into_flash();
    assert_eq!(step(&mut robot, UpdateRequest::Commit), UpdateReply::Installed { slot: 1, sequence: 2 });
    assert_eq!(robot.clone().into_slots().into_flash().operations, flash.operations, "installed twice");
    assert_eq!(running(&robot), (SlotId::B, 2, Some(2)));
    assert_eq!(
        send(&mut robot, &good),
        UpdateReply::Refused(UpdateRefusal::Rollback { running: 2, offered: 2 })
    );
}

#[test]
fn chunks_lost_reordered_duplicated_or_past_the_end_are_handled_or_refused() {
    let mut robot = robot();
    let good = signed(1, &certified(2), 2);
    let len = good.len() as u16;
    let refused = |r| UpdateReply::Refused(r);
    // Nothing begun.
    assert_eq!(step(&mut robot, chunk(&good, 0, 64)), refused(UpdateRefusal::NotBegun));
    assert_eq!(step(&mut robot, UpdateRequest::Commit), refused(UpdateRefusal::NotBegun));
    assert_eq!(step(&mut robot, UpdateRequest::Status), UpdateReply::Progress { received: 0, len: 0 });
    // Oversized.
    let max = MAX_UPDATE_LEN as u16;
    assert_eq!(
        step(&mut robot, UpdateRequest::Begin { len: max + 1 }),
        refused(UpdateRefusal::TooLong { max })
    );
    assert_eq!(step(&mut robot, UpdateRequest::Begin { len }), UpdateReply::Progress { received: 0, len });
    // A chunk lost: the next one is out of order, and the robot says where to go on.
    assert_eq!(step(&mut robot, chunk(&good, 64, 64)), refused(UpdateRefusal::OutOfOrder { expected: 0 }));
    assert_eq!(step(&mut robot, chunk(&good, 0, 64)), UpdateReply::Progress { received: 64, len });
    // Duplicated (a lost answer, the chunk sent again): the same progress.
    assert_eq!(step(&mut robot, chunk(&good, 0, 64)), UpdateReply::Progress { received: 64, len });
    // Overlapping chunks extend what is held.
    assert_eq!(step(&mut robot, chunk(&good, 32, 64)), UpdateReply::Progress { received: 96, len });
    // A duplicate with other bytes is a conflict, and the bytes held stay.
    let mut bad = good.clone();
    bad[70] ^= 1;
    assert_eq!(step(&mut robot, chunk(&bad, 64, 32)), refused(UpdateRefusal::Conflict { at: 70 }));
    // Truncated: a commit before the end.
    assert_eq!(
        step(&mut robot, UpdateRequest::Commit),
        refused(UpdateRefusal::Incomplete { received: 96, len })
    );
    // Past the end.
    let past = UpdateRequest::Chunk { offset: len - 10, data: heapless::Vec::from_slice(&[0; 20]).unwrap() };
    assert_eq!(step(&mut robot, past), refused(UpdateRefusal::TooLong { max: len }));
    // Resumed from the robot's progress, and committed.
    let UpdateReply::Progress { received, .. } = step(&mut robot, UpdateRequest::Status) else { panic!() };
    for offset in (usize::from(received)..good.len()).step_by(UPDATE_CHUNK) {
        assert!(matches!(step(&mut robot, chunk(&good, offset, UPDATE_CHUNK)), UpdateReply::Progress { .. }));
    }
    assert_eq!(step(&mut robot, UpdateRequest::Commit), UpdateReply::Installed { slot: 1, sequence: 2 });
    // A new begin drops what was held.
    assert_eq!(
        step(&mut robot, UpdateRequest::Begin { len: 10 }),
        UpdateReply::Progress { received: 0, len: 10 }
    );
    assert_eq!(
        step(&mut robot, UpdateRequest::Begin { len: 20 }),
        UpdateReply::Progress { received: 0, len: 20 }
    );
}

#[test]
fn a_robot_without_keys_fails_closed_and_one_without_gains_takes_a_certified_one() {
    // Without keys: it runs none of the gains in its slots, says why, and
    // refuses every update.
    let mut s = slots(SimFlash::new());
    s.install(SlotId::A, &blob(&certified(1)), None).unwrap();
    let mut keyless = TestRobot::boot(s).unwrap();
    assert!(keyless.running().is_none());
    assert_eq!(keyless.boot_line().unwrap_err(), TrustError::NoKeys);
    let RobotFrame::Control(answer) = keyless.handle(&sense()) else { panic!() };
    assert_eq!(answer.status, flocktune_shared::frame::ControlStatus::NoGains);
    assert_eq!(send(&mut keyless, &signed(1, &certified(2), 2)), UpdateReply::Refused(UpdateRefusal::NoKeys));
    // With keys and nothing valid in its slots: slot A gets the update.
    let mut empty = TestRobot::boot(slots(provisioned())).unwrap();
    assert!(empty.running().is_none() && empty.boot_line().is_err());
    assert_eq!(
        send(&mut empty, &signed(1, &certified(5), 5)),
        UpdateReply::Installed { slot: 0, sequence: 5 }
    );
    assert_eq!(running(&empty), (SlotId::A, 5, Some(5)));
    // A corrupt key store trusts nothing: no gains run, none are taken.
    let mut flash = robot().into_slots().into_flash();
    flash.mem[common::LAYOUT.keys[0] as usize + 40] ^= 1;
    let mut robot = TestRobot::boot(slots(flash)).unwrap();
    assert!(robot.running().is_none());
    assert!(matches!(robot.boot_line(), Err(TrustError::KeyStore(_))));
    assert_eq!(send(&mut robot, &signed(1, &certified(2), 2)), UpdateReply::Refused(UpdateRefusal::NoKeys));
}

/// The tests' fleet trusting keys `seeds`, at `epoch`.
fn keys_at(seeds: &[u8], epoch: u32) -> TrustedKeys {
    let keys: Vec<PublicKey> = seeds.iter().map(|&k| public(k)).collect();
    TrustedKeys::new(&keys, common::fleet(), epoch, 1, GainPolicy::DEFAULT).unwrap()
}

/// `set` signed by the keys `by`.
fn rotation(set: &TrustedKeys, by: &[u8]) -> Vec<u8> {
    let pairs: Vec<salty::Keypair> = by.iter().map(|&k| pair(k)).collect();
    let ids: Vec<KeyId> = by.iter().map(|&k| public(k).id()).collect();
    let mut out = [0u8; MAX_SIGNED_KEY_SET_LEN];
    let len = seal_key_set(set, &ids, |i, m| pairs[i].sign(m).to_bytes(), &mut out).unwrap();
    out[..len].to_vec()
}

#[test]
fn a_key_set_rotates_the_keys_and_revokes_the_one_it_leaves_out() {
    let mut robot = robot();
    // Add key 2 beside key 1: the running gains (key 1's) are kept.
    let both = keys_at(&[1, 2], 2);
    assert_eq!(
        send(&mut robot, &rotation(&both, &[1, 2])),
        UpdateReply::KeysInstalled { sector: 1, epoch: 2, gains_kept: true }
    );
    assert_eq!(running(&robot), (SlotId::A, 1, Some(1)));
    assert_eq!(robot.keys().map(|(s, k)| (*s, k.epoch())), Some((SlotId::B, 2)));
    // Key 2 signs the next gains.
    assert_eq!(
        send(&mut robot, &signed(2, &certified(2), 2)),
        UpdateReply::Installed { slot: 1, sequence: 2 }
    );
    // Revoke key 2, whose gains run: the robot runs what a reboot would,
    // the older gains key 1 signed in slot A.
    let one = keys_at(&[1], 3);
    assert_eq!(
        send(&mut robot, &rotation(&one, &[1])),
        UpdateReply::KeysInstalled { sector: 0, epoch: 3, gains_kept: true }
    );
    assert_eq!(running(&robot), (SlotId::A, 1, Some(1)));
    let rebooted = TestRobot::boot(slots(robot.into_slots().into_flash())).unwrap();
    assert_eq!(running(&rebooted), (SlotId::A, 1, Some(1)), "the same as a reboot");
    let mut robot = rebooted;
    // The revoked key's blobs are refused; a replayed older key set too;
    // and the gains key 1 signed before the revoked ones are no way back:
    // an update must exceed the newest sequence installed, revoked or not.
    assert_eq!(
        send(&mut robot, &signed(2, &certified(3), 3)),
        UpdateReply::Refused(UpdateRefusal::UntrustedKey)
    );
    assert_eq!(
        send(&mut robot, &rotation(&both, &[1, 2])),
        UpdateReply::Refused(UpdateRefusal::KeySet(KeySetRefusal::NotNewer { running: 3, offered: 2 }))
    );
    assert_eq!(
        send(&mut robot, &signed(1, &certified(5), 2)),
        UpdateReply::Refused(UpdateRefusal::Rollback { running: 2, offered: 2 })
    );
    // New gains signed by a key it trusts go over the revoked slot and run.
    assert_eq!(
        send(&mut robot, &signed(1, &certified(4), 4)),
        UpdateReply::Installed { slot: 1, sequence: 4 }
    );
    let rebooted = TestRobot::boot(slots(robot.into_slots().into_flash())).unwrap();
    assert_eq!(rebooted.keys().map(|(s, k)| (*s, k.epoch())), Some((SlotId::A, 3)));
    assert_eq!(running(&rebooted), (SlotId::B, 4, Some(4)));
}

#[test]
fn a_robot_whose_every_slot_a_revoked_key_signed_takes_no_rollback_nor_other_gains() {
    let mut robot = robot();
    let both = keys_at(&[1, 2], 2);
    assert!(matches!(send(&mut robot, &rotation(&both, &[1, 2])), UpdateReply::KeysInstalled { .. }));
    let replayed = signed(1, &certified(1), 1);
    // Key 2 signs sequence 2 (slot B), then 3 (slot A): both slots key 2's.
    assert_eq!(
        send(&mut robot, &signed(2, &certified(2), 2)),
        UpdateReply::Installed { slot: 1, sequence: 2 }
    );
    assert_eq!(
        send(&mut robot, &signed(2, &certified(3), 3)),
        UpdateReply::Installed { slot: 0, sequence: 3 }
    );
    // Revoking key 2 leaves nothing to run, and the robot says why.
    assert_eq!(
        send(&mut robot, &rotation(&keys_at(&[1], 3), &[1])),
        UpdateReply::KeysInstalled { sector: 0, epoch: 3, gains_kept: false }
    );
    assert!(robot.running().is_none());
    assert_eq!(robot.boot_line().unwrap_err(), TrustError::UntrustedKey(public(2).id()));
    let RobotFrame::Control(answer) = robot.handle(&sense()) else { panic!() };
    assert_eq!(answer.status, flocktune_shared::frame::ControlStatus::NoGains);
    // Running nothing, it still holds updates to the gains it installed
    // last: key 1's old blob is a rollback, gains of another flock or
    // robot are refused, before a reboot and after.
    let other_flock = GainRecord { agents: 46, ..certified(6) };
    let other_flock = recertified(other_flock.clone(), other_flock.certificate.unwrap());
    assert_eq!(
        send(&mut robot, &replayed),
        UpdateReply::Refused(UpdateRefusal::Rollback { running: 3, offered: 1 })
    );
    assert_eq!(
        send(&mut robot, &signed(1, &other_flock, 5)),
        UpdateReply::Refused(UpdateRefusal::Incompatible(Mismatch::Agents))
    );
    let mut rebooted = TestRobot::boot(slots(robot.into_slots().into_flash())).unwrap();
    assert!(rebooted.running().is_none());
    assert_eq!(
        send(&mut rebooted, &replayed),
        UpdateReply::Refused(UpdateRefusal::Rollback { running: 3, offered: 1 })
    );
    // Newer gains for its flock go into the slot not holding the newest
    // (sequence 3, in A), so a power cut keeps the floor.
    assert_eq!(
        send(&mut rebooted, &signed(1, &certified(4), 4)),
        UpdateReply::Installed { slot: 1, sequence: 4 }
    );
    assert_eq!(running(&rebooted), (SlotId::B, 4, Some(4)));
}

#[test]
fn a_power_cut_during_a_key_rotation_keeps_the_old_keys_or_the_new() {
    let next = keys_at(&[1, 2], 2);
    let set = rotation(&next, &[1, 2]);
    let steps = 1 + 100usize.div_ceil(64);
    for cut_after in 1..=steps + 1 {
        let mut flash = robot().into_slots().into_flash();
        flash.budget = Some(cut_after);
        let mut robot = TestRobot::boot(slots(flash)).unwrap();
        let reply = send(&mut robot, &set);
        let flash = robot.into_slots().into_flash();
        let rebooted = TestRobot::boot(slots(SimFlash { budget: None, ..flash })).unwrap();
        let epoch = rebooted.keys().map(|(_, k)| k.epoch());
        if cut_after <= steps {
            assert_eq!(reply, UpdateReply::Refused(UpdateRefusal::Flash), "cut in step {cut_after}");
            assert_eq!(epoch, Some(1), "cut in step {cut_after}");
        } else {
            assert_eq!(reply, UpdateReply::KeysInstalled { sector: 1, epoch: 2, gains_kept: true });
            assert_eq!(epoch, Some(2));
        }
        // Either way the robot runs its gains.
        assert_eq!(running(&rebooted), (SlotId::A, 1, Some(1)), "cut in step {cut_after}");
    }
}

#[test]
fn a_power_cut_at_any_step_of_an_install_boots_the_old_or_the_new_gains() {
    let new = signed(1, &certified(2), 2);
    let steps = 1 + new.len().div_ceil(64);
    for cut_after in 1..=steps + 1 {
        let robot = robot();
        // Power fails `cut_after` flash operations into the commit.
        let mut flash = robot.into_slots().into_flash();
        flash.budget = Some(cut_after);
        let mut robot = TestRobot::boot(slots(flash)).unwrap();
        let reply = send(&mut robot, &new);
        let flash = robot.into_slots().into_flash();
        let mut rebooted = TestRobot::boot(slots(SimFlash { budget: None, ..flash })).unwrap();
        if cut_after <= steps {
            assert_eq!(reply, UpdateReply::Refused(UpdateRefusal::Flash), "cut in step {cut_after}");
            assert_eq!(running(&rebooted), (SlotId::A, 1, Some(1)), "cut in step {cut_after}");
        } else {
            assert_eq!(reply, UpdateReply::Installed { slot: 1, sequence: 2 });
            assert_eq!(running(&rebooted), (SlotId::B, 2, Some(2)));
        }
        // Either way the robot runs and takes the update after power returns.
        let reply = send(&mut rebooted, &new);
        assert!(
            matches!(
                reply,
                UpdateReply::Installed { .. } | UpdateReply::Refused(UpdateRefusal::Rollback { .. })
            ),
            "{reply:?}"
        );
    }
}

mod in_place {
    //! A frame read in place (`link::decode_view`, what the image does) is
    //! answered as the same frame decoded whole, for sense frames and update
    //! steps alike, whatever came before.
    use super::*;
    use flocktune_firmware::link::{decode_view, encode, HOST_SCRATCH, MAX_HOST_WIRE};
    use proptest::prelude::*;

    fn state() -> impl Strategy<Value = StateFrame> {
        (prop::array::uniform3(-50.0f32..50.0), prop::array::uniform3(-5.0f32..5.0))
            .prop_map(|(q, p)| StateFrame { q, p })
    }

    fn frames() -> impl Strategy<Value = HostFrame> {
        let sense = (any::<u32>(), 2u8..=3, state(), state(), prop::collection::vec(state(), 0..12))
            .prop_map(|(seq, dimension, own, target, neighbours)| {
                HostFrame::Sense(SenseFrame {
                    seq,
                    dimension,
                    own,
                    target,
                    neighbours: neighbours.into_iter().collect(),
                    obstacles: heapless::Vec::new(),
                })
            });
        let update = (any::<u16>(), 0u16..400, prop::collection::vec(any::<u8>(), 0..64), 0u8..4).prop_map(
            |(id, n, data, kind)| {
                let request = match kind {
                    0 => UpdateRequest::Begin { len: n },
                    1 => UpdateRequest::Chunk { offset: n, data: heapless::Vec::from_slice(&data).unwrap() },
                    2 => UpdateRequest::Status,
                    _ => UpdateRequest::Commit,
                };
                HostFrame::Update { id, request }
            },
        );
        prop_oneof![3 => sense, 1 => update]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn a_frame_read_in_place_is_answered_as_the_frame_decoded(frames in prop::collection::vec(frames(), 1..8)) {
            let (mut whole, mut viewed) = (robot(), robot());
            for frame in &frames {
                let (mut scratch, mut wire) = ([0u8; HOST_SCRATCH], [0u8; MAX_HOST_WIRE]);
                let n = encode(frame, &mut scratch, &mut wire).unwrap();
                // The frame's bytes without the delimiter, as the reader hands them over.
                let mut bytes = wire[..n - 1].to_vec();
                let view = decode_view(&mut bytes).unwrap();
                prop_assert_eq!(viewed.handle_view(&view), whole.handle(frame));
            }
            prop_assert_eq!(running(&viewed), running(&whole));
        }
    }
}

/// A signed blob of a format version the firmware does not read is
/// refused as that, naming the version (not as an invalid blob), and the
/// running gains and the flash are left alone.
#[test]
fn a_blob_of_a_version_the_firmware_does_not_read_is_refused_naming_it() {
    let mut robot = robot();
    let before = robot.clone().into_slots().into_flash().mem;
    // A valid blob sealed, then its version made 99 and signed again.
    let mut bytes = signed(1, &certified(2), 2);
    let signed_len = bytes.len() - 64;
    let header = signed_len - blob(&certified(2)).len();
    bytes[header + 4..header + 6].copy_from_slice(&99u16.to_le_bytes());
    let signature = pair(1).sign(&bytes[..signed_len]).to_bytes();
    bytes[signed_len..].copy_from_slice(&signature);
    assert_eq!(
        send(&mut robot, &bytes),
        UpdateReply::Refused(UpdateRefusal::UnsupportedVersion { version: 99 })
    );
    assert_eq!(running(&robot), (SlotId::A, 1, Some(1)));
    assert_eq!(robot.into_slots().into_flash().mem, before, "the flash changed");
}

/// Gains the robot's image could not run (`deploy::build::unrunnable`:
/// here sampled barriers in a world that loses messages, which no image
/// keeps) are refused as an update, and the running gains and the flash
/// are left alone; the same gains without the loss are installed.
#[test]
fn gains_the_image_cannot_run_are_refused_and_the_running_ones_kept() {
    use flocktune_firmware::control::safety::sampled::{Cooperation, World};
    use flocktune_shared::conditions::UpdateRule;
    use flocktune_shared::robot::Disturbance;
    let limited = |world: Option<World>, seed: u64| {
        let r = GainRecord {
            robot: flocktune_shared::RobotModel {
                max_accel: Some(100.0),
                ..flocktune_shared::RobotModel::PAPER
            },
            safety: Some(flocktune_shared::SafetySettings::DEFAULT),
            world,
            ..common::record(seed)
        };
        // Certified in the world's own disturbances.
        let disturbance = world.map_or(Disturbance::NONE, |w| w.disturbance);
        recertified(r, flocktune_shared::Certificate { disturbance, ..common::certificate(100) })
    };
    let world = |loss| World {
        dt: 0.02,
        update: UpdateRule::Paper,
        disturbance: Disturbance { loss, ..Disturbance::NONE },
        cooperation: Cooperation::Alone { neighbour_accel: 10.0 },
        sight: None,
    };
    let mut s = slots(provisioned());
    s.install(SlotId::A, &signed(1, &limited(None, 1), 1), Some(&keys())).unwrap();
    let before = s.into_flash().mem;
    let mut robot = TestRobot::boot(slots(SimFlash { mem: before.clone(), ..SimFlash::new() })).unwrap();
    let lossy = signed(1, &limited(Some(world(0.05)), 2), 2);
    assert_eq!(send(&mut robot, &lossy), UpdateReply::Refused(UpdateRefusal::Unrunnable));
    assert_eq!(running(&robot), (SlotId::A, 1, Some(1)));
    assert_eq!(robot.clone().into_slots().into_flash().mem, before, "the flash changed");
    let lossless = signed(1, &limited(Some(world(0.0)), 3), 3);
    assert_eq!(send(&mut robot, &lossless), UpdateReply::Installed { slot: 1, sequence: 3 });
}

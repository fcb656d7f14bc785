//! The firmware image under QEMU (mps2-an386): it fails closed without
//! keys, runs gains signed for its fleet by a key it trusts and refuses
//! every other blob with the right reason, takes updates and key
//! rotations over its link, and stays within its memory budget.
//!
//! Needs the built image in `FLOCKTUNE_IMAGE` and `qemu-system-arm`;
//! `bash .ci/run` provides both. Without them the tests say so and pass
//! locally, but fail under CI (`CI` set).

use flocktune::hil::{Fault, HilError, HilRemote, QemuLink};
use flocktune::image::Image;
use flocktune::run::{run_observed, Recording};
use flocktune::signing::read_secret;
use flocktune::sim::{NoRemote, Remote, RunSpec, SensedRobot};
use flocktune_firmware::deploy::blob::{certify, encode, MAX_BLOB_LEN};
use flocktune_firmware::deploy::trust::FleetId;
use flocktune_firmware::link::hil::Responder;
use flocktune_firmware::Vector;
use flocktune_shared::certificate::{ScenarioFacts, SubjectDigest};
use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions, UpdateRule};
use flocktune_shared::frame::{ControlFrame, ControlStatus, RobotFrame, SenseFrame, StateFrame};
use flocktune_shared::robot::Disturbance;
use flocktune_shared::scenario::Scenario;
use flocktune_shared::{Certificate, FlockParams, GainRecord, Gains, RobotModel};
use object::{Object, ObjectSection};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn image() -> Option<PathBuf> {
    match std::env::var_os("FLOCKTUNE_IMAGE") {
        Some(p) => Some(PathBuf::from(p)),
        None if std::env::var_os("CI").is_some() => {
            panic!("FLOCKTUNE_IMAGE is not set (bash .ci/run sets it)")
        }
        None => {
            eprintln!("FLOCKTUNE_IMAGE not set: QEMU tests not run (bash .ci/run runs them)");
            None
        }
    }
}

/// The image the environment variable `var` names, where the QEMU tests
/// run at all (`FLOCKTUNE_IMAGE` set; `bash .ci/run` sets both).
fn other_image(var: &str) -> Option<PathBuf> {
    let _ = image()?;
    Some(PathBuf::from(std::env::var_os(var).unwrap_or_else(|| panic!("bash .ci/run sets {var}"))))
}

/// Boots an image and returns its link (boot line read).
fn boot(image: &Path) -> QemuLink {
    QemuLink::spawn(image, Duration::from_secs(30)).expect("the image boots")
}

fn frame(seq: u32) -> SenseFrame {
    let state = |x: f32| StateFrame { q: [x, 0.0, 0.0], p: [0.0; 3] };
    SenseFrame {
        seq,
        dimension: 2,
        own: state(0.0),
        target: state(10.0),
        neighbours: [state(3.0), state(-5.0)].into_iter().collect(),
        obstacles: heapless::Vec::new(),
    }
}

fn flocktune(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).output().unwrap()
}

fn err(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn crc32(bytes: &[u8]) -> u32 {
    crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(bytes)
}

/// 45 robots' gains on scenario `paper-free` for the paper's robot (or `robot`).
fn record(robot: RobotModel) -> GainRecord {
    GainRecord {
        dimension: 2,
        agents: 45,
        params: FlockParams::PAPER,
        gains: Gains { c1a: 33.0, c2a: 24.6, c1b: 940.0, c2b: 56.3, c1t: 46.0, c2t: 34.6 },
        scenario: heapless::String::try_from("paper-free").unwrap(),
        fitness: 0.2,
        seed: 1,
        robot,
        safety: None,
        world: None,
        certificate: None,
    }
}

/// A certificate of 100 trials on `paper-free`, `contacts` of them with contacts.
fn certificate(contacts: u32) -> Certificate {
    of_trials(100, contacts)
}

/// A certificate of `trials` trials on `paper-free`, `contacts` of them with contacts.
fn of_trials(trials: u32, contacts: u32) -> Certificate {
    let part = flocktune_shared::certificate::ScenarioTrials {
        scenario: heapless::String::try_from("paper-free").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 0 },
        steps: 400,
        trials,
        seed: 1,
        trials_with_contacts: contacts,
        trials_with_obstacle_entries: 0,
        worst_separation: 1.5,
        worst_clearance: None,
    };
    Certificate {
        scenarios: heapless::Vec::from_slice(&[part]).unwrap(),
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

fn encoded(r: &GainRecord) -> Vec<u8> {
    let mut out = [0u8; MAX_BLOB_LEN];
    let n = encode(r, &mut out).unwrap();
    out[..n].to_vec()
}

/// `record` with `certificate` bound to it, written as `dir/name.blob`.
fn certified(dir: &Path, name: &str, record: GainRecord, certificate: Certificate) -> Vec<u8> {
    let bytes = encoded(&certify(record, certificate));
    std::fs::write(dir.join(format!("{name}.blob")), &bytes).unwrap();
    bytes
}

/// A valid, certified 45-robot blob for the paper's robot, as `dir/g.blob`.
fn good_blob(dir: &Path) -> Vec<u8> {
    certified(dir, "g", record(RobotModel::PAPER), certificate(0))
}

/// `flocktune keygen -o dir/name` (fleet `name`): the pair's key id.
fn keygen(dir: &Path, name: &str) -> String {
    let out = flocktune(&["keygen", "-o", dir.join(name).to_str().unwrap()]);
    assert!(out.status.success(), "{}", err(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    let first = text.lines().next().unwrap().strip_prefix("key id ").unwrap();
    first.split(' ').next().unwrap().to_owned()
}

/// `flocktune sign --no-replay` of `dir/blob.blob` with `dir/key.key` as `dir/name.blob`, with `flags`.
fn sign_with(dir: &Path, blob: &str, key: &str, sequence: u32, name: &str, flags: &[&str]) -> Vec<u8> {
    let path = |n: &str| dir.join(n).to_str().unwrap().to_owned();
    let seq = sequence.to_string();
    let (b, k, o) =
        (path(&format!("{blob}.blob")), path(&format!("{key}.key")), path(&format!("{name}.blob")));
    // The tests' certificates are made up: signed without running their trials again.
    let mut args = vec!["sign", "--no-replay", "--gains", &b, "--key", &k, "--sequence", &seq, "-o", &o];
    args.extend_from_slice(flags);
    let out = flocktune(&args);
    assert!(out.status.success(), "{}", err(&out));
    std::fs::read(dir.join(format!("{name}.blob"))).unwrap()
}

fn sign(dir: &Path, blob: &str, key: &str, sequence: u32, name: &str) -> Vec<u8> {
    sign_with(dir, blob, key, sequence, name, &[])
}

/// `bytes` (anything, a blob or not) in an envelope signed by `dir/key.key`
/// for `fleet`: what `sign` would refuse to make.
fn sealed_raw(dir: &Path, key: &str, fleet: &str, sequence: u32, bytes: &[u8]) -> Vec<u8> {
    let (secret, _) = read_secret(&dir.join(format!("{key}.key"))).unwrap();
    let fleet = FleetId::new(fleet).unwrap();
    let mut out = b"FTSB".to_vec();
    out.extend_from_slice(&2u16.to_le_bytes());
    out.extend_from_slice(&(bytes.len() as u16).to_le_bytes());
    out.extend_from_slice(&sequence.to_le_bytes());
    out.extend_from_slice(&secret.public().id().0);
    out.extend_from_slice(&fleet.to_bytes());
    out.extend_from_slice(bytes);
    let signature = secret.sign(&out);
    out.extend_from_slice(&signature);
    out
}

/// `flocktune flash` of `dir/name.blob` into `image` as `dir/name.elf`, with `flags`.
fn flash(image: &Path, dir: &Path, name: &str, flags: &[&str]) -> (std::process::Output, PathBuf) {
    let out = dir.join(format!("{name}.elf"));
    let blob = dir.join(format!("{name}.blob"));
    let mut args = vec![
        "flash",
        "--image",
        image.to_str().unwrap(),
        "--gains",
        blob.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(flags);
    (flocktune(&args), out)
}

/// A blob of `version` around `payload`, with its length and CRC.
fn sealed(version: u16, payload: &[u8]) -> Vec<u8> {
    let mut b = b"FTGB".to_vec();
    b.extend_from_slice(&version.to_le_bytes());
    b.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    b.extend_from_slice(payload);
    let crc = crc32(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    b
}

/// `blob` with its record changed by `change`, re-encoded by hand (so
/// records the encoder refuses get in too) and sealed.
fn with_record(blob: &[u8], change: impl FnOnce(&mut GainRecord)) -> Vec<u8> {
    let mut record = flocktune_firmware::deploy::blob::decode(blob).unwrap().record().clone();
    change(&mut record);
    sealed(
        flocktune_firmware::deploy::blob::written_version(&record),
        &postcard::to_allocvec(&record).unwrap(),
    )
}

/// The offset and length of section `name` in the file `elf`.
fn section(elf: &[u8], name: &str) -> (usize, usize) {
    let file = object::File::parse(elf).unwrap();
    let (o, l) = file.section_by_name(name).unwrap().file_range().unwrap();
    (o as usize, l as usize)
}

/// The image with `blob` written raw into slot A (no validation, so bad blobs get in too).
fn with_slot(image: &Path, blob: &[u8], out: &Path) {
    let mut elf = std::fs::read(image).unwrap();
    let (offset, len) = section(&elf, ".gain_slot");
    elf[offset..offset + len].fill(0xFF);
    elf[offset..offset + blob.len()].copy_from_slice(blob);
    std::fs::write(out, elf).unwrap();
}

/// The default image provisioned with `dir/fleet.pub` (fleet `fleet`) and
/// running `dir/g.blob` signed by it with sequence 1, as `dir/robot.elf`.
fn provisioned(image: &Path, dir: &Path) -> (PathBuf, String) {
    good_blob(dir);
    let key = keygen(dir, "fleet");
    sign(dir, "g", "fleet", 1, "robot");
    let (run, out) = flash(image, dir, "robot", &["--trust", dir.join("fleet.pub").to_str().unwrap()]);
    assert!(run.status.success(), "{}", err(&run));
    (out, key)
}

const NO_KEYS: &str =
    "flocktune-image: no valid gains (this image runs only signed gains and trusts no keys: \
                       provision them with flocktune flash --trust); commanding zero acceleration";

#[test]
fn without_keys_the_image_runs_no_gains_and_says_why() {
    let Some(image) = image() else { return };
    let mut link = boot(&image);
    assert_eq!(link.boot_line, NO_KEYS);
    let x = link.exchange(&frame(5), Duration::from_secs(10), 0, None).unwrap();
    assert_eq!(
        x.reply,
        ControlFrame {
            seq: 5,
            u: [0.0; 3],
            status: ControlStatus::NoGains,
            dropped_neighbours: 0,
            dropped_obstacles: 0
        }
    );
    drop(link);
    // Valid, certified gains written into its slot, unsigned: still none.
    let dir = tempfile::tempdir().unwrap();
    let blob = good_blob(dir.path());
    let raw = dir.path().join("raw.elf");
    with_slot(&image, &blob, &raw);
    let mut link = boot(&raw);
    assert_eq!(link.boot_line, NO_KEYS);
    let x = link.exchange(&frame(6), Duration::from_secs(10), 0, None).unwrap();
    assert_eq!(x.reply.status, ControlStatus::NoGains);
    // And flash refuses to write them, as the image would not run them.
    let (run, out) = flash(&image, dir.path(), "g", &[]);
    assert!(!run.status.success() && !out.exists());
    assert!(err(&run).contains("trusts no keys"), "{}", err(&run));
}

#[test]
fn a_certificate_of_two_scenarios_is_named_at_boot_and_by_flash() {
    let Some(image) = image() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut c = certificate(0);
    let obstacles = flocktune_shared::certificate::ScenarioTrials {
        scenario: heapless::String::try_from("paper-obstacles").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 2 },
        seed: 2,
        trials: 200,
        worst_clearance: Some(3.5),
        ..c.scenarios[0].clone()
    };
    c.scenarios.push(obstacles).unwrap();
    certified(d, "g", record(RobotModel::PAPER), c);
    let key = keygen(d, "fleet");
    sign(d, "g", "fleet", 1, "robot");
    let (run, out) = flash(&image, d, "robot", &["--trust", d.join("fleet.pub").to_str().unwrap()]);
    assert!(run.status.success(), "{}", err(&run));
    let said = String::from_utf8_lossy(&run.stdout);
    assert!(
        said.contains("on `paper-free` (seed 1)")
            && said.contains("200 trials of 400 steps on `paper-obstacles`"),
        "{said}"
    );
    assert!(said.contains("on any of its 2 scenarios"), "{said}");
    // The bound is the scenario with fewer trials' own: 100 clean trials, 2.96 %.
    let link = boot(&out);
    assert_eq!(
        link.boot_line,
        format!(
            "flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free, certified, also on paper-obstacles, \
             risk per run at most 2.96 % (95 % confidence), signed by key {key}, sequence 1"
        )
    );
}

#[test]
fn signed_gains_boot_and_each_defect_is_named() {
    let Some(image) = image() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (robot, key) = provisioned(&image, d);
    let mut link = boot(&robot);
    assert_eq!(
        link.boot_line,
        format!("flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free, certified, risk per run at most 2.96 % (95 % confidence), signed by key {key}, sequence 1")
    );
    // It answers as the native controller with the same gains does, bit for bit.
    let x = link.exchange(&frame(9), Duration::from_secs(10), 0, None).unwrap();
    let valid = flocktune_firmware::deploy::blob::decode(&std::fs::read(d.join("g.blob")).unwrap()).unwrap();
    let mut native: Responder<64, 8> = Responder::for_blob(&valid);
    let expected = native.respond(&frame(9));
    assert_eq!(x.reply.status, ControlStatus::Ok);
    assert_eq!(x.reply.u.map(f32::to_bits), expected.u.map(f32::to_bits));
    drop(link);

    // Blobs signed by the trusted key whose contents are invalid: the
    // image names the defect of each and runs nothing.
    let blob = std::fs::read(d.join("g.blob")).unwrap();
    let mut corrupt = blob.clone();
    corrupt[30] ^= 0x10;
    let negative = with_record(&blob, |r| r.gains.c1t = -46.0);
    let no_trials = with_record(&blob, |r| r.certificate.as_mut().unwrap().scenarios[0].trials = 0);
    let robot_lag = with_record(&blob, |r| r.robot.actuator_lag = Some(0.0));
    let mut version = blob.clone();
    version[4] = 8;
    for (name, bytes, reason) in [
        ("corrupt", corrupt, "corrupt gain blob: CRC"),
        ("negative", negative, "gain `c1t` must be positive"),
        ("no-trials", no_trials, "certificate: no trials were run"),
        ("robot", robot_lag, "robot actuator-lag must be a finite time constant"),
        ("version", version, "format version 8 is not supported"),
    ] {
        let path = d.join(format!("{name}.elf"));
        with_slot(&robot, &sealed_raw(d, "fleet", "fleet", 2, &bytes), &path);
        let mut link = boot(&path);
        let out = link.boot_line.clone();
        assert!(out.contains(reason) && out.contains("commanding zero acceleration"), "{name}: {out}");
        let x = link.exchange(&frame(1), Duration::from_secs(10), 0, None).unwrap();
        assert_eq!(x.reply.status, ControlStatus::NoGains, "{name}: must not run on these gains");
    }

    // What flash refuses to write, the provisioned image refuses at boot.
    let other = keygen(d, "other");
    let by_other = sign(d, "g", "other", 4, "by-other");
    let signed = std::fs::read(d.join("robot.blob")).unwrap();
    let mut tampered = signed.clone();
    tampered[36 + 30] ^= 0x01; // a gain inside, CRC fixed below so only the signature can tell
    let inner = 36..tampered.len() - 64;
    let n = inner.end;
    let crc = crc32(&tampered[inner.start..n - 4]);
    tampered[n - 4..n].copy_from_slice(&crc.to_le_bytes());
    let mut resequenced = signed.clone();
    resequenced[8] = 9;
    let other_fleet = sealed_raw(d, "fleet", "dock", 5, &blob);
    let unsigned_reason = "unsigned gains: this image runs only gains signed by one of its 1 trusted keys";
    let foreign_reason = format!("signed by key {other}, which this image does not trust");
    let bad_reason = format!("bad signature (key {key}): the blob was changed after signing");
    let fleet_reason = "signed for fleet dock, and this image belongs to fleet fleet".to_owned();
    for (name, bytes, reason) in [
        ("unsigned", blob.clone(), unsigned_reason.to_owned()),
        ("foreign", by_other, foreign_reason.clone()),
        ("other-fleet", other_fleet, fleet_reason),
        ("tampered", tampered.clone(), bad_reason.clone()),
        ("resequenced", resequenced, bad_reason.clone()),
        // Flashing cut short: the rest of the sector is still erased.
        ("cut-short", signed[..100].to_vec(), format!("no signature (key {key}): it ends in erased flash")),
    ] {
        let path = d.join(format!("{name}-raw.elf"));
        with_slot(&robot, &bytes, &path);
        let mut link = boot(&path);
        let out = link.boot_line.clone();
        assert!(out.contains(&reason) && out.contains("commanding zero acceleration"), "{name}: {out}");
        let x = link.exchange(&frame(1), Duration::from_secs(10), 0, None).unwrap();
        assert_eq!(x.reply.status, ControlStatus::NoGains, "{name}: must not run on these gains");
        // The host says the same before writing anything.
        std::fs::write(d.join(format!("{name}.blob")), &bytes).unwrap();
        let (run, out) = flash(&robot, d, name, &[]);
        assert!(!run.status.success() && !out.exists(), "{name}: flash wrote it");
        if name != "cut-short" && name != "tampered" {
            assert!(err(&run).contains(&reason), "{name}: {}", err(&run));
        }
    }
    // A corrupt key store trusts nothing.
    let mut elf = std::fs::read(&robot).unwrap();
    let (offset, _) = section(&elf, ".trusted_keys");
    elf[offset + 40] ^= 0x01;
    let broken = d.join("broken-keys.elf");
    std::fs::write(&broken, elf).unwrap();
    let line = boot(&broken).boot_line.clone();
    assert!(line.contains("corrupt key store (CRC does not match); trusting no gains"), "{line}");
    // An image built by an older flocktune (no policy marker) is refused.
    let mut old = std::fs::read(&image).unwrap();
    let mark = flocktune_firmware::deploy::boot::POLICY_MARK;
    let at: Vec<usize> =
        old.windows(mark.len()).enumerate().filter(|(_, w)| *w == mark).map(|(i, _)| i).collect();
    assert!(!at.is_empty());
    for i in at {
        old[i] = b'F';
    }
    let old_image = d.join("old.elf");
    std::fs::write(&old_image, old).unwrap();
    std::fs::copy(d.join("robot.blob"), d.join("old-try.blob")).unwrap();
    let (run, out) = flash(&old_image, d, "old-try", &["--trust", d.join("fleet.pub").to_str().unwrap()]);
    assert!(!run.status.success() && !out.exists());
    assert!(err(&run).contains("built by an older flocktune"), "{}", err(&run));
}

/// The robot's flash after a power cut of the QEMU machine on `link`:
/// `image` with its deployment sections as they were, written as `out`.
fn power_cut(link: QemuLink, image: &Path, out: &Path) {
    let elf = Image::read(image).unwrap();
    let (address, len) = elf.sections().span();
    let dump = out.with_extension("bin");
    link.power_cut(address, len, &dump).unwrap();
    let (elf, copied) = elf.with_flash_memory(address, &std::fs::read(&dump).unwrap());
    assert_eq!(copied, 4 * 4096);
    std::fs::write(out, elf.bytes()).unwrap();
}

fn with_monitor(image: &Path, dir: &Path, name: &str) -> QemuLink {
    QemuLink::spawn_with_monitor(image, Duration::from_secs(30), &dir.join(format!("{name}.sock"))).unwrap()
}

#[test]
fn an_update_over_the_link_switches_slots_survives_a_power_cut_and_counts_only_when_read_back() {
    use flocktune::hil::{push_update, Expected, UpdateError, UpdateOptions};
    use flocktune_firmware::deploy::slots::SlotId;
    use flocktune_shared::update::UpdateRefusal;
    let Some(image) = image() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (r1, key) = provisioned(&image, d);
    let s1 = std::fs::read(d.join("robot.blob")).unwrap();
    let s2 = sign(d, "g", "fleet", 2, "s2");
    let line = |n: u32| {
        format!("flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free, certified, risk per run at most 2.96 % (95 % confidence), signed by key {key}, sequence {n}")
    };
    let into_b = |sequence| Expected::Gains { slot: SlotId::B, sequence };

    // Power cut in the middle of an update (2 chunks sent): the robot
    // boots on its old gains.
    let mut link = with_monitor(&r1, d, "a");
    assert_eq!(link.boot_line, line(1));
    let half = UpdateOptions { stop_after_chunks: Some(2), ..UpdateOptions::default() };
    assert_eq!(push_update(&mut link, &s2, into_b(2), half).unwrap().installed, None);
    let cut = d.join("cut.elf");
    power_cut(link, &r1, &cut);
    let mut link = with_monitor(&cut, d, "b");
    assert_eq!(link.boot_line, line(1));
    // Resumed: the robot lost what it held, so the update begins again and
    // goes into slot B; the robot runs it at once, and boots on it.
    let resume = UpdateOptions { resume: true, ..UpdateOptions::default() };
    let pushed = push_update(&mut link, &s2, into_b(2), resume).unwrap();
    assert!(pushed.installed.is_some());
    let x = link.exchange(&frame(4), Duration::from_secs(10), 0, None).unwrap();
    assert_eq!(x.reply.status, ControlStatus::Ok);
    let r2 = d.join("r2.elf");
    power_cut(link, &cut, &r2);
    let mut link = boot(&r2);
    assert_eq!(link.boot_line, line(2));

    // The robot itself refuses older gains, forged ones and unsigned ones
    // (the host's checks bypassed), and keeps running its own.
    let e = push_update(&mut link, &s1, into_b(1), UpdateOptions::default()).unwrap_err();
    assert!(matches!(e, UpdateError::Refused(UpdateRefusal::Rollback { running: 2, offered: 1 })), "{e}");
    let mut forged = sign(d, "g", "fleet", 3, "s3");
    forged[60] ^= 0x04;
    let e = push_update(&mut link, &forged, into_b(3), UpdateOptions::default()).unwrap_err();
    assert!(matches!(e, UpdateError::Refused(UpdateRefusal::BadSignature)), "{e}");
    let e = push_update(
        &mut link,
        &std::fs::read(d.join("g.blob")).unwrap(),
        into_b(3),
        UpdateOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, UpdateError::Refused(UpdateRefusal::NotSigned)), "{e}");
    // A signed blob whose certificate rests on one trial: the robot's own
    // policy refuses it, as the host's does.
    certified(d, "weak", record(RobotModel::PAPER), of_trials(1, 0));
    let weak = sign_with(d, "weak", "fleet", 4, "weak-signed", &["--allow-unverified"]);
    let e = push_update(
        &mut link,
        &weak,
        Expected::Gains { slot: SlotId::A, sequence: 4 },
        UpdateOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, UpdateError::Refused(UpdateRefusal::NotCertified(_))), "{e}");
    // An answer that does not name what was sent is not an install: the
    // robot installs sequence 3 into A, the host expected sequence 4.
    let s3 = sign(d, "g", "fleet", 3, "s3");
    let e = push_update(
        &mut link,
        &s3,
        Expected::Gains { slot: SlotId::A, sequence: 4 },
        UpdateOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, UpdateError::WrongInstall { .. }), "{e}");
    let x = link.exchange(&frame(5), Duration::from_secs(10), 0, None).unwrap();
    assert_eq!(x.reply.status, ControlStatus::Ok);
    drop(link);

    // Through the CLI: the host refuses older gains and weak ones before
    // sending, and reports an update installed only once the robot's
    // flash, read back, boots it.
    let path = |p: &Path| p.to_str().unwrap().to_owned();
    let run = flocktune(&["update", "--image", &path(&r2), "--gains", &path(&d.join("robot.blob"))]);
    assert!(!run.status.success());
    assert!(
        err(&run).contains("the robot would refuse it: sequence 1 is not above the running gains' 2"),
        "{}",
        err(&run)
    );
    let run = flocktune(&["update", "--image", &path(&r2), "--gains", &path(&d.join("weak-signed.blob"))]);
    assert!(!run.status.success() && err(&run).contains("rests on 1 trials"), "{}", err(&run));
    let r3 = d.join("r3.elf");
    let run =
        flocktune(&["update", "--image", &path(&r2), "--gains", &path(&d.join("s3.blob")), "-o", &path(&r3)]);
    assert!(run.status.success(), "{}", err(&run));
    let said = String::from_utf8_lossy(&run.stdout);
    assert!(said.contains("installed into slot A after") && said.contains(&line(3)), "{said}");
    assert_eq!(boot(&r3).boot_line.clone(), line(3));
    // A jump far above the running sequence needs --force.
    let far = sign(d, "g", "fleet", 100_000, "far");
    assert!(!far.is_empty());
    let run = flocktune(&["update", "--image", &path(&r3), "--gains", &path(&d.join("far.blob"))]);
    assert!(!run.status.success() && err(&run).contains("jumps more than 65536"), "{}", err(&run));
    // Gains the image cannot run (sampled barriers that remember lost
    // messages, rule S13): refused before sending, as flash refuses them,
    // rather than installed and then run by none.
    let lossy = with_record(&std::fs::read(d.join("g.blob")).unwrap(), |r| {
        r.robot = RobotModel { max_accel: Some(100.0), actuator_lag: Some(0.05), ..r.robot };
        r.safety = Some(flocktune_shared::SafetySettings { margin: 0.2, gamma: 1.0 });
        r.world = Some(flocktune_shared::barriers::World {
            dt: 0.02,
            update: UpdateRule::Exact,
            disturbance: Disturbance { loss: 0.05, ..Disturbance::NONE },
            cooperation: flocktune_shared::barriers::Cooperation::Shared,
            sight: None,
        });
        r.certificate = None;
    });
    std::fs::write(d.join("lossy.blob"), lossy).unwrap();
    sign_with(d, "lossy", "fleet", 4, "lossy-signed", &["--allow-unverified"]);
    let run = flocktune(&["update", "--image", &path(&r3), "--gains", &path(&d.join("lossy-signed.blob"))]);
    assert!(
        !run.status.success()
            && err(&run).contains("the robot's image cannot run these gains")
            && err(&run).contains("remember lost messages"),
        "{}",
        err(&run)
    );
    // -o onto its own input is refused, and the input stays.
    let before = std::fs::read(&r3).unwrap();
    let run = flocktune(&[
        "update",
        "--image",
        &path(&r3),
        "--gains",
        &path(&d.join("far.blob")),
        "--force",
        "-o",
        &path(&r3),
    ]);
    assert!(
        !run.status.success() && err(&run).contains("an output never replaces an input"),
        "{}",
        err(&run)
    );
    assert_eq!(std::fs::read(&r3).unwrap(), before);
    // An image without keys takes no update; flashing erases slot B.
    let run = flocktune(&["update", "--image", &path(&image), "--gains", &path(&d.join("s3.blob"))]);
    assert!(!run.status.success() && err(&run).contains("trusts no keys"), "{}", err(&run));
    std::fs::write(d.join("s1-again.blob"), &s1).unwrap();
    let (run, again) = flash(&r3, d, "s1-again", &["--allow-rollback"]);
    assert!(run.status.success(), "{}", err(&run));
    assert_eq!(boot(&again).boot_line.clone(), line(1));
}

#[test]
fn a_key_set_over_the_link_rotates_the_robots_keys_and_revokes_the_old_one() {
    let Some(image) = image() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (robot, old_key) = provisioned(&image, d);
    let p = |n: &str| d.join(n).to_str().unwrap().to_owned();
    // A new key for the same fleet.
    let out = flocktune(&["keygen", "-o", &p("next"), "--fleet", "fleet"]);
    assert!(out.status.success(), "{}", err(&out));
    let new_key =
        String::from_utf8_lossy(&out.stdout).lines().next().unwrap().split(' ').nth(2).unwrap().to_owned();
    // Signed by the new key alone: the robot refuses it (the host first).
    let run = flocktune(&[
        "keyset",
        "--trust",
        &p("next.pub"),
        "--sign",
        &p("next.key"),
        "--epoch",
        "2",
        "-o",
        &p("alone.keyset"),
    ]);
    assert!(run.status.success(), "{}", err(&run));
    let run = flocktune(&["update", "--image", &p("robot.elf"), "--keys", &p("alone.keyset")]);
    assert!(!run.status.success() && err(&run).contains("fewer than its threshold of 1"), "{}", err(&run));
    // Signed by the old key and the new one: installed into key sector B;
    // the gains, signed by the revoked old key, stop running.
    let run = flocktune(&[
        "keyset",
        "--trust",
        &p("next.pub"),
        "--sign",
        &p("fleet.key"),
        "--sign",
        &p("next.key"),
        "--epoch",
        "2",
        "-o",
        &p("rotate.keyset"),
    ]);
    assert!(run.status.success(), "{}", err(&run));
    let shown = flocktune(&["inspect", &p("rotate.keyset")]);
    assert!(
        String::from_utf8_lossy(&shown.stdout).contains("epoch          2"),
        "{}",
        String::from_utf8_lossy(&shown.stdout)
    );
    let rotated = d.join("rotated.elf");
    let run = flocktune(&[
        "update",
        "--image",
        &p("robot.elf"),
        "--keys",
        &p("rotate.keyset"),
        "-o",
        rotated.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", err(&run));
    assert!(
        String::from_utf8_lossy(&run.stdout).contains("installed key set 2 into key sector B"),
        "{}",
        String::from_utf8_lossy(&run.stdout)
    );
    assert!(err(&run).contains("it runs none until gains signed by a trusted key arrive"), "{}", err(&run));
    let line = boot(&rotated).boot_line.clone();
    assert!(line.contains(&format!("signed by key {old_key}, which this image does not trust")), "{line}");
    // The old key's gains are refused; the new key's are installed.
    sign(d, "g", "fleet", 2, "old-2");
    let run = flocktune(&["update", "--image", rotated.to_str().unwrap(), "--gains", &p("old-2.blob")]);
    assert!(
        !run.status.success()
            && err(&run).contains(&format!("signed by key {old_key}, which this image does not trust")),
        "{}",
        err(&run)
    );
    sign(d, "g", "next", 2, "new-2");
    let updated = d.join("updated.elf");
    let run = flocktune(&[
        "update",
        "--image",
        rotated.to_str().unwrap(),
        "--gains",
        &p("new-2.blob"),
        "-o",
        updated.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", err(&run));
    assert!(boot(&updated).boot_line.contains(&format!(
        "certified, risk per run at most 2.96 % (95 % confidence), signed by key {new_key}, sequence 2"
    )));
    // The old key set, replayed, is refused.
    let run = flocktune(&["update", "--image", updated.to_str().unwrap(), "--keys", &p("rotate.keyset")]);
    assert!(
        !run.status.success() && err(&run).contains("key set epoch 2 is not above the robot's 2"),
        "{}",
        err(&run)
    );
    let _ = robot;
}

#[test]
fn gains_flashed_with_allow_unverified_boot_reporting_so() {
    let Some(image) = image() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (robot, _) = provisioned(&image, d);
    std::fs::write(d.join("plain.blob"), encoded(&record(RobotModel::PAPER))).unwrap();
    certified(d, "unsafe", record(RobotModel::PAPER), certificate(2));
    certified(d, "weak", record(RobotModel::PAPER), of_trials(5, 0));
    // A version-1 blob, as the version-1 encoder wrote it: the image still reads it.
    let r = record(RobotModel::PAPER);
    let v1 = sealed(
        1,
        &postcard::to_allocvec(&flocktune_shared::record::GainRecordV1 {
            dimension: r.dimension,
            agents: r.agents,
            params: r.params,
            gains: r.gains,
            scenario: r.scenario.clone(),
            fitness: r.fitness,
            seed: r.seed,
        })
        .unwrap(),
    );
    std::fs::write(d.join("v1.blob"), &v1).unwrap();
    for (name, ending) in [
        ("plain", ", UNVERIFIED gains (no certificate)"),
        ("v1", ", UNVERIFIED gains (no certificate)"),
        ("weak", ", UNVERIFIED gains (the certificate rests on fewer trials than this image requires)"),
        ("unsafe", ", UNSAFE gains (certificate records contacts or obstacle entries)"),
    ] {
        let signed = format!("{name}-signed");
        sign_with(d, name, "fleet", 2, &signed, &["--allow-unverified"]);
        let (refused, out) = flash(&robot, d, &signed, &[]);
        assert!(!refused.status.success() && !out.exists(), "{name}: flashed without --allow-unverified");
        let (run, out) = flash(&robot, d, &signed, &["--allow-unverified"]);
        assert!(run.status.success(), "{name}: {}", err(&run));
        assert!(err(&run).contains("warning: --allow-unverified"), "{name}");
        let mut link = boot(&out);
        assert!(
            link.boot_line.starts_with(&format!(
                "flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free{ending}, signed by key "
            )),
            "{name}: {}",
            link.boot_line
        );
        // Valid gains run, verified or not.
        let x = link.exchange(&frame(3), Duration::from_secs(10), 0, None).unwrap();
        assert_eq!(x.reply.status, ControlStatus::Ok, "{name}");
    }
    // The image limits its command to the blob's robot, as the native law does.
    let limited_robot = RobotModel { max_accel: Some(1.0), ..RobotModel::PAPER };
    let limited = certified(d, "limited", record(limited_robot), certificate(0));
    sign(d, "limited", "fleet", 3, "limited-signed");
    let (run, out) = flash(&robot, d, "limited-signed", &["--max-accel", "1"]);
    assert!(run.status.success(), "{}", err(&run));
    let mut link = boot(&out);
    assert!(
        link.boot_line.contains(", certified, risk per run at most 2.96 % (95 % confidence), signed by key "),
        "{}",
        link.boot_line
    );
    let x = link.exchange(&frame(4), Duration::from_secs(10), 0, None).unwrap();
    let valid = flocktune_firmware::deploy::blob::decode(&limited).unwrap();
    let mut native: Responder<64, 8> = Responder::for_blob(&valid);
    let expected = native.respond(&frame(4));
    assert_eq!(x.reply.u.map(f32::to_bits), expected.u.map(f32::to_bits));
    let norm = x.reply.u.iter().map(|u| u * u).sum::<f32>().sqrt();
    assert!(norm <= 1.0 + 1e-5 && norm > 0.5, "|u| = {norm}: clamped to max-accel 1");
    drop(link);

    // Gains that ask for the safety filter: flashed, announced at boot,
    // and every command filtered as the native filter does.
    let mut filtered_record = record(RobotModel { max_accel: Some(100.0), ..RobotModel::PAPER });
    filtered_record.safety = Some(flocktune_shared::SafetySettings::DEFAULT);
    let filtered = certified(d, "filtered", filtered_record, certificate(0));
    sign(d, "filtered", "fleet", 4, "filtered-signed");
    let (run, out) = flash(&robot, d, "filtered-signed", &["--max-accel", "100"]);
    assert!(run.status.success(), "{}", err(&run));
    let mut link = boot(&out);
    assert!(
        link.boot_line.starts_with(
            "flocktune-image: gains ok: 45 robots, 2-D, safety filter on, scenario paper-free, certified, risk per run at most 2.96 % (95 % confidence)"
        ),
        "{}",
        link.boot_line
    );
    let valid = flocktune_firmware::deploy::blob::decode(&filtered).unwrap();
    assert!(valid.safety_filter().is_some());
    let mut native: Responder<64, 8> = Responder::for_blob(&valid);
    // A neighbour 1.5 ahead, closing at 20: the filter brakes the robot.
    let mut closing = frame(5);
    closing.own.p = [10.0, 0.0, 0.0];
    closing.neighbours = [StateFrame { q: [1.5, 0.0, 0.0], p: [-10.0, 0.0, 0.0] }].into_iter().collect();
    // Alone, at rest on the target: nothing to change.
    let mut alone = frame(6);
    alone.neighbours.clear();
    alone.target = alone.own;
    for (sense, status) in [(closing, ControlStatus::Filtered), (alone, ControlStatus::Ok)] {
        let x = link.exchange(&sense, Duration::from_secs(10), 0, None).unwrap();
        let expected = native.respond(&sense);
        assert_eq!(x.reply.status, status, "seq {}", sense.seq);
        assert_eq!(expected.status, status, "seq {}", sense.seq);
        assert_eq!(x.reply.u.map(f32::to_bits), expected.u.map(f32::to_bits));
    }
}

#[test]
fn image_fits_its_memory_budget_and_has_no_allocator_nor_float_formatting() {
    let Some(image) = image() else { return };
    let budget: toml::Value = toml::from_str(
        &std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware/image/budget.toml"))
            .unwrap(),
    )
    .unwrap();
    let limit = |t: &str, k: &str| budget[t][k].as_integer().unwrap() as u64;
    let elf = std::fs::read(&image).unwrap();
    // It says it runs the safety filter and carries its policy, so flash writes into it.
    let parsed = Image::parse(elf.clone()).unwrap();
    assert!(parsed.runs_safety_filter() && parsed.has_signed_updates());
    assert_eq!(parsed.built_in_policy(), flocktune_firmware::deploy::policy::GainPolicy::DEFAULT);
    let file = object::File::parse(&*elf).unwrap();
    let size = |names: &[&str]| -> u64 {
        names.iter().filter_map(|n| file.section_by_name(n)).map(|s| s.size()).sum()
    };
    let code = size(&[".vector_table", ".text", ".rodata"]);
    let ram = size(&[".data", ".bss", ".uninit"]);
    println!(
        "image: flash {code} bytes (budget {}), static RAM {ram} bytes (budget {})",
        limit("flash", "code"),
        limit("ram", "static")
    );
    assert!(code <= limit("flash", "code"));
    assert!(ram <= limit("ram", "static"));
    for sym in file.symbols() {
        let name = object::ObjectSymbol::name(&sym).unwrap_or("");
        assert!(!name.contains("__rust_alloc") && !name.contains("__rg_alloc"), "allocator symbol {name}");
        // Printing a float pulls in about 20 KiB of formatting code: the
        // image's messages print integers only.
        assert!(!name.contains("float_to_decimal") && !name.contains("flt2dec"), "float formatting {name}");
    }
}

/// The default image provisioned and running certified gains, in `dir`.
fn flashed_image(dir: &Path) -> Option<PathBuf> {
    let image = image()?;
    Some(provisioned(&image, dir).0)
}

#[test]
fn the_link_survives_each_fault() {
    let dir = tempfile::tempdir().unwrap();
    let Some(image) = flashed_image(dir.path()) else { return };
    let mut link = boot(&image);
    let short = Duration::from_millis(1500);
    // A corrupted frame: the robot answers BadFrame, the host sends again.
    let x = link.exchange(&frame(1), short, 2, Some(Fault::Corrupt)).unwrap();
    assert_eq!((x.reply.seq, x.reply.status, x.attempts), (1, ControlStatus::Ok, 2));
    // Garbage on the line: answered with BadFrame, and the robot keeps serving.
    link.send_raw(b"\x13\x37garbage\x00").unwrap();
    let r = link.next_reply(Duration::from_secs(10)).unwrap().unwrap();
    assert!(matches!(r, RobotFrame::Control(c) if c.status == ControlStatus::BadFrame), "{r:?}");
    // A dropped frame: no answer within the deadline, the retry gets through.
    let x = link.exchange(&frame(2), short, 2, Some(Fault::Drop)).unwrap();
    assert_eq!((x.reply.seq, x.attempts), (2, 2));
    // A reply that never comes (the robot hangs): fails within the deadlines, no hang.
    let pid = link.pid().to_string();
    assert!(Command::new("kill").args(["-STOP", &pid]).status().unwrap().success());
    let started = Instant::now();
    let e = link.exchange(&frame(3), Duration::from_millis(300), 2, None).unwrap_err();
    assert_eq!(e, HilError::Timeout { attempts: 3 });
    assert!(started.elapsed() < Duration::from_secs(5));
    let _ = Command::new("kill").args(["-CONT", &pid]).status();
    // A robot that died: fails at once.
    link.kill();
    assert_eq!(link.exchange(&frame(4), short, 2, None).unwrap_err(), HilError::Died);
}

/// Kills robot 0's QEMU process at step 10 of a run.
struct KillAt(HilRemote);

impl Remote for KillAt {
    fn handles(&self, robot: usize) -> bool {
        self.0.handles(robot)
    }
    fn control<const D: usize>(&mut self, sensed: SensedRobot<'_, D>) -> Option<Vector<D>> {
        if sensed.step == 10 && sensed.robot == 0 {
            self.0.kill(0);
        }
        self.0.control(sensed)
    }
}

#[test]
fn a_run_goes_on_when_a_robot_dies_and_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    let Some(image) = flashed_image(dir.path()) else { return };
    let links = vec![boot(&image), boot(&image)];
    let scenario = Scenario::paper_free();
    let params = scenario.params.validate().unwrap();
    // The image's blob has other gains than Table I: use the same for the native robots.
    let gains = record(RobotModel::PAPER).gains.validate().unwrap();
    let spec = RunSpec { steps: 25, ..RunSpec::new(scenario, params, gains, 20) };
    let mut remote = KillAt(HilRemote::new(links, Duration::from_secs(5), 2));
    let mut out = Recording::default();
    run_observed(&spec, &mut remote, &mut out).unwrap();
    assert_eq!(out.steps.len(), 26, "the run finished");
    let stats = &remote.0.stats;
    assert_eq!(stats.failed_robots.len(), 1, "{:?}", stats.failed_robots);
    assert_eq!((stats.failed_robots[0].robot, stats.failed_robots[0].step), (0, 10));
    assert_eq!(stats.frames_failed, 1);
    assert_eq!(stats.frames_sent, 25 + 11, "robot 1 every step, robot 0 until it failed");
    // The fallback is the native controller, which is what the image runs: the run equals the native one.
    let mut native = Recording::default();
    run_observed(&spec, &mut NoRemote, &mut native).unwrap();
    assert_eq!(native.states, out.states);
}

#[test]
fn hil_run_of_the_paper_scenario_equals_the_native_run() {
    let Some(image) = image() else { return };
    let r = flocktune(&[
        "hil",
        "--image",
        image.to_str().unwrap(),
        "--gains",
        "paper",
        "--mcu",
        "3",
        "--agents",
        "45",
        "--json",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    println!("{v}");
    assert_eq!(v["gains_from_image"], false);
    assert_eq!(v["gains"]["c1a"].as_f64().map(|x| x as f32), Some(Gains::paper(45).unwrap().c1a));
    assert_eq!(v["identical_to_native"], true);
    assert_eq!(v["max_abs_difference"], 0.0);
    assert_eq!(v["mcu_robots"], 3);
    assert_eq!(v["frames_sent"], 1200);
    assert_eq!(v["frames_failed"], 0);
    assert!(v["mean_round_trip_us"].as_f64().unwrap() > 0.0);
}

#[test]
fn hil_run_with_limits_and_disturbances_equals_the_native_run() {
    let Some(image) = image() else { return };
    // Noise, delay, loss, saturation and lag all at work; the QEMU robots
    // clamp their own command to the blob's acceleration limit.
    let r = flocktune(&[
        "hil",
        "--image",
        image.to_str().unwrap(),
        "--gains",
        "paper",
        "--mcu",
        "3",
        "--agents",
        "45",
        "--scenario",
        "paper-obstacles",
        "--steps",
        "200",
        "--robot",
        "small-ground",
        "--disturbance",
        "realistic",
        "--json",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    println!("{v}");
    assert_eq!(v["identical_to_native"], true);
    assert_eq!(v["max_abs_difference"], 0.0);
    assert_eq!(v["frames_sent"], 600);
    assert_eq!(v["frames_failed"], 0);
}

#[test]
fn hil_run_with_the_safety_filter_equals_the_native_run() {
    let Some(image) = image() else { return };
    // Table I's gains collide in every trial without the filter, so the
    // filters of the QEMU robots have work to do; each must do it exactly
    // as its native twin does.
    let hil = |filter: bool| -> serde_json::Value {
        let image = image.to_str().unwrap();
        let mut args = vec![
            "hil",
            "--image",
            image,
            "--gains",
            "paper",
            "--mcu",
            "3",
            "--agents",
            "45",
            "--steps",
            "200",
            "--max-accel",
            "100",
        ];
        if filter {
            args.push("--safety-filter");
        }
        args.push("--json");
        let r = flocktune(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
        println!("{v}");
        assert_eq!(v["safety_filter"], filter);
        assert_eq!(v["identical_to_native"], true);
        assert_eq!(v["max_abs_difference"], 0.0);
        assert_eq!(v["frames_failed"], 0);
        v
    };
    let (with, without) = (hil(true), hil(false));
    let changed = |v: &serde_json::Value| {
        v["filtered_by_mcu"].as_u64().unwrap() + v["braking_by_mcu"].as_u64().unwrap()
    };
    assert!(changed(&with) > 0, "the QEMU robots' filters never changed a command: the test shows nothing");
    // Without the filter nothing is filtered, and the run is another run.
    assert_eq!(changed(&without), 0);
    assert_ne!(without["cost_f_hil"], with["cost_f_hil"]);
}

/// 20 robots' gains made in `dir` under the realistic preset without loss
/// and sampled barriers kept within sight (and `flags`), unverified, signed
/// by a fleet key the image is provisioned to trust, as a robot's gains
/// are, and flashed into `image`: the ELF.
fn tuned_and_flashed(image: &Path, dir: &Path, flags: &[&str]) -> PathBuf {
    let tuned = dir.join("tuned");
    let quick = [
        "optimize",
        "--agents",
        "20",
        "--generations",
        "0",
        "--population",
        "4",
        "--layouts",
        "1",
        "--certify-trials",
        "0",
        "--theta2",
        "1000",
        "--robot",
        "small-ground",
        "--disturbance",
        "realistic",
        "--loss",
        "0",
        "--safety-filter",
        "--barriers",
        "sampled",
        "--keep-within-sight",
        "--out",
        tuned.to_str().unwrap(),
    ];
    let r = flocktune(&[&quick[..], flags].concat());
    assert!(r.status.success(), "{}", err(&r));
    std::fs::copy(tuned.join("gains-20.blob"), dir.join("tuned.blob")).unwrap();
    keygen(dir, "fleet");
    sign_with(dir, "tuned", "fleet", 1, "robot", &["--allow-unverified"]);
    let trust = dir.join("fleet.pub");
    let (r, elf) = flash(image, dir, "robot", &["--trust", trust.to_str().unwrap(), "--allow-unverified"]);
    assert!(r.status.success(), "{}", err(&r));
    elf
}

/// `hil` on `image` of 115 robots, 3 on QEMU, 300 steps, the realistic
/// robot and sensing without loss under the braking check (rule S14), in
/// a crowd where it refuses commands past its warm-up, with `extra` flags.
fn braking_crowd_args<'a>(image: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "hil",
        "--image",
        image,
        "--gains",
        "paper",
        "--mcu",
        "3",
        "--agents",
        "115",
        "--steps",
        "300",
        "--robot",
        "small-ground",
        "--disturbance",
        "realistic",
        "--loss",
        "0",
        "--safety-filter",
        "--barriers",
        "sampled",
        "--braking-check",
        "--keep-within-sight",
        "--json",
    ];
    args.extend_from_slice(extra);
    args
}

/// Runs [`braking_crowd_args`]' `hil`: identical to native, bit for bit,
/// and braking past the warm-up (each of the 3 QEMU robots counts its
/// periods from its first frame, as its native twin does from the start).
fn braking_crowd_hil(args: &[&str]) -> serde_json::Value {
    let (mcu, warm_up) = (3, 8);
    let r = flocktune(args);
    assert!(r.status.success(), "{}", err(&r));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    println!("{v}");
    assert_eq!(
        (v["identical_to_native"].clone(), v["max_abs_difference"].clone(), v["frames_failed"].clone()),
        (true.into(), 0.0.into(), 0.into()),
        "{v}"
    );
    let braking = v["braking_by_mcu"].as_u64().unwrap();
    assert!(braking > mcu * warm_up, "only the warm-up braked ({braking}): the test shows nothing");
    v
}

/// Gains tuned with `flags` ([`tuned_and_flashed`] into `image`), run by
/// `hil` of 2 robots on QEMU from the image's own gains: identical to native.
fn own_gains_hil(image: &Path, dir: &Path, flags: &[&str]) -> serde_json::Value {
    let elf = tuned_and_flashed(image, dir, flags);
    let r = flocktune(&["hil", "--image", elf.to_str().unwrap(), "--mcu", "2", "--steps", "100", "--json"]);
    assert!(r.status.success(), "{}", err(&r));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(
        (v["identical_to_native"].clone(), v["frames_failed"].clone(), v["gains_from_image"].clone()),
        (true.into(), 0.into(), true.into()),
        "{v}"
    );
    v
}

#[test]
fn hil_run_under_the_braking_check_equals_the_native_run() {
    let Some(image) = image() else { return };
    // The realistic robot and sensing without loss under the braking check
    // (rule S14), in a crowd where it refuses commands past its warm-up:
    // each QEMU robot counts its periods from its first frame, as its
    // native twin does from the start.
    let image = image.to_str().unwrap();
    // Braking past the warm-up: the check refused commands, on the MCU as natively.
    let _ = braking_crowd_hil(&braking_crowd_args(image, &[]));
    // A blob made under the check, signed and flashed: the image runs its
    // own gains under it (a version-7 blob, its world of cooperation 2).
    let dir = tempfile::tempdir().unwrap();
    let v = own_gains_hil(Path::new(image), dir.path(), &["--braking-check"]);
    assert_eq!(std::fs::read(dir.path().join("tuned.blob")).unwrap()[4..6], 7u16.to_le_bytes());
    let warm_up = 8;
    assert!(v["braking_by_mcu"].as_u64().unwrap() >= 2 * warm_up, "{v}");
}

/// The full image built with the `sent-accelerations` feature
/// (`FLOCKTUNE_SENDING_IMAGE`, built by `bash .ci/run`).
fn sending_image() -> Option<PathBuf> {
    other_image("FLOCKTUNE_SENDING_IMAGE")
}

#[test]
fn hil_run_with_accelerations_sent_equals_the_native_run() {
    let Some(image) = sending_image() else { return };
    // Rule S15 on the MCU: each robot's sense frame carries the
    // accelerations its neighbours sent (variant 2), and the braking check
    // bounds them from those, as the native twin does.
    let image = image.to_str().unwrap();
    let mut args = braking_crowd_args(image, &["--send-accelerations"]);
    let v = braking_crowd_hil(&args);
    // Most frames carried them (one whose robot keeps no neighbour, as
    // while the flock gathers, carries none).
    let carried = v["frames_with_accelerations"].as_u64().unwrap();
    assert!(carried > v["frames_sent"].as_u64().unwrap() / 2, "{v}");
    // The image built without the feature is refused for such a run.
    let plain = self::image().unwrap();
    args[2] = plain.to_str().unwrap();
    let r = flocktune(&args);
    assert!(!r.status.success());
    assert!(err(&r).contains("its sent-accelerations feature"), "{}", err(&r));
    assert!(err(&r).contains("an image built with --features sent-accelerations"), "{}", err(&r));
    // Gains made under S15, signed and flashed into this image, run as natively.
    let dir = tempfile::tempdir().unwrap();
    let _ = own_gains_hil(Path::new(image), dir.path(), &["--braking-check", "--send-accelerations"]);
}

#[test]
fn hil_run_with_sampled_barriers_equals_the_native_run() {
    let Some(image) = image() else { return };
    // The realistic robot and sensing without loss (rule S13's memory
    // needs neighbour identities, which sense frames do not carry): delay,
    // noise, lag and the exact motion, neighbours not counted on, speeds
    // kept within sight. Each QEMU robot predicts its own state from the
    // commands it answered, as its native twin does.
    let image = image.to_str().unwrap();
    let args = [
        "hil",
        "--image",
        image,
        "--gains",
        "paper",
        "--mcu",
        "3",
        "--agents",
        "45",
        "--steps",
        "200",
        "--robot",
        "small-ground",
        "--disturbance",
        "realistic",
        "--loss",
        "0",
        "--safety-filter",
        "--barriers",
        "sampled",
        "--uncooperative-neighbours",
        "1",
        "--keep-within-sight",
    ];
    let r = flocktune(&[&args[..], &["--json"]].concat());
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    println!("{v}");
    assert_eq!(v["safety_filter"], true);
    assert_eq!(v["identical_to_native"], true);
    assert_eq!(v["max_abs_difference"], 0.0);
    assert_eq!(v["frames_failed"], 0);
    let changed = v["filtered_by_mcu"].as_u64().unwrap() + v["braking_by_mcu"].as_u64().unwrap();
    assert!(changed > 0, "the QEMU robots' filters never changed a command: the test shows nothing");
    // With loss, refused before any robot boots, and said why.
    let lossy: Vec<&str> = args.iter().map(|a| if *a == "0" { "0.05" } else { a }).collect();
    let r = flocktune(&lossy);
    assert!(!r.status.success());
    assert!(err(&r).contains("sense frames carry no neighbour identities"), "{}", err(&r));
    // A blob tuned under them, flashed: the image runs its own gains under
    // their barriers, as its native twin does; a flag that changes them is
    // refused rather than compared with another world.
    let dir = tempfile::tempdir().unwrap();
    let elf = tuned_and_flashed(Path::new(image), dir.path(), &[]);
    assert_eq!(std::fs::read(dir.path().join("tuned.blob")).unwrap()[4..6], 6u16.to_le_bytes());
    let own = ["hil", "--image", elf.to_str().unwrap(), "--mcu", "2", "--steps", "100", "--json"];
    let r = flocktune(&own);
    assert!(r.status.success(), "{}", err(&r));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(
        (v["identical_to_native"].clone(), v["frames_failed"].clone()),
        (true.into(), 0.into()),
        "{v}"
    );
    let r = flocktune(&[&own[..], &["--barriers", "continuous"]].concat());
    assert!(!r.status.success());
    assert!(err(&r).contains("the image's gains run the safety filter, its barriers sampled"), "{}", err(&r));
    let r = flocktune(&[&own[..], &["--delay", "3"]].concat());
    assert!(!r.status.success());
    assert!(err(&r).contains("hil compares each robot with its native twin in one world"), "{}", err(&r));
}

#[test]
fn hil_runs_of_the_obstacle_and_3d_scenarios_equal_the_native_runs() {
    let Some(image) = image() else { return };
    let sine_3d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/sine-3d.toml");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("hil");
    for scenario in ["paper-obstacles", sine_3d.to_str().unwrap()] {
        let r = flocktune(&[
            "hil",
            "--image",
            image.to_str().unwrap(),
            "--gains",
            "paper",
            "--mcu",
            "3",
            "--agents",
            "45",
            "--scenario",
            scenario,
            "--json",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{scenario}: {}", String::from_utf8_lossy(&r.stderr));
        let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
        println!("{scenario}: {v}");
        assert_eq!(v["identical_to_native"], true, "{scenario}");
        assert_eq!(v["max_abs_difference"], 0.0, "{scenario}");
        assert_eq!(v["frames_failed"], 0, "{scenario}");
        let obstacle_frames = v["frames_with_obstacles"].as_u64().unwrap();
        assert!(obstacle_frames > 0, "{scenario}: the QEMU robots never sensed an obstacle");
        // --out: the HIL run's folder, its figures, and a report with the HIL results.
        let saved: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("hil.json")).unwrap()).unwrap();
        assert_eq!(saved, v);
        let report = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(
            report.contains("## Hardware in the loop") && report.contains("| yes, bit for bit | 0 | 1200 |"),
            "{report}"
        );
        for f in ["snapshots.png", "distances.svg", "com_error.png", "trajectories.csv"] {
            assert!(out.join(f).exists(), "{scenario}: {f}");
        }
    }
}

#[test]
fn hil_runs_the_gains_in_the_image_it_is_given_and_fails_when_its_robots_fail() {
    let Some(image) = image() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (robot, _) = provisioned(&image, dir.path());
    // No --gains: the image's own gains (and flock size), not Table I's.
    let r = flocktune(&["hil", "--image", robot.to_str().unwrap(), "--mcu", "2", "--steps", "50", "--json"]);
    assert!(r.status.success(), "{}", err(&r));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["gains_from_image"], true);
    assert_eq!(v["gains"]["c1a"].as_f64().map(|x| x as f32), Some(33.0), "{v}");
    assert_eq!((v["agents"].as_u64(), v["identical_to_native"].as_bool()), (Some(45), Some(true)));
    assert!(err(&r).contains("the robots run the image's gains: 45 robots"), "{}", err(&r));
    // An image without gains, and no --gains: said, not Table I's run silently.
    let r = flocktune(&["hil", "--image", image.to_str().unwrap(), "--mcu", "1", "--steps", "5"]);
    assert!(!r.status.success() && err(&r).contains("the image runs no gains"), "{}", err(&r));
    // Every QEMU robot failed (no answer within a microsecond's deadline):
    // the run finishes on native controllers, and the command fails naming them.
    let r = flocktune(&[
        "hil",
        "--image",
        robot.to_str().unwrap(),
        "--mcu",
        "2",
        "--steps",
        "5",
        "--deadline-ms",
        "1",
        "--retries",
        "0",
        "--json",
    ]);
    assert!(
        !r.status.success(),
        "a run whose robots all failed passed: {}",
        String::from_utf8_lossy(&r.stdout)
    );
    assert!(
        err(&r).contains("2 of 2 QEMU robots failed") && err(&r).contains("robot 0 at step"),
        "{}",
        err(&r)
    );
}

/// What the measuring image named by the environment variable `var`
/// (`bash .ci/run` sets it) prints under `-icount shift=0`, its run
/// checked to end well.
fn measuring_run(var: &str) -> String {
    let measure = PathBuf::from(std::env::var_os(var).unwrap_or_else(|| panic!("bash .ci/run sets {var}")));
    let board = Image::read(&measure).expect("a flocktune image").board();
    let out = Command::new("qemu-system-arm")
        .args(flocktune::hil::qemu_machine(board))
        .args(["-serial", "null", "-icount", "shift=0", "-kernel"])
        .arg(&measure)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    println!("{text}");
    assert!(out.status.success(), "{text}");
    text
}

/// The stack high-water mark a measuring run reports, bytes.
fn high_water(text: &str) -> u64 {
    text.lines()
        .find_map(|l| l.strip_prefix("stack high-water: "))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("a high-water line")
}

/// The number that starts the line of a measuring run after `prefix`, and
/// the rest of that line.
fn leading_count<'a>(text: &'a str, prefix: &str) -> (u64, &'a str) {
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix(prefix))
        .unwrap_or_else(|| panic!("a `{prefix}` line: {text}"));
    (line.split(' ').next().and_then(|n| n.parse().ok()).expect("instructions"), line)
}

/// The image's stack budget, bytes (`firmware/image/budget.toml`).
fn stack_budget() -> u64 {
    let budget: toml::Value = toml::from_str(
        &std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware/image/budget.toml"))
            .unwrap(),
    )
    .unwrap();
    budget["ram"]["stack"].as_integer().unwrap() as u64
}

#[test]
fn stack_high_water_mark_and_cost_of_the_worst_case_with_accelerations_sent() {
    let Some(_) = image() else { return };
    let text = measuring_run("FLOCKTUNE_MEASURE_SENDING_IMAGE");
    // Rule S15's worst case: nine sense frames of variant 2 through the
    // link, every neighbour sending, the check past its warm-up, then an
    // update taken.
    assert!(
        text.contains("worst case with the braking check with accelerations sent:\nworst case: capacity 64/8; 64 neighbours, 8 obstacles in the frame; status Braking"),
        "{text}"
    );
    assert!(
        text.contains("worst case: the update's commit answered Installed { slot: 1, sequence: 8 }"),
        "{text}"
    );
    let used = high_water(&text);
    // Within the 16 KiB budget, as the default image (docs/memory.md).
    assert!(used <= stack_budget(), "stack {used} bytes, budget {}", stack_budget());
    assert_eq!(used, 16_044, "stack high-water of the image with sent accelerations (docs/memory.md)");
    for (dimension, pinned) in [(2, 613_798), (3, 666_242)] {
        let (check, line) =
            leading_count(&text, &format!("braking check with accelerations sent, {dimension}-D: "));
        assert_eq!(check, pinned, "{dimension}-D braking check with accelerations sent (docs/results.md)");
        assert!(line.contains("(Infeasible, 64 neighbours kept, 8 walls)"), "{line}");
    }
}

#[test]
fn stack_high_water_mark_and_cost_of_the_worst_case() {
    let Some(_) = image() else { return };
    let text = measuring_run("FLOCKTUNE_MEASURE_IMAGE");
    // The worst case with each barrier: the continuous ones filter the
    // command, the sampled ones (the realistic world's) find no command
    // that keeps the crowded frame safe and brake, and so does the braking
    // check on the frame after its warm-up (every candidate checked
    // against every pair).
    assert!(
        text.contains("worst case with the continuous barriers:\nworst case: capacity 64/8; 64 neighbours, 8 obstacles in the frame; status Filtered"),
        "{text}"
    );
    assert!(
        text.contains("worst case with the sampled barriers:\nworst case: capacity 64/8; 64 neighbours, 8 obstacles in the frame; status Braking"),
        "{text}"
    );
    assert!(
        text.contains("worst case with the braking check:\nworst case: capacity 64/8; 64 neighbours, 8 obstacles in the frame; status Braking"),
        "{text}"
    );
    // Each worst case then takes a certified gain update over the link,
    // which the robot writes into its other slot and runs: that path is
    // within the high-water mark too.
    for sequence in [2, 4, 6] {
        assert!(
            text.contains(&format!(
                "worst case: the update's commit answered Installed {{ slot: 1, sequence: {sequence} }}"
            )),
            "{text}"
        );
    }
    let used = high_water(&text);
    let limit = stack_budget();
    assert!(used > 1024 && used <= limit, "stack {used} bytes, budget {limit}");
    // SysTick counts one tick per 40 instructions under -icount shift=0: checked on a known loop.
    assert!(text.contains("calibration: 2000000 instructions in 50000 ticks"), "{text}");
    let per_step: u64 = text
        .lines()
        .find_map(|l| l.split(" instructions per u_i").next().filter(|_| l.contains("instructions per u_i")))
        .and_then(|l| l.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("an instructions line");
    // Deterministic for a given build (QEMU counts instructions, not time):
    // the figure docs/memory.md records. A change to the firmware or its
    // compiler moves it; update both together.
    assert_eq!(per_step, 25_187, "instructions per control step (docs/memory.md)");
    assert!(text.contains("phases of a bare 3-D controller: sense "), "{text}");
    // The safety filter on the same full frame (docs/robot-model.md).
    let filter: u64 = text
        .lines()
        .find_map(|l| l.strip_prefix("safety filter: "))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("a safety filter line");
    assert_eq!(filter, 18_835, "instructions per filtered u_i (docs/robot-model.md)");
    // Both barriers on the same sensed frame in 2-D and 3-D: the continuous
    // ones and the sampled ones derived for the realistic robot's world
    // (docs/robot-model.md, "Sampled barriers on the MCU").
    for (dimension, pinned) in [(2, (13_725, 77_964)), (3, (19_024, 105_476))] {
        let line = text
            .lines()
            .find_map(|l| l.strip_prefix(&format!("barriers, {dimension}-D: continuous ")))
            .unwrap_or_else(|| panic!("a {dimension}-D barriers line: {text}"));
        let continuous: u64 = line.split(',').next().and_then(|n| n.parse().ok()).expect("continuous");
        let sampled: u64 = line
            .split("sampled ")
            .nth(1)
            .and_then(|l| l.split(' ').next())
            .and_then(|n| n.parse().ok())
            .expect("sampled");
        assert_eq!((continuous, sampled), pinned, "{dimension}-D barriers (docs/robot-model.md)");
    }
    // The braking check (rule S14) on the same frame past its warm-up,
    // every candidate failing (docs/results.md): its instructions, and its
    // stack, which the whole path's high-water mark above covers.
    for (dimension, pinned) in [(2, 640_034), (3, 714_052)] {
        let (check, line) = leading_count(&text, &format!("braking check, {dimension}-D: "));
        assert_eq!(check, pinned, "{dimension}-D braking check (docs/results.md)");
        assert!(line.contains("(Infeasible, 64 neighbours kept, 0 dropped, 8 walls)"), "{line}");
        let stack: u64 = line
            .split("stack ")
            .nth(1)
            .and_then(|l| l.split(' ').next())
            .and_then(|n| n.parse().ok())
            .expect("the check's stack");
        assert!(stack > 1024 && stack < used, "{dimension}-D braking check: stack {stack}, path {used}");
    }
    // The boot-time check of a signed blob (docs/memory.md): it accepts the
    // good blob and refuses the tampered one on the MCU too (salty's
    // Cortex-M4 assembly, not the portable code the host tests run).
    let line = text.lines().find_map(|l| l.strip_prefix("signature check: ")).expect("a signature line");
    assert!(line.starts_with("accepted true, tampered refused true; "), "{line}");
    let number = |after: &str| -> u64 {
        line.split(after).next().and_then(|l| l.rsplit(' ').next()).and_then(|n| n.parse().ok()).unwrap()
    };
    assert_eq!(number(" instructions"), 2_958_080, "instructions per signature check (docs/memory.md)");
    let stack = number(" bytes below its caller");
    assert!(stack > 1024 && stack <= limit, "signature check: stack {stack} bytes, budget {limit}");
}

/// The controller-only image (`FLOCKTUNE_CONTROLLER_IMAGE`, built by
/// `bash .ci/run` at capacity 32/8 for 3-D flocks, without the safety
/// filter, keys or updates).
fn controller_image() -> Option<PathBuf> {
    other_image("FLOCKTUNE_CONTROLLER_IMAGE")
}

#[test]
fn the_controller_only_image_runs_its_dimension_and_takes_no_updates() {
    use flocktune_shared::update::{UpdateRefusal, UpdateReply, UpdateRequest};
    let Some(image) = controller_image() else { return };
    // Built without the older versions' readers, it says it reads blobs of
    // versions 6 and 7 only (the full image, 1 to 7), which flash holds it to.
    let reads = |path: &Path| flocktune::image::Image::read(path).unwrap().reads_blob_versions();
    assert_eq!((reads(&image), reads(&self::image().unwrap())), ((6, 7), (1, 7)));
    // Within the flash of the part it is built for (firmware/image/budget.toml).
    let budget: toml::Value = toml::from_str(
        &std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware/image/budget.toml"))
            .unwrap(),
    )
    .unwrap();
    let elf = std::fs::read(&image).unwrap();
    let file = object::File::parse(&*elf).unwrap();
    let code: u64 = [".vector_table", ".text", ".rodata"]
        .iter()
        .filter_map(|n| object::Object::section_by_name(&file, n))
        .map(|s| object::ObjectSection::size(&s))
        .sum();
    let limit = budget["controller"]["code"].as_integer().unwrap() as u64;
    println!("controller-only image: flash {code} bytes (budget {limit})");
    assert!(code <= limit, "the controller-only image takes {code} bytes of flash, over its {limit}");
    let dir = tempfile::tempdir().unwrap();
    // 2-D gains are refused for an image that serves 3-D flocks only.
    let _ = good_blob(dir.path());
    let (refused, _) = flash(&image, dir.path(), "g", &["--allow-unverified"]);
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("gains for a 2-D flock, and this firmware image serves 3-D flocks only"),
        "{stderr}"
    );
    // 3-D gains run, answered as the native controller of the same
    // capacity answers them, bit for bit; the image checks their
    // certificate under its own policy, as the host does.
    let blob_path = dir.path().join("s.blob");
    certified(dir.path(), "s", GainRecord { dimension: 3, ..record(RobotModel::PAPER) }, certificate(0));
    let (flashed, elf) = flash(&image, dir.path(), "s", &[]);
    assert!(flashed.status.success(), "{}", String::from_utf8_lossy(&flashed.stderr));
    let mut link = boot(&elf);
    assert_eq!(link.boot_line, "flocktune-image: gains ok: 45 robots, 3-D, scenario paper-free, certified, risk per run at most 2.96 % (95 % confidence)");
    let spatial = SenseFrame { dimension: 3, ..frame(4) };
    let x = link.exchange(&spatial, Duration::from_secs(10), 0, None).unwrap();
    let valid = flocktune_firmware::deploy::blob::decode(&std::fs::read(&blob_path).unwrap()).unwrap();
    let mut native: Responder<32, 8> = Responder::for_blob(&valid);
    assert_eq!(x.reply.status, ControlStatus::Ok);
    assert_eq!(x.reply.u.map(f32::to_bits), native.respond(&spatial).u.map(f32::to_bits));
    let x = link.exchange(&frame(5), Duration::from_secs(10), 0, None).unwrap();
    assert_eq!(x.reply.status, ControlStatus::BadDimension);
    // It has no keys: every update step is refused, and it keeps serving.
    let reply = link.update_step(&UpdateRequest::Status, Duration::from_secs(10), 0).unwrap();
    assert_eq!(reply, UpdateReply::Refused(UpdateRefusal::NoKeys));
    let x = link.exchange(&spatial, Duration::from_secs(10), 0, None).unwrap();
    assert_eq!(x.reply.status, ControlStatus::Ok);
    drop(link);
    // Gains edited after their certification: the image says so at boot.
    let mut edited = GainRecord { dimension: 3, ..certify(record(RobotModel::PAPER), certificate(0)) };
    edited.gains.c1a = 5000.0;
    let raw = dir.path().join("edited.elf");
    with_slot(&image, &encoded(&edited), &raw);
    let line = boot(&raw).boot_line.clone();
    assert_eq!(
        line,
        "flocktune-image: gains ok: 45 robots, 3-D, scenario paper-free, UNVERIFIED gains (the certificate does not match the gains)"
    );
}

/// `flocktune hil ... | head -1`: once its QEMU robots are gone, `hil`
/// writes only its report, and a reader that stops reading ends it there
/// quietly (by SIGPIPE, as Unix tools do), not by a panic; its run folder
/// is written first, whole.
#[cfg(unix)]
#[test]
fn hil_piped_into_a_reader_that_stops_ends_quietly_with_its_folder_written() {
    let Some(image) = image() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_flocktune"))
        .args(["hil", "--image", image.to_str().unwrap(), "--gains", "paper", "--mcu", "1", "--agents", "20"])
        .args(["--steps", "10", "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let done = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert!(!err.contains("panicked") && done.status.code() != Some(101), "{err}");
    assert!(out.join("hil.json").is_file(), "{err}");
}

/// The STM32F405 board image (`FLOCKTUNE_BOARD_IMAGE`, built by `bash .ci/run`).
fn board_image() -> Option<PathBuf> {
    other_image("FLOCKTUNE_BOARD_IMAGE")
}

#[test]
fn the_stm32f405_image_runs_signed_gains_on_its_board_as_natively_and_keeps_them_when_its_flash_fails() {
    use flocktune::hil::{push_update, Expected, UpdateError, UpdateOptions};
    use flocktune_firmware::deploy::board::Board;
    use flocktune_firmware::deploy::slots::SlotId;
    use flocktune_shared::update::UpdateRefusal;
    let Some(board) = board_image() else { return };
    // Its gain slots and key stores at the starts of flash sectors 1 to 4.
    let elf = Image::read(&board).unwrap();
    assert_eq!(elf.board(), Board::Stm32f405);
    let s = elf.sections();
    assert_eq!(s.slot_a.address, 0x0801_0000);
    let signed = s.signed.expect("the board image takes signed updates");
    let addresses = (signed.slot_b.address, signed.keys_a.address, signed.keys_b.address);
    assert_eq!(addresses, (0x0800_8000, 0x0800_C000, 0x0800_4000));
    // Without keys it fails closed, as the other board's image does.
    let mut link = boot(&board);
    assert_eq!(link.boot_line, NO_KEYS);
    let x = link.exchange(&frame(5), Duration::from_secs(10), 0, None).unwrap();
    assert_eq!(x.reply.status, ControlStatus::NoGains);
    drop(link);
    // Table I's gains on 45 robots, 2 of them on the board, 200 steps.
    let r = flocktune(&[
        "hil",
        "--image",
        board.to_str().unwrap(),
        "--gains",
        "paper",
        "--mcu",
        "2",
        "--agents",
        "45",
        "--steps",
        "200",
        "--json",
    ]);
    assert!(r.status.success(), "{}", err(&r));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(
        (v["identical_to_native"].as_bool(), v["max_abs_difference"].as_f64()),
        (Some(true), Some(0.0))
    );
    assert_eq!((v["frames_sent"].as_u64(), v["frames_failed"].as_u64()), (Some(400), Some(0)));
    // Signed gains flashed into it boot, and a HIL run of its own gains
    // equals the native one.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (robot, key) = provisioned(&board, d);
    let line = format!(
        "flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free, certified, risk per run at most \
         2.96 % (95 % confidence), signed by key {key}, sequence 1"
    );
    let r = flocktune(&["hil", "--image", robot.to_str().unwrap(), "--mcu", "2", "--steps", "200", "--json"]);
    assert!(r.status.success(), "{}", err(&r));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(
        (v["gains_from_image"].as_bool(), v["identical_to_native"].as_bool()),
        (Some(true), Some(true))
    );
    // QEMU models the chip's flash as read-only memory and its flash
    // controller not at all: an update over the link is written, reads
    // back wrong, and is refused, the running gains kept (tests/board.rs
    // in the firmware crate runs the same path against a model of the
    // chip's flash, with power cuts).
    let mut link = boot(&robot);
    assert_eq!(link.boot_line, line);
    let s2 = sign(d, "g", "fleet", 2, "s2");
    let e = push_update(
        &mut link,
        &s2,
        Expected::Gains { slot: SlotId::B, sequence: 2 },
        UpdateOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, UpdateError::Refused(UpdateRefusal::Flash)), "{e}");
    let x = link.exchange(&frame(6), Duration::from_secs(10), 0, None).unwrap();
    assert_eq!(x.reply.status, ControlStatus::Ok);
    drop(link);
    // flash puts its gains into the board image's slot at the board's address.
    let written = Image::read(&robot).unwrap();
    let (offset, len) = section(written.bytes(), ".gain_slot");
    let blob = std::fs::read(d.join("robot.blob")).unwrap();
    assert!(len >= blob.len() && written.bytes()[offset..offset + blob.len()] == blob[..]);
    // The raw binary a programmer that wants one takes, made with
    // docs/robot-board.md's command: it starts at 0x08000000, holds the
    // gains at slot A's offset, and boots under QEMU as the ELF does.
    let bin = d.join("robot.bin");
    let mut objcopy = Command::new("arm-none-eabi-objcopy");
    objcopy.args(["-O", "binary", "--gap-fill", "0xff"]);
    for name in [
        ".vector_table",
        ".trusted_keys_b",
        ".gain_slot_b",
        ".trusted_keys",
        ".gain_slot",
        ".text",
        ".rodata",
    ] {
        objcopy.args(["-j", name]);
    }
    match objcopy.arg(&robot).arg(&bin).status() {
        Ok(status) => assert!(status.success()),
        Err(_) if std::env::var_os("CI").is_some() => {
            panic!("arm-none-eabi-objcopy is missing (bash .ci/run installs it)")
        }
        Err(_) => return eprintln!("arm-none-eabi-objcopy not found: the .bin is not checked"),
    }
    let raw = std::fs::read(&bin).unwrap();
    // The command leaves .data out (else objcopy pads the file up to RAM's
    // address): it holds while the image has no initialised RAM.
    let data = object::File::parse(written.bytes()).unwrap().section_by_name(".data").map(|s| s.size());
    assert_eq!(data.unwrap_or(0), 0, "the image has initialised RAM: the .bin command needs it");
    let code_end = object::File::parse(written.bytes())
        .unwrap()
        .section_by_name(".rodata")
        .map(|s| s.address() + s.size());
    assert_eq!(Some(raw.len() as u64), code_end.map(|end| end - 0x0800_0000));
    assert_eq!(raw[0x1_0000..0x1_0000 + blob.len()], blob[..]);
    assert_eq!(raw[..8], written.bytes()[section(written.bytes(), ".vector_table").0..][..8]);
    assert_eq!(first_line_of(&bin).as_deref(), Some(line.as_str()));
}

/// The first line the board image `file` (an ELF or a raw binary) prints
/// on its link under QEMU's netduinoplus2, within 30 s.
fn first_line_of(file: &Path) -> Option<String> {
    use std::io::BufRead;
    let mut qemu = Command::new("qemu-system-arm")
        .args(["-machine", "netduinoplus2", "-display", "none", "-monitor", "none", "-serial", "stdio"])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(file)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = qemu.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        let _ = std::io::BufReader::new(stdout).read_line(&mut line);
        let _ = tx.send(line);
    });
    let line = rx.recv_timeout(Duration::from_secs(30)).ok();
    let _ = qemu.kill();
    let _ = qemu.wait();
    line.map(|l| l.trim_end().to_owned())
}

#[test]
fn the_stm32f405_image_keeps_its_stack_budget_and_runs_the_step_in_the_same_instructions() {
    let Some(_) = image() else { return };
    // The measuring build for the STM32F405 (its sections in RAM: QEMU's
    // flash for the chip is read-only), under netduinoplus2.
    let text = measuring_run("FLOCKTUNE_MEASURE_BOARD_IMAGE");
    for sequence in [2, 4, 6] {
        let installed =
            format!("worst case: the update's commit answered Installed {{ slot: 1, sequence: {sequence} }}");
        assert!(text.contains(&installed), "{text}");
    }
    let used = high_water(&text);
    let limit = stack_budget();
    assert!(used > 1024 && used <= limit, "stack {used} bytes, budget {limit}");
    // SysTick on the 168 MHz core clock: 2,000,000 instructions in 336,000 ticks.
    assert!(text.contains("calibration: 2000000 instructions in 336000 ticks"), "{text}");
    // The same code as on mps2-an386, built alike: the same instructions
    // per u_i (docs/memory.md, "Per board").
    let (per_step, _) = leading_count(&text, "control step: ");
    assert_eq!(per_step, 25_187, "instructions per control step on the STM32F405 (docs/memory.md)");
    assert_eq!(used, 15_268, "stack high-water mark on the STM32F405 (docs/memory.md)");
}

//! `flocktune flash`'s checks through the binary: it refuses gains that
//! are not certified under the image's policy (unverified, unsafe, on too
//! few trials, a certificate no honest verification could give, one that
//! no longer matches its gains), gains made for another robot, gains that
//! roll the image back and gains the image would not run, each with its
//! reason and without writing the output; `--allow-unverified` and
//! `--allow-rollback` override what they name, with a warning; no output
//! ever replaces an input or a key. The images are minimal ELF files with
//! the firmware's sections and policy marker, made here;
//! `host/tests/qemu.rs` boots the real one.

use flocktune_firmware::deploy::blob::{certify, encode, MAX_BLOB_LEN};
use flocktune_firmware::deploy::boot::policy_mark;
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_shared::certificate::{ScenarioFacts, SubjectDigest};
use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions, UpdateRule};
use flocktune_shared::robot::Disturbance;
use flocktune_shared::{Certificate, FlockParams, GainRecord, Gains, RobotModel};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SECTOR: usize = 4096;
/// Gain slot A's address, as in the firmware image.
const SLOT_A: u32 = 0x000F_F000;
/// Slot B, key sector A and key sector B, as in the firmware image.
const SIGNED: [(&str, u32); 3] =
    [(".gain_slot_b", 0x000F_D000), (".trusted_keys", 0x000F_E000), (".trusted_keys_b", 0x000F_C000)];

fn flocktune(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).output().expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A 32-bit little-endian ARM ELF file: a `.text` holding `text`, then one
/// erased 4 KiB section per `(name, address)`, each loaded at its address
/// by a segment of its own (program headers at the end of the file);
/// returns the file and each section's offset in it.
fn elf_with(text: &[u8], sections: &[(&str, u32)]) -> (Vec<u8>, Vec<usize>) {
    let mut names = b"\0.text\0.shstrtab\0".to_vec();
    let mut name_at = Vec::new();
    for (name, _) in sections {
        name_at.push(names.len() as u32);
        names.extend_from_slice(name.as_bytes());
        names.push(0);
    }
    let text_len = text.len().div_ceil(4) * 4;
    let first = (52 + text_len).div_ceil(SECTOR) * SECTOR;
    let offsets: Vec<usize> = (0..sections.len()).map(|i| first + i * SECTOR).collect();
    let names_offset = first + sections.len() * SECTOR;
    // Section headers are 4-aligned.
    let sh_offset = (names_offset + names.len()).div_ceil(4) * 4;
    let count = 3 + sections.len() as u16;
    let mut f = Vec::new();
    f.extend_from_slice(b"\x7fELF\x01\x01\x01\0\0\0\0\0\0\0\0\0");
    for half in [2u16, 40] {
        f.extend_from_slice(&half.to_le_bytes()); // executable, ARM
    }
    let ph_offset = sh_offset + 40 * count as usize;
    for word in [1u32, 0, ph_offset as u32, sh_offset as u32, 0x0500_0400] {
        f.extend_from_slice(&word.to_le_bytes()); // version, entry, program headers, sections, flags
    }
    for half in [52u16, 32, sections.len() as u16, 40, count, 2] {
        f.extend_from_slice(&half.to_le_bytes()); // header sizes, the segments and sections, names in the third
    }
    f.extend_from_slice(text);
    f.resize(first, 0);
    for _ in sections {
        f.extend(std::iter::repeat_n(0xFF, SECTOR));
    }
    f.extend_from_slice(&names);
    f.resize(sh_offset, 0);
    let section = |f: &mut Vec<u8>, words: [u32; 10]| {
        for w in words {
            f.extend_from_slice(&w.to_le_bytes());
        }
    };
    section(&mut f, [0; 10]);
    section(&mut f, [1, 1, 6, 0, 52, text.len() as u32, 0, 0, 4, 0]);
    section(&mut f, [7, 3, 0, 0, names_offset as u32, names.len() as u32, 0, 0, 1, 0]);
    for (i, (_, address)) in sections.iter().enumerate() {
        section(&mut f, [name_at[i], 1, 3, *address, offsets[i] as u32, SECTOR as u32, 0, 0, 4, 0]);
    }
    for (i, (_, address)) in sections.iter().enumerate() {
        let sector = SECTOR as u32;
        for w in [1u32, offsets[i] as u32, *address, *address, sector, sector, 6, 4] {
            f.extend_from_slice(&w.to_le_bytes()); // PT_LOAD, offset, addresses, sizes, RW, aligned
        }
    }
    (f, offsets)
}

/// The `.text` of an image built with the default policy (and, if
/// `filter`, the safety filter), reading the blob versions this build reads.
fn marks(filter: bool) -> Vec<u8> {
    let mut text = unmarked_versions(filter);
    text.extend_from_slice(&flocktune_firmware::deploy::boot::blob_versions_mark());
    text
}

/// [`marks`] of an image built before images said which blob versions
/// they read.
fn unmarked_versions(filter: bool) -> Vec<u8> {
    let mut text = [0x70, 0x47, 0x00, 0xbf].repeat(4); // bx lr; nop
    text.extend_from_slice(&policy_mark(GainPolicy::DEFAULT));
    if filter {
        text.extend_from_slice(&flocktune_firmware::deploy::boot::SAFETY_FILTER_MARK);
    }
    text
}

/// An image built without signed updates (the controller alone): slot A only.
fn controller_elf() -> Vec<u8> {
    elf_with(&marks(true), &[(".gain_slot", SLOT_A)]).0
}

/// An image built with signed updates: both slots and both key sectors.
fn signed_elf() -> Vec<u8> {
    let mut sections = vec![(".gain_slot", SLOT_A)];
    sections.extend(SIGNED);
    elf_with(&marks(true), &sections).0
}

/// 20 robots' gains, tuned on `paper-obstacles`, for `robot`.
fn record(robot: RobotModel) -> GainRecord {
    GainRecord {
        dimension: 2,
        agents: 20,
        params: FlockParams::PAPER,
        gains: Gains { c1a: 30.0, c2a: 20.0, c1b: 900.0, c2b: 50.0, c1t: 45.0, c2t: 30.0 },
        scenario: heapless::String::try_from("paper-obstacles").unwrap(),
        fitness: 0.2,
        seed: 1,
        robot,
        safety: None,
        world: None,
        certificate: None,
    }
}

/// A certificate of 100 trials on `paper-obstacles` as it runs, with
/// `contacts` and `entries` trials of contacts and obstacle entries.
fn certificate(contacts: u32, entries: u32) -> Certificate {
    let part = flocktune_shared::certificate::ScenarioTrials {
        scenario: heapless::String::try_from("paper-obstacles").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 2 },
        steps: 400,
        trials: 100,
        seed: 3,
        trials_with_contacts: contacts,
        trials_with_obstacle_entries: entries,
        worst_separation: if contacts > 0 { 0.5 } else { 1.1 },
        worst_clearance: Some(if entries > 0 { -0.2 } else { 0.7 }),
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

/// `certificate(0, 0)` with its one scenario's trials changed by `edit`.
fn clean_with(edit: impl FnOnce(&mut flocktune_shared::certificate::ScenarioTrials)) -> Certificate {
    let mut c = certificate(0, 0);
    edit(&mut c.scenarios[0]);
    c
}

fn encoded(r: &GainRecord) -> Vec<u8> {
    let mut out = [0u8; MAX_BLOB_LEN];
    let n = encode(r, &mut out).unwrap();
    out[..n].to_vec()
}

const PAPER: RobotModel = RobotModel::PAPER;
const SMALL_GROUND: RobotModel =
    RobotModel { radius: 0.5, max_speed: Some(60.0), max_accel: Some(100.0), actuator_lag: Some(0.05) };

struct Bench {
    dir: tempfile::TempDir,
    image: PathBuf,
}

impl Bench {
    fn new() -> Self {
        Self::with(controller_elf())
    }

    fn with(elf: Vec<u8>) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let image = dir.path().join("image.elf");
        std::fs::write(&image, elf).unwrap();
        Self { dir, image }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn s(&self, name: &str) -> String {
        self.path(name).to_str().unwrap().to_owned()
    }

    /// `bytes` as `name.blob`.
    fn blob(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let path = self.path(&format!("{name}.blob"));
        std::fs::write(&path, bytes).unwrap();
        path
    }

    /// `record` with `certificate` bound to it, as `name.blob`.
    fn certified(&self, name: &str, record: GainRecord, certificate: Certificate) -> PathBuf {
        self.blob(name, &encoded(&certify(record, certificate)))
    }

    fn flash_into(&self, image: &Path, blob: &Path, output: &Path, flags: &[&str]) -> Output {
        let mut args = vec![
            "flash",
            "--image",
            image.to_str().unwrap(),
            "--gains",
            blob.to_str().unwrap(),
            "-o",
            output.to_str().unwrap(),
        ];
        args.extend_from_slice(flags);
        flocktune(&args)
    }

    fn flash(&self, blob: &Path, output: &Path, flags: &[&str]) -> Output {
        self.flash_into(&self.image, blob, output, flags)
    }

    /// Flashing `blob` with `flags` fails naming every one of `needles`
    /// and writes nothing: no new file, and an existing one left as it was.
    fn refused(&self, blob: &Path, flags: &[&str], needles: &[&str]) -> String {
        let output = self.path("refused.elf");
        let _ = std::fs::remove_file(&output);
        let out = self.flash(blob, &output, flags);
        let err = stderr(&out);
        assert!(!out.status.success(), "{blob:?} {flags:?} was flashed");
        assert!(!err.contains("panicked"), "{err}");
        for n in needles.iter().chain(&["refusing to flash"]) {
            assert!(err.contains(n), "`{n}` not in: {err}");
        }
        assert!(!output.exists(), "a refused flash wrote {output:?}");
        std::fs::copy(&self.image, &output).unwrap();
        let before = std::fs::read(&output).unwrap();
        assert!(!self.flash(blob, &output, flags).status.success());
        assert_eq!(std::fs::read(&output).unwrap(), before, "the existing output was changed");
        assert!(std::fs::read_dir(self.dir.path()).unwrap().all(|e| {
            let name = e.unwrap().file_name();
            !name.to_string_lossy().contains("tmp")
        }));
        err
    }

    /// Flashing succeeds; the output is the image with `blob` at slot A's start.
    fn accepted(&self, blob: &Path, flags: &[&str]) -> Output {
        let output = self.path("robot.elf");
        let out = self.flash(blob, &output, flags);
        assert!(out.status.success(), "{}", stderr(&out));
        let bytes = std::fs::read(blob).unwrap();
        let mut expected = std::fs::read(&self.image).unwrap();
        let slot = flocktune::image::Image::parse(expected.clone()).unwrap().sections().slot_a;
        expected[slot.offset..slot.offset + bytes.len()].copy_from_slice(&bytes);
        assert_eq!(std::fs::read(&output).unwrap(), expected, "only the slot's first bytes change");
        std::fs::remove_file(&output).unwrap();
        out
    }
}

/// A version-1 blob (as the version-1 encoder wrote it): 45 robots, the
/// paper's parameters and 45-robot gains, scenario `paper-free`.
#[rustfmt::skip]
const V1_BLOB: [u8; 90] = [
    0x46, 0x54, 0x47, 0x42, 0x01, 0x00, 0x4e, 0x00, 0x02, 0x2d, 0x00, 0x00, 0xd0, 0x40, 0x9a, 0x99,
    0xf9, 0x40, 0xcd, 0xcc, 0xcc, 0x3d, 0x00, 0x00, 0xa0, 0x40, 0x00, 0x00, 0xa0, 0x40, 0xcd, 0xcc,
    0x4c, 0x3e, 0x66, 0x66, 0x66, 0x3f, 0x9a, 0x99, 0x79, 0x40, 0x8f, 0xc2, 0x95, 0x40, 0x62, 0x07,
    0x04, 0x42, 0x6f, 0x35, 0xc5, 0x41, 0xc5, 0x09, 0x6b, 0x44, 0x21, 0x56, 0x61, 0x42, 0x48, 0x59,
    0x38, 0x42, 0x11, 0xad, 0x0a, 0x42, 0x0a, 0x70, 0x61, 0x70, 0x65, 0x72, 0x2d, 0x66, 0x72, 0x65,
    0x65, 0x00, 0x00, 0x80, 0x3e, 0x01, 0xe7, 0xa3, 0x13, 0x0c,
];

#[test]
fn an_image_is_read_with_every_section_bounded() {
    use flocktune::image::{Image, ImageError};
    let image = Image::parse(controller_elf()).unwrap();
    assert!(!image.has_signed_updates() && image.runs_safety_filter());
    assert_eq!(image.sections().slot_a.address, u64::from(SLOT_A));
    assert_eq!(image.built_in_policy(), GainPolicy::DEFAULT);
    assert!(Image::parse(signed_elf()).unwrap().has_signed_updates());
    let refused =
        |text: &[u8], sections: &[(&str, u32)]| Image::parse(elf_with(text, sections).0).unwrap_err();
    // No policy marker: an image of an older flocktune.
    assert!(matches!(refused(&[0; 16], &[(".gain_slot", SLOT_A)]), ImageError::NoPolicyMark));
    // Some of the signed sections, not all.
    assert!(matches!(
        refused(&marks(false), &[(".gain_slot", SLOT_A), (".trusted_keys", 0xFE000)]),
        ImageError::PartialSections
    ));
    // Sections far apart (a 4 GiB span would be read into memory): not
    // where any board keeps them, so refused before their span is read.
    let mut far = vec![(".gain_slot", 0xFFFF_F000u32)];
    far.extend([(".gain_slot_b", 0x1000), (".trusted_keys", 0x2000), (".trusted_keys_b", 0x3000)]);
    assert!(matches!(refused(&marks(false), &far), ImageError::OffBoard { section: ".gain_slot", .. }));
    // Overlapping, or not sector-aligned.
    let mut overlap = vec![(".gain_slot", SLOT_A)];
    overlap.extend([(".gain_slot_b", SLOT_A), (".trusted_keys", 0xFE000), (".trusted_keys_b", 0xFC000)]);
    assert!(matches!(refused(&marks(false), &overlap), ImageError::OverlappingSections));
    assert!(matches!(
        refused(&marks(false), &[(".gain_slot", SLOT_A + 4)]),
        ImageError::BadSection(".gain_slot")
    ));
    // A section whose bytes lie past the end of the file.
    let (mut cut, _) = elf_with(&marks(false), &[(".gain_slot", SLOT_A)]);
    let sh_offset = u32::from_le_bytes(cut[32..36].try_into().unwrap()) as usize;
    let slot_header = sh_offset + 3 * 40;
    cut[slot_header + 16..slot_header + 20].copy_from_slice(&0x0FFF_FFF0u32.to_le_bytes());
    assert!(matches!(Image::parse(cut), Err(ImageError::BadSection(".gain_slot"))));
    assert!(matches!(Image::parse(b"not an elf".to_vec()), Err(ImageError::NotElf)));
}

#[test]
fn a_blob_of_a_version_the_image_does_not_read_is_refused() {
    use flocktune::image::Image;
    use flocktune_firmware::deploy::boot::BLOB_VERSIONS_MARK;
    use flocktune_shared::barriers::{Cooperation, World};
    // An image says which versions it reads; one of this build reads them all.
    let current = Image::parse(controller_elf()).unwrap();
    let all = (flocktune_firmware::deploy::blob::MIN_VERSION, flocktune_firmware::deploy::blob::VERSION);
    assert_eq!(current.reads_blob_versions(), all);
    // Flashing fails naming both, and writes nothing.
    let refused = |b: &Bench, blob: &Path, flags: &[&str], needles: &[&str]| {
        let output = b.path("refused.elf");
        let out = b.flash(blob, &output, flags);
        let err = stderr(&out);
        assert!(!out.status.success() && !err.contains("panicked"), "{blob:?} was flashed: {err}");
        for n in needles {
            assert!(err.contains(n), "`{n}` not in: {err}");
        }
        assert!(!output.exists(), "a refused flash wrote {output:?}");
    };
    // An image built without the older versions' readers (6 and 7 only): a version-1 blob.
    let mut text = unmarked_versions(true);
    text.extend_from_slice(&BLOB_VERSIONS_MARK);
    text.extend_from_slice(&[6, 0, 7, 0]);
    let b = Bench::with(elf_with(&text, &[(".gain_slot", SLOT_A)]).0);
    let v1 = b.blob("v1", &V1_BLOB);
    refused(
        &b,
        &v1,
        &["--allow-unverified"],
        &["the image reads gain blob format versions 6 to 7, and the blob is version 1", "legacy-blobs"],
    );
    // Nor does the host take such an image, its slot holding the blob, to
    // run it (`Image::running`, as the robot boots: `Slots::boot_reading`),
    // where an image reading every version runs it.
    let holding = |text: &[u8]| {
        let (mut elf, offsets) = elf_with(text, &[(".gain_slot", SLOT_A)]);
        elf[offsets[0]..offsets[0] + V1_BLOB.len()].copy_from_slice(&V1_BLOB);
        Image::parse(elf).unwrap().running().unwrap().map(|(slot, o)| (slot, o.blob.version()))
    };
    assert_eq!(holding(&text), None);
    assert_eq!(holding(&marks(true)), Some((flocktune_firmware::deploy::slots::SlotId::A, 1)));
    // Gains under the braking check are version 7, which an image built
    // before it does not read; every other blob stays version 6 for it.
    let world = World {
        dt: 0.02,
        update: UpdateRule::Exact,
        disturbance: Disturbance::NONE,
        cooperation: Cooperation::Braking,
        sight: None,
    };
    let braking = GainRecord {
        safety: Some(flocktune_shared::SafetySettings { margin: 0.2, gamma: 1.0 }),
        world: Some(world),
        ..record(SMALL_GROUND)
    };
    let old = Bench::with(elf_with(&unmarked_versions(true), &[(".gain_slot", SLOT_A)]).0);
    assert_eq!(Image::parse(std::fs::read(&old.image).unwrap()).unwrap().reads_blob_versions(), (1, 6));
    let flags = ["--allow-unverified", "--robot", "small-ground"];
    let seven = old.blob("braking", &encoded(&braking));
    assert_eq!(std::fs::read(&seven).unwrap()[4..6], 7u16.to_le_bytes());
    refused(
        &old,
        &seven,
        &flags,
        &[
            "the image reads gain blob format versions 1 to 6, and the blob is version 7",
            "build the image again",
        ],
    );
    // The same payload labelled version 6, as written before version 7:
    // it needs what version 7 needs.
    let mut labelled = std::fs::read(&seven).unwrap();
    labelled[4..6].copy_from_slice(&6u16.to_le_bytes());
    let end = labelled.len() - 4;
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&labelled[..end]);
    labelled[end..].copy_from_slice(&crc.to_le_bytes());
    let labelled = old.blob("labelled", &labelled);
    refused(&old, &labelled, &flags, &["versions 1 to 6, and the blob is version 7"]);
    let six = old.blob(
        "shared",
        &encoded(&GainRecord {
            world: Some(World { cooperation: Cooperation::Shared, ..world }),
            ..braking.clone()
        }),
    );
    old.accepted(&six, &flags);
    // An image of this build takes the version-7 blob.
    let b = Bench::new();
    let seven = b.blob("braking", &encoded(&braking));
    b.accepted(&seven, &flags);
    // But not gains whose check takes the accelerations neighbours send
    // (rule S15): an image without the sent-accelerations feature (no
    // marker) takes none.
    let sent = World { cooperation: Cooperation::BrakingWithAccelerations, ..world };
    let sent = b.blob("sent", &encoded(&GainRecord { world: Some(sent), ..braking.clone() }));
    refused(&b, &sent, &flags, &["this image is built without (its sent-accelerations feature)"]);
    // An image that carries the marker takes them.
    let mut text = marks(true);
    text.extend_from_slice(&flocktune_firmware::deploy::boot::SENT_ACCELERATIONS_MARK);
    let taking = Bench::with(elf_with(&text, &[(".gain_slot", SLOT_A)]).0);
    let sent = taking.blob("sent", &std::fs::read(&sent).unwrap());
    taking.accepted(&sent, &flags);
}

#[test]
fn unverified_gains_are_refused() {
    let b = Bench::new();
    let v1 = b.blob("v1", &V1_BLOB);
    b.refused(
        &v1,
        &[],
        &["unverified gains", "no verification certificate", "--allow-unverified flashes it anyway"],
    );
    // inspect says a version-1 blob's robot is the default, not stored.
    let shown = flocktune(&["inspect", v1.to_str().unwrap(), "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&shown.stdout).unwrap();
    assert_eq!((json["format_version"].as_u64(), json["robot_stored"].as_bool()), (Some(1), Some(false)));
    let plain = b.blob("plain", &encoded(&record(PAPER)));
    b.refused(&plain, &[], &["unverified gains: the blob carries no verification certificate"]);
}

#[test]
fn unsafe_certificates_are_refused_with_their_counts() {
    let b = Bench::new();
    let contacts = b.certified("contacts", record(PAPER), certificate(3, 0));
    b.refused(&contacts, &[], &["unsafe gains", "records contacts in 3 of 100 trials"]);
    let entries = b.certified("entries", record(PAPER), certificate(0, 2));
    b.refused(&entries, &[], &["unsafe gains", "records obstacle entries in 2 of 100 trials"]);
    let both = b.certified("both", record(PAPER), certificate(100, 7));
    b.refused(&both, &[], &["contacts in 100 and obstacle entries in 7 of 100 trials"]);
}

#[test]
fn certificates_no_honest_verification_could_give_are_refused() {
    let b = Bench::new();
    let claim = "a certificate no honest verification could give";
    // One-step trials.
    let one_step = b.certified("one-step", record(PAPER), clean_with(|p| p.steps = 1));
    b.refused(&one_step, &[], &[claim, "its trials are shorter than the scenario's run"]);
    // Another scenario than the gains are for.
    let mut free = record(PAPER);
    free.scenario = heapless::String::try_from("paper-free").unwrap();
    let other = b.certified("other", free, certificate(0, 0));
    b.refused(&other, &[], &[claim, "another scenario"]);
    // A built-in scenario's name with other facts: a dt that moves nothing.
    let facts = ScenarioFacts { steps: 400, dt: 1e-5, obstacles: 2 };
    let conditions = TrialConditions { dt: 1e-5, ..certificate(0, 0).conditions };
    let frozen = b.certified(
        "frozen",
        record(PAPER),
        Certificate { conditions, ..clean_with(|p| p.scenario_facts = facts) },
    );
    b.refused(&frozen, &[], &[claim, "records other steps, dt or obstacles"]);
    // An obstacle scenario with no clearance recorded.
    let blind = b.certified("blind", record(PAPER), clean_with(|p| p.worst_clearance = None));
    b.refused(&blind, &[], &[claim, "records no clearance"]);
    // A flock of one.
    let alone = b.certified("alone", GainRecord { agents: 1, ..record(PAPER) }, certificate(0, 0));
    b.refused(&alone, &[], &[claim, "a flock of one robot"]);
    // Trials at another dt than the scenario's.
    let fast = TrialConditions { dt: 0.01, ..certificate(0, 0).conditions };
    let fast = b.certified("fast", record(PAPER), Certificate { conditions: fast, ..certificate(0, 0) });
    b.refused(&fast, &[], &[claim, "another controller period"]);
}

#[test]
fn a_certificate_bound_to_other_gains_does_not_certify_these() {
    let b = Bench::new();
    // The main job's case: c1a changed in the twin after certification, packed.
    let good = certify(record(PAPER), certificate(0, 0));
    let twin = b.path("edited.toml");
    let text = flocktune::input::GainTwin::of(&good)
        .to_toml("edited.blob")
        .replace("c1a = 30.0\n", "c1a = 5000.0\n");
    std::fs::write(&twin, text).unwrap();
    let packed = b.path("edited.blob");
    let out = flocktune(&["pack", twin.to_str().unwrap(), "-o", packed.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("the certificate does not match the gains"), "{}", stderr(&out));
    assert!(stdout(&out).contains("unverified gains"), "{}", stdout(&out));
    b.refused(&packed, &[], &["unverified gains: the blob carries no verification certificate"]);
    let shown = flocktune(&["inspect", packed.to_str().unwrap()]);
    assert!(stdout(&shown).contains("UNVERIFIED"), "{}", stdout(&shown));
    // The same edit made in the blob itself (the CRC made right).
    let mut record = good.clone();
    record.gains.c1a = 5000.0;
    let edited = b.blob("raw", &encoded(&record));
    b.refused(&edited, &[], &["the certificate does not match the gains"]);
    let shown = flocktune(&["inspect", edited.to_str().unwrap()]);
    assert!(stdout(&shown).contains("does not match"), "{}", stdout(&shown));
    // Unedited, the same twin packs certified.
    let twin = b.path("good.toml");
    std::fs::write(&twin, flocktune::input::GainTwin::of(&good).to_toml("good.blob")).unwrap();
    let out = flocktune(&["pack", twin.to_str().unwrap(), "-o", &b.s("good.blob")]);
    assert!(stdout(&out).contains("certified gains") && stderr(&out).is_empty(), "{}", stderr(&out));
    b.accepted(&b.path("good.blob"), &[]);
}

#[test]
fn gains_for_another_robot_are_refused_naming_the_field_and_both_values() {
    let b = Bench::new();
    let paper = b.certified("paper", record(PAPER), certificate(0, 0));
    b.refused(
        &paper,
        &["--robot", "small-ground"],
        &[
            "made for a robot with max-speed none, but the robot being flashed has max-speed 60",
            "max-accel none, but the robot being flashed has max-accel 100",
            "actuator-lag none, but the robot being flashed has actuator-lag 0.05",
        ],
    );
    b.refused(
        &paper,
        &["--robot-radius", "0.25"],
        &["radius 0.5, but the robot being flashed has radius 0.25"],
    );
    let ground = b.certified("ground", record(SMALL_GROUND), certificate(0, 0));
    b.refused(&ground, &[], &["max-speed 60, but the robot being flashed has max-speed none"]);
    let err = stderr(&b.flash(&ground, &b.path("x.elf"), &["--robot", "small-ground", "--max-accel", "90"]));
    assert!(err.contains("max-accel 100, but the robot being flashed has max-accel 90"), "{err}");
    assert!(!err.contains("max-speed"), "only the differing field is named: {err}");
    // An invalid robot is an error of its own.
    let out = b.flash(&ground, &b.path("x.elf"), &["--max-accel", "-1"]);
    assert!(!out.status.success() && stderr(&out).contains("invalid robot model"), "{}", stderr(&out));
}

#[test]
fn certified_gains_for_the_robot_are_flashed() {
    let b = Bench::new();
    let paper = b.certified("paper", record(PAPER), certificate(0, 0));
    let out = b.accepted(&paper, &[]);
    assert!(stdout(&out).contains("bytes of certified gains"), "{}", stdout(&out));
    assert!(stdout(&out).contains("at least 100 trials) at 0x000ff000"), "{}", stdout(&out));
    assert!(stderr(&out).is_empty(), "no warning: {}", stderr(&out));
    b.accepted(&paper, &["--robot", "paper"]);
    let ground = b.certified("ground", record(SMALL_GROUND), certificate(0, 0));
    b.accepted(&ground, &["--robot", "small-ground"]);
    b.accepted(
        &ground,
        &["--max-speed", "60", "--max-accel", "100", "--actuator-lag", "0.05", "--robot-radius", "0.5"],
    );
}

#[test]
fn a_certificate_states_its_risk_bound_and_max_risk_refuses_a_weaker_one() {
    let b = Bench::new();
    // 100 clean trials bound a run's risk at 2.96 % (95 % Clopper-Pearson).
    let hundred = b.certified("hundred", record(PAPER), certificate(0, 0));
    let out = b.accepted(&hundred, &[]);
    assert!(
        stdout(&out).contains("risk of a contact or obstacle entry per run at most 2.96 %"),
        "{}",
        stdout(&out)
    );
    b.accepted(&hundred, &["--max-risk", "3%"]);
    b.refused(
        &hundred,
        &["--max-risk", "0.005"],
        &["bounds the risk", "at 2.9514 %", "above the 0.5000 % --max-risk allows"],
    );
    // No flag overrides it.
    b.refused(
        &hundred,
        &["--max-risk", "0.005", "--allow-unverified"],
        &["above the 0.5000 % --max-risk allows"],
    );
    // 600 clean trials: 0.50 %, which --max-risk 0.5% takes.
    let six = b.certified("six", record(PAPER), clean_with(|p| p.trials = 600));
    let out = b.accepted(&six, &["--max-risk", "0.5%"]);
    assert!(
        stdout(&out).contains("at most 0.50 % (95 % confidence, 0 failing of 600 trials)"),
        "{}",
        stdout(&out)
    );
    let out = flocktune(&["inspect", six.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let bound = v["risk_bound"].as_f64().unwrap();
    assert!((bound - 0.004981).abs() < 1e-6, "{bound}");
    // A limit is rounded down: just below 600 clean trials' 0.4981 % refuses them.
    b.refused(&six, &["--max-risk", "0.0049805"], &["at 0.4981 %", "above the 0.4980 %"]);
    // A risk that is no probability is refused before anything is read.
    for bad in ["2", "-0.1", "1e-9"] {
        let out = b.flash(&six, &b.path("x.elf"), &["--max-risk", bad]);
        let err = stderr(&out);
        assert!(
            !out.status.success() && (err.contains("is no risk") || err.contains("part per million")),
            "{bad}: {err}"
        );
    }
}

#[test]
fn allow_unverified_flashes_anyway_and_warns_what_it_overrode() {
    let b = Bench::new();
    let v1 = b.blob("v1", &V1_BLOB);
    let out = b.accepted(&v1, &["--allow-unverified"]);
    let err = stderr(&out);
    assert!(err.contains("warning: --allow-unverified: flashed although unverified gains"), "{err}");
    assert!(stdout(&out).contains("bytes of unverified gains flashed over 1 refusal(s)"));
    let both = b.certified("both", record(PAPER), certificate(4, 1));
    let out = b.accepted(&both, &["--allow-unverified", "--robot", "small-ground"]);
    let err = stderr(&out);
    assert_eq!(
        err.lines().filter(|l| l.starts_with("warning: --allow-unverified: flashed although")).count(),
        4
    );
    for needle in
        ["contacts in 4 and obstacle entries in 1 of 100 trials", "max-speed none", "max-accel none"]
    {
        assert!(err.contains(needle), "`{needle}` not in {err}");
    }
    assert!(stdout(&out).contains("bytes of unsafe gains flashed over 4 refusal(s)"));
    // Certified gains for another robot are not said to be certified gains for this one.
    let other = b.certified("other", record(PAPER), certificate(0, 0));
    let out = b.accepted(&other, &["--allow-unverified", "--robot", "small-ground"]);
    assert!(stdout(&out).contains("bytes of certified gains flashed over 3 refusal(s)"), "{}", stdout(&out));
    // It does not make an invalid blob valid.
    let bad = b.blob("bad", &V1_BLOB[..50]);
    let out = b.flash(&bad, &b.path("x.elf"), &["--allow-unverified"]);
    assert!(!out.status.success() && stderr(&out).contains("truncated gain blob"));
    assert!(!b.path("x.elf").exists());
}

#[test]
fn a_certificate_on_fewer_trials_than_the_images_policy_is_refused() {
    let b = Bench::new();
    let few = b.certified("few", record(PAPER), clean_with(|p| p.trials = 5));
    b.refused(&few, &[], &["weak evidence", "rests on 5 trials, fewer than the 100 required"]);
    // The policy travels with the image: built in, or provisioned with keys.
    let out = b.flash(&few, &b.path("x.elf"), &["--min-trials", "5"]);
    assert!(!out.status.success() && stderr(&out).contains("--trust"), "{}", stderr(&out));
    let signed = Bench::with(signed_elf());
    let (public, secret) = signed.keygen("lab");
    let few = signed.certified("few", record(PAPER), clean_with(|p| p.trials = 5));
    let sealed = signed.sign(&few, &secret, 1, &["--min-trials", "5"]);
    let out = signed.flash(&sealed, &signed.path("x.elf"), &["--trust", &public, "--min-trials", "5"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).contains("certificates of at least 5 trials"), "{}", stdout(&out));
    // Under the default, the same signed blob is refused.
    let err = stderr(&signed.flash(&sealed, &signed.path("y.elf"), &["--trust", &public]));
    assert!(err.contains("rests on 5 trials, fewer than the 100 required"), "{err}");
    // A certificate that contradicts itself is no blob at all.
    let odd = certify(record(PAPER), clean_with(|p| p.worst_separation = 0.1));
    let mut out = [0u8; MAX_BLOB_LEN];
    assert!(encode(&odd, &mut out).is_err());
}

impl Bench {
    /// `flocktune keygen` of `name` here: the public and secret key's paths.
    fn keygen(&self, name: &str) -> (String, String) {
        let out = flocktune(&["keygen", "-o", &self.s(name)]);
        assert!(out.status.success(), "{}", stderr(&out));
        (self.s(&format!("{name}.pub")), self.s(&format!("{name}.key")))
    }

    /// `flocktune sign` of `blob` with `key` and `sequence`.
    fn sign(&self, blob: &Path, key: &str, sequence: u32, flags: &[&str]) -> PathBuf {
        let out_path = blob.with_extension(format!("{sequence}.signed"));
        let seq = sequence.to_string();
        let mut args = vec![
            "sign",
            "--no-replay",
            "--gains",
            blob.to_str().unwrap(),
            "--key",
            key,
            "--sequence",
            &seq,
            "-o",
            out_path.to_str().unwrap(),
        ];
        args.extend_from_slice(flags);
        let out = flocktune(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        out_path
    }
}

#[test]
fn an_image_with_signed_updates_runs_only_gains_signed_for_its_fleet() {
    let b = Bench::with(signed_elf());
    let (public, secret) = b.keygen("lab");
    let plain = b.certified("plain", record(PAPER), certificate(0, 0));
    // No keys: it fails closed, so flash refuses what the image would not run.
    let out = b.flash(&plain, &b.path("x.elf"), &[]);
    assert!(!out.status.success(), "a keyless image with signed updates was flashed");
    assert!(stderr(&out).contains("trusts no keys"), "{}", stderr(&out));
    assert!(!stderr(&b.flash(&plain, &b.path("x.elf"), &["--allow-unverified"])).is_empty());
    assert!(!b.path("x.elf").exists());
    // Signed for its fleet: flashed, and the provisioned image takes it.
    let one = b.sign(&plain, &secret, 1, &[]);
    let out = b.flash(&one, &b.path("one.elf"), &["--trust", &public]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).contains("for fleet lab (epoch 1"), "{}", stdout(&out));
    // Signed for another fleet by the same key: refused.
    let other = b.sign(&plain, &secret, 2, &["--fleet", "lab"]);
    assert!(other.exists());
    let out = flocktune(&[
        "sign",
        "--no-replay",
        "--gains",
        plain.to_str().unwrap(),
        "--key",
        &secret,
        "--sequence",
        "2",
        "--fleet",
        "dock",
        "-o",
        &b.s("dock.signed"),
    ]);
    assert!(
        !out.status.success() && stderr(&out).contains("a key signs for its own fleet"),
        "{}",
        stderr(&out)
    );
    let (dock_public, dock_secret) = b.keygen("dock");
    let docked = b.sign(&plain, &dock_secret, 2, &[]);
    let out = b.flash_into(
        &b.path("one.elf"),
        &docked,
        &b.path("two.elf"),
        &["--trust", &public, "--trust", &dock_public, "--fleet", "lab"],
    );
    assert!(!out.status.success() && stderr(&out).contains("signed for fleet dock"), "{}", stderr(&out));
    // A lower sequence than the image runs: a rollback, refused unless asked.
    let five = b.sign(&plain, &secret, 5, &[]);
    let out = b.flash_into(&b.path("one.elf"), &five, &b.path("five.elf"), &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = b.flash_into(&b.path("five.elf"), &b.path("plain.4.signed"), &b.path("four.elf"), &[]);
    assert!(!out.status.success(), "no such file yet");
    let four = b.sign(&plain, &secret, 4, &[]);
    let out = b.flash_into(&b.path("five.elf"), &four, &b.path("four.elf"), &[]);
    assert!(!out.status.success(), "a rollback was flashed");
    assert!(
        stderr(&out).contains("a rollback: the image runs gains of sequence 5, and these are sequence 4"),
        "{}",
        stderr(&out)
    );
    assert!(stderr(&out).contains("--allow-rollback flashes it anyway"), "{}", stderr(&out));
    assert!(!b.path("four.elf").exists());
    let out = b.flash_into(&b.path("five.elf"), &four, &b.path("four.elf"), &["--allow-rollback"]);
    assert!(out.status.success() && stderr(&out).contains("warning: --allow-rollback"), "{}", stderr(&out));
    // A controller-only image cannot hold keys.
    let c = Bench::new();
    let out = c.flash(&plain, &c.path("x.elf"), &["--trust", &public]);
    assert!(!out.status.success() && stderr(&out).contains("no key sectors"), "{}", stderr(&out));
}

#[test]
fn no_output_replaces_an_input_or_a_key() {
    let b = Bench::with(signed_elf());
    let (public, secret) = b.keygen("lab");
    let plain = b.certified("plain", record(PAPER), certificate(0, 0));
    let one = b.sign(&plain, &secret, 1, &[]);
    let unchanged =
        |path: &str, before: &[u8]| assert_eq!(std::fs::read(path).unwrap(), before, "{path} changed");
    let snapshot = |path: &str| std::fs::read(path).unwrap();
    for (name, target) in [
        ("--gains", one.to_str().unwrap().to_owned()),
        ("--image", b.image.to_str().unwrap().to_owned()),
        ("--trust", public.clone()),
    ] {
        let before = snapshot(&target);
        for force in [false, true] {
            let mut flags = vec!["--trust", public.as_str()];
            if force {
                flags.push("--force");
            }
            let out = b.flash(&one, Path::new(&target), &flags);
            assert!(!out.status.success(), "flash -o {name} was written");
            assert!(stderr(&out).contains("an output never replaces an input"), "{}", stderr(&out));
            unchanged(&target, &before);
        }
    }
    // Through a link to an input, too.
    #[cfg(unix)]
    {
        let link = b.path("link.elf");
        std::os::unix::fs::symlink(&b.image, &link).unwrap();
        let before = snapshot(b.image.to_str().unwrap());
        let out = b.flash(&one, &link, &["--trust", &public]);
        assert!(!out.status.success() && stderr(&out).contains("an input"), "{}", stderr(&out));
        unchanged(b.image.to_str().unwrap(), &before);
    }
    // A secret key, never; a file of another kind, only with --force.
    let before = snapshot(&secret);
    // `sign` of the blob with the secret key into `output`, with `flags`.
    let sign_into = |output: &str, flags: &[&str]| {
        let args = [
            "sign",
            "--no-replay",
            "--gains",
            plain.to_str().unwrap(),
            "--key",
            &secret,
            "--sequence",
            "2",
            "-o",
            output,
        ];
        flocktune(&[&args[..], flags].concat())
    };
    for force in [false, true] {
        let flags: &[&str] = if force { &["--force"] } else { &[] };
        let out = sign_into(&secret, flags);
        assert!(
            !out.status.success() && stderr(&out).contains("an output never replaces an input"),
            "{}",
            stderr(&out)
        );
        let (_, other_secret) = b.keygen(&format!("other{force}"));
        let other_before = snapshot(&other_secret);
        let out = sign_into(&other_secret, flags);
        assert!(
            !out.status.success() && stderr(&out).contains("only keygen writes secret keys"),
            "{}",
            stderr(&out)
        );
        unchanged(&other_secret, &other_before);
        let out = flocktune(&[&["pack", "x.toml", "-o", &other_secret][..], flags].concat());
        assert!(!out.status.success(), "pack over a key");
        unchanged(&other_secret, &other_before);
        let out =
            b.flash(&one, Path::new(&other_secret), &[&["--trust", public.as_str()][..], flags].concat());
        assert!(!out.status.success() && stderr(&out).contains("only keygen writes secret keys"));
        unchanged(&other_secret, &other_before);
    }
    unchanged(&secret, &before);
    // keyset and verify --certify: never over their inputs, nor over a key.
    let pub_before = snapshot(&public);
    for output in [public.as_str(), secret.as_str()] {
        let out = flocktune(&["keyset", "--trust", &public, "--sign", &secret, "--epoch", "2", "-o", output]);
        assert!(!out.status.success(), "keyset -o {output} was written");
        let err = stderr(&out);
        assert!(err.contains("an input") || err.contains("only keygen writes secret keys"), "{err}");
    }
    unchanged(&public, &pub_before);
    unchanged(&secret, &before);
    let blob_before = snapshot(plain.to_str().unwrap());
    let certify =
        ["verify", "--certify", plain.to_str().unwrap(), "--scenario", "paper-obstacles", "--trials", "1"];
    let out = flocktune(&[&certify[..], &["-o", plain.to_str().unwrap()]].concat());
    assert!(!out.status.success() && stderr(&out).contains("an input"), "{}", stderr(&out));
    unchanged(plain.to_str().unwrap(), &blob_before);
    // A blob where an image would go: refused, unless --force.
    let before = snapshot(plain.to_str().unwrap());
    let other = b.certified("victim", record(PAPER), certificate(0, 0));
    let victim = snapshot(other.to_str().unwrap());
    let out = b.flash(&one, &other, &["--trust", &public]);
    assert!(
        !out.status.success()
            && stderr(&out).contains("holds a gain blob, and this would write a firmware image there"),
        "{}",
        stderr(&out)
    );
    unchanged(other.to_str().unwrap(), &victim);
    let out = b.flash(&one, &other, &["--trust", &public, "--force"]);
    assert!(out.status.success(), "{}", stderr(&out));
    unchanged(plain.to_str().unwrap(), &before);
    // An image where a signed blob would go, and a public key where an image would.
    let image_copy = b.path("copy.elf");
    std::fs::copy(&b.image, &image_copy).unwrap();
    let out = flocktune(&[
        "sign",
        "--no-replay",
        "--gains",
        plain.to_str().unwrap(),
        "--key",
        &secret,
        "--sequence",
        "3",
        "-o",
        image_copy.to_str().unwrap(),
    ]);
    assert!(!out.status.success() && stderr(&out).contains("holds a firmware image"), "{}", stderr(&out));
    let (public2, _) = b.keygen("third");
    let key_before = snapshot(&public2);
    let out = b.flash(&one, Path::new(&public2), &["--trust", &public]);
    assert!(!out.status.success() && stderr(&out).contains("holds a public key"), "{}", stderr(&out));
    unchanged(&public2, &key_before);
    // pack onto its own input.
    let twin = b.path("twin.toml");
    std::fs::write(&twin, flocktune::input::GainTwin::of(&record(PAPER)).to_toml("twin.blob")).unwrap();
    let twin_before = snapshot(twin.to_str().unwrap());
    let out = flocktune(&["pack", twin.to_str().unwrap(), "-o", twin.to_str().unwrap()]);
    assert!(!out.status.success() && stderr(&out).contains("an input"), "{}", stderr(&out));
    unchanged(twin.to_str().unwrap(), &twin_before);
}

#[test]
fn sequence_numbers_without_headroom_are_signed_only_when_forced() {
    let b = Bench::new();
    let (_, secret) = b.keygen("lab");
    let plain = b.certified("plain", record(PAPER), certificate(0, 0));
    for sequence in ["4294967295", "2147483648"] {
        let out = flocktune(&[
            "sign",
            "--no-replay",
            "--gains",
            plain.to_str().unwrap(),
            "--key",
            &secret,
            "--sequence",
            sequence,
            "-o",
            &b.s("x.signed"),
        ]);
        assert!(!out.status.success(), "sequence {sequence} was signed");
        assert!(stderr(&out).contains("leaves fewer than 2147483648 releases above it"), "{}", stderr(&out));
        assert!(!b.path("x.signed").exists());
    }
    let out = flocktune(&[
        "sign",
        "--no-replay",
        "--gains",
        plain.to_str().unwrap(),
        "--key",
        &secret,
        "--sequence",
        "2147483647",
        "-o",
        &b.s("x.signed"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = flocktune(&[
        "sign",
        "--no-replay",
        "--gains",
        plain.to_str().unwrap(),
        "--key",
        &secret,
        "--sequence",
        "4294967295",
        "--force",
        "-o",
        &b.s("y.signed"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn a_secret_key_others_can_read_is_refused() {
    let b = Bench::new();
    let (_, secret) = b.keygen("lab");
    let plain = b.certified("plain", record(PAPER), certificate(0, 0));
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(&secret, std::fs::Permissions::from_mode(0o666)).unwrap();
        let out = flocktune(&[
            "sign",
            "--no-replay",
            "--gains",
            plain.to_str().unwrap(),
            "--key",
            &secret,
            "--sequence",
            "1",
            "-o",
            &b.s("x.signed"),
        ]);
        assert!(
            !out.status.success() && stderr(&out).contains("permissions 0666 are too open"),
            "{}",
            stderr(&out)
        );
        assert!(!b.path("x.signed").exists());
    }
}

#[test]
fn inspect_reads_an_image_as_a_robot_booted_from_it_would() {
    let b = Bench::with(signed_elf());
    let shown = |path: &Path| {
        let out = flocktune(&["inspect", path.to_str().unwrap(), "--json"]);
        assert!(out.status.success(), "{}", stderr(&out));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    // As built: signed updates, no keys, so no gains run.
    let bare = shown(&b.image);
    assert_eq!(bare["signed_updates"], true);
    assert!(bare["keys"].is_null() && bare["running"].is_null(), "{bare}");
    let text = flocktune(&["inspect", b.image.to_str().unwrap()]);
    assert!(stdout(&text).contains("it runs no gains until provisioned"), "{}", stdout(&text));
    // Provisioned and flashed: the keys, the fleet, and the gains it runs.
    let (public, secret) = b.keygen("lab");
    let plain = b.certified("plain", record(PAPER), certificate(0, 0));
    let signed = b.sign(&plain, &secret, 3, &[]);
    let robot = b.path("robot.elf");
    let out = b.flash(&signed, &robot, &["--trust", &public]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v = shown(&robot);
    assert_eq!(v["keys"]["fleet"], "lab");
    assert_eq!(v["keys"]["ids"].as_array().map(Vec::len), Some(1));
    assert_eq!(v["running"]["sequence"], 3);
    assert_eq!(v["running"]["slot"], "A");
    assert_eq!(v["running"]["verification"], "certified");
}

#[test]
fn an_image_is_held_to_its_boards_memory_map() {
    use flocktune::image::{Image, ImageError};
    use flocktune_firmware::deploy::board::{Board, BOARD_MARK_LEN};
    let board_marks = |board: Board| {
        let mut text = marks(true);
        text.extend_from_slice(&board.mark());
        text
    };
    // The STM32F405's sections at the starts of sectors 1 to 4.
    let stm32 = [
        (".gain_slot", 0x0801_0000u32),
        (".gain_slot_b", 0x0800_8000),
        (".trusted_keys", 0x0800_C000),
        (".trusted_keys_b", 0x0800_4000),
    ];
    let image = Image::parse(elf_with(&board_marks(Board::Stm32f405), &stm32).0).unwrap();
    assert_eq!((image.board(), image.sections().slot_a.address), (Board::Stm32f405, 0x0801_0000));
    // An image without the marker is an mps2-an386 image, as is one with its marker.
    assert_eq!(Image::parse(signed_elf()).unwrap().board(), Board::Mps2An386);
    let mut mps2 = vec![(".gain_slot", SLOT_A)];
    mps2.extend(SIGNED);
    assert_eq!(
        Image::parse(elf_with(&board_marks(Board::Mps2An386), &mps2).0).unwrap().board(),
        Board::Mps2An386
    );
    // Sections where the other board keeps them: refused, naming the section and both addresses.
    let off = Image::parse(elf_with(&board_marks(Board::Stm32f405), &mps2).0).unwrap_err();
    assert!(matches!(
        off,
        ImageError::OffBoard {
            section: ".gain_slot",
            board: Board::Stm32f405,
            address: 0xF_F000,
            marked: true
        }
    ));
    let text = off.to_string();
    assert!(text.contains("0xff000") && text.contains("stm32f405") && text.contains("0x8010000"), "{text}");
    let mut swapped = stm32;
    swapped.swap(0, 1);
    (swapped[0].0, swapped[1].0) = (".gain_slot", ".gain_slot_b");
    assert!(matches!(
        Image::parse(elf_with(&board_marks(Board::Stm32f405), &swapped).0),
        Err(ImageError::OffBoard { section: ".gain_slot", .. })
    ));
    assert!(matches!(
        Image::parse(elf_with(&board_marks(Board::Mps2An386), &stm32).0),
        Err(ImageError::OffBoard { board: Board::Mps2An386, marked: true, .. })
    ));
    // Without a marker it is taken for an mps2-an386 image, and says so.
    let e = Image::parse(elf_with(&marks(true), &stm32).0).unwrap_err();
    assert!(matches!(e, ImageError::OffBoard { board: Board::Mps2An386, marked: false, .. }), "{e:?}");
    assert!(e.to_string().starts_with("the image carries no board marker"), "{e}");
    // Sectors and segments: the code in slot A's 64 KiB sector (which the
    // robot erases whole), slot A loaded elsewhere than its address, two
    // markers, and a marker in a slot's bytes (data, not the image's).
    let word = |elf: &[u8], at: usize| u32::from_le_bytes(elf[at..at + 4].try_into().unwrap()) as usize;
    let (mut shared, _) = elf_with(&board_marks(Board::Stm32f405), &stm32);
    let text_address = word(&shared, 32) + 40 + 12;
    shared[text_address..text_address + 4].copy_from_slice(&0x0801_1000u32.to_le_bytes());
    let e = Image::parse(shared).unwrap_err();
    assert!(
        matches!(&e, ImageError::SharesSector { section, deployment: ".gain_slot", sector: 0x0801_0000 } if section == ".text"),
        "{e:?}"
    );
    assert!(e.to_string().contains("an update would erase .text too"), "{e}");
    let (mut moved, _) = elf_with(&board_marks(Board::Stm32f405), &stm32);
    let paddr = word(&moved, 28) + 12;
    moved[paddr..paddr + 4].copy_from_slice(&0x0801_4000u32.to_le_bytes());
    assert!(matches!(Image::parse(moved), Err(ImageError::NotLoaded(".gain_slot"))));
    let mut twice = board_marks(Board::Stm32f405);
    twice.extend_from_slice(&Board::Mps2An386.mark());
    assert!(matches!(Image::parse(elf_with(&twice, &stm32).0), Err(ImageError::BoardMarkedTwice)));
    let (mut in_slot, offsets) = elf_with(&board_marks(Board::Stm32f405), &stm32);
    in_slot[offsets[0]..offsets[0] + BOARD_MARK_LEN].copy_from_slice(&Board::Mps2An386.mark());
    assert_eq!(Image::parse(in_slot).unwrap().board(), Board::Stm32f405);
    // A board this flocktune does not know.
    let mut unknown = board_marks(Board::Stm32f405);
    *unknown.last_mut().unwrap() = 9;
    let e = Image::parse(elf_with(&unknown, &stm32).0).unwrap_err();
    assert!(matches!(e, ImageError::UnknownBoard(Some(9))), "{e:?}");
    // And flash refuses to write into an image off its board, writing nothing.
    let b = Bench::new();
    let blob = b.certified("good", record(PAPER), certificate(0, 0));
    let image = b.path("off.elf");
    std::fs::write(&image, elf_with(&board_marks(Board::Stm32f405), &[(".gain_slot", SLOT_A)]).0).unwrap();
    let output = b.path("out.elf");
    let out = b.flash_into(&image, &blob, &output, &[]);
    assert!(!out.status.success() && stderr(&out).contains("memory map"), "{}", stderr(&out));
    assert!(!output.exists());
}

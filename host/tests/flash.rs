//! `flocktune flash`'s policy through the binary: it refuses unverified
//! gains, unsafe certificates and gains made for another robot, each with
//! its reason and without writing the output, and `--allow-unverified`
//! overrides every refusal with a warning. The image is a minimal ELF with
//! a gain slot, made here; `host/tests/qemu.rs` boots the real one.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SLOT_ADDRESS: u32 = 0x000F_F000;
const SLOT_LEN: usize = 4096;
const SLOT_OFFSET: usize = 52 + 16;

fn flocktune(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).output().expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A 32-bit little-endian ARM ELF file with 16 bytes of `.text` and an
/// erased `.gain_slot`, as the firmware image has.
fn elf() -> Vec<u8> {
    let names = b"\0.text\0.gain_slot\0.shstrtab\0";
    let names_offset = SLOT_OFFSET + SLOT_LEN;
    let sh_offset = names_offset + names.len();
    let mut f = Vec::new();
    f.extend_from_slice(b"\x7fELF\x01\x01\x01\0\0\0\0\0\0\0\0\0");
    for half in [2u16, 40] {
        f.extend_from_slice(&half.to_le_bytes()); // executable, ARM
    }
    for word in [1u32, 0, 0, sh_offset as u32, 0x0500_0400] {
        f.extend_from_slice(&word.to_le_bytes()); // version, entry, no program headers, sections, flags
    }
    for half in [52u16, 32, 0, 40, 4, 3] {
        f.extend_from_slice(&half.to_le_bytes()); // header sizes, 4 sections, names in the last
    }
    f.extend_from_slice(&[0x70, 0x47, 0x00, 0xbf].repeat(4)); // .text: bx lr; nop
    f.extend(std::iter::repeat_n(0xFF, SLOT_LEN));
    f.extend_from_slice(names);
    let section = |f: &mut Vec<u8>, words: [u32; 10]| {
        for w in words {
            f.extend_from_slice(&w.to_le_bytes());
        }
    };
    section(&mut f, [0; 10]);
    section(&mut f, [1, 1, 6, 0, 52, 16, 0, 0, 4, 0]);
    section(&mut f, [7, 1, 2, SLOT_ADDRESS, SLOT_OFFSET as u32, SLOT_LEN as u32, 0, 0, 4, 0]);
    section(&mut f, [18, 3, 0, 0, names_offset as u32, names.len() as u32, 0, 0, 1, 0]);
    f
}

const TWIN: &str = "dimension = 2\nagents = 20\nscenario = \"hand-tuned\"\n\
[gains]\nc1a = 30.0\nc2a = 20.0\nc1b = 900.0\nc2b = 50.0\nc1t = 45.0\nc2t = 30.0\n";

/// A `[certificate]` table with `contacts` and `entries` trials of 100.
fn certificate(contacts: u32, entries: u32) -> String {
    format!(
        "[certificate]\nscenario = \"paper-obstacles\"\nsteps = 400\ntrials = 100\nseed = 3\n\
         trials-with-contacts = {contacts}\ntrials-with-obstacle-entries = {entries}\n\
         worst-separation = 1.1\nworst-clearance = 0.7\n[certificate.disturbance]\n"
    )
}

const SMALL_GROUND: &str =
    "[robot]\nradius = 0.5\nmax-speed = 60.0\nmax-accel = 100.0\nactuator-lag = 0.05\n";

struct Bench {
    dir: tempfile::TempDir,
    image: PathBuf,
}

impl Bench {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let image = dir.path().join("image.elf");
        std::fs::write(&image, elf()).unwrap();
        Self { dir, image }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// `flocktune pack` of `TWIN` followed by `extra`.
    fn pack(&self, name: &str, extra: &str) -> PathBuf {
        let twin = self.path(&format!("{name}.toml"));
        std::fs::write(&twin, format!("{TWIN}{extra}")).unwrap();
        let blob = self.path(&format!("{name}.blob"));
        let out = flocktune(&["pack", twin.to_str().unwrap(), "-o", blob.to_str().unwrap()]);
        assert!(out.status.success(), "{}", stderr(&out));
        blob
    }

    fn flash(&self, blob: &Path, output: &Path, flags: &[&str]) -> Output {
        let mut args = vec![
            "flash",
            "--image",
            self.image.to_str().unwrap(),
            "--gains",
            blob.to_str().unwrap(),
            "-o",
            output.to_str().unwrap(),
        ];
        args.extend_from_slice(flags);
        flocktune(&args)
    }

    /// Flashing `blob` with `flags` fails naming every one of `needles`
    /// and writes nothing: no new file, and an existing one left as it was.
    fn refused(&self, blob: &Path, flags: &[&str], needles: &[&str]) {
        let output = self.path("refused.elf");
        let _ = std::fs::remove_file(&output);
        let out = self.flash(blob, &output, flags);
        let err = stderr(&out);
        assert!(!out.status.success(), "{blob:?} {flags:?} was flashed");
        assert!(!err.contains("panicked"), "{err}");
        for n in needles.iter().chain(&["refusing to flash", "--allow-unverified flashes it anyway"]) {
            assert!(err.contains(n), "`{n}` not in: {err}");
        }
        assert!(!output.exists(), "a refused flash wrote {output:?}");
        std::fs::write(&output, b"an older image").unwrap();
        assert!(!self.flash(blob, &output, flags).status.success());
        assert_eq!(std::fs::read(&output).unwrap(), b"an older image", "the existing output was changed");
        assert!(std::fs::read_dir(self.dir.path()).unwrap().all(|e| {
            let name = e.unwrap().file_name();
            !name.to_string_lossy().contains("tmp")
        }));
    }

    /// Flashing succeeds; the output is the image with `blob` at the slot's start.
    fn accepted(&self, blob: &Path, flags: &[&str]) -> Output {
        let output = self.path("robot.elf");
        let out = self.flash(blob, &output, flags);
        assert!(out.status.success(), "{}", stderr(&out));
        let bytes = std::fs::read(blob).unwrap();
        let mut expected = elf();
        expected[SLOT_OFFSET..SLOT_OFFSET + bytes.len()].copy_from_slice(&bytes);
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
fn the_synthetic_image_has_a_gain_slot() {
    let slot = flocktune::image::find_slot(&elf()).unwrap();
    assert_eq!(slot, flocktune::image::Slot { address: 0x000F_F000, offset: SLOT_OFFSET, len: SLOT_LEN });
}

#[test]
fn unverified_gains_are_refused() {
    let b = Bench::new();
    let v1 = b.path("v1.blob");
    std::fs::write(&v1, V1_BLOB).unwrap();
    b.refused(&v1, &[], &["unverified gains", "no verification certificate", "format-version-1 blob"]);
    // inspect says a version-1 blob's robot is the default, not stored.
    let shown = flocktune(&["inspect", v1.to_str().unwrap(), "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&shown.stdout).unwrap();
    assert_eq!((json["format_version"].as_u64(), json["robot_stored"].as_bool()), (Some(1), Some(false)));
    let v2 = b.pack("plain", "");
    b.refused(&v2, &[], &["unverified gains: the blob carries no verification certificate"]);
    let err = stderr(&b.flash(&v2, &b.path("x.elf"), &[]));
    assert!(!err.contains("format-version-1"), "{err}");
}

#[test]
fn unsafe_certificates_are_refused_with_their_counts() {
    let b = Bench::new();
    let contacts = b.pack("contacts", &certificate(3, 0));
    b.refused(&contacts, &[], &["unsafe gains", "records contacts in 3 of 100 trials"]);
    let entries = b.pack("entries", &certificate(0, 2));
    b.refused(&entries, &[], &["unsafe gains", "records obstacle entries in 2 of 100 trials"]);
    let both = b.pack("both", &certificate(100, 7));
    b.refused(&both, &[], &["contacts in 100 and obstacle entries in 7 of 100 trials"]);
}

#[test]
fn gains_for_another_robot_are_refused_naming_the_field_and_both_values() {
    let b = Bench::new();
    let paper = b.pack("paper", &certificate(0, 0));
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
    let ground = b.pack("ground", &format!("{SMALL_GROUND}{}", certificate(0, 0)));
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
    let paper = b.pack("paper", &certificate(0, 0));
    let out = b.accepted(&paper, &[]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("bytes of certified gains at 0x000ff000"));
    assert!(stderr(&out).is_empty(), "no warning: {}", stderr(&out));
    b.accepted(&paper, &["--robot", "paper"]);
    let ground = b.pack("ground", &format!("{SMALL_GROUND}{}", certificate(0, 0)));
    b.accepted(&ground, &["--robot", "small-ground"]);
    b.accepted(
        &ground,
        &["--max-speed", "60", "--max-accel", "100", "--actuator-lag", "0.05", "--robot-radius", "0.5"],
    );
}

#[test]
fn allow_unverified_flashes_anyway_and_warns_what_it_overrode() {
    let b = Bench::new();
    let v1 = b.path("v1.blob");
    std::fs::write(&v1, V1_BLOB).unwrap();
    let out = b.accepted(&v1, &["--allow-unverified"]);
    let err = stderr(&out);
    assert!(err.contains("warning: --allow-unverified: flashed despite unverified gains"), "{err}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("bytes of unverified gains"));
    let plain = b.pack("plain", "");
    b.accepted(&plain, &["--allow-unverified"]);
    let both = b.pack("both", &certificate(4, 1));
    let out = b.accepted(&both, &["--allow-unverified", "--robot", "small-ground"]);
    let err = stderr(&out);
    assert_eq!(
        err.lines().filter(|l| l.starts_with("warning: --allow-unverified: flashed despite")).count(),
        4
    );
    for needle in
        ["contacts in 4 and obstacle entries in 1 of 100 trials", "max-speed none", "max-accel none"]
    {
        assert!(err.contains(needle), "`{needle}` not in {err}");
    }
    assert!(String::from_utf8_lossy(&out.stdout).contains("bytes of unsafe gains"));
    // It does not make an invalid blob valid.
    let bad = b.path("bad.blob");
    std::fs::write(&bad, &V1_BLOB[..50]).unwrap();
    let out = b.flash(&bad, &b.path("x.elf"), &["--allow-unverified"]);
    assert!(!out.status.success() && stderr(&out).contains("truncated gain blob"));
    assert!(!b.path("x.elf").exists());
}

#[test]
fn a_certificate_on_too_few_trials_is_refused_unless_asked_for() {
    let b = Bench::new();
    let few = b.pack("few", &certificate(0, 0).replace("trials = 100", "trials = 5"));
    b.refused(&few, &[], &["weak evidence", "rests on 5 trials, fewer than the 100 required (--min-trials)"]);
    let out = b.accepted(&few, &["--min-trials", "5"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("certificate: 5 trials of 400 steps on `paper-obstacles` (seed 3)"), "{text}");
    // A certificate that contradicts itself (no contact, yet closer than 2 x radius) is not a blob.
    let twin = b.path("odd.toml");
    std::fs::write(
        &twin,
        format!("{TWIN}{}", certificate(0, 0).replace("worst-separation = 1.1", "worst-separation = 0.1")),
    )
    .unwrap();
    let out = flocktune(&["pack", twin.to_str().unwrap(), "-o", b.path("odd.blob").to_str().unwrap()]);
    assert!(
        !out.status.success() && stderr(&out).contains("worst separation is below twice the robot's radius")
    );
}

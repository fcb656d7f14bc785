//! The firmware image under QEMU (mps2-an386): it boots, accepts a valid
//! gain blob flashed into its slot, refuses an invalid one with the right
//! reason, and stays within its memory budget.
//!
//! Needs the built image in `FLOCKTUNE_IMAGE` and `qemu-system-arm`;
//! `bash .ci/run` provides both. Without them the tests say so and pass
//! locally, but fail under CI (`CI` set).

use object::{Object, ObjectSection};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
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

/// Boots an image; returns its UART output and whether it exited with success.
fn boot(image: &Path) -> (String, bool) {
    let mut child = Command::new("qemu-system-arm")
        .args(["-cpu", "cortex-m4", "-machine", "mps2-an386", "-display", "none", "-monitor", "none"])
        .args(["-serial", "stdio", "-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(image)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("qemu-system-arm runs");
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if started.elapsed() > Duration::from_secs(30) {
            let _ = child.kill();
            panic!("the image did not finish within 30 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut out = String::new();
    child.stdout.take().unwrap().read_to_string(&mut out).unwrap();
    (out, status.success())
}

fn flocktune(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).output().unwrap()
}

fn crc32(bytes: &[u8]) -> u32 {
    crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(bytes)
}

/// A valid 45-robot blob made by `pack`.
fn good_blob(dir: &Path) -> Vec<u8> {
    let twin = dir.join("g.toml");
    std::fs::write(
        &twin,
        "dimension = 2\nagents = 45\nscenario = \"qemu\"\n[gains]\nc1a = 33.0\nc2a = 24.6\nc1b = 940.0\nc2b = 56.3\nc1t = 46.0\nc2t = 34.6\n",
    )
    .unwrap();
    let blob = dir.join("g.blob");
    assert!(flocktune(&["pack", twin.to_str().unwrap(), "-o", blob.to_str().unwrap()]).status.success());
    std::fs::read(blob).unwrap()
}

/// The image with `blob` written raw into its slot (no validation, so bad blobs get in too).
fn with_slot(image: &Path, blob: &[u8], out: &Path) {
    let mut elf = std::fs::read(image).unwrap();
    let (offset, len) = {
        let file = object::File::parse(&*elf).unwrap();
        let (o, l) = file.section_by_name(".gain_slot").unwrap().file_range().unwrap();
        (o as usize, l as usize)
    };
    elf[offset..offset + len].fill(0xFF);
    elf[offset..offset + blob.len()].copy_from_slice(blob);
    std::fs::write(out, elf).unwrap();
}

#[test]
fn boots_and_refuses_to_run_without_gains() {
    let Some(image) = image() else { return };
    let (out, ok) = boot(&image);
    assert!(!ok, "an image without gains must not report success");
    assert!(
        out.contains("no valid gains (not a gain blob (bad magic)); commanding zero acceleration"),
        "{out}"
    );
}

#[test]
fn accepts_a_flashed_blob_and_names_each_defect() {
    let Some(image) = image() else { return };
    let dir = tempfile::tempdir().unwrap();
    let blob = good_blob(dir.path());
    let blob_path = dir.path().join("g.blob");

    // Through the CLI, as a robot is flashed.
    let flashed = dir.path().join("flashed.elf");
    let run = flocktune(&[
        "flash",
        "--image",
        image.to_str().unwrap(),
        "--gains",
        blob_path.to_str().unwrap(),
        "-o",
        flashed.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let (out, ok) = boot(&flashed);
    assert!(ok && out.contains("gains ok: 45 robots, 2-D, scenario qemu"), "{out}");

    let mut corrupt = blob.clone();
    corrupt[30] ^= 0x10;
    let mut unordered = blob.clone();
    // c1t lives at payload offset 1 + 1 + 36 + 16; make it 2000 and reseal the CRC.
    let c1t = 8 + 2 + 36 + 16;
    unordered[c1t..c1t + 4].copy_from_slice(&2000f32.to_le_bytes());
    let end = unordered.len() - 4;
    let crc = crc32(&unordered[..end]);
    unordered[end..].copy_from_slice(&crc.to_le_bytes());
    let mut version = blob.clone();
    version[4] = 7;
    for (name, bytes, reason) in [
        ("corrupt", corrupt, "corrupt gain blob: CRC"),
        ("unordered", unordered, "position gains must satisfy c1a < c1t < c1b"),
        ("version", version, "format version 7 is not supported"),
        // Flashing cut short: the rest of the sector is still erased, so the CRC catches it.
        ("half-written", blob[..40].to_vec(), "corrupt gain blob: CRC 0xffffffff stored"),
    ] {
        let path = dir.path().join(format!("{name}.elf"));
        with_slot(&image, &bytes, &path);
        let (out, ok) = boot(&path);
        assert!(!ok, "{name}: must not run on these gains");
        assert!(out.contains(reason) && out.contains("commanding zero acceleration"), "{name}: {out}");
    }
    // flash itself refuses a bad blob and an image without a slot.
    std::fs::write(dir.path().join("bad.blob"), &blob[..50]).unwrap();
    let r = flocktune(&[
        "flash",
        "--image",
        image.to_str().unwrap(),
        "--gains",
        dir.path().join("bad.blob").to_str().unwrap(),
        "-o",
        "/dev/null",
    ]);
    assert!(!r.status.success() && String::from_utf8_lossy(&r.stderr).contains("truncated gain blob"));
    let r = flocktune(&[
        "flash",
        "--image",
        blob_path.to_str().unwrap(),
        "--gains",
        blob_path.to_str().unwrap(),
        "-o",
        "/dev/null",
    ]);
    assert!(
        !r.status.success() && String::from_utf8_lossy(&r.stderr).contains("not a flocktune firmware image")
    );
}

#[test]
fn image_fits_its_memory_budget_and_has_no_allocator() {
    let Some(image) = image() else { return };
    let budget: toml::Value = toml::from_str(
        &std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware/image/budget.toml"))
            .unwrap(),
    )
    .unwrap();
    let limit = |t: &str, k: &str| budget[t][k].as_integer().unwrap() as u64;
    let elf = std::fs::read(&image).unwrap();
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
    }
}

//! The README and the walk-through documents as a new user follows them:
//! every `flocktune` command in them runs as written, in order, in a fresh
//! folder laid out as a clone (the firmware image where its build leaves
//! it, the example scenarios), each on the files earlier commands wrote.
//! A command whose line ends in `# refused: ...` must fail, with that text
//! in its error.
//!
//! The commands that need the firmware image (`flash`, `hil`, `update`)
//! run where `FLOCKTUNE_IMAGE` names a built image (`bash .ci/run` builds
//! it); without one they are skipped, except under CI, where a missing
//! image fails the test. `docs/results.md` (recipes that run for hours)
//! and `docs/cluster.md` (an MPI cluster) are not walked through.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The documents walked through, in the order a user reads them.
const WALKED: [&str; 4] = ["README.md", "docs/robot-model.md", "docs/firmware-image.md", "docs/c-library.md"];

/// Where `firmware/image`'s build leaves the image, from the clone's root.
const IMAGE_PATH: &str = "firmware/image/target/thumbv7em-none-eabihf/release/flocktune-image";

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A documented command: its text (continuations joined) and, for an
/// example of a refusal, what its error says.
#[derive(Debug)]
struct Example {
    doc: &'static str,
    line: usize,
    command: String,
    refused: Option<String>,
}

/// The `flocktune` commands of a Markdown document: indented code lines
/// starting with `flocktune `, with `\` continuations, a trailing `# ...`
/// comment dropped (`# refused: TEXT` kept as the expected refusal).
fn examples(doc: &'static str) -> Vec<Example> {
    let text = std::fs::read_to_string(root().join(doc)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        let Some(first) = lines[k].strip_prefix("    flocktune ") else {
            k += 1;
            continue;
        };
        let line = k + 1;
        let mut command = format!("flocktune {first}");
        while command.trim_end().ends_with('\\') && k + 1 < lines.len() {
            k += 1;
            command = format!("{} {}", command.trim_end().trim_end_matches('\\'), lines[k].trim());
        }
        let (command, refused) = match command.split_once(" # ") {
            Some((c, comment)) => {
                (c.trim().to_owned(), comment.trim().strip_prefix("refused: ").map(str::to_owned))
            }
            None => (command.trim().to_owned(), None),
        };
        out.push(Example { doc, line, command, refused });
        k += 1;
    }
    out
}

/// Whether a command needs the firmware image.
fn needs_image(command: &str) -> bool {
    ["flocktune flash", "flocktune hil", "flocktune update"].iter().any(|c| command.starts_with(c))
}

#[test]
fn every_documented_command_runs_as_written_in_order() {
    let image = std::env::var_os("FLOCKTUNE_IMAGE").map(PathBuf::from);
    if image.is_none() && std::env::var_os("CI").is_some() {
        panic!("CI must walk the documents with the firmware image: set FLOCKTUNE_IMAGE (bash .ci/run does)");
    }
    let clone = tempfile::tempdir().unwrap();
    let at = clone.path();
    std::os::unix::fs::symlink(root().join("scenarios"), at.join("scenarios")).unwrap();
    if let Some(image) = &image {
        let built = at.join(IMAGE_PATH);
        std::fs::create_dir_all(built.parent().unwrap()).unwrap();
        std::fs::copy(image, &built).unwrap();
    }
    // `flocktune` on the PATH, as the README's install step puts it.
    let bin = Path::new(env!("CARGO_BIN_EXE_flocktune")).parent().unwrap().to_owned();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    let all: Vec<Example> = WALKED.iter().flat_map(|d| examples(d)).collect();
    assert!(all.len() >= 30, "only {} commands found", all.len());
    let mut ran = 0;
    let mut checked_blob = false;
    for ex in &all {
        if needs_image(&ex.command) && image.is_none() {
            eprintln!("skipped (no FLOCKTUNE_IMAGE): {}:{}: {}", ex.doc, ex.line, ex.command);
            continue;
        }
        let started = std::time::Instant::now();
        let out = Command::new("bash")
            .args(["-c", &ex.command])
            .current_dir(at)
            .env("PATH", &path)
            .env_remove("FLOCKTUNE_IMAGE")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        eprintln!("{}:{} ({:.1} s): {}", ex.doc, ex.line, started.elapsed().as_secs_f64(), ex.command);
        match &ex.refused {
            None => assert!(out.status.success(), "{}:{}: `{}` failed:\n{err}", ex.doc, ex.line, ex.command),
            Some(says) => {
                assert!(!out.status.success(), "{}:{}: `{}` should be refused", ex.doc, ex.line, ex.command);
                assert!(
                    err.contains(says.as_str()),
                    "{}:{}: `{}`: `{says}` not in:\n{err}",
                    ex.doc,
                    ex.line,
                    ex.command
                );
            }
        }
        assert!(!err.contains("panicked"), "{}:{}: {err}", ex.doc, ex.line);
        // The main job's blob, byte for byte as before the control law
        // went onto SIMD lanes (host/tests/golden.rs).
        if ex.command.split('#').next().map(str::trim) == Some("flocktune optimize") {
            let blob = std::fs::read(at.join("out/gains-45.blob")).unwrap();
            let golden = std::fs::read(root().join("host/tests/golden/gains-45.blob")).unwrap();
            assert!(
                blob == golden,
                "{}:{}: out/gains-45.blob differs from host/tests/golden/gains-45.blob",
                ex.doc,
                ex.line
            );
            checked_blob = true;
        }
        ran += 1;
    }
    assert!(ran >= 20, "only {ran} commands ran");
    assert!(checked_blob, "the README's main job (`flocktune optimize`) did not run");
}

#[test]
fn the_readme_names_the_install_step_and_the_images_path() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    assert!(readme.contains("cargo install --locked --path host"), "the install step");
    assert!(readme.contains(IMAGE_PATH), "the image's path");
    let ignored = std::fs::read_to_string(root().join(".gitignore")).unwrap();
    assert!(ignored.lines().any(|l| l.trim() == "*.key") && ignored.lines().any(|l| l.trim() == "keys/"));
}

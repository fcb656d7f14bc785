//! Golden runs: `simulate --json` of six worlds, byte for byte as the
//! build before the control law went onto SIMD lanes wrote them (commit
//! e03d8b1, `host/tests/golden/`). The host now computes equation (4) for
//! eight robots at once; each lane must be the robot's scalar bits, so
//! every figure of every run stays what it was. The main job's blob is
//! held to its golden bytes where `host/tests/readme.rs` runs it.
//!
//! A change meant to move these results replaces the files, with the
//! reason in its commit: `flocktune simulate --json ARGS >
//! host/tests/golden/NAME.json` from the repository's root.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `simulate --json` with `args`, from the repository's root, against
/// `host/tests/golden/{name}.json`.
fn same_as_golden(name: &str, args: &[&str]) {
    let golden = std::fs::read(root().join("host/tests/golden").join(format!("{name}.json"))).unwrap();
    // The step built for the CPU's widest registers, then for each
    // narrower one (FLOCKTUNE_SIMD; the CPU may lack the wider ones, then
    // two runs coincide): the same bits from each.
    for registers in [None, Some("avx"), Some("baseline")] {
        same_as_golden_on(name, args, registers, &golden);
    }
}

/// [`same_as_golden`] with FLOCKTUNE_SIMD set to `registers` (or unset).
fn same_as_golden_on(name: &str, args: &[&str], registers: Option<&str>, golden: &[u8]) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_flocktune"));
    command.arg("simulate").arg("--json").args(args).current_dir(root()).env_remove("FLOCKTUNE_SIMD");
    if let Some(registers) = registers {
        command.env("FLOCKTUNE_SIMD", registers);
    }
    let out = command.output().unwrap();
    let name = format!("{name} (FLOCKTUNE_SIMD={})", registers.unwrap_or("unset"));
    assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
    if out.stdout != golden {
        let (got, want) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(golden));
        let at = got.chars().zip(want.chars()).take_while(|(a, b)| a == b).count();
        panic!(
            "{name}: simulate --json {} differs from its golden run from character {at}:\n got  {}\n want {}",
            args.join(" "),
            got.chars().skip(at.saturating_sub(40)).take(120).collect::<String>(),
            want.chars().skip(at.saturating_sub(40)).take(120).collect::<String>()
        );
    }
}

#[test]
fn the_default_world_runs_as_before() {
    same_as_golden("default", &["--steps", "200"]);
}

#[test]
fn a_3d_world_runs_as_before() {
    same_as_golden("sine-3d", &["--scenario", "scenarios/sine-3d.toml", "--steps", "150"]);
}

#[test]
fn obstacles_with_the_bounded_target_term_and_a_limit_run_as_before() {
    same_as_golden(
        "obstacles-bounded",
        &[
            "--scenario",
            "scenarios/paper-obstacles.toml",
            "--steps",
            "200",
            "--target-term",
            "bounded",
            "--max-accel",
            "4",
        ],
    );
}

/// Noise, delay and loss, the sampled barriers with sent accelerations and
/// the braking check: the filter runs on each robot after the lanes.
#[test]
fn the_realistic_world_under_sampled_barriers_runs_as_before() {
    same_as_golden(
        "realistic-sampled",
        &[
            "--robot",
            "small-ground",
            "--disturbance",
            "realistic",
            "--safety-filter",
            "--barriers",
            "sampled",
            "--send-accelerations",
            "--braking-check",
            "--steps",
            "120",
        ],
    );
}

/// 600 robots on two threads: lane groups spread over the pool, the last
/// group full (600 = 75 x 8), the crowd's buffers ranked by counting.
#[test]
fn a_crowd_on_two_threads_runs_as_before() {
    same_as_golden(
        "crowd-600",
        &[
            "--agents",
            "600",
            "--gains",
            "host/benches/data/table1-115.toml",
            "--steps",
            "60",
            "--threads",
            "2",
        ],
    );
}

/// Rule F1's dying robots (silent, F2) leave holes in their lane groups,
/// and F3's unfiltered ones skip the filter after the lanes.
#[test]
fn dying_silent_and_unfiltered_robots_run_as_before() {
    same_as_golden(
        "faults",
        &[
            "--agents",
            "45",
            "--robot",
            "small-ground",
            "--disturbance",
            "realistic",
            "--safety-filter",
            "--dying",
            "0.1",
            "--silent",
            "--unfiltered",
            "0.3",
            "--steps",
            "150",
        ],
    );
}

/// A value of FLOCKTUNE_SIMD that names no registers is refused before
/// any work, with the variable and the values it takes named.
#[test]
fn an_unknown_register_width_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_flocktune"))
        .args(["simulate", "--json", "--steps", "5"])
        .env("FLOCKTUNE_SIMD", "avx512")
        .current_dir(root())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("FLOCKTUNE_SIMD=\"avx512\" names no registers: use baseline, avx or avx2"), "{err}");
}

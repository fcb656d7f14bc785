//! A C program compiled with the host's C compiler against the static
//! library and its header answers 10,000 random frames (2-D and 3-D,
//! plain and signed gains, with and without the safety filter, full
//! buffers and more neighbours and obstacles than they hold) bit for bit
//! as the Rust controller does.

use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::trust::{self, TrustedKeys};
use flocktune_firmware::link::hil::{Responder, StepError, Stepwise};
use flocktune_firmware::Sensed;
use flocktune_shared::barriers::{Cooperation, World};
use flocktune_shared::conditions::UpdateRule;
use flocktune_shared::frame::{ControlStatus, ObstacleFrame, SenseFrame, SentStateFrame, StateFrame};
use flocktune_shared::{Disturbance, GainRecord, RobotModel, SafetySettings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{encoded, record};

/// Frames per run; four runs.
const FRAMES: usize = 2_500;

/// A robot with limits (the realistic preset's small ground robot).
const SMALL_GROUND: RobotModel =
    RobotModel { radius: 0.5, max_speed: Some(60.0), max_accel: Some(100.0), actuator_lag: Some(0.05) };

/// `record` under the sampled safety filter of the exact motion, one
/// period of sensing delay and noise, with the braking check (rule S14),
/// or with neighbours sending their accelerations (rule S15).
fn filtered(dimension: u8, cooperation: Cooperation) -> GainRecord {
    let disturbance = Disturbance { position_noise: 0.01, velocity_noise: 0.02, delay: 1, loss: 0.0 };
    GainRecord {
        safety: Some(SafetySettings { margin: 0.2, gamma: 1.0 }),
        world: Some(World { dt: 0.02, update: UpdateRule::Exact, disturbance, cooperation, sight: None }),
        ..record(dimension, SMALL_GROUND)
    }
}

/// The key the signed runs are signed with, and their fleet.
const SEED: u8 = 7;
const FLEET: &str = "c-fleet";

fn keys() -> TrustedKeys {
    // A policy of its own, which the signed gains' boot line states.
    common::trusting(SEED, FLEET, GainPolicy::new(300).unwrap())
}

fn signed(blob: &[u8]) -> Vec<u8> {
    common::signed(blob, SEED, FLEET)
}

/// One recorded step: what the robot sensed.
struct Frame {
    own: StateFrame,
    target: StateFrame,
    neighbours: Vec<SentStateFrame>,
    obstacles: Vec<ObstacleFrame>,
}

fn vector(rng: &mut ChaCha8Rng, scale: f32) -> [f32; 3] {
    [rng.gen_range(-scale..scale), rng.gen_range(-scale..scale), rng.gen_range(-scale..scale)]
}

fn plus(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// A random frame: up to 64 neighbours around the robot (most within the
/// sensing range 8.4), or where it may `overflow` up to 80 (64 held),
/// some sending their accelerations, one in a hundred frames a non-finite
/// one; up to 8 obstacles, or 10 where it may overflow (8 held).
fn frame(rng: &mut ChaCha8Rng, overflow: bool) -> Frame {
    let own = StateFrame { q: vector(rng, 50.0), p: vector(rng, 8.0) };
    let target = StateFrame { q: plus(own.q, vector(rng, 30.0)), p: vector(rng, 10.0) };
    let count = if overflow && rng.gen_bool(0.5) { rng.gen_range(60..=80) } else { rng.gen_range(0..=64) };
    let mut neighbours: Vec<SentStateFrame> = (0..count)
        .map(|_| SentStateFrame {
            state: StateFrame { q: plus(own.q, vector(rng, 7.0)), p: vector(rng, 8.0) },
            sent: rng.gen_bool(0.5).then(|| vector(rng, 100.0)),
        })
        .collect();
    if rng.gen_bool(0.01) && !neighbours.is_empty() {
        neighbours[0].state.q[1] = f32::NAN;
    }
    let obstacles = (0..rng.gen_range(0..=if overflow { 10 } else { 8 }))
        .map(|_| {
            if rng.gen_bool(0.6) {
                ObstacleFrame::Sphere {
                    centre: plus(own.q, vector(rng, 8.0)),
                    radius: rng.gen_range(0.5..4.0),
                }
            } else {
                ObstacleFrame::Wall { point: plus(own.q, vector(rng, 6.0)), normal: vector(rng, 1.0) }
            }
        })
        .collect();
    Frame { own, target, neighbours, obstacles }
}

/// What the C program is expected to write for one frame, as the Rust
/// robot sensing for itself answers it: each call's status, then the
/// command; where the frame fits a sense frame, a responder to frames
/// (`framed`, the image's path) must give the same command.
fn expected(
    robot: &mut Stepwise<64, 8>,
    framed: Option<&mut Responder<64, 8>>,
    dimension: u8,
    seq: u32,
    f: &Frame,
    out: &mut Vec<u8>,
) -> ControlStatus {
    let code = |s: Result<Sensed, StepError>| match s {
        Ok(Sensed::Kept) => 0i32,
        Ok(Sensed::OutOfRange) => 6,
        Ok(Sensed::NotFinite) => 7,
        Err(e) => panic!("an offer in a period begun was refused: {e:?}"),
    };
    assert_eq!(robot.begin(&f.own), Ok(()));
    out.extend(0i32.to_le_bytes());
    for n in &f.neighbours {
        out.extend(code(robot.offer_neighbour(n)).to_le_bytes());
    }
    for o in &f.obstacles {
        out.extend(code(robot.offer_obstacle(o)).to_le_bytes());
    }
    let answer = robot.conclude(&f.target).unwrap();
    if let Some(framed) = framed {
        let frame = SenseFrame {
            seq,
            dimension,
            own: f.own,
            target: f.target,
            neighbours: f.neighbours.iter().copied().collect(),
            obstacles: f.obstacles.iter().copied().collect(),
        };
        assert_eq!(framed.respond(&frame), answer, "frame {seq}: the frame's answer");
    }
    out.extend(0i32.to_le_bytes());
    for u in answer.u {
        out.extend(u.to_bits().to_le_bytes());
    }
    out.push(match answer.status {
        ControlStatus::Ok => 0,
        ControlStatus::Filtered => 1,
        ControlStatus::Braking => 2,
        ControlStatus::NonFiniteInput => 3,
        ControlStatus::Overflow => 4,
        other => panic!("a step of valid gains answered {other:?}"),
    });
    out.extend(answer.dropped_neighbours.to_le_bytes());
    out.extend(answer.dropped_obstacles.to_le_bytes());
    answer.status
}

fn floats(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend(x.to_bits().to_le_bytes());
    }
}

fn write_frame(f: &Frame, out: &mut Vec<u8>) {
    for v in [f.own.q, f.own.p, f.target.q, f.target.p] {
        floats(out, &v);
    }
    out.extend((f.neighbours.len() as u32).to_le_bytes());
    for n in &f.neighbours {
        floats(out, &n.state.q);
        floats(out, &n.state.p);
        out.push(u8::from(n.sent.is_some()));
        floats(out, &n.sent.unwrap_or([0.0; 3]));
    }
    out.extend((f.obstacles.len() as u32).to_le_bytes());
    for o in &f.obstacles {
        match o {
            ObstacleFrame::Sphere { centre, radius } => {
                out.push(0);
                floats(out, centre);
                floats(out, &[*radius, 0.0, 0.0]);
            }
            ObstacleFrame::Wall { point, normal } => {
                out.push(1);
                floats(out, point);
                floats(out, normal);
            }
        }
    }
}

/// The static library of this build: `FLOCKTUNE_C_LIBRARY` where it is
/// set, else the one cargo built with the library this test links (in
/// the profile's `deps` folder, beside its rlib: the newest there that is
/// not newer than this test, which cargo links after it).
fn host_library() -> PathBuf {
    if let Some(p) = std::env::var_os("FLOCKTUNE_C_LIBRARY") {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().unwrap();
    let linked = std::fs::metadata(&exe).and_then(|m| m.modified()).unwrap();
    let deps = exe.parent().unwrap();
    std::fs::read_dir(deps)
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| {
            let name = e.file_name();
            let name = name.to_string_lossy();
            name.starts_with("libflocktune_c-") && name.ends_with(".a")
        })
        .filter_map(|e| Some((e.metadata().ok()?.modified().ok()?, e.path())))
        .filter(|(built, _)| *built <= linked)
        .max()
        .map(|(_, p)| p)
        .unwrap_or_else(|| {
            panic!("no libflocktune_c-*.a in {}: cargo builds it with the crate", deps.display())
        })
}

/// The C program built against the static library and its header, if a C
/// compiler is found (`CC`, or `cc`).
fn compiled(dir: &Path) -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let library = host_library();
    let exe = dir.join("replay");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let status = Command::new(&cc)
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-I"])
        .arg(manifest.join("include"))
        .arg(manifest.join("tests/c/replay.c"))
        .arg(&library)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&exe)
        .status()
        .unwrap_or_else(|e| panic!("the C compiler {cc} runs: {e}"));
    assert!(status.success(), "replay.c compiles and links against {}", library.display());
    exe
}

/// The recorded input of the C program (the key store, then each run's
/// blob and frames) and what the Rust controller answers to it, as the
/// program writes it.
fn recorded() -> (Vec<u8>, Vec<u8>) {
    let keys = keys();
    let store = common::store_of(&keys);
    // Each run: the gains, whether signed, whether its frames may hold
    // more than a sense frame (else each is checked against the frame's
    // answer too).
    let runs: [(GainRecord, bool, bool); 4] = [
        (record(2, RobotModel::PAPER), false, false),
        (record(3, RobotModel::PAPER), false, true),
        (filtered(2, Cooperation::Braking), true, false),
        (filtered(3, Cooperation::BrakingWithAccelerations), true, true),
    ];
    let mut input = Vec::new();
    input.extend((store.len() as u32).to_le_bytes());
    input.extend(&store);
    let mut want = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(0x0c11b);
    let mut overflowing = 0;
    let mut statuses = std::collections::BTreeMap::new();
    for (record, sign, overflow) in &runs {
        let plain = encoded(record);
        let blob = if *sign { signed(&plain) } else { plain };
        input.push(u8::from(*sign));
        input.extend((blob.len() as u32).to_le_bytes());
        input.extend(&blob);
        let opened = trust::open(&blob, sign.then_some(&keys)).unwrap();
        want.extend(0i32.to_le_bytes());
        want.extend(0i32.to_le_bytes());
        let mut line = String::new();
        flocktune_firmware::deploy::boot::BootLine::running(
            &opened.blob,
            opened.signer,
            &if *sign { keys.policy() } else { GainPolicy::DEFAULT },
        )
        .write_to(&mut line)
        .unwrap();
        // Less the image's name before it.
        let line = line.strip_prefix(flocktune_firmware::deploy::boot::SOURCE).unwrap();
        want.extend((line.len() as u32).to_le_bytes());
        want.extend(line.as_bytes());
        let mut robot: Stepwise<64, 8> = Stepwise::new();
        robot.configure(&opened.blob);
        let mut framed: Responder<64, 8> = Responder::for_blob(&opened.blob);
        input.extend((FRAMES as u32).to_le_bytes());
        for seq in 1..=FRAMES as u32 {
            let f = frame(&mut rng, *overflow);
            overflowing += usize::from(f.neighbours.len() > 64 || f.obstacles.len() > 8);
            write_frame(&f, &mut input);
            let framed = (!overflow).then_some(&mut framed);
            let status = expected(&mut robot, framed, record.dimension, seq, &f, &mut want);
            *statuses.entry(format!("{status:?}")).or_insert(0) += 1;
        }
    }
    input.push(0);
    input.extend(u32::MAX.to_le_bytes());
    // The frames reach what matters: full buffers and more, both filters.
    assert!(overflowing > 1_000, "{overflowing} frames overflow a buffer");
    for status in ["Ok", "Filtered", "Braking", "NonFiniteInput"] {
        assert!(statuses.get(status).is_some_and(|&n| n >= 20), "few commands {status}: {statuses:?}");
    }
    (input, want)
}

/// Runs the C program (`run`, given its input and output files) on the
/// recorded frames in `dir` and compares its answers with the Rust
/// controller's, byte for byte.
fn answers_as_the_rust_controller(dir: &Path, run: impl FnOnce(&Path, &Path) -> std::process::Output) {
    let (input, want) = recorded();
    let (input_path, output_path) = (dir.join("frames.bin"), dir.join("answers.bin"));
    std::fs::write(&input_path, &input).unwrap();
    let run = run(&input_path, &output_path);
    assert!(
        run.status.success(),
        "replay: {}{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    let got = std::fs::read(&output_path).unwrap();
    assert_eq!(got.len(), want.len(), "the C program wrote {} bytes, {} expected", got.len(), want.len());
    if let Some(at) = got.iter().zip(&want).position(|(g, w)| g != w) {
        panic!("the C program's answers differ from the Rust controller's from byte {at}");
    }
}

#[test]
fn c_program_answers_as_the_rust_controller_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let exe = compiled(dir.path());
    answers_as_the_rust_controller(dir.path(), |input, output| {
        Command::new(&exe).arg(input).arg(output).output().unwrap()
    });
}

/// The static library for the Cortex-M4F (`FLOCKTUNE_C_THUMB_LIBRARY`,
/// which `.ci/run` builds and sets), or none where it is not set outside CI.
fn thumb_library() -> Option<PathBuf> {
    match std::env::var_os("FLOCKTUNE_C_THUMB_LIBRARY") {
        Some(p) => Some(PathBuf::from(p)),
        None if std::env::var_os("CI").is_some() => {
            panic!("FLOCKTUNE_C_THUMB_LIBRARY is not set (bash .ci/run sets it)")
        }
        None => {
            eprintln!("FLOCKTUNE_C_THUMB_LIBRARY not set: the C program is not run on the Cortex-M4F (bash .ci/run runs it)");
            None
        }
    }
}

#[test]
fn c_program_on_the_cortex_m4f_under_qemu_answers_as_the_rust_controller_bit_for_bit() {
    let Some(library) = thumb_library() else { return };
    let dir = tempfile::tempdir().unwrap();
    let c = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c");
    let elf = dir.path().join("replay.elf");
    let status = Command::new("arm-none-eabi-gcc")
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"])
        .args(["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"])
        .args(["--specs=rdimon.specs", "-Wl,--no-warn-execstack", "-T"])
        .arg(c.join("mps2-an386.ld"))
        .arg("-I")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("include"))
        .arg(c.join("replay.c"))
        .arg(c.join("startup.c"))
        .arg(&library)
        .args(["-lm", "-o"])
        .arg(&elf)
        .status()
        .expect("arm-none-eabi-gcc runs (Debian's gcc-arm-none-eabi)");
    assert!(status.success(), "replay.c cross-compiles and links against {}", library.display());
    answers_as_the_rust_controller(dir.path(), |input, output| {
        let args =
            format!("enable=on,target=native,arg=replay,arg={},arg={}", input.display(), output.display());
        Command::new("qemu-system-arm")
            .args(["-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none"])
            .args(["-semihosting-config", &args, "-kernel"])
            .arg(&elf)
            .output()
            .expect("qemu-system-arm runs")
    });
}

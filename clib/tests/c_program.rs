//! A C program compiled with the host's C compiler against the static
//! library and its header answers 10,000 random frames (2-D and 3-D,
//! plain and signed gains, with and without the safety filter, full
//! buffers and more neighbours and obstacles than they hold) bit for bit
//! as the Rust controller does, on the host and on the Cortex-M4F under
//! QEMU; there, the library's flash, stack and instructions per period
//! are measured and pinned. Each at the capacity this crate is built with
//! (64/8, or 32/8 with feature `capacity-32-8`).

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
#[path = "../../firmware/tests/golden/mod.rs"]
mod golden;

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

/// The library's capacities (64/8, or 32/8 with feature `capacity-32-8`).
const NEIGHBOURS: usize = flocktune_c::FLOCKTUNE_NEIGHBOURS;
const OBSTACLES: usize = flocktune_c::FLOCKTUNE_OBSTACLES;

/// The C compiler's flags that select the header's capacity.
fn capacity_flags() -> &'static [&'static str] {
    if cfg!(feature = "capacity-32-8") {
        &["-DFLOCKTUNE_CAPACITY_32_8"]
    } else {
        &[]
    }
}

/// A random frame: up to `NEIGHBOURS` around the robot (most within the
/// sensing range 7.8), or where it may `overflow` up to 16 more (those
/// held), some sending their accelerations, one in a hundred frames a
/// non-finite one; up to `OBSTACLES`, or 2 more where it may overflow.
fn frame(rng: &mut ChaCha8Rng, overflow: bool) -> Frame {
    let own = StateFrame { q: vector(rng, 50.0), p: vector(rng, 8.0) };
    let target = StateFrame { q: plus(own.q, vector(rng, 30.0)), p: vector(rng, 10.0) };
    let count = if overflow && rng.gen_bool(0.5) {
        rng.gen_range(NEIGHBOURS - 4..=NEIGHBOURS + 16)
    } else {
        rng.gen_range(0..=NEIGHBOURS)
    };
    let mut neighbours: Vec<SentStateFrame> = (0..count)
        .map(|_| SentStateFrame {
            state: StateFrame { q: plus(own.q, vector(rng, 7.0)), p: vector(rng, 8.0) },
            sent: rng.gen_bool(0.5).then(|| vector(rng, 100.0)),
        })
        .collect();
    if rng.gen_bool(0.01) && !neighbours.is_empty() {
        neighbours[0].state.q[1] = f32::NAN;
    }
    let obstacles = (0..rng.gen_range(0..=if overflow { OBSTACLES + 2 } else { OBSTACLES }))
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
    robot: &mut Stepwise<NEIGHBOURS, OBSTACLES>,
    framed: Option<&mut Responder<NEIGHBOURS, OBSTACLES>>,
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

/// Whether the static library at `path` is the one built at capacity
/// 32/8 (it names `flocktune_robot_init_32_8`).
fn is_32_8(path: &Path) -> bool {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bytes.windows(b"flocktune_robot_init_32_8".len()).any(|w| w == b"flocktune_robot_init_32_8")
}

/// The static library of this build: `FLOCKTUNE_C_LIBRARY` where it is
/// set, else the one cargo built with the library this test links (in
/// the profile's `deps` folder, beside its rlib: the newest there of this
/// build's capacity that is not newer than this test, which cargo links
/// after it).
fn host_library() -> PathBuf {
    if let Some(p) = std::env::var_os("FLOCKTUNE_C_LIBRARY") {
        let p = PathBuf::from(p);
        assert_eq!(
            is_32_8(&p),
            cfg!(feature = "capacity-32-8"),
            "FLOCKTUNE_C_LIBRARY {} is of another capacity than this test's",
            p.display()
        );
        return p;
    }
    let exe = std::env::current_exe().unwrap();
    let linked = std::fs::metadata(&exe).and_then(|m| m.modified()).unwrap();
    let deps = exe.parent().unwrap();
    let mut built: Vec<_> = std::fs::read_dir(deps)
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| {
            let name = e.file_name();
            let name = name.to_string_lossy();
            name.starts_with("libflocktune_c-") && name.ends_with(".a")
        })
        .filter_map(|e| Some((e.metadata().ok()?.modified().ok()?, e.path())))
        .filter(|(built, _)| *built <= linked)
        .collect();
    built.sort();
    built
        .into_iter()
        .rev()
        .map(|(_, p)| p)
        .find(|p| is_32_8(p) == cfg!(feature = "capacity-32-8"))
        .unwrap_or_else(|| {
            panic!(
                "no libflocktune_c-*.a of this capacity in {}: cargo builds it with the crate",
                deps.display()
            )
        })
}

/// Compiles and links `replay.c` with the host's C compiler (`CC`, or
/// `cc`) against `library`, with the compiler's `flags`, into `exe`.
fn compile(library: &Path, flags: &[&str], exe: &Path) -> std::process::Output {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    Command::new(&cc)
        .env("LC_ALL", "C")
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"])
        .args(flags)
        .arg("-I")
        .arg(manifest.join("include"))
        .arg(manifest.join("tests/c/replay.c"))
        .arg(library)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(exe)
        .output()
        .unwrap_or_else(|e| panic!("the C compiler {cc} runs: {e}"))
}

/// The C program built against the static library and its header.
fn compiled(dir: &Path) -> PathBuf {
    let library = host_library();
    let exe = dir.join("replay");
    let built = compile(&library, capacity_flags(), &exe);
    assert!(
        built.status.success(),
        "replay.c compiles and links against {}: {}",
        library.display(),
        String::from_utf8_lossy(&built.stderr)
    );
    exe
}

/// A program whose header was configured for another capacity than the
/// library's (its `flocktune_robot` of another size) does not link.
#[test]
fn a_program_for_another_capacity_does_not_link() {
    let dir = tempfile::tempdir().unwrap();
    let library = host_library();
    let (flags, missing): (&[&str], _) = if cfg!(feature = "capacity-32-8") {
        (&[], "flocktune_robot_init")
    } else {
        (&["-DFLOCKTUNE_CAPACITY_32_8"], "flocktune_robot_init_32_8")
    };
    let built = compile(&library, flags, &dir.path().join("replay"));
    let said = String::from_utf8_lossy(&built.stderr);
    assert!(!built.status.success(), "a program for another capacity linked against {}", library.display());
    assert!(
        said.contains(&format!("undefined reference to `{missing}'")),
        "the link fails on {missing}: {said}"
    );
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
        let mut robot: Stepwise<NEIGHBOURS, OBSTACLES> = Stepwise::new();
        robot.configure(&opened.blob);
        let mut framed: Responder<NEIGHBOURS, OBSTACLES> = Responder::for_blob(&opened.blob);
        input.extend((FRAMES as u32).to_le_bytes());
        for seq in 1..=FRAMES as u32 {
            let f = frame(&mut rng, *overflow);
            overflowing += usize::from(f.neighbours.len() > NEIGHBOURS || f.obstacles.len() > OBSTACLES);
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

/// The static library for the Cortex-M4F at this build's capacity
/// (`FLOCKTUNE_C_THUMB_LIBRARY`, or `FLOCKTUNE_C_THUMB_LIBRARY_32_8` at
/// 32/8, which `.ci/run` builds and sets), or none where it is not set
/// outside CI.
fn thumb_library() -> Option<PathBuf> {
    let var = if cfg!(feature = "capacity-32-8") {
        "FLOCKTUNE_C_THUMB_LIBRARY_32_8"
    } else {
        "FLOCKTUNE_C_THUMB_LIBRARY"
    };
    match std::env::var_os(var) {
        Some(p) => Some(PathBuf::from(p)),
        None if std::env::var_os("CI").is_some() => panic!("{var} is not set (bash .ci/run sets it)"),
        None => {
            eprintln!("{var} not set: the C program is not run on the Cortex-M4F (bash .ci/run runs it)");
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
        .args(capacity_flags())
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

/// A frame that fills the robot's buffers, and `extra` neighbours and
/// obstacles more: every neighbour inside the sensing range (7.8), from
/// `nearest` away, moving at up to `spread` relative to the robot, half of
/// them sending their accelerations; every obstacle inside the obstacles'
/// range (4.68 from its surface).
fn full_frame(rng: &mut ChaCha8Rng, crowd: Crowd) -> Frame {
    let own = StateFrame { q: vector(rng, 50.0), p: vector(rng, 8.0) };
    let target = StateFrame { q: plus(own.q, vector(rng, 30.0)), p: vector(rng, 10.0) };
    let towards = |rng: &mut ChaCha8Rng, distance: f32| {
        let v = vector(rng, 1.0);
        let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-3);
        [v[0] * distance / norm, v[1] * distance / norm, v[2] * distance / norm]
    };
    let neighbours = (0..NEIGHBOURS + crowd.extra.0)
        .map(|j| {
            let distance = rng.gen_range(crowd.nearest..7.5);
            let at = towards(rng, distance);
            SentStateFrame {
                state: StateFrame { q: plus(own.q, at), p: plus(own.p, vector(rng, crowd.spread)) },
                sent: (j % 2 == 0).then(|| vector(rng, crowd.spread * 10.0)),
            }
        })
        .collect();
    let obstacles = (0..OBSTACLES + crowd.extra.1)
        .map(|k| {
            let gap = rng.gen_range(crowd.nearest.min(4.0) * 0.5..4.5);
            if k % 2 == 0 {
                let radius = rng.gen_range(0.5..3.0);
                let centre = plus(own.q, towards(rng, radius + gap));
                ObstacleFrame::Sphere { centre, radius }
            } else {
                let normal = towards(rng, 1.0);
                let point = [-normal[0] * gap, -normal[1] * gap, -normal[2] * gap];
                ObstacleFrame::Wall { point: plus(own.q, point), normal }
            }
        })
        .collect();
    Frame { own, target, neighbours, obstacles }
}

/// The crowd of a measured frame ([`full_frame`]).
#[derive(Clone, Copy)]
struct Crowd {
    nearest: f32,
    spread: f32,
    /// Neighbours and obstacles beyond the buffers (evicted or dropped).
    extra: (usize, usize),
}

/// A crowd it brakes in under the braking check, and one it only filters in.
const DENSE: Crowd = Crowd { nearest: 1.0, spread: 10.0, extra: (0, 0) };
const CALM: Crowd = Crowd { nearest: 5.0, spread: 0.5, extra: (0, 0) };

/// One measured run: its blob, whether signed (and checked with the
/// keys), and its one frame.
struct Measured {
    blob: Vec<u8>,
    signed: bool,
    crowd: Crowd,
}

/// The figures of the library on the Cortex-M4F at this build's capacity:
/// flash and RAM of its sections in the linked program, and per run (2-D
/// and 3-D, plain, then signed with the safety filter) the stack of each
/// call and the instructions of a control period.
#[derive(Debug, PartialEq)]
struct Footprint {
    code: u64,
    constants: u64,
    ram: u64,
    keys_stack: u64,
    runs: Vec<RunFigures>,
}

#[derive(Debug, PartialEq)]
struct RunFigures {
    /// gains_open, describe, robot_init, begin, offer_neighbour,
    /// offer_obstacle, compute.
    stack: [u64; 7],
    /// A whole period, its begin and offers, its compute.
    instructions: [u64; 3],
}

/// The runs measured: the paper's gains in 2-D and 3-D; the sampled safety
/// filter with the braking check (2-D) and with neighbours' sent
/// accelerations (3-D), signed, in a crowd that makes it brake (the worst
/// case) and, in 3-D, in one it only filters; the filter of neighbours
/// that share its policy (without the braking check) in that calmer
/// crowd; then the paths the full buffers do not take: frames of 16
/// neighbours and 4 obstacles more than the buffers hold (each offer
/// evicting the farthest), without and with the filter, and the deepest
/// way of opening a blob, a certified blob of format version 2.
fn measured_runs() -> Vec<Measured> {
    let plain = |record: GainRecord, crowd| Measured { blob: encoded(&record), signed: false, crowd };
    let sealed =
        |record: GainRecord, crowd| Measured { blob: signed(&encoded(&record)), signed: true, crowd };
    let overflowing = Crowd { extra: (16, 4), ..DENSE };
    vec![
        plain(record(2, RobotModel::PAPER), DENSE),
        plain(record(3, RobotModel::PAPER), DENSE),
        sealed(filtered(2, Cooperation::Braking), DENSE),
        sealed(filtered(3, Cooperation::BrakingWithAccelerations), DENSE),
        sealed(filtered(3, Cooperation::BrakingWithAccelerations), CALM),
        sealed(filtered(3, Cooperation::Shared), CALM),
        plain(record(3, RobotModel::PAPER), overflowing),
        sealed(filtered(3, Cooperation::Shared), Crowd { extra: (16, 4), ..CALM }),
        Measured { blob: golden::GOLDEN_V2_CERTIFIED.to_vec(), signed: false, crowd: DENSE },
    ]
}

/// Sums the sizes of the input sections of `library`'s members in a GNU
/// ld map (after garbage collection): code (`.text`), constants
/// (`.rodata`, unwinding tables) and RAM (`.data`, `.bss`).
fn library_sections(map: &str, library: &Path) -> (u64, u64, u64) {
    let member = format!("{}(", library.file_name().unwrap().to_string_lossy());
    let layout = map.split_once("Linker script and memory map").expect("a GNU ld map").1;
    let lines: Vec<&str> = layout.lines().collect();
    let (mut code, mut constants, mut ram) = (0, 0, 0);
    for (i, line) in lines.iter().enumerate() {
        // An input section: " .name addr size file", or " .name" with the
        // rest on the next line.
        let Some(rest) = line.strip_prefix(' ').filter(|r| r.starts_with('.')) else { continue };
        let mut words = rest.split_whitespace();
        let name = words.next().unwrap();
        let mut tail: Vec<&str> = words.collect();
        if tail.is_empty() {
            match lines.get(i + 1) {
                Some(next) if next.starts_with("                0x") => {
                    tail = next.split_whitespace().collect()
                }
                _ => continue,
            }
        }
        let [_, size, file, ..] = tail[..] else { continue };
        if !file.contains(&member) {
            continue;
        }
        let size = u64::from_str_radix(size.trim_start_matches("0x"), 16).unwrap();
        if name.starts_with(".text") {
            code += size;
        } else if name.starts_with(".rodata") || name.starts_with(".ARM.ex") {
            constants += size;
        } else if name.starts_with(".data") || name.starts_with(".bss") {
            ram += size;
        }
    }
    (code, constants, ram)
}

/// The numbers after each of `names` in `line`.
fn figures<const N: usize>(line: &str, names: [&str; N]) -> [u64; N] {
    let words: Vec<&str> = line.split_whitespace().collect();
    names.map(|name| {
        let at = words.iter().position(|w| *w == name).unwrap_or_else(|| panic!("`{name}` in `{line}`"));
        words[at + 1].parse().unwrap_or_else(|_| panic!("a number after `{name}` in `{line}`"))
    })
}

/// `arm-none-eabi-gcc` for the Cortex-M4F (hard float), at this build's
/// capacity, with the library's header.
fn cross_compiler() -> Command {
    let mut gcc = Command::new("arm-none-eabi-gcc");
    gcc.env("LC_ALL", "C")
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"])
        .args(capacity_flags())
        .args(["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"])
        .args(["-Wl,--no-warn-execstack", "-Wl,--gc-sections", "-I"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("include"));
    gcc
}

/// Builds `measure.c` against the Cortex-M4F library, runs it under QEMU
/// with `-icount shift=0` and reads its figures; the flash from the API
/// alone (`footprint.c`) linked without the C library.
fn footprint(library: &Path) -> Footprint {
    let dir = tempfile::tempdir().unwrap();
    let c = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c");
    let (api, map) = (dir.path().join("footprint.elf"), dir.path().join("footprint.map"));
    let status = cross_compiler()
        .arg("-nostdlib")
        .arg(format!("-Wl,-Map={}", map.display()))
        .arg("-T")
        .arg(c.join("mps2-an386.ld"))
        .arg(c.join("footprint.c"))
        .arg(library)
        .args(["-lgcc", "-o"])
        .arg(&api)
        .status()
        .expect("arm-none-eabi-gcc runs (Debian's gcc-arm-none-eabi)");
    assert!(status.success(), "footprint.c links against {} alone", library.display());
    let (code, constants, ram) = library_sections(&std::fs::read_to_string(&map).unwrap(), library);

    let elf = dir.path().join("measure.elf");
    let status = cross_compiler()
        .args(["--specs=rdimon.specs", "-T"])
        .arg(c.join("mps2-an386.ld"))
        .arg(c.join("measure.c"))
        .arg(c.join("startup.c"))
        .arg(library)
        .args(["-lm", "-o"])
        .arg(&elf)
        .status()
        .expect("arm-none-eabi-gcc runs (Debian's gcc-arm-none-eabi)");
    assert!(status.success(), "measure.c cross-compiles and links against {}", library.display());

    let keys = keys();
    let store = common::store_of(&keys);
    let mut input = Vec::new();
    input.extend((store.len() as u32).to_le_bytes());
    input.extend(&store);
    let mut rng = ChaCha8Rng::seed_from_u64(0xf00d);
    let runs = measured_runs();
    for run in &runs {
        input.push(u8::from(run.signed));
        input.extend((run.blob.len() as u32).to_le_bytes());
        input.extend(&run.blob);
        input.extend(1u32.to_le_bytes());
        write_frame(&full_frame(&mut rng, run.crowd), &mut input);
    }
    input.push(0);
    input.extend(u32::MAX.to_le_bytes());
    let input_path = dir.path().join("frames.bin");
    std::fs::write(&input_path, &input).unwrap();
    let args = format!("enable=on,target=native,arg=measure,arg={}", input_path.display());
    let run = Command::new("qemu-system-arm")
        .args(["-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none"])
        .args(["-icount", "shift=0", "-semihosting-config", &args, "-kernel"])
        .arg(&elf)
        .output()
        .expect("qemu-system-arm runs");
    let text = String::from_utf8_lossy(&run.stdout).into_owned();
    println!("{text}{}", String::from_utf8_lossy(&run.stderr));
    assert!(run.status.success(), "measure ran to its end");
    let line = |prefix: &str| {
        text.lines().find(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("a `{prefix}` line: {text}"))
    };
    // SysTick counts one tick per 40 instructions on mps2-an386's 25 MHz.
    assert_eq!(line("calibration:"), "calibration: 2000000 instructions in 50000 ticks");
    let [keys_stack] = figures(line("keys_read:"), ["stack"]);
    let runs = runs
        .iter()
        .enumerate()
        .map(|(r, run)| {
            let stack = figures(
                line(&format!("run {r}: stack")),
                [
                    "gains_open",
                    "describe",
                    "robot_init",
                    "begin",
                    "offer_neighbour",
                    "offer_obstacle",
                    "compute",
                ],
            );
            let timed = line(&format!("run {r}: instructions"));
            // Full buffers, the extra ones dropped, a command computed
            // (plain, filtered, braking, or of an overflowing frame).
            let [status, ..] = figures(timed, ["status"]);
            assert!([0, 1, 2, 4].contains(&status), "run {r}: a command computed: {timed}");
            let (n, o) = run.crowd.extra;
            assert!(timed.ends_with(&format!("dropped {n} {o}")), "run {r}: {n} and {o} dropped: {timed}");
            RunFigures { stack, instructions: figures(timed, ["period", "offers", "compute"]) }
        })
        .collect();
    Footprint { code, constants, ram, keys_stack, runs }
}

#[test]
fn c_library_footprint_on_the_cortex_m4f_under_qemu() {
    let Some(library) = thumb_library() else { return };
    let got = footprint(&library);
    println!("{got:#?}");
    assert_eq!(got.ram, 0, "the library has no RAM of its own");
    // The figures of docs/memory.md and docs/c-library.md: a change to the
    // firmware, the library or the toolchain moves them (measure again and
    // say so there).
    assert_eq!(got, pinned(), "the C library's footprint on the Cortex-M4F (docs/memory.md)");
}

/// The figures `docs/memory.md` records, at this build's capacity.
fn pinned() -> Footprint {
    // Per run: the stack of each call, then instructions (period, offers, compute).
    let run = |stack: [u64; 7], instructions: [u64; 3]| RunFigures { stack, instructions };
    if cfg!(feature = "capacity-32-8") {
        Footprint {
            code: 118_970,
            constants: 16_034,
            ram: 0,
            keys_stack: 2_276,
            runs: vec![
                run([4_076, 276, 616, 340, 280, 160, 416], [15_288, 7_412, 7_876]),
                run([4_076, 276, 616, 244, 284, 184, 440], [16_962, 8_268, 8_694]),
                run([4_076, 276, 840, 340, 280, 160, 3_232], [314_385, 7_412, 306_973]),
                run([4_076, 276, 840, 244, 284, 184, 3_552], [326_948, 8_268, 318_680]),
                run([4_076, 276, 840, 244, 284, 184, 3_120], [262_788, 8_268, 254_520]),
                run([4_076, 276, 840, 244, 284, 184, 3_120], [36_195, 8_268, 27_927]),
                run([4_076, 276, 616, 244, 352, 216, 440], [23_982, 15_852, 8_130]),
                run([4_076, 276, 840, 244, 352, 216, 3_120], [44_259, 16_162, 28_097]),
                run([5_208, 276, 616, 340, 280, 160, 416], [15_664, 7_412, 8_252]),
            ],
        }
    } else {
        Footprint {
            code: 119_860,
            constants: 16_034,
            ram: 0,
            keys_stack: 2_276,
            runs: vec![
                run([4_076, 276, 616, 372, 312, 160, 416], [28_844, 12_846, 15_998]),
                run([4_076, 276, 616, 244, 328, 184, 440], [31_722, 14_552, 17_170]),
                run([4_076, 276, 840, 372, 312, 160, 3_232], [575_126, 12_846, 562_280]),
                run([4_076, 276, 840, 244, 328, 184, 3_552], [677_239, 14_552, 662_687]),
                run([4_076, 276, 840, 244, 328, 184, 3_120], [511_044, 14_552, 496_492]),
                run([4_076, 276, 840, 244, 328, 184, 3_120], [64_727, 14_552, 50_175]),
                run([4_076, 276, 616, 244, 368, 216, 440], [40_662, 24_112, 16_550]),
                run([4_076, 276, 840, 244, 368, 208, 3_336], [75_001, 23_634, 51_367]),
                run([5_208, 276, 616, 372, 312, 160, 416], [28_542, 12_846, 15_696]),
            ],
        }
    }
}

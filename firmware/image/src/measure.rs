//! Stack high-water mark of the worst case, measured by painting.
//!
//! Paints the free RAM between the end of the static data and the current
//! stack pointer, runs the heaviest paths the image has (boot; a sense
//! frame with full neighbour and obstacle buffers: frame reader, decoder,
//! controller, safety filter, encoder; and, in the full image, a gain
//! update sent over the link and committed: the new blob checked, written
//! into the other slot, read back and run), finds the lowest address
//! whose paint was overwritten, and reports the stack used over
//! semihosting. Then it times the control
//! step alone (u_i from a full frame, 1000 times), without and with the
//! safety filter, with SysTick, which
//! under `qemu-system-arm -icount shift=0` (one instruction per virtual
//! nanosecond) counts instructions: SysTick runs on the core clock (25 MHz
//! on mps2-an386, one tick 40 instructions; 168 MHz on the STM32F405), and
//! a loop of known length calibrates ticks to instructions. Last, the check an image
//! makes of a signed blob at boot (`trust::open` with one trusted key):
//! its stack, painted the same way, and its instructions. Then it ends the
//! run.

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m_semihosting::{debug, hprintln};
use flocktune_firmware::control::safety::SafetyFilter;
#[cfg(feature = "signed-updates")]
use flocktune_firmware::deploy::policy::GainPolicy;
#[cfg(feature = "signed-updates")]
use flocktune_firmware::deploy::slots::{SlotId, Slots};
#[cfg(feature = "signed-updates")]
use flocktune_firmware::deploy::trust::{self, FleetId, PublicKey, TrustedKeys, MAX_SIGNED_LEN};
use flocktune_firmware::link::wire::{agent_state, obstacle_shape};
use flocktune_firmware::link::{
    self, FrameReader, HOST_SCRATCH, MAX_HOST_WIRE, MAX_ROBOT_WIRE, ROBOT_SCRATCH,
};
use flocktune_firmware::{ControlLaw, Controller, ObstacleShape, TargetTerm};
#[cfg(feature = "signed-updates")]
use flocktune_shared::frame::RobotFrame;
#[cfg(feature = "sent-accelerations")]
use flocktune_shared::frame::SentStateFrame as SentState;
use flocktune_shared::frame::{ControlFrame, HostFrame};
use flocktune_shared::frame::{ObstacleFrame, SenseFrame, StateFrame, FRAME_NEIGHBOURS, FRAME_OBSTACLES};
#[cfg(feature = "signed-updates")]
use flocktune_shared::update::UpdateReply;
use flocktune_shared::{FlockParams, GainRecord, Gains};

const PAINT: u32 = 0xDEAD_BEEF;

extern "C" {
    static mut __sheap: u32;
    static _stack_start: u32;
}

/// The heaviest step: the paper's control law (Table I gains for 115
/// robots, linear target term), the same law for a robot with an
/// acceleration limit of 100 with its safety filter (margin 0.2, gamma 1;
/// every neighbour and wall gives a constraint, many broken), and the
/// heaviest frame: 3-D, 64 neighbours all within r, 8 walls all within r'.
#[cfg_attr(not(feature = "safety-filter"), allow(dead_code))]
struct Worst {
    law: ControlLaw,
    limited: ControlLaw,
    filter: SafetyFilter,
    frame: SenseFrame,
}

fn worst_frame() -> Option<Worst> {
    let (Ok(params), Some(Ok(gains))) =
        (FlockParams::PAPER.validate(), Gains::paper(115).map(Gains::validate))
    else {
        return None;
    };
    let law = ControlLaw::new(params, gains, TargetTerm::Linear);
    let robot =
        flocktune_shared::RobotModel { max_accel: Some(100.0), ..flocktune_shared::RobotModel::PAPER }
            .validate()
            .ok()?;
    let filter = SafetyFilter::new(robot, 0.2, 1.0).ok()?;
    let mut frame = SenseFrame {
        seq: 1,
        dimension: 3,
        own: StateFrame { q: [0.0; 3], p: [1.0, 0.0, 0.0] },
        target: StateFrame { q: [50.0, 0.0, 0.0], p: [1.0, 0.0, 0.0] },
        neighbours: heapless::Vec::new(),
        obstacles: heapless::Vec::new(),
    };
    for k in 0..FRAME_NEIGHBOURS {
        let (x, y) = ((k % 8) as f32 * 0.9 - 3.2, (k / 8) as f32 * 0.9 - 3.2);
        let _ = frame.neighbours.push(StateFrame { q: [x, y, 0.5], p: [0.5; 3] });
    }
    for k in 0..FRAME_OBSTACLES {
        let x = 1.0 + 0.4 * k as f32;
        let _ = frame.obstacles.push(ObstacleFrame::Wall { point: [x, 0.0, 0.0], normal: [-1.0, 0.1, 0.0] });
    }
    Some(Worst { law, limited: law.for_robot(robot), filter, frame })
}

/// The image's whole path on the worst-case frame: a signed blob for the
/// worst case's robot (acceleration limit 100, the safety filter on)
/// installed into slot A, the robot booted on it as the image boots
/// (keys, both slots checked), then the frame as it arrives on the wire:
/// byte-wise frame reader, decode, the robot's answer (the law, then the
/// filter), the reply encoded.
#[cfg(feature = "signed-updates")]
#[inline(never)]
fn worst_case(signed: &[u8], keys: &TrustedKeys, wire: &[u8]) {
    // SAFETY: the measuring build's only instance.
    let device = unsafe { crate::flash::take() };
    let Ok(mut slots) = Slots::new(device, crate::flash::LAYOUT) else { return };
    if slots.install_keys(SlotId::A, keys).is_err() || slots.install(SlotId::A, signed, Some(keys)).is_err() {
        hprintln!("worst case: could not install the keys and the signed blob");
        return;
    }
    // Built once and booted in place, as the image does.
    let mut robot = crate::robot::ImageRobot::unbooted(slots);
    if robot.boot_in_place().is_err() {
        return;
    }
    // The frames as the image serves them (one reader, one reply buffer):
    // the sense frames, then the update's; the last sense frame's answer
    // is reported.
    let mut reader: FrameReader<MAX_HOST_WIRE> = FrameReader::new();
    let (mut s, mut w) = ([0u8; ROBOT_SCRATCH], [0u8; MAX_ROBOT_WIRE]);
    let mut answered = None;
    for &b in wire {
        if let Some(Ok(received)) = reader.push(b) {
            let reply = crate::answer_decoded(&mut robot, received);
            let _ = link::encode(&reply, &mut s, &mut w);
            match reply {
                RobotFrame::Control(c) => answered = Some(c),
                RobotFrame::Update { reply, .. } => {
                    if let Some(c) = answered.take() {
                        report(&c);
                    }
                    if let r @ (UpdateReply::Installed { .. } | UpdateReply::Refused(_)) = reply {
                        hprintln!("worst case: the update's commit answered {:?}", r)
                    }
                }
            }
        }
    }
    if let Some(c) = answered {
        report(&c);
    }
}

/// Bytes of the worst case's frames: the sense frame, then a gain
/// update's (begin, its chunks in order, commit).
#[cfg(feature = "signed-updates")]
const UPDATE_WIRE: usize =
    (3 + MAX_SIGNED_LEN.div_ceil(flocktune_shared::update::UPDATE_CHUNK)) * MAX_HOST_WIRE;

/// The frames of a gain update of `signed`, encoded into `out` from `at`
/// on, as `flocktune update` sends them; where they end.
#[cfg(feature = "signed-updates")]
fn update_frames(signed: &[u8], out: &mut [u8], mut at: usize) -> Option<usize> {
    use flocktune_shared::update::{UpdateRequest, UPDATE_CHUNK};
    let len = u16::try_from(signed.len()).ok()?;
    let mut requests = heapless::Vec::<UpdateRequest, { 2 + MAX_SIGNED_LEN.div_ceil(UPDATE_CHUNK) }>::new();
    requests.push(UpdateRequest::Begin { len }).ok()?;
    for (i, chunk) in signed.chunks(UPDATE_CHUNK).enumerate() {
        let offset = u16::try_from(i * UPDATE_CHUNK).ok()?;
        requests.push(UpdateRequest::Chunk { offset, data: heapless::Vec::from_slice(chunk).ok()? }).ok()?;
    }
    requests.push(UpdateRequest::Commit).ok()?;
    let mut scratch = [0u8; HOST_SCRATCH];
    for (id, request) in requests.into_iter().enumerate() {
        let frame = HostFrame::Update { id: u16::try_from(id).ok()?, request };
        let n = link::encode(&frame, &mut scratch, out.get_mut(at..)?).ok()?;
        at += n;
    }
    Some(at)
}

/// The controller-only image's path on the worst-case frame: the plain
/// blob decoded as the image boots it, then the frame as it arrives on the
/// wire, answered by the responder the blob configures (the filter too
/// when the image runs it), the reply encoded.
#[cfg(not(feature = "signed-updates"))]
#[inline(never)]
fn worst_case(plain: &[u8], wire: &[u8]) {
    let Ok(valid) = flocktune_firmware::deploy::blob::decode(plain) else {
        hprintln!("worst case: could not decode the blob");
        return;
    };
    let mut responder = if cfg!(feature = "safety-filter") {
        crate::ImageResponder::for_blob(&valid)
    } else {
        crate::ImageResponder::new(Some(valid.law(TargetTerm::Linear)), None)
    };
    feed(wire, |bytes| match crate::answer_viewed(&mut responder, bytes) {
        link::ControllerAnswer::Control(c) => Some(c),
        link::ControllerAnswer::NoKeys { .. } => None,
    });
}

/// Feeds `wire` (the worst-case sense frames) byte by byte through the
/// frame reader, has `answer` decode and answer each frame as the image
/// does (its control frame), encodes each reply as the image does, and
/// reports the last.
#[cfg(not(feature = "signed-updates"))]
fn feed(wire: &[u8], mut answer: impl FnMut(&mut [u8]) -> Option<ControlFrame>) {
    let mut reader: FrameReader<MAX_HOST_WIRE> = FrameReader::new();
    let mut answered = None;
    for &b in wire {
        if let Some(Ok(received)) = reader.push(b) {
            let Some(reply) = answer(received) else { return };
            let (mut s, mut w) = ([0u8; ROBOT_SCRATCH], [0u8; MAX_ROBOT_WIRE]);
            let _ = link::encode_controller_answer(&link::ControllerAnswer::Control(reply), &mut s, &mut w);
            answered = Some(reply);
        }
    }
    if let Some(reply) = answered {
        report(&reply);
    }
}

/// Says what the image answered to the worst-case sense frame.
fn report(reply: &ControlFrame) {
    hprintln!(
        "worst case: capacity {}/{}; {} neighbours, {} obstacles in the frame; status {:?}, {} neighbours and {} obstacles dropped",
        crate::NEIGHBOURS,
        crate::OBSTACLES,
        FRAME_NEIGHBOURS,
        FRAME_OBSTACLES,
        reply.status,
        reply.dropped_neighbours,
        reply.dropped_obstacles
    );
}

/// SysTick ticks (core clock) that `f` takes; 24 bits, so at most about
/// 16.7 million ticks (671 million instructions): `None` where the counter
/// wrapped, so that no count is a wrapped one.
fn ticks(f: impl FnOnce()) -> Option<u32> {
    // SAFETY: the measurement owns the core; nothing else uses SysTick.
    let mut syst = unsafe { cortex_m::Peripherals::steal() }.SYST;
    syst.set_clock_source(cortex_m::peripheral::syst::SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    // Also clears the wrap flag.
    syst.clear_current();
    syst.enable_counter();
    let start = cortex_m::peripheral::SYST::get_current();
    f();
    let end = cortex_m::peripheral::SYST::get_current();
    let wrapped = syst.has_wrapped();
    syst.disable_counter();
    (!wrapped).then_some(start.wrapping_sub(end) & 0x00FF_FFFF)
}

/// Instructions a run takes, or none where SysTick could not count them.
#[derive(Clone, Copy)]
struct Instructions(Option<u64>);

impl Instructions {
    /// These less `other`'s (0 at least; none where either is none).
    fn less(self, other: Self) -> Self {
        Self(self.0.zip(other.0).map(|(a, b)| a.saturating_sub(b)))
    }
}

impl core::fmt::Display for Instructions {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.0 {
            Some(n) => write!(f, "{n}"),
            None => f.write_str("unmeasured"),
        }
    }
}

/// SysTick ticks the calibration loop's 2,000,000 instructions take
/// ([`time_control`] measures it before anything is timed; 50,000 ticks
/// on mps2-an386's 25 MHz).
static CALIBRATION_TICKS: AtomicU32 = AtomicU32::new(50_000);

/// Instructions `ticks` of SysTick are, over `runs` runs, by the calibration.
fn instructions(ticks: u64, runs: u64) -> u64 {
    ticks * 2_000_000 / (u64::from(CALIBRATION_TICKS.load(Ordering::Relaxed).max(1)) * runs.max(1))
}

/// Runs `f` `RUNS` times under SysTick, in batches of `BATCH` each timed
/// apart (a batch of steps of up to 6.7 million instructions stays within
/// the counter), and returns instructions per run (by the calibration
/// under `-icount shift=0`); none, said, where a batch overran the counter.
fn instructions_per_run(mut f: impl FnMut() -> f32) -> Instructions {
    const RUNS: u32 = 1000;
    const BATCH: u32 = 100;
    let mut elapsed = 0u64;
    for _ in 0..RUNS / BATCH {
        let batch = ticks(|| {
            let mut sink = 0.0f32;
            for _ in 0..BATCH {
                sink += f();
            }
            core::hint::black_box(sink);
        });
        let Some(batch) = batch else {
            hprintln!("a batch of {} runs overran SysTick's 24 bits", BATCH);
            return Instructions(None);
        };
        elapsed += u64::from(batch);
    }
    Instructions(Some(instructions(elapsed, u64::from(RUNS))))
}

/// Times `respond(frame)`, the control step alone (after the stack
/// measurement, so its extra controllers are not counted), with SysTick,
/// without and with the safety filter, then the phases of the same step on
/// a bare 3-D controller: sensing (range checks, buffer offers and
/// evictions, beta-agents), sorting the buffers, and the sums of the
/// control law.
#[inline(never)]
fn time_control(worst: &Worst) {
    let (law, frame) = (worst.law, &worst.frame);
    let mut responder: crate::ImageResponder = crate::ImageResponder::new(Some(law), None);
    // Calibration: a loop of exactly 2 instructions per turn (subs, bne).
    let calibration = ticks(|| {
        // SAFETY: a register-only countdown loop.
        unsafe {
            core::arch::asm!("1:", "subs {n}, #1", "bne 1b", n = inout(reg) 1_000_000u32 => _, options(nomem, nostack));
        }
    });
    hprintln!("calibration: 2000000 instructions in {} ticks", calibration.unwrap_or(u32::MAX));
    if let Some(ticks) = calibration {
        CALIBRATION_TICKS.store(ticks, Ordering::Relaxed);
    }

    let respond =
        instructions_per_run(|| core::hint::black_box(responder.respond(core::hint::black_box(frame))).u[0]);
    hprintln!("control step: {} instructions per u_i under -icount shift=0", respond);
    // The same step as the controller-only image serves it: the frame read
    // in place (`link::decode_view`, done once here), its neighbours
    // decoded from the frame's bytes inside the step.
    let mut scratch = [0u8; HOST_SCRATCH];
    let mut wire = [0u8; MAX_HOST_WIRE];
    if let Ok(n) = link::encode(&HostFrame::Sense(frame.clone()), &mut scratch, &mut wire) {
        if let Ok(link::HostView::Sense(view)) = link::decode_view(&mut wire[..n - 1]) {
            let mut viewing: crate::ImageResponder = crate::ImageResponder::new(Some(law), None);
            let viewed = instructions_per_run(|| {
                core::hint::black_box(viewing.respond_view(core::hint::black_box(&view))).u[0]
            });
            hprintln!("control step from a view: {} instructions per u_i", viewed);
        }
    }

    let mut ctl: Controller<3, { crate::NEIGHBOURS }, { crate::OBSTACLES }> = Controller::new(law);
    let shapes: heapless::Vec<ObstacleShape<3>, FRAME_OBSTACLES> =
        frame.obstacles.iter().map(obstacle_shape).collect();
    let own = agent_state(&frame.own);
    let target = agent_state(&frame.target);
    let sense = |ctl: &mut Controller<3, { crate::NEIGHBOURS }, { crate::OBSTACLES }>| {
        ctl.begin(own);
        for n in &frame.neighbours {
            ctl.sense_neighbour(agent_state(core::hint::black_box(n)));
        }
        for o in &shapes {
            ctl.sense_obstacle(core::hint::black_box(o));
        }
    };
    let sensing = instructions_per_run(|| {
        sense(&mut ctl);
        0.0
    });
    let sorting = instructions_per_run(|| {
        sense(&mut ctl);
        ctl.neighbours().len() as f32 + ctl.beta_agents().len() as f32
    });
    let controlling = instructions_per_run(|| {
        sense(&mut ctl);
        ctl.control(&target).u[0]
    });
    hprintln!(
        "phases of a bare 3-D controller: sense {} (range checks, offers, evictions, beta-agents), sort {}, sums {}; all {} instructions",
        sensing,
        sorting.less(sensing),
        controlling.less(sorting),
        controlling
    );
    // The serving step with the safety filter, for the robot with an
    // acceleration limit (every kept neighbour and wall gives a constraint).
    #[cfg(feature = "safety-filter")]
    {
        time_filter(worst, respond);
        time_barriers::<2>(worst);
        time_barriers::<3>(worst);
    }
}

/// Times both barriers on the worst-case frame sensed by a `D`-dimensional
/// controller of the robot with limits: the continuous ones (rules S1 to
/// S4) and the sampled ones (S5 to S12) derived for the realistic robot's
/// world (exact motion, lag 0.05, noise 0.05, one period of delay, sight
/// r), the robot remembering its commands; each less the sensing.
#[cfg(feature = "safety-filter")]
#[inline(never)]
fn time_barriers<const D: usize>(worst: &Worst) {
    use flocktune_firmware::control::safety::sampled::{Cooperation, Recall, World};
    use flocktune_shared::conditions::UpdateRule;
    use flocktune_shared::robot::Disturbance;
    let frame = &worst.frame;
    let robot = flocktune_shared::RobotModel {
        max_accel: Some(100.0),
        max_speed: Some(60.0),
        actuator_lag: Some(0.05),
        ..flocktune_shared::RobotModel::PAPER
    };
    let world = World {
        dt: 0.02,
        update: UpdateRule::Exact,
        disturbance: Disturbance { position_noise: 0.05, velocity_noise: 0.05, delay: 1, loss: 0.05 },
        cooperation: Cooperation::Shared,
        sight: Some(FlockParams::PAPER.r),
    };
    let Some(sampled) = robot
        .validate()
        .ok()
        .and_then(|r| SafetyFilter::new(r, 0.2, 1.0).ok())
        .and_then(|f| f.in_world(world).ok())
    else {
        return;
    };
    let Some(motion) = sampled.sampled() else { return };
    let mut recall = Recall::<D>::new();
    let shapes: heapless::Vec<ObstacleShape<D>, FRAME_OBSTACLES> =
        frame.obstacles.iter().map(obstacle_shape).collect();
    let mut ctl: Controller<D, { crate::NEIGHBOURS }, { crate::OBSTACLES }> = Controller::new(worst.limited);
    let own = agent_state(&frame.own);
    let sense = |ctl: &mut Controller<D, { crate::NEIGHBOURS }, { crate::OBSTACLES }>| {
        ctl.begin(own);
        for n in &frame.neighbours {
            ctl.sense_neighbour(agent_state(core::hint::black_box(n)));
        }
        for o in &shapes {
            ctl.sense_obstacle(core::hint::black_box(o));
        }
    };
    sense(&mut ctl);
    let u = ctl.control(&agent_state(&frame.target)).u;
    recall.remember(&u, motion);
    let sensing = instructions_per_run(|| {
        sense(&mut ctl);
        ctl.neighbours().len() as f32 + ctl.beta_agents().len() as f32
    });
    let continuous = instructions_per_run(|| {
        sense(&mut ctl);
        worst.filter.filter(&mut ctl, core::hint::black_box(u)).u[0]
    });
    let derived = instructions_per_run(|| {
        sense(&mut ctl);
        sampled.filter_recalling(&mut ctl, core::hint::black_box(u), Some(&recall)).u[0]
    });
    sense(&mut ctl);
    let derived_stack = stack_used(|| {
        core::hint::black_box(sampled.filter_recalling(&mut ctl, core::hint::black_box(u), Some(&recall)));
    });
    hprintln!(
        "barriers, {}-D: continuous {}, sampled {} instructions per filtered u_i ({} neighbours kept, {} walls); sampled stack {} bytes below its caller",
        D,
        continuous.less(sensing),
        derived.less(sensing),
        ctl.neighbours().len(),
        ctl.beta_agents().len(),
        derived_stack
    );
    // The braking check (rule S14) on the same frame, past its warm-up,
    // with no more neighbours than the controller keeps (a robot that drops
    // one brakes unchecked): every candidate fails there, so each is
    // checked against the pairs.
    let Some(checked) = robot
        .validate()
        .ok()
        .and_then(|r| SafetyFilter::new(r, 0.2, 1.0).ok())
        .and_then(|f| f.in_world(World { cooperation: Cooperation::Braking, ..world }).ok())
    else {
        return;
    };
    let Some(braking) = checked.sampled() else { return };
    let mut warm = Recall::<D>::new();
    for _ in 0..flocktune_firmware::control::safety::shield::WARM_UP {
        warm.remember(&u, braking);
    }
    let kept = |ctl: &mut Controller<D, { crate::NEIGHBOURS }, { crate::OBSTACLES }>| {
        ctl.begin(own);
        for n in frame.neighbours.iter().take(crate::NEIGHBOURS) {
            ctl.sense_neighbour(agent_state(core::hint::black_box(n)));
        }
        for o in &shapes {
            ctl.sense_obstacle(core::hint::black_box(o));
        }
    };
    let sensing = instructions_per_run(|| {
        kept(&mut ctl);
        ctl.neighbours().len() as f32 + ctl.beta_agents().len() as f32
    });
    let mut outcome = flocktune_firmware::control::safety::Outcome::Unchanged;
    let check = instructions_per_run(|| {
        kept(&mut ctl);
        let f = checked.filter_recalling(&mut ctl, core::hint::black_box(u), Some(&warm));
        outcome = f.outcome;
        f.u[0]
    });
    kept(&mut ctl);
    let check_stack = stack_used(|| {
        core::hint::black_box(checked.filter_recalling(&mut ctl, core::hint::black_box(u), Some(&warm)));
    });
    hprintln!(
        "braking check, {}-D: {} instructions per filtered u_i ({:?}, {} neighbours kept, {} dropped, {} walls), stack {} bytes below its caller",
        D,
        check.less(sensing),
        outcome,
        ctl.neighbours().len(),
        ctl.dropped_neighbours(),
        ctl.beta_agents().len(),
        check_stack
    );
    // The same with every neighbour sending its acceleration (rule S15).
    #[cfg(feature = "sent-accelerations")]
    {
        let Some(sending) =
            robot.validate().ok().and_then(|r| SafetyFilter::new(r, 0.2, 1.0).ok()).and_then(|f| {
                f.in_world(World { cooperation: Cooperation::BrakingWithAccelerations, ..world }).ok()
            })
        else {
            return;
        };
        let sent = flocktune_firmware::Vector::<D>::from_fn(|k, _| SENT[k]);
        let kept_sending = |ctl: &mut Controller<D, { crate::NEIGHBOURS }, { crate::OBSTACLES }>| {
            ctl.begin(own);
            for n in frame.neighbours.iter().take(crate::NEIGHBOURS) {
                ctl.sense_neighbour_sending(agent_state(core::hint::black_box(n)), sent);
            }
            for o in &shapes {
                ctl.sense_obstacle(core::hint::black_box(o));
            }
        };
        let sensing = instructions_per_run(|| {
            kept_sending(&mut ctl);
            ctl.neighbours().len() as f32 + ctl.beta_agents().len() as f32
        });
        let check = instructions_per_run(|| {
            kept_sending(&mut ctl);
            let f = sending.filter_recalling(&mut ctl, core::hint::black_box(u), Some(&warm));
            outcome = f.outcome;
            f.u[0]
        });
        kept_sending(&mut ctl);
        let check_stack = stack_used(|| {
            core::hint::black_box(sending.filter_recalling(&mut ctl, core::hint::black_box(u), Some(&warm)));
        });
        hprintln!(
            "braking check with accelerations sent, {}-D: {} instructions per filtered u_i ({:?}, {} neighbours kept, {} walls), stack {} bytes below its caller",
            D,
            check.less(sensing),
            outcome,
            ctl.neighbours().len(),
            ctl.beta_agents().len(),
            check_stack
        );
    }
}

/// Times the serving step with the safety filter; `respond`: the
/// instructions of the step without it.
#[cfg(feature = "safety-filter")]
fn time_filter(worst: &Worst, respond: Instructions) {
    let frame = &worst.frame;
    let shapes: heapless::Vec<ObstacleShape<3>, FRAME_OBSTACLES> =
        frame.obstacles.iter().map(obstacle_shape).collect();
    let mut filtered: crate::ImageResponder =
        crate::ImageResponder::new(Some(worst.limited), Some(worst.filter));
    let filtering =
        instructions_per_run(|| core::hint::black_box(filtered.respond(core::hint::black_box(frame))).u[0]);
    hprintln!(
        "safety filter: {} instructions per filtered u_i (3-D, {} of {} neighbours kept, {} walls), {} with the control step",
        filtering.less(respond),
        frame.neighbours.len().min(crate::NEIGHBOURS),
        frame.neighbours.len(),
        shapes.len(),
        filtering
    );
}

/// A signed blob of `record` (signed here, with a key from a fixed seed:
/// the signing code is in this measuring build only) and the key store
/// trusting its key.
#[cfg(feature = "signed-updates")]
fn signed_blob(record: &GainRecord, out: &mut [u8; MAX_SIGNED_LEN]) -> Option<(usize, TrustedKeys)> {
    signed_blob_numbered(record, 1, out)
}

/// [`signed_blob`] with sequence number `sequence`.
#[cfg(feature = "signed-updates")]
fn signed_blob_numbered(
    record: &GainRecord,
    sequence: u32,
    out: &mut [u8; MAX_SIGNED_LEN],
) -> Option<(usize, TrustedKeys)> {
    let mut blob = [0u8; flocktune_firmware::deploy::blob::MAX_BLOB_LEN];
    let len = flocktune_firmware::deploy::blob::encode(record, &mut blob).ok()?;
    let pair = salty::Keypair::from(&[7u8; 32]);
    let public = PublicKey(pair.public.to_bytes());
    let fleet = FleetId::new("measure")?;
    let len =
        trust::seal(&blob[..len], sequence, public.id(), fleet, |m| pair.sign(m).to_bytes(), out).ok()?;
    Some((len, TrustedKeys::new(&[public], fleet, 1, 1, GainPolicy::DEFAULT).ok()?))
}

/// The boot-time check of a signed blob: its stack (painted below this
/// frame) and its instructions.
#[cfg(feature = "signed-updates")]
#[inline(never)]
fn measure_signature() {
    let mut signed = [0u8; MAX_SIGNED_LEN];
    let Some((len, keys)) = paper_record().and_then(|r| signed_blob(&r, &mut signed)) else {
        hprintln!("signature check: could not make a signed blob");
        return;
    };
    let bytes = &signed[..len];
    let mut ok = false;
    let stack = stack_used(|| ok = trust::open(core::hint::black_box(bytes), Some(&keys)).is_ok());
    let mut tampered = signed;
    tampered[30] ^= 1;
    let refused = trust::open(&tampered[..len], Some(&keys)).is_err();
    let elapsed = ticks(|| {
        core::hint::black_box(trust::open(core::hint::black_box(bytes), Some(&keys)).is_ok());
    })
    .map_or(u64::MAX, |t| instructions(u64::from(t), 1));
    hprintln!(
        "signature check: accepted {}, tampered refused {}; {} instructions, stack {} bytes below its caller ({} bytes signed)",
        ok,
        refused,
        elapsed,
        stack,
        len
    );
}

/// The paper's 45-robot gains, unverified.
#[cfg_attr(not(feature = "signed-updates"), allow(dead_code))]
fn paper_record() -> Option<GainRecord> {
    Some(GainRecord {
        dimension: 2,
        agents: 45,
        params: FlockParams::PAPER,
        gains: Gains::paper(45)?,
        scenario: heapless::String::try_from("paper-free").ok()?,
        fitness: 0.17,
        seed: 1,
        robot: flocktune_shared::RobotModel::PAPER,
        world: None,
        certificate: None,
        safety: None,
    })
}

/// Which barriers the worst case's gains run.
#[derive(Clone, Copy, PartialEq)]
enum Barriers {
    /// The continuous ones (rules S1 to S4).
    Continuous,
    /// The sampled ones (S5 to S12), neighbours not counted on.
    Sampled,
    /// The sampled ones under the braking check (S14), past its warm-up.
    Braking,
    /// The braking check with the accelerations neighbours send (S15),
    /// from sense frames of variant 2, past its warm-up.
    #[cfg(feature = "sent-accelerations")]
    Sending,
}

/// The barriers each worst case runs, in order.
#[cfg(not(feature = "sent-accelerations"))]
const ALL_BARRIERS: [Barriers; 3] = [Barriers::Continuous, Barriers::Sampled, Barriers::Braking];
/// The barriers each worst case runs, in order.
#[cfg(feature = "sent-accelerations")]
const ALL_BARRIERS: [Barriers; 4] =
    [Barriers::Continuous, Barriers::Sampled, Barriers::Braking, Barriers::Sending];

impl Barriers {
    /// What the measurement's lines call them.
    fn name(self) -> &'static str {
        match self {
            Self::Continuous => "continuous barriers",
            Self::Sampled => "sampled barriers",
            Self::Braking => "braking check",
            #[cfg(feature = "sent-accelerations")]
            Self::Sending => "braking check with accelerations sent",
        }
    }

    /// Sense frames the worst case sends: past the braking check's warm-up
    /// (rule S14), so that its last frame is checked pair by pair.
    const fn frames(self) -> usize {
        match self {
            Self::Braking => flocktune_firmware::control::safety::shield::WARM_UP as usize + 1,
            #[cfg(feature = "sent-accelerations")]
            Self::Sending => flocktune_firmware::control::safety::shield::WARM_UP as usize + 1,
            Self::Continuous | Self::Sampled => 1,
        }
    }
}

/// Most sense frames a worst case sends ([`Barriers::frames`]).
const WORST_FRAMES: usize = Barriers::Braking.frames();

/// Bytes of a worst case's wire: its sense frames, then (where the image
/// takes updates) a gain update's.
#[cfg(feature = "signed-updates")]
const WORST_WIRE: usize = WORST_FRAMES * MAX_HOST_WIRE + UPDATE_WIRE;
/// Bytes of a worst case's wire: its sense frames.
#[cfg(not(feature = "signed-updates"))]
const WORST_WIRE: usize = WORST_FRAMES * MAX_HOST_WIRE;

/// `barriers`' sense frames of `frame` (numbered from 1, as the host
/// numbers its periods) encoded into `out`; where they end.
fn sense_frames(frame: &SenseFrame, barriers: Barriers, out: &mut [u8; WORST_WIRE]) -> Option<usize> {
    let mut scratch = [0u8; HOST_SCRATCH];
    let mut at = 0;
    for seq in 1..=barriers.frames() {
        let sense = SenseFrame { seq: u32::try_from(seq).ok()?, ..frame.clone() };
        let host = match barriers {
            // Every neighbour sent an acceleration, within max-accel.
            #[cfg(feature = "sent-accelerations")]
            Barriers::Sending => HostFrame::SenseSending(SenseFrame {
                seq: sense.seq,
                dimension: sense.dimension,
                own: sense.own,
                target: sense.target,
                neighbours: sense
                    .neighbours
                    .iter()
                    .map(|&state| SentState { state, sent: Some(SENT) })
                    .collect(),
                obstacles: sense.obstacles.clone(),
            }),
            _ => HostFrame::Sense(sense),
        };
        at += link::encode(&host, &mut scratch, out.get_mut(at..)?).ok()?;
    }
    Some(at)
}

/// The acceleration every neighbour of a worst case of variant 2 sent.
#[cfg(feature = "sent-accelerations")]
const SENT: [f32; 3] = [2.0, -1.0, 0.5];

/// The worst case's gains as a blob: Table I's 115-robot row for a robot
/// with an acceleration limit of 100, the safety filter on (margin 0.2,
/// gamma 1), as in [`worst_frame`]; with sampled `barriers`, the sampled
/// ones: the exact motion, a delay of one period, noise, neighbours not
/// counted on (or the braking check), speeds kept within sight.
fn worst_record(barriers: Barriers) -> Option<GainRecord> {
    use flocktune_firmware::control::safety::sampled::{Cooperation, World};
    use flocktune_shared::conditions::UpdateRule;
    use flocktune_shared::robot::Disturbance;
    let world = World {
        dt: 0.02,
        update: UpdateRule::Exact,
        disturbance: Disturbance { position_noise: 0.05, velocity_noise: 0.05, delay: 1, loss: 0.0 },
        cooperation: match barriers {
            Barriers::Braking => Cooperation::Braking,
            #[cfg(feature = "sent-accelerations")]
            Barriers::Sending => Cooperation::BrakingWithAccelerations,
            _ => Cooperation::Alone { neighbour_accel: 10.0 },
        },
        sight: Some(FlockParams::PAPER.r),
    };
    // Under S15 the robot lags (a sent acceleration counts only with a
    // lag) and is speed-limited far above the frame's speeds.
    #[cfg(feature = "sent-accelerations")]
    let (lag, speed) = if barriers == Barriers::Sending { (Some(0.05), Some(60.0)) } else { (None, None) };
    #[cfg(not(feature = "sent-accelerations"))]
    let (lag, speed) = (None, None);
    Some(GainRecord {
        dimension: 3,
        agents: 115,
        gains: Gains::paper(115)?,
        robot: flocktune_shared::RobotModel {
            max_accel: Some(100.0),
            actuator_lag: lag,
            max_speed: speed,
            ..flocktune_shared::RobotModel::PAPER
        },
        safety: Some(flocktune_shared::SafetySettings { margin: 0.2, gamma: 1.0 }),
        world: Some(world).filter(|_| barriers != Barriers::Continuous && cfg!(feature = "safety-filter")),
        ..paper_record()?
    })
}

/// `record` with a certificate the default policy accepts: 100 clean
/// trials on each of `paper-free` and `paper-obstacles`, in the trial
/// conditions of its sampled world (or the paper's update), bound to it.
#[cfg(feature = "signed-updates")]
fn certified(record: GainRecord) -> Option<GainRecord> {
    use flocktune_shared::certificate::{Certificate, ScenarioTrials, SubjectDigest};
    use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions, UpdateRule};
    use flocktune_shared::scenario::Scenario;
    let part = |name: &str, clearance: Option<f32>| -> Option<ScenarioTrials> {
        Some(ScenarioTrials {
            scenario: heapless::String::try_from(name).ok()?,
            scenario_facts: Scenario::builtin_facts(name)?,
            steps: 400,
            trials: 100,
            seed: 1,
            trials_with_contacts: 0,
            trials_with_obstacle_entries: 0,
            worst_separation: 1.5,
            worst_clearance: clearance,
        })
    };
    let mut scenarios = heapless::Vec::new();
    scenarios.push(part("paper-free", None)?).ok()?;
    scenarios.push(part("paper-obstacles", Some(2.0))?).ok()?;
    let (update, disturbance) =
        record.world.map_or((UpdateRule::Paper, flocktune_shared::robot::Disturbance::NONE), |w| {
            (w.update, w.disturbance)
        });
    let certificate = Certificate {
        scenarios,
        conditions: TrialConditions { dt: 0.02, update, target: TargetPull::Linear, start: StartRule::Apart },
        disturbance,
        subject: SubjectDigest([0; 16]),
    };
    Some(flocktune_firmware::deploy::blob::certify(record, certificate))
}

/// Bytes of stack `f` uses below the caller's frame, found by painting
/// the free RAM below the stack pointer.
#[inline(never)]
fn stack_used(f: impl FnOnce()) -> usize {
    let sp = cortex_m::register::msp::read() as usize;
    let bottom = core::ptr::addr_of_mut!(__sheap) as usize;
    let limit = sp - 256;
    let mut p = bottom;
    while p < limit {
        // SAFETY: free RAM between the statics and the live stack.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
    f();
    let mut p = bottom;
    // SAFETY: as above.
    while p < limit && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    sp - p
}

/// The stack the image's whole path on the worst-case frame uses, with
/// `barriers` (0 where the blob cannot be made).
#[cfg(feature = "signed-updates")]
fn worst_stack(barriers: Barriers, frame: &SenseFrame) -> usize {
    hprintln!("worst case with the {}:", barriers.name());
    let mut signed = [0u8; MAX_SIGNED_LEN];
    // Each run's own sequence numbers: the slots keep the last run's update.
    let first = match barriers {
        Barriers::Continuous => 1,
        Barriers::Sampled => 3,
        Barriers::Braking => 5,
        #[cfg(feature = "sent-accelerations")]
        Barriers::Sending => 7,
    };
    let Some((len, keys)) = worst_record(barriers).and_then(|r| signed_blob_numbered(&r, first, &mut signed))
    else {
        return 0;
    };
    // The update: the same gains certified (a certificate of two
    // scenarios, the largest a blob carries), the next sequence number.
    let mut next = [0u8; MAX_SIGNED_LEN];
    let mut wire = [0u8; WORST_WIRE];
    let Some(n) = sense_frames(frame, barriers, &mut wire).and_then(|at| {
        let (l, _) = worst_record(barriers)
            .and_then(certified)
            .and_then(|r| signed_blob_numbered(&r, first + 1, &mut next))?;
        update_frames(&next[..l], &mut wire, at)
    }) else {
        return 0;
    };
    stack_used(|| worst_case(&signed[..len], &keys, &wire[..n]))
}

/// The stack the controller-only image's path on the worst-case frame
/// uses, with `barriers` where it runs the filter (0 where the blob cannot
/// be made).
#[cfg(not(feature = "signed-updates"))]
fn worst_stack(barriers: Barriers, frame: &SenseFrame) -> usize {
    hprintln!("worst case with the {}:", barriers.name());
    // Without the filter, the same gains without its settings.
    let record = worst_record(barriers)
        .map(|r| GainRecord { safety: r.safety.filter(|_| cfg!(feature = "safety-filter")), ..r });
    let mut plain = [0u8; flocktune_firmware::deploy::blob::MAX_BLOB_LEN];
    let Some(len) = record.and_then(|r| flocktune_firmware::deploy::blob::encode(&r, &mut plain).ok()) else {
        return 0;
    };
    let mut wire = [0u8; WORST_WIRE];
    let Some(n) = sense_frames(frame, barriers, &mut wire) else { return 0 };
    stack_used(|| worst_case(&plain[..len], &wire[..n]))
}

/// Measures and reports, then ends the run.
pub fn run() -> ! {
    let top = core::ptr::addr_of!(_stack_start) as usize;
    let above = top - cortex_m::register::msp::read() as usize;
    measure(above)
}

/// `above`: the stack the image used before the measurement began (reset
/// handler, `main`), counted in the result.
#[inline(never)]
fn measure(above: usize) -> ! {
    // The host's side of the exchange: built before painting, in this
    // function's frame, so it is not counted.
    let Some(worst) = worst_frame() else {
        debug::exit(debug::EXIT_FAILURE);
        loop {}
    };
    // The worst case with each barrier (the continuous ones, the sampled
    // ones, the braking check): the largest is the high-water mark.
    let used = ALL_BARRIERS
        .into_iter()
        .map(|barriers| {
            let used = worst_stack(barriers, &worst.frame);
            hprintln!("worst case: {} bytes of stack below the measurement's frame", used);
            used
        })
        .max()
        .unwrap_or(0);
    if used == 0 {
        hprintln!("worst case: could not make its blob");
        debug::exit(debug::EXIT_FAILURE);
        loop {}
    }
    let bottom = core::ptr::addr_of_mut!(__sheap) as usize;
    let top = core::ptr::addr_of!(_stack_start) as usize;
    hprintln!("stack high-water: {} bytes (of {} between statics and stack top)", above + used, top - bottom);
    time_control(&worst);
    #[cfg(feature = "signed-updates")]
    measure_signature();
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}

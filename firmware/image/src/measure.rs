//! Stack high-water mark of the worst case, measured by painting.
//!
//! Paints the free RAM between the end of the static data and the current
//! stack pointer, runs the heaviest path the image has (a sense frame with
//! full neighbour and obstacle buffers: frame reader, decoder, controller,
//! encoder), finds the lowest address whose paint was overwritten, and
//! reports the stack used over semihosting. Then it times the control
//! step alone (u_i from a full frame, 1000 times) with SysTick, which
//! under `qemu-system-arm -icount shift=0` (one instruction per virtual
//! nanosecond) counts instructions: SysTick runs on the 25 MHz core clock
//! of mps2-an386, so one tick is 40 instructions. Then it ends the run.

use cortex_m_semihosting::{debug, hprintln};
use flocktune_firmware::hil::Responder;
use flocktune_firmware::link::{self, FrameReader, MAX_CONTROL_WIRE, MAX_SENSE_WIRE, SENSE_SCRATCH};
use flocktune_firmware::TargetTerm;
use flocktune_shared::frame::{ObstacleFrame, SenseFrame, StateFrame, FRAME_NEIGHBOURS, FRAME_OBSTACLES};
use flocktune_shared::{FlockParams, Gains};

const PAINT: u32 = 0xDEAD_BEEF;

extern "C" {
    static mut __sheap: u32;
    static _stack_start: u32;
}

#[inline(never)]
fn worst_case() {
    let (Ok(params), Some(Ok(gains))) =
        (FlockParams::PAPER.validate(), Gains::paper(115).map(Gains::validate))
    else {
        return;
    };
    let law = flocktune_firmware::ControlLaw::new(params, gains, TargetTerm::Linear);
    let mut responder: Responder<{ crate::NEIGHBOURS }, { crate::OBSTACLES }> = Responder::new(Some(law));
    let mut frame = SenseFrame {
        seq: 1,
        dimension: 3,
        own: StateFrame { q: [0.0; 3], p: [1.0, 0.0, 0.0] },
        target: StateFrame { q: [50.0, 0.0, 0.0], p: [1.0, 0.0, 0.0] },
        neighbours: heapless::Vec::new(),
        obstacles: heapless::Vec::new(),
    };
    // A grid of neighbours, all within r of the robot, and walls within r'.
    for k in 0..FRAME_NEIGHBOURS {
        let (x, y) = ((k % 8) as f32 * 0.9 - 3.2, (k / 8) as f32 * 0.9 - 3.2);
        let _ = frame.neighbours.push(StateFrame { q: [x, y, 0.5], p: [0.5; 3] });
    }
    for k in 0..FRAME_OBSTACLES {
        let x = 1.0 + 0.4 * k as f32;
        let _ = frame.obstacles.push(ObstacleFrame::Wall { point: [x, 0.0, 0.0], normal: [-1.0, 0.1, 0.0] });
    }
    let mut scratch = [0u8; SENSE_SCRATCH];
    let mut wire = [0u8; MAX_SENSE_WIRE];
    let Ok(n) = link::encode(&frame, &mut scratch, &mut wire) else { return };
    let mut reader: FrameReader<MAX_SENSE_WIRE> = FrameReader::new();
    for &b in &wire[..n] {
        if let Some(Ok(received)) = reader.push(b) {
            if let Ok(sense) = link::decode::<SenseFrame>(received) {
                let reply = responder.respond(&sense);
                let (mut s, mut w) = ([0u8; 64], [0u8; MAX_CONTROL_WIRE]);
                let _ = link::encode(&reply, &mut s, &mut w);
                time_control(&mut responder, &sense);
                hprintln!(
                    "worst case: capacity {}/{}; {} neighbours, {} obstacles in the frame; status {:?}, {} neighbours and {} obstacles dropped",
                    crate::NEIGHBOURS,
                    crate::OBSTACLES,
                    sense.neighbours.len(),
                    sense.obstacles.len(),
                    reply.status,
                    reply.dropped_neighbours,
                    reply.dropped_obstacles
                );
            }
        }
    }
}

/// Times `responder.respond(frame)`, the control step alone, with SysTick.
#[inline(never)]
fn time_control(responder: &mut Responder<{ crate::NEIGHBOURS }, { crate::OBSTACLES }>, frame: &SenseFrame) {
    const RUNS: u32 = 1000;
    // SAFETY: the measurement owns the core; nothing else uses SysTick.
    let mut syst = unsafe { cortex_m::Peripherals::steal() }.SYST;
    syst.set_clock_source(cortex_m::peripheral::syst::SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();
    let start = cortex_m::peripheral::SYST::get_current();
    let mut sink = 0.0f32;
    for _ in 0..RUNS {
        sink += core::hint::black_box(responder.respond(core::hint::black_box(frame))).u[0];
    }
    let end = cortex_m::peripheral::SYST::get_current();
    syst.disable_counter();
    let ticks = start.wrapping_sub(end) & 0x00FF_FFFF;
    // Calibration: a loop of exactly 2 instructions per turn (subs, bne).
    syst.clear_current();
    syst.enable_counter();
    let c0 = cortex_m::peripheral::SYST::get_current();
    // SAFETY: a register-only countdown loop.
    unsafe {
        core::arch::asm!("1:", "subs {n}, #1", "bne 1b", n = inout(reg) 1_000_000u32 => _, options(nomem, nostack));
    }
    let c1 = cortex_m::peripheral::SYST::get_current();
    syst.disable_counter();
    hprintln!("calibration: 2000000 instructions in {} ticks", c0.wrapping_sub(c1) & 0x00FF_FFFF);
    hprintln!(
        "control step: {} ticks for {} runs, {} instructions per u_i under -icount shift=0 (u_x sum {})",
        ticks,
        RUNS,
        u64::from(ticks) * 40 / u64::from(RUNS),
        sink
    );
}

/// Measures and reports, then ends the run.
pub fn run() -> ! {
    let sp = cortex_m::register::msp::read() as usize;
    let bottom = core::ptr::addr_of_mut!(__sheap) as usize;
    let top = core::ptr::addr_of!(_stack_start) as usize;
    let limit = sp - 256;
    let mut p = bottom;
    while p < limit {
        // SAFETY: free RAM between the statics and the live stack.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
    worst_case();
    let mut p = bottom;
    // SAFETY: as above.
    while p < limit && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    hprintln!("stack high-water: {} bytes (of {} between statics and stack top)", top - p, top - bottom);
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}

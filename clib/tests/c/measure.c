/* Measures the flocktune C library on the Cortex-M4F under QEMU's
 * mps2-an386 with -icount shift=0, for clib/tests/c_program.rs: the
 * stack each call takes (its high-water mark below the caller's stack
 * pointer, on a stack painted before the call) and the instructions of a control
 * period (SysTick, calibrated on a loop of known length).
 *
 * Input: a key store, then runs of one frame each (frames.h).
 *
 * Output (stdout), one line each:
 *   calibration: 2000000 instructions in T ticks
 *   keys_read: stack B
 *   run R: stack gains_open B describe B robot_init B begin B offer_neighbour B offer_obstacle B compute B
 *   run R: instructions period I offers I compute I status S dropped N O
 * where an offer's figure is the largest over the frame's offers, and
 * `offers` is a period's begin and offers without its compute. */

#include "frames.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_ENABLE_CORE_CLOCK 5u
#define SYST_COUNTFLAG (1u << 16)

/* Periods timed per figure, in batches that stay within SysTick's 24 bits. */
#define PERIODS 400u
#define BATCH 20u

/* Bytes of stack painted below the caller before a measured call. */
#define PAINTED 32768u
#define PAINT 0xA5A5A5A5u

static flocktune_keys keys;
static flocktune_gains gains;
static flocktune_robot robot;
static uint8_t blob[1024];
static uint8_t store[4096];
static struct frame frame;
static uint32_t calibration;
static uint32_t *painted_from;

/* The stack pointer where it is called (inlined into the caller). */
static inline __attribute__((always_inline)) uint32_t *stack_pointer(void) {
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

/* Paints the PAINTED bytes below the caller's stack pointer `sp` (inlined
 * into the caller, so that nothing of its own lies below `sp`). */
static inline __attribute__((always_inline)) void paint(uint32_t *sp) {
    painted_from = sp - PAINTED / 4;
    for (volatile uint32_t *w = painted_from; w < sp; w++) {
        *w = PAINT;
    }
}

/* Bytes of stack used below `sp` since `paint`: from the lowest word no
 * longer painted; inlined, so that its own frame is not counted. A call
 * that overran the paint ends the measurement. */
static inline __attribute__((always_inline)) uint32_t used_below(const uint32_t *sp) {
    const volatile uint32_t *w = painted_from;
    if (*w != PAINT) {
        fail("measure: a call used all the painted stack");
    }
    while (w < sp && *w == PAINT) {
        w++;
    }
    return (uint32_t)((const char *)sp - (const char *)w);
}

/* Starts SysTick from its reload on the core clock. */
static void systick_start(void) {
    SYST_CSR = 0;
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = SYST_ENABLE_CORE_CLOCK;
}

/* SysTick's ticks since `start` (its value read after systick_start),
 * failing where the counter wrapped. */
static uint32_t systick_stop(uint32_t start) {
    uint32_t end = SYST_CVR;
    uint32_t wrapped = SYST_CSR & SYST_COUNTFLAG;
    SYST_CSR = 0;
    if (wrapped) {
        fail("measure: a batch overran SysTick's 24 bits");
    }
    return (start - end) & 0x00FFFFFFu;
}

/* One control period on the frame: begin, every offer, and (with `conclude`) compute. */
static flocktune_command period(int conclude) {
    flocktune_command command;
    memset(&command, 0, sizeof command);
    (void)flocktune_begin(&robot, frame.own_q, frame.own_p);
    for (uint32_t j = 0; j < frame.neighbours; j++) {
        (void)offer_neighbour(&robot, &frame, j);
    }
    for (uint32_t k = 0; k < frame.obstacles; k++) {
        (void)offer_obstacle(&robot, &frame, k);
    }
    if (conclude) {
        (void)flocktune_compute(&robot, frame.target_q, frame.target_p, &command);
    }
    return command;
}

/* Instructions per period (by the calibration) over PERIODS periods. */
static uint32_t instructions(int conclude) {
    uint64_t ticks = 0;
    for (uint32_t b = 0; b < PERIODS / BATCH; b++) {
        systick_start();
        uint32_t start = SYST_CVR;
        for (uint32_t i = 0; i < BATCH; i++) {
            (void)period(conclude);
        }
        ticks += systick_stop(start);
    }
    return (uint32_t)(ticks * 2000000u / ((uint64_t)calibration * PERIODS));
}

static void check(const char *what, flocktune_status s) {
    if (s != FLOCKTUNE_OK) {
        fprintf(stderr, "measure: %s: %s\n", what, flocktune_status_name(s));
        exit(1);
    }
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fail("usage: measure INPUT");
    }
    in = fopen(argv[1], "rb");
    if (in == NULL) {
        fail("measure: cannot open the input");
    }
    /* Calibration: a loop of exactly 2 instructions per turn. */
    systick_start();
    uint32_t start = SYST_CVR;
    uint32_t turns = 1000000u;
    __asm__ volatile("1: subs %0, #1\n\tbne 1b" : "+r"(turns)::"cc");
    calibration = systick_stop(start);
    printf("calibration: 2000000 instructions in %lu ticks\n", (unsigned long)calibration);
    if (calibration == 0) {
        fail("measure: SysTick does not count");
    }

    uint32_t store_len = read_sized(store, sizeof store);
    uint32_t *sp = stack_pointer();
    paint(sp);
    flocktune_status s = flocktune_keys_read(&keys, store, store_len, NULL, 0);
    uint32_t used = used_below(sp);
    check("keys", s);
    printf("keys_read: stack %lu\n", (unsigned long)used);
    for (uint32_t run = 0;; run++) {
        uint8_t signed_blob = read_u8();
        uint32_t blob_len = read_sized(blob, sizeof blob);
        if (blob_len == 0xFFFFFFFFu) {
            break;
        }
        if (read_u32() != 1) {
            fail("measure: a run of one frame");
        }
        read_frame(&frame);
        uint32_t stack[7] = {0};
        sp = stack_pointer();
        paint(sp);
        s = flocktune_gains_open(&gains, blob, blob_len, signed_blob ? &keys : NULL, NULL, 0);
        stack[0] = used_below(sp);
        check("gains", s);
        char line[FLOCKTUNE_LINE_LEN];
        paint(sp);
        s = flocktune_gains_describe(&gains, signed_blob ? &keys : NULL, line, sizeof line);
        stack[1] = used_below(sp);
        check("describe", s);
        paint(sp);
        s = flocktune_robot_init(&robot, &gains, NULL, 0);
        stack[2] = used_below(sp);
        check("robot", s);
        paint(sp);
        s = flocktune_begin(&robot, frame.own_q, frame.own_p);
        stack[3] = used_below(sp);
        check("begin", s);
        for (uint32_t j = 0; j < frame.neighbours; j++) {
            paint(sp);
            (void)offer_neighbour(&robot, &frame, j);
            used = used_below(sp);
            stack[4] = used > stack[4] ? used : stack[4];
        }
        for (uint32_t k = 0; k < frame.obstacles; k++) {
            paint(sp);
            (void)offer_obstacle(&robot, &frame, k);
            used = used_below(sp);
            stack[5] = used > stack[5] ? used : stack[5];
        }
        flocktune_command command;
        paint(sp);
        s = flocktune_compute(&robot, frame.target_q, frame.target_p, &command);
        stack[6] = used_below(sp);
        check("compute", s);
        printf("run %lu: stack gains_open %lu describe %lu robot_init %lu begin %lu offer_neighbour %lu "
               "offer_obstacle %lu compute %lu\n",
               (unsigned long)run, (unsigned long)stack[0], (unsigned long)stack[1], (unsigned long)stack[2],
               (unsigned long)stack[3], (unsigned long)stack[4], (unsigned long)stack[5],
               (unsigned long)stack[6]);
        uint32_t whole = instructions(1);
        uint32_t offers = instructions(0);
        command = period(1);
        printf("run %lu: instructions period %lu offers %lu compute %lu status %d dropped %u %u\n",
               (unsigned long)run, (unsigned long)whole, (unsigned long)offers,
               (unsigned long)(whole > offers ? whole - offers : 0), (int)command.status,
               (unsigned)command.dropped_neighbours, (unsigned)command.dropped_obstacles);
    }
    return 0;
}

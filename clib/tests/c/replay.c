/* Replays recorded sense frames through the flocktune C library and
 * writes what it answered, for tests/c_program.rs to compare with the
 * Rust controller bit for bit.
 *
 * Input: a key store, then runs (frames.h).
 *
 * Output: per run, the status of opening its blob and of readying the
 * robot (i32 each) and its boot line (u32 length, bytes); per frame, the
 * status of each call (i32), then the command: u[3] as bits, status (u8),
 * dropped neighbours and obstacles (u16 each). */

#include "frames.h"

static FILE *out;

static void write_u32(uint32_t v) {
    uint8_t b[4] = {(uint8_t)v, (uint8_t)(v >> 8), (uint8_t)(v >> 16), (uint8_t)(v >> 24)};
    fwrite(b, 1, 4, out);
}

static void write_status(flocktune_status s) { write_u32((uint32_t)(int32_t)s); }

static void write_u16(uint16_t v) {
    uint8_t b[2] = {(uint8_t)v, (uint8_t)(v >> 8)};
    fwrite(b, 1, 2, out);
}

/* The caller's memory, as a robot's firmware declares it. */
static flocktune_keys keys;
static flocktune_gains gains;
static flocktune_robot robot;
static uint8_t blob[1024];
static uint8_t store[4096];
static struct frame frame;

int main(int argc, char **argv) {
    if (argc != 3) {
        fail("usage: replay INPUT OUTPUT");
    }
    in = fopen(argv[1], "rb");
    out = fopen(argv[2], "wb");
    if (in == NULL || out == NULL) {
        fail("replay: cannot open the files");
    }
    uint32_t store_len = read_sized(store, sizeof store);
    char message[256];
    flocktune_status s = flocktune_keys_read(&keys, store, store_len, message, sizeof message);
    if (s != FLOCKTUNE_OK) {
        fprintf(stderr, "replay: keys: %s: %s\n", flocktune_status_name(s), message);
        return 1;
    }
    for (;;) {
        uint8_t signed_blob = read_u8();
        uint32_t blob_len = read_sized(blob, sizeof blob);
        if (blob_len == 0xFFFFFFFFu) {
            break;
        }
        write_status(flocktune_gains_open(&gains, blob, blob_len, signed_blob ? &keys : NULL, message, sizeof message));
        write_status(flocktune_robot_init(&robot, &gains, message, sizeof message));
        char line[FLOCKTUNE_LINE_LEN];
        if (flocktune_gains_describe(&gains, signed_blob ? &keys : NULL, line, sizeof line) != FLOCKTUNE_OK) {
            line[0] = 0;
        }
        write_u32((uint32_t)strlen(line));
        fwrite(line, 1, strlen(line), out);
        uint32_t frames = read_u32();
        for (uint32_t f = 0; f < frames; f++) {
            read_frame(&frame);
            write_status(flocktune_begin(&robot, frame.own_q, frame.own_p));
            for (uint32_t j = 0; j < frame.neighbours; j++) {
                write_status(offer_neighbour(&robot, &frame, j));
            }
            for (uint32_t k = 0; k < frame.obstacles; k++) {
                write_status(offer_obstacle(&robot, &frame, k));
            }
            flocktune_command command;
            memset(&command, 0, sizeof command);
            write_status(flocktune_compute(&robot, frame.target_q, frame.target_p, &command));
            for (int i = 0; i < 3; i++) {
                uint32_t bits;
                memcpy(&bits, &command.u[i], 4);
                write_u32(bits);
            }
            fputc(command.status, out);
            write_u16(command.dropped_neighbours);
            write_u16(command.dropped_obstacles);
        }
    }
    if (fclose(out) != 0) {
        fail("replay: cannot write the output");
    }
    return 0;
}

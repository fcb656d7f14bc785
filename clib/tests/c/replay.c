/* Replays recorded sense frames through the flocktune C library and
 * writes what it answered, for tests/c_program.rs to compare with the
 * Rust controller bit for bit.
 *
 * Input (little-endian): the key store (u32 length, bytes); then runs,
 * each: u8 1 to check its blob with the keys (0: a plain blob), the blob
 * (u32 length, bytes), u32 frames, each frame: own q[3] p[3], target q[3]
 * p[3] (floats), u32 neighbours, each q[3] p[3], u8 sent and sent[3]; u32
 * obstacles, each u8 kind (0 sphere: centre[3], radius, 2 unused; 1 wall:
 * point[3], normal[3]). A run whose blob length is 0xFFFFFFFF ends the input.
 *
 * Output: per run, the status of opening its blob and of readying the
 * robot (i32 each) and its boot line (u32 length, bytes); per frame, the
 * status of each call (i32), then the command: u[3] as bits, status (u8),
 * dropped neighbours and obstacles (u16 each). */

#include "flocktune.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static FILE *in;
static FILE *out;

static void fail(const char *what) {
    fprintf(stderr, "replay: %s\n", what);
    exit(2);
}

static void read_bytes(void *to, size_t n) {
    if (n > 0 && fread(to, 1, n, in) != n) {
        fail("input cut short");
    }
}

static uint32_t read_u32(void) {
    uint8_t b[4];
    read_bytes(b, 4);
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
}

static uint8_t read_u8(void) {
    uint8_t b;
    read_bytes(&b, 1);
    return b;
}

static void read_floats(float *to, size_t n) {
    for (size_t i = 0; i < n; i++) {
        uint32_t bits = read_u32();
        memcpy(&to[i], &bits, 4);
    }
}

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

int main(int argc, char **argv) {
    if (argc != 3) {
        fail("usage: replay INPUT OUTPUT");
    }
    in = fopen(argv[1], "rb");
    out = fopen(argv[2], "wb");
    if (in == NULL || out == NULL) {
        fail("cannot open the files");
    }
    uint32_t store_len = read_u32();
    if (store_len > sizeof store) {
        fail("key store too long");
    }
    read_bytes(store, store_len);
    char message[256];
    flocktune_status s = flocktune_keys_read(&keys, store, store_len, message, sizeof message);
    if (s != FLOCKTUNE_OK) {
        fprintf(stderr, "replay: keys: %s: %s\n", flocktune_status_name(s), message);
        return 1;
    }
    for (;;) {
        uint8_t signed_blob = read_u8();
        uint32_t blob_len = read_u32();
        if (blob_len == 0xFFFFFFFFu) {
            break;
        }
        if (blob_len > sizeof blob) {
            fail("blob too long");
        }
        read_bytes(blob, blob_len);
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
            float own_q[3], own_p[3], target_q[3], target_p[3];
            read_floats(own_q, 3);
            read_floats(own_p, 3);
            read_floats(target_q, 3);
            read_floats(target_p, 3);
            write_status(flocktune_begin(&robot, own_q, own_p));
            uint32_t neighbours = read_u32();
            for (uint32_t j = 0; j < neighbours; j++) {
                float q[3], p[3], sent[3];
                read_floats(q, 3);
                read_floats(p, 3);
                uint8_t has_sent = read_u8();
                read_floats(sent, 3);
                write_status(flocktune_offer_neighbour(&robot, q, p, has_sent ? sent : NULL));
            }
            uint32_t obstacles = read_u32();
            for (uint32_t k = 0; k < obstacles; k++) {
                uint8_t kind = read_u8();
                float a[3], b[3];
                read_floats(a, 3);
                read_floats(b, 3);
                write_status(kind == 0 ? flocktune_offer_sphere(&robot, a, b[0]) : flocktune_offer_wall(&robot, a, b));
            }
            flocktune_command command;
            memset(&command, 0, sizeof command);
            write_status(flocktune_compute(&robot, target_q, target_p, &command));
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
        fail("cannot write the output");
    }
    return 0;
}

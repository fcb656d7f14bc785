/* What the C test programs (replay.c, measure.c) share: reading their
 * input (little-endian, written by clib/tests/c_program.rs) and offering
 * a recorded frame to a robot.
 *
 * A key store is a u32 length and its bytes; a run is a u8 (1: check its
 * blob with the keys, 0: a plain blob), the blob (u32 length, bytes) and
 * u32 frames; a frame is own q[3] p[3], target q[3] p[3] (floats), u32
 * neighbours, each q[3] p[3], u8 sent and sent[3]; u32 obstacles, each u8
 * kind (0 sphere: centre[3], radius, 2 unused; 1 wall: point[3],
 * normal[3]). A run whose blob length is 0xFFFFFFFF ends the input. */

#ifndef FLOCKTUNE_TEST_FRAMES_H
#define FLOCKTUNE_TEST_FRAMES_H

#include "flocktune.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Neighbours and obstacles a recorded frame may hold (more than the
 * library's capacities: the tests overflow its buffers). */
#define FRAME_NEIGHBOURS 128
#define FRAME_OBSTACLES 16

struct neighbour {
    float q[3], p[3], sent[3];
    uint8_t has_sent;
};

struct obstacle {
    uint8_t kind;
    float a[3], b[3];
};

struct frame {
    float own_q[3], own_p[3], target_q[3], target_p[3];
    uint32_t neighbours, obstacles;
    struct neighbour neighbour[FRAME_NEIGHBOURS];
    struct obstacle obstacle[FRAME_OBSTACLES];
};

static FILE *in;

static inline void fail(const char *what) {
    fprintf(stderr, "%s\n", what);
    exit(2);
}

static inline void read_bytes(void *to, size_t n) {
    if (n > 0 && fread(to, 1, n, in) != n) {
        fail("input cut short");
    }
}

static inline uint32_t read_u32(void) {
    uint8_t b[4];
    read_bytes(b, 4);
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
}

static inline uint8_t read_u8(void) {
    uint8_t b;
    read_bytes(&b, 1);
    return b;
}

static inline void read_floats(float *to, size_t n) {
    for (size_t i = 0; i < n; i++) {
        uint32_t bits = read_u32();
        memcpy(&to[i], &bits, 4);
    }
}

/* Reads `len` bytes of a u32 length and then the bytes, at most `cap`. */
static inline uint32_t read_sized(uint8_t *to, size_t cap) {
    uint32_t len = read_u32();
    if (len != 0xFFFFFFFFu) {
        if (len > cap) {
            fail("a key store or blob too long");
        }
        read_bytes(to, len);
    }
    return len;
}

static inline void read_frame(struct frame *f) {
    read_floats(f->own_q, 3);
    read_floats(f->own_p, 3);
    read_floats(f->target_q, 3);
    read_floats(f->target_p, 3);
    f->neighbours = read_u32();
    if (f->neighbours > FRAME_NEIGHBOURS) {
        fail("a frame of too many neighbours");
    }
    for (uint32_t j = 0; j < f->neighbours; j++) {
        struct neighbour *n = &f->neighbour[j];
        read_floats(n->q, 3);
        read_floats(n->p, 3);
        n->has_sent = read_u8();
        read_floats(n->sent, 3);
    }
    f->obstacles = read_u32();
    if (f->obstacles > FRAME_OBSTACLES) {
        fail("a frame of too many obstacles");
    }
    for (uint32_t k = 0; k < f->obstacles; k++) {
        struct obstacle *o = &f->obstacle[k];
        o->kind = read_u8();
        read_floats(o->a, 3);
        read_floats(o->b, 3);
    }
}

/* Offers neighbour `j` of `f` to `robot`. */
static inline flocktune_status offer_neighbour(flocktune_robot *robot, const struct frame *f, uint32_t j) {
    const struct neighbour *n = &f->neighbour[j];
    return flocktune_offer_neighbour(robot, n->q, n->p, n->has_sent ? n->sent : NULL);
}

/* Offers obstacle `k` of `f` to `robot`. */
static inline flocktune_status offer_obstacle(flocktune_robot *robot, const struct frame *f, uint32_t k) {
    const struct obstacle *o = &f->obstacle[k];
    return o->kind == 0 ? flocktune_offer_sphere(robot, o->a, o->b[0]) : flocktune_offer_wall(robot, o->a, o->b);
}

#endif

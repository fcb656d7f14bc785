/* The whole C API and nothing else, for the library's flash on the
 * Cortex-M4F (clib/tests/c_program.rs): linked without the C library
 * (-nostdlib, libgcc only), so every byte the library's members add is
 * what the library itself needs, nothing that a C program's own calls
 * pull from it. Never run. */

#include "flocktune.h"

void reset(void);

/* Every function of the header, kept. */
__attribute__((used)) static void (*const api[])(void) = {
    (void (*)(void))flocktune_keys_read,     (void (*)(void))flocktune_gains_open,
    (void (*)(void))flocktune_gains_describe, (void (*)(void))flocktune_robot_init,
    (void (*)(void))flocktune_begin,          (void (*)(void))flocktune_offer_neighbour,
    (void (*)(void))flocktune_offer_sphere,   (void (*)(void))flocktune_offer_wall,
    (void (*)(void))flocktune_compute,        (void (*)(void))flocktune_status_name,
    (void (*)(void))flocktune_command_status_name,
};

__attribute__((section(".vectors"), used)) static void *const vectors[2] = {0, (void *)reset};

void reset(void) {
    /* The table is live (the linker keeps what the entry reaches). */
    __asm__ volatile("" : : "r"(api) : "memory");
    for (;;) {
    }
}

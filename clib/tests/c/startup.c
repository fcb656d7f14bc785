/* Reset for the C test program on the Cortex-M4F: the vector table
   (initial stack, reset), the FPU switched on (the library and the
   program use its registers), then newlib's start-up (_start). */

#include <stdint.h>

extern void _start(void);
extern uint32_t __stack_top;
void reset(void);

__attribute__((section(".vectors"), used)) static void *const vectors[2] = {&__stack_top, (void *)reset};

void reset(void) {
    /* CPACR: full access to coprocessors 10 and 11 (the FPU). */
    volatile uint32_t *cpacr = (volatile uint32_t *)0xE000ED88u;
    *cpacr |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    _start();
    for (;;) {
    }
}

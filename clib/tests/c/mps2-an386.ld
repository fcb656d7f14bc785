/* The C test program on QEMU's mps2-an386 (Cortex-M4F): everything in the
   4 MiB of SSRAM at 0x0, which QEMU loads the ELF into; newlib's rdimon
   start-up (semihosting: the command line, files, exit) zeroes .bss and
   takes its stack and heap from the semihosting HEAPINFO call. */
ENTRY(reset)

MEMORY
{
  SSRAM : ORIGIN = 0x00000000, LENGTH = 4M
}

SECTIONS
{
  .vectors : { KEEP(*(.vectors)) } > SSRAM
  .text : { *(.text .text.*) *(.glue_7 .glue_7t) KEEP(*(.init)) KEEP(*(.fini)) } > SSRAM
  .rodata : { *(.rodata .rodata.*) } > SSRAM
  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > SSRAM
  .ARM.exidx : { __exidx_start = .; *(.ARM.exidx* .gnu.linkonce.armexidx.*) __exidx_end = .; } > SSRAM
  .preinit_array : { PROVIDE_HIDDEN(__preinit_array_start = .); KEEP(*(.preinit_array)) PROVIDE_HIDDEN(__preinit_array_end = .); } > SSRAM
  .init_array : { PROVIDE_HIDDEN(__init_array_start = .); KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array)) PROVIDE_HIDDEN(__init_array_end = .); } > SSRAM
  .fini_array : { PROVIDE_HIDDEN(__fini_array_start = .); KEEP(*(.fini_array)) PROVIDE_HIDDEN(__fini_array_end = .); } > SSRAM
  .data : { *(.data .data.*) } > SSRAM
  .bss (NOLOAD) : { __bss_start__ = .; *(.bss .bss.*) *(COMMON) . = ALIGN(8); __bss_end__ = .; } > SSRAM
  . = ALIGN(8);
  end = .;
  __end__ = .;
  /* The stack at the top of SSRAM until the start-up code moves it. */
  __stack_top = ORIGIN(SSRAM) + LENGTH(SSRAM);
}

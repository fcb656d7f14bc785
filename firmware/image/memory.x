/* mps2-an386 maps 4 MiB at 0x0 and 4 MiB at 0x20000000; the image is budgeted
   to a small robot MCU instead: 1 MiB of flash, 192 KiB of RAM. The last
   4 KiB flash sector holds the gain blob. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1020K
  GAINS : ORIGIN = 0x000FF000, LENGTH = 4K
  RAM   : ORIGIN = 0x20000000, LENGTH = 192K
}

SECTIONS
{
  .gain_slot ORIGIN(GAINS) :
  {
    KEEP(*(.gain_slot .gain_slot.*));
  } > GAINS
}

/* mps2-an386 maps 4 MiB at 0x0 and 4 MiB at 0x20000000; the image is budgeted
   to a small robot MCU instead: 1 MiB of flash, 192 KiB of RAM. The last
   4 KiB flash sector holds the gain blob, the one before it the public keys
   the image trusts. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1016K
  KEYS  : ORIGIN = 0x000FE000, LENGTH = 4K
  GAINS : ORIGIN = 0x000FF000, LENGTH = 4K
  RAM   : ORIGIN = 0x20000000, LENGTH = 192K
}

SECTIONS
{
  .trusted_keys ORIGIN(KEYS) :
  {
    KEEP(*(.trusted_keys .trusted_keys.*));
  } > KEYS

  .gain_slot ORIGIN(GAINS) :
  {
    KEEP(*(.gain_slot .gain_slot.*));
  } > GAINS
}

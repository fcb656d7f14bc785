/* mps2-an386 maps 4 MiB at 0x0 and 4 MiB at 0x20000000; the image is budgeted
   to a small robot MCU instead: 1 MiB of flash, 192 KiB of RAM. The last
   three 4 KiB flash sectors hold gain slot B, the public keys the image
   trusts, and gain slot A (the one `flocktune flash` writes). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1012K
  SLOTB : ORIGIN = 0x000FD000, LENGTH = 4K
  KEYS  : ORIGIN = 0x000FE000, LENGTH = 4K
  GAINS : ORIGIN = 0x000FF000, LENGTH = 4K
  RAM   : ORIGIN = 0x20000000, LENGTH = 192K
}

SECTIONS
{
  .gain_slot_b ORIGIN(SLOTB) :
  {
    __slots_start = .;
    KEEP(*(.gain_slot_b .gain_slot_b.*));
  } > SLOTB

  .trusted_keys ORIGIN(KEYS) :
  {
    KEEP(*(.trusted_keys .trusted_keys.*));
  } > KEYS

  .gain_slot ORIGIN(GAINS) :
  {
    KEEP(*(.gain_slot .gain_slot.*));
  } > GAINS
}

/* mps2-an386 maps 4 MiB at 0x0 and 4 MiB at 0x20000000; the image is budgeted
   to a small robot MCU instead: 1 MiB of flash, 192 KiB of RAM. The last
   four 4 KiB flash sectors hold key sector B (a rotated key set), gain
   slot B, key sector A (the keys `flocktune flash --trust` provisions) and
   gain slot A (the one `flocktune flash` writes). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1008K
  KEYSB : ORIGIN = 0x000FC000, LENGTH = 4K
  SLOTB : ORIGIN = 0x000FD000, LENGTH = 4K
  KEYS  : ORIGIN = 0x000FE000, LENGTH = 4K
  GAINS : ORIGIN = 0x000FF000, LENGTH = 4K
  RAM   : ORIGIN = 0x20000000, LENGTH = 192K
}

SECTIONS
{
  .trusted_keys_b ORIGIN(KEYSB) :
  {
    __slots_start = .;
    KEEP(*(.trusted_keys_b .trusted_keys_b.*));
  } > KEYSB

  .gain_slot_b ORIGIN(SLOTB) :
  {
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

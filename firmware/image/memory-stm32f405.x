/* The STM32F405 (RM0090: 1 MiB of flash in sectors 0 to 11 from
   0x08000000, four of 16 KiB, one of 64 KiB, seven of 128 KiB; 128 KiB of
   SRAM from 0x20000000; the 64 KiB of CCM RAM at 0x10000000 is not used).
   Sector 0 holds the vector table (the chip boots from 0x08000000); sectors
   1 to 4 each hold one deployment section at their start, alone, so that
   each can be erased without touching the others or the code: key sector
   B, gain slot B, key sector A (the keys `flocktune flash --trust`
   provisions) and gain slot A (the one `flocktune flash` writes); the code
   and read-only data start at sector 5 (cortex-m-rt's `_stext`).
   flocktune_firmware::deploy::board::Board::Stm32f405 states the same map,
   and `flocktune flash` refuses an image whose sections are elsewhere. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
  KEYSB : ORIGIN = 0x08004000, LENGTH = 16K
  SLOTB : ORIGIN = 0x08008000, LENGTH = 16K
  KEYS  : ORIGIN = 0x0800C000, LENGTH = 16K
  GAINS : ORIGIN = 0x08010000, LENGTH = 64K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}

_stext = 0x08020000;

SECTIONS
{
  .trusted_keys_b ORIGIN(KEYSB) :
  {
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

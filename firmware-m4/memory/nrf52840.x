/* Nordic nRF52840 (Cortex-M4F): 1 MiB of flash at 0, 256 KiB of RAM at 0x2000_0000.
   QEMU's mps2-an386 board (a Cortex-M4 with its code memory at 0 and its RAM at
   0x2000_0000) holds this map, so the same image runs on the board and in QEMU. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 256K
}

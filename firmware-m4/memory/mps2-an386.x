/* The processor-in-the-loop build (`--features pil`): all of mps2-an386's memory, 4 MiB
   of code memory at 0 and 4 MiB of RAM at 0x2000_0000, so that a policy file of up to
   3 MiB fits the receive buffer. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4096K
  RAM   : ORIGIN = 0x20000000, LENGTH = 4096K
}

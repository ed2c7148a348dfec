/* QEMU mps2-an386 (Cortex-M4) and mps2-an500 (Cortex-M7): ZBT SSRAM1 (4 MiB at 0) holds the
   code and the fixture data, ZBT SSRAM2/3 (4 MiB at 0x2000_0000) the data and the stack. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}

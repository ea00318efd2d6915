/* MPS2 FPGA images AN386 (Cortex-M4) and AN500 (Cortex-M7) as QEMU models
   them: 4 MiB of SSRAM at 0x0 holds the code, 4 MiB at 0x20000000 the data.
   The flash budget of the executive (128 KiB) is checked from the image,
   not enforced by this map. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}

/*
 * QEMU `-M mps2-an386` (Cortex-M4): 4 MB ZBT SSRAM1 at 0x0 (code, the vector table) and
 * 4 MB ZBT SSRAM2/3 at 0x20000000. The firmware uses 256 KB of the latter.
 */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 256K
}
INCLUDE sections.ld

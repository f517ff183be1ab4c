/*
 * QEMU `-M microbit` (nRF51822, Cortex-M0): 256 KB flash at 0x0, 16 KB RAM at 0x20000000.
 * The sections (and the start-up, the harness) are those of targets/cortex-m4/: link with
 * -L targets/cortex-m4.
 */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 256K
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 16K
}
INCLUDE sections.ld

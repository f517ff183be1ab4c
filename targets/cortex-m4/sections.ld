/*
 * Sections of the bare-metal test firmware, shared by the board scripts (mps2-an386.ld,
 * ../cortex-m0/microbit.ld), which define the FLASH and RAM regions and INCLUDE this file
 * (link with -L targets/cortex-m4). Code and constants (the controller's tables, the test
 * vectors) stay in FLASH; .data is copied to RAM by startup.c; the stack is at the top of RAM.
 */
ENTRY(pmsmc_reset_handler)

__stack_top = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
    .text : ALIGN(4)
    {
        LONG(__stack_top)
        KEEP(*(.vectors))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    /* unwinding tables pulled in by libgcc helpers; never used */
    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .data : ALIGN(4)
    {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(4)
    {
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM

    /* at least this much stack above .bss, or the link fails */
    ASSERT(__stack_top - __bss_end >= 2048, "less than 2 KB of RAM left for the stack")
}

/*
 * Minimal start-up for the bare-metal test firmware on QEMU's Cortex-M boards (mps2-an386:
 * Cortex-M4; microbit: Cortex-M0). No libc start-up files: the reset handler copies .data,
 * zeroes .bss, enables the FPU when the build uses it, calls main() and ends the run with
 * main's status through semihosting. Every fault prints a line and ends the run with
 * status 1, so a crash can never look like a clean run.
 *
 * The linker script (sections.ld) places the initial stack pointer at address 0 and
 * `pmsmc_vectors` right after it. At -O2 gcc turns the two loops into memcpy and memset
 * calls: link with newlib (`--specs=nano.specs`), whose versions need no initialised data.
 */
#include <stddef.h>
#include <stdint.h>
#include "semihost.h"

int main(void);

/* Linker-script symbols (sections.ld). */
extern uint32_t __data_load[], __data_start[], __data_end[], __bss_start[], __bss_end[];

/* Semihosting operations (ARM "Semihosting for AArch32 and AArch64"). */
#define SYS_OPEN 0x01u
#define SYS_WRITE 0x05u
#define SYS_EXIT 0x18u
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u
#define ADP_STOPPED_RUN_TIME_ERROR 0x20023u

static int32_t semihost(uint32_t op, uintptr_t arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register uintptr_t r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return (int32_t)r0;
}

static int32_t stdout_handle = -1;

int pmsmc_sh_write(const char *buf, size_t len)
{
    uintptr_t block[3];
    if (stdout_handle < 0) {
        static const char tt[] = ":tt"; /* the console; mode 4 ("w") is stdout */
        block[0] = (uintptr_t)tt;
        block[1] = 4u;
        block[2] = sizeof tt - 1u;
        stdout_handle = semihost(SYS_OPEN, (uintptr_t)block);
        if (stdout_handle < 0) {
            return -1;
        }
    }
    block[0] = (uintptr_t)stdout_handle;
    block[1] = (uintptr_t)buf;
    block[2] = len;
    return semihost(SYS_WRITE, (uintptr_t)block) == 0 ? 0 : -1;
}

void pmsmc_sh_exit(int status)
{
    for (;;) {
        (void)semihost(SYS_EXIT, status == 0 ? ADP_STOPPED_APPLICATION_EXIT
                                             : ADP_STOPPED_RUN_TIME_ERROR);
    }
}

void pmsmc_reset_handler(void) __attribute__((noreturn));
void pmsmc_reset_handler(void)
{
    uint32_t *src = __data_load, *dst = __data_start;
    while (dst < __data_end) {
        *dst++ = *src++;
    }
    for (dst = __bss_start; dst < __bss_end; dst++) {
        *dst = 0u;
    }
#if defined(__ARM_FP)
    /* CPACR: full access to CP10 and CP11, or the first FPU instruction faults. */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
    pmsmc_sh_exit(main());
}

static void fault_handler(void) __attribute__((noreturn));
static void fault_handler(void)
{
    static const char msg[] = "\nfault: the firmware took an exception\n";
    (void)pmsmc_sh_write(msg, sizeof msg - 1u);
    pmsmc_sh_exit(1);
}

/* Exceptions 1..15 (entry 0, the initial stack pointer, comes from the linker script). */
typedef void (*pmsmc_handler_t)(void);
__attribute__((section(".vectors"), used)) const pmsmc_handler_t pmsmc_vectors[15] = {
    pmsmc_reset_handler, /* reset */
    fault_handler,       /* NMI */
    fault_handler,       /* HardFault */
    fault_handler,       /* MemManage (ARMv7-M) */
    fault_handler,       /* BusFault (ARMv7-M) */
    fault_handler,       /* UsageFault (ARMv7-M) */
    0, 0, 0, 0,          /* reserved */
    fault_handler,       /* SVCall */
    fault_handler,       /* DebugMonitor (ARMv7-M) */
    0,                   /* reserved */
    fault_handler,       /* PendSV */
    fault_handler,       /* SysTick */
};

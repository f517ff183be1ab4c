/*
 * ARM semihosting for the bare-metal test firmware (targets/cortex-m4/startup.c): output to
 * the host's stdout and exit, through `bkpt 0xAB` (ARMv6-M and ARMv7-M). Under QEMU it needs
 * `-semihosting-config enable=on,target=native`; without a debugger or QEMU attached the
 * breakpoint faults.
 */
#ifndef PMSMC_SEMIHOST_H
#define PMSMC_SEMIHOST_H

#include <stddef.h>

/* Writes `len` bytes to the host's stdout. Returns 0 when all were written. */
int pmsmc_sh_write(const char *buf, size_t len);

/* Ends the run: host exit status 0 when `status` is 0, else 1. Does not return. */
void pmsmc_sh_exit(int status) __attribute__((noreturn));

#endif

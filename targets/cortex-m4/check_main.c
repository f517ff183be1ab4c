/*
 * The bare-metal main of the embedded golden-vector check that `pmsmc vectors` writes
 * (<prefix>_check_embedded.c): runs the check, prints its pass/fail line through
 * semihosting and ends the run with its status (startup.c). Build it with startup.c, a board
 * linker script, the emitted C, the check file and -DPMSMC_CHECK=<prefix>_check_vectors:
 *
 *     arm-none-eabi-gcc -std=c99 -mcpu=cortex-m0 -mthumb -nostartfiles --specs=nano.specs \
 *        -DPMSMC_CHECK=foo_check_vectors -I<dir> -Ltargets/cortex-m4 -Ttargets/cortex-m0/microbit.ld \
 *        check_main.c startup.c <dir>/foo_check_embedded.c <dir>/foo.c
 */
#include <stddef.h>
#include "semihost.h"

int PMSMC_CHECK(void (*print)(const char *line));

static void print_line(const char *line)
{
    size_t n = 0u;
    while (line[n] != '\0') {
        n++;
    }
    (void)pmsmc_sh_write(line, n);
    (void)pmsmc_sh_write("\n", 1u);
}

int main(void)
{
    return PMSMC_CHECK(print_line);
}

/*
 * Firmware with known instruction counts, for checking targets/qemu-plugin/insn_count.c.
 * Build with targets/cortex-m4/startup.c and a board linker script; ARMv6-M code, so it
 * runs on the Cortex-M0 (microbit) and the Cortex-M4 (mps2-an386) alike.
 *
 * The marker `pmsmc_mark` is one instruction (`bx lr`). Each interval below is written in
 * assembly from the first call of the marker to the second, so the number of instructions
 * the plugin must report between the two marks is known exactly:
 *
 *   empty:   bx lr (marker), bl (second call)                          = 2
 *   loop n:  bx lr, mov r0, n, n x (adds, adds, subs, bne), bl         = 4 n + 3
 *
 * The intervals run in this order: empty, then one loop for each entry of `counts` (below),
 * then empty again. Each loop's count is printed as "n <iterations>" (through semihosting) so
 * that a reader knows the sequence; the expected differences follow from the formulas.
 */
#include <stdint.h>
#include "semihost.h"

void pmsmc_mark(void);
__asm__(".syntax unified\n"
        ".text\n"
        ".balign 2\n"
        ".global pmsmc_mark\n"
        ".thumb_func\n"
        ".type pmsmc_mark, %function\n"
        "pmsmc_mark:\n"
        "    bx lr\n"
        ".size pmsmc_mark, . - pmsmc_mark\n");

static void empty_interval(void)
{
    __asm__ volatile(".syntax unified\n"
                     "    bl pmsmc_mark\n"
                     "    bl pmsmc_mark\n"
                     :
                     :
                     : "r0", "r1", "r2", "r3", "r12", "lr", "cc", "memory");
}

/* n >= 1 iterations of four instructions between two marks. */
static void loop_interval(uint32_t n)
{
    register uint32_t count __asm__("r4") = n;
    __asm__ volatile(".syntax unified\n"
                     "    bl pmsmc_mark\n"
                     "    mov r0, %[count]\n"
                     "1:  adds r1, r1, #1\n"
                     "    adds r2, r2, #3\n"
                     "    subs r0, r0, #1\n"
                     "    bne 1b\n"
                     "    bl pmsmc_mark\n"
                     :
                     : [count] "r"(count)
                     : "r0", "r1", "r2", "r3", "r12", "lr", "cc", "memory");
}

static const uint32_t counts[] = {1u, 2u, 7u, 100u, 1000u, 123457u};

static void put_u32(uint32_t v)
{
    char s[16];
    int n = 0;
    char line[20];
    int k = 0;
    do {
        s[n++] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    } while (v != 0u);
    line[k++] = 'n';
    line[k++] = ' ';
    while (n > 0) {
        line[k++] = s[--n];
    }
    line[k++] = '\n';
    (void)pmsmc_sh_write(line, (size_t)k);
}

int main(void)
{
    empty_interval();
    for (unsigned i = 0; i < sizeof counts / sizeof counts[0]; i++) {
        loop_interval(counts[i]);
        put_u32(counts[i]);
    }
    empty_interval();
    return 0;
}

/*
 * The vector harness for a controller emitted by `pmsmc compile --target c`, as bare-metal
 * firmware: the line protocol of targets/host/harness.c, with the commands compiled in
 * instead of read from stdin, and the answers written to the host's stdout through
 * semihosting. Build it with startup.c, the generated source and a board linker script:
 *
 *     arm-none-eabi-gcc -std=c99 -mcpu=cortex-m4 -mthumb -nostartfiles \
 *        -DPMSMC_PREFIX=foo -DPMSMC_PREFIX_UC=FOO -DPMSMC_HEADER='"foo.h"' \
 *        -I<dir> -Ltargets/cortex-m4 -Tmps2-an386.ld harness_semihost.c startup.c <dir>/foo.c
 *
 * `<dir>/vectors.h` defines `static const int32_t pmsmc_script[]`, a stream of commands:
 *     'r'                 reset the state; prints "r" and the state fields
 *     's', v1 .. vS       set the state fields (raw, struct order); prints nothing
 *     'i', v1 .. vN       one step with these raw inputs; prints "o", the outputs, the new state
 * Each value is converted to its field's C type; a 32-bit binary angle is stored as the
 * int32_t of the same bits. After the last command it prints "e" and the number of steps.
 * Exit status (through semihosting): 0 at the end of the script, 1 on a malformed one.
 */
#include <stddef.h>
#include <stdint.h>
#include PMSMC_HEADER
#include "semihost.h"
#include "vectors.h"

#define PMSMC_CAT_(a, b) a##b
#define PMSMC_CAT(a, b) PMSMC_CAT_(a, b)
#define PMSMC_SYM(suffix) PMSMC_CAT(PMSMC_PREFIX, suffix)

#define PMSMC_INPUTS PMSMC_CAT(PMSMC_PREFIX_UC, _INPUT_FIELDS)
#define PMSMC_OUTPUTS PMSMC_CAT(PMSMC_PREFIX_UC, _OUTPUT_FIELDS)
#define PMSMC_STATES PMSMC_CAT(PMSMC_PREFIX_UC, _STATE_FIELDS)

#define PMSMC_COUNT(name, ctype, frac) +1
#define PMSMC_N_INPUTS (0 PMSMC_INPUTS(PMSMC_COUNT))
#define PMSMC_N_STATES (0 PMSMC_STATES(PMSMC_COUNT))

#define PMSMC_READ_IN(name, ctype, frac) in.name = (ctype)pmsmc_script[k++];
#define PMSMC_READ_STATE(name, ctype, frac) st.name = (ctype)pmsmc_script[k++];
#define PMSMC_PRINT_OUT(name, ctype, frac) put_int((long long)out.name);
#define PMSMC_PRINT_STATE(name, ctype, frac) put_int((long long)st.name);

/* Output, buffered: one semihosting call per buffer, not per line. */
static char buf[512];
static size_t used;
static int write_failed;

static void flush(void)
{
    if (used > 0u && pmsmc_sh_write(buf, used) != 0) {
        write_failed = 1;
    }
    used = 0u;
}

static void put_char(char c)
{
    if (used == sizeof buf) {
        flush();
    }
    buf[used++] = c;
}

/* " <decimal>" */
static void put_int(long long v)
{
    char digits[24];
    size_t n = 0u;
    unsigned long long m = v < 0 ? 0ull - (unsigned long long)v : (unsigned long long)v;
    do {
        digits[n++] = (char)('0' + (int)(m % 10u));
        m /= 10u;
    } while (m != 0u);
    put_char(' ');
    if (v < 0) {
        put_char('-');
    }
    while (n > 0u) {
        put_char(digits[--n]);
    }
}

int main(void)
{
    static PMSMC_SYM(_state_t) st;
    static PMSMC_SYM(_inputs_t) in;
    static PMSMC_SYM(_outputs_t) out;
    const size_t len = sizeof pmsmc_script / sizeof pmsmc_script[0];
    size_t k = 0u;
    long long steps = 0;
    PMSMC_SYM(_reset)(&st);
    while (k < len) {
        int32_t cmd = pmsmc_script[k++];
        size_t need = cmd == 's' ? (size_t)PMSMC_N_STATES : cmd == 'i' ? (size_t)PMSMC_N_INPUTS : 0u;
        if (len - k < need) {
            return 1;
        }
        switch (cmd) {
        case 'r':
            PMSMC_SYM(_reset)(&st);
            put_char('r');
            PMSMC_STATES(PMSMC_PRINT_STATE)
            put_char('\n');
            break;
        case 's':
            PMSMC_STATES(PMSMC_READ_STATE)
            break;
        case 'i':
            PMSMC_INPUTS(PMSMC_READ_IN)
            PMSMC_SYM(_step)(&st, &in, &out);
            steps++;
            put_char('o');
            PMSMC_OUTPUTS(PMSMC_PRINT_OUT)
            PMSMC_STATES(PMSMC_PRINT_STATE)
            put_char('\n');
            break;
        default:
            return 1;
        }
    }
    put_char('e');
    put_int(steps);
    put_char('\n');
    flush();
    return write_failed;
}

/*
 * A generic line-protocol harness for a controller emitted by `pmsmc compile --target c`,
 * for differential tests against the interpreter. Build it with the generated source:
 *
 *     cc -std=c99 -DPMSMC_PREFIX=foo -DPMSMC_PREFIX_UC=FOO -DPMSMC_HEADER='"foo.h"' \
 *        -I<dir> harness.c <dir>/foo.c
 *
 * It reads commands from stdin, one per line, and answers each on one line of stdout:
 *     r              reset the state; prints the state fields
 *     s v1 .. vS     set the state fields (raw, struct order); prints nothing
 *     i v1 .. vN     one step with these raw inputs; prints the outputs, then the new state
 * Values are decimal integers (binary angles as unsigned values). It relies only on the
 * generated X-macros <PREFIX>_INPUT_FIELDS, _OUTPUT_FIELDS and _STATE_FIELDS, which name
 * the fields in struct order. Exit status: 0 at end of input, 1 on a malformed line.
 */
#include <stdio.h>
#include <stdint.h>
#include PMSMC_HEADER

#define PMSMC_CAT_(a, b) a##b
#define PMSMC_CAT(a, b) PMSMC_CAT_(a, b)
#define PMSMC_SYM(suffix) PMSMC_CAT(PMSMC_PREFIX, suffix)

/* The field-list macros are named after the upper-case prefix. */
#define PMSMC_INPUTS PMSMC_CAT(PMSMC_PREFIX_UC, _INPUT_FIELDS)
#define PMSMC_OUTPUTS PMSMC_CAT(PMSMC_PREFIX_UC, _OUTPUT_FIELDS)
#define PMSMC_STATES PMSMC_CAT(PMSMC_PREFIX_UC, _STATE_FIELDS)

#define PMSMC_READ(obj)                                                                    \
    do {                                                                                   \
        if (scanf("%lld", &v) != 1) {                                                      \
            return 1;                                                                      \
        }                                                                                  \
        obj = v;                                                                           \
    } while (0)
#define PMSMC_READ_IN(name, ctype, frac) PMSMC_READ(raw); in.name = (ctype)raw;
#define PMSMC_READ_STATE(name, ctype, frac) PMSMC_READ(raw); st.name = (ctype)raw;
#define PMSMC_PRINT_OUT(name, ctype, frac) printf(" %lld", (long long)out.name);
#define PMSMC_PRINT_STATE(name, ctype, frac) printf(" %lld", (long long)st.name);

int main(void)
{
    PMSMC_SYM(_state_t) st;
    PMSMC_SYM(_inputs_t) in;
    PMSMC_SYM(_outputs_t) out;
    long long v = 0, raw = 0;
    char cmd[8];
    PMSMC_SYM(_reset)(&st);
    while (scanf("%7s", cmd) == 1) {
        switch (cmd[0]) {
        case 'r':
            PMSMC_SYM(_reset)(&st);
            printf("r");
            PMSMC_STATES(PMSMC_PRINT_STATE)
            printf("\n");
            break;
        case 's':
            PMSMC_STATES(PMSMC_READ_STATE)
            break;
        case 'i':
            PMSMC_INPUTS(PMSMC_READ_IN)
            PMSMC_SYM(_step)(&st, &in, &out);
            printf("o");
            PMSMC_OUTPUTS(PMSMC_PRINT_OUT)
            PMSMC_STATES(PMSMC_PRINT_STATE)
            printf("\n");
            break;
        default:
            return 1;
        }
    }
    (void)v;
    (void)raw;
    return 0;
}

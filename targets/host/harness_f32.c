/*
 * The line-protocol harness for a controller emitted by `pmsmc compile --target c
 * --numeric f32` (float fields in engineering units), for tests against the f64 reference:
 *
 *     cc -std=c99 -DPMSMC_PREFIX=foo -DPMSMC_PREFIX_UC=FOO -DPMSMC_HEADER='"foo.h"' \
 *        -I<dir> harness_f32.c <dir>/foo.c
 *
 * Commands on stdin, one per line; answers on stdout:
 *     s v1 .. vS     set the state fields (struct order); prints nothing
 *     i v1 .. vN     one step with these inputs; prints "o", the outputs, then the new state
 * Values are decimal floating point; answers are printed with 9 significant digits (every
 * float exactly). Exit status: 0 at end of input, 1 on a malformed line.
 */
#include <stdio.h>
#include <stdint.h>
#include PMSMC_HEADER

#define PMSMC_CAT_(a, b) a##b
#define PMSMC_CAT(a, b) PMSMC_CAT_(a, b)
#define PMSMC_SYM(suffix) PMSMC_CAT(PMSMC_PREFIX, suffix)
#define PMSMC_INPUTS PMSMC_CAT(PMSMC_PREFIX_UC, _INPUT_FIELDS)
#define PMSMC_OUTPUTS PMSMC_CAT(PMSMC_PREFIX_UC, _OUTPUT_FIELDS)
#define PMSMC_STATES PMSMC_CAT(PMSMC_PREFIX_UC, _STATE_FIELDS)

#define PMSMC_READ(obj)                                                                    \
    do {                                                                                   \
        if (scanf("%lf", &v) != 1) {                                                       \
            return 1;                                                                      \
        }                                                                                  \
        obj = (float)v;                                                                    \
    } while (0)
#define PMSMC_READ_IN(name, ctype, frac) PMSMC_READ(in.name);
#define PMSMC_READ_STATE(name, ctype, frac) PMSMC_READ(st.name);
#define PMSMC_PRINT_OUT(name, ctype, frac) printf(" %.9g", (double)out.name);
#define PMSMC_PRINT_STATE(name, ctype, frac) printf(" %.9g", (double)st.name);

int main(void)
{
    PMSMC_SYM(_state_t) st;
    PMSMC_SYM(_inputs_t) in;
    PMSMC_SYM(_outputs_t) out;
    double v = 0.0;
    char cmd[8];
    PMSMC_SYM(_reset)(&st);
    while (scanf("%7s", cmd) == 1) {
        switch (cmd[0]) {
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
    return 0;
}

/*
 * The benchmark harness for a controller emitted by pmsmc: runs `foo_step` over compiled-in
 * input vectors and brackets every step with calls of a marker function, whose executions
 * an instruction counter (targets/qemu-plugin/insn_count.c, under QEMU) records. The same
 * file builds as bare-metal firmware (with targets/cortex-m4/startup.c and a board linker
 * script) and, with -DPMSMC_BENCH_HOST, as a host program that times the steps.
 *
 *     arm-none-eabi-gcc -std=c99 -O2 -mcpu=cortex-m4 -mthumb -nostartfiles --specs=nano.specs \
 *        -DPMSMC_PREFIX=foo -DPMSMC_PREFIX_UC=FOO -DPMSMC_HEADER='"foo.h"' \
 *        -I<dir> -Itargets/cortex-m4 -Ltargets/cortex-m4 -Tmps2-an386.ld \
 *        targets/bench/bench.c targets/cortex-m4/startup.c <dir>/foo.c
 *
 * The API is the one pmsmc emits (`foo_state_t`, `foo_inputs_t`, `foo_outputs_t`,
 * `foo_reset`, `foo_step`, the X-macros `FOO_OUTPUT_FIELDS(X)` and `FOO_STATE_FIELDS(X)`
 * as X(name, c_type, frac)), whatever the field types: integer or float.
 *
 * `<dir>/vectors.h` (written by the pmsmc-bench driver, typed for this header) defines
 *     PMSMC_BENCH_N_STEPS, PMSMC_BENCH_N_SECTIONS
 *     static const foo_inputs_t pmsmc_bench_inputs[PMSMC_BENCH_N_STEPS];
 *     static const int16_t pmsmc_bench_state_op[PMSMC_BENCH_N_STEPS];   (or int32_t)
 *         before step k: PMSMC_BENCH_KEEP (keep the state), PMSMC_BENCH_RESET (foo_reset),
 *         or j >= 0 (load pmsmc_bench_states[j])
 *     static const foo_state_t pmsmc_bench_states[];
 *     static const uint32_t pmsmc_bench_section[PMSMC_BENCH_N_SECTIONS + 1];
 *         section s is steps [pmsmc_bench_section[s], pmsmc_bench_section[s + 1])
 *
 * Firmware protocol (the marks are what the plugin records, in this order):
 *   PMSMC_BENCH_EMPTY empty intervals: mark, mark (the measurement's own overhead);
 *   for every step: apply the state op, then mark, step, mark (outside the marks: print);
 *   PMSMC_BENCH_EMPTY empty intervals again.
 * Both intervals are made by a noinline function, so the step's interval minus the empty
 * one is the step's call (the move of its three arguments into place, the call, the body)
 * and nothing of the loop around it.
 * Output (semihosting stdout): one line per step, "o", then every output field, then every
 * state field after the step, each as " " and the hex of the field's bits (its value read
 * as an unsigned integer of its size: "%08x" for 32 bits), then "e <steps>".
 *
 * Host program (PMSMC_BENCH_HOST): `bench print [S]` prints the same lines for every step
 * (or those of section S), no marks; `bench time R` runs every section R times and prints
 * "t <section> <run> <nanoseconds per step>" (wall time, CLOCK_MONOTONIC; the state ops of
 * the section are inside the timed loop).
 */
#if defined(PMSMC_BENCH_HOST) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#endif
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include PMSMC_HEADER

#define PMSMC_CAT_(a, b) a##b
#define PMSMC_CAT(a, b) PMSMC_CAT_(a, b)
#define PMSMC_SYM(suffix) PMSMC_CAT(PMSMC_PREFIX, suffix)
#define PMSMC_OUTPUTS PMSMC_CAT(PMSMC_PREFIX_UC, _OUTPUT_FIELDS)
#define PMSMC_STATES PMSMC_CAT(PMSMC_PREFIX_UC, _STATE_FIELDS)

#define PMSMC_BENCH_KEEP (-1)
#define PMSMC_BENCH_RESET (-2)
#include "vectors.h"

#ifndef PMSMC_BENCH_EMPTY
#define PMSMC_BENCH_EMPTY 4
#endif

typedef PMSMC_SYM(_state_t) bench_state_t;
typedef PMSMC_SYM(_inputs_t) bench_inputs_t;
typedef PMSMC_SYM(_outputs_t) bench_outputs_t;

/* The marker: its first instruction is what the plugin watches. Not inlined, not removed. */
void pmsmc_mark(void) __attribute__((noinline, used));
void pmsmc_mark(void)
{
    __asm__ volatile("" ::: "memory");
}

#ifndef PMSMC_BENCH_HOST
/* Not inlined and not specialised (gcc's constprop clones), so that the intervals do not
   depend on the loop around them. */
#if defined(__GNUC__) && !defined(__clang__)
#define PMSMC_BENCH_OPAQUE __attribute__((noinline, noclone))
#else
#define PMSMC_BENCH_OPAQUE __attribute__((noinline))
#endif
static void timed_empty(void) PMSMC_BENCH_OPAQUE;
static void timed_empty(void)
{
    pmsmc_mark();
    pmsmc_mark();
}

static void timed_step(bench_state_t *s, const bench_inputs_t *in, bench_outputs_t *out)
    PMSMC_BENCH_OPAQUE;
static void timed_step(bench_state_t *s, const bench_inputs_t *in, bench_outputs_t *out)
{
    pmsmc_mark();
    PMSMC_SYM(_step)(s, in, out);
    pmsmc_mark();
}
#endif

static void apply_state_op(bench_state_t *s, int32_t op)
{
    if (op == PMSMC_BENCH_RESET) {
        PMSMC_SYM(_reset)(s);
    } else if (op >= 0) {
        *s = pmsmc_bench_states[op];
    }
}

/* ---- Output: buffered, one write per buffer. ---- */

static char buf[512];
static size_t used;
static int write_failed;

#ifdef PMSMC_BENCH_HOST
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static int sink_write(const char *p, size_t n)
{
    return fwrite(p, 1u, n, stdout) == n ? 0 : -1;
}
#else
#include "semihost.h"
static int sink_write(const char *p, size_t n)
{
    return pmsmc_sh_write(p, n);
}
#endif

static void flush(void)
{
    if (used > 0u && sink_write(buf, used) != 0) {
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

/* " " and the bits of the `size`-byte object at `p` as a hexadecimal unsigned integer. */
static void put_bits(const void *p, size_t size)
{
    static const char hex[] = "0123456789abcdef";
    uint64_t v = 0u;
    switch (size) {
    case 1u: { uint8_t x; memcpy(&x, p, 1u); v = x; break; }
    case 2u: { uint16_t x; memcpy(&x, p, 2u); v = x; break; }
    case 4u: { uint32_t x; memcpy(&x, p, 4u); v = x; break; }
    default: { uint64_t x; memcpy(&x, p, 8u); v = x; break; }
    }
    put_char(' ');
    for (size_t k = 2u * size; k > 0u; k--) {
        put_char(hex[(v >> (4u * (k - 1u))) & 0xFu]);
    }
}

static void put_u32(uint32_t v)
{
    char digits[10];
    size_t n = 0u;
    do {
        digits[n++] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    } while (v != 0u);
    put_char(' ');
    while (n > 0u) {
        put_char(digits[--n]);
    }
}

#define PMSMC_PUT_OUT(name, ctype, frac) put_bits(&out.name, sizeof out.name);
#define PMSMC_PUT_STATE(name, ctype, frac) put_bits(&st.name, sizeof st.name);

static bench_state_t st;
static bench_outputs_t out;

static void print_step(void)
{
    put_char('o');
    PMSMC_OUTPUTS(PMSMC_PUT_OUT)
    PMSMC_STATES(PMSMC_PUT_STATE)
    put_char('\n');
}

#ifndef PMSMC_BENCH_HOST

int main(void)
{
    PMSMC_SYM(_reset)(&st);
    for (int k = 0; k < PMSMC_BENCH_EMPTY; k++) {
        timed_empty();
    }
    for (uint32_t k = 0u; k < (uint32_t)PMSMC_BENCH_N_STEPS; k++) {
        apply_state_op(&st, pmsmc_bench_state_op[k]);
        timed_step(&st, &pmsmc_bench_inputs[k], &out);
        print_step();
    }
    for (int k = 0; k < PMSMC_BENCH_EMPTY; k++) {
        timed_empty();
    }
    put_char('e');
    put_u32((uint32_t)PMSMC_BENCH_N_STEPS);
    put_char('\n');
    flush();
    return write_failed;
}

#else /* PMSMC_BENCH_HOST */

static void run_section(uint32_t s, int print)
{
    for (uint32_t k = pmsmc_bench_section[s]; k < pmsmc_bench_section[s + 1u]; k++) {
        apply_state_op(&st, pmsmc_bench_state_op[k]);
        PMSMC_SYM(_step)(&st, &pmsmc_bench_inputs[k], &out);
        if (print) {
            print_step();
        }
    }
}

static double now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

static int usage(void)
{
    fprintf(stderr, "usage: bench print [SECTION] | bench time RUNS\n");
    return 2;
}

int main(int argc, char **argv)
{
    PMSMC_SYM(_reset)(&st);
    if (argc >= 2 && strcmp(argv[1], "print") == 0 && argc <= 3) {
        uint32_t first = 0u, last = (uint32_t)PMSMC_BENCH_N_SECTIONS;
        uint32_t steps = 0u;
        if (argc == 3) {
            char *end = NULL;
            unsigned long s = strtoul(argv[2], &end, 10);
            if (end == argv[2] || *end != '\0' || s >= (unsigned long)PMSMC_BENCH_N_SECTIONS) {
                return usage();
            }
            first = (uint32_t)s;
            last = first + 1u;
        }
        for (uint32_t s = first; s < last; s++) {
            run_section(s, 1);
            steps += pmsmc_bench_section[s + 1u] - pmsmc_bench_section[s];
        }
        put_char('e');
        put_u32(steps);
        put_char('\n');
        flush();
        return write_failed;
    }
    if (argc == 3 && strcmp(argv[1], "time") == 0) {
        char *end = NULL;
        long runs = strtol(argv[2], &end, 10);
        if (end == argv[2] || *end != '\0' || runs < 1) {
            return usage();
        }
        for (uint32_t s = 0u; s < (uint32_t)PMSMC_BENCH_N_SECTIONS; s++) {
            uint32_t n = pmsmc_bench_section[s + 1u] - pmsmc_bench_section[s];
            run_section(s, 0); /* warm-up */
            for (long r = 0; r < runs; r++) {
                double t0 = now_ns();
                run_section(s, 0);
                double t1 = now_ns();
                printf("t %u %ld %.3f\n", (unsigned)s, r, n > 0u ? (t1 - t0) / (double)n : 0.0);
            }
        }
        /* Keep the results observable. */
        print_step();
        flush();
        return write_failed || fflush(stdout) != 0;
    }
    return usage();
}

#endif /* PMSMC_BENCH_HOST */

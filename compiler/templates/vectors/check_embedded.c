{{ banner }}
/*
 * Checks the C step that `pmsmc compile --target c` writes ({{ header_name }}, {{ pf }}.c)
 * against the golden vectors compiled in from {{ vectors_header }}, on a board without a file
 * system. Call it from your firmware's main:
 *
 *     int {{ pf }}_check_vectors(void (*print)(const char *line));
 *
 * It runs every record (the state before the step, the inputs; then it compares the outputs
 * and the next state bit for bit), prints one line through `print` (no newline in it):
 * "PASS {{ pf }}: <n> ... bit-exact" or "FAIL {{ pf }}: <k> of <n> ... differ (first at
 * record <r>)", and returns 0 on a pass, else 1. No libc, no heap, no floating point; the
 * tables of vectors take 4 bytes per value in flash. With -DPMSMC_CHECK_MAIN it also has a
 * main() that prints the line with puts() (a host, or a libc retargeted to a UART).
 */
#include <stddef.h>
#include <stdint.h>
#include "{{ header_name }}"
#include "{{ vectors_header }}"

int {{ pf }}_check_vectors(void (*print)(const char *line));

#define PMSMC_LOAD_STATE(name, ctype, frac) st.name = (ctype)w[k]; k++;
#define PMSMC_LOAD_IN(name, ctype, frac) in.name = (ctype)w[k]; k++;
#define PMSMC_SAME(obj, ctype) if ((ctype)w[k] != (obj)) { bad = 1; } k++;
#define PMSMC_SAME_STATE(name, ctype, frac) PMSMC_SAME(st.name, ctype)
#define PMSMC_SAME_OUT(name, ctype, frac) PMSMC_SAME(out.name, ctype)

/* Appends `s` at `p` (within `end`); returns the new end. */
static char *put_str(char *p, const char *end, const char *s)
{
    while (*s != '\0' && p < end) {
        *p++ = *s++;
    }
    return p;
}

/* Appends the decimal digits of `v`. */
static char *put_num(char *p, const char *end, uint32_t v)
{
    char d[10];
    size_t n = 0u;
    do {
        d[n++] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    } while (v != 0u);
    while (n > 0u && p < end) {
        *p++ = d[--n];
    }
    return p;
}

int {{ pf }}_check_vectors(void (*print)(const char *line))
{
    static {{ pf }}_state_t st;
    static {{ pf }}_inputs_t in;
    static {{ pf }}_outputs_t out;
    static char msg[128];
    const char *const end = msg + sizeof msg - 1u;
    const int32_t *w = {{ pf }}_vectors;
    uint32_t rec, failed = 0u, first = 0u;
    char *p = msg;
    {{ pf }}_reset(&st);
    for (rec = 0u; rec < {{ uc }}_VECTORS_COUNT; rec++) {
        size_t k = 0u;
        int bad = 0;
        if ({{ uc }}_VECTORS_TRACE) {
            {{ uc }}_STATE_FIELDS(PMSMC_SAME_STATE)
        } else {
            {{ uc }}_STATE_FIELDS(PMSMC_LOAD_STATE)
        }
        {{ uc }}_INPUT_FIELDS(PMSMC_LOAD_IN)
        {{ pf }}_step(&st, &in, &out);
        {{ uc }}_OUTPUT_FIELDS(PMSMC_SAME_OUT)
        {{ uc }}_STATE_FIELDS(PMSMC_SAME_STATE)
        if (bad != 0) {
            if (failed == 0u) {
                first = rec;
            }
            failed++;
        }
        w += k;
    }
    if (failed == 0u) {
        p = put_str(p, end, "PASS {{ pf }}: ");
        p = put_num(p, end, (uint32_t){{ uc }}_VECTORS_COUNT);
        p = put_str(p, end, {{ uc }}_VECTORS_TRACE ? " trace records" : " random records");
        p = put_str(p, end, " bit-exact, outputs and next state");
    } else {
        p = put_str(p, end, "FAIL {{ pf }}: ");
        p = put_num(p, end, failed);
        p = put_str(p, end, " of ");
        p = put_num(p, end, (uint32_t){{ uc }}_VECTORS_COUNT);
        p = put_str(p, end, " records differ (first at record ");
        p = put_num(p, end, first);
        p = put_str(p, end, ")");
    }
    *p = '\0';
    print(msg);
    return failed == 0u ? 0 : 1;
}

#ifdef PMSMC_CHECK_MAIN
#include <stdio.h>

static void print_line(const char *line)
{
    (void)puts(line);
}

int main(void)
{
    return {{ pf }}_check_vectors(print_line);
}
#endif

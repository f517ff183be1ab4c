{{ banner }}
/*
 * Checks the C step that `pmsmc compile --target c` writes ({{ header_name }}, {{ pf }}.c)
 * against golden vectors that `pmsmc vectors` writes, on a host with a file system:
 *
 *     cc -std=c99 -O2 -I. {{ pf }}_check_file.c {{ pf }}.c -o {{ pf }}_check
 *     ./{{ pf }}_check [{{ default_file }}]
 *
 * Each record of the file is one step: the state before it, the inputs, the expected outputs
 * and next state, raw in the formats of {{ header_name }} (the format is described at the top
 * of the file). In a trace the harness carries its own state from the reset. The details of
 * the first differences go to stderr; stdout gets one line, "PASS ..." or "FAIL ...", and
 * the exit status is 0 when every output and every next state is bit-exact, else 1.
 */
#include <stdio.h>
#include <string.h>
#include <stdint.h>
#include "{{ header_name }}"

#define PMSMC_COUNT(name, ctype, frac) +1
#define N_STATES (0 {{ uc }}_STATE_FIELDS(PMSMC_COUNT))
#define N_INPUTS (0 {{ uc }}_INPUT_FIELDS(PMSMC_COUNT))
#define N_OUTPUTS (0 {{ uc }}_OUTPUT_FIELDS(PMSMC_COUNT))
#define N_VALUES (2 * N_STATES + N_INPUTS + N_OUTPUTS)
/* The most differences printed in detail. */
#define SHOWN 10L

static long shown;

static void differ(long rec, const char *what, const char *field, long long want, long long got)
{
    if (shown < SHOWN) {
        fprintf(stderr, "record %ld: %s %s: expected %lld, got %lld\n", rec, what, field, want, got);
    }
    shown++;
}

#define PMSMC_LOAD_STATE(name, ctype, frac) st.name = (ctype)v[k]; k++;
#define PMSMC_LOAD_IN(name, ctype, frac) in.name = (ctype)v[k]; k++;
#define PMSMC_SAME(obj, what) \
    if ((long long)(obj) != v[k]) { differ(rec, what, #obj, v[k], (long long)(obj)); bad = 1; } k++;
#define PMSMC_SAME_STATE(name, ctype, frac) PMSMC_SAME(st.name, "state before the step")
#define PMSMC_SAME_OUT(name, ctype, frac) PMSMC_SAME(out.name, "output")
#define PMSMC_SAME_NEXT(name, ctype, frac) PMSMC_SAME(st.name, "next state")

/* The next line of `f` into `buf` (a longer line is cut: its rest is skipped). 0 at the end. */
static int next_line(FILE *f, char *buf, int n)
{
    size_t len;
    if (fgets(buf, n, f) == NULL) {
        return 0;
    }
    len = strlen(buf);
    if (len > 0u && buf[len - 1u] != '\n') {
        int c;
        do {
            c = fgetc(f);
        } while (c != EOF && c != '\n');
    }
    return 1;
}

int main(int argc, char **argv)
{
    const char *path = argc > 1 ? argv[1] : "{{ default_file }}";
    static {{ pf }}_state_t st;
    static {{ pf }}_inputs_t in;
    static {{ pf }}_outputs_t out;
    long long v[N_VALUES + 1];
    char line[4096];
    char kind[16];
    int version = 0, ns = -1, ni = -1, no = -1, trace;
    long n = -1, rec, failed = 0;
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        printf("FAIL {{ pf }}: cannot open %s\n", path);
        return 1;
    }
    for (;;) {
        if (!next_line(f, line, (int)sizeof line)) {
            printf("FAIL {{ pf }}: %s has no `pmsmc-vectors` header line\n", path);
            fclose(f);
            return 1;
        }
        if (line[0] != '#') {
            break;
        }
    }
    if (sscanf(line, "pmsmc-vectors %d %15s %d %d %d %ld", &version, kind, &ns, &ni, &no, &n) != 6
        || version != 1 || n < 0 || (strcmp(kind, "random") != 0 && strcmp(kind, "trace") != 0)) {
        printf("FAIL {{ pf }}: %s: not a golden-vector file of format 1\n", path);
        fclose(f);
        return 1;
    }
    if (ns != N_STATES || ni != N_INPUTS || no != N_OUTPUTS) {
        printf("FAIL {{ pf }}: %s has %d states, %d inputs, %d outputs; {{ header_name }} has %d, %d, %d\n",
               path, ns, ni, no, N_STATES, N_INPUTS, N_OUTPUTS);
        fclose(f);
        return 1;
    }
    trace = strcmp(kind, "trace") == 0;
    {{ pf }}_reset(&st);
    for (rec = 0; rec < n; rec++) {
        int j, k = 0, bad = 0;
        for (j = 0; j < N_VALUES; j++) {
            if (fscanf(f, "%lld", &v[j]) != 1) {
                printf("FAIL {{ pf }}: %s: record %ld is incomplete\n", path, rec);
                fclose(f);
                return 1;
            }
        }
        if (trace) {
            /* the state carried from the reset must be the one the record starts from */
            {{ uc }}_STATE_FIELDS(PMSMC_SAME_STATE)
        } else {
            {{ uc }}_STATE_FIELDS(PMSMC_LOAD_STATE)
        }
        {{ uc }}_INPUT_FIELDS(PMSMC_LOAD_IN)
        {{ pf }}_step(&st, &in, &out);
        {{ uc }}_OUTPUT_FIELDS(PMSMC_SAME_OUT)
        {{ uc }}_STATE_FIELDS(PMSMC_SAME_NEXT)
        (void)k;
        failed += bad;
    }
    fclose(f);
    if (failed != 0) {
        printf("FAIL {{ pf }}: %ld of %ld %s records differ (%s)\n", failed, n, kind, path);
        return 1;
    }
    printf("PASS {{ pf }}: %ld %s records bit-exact, outputs and next state (%s)\n", n, kind, path);
    return 0;
}

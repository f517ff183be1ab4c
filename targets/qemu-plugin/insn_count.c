/*
 * insn_count: a QEMU TCG plugin that counts executed guest instructions exactly, and
 * records the running count each time a marker instruction executes.
 *
 *   gcc -shared -fPIC -O2 -o insn_count.so insn_count.c
 *   qemu-system-arm ... -plugin ./insn_count.so,marker=0x1234,out=marks.txt
 *
 * Arguments (key=value, comma-separated after the library name):
 *   marker=ADDR  guest virtual address of the marker's first instruction (hex with 0x, or
 *                decimal); bit 0 is ignored, so a Thumb function symbol can be passed as
 *                `arm-none-eabi-nm` prints it. Required.
 *   out=FILE     where the counts go at exit. Required.
 *
 * Counting: every guest instruction, when translated, gets an inline "add 1" on one 64-bit
 * counter, so the count is exact per executed instruction, also when a translation block
 * is left early. The marker instruction additionally gets an execution callback, which
 * appends the counter's value to a list. QEMU 7.2 runs an instruction's callback before
 * its inline add (a marker on the reset handler's first instruction records 0), so a
 * record is the number of instructions executed before the marker's. The difference of
 * two records is the number of instructions from one marker execution (included) to the
 * next (excluded), and would be the same with the other order.
 *
 * The output file, written at exit:
 *   insn_count 1
 *   marker 0x<addr>
 *   total <instructions executed in the whole run>
 *   marks <N>
 *   <count at mark 0>
 *   ...
 *   <count at mark N-1>
 * When the list of marks could not grow (out of memory), a last line "error <message>"
 * follows; a reader must then reject the file.
 *
 * The plugin API is QEMU's v1 (QEMU 7.2). Debian ships no qemu-plugin.h, so the few
 * types and functions used here are declared below, with the signatures and enumeration
 * values of that API version. One vCPU is assumed (the Cortex-M boards have one); with
 * several, the inline counter would not be exact.
 */
#include <errno.h>
#include <inttypes.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- The QEMU plugin API, version 1: only what this plugin uses. ---- */

#define PLUGIN_EXPORT __attribute__((visibility("default")))

typedef uint64_t qemu_plugin_id_t;

/* Passed to qemu_plugin_install; only valid during that call. Not read here: opaque. */
typedef struct qemu_info_t qemu_info_t;

struct qemu_plugin_tb;   /* opaque: a translation block being translated */
struct qemu_plugin_insn; /* opaque: one instruction of it */

enum qemu_plugin_cb_flags {
    QEMU_PLUGIN_CB_NO_REGS = 0,
    QEMU_PLUGIN_CB_R_REGS = 1,
    QEMU_PLUGIN_CB_RW_REGS = 2,
};

enum qemu_plugin_op {
    QEMU_PLUGIN_INLINE_ADD_U64 = 0,
};

typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void *userdata);
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);

void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *insn);
void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *insn,
                                                enum qemu_plugin_op op, void *ptr,
                                                uint64_t imm);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *insn,
                                            qemu_plugin_vcpu_udata_cb_t cb,
                                            enum qemu_plugin_cb_flags flags, void *userdata);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb,
                                    void *userdata);
void qemu_plugin_outs(const char *string);

PLUGIN_EXPORT int qemu_plugin_version = 1;
PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc,
                                      char **argv);

/* ---- The plugin. ---- */

static uint64_t executed;     /* instructions executed so far (the inline counter) */
static uint64_t marker_addr;  /* with bit 0 cleared */
static char *out_path;
static uint64_t *marks;       /* the counter at each marker execution */
static size_t n_marks, cap_marks;
static bool out_of_memory;

static void on_marker(unsigned int vcpu_index, void *userdata)
{
    (void)vcpu_index;
    (void)userdata;
    if (n_marks == cap_marks) {
        size_t cap = cap_marks == 0 ? 4096 : 2 * cap_marks;
        uint64_t *grown = realloc(marks, cap * sizeof *marks);
        if (grown == NULL) {
            out_of_memory = true;
            return;
        }
        marks = grown;
        cap_marks = cap;
    }
    marks[n_marks++] = executed;
}

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    size_t n = qemu_plugin_tb_n_insns(tb);
    for (size_t i = 0; i < n; i++) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        if ((qemu_plugin_insn_vaddr(insn) & ~(uint64_t)1) == marker_addr) {
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_marker, QEMU_PLUGIN_CB_NO_REGS,
                                                   NULL);
        }
        qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64,
                                                   &executed, 1);
    }
}

static void on_run_end(qemu_plugin_id_t id, void *userdata)
{
    (void)id;
    (void)userdata;
    char msg[256];
    FILE *f = fopen(out_path, "w");
    if (f == NULL) {
        snprintf(msg, sizeof msg, "insn_count: cannot write %s: %s\n", out_path, strerror(errno));
        qemu_plugin_outs(msg);
        fprintf(stderr, "%s", msg);
        return;
    }
    fprintf(f, "insn_count 1\nmarker 0x%" PRIx64 "\ntotal %" PRIu64 "\nmarks %zu\n",
            marker_addr, executed, n_marks);
    for (size_t i = 0; i < n_marks; i++) {
        fprintf(f, "%" PRIu64 "\n", marks[i]);
    }
    if (out_of_memory) {
        fprintf(f, "error out of memory: marks after the %zu-th were lost\n", n_marks);
    }
    if (fclose(f) != 0) {
        snprintf(msg, sizeof msg, "insn_count: error writing %s\n", out_path);
        qemu_plugin_outs(msg);
        fprintf(stderr, "%s", msg);
        return;
    }
    snprintf(msg, sizeof msg, "insn_count: %" PRIu64 " instructions, %zu marks -> %s\n",
             executed, n_marks, out_path);
    qemu_plugin_outs(msg);
}

/* "key=value" with the given key: the value, else NULL. */
static const char *value_of(const char *arg, const char *key)
{
    size_t n = strlen(key);
    return strncmp(arg, key, n) == 0 && arg[n] == '=' ? arg + n + 1 : NULL;
}

PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc,
                                      char **argv)
{
    (void)info;
    bool have_marker = false;
    for (int i = 0; i < argc; i++) {
        const char *v;
        if ((v = value_of(argv[i], "marker")) != NULL) {
            char *end = NULL;
            errno = 0;
            unsigned long long a = strtoull(v, &end, 0);
            if (errno != 0 || end == v || *end != '\0') {
                fprintf(stderr, "insn_count: marker=%s is not an address\n", v);
                return 1;
            }
            marker_addr = (uint64_t)a & ~(uint64_t)1;
            have_marker = true;
        } else if ((v = value_of(argv[i], "out")) != NULL) {
            if (*v == '\0') {
                fprintf(stderr, "insn_count: out= needs a file name\n");
                return 1;
            }
            free(out_path);
            out_path = strdup(v);
            if (out_path == NULL) {
                return 1;
            }
        } else {
            fprintf(stderr, "insn_count: unknown argument '%s' (expected marker=ADDR, out=FILE)\n",
                    argv[i]);
            return 1;
        }
    }
    if (!have_marker || out_path == NULL) {
        fprintf(stderr, "insn_count: both marker=ADDR and out=FILE are required\n");
        return 1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
    qemu_plugin_register_atexit_cb(id, on_run_end, NULL);
    return 0;
}

/* QEMU TCG plugin (plugin API v1, QEMU 7.2 as in Debian bookworm, whose QEMU ships neither
 * plugins nor qemu-plugin.h): counts every retired guest instruction and, each time the
 * instruction at address `mark=0x…` executes, prints "mark <instructions so far>" to QEMU's
 * log (-d plugin). harness/embedded.py builds it with the host compiler and takes
 * differences between consecutive marks.
 *
 * With `funcs=<file>` (lines "<start> <end>" in hex, sorted, not overlapping: the image's
 * functions), it also counts each function's own instructions (flat: a callee's are its
 * own) and, at every second mark (the end of a measured call), prints
 * "funcs <i>:<count> …" for the functions that ran since the mark before, by their line
 * in the file; instructions outside every range go to index <lines>.
 * The declarations are the subset of qemu-plugin.h it uses. */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS };
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
void qemu_plugin_register_vcpu_tb_trans_cb(
    qemu_plugin_id_t id, void (*cb)(qemu_plugin_id_t, struct qemu_plugin_tb*));
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb* tb);
struct qemu_plugin_insn* qemu_plugin_tb_get_insn(const struct qemu_plugin_tb* tb, size_t idx);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn* insn);
void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn* insn,
                                                enum qemu_plugin_op op, void* ptr,
                                                uint64_t imm);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn* insn,
                                            void (*cb)(unsigned int, void*),
                                            enum qemu_plugin_cb_flags flags, void* userdata);
void qemu_plugin_outs(const char* string);

__attribute__((visibility("default"))) int qemu_plugin_version = 1;
static uint64_t count, mark = UINT64_MAX, marks;
/* the functions' ranges and their counts (the last: outside every range) */
static uint64_t *starts, *ends, *fcount;
static size_t n_funcs;
static char* line; /* "funcs" and one "<i>:<count>" per function that ran */

static void on_mark(unsigned int vcpu, void* userdata) {
  char text[48];
  snprintf(text, sizeof text, "mark %" PRIu64 "\n", count);
  qemu_plugin_outs(text);
  if (!fcount) return;
  if (marks++ % 2) { /* the end of a measured call */
    size_t k = (size_t)sprintf(line, "funcs");
    for (size_t i = 0; i <= n_funcs; i++)
      if (fcount[i]) k += (size_t)sprintf(line + k, " %zu:%" PRIu64, i, fcount[i]);
    sprintf(line + k, "\n");
    qemu_plugin_outs(line);
  }
  memset(fcount, 0, sizeof *fcount * (n_funcs + 1));
}

/* The range holding address a, or n_funcs. */
static size_t function_of(uint64_t a) {
  size_t lo = 0, hi = n_funcs;
  while (lo < hi) {
    size_t mid = (lo + hi) / 2;
    if (ends[mid] <= a) lo = mid + 1;
    else hi = mid;
  }
  return lo < n_funcs && starts[lo] <= a ? lo : n_funcs;
}

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb* tb) {
  for (size_t i = 0; i < qemu_plugin_tb_n_insns(tb); i++) {
    struct qemu_plugin_insn* insn = qemu_plugin_tb_get_insn(tb, i);
    const uint64_t a = qemu_plugin_insn_vaddr(insn);
    /* one add per instruction, not per block: exact when a block is left early (faults) */
    qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &count, 1);
    if (fcount)
      qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64,
                                                 &fcount[function_of(a)], 1);
    if (a == mark)
      qemu_plugin_register_vcpu_insn_exec_cb(insn, on_mark, QEMU_PLUGIN_CB_NO_REGS, NULL);
  }
}

static int read_funcs(const char* path) {
  FILE* f = fopen(path, "r");
  if (!f) return -1;
  size_t cap = 0;
  unsigned long long s, e;
  while (fscanf(f, "%llx %llx", &s, &e) == 2) {
    if (n_funcs == cap) {
      cap = cap ? 2 * cap : 256;
      starts = realloc(starts, cap * sizeof *starts);
      ends = realloc(ends, cap * sizeof *ends);
      if (!starts || !ends) return -1;
    }
    starts[n_funcs] = s;
    ends[n_funcs++] = e;
  }
  fclose(f);
  fcount = calloc(n_funcs + 1, sizeof *fcount);
  line = malloc(32 * (n_funcs + 2));
  return fcount && line ? 0 : -1;
}

__attribute__((visibility("default"))) int qemu_plugin_install(qemu_plugin_id_t id,
                                                               const qemu_info_t* info,
                                                               int argc, char** argv) {
  for (int i = 0; i < argc; i++) {
    if (!strncmp(argv[i], "mark=", 5)) mark = strtoull(argv[i] + 5, NULL, 0) & ~1ull;
    if (!strncmp(argv[i], "funcs=", 6) && read_funcs(argv[i] + 6)) return -1;
  }
  qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
  return 0;
}

/* Runs an onboard step (quadcbf_cbf_step, …) over recorded sequences of its input, in
 * order, through one state: what a flight controller does each control period.
 *
 * Built with -include <glue header> (harness/embedded.py writes it): the step's header,
 * the types step_state, step_in and step_out, step_init(s), step_set_param(s, i, v) and
 * step_call(in, out, s), and the leaf tables: every scalar of step_in (in_leaves) and of
 * what is written per step (out_leaves: step_out's, then the state's counters), each by
 * its offset, size and kind on this target, in the order the host's cffi gives them.
 *
 * in.bin is a series of records, each two doubles {type, n} and n doubles:
 *   type 0, a step: runs {first leaf, count, count values} that change step_in from the
 *           record before (the first from all zeros); then the step is called, between
 *           two calls of quadcbf_mark() (the instruction-counting plugin counts between
 *           them), and its out leaves are written to out.bin as doubles;
 *   type 1, init: step_init(&state), the state anew (the start of a sequence);
 *   type 2, parameters: pairs {index, value} set by step_set_param, each refused one an
 *           error.
 * At the end stats.bin gets the stack's high-water mark, the QP workspace's size, and
 * sizeof step_state, step_in and step_out on this target. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "target.h"

void quadcbf_qp_stats(size_t* workspace_bytes, size_t* refused)
    __attribute__((weak)); /* linked only with the QP solver */

static step_state state; /* the step's memory: .bss */
/* The caller's memory (the input and output structs, the records): kept out of the
 * figures. */
__attribute__((section(".harness"))) static step_in in;
__attribute__((section(".harness"))) static step_out out;
__attribute__((section(".harness"))) static double record[2 + 2 * IN_LEAVES + 2];
__attribute__((section(".harness"))) static double written[OUT_LEAVES];

__attribute__((noinline)) void quadcbf_mark(void) { __asm__ volatile(""); }

static size_t qp_workspace(void) {
  size_t bytes = 0, refused = 0;
  if (quadcbf_qp_stats) quadcbf_qp_stats(&bytes, &refused);
  return refused ? (size_t)-1 : bytes;
}

static void put(const leaf* l, double v) {
  char* p = (char*)&in + l->offset;
  if (l->kind == LEAF_REAL) {
    memcpy(p, &v, sizeof v);
  } else if (l->size == 1) {
    if (l->kind == LEAF_SIGNED) *(int8_t*)p = (int8_t)v; else *(uint8_t*)p = (uint8_t)v;
  } else if (l->size == 2) {
    if (l->kind == LEAF_SIGNED) *(int16_t*)p = (int16_t)v; else *(uint16_t*)p = (uint16_t)v;
  } else if (l->kind == LEAF_SIGNED) {
    *(int32_t*)p = (int32_t)v;
  } else {
    *(uint32_t*)p = (uint32_t)v;
  }
}

static double get(const leaf* l) {
  const char* p = (l->base ? (const char*)&state : (const char*)&out) + l->offset;
  double v;
  if (l->kind == LEAF_REAL) {
    memcpy(&v, p, sizeof v);
    return v;
  }
  /* each branch its own conversion: a conditional of int32_t and uint32_t is unsigned */
  if (l->kind == LEAF_SIGNED) {
    if (l->size == 1) return (double)*(const int8_t*)p;
    if (l->size == 2) return (double)*(const int16_t*)p;
    return (double)*(const int32_t*)p;
  }
  if (l->size == 1) return (double)*(const uint8_t*)p;
  if (l->size == 2) return (double)*(const uint16_t*)p;
  return (double)*(const uint32_t*)p;
}

/* Applies a step record's runs to `in`; -1 if one is malformed. */
static int apply(const double* r, int n) {
  for (int k = 0; k < n;) {
    if (n - k < 2) return -1;
    const int first = (int)r[k], count = (int)r[k + 1];
    k += 2;
    if (first < 0 || count < 0 || first + count > IN_LEAVES || n - k < count) return -1;
    for (int i = 0; i < count; i++) put(&in_leaves[first + i], r[k++]);
  }
  return 0;
}

int main(void) {
  stack_paint();
  int fin = sh_open("in.bin", 1), fout = sh_open("out.bin", 5);
  if (fin < 0 || fout < 0) return EXIT_IO;
  int left = sh_flen(fin);
  while (left > 0) {
    if (left < (int)(2 * sizeof(double)) || sh_read(fin, record, 2 * sizeof(double)))
      return EXIT_IO;
    const int type = (int)record[0], n = (int)record[1];
    left -= 2 * (int)sizeof(double) + n * (int)sizeof(double);
    if (n < 0 || n > (int)(sizeof record / sizeof *record) - 2 || left < 0 ||
        (n && sh_read(fin, record + 2, (unsigned)n * sizeof(double))))
      return EXIT_IO;
    if (type == 1) {
      if (step_init(&state)) return EXIT_STATUS;
    } else if (type == 2) {
      for (int k = 0; k + 1 < n; k += 2)
        if (step_set_param(&state, (int)record[2 + k], record[3 + k])) return EXIT_STATUS;
    } else {
      if (type != 0 || apply(record + 2, n)) return EXIT_IO;
      quadcbf_mark();
      step_call(&in, &out, &state);
      quadcbf_mark();
      if (qp_workspace() == (size_t)-1) return EXIT_QP;
      if (stack_overflowed()) return EXIT_STACK;
      for (int i = 0; i < OUT_LEAVES; i++) written[i] = get(&out_leaves[i]);
      if (sh_write(fout, written, sizeof written)) return EXIT_IO;
    }
  }
  unsigned stats[5] = {stack_used_bytes(), (unsigned)qp_workspace(), sizeof(step_state),
                       sizeof(step_in), sizeof(step_out)};
  int fstats = sh_open("stats.bin", 5);
  if (fstats < 0 || sh_write(fstats, stats, sizeof stats)) return EXIT_IO;
  sh_close(fstats);
  sh_close(fout);
  sh_close(fin);
  return EXIT_OK;
}

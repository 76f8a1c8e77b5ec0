/* Runs one generated function on every sample of in.bin (rows of its inputs' doubles, in
 * argument order), writing each call's outputs to out.bin and, at the end, the stack's
 * high-water mark and the QP workspace's size to stats.bin. quadcbf_mark() runs just
 * before and just after each call: the instruction-counting plugin counts between them.
 * Built with -DQUADCBF_FN=<function> -include <its header>, and its dense arguments' and
 * results' sizes: -DQUADCBF_IN_SIZES={6,6,…} -DQUADCBF_N_IN=<their sum>, and the same for
 * OUT. */
#include <stddef.h>
#include "target.h"

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define FN(suffix) CAT(QUADCBF_FN, suffix)

void quadcbf_qp_stats(size_t* workspace_bytes, size_t* refused)
    __attribute__((weak));  /* linked only with the QP solver */

/* The controller's work memory, as a caller provides it. */
static const casadi_real* arg[FN(_SZ_ARG) + 1];
static casadi_real* res[FN(_SZ_RES) + 1];
static casadi_int iw[FN(_SZ_IW) + 1];
static casadi_real w[FN(_SZ_W) + 1];
/* The sample being run and its results: the caller's memory, kept out of the figures. */
__attribute__((section(".harness"))) static casadi_real in[QUADCBF_N_IN], out[QUADCBF_N_OUT];
static const int in_sizes[] = QUADCBF_IN_SIZES, out_sizes[] = QUADCBF_OUT_SIZES;

__attribute__((noinline)) void quadcbf_mark(void) { __asm__ volatile(""); }

/* The QP workspace's size in bytes (0 without a QP solver); (size_t)-1 once a QP did not
 * fit it. */
static size_t qp_workspace(void) {
  size_t bytes = 0, refused = 0;
  if (quadcbf_qp_stats) quadcbf_qp_stats(&bytes, &refused);
  return refused ? (size_t)-1 : bytes;
}

int main(void) {
  stack_paint();
  for (int i = 0, k = 0; i < (int)(sizeof in_sizes / sizeof *in_sizes); k += in_sizes[i++])
    arg[i] = in + k;
  for (int i = 0, k = 0; i < (int)(sizeof out_sizes / sizeof *out_sizes); k += out_sizes[i++])
    res[i] = out + k;
  int fin = sh_open("in.bin", 1), fout = sh_open("out.bin", 5);
  if (fin < 0 || fout < 0) return EXIT_IO;
  int samples = sh_flen(fin) / (int)sizeof in;
  for (int s = 0; s < samples; s++) {
    if (sh_read(fin, in, sizeof in)) return EXIT_IO;
    quadcbf_mark();
    int status = QUADCBF_FN(arg, res, iw, w, 0);
    quadcbf_mark();
    if (status) return EXIT_STATUS;
    if (qp_workspace() == (size_t)-1) return EXIT_QP;
    if (stack_overflowed()) return EXIT_STACK;
    if (sh_write(fout, out, sizeof out)) return EXIT_IO;
  }
  unsigned stats[2] = {stack_used_bytes(), (unsigned)qp_workspace()};
  int fstats = sh_open("stats.bin", 5);
  if (fstats < 0 || sh_write(fstats, stats, sizeof stats)) return EXIT_IO;
  sh_close(fstats);
  sh_close(fout);
  sh_close(fin);
  return EXIT_OK;
}

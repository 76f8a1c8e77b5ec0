/* Runs the MPCs' onboard step (quadcbf_mpc_step.h) on every sample of in.bin (one
 * quadcbf_mpc_in each, in flight order: the step's state carries from one to the next),
 * writing each step's outcome to out.bin as doubles (u, status, solver status, iterations,
 * fallback, cost, slack, limit slack, restart, detour points moved, the NLP's reference:
 * harness/embedded.py, STEP_RECORD)
 * and, at the end, the stack's high-water mark and the QP workspace's size to stats.bin.
 * quadcbf_mark() runs just before and just after each step. Built with
 * -DQUADCBF_MODEL=<model constant> and -DQUADCBF_MODE=<0 SQP, 1 RTI>. */
#include <stddef.h>
#include "quadcbf_mpc_step.h"
#include "target.h"

void quadcbf_qp_stats(size_t* workspace_bytes, size_t* refused)
    __attribute__((weak)); /* csrc/qp_daqp.c */

#define N_HEAD 11
#define N_OUT (N_HEAD + 3 * QUADCBF_MPC_HORIZON_MAX)

/* The step's state: the flight controller's memory for it. */
static quadcbf_mpc_state state;
/* Its input and output: the caller's (the navigator's obstacle list, the setpoints), and
 * the driver's record: kept out of the figures. */
__attribute__((section(".harness"))) static quadcbf_mpc_in in;
__attribute__((section(".harness"))) static quadcbf_mpc_out out;
__attribute__((section(".harness"))) static double record[N_OUT];

__attribute__((noinline)) void quadcbf_mark(void) { __asm__ volatile(""); }

static size_t qp_workspace(void) {
  size_t bytes = 0, refused = 0;
  if (quadcbf_qp_stats) quadcbf_qp_stats(&bytes, &refused);
  return refused ? (size_t)-1 : bytes;
}

int main(void) {
  stack_paint();
  if (quadcbf_mpc_init(&state, &QUADCBF_MODEL, (quadcbf_mpc_mode)QUADCBF_MODE)) return EXIT_IO;
  int fin = sh_open("in.bin", 1), fout = sh_open("out.bin", 5);
  if (fin < 0 || fout < 0) return EXIT_IO;
  int samples = sh_flen(fin) / (int)sizeof in;
  for (int s = 0; s < samples; s++) {
    if (sh_read(fin, &in, sizeof in)) return EXIT_IO;
    quadcbf_mark();
    quadcbf_step_status status = quadcbf_mpc_step(&in, &out, &state);
    quadcbf_mark();
    if (qp_workspace() == (size_t)-1) return EXIT_QP;
    if (stack_overflowed()) return EXIT_STACK;
    const double head[N_HEAD] = {out.u[0],  out.u[1],        status,   out.solver_status,
                                 out.iterations, out.fallback, out.cost, out.slack,
                                 out.limit_slack, out.restart,  out.detour_moved};
    for (int k = 0; k < N_HEAD; k++) record[k] = head[k];
    for (int k = 0; k < 3 * QUADCBF_MPC_HORIZON_MAX; k++) record[N_HEAD + k] = out.ref[k];
    if (sh_write(fout, record, sizeof record)) return EXIT_IO;
  }
  unsigned stats[2] = {stack_used_bytes(), (unsigned)qp_workspace()};
  int fstats = sh_open("stats.bin", 5);
  if (fstats < 0 || sh_write(fstats, stats, sizeof stats)) return EXIT_IO;
  sh_close(fstats);
  sh_close(fout);
  sh_close(fin);
  return EXIT_OK;
}

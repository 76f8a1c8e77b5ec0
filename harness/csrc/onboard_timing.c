#include "onboard_timing.h"

#include <stdlib.h>
#include <string.h>

#include "timing.h"

static int by_value(const void* a, const void* b) {
  const double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

int quadcbf_time_cbf_steps(const quadcbf_cbf_model* model, const int* param_index,
                           const double* param_value, int n_params, const quadcbf_cbf_in* ins,
                           int n, int passes, double* step_ns, double* filter_ns,
                           double* timer_ns) {
  static quadcbf_cbf_state s;   /* 11 KB: off the stack */
  static quadcbf_cbf_in in;     /* 4 KB, the caller's, filled each step */
  static quadcbf_cbf_out out, alone;
  static double work[QUADCBF_CBF_SZ_W_MAX];
  double ticks[101];
  for (int k = 0; k < 101; k++) {
    const double t0 = quadcbf_now_ns();
    ticks[k] = quadcbf_now_ns() - t0;
  }
  qsort(ticks, 101, sizeof *ticks, by_value);
  *timer_ns = ticks[50];
  for (int p = 0; p < passes; p++) {
    quadcbf_cbf_init(&s, model);
    for (int k = 0; k < n_params; k++)
      if (quadcbf_cbf_set_param(&s, param_index[k], param_value[k]) != QUADCBF_PARAM_OK)
        return -1;
    for (int i = 0; i < n; i++) {
      memcpy(&in, &ins[i], sizeof in);
      const double t0 = quadcbf_now_ns();
      const quadcbf_step_status status = quadcbf_cbf_step(&in, &out, &s);
      const double t1 = quadcbf_now_ns();
      if (status != QUADCBF_STEP_OK) return 1 + i;
      const double* arg[4] = {in.x, out.ref_flown, s.rows, s.p};
      double* res[9] = {alone.setpoint, alone.u, alone.acc, alone.acc_safe,
                        alone.acc_nominal, &alone.h1, &alone.active, &alone.closest_m,
                        &alone.dropped};
      const double t2 = quadcbf_now_ns();
      model->call(arg, res, 0, work, 0);
      const double t3 = quadcbf_now_ns();
      step_ns[(long)p * n + i] = t1 - t0;
      filter_ns[(long)p * n + i] = t3 - t2;
    }
  }
  return 0;
}

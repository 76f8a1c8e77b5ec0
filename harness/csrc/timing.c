#define _POSIX_C_SOURCE 199309L
#include <time.h>
#include "timing.h"

double quadcbf_now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

int quadcbf_time_calls(quadcbf_casadi_fn f, int n_in, const double** argv, int n_samples,
                       int repeat, const double** arg, double** res, int* iw, double* w,
                       double* ns) {
  int s, r, i, status = 0;
  for (s = 0; s < n_samples; ++s) {
    const double** in = argv + (long)s * n_in;
    double t0 = quadcbf_now_ns();
    for (r = 0; r < repeat; ++r) {
      for (i = 0; i < n_in; ++i) arg[i] = in[i];
      status |= f(arg, res, iw, w, 0);
    }
    ns[s] = (quadcbf_now_ns() - t0) / repeat;
  }
  return status;
}

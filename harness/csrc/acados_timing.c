#define _POSIX_C_SOURCE 199309L
#include <time.h>
#include "acados_timing.h"

/* acados' C API (acados_c/ocp_nlp_interface.h), declared on opaque pointers so that this
 * file builds without acados' headers; the worker loads libacados globally first. */
void ocp_nlp_out_set(void* config, void* dims, void* out, int stage, const char* field,
                     void* value);
void ocp_nlp_out_get(void* config, void* dims, void* out, int stage, const char* field,
                     void* value);
int ocp_nlp_constraints_model_set(void* config, void* dims, void* in, int stage,
                                  const char* field, void* value);

static double now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

/* One step's inputs into the solver: the stage-0 bounds, every stage's parameters and
 * initial guess, zero soft-constraint slacks. */
static void set_inputs(const quadcbf_acados* a, const quadcbf_acados_samples* in, int s,
                       double* zeros) {
  int k;
  ocp_nlp_constraints_model_set(a->config, a->dims, a->in, 0, "lbx",
                                (void*)(in->lbx0 + (long)s * a->nbx0));
  ocp_nlp_constraints_model_set(a->config, a->dims, a->in, 0, "ubx",
                                (void*)(in->ubx0 + (long)s * a->nbx0));
  for (k = 0; k <= a->N; ++k) {
    a->update_params(a->capsule, k, (double*)(in->p + ((long)s * (a->N + 1) + k) * a->np),
                     a->np);
    ocp_nlp_out_set(a->config, a->dims, a->out, k, "x",
                    (void*)(in->x + ((long)s * (a->N + 1) + k) * a->nx));
    if (k < a->N) {
      ocp_nlp_out_set(a->config, a->dims, a->out, k, "u",
                      (void*)(in->u + ((long)s * a->N + k) * a->nu));
      if (a->ns) {
        ocp_nlp_out_set(a->config, a->dims, a->out, k, "sl", zeros);
        ocp_nlp_out_set(a->config, a->dims, a->out, k, "su", zeros);
      }
    }
  }
}

void quadcbf_acados_time(const quadcbf_acados* a, const quadcbf_acados_samples* in,
                         int repeat, double* zeros, double* solve_ns, double* set_ns,
                         double* u0, int* status) {
  int s, r;
  for (s = 0; s < in->n; ++s) {
    double solve = -1, set = 0;
    for (r = 0; r < repeat; ++r) {
      double t0 = now_ns(), t1, t;
      set_inputs(a, in, s, zeros);
      t1 = now_ns();
      status[s] = a->solve(a->capsule);
      t = now_ns() - t1;
      if (solve < 0 || t < solve) solve = t;
      set += t1 - t0;
    }
    solve_ns[s] = solve;
    set_ns[s] = set / repeat;
    ocp_nlp_out_get(a->config, a->dims, a->out, 0, "u", u0 + (long)s * a->nu);
  }
}

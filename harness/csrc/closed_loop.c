#include "closed_loop.h"

#include <string.h>

#include "timing.h"

int quadcbf_fly_cbf(quadcbf_cbf_state* s, quadcbf_generated_fn advance, const double* phi,
                    const double** arg, double** res, int* iw, double* w, int periods,
                    const double* t_s, const double* refs, int ref_stride,
                    const double* windows, const quadcbf_obstacle* obstacles,
                    int n_obstacles, int obstacle_stride, double* states,
                    quadcbf_cbf_out* outs, double* ns) {
  const quadcbf_cbf_model* m = s->model;
  const size_t window = sizeof(double) * 3 * (size_t)m->detour_horizon * 2;
  static quadcbf_cbf_in in; /* 4 KB: off the stack */
  in.n_obstacles = n_obstacles;
  for (int i = 0; i < periods; i++) {
    double* x = states + (size_t)i * (size_t)m->n_x;
    in.t_s = t_s[i];
    memcpy(in.x, x, sizeof(double) * (size_t)m->n_x);
    memcpy(in.ref, refs + (size_t)i * (size_t)ref_stride, sizeof(double) * (size_t)m->n_ref);
    if (i == 0 || obstacle_stride)
      memcpy(in.obstacles, obstacles + (size_t)i * (size_t)obstacle_stride,
             sizeof(quadcbf_obstacle) * (size_t)n_obstacles);
    if (quadcbf_cbf_window_due(s, in.t_s))
      memcpy(in.ref_window,
             (const char*)windows + (size_t)quadcbf_cbf_detour_period(m, in.t_s) * window,
             window);
    const double t0 = quadcbf_now_ns();
    const quadcbf_step_status status = quadcbf_cbf_step(&in, &outs[i], s);
    ns[i] = quadcbf_now_ns() - t0;
    if (status != QUADCBF_STEP_OK) return i;
    arg[0] = x;
    arg[1] = outs[i].setpoint;
    arg[2] = phi;
    res[0] = x + m->n_x;
    if (advance(arg, res, iw, w, 0) != 0) return i;
  }
  return periods;
}

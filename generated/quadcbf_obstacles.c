/* Input checks and the obstacle ranking shared by the onboard steps (quadcbf_onboard.h). */
#include <math.h>
#include <string.h>

#include "quadcbf_onboard.h"

quadcbf_param_status quadcbf_param_check(const quadcbf_param_rules* rules, int index,
                                         double value) {
  if (index < 0 || index >= rules->count) return QUADCBF_PARAM_UNKNOWN;
  if (!isfinite(value)) return QUADCBF_PARAM_NOT_FINITE;
  const unsigned char flags = rules->flags[index];
  if ((flags & QUADCBF_PARAM_SWITCH) && value != 0.0 && value != 1.0)
    return QUADCBF_PARAM_NOT_SWITCH;
  const double low = rules->low[index];
  const int below = (flags & QUADCBF_PARAM_OPEN_LOW) ? value <= low : value < low;
  return below || value > rules->high[index] ? QUADCBF_PARAM_OUT_OF_RANGE : QUADCBF_PARAM_OK;
}

int quadcbf_all_finite(const double* v, int n) {
  for (int i = 0; i < n; i++)
    if (!isfinite(v[i])) return 0;
  return 1;
}

quadcbf_step_status quadcbf_obstacles_check(const quadcbf_obstacle* obstacles, int n) {
  if (n < 0 || n > QUADCBF_OBSTACLES_MAX) return QUADCBF_STEP_REFUSED_OBSTACLES;
  for (int i = 0; i < n; i++) {
    const quadcbf_obstacle* o = &obstacles[i];
    if (!quadcbf_all_finite(o->position_m, 3) || !quadcbf_all_finite(o->velocity_m_s, 3) ||
        !quadcbf_all_finite(o->acceleration_m_s2, 3) || !isfinite(o->radius_m) || o->radius_m < 0.0)
      return QUADCBF_STEP_REFUSED_OBSTACLES;
  }
  return QUADCBF_STEP_OK;
}

/* Least clearance [m] (centre distance − radius) of obstacle o over [0, horizon_s], vehicle
 * and obstacle held at their present velocities. */
static double closest_approach(int dim, const double* p, const double* v,
                               const quadcbf_obstacle* o, double horizon_s) {
  double d[3], w[3], dw = 0.0, ww = 0.0;
  for (int k = 0; k < dim; k++) {
    d[k] = o->position_m[k] - p[k];
    w[k] = o->velocity_m_s[k] - v[k];
    dw += d[k] * w[k];
    ww += w[k] * w[k];
  }
  double tau = -dw / (ww > 0.0 ? ww : 1.0);
  tau = tau < 0.0 ? 0.0 : tau > horizon_s ? horizon_s : tau;
  double dist2 = 0.0;
  for (int k = 0; k < dim; k++) {
    const double e = d[k] + tau * w[k];
    dist2 += e * e;
  }
  return sqrt(dist2) - o->radius_m;
}

static void write_row(int dim, const quadcbf_obstacle* o, double* row) {
  for (int k = 0; k < dim; k++) {
    row[k] = o->position_m[k];
    row[dim + k] = o->velocity_m_s[k];
    row[2 * dim + k] = o->acceleration_m_s2[k];
  }
  row[3 * dim] = o->radius_m;
  row[3 * dim + 1] = 1.0; /* active */
}

void quadcbf_rank_obstacles(int dim, const double* p, const double* v,
                            const quadcbf_obstacle* obstacles, int n, int slots,
                            double horizon_s, double* rows, int* slot_of) {
  const int width = 3 * dim + 2;
  unsigned char chosen[QUADCBF_OBSTACLES_MAX] = {0};
  if (n <= slots) {
    for (int i = 0; i < n; i++) chosen[i] = 1;
  } else {
    double near[QUADCBF_OBSTACLES_MAX];
    for (int i = 0; i < n; i++) near[i] = closest_approach(dim, p, v, &obstacles[i], horizon_s);
    for (int k = 0; k < slots; k++) { /* the least not yet chosen; ties: the lower index */
      int best = -1;
      for (int i = 0; i < n; i++)
        if (!chosen[i] && (best < 0 || near[i] < near[best])) best = i;
      chosen[best] = 1;
    }
  }
  memset(rows, 0, sizeof(double) * (size_t)(slots * width));
  int k = 0;
  for (int i = 0; i < n && k < slots; i++)
    if (chosen[i]) {
      write_row(dim, &obstacles[i], rows + k * width);
      slot_of[k++] = i;
    }
  for (; k < slots; k++) slot_of[k] = -1;
}

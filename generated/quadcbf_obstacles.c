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
  /* v·0 is ±0 for a finite v, NaN for ±∞ and NaN: their sum is NaN if any is not finite */
  double sum = 0.0;
  for (int i = 0; i < n; i++) sum += v[i] * 0.0;
  return sum == 0.0;
}

quadcbf_step_status quadcbf_obstacles_check(const quadcbf_obstacle* obstacles, int n) {
  if (n < 0 || n > QUADCBF_OBSTACLES_MAX) return QUADCBF_STEP_REFUSED_OBSTACLES;
  for (int i = 0; i < n; i++) {
    const quadcbf_obstacle* o = &obstacles[i];
    double sum = o->radius_m * 0.0; /* NaN if a field is not finite: quadcbf_all_finite */
    for (int k = 0; k < 3; k++)
      sum += o->position_m[k] * 0.0 + o->velocity_m_s[k] * 0.0 + o->acceleration_m_s2[k] * 0.0;
    if (!(sum == 0.0) || o->radius_m < 0.0) return QUADCBF_STEP_REFUSED_OBSTACLES;
  }
  return QUADCBF_STEP_OK;
}

/* The squared least centre distance [m²] of obstacle o over [0, horizon_s], vehicle and
 * obstacle held at their present velocities (dim 2 or 3, written out: the sums in axis
 * order); its clearance is √ of it − radius. */
static double closest_approach(int dim, const double* p, const double* v,
                               const quadcbf_obstacle* o, double horizon_s) {
  const double d0 = o->position_m[0] - p[0], d1 = o->position_m[1] - p[1];
  const double w0 = o->velocity_m_s[0] - v[0], w1 = o->velocity_m_s[1] - v[1];
  double dw = d0 * w0 + d1 * w1, ww = w0 * w0 + w1 * w1, d2 = 0.0, w2 = 0.0;
  if (dim == 3) {
    d2 = o->position_m[2] - p[2];
    w2 = o->velocity_m_s[2] - v[2];
    dw += d2 * w2;
    ww += w2 * w2;
  }
  /* −dw / ww clamped to [0, horizon_s]; not divided where it clamps to 0 (dw ≥ 0: the
   * same distance, tau·w being ±0) */
  double tau = 0.0;
  if (dw < 0.0) {
    tau = -dw / (ww > 0.0 ? ww : 1.0);
    tau = tau > horizon_s ? horizon_s : tau;
  }
  const double e0 = d0 + tau * w0, e1 = d1 + tau * w1;
  double dist2 = e0 * e0 + e1 * e1;
  if (dim == 3) {
    const double e2 = d2 + tau * w2;
    dist2 += e2 * e2;
  }
  return dist2;
}

/* Whether closest_approach's clearance √dist2 − radius is surely not below `than`:
 * decided without the root where it is, with room for rounding (1e-9 relative). */
static int surely_not_below(double dist2, double radius, double than) {
  const double at = than + radius; /* √dist2 ≥ 0 > at − radius: the clearance is ≥ than */
  return at <= 0.0 || dist2 > at * at * (1.0 + 1e-9);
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
    /* the `slots` least by (closest approach, index), in one pass: top[] holds those of
     * the obstacles so far, in that order */
    double top_near[QUADCBF_OBSTACLES_MAX];
    int top[QUADCBF_OBSTACLES_MAX], kept = 0;
    for (int i = 0; i < n; i++) {
      const double dist2 = closest_approach(dim, p, v, &obstacles[i], horizon_s);
      if (kept == slots && surely_not_below(dist2, obstacles[i].radius_m, top_near[slots - 1]))
        continue;
      const double near = sqrt(dist2) - obstacles[i].radius_m;
      if (kept == slots && !(near < top_near[slots - 1])) continue; /* ties: the lower index */
      int k = kept < slots ? kept++ : slots - 1;
      for (; k > 0 && near < top_near[k - 1]; k--) {
        top_near[k] = top_near[k - 1];
        top[k] = top[k - 1];
      }
      top_near[k] = near;
      top[k] = i;
    }
    for (int k = 0; k < slots; k++) chosen[top[k]] = 1;
  }
  int k = 0;
  for (int i = 0; i < n && k < slots; i++)
    if (chosen[i]) {
      write_row(dim, &obstacles[i], rows + k * width); /* every field of the row */
      slot_of[k++] = i;
    }
  memset(rows + k * width, 0, sizeof(double) * (size_t)((slots - k) * width));
  for (; k < slots; k++) slot_of[k] = -1;
}

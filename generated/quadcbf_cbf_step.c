/* The closed form's onboard step (quadcbf_onboard.h): input checks, the obstacle ranking,
 * the held reference, then the generated filter (eqs. 5, 11–15). */
#include <math.h>
#include <string.h>

#include "quadcbf_cbf_step.h"

static const double PI = 3.14159265358979323846;

void quadcbf_cbf_init(quadcbf_cbf_state* s, const quadcbf_cbf_model* model) {
  memset(s, 0, sizeof *s);
  s->model = model;
  memcpy(s->p, model->params.defaults, sizeof(double) * (size_t)model->params.count);
}

quadcbf_param_status quadcbf_cbf_set_param(quadcbf_cbf_state* s, int index, double value) {
  const quadcbf_param_status status = quadcbf_param_check(&s->model->params, index, value);
  if (status == QUADCBF_PARAM_OK) {
    s->p[index] = value;
    s->hold_valid = 0; /* the keep-outs may have changed */
  }
  return status;
}

/* Semi-axes [m] of obstacle o's rest keep-out dᵀM_i d = δ grown by margin_m:
 * a√δ + s (r + r_vehicle) + margin (codegen/cbf.py: inflated_axes). */
static void keep_out_axes(const quadcbf_cbf_model* m, const double* p,
                          const quadcbf_obstacle* o, double margin_m, double* axes) {
  const double rho = p[m->i_radius_scale] * (o->radius_m + p[m->i_r_vehicle]);
  const double root_delta = sqrt(p[m->i_delta]);
  for (int k = 0; k < m->dim; k++) axes[k] = p[m->i_axes[k]] * root_delta + rho + margin_m;
}

/* Σ ((e − c) / a)²: below 1 inside the keep-out of centre c and semi-axes a. */
static double level(int dim, const double* e, const double* c, const double* a) {
  double sum = 0.0;
  for (int k = 0; k < dim; k++) {
    const double u = (e[k] - c[k]) / a[k];
    sum += u * u;
  }
  return sum;
}

static int is_static(int dim, const quadcbf_obstacle* o) {
  for (int k = 0; k < dim; k++)
    if (o->velocity_m_s[k] != 0.0 || o->acceleration_m_s2[k] != 0.0) return 0;
  return 1;
}

/* The boundary samples of a keep-out: 2D, `count` angles 2πk/count; 3D, a Fibonacci sphere
 * of `count` points (z = 1 − (2k + 1)/count, azimuth π(1 + √5)(k + ½)). The angle is
 * advanced by rotation, so a sample costs a few multiplications, not a cos and a sin. */
typedef struct {
  int dim, count, k;
  double c, s, step_c, step_s;
} samples;

static void samples_start(samples* it, int dim, int count) {
  const double step = dim == 2 ? 2.0 * PI / count : PI * (1.0 + sqrt(5.0));
  const double first = dim == 2 ? 0.0 : 0.5 * step;
  it->dim = dim;
  it->count = count;
  it->k = 0;
  it->c = cos(first);
  it->s = sin(first);
  it->step_c = cos(step);
  it->step_s = sin(step);
}

/* The next unit-sphere (circle) direction into u; 0 when all have been given. */
static int samples_next(samples* it, double* u) {
  if (it->k >= it->count) return 0;
  if (it->dim == 2) {
    u[0] = it->c;
    u[1] = it->s;
  } else {
    const double z = 1.0 - (2.0 * it->k + 1.0) / it->count;
    const double rho = sqrt(1.0 - z * z);
    u[0] = rho * it->c;
    u[1] = rho * it->s;
    u[2] = z;
  }
  const double c = it->c * it->step_c - it->s * it->step_s;
  it->s = it->s * it->step_c + it->c * it->step_s;
  it->c = c;
  it->k++;
  return 1;
}

/* The nearest sampled point q to `end` that lies outside every keep-out (centres c,
 * semi-axes a; n of them) and in the half-space through `end` facing `toward`; 0 if no
 * sample is. Keep-outs are searched by a lower bound of their distance, ‖end − c‖ − max a,
 * nearest first, until the bound passes the best point found; a sample is tested only
 * against the keep-outs whose bounding boxes overlap its own keep-out's. Work: at most
 * n · count samples, each against at most n − 1 keep-outs. */
static int nearest_outside(int dim, int count, const double* end, const double* toward,
                           const double (*c)[3], const double (*a)[3], int n, double* q) {
  double bound[QUADCBF_OBSTACLES_MAX];
  unsigned char searched[QUADCBF_OBSTACLES_MAX] = {0};
  for (int j = 0; j < n; j++) {
    double d2 = 0.0, a_max = 0.0;
    for (int k = 0; k < dim; k++) {
      d2 += (end[k] - c[j][k]) * (end[k] - c[j][k]);
      a_max = a[j][k] > a_max ? a[j][k] : a_max;
    }
    bound[j] = sqrt(d2) - a_max;
  }
  double best2 = INFINITY;
  int found = 0;
  for (int round = 0; round < n; round++) {
    int j = -1;
    for (int i = 0; i < n; i++)
      if (!searched[i] && (j < 0 || bound[i] < bound[j])) j = i;
    if (bound[j] > 0.0 && bound[j] * bound[j] >= best2) break;
    searched[j] = 1;
    int near[QUADCBF_OBSTACLES_MAX], n_near = 0;
    for (int i = 0; i < n; i++) {
      int overlap = i != j;
      for (int k = 0; k < dim && overlap; k++)
        overlap = fabs(c[i][k] - c[j][k]) < a[i][k] + a[j][k];
      if (overlap) near[n_near++] = i;
    }
    samples it;
    double u[3], e[3];
    samples_start(&it, dim, count);
    while (samples_next(&it, u)) {
      double d2 = 0.0, facing = 0.0;
      for (int k = 0; k < dim; k++) {
        e[k] = c[j][k] + a[j][k] * u[k];
        d2 += (e[k] - end[k]) * (e[k] - end[k]);
        facing += (e[k] - end[k]) * toward[k];
      }
      if (d2 >= best2 || facing < 0.0) continue;
      int outside = 1;
      for (int t = 0; t < n_near && outside; t++)
        outside = level(dim, e, c[near[t]], a[near[t]]) >= 1.0;
      if (outside) {
        best2 = d2;
        memcpy(q, e, sizeof(double) * (size_t)dim);
        found = 1;
      }
    }
  }
  return found;
}

/* Where a held reference at `end` is flown (into s->hold_point) and how: outside every
 * static keep-out (the rest boundary h1 = δ grown by hold_margin_m) it is flown as it
 * is; inside one, to the nearest point outside every keep-out, moving obstacles' too, on
 * the vehicle's side (nearest_outside). Not in the paper: at a held point it cannot
 * reach, eq. 13 leaves the vehicle on the boundary where eq. 5's pull has no tangential
 * part (docs/deviations.md). */
static quadcbf_ref_kind decide_hold(quadcbf_cbf_state* s, const double* end,
                                    const double* vehicle, const quadcbf_cbf_in* in) {
  const quadcbf_cbf_model* m = s->model;
  const int dim = m->dim, n = in->n_obstacles;
  double c[QUADCBF_OBSTACLES_MAX][3], a[QUADCBF_OBSTACLES_MAX][3];
  int inside = 0;
  for (int i = 0; i < n; i++) {
    memcpy(c[i], in->obstacles[i].position_m, sizeof c[i]);
    keep_out_axes(m, s->p, &in->obstacles[i], m->hold_margin_m, a[i]);
    if (is_static(dim, &in->obstacles[i]) && level(dim, end, c[i], a[i]) < 1.0) inside = 1;
  }
  if (!inside) return QUADCBF_REF_HELD;
  double toward[3];
  for (int k = 0; k < dim; k++) toward[k] = vehicle[k] - end[k];
  return nearest_outside(dim, m->hold_samples, end, toward, (const double(*)[3])c,
                         (const double(*)[3])a, n, s->hold_point)
             ? QUADCBF_REF_HELD_MOVED
             : QUADCBF_REF_HELD_TRAPPED;
}

/* Whether the hold decided last still stands: the same static obstacles (the held
 * position cannot change without ending the hold, nor the parameters without clearing it). */
static int hold_stands(const quadcbf_cbf_state* s, const quadcbf_cbf_in* in) {
  const int dim = s->model->dim;
  if (!s->hold_valid) return 0;
  int k = 0;
  for (int i = 0; i < in->n_obstacles; i++) {
    if (!is_static(dim, &in->obstacles[i])) continue;
    if (k >= s->hold_n_static ||
        memcmp(&in->obstacles[i], &s->hold_static[k], sizeof(quadcbf_obstacle)) != 0)
      return 0;
    k++;
  }
  return k == s->hold_n_static;
}

static void remember_hold(quadcbf_cbf_state* s, const quadcbf_cbf_in* in) {
  int k = 0;
  for (int i = 0; i < in->n_obstacles; i++)
    if (is_static(s->model->dim, &in->obstacles[i])) s->hold_static[k++] = in->obstacles[i];
  s->hold_n_static = k;
  s->hold_valid = 1;
}

/* The reference flown (into out->ref_flown) and how (out->ref_kind): held — Ȯ_d = Ö_d = 0
 * where it was a step before (a quintic waypoint at rest for an instant is not held) —
 * as decide_hold leaves it, decided at the hold's first step and kept while it stands;
 * else as given. */
static void flown_reference(quadcbf_cbf_state* s, const quadcbf_cbf_in* in,
                            quadcbf_cbf_out* out) {
  const quadcbf_cbf_model* m = s->model;
  const int dim = m->dim;
  const double* end = in->ref;
  int at_rest = s->have_last && memcmp(end, s->last_ref, sizeof(double) * (size_t)dim) == 0;
  for (int k = dim; k < m->n_ref && at_rest; k++) at_rest = in->ref[k] == 0.0;
  memcpy(out->ref_flown, in->ref, sizeof(double) * (size_t)m->n_ref);
  out->ref_kind = QUADCBF_REF_AS_GIVEN;
  if (at_rest && m->hold_margin_m >= 0.0) {
    if (!hold_stands(s, in)) {
      double vehicle[3];
      for (int k = 0; k < dim; k++) vehicle[k] = in->x[m->i_position[k]];
      s->hold_kind = decide_hold(s, end, vehicle, in);
      remember_hold(s, in);
      s->counters.holds_decided++;
      s->counters.holds_moved += s->hold_kind == QUADCBF_REF_HELD_MOVED;
      s->counters.holds_trapped += s->hold_kind == QUADCBF_REF_HELD_TRAPPED;
    }
    out->ref_kind = s->hold_kind;
    if (s->hold_kind == QUADCBF_REF_HELD_MOVED)
      memcpy(out->ref_flown, s->hold_point, sizeof(double) * (size_t)dim);
  } else if (at_rest) {
    out->ref_kind = QUADCBF_REF_HELD;
  } else {
    s->hold_valid = 0; /* the next hold is decided afresh */
  }
  memcpy(s->last_ref, end, sizeof(double) * (size_t)dim);
  s->have_last = 1;
}

static quadcbf_step_status refuse(quadcbf_cbf_state* s, quadcbf_cbf_out* out,
                                  quadcbf_step_status status) {
  const quadcbf_cbf_model* m = s->model;
  memset(out, 0, sizeof *out);
  memcpy(out->u, m->u_safe, sizeof(double) * (size_t)m->n_u);
  for (int k = 0; k < m->slots; k++) out->slot_of[k] = -1;
  out->status = status;
  s->counters.refused += status != QUADCBF_STEP_FAILED;
  s->counters.failed += status == QUADCBF_STEP_FAILED;
  return status;
}

quadcbf_step_status quadcbf_cbf_step(const quadcbf_cbf_in* in, quadcbf_cbf_out* out,
                                     quadcbf_cbf_state* s) {
  const quadcbf_cbf_model* m = s->model;
  s->counters.steps++;
  if (!quadcbf_all_finite(in->x, m->n_x)) return refuse(s, out, QUADCBF_STEP_REFUSED_STATE);
  if (!quadcbf_all_finite(in->ref, m->n_ref))
    return refuse(s, out, QUADCBF_STEP_REFUSED_REFERENCE);
  if (quadcbf_obstacles_check(in->obstacles, in->n_obstacles) != QUADCBF_STEP_OK)
    return refuse(s, out, QUADCBF_STEP_REFUSED_OBSTACLES);

  flown_reference(s, in, out);
  double p[3], v[3];
  for (int k = 0; k < m->dim; k++) {
    p[k] = in->x[m->i_position[k]];
    v[k] = in->x[m->i_velocity[k]];
  }
  s->counters.ranked += in->n_obstacles > m->slots;
  quadcbf_rank_obstacles(m->dim, p, v, in->obstacles, in->n_obstacles, m->slots,
                         m->horizon_s, s->rows, out->slot_of);

  const double* arg[4] = {in->x, out->ref_flown, s->rows, s->p};
  double* res[9] = {out->setpoint, out->u,   out->acc,        out->acc_safe, out->acc_nominal,
                    &out->h1,      &out->active, &out->closest_m, &out->dropped};
  if (m->call(arg, res, 0, s->work, 0) != 0 || !quadcbf_all_finite(out->u, m->n_u) ||
      !quadcbf_all_finite(out->setpoint, m->n_setpoint))
    return refuse(s, out, QUADCBF_STEP_FAILED);
  out->status = QUADCBF_STEP_OK;
  return QUADCBF_STEP_OK;
}

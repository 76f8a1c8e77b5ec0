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
  s->window_k = -1;
}

quadcbf_param_status quadcbf_cbf_set_param(quadcbf_cbf_state* s, int index, double value) {
  const quadcbf_param_status status = quadcbf_param_check(&s->model->params, index, value);
  if (status == QUADCBF_PARAM_OK) {
    s->p[index] = value;
    s->hold_valid = 0; /* the keep-outs may have changed: decided again */
    s->window_k = -1;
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

/* Σ ((e − c) / a)²: below 1 inside the keep-out of centre c and semi-axes a (dim 2 or
 * 3; written out, the terms summed in axis order). */
static double level(int dim, const double* e, const double* c, const double* a) {
  const double u0 = (e[0] - c[0]) / a[0], u1 = (e[1] - c[1]) / a[1];
  double sum = u0 * u0 + u1 * u1;
  if (dim == 3) {
    const double u2 = (e[2] - c[2]) / a[2];
    sum += u2 * u2;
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

/* Past the next sample without giving it: the rotation alone, as samples_next does it. */
static void samples_skip(samples* it) {
  const double c = it->c * it->step_c - it->s * it->step_s;
  it->s = it->s * it->step_c + it->c * it->step_s;
  it->c = c;
  it->k++;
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
  samples_skip(it);
  return 1;
}

/* The samples are searched in bands of consecutive ones (2D: an arc; 3D: a ring of
 * latitude), HOLD_GROUP bands to a group, each band or group skipped whole where bounds
 * show that none of its samples can be the answer. The bounds are made conservative by
 * BAND_SLACK (relative) against their own rounding. */
#define HOLD_BANDS 128
#define HOLD_GROUP 4
#define BAND_SLACK 1e-9

typedef struct {
  int k0, k1;          /* its samples: k0 … k1 − 1 */
  double c, s;         /* the rotation at k0 (samples_skip's: the same bits) */
  double reach;        /* 2D: every direction of it within this of direction k0's */
  double z[2], rho[2]; /* 3D: its directions' z, and ρ = √(1 − z²), within [lo, hi] */
} band;

/* The bounds of samples k0 … k1 − 1, the rotation at k0 being (c, s). */
static void band_init(band* b, int dim, int count, int k0, int k1, double c, double s) {
  b->k0 = k0;
  b->k1 = k1;
  b->c = c;
  b->s = s;
  /* the chord to the last direction: ≤ its angle, (k1 − 1 − k0)·2π/count */
  b->reach = (1.0 + BAND_SLACK) * (k1 - 1 - k0) * (2.0 * PI / count) + BAND_SLACK;
  if (dim == 3) {
    const double z_hi = 1.0 - (2.0 * k0 + 1.0) / count;
    const double z_lo = 1.0 - (2.0 * (k1 - 1) + 1.0) / count;
    const double r_a = sqrt(1.0 - z_hi * z_hi), r_b = sqrt(1.0 - z_lo * z_lo);
    b->z[0] = z_lo - BAND_SLACK;
    b->z[1] = z_hi + BAND_SLACK;
    b->rho[0] = (r_a < r_b ? r_a : r_b) - BAND_SLACK;
    b->rho[1] = (z_lo <= 0.0 && z_hi >= 0.0 ? 1.0 : r_a > r_b ? r_a : r_b) + BAND_SLACK;
  }
}

/* Splits the samples of `from` (samples_start's) into at most HOLD_BANDS bands (b) and
 * their groups (g); returns how many bands. */
static int make_bands(const samples* from, band* b, band* g) {
  const int dim = from->dim, count = from->count, per = (count + HOLD_BANDS - 1) / HOLD_BANDS;
  samples it = *from;
  int n = 0;
  while (it.k < count) {
    const int k0 = it.k;
    const double c = it.c, s = it.s;
    while (it.k < count && it.k < k0 + per) samples_skip(&it);
    band_init(&b[n++], dim, count, k0, it.k, c, s);
  }
  for (int i = 0; i < n; i += HOLD_GROUP) {
    const int last = (i + HOLD_GROUP < n ? i + HOLD_GROUP : n) - 1;
    band_init(&g[i / HOLD_GROUP], dim, count, b[i].k0, b[last].k1, b[i].c, b[i].s);
  }
  return n;
}

/* The iterator `from` (samples_start's) at band b's first sample, as samples_next would
 * have left it there. */
static void samples_start_at(samples* it, const samples* from, const band* b) {
  it->dim = from->dim;
  it->count = from->count;
  it->step_c = from->step_c;
  it->step_s = from->step_s;
  it->k = b->k0;
  it->c = b->c;
  it->s = b->s;
}

static double clamp0(double v) { return v > 0.0 ? v : 0.0; }

/* Keep-out j (centre c, semi-axes a) as seen from `end` facing `toward`, for the bounds
 * of its bands: what they share. */
typedef struct {
  double w[3];       /* end − c */
  double wt;         /* w·toward */
  double t_len;      /* ‖toward‖ */
  double a_max, a_min; /* its largest and (3D: across x, y) least semi-axis */
  double w_xy, txy;  /* 3D: ‖(w_x, w_y)‖, ‖(a_x t_x, a_y t_y)‖ */
  double slack;      /* room for the bounds' own rounding */
} seen;

static void see(seen* v, int dim, const double* c, const double* a, const double* end,
                const double* toward, double t_len) {
  double size = 0.0;
  v->wt = 0.0;
  v->a_max = 0.0;
  for (int k = 0; k < dim; k++) {
    v->w[k] = end[k] - c[k];
    size += fabs(v->w[k]) + a[k];
    v->wt += v->w[k] * toward[k];
    v->a_max = a[k] > v->a_max ? a[k] : v->a_max;
  }
  v->t_len = t_len;
  v->slack = BAND_SLACK * size;
  v->a_min = a[0] < a[1] ? a[0] : a[1];
  v->w_xy = sqrt(v->w[0] * v->w[0] + v->w[1] * v->w[1]);
  v->txy = sqrt(a[0] * toward[0] * a[0] * toward[0] + a[1] * toward[1] * a[1] * toward[1]);
}

/* Bounds of band b's samples on keep-out (c, a) seen as v: returns a lower bound of
 * their distance from `end`; *facing an upper bound of their (e − end)·toward; and a
 * ball (centre p, radius *r) holding them. */
static double band_bounds(int dim, const band* b, const double* c, const double* a,
                          const double* toward, const seen* v, double* facing, double* p,
                          double* r) {
  double near;
  if (dim == 2) {
    const double ra = v->a_max * b->reach;
    const double e0 = a[0] * b->c, e1 = a[1] * b->s; /* direction k0's point, from c */
    near = sqrt((e0 - v->w[0]) * (e0 - v->w[0]) + (e1 - v->w[1]) * (e1 - v->w[1])) - ra;
    *facing = e0 * toward[0] + e1 * toward[1] - v->wt + v->t_len * ra;
    p[0] = c[0] + e0;
    p[1] = c[1] + e1;
    *r = ra + v->slack;
  } else {
    const double z_lo = a[2] * b->z[0], z_hi = a[2] * b->z[1];
    const double dz = clamp0(v->w[2] > z_hi ? v->w[2] - z_hi : z_lo - v->w[2]);
    const double out_of = v->w_xy - v->a_max * b->rho[1];
    const double in_of = v->a_min * b->rho[0] - v->w_xy;
    const double dxy = clamp0(out_of > in_of ? out_of : in_of);
    near = sqrt(dz * dz + dxy * dxy);
    const double tz_a = z_lo * toward[2], tz_b = z_hi * toward[2];
    *facing = v->txy * b->rho[1] + (tz_a > tz_b ? tz_a : tz_b) - v->wt;
    const double hx = a[0] * b->rho[1], hy = a[1] * b->rho[1], hz = 0.5 * (z_hi - z_lo);
    p[0] = c[0];
    p[1] = c[1];
    p[2] = c[2] + 0.5 * (z_lo + z_hi);
    *r = sqrt(hx * hx + hy * hy + hz * hz) + v->slack;
  }
  *facing += v->slack * (v->t_len + 1.0);
  return near - v->slack;
}

/* 1 if the ball (p, r) lies inside keep-out (c, a, a_min its least semi-axis), with room
 * for rounding: every point of it has level(…) < 1. */
static int ball_inside(int dim, const double* p, double r, const double* c, const double* a,
                       double a_min) {
  const double room = 1.0 - r / a_min - BAND_SLACK;
  return room > 0.0 && level(dim, p, c, a) < room * room;
}

/* 1 if the ball (p, r) lies inside one of the keep-outs near[] (then moved first): 2D, any
 * of them (an arc's ball is small, and often inside one); 3D, the first only (a ring's is
 * nearly the keep-out's own size, and seldom inside another). */
static int ball_held(int dim, const double* p, double r, const double (*c)[3],
                     const double (*a)[3], const double* a_min, int* near, int n_near) {
  const int tried = dim == 2 ? n_near : n_near < 1 ? n_near : 1;
  for (int t = 0; t < tried; t++) {
    const int i = near[t];
    if (ball_inside(dim, p, r, c[i], a[i], a_min[i])) {
      near[t] = near[0];
      near[0] = i;
      return 1;
    }
  }
  return 0;
}

/* Whether a lower bound `near` of a distance leaves it possibly below √best2. */
static int may_beat(double near, double best2) { return !(near > 0.0 && near * near >= best2); }

/* Whether the box (lo, hi) meets keep-out i's box (box_lo, box_hi: c ∓ a), strictly. */
static int boxes_meet(int dim, const double* lo, const double* hi, const double* box_lo,
                      const double* box_hi) {
  return lo[0] < box_hi[0] && hi[0] > box_lo[0] && lo[1] < box_hi[1] && hi[1] > box_lo[1] &&
         (dim == 2 || (lo[2] < box_hi[2] && hi[2] > box_lo[2]));
}

/* The nearest sampled point q to `end` that lies outside every keep-out (centres c,
 * semi-axes a; n of them) and in the half-space through `end` facing `toward`; 0 if no
 * sample is. Keep-outs are searched by a lower bound of their distance, ‖end − c‖ − max a,
 * nearest first, until the bound passes the best point found; a sample is tested only
 * against the keep-outs whose bounding boxes overlap its own keep-out's. Of equally near
 * samples, the first in that order is taken.
 *
 * The same point with less work: a keep-out's samples are searched in bands (and groups
 * of bands), one skipped whole where bounds show that none of its samples is nearer than
 * the best point, or faces `toward`, or lies outside another keep-out (its ball lies
 * inside one); a band's samples are tested only against the keep-outs whose boxes meet
 * the band's box (outside a keep-out's box, a point is outside it), the one that last
 * held a sample first. Work: at most n · count samples, each against at most n − 1
 * keep-outs, and n · (HOLD_BANDS + HOLD_BANDS / HOLD_GROUP) band bounds. */
static int nearest_outside(int dim, int count, const double* end, const double* toward,
                           const double (*c)[3], const double (*a)[3], int n, double* q) {
  double bound[QUADCBF_OBSTACLES_MAX], a_max[QUADCBF_OBSTACLES_MAX], a_min[QUADCBF_OBSTACLES_MAX];
  unsigned char searched[QUADCBF_OBSTACLES_MAX] = {0};
  /* static, off the stack (12 KB), as the wall detour's work: the step is not reentrant */
  static band bands[HOLD_BANDS], groups[(HOLD_BANDS + HOLD_GROUP - 1) / HOLD_GROUP];
  static double box_lo[QUADCBF_OBSTACLES_MAX][3], box_hi[QUADCBF_OBSTACLES_MAX][3];
  samples from;
  samples_start(&from, dim, count);
  const int n_bands = make_bands(&from, bands, groups);
  double t_len = 0.0;
  for (int k = 0; k < dim; k++) t_len += toward[k] * toward[k];
  t_len = sqrt(t_len);
  for (int j = 0; j < n; j++) {
    double d2 = 0.0;
    a_max[j] = 0.0;
    a_min[j] = INFINITY;
    for (int k = 0; k < dim; k++) {
      d2 += (end[k] - c[j][k]) * (end[k] - c[j][k]);
      a_max[j] = a[j][k] > a_max[j] ? a[j][k] : a_max[j];
      a_min[j] = a[j][k] < a_min[j] ? a[j][k] : a_min[j];
      box_lo[j][k] = c[j][k] - (1.0 + BAND_SLACK) * a[j][k]; /* room for rounding */
      box_hi[j][k] = c[j][k] + (1.0 + BAND_SLACK) * a[j][k];
    }
    bound[j] = sqrt(d2) - a_max[j];
  }
  double best2 = INFINITY;
  int found = 0, container = -1; /* the keep-out that last held a band or a sample */
  for (int round = 0; round < n; round++) {
    int j = -1;
    for (int i = 0; i < n; i++)
      if (!searched[i] && (j < 0 || bound[i] < bound[j])) j = i;
    if (bound[j] > 0.0 && bound[j] * bound[j] >= best2) break;
    searched[j] = 1;
    const double *cj = c[j], *aj = a[j];
    seen v;
    see(&v, dim, cj, aj, end, toward, t_len);
    int near[QUADCBF_OBSTACLES_MAX], n_near = 0;
    for (int i = 0; i < n; i++)
      if (i != j && fabs(c[i][0] - cj[0]) < a[i][0] + aj[0] &&
          fabs(c[i][1] - cj[1]) < a[i][1] + aj[1] &&
          (dim == 2 || fabs(c[i][2] - cj[2]) < a[i][2] + aj[2])) {
        near[n_near] = i;
        if (i == container) { /* it held the last band: first */
          near[n_near] = near[0];
          near[0] = i;
        }
        n_near++;
      }
    for (int b = 0; b < n_bands; b++) {
      double facing_max, p[3], r;
      if (b % HOLD_GROUP == 0) { /* the group first */
        const double nearest = band_bounds(dim, &groups[b / HOLD_GROUP], cj, aj, toward, &v,
                                           &facing_max, p, &r);
        if (facing_max < 0.0 || !may_beat(nearest, best2) ||
            ball_held(dim, p, r, c, a, a_min, near, n_near)) {
          b += HOLD_GROUP - 1;
          continue;
        }
      }
      const double nearest = band_bounds(dim, &bands[b], cj, aj, toward, &v, &facing_max,
                                         p, &r);
      if (facing_max < 0.0 || !may_beat(nearest, best2)) continue;
      if (ball_held(dim, p, r, c, a, a_min, near, n_near)) continue;
      samples it;
      samples_start_at(&it, &from, &bands[b]);
      double u[3], e[3];
      while (it.k < bands[b].k1 && samples_next(&it, u)) {
        e[0] = cj[0] + aj[0] * u[0];
        e[1] = cj[1] + aj[1] * u[1];
        const double w0 = e[0] - end[0], w1 = e[1] - end[1];
        double d2 = w0 * w0 + w1 * w1, facing = w0 * toward[0] + w1 * toward[1];
        if (dim == 3) {
          e[2] = cj[2] + aj[2] * u[2];
          const double w2 = e[2] - end[2];
          d2 += w2 * w2;
          facing += w2 * toward[2];
        }
        if (d2 >= best2 || facing < 0.0) continue;
        int outside = 1;
        for (int t = 0; t < n_near && outside; t++) {
          const int i = near[t]; /* outside its box, a point is outside it */
          outside = !boxes_meet(dim, e, e, box_lo[i], box_hi[i]) ||
                    level(dim, e, c[i], a[i]) >= 1.0;
          if (!outside && t > 0) { /* it holds the next samples too, most likely */
            near[t] = near[0];
            near[0] = i;
          }
        }
        if (outside) {
          best2 = d2;
          memcpy(q, e, sizeof(double) * (size_t)dim);
          found = 1;
        }
      }
    }
    if (n_near) container = near[0];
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

/* Whether two obstacles are the same bits (memcmp's equality, a double's bits at a time). */
static int same_obstacle(const quadcbf_obstacle* x, const quadcbf_obstacle* y) {
  const double* p = x->position_m;
  const double* q = y->position_m;
  for (int k = 0; k < 3; k++) {
    uint64_t u[6];
    memcpy(&u[0], &p[k], sizeof(double));
    memcpy(&u[1], &q[k], sizeof(double));
    memcpy(&u[2], &x->velocity_m_s[k], sizeof(double));
    memcpy(&u[3], &y->velocity_m_s[k], sizeof(double));
    memcpy(&u[4], &x->acceleration_m_s2[k], sizeof(double));
    memcpy(&u[5], &y->acceleration_m_s2[k], sizeof(double));
    if (u[0] != u[1] || u[2] != u[3] || u[4] != u[5]) return 0;
  }
  uint64_t r[2];
  memcpy(&r[0], &x->radius_m, sizeof(double));
  memcpy(&r[1], &y->radius_m, sizeof(double));
  return r[0] == r[1];
}

/* Whether the hold decided last still stands: the same static obstacles (the held
 * position cannot change without ending the hold, nor the parameters without clearing it). */
static int hold_stands(const quadcbf_cbf_state* s, const quadcbf_cbf_in* in) {
  const int dim = s->model->dim;
  if (!s->hold_valid) return 0;
  int k = 0;
  for (int i = 0; i < in->n_obstacles; i++) {
    if (!is_static(dim, &in->obstacles[i])) continue;
    if (k >= s->hold_n_static || !same_obstacle(&in->obstacles[i], &s->hold_static[k]))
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

long quadcbf_cbf_detour_period(const quadcbf_cbf_model* m, double t_s) {
  const long step = lround(t_s / m->period_s), every = m->detour_every;
  return step >= 0 ? step / every : -((-step + every - 1) / every);
}

int quadcbf_cbf_window_due(const quadcbf_cbf_state* s, double t_s) {
  return s->model->detour_margin_m >= 0.0 && quadcbf_cbf_detour_period(s->model, t_s) != s->window_k;
}

/* Decides detour period k's window from in->ref_window: the wall detour of its first N
 * points, with the 2N after them ahead, round the groups of the static obstacles' rest
 * keep-outs grown by the detour margin; the window moved if either of its first two
 * points did (quadcbf_detour.h: the closed form). */
static void decide_window(quadcbf_cbf_state* s, const quadcbf_cbf_in* in, long k) {
  const quadcbf_cbf_model* m = s->model;
  const int N = m->detour_horizon, n = in->n_obstacles;
  int ids[QUADCBF_OBSTACLES_MAX];
  double centres[QUADCBF_OBSTACLES_MAX][2], axes[QUADCBF_OBSTACLES_MAX][2];
  double out[QUADCBF_CBF_WINDOW_MAX][2];
  const int n_static = quadcbf_detour_static(in->obstacles[0].velocity_m_s,
                                             in->obstacles[0].acceleration_m_s2,
                                             (int)(sizeof(quadcbf_obstacle) / sizeof(double)),
                                             n, N * m->detour_step_s, m->detour_margin_m, ids);
  for (int j = 0; j < n_static; j++) { /* 2D: x, z */
    const quadcbf_obstacle* o = &in->obstacles[ids[j]];
    centres[j][0] = o->position_m[0];
    centres[j][1] = o->position_m[1];
    keep_out_axes(m, s->p, o, m->detour_margin_m, axes[j]);
  }
  const double(*path)[2] = in->ref_window;
  const double travel[2] = {path[N - 1][0] - path[0][0], path[N - 1][1] - path[0][1]};
  const int moved = quadcbf_wall_detour(&path[0][0], N, &path[N][0], 2 * N, &centres[0][0],
                                        &axes[0][0], ids, n_static, travel, &s->passing,
                                        &out[0][0]);
  s->window_k = k;
  s->counters.windows++;
  s->counters.detour_refused += moved == QUADCBF_DETOUR_EINVAL;
  s->window_moved = moved > 0 && (out[0][0] != path[0][0] || out[0][1] != path[0][1] ||
                                  out[1][0] != path[1][0] || out[1][1] != path[1][1]);
  s->counters.windows_moved += s->window_moved;
  memcpy(s->window, out, sizeof s->window);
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
    if (m->detour_margin_m >= 0.0) {
      const long k = quadcbf_cbf_detour_period(m, in->t_s);
      if (k != s->window_k) decide_window(s, in, k);
      if (s->window_moved) {
        quadcbf_detour_along(s->window, (double)k * m->detour_step_s, m->detour_step_s,
                             in->t_s, out->ref_flown);
        out->ref_kind = QUADCBF_REF_DETOURED;
      }
    }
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
  if (!quadcbf_all_finite(in->ref, m->n_ref) || !isfinite(in->t_s))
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

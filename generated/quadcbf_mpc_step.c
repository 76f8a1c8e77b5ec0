/* The MPCs' onboard step (quadcbf_mpc_step.h): input checks, the obstacle ranking, the
 * wall detour, the warm start, the generated solve and its cold restart, the fallback
 * chain. Ported from harness/controllers.py's NMPC, with the same arithmetic where it
 * decides anything. */
#include <math.h>
#include <string.h>

#include "quadcbf_detour_work.h"
#include "quadcbf_mpc_step.h"

#define NX 6 /* x, ẋ, z, ż, θ, θ̇ */
#define SLOT_WIDTH 8 /* codegen/layout.py: obstacle_slot_fields(2) */

_Static_assert(QUADCBF_MPC_HORIZON_MAX <= QUADCBF_DETOUR_REF_MAX &&
                   2 * QUADCBF_MPC_HORIZON_MAX <= QUADCBF_DETOUR_AHEAD_MAX,
               "the detour takes the horizon and the two after it");
_Static_assert(sizeof(quadcbf_obstacle) == 10 * sizeof(double),
               "quadcbf_detour_static reads obstacles at a stride of 10 doubles");

/* Scratch of the step, lent to the wall detour and then to the generated solver (one
 * after the other, never at once), shared by every MPC state: the steps are not
 * reentrant (quadcbf_detour.h: nor is the detour, nor the QP step of the solver). */
static union {
  double solver[QUADCBF_MPC_SZ_W_MAX];
  quadcbf_detour_work detour;
} scratch;

int quadcbf_mpc_init(quadcbf_mpc_state* s, const quadcbf_mpc_model* m,
                     quadcbf_mpc_mode mode) {
  memset(s, 0, sizeof *s);
  if (m->sz_arg > QUADCBF_MPC_SZ_ARG_MAX || m->sz_res > QUADCBF_MPC_SZ_RES_MAX ||
      m->sz_iw > QUADCBF_MPC_SZ_IW_MAX || m->sz_w > QUADCBF_MPC_SZ_W_MAX ||
      m->sz_arg < 8 || m->sz_res < 10 || m->horizon < 2 ||
      m->horizon > QUADCBF_MPC_HORIZON_MAX || m->slots > QUADCBF_MPC_SLOTS_MAX ||
      m->n_w > QUADCBF_MPC_NW_MAX || m->n_w < 2 * m->horizon ||
      m->n_active > QUADCBF_MPC_NACT_MAX || m->params.count > QUADCBF_MPC_NP_MAX)
    return -1;
  s->model = m;
  s->call = m->call;
  memcpy(s->solver_in.p, m->params.defaults, sizeof(double) * (size_t)m->params.count);
  s->solver_in.max_iter = mode == QUADCBF_MPC_RTI ? 1.0 : (double)m->sqp_max_iter;
  for (int k = 0; k < m->horizon; k++) memcpy(s->plan + 2 * k, m->u_hover, sizeof m->u_hover);
  memcpy(s->u_last, m->u_hover, sizeof m->u_hover);
  quadcbf_detour_reset(&s->passing);
  return 0;
}

quadcbf_param_status quadcbf_mpc_set_params(quadcbf_mpc_state* s, int n, const int* index,
                                            const double* value, int* refused_at) {
  const quadcbf_mpc_model* m = s->model;
  double p[QUADCBF_MPC_NP_MAX];
  memcpy(p, s->solver_in.p, sizeof p);
  for (int k = 0; k < n; k++) {
    const quadcbf_param_status status = quadcbf_param_check(&m->params, index[k], value[k]);
    if (status != QUADCBF_PARAM_OK) {
      if (refused_at) *refused_at = k;
      s->counters.params_refused++;
      return status;
    }
    p[index[k]] = value[k];
  }
  if (m->floor_margin_m >= 0.0 && p[m->i_delta] < p[m->i_r_vehicle] + m->floor_margin_m) {
    if (refused_at) *refused_at = -1;
    s->counters.params_refused++;
    return QUADCBF_PARAM_UNDER_FLOOR;
  }
  memcpy(s->solver_in.p, p, sizeof p);
  return QUADCBF_PARAM_OK;
}

quadcbf_param_status quadcbf_mpc_set_param(quadcbf_mpc_state* s, int index, double value) {
  return quadcbf_mpc_set_params(s, 1, &index, &value, 0);
}

static quadcbf_step_status refuse(quadcbf_mpc_state* s, quadcbf_mpc_out* out,
                                  quadcbf_step_status status) {
  const quadcbf_mpc_model* m = s->model;
  memset(out, 0, sizeof *out);
  memcpy(out->u, m->u_safe, sizeof out->u);
  for (int k = 0; k < QUADCBF_MPC_SLOTS_MAX; k++) out->slot_of[k] = -1;
  out->status = status;
  out->solver_status = QUADCBF_MPC_NOT_SOLVED;
  out->cost = out->slack = out->limit_slack = NAN;
  s->counters.refused += status != QUADCBF_STEP_FAILED;
  s->counters.failed += status == QUADCBF_STEP_FAILED;
  return status;
}

/* The horizon's reference positions (in->path[0 … N)) taken round the walls of the
 * static obstacles among all those given (quadcbf_detour.h's MPC recipe): keep-outs
 * (δ + r)·shape + margin, a group's side and line kept in s->passing while it is passed.
 * Writes the NLP's reference positions into s->solver_in.ref; returns the points moved. */
static int detour(quadcbf_mpc_state* s, const quadcbf_mpc_in* in) {
  const quadcbf_mpc_model* m = s->model;
  const int N = m->horizon;
  const double margin = m->detour_margin_m, delta = s->solver_in.p[m->i_delta];
  int ids[QUADCBF_OBSTACLES_MAX];
  const int n = quadcbf_detour_static(in->obstacles[0].velocity_m_s,
                                      in->obstacles[0].acceleration_m_s2,
                                      (int)(sizeof(quadcbf_obstacle) / sizeof(double)),
                                      in->n_obstacles, (double)N * m->ts_s, margin, ids);
  if (n < 2) { /* no wall: nothing is passed any more */
    quadcbf_detour_reset(&s->passing);
    return 0;
  }
  double centres[2 * QUADCBF_OBSTACLES_MAX], axes[2 * QUADCBF_OBSTACLES_MAX];
  for (int k = 0; k < n; k++) {
    const quadcbf_obstacle* o = &in->obstacles[ids[k]];
    for (int d = 0; d < 2; d++) {
      centres[2 * k + d] = o->position_m[d];
      axes[2 * k + d] = (delta + o->radius_m) * m->keep_out_shape[d] + margin;
    }
  }
  const double* ref = in->path;
  const double travel[2] = {ref[2 * (N - 1)] - ref[0], ref[2 * (N - 1) + 1] - ref[1]};
  double moved[2 * QUADCBF_MPC_HORIZON_MAX];
  const int rc = quadcbf_wall_detour_on(&scratch.detour, ref, N, ref + 2 * N, 2 * N, centres,
                                        axes, ids, n, travel, &s->passing, moved);
  if (rc < 0) { /* outside the detour's domain (beyond 1e6 m): the reference as given */
    s->counters.detour_refusals++;
    return 0;
  }
  for (int k = 0; k < N; k++) {
    s->solver_in.ref[3 * k] = moved[2 * k];
    s->solver_in.ref[3 * k + 1] = moved[2 * k + 1];
  }
  s->counters.detour_moves += rc > 0;
  return rc;
}

/* One generated solve on the inputs as set: its status, QUADCBF_MPC_CALL_FAILED if the
 * call returned non-zero (its QP step gave up: there is no plan). */
static quadcbf_mpc_solver_status solve(quadcbf_mpc_state* s) {
  quadcbf_mpc_solver_in* in = &s->solver_in;
  quadcbf_mpc_solver_out* out = &s->solver_out;
  const double* arg[8] = {in->x0, in->u_prev, in->ref, in->obs, in->p, in->w_prev,
                          &in->max_iter, in->active_prev};
  double* res[10] = {out->w,         out->u,    &out->status,      &out->iterations,
                     &out->step_norm, &out->violation, &out->slack, &out->limit_slack,
                     &out->cost,      out->active};
  memcpy(s->arg, arg, sizeof arg);
  memcpy(s->res, res, sizeof res);
  s->counters.solves++;
  if (s->call(s->arg, s->res, s->iw, scratch.solver, 0) != 0) {
    s->counters.call_failures++;
    return QUADCBF_MPC_CALL_FAILED;
  }
  const double st = out->status; /* 0 … 3 by construction; anything else is a failure */
  return st == 0.0   ? QUADCBF_MPC_CONVERGED
         : st == 1.0 ? QUADCBF_MPC_ITERATION_LIMIT
         : st == 2.0 ? QUADCBF_MPC_INFEASIBLE
                     : QUADCBF_MPC_NUMERICAL_FAILURE;
}

/* Which of two solves to keep, the lesser (class, then cost): flyable (converged,
 * iteration limit, finite plan) 0, needing safety slack only 1, no usable plan 2; within
 * a class, the lower penalised objective (non-finite: +∞). */
static int rank_class(const quadcbf_mpc_state* s, quadcbf_mpc_solver_status status,
                      double* cost) {
  const quadcbf_mpc_solver_out* out = &s->solver_out;
  *cost = INFINITY;
  if (status == QUADCBF_MPC_CALL_FAILED || !quadcbf_all_finite(out->w, s->model->n_w))
    return 2;
  if (isfinite(out->cost)) *cost = out->cost;
  return status == QUADCBF_MPC_CONVERGED || status == QUADCBF_MPC_ITERATION_LIMIT ? 0
         : status == QUADCBF_MPC_INFEASIBLE                                          ? 1
                                                                                     : 2;
}

/* The cold restart: the solve again from the cold plan (the input flown last held over
 * the horizon, slacks 0, no active set), keeping the better of the two (rank_class).
 * Returns the kept solve's status; *kept says which. */
static quadcbf_mpc_solver_status restart(quadcbf_mpc_state* s,
                                         quadcbf_mpc_solver_status status,
                                         quadcbf_mpc_restart* kept) {
  const quadcbf_mpc_model* m = s->model;
  quadcbf_mpc_solver_in* in = &s->solver_in;
  double first_cost, second_cost;
  const int first_class = rank_class(s, status, &first_cost);
  s->first = s->solver_out;
  s->counters.restarts++;
  memset(in->w_prev, 0, sizeof(double) * (size_t)m->n_w);
  for (int k = 0; k < m->horizon; k++) memcpy(in->w_prev + 2 * k, s->u_last, sizeof s->u_last);
  memset(in->active_prev, 0, sizeof(double) * (size_t)m->n_active);
  const quadcbf_mpc_solver_status second = solve(s);
  const int second_class = rank_class(s, second, &second_cost);
  if (second_class < first_class || (second_class == first_class && second_cost < first_cost)) {
    s->counters.restarts_kept++;
    *kept = QUADCBF_RESTART_RESTART_KEPT;
    return second;
  }
  s->solver_out = s->first;
  *kept = QUADCBF_RESTART_FIRST_KEPT;
  return status;
}

/* The escape's point of rest from `from` (x, z): pushed, for each obstacle whose keep-out
 * δ + r it is in, straight away from the obstacle's centre by the depth, the sum capped
 * at step_m; `from` itself when it is in none. At a centre, away is −z (up, NED). */
static void escape_point(const double* from, const quadcbf_obstacle* o, int n, double delta,
                         double step_m, double* to) {
  double push[2] = {0.0, 0.0};
  for (int i = 0; i < n; i++) {
    const double d0 = from[0] - o[i].position_m[0], d1 = from[1] - o[i].position_m[1];
    const double dist = sqrt(d0 * d0 + d1 * d1);
    double depth = delta + o[i].radius_m - dist;
    depth = depth > 0.0 ? depth : 0.0;
    const double scale = dist > 0.0 ? dist : 1.0;
    const double away0 = d0 / scale, away1 = dist == 0.0 ? -1.0 : d1 / scale;
    push[0] += depth * away0;
    push[1] += depth * away1;
  }
  const double size = sqrt(push[0] * push[0] + push[1] * push[1]);
  const double k = size > 0.0 ? (step_m / size < 1.0 ? step_m / size : 1.0) : 1.0;
  to[0] = from[0] + push[0] * k;
  to[1] = from[1] + push[1] * k;
}

/* The last resort, when no plan can be flown: the LQR about hover (model->hold_gain)
 * towards rest at a point outside the keep-outs, clipped to the input bounds. The point
 * is the vehicle's position at the first such step, then the point kept, each time
 * pushed out of the keep-outs it is in (escape_point). */
static void escape(quadcbf_mpc_state* s, const quadcbf_mpc_in* in, double* u) {
  const quadcbf_mpc_model* m = s->model;
  const double from[2] = {s->resting ? s->rest_at[0] : in->x[0],
                          s->resting ? s->rest_at[1] : in->x[2]};
  escape_point(from, in->obstacles, in->n_obstacles, s->solver_in.p[m->i_delta],
               m->escape_step_m, s->rest_at);
  s->resting = 1;
  double err[NX];
  memcpy(err, in->x, sizeof err);
  err[0] -= s->rest_at[0];
  err[2] -= s->rest_at[1];
  for (int r = 0; r < 2; r++) {
    double kx = 0.0;
    for (int j = 0; j < NX; j++) kx += m->hold_gain[r][j] * err[j];
    const double v = m->u_hover[r] - kx;
    u[r] = v < m->u_low[r] ? m->u_low[r] : v > m->u_high[r] ? m->u_high[r] : v;
  }
}

quadcbf_step_status quadcbf_mpc_step(const quadcbf_mpc_in* in, quadcbf_mpc_out* out,
                                     quadcbf_mpc_state* s) {
  const quadcbf_mpc_model* m = s->model;
  const int N = m->horizon, n_w = m->n_w;
  const int n_path = m->detour_margin_m >= 0.0 ? 3 * N : N;
  s->counters.steps++;
  if (!quadcbf_all_finite(in->x, NX)) return refuse(s, out, QUADCBF_STEP_REFUSED_STATE);
  if (!quadcbf_all_finite(in->path, 2 * n_path))
    return refuse(s, out, QUADCBF_STEP_REFUSED_REFERENCE);
  if (quadcbf_obstacles_check(in->obstacles, in->n_obstacles) != QUADCBF_STEP_OK)
    return refuse(s, out, QUADCBF_STEP_REFUSED_OBSTACLES);

  /* The solver's inputs: the state, the input flown last, the horizon's reference
   * (θ_ref = 0), the slots, the plan and its active set to warm-start from. */
  quadcbf_mpc_solver_in* si = &s->solver_in;
  memcpy(si->x0, in->x, sizeof si->x0);
  memcpy(si->u_prev, s->u_last, sizeof si->u_prev);
  for (int k = 0; k < N; k++) {
    si->ref[3 * k] = in->path[2 * k];
    si->ref[3 * k + 1] = in->path[2 * k + 1];
    si->ref[3 * k + 2] = 0.0;
  }
  memcpy(si->w_prev, s->plan, sizeof(double) * (size_t)n_w);
  memcpy(si->active_prev, s->plan_active, sizeof(double) * (size_t)m->n_active);
  const double p[2] = {in->x[0], in->x[2]}, v[2] = {in->x[1], in->x[3]};
  s->counters.ranked += in->n_obstacles > m->slots;
  for (int k = 0; k < QUADCBF_MPC_SLOTS_MAX; k++) out->slot_of[k] = -1;
  quadcbf_rank_obstacles(2, p, v, in->obstacles, in->n_obstacles, m->slots,
                         (double)N * m->ts_s, si->obs, out->slot_of);
  out->detour_moved = m->detour_margin_m >= 0.0 ? detour(s, in) : 0;

  quadcbf_mpc_solver_status status = solve(s);
  quadcbf_mpc_restart kept = QUADCBF_RESTART_NONE;
  double cost;
  if (m->cold_restart && rank_class(s, status, &cost) > 0) status = restart(s, status, &kept);

  /* Fly the solve; else the shifted previous plan while it lasts, then the solve's own
   * plan if it only needed safety slack (the least-violation plan), else the escape. */
  const quadcbf_mpc_solver_out* so = &s->solver_out;
  const int finite = quadcbf_all_finite(so->w, n_w);
  const int ok = (status == QUADCBF_MPC_CONVERGED || status == QUADCBF_MPC_ITERATION_LIMIT) &&
                 finite;
  if (ok)
    memcpy(s->plan_active, so->active, sizeof(double) * (size_t)m->n_active);
  else
    memset(s->plan_active, 0, sizeof(double) * (size_t)m->n_active);
  quadcbf_mpc_fallback kind = QUADCBF_FALLBACK_NONE;
  double u[2];
  if (ok) {
    memcpy(s->plan, so->w, sizeof(double) * (size_t)n_w);
    s->plan_left = m->stale_plan_steps + 1;
    s->resting = 0;
    memcpy(u, so->w, sizeof u);
  } else {
    /* the plan advanced one step, its last input repeated, slacks 0 */
    memmove(s->plan, s->plan + 2, sizeof(double) * (size_t)(2 * N - 2));
    memset(s->plan + 2 * N, 0, sizeof(double) * (size_t)(n_w - 2 * N));
    s->plan_left--;
    if (s->plan_left > 0) {
      kind = QUADCBF_FALLBACK_PREVIOUS_PLAN;
      memcpy(u, s->plan, sizeof u);
    } else if (status == QUADCBF_MPC_INFEASIBLE && finite) {
      kind = QUADCBF_FALLBACK_LEAST_VIOLATION;
      memcpy(s->plan, so->w, sizeof(double) * (size_t)n_w);
      s->resting = 0;
      memcpy(u, so->w, sizeof u);
    } else {
      kind = QUADCBF_FALLBACK_ESCAPE;
      escape(s, in, u);
    }
  }
  s->counters.fallback_previous_plan += kind == QUADCBF_FALLBACK_PREVIOUS_PLAN;
  s->counters.fallback_least_violation += kind == QUADCBF_FALLBACK_LEAST_VIOLATION;
  s->counters.fallback_escape += kind == QUADCBF_FALLBACK_ESCAPE;
  memcpy(s->u_last, u, sizeof u);
  if (!quadcbf_all_finite(u, 2)) /* not with finite model constants: a guard */
    return refuse(s, out, QUADCBF_STEP_FAILED);

  const int solved = status != QUADCBF_MPC_CALL_FAILED;
  memcpy(out->u, u, sizeof u);
  out->status = QUADCBF_STEP_OK;
  out->solver_status = status;
  out->iterations = solved && isfinite(so->iterations) ? (int)so->iterations : 0;
  out->fallback = kind;
  out->cost = solved ? so->cost : NAN;
  out->slack = solved ? so->slack : NAN;
  out->limit_slack = solved ? so->limit_slack : NAN;
  out->restart = kept;
  memcpy(out->ref, si->ref, sizeof(double) * (size_t)(3 * N));
  return QUADCBF_STEP_OK;
}

#include <math.h>
#include <daqp/api.h>
#include <daqp/daqp.h>
#include <daqp/utils.h>
#include "qp_daqp.h"

#if !defined(QUADCBF_QP_N) || !defined(QUADCBF_QP_M)
#error "build with -DQUADCBF_QP_N=<variables> -DQUADCBF_QP_M=<bounds and rows>"
#endif
enum { N = QUADCBF_QP_N, M = QUADCBF_QP_M };

/* DAQP's workspace (allocate_daqp_workspace and setup_daqp_ldp of DAQP 0.5.1, without soft
 * constraints): iterates and LDLᵀ factors of the working set, and the LDP's data. M is not
 * here: each row of it overwrites the same row of the caller's dense A (enter_row). */
static struct {
  c_float lam[N + 1], lam_star[N + 1], D[N + 1], xldl[N + 1], zldl[N + 1];
  c_float L[(N + 1) * (N + 2) / 2], u[N], xold[N];
  c_float Rinv[N * (N + 1) / 2], v[N], scaling[M], dupper[M], dlower[M], x[N];
  int WS[N + 1], sense[M], aside[M], n_aside;
} ws;
static size_t refused, counts[QUADCBF_QP_COUNTS];

void quadcbf_qp_stats(size_t* workspace_bytes, size_t* refused_qps) {
  *workspace_bytes = sizeof ws;
  *refused_qps = refused;
}

void quadcbf_qp_counts(size_t* qps_rows_entered_rounds_iterations) {
  for (int i = 0; i < QUADCBF_QP_COUNTS; i++) qps_rows_entered_rounds_iterations[i] = counts[i];
}

/* The QP point of DAQP's current LDP point u, into ws.x (DAQP's ldp2qp_solution). */
static void qp_point(const DAQPWorkspace* work) {
  const int n = work->n;
  for (int i = 0; i < n; i++) ws.x[i] = work->u[i] - (work->v ? work->v[i] : 0);
  if (work->Rinv != NULL) {
    for (int i = 0, disp = 0; i < n; i++) {
      c_float xi = work->Rinv[disp++] * ws.x[i];
      for (int j = i + 1; j < n; j++) xi += work->Rinv[disp++] * ws.x[j];
      ws.x[i] = i < work->ms ? xi / work->scaling[i] : xi;
    }
  } else if (work->RinvD != NULL) {
    for (int i = 0; i < n; i++) ws.x[i] *= work->RinvD[i];
  }
}

/* Whether bound or row k, of value ax, is met with a margin: DAQP meets rows to its primal
 * tolerance, so a row within it of a bound is as good as active. The margin also keeps the
 * choice away from rounding: a row exactly at its bound (an active row of the current
 * iterate) is not set aside on one machine and entered on another. */
static int met_with_margin(const DAQPWorkspace* work, int k, c_float ax) {
  const c_float margin = work->settings->primal_tol * (1 + fabs(ax));  /* ±∞ bounds stay */
  return work->qp->blower[k] + margin < ax && ax < work->qp->bupper[k] - margin;
}

/* The value at ws.x of bound or row k (a row of A not entered). */
static c_float value_at_x(const DAQPWorkspace* work, int k) {
  if (k < work->ms) return ws.x[k];
  const c_float* a = work->qp->A + (size_t)(k - work->ms) * work->n;
  c_float ax = 0;
  for (int j = 0; j < work->n; j++) ax += a[j] * ws.x[j];
  return ax;
}

/* Row k of the LDP in place of row k of A: M_k = A_k R⁻¹ normalised, and its bounds
 * d = b·scaling + M_k v (DAQP's update_M, normalize_M and update_d for one row).
 * `normalized`: R⁻¹'s rows of the simple bounds are scaled already (normalize_Rinv), and
 * are unscaled here. A's zeros are skipped: a row of a shooting QP touches few variables. */
static void enter_row(DAQPWorkspace* work, int k, int normalized) {
  const int n = work->n;
  c_float* a = work->qp->A + (size_t)(k - work->ms) * n;
  if (work->Rinv != NULL) {
    c_float row[N];
    for (int i = 0; i < n; i++) row[i] = 0;
    for (int j = 0, off = 0; j < n; off += n - j, j++) {
      if (a[j] == 0) continue;
      c_float aj = normalized && j < work->ms ? a[j] / work->scaling[j] : a[j];
      for (int i = j; i < n; i++) row[i] += aj * work->Rinv[off + i - j];
    }
    for (int i = 0; i < n; i++) a[i] = row[i];
  } else if (work->RinvD != NULL) {
    for (int i = 0; i < n; i++) a[i] *= work->RinvD[i];
  }
  c_float norm2 = 0;
  for (int i = 0; i < n; i++) norm2 += a[i] * a[i];
  if (norm2 < work->settings->zero_tol) {  /* DAQP ignores a zero row */
    work->sense[k] = IMMUTABLE;
    return;
  }
  c_float scale = 1 / sqrt(norm2), mv = 0;
  for (int i = 0; i < n; i++) {
    a[i] *= scale;
    if (work->v) mv += a[i] * work->v[i];
  }
  work->scaling[k] = scale;
  work->dupper[k] = work->qp->bupper[k] * scale + mv;
  work->dlower[k] = work->qp->blower[k] * scale + mv;
}

/* setup_daqp of DAQP 0.5.1 (setup_daqp_ldp, update_ldp) on the static workspace, with one
 * change: a bound or row that x = 0 meets (with a margin) is set aside, not entered into
 * the LDP. In an SQP, x = 0 is the current iterate, whose inactive rows mostly stay
 * inactive. Set aside, it is marked IMMUTABLE, which DAQP's iteration skips, and a row of
 * A is left as it is until __wrap_daqp_solve finds it broken and enters it. The QP's A is
 * the caller's work memory, refilled before every setup, so overwriting it with M is safe. */
int __wrap_setup_daqp(DAQPProblem* qp, DAQPWorkspace* work, c_float* setup_time) {
  if (setup_time != NULL) *setup_time = 0;
  int special = 0;
  for (int i = 0; i < qp->m; i++) special |= qp->sense[i] & (SOFT | BINARY);
  if (qp->n > N || qp->m > M || special || work->settings == NULL
      || work->settings->eps_prox != 0) {
    refused++;
    return EXIT_OVERDETERMINED_INITIAL;
  }
  work->n = qp->n, work->m = qp->m, work->ms = qp->ms, work->qp = qp;
  work->lam = ws.lam, work->lam_star = ws.lam_star, work->WS = ws.WS, work->D = ws.D;
  work->xldl = ws.xldl, work->zldl = ws.zldl, work->L = ws.L;
  work->u = work->x = ws.u, work->xold = ws.xold, work->bnb = NULL;
  work->M = qp->A, work->dupper = ws.dupper, work->dlower = ws.dlower, work->sense = ws.sense;
  work->scaling = ws.scaling, work->RinvD = NULL;
  work->Rinv = qp->H != NULL ? ws.Rinv : NULL;
  work->v = qp->f != NULL ? ws.v : NULL;
  for (int i = 0; i < qp->ms; i++) ws.scaling[i] = 1;
  reset_daqp_workspace(work);
  for (int i = 0; i < qp->m; i++) {  /* the sense, and DAQP's validity check of the bounds */
    ws.sense[i] = qp->sense[i];
    if (IS_IMMUTABLE(i)) continue;
    c_float diff = qp->bupper[i] - qp->blower[i];
    if (diff < -work->settings->primal_tol) return EXIT_INFEASIBLE;
    if (diff < work->settings->zero_tol) ws.sense[i] |= ACTIVE + IMMUTABLE;
  }
  if (qp->H != NULL) {
    int flag = update_Rinv(work);
    if (flag < 0) return flag;
  }
  update_v(qp->f, work, UPDATE_Rinv);
  ws.n_aside = 0;
  for (int k = 0; k < qp->m; k++) {
    if (!(ws.sense[k] & (ACTIVE + IMMUTABLE)) && met_with_margin(work, k, 0)) {
      SET_IMMUTABLE(k);
      ws.aside[ws.n_aside++] = k;
    } else if (k >= qp->ms) {
      enter_row(work, k, 0);
    }
  }
  counts[0]++;
  counts[1] += qp->m;
  counts[2] += qp->m - ws.n_aside;
  if (qp->H != NULL) normalize_Rinv(work);
  /* d of the simple bounds: DAQP's update_d (that of the rows entered is set above) */
  for (int i = 0, disp = 0; i < qp->ms; i++) {
    c_float rv = 0;
    if (work->v != NULL && work->Rinv != NULL)
      for (int j = i; j < qp->n; j++) rv += work->Rinv[disp++] * work->v[j];
    else if (work->v != NULL)
      rv = work->v[i];
    ws.dupper[i] = qp->bupper[i] * ws.scaling[i] + rv;
    ws.dlower[i] = qp->blower[i] * ws.scaling[i] + rv;
  }
  return activate_constraints(work);
}

/* daqp_solve for eps_prox = 0 and no branch and bound, by constraint generation: DAQP
 * solves with the bounds and rows entered; those set aside are checked at its solution,
 * those not met with the margin are entered, and DAQP continues from its working set,
 * until all are met. A solution of the rows entered that meets those set aside is optimal
 * for the whole QP (it is strictly convex), with no multiplier on the rows set aside: the
 * result is DAQP's on all rows, reached on fewer. */
void __wrap_daqp_solve(DAQPResult* res, DAQPWorkspace* work) {
  int iterations = 0, flag;
  for (;;) {
    flag = daqp_ldp(work);
    iterations += work->iterations;
    if (flag <= 0 || ws.n_aside == 0) break;
    qp_point(work);
    int kept = 0, broken = 0;
    for (int a = 0; a < ws.n_aside; a++) {
      int k = ws.aside[a];
      if (met_with_margin(work, k, value_at_x(work, k))) {
        ws.aside[kept++] = k;
        continue;
      }
      SET_MUTABLE(k);
      if (k >= work->ms) enter_row(work, k, 1);
      broken++;
    }
    ws.n_aside = kept;
    counts[2] += broken;
    counts[3]++;
    if (broken == 0) break;
  }
  counts[4] += iterations;
  work->iterations = iterations;
  res->exitflag = flag;
  if (flag > 0) ldp2qp_solution(work);
  daqp_extract_result(res, work);
  res->solve_time = 0;
}

#ifdef QUADCBF_QP_NO_HEAP
/* The bare-metal images have no heap. DAQP's allocating functions are the ones replaced
 * here, but its object still names malloc and free: linked with -Wl,--wrap=malloc,--wrap=free
 * they resolve to these instead of the C library's allocator. Never called; a call would
 * count as a refused QP. */
void* __wrap_malloc(size_t n) {
  (void)n;
  refused++;
  return NULL;
}
void __wrap_free(void* p) { (void)p; }
#endif

/* The workspace is static: nothing to free. DAQP marks a freed workspace by these. */
void __wrap_free_daqp_workspace(DAQPWorkspace* work) { work->lam = NULL; work->bnb = NULL; }
void __wrap_free_daqp_ldp(DAQPWorkspace* work) { work->sense = NULL; }

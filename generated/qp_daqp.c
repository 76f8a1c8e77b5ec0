#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include "daqp/api.h"
#include "daqp/daqp.h"
#include "daqp/utils.h"
#include "qp_daqp.h"
#include "quadcbf_config.h" /* QUADCBF_QP_N, _M, _ROWS: the largest QP of the MPCs served */

/* M: the QP's bounds and rows; C: the constraints DAQP sees, the bounds and the rows entered */
enum { N = QUADCBF_QP_N, M = QUADCBF_QP_M, C = QUADCBF_QP_N + QUADCBF_QP_ROWS };
_Static_assert((long)(M - N) * N < 65536, "the workspace's 16-bit indices");
/* The arguments and results of quadcbf_qp (codegen/mpc.py: qp_step). */
enum { DIMS, JR, RES, COST, JG, W, LBW, UBW, G, LBG, UBG, ACTIVE0, HESSIAN, ACTIVE_TO, SHIFT };
_Static_assert(N <= 127, "a row's count of entries and each entry's column in a byte");
enum { DW, ACTIVE_SET, RESIDUAL };
enum { MASK_BITS = 52 };  /* codegen/mpc.py: MASK_BITS */

/* The QP's data and DAQP's workspace (allocate_daqp_workspace and setup_daqp_ldp of DAQP
 * 0.5.1, without soft constraints). DAQP sees the bounds as constraints 0…n−1 and the rows
 * entered after them, in the order entered. The LDP's rows of those, M, are the caller's
 * work array (the stub of codegen/mpc.py: qp_step declares its size): there they share
 * the room that the caller keeps for the linearisation, which has returned. */
static struct {
  c_float f[N], blower[C], bupper[C];
  c_float lam[N + 1], lam_star[N + 1], D[N + 1], xldl[N + 1], zldl[N + 1];
  c_float L[(N + 1) * (N + 2) / 2], u[N], xold[N], x[N];
  c_float Rinv[N * (N + 1) / 2], v[N], scaling[C], dupper[C], dlower[C];
  int WS[N + 1], sense[C];
  /* 16 bits hold an index: a constraint (< M) or an offset among J_g's nonzeros (< (M − N)·N),
   * as the static assertion above and codegen (qp_step) check */
  uint16_t row_of[C - N];      /* row of J_g of each row entered */
  uint16_t start[M - N + 1];   /* where each row of J_g starts among its nonzeros */
  /* The Jacobians' patterns, constants of the caller (codegen/mpc.py: sparse_rows): each
   * row's count of entries (< 0: J_g's row mirrors the row before it) and their columns */
  const signed char *jr_count, *jg_count;
  const unsigned char *jr_cols, *jg_cols, *jg_linear;  /* linear: J_g's row is constant */
  /* The last QP's working set in the order it was activated (constraints as bounds k < n
   * and rows n + row), and how many of its final working set's first constraints are
   * still these, their LDLᵀ factors as activated (keep_factors) */
  uint16_t activated[N + 1];
  int n_activated, n_kept;
  const signed char* kept_for;  /* the pattern of the QP those factors belong to */
  unsigned char row_kind[M - N];  /* FOLDED into a bound (fold_bound_row), MET (residual),
                                  * TO_ENTER or TO_SET_ASIDE (setup) */
  unsigned char warm[M];  /* each constraint's sense in the initial working set */
  uint16_t aside[M];      /* bounds (k < n) and rows (n + row) set aside */
  int n_aside;
  int held;               /* rows the caller's work array holds, at most C − N */
  int n1;                 /* H, R and R⁻¹ are block diagonal from n1 on (gauss_newton) */
  int factored;           /* the variables of the H that R⁻¹ factors now; 0: none */
  DAQPProblem qp;
  DAQPWorkspace work;
  DAQPSettings settings;
} ws;
static size_t refused, counts[QUADCBF_QP_COUNTS];

void quadcbf_qp_stats(size_t* workspace_bytes, size_t* refused_qps) {
  *workspace_bytes = sizeof ws;
  *refused_qps = refused;
}

void quadcbf_qp_counts(size_t* totals) {
  for (int i = 0; i < QUADCBF_QP_COUNTS; i++) totals[i] = counts[i];
}

/* The bits of an active-set mask (active_set_size), an integer below 2^53, exact in a double.
 * Taken as two 32-bit words: a 32-bit core converts a double to a 32-bit integer and counts
 * a word's bits in a few instructions, where 64 bits are library calls. */
static uint64_t mask_bits(c_float mask) {
  const uint32_t hi = (uint32_t)(mask * 0x1p-32);  /* exact: the mask is an integer */
  return (uint64_t)hi << 32 | (uint32_t)(mask - hi * 0x1p32);
}
static int popcount64(uint64_t bits) {
  return __builtin_popcount((uint32_t)bits) + __builtin_popcount((uint32_t)(bits >> 32));
}

/* Row r of J_g: its entries (from ws.start[r] among the nonzeros, and in jg_cols) and
 * whether it mirrors the row before it, the second of a softened state limit's one-sided
 * rows, whose last entry is its twin's negated. */
static int row_entries(int r) { return abs(ws.jg_count[r]); }
static int mirrored(int r) { return ws.jg_count[r] < 0; }

/* The bounds of the step dw: the NLP's bounds less the iterate, lbw − w ≤ dw ≤ ubw − w and
 * lbg − g ≤ J_g dw ≤ ubg − g (the constant bounds come from flash, not the work array). */
static c_float lbx(const c_float** arg, int i) { return arg[LBW][i] - arg[W][i]; }
static c_float ubx(const c_float** arg, int i) { return arg[UBW][i] - arg[W][i]; }
static c_float lba(const c_float** arg, int r) { return arg[LBG][r] - arg[G][r]; }
static c_float uba(const c_float** arg, int r) { return arg[UBG][r] - arg[G][r]; }

/* Row i of an upper triangle kept packed by rows, as DAQP keeps R⁻¹, indexed by column:
 * (i, j), i ≤ j, is at row_base(n, i) + j. */
static int row_base(int n, int i) { return i * n - i * (i - 1) / 2 - i; }

static int same_columns(const unsigned char* a, const unsigned char* b, int nnz) {
  for (int i = 0; i < nnz; i++)
    if (a[i] != b[i]) return 0;
  return 1;
}

/* f = 2Jᵣᵀr + c and, with `hessian`, H = 2JᵣᵀJᵣ (its upper triangle) into R⁻¹'s place, one
 * row of √2 Jᵣ at a time: a residual row touches the inputs before its step, or one slack.
 * Sets n1 with H: the variables from n1 on are each alone in their residual rows (the
 * slacks), so H is block diagonal, a dense block of the first n1 and a diagonal. */
static void gauss_newton(const c_float** arg, int n, int n_res, int hessian) {
  if (hessian)
    for (int i = 0; i < n * (n + 1) / 2; i++) ws.Rinv[i] = 0;
  for (int i = 0; i < n; i++) ws.f[i] = arg[COST][i];
  const c_float* jr = arg[JR];
  const unsigned char* cols = ws.jr_cols;
  int n1 = 0;
  for (int k = 0; k < n_res; k++) {
    const int nnz = ws.jr_count[k], last = nnz ? cols[nnz - 1] : 0;
    if (nnz > 1 && last >= n1) n1 = last + 1;
    const c_float rk = arg[RES][k];  /* held: f might alias it, for the compiler */
    for (int a = 0; a < nnz; a++) ws.f[cols[a]] += jr[a] * rk;
    if (!hessian) {
      jr += nnz, cols += nnz;
      continue;
    }
    /* The next row on the same columns (a step's x and z residuals) joins this row's
     * pass over H: each entry still adds the rows' products in row order, so H is
     * bit-identical, and is loaded and stored once for both. */
    const c_float* j2 = jr + nnz;
    const int pair = nnz > 1 && k + 1 < n_res && ws.jr_count[k + 1] == nnz
                     && same_columns(cols, cols + nnz, nnz);
    if (pair) {
      const c_float r2 = arg[RES][++k];
      for (int a = 0; a < nnz; a++) ws.f[cols[a]] += j2[a] * r2;
    }
    if (nnz && last - cols[0] == nnz - 1) {  /* contiguous columns: no indexing */
      for (int a = 0; a < nnz; a++) {
        const c_float ja = jr[a];  /* held: row[…] might alias jr, for the compiler */
        c_float* row = ws.Rinv + row_base(n, cols[a]) + cols[0];
        if (pair) {
          const c_float ka = j2[a];
          for (int b = a; b < nnz; b++) row[b] = row[b] + ja * jr[b] + ka * j2[b];
        } else {
          for (int b = a; b < nnz; b++) row[b] += ja * jr[b];
        }
      }
    } else {
      for (int a = 0; a < nnz; a++) {
        const c_float ja = jr[a];
        c_float* row = ws.Rinv + row_base(n, cols[a]);
        if (pair) {
          const c_float ka = j2[a];
          for (int b = a; b < nnz; b++)
            row[cols[b]] = row[cols[b]] + ja * jr[b] + ka * j2[b];
        } else {
          for (int b = a; b < nnz; b++) row[cols[b]] += ja * jr[b];
        }
      }
    }
    jr += (1 + pair) * nnz, cols += (1 + pair) * nnz;
  }
  if (hessian) ws.n1 = n1;
}

/* R⁻¹ with H = RᵀR, in place of H: DAQP's update_Rinv (Cholesky, then R \ I) on H packed
 * rather than dense, so that no dense copy of H exists. H is block diagonal from n1 on
 * (gauss_newton), and so are R and R⁻¹: DAQP's operations in DAQP's order, less those
 * on the entries outside the blocks, which are zero and stay zero (a third of them). */
static int factor_H(int n) {
  const int n1 = ws.n1;
  c_float* R = ws.Rinv;
  for (int i = 0, disp = 0; i < n; disp += n - i, i++) {
    const int k_end = i < n1 ? i : 0, j_end = i < n1 ? n1 - i : 1;  /* within the block */
    for (int k = 0, d2 = i; k < k_end; k++, d2 += n - k) R[disp] -= R[d2] * R[d2];
    if (R[disp] <= 0) return EXIT_NONCONVEX;  /* not positive definite */
    R[disp] = sqrt(R[disp]);
    /* rows k and k + 1 in one pass: each entry still subtracts them in order */
    int k = 0, d2 = i;
    for (; k + 1 < k_end; k += 2) {
      const int d3 = d2 + n - (k + 1);
      const c_float r_ki = R[d2], r_k2 = R[d3];  /* held: R[disp + j] might alias them */
      for (int j = 1; j < j_end; j++)
        R[disp + j] = R[disp + j] - r_ki * R[d2 + j] - r_k2 * R[d3 + j];
      d2 = d3 + n - (k + 2);
    }
    if (k < k_end) {
      const c_float r_ki = R[d2];
      for (int j = 1; j < j_end; j++) R[disp + j] -= r_ki * R[d2 + j];
    }
    for (int j = 1; j < j_end; j++) R[disp + j] /= R[disp];
    R[disp] = 1 / R[disp];  /* 1/r_ii: substitutions multiply; the diagonal block is done */
  }
  for (int k = 0; k < n1; k++) {  /* the dense block's rows, skipping their last n − n1 */
    c_float* rk = R + row_base(n, k);
    for (int j = k + 1; j < n1; j++) rk[j] *= -rk[k];
    /* rows i and i + 1 in one pass, each entry subtracting them in order */
    int i = k + 1;
    for (; i + 1 < n1; i += 2) {
      const c_float *ri = R + row_base(n, i), *ri1 = R + row_base(n, i + 1);
      const c_float r = rk[i] *= ri[i];
      rk[i + 1] -= ri[i + 1] * r;
      const c_float r1 = rk[i + 1] *= ri1[i + 1];
      for (int j = i + 2; j < n1; j++) rk[j] = rk[j] - ri[j] * r - ri1[j] * r1;
    }
    if (i < n1) rk[i] *= R[row_base(n, i) + i];  /* the last row: no entries after i */
  }
  return 1;
}

/* The columns j ≥ i of row i of R⁻¹ that can be nonzero end before this (block diagonal). */
static int row_end(int i) { return i < ws.n1 ? ws.n1 : i + 1; }

/* v = R⁻ᵀ f: DAQP's update_v in DAQP's order (`normalized`: R⁻¹'s rows scaled by the
 * bounds' scaling, divided out here), less the terms of R⁻¹'s entries outside the blocks,
 * zeros that add nothing. */
static void update_v_blocks(const c_float* f, int n, int normalized) {
  c_float* v = ws.v;
  for (int j = n - 1; j >= 0; j--) {
    const c_float* rinv = ws.Rinv + row_base(n, j);
    const c_float fj = f[j], s = normalized ? ws.scaling[j] : 1;  /* held, for the compiler */
    for (int i = row_end(j) - 1; i > j; i--) v[i] += (normalized ? rinv[i] / s : rinv[i]) * fj;
    v[j] = (normalized ? rinv[j] / s : rinv[j]) * fj;
  }
}

/* The QP point of DAQP's current LDP point u, into x (DAQP's ldp2qp_solution, skipping the
 * entries of R⁻¹ that the block diagonal makes zero). */
static void qp_point(const DAQPWorkspace* work, c_float* x) {
  const int n = work->n;
  for (int i = 0; i < n; i++) x[i] = work->u[i] - work->v[i];
  for (int i = 0; i < n; i++) {
    const c_float* rinv = work->Rinv + row_base(n, i);
    c_float xi = rinv[i] * x[i];
    for (int j = i + 1; j < row_end(i); j++) xi += rinv[j] * x[j];
    x[i] = xi / work->scaling[i];
  }
}

/* Row r of J_g at x; a mirrored row's last term is kept apart for the sign. */
static c_float row_at(const c_float** arg, int r, const c_float* x) {
  const c_float* a = arg[JG] + ws.start[r];
  const unsigned char* col = ws.jg_cols + ws.start[r];
  const int last = row_entries(r) - 1;
  if (last < 0) return 0;
  c_float ax = 0;
  for (int p = 0; p < last; p++) ax += a[p] * x[col[p]];
  const c_float term = a[last] * x[col[last]];
  return mirrored(r) ? ax - term : ax + term;
}

/* Whether ax lies within (lo, hi) with a margin: DAQP meets rows to its primal tolerance,
 * so a row within it of a bound is as good as active. The margin also keeps the choice
 * away from rounding: a row exactly at its bound (an active row of the current iterate) is
 * not set aside on one machine and entered on another. ±∞ bounds stay. */
static int met_with_margin(c_float lo, c_float hi, c_float ax) {
  const c_float margin = ws.settings.primal_tol * (1 + fabs(ax));
  return lo + margin < ax && ax < hi - margin;
}

/* Row r of J_g into the LDP as constraint k = work->m: M_k = A_r R⁻¹ normalised, and its
 * bounds d = b·scaling + M_k v (DAQP's update_M, normalize_M and update_d for one row).
 * `normalized`: R⁻¹'s rows of the simple bounds are scaled already (normalize_Rinv), and
 * are unscaled here. Returns 0 if the workspace holds no more rows (evict makes room). */
static int enter_row(const c_float** arg, int r, int normalized, int sense) {
  DAQPWorkspace* work = &ws.work;
  const int n = work->n, k = work->m;
  if (k - n == ws.held) return 0;
  c_float* mk = work->M + (size_t)(k - n) * n;
  for (int i = 0; i < n; i++) mk[i] = 0;
  const c_float* v = arg[JG] + ws.start[r];
  const unsigned char* col = ws.jg_cols + ws.start[r];
  for (int p = 0, nnz = row_entries(r); p < nnz; p++) {
    const int j = col[p];
    const c_float vp = mirrored(r) && p == nnz - 1 ? -v[p] : v[p];  /* last negated */
    const c_float aj = normalized ? vp / ws.scaling[j] : vp;
    const c_float* rinv = ws.Rinv + row_base(n, j) + j;  /* row j of R⁻¹, from column j */
    for (int i = j; i < row_end(j); i++) mk[i] += aj * rinv[i - j];
  }
  c_float norm2 = 0;
  for (int i = 0; i < n; i++) norm2 += mk[i] * mk[i];
  ws.row_of[k - n] = r;
  ws.blower[k] = lba(arg, r);
  ws.bupper[k] = uba(arg, r);
  work->m = k + 1;
  if (norm2 < ws.settings.zero_tol) {  /* DAQP ignores a zero row */
    ws.sense[k] = IMMUTABLE;
    return 1;
  }
  c_float scale = 1 / sqrt(norm2), mv = 0;
  for (int i = 0; i < n; i++) {
    mk[i] *= scale;
    mv += mk[i] * ws.v[i];
  }
  ws.scaling[k] = scale;
  ws.dupper[k] = ws.bupper[k] * scale + mv;
  ws.dlower[k] = ws.blower[k] * scale + mv;
  ws.sense[k] = sense;
  return 1;
}

/* A row with one entry that is not zero, a·x_j, is a bound on x_j: folded into it, the same
 * feasible set with no row of M. An inactive obstacle slot's safety rows are s_j ≥ 0
 * again (their other entries are 0·∂c): exactly at their bound while s_j = 0, they would
 * never be set aside. */
enum { FOLDED = 1, MET = 2, TO_ENTER = 4, TO_SET_ASIDE = 8 };  /* row_kind */
static int fold_bound_row(const c_float** arg, int r) {
  const c_float* v = arg[JG] + ws.start[r];
  const int nnz = row_entries(r);
  c_float a = 0;
  int at = 0;
  for (int p = 0; p < nnz; p++)
    if (v[p] != 0) {
      if (a != 0) return 0;  /* a second entry: a row */
      a = v[p], at = p;
    }
  if (a == 0) return 0;
  const int col = ws.jg_cols[ws.start[r] + at];
  if (mirrored(r) && at == nnz - 1) a = -a;  /* a mirrored row's last entry */
  const c_float lo = lba(arg, r) / a, hi = uba(arg, r) / a;
  ws.blower[col] = fmax(ws.blower[col], a > 0 ? lo : hi);
  ws.bupper[col] = fmin(ws.bupper[col], a > 0 ? hi : lo);
  return 1;
}

/* The active set as masks (codegen/mpc.py: active_set_size): bit k of the first `words`
 * doubles, constraint k is in the working set; of the next `words`, at its lower bound. */
static int words_of(int constraints) { return (constraints + MASK_BITS - 1) / MASK_BITS; }

enum { ACTIVE_WORDS = 2 * ((M + MASK_BITS - 1) / MASK_BITS) };

/* DAQP's sense of each constraint in the initial working set, its masks' bits `act`, into
 * ws.warm: a walk over the few set bits, not a test of each constraint's (64-bit shifts and
 * divisions on a 32-bit core). */
static void warm_senses(const uint64_t* act, int words, int constraints) {
  for (int k = 0; k < constraints; k++) ws.warm[k] = 0;
  for (int i = 0; i < words; i++)
    for (int h = 0; h < 2; h++)
      for (uint32_t b = (uint32_t)(act[i] >> 32 * h); b; b &= b - 1) {
        const int bit = 32 * h + __builtin_ctz(b), k = MASK_BITS * i + bit;
        if (k < constraints) ws.warm[k] = act[words + i] >> bit & 1 ? ACTIVE + LOWER : ACTIVE;
      }
}

/* The bits of the initial working set's masks, `words` of each half: the previous QP's of
 * this solve as they are; with SHIFT, the previous control step's final set, given from
 * outside, where constraint j's state goes to constraint active_to[j] (codegen/mpc.py:
 * shifted_constraints; < 0: none). A word given that is not a mask (an integer in
 * [0, 2^52): not NaN, nor garbage) holds no constraint, and a set naming more rows than
 * the workspace holds is dropped (a cold start), as setup must enter them all. */
static void initial_active(const c_float** arg, int n, int words, int constraints,
                           uint64_t* act) {
  if (arg[SHIFT][0] == 0) {
    for (int i = 0; i < 2 * words; i++) act[i] = mask_bits(arg[ACTIVE0][i]);
    return;
  }
  uint64_t given[ACTIVE_WORDS];
  for (int i = 0; i < 2 * words; i++) {
    const c_float mask = arg[ACTIVE0][i];
    given[i] = mask >= 0 && mask < 0x1p52 && mask == floor(mask) ? mask_bits(mask) : 0;
    act[i] = 0;
  }
  for (int i = 0; i < words; i++)
    for (int h = 0; h < 2; h++)
      for (uint32_t b = (uint32_t)(given[i] >> 32 * h); b; b &= b - 1) {
        const int j = MASK_BITS * i + 32 * h + __builtin_ctz(b);
        const int k = j < constraints ? (int)arg[ACTIVE_TO][j] : -1;
        if (k < 0) continue;
        const uint64_t bit = (uint64_t)1 << (k % MASK_BITS);
        act[k / MASK_BITS] |= bit;
        if (given[words + i] >> (j % MASK_BITS) & 1) act[words + k / MASK_BITS] |= bit;
      }
  int rows = -popcount64(act[0] & (((uint64_t)1 << n) - 1));  /* n ≤ MASK_BITS: word 0 */
  for (int i = 0; i < words; i++) rows += popcount64(act[i]);
  if (rows > ws.held)
    for (int i = 0; i < 2 * words; i++) act[i] = 0;
}

/* Constraint k of DAQP's as a bound (k < n) or a row of J_g (n + row): its name across QPs,
 * whose rows entered are numbered anew. */
static int constraint_id(int n, int k) { return k < n ? k : n + ws.row_of[k - n]; }

/* DAQP's activate_constraints, keeping the LDLᵀ factors of the previous QP of the solve for
 * the first constraints of the working set where they are the same constraints, in the
 * same order, with the same rows of M: bounds (their rows of R⁻¹, the fixed Hessian's)
 * and linear rows (constant J_g). DAQP's update_LDL_add would compute those factors anew
 * from the same rows, in the same order: the same bits. DAQP's pivoting (pivot_last) is
 * left to DAQP from the first constraint where it would pivot. `kept`: the previous QP's
 * constraints (ws.activated) whose factors are in place, 0 if none. */
static int activate_warm(DAQPWorkspace* work, int n, int kept) {
  int same = 0;  /* the first constraints activated so far whose factors are kept */
  for (int k = 0; k < work->m; k++) {
    if (!IS_ACTIVE(k)) continue;
    const int id = constraint_id(n, k), i = work->n_active;
    const c_float lam = IS_LOWER(k) ? -1.0 : 1.0;
    if (same == i && i < kept && ws.activated[i] == id
        && (k < n || ws.jg_linear[id - n])
        && !(i > 0 && work->D[i - 1] < work->settings->pivot_tol
             && work->D[i - 1] < work->D[i])) {
      work->WS[i] = k, work->lam[i] = lam;  /* add_constraint, its factors in place */
      work->n_active = ++same;
      counts[6]++;
      continue;
    }
    add_constraint(work, k, lam);
    if (work->sing_ind != EMPTY_IND) {
      for (; k < work->m; k++) SET_INACTIVE(k);  /* as activate_constraints */
      return EXIT_OVERDETERMINED_INITIAL;
    }
  }
  return 1;
}

/* setup_daqp of DAQP 0.5.1 (setup_daqp_ldp, update_ldp) on the static workspace, with the
 * previous QP's active set as the initial working set, and with the bounds and rows that
 * x = 0 meets (with a margin) and the previous QP did not hold active set aside: in an
 * SQP, x = 0 is the current iterate, whose inactive rows mostly stay inactive. A bound set
 * aside is marked IMMUTABLE, which DAQP's iteration skips; a row set aside is not entered.
 * With `hessian`, H (built by gauss_newton) is factored and R⁻¹'s rows of the bounds
 * normalised; without, the previous QP's R⁻¹, normalised, and its scaling serve again.
 * Returns DAQP's flag (< 0: failed). */
static int setup(const c_float** arg, int n, int rows, c_float* M_rows, int hessian,
                 int kept) {
  DAQPWorkspace* work = &ws.work;
  daqp_default_settings(&ws.settings);
  ws.qp = (DAQPProblem){.n = n, .m = n + rows, .ms = n, .f = ws.f,
                        .blower = ws.blower, .bupper = ws.bupper, .sense = ws.sense};
  *work = (DAQPWorkspace){.qp = &ws.qp, .n = n, .m = n, .ms = n, .M = M_rows,
                          .dupper = ws.dupper, .dlower = ws.dlower, .Rinv = ws.Rinv,
                          .v = ws.v, .sense = ws.sense, .scaling = ws.scaling,
                          .x = ws.u, .xold = ws.xold, .lam = ws.lam, .lam_star = ws.lam_star,
                          .u = ws.u, .L = ws.L, .D = ws.D, .xldl = ws.xldl, .zldl = ws.zldl,
                          .WS = ws.WS, .settings = &ws.settings};
  reset_daqp_workspace(work);
  const int words = words_of(n + rows);
  uint64_t act[ACTIVE_WORDS];  /* the masks' bits, taken once */
  initial_active(arg, n, words, n + rows, act);
  warm_senses(act, words, n + rows);
  ws.n_aside = 0;
  for (int i = 0; i < n; i++) ws.blower[i] = lbx(arg, i), ws.bupper[i] = ubx(arg, i);
  int folded = 0;
  for (int r = 0, p = 0; r < rows; r++) {
    ws.start[r] = mirrored(r) ? ws.start[r - 1] : p;  /* a mirrored row's entries: its twin's */
    p += mirrored(r) ? 0 : row_entries(r);
    ws.row_kind[r] = fold_bound_row(arg, r) ? FOLDED : 0;
    folded += ws.row_kind[r] == FOLDED;
  }
  for (int i = 0; i < n; i++) {  /* the bounds, with DAQP's validity check */
    if (hessian) ws.scaling[i] = 1;
    const c_float diff = ws.bupper[i] - ws.blower[i];
    if (diff < -ws.settings.primal_tol) return EXIT_INFEASIBLE;
    ws.sense[i] = diff < ws.settings.zero_tol ? ACTIVE + IMMUTABLE : ws.warm[i];
    if (!ws.sense[i] && met_with_margin(ws.blower[i], ws.bupper[i], 0)) {
      ws.sense[i] = IMMUTABLE;
      ws.aside[ws.n_aside++] = i;
    }
  }
  if (hessian) {
    const int flag = factor_H(n);
    if (flag < 0) return flag;
  }
  update_v_blocks(ws.f, n, !hessian);  /* without `hessian`, R⁻¹ as normalised before */
  /* First the rows that must be entered (equalities, the previous active set), then those
   * that x = 0 does not meet with the margin (marked TO_ENTER by the first pass), while
   * there is room: the others are set aside, checked at the solution. */
  for (int r = 0; r < rows; r++) {
    if (ws.row_kind[r] == FOLDED) continue;
    const c_float lo = lba(arg, r), hi = uba(arg, r);
    if (hi - lo < -ws.settings.primal_tol) return EXIT_INFEASIBLE;
    const int sense = hi - lo < ws.settings.zero_tol ? ACTIVE + IMMUTABLE : ws.warm[n + r];
    if (sense == 0) {
      ws.row_kind[r] = met_with_margin(lo, hi, 0) ? TO_SET_ASIDE : TO_ENTER;
    } else if (!enter_row(arg, r, !hessian, sense)) {
      refused++;
      return EXIT_OVERDETERMINED_INITIAL;
    }
  }
  for (int r = 0; r < rows; r++) {
    if (ws.row_kind[r] == TO_ENTER && enter_row(arg, r, !hessian, 0)) continue;
    if (ws.row_kind[r] & (TO_ENTER | TO_SET_ASIDE)) ws.aside[ws.n_aside++] = n + r;
  }
  counts[0]++;
  counts[1] += n + rows;
  counts[2] += n + rows - folded - ws.n_aside;
  if (hessian) {
    normalize_Rinv(work);
    ws.factored = n;
  }
  /* d of the bounds: DAQP's update_d (that of the rows entered is set above) */
  for (int i = 0; i < n; i++) {
    const c_float* rinv = ws.Rinv + row_base(n, i);
    c_float rv = 0;
    for (int j = i; j < row_end(i); j++) rv += rinv[j] * ws.v[j];
    ws.dupper[i] = ws.bupper[i] * ws.scaling[i] + rv;
    ws.dlower[i] = ws.blower[i] * ws.scaling[i] + rv;
  }
  int flag = activate_warm(work, n, kept);
  if (flag <= 0) {
    /* The previous active set is singular here: start from the equality constraints only. */
    for (int k = 0; k < work->m; k++)
      if (!IS_IMMUTABLE(k)) ws.sense[k] &= ~(ACTIVE + LOWER);
    reset_daqp_workspace(work);
    flag = activate_constraints(work);
  }
  for (int i = 0; i < work->n_active; i++) ws.activated[i] = constraint_id(n, work->WS[i]);
  ws.n_activated = work->n_active;
  return flag;
}

/* After a QP solved with the fixed Hessian: how many of the constraints activated first
 * still open the working set, their factors as activated. DAQP only appends to its LDLᵀ
 * factors or changes them from a constraint removed on (update_LDL_remove), which moves
 * every later one up a place: a constraint in its place of activation with all before it
 * has its factors of then. */
static void keep_factors(int n) {
  const DAQPWorkspace* work = &ws.work;
  int kept = 0;
  while (kept < work->n_active && kept < ws.n_activated
         && ws.activated[kept] == constraint_id(n, work->WS[kept]))
    kept++;
  ws.n_kept = kept;
  ws.kept_for = ws.jg_count;
}

/* Room for one more row in a full workspace: an entered row that is not in DAQP's working
 * set and that x meets with the margin leaves (to the rows set aside, checked again like
 * them), and the last row entered takes its number. A constraint with no multiplier
 * changes neither DAQP's point nor its factors, which follow the working set, not the
 * numbering. Returns 0 if no row can leave. */
static int evict(const c_float** arg, const c_float* x) {
  DAQPWorkspace* work = &ws.work;
  const int n = work->n, last = work->m - 1;
  for (int e = last; e >= n; e--) {
    const int r = ws.row_of[e - n];
    if (ws.sense[e] & ACTIVE || !met_with_margin(lba(arg, r), uba(arg, r), row_at(arg, r, x)))
      continue;
    ws.aside[ws.n_aside++] = n + r;
    if (e != last) {
      for (int i = 0; i < n; i++) work->M[(e - n) * n + i] = work->M[(last - n) * n + i];
      ws.blower[e] = ws.blower[last], ws.bupper[e] = ws.bupper[last];
      ws.dlower[e] = ws.dlower[last], ws.dupper[e] = ws.dupper[last];
      ws.scaling[e] = ws.scaling[last], ws.sense[e] = ws.sense[last];
      ws.row_of[e - n] = ws.row_of[last - n];
      for (int i = 0; i < work->n_active; i++)
        if (work->WS[i] == last) work->WS[i] = e;
    }
    work->m = last;
    return 1;
  }
  return 0;
}

/* The largest violation of the QP's bounds and rows by its solution x, each row relative to
 * 1 + the 1-norm of its row of J_g, as DAQP judges rows after normalising them. NaN if x
 * is not finite. */
static c_float residual(const c_float** arg, int n, int rows, const c_float* x) {
  c_float worst = 0;
  int finite = 1;
  for (int i = 0; i < n; i++) {
    finite &= isfinite(x[i]);
    worst = fmax(worst, fmax(lbx(arg, i) - x[i], x[i] - ubx(arg, i)));
  }
  /* The rows still set aside were met with the margin at this very point by the last
   * round's check: below their bounds, they cannot raise `worst` above 0, and are skipped. */
  for (int a = 0; a < ws.n_aside; a++)
    if (ws.aside[a] >= n) ws.row_kind[ws.aside[a] - n] |= MET;
  for (int r = 0; r < rows; r++) {
    if (ws.row_kind[r] & MET) continue;
    const c_float* a = arg[JG] + ws.start[r];
    c_float scale = 1;
    for (int p = 0, nnz = row_entries(r); p < nnz; p++) scale += fabs(a[p]);
    const c_float ax = row_at(arg, r, x);
    worst = fmax(worst, fmax(lba(arg, r) - ax, ax - uba(arg, r)) / scale);
  }
  return finite ? worst : NAN;
}

/* The QP step of the generated SQP (codegen/mpc.py: qp_step). DAQP solves with the bounds
 * and rows entered; those set aside are checked at its solution, those not met with the
 * margin are entered, and DAQP continues from its working set, until all are met. A
 * solution of the rows entered that meets those set aside is optimal for the whole QP (it
 * is strictly convex), with no multiplier on the rows set aside: the result is DAQP's on
 * all rows, reached on fewer. Returns non-zero if the QP is refused or DAQP fails. */
int quadcbf_qp(const c_float** arg, c_float** res, const signed char* jr_count,
               const unsigned char* jr_cols, const signed char* jg_count,
               const unsigned char* jg_cols, const unsigned char* jg_linear, c_float* w) {
  const int n = (int)arg[DIMS][0], rows = (int)arg[DIMS][1], n_res = (int)arg[DIMS][2];
  ws.held = (int)arg[DIMS][3];  /* w holds `held` rows of M */
  if (n < 1 || n > N || rows < 0 || rows > M - N || ws.held < 0 || ws.held > C - N) {
    refused++;  /* the arrays hold M − N rows, C − N of them entered */
    return 1;
  }
  ws.jr_count = jr_count, ws.jr_cols = jr_cols, ws.jg_count = jg_count, ws.jg_cols = jg_cols;
  ws.jg_linear = jg_linear;
  DAQPWorkspace* work = &ws.work;
  /* The Hessian kept from an earlier QP of the same size (the SQP's fixed Hessian), else
   * built from this one's Jᵣ */
  const int hessian = arg[HESSIAN][0] != 0 || ws.factored != n;
  if (hessian) ws.factored = 0;  /* R⁻¹'s place holds H until it is factored */
  gauss_newton(arg, n, n_res, hessian);
  /* The previous QP's factors serve if it was of this solve and as this one, normalised */
  const int kept = !hessian && ws.kept_for == jg_count ? ws.n_kept : 0;
  ws.n_kept = 0;  /* until this QP is solved */
  int flag = setup(arg, n, rows, w, hessian, kept), iterations = 0, at_x = 0;  /* x: DAQP's */
  /* Each round enters a broken row, but eviction returns rows to those set aside, so the
   * rounds are capped too: more than one per bound and row is a cycle, refused. */
  for (int round = 0; flag > 0; round++) {
    if (round > n + rows) {
      refused++;
      flag = EXIT_CYCLE;
      break;
    }
    flag = daqp_ldp(work);
    iterations += work->iterations;
    at_x = 0;
    if (flag <= 0 || ws.n_aside == 0) break;
    qp_point(work, ws.x);
    at_x = 1;
    int kept = 0, broken = 0, full = 0;
    for (int a = 0; a < ws.n_aside; a++) {  /* evict appends to the list: checked too */
      const int k = ws.aside[a];
      if (k < n ? met_with_margin(ws.blower[k], ws.bupper[k], ws.x[k])
                : met_with_margin(lba(arg, k - n), uba(arg, k - n), row_at(arg, k - n, ws.x))) {
        ws.aside[kept++] = k;
        continue;
      }
      if (k < n) {
        SET_MUTABLE(k);
      } else if (!enter_row(arg, k - n, 1, 0)
                 && !(evict(arg, ws.x) && enter_row(arg, k - n, 1, 0))) {
        ws.aside[kept++] = k;  /* no room now: checked again at the next solution */
        full = 1;
        continue;
      }
      broken++;
    }
    ws.n_aside = kept;
    counts[2] += broken;
    counts[3]++;
    if ((size_t)(work->m - n) > counts[5]) counts[5] = work->m - n;
    if (broken == 0) {
      if (full) {  /* broken rows, and no room for any */
        refused++;
        flag = EXIT_OVERDETERMINED_INITIAL;
      }
      break;
    }
  }
  counts[4] += iterations;
  if (flag != EXIT_OPTIMAL) return 1;
  if (!hessian) keep_factors(n);  /* with `hessian`, its rows of M were not normalised */
  if (!at_x) qp_point(work, ws.x);  /* the point the rows set aside were checked at */
  if (res[DW]) for (int i = 0; i < n; i++) res[DW][i] = ws.x[i];
  if (res[ACTIVE_SET]) {
    const int words = words_of(n + rows);
    uint64_t mask[ACTIVE_WORDS] = {0};
    for (int i = 0; i < work->n_active; i++) {
      const int k = work->WS[i], c = k < n ? k : n + ws.row_of[k - n];
      const uint64_t bit = (uint64_t)1 << (c % MASK_BITS);
      mask[c / MASK_BITS] |= bit;
      if (IS_LOWER(k)) mask[words + c / MASK_BITS] |= bit;
    }
    for (int i = 0; i < 2 * words; i++) res[ACTIVE_SET][i] = (c_float)mask[i];
  }
  if (res[RESIDUAL]) res[RESIDUAL][0] = residual(arg, n, rows, ws.x);
  return 0;
}

#ifdef QUADCBF_QP_NO_HEAP
/* A build with no heap (the Cortex-M images; CMake's QUADCBF_NO_HEAP). DAQP's allocating
 * functions are not called, but its objects still name malloc and free: linked with
 * -Wl,--wrap=malloc,--wrap=free they resolve to these instead of the C library's allocator.
 * Never called; a call would count as a refused QP. */
void* __wrap_malloc(size_t n) {
  (void)n;
  refused++;
  return NULL;
}
void __wrap_free(void* p) { (void)p; }
#endif

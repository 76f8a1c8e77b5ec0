/* The wall detour, onboard: the reference taken round groups of overlapping keep-outs.
 *
 * 2D only, in the x–z plane; every length is in metres, every time in seconds.
 * C11, no heap, no I/O, no recursion, no variable-length arrays: the work memory is one
 * static block in quadcbf_detour.c sized by the maxima below, so a call is NOT reentrant
 * (one call at a time: the MPC step and the closed-form step run in one task). Needs
 * only the compiler's builtins (fabs, sqrt: build with -fno-math-errno for no libm call)
 * and memcpy, which GCC may emit for struct copies.
 *
 * What it does (docs/mpc.md, "Wall detour"; docs/deviations.md):
 *  - Keep-outs are axis-aligned ellipses (centre, semi-axes). Each is sampled at the 64
 *    boundary points c + a·(cos 2πk/64, sin 2πk/64), k = 0…63 (quadcbf_detour_unit).
 *  - Two keep-outs overlap when a sample of one lies strictly inside the other
 *    (Σ ((p − c)/a)² < 1); a group is a set of two or more joined by a chain of overlaps.
 *  - A group is reached when the reference's polyline (ref, then ahead) enters one of its
 *    keep-outs. A reached group is passed along a line: through ref[0] along the travel at
 *    the call where it was first reached, on one side of that line.
 *  - The detour is the convex hull of the group's samples and of two points on the line,
 *    as far before and after the group (along the line) as the group reaches across the
 *    line on the chosen side (ramps of at most 45°); the one after comes no further than a
 *    held end of the reference (the polyline's last two points equal), unless that lies
 *    before the group's back. The side is the nearer one: +1 (along n = (−d_z, d_x), d
 *    the unit direction) when the group's reach on that side is at most its reach on the
 *    other. A group lying wholly to one side of its line (or touching it) has no detour.
 *  - Each ref point strictly inside the hull is moved along side·n to the hull's edge;
 *    every other point is returned unchanged, bit for bit. Groups are taken in order of
 *    decreasing lowest member index (the order the Python reference took them), each on
 *    the points as the groups before it left them.
 *  - `passing` holds, between calls, each group that moved a point at the last call, with
 *    its line and side: such a group keeps them (and is detoured without being reached
 *    again, and even when the reference is held) until a call moves none of its points;
 *    then it is forgotten, and reached afresh. A held reference (no travel) starts no
 *    detour of a group that is not being passed.
 *
 * The callers (as quadcbf_mpc_step.c and harness/controllers.py's ClosedFormCBF's
 * detoured and _detour_window do it; T the MPC's period, N its horizon, m =
 * detour_margin_m = 0.1 m):
 *  - Static obstacles: quadcbf_detour_static over every obstacle given to the controller
 *    (all of them, not only the K slots': a group must not change with the selection),
 *    span N·T, margin m; pass their positions, keep-outs and their indices as ids. With
 *    fewer than 2 the call moves nothing and empties `passing` (no special case needed).
 *  - MPC, before each solve at time t: ref = the horizon's N reference positions
 *    (t + T … t + N·T), ahead = the 2N after them, travel = ref[N−1] − ref[0], axes =
 *    (δ + r)·shape + m (shape (1, 1) for MPC-DC, mpc.cbf_shape for the CBF variants);
 *    out: the positions the NLP is handed (θ_ref untouched). One `passing` per controller.
 *  - Closed form, once per MPC period k (at its first control step whose reference is not
 *    held): start = k·T, path = the reference's positions at start + i·T, i = 0 … 3N−1,
 *    ref = path[0 … N), ahead = path[N … 3N), travel = path[N−1] − path[0], axes = the
 *    rest keep-outs a√δ + s(r + r_vehicle) (cbf_keep_out) + m. The window is out[0],
 *    out[1]; it moved if either differs from path[0], path[1]. Then at each control step
 *    t of period k whose reference is not held: if it moved, the reference is
 *    quadcbf_detour_along({out[0], out[1]}, start, T, t), else as given (bit for bit).
 *
 * Domain: every coordinate finite with |·| ≤ QUADCBF_DETOUR_COORD_MAX_M, every semi-axis
 * in (0, QUADCBF_DETOUR_COORD_MAX_M]. Outside it the call refuses (see the return codes).
 * Degenerate inputs inside it (coincident or collinear keep-outs, points on the line, a
 * tiny travel, one keep-out, 32 keep-outs in one group) give finite output.
 *
 * Host and target agree bit for bit when built without floating-point contraction
 * (-ffp-contract=off: GCC's default under -std=c11; no fused multiply-add): the code uses
 * only + − × ÷, sqrt (correctly rounded) and comparisons, and the sample angles are the
 * constant table quadcbf_detour_unit, not calls of cos/sin, whose libm results differ. */
#ifndef QUADCBF_DETOUR_H
#define QUADCBF_DETOUR_H

#include "quadcbf_config.h" /* QUADCBF_OBSTACLES_MAX: keep-outs in one call */

#ifndef QUADCBF_DETOUR_REF_MAX
#define QUADCBF_DETOUR_REF_MAX 48  /* the horizon's points, n_ref */
#endif
#ifndef QUADCBF_DETOUR_AHEAD_MAX
#define QUADCBF_DETOUR_AHEAD_MAX (2 * QUADCBF_DETOUR_REF_MAX)  /* n_ahead: 2 horizons */
#endif
#define QUADCBF_DETOUR_SAMPLES 64  /* boundary samples of each keep-out */
#define QUADCBF_DETOUR_GROUPS_MAX (QUADCBF_OBSTACLES_MAX / 2)  /* a group has ≥ 2 */
#define QUADCBF_DETOUR_TRAVEL_MIN_M 1e-6  /* a travel this short or shorter: held */
#define QUADCBF_DETOUR_COORD_MAX_M 1e6    /* the domain of every length, m */

#define QUADCBF_DETOUR_EINVAL (-1)  /* refused: bad size, pointer, value or `passing` */

#ifdef __cplusplus
extern "C" {
#endif

/* One group being passed. */
typedef struct {
  int n_ids;                       /* its keep-outs: 2 … QUADCBF_OBSTACLES_MAX */
  int ids[QUADCBF_OBSTACLES_MAX];  /* their ids, ascending (the group's key) */
  double origin[2];                /* m: ref[0] at the call that first reached it */
  double direction[2];             /* m: the travel given then (not normalised) */
  int side;                        /* +1 or −1: along ±n, n = (−d_z, d_x), d = unit direction */
} quadcbf_detour_group;

/* The groups being passed: the caller's state, kept between calls (one per controller).
 * Zero it to start (or after the keep-outs or their ids change meaning):
 * quadcbf_detour_reset. */
typedef struct {
  int count;  /* 0 … QUADCBF_DETOUR_GROUPS_MAX */
  quadcbf_detour_group group[QUADCBF_DETOUR_GROUPS_MAX];
} quadcbf_detour_passing;

/* The boundary samples' unit vectors: {cos, sin} of the double k·(2π/64) (numpy's
 * linspace), as glibc's cos and sin give them (numpy's values, which the Python reference
 * used), written out as constants so that every build has the same ones. */
extern const double quadcbf_detour_unit[QUADCBF_DETOUR_SAMPLES][2];

void quadcbf_detour_reset(quadcbf_detour_passing* passing);

/* The wall detour of the horizon's reference positions.
 *   ref      (n_ref × 2, x z, m): the horizon's reference positions; 1 ≤ n_ref ≤ REF_MAX.
 *   ahead    (n_ahead × 2, m): the reference's positions after the horizon (both callers:
 *            the next two horizons), only to judge whether a group is reached and where the
 *            reference holds; NULL with n_ahead = 0. 0 ≤ n_ahead ≤ AHEAD_MAX.
 *   centres, axes (n × 2, m): the keep-outs' centres and semi-axes (> 0); 0 ≤ n ≤
 *            OBSTACLES_MAX. Only static obstacles belong here (quadcbf_detour_static).
 *   ids      (n): each keep-out's id, distinct, the same for the same obstacle from call
 *            to call (the callers: its index among all the obstacles given to the
 *            controller); NULL: 0 … n−1.
 *   travel   (2, m): the reference's travel over the horizon, ref[n_ref−1] − ref[0] (both
 *            callers), the direction of the line a newly reached group is passed along;
 *            NULL or no longer than TRAVEL_MIN_M: a held reference, which starts no detour.
 *   passing  the groups being passed, read and replaced; NULL: none, nothing kept.
 *   out      (n_ref × 2, m): the detoured positions; may be ref itself.
 * Returns the number of points of out that differ from ref (≥ 0), or QUADCBF_DETOUR_EINVAL:
 * an argument outside its domain or an invalid `passing`; then out is ref copied (when
 * both are non-NULL and n_ref is in range) and `passing` is left as it was.
 *
 * Work: bounded by the maxima, no loop unbounded. With n keep-outs, P = n_ref + n_ahead
 * points and a group of g keep-outs, at most:
 *   overlap: n(n−1)/2 pairs, each a box test, two bounding-circle tests and, for pairs
 *     neither rejects, 2 × 64 sample tests (2 divisions each);
 *   per group: its reach, g(2P − 1) point and segment tests (only for a group not being
 *     passed, with a travel); its extent, 30 sample values a keep-out; each of its two
 *     hull chains, g merge steps of ≤ 33j + 35 points at step j (Σ ≤ 33g²/2 + 36g points);
 *     its facets, ≤ 66g + 4 edges, each tested against ≤ n_ref points; over all groups
 *     Σg ≤ n.
 * Built for a Cortex-M7 (-O2 -fno-math-errno) it gives the host build's outputs bit for
 * bit. Its instruction counts are not written by a shipped benchmark (`quadcbf profile
 * --target cortex-m7` counts the generated controllers'); the bound above is the
 * guarantee.
 * Memory: static, ~40 KB at the defaults (two chains of 33·OBSTACLES_MAX + 2 points);
 * quadcbf_wall_detour_on (quadcbf_detour_work.h) takes a block of the caller's instead.
 * Stack: < 1 KB. */
int quadcbf_wall_detour(const double* ref, int n_ref, const double* ahead, int n_ahead,
                        const double* centres, const double* axes, const int* ids, int n,
                        const double* travel, quadcbf_detour_passing* passing,
                        double* out);

/* The obstacles the wall detour takes as static (the MPC step's rule): those whose drift
 * |v|·span_s + ½|a|·span_s² over span_s (the callers: the MPC's horizon N·T) is below
 * margin_m (the detour margin). vel and acc point at obstacle 0's velocity (m/s) and
 * acceleration (m/s²), x z; obstacle i's are `stride` doubles further (slot rows x z vx vz
 * ax az r active: vel = rows + 2, acc = rows + 4, stride = 8). Writes their indices,
 * ascending, to index (n) and returns how many; a non-finite velocity or acceleration is
 * not static. 0 for n < 0 or a NULL pointer (index may be NULL only when n = 0). */
int quadcbf_detour_static(const double* vel, const double* acc, int stride, int n,
                          double span_s, double margin_m, int* index);

/* The closed form's reference between a detour window's first two points (along_window):
 * window = {x0, z0, x1, z1} (m), the detoured points at start_s and start_s + step_s;
 * writes [O_d, Ȯ_d, Ö_d] = {x, z, vx, vz, 0, 0} at time t_s to ref (6): constant
 * velocity (p1 − p0)/step_s (step_s > 0: the MPC's period). */
void quadcbf_detour_along(const double window[4], double start_s, double step_s, double t_s,
                          double ref[6]);

#ifdef __cplusplus
}
#endif

#endif

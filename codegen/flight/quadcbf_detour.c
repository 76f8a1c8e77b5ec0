/* The wall detour, onboard (quadcbf_detour.h says what it does). Ported from
 * harness/controllers.py's wall_detour and its helpers (overlapping_groups,
 * segments_enter, detour_hull, push_out), with the same arithmetic where it decides
 * anything, so the two agree to rounding (the hull's facets are Qhull's there).
 *
 * The convex hull is Andrew's monotone chain, built per chain (lower, upper) by merging in
 * one keep-out at a time: a keep-out's 33 samples of one half are already sorted by x
 * (cos is monotone over each half), so each step is one linear merge of the chain so far
 * with those 33 points inside the monotone pass, and the chain stays short (the hull's
 * vertices so far, typically 35–70 however many keep-outs). Only a keep-out's lower half
 * (k = 32 … 64) can hold lower-chain vertices of the union (a vertex of the union's hull is
 * a vertex of its own keep-out's polygon, extreme in the same direction), and likewise the
 * upper half for the upper chain. The chain's points before the merged half are kept as
 * they are, and those after it once they follow as before; a keep-out lying wholly beyond
 * the chain so far is not merged. The hull's facets are then applied to the ref points
 * chain by chain, so one chain is in memory at a time. */
#include "quadcbf_detour_work.h"

#include <math.h>

/* fabs and sqrt as the compiler's own (one instruction each; sqrt with -fno-math-errno):
 * under -ffreestanding fabs and sqrt would be calls of the C library's. */
#if defined(__GNUC__)
#define FABS(x) __builtin_fabs(x)
#define SQRT(x) __builtin_sqrt(x)
#else
#define FABS(x) fabs(x)
#define SQRT(x) sqrt(x)
#endif

#define HALF QUADCBF_DETOUR_HALF            /* samples of one half: 33 */
#define CHAIN_MAX QUADCBF_DETOUR_CHAIN_MAX   /* a chain's vertices at most */
#define PATH_MAX_POINTS QUADCBF_DETOUR_PATH_MAX
#define NORM_SAFE 1e-150  /* below: normalise by the larger component first (no underflow) */

typedef quadcbf_detour_pt pt;

_Static_assert(QUADCBF_DETOUR_SAMPLES == 64, "the unit table has 64 rows");
_Static_assert(QUADCBF_OBSTACLES_MAX >= 2 && QUADCBF_OBSTACLES_MAX <= 4096, "keep-outs");
_Static_assert(QUADCBF_DETOUR_REF_MAX >= 1 && QUADCBF_DETOUR_AHEAD_MAX >= 0, "sizes");

const double quadcbf_detour_unit[QUADCBF_DETOUR_SAMPLES][2] = {
    {1.0, 0.0}, {0.9951847266721969, 0.0980171403295606},
    {0.9807852804032304, 0.19509032201612825}, {0.9569403357322088, 0.29028467725446233},
    {0.9238795325112867, 0.3826834323650898}, {0.881921264348355, 0.47139673682599764},
    {0.8314696123025452, 0.5555702330196022}, {0.773010453362737, 0.6343932841636455},
    {0.7071067811865476, 0.7071067811865475}, {0.6343932841636455, 0.773010453362737},
    {0.5555702330196023, 0.8314696123025452}, {0.4713967368259978, 0.8819212643483549},
    {0.38268343236508984, 0.9238795325112867}, {0.29028467725446233, 0.9569403357322089},
    {0.19509032201612833, 0.9807852804032304}, {0.09801714032956077, 0.9951847266721968},
    {6.123233995736766e-17, 1.0}, {-0.09801714032956065, 0.9951847266721969},
    {-0.1950903220161282, 0.9807852804032304}, {-0.29028467725446216, 0.9569403357322089},
    {-0.3826834323650897, 0.9238795325112867}, {-0.4713967368259977, 0.881921264348355},
    {-0.555570233019602, 0.8314696123025455}, {-0.6343932841636454, 0.7730104533627371},
    {-0.7071067811865475, 0.7071067811865476}, {-0.773010453362737, 0.6343932841636455},
    {-0.8314696123025453, 0.5555702330196022}, {-0.8819212643483549, 0.47139673682599786},
    {-0.9238795325112867, 0.3826834323650899}, {-0.9569403357322088, 0.2902846772544624},
    {-0.9807852804032304, 0.1950903220161286}, {-0.9951847266721968, 0.09801714032956083},
    {-1.0, 1.2246467991473532e-16}, {-0.9951847266721969, -0.09801714032956059},
    {-0.9807852804032304, -0.19509032201612836}, {-0.9569403357322089, -0.2902846772544621},
    {-0.9238795325112868, -0.38268343236508967}, {-0.881921264348355, -0.47139673682599764},
    {-0.8314696123025455, -0.555570233019602}, {-0.7730104533627371, -0.6343932841636453},
    {-0.7071067811865477, -0.7071067811865475}, {-0.6343932841636459, -0.7730104533627367},
    {-0.5555702330196022, -0.8314696123025452}, {-0.47139673682599786, -0.8819212643483549},
    {-0.38268343236509034, -0.9238795325112865}, {-0.29028467725446244, -0.9569403357322088},
    {-0.19509032201612866, -0.9807852804032303}, {-0.09801714032956045, -0.9951847266721969},
    {-1.8369701987210297e-16, -1.0}, {0.09801714032956009, -0.9951847266721969},
    {0.1950903220161283, -0.9807852804032304}, {0.29028467725446205, -0.9569403357322089},
    {0.38268343236509, -0.9238795325112866}, {0.4713967368259976, -0.881921264348355},
    {0.5555702330196018, -0.8314696123025455}, {0.6343932841636456, -0.7730104533627369},
    {0.7071067811865474, -0.7071067811865477}, {0.7730104533627367, -0.6343932841636459},
    {0.8314696123025452, -0.5555702330196022}, {0.8819212643483548, -0.4713967368259979},
    {0.9238795325112865, -0.3826834323650904}, {0.9569403357322088, -0.2902846772544625},
    {0.9807852804032303, -0.19509032201612872}, {0.9951847266721969, -0.0980171403295605},
};

/* The work memory: the caller's (quadcbf_wall_detour_on) or a static block
 * (quadcbf_wall_detour); no heap, no large stack frame. W is the call's. */
static quadcbf_detour_work* work_now;
#define W (*work_now)

static int in_domain(double v) { return FABS(v) <= QUADCBF_DETOUR_COORD_MAX_M; } /* NaN: 0 */

static int lex_less(pt a, pt b) { return a.x < b.x || (a.x == b.x && a.z < b.z); }

static int same(pt a, pt b) { return a.x == b.x && a.z == b.z; }

static pt sample(const double* centres, const double* axes, int i, int k) {
  pt p;
  p.x = centres[2 * i] + axes[2 * i] * quadcbf_detour_unit[k][0];
  p.z = centres[2 * i + 1] + axes[2 * i + 1] * quadcbf_detour_unit[k][1];
  return p;
}

/* (x, z) scaled to unit length in *u; 0 (and *u untouched) if it is zero. */
static int unit(double x, double z, pt* u) {
  double l = SQRT(x * x + z * z);
  if (!(l > NORM_SAFE)) {
    double s = FABS(x) > FABS(z) ? FABS(x) : FABS(z);
    if (!(s > 0.0)) return 0;
    x /= s;
    z /= s;
    l = SQRT(x * x + z * z);
  }
  u->x = x / l;
  u->z = z / l;
  return 1;
}

/* a·cos θ_k + b·sin θ_k, k taken round the circle. */
static double wave(double a, double b, int k) {
  k = (k % QUADCBF_DETOUR_SAMPLES + QUADCBF_DETOUR_SAMPLES) % QUADCBF_DETOUR_SAMPLES;
  return a * quadcbf_detour_unit[k][0] + b * quadcbf_detour_unit[k][1];
}

/* (p − o)·v of keep-out e's sample k, k taken round the circle. */
static double sample_dot(const double* centres, const double* axes, int e, int k, pt o, pt v) {
  k = (k % QUADCBF_DETOUR_SAMPLES + QUADCBF_DETOUR_SAMPLES) % QUADCBF_DETOUR_SAMPLES;
  const pt p = sample(centres, axes, e, k);
  return (p.x - o.x) * v.x + (p.z - o.z) * v.z;
}

/* *lo and *hi widened to the least and the greatest (p − o)·v over keep-out e's 64
 * samples p, as each is sampled. The samples' part v·(a ∘ u_k) = α cos θ_k + β sin θ_k is
 * one cosine round the circle: greatest at the sample nearest φ = atan2(β, α), which a
 * bisection of the quadrant holding φ finds (the cosine is unimodal there), least half a
 * turn on. The two samples either side of each are taken too, so a rounding tie between
 * neighbours cannot lose the sampled extreme: 30 sample values, not 64. */
static void sample_range(const double* centres, const double* axes, int e, pt o, pt v,
                         double* lo, double* hi) {
  const double al = axes[2 * e] * v.x, be = axes[2 * e + 1] * v.z;
  const int quarter = QUADCBF_DETOUR_SAMPLES / 4;
  int a = be >= 0.0 ? (al >= 0.0 ? 0 : quarter) : (al < 0.0 ? 2 * quarter : 3 * quarter);
  int b = a + quarter;
  while (a < b) {  /* the first k of the quarter with wave(k) ≥ wave(k + 1) */
    const int mid = (a + b) / 2;
    if (wave(al, be, mid) < wave(al, be, mid + 1))
      a = mid + 1;
    else
      b = mid;
  }
  for (int dk = -2; dk <= 2; dk++) {
    const double top = sample_dot(centres, axes, e, a + dk, o, v);
    const double bottom = sample_dot(centres, axes, e, a + 2 * quarter + dk, o, v);
    if (top > *hi) *hi = top;
    if (top < *lo) *lo = top;
    if (bottom > *hi) *hi = bottom;
    if (bottom < *lo) *lo = bottom;
  }
}

static int find(int i) {
  while (W.parent[i] != i) {
    W.parent[i] = W.parent[W.parent[i]];  /* path halving */
    i = W.parent[i];
  }
  return i;
}

/* Whether a boundary sample of keep-out i lies strictly inside keep-out j. A sample farther
 * than j's semi-axis from j's centre along x or z cannot be (its term alone is ≥ 1), so it
 * is not divided. At most 64 samples, 2 divisions each. */
static int sample_inside(const double* centres, const double* axes, int i, int j) {
  const double cx = centres[2 * j], cz = centres[2 * j + 1];
  const double ax = axes[2 * j], az = axes[2 * j + 1];
  for (int k = 0; k < QUADCBF_DETOUR_SAMPLES; k++) {
    pt p = sample(centres, axes, i, k);
    if (FABS(p.x - cx) > ax || FABS(p.z - cz) > az) continue;
    double dx = (p.x - cx) / ax, dz = (p.z - cz) / az;
    if (dx * dx + dz * dz < 1.0) return 1;
  }
  return 0;
}

/* Whether keep-out i lies clear of keep-out j: in j's unit-circle coordinates i is an
 * ellipse whose bounding circle (its larger semi-axis about its centre) lies outside the
 * unit circle, with room for rounding. Then the two are disjoint, and no sample of either
 * is inside the other. */
static int clear_pair(const double* centres, const double* axes, int i, int j) {
  const double ax = axes[2 * j], az = axes[2 * j + 1];
  const double cx = (centres[2 * i] - centres[2 * j]) / ax;
  const double cz = (centres[2 * i + 1] - centres[2 * j + 1]) / az;
  const double bx = axes[2 * i] / ax, bz = axes[2 * i + 1] / az;
  return SQRT(cx * cx + cz * cz) - (bx > bz ? bx : bz) > 1.0 + 1e-9;
}

/* Whether keep-outs i and j overlap (either's sample strictly inside the other). A pair
 * apart along x or z, or clear of each other either way round, is not sampled. */
static int overlap(const double* centres, const double* axes, int i, int j) {
  for (int c = 0; c < 2; c++) {  /* farther apart along x or z than their semi-axes reach */
    const double gap = FABS(centres[2 * i + c] - centres[2 * j + c]) -
                       (axes[2 * i + c] + axes[2 * j + c]);
    if (gap > 1e-9 * (1.0 + FABS(centres[2 * i + c]) + FABS(centres[2 * j + c]))) return 0;
  }
  if (clear_pair(centres, axes, i, j) || clear_pair(centres, axes, j, i)) return 0;
  return sample_inside(centres, axes, i, j) || sample_inside(centres, axes, j, i);
}

/* Point p in keep-out e's unit-circle coordinates. */
static pt to_unit(pt p, const double* centres, const double* axes, int e) {
  pt q;
  q.x = (p.x - centres[2 * e]) / axes[2 * e];
  q.z = (p.z - centres[2 * e + 1]) / axes[2 * e + 1];
  return q;
}

/* Whether a and b (m) both lie beyond 1.5 semi-axes of keep-out e on one side, along x or
 * z: then no point of their segment is inside it (a cheap test before dividing). */
static int clear_of(pt a, pt b, const double* centres, const double* axes, int e) {
  const double cx = centres[2 * e], cz = centres[2 * e + 1];
  const double rx = 1.5 * axes[2 * e], rz = 1.5 * axes[2 * e + 1];
  return (a.x - cx > rx && b.x - cx > rx) || (cx - a.x > rx && cx - b.x > rx) ||
         (a.z - cz > rz && b.z - cz > rz) || (cz - a.z > rz && cz - b.z > rz);
}

/* Whether the polyline path (m points, within the box lo–hi) enters any keep-out of the
 * group (segments_enter): in each keep-out's unit-circle coordinates, a point, or a
 * segment's nearest point to the origin, strictly inside. A keep-out whose box grown 1.5
 * times misses the path's box is not tested; a segment clear of it (clear_of) is not, nor
 * its first point. At most g·(2m − 1) tests. */
static int group_reached(const pt* path, int m, pt lo, pt hi, int g, const double* centres,
                         const double* axes) {
  for (int gi = 0; gi < g; gi++) {
    const int e = W.members[gi];
    const double cx = centres[2 * e], cz = centres[2 * e + 1];
    const double rx = 1.5 * axes[2 * e], rz = 1.5 * axes[2 * e + 1];
    if (lo.x - cx > rx || cx - hi.x > rx || lo.z - cz > rz || cz - hi.z > rz) continue;
    for (int i = 0; i < m; i++) {
      if (i + 1 < m && clear_of(path[i], path[i + 1], centres, axes, e)) continue;
      if (clear_of(path[i], path[i], centres, axes, e)) continue;
      pt p = to_unit(path[i], centres, axes, e);
      if (p.x * p.x + p.z * p.z < 1.0) return 1;
    }
    for (int i = 0; i + 1 < m; i++) {
      if (clear_of(path[i], path[i + 1], centres, axes, e)) continue;
      pt a = to_unit(path[i], centres, axes, e), b = to_unit(path[i + 1], centres, axes, e);
      double abx = b.x - a.x, abz = b.z - a.z;
      double ll = abx * abx + abz * abz;
      double s = -(a.x * abx + a.z * abz) / (ll > 0.0 ? ll : 1.0);
      s = s > 0.0 ? (s < 1.0 ? s : 1.0) : 0.0;  /* clip to [0, 1] */
      double nx = a.x + s * abx, nz = a.z + s * abz;
      if (nx * nx + nz * nz < 1.0) return 1;
    }
  }
  return 0;
}

/* Keep-out e's samples of one half, sorted by (x, z) into W.half: the lower half
 * k = 32, 33 … 63, 0 or the upper k = 32, 31 … 0, both x non-decreasing as sampled; the
 * insertion pass only reorders ties of x (tiny semi-axes), 32 comparisons otherwise. */
static void half_sorted(const double* centres, const double* axes, int e, int upper) {
  const int S = QUADCBF_DETOUR_SAMPLES;
  for (int i = 0; i < HALF; i++) {
    int k = upper ? S / 2 - i : (S / 2 + i) % S;
    pt p = sample(centres, axes, e, k);
    int j = i;
    while (j > 0 && lex_less(p, W.half[j - 1])) {
      W.half[j] = W.half[j - 1];
      j--;
    }
    W.half[j] = p;
  }
}

/* (a − o) × (b − o). */
static double cross(pt o, pt a, pt b) {
  return (a.x - o.x) * (b.z - o.z) - (a.z - o.z) * (b.x - o.x);
}

/* The chain's height at x, on the edge spanning x: 0 if x is not strictly within the
 * chain's span or that edge is vertical. */
static int chain_at(const pt* c, int h, double x, double* z) {
  if (h < 2 || !(x > c[0].x && x < c[h - 1].x)) return 0;
  int lo = 0, hi = h - 1;  /* c[lo].x ≤ x < c[hi].x */
  while (hi - lo > 1) {
    const int mid = (lo + hi) / 2;
    if (c[mid].x <= x)
      lo = mid;
    else
      hi = mid;
  }
  const double dx = c[hi].x - c[lo].x;
  if (!(dx > 0.0)) return 0;
  *z = c[lo].z + (x - c[lo].x) * (c[hi].z - c[lo].z) / dx;
  return 1;
}

/* Whether keep-out e's samples all lie strictly beyond the chain (above the lower chain,
 * below the upper), with room for rounding: its box's near corners do, within the
 * chain's span. The lower chain is convex (the upper concave), so then so does the box's
 * near side and every sample; more points only move the chain outwards, so none of them
 * can be a vertex of the final chain, and the keep-out is not merged in. */
static int beyond_chain(const pt* c, int h, const double* centres, const double* axes, int e,
                        int upper) {
  const double x0 = centres[2 * e] - axes[2 * e], x1 = centres[2 * e] + axes[2 * e];
  const double edge_z = upper ? centres[2 * e + 1] + axes[2 * e + 1]
                              : centres[2 * e + 1] - axes[2 * e + 1];
  double z0, z1;
  if (!chain_at(c, h, x0, &z0) || !chain_at(c, h, x1, &z1)) return 0;
  const double room0 = 1e-9 * (1.0 + FABS(edge_z) + FABS(z0));
  const double room1 = 1e-9 * (1.0 + FABS(edge_z) + FABS(z1));
  return upper ? z0 - edge_z > room0 && z1 - edge_z > room1
               : edge_z - z0 > room0 && edge_z - z1 > room1;
}

/* The first index of chain c (length h, sorted by (x, z)) whose point is not before q. */
static int lex_lower_bound(const pt* c, int h, pt q) {
  int lo = 0, hi = h;
  while (lo < hi) {
    const int mid = (lo + hi) / 2;
    if (lex_less(c[mid], q))
      lo = mid + 1;
    else
      hi = mid;
  }
  return lo;
}

/* One point more for Andrew's pass building chain c (length *h). */
static void chain_push(pt* c, int* h, pt p, int upper) {
  while (*h >= 2) {
    const double t = cross(c[*h - 2], c[*h - 1], p);
    if (upper ? t < 0.0 : t > 0.0) break;
    (*h)--;
  }
  c[(*h)++] = p;
}

/* One chain of the hull of the group's keep-outs and the two ramp points r0, r1: the
 * chain so far merged with each keep-out's half, in one pass with Andrew's (each point is
 * taken in (x, z) order, and the chain so far holds every point of the hull so far that
 * can be on the chain). The keep-outs reaching furthest out (lowest box bottom first for
 * the lower chain, highest top for the upper) go first, so that those lying beyond the
 * chain by then (beyond_chain) are left out. Returns its length; *chain points at it (in
 * W.chain). Capacity: after j keep-outs ≤ 33j + 2 points. */
static int hull_chain(int g, const double* centres, const double* axes, pt r0, pt r1,
                      int upper, pt** chain) {
  pt* cur = W.chain[0];
  pt* nxt = W.chain[1];
  int h = 0;
  chain_push(cur, &h, lex_less(r1, r0) ? r1 : r0, upper);
  chain_push(cur, &h, lex_less(r1, r0) ? r0 : r1, upper);
  for (int gi = 0; gi < g; gi++) {  /* the order: insertion sort by how far out */
    const int e = W.members[gi];
    const double reach = upper ? centres[2 * e + 1] + axes[2 * e + 1]
                               : -(centres[2 * e + 1] - axes[2 * e + 1]);
    int j = gi;
    while (j > 0 && W.out_reach[j - 1] < reach) {
      W.order[j] = W.order[j - 1];
      W.out_reach[j] = W.out_reach[j - 1];
      j--;
    }
    W.order[j] = e;
    W.out_reach[j] = reach;
  }
  for (int gi = 0; gi < g; gi++) {
    const int e = W.order[gi];
    if (beyond_chain(cur, h, centres, axes, e, upper)) continue;
    half_sorted(centres, axes, e, upper);
    /* The chain's points before the half's first are a convex chain already: the pass
     * would keep them as they are. */
    int i = lex_lower_bound(cur, h, W.half[0]), j = 0, n = 0;
    for (int k = 0; k < i; k++) nxt[n++] = cur[k];
    while (j < HALF) {  /* the half, and the chain's points among its, in (x, z) order */
      const pt p = i < h && !lex_less(W.half[j], cur[i]) ? cur[i++] : W.half[j++];
      chain_push(nxt, &n, p, upper);
    }
    while (i < h) {  /* the rest of the chain: once two consecutive points of it are on the
                      * new chain, the rest follows them, as it did */
      chain_push(nxt, &n, cur[i], upper);
      i++;
      if (n >= 2 && i >= 2 && same(nxt[n - 2], cur[i - 2])) {
        while (i < h) nxt[n++] = cur[i++];
      }
    }
    h = n;
    pt* t = cur;
    cur = nxt;
    nxt = t;
  }
  *chain = cur;
  return h;
}

/* The hull's edge from a to b (counter-clockwise: outward normal to the right of a → b)
 * applied to the ref points still inside: a point is inside the hull when it is strictly
 * inside every edge (n·p + b < 0), and leaves it along `push` at the least
 * −(n·p + b)/(n·push) over the edges with n·push > 0 (push_out). A zero-length edge is
 * none. */
static void edge(pt a, pt b, pt push, const double* out, int n_ref) {
  pt nrm;
  if (!unit(b.z - a.z, -(b.x - a.x), &nrm)) return;
  const double off = -(nrm.x * a.x + nrm.z * a.z);
  const double rate = nrm.x * push.x + nrm.z * push.z;
  for (int i = 0; i < n_ref; i++) {
    if (!W.inside[i]) continue;
    double v = nrm.x * out[2 * i] + nrm.z * out[2 * i + 1] + off;
    if (!(v < 0.0)) {
      W.inside[i] = 0;
    } else if (rate > 0.0) {
      double e = -v / rate;
      if (e < W.exit_m[i]) W.exit_m[i] = e;
    }
  }
}

static int any_inside(int n_ref) {
  for (int i = 0; i < n_ref; i++)
    if (W.inside[i]) return 1;
  return 0;
}

/* The group W.members[0…g) passed along the line through origin along direction on *side
 * (0: the nearer, chosen and written back), its ramp after coming no further than *end if
 * given (detour_hull), applied to out (push_out). Returns −1 if the group lies to one
 * side of the line (no detour), else the number of points moved. */
static int detour_group(int g, const double* centres, const double* axes, const double* origin,
                        const double* direction, int* side, const pt* end, double* out,
                        int n_ref) {
  pt d, nrm;
  if (!unit(direction[0], direction[1], &d)) return -1;
  nrm.x = -d.z;
  nrm.z = d.x;
  const double ox = origin[0], oz = origin[1];
  const pt o = {ox, oz};
  double amin = HUGE_VAL, amax = -HUGE_VAL, cmin = HUGE_VAL, cmax = -HUGE_VAL;
  double xmin = HUGE_VAL, xmax = -HUGE_VAL, zmin = HUGE_VAL, zmax = -HUGE_VAL;
  for (int gi = 0; gi < g; gi++) {  /* the samples' extent across and along the line */
    const int e = W.members[gi];
    sample_range(centres, axes, e, o, nrm, &cmin, &cmax);
    sample_range(centres, axes, e, o, d, &amin, &amax);
    const pt left = sample(centres, axes, e, 32), right = sample(centres, axes, e, 0);
    const pt bottom = sample(centres, axes, e, 48), top = sample(centres, axes, e, 16);
    if (left.x < xmin) xmin = left.x;  /* cos, sin = ±1 there: the extremes in x and z */
    if (right.x > xmax) xmax = right.x;
    if (bottom.z < zmin) zmin = bottom.z;
    if (top.z > zmax) zmax = top.z;
  }
  if (cmax <= 0.0 || cmin >= 0.0) return -1;
  if (*side == 0) *side = cmax <= -cmin ? 1 : -1;
  const double reach = *side > 0 ? cmax : -cmin;
  double after = amax + reach;
  int at_end = 0;
  if (end) {
    double e = (end->x - ox) * d.x + (end->z - oz) * d.z;
    if (e < after) {
      after = e;
      at_end = 1;
    }
    if (amax > after) {
      after = amax;
      at_end = 0;
    }
  }
  const double before = amin - reach;
  pt r0, r1, push;
  r0.x = ox + before * d.x;
  r0.z = oz + before * d.z;
  r1.x = ox + after * d.x;
  r1.z = oz + after * d.z;
  if (at_end) {
    /* The ramp ends at the held end: where the end lies on the line (a straight
     * reference), the end itself is the hull's vertex, which no point equal to it is
     * strictly inside; its computed projection can lie a rounding error beside it, and the
     * end would be moved by that much. */
    double off_line = (end->x - ox) * nrm.x + (end->z - oz) * nrm.z;
    if (FABS(off_line) <= 1e-9 * (1.0 + FABS(after))) r1 = *end;
  }
  push.x = *side * nrm.x;
  push.z = *side * nrm.z;
  const pt ramp[2] = {r0, r1};
  for (int r = 0; r < 2; r++) {
    if (ramp[r].x < xmin) xmin = ramp[r].x;
    if (ramp[r].x > xmax) xmax = ramp[r].x;
    if (ramp[r].z < zmin) zmin = ramp[r].z;
    if (ramp[r].z > zmax) zmax = ramp[r].z;
  }
  /* Outside the hull's box a point is outside the hull: only the others are tested. */
  for (int i = 0; i < n_ref; i++) {
    const double x = out[2 * i], z = out[2 * i + 1];
    W.inside[i] = x >= xmin && x <= xmax && z >= zmin && z <= zmax;
    W.exit_m[i] = HUGE_VAL;
  }
  if (!any_inside(n_ref)) return 0;
  /* The lower chain's edges, left to right, then the upper chain's, right to left, and
   * the vertical edges joining them where their ends differ (ties of x). */
  pt* c;
  int hl = hull_chain(g, centres, axes, r0, r1, 0, &c);
  const pt l0 = c[0], l1 = c[hl - 1];
  for (int i = 0; i + 1 < hl; i++) edge(c[i], c[i + 1], push, out, n_ref);
  if (!any_inside(n_ref)) return 0;
  int hu = hull_chain(g, centres, axes, r0, r1, 1, &c);
  const pt u0 = c[0], u1 = c[hu - 1];
  if (hl <= 2 && hu <= 2 && same(l0, u0) && same(l1, u1)) return 0;  /* no interior */
  for (int i = 0; i + 1 < hu; i++) edge(c[i + 1], c[i], push, out, n_ref);
  if (!same(l1, u1)) edge(l1, u1, push, out, n_ref);
  if (!same(u0, l0)) edge(u0, l0, push, out, n_ref);
  int moved = 0;
  for (int i = 0; i < n_ref; i++) {
    if (!W.inside[i] || !(W.exit_m[i] < HUGE_VAL)) continue;
    const double x = out[2 * i], z = out[2 * i + 1];
    out[2 * i] = x + W.exit_m[i] * push.x;
    out[2 * i + 1] = z + W.exit_m[i] * push.z;
    moved += out[2 * i] != x || out[2 * i + 1] != z;
  }
  return moved;
}

static int passing_valid(const quadcbf_detour_passing* p) {
  if (p->count < 0 || p->count > QUADCBF_DETOUR_GROUPS_MAX) return 0;
  for (int q = 0; q < p->count; q++) {
    const quadcbf_detour_group* s = &p->group[q];
    if (s->n_ids < 2 || s->n_ids > QUADCBF_OBSTACLES_MAX) return 0;
    if (s->side != 1 && s->side != -1) return 0;
    for (int c = 0; c < 2; c++)
      if (!in_domain(s->origin[c]) || !in_domain(s->direction[c])) return 0;
    if (!(s->direction[0] != 0.0 || s->direction[1] != 0.0)) return 0;
  }
  return 1;
}

/* The entry of `passing` whose key is W.key[0…g), or NULL. */
static const quadcbf_detour_group* passed(const quadcbf_detour_passing* p, int g) {
  if (!p) return 0;
  for (int q = 0; q < p->count; q++) {
    const quadcbf_detour_group* s = &p->group[q];
    int k = 0;
    if (s->n_ids != g) continue;
    while (k < g && s->ids[k] == W.key[k]) k++;
    if (k == g) return s;
  }
  return 0;
}

void quadcbf_detour_reset(quadcbf_detour_passing* passing) {
  if (passing) passing->count = 0;
}

static int arguments_valid(const double* ref, int n_ref, const double* ahead, int n_ahead,
                           const double* centres, const double* axes, const int* ids, int n,
                           const double* travel, const quadcbf_detour_passing* passing) {
  if (n_ref < 1 || n_ref > QUADCBF_DETOUR_REF_MAX) return 0;
  if (n_ahead < 0 || n_ahead > QUADCBF_DETOUR_AHEAD_MAX || (n_ahead > 0 && !ahead)) return 0;
  if (n < 0 || n > QUADCBF_OBSTACLES_MAX || (n > 0 && (!centres || !axes))) return 0;
  for (int i = 0; i < 2 * n_ref; i++)
    if (!in_domain(ref[i])) return 0;
  for (int i = 0; i < 2 * n_ahead; i++)
    if (!in_domain(ahead[i])) return 0;
  for (int i = 0; i < 2 * n; i++)
    if (!in_domain(centres[i]) || !(axes[i] > 0.0) || !in_domain(axes[i])) return 0;
  if (ids)
    for (int i = 0; i < n; i++)
      for (int j = 0; j < i; j++)
        if (ids[i] == ids[j]) return 0;
  if (travel && !(FABS(travel[0]) <= 2 * QUADCBF_DETOUR_COORD_MAX_M &&
                  FABS(travel[1]) <= 2 * QUADCBF_DETOUR_COORD_MAX_M))
    return 0;
  return !passing || passing_valid(passing);
}

int quadcbf_wall_detour(const double* ref, int n_ref, const double* ahead, int n_ahead,
                        const double* centres, const double* axes, const int* ids, int n,
                        const double* travel, quadcbf_detour_passing* passing,
                        double* out) {
  static quadcbf_detour_work own; /* ~40 KB at the defaults: the header's "Memory" */
  return quadcbf_wall_detour_on(&own, ref, n_ref, ahead, n_ahead, centres, axes, ids, n,
                                travel, passing, out);
}

int quadcbf_wall_detour_on(quadcbf_detour_work* work, const double* ref, int n_ref,
                           const double* ahead, int n_ahead, const double* centres,
                           const double* axes, const int* ids, int n, const double* travel,
                           quadcbf_detour_passing* passing, double* out) {
  if (!work || !ref || !out) return QUADCBF_DETOUR_EINVAL;
  work_now = work;
  const int sizes_ok = n_ref >= 1 && n_ref <= QUADCBF_DETOUR_REF_MAX;
  if (!arguments_valid(ref, n_ref, ahead, n_ahead, centres, axes, ids, n, travel, passing)) {
    if (sizes_ok && out != ref)
      for (int i = 0; i < 2 * n_ref; i++) out[i] = ref[i];
    return QUADCBF_DETOUR_EINVAL;
  }
  /* The path as given, before out (which may be ref) is written. */
  const int m = n_ref + n_ahead;
  for (int i = 0; i < m; i++) {
    const double* p = i < n_ref ? ref + 2 * i : ahead + 2 * (i - n_ref);
    W.path[i].x = p[0];
    W.path[i].z = p[1];
  }
  for (int i = 0; i < n_ref; i++) {
    out[2 * i] = W.path[i].x;
    out[2 * i + 1] = W.path[i].z;
  }
  pt lo = W.path[0], hi = W.path[0];  /* the path's box */
  for (int i = 1; i < m; i++) {
    const pt p = W.path[i];
    if (p.x < lo.x) lo.x = p.x;
    if (p.x > hi.x) hi.x = p.x;
    if (p.z < lo.z) lo.z = p.z;
    if (p.z > hi.z) hi.z = p.z;
  }
  /* A held end: the path's last two points equal. */
  const pt* end = m >= 2 && same(W.path[m - 1], W.path[m - 2]) ? &W.path[m - 1] : 0;
  const int held = !travel ||
                   !(SQRT(travel[0] * travel[0] + travel[1] * travel[1]) >
                     QUADCBF_DETOUR_TRAVEL_MIN_M);
  /* The groups: keep-outs joined by a chain of overlaps. */
  for (int i = 0; i < n; i++) W.parent[i] = i;
  for (int i = 0; i < n; i++)
    for (int j = i + 1; j < n; j++) {
      int a = find(i), b = find(j);
      if (a != b && overlap(centres, axes, i, j)) W.parent[a < b ? b : a] = a < b ? a : b;
    }
  /* Each set's root is its lowest index (the union keeps the lower root), so the sets
   * are taken from the highest root down. */
  W.next.count = 0;
  for (int r = n - 1; r >= 0; r--) {
    if (find(r) != r) continue;
    int g = 0;
    for (int i = r; i < n; i++)
      if (find(i) == r) W.members[g++] = i;
    if (g < 2) continue;
    for (int gi = 0; gi < g; gi++) {  /* the key: the members' ids, ascending */
      int id = ids ? ids[W.members[gi]] : W.members[gi], j = gi;
      while (j > 0 && W.key[j - 1] > id) {
        W.key[j] = W.key[j - 1];
        j--;
      }
      W.key[j] = id;
    }
    const quadcbf_detour_group* was = passed(passing, g);
    double origin[2], direction[2];
    int side;
    if (was) {
      origin[0] = was->origin[0];
      origin[1] = was->origin[1];
      direction[0] = was->direction[0];
      direction[1] = was->direction[1];
      side = was->side;
    } else {
      if (held || !group_reached(W.path, m, lo, hi, g, centres, axes)) continue;
      origin[0] = W.path[0].x;
      origin[1] = W.path[0].z;
      direction[0] = travel[0];
      direction[1] = travel[1];
      side = 0;
    }
    if (detour_group(g, centres, axes, origin, direction, &side, end, out, n_ref) > 0) {
      quadcbf_detour_group* s = &W.next.group[W.next.count++];
      s->n_ids = g;
      for (int gi = 0; gi < g; gi++) s->ids[gi] = W.key[gi];
      s->origin[0] = origin[0];
      s->origin[1] = origin[1];
      s->direction[0] = direction[0];
      s->direction[1] = direction[1];
      s->side = side;
    }
  }
  if (passing) {
    passing->count = W.next.count;
    for (int q = 0; q < W.next.count; q++) passing->group[q] = W.next.group[q];
  }
  int moved = 0;
  for (int i = 0; i < n_ref; i++) moved += out[2 * i] != W.path[i].x || out[2 * i + 1] != W.path[i].z;
  return moved;
}

int quadcbf_detour_static(const double* vel, const double* acc, int stride, int n,
                          double span_s, double margin_m, int* index) {
  if (n <= 0) return 0;
  if (!vel || !acc || !index) return 0;
  int count = 0;
  for (int i = 0; i < n; i++) {
    const double* v = vel + (long)i * stride;
    const double* a = acc + (long)i * stride;
    double drift = SQRT(v[0] * v[0] + v[1] * v[1]) * span_s +
                   0.5 * SQRT(a[0] * a[0] + a[1] * a[1]) * (span_s * span_s);
    if (drift < margin_m) index[count++] = i;  /* NaN: not static */
  }
  return count;
}

void quadcbf_detour_along(const double window[4], double start_s, double step_s, double t_s,
                          double ref[6]) {
  const double vx = (window[2] - window[0]) / step_s, vz = (window[3] - window[1]) / step_s;
  ref[0] = window[0] + (t_s - start_s) * vx;
  ref[1] = window[1] + (t_s - start_s) * vz;
  ref[2] = vx;
  ref[3] = vz;
  ref[4] = 0.0;
  ref[5] = 0.0;
}

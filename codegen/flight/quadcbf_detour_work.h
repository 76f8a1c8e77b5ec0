/* The wall detour's work memory (quadcbf_detour.c), for a caller that lends it a block of
 * its own: quadcbf_wall_detour keeps a static one; quadcbf_wall_detour_on uses the
 * caller's, so that a caller with other scratch dead while the detour runs (the MPC step:
 * the generated solver's work array) can overlap the two. The block is scratch: nothing in
 * it lives from one call to the next, and nothing outside the detour reads it. */
#ifndef QUADCBF_DETOUR_WORK_H
#define QUADCBF_DETOUR_WORK_H

#include "quadcbf_detour.h"

#define QUADCBF_DETOUR_HALF (QUADCBF_DETOUR_SAMPLES / 2 + 1) /* samples of one half: 33 */
/* a chain's vertices at most */
#define QUADCBF_DETOUR_CHAIN_MAX (QUADCBF_DETOUR_HALF * QUADCBF_OBSTACLES_MAX + 2)
#define QUADCBF_DETOUR_PATH_MAX (QUADCBF_DETOUR_REF_MAX + QUADCBF_DETOUR_AHEAD_MAX)

typedef struct {
  double x, z;
} quadcbf_detour_pt;

typedef struct {
  quadcbf_detour_pt chain[2][QUADCBF_DETOUR_CHAIN_MAX]; /* one chain, ping-pong */
  quadcbf_detour_pt path[QUADCBF_DETOUR_PATH_MAX];      /* ref then ahead, as given */
  quadcbf_detour_pt half[QUADCBF_DETOUR_HALF];          /* one keep-out's half, sorted */
  int parent[QUADCBF_OBSTACLES_MAX];       /* union-find of overlapping keep-outs */
  int members[QUADCBF_OBSTACLES_MAX];      /* the group at hand, ascending index */
  int order[QUADCBF_OBSTACLES_MAX];        /* its keep-outs in the order a chain takes them */
  double out_reach[QUADCBF_OBSTACLES_MAX]; /* how far out each reaches, that order */
  int key[QUADCBF_OBSTACLES_MAX];          /* its ids, ascending */
  unsigned char inside[QUADCBF_DETOUR_REF_MAX]; /* ref point inside every facet so far */
  double exit_m[QUADCBF_DETOUR_REF_MAX];   /* least exit distance along the push so far */
  quadcbf_detour_passing next;             /* the groups that moved a point this call */
} quadcbf_detour_work;

#ifdef __cplusplus
extern "C" {
#endif

/* quadcbf_wall_detour on the caller's work memory `work` (not NULL). */
int quadcbf_wall_detour_on(quadcbf_detour_work* work, const double* ref, int n_ref,
                           const double* ahead, int n_ahead, const double* centres,
                           const double* axes, const int* ids, int n, const double* travel,
                           quadcbf_detour_passing* passing, double* out);

#ifdef __cplusplus
}
#endif

#endif

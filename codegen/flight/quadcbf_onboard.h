/* The onboard steps: what a flight controller calls once per control period.
 *
 * Each step takes the vehicle's state, its reference and any number of obstacles (up to
 * QUADCBF_OBSTACLES_MAX), decides everything the controller needs besides the generated
 * CasADi function (which obstacles fill its slots, whether the input can be flown, where
 * a held reference is flown to) and returns the plant input with a named status. Static
 * memory only: no heap, no I/O, bounded work; single-threaded, one state per vehicle.
 * Units: SI throughout (m, m/s, m/s², N, N·m, s, rad); axes as codegen/layout.py names
 * them (2D: the x–z plane, z up; 3D: x, y, z).
 *
 * docs/onboard.md describes the interface, the statuses and the worst-case work. */
#ifndef QUADCBF_ONBOARD_H
#define QUADCBF_ONBOARD_H

#include <stdint.h>

#include "quadcbf_controllers.h" /* generated: sizes, QUADCBF_OBSTACLES_MAX, the models */
#include "quadcbf_model.h"

/* One obstacle as the vehicle's navigator knows it, along the controller's axes (2D uses
 * the first two components: x, z). */
typedef struct {
  double position_m[3];
  double velocity_m_s[3];
  double acceleration_m_s2[3];
  double radius_m;
} quadcbf_obstacle;

/* What a step did. Every status but QUADCBF_STEP_OK that is a refusal flies the model's
 * safe command (level, hover thrust) and changes no state but the counters: the flight
 * controller should treat it as a failsafe trigger. */
typedef enum {
  QUADCBF_STEP_OK = 0,
  QUADCBF_STEP_REFUSED_STATE = 1,     /* the state is not finite */
  QUADCBF_STEP_REFUSED_REFERENCE = 2, /* the reference (or the step's time) not finite */
  QUADCBF_STEP_REFUSED_OBSTACLES = 3, /* count outside [0, MAX], non-finite, radius < 0 */
  QUADCBF_STEP_FAILED = 4             /* the generated function's output was not finite */
} quadcbf_step_status;

/* Why a parameter was not set (it keeps its value). */
typedef enum {
  QUADCBF_PARAM_OK = 0,
  QUADCBF_PARAM_UNKNOWN = 1,      /* no parameter of that index */
  QUADCBF_PARAM_NOT_FINITE = 2,
  QUADCBF_PARAM_OUT_OF_RANGE = 3, /* outside the model's [low, high] (low open if flagged) */
  QUADCBF_PARAM_NOT_SWITCH = 4,   /* a switch is 0 (off) or 1 (on) */
  QUADCBF_PARAM_UNDER_FLOOR = 5   /* an MPC's δ below r_vehicle + its hard floor's margin */
} quadcbf_param_status;

/* Whether `value` may be parameter `index` under `rules`. */
quadcbf_param_status quadcbf_param_check(const quadcbf_param_rules* rules, int index,
                                         double value);

/* 1 if the n values are all finite. */
int quadcbf_all_finite(const double* v, int n);

/* ---- obstacles ---------------------------------------------------------------------- */

/* 0 if n obstacles are a valid input: 0 ≤ n ≤ QUADCBF_OBSTACLES_MAX, every field finite,
 * radius ≥ 0; else QUADCBF_STEP_REFUSED_OBSTACLES. */
quadcbf_step_status quadcbf_obstacles_check(const quadcbf_obstacle* obstacles, int n);

/* The `slots` rows of a generated controller's obstacle input (codegen/layout.py:
 * centre, velocity, acceleration, radius, active = 1; unused rows all 0) filled from n
 * valid obstacles: all of them in their order if they fit, else the `slots` of least
 * closest approach over the next horizon_s seconds, vehicle (position p, velocity v) and
 * obstacles at their present velocities, in their given order (so an obstacle keeps its
 * slot while the selection is unchanged; ties go to the lower index). slot_of[k] is the
 * obstacle in slot k, −1 if empty. Work: O(n · slots). */
void quadcbf_rank_obstacles(int dim, const double* p, const double* v,
                            const quadcbf_obstacle* obstacles, int n, int slots,
                            double horizon_s, double* rows, int* slot_of);

#endif

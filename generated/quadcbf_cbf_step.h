/* The closed form's onboard step (quadcbf_cbf_step.c): input checks, the obstacle
 * ranking, the held reference and the wall detour, then the generated filter
 * (eqs. 5, 11–15). */
#ifndef QUADCBF_CBF_STEP_H
#define QUADCBF_CBF_STEP_H

#include "quadcbf_onboard.h"

typedef struct {
  double x[QUADCBF_CBF_NX_MAX];   /* state, codegen/layout.py state_fields(dim) */
  double ref[QUADCBF_CBF_NREF_MAX]; /* O_d, Ȯ_d, Ö_d: desired position, velocity, accel. */
  int n_obstacles;
  quadcbf_obstacle obstacles[QUADCBF_OBSTACLES_MAX];
} quadcbf_cbf_in;

/* How the step flew its reference. */
typedef enum {
  QUADCBF_REF_AS_GIVEN = 0,
  QUADCBF_REF_HELD = 1,       /* held (Ȯ_d = Ö_d = 0 where it was a step before), outside */
  QUADCBF_REF_HELD_MOVED = 2, /* held inside a static keep-out: flown to the nearest point
                               * outside every keep-out on the vehicle's side */
  QUADCBF_REF_HELD_TRAPPED = 3 /* held inside one, and no such point was found: as given */
} quadcbf_ref_kind;

typedef struct {
  double u[QUADCBF_CBF_NU_MAX];         /* plant input, layout.input_fields(dim) */
  double setpoint[QUADCBF_CBF_NSP_MAX]; /* the attitude loop's setpoint */
  double acc[3], acc_safe[3], acc_nominal[3]; /* m/s²: flown, filtered, eq. 5's */
  double h1;        /* least h1 (eq. 11) of the barriers kept */
  double active;    /* barriers active (eq. 18 broken) */
  double closest_m; /* least clearance to a slot's obstacle */
  double dropped;   /* relevant barriers left out */
  double ref_flown[QUADCBF_CBF_NREF_MAX]; /* the reference flown */
  int slot_of[QUADCBF_CBF_SLOTS_MAX];    /* input obstacle in each slot, −1: empty */
  quadcbf_step_status status;
  quadcbf_ref_kind ref_kind;
} quadcbf_cbf_out;

typedef struct {
  uint32_t steps;    /* calls, refused ones included */
  uint32_t refused;  /* steps with a refusal status */
  uint32_t failed;   /* steps with QUADCBF_STEP_FAILED */
  uint32_t ranked;   /* steps with more obstacles than slots */
  uint32_t holds_decided; /* held points decided (a hold's first step, or a change) */
  uint32_t holds_moved;   /* of which moved out of a keep-out */
  uint32_t holds_trapped; /* of which found no point outside */
} quadcbf_cbf_counters;

typedef struct {
  const quadcbf_cbf_model* model;
  double p[QUADCBF_CBF_NP_MAX]; /* runtime parameters, model->params' order */
  /* the held reference: decided at a hold's first step, kept while the held position,
   * the static obstacles and the parameters are (a point that followed the vehicle or
   * a moving obstacle would never settle) */
  int have_last;
  double last_ref[3];
  int hold_valid;
  quadcbf_ref_kind hold_kind;
  double hold_point[3];
  int hold_n_static;
  quadcbf_obstacle hold_static[QUADCBF_OBSTACLES_MAX];
  double rows[QUADCBF_CBF_SLOTS_MAX * QUADCBF_SLOT_WIDTH_MAX];
  double work[QUADCBF_CBF_SZ_W_MAX];
  quadcbf_cbf_counters counters;
} quadcbf_cbf_state;

/* The state at the model's default parameters. */
void quadcbf_cbf_init(quadcbf_cbf_state* s, const quadcbf_cbf_model* model);

/* Sets parameter `index` (model->params.names) between steps; on a refusal nothing
 * changes. Any change decides a held point again. */
quadcbf_param_status quadcbf_cbf_set_param(quadcbf_cbf_state* s, int index, double value);

/* One control step. Bounded work: see docs/onboard.md. */
quadcbf_step_status quadcbf_cbf_step(const quadcbf_cbf_in* in, quadcbf_cbf_out* out,
                                     quadcbf_cbf_state* s);

#endif

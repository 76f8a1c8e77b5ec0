/* The MPCs' onboard step (quadcbf_mpc_step.c): MPC-DC, MPC-CBF and MPC-CBF continuous
 * (paper §III-B, planar) over their generated Gauss–Newton SQP (docs/mpc.md), with every
 * decision around the solve: input checks, the obstacle ranking, the wall detour, the
 * warm start, the cold restart and the fallback chain (shifted plan, least-violation
 * plan, escape). docs/onboard.md describes the interface, the statuses, the memory
 * and the worst-case work.
 *
 * State x = [x, ẋ, z, ż, θ, θ̇] (m, m/s, rad, rad/s; z down, NED as codegen/models.py),
 * input u = [U1 pitch torque N·m, U2 thrust N]. One control step per period T
 * (model->ts_s); the input it returns is held for the period. */
#ifndef QUADCBF_MPC_STEP_H
#define QUADCBF_MPC_STEP_H

#include "quadcbf_onboard.h"
#include "quadcbf_detour.h"

/* A solve's status: the generated solver's (docs/mpc.md; it is computed, never taken
 * from the QP solver), or why there is none. */
typedef enum {
  QUADCBF_MPC_NOT_SOLVED = -2,        /* a refused step: no solve */
  QUADCBF_MPC_CALL_FAILED = -1,       /* the generated call returned non-zero: no plan */
  QUADCBF_MPC_CONVERGED = 0,          /* step and violation ≤ 1e-6 */
  QUADCBF_MPC_ITERATION_LIMIT = 1,    /* usable: always so in RTI */
  QUADCBF_MPC_INFEASIBLE = 2,         /* the plan needs safety slack */
  QUADCBF_MPC_NUMERICAL_FAILURE = 3   /* a non-finite iterate, or a QP step that breaks its
                                       * own linearised rows */
} quadcbf_mpc_solver_status;

/* What the step flew when the solve could not be flown (status not converged or
 * iteration_limit, or a plan not finite). */
typedef enum {
  QUADCBF_FALLBACK_NONE = 0,            /* the solve's first input */
  QUADCBF_FALLBACK_PREVIOUS_PLAN = 1,   /* the next input of the last flown plan, shifted */
  QUADCBF_FALLBACK_LEAST_VIOLATION = 2, /* the solve's own plan: it needed safety slack only */
  QUADCBF_FALLBACK_ESCAPE = 3           /* the LQR about hover towards a rest point */
} quadcbf_mpc_fallback;

/* The cold restart (model->cold_restart): whether it ran and which solve was kept. */
typedef enum {
  QUADCBF_RESTART_NONE = 0,
  QUADCBF_RESTART_FIRST_KEPT = 1,
  QUADCBF_RESTART_RESTART_KEPT = 2
} quadcbf_mpc_restart;

typedef enum { QUADCBF_MPC_SQP = 0, QUADCBF_MPC_RTI = 1 } quadcbf_mpc_mode;

typedef struct {
  double x[6]; /* the vehicle's state */
  /* the reference positions (x, z; m) at t + (i + 1)·T, i < 3N: the horizon's N, then the
   * two horizons after it, which only the wall detour reads (without it, only the first
   * N are read) */
  double path[QUADCBF_MPC_PATH_MAX * 2];
  int n_obstacles; /* 0 … QUADCBF_OBSTACLES_MAX, any number more than the slots */
  quadcbf_obstacle obstacles[QUADCBF_OBSTACLES_MAX]; /* x, z components (the first two) */
} quadcbf_mpc_in;

typedef struct {
  double u[2];                 /* the input to fly */
  quadcbf_step_status status;  /* a refusal flies model->u_safe */
  quadcbf_mpc_solver_status solver_status; /* the kept solve's */
  int iterations;              /* its SQP iterations; 0 when the call failed */
  quadcbf_mpc_fallback fallback;
  double cost, slack, limit_slack; /* its penalised objective, largest safety and limit
                                    * slack; NaN when the call failed */
  quadcbf_mpc_restart restart;
  int slot_of[QUADCBF_MPC_SLOTS_MAX]; /* input obstacle in each slot, −1: empty */
  double ref[QUADCBF_MPC_HORIZON_MAX * 3]; /* the NLP's reference: x, z, θ = 0 at each step,
                                            * as the wall detour left it */
  int detour_moved;            /* horizon points the detour moved (0: none, or no detour) */
} quadcbf_mpc_out;

typedef struct {
  uint32_t steps;                    /* calls, refused ones included */
  uint32_t refused;                  /* steps with a refusal status */
  uint32_t failed;                   /* steps with QUADCBF_STEP_FAILED */
  uint32_t solves;                   /* generated calls, restarts included */
  uint32_t call_failures;            /* of which returned non-zero */
  uint32_t restarts;                 /* cold restarts run */
  uint32_t restarts_kept;            /* of which the restart's solve was kept */
  uint32_t fallback_previous_plan;   /* steps per fallback kind */
  uint32_t fallback_least_violation;
  uint32_t fallback_escape;
  uint32_t ranked;                   /* steps with more obstacles than slots */
  uint32_t detour_moves;             /* steps whose detour moved a reference point */
  uint32_t detour_refusals;          /* steps whose detour refused its input (as given) */
  uint32_t params_refused;           /* parameter changes refused */
} quadcbf_mpc_counters;

/* The generated solver's inputs, as it reads them (codegen/mpc.py: _solver_function). */
typedef struct {
  double x0[6], u_prev[2];                /* the state; the input flown last */
  double ref[QUADCBF_MPC_HORIZON_MAX * 3]; /* x, z, θ at each step of the horizon */
  double obs[QUADCBF_MPC_SLOTS_MAX * 8];  /* the slots: centre, velocity, accel., r, active */
  double p[QUADCBF_MPC_NP_MAX];           /* the runtime parameters, model->params' order */
  double w_prev[QUADCBF_MPC_NW_MAX];      /* the plan to shift into the warm start */
  double max_iter;
  double active_prev[QUADCBF_MPC_NACT_MAX]; /* the QP active set to start from */
} quadcbf_mpc_solver_in;

/* Its outputs. */
typedef struct {
  double w[QUADCBF_MPC_NW_MAX], u[2], status, iterations, step_norm, violation, slack;
  double limit_slack, cost, active[QUADCBF_MPC_NACT_MAX];
} quadcbf_mpc_solver_out;

typedef struct {
  const quadcbf_mpc_model* model;
  /* the solver the step calls: model->call after init; a reference solver of the same
   * signature may take its place (the harness's IPOPT), bringing its own work memory if
   * it needs more than the sizes below */
  quadcbf_generated_fn call;
  quadcbf_mpc_solver_in solver_in;   /* the last solve's (the restart's, if it ran) */
  quadcbf_mpc_solver_out solver_out; /* the kept solve's */
  /* what the step keeps from step to step */
  double plan[QUADCBF_MPC_NW_MAX];          /* the plan flown last, the warm start */
  double plan_active[QUADCBF_MPC_NACT_MAX]; /* its final QP active set; 0: none */
  int plan_left;                            /* failed steps it may still be flown, + 1 */
  double u_last[2];                         /* the input flown last (u_{−1}) */
  int resting;                              /* 1: the escape has a rest point, */
  double rest_at[2];                        /* this one (x, z) */
  quadcbf_detour_passing passing;           /* the wall detour's groups being passed */
  quadcbf_mpc_counters counters;
  quadcbf_mpc_solver_out first; /* scratch: the first solve while a cold restart runs */
  /* the generated call's argument arrays; its work array (QUADCBF_MPC_SZ_W_MAX doubles)
   * is a static block of quadcbf_mpc_step.c that the wall detour's work shares, one
   * for all states: the steps are not reentrant */
  const double* arg[QUADCBF_MPC_SZ_ARG_MAX];
  double* res[QUADCBF_MPC_SZ_RES_MAX];
  int iw[QUADCBF_MPC_SZ_IW_MAX];
} quadcbf_mpc_state;

/* The state at the model's default parameters, hovering (plan u_hover, no active set, no
 * rest point, nothing passed), solving in `mode` (RTI: max_iter 1; SQP: model->
 * sqp_max_iter). Returns 0, or −1 (the state unusable) if the model's generated call needs
 * more memory than this build holds: a build for one controller may set
 * QUADCBF_MPC_SZ_W_MAX (and the other QUADCBF_MPC_*_MAX of quadcbf_controllers.h) to its
 * solver's own sizes. */
int quadcbf_mpc_init(quadcbf_mpc_state* s, const quadcbf_mpc_model* model,
                     quadcbf_mpc_mode mode);

/* Sets n parameters at once (indices into model->params.names, values in SI units)
 * between steps: each by quadcbf_param_check, then, on the result, δ ≥ r_vehicle +
 * model->floor_margin_m where the model has a hard floor (QUADCBF_PARAM_UNDER_FLOOR: the
 * soft keep-out must lie outside the floor). All or nothing: on a refusal no parameter
 * changes, and *refused_at (if not NULL) is the position of the value refused (−1 for
 * the rule across them). */
quadcbf_param_status quadcbf_mpc_set_params(quadcbf_mpc_state* s, int n, const int* index,
                                            const double* value, int* refused_at);

/* One parameter: quadcbf_mpc_set_params of one value. */
quadcbf_param_status quadcbf_mpc_set_param(quadcbf_mpc_state* s, int index, double value);

/* One control step. A refusal (the state, the reference read or an obstacle not finite, an
 * obstacle count outside [0, MAX], a negative radius) flies model->u_safe and changes no
 * state but the counters. Bounded work: see docs/onboard.md. */
quadcbf_step_status quadcbf_mpc_step(const quadcbf_mpc_in* in, quadcbf_mpc_out* out,
                                     quadcbf_mpc_state* s);

#endif

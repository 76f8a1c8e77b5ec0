/* What an onboard step knows of its controller: sizes, the generated function, the
 * runtime parameters and their rules. One constant per controller configuration, written
 * by the emitter into quadcbf_controllers.c from codegen/params.py. */
#ifndef QUADCBF_MODEL_H
#define QUADCBF_MODEL_H

/* A CasADi-generated function (casadi_int is int, casadi_real double: codegen/params.py). */
typedef int (*quadcbf_generated_fn)(const double** arg, double** res, int* iw, double* w,
                                 int mem);

#define QUADCBF_PARAM_OPEN_LOW 1u /* low itself is refused: divided by, or a level */
#define QUADCBF_PARAM_SWITCH 2u   /* 0 (off) or 1 (on) */

typedef struct {
  int count;
  const char* const* names;
  const double* defaults;
  const double* low;
  const double* high;
  const unsigned char* flags;
} quadcbf_param_rules;

typedef struct {
  const char* name; /* e.g. "cbf-eb/2d" */
  int dim, n_x, n_ref, n_u, n_setpoint, slots;
  int i_position[3], i_velocity[3]; /* where they sit in the state */
  quadcbf_generated_fn call;           /* inputs x, ref, obs, p; outputs as quadcbf_cbf_out */
  double horizon_s;                 /* obstacle ranking's look-ahead */
  double period_s;                  /* the control period */
  double hold_margin_m;             /* < 0: a held reference is flown as given */
  int hold_samples;                 /* boundary points per keep-out searched for it */
  int i_axes[3], i_delta, i_radius_scale, i_r_vehicle; /* the keep-out's, into p */
  /* The wall detour (2D; < 0: none): on the rest keep-outs grown by detour_margin_m,
   * decided every detour_step_s (the MPC's period T, detour_every control periods) on the
   * window of the MPC's horizon N and two beyond (quadcbf_detour.h: the closed form). */
  double detour_margin_m, detour_step_s;
  int detour_horizon, detour_every;
  double u_safe[4];                 /* the refusal's command: level, hover thrust */
  quadcbf_param_rules params;
} quadcbf_cbf_model;

/* An MPC (MPC-DC, MPC-CBF, MPC-CBF continuous; planar) over its generated Gauss–Newton
 * SQP, its RTI being the same function with max_iter = 1 (docs/mpc.md). The generated
 * call's inputs are x0, u_prev, ref, obs, p, w_prev, max_iter, active_prev; its outputs w,
 * u, status, iterations, step_norm, violation, slack, limit_slack, cost, active (codegen/
 * mpc.py: _solver_function). */
typedef struct {
  const char* name;          /* e.g. "mpc-dc/2d" */
  const char* prediction;    /* "euler" (eq. 20) or "rk4" */
  quadcbf_generated_fn call; /* the generated solver */
  int sz_arg, sz_res, sz_iw, sz_w; /* its work (the header's *_SZ_* macros) */
  int horizon;               /* N */
  double ts_s;               /* T: the prediction step and the control period */
  int slots;                 /* K obstacle slots, each 8 doubles (layout.obstacle_slot_fields) */
  int n_w;                   /* decision vector: 2N inputs, K safety slacks, 3 limit slacks */
  int n_active;              /* doubles of the active-set masks (active_prev, active) */
  int sqp_max_iter;          /* the converged mode's iteration limit (RTI: 1) */
  int stale_plan_steps;      /* failed steps the shifted previous plan is flown */
  int cold_restart;          /* 1: a solve that cannot be flown is solved again, cold */
  double detour_margin_m;    /* the wall detour's keep-out growth; < 0: no detour */
  double keep_out_shape[2];  /* its keep-outs' semi-axes per metre of δ + r (x, z) */
  double floor_margin_m;     /* the hard floor's margin: δ ≥ r_vehicle + it; < 0: no floor */
  double escape_step_m;      /* the escape's rest point moves at most this per step */
  double u_hover[2];         /* N·m, N: level, thrust = weight */
  double u_low[2], u_high[2];/* the input bounds (U1 pitch torque, U2 thrust) */
  double hold_gain[2][6];    /* the escape's LQR, u = u_hover − K (x − x_rest) (codegen/mpc.py) */
  double u_safe[2];          /* the refusals' command: u_hover clipped to the bounds */
  int i_delta, i_r_vehicle;  /* into p */
  quadcbf_param_rules params;
} quadcbf_mpc_model;

#endif

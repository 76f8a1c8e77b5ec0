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

#endif

/* The flight library's example: one closed-form CBF step and one MPC-DC real-time
 * iteration (one SQP iteration) on fixed inputs, through the generated functions' CasADi
 * API on static buffers (no heap). Prints every input and output as
 * "<function> <in|out> <signal>: <values>"; exits non-zero if a call fails or an output is
 * not finite. Written by `quadcbf generate` (codegen/library.py): never edit by hand. */
#include <math.h>
#include <stdio.h>
#include "quadcbf_cbf2d.h"
#include "quadcbf_mpc_dc.h"
#include "quadcbf_config.h"

/* Prints one signal; returns 1 if a value is not finite. */
static int show(const char* fn, const char* dir, const char* name, const casadi_real* v,
                int n) {
  int bad = 0;
  printf("%s %s %s:", fn, dir, name);
  for (int i = 0; i < n; i++) {
    printf(" %.17g", (double)v[i]);
    bad |= !isfinite(v[i]);
  }
  printf("\n");
  return bad;
}

/* quadcbf_cbf2d: inputs, outputs, and work memory as its header sizes it */
static const casadi_real cbf2d_in_x[QUADCBF_CBF2D_IN_X_SIZE] = {
    [2] = -1.0 /* z */};
static const casadi_real cbf2d_in_ref[QUADCBF_CBF2D_IN_REF_SIZE] = {
    [0] = 4.0 /* x */, [1] = -1.0 /* z */};
static const casadi_real cbf2d_in_obs[QUADCBF_CBF2D_IN_OBS_SIZE] = {
    [0] = 2.0 /* o0.x */, [1] = -1.2 /* o0.z */, [6] = 0.4 /* o0.radius */,
    [7] = 1.0 /* o0.active */};
static const casadi_real cbf2d_in_p[QUADCBF_CBF2D_IN_P_SIZE] = {
    [0] = 60.0 /* kp */, [1] = 10.0 /* kd */, [2] = 5.0 /* kzp */,
    [3] = 5.0 /* kzd */, [4] = 35.0 /* k_att_p */, [5] = 2.0 /* k_att_d */,
    [6] = 5.0 /* a */, [7] = 3.0 /* c */, [8] = 0.2 /* delta */,
    [9] = 0.1 /* mu */, [10] = 0.5236 /* tilt_max */, [11] = 1.0 /* up_min */,
    [12] = 0.15 /* r_vehicle */, [13] = 1.0 /* radius_scale */, [14] = 20.0 /* kappa */,
    [15] = 0.1 /* k_escape */, [16] = 0.1 /* escape_bias */, [17] = 3.0 /* v_max */,
    [18] = 1.0 /* keep_outward */, [19] = 0.05 /* floor_margin */, [20] = 1.0 /* hard_floor */};
static casadi_real cbf2d_out_setpoint[QUADCBF_CBF2D_OUT_SETPOINT_SIZE];
static casadi_real cbf2d_out_u[QUADCBF_CBF2D_OUT_U_SIZE];
static casadi_real cbf2d_out_acc[QUADCBF_CBF2D_OUT_ACC_SIZE];
static casadi_real cbf2d_out_acc_safe[QUADCBF_CBF2D_OUT_ACC_SAFE_SIZE];
static casadi_real cbf2d_out_acc_nominal[QUADCBF_CBF2D_OUT_ACC_NOMINAL_SIZE];
static casadi_real cbf2d_out_h1[QUADCBF_CBF2D_OUT_H1_SIZE];
static casadi_real cbf2d_out_active[QUADCBF_CBF2D_OUT_ACTIVE_SIZE];
static casadi_real cbf2d_out_closest[QUADCBF_CBF2D_OUT_CLOSEST_SIZE];
static casadi_real cbf2d_out_dropped[QUADCBF_CBF2D_OUT_DROPPED_SIZE];
static const casadi_real* cbf2d_arg[quadcbf_cbf2d_SZ_ARG + 1];
static casadi_real* cbf2d_res[quadcbf_cbf2d_SZ_RES + 1];
static casadi_int cbf2d_iw[quadcbf_cbf2d_SZ_IW + 1];
static casadi_real cbf2d_w[quadcbf_cbf2d_SZ_W + 1];
static int run_cbf2d(void) {
  cbf2d_arg[QUADCBF_CBF2D_IN_X] = cbf2d_in_x;
  show("quadcbf_cbf2d", "in", "x", cbf2d_in_x, QUADCBF_CBF2D_IN_X_SIZE);
  cbf2d_arg[QUADCBF_CBF2D_IN_REF] = cbf2d_in_ref;
  show("quadcbf_cbf2d", "in", "ref", cbf2d_in_ref, QUADCBF_CBF2D_IN_REF_SIZE);
  cbf2d_arg[QUADCBF_CBF2D_IN_OBS] = cbf2d_in_obs;
  show("quadcbf_cbf2d", "in", "obs", cbf2d_in_obs, QUADCBF_CBF2D_IN_OBS_SIZE);
  cbf2d_arg[QUADCBF_CBF2D_IN_P] = cbf2d_in_p;
  show("quadcbf_cbf2d", "in", "p", cbf2d_in_p, QUADCBF_CBF2D_IN_P_SIZE);
  cbf2d_res[QUADCBF_CBF2D_OUT_SETPOINT] = cbf2d_out_setpoint;
  cbf2d_res[QUADCBF_CBF2D_OUT_U] = cbf2d_out_u;
  cbf2d_res[QUADCBF_CBF2D_OUT_ACC] = cbf2d_out_acc;
  cbf2d_res[QUADCBF_CBF2D_OUT_ACC_SAFE] = cbf2d_out_acc_safe;
  cbf2d_res[QUADCBF_CBF2D_OUT_ACC_NOMINAL] = cbf2d_out_acc_nominal;
  cbf2d_res[QUADCBF_CBF2D_OUT_H1] = cbf2d_out_h1;
  cbf2d_res[QUADCBF_CBF2D_OUT_ACTIVE] = cbf2d_out_active;
  cbf2d_res[QUADCBF_CBF2D_OUT_CLOSEST] = cbf2d_out_closest;
  cbf2d_res[QUADCBF_CBF2D_OUT_DROPPED] = cbf2d_out_dropped;
  if (quadcbf_cbf2d(cbf2d_arg, cbf2d_res, cbf2d_iw, cbf2d_w, 0)) {
    printf("quadcbf_cbf2d failed\n");
    return 1;
  }
  int bad = 0;
  bad |= show("quadcbf_cbf2d", "out", "setpoint", cbf2d_out_setpoint, QUADCBF_CBF2D_OUT_SETPOINT_SIZE);
  bad |= show("quadcbf_cbf2d", "out", "u", cbf2d_out_u, QUADCBF_CBF2D_OUT_U_SIZE);
  bad |= show("quadcbf_cbf2d", "out", "acc", cbf2d_out_acc, QUADCBF_CBF2D_OUT_ACC_SIZE);
  bad |= show("quadcbf_cbf2d", "out", "acc_safe", cbf2d_out_acc_safe, QUADCBF_CBF2D_OUT_ACC_SAFE_SIZE);
  bad |= show("quadcbf_cbf2d", "out", "acc_nominal", cbf2d_out_acc_nominal, QUADCBF_CBF2D_OUT_ACC_NOMINAL_SIZE);
  bad |= show("quadcbf_cbf2d", "out", "h1", cbf2d_out_h1, QUADCBF_CBF2D_OUT_H1_SIZE);
  bad |= show("quadcbf_cbf2d", "out", "active", cbf2d_out_active, QUADCBF_CBF2D_OUT_ACTIVE_SIZE);
  bad |= show("quadcbf_cbf2d", "out", "closest", cbf2d_out_closest, QUADCBF_CBF2D_OUT_CLOSEST_SIZE);
  bad |= show("quadcbf_cbf2d", "out", "dropped", cbf2d_out_dropped, QUADCBF_CBF2D_OUT_DROPPED_SIZE);
  return bad;
}
/* quadcbf_mpc_dc: inputs, outputs, and work memory as its header sizes it */
static const casadi_real mpc_dc_in_x0[QUADCBF_MPC_DC_IN_X0_SIZE] = {
    [2] = -1.0 /* z */};
static const casadi_real mpc_dc_in_u_prev[QUADCBF_MPC_DC_IN_U_PREV_SIZE] = {
    [1] = 2.943 /* thrust */};
static const casadi_real mpc_dc_in_ref[QUADCBF_MPC_DC_IN_REF_SIZE] = {
    [0] = 4.0 /* r1.x */, [1] = -1.0 /* r1.z */, [3] = 4.0 /* r2.x */,
    [4] = -1.0 /* r2.z */, [6] = 4.0 /* r3.x */, [7] = -1.0 /* r3.z */,
    [9] = 4.0 /* r4.x */, [10] = -1.0 /* r4.z */, [12] = 4.0 /* r5.x */,
    [13] = -1.0 /* r5.z */, [15] = 4.0 /* r6.x */, [16] = -1.0 /* r6.z */,
    [18] = 4.0 /* r7.x */, [19] = -1.0 /* r7.z */, [21] = 4.0 /* r8.x */,
    [22] = -1.0 /* r8.z */, [24] = 4.0 /* r9.x */, [25] = -1.0 /* r9.z */,
    [27] = 4.0 /* r10.x */, [28] = -1.0 /* r10.z */, [30] = 4.0 /* r11.x */,
    [31] = -1.0 /* r11.z */, [33] = 4.0 /* r12.x */, [34] = -1.0 /* r12.z */,
    [36] = 4.0 /* r13.x */, [37] = -1.0 /* r13.z */, [39] = 4.0 /* r14.x */,
    [40] = -1.0 /* r14.z */, [42] = 4.0 /* r15.x */, [43] = -1.0 /* r15.z */};
static const casadi_real mpc_dc_in_obs[QUADCBF_MPC_DC_IN_OBS_SIZE] = {
    [0] = 2.0 /* o0.x */, [1] = -1.2 /* o0.z */, [6] = 0.4 /* o0.radius */,
    [7] = 1.0 /* o0.active */};
static const casadi_real mpc_dc_in_p[QUADCBF_MPC_DC_IN_P_SIZE] = {
    [0] = 0.4 /* delta */, [1] = 0.6 /* mu */, [2] = 0.3 /* gamma */,
    [3] = 3.0 /* alpha */, [4] = 0.15 /* r_vehicle */};
static const casadi_real mpc_dc_in_w_prev[QUADCBF_MPC_DC_IN_W_PREV_SIZE] = {
    [1] = 2.943 /* u0.thrust */, [3] = 2.943 /* u1.thrust */, [5] = 2.943 /* u2.thrust */,
    [7] = 2.943 /* u3.thrust */, [9] = 2.943 /* u4.thrust */, [11] = 2.943 /* u5.thrust */,
    [13] = 2.943 /* u6.thrust */, [15] = 2.943 /* u7.thrust */, [17] = 2.943 /* u8.thrust */,
    [19] = 2.943 /* u9.thrust */, [21] = 2.943 /* u10.thrust */, [23] = 2.943 /* u11.thrust */,
    [25] = 2.943 /* u12.thrust */, [27] = 2.943 /* u13.thrust */, [29] = 2.943 /* u14.thrust */};
static const casadi_real mpc_dc_in_max_iter[QUADCBF_MPC_DC_IN_MAX_ITER_SIZE] = {
    [0] = 1.0 /* max_iter */};
static const casadi_real mpc_dc_in_active_prev[QUADCBF_MPC_DC_IN_ACTIVE_PREV_SIZE] = {0};
static casadi_real mpc_dc_out_w[QUADCBF_MPC_DC_OUT_W_SIZE];
static casadi_real mpc_dc_out_u[QUADCBF_MPC_DC_OUT_U_SIZE];
static casadi_real mpc_dc_out_status[QUADCBF_MPC_DC_OUT_STATUS_SIZE];
static casadi_real mpc_dc_out_iterations[QUADCBF_MPC_DC_OUT_ITERATIONS_SIZE];
static casadi_real mpc_dc_out_step_norm[QUADCBF_MPC_DC_OUT_STEP_NORM_SIZE];
static casadi_real mpc_dc_out_violation[QUADCBF_MPC_DC_OUT_VIOLATION_SIZE];
static casadi_real mpc_dc_out_slack[QUADCBF_MPC_DC_OUT_SLACK_SIZE];
static casadi_real mpc_dc_out_limit_slack[QUADCBF_MPC_DC_OUT_LIMIT_SLACK_SIZE];
static casadi_real mpc_dc_out_cost[QUADCBF_MPC_DC_OUT_COST_SIZE];
static casadi_real mpc_dc_out_active[QUADCBF_MPC_DC_OUT_ACTIVE_SIZE];
static const casadi_real* mpc_dc_arg[quadcbf_mpc_dc_SZ_ARG + 1];
static casadi_real* mpc_dc_res[quadcbf_mpc_dc_SZ_RES + 1];
static casadi_int mpc_dc_iw[quadcbf_mpc_dc_SZ_IW + 1];
static casadi_real mpc_dc_w[quadcbf_mpc_dc_SZ_W + 1];
static int run_mpc_dc(void) {
  mpc_dc_arg[QUADCBF_MPC_DC_IN_X0] = mpc_dc_in_x0;
  show("quadcbf_mpc_dc", "in", "x0", mpc_dc_in_x0, QUADCBF_MPC_DC_IN_X0_SIZE);
  mpc_dc_arg[QUADCBF_MPC_DC_IN_U_PREV] = mpc_dc_in_u_prev;
  show("quadcbf_mpc_dc", "in", "u_prev", mpc_dc_in_u_prev, QUADCBF_MPC_DC_IN_U_PREV_SIZE);
  mpc_dc_arg[QUADCBF_MPC_DC_IN_REF] = mpc_dc_in_ref;
  show("quadcbf_mpc_dc", "in", "ref", mpc_dc_in_ref, QUADCBF_MPC_DC_IN_REF_SIZE);
  mpc_dc_arg[QUADCBF_MPC_DC_IN_OBS] = mpc_dc_in_obs;
  show("quadcbf_mpc_dc", "in", "obs", mpc_dc_in_obs, QUADCBF_MPC_DC_IN_OBS_SIZE);
  mpc_dc_arg[QUADCBF_MPC_DC_IN_P] = mpc_dc_in_p;
  show("quadcbf_mpc_dc", "in", "p", mpc_dc_in_p, QUADCBF_MPC_DC_IN_P_SIZE);
  mpc_dc_arg[QUADCBF_MPC_DC_IN_W_PREV] = mpc_dc_in_w_prev;
  show("quadcbf_mpc_dc", "in", "w_prev", mpc_dc_in_w_prev, QUADCBF_MPC_DC_IN_W_PREV_SIZE);
  mpc_dc_arg[QUADCBF_MPC_DC_IN_MAX_ITER] = mpc_dc_in_max_iter;
  show("quadcbf_mpc_dc", "in", "max_iter", mpc_dc_in_max_iter, QUADCBF_MPC_DC_IN_MAX_ITER_SIZE);
  mpc_dc_arg[QUADCBF_MPC_DC_IN_ACTIVE_PREV] = mpc_dc_in_active_prev;
  show("quadcbf_mpc_dc", "in", "active_prev", mpc_dc_in_active_prev, QUADCBF_MPC_DC_IN_ACTIVE_PREV_SIZE);
  mpc_dc_res[QUADCBF_MPC_DC_OUT_W] = mpc_dc_out_w;
  mpc_dc_res[QUADCBF_MPC_DC_OUT_U] = mpc_dc_out_u;
  mpc_dc_res[QUADCBF_MPC_DC_OUT_STATUS] = mpc_dc_out_status;
  mpc_dc_res[QUADCBF_MPC_DC_OUT_ITERATIONS] = mpc_dc_out_iterations;
  mpc_dc_res[QUADCBF_MPC_DC_OUT_STEP_NORM] = mpc_dc_out_step_norm;
  mpc_dc_res[QUADCBF_MPC_DC_OUT_VIOLATION] = mpc_dc_out_violation;
  mpc_dc_res[QUADCBF_MPC_DC_OUT_SLACK] = mpc_dc_out_slack;
  mpc_dc_res[QUADCBF_MPC_DC_OUT_LIMIT_SLACK] = mpc_dc_out_limit_slack;
  mpc_dc_res[QUADCBF_MPC_DC_OUT_COST] = mpc_dc_out_cost;
  mpc_dc_res[QUADCBF_MPC_DC_OUT_ACTIVE] = mpc_dc_out_active;
  if (quadcbf_mpc_dc(mpc_dc_arg, mpc_dc_res, mpc_dc_iw, mpc_dc_w, 0)) {
    printf("quadcbf_mpc_dc failed\n");
    return 1;
  }
  int bad = 0;
  bad |= show("quadcbf_mpc_dc", "out", "w", mpc_dc_out_w, QUADCBF_MPC_DC_OUT_W_SIZE);
  bad |= show("quadcbf_mpc_dc", "out", "u", mpc_dc_out_u, QUADCBF_MPC_DC_OUT_U_SIZE);
  bad |= show("quadcbf_mpc_dc", "out", "status", mpc_dc_out_status, QUADCBF_MPC_DC_OUT_STATUS_SIZE);
  bad |= show("quadcbf_mpc_dc", "out", "iterations", mpc_dc_out_iterations, QUADCBF_MPC_DC_OUT_ITERATIONS_SIZE);
  bad |= show("quadcbf_mpc_dc", "out", "step_norm", mpc_dc_out_step_norm, QUADCBF_MPC_DC_OUT_STEP_NORM_SIZE);
  bad |= show("quadcbf_mpc_dc", "out", "violation", mpc_dc_out_violation, QUADCBF_MPC_DC_OUT_VIOLATION_SIZE);
  bad |= show("quadcbf_mpc_dc", "out", "slack", mpc_dc_out_slack, QUADCBF_MPC_DC_OUT_SLACK_SIZE);
  bad |= show("quadcbf_mpc_dc", "out", "limit_slack", mpc_dc_out_limit_slack, QUADCBF_MPC_DC_OUT_LIMIT_SLACK_SIZE);
  bad |= show("quadcbf_mpc_dc", "out", "cost", mpc_dc_out_cost, QUADCBF_MPC_DC_OUT_COST_SIZE);
  bad |= show("quadcbf_mpc_dc", "out", "active", mpc_dc_out_active, QUADCBF_MPC_DC_OUT_ACTIVE_SIZE);
  return bad;
}

int main(void) {
  int failed = 0;
  failed |= run_cbf2d();
  failed |= run_mpc_dc();
  return failed;
}

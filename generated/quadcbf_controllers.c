/* Written by `quadcbf generate` from codegen/params.py: never edit by hand. */
#include <math.h>

#include "quadcbf_controllers.h"
#include "quadcbf_cbf2d.h"
#include "quadcbf_cbf3d.h"

/* cbf-cb/2d */
static const char* const quadcbf_cbf_cb2d_names[] = {"kp", "kd", "kzp", "kzd", "k_att_p", "k_att_d", "a", "c", "delta", "mu", "tilt_max", "up_min", "r_vehicle", "radius_scale", "kappa", "k_escape", "escape_bias", "v_max", "keep_outward", "floor_margin", "hard_floor"};
static const double quadcbf_cbf_cb2d_defaults[] = {60.0, 10.0, 5.0, 5.0, 35.0, 2.0, 5.0, 5.0, 0.2, 0.1, 0.5236, 1.0, 0.15, 1.0, 20.0, 0.1, 0.1, 3.0, 1.0, 0.05, 1.0};
static const double quadcbf_cbf_cb2d_low[] = {12.0, 2.0, 1.0, 1.0, 7.0, 0.4, 1.0, 1.0, 0.04, 0.01, 0.10472, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.6, 0.0, 0.0, 0.0};
static const double quadcbf_cbf_cb2d_high[] = {300.0, 50.0, 25.0, 25.0, 175.0, 10.0, 25.0, 25.0, 1.0, 0.5, 3.0, 5.0, 2.0, 5.0, 100.0, 0.5, 0.5, 1000000000.0, 1.0, 0.25, 1.0};
static const unsigned char quadcbf_cbf_cb2d_flags[] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, QUADCBF_PARAM_SWITCH, 0, QUADCBF_PARAM_SWITCH};
const quadcbf_cbf_model quadcbf_cbf_cb2d = {
    .name = "cbf-cb/2d", .dim = 2, .n_x = 6,
    .n_ref = 6, .n_u = 2,
    .n_setpoint = 3, .slots = 8,
    .i_position = {0, 2, 0},
    .i_velocity = {1, 3, 0},
    .call = quadcbf_cbf2d,
    .horizon_s = 1.5,
    .period_s = 0.001,
    .hold_margin_m = 0.02,
    .hold_samples = 1440,
    .i_axes = {6, 7, 0}, .i_delta = 8,
    .i_radius_scale = 13, .i_r_vehicle = 12,
    .detour_margin_m = 0.1, .detour_step_s = 0.1,
    .detour_horizon = 15, .detour_every = 100,
    .u_safe = {0.0, 2.943},
    .params = {21, quadcbf_cbf_cb2d_names, quadcbf_cbf_cb2d_defaults, quadcbf_cbf_cb2d_low, quadcbf_cbf_cb2d_high, quadcbf_cbf_cb2d_flags},
};

/* cbf-eb/2d */
static const char* const quadcbf_cbf_eb2d_names[] = {"kp", "kd", "kzp", "kzd", "k_att_p", "k_att_d", "a", "c", "delta", "mu", "tilt_max", "up_min", "r_vehicle", "radius_scale", "kappa", "k_escape", "escape_bias", "v_max", "keep_outward", "floor_margin", "hard_floor"};
static const double quadcbf_cbf_eb2d_defaults[] = {60.0, 10.0, 5.0, 5.0, 35.0, 2.0, 5.0, 3.0, 0.2, 0.1, 0.5236, 1.0, 0.15, 1.0, 20.0, 0.1, 0.1, 3.0, 1.0, 0.05, 1.0};
static const double quadcbf_cbf_eb2d_low[] = {12.0, 2.0, 1.0, 1.0, 7.0, 0.4, 1.0, 0.6, 0.04, 0.01, 0.10472, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.6, 0.0, 0.0, 0.0};
static const double quadcbf_cbf_eb2d_high[] = {300.0, 50.0, 25.0, 25.0, 175.0, 10.0, 25.0, 15.0, 1.0, 0.5, 3.0, 5.0, 2.0, 5.0, 100.0, 0.5, 0.5, 1000000000.0, 1.0, 0.25, 1.0};
static const unsigned char quadcbf_cbf_eb2d_flags[] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, QUADCBF_PARAM_SWITCH, 0, QUADCBF_PARAM_SWITCH};
const quadcbf_cbf_model quadcbf_cbf_eb2d = {
    .name = "cbf-eb/2d", .dim = 2, .n_x = 6,
    .n_ref = 6, .n_u = 2,
    .n_setpoint = 3, .slots = 8,
    .i_position = {0, 2, 0},
    .i_velocity = {1, 3, 0},
    .call = quadcbf_cbf2d,
    .horizon_s = 1.5,
    .period_s = 0.001,
    .hold_margin_m = 0.02,
    .hold_samples = 1440,
    .i_axes = {6, 7, 0}, .i_delta = 8,
    .i_radius_scale = 13, .i_r_vehicle = 12,
    .detour_margin_m = 0.1, .detour_step_s = 0.1,
    .detour_horizon = 15, .detour_every = 100,
    .u_safe = {0.0, 2.943},
    .params = {21, quadcbf_cbf_eb2d_names, quadcbf_cbf_eb2d_defaults, quadcbf_cbf_eb2d_low, quadcbf_cbf_eb2d_high, quadcbf_cbf_eb2d_flags},
};

/* cbf-eb/3d */
static const char* const quadcbf_cbf_eb3d_names[] = {"kp", "kd", "kzp", "kzd", "k_att_p", "k_att_d", "k_yaw_p", "k_yaw_d", "att_rate_ff", "a", "b", "c", "delta", "mu", "tilt_max", "up_min", "r_vehicle", "radius_scale", "kappa", "k_escape", "escape_bias", "v_max", "keep_outward", "floor_margin", "hard_floor", "brake_ahead"};
static const double quadcbf_cbf_eb3d_defaults[] = {60.0, 10.0, 5.0, 5.0, 100.0, 30.0, 100.0, 30.0, 1.0, 1.0, 2.0, 3.0, 0.15, 0.1, 0.5236, 1.0, 0.1, 1.0, 20.0, 0.1, 0.1, 3.0, 1.0, 0.05, 1.0, 1.0};
static const double quadcbf_cbf_eb3d_low[] = {12.0, 2.0, 1.0, 1.0, 20.0, 6.0, 20.0, 6.0, 0.0, 0.2, 0.4, 0.6, 0.03, 0.01, 0.10472, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0};
static const double quadcbf_cbf_eb3d_high[] = {300.0, 50.0, 25.0, 25.0, 500.0, 150.0, 500.0, 150.0, 1.0, 5.0, 10.0, 15.0, 0.75, 0.5, 3.0, 5.0, 2.0, 5.0, 100.0, 0.5, 0.5, 1000000000.0, 1.0, 0.25, 1.0, 1.0};
static const unsigned char quadcbf_cbf_eb3d_flags[] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, QUADCBF_PARAM_SWITCH, 0, QUADCBF_PARAM_SWITCH, QUADCBF_PARAM_SWITCH};
const quadcbf_cbf_model quadcbf_cbf_eb3d = {
    .name = "cbf-eb/3d", .dim = 3, .n_x = 12,
    .n_ref = 9, .n_u = 4,
    .n_setpoint = 7, .slots = 8,
    .i_position = {0, 1, 2},
    .i_velocity = {3, 4, 5},
    .call = quadcbf_cbf3d,
    .horizon_s = 1.5,
    .period_s = 0.001,
    .hold_margin_m = 0.02,
    .hold_samples = 4000,
    .i_axes = {9, 10, 11}, .i_delta = 12,
    .i_radius_scale = 17, .i_r_vehicle = 16,
    .detour_margin_m = -1.0, .detour_step_s = 0.1,
    .detour_horizon = 15, .detour_every = 100,
    .u_safe = {2.943, 0.0, 0.0, 0.0},
    .params = {26, quadcbf_cbf_eb3d_names, quadcbf_cbf_eb3d_defaults, quadcbf_cbf_eb3d_low, quadcbf_cbf_eb3d_high, quadcbf_cbf_eb3d_flags},
};

const quadcbf_cbf_model* const quadcbf_cbf_models[QUADCBF_CBF_MODELS] = {&quadcbf_cbf_cb2d, &quadcbf_cbf_eb2d, &quadcbf_cbf_eb3d};

#include "quadcbf_mpc_cbf_cont.h"
#include "quadcbf_mpc_cbf.h"
#include "quadcbf_mpc_cbf_rk4.h"
#include "quadcbf_mpc_dc.h"
#include "quadcbf_mpc_dc_rk4.h"

/* mpc-cbf-cont/2d, euler prediction */
static const char* const quadcbf_mpc_cbf_cont2d_names[] = {"delta", "mu", "gamma", "alpha", "r_vehicle"};
static const double quadcbf_mpc_cbf_cont2d_defaults[] = {0.4, 0.6, 0.3, 3.0, 0.15};
static const double quadcbf_mpc_cbf_cont2d_low[] = {0.08, 0.01, 0.0, 0.0, 0.0};
static const double quadcbf_mpc_cbf_cont2d_high[] = {2.0, 3.0, 1.0, 15.0, 2.0};
static const unsigned char quadcbf_mpc_cbf_cont2d_flags[] = {0, 0, QUADCBF_PARAM_OPEN_LOW, 0, 0};
const quadcbf_mpc_model quadcbf_mpc_cbf_cont2d = {
    .name = "mpc-cbf-cont/2d", .prediction = "euler", .call = quadcbf_mpc_cbf_cont,
    .sz_arg = quadcbf_mpc_cbf_cont_SZ_ARG, .sz_res = quadcbf_mpc_cbf_cont_SZ_RES, .sz_iw = quadcbf_mpc_cbf_cont_SZ_IW, .sz_w = quadcbf_mpc_cbf_cont_SZ_W,
    .horizon = 15, .ts_s = 0.1, .slots = 3,
    .n_w = 36, .n_active = 12,
    .sqp_max_iter = 20, .stale_plan_steps = 2,
    .cold_restart = 0,
    .detour_margin_m = 0.1,
    .keep_out_shape = {1.6666666666666667, 1.0},
    .floor_margin_m = 0.05,
    .escape_step_m = 0.5,
    .u_hover = {0.0, 2.943}, .u_low = {-0.5, -4.0}, .u_high = {0.5, 20.0},
    .hold_gain = {{-0.0013055888425158523, -0.0019381758173639052, 0.0, 0.0, 0.00770907312288811, 0.0013500367354055116},
                  {0.0, 0.0, -1.375945955388523, -1.648876843621052, 0.0, 0.0}},
    .u_safe = {0.0, 2.943},
    .i_delta = 0, .i_r_vehicle = 4,
    .params = {5, quadcbf_mpc_cbf_cont2d_names, quadcbf_mpc_cbf_cont2d_defaults, quadcbf_mpc_cbf_cont2d_low, quadcbf_mpc_cbf_cont2d_high, quadcbf_mpc_cbf_cont2d_flags},
};

/* mpc-cbf/2d, euler prediction */
static const char* const quadcbf_mpc_cbf2d_names[] = {"delta", "mu", "gamma", "alpha", "r_vehicle"};
static const double quadcbf_mpc_cbf2d_defaults[] = {0.4, 0.6, 0.3, 3.0, 0.15};
static const double quadcbf_mpc_cbf2d_low[] = {0.08, 0.01, 0.0, 0.0, 0.0};
static const double quadcbf_mpc_cbf2d_high[] = {2.0, 3.0, 1.0, 15.0, 2.0};
static const unsigned char quadcbf_mpc_cbf2d_flags[] = {0, 0, QUADCBF_PARAM_OPEN_LOW, 0, 0};
const quadcbf_mpc_model quadcbf_mpc_cbf2d = {
    .name = "mpc-cbf/2d", .prediction = "euler", .call = quadcbf_mpc_cbf,
    .sz_arg = quadcbf_mpc_cbf_SZ_ARG, .sz_res = quadcbf_mpc_cbf_SZ_RES, .sz_iw = quadcbf_mpc_cbf_SZ_IW, .sz_w = quadcbf_mpc_cbf_SZ_W,
    .horizon = 15, .ts_s = 0.1, .slots = 3,
    .n_w = 36, .n_active = 12,
    .sqp_max_iter = 20, .stale_plan_steps = 2,
    .cold_restart = 0,
    .detour_margin_m = 0.1,
    .keep_out_shape = {1.6666666666666667, 1.0},
    .floor_margin_m = 0.05,
    .escape_step_m = 0.5,
    .u_hover = {0.0, 2.943}, .u_low = {-0.5, -4.0}, .u_high = {0.5, 20.0},
    .hold_gain = {{-0.0013055888425158523, -0.0019381758173639052, 0.0, 0.0, 0.00770907312288811, 0.0013500367354055116},
                  {0.0, 0.0, -1.375945955388523, -1.648876843621052, 0.0, 0.0}},
    .u_safe = {0.0, 2.943},
    .i_delta = 0, .i_r_vehicle = 4,
    .params = {5, quadcbf_mpc_cbf2d_names, quadcbf_mpc_cbf2d_defaults, quadcbf_mpc_cbf2d_low, quadcbf_mpc_cbf2d_high, quadcbf_mpc_cbf2d_flags},
};

/* mpc-cbf/2d, rk4 prediction */
static const char* const quadcbf_mpc_cbf2d_rk4_names[] = {"delta", "mu", "gamma", "alpha", "r_vehicle"};
static const double quadcbf_mpc_cbf2d_rk4_defaults[] = {0.4, 0.6, 0.3, 3.0, 0.15};
static const double quadcbf_mpc_cbf2d_rk4_low[] = {0.08, 0.01, 0.0, 0.0, 0.0};
static const double quadcbf_mpc_cbf2d_rk4_high[] = {2.0, 3.0, 1.0, 15.0, 2.0};
static const unsigned char quadcbf_mpc_cbf2d_rk4_flags[] = {0, 0, QUADCBF_PARAM_OPEN_LOW, 0, 0};
const quadcbf_mpc_model quadcbf_mpc_cbf2d_rk4 = {
    .name = "mpc-cbf/2d", .prediction = "rk4", .call = quadcbf_mpc_cbf_rk4,
    .sz_arg = quadcbf_mpc_cbf_rk4_SZ_ARG, .sz_res = quadcbf_mpc_cbf_rk4_SZ_RES, .sz_iw = quadcbf_mpc_cbf_rk4_SZ_IW, .sz_w = quadcbf_mpc_cbf_rk4_SZ_W,
    .horizon = 15, .ts_s = 0.1, .slots = 3,
    .n_w = 36, .n_active = 12,
    .sqp_max_iter = 20, .stale_plan_steps = 2,
    .cold_restart = 0,
    .detour_margin_m = 0.1,
    .keep_out_shape = {1.6666666666666667, 1.0},
    .floor_margin_m = 0.05,
    .escape_step_m = 0.5,
    .u_hover = {0.0, 2.943}, .u_low = {-0.5, -4.0}, .u_high = {0.5, 20.0},
    .hold_gain = {{-0.0013055888425158523, -0.0019381758173639052, 0.0, 0.0, 0.00770907312288811, 0.0013500367354055116},
                  {0.0, 0.0, -1.375945955388523, -1.648876843621052, 0.0, 0.0}},
    .u_safe = {0.0, 2.943},
    .i_delta = 0, .i_r_vehicle = 4,
    .params = {5, quadcbf_mpc_cbf2d_rk4_names, quadcbf_mpc_cbf2d_rk4_defaults, quadcbf_mpc_cbf2d_rk4_low, quadcbf_mpc_cbf2d_rk4_high, quadcbf_mpc_cbf2d_rk4_flags},
};

/* mpc-dc/2d, euler prediction */
static const char* const quadcbf_mpc_dc2d_names[] = {"delta", "mu", "gamma", "alpha", "r_vehicle"};
static const double quadcbf_mpc_dc2d_defaults[] = {0.4, 0.6, 0.3, 3.0, 0.15};
static const double quadcbf_mpc_dc2d_low[] = {0.08, 0.01, 0.0, 0.0, 0.0};
static const double quadcbf_mpc_dc2d_high[] = {2.0, 3.0, 1.0, 15.0, 2.0};
static const unsigned char quadcbf_mpc_dc2d_flags[] = {0, 0, QUADCBF_PARAM_OPEN_LOW, 0, 0};
const quadcbf_mpc_model quadcbf_mpc_dc2d = {
    .name = "mpc-dc/2d", .prediction = "euler", .call = quadcbf_mpc_dc,
    .sz_arg = quadcbf_mpc_dc_SZ_ARG, .sz_res = quadcbf_mpc_dc_SZ_RES, .sz_iw = quadcbf_mpc_dc_SZ_IW, .sz_w = quadcbf_mpc_dc_SZ_W,
    .horizon = 15, .ts_s = 0.1, .slots = 3,
    .n_w = 36, .n_active = 10,
    .sqp_max_iter = 20, .stale_plan_steps = 2,
    .cold_restart = 0,
    .detour_margin_m = 0.1,
    .keep_out_shape = {1.0, 1.0},
    .floor_margin_m = 0.05,
    .escape_step_m = 0.5,
    .u_hover = {0.0, 2.943}, .u_low = {-0.5, -4.0}, .u_high = {0.5, 20.0},
    .hold_gain = {{-0.0013055888425158523, -0.0019381758173639052, 0.0, 0.0, 0.00770907312288811, 0.0013500367354055116},
                  {0.0, 0.0, -1.375945955388523, -1.648876843621052, 0.0, 0.0}},
    .u_safe = {0.0, 2.943},
    .i_delta = 0, .i_r_vehicle = 4,
    .params = {5, quadcbf_mpc_dc2d_names, quadcbf_mpc_dc2d_defaults, quadcbf_mpc_dc2d_low, quadcbf_mpc_dc2d_high, quadcbf_mpc_dc2d_flags},
};

/* mpc-dc/2d, rk4 prediction */
static const char* const quadcbf_mpc_dc2d_rk4_names[] = {"delta", "mu", "gamma", "alpha", "r_vehicle"};
static const double quadcbf_mpc_dc2d_rk4_defaults[] = {0.4, 0.6, 0.3, 3.0, 0.15};
static const double quadcbf_mpc_dc2d_rk4_low[] = {0.08, 0.01, 0.0, 0.0, 0.0};
static const double quadcbf_mpc_dc2d_rk4_high[] = {2.0, 3.0, 1.0, 15.0, 2.0};
static const unsigned char quadcbf_mpc_dc2d_rk4_flags[] = {0, 0, QUADCBF_PARAM_OPEN_LOW, 0, 0};
const quadcbf_mpc_model quadcbf_mpc_dc2d_rk4 = {
    .name = "mpc-dc/2d", .prediction = "rk4", .call = quadcbf_mpc_dc_rk4,
    .sz_arg = quadcbf_mpc_dc_rk4_SZ_ARG, .sz_res = quadcbf_mpc_dc_rk4_SZ_RES, .sz_iw = quadcbf_mpc_dc_rk4_SZ_IW, .sz_w = quadcbf_mpc_dc_rk4_SZ_W,
    .horizon = 15, .ts_s = 0.1, .slots = 3,
    .n_w = 36, .n_active = 10,
    .sqp_max_iter = 20, .stale_plan_steps = 2,
    .cold_restart = 0,
    .detour_margin_m = 0.1,
    .keep_out_shape = {1.0, 1.0},
    .floor_margin_m = 0.05,
    .escape_step_m = 0.5,
    .u_hover = {0.0, 2.943}, .u_low = {-0.5, -4.0}, .u_high = {0.5, 20.0},
    .hold_gain = {{-0.0013055888425158523, -0.0019381758173639052, 0.0, 0.0, 0.00770907312288811, 0.0013500367354055116},
                  {0.0, 0.0, -1.375945955388523, -1.648876843621052, 0.0, 0.0}},
    .u_safe = {0.0, 2.943},
    .i_delta = 0, .i_r_vehicle = 4,
    .params = {5, quadcbf_mpc_dc2d_rk4_names, quadcbf_mpc_dc2d_rk4_defaults, quadcbf_mpc_dc2d_rk4_low, quadcbf_mpc_dc2d_rk4_high, quadcbf_mpc_dc2d_rk4_flags},
};

const quadcbf_mpc_model* const quadcbf_mpc_models[QUADCBF_MPC_MODELS] = {&quadcbf_mpc_cbf_cont2d, &quadcbf_mpc_cbf2d, &quadcbf_mpc_cbf2d_rk4, &quadcbf_mpc_dc2d, &quadcbf_mpc_dc2d_rk4};

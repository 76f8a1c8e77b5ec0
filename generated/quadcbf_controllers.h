/* Written by `quadcbf generate` from codegen/params.py: never edit by hand. */
#ifndef QUADCBF_CONTROLLERS_H
#define QUADCBF_CONTROLLERS_H

#include "quadcbf_config.h" /* QUADCBF_OBSTACLES_MAX */

#define QUADCBF_SLOT_WIDTH_MAX 11 /* a 3D obstacle slot: centre, velocity, accel., r, on */
#define QUADCBF_CBF_SLOTS_MAX 8
#define QUADCBF_CBF_NX_MAX 12
#define QUADCBF_CBF_NREF_MAX 9
#define QUADCBF_CBF_NU_MAX 4
#define QUADCBF_CBF_NSP_MAX 7
#define QUADCBF_CBF_NP_MAX 26
#define QUADCBF_CBF_SZ_W_MAX 621 /* the generated call's work array */
#define QUADCBF_CBF_WINDOW_MAX 45 /* the detour's window: 3 horizons */

#include "quadcbf_model.h"

extern const quadcbf_cbf_model quadcbf_cbf_cb2d;
extern const quadcbf_cbf_model quadcbf_cbf_eb2d;
extern const quadcbf_cbf_model quadcbf_cbf_eb3d;

#define QUADCBF_CBF_MODELS 3
extern const quadcbf_cbf_model* const quadcbf_cbf_models[QUADCBF_CBF_MODELS];

#ifndef QUADCBF_MPC_HORIZON_MAX
#define QUADCBF_MPC_HORIZON_MAX 15
#endif
#ifndef QUADCBF_MPC_SLOTS_MAX
#define QUADCBF_MPC_SLOTS_MAX 3
#endif
#ifndef QUADCBF_MPC_NW_MAX
#define QUADCBF_MPC_NW_MAX 36
#endif
#ifndef QUADCBF_MPC_NACT_MAX
#define QUADCBF_MPC_NACT_MAX 12
#endif
#ifndef QUADCBF_MPC_NP_MAX
#define QUADCBF_MPC_NP_MAX 5
#endif
#ifndef QUADCBF_MPC_SZ_ARG_MAX
#define QUADCBF_MPC_SZ_ARG_MAX 31
#endif
#ifndef QUADCBF_MPC_SZ_RES_MAX
#define QUADCBF_MPC_SZ_RES_MAX 18
#endif
#ifndef QUADCBF_MPC_SZ_IW_MAX
#define QUADCBF_MPC_SZ_IW_MAX 1
#endif
#ifndef QUADCBF_MPC_SZ_W_MAX
#define QUADCBF_MPC_SZ_W_MAX 5564
#endif
#define QUADCBF_MPC_PATH_MAX (3 * QUADCBF_MPC_HORIZON_MAX) /* the detour's look-ahead */

extern const quadcbf_mpc_model quadcbf_mpc_cbf_cont2d;
extern const quadcbf_mpc_model quadcbf_mpc_cbf2d;
extern const quadcbf_mpc_model quadcbf_mpc_cbf2d_rk4;
extern const quadcbf_mpc_model quadcbf_mpc_dc2d;
extern const quadcbf_mpc_model quadcbf_mpc_dc2d_rk4;

#define QUADCBF_MPC_MODELS 5
extern const quadcbf_mpc_model* const quadcbf_mpc_models[QUADCBF_MPC_MODELS];

#endif

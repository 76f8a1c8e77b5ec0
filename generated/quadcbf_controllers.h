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

#endif

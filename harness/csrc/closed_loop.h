/* The closed form's offline flight: its onboard step and the plant, one physics period
 * each, with no Python in the loop (harness/simulate.py, the fast path). */
#include "quadcbf_cbf_step.h"

/* Flies `periods` physics periods from states[0] (n_x values each): at period i, at time
 * t_s[i], the onboard step on refs[i] (ref_stride values apart) and the obstacles at
 * obstacles + i * obstacle_stride (0: the same for the whole flight), the detour's window
 * of period k taken from windows + k · 3N · 2 when the step reads it; then the attitude
 * plant's advance (codegen/loop.py: inputs x, setpoint and the transition phi; its
 * argument, result and work arrays arg, res, iw, w, sized as it asks) into states[i + 1].
 * outs[i] and ns[i] (the step's wall time) are period i's. Returns the periods flown: all
 * of them, or the first whose step refused or failed (outs[i].status says why). */
int quadcbf_fly_cbf(quadcbf_cbf_state* s, quadcbf_generated_fn advance, const double* phi,
                    const double** arg, double** res, int* iw, double* w, int periods,
                    const double* t_s, const double* refs, int ref_stride,
                    const double* windows, const quadcbf_obstacle* obstacles,
                    int n_obstacles, int obstacle_stride, double* states,
                    quadcbf_cbf_out* outs, double* ns);

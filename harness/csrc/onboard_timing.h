/* Host timing of the closed form's onboard step over a recorded sequence, with no Python
 * in the loop (harness/onboard.py: the profile's host bench). */
#include "quadcbf_cbf_step.h"

/* Replays the n recorded inputs ins[] `passes` times, each pass from a fresh state at
 * `model` with n_params parameters set (param_index[k] to param_value[k]), as a flight
 * controller calls the step: each input copied into one input struct, then the step
 * called. step_ns[p * n + i] is the wall time of pass p's step i; filter_ns[p * n + i]
 * that of the step's generated filter called alone, just after, on the inputs the step
 * gave it (its state, the reference flown, the slot rows, the parameters). *timer_ns is
 * the median of back-to-back clock readings, the timer's own cost in each figure.
 * Returns 0, or 1 + the first step that did not return QUADCBF_STEP_OK, or −1 for a
 * parameter refused. */
int quadcbf_time_cbf_steps(const quadcbf_cbf_model* model, const int* param_index,
                           const double* param_value, int n_params, const quadcbf_cbf_in* ins,
                           int n, int passes, double* step_ns, double* filter_ns,
                           double* timer_ns);

/* Timing loop for CasADi-generated functions, so decision time is measured with no
 * Python in the loop. */
/* CLOCK_MONOTONIC now, in nanoseconds. */
double quadcbf_now_ns(void);

typedef int (*quadcbf_casadi_fn)(const double** arg, double** res, int* iw, double* w, int mem);

/* For each of n_samples recorded argument sets (argv[s * n_in + i] is input i of sample
 * s), call f `repeat` times back to back and store the mean wall time per call, in
 * nanoseconds, in ns[s]. arg is the function's own argument array (sz_arg entries: a
 * generated function uses those past its inputs as scratch), refilled before each call.
 * Returns the first non-zero status of f, or 0. */
int quadcbf_time_calls(quadcbf_casadi_fn f, int n_in, const double** argv, int n_samples,
                       int repeat, const double** arg, double** res, int* iw, double* w,
                       double* ns);

/* Timing loop for an acados-generated OCP solver (harness/acados_rti.py), as
 * csrc/timing.c times ours: recorded steps, no Python in the loop. */
typedef int (*quadcbf_acados_solve_fn)(void* capsule);
typedef int (*quadcbf_acados_params_fn)(void* capsule, int stage, double* p, int np);

typedef struct {
  void *capsule, *config, *dims, *in, *out;  /* the generated solver's, as it returns them */
  quadcbf_acados_solve_fn solve;             /* <model>_acados_solve */
  quadcbf_acados_params_fn update_params;    /* <model>_acados_update_params */
  int N, nx, nu, np, nbx0, ns;               /* ns: soft slacks per path stage (0: none) */
} quadcbf_acados;

typedef struct {
  int n;                /* steps */
  const double* lbx0;   /* n × nbx0: stage-0 bounds (x0, u_prev as equalities) */
  const double* ubx0;
  const double* p;      /* n × (N + 1) × np */
  const double* x;      /* n × (N + 1) × nx: initial guess (the shifted plan's states) */
  const double* u;      /* n × N × nu */
} quadcbf_acados_samples;

/* For each step s: `repeat` times, set its inputs (set_ns[s]: mean ns) and solve
 * (solve_ns[s]: the fastest solve in ns, the interval acados' time_tot measures; the solves
 * of a step are identical, so the fastest is the one the machine's other work least
 * delayed); then its first input u0[s * nu …] and the last solve's status. zeros: ≥ ns
 * doubles of 0. */
void quadcbf_acados_time(const quadcbf_acados* a, const quadcbf_acados_samples* in,
                         int repeat, double* zeros, double* solve_ns, double* set_ns,
                         double* u0, int* status);

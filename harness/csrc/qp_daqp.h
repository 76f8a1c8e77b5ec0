/* DAQP behind the generated MPC with no heap: a static workspace sized for the problem, M
 * built in place of the constraint matrix, and the rows set aside that cannot be active.
 * CasADi's generated DAQP interface calls setup_daqp(), daqp_solve(), free_daqp_workspace()
 * and free_daqp_ldp() on every QP; the build links with
 * -Wl,--wrap=setup_daqp,--wrap=daqp_solve,--wrap=free_daqp_workspace,--wrap=free_daqp_ldp
 * so those calls land here (QUADCBF_QP_WRAP in qp_daqp.c lists them). Built with
 * -DQUADCBF_QP_N=<most variables> -DQUADCBF_QP_M=<most bounds and rows> of the QPs it serves.
 * Single-threaded, like the control loop. */
#include <stddef.h>

/* The static workspace in bytes, and how many QPs did not fit it (refused: the setup
 * fails and the generated call returns non-zero; 0 in a correct configuration). */
void quadcbf_qp_stats(size_t* workspace_bytes, size_t* refused);

/* Totals since start: QPs solved, their rows, the rows DAQP was given (entered), the
 * checks of the rows set aside (rounds) and DAQP's iterations. */
#define QUADCBF_QP_COUNTS 5
void quadcbf_qp_counts(size_t* qps_rows_entered_rounds_iterations);

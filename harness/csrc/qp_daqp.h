/* DAQP behind the generated MPC with no heap: a static workspace sized for the problem, M
 * built in place of the constraint matrix, and the rows that the current iterate meets set
 * aside and checked at DAQP's solution (docs/mpc.md, "The QP glue").
 * CasADi's generated DAQP interface calls setup_daqp(), daqp_solve(), free_daqp_workspace()
 * and free_daqp_ldp() on every QP; the build links with -Wl,--wrap= for each
 * (harness.generated.QP_WRAP) so those calls land here. Built with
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

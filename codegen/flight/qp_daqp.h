/* The QP step of the generated MPCs' SQP on DAQP with no heap: H = 2JᵣᵀJᵣ and the LDP's rows
 * built from the sparse Jacobians straight into a static workspace sized for the problem
 * and, for the LDP's rows, room in the caller's work array (the stub declares it),
 * only the rows that the current iterate does not meet with room entered (the others are
 * checked at DAQP's solution), and the previous iteration's active set as the initial
 * working set (docs/mpc.md, "The QP step"). The generated code declares and calls
 * quadcbf_qp (codegen/mpc.py: qp_step). The workspace is sized by quadcbf_config.h:
 * QUADCBF_QP_N (most variables), QUADCBF_QP_M (most bounds and rows) and QUADCBF_QP_ROWS
 * (most rows entered) of the QPs it serves. Single-threaded, like the control loop.
 * Hand-written (codegen/flight/), copied into generated/ by `quadcbf generate`. */
#include <stddef.h>

/* jr_count, jr_cols, jg_count, jg_cols: the Jacobians' patterns (codegen/mpc.py:
 * sparse_rows); jg_linear: which rows of J_g are constant (linear_rows); w: room for the
 * LDP's rows (the stub's work). */
int quadcbf_qp(const double** arg, double** res, const signed char* jr_count,
               const unsigned char* jr_cols, const signed char* jg_count,
               const unsigned char* jg_cols, const unsigned char* jg_linear, double* w);

/* The static workspace in bytes, and how many QPs did not fit it (refused: the generated
 * call returns non-zero; 0 in a correct configuration). */
void quadcbf_qp_stats(size_t* workspace_bytes, size_t* refused);

/* Totals since start: QPs solved, their bounds and rows, those given to DAQP (entered), the
 * checks of those set aside (rounds) and DAQP's iterations; then the most rows of J_g
 * entered in one QP (what QUADCBF_QP_ROWS must hold); then the constraints activated with
 * the previous QP's factors (kept, not computed again). */
#define QUADCBF_QP_COUNTS 7
void quadcbf_qp_counts(size_t* qps_rows_entered_rounds_iterations_most);

"""Matrix exponential of a small symbolic matrix, for the plant's exact attitude solution.

Scaling and squaring with the [13/13] Padé approximant (Higham, "The scaling and squaring
method for the matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26(4), 2005):
exp(X) = r₁₃(X / 2ˢ)^(2ˢ) with s the least integer ≥ 0 with ‖X‖₁ / 2ˢ ≤ θ₁₃. It needs no
eigen-decomposition, so real, complex and repeated eigenvalues take the same code path.
s depends on runtime values (gains, step), so the generated code squares a fixed number
of times and keeps the square only while fewer than s were taken (a select, no branch).
"""

from __future__ import annotations

import math

import casadi as ca

# Higham (2005), Table 2.3 and eq. (2.4): θ₁₃ and the numerator coefficients b_0 … b_13.
THETA_13 = 5.371920351148152
PADE_13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
           1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
           33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)


def _pade_13(a: ca.SX) -> ca.SX:
    """r₁₃(a), the [13/13] Padé approximant of exp(a) (Higham 2005, eq. 2.4)."""
    eye = ca.SX.eye(a.shape[0])
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a4 @ a2
    b = PADE_13
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4
             + b[3] * a2 + b[1] * eye)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 \
        + b[0] * eye
    return ca.solve(v - u, v + u)


def expm_function(n: int, max_squarings: int) -> ca.Function:
    """exp(x) of an n × n matrix; exact to rounding while ‖x‖₁ ≤ θ₁₃ · 2^max_squarings.

    ‖x‖₁ is taken entrywise (≥ the induced norm), which at most adds one squaring. The
    Padé step and the (conditional) squaring are called functions, so the C holds each once.
    """
    x = ca.SX.sym("x", n, n)
    s = ca.SX.sym("s")
    norm = ca.sum1(ca.sum2(ca.fabs(x)))
    scale = ca.Function(f"expm{n}_scale", [x], [ca.fmin(max_squarings, ca.fmax(
        0, ca.ceil(ca.log(norm / THETA_13) / math.log(2))))])
    pade = ca.Function(f"expm{n}_pade", [x, s], [_pade_13(x * ca.power(2, -s))])  # exact
    k = ca.SX.sym("k")
    square = ca.Function(f"expm{n}_square", [x, k, s], [ca.if_else(k < s, x @ x, x)])
    xm = ca.MX.sym("x", n, n)
    sm = scale(xm)
    e = pade(xm, sm)
    for i in range(max_squarings):
        e = square(e, i, sm)
    return ca.Function(f"expm{n}", [xm], [e])

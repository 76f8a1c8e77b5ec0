"""Small dense linear algebra in one fixed sequence of IEEE-754 double operations.

Every number that codegen bakes into generated/ must come out bit for bit the same on
every machine. numpy's matrix products and LAPACK calls do not: OpenBLAS picks its
kernels by CPU (or by OPENBLAS_CORETYPE) and thread count, and the kernels differ in the
order and fusion of their additions, so a constant moves in its last digits from one
machine to the next. Here each result is built from plain Python floats (one rounding per
+, −, ×, ÷ and √, all correctly rounded by IEEE 754), and every sum is math.fsum, which
is exactly rounded and so independent of the order of its terms. The matrices are at
most 8 × 8, so speed does not matter.

Matrices are tuples of row tuples of floats; numpy arrays are accepted as input.
"""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

Matrix = tuple[tuple[float, ...], ...]


def matrix(a) -> Matrix:
    """`a` (nested sequences or a 2-D numpy array) as a Matrix of Python floats."""
    rows = tuple(tuple(float(v) for v in row) for row in a)
    if not rows or len({len(r) for r in rows}) != 1:
        raise ValueError("a matrix needs one or more rows of one length")
    return rows


def transpose(a: Matrix) -> Matrix:
    return tuple(zip(*a))


def matmul(*factors: Matrix) -> Matrix:
    """The product of the factors, left to right; each entry an exactly rounded dot."""
    out = factors[0]
    for b in factors[1:]:
        if len(out[0]) != len(b):
            raise ValueError(f"cannot multiply {len(out)}×{len(out[0])} by {len(b)}×{len(b[0])}")
        cols = transpose(b)
        out = tuple(tuple(math.fsum(x * y for x, y in zip(row, col)) for col in cols)
                    for row in out)
    return out


def add(*terms: Matrix) -> Matrix:
    return tuple(tuple(math.fsum(vals) for vals in zip(*rows)) for rows in zip(*terms))


def sub(a: Matrix, b: Matrix) -> Matrix:
    return tuple(tuple(x - y for x, y in zip(ra, rb)) for ra, rb in zip(a, b))


def symmetrised(a: Matrix) -> Matrix:
    """(A + Aᵀ)/2, exactly symmetric."""
    return tuple(tuple((a[i][j] + a[j][i]) / 2 for j in range(len(a))) for i in range(len(a)))


def cholesky(s: Matrix) -> Matrix:
    """Lower-triangular C with C Cᵀ = S (S symmetric positive definite), row by row."""
    n = len(s)
    c = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            rest = s[i][j] - math.fsum(c[i][k] * c[j][k] for k in range(j))
            if i == j:
                if not rest > 0:
                    raise ValueError("the matrix is not positive definite")
                c[i][i] = math.sqrt(rest)
            else:
                c[i][j] = rest / c[j][j]
    return tuple(tuple(row) for row in c)


def solve_spd(s: Matrix, b: Matrix) -> Matrix:
    """X with S X = B, S symmetric positive definite: Cholesky, then two triangular solves."""
    c = cholesky(s)
    n = len(c)
    out = []
    for col in transpose(b):
        y = [0.0] * n
        for i in range(n):  # C y = b
            y[i] = (col[i] - math.fsum(c[i][k] * y[k] for k in range(i))) / c[i][i]
        x = [0.0] * n
        for i in reversed(range(n)):  # Cᵀ x = y
            x[i] = (y[i] - math.fsum(c[k][i] * x[k] for k in range(i + 1, n))) / c[i][i]
        out.append(tuple(x))
    return transpose(tuple(out))


def max_abs(a: Matrix) -> float:
    return max(abs(v) for row in a for v in row)


def gauss_legendre(q: int, digits: int = 40) -> tuple[list[float], list[float]]:
    """The q-point Gauss–Legendre nodes and weights on [−1, 1], ascending.

    numpy's leggauss takes the nodes from a LAPACK eigenvalue solve. Here each node is
    Newton's iteration on the Legendre recurrence in `digits`-digit decimal arithmetic
    (software, the same everywhere), started from the classical cosine estimate, and is
    rounded to a double once: the correctly rounded node, whatever rounded the start.
    """
    if q < 1:
        raise ValueError(f"Gauss–Legendre needs q ≥ 1 nodes, got {q}")
    nodes, weights = [], []
    with localcontext() as ctx:
        ctx.prec = digits
        tol = Decimal(10) ** (4 - digits)

        def legendre(x: Decimal) -> tuple[Decimal, Decimal]:
            """P_q(x) and P_q′(x) by the three-term recurrence."""
            p_prev, p = Decimal(1), x
            for n in range(2, q + 1):
                p_prev, p = p, ((2 * n - 1) * x * p - (n - 1) * p_prev) / n
            return p, q * (x * p - p_prev) / (x * x - 1)

        def weight(x: Decimal) -> float:
            dp = legendre(x)[1]
            return float(2 / ((1 - x * x) * dp * dp))

        for i in range(q // 2):  # the negative nodes; the rest mirror them exactly
            x = Decimal(-math.cos(math.pi * (i + 0.75) / (q + 0.5)))
            for _ in range(100):
                p, dp = legendre(x)
                step = p / dp
                x -= step
                if abs(step) < tol:
                    break
            else:
                raise ValueError(f"Newton's iteration for node {i} of {q} did not converge")
            nodes.append(float(x))
            weights.append(weight(x))
        middle = [0.0] if q % 2 else []
        middle_weight = [weight(Decimal(0))] if q % 2 else []
        nodes = nodes + middle + [-v for v in reversed(nodes)]
        weights = weights + middle_weight + weights[::-1]
    return nodes, weights

"""The exact attitude plant (codegen.models.attitude_plant): its exponentials against an
independent solution, for real, complex and repeated eigenvalues and for steps h → 0."""

from decimal import Decimal, localcontext

import numpy as np
import pytest

from codegen.expm import THETA_13, expm_function
from codegen.models import attitude_plant, graded_levels, graded_nodes, planar_dynamics
from codegen.attitude import plant_input
from codegen.params import Plant, Vehicle
from harness import scenario
from harness.simulate import simulate

I_Y = Vehicle().inertia_kg_m2[1]
PLANT = Plant()
# Agreement of every transition row with the 60-digit solution, relative to the row's size
# (measured ≤ 3.7e-12, the complex and repeated cases at h = 1 ms; ≤ 1e-15 at h ≤ 1 µs)
EXP_RTOL = 2e-11


def exp_decimal(a: np.ndarray, digits: int = 60) -> np.ndarray:
    """exp(a) in `digits`-digit decimal arithmetic: Taylor series of a / 2ˢ (entries ≤ 1/8),
    then s squarings. Independent of the generated Padé scaling-and-squaring."""
    with localcontext() as ctx:
        ctx.prec = digits
        n = len(a)
        norm = max(float(np.abs(a).max()), 1e-300)
        s = max(0, int(np.ceil(np.log2(norm * 8))))
        x = [[Decimal(float(v)) / Decimal(2) ** s for v in row] for row in a]

        def mul(p, q):
            return [[sum(p[i][k] * q[k][j] for k in range(n)) for j in range(n)]
                    for i in range(n)]

        e = [[Decimal(int(i == j)) for j in range(n)] for i in range(n)]
        term = [row[:] for row in e]
        for k in range(1, 80):
            term = [[v / k for v in row] for row in mul(term, x)]
            e = [[e[i][j] + term[i][j] for j in range(n)] for i in range(n)]
        for _ in range(s):
            e = mul(e, e)
        return np.array([[float(v) for v in row] for row in e])


def transition_rows(dim: int, k_p: float, k_d: float, h: float):
    """Per attitude system of the dim-D plant (2D: pitch; 3D: roll and pitch, then yaw),
    all with gains (k_p, k_d): node rows (n, 4), end rows θ(h), θ̇(h) and the correction
    rows (∫θ and ∫(h − t)θ minus their quadrature), each (2, 4)."""
    gains = [k_p, k_d] * (dim - 1)
    phi = np.array(attitude_plant(dim, Vehicle(), PLANT).transition(gains, h)).ravel()
    assert phi[0] == h
    n = len(graded_nodes(PLANT.gauss_nodes, graded_levels(dim, PLANT))[0])
    blocks = phi[1:].reshape(-1, n + 4, 4)
    return [(rows[:n], rows[n:n + 2], rows[n + 2:]) for rows in blocks]


def reference_rows(dim: int, k_p: float, k_d: float, h: float, inertia: float):
    """The same from exp_decimal of the augmented system [θ, θ̇, θd, θ̇d, ∫θ, ∫∫θ], and
    the integral rows themselves (the corrections are small differences of them)."""
    a = np.zeros((6, 6))
    a[0, 1] = 1.0
    a[1, :4] = [-k_p / inertia, -k_d / inertia, k_p / inertia, k_d / inertia]
    a[4, 0] = a[5, 4] = 1.0
    nodes, weights, _ = graded_nodes(PLANT.gauss_nodes, graded_levels(dim, PLANT))
    t, w = h * np.array(nodes), h * np.array(weights)
    node_rows = np.array([exp_decimal(a * tj)[0, :4] for tj in t])
    end = exp_decimal(a * h)
    correction = np.array([end[4, :4] - w @ node_rows, end[5, :4] - (w * (h - t)) @ node_rows])
    return node_rows, end[:2, :4], correction, end[4:, :4]


K_P = 35.0
CASES = {  # (k_p, k_d) with the inertia I_y: eigenvalues of the attitude loop
    "real, the 2D gains": (K_P, 2.0),
    "real, the 3D gains": (100.0, 30.0),
    "complex": (K_P, 0.01),
    "repeated": (K_P, 2 * np.sqrt(K_P * I_Y)),
    "zero (no loop)": (0.0, 0.0),
    # far stiffer than the shipped gains, the reason for the balancing (codegen.models:
    # attitude_transition); without it these were off by 9e-8 and 6.9e-6
    "stiff, complex": (1e4, 1e-3),
    "stiff, real": (1e6, 1e2),
}
# The stiff real case measured up to 4.4e-10 (its θ̇ row, 3D, h = 1 ms): more squarings
STIFF_RTOL = 1e-9


# 2D: the graded mesh (codegen.params.Plant.graded_levels_2d); 3D: one interval, and the
# yaw system beside roll and pitch (Ix = Iy share one)
SYSTEMS = {2: (I_Y,), 3: (I_Y, Vehicle().inertia_kg_m2[2])}


@pytest.mark.parametrize("h", [1e-3, 1e-6, 1e-9])
@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("dim", [2, 3])
def test_transition_equals_an_independent_exponential(dim, case, h):
    k_p, k_d = CASES[case]
    blocks = transition_rows(dim, k_p, k_d, h)
    assert len(blocks) == len(SYSTEMS[dim])
    for got_rows, inertia in zip(blocks, SYSTEMS[dim]):
        *want, integrals = reference_rows(dim, k_p, k_d, h, inertia)
        for got, ref, size in zip(got_rows, want, (*want[:2], integrals)):
            scale = np.abs(size).max(axis=1, keepdims=True)
            rtol = STIFF_RTOL if case.startswith("stiff") else EXP_RTOL
            assert (np.abs(got - ref) <= rtol * scale).all(), np.abs(got - ref) / scale


def test_zero_step_leaves_the_state_as_it_is():
    parts = attitude_plant(2, Vehicle(), PLANT)
    x = np.array([1.0, 0.5, -2.0, 0.1, 0.2, -3.0])
    x_next = parts.advance(x, [3.0, 0.1, 0.0], parts.transition([K_P, 2.0], 0.0))
    np.testing.assert_array_equal(np.array(x_next).ravel(), x)


@pytest.mark.parametrize("gain", ["k_att_p", "k_att_d"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_attitude_gains_are_refused(gain, bad):
    with pytest.raises(ValueError, match=gain):
        simulate(scenario.load("static-2d"), "cbf-eb", overrides={gain: bad})


def test_expm_equals_an_independent_exponential_near_its_scaling_threshold():
    # expm_function alone against the 60-digit exponential: a generic (non-normal,
    # mixed-sign) matrix with its entrywise 1-norm just under θ₁₃ (no squaring), and the
    # same scaled by ±8 (three). Measured 3e-16, 2.8e-15, 1.2e-15 of the largest entry.
    # (The entrywise norm keeps the Padé argument's spectral radius well under θ₁₃, so its
    # highest coefficients barely act: a relative error of 6e-4 in b₁₂ moves no output.)
    rng = np.random.default_rng(3)
    a = rng.normal(size=(4, 4))
    a *= 0.95 * THETA_13 / np.abs(a).sum()
    expm = expm_function(4, PLANT.expm_squarings)
    for x in (a, 8 * a, -8 * a):
        want = exp_decimal(x)
        got = np.array(expm(x))
        assert np.abs(got - want).max() <= 1e-14 * np.abs(want).max()


def test_one_period_equals_a_fine_rk4_of_the_whole_loop():
    # The translation's quadrature and its control variate against RK4 on the full 2D
    # system, attitude PD included, at 20 000 steps per period (|λ|h = 1e-3 at the
    # shipped gains): position and velocity to 1e-14, the rounding of the states (without
    # the control variate the error is 5e-12).
    gains = np.array([35.0, 2.0])
    x = np.array([0.3, 0.8, -2.0, 0.1, 0.05, 0.4])
    sp = np.array([3.3, 0.35, 0.0])  # thrust [N], a pitch step, no rate setpoint
    h = PLANT.physics_period_s
    parts = attitude_plant(2, Vehicle(), PLANT)
    got = np.array(parts.advance(x, sp, parts.transition(gains, h))).ravel()

    def f(s):
        u = np.array(plant_input(2, s, sp, gains)).ravel()
        return np.array(planar_dynamics(s, u, Vehicle())).ravel()
    n = 20000
    dt, s_ = h / n, x.copy()
    for _ in range(n):
        k1 = f(s_)
        k2 = f(s_ + dt / 2 * k1)
        k3 = f(s_ + dt / 2 * k2)
        k4 = f(s_ + dt * k3)
        s_ = s_ + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert (np.abs(got - s_)[:4] <= 1e-14).all(), np.abs(got - s_)

"""Reviewer's failing tests (s9 review): the wall detour's step-to-step behaviour.

Each builds the horizon as NMPC.step does (reference_at(t + (k+1)·Ts), k < N) for two
consecutive control steps and compares the overlapping points."""
import numpy as np

from harness.controllers import wall_detour

TS, N = 0.1, 15
WALL = np.array([[19.6, -2.6], [19.6, -1.4]])  # two r = 0.3 m obstacles, 1.2 m apart
AXES = np.full((2, 2), 0.4 + 0.3 + 0.1)  # MPC-DC's keep-out δ + r, grown by the margin


def _horizon(t, end_x=18.0, speed=0.75):
    """A level line at z = −2 m that holds its end x = end_x from t = end_x / speed."""
    x = np.minimum(speed * (t + TS * np.arange(1, N + 1)), end_x)
    return np.stack([x, np.full(N, -2.0)], axis=1)


def test_detour_leaves_a_reference_alone_that_never_reaches_the_group():
    """The line ends at x = 18 m and holds there; the group's keep-outs begin at 18.8 m,
    so the reference never enters them. The detour still moves its end sideways (by
    0.43 m in a flight), and then, once the whole horizon is held, not at all: a jump."""
    for t in np.arange(20.0, 24.0, TS):
        ref = _horizon(t)
        travel = ref[-1] - ref[0]
        if np.linalg.norm(travel) <= 1e-6:
            continue  # held: NMPC.detour skips it
        out = wall_detour(ref, WALL, AXES, travel)
        np.testing.assert_array_equal(out, ref, err_msg=f"t = {t:.1f} s")

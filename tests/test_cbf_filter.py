"""The projection filter's defining property (eq. 18), on the generated C."""

import numpy as np
import pytest

from codegen.cbf import barrier_function
from harness.controllers import ClosedFormCBF


@pytest.mark.parametrize("name,dim", [("cbf-eb", 2), ("cbf-cb", 2), ("cbf-eb", 3)])
def test_filtered_command_makes_h1_dot_equal_mu_vMv(name, dim):
    """Wherever the filter is active, ḣ1 with the filtered input is μ ḋᵀMḋ ≥ 0 (eq. 18)."""
    ctrl = ClosedFormCBF(name, dim)
    barrier = barrier_function(dim, "h1")
    axes = np.array([ctrl.params[a] for a in (("a", "c") if dim == 2 else ("a", "b", "c"))])
    mu = ctrl.params["mu"]
    M = np.diag(1 / axes**2)
    rng = np.random.default_rng(18)
    x_fields = ctrl.fn.fields["x"]
    pos_i = [x_fields.index(a) for a in (("x", "z") if dim == 2 else ("x", "y", "z"))]
    vel_i = [x_fields.index(f"v{a}") for a in (("x", "z") if dim == 2 else ("x", "y", "z"))]
    checked = 0
    for _ in range(2000):
        x = np.zeros(len(x_fields))
        x[pos_i], x[vel_i] = rng.uniform(-1, 1, dim), rng.uniform(-2, 2, dim)
        ref = rng.uniform(-2, 2, 3 * dim)
        # offsets up to 1.5× the boundary's position-only semi-axes a√δ (δ is a level of h1)
        o = x[pos_i] - rng.uniform(-1.5, 1.5, (1, dim)) * axes * np.sqrt(ctrl.params["delta"])
        ov, oa = rng.uniform(-1, 1, (1, dim)), rng.uniform(-1, 1, (1, dim))
        ctrl.set_obstacles(o, ov, oa, np.zeros(1))
        ctrl.step_ref(x, ref)
        if ctrl.outputs["active"][0] < 0.5:
            continue
        d, d_dot = x[pos_i] - o[0], x[vel_i] - ov[0]
        d_ddot = ctrl.outputs["acc_safe"] - oa[0]
        _, h1_dot = barrier(d, d_dot, d_ddot, axes, mu)
        expected = mu * d_dot @ M @ d_dot
        assert float(h1_dot) == pytest.approx(expected, rel=1e-9, abs=1e-12)
        # eq. 13 keeps the nominal command's component along the boundary (Π_M⊥ d̈*)
        Md = M @ d
        pi_perp = np.eye(dim) - np.outer(Md, Md) / (Md @ Md)
        d_ddot_nominal = ctrl.outputs["acc_nominal"] - oa[0]
        np.testing.assert_allclose(pi_perp @ d_ddot, pi_perp @ d_ddot_nominal,
                                   rtol=1e-9, atol=1e-9 * np.abs(d_ddot_nominal).max())
        checked += 1
    assert checked > 200, "too few samples fell in D⊥ to test eq. 18"


def test_filter_is_off_without_active_obstacles():
    ctrl = ClosedFormCBF("cbf-eb", 2)
    ctrl.set_obstacles(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
    ctrl.step_ref(np.zeros(6), np.array([1.0, -2, 0, 0, 0, 0]))
    assert ctrl.outputs["active"][0] == 0
    assert ctrl.outputs["closest"][0] == -1
    np.testing.assert_array_equal(ctrl.outputs["acc_safe"], ctrl.outputs["acc_nominal"])


def test_filter_acts_on_closest_obstacle():
    """With several obstacles, the one with the smallest h1 is filtered."""
    ctrl = ClosedFormCBF("cbf-eb", 2)
    far, near = [5.0, 0.0], [0.8, 0.1]
    ctrl.set_obstacles(np.array([far, near]), np.zeros((2, 2)), np.zeros((2, 2)), np.zeros(2))
    ctrl.step_ref(np.zeros(6), np.zeros(6))
    assert ctrl.outputs["closest"][0] == 1
    assert ctrl.outputs["active"][0] == 1


def test_more_obstacles_than_slots_keep_the_nearest():
    """Ten static obstacles along a line, eight slots: the two farthest are left out."""
    ctrl = ClosedFormCBF("cbf-eb", 2)
    x = np.zeros(len(ctrl.fn.fields["x"]))
    pos = np.column_stack([np.arange(10.0, 0.0, -1.0) + 2.0, np.zeros(10)])
    zero = np.zeros_like(pos)
    ctrl.set_obstacles(pos, zero, zero, np.full(10, 0.2))
    ctrl.step_ref(x, np.zeros(len(ctrl.fn.fields["ref"])))
    slots = ctrl.fn.inputs["obs"].reshape(ctrl.slots, -1)
    np.testing.assert_array_equal(slots[:, 0], pos[2:, 0])
    assert np.isfinite(ctrl.outputs["u"]).all()
